//! `spiralwatch play TRACE...`: publishes traces over Zenoh on the input keys of
//! INTERFACES.md, in the traces' time order, at real time, a speed factor, or as fast as
//! the link takes them (reliable, blocking congestion control: nothing is dropped), so
//! historical logs can feed a live daemon.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use ::zenoh::bytes::Encoding as ZEncoding;
use ::zenoh::qos::CongestionControl;

use super::{CliError, CliResult};
use crate::io::payload::{Encoding, encode};
use crate::io::trace::TraceReader;
use crate::sample::Sample;

/// Options of `spiralwatch play`.
#[derive(clap::Args, Debug)]
pub struct PlayArgs {
    /// MCAP traces (merged in time order).
    #[arg(required = true, value_name = "TRACE")]
    pub traces: Vec<PathBuf>,
    /// Pace: `realtime`, `max`, or a speed factor (e.g. 60 = one hour per minute).
    #[arg(long, default_value = "realtime")]
    pub rate: String,
    /// Zenoh endpoint of the daemon (or a router) to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub connect: Vec<String>,
    /// Payload encoding: json or cdr.
    #[arg(long, default_value = "json")]
    pub encoding: String,
    /// Key prefix.
    #[arg(long, default_value = "spiral")]
    pub key_prefix: String,
    /// How long to wait for a subscriber before publishing, s.
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Playback pace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rate {
    /// As fast as possible.
    Max,
    /// Trace seconds per wall second (1 = real time).
    Factor(f64),
}

impl Rate {
    /// Parses `realtime`, `max` or a positive factor.
    pub fn parse(s: &str) -> Result<Rate, String> {
        match s {
            "max" => Ok(Rate::Max),
            "realtime" => Ok(Rate::Factor(1.0)),
            f => match f.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(Rate::Factor(x)),
                _ => Err(format!(
                    "--rate must be realtime, max or a positive factor, got {s:?}."
                )),
            },
        }
    }
}

/// The Zenoh key of a sample.
pub fn sample_key(prefix: &str, s: &Sample) -> String {
    match s {
        Sample::Vector(v) => format!("{prefix}/{}/vector1x/{}", v.machine, v.probe),
        Sample::Oil(o) => format!("{prefix}/{}/oil/{}", o.machine, o.bearing),
    }
}

/// Runs `play`.
pub fn run(args: PlayArgs) -> CliResult {
    let rate = Rate::parse(&args.rate).map_err(CliError::input)?;
    let enc = match args.encoding.as_str() {
        "json" => Encoding::Json,
        "cdr" => Encoding::Cdr,
        e => {
            return Err(CliError::input(format!(
                "--encoding must be json or cdr, got {e:?}."
            )));
        }
    };
    if !(args.wait_s.is_finite() && args.wait_s >= 0.0) {
        return Err(CliError::input(format!(
            "--wait-s must be a non-negative number of seconds, got {}.",
            args.wait_s
        )));
    }
    let reader = TraceReader::open(&args.traces).map_err(|e| CliError::input(e.to_string()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))?;
    rt.block_on(play(reader, rate, enc, &args))
}

async fn play(mut reader: TraceReader, rate: Rate, enc: Encoding, args: &PlayArgs) -> CliResult {
    let session = crate::daemon::zenoh::client_session(&args.connect, &[])
        .await
        .map_err(|e| CliError::failure(e.to_string()))?;
    let zenc = match enc {
        Encoding::Json => ZEncoding::APPLICATION_JSON,
        Encoding::Cdr => ZEncoding::APPLICATION_CDR,
    };
    let mut publishers = HashMap::new();
    let mut start: Option<(Instant, i64)> = None;
    let (mut published, mut skipped) = (0u64, 0u64);
    let t0 = Instant::now();
    while let Some(item) = reader.next_item() {
        let s = match item {
            Ok(s) => s,
            Err(r) => {
                skipped += 1;
                if skipped <= 10 {
                    eprintln!("spiralwatch play: skipped a trace item: {r}");
                }
                continue;
            }
        };
        let key = sample_key(&args.key_prefix, &s);
        if !publishers.contains_key(&key) {
            let p = session
                .declare_publisher(key.clone())
                .encoding(zenc.clone())
                .congestion_control(CongestionControl::Block)
                .await
                .map_err(|e| {
                    CliError::failure(format!("cannot declare a publisher on {key}: {e}."))
                })?;
            if publishers.is_empty() {
                wait_for_subscriber(&p, &key, &args.connect, args.wait_s).await?;
            }
            publishers.insert(key.clone(), p);
        }
        let stamp = s.stamp_ns();
        if let Rate::Factor(f) = rate {
            let (wall0, stamp0) = *start.get_or_insert((Instant::now(), stamp));
            let due = wall0 + Duration::from_secs_f64(((stamp - stamp0).max(0) as f64) * 1e-9 / f);
            tokio::time::sleep_until(due.into()).await;
        }
        publishers[&key]
            .put(encode(&s, enc))
            .await
            .map_err(|e| CliError::failure(format!("publishing on {key} failed: {e}.")))?;
        published += 1;
    }
    // A query round trip on the same link: once it returns, every put before it has
    // left this process, so closing the session loses nothing.
    if let Ok(replies) = session
        .get(format!("{}/*/status", args.key_prefix))
        .timeout(Duration::from_secs(5))
        .await
    {
        while replies.recv_async().await.is_ok() {}
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let _ = session.close().await;
    let rate_s = published as f64 / elapsed.max(1e-9);
    if args.json {
        println!(
            "{}",
            serde_json::json!({"published": published, "skipped": skipped, "elapsed_s": elapsed, "samples_per_s": rate_s})
        );
    } else {
        eprintln!(
            "spiralwatch play: published {published} samples ({skipped} trace items skipped) in {elapsed:.2} s ({rate_s:.0} samples/s)."
        );
    }
    Ok(())
}

async fn wait_for_subscriber(
    p: &::zenoh::pubsub::Publisher<'_>,
    key: &str,
    connect: &[String],
    wait_s: f64,
) -> CliResult {
    let until = Instant::now() + Duration::from_secs_f64(wait_s);
    loop {
        if p.matching_status()
            .await
            .map(|m| m.matching())
            .unwrap_or(false)
        {
            return Ok(());
        }
        if Instant::now() >= until {
            return Err(CliError::failure(format!(
                "no subscriber for {key} within {wait_s} s: is a daemon running and reachable at {}?",
                connect.join(", ")
            )));
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
