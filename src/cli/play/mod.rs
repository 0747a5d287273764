//! `spiralwatch play TRACE...`: publishes traces on the daemon's inputs, in the traces'
//! time order, at real time, a speed factor, or as fast as the link takes them
//! (reliable, blocking: nothing is dropped), so historical logs can feed a live daemon.
//!
//! One pacing loop (`pace`) drives a `Publisher` per transport:
//!
//! - `zenoh`: the Zenoh input keys (`io::key`), JSON or CDR payloads;
//! - `ros2` (`--ros2`): ROS 2 messages on `/spiral/vector1x` and `/spiral/oil_state`,
//!   over DDS or in the rmw_zenoh format.

mod ros2;
mod zenoh;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::console::utc;
use super::progress::{Progress, Unit};
use super::ros2_flags::Ros2Flags;
use super::{CliError, CliResult};
use crate::io::payload::Encoding;
use crate::io::trace::TraceReader;
use crate::sample::Sample;

/// Options of `spiralwatch play`. The ROS 2 flags are `run`'s, with `play`'s help.
#[derive(clap::Args, Debug)]
#[command(
    mut_arg("ros2", |a| a.help(
        "Publish as ROS 2 messages (/spiral/vector1x, /spiral/oil_state) instead of Zenoh \
         keys: over DDS, or with `--ros2-backend zenoh` in the rmw_zenoh format to \
         `--connect`"
    )),
    mut_arg("ros2_domain", |a| a.help("ROS 2 domain id (default: ROS_DOMAIN_ID, else 0)")),
    mut_arg("ros2_backend", |a| a.help("ROS 2 middleware: dds or zenoh"))
)]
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
    #[command(flatten)]
    pub ros2: Ros2Flags,
    /// ROS 2 namespace of the topics (default /).
    #[arg(long, value_name = "NS")]
    pub ros2_namespace: Option<String>,
    /// DDS: network interface (name or address) discovery may use (repeatable;
    /// default: all).
    #[arg(long, value_name = "IFACE")]
    pub ros2_interface: Vec<String>,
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
    pub fn parse(s: &str) -> Result<Rate, CliError> {
        match s {
            "max" => Ok(Rate::Max),
            "realtime" => Ok(Rate::Factor(1.0)),
            f => match f.parse::<f64>() {
                Ok(x) if x.is_finite() && x > 0.0 => Ok(Rate::Factor(x)),
                _ => Err(CliError::input(format!(
                    "--rate must be realtime, max or a positive factor, got {s:?}."
                ))),
            },
        }
    }
}

/// A transport `play` publishes on. The pacing loop calls [`prepare`](Self::prepare)
/// before waiting for a sample's due time and [`publish`](Self::publish) at it.
trait Publisher {
    /// Gets ready for `s` (declares its key, waits up to `wait_s` for the first
    /// subscriber). Err: nobody listens, or the transport refused.
    async fn prepare(&mut self, s: &Sample, wait_s: f64) -> CliResult;
    /// Publishes `s`.
    async fn publish(&mut self, s: &Sample) -> CliResult;
    /// Waits until everything published has left (or been acknowledged).
    async fn flush(&mut self) -> CliResult;
    /// What the summary says about the transport: a JSON field, and the text after
    /// "published N samples" and inside the parenthesis (empty for plain Zenoh).
    fn describe(&self) -> Option<(&'static str, serde_json::Value, String, String)>;
    /// Lets go of the transport (after the summary).
    async fn close(self);
}

/// Runs `play`.
pub fn run(args: PlayArgs) -> CliResult {
    let rate = Rate::parse(&args.rate)?;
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
    rt.block_on(async {
        // ROS 2 messages are CDR whatever --encoding says.
        if args.ros2.enable {
            pace(reader, rate, ros2::Ros2Publisher::open(&args).await?, &args).await
        } else {
            let p = zenoh::ZenohPublisher::open(&args, enc).await?;
            pace(reader, rate, p, &args).await
        }
    })
}

/// The pacing loop: every item of `reader` in order, each sample at its due time
/// (`rate`), then the summary.
async fn pace(
    mut reader: TraceReader,
    rate: Rate,
    mut p: impl Publisher,
    args: &PlayArgs,
) -> CliResult {
    let mut start: Option<(Instant, i64)> = None;
    let (mut published, mut skipped) = (0u64, 0u64);
    let t0 = Instant::now();
    // On a terminal: bytes of the traces, samples published, trace time, rate (a paced
    // playback otherwise says nothing until it ends).
    let progress = Progress::new(reader.total_bytes(), Unit::Bytes, "play", true);
    let show = |published: u64, reader: &TraceReader, stamp: i64| {
        progress.set(reader.bytes_read());
        progress.message(|| {
            format!(
                "{published} samples, trace at {}, {:.0} samples/s",
                utc(stamp),
                published as f64 / t0.elapsed().as_secs_f64().max(1e-9)
            )
        });
    };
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
        p.prepare(&s, args.wait_s).await?;
        if let Rate::Factor(f) = rate {
            let stamp = s.stamp_ns();
            let (wall0, stamp0) = *start.get_or_insert((Instant::now(), stamp));
            let due = wall0 + Duration::from_secs_f64(((stamp - stamp0).max(0) as f64) * 1e-9 / f);
            tokio::time::sleep_until(due.into()).await;
        }
        p.publish(&s).await?;
        published += 1;
        // Paced: every sample (they are far apart); as fast as possible: every 256.
        if rate != Rate::Max || published % 256 == 0 {
            show(published, &reader, s.stamp_ns());
        }
    }
    p.flush().await?;
    progress.finish();
    let elapsed = t0.elapsed().as_secs_f64();
    let rate_s = published as f64 / elapsed.max(1e-9);
    let about = p.describe();
    if args.json {
        let mut v = serde_json::json!({"published": published, "skipped": skipped, "elapsed_s": elapsed, "samples_per_s": rate_s});
        if let Some((k, x, _, _)) = &about {
            v[*k] = x.clone();
        }
        println!("{v}");
    } else {
        let (via, on) = about.map(|(_, _, a, b)| (a, b)).unwrap_or_default();
        eprintln!(
            "spiralwatch play: published {published} samples{via} ({on}{skipped} trace items skipped) in {elapsed:.2} s ({rate_s:.0} samples/s)."
        );
    }
    p.close().await;
    Ok(())
}

/// Polls `matching` every `every` until it says true or `wait_s` has passed.
async fn wait_until<F: Future<Output = bool>>(
    wait_s: f64,
    every: Duration,
    mut matching: impl FnMut() -> F,
) -> bool {
    let until = Instant::now() + Duration::from_secs_f64(wait_s);
    loop {
        if matching().await {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        tokio::time::sleep(every).await;
    }
}
