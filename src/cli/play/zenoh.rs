//! `play` over Zenoh: one publisher per input key ([`MachineKey`]), JSON or CDR
//! payloads, reliable with blocking congestion control.

use std::collections::HashMap;
use std::time::Duration;

use ::zenoh::Session;
use ::zenoh::bytes::Encoding as ZEncoding;
use ::zenoh::pubsub::Publisher as ZPublisher;
use ::zenoh::qos::CongestionControl;

use super::{PlayArgs, Publisher, wait_until};
use crate::cli::{CliError, CliResult};
use crate::io::key::{Leaf, MachineKey};
use crate::io::payload::{Encoding, encode};
use crate::sample::Sample;

/// The Zenoh session of `play` and its publishers by key.
pub(super) struct ZenohPublisher {
    session: Session,
    prefix: String,
    connect: Vec<String>,
    enc: Encoding,
    publishers: HashMap<String, ZPublisher<'static>>,
}

impl ZenohPublisher {
    /// Connects to `--connect`.
    pub(super) async fn open(args: &PlayArgs, enc: Encoding) -> Result<Self, CliError> {
        let session = crate::daemon::zenoh::client_session(&args.connect, &[])
            .await
            .map_err(|e| CliError::failure(e.to_string()))?;
        Ok(ZenohPublisher {
            session,
            prefix: args.key_prefix.clone(),
            connect: args.connect.clone(),
            enc,
            publishers: HashMap::new(),
        })
    }
}

impl Publisher for ZenohPublisher {
    async fn prepare(&mut self, s: &Sample, wait_s: f64) -> CliResult {
        let key = MachineKey::of_sample(&self.prefix, s).to_string();
        if self.publishers.contains_key(&key) {
            return Ok(());
        }
        let zenc = match self.enc {
            Encoding::Json => ZEncoding::APPLICATION_JSON,
            Encoding::Cdr => ZEncoding::APPLICATION_CDR,
        };
        let p = self
            .session
            .declare_publisher(key.clone())
            .encoding(zenc)
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(|e| CliError::failure(format!("cannot declare a publisher on {key}: {e}.")))?;
        // The first key waits for the daemon; the others follow on the same link.
        if self.publishers.is_empty() {
            let matching = || async {
                p.matching_status()
                    .await
                    .map(|m| m.matching())
                    .unwrap_or(false)
            };
            if !wait_until(wait_s, Duration::from_millis(50), matching).await {
                return Err(CliError::failure(format!(
                    "no subscriber for {key} within {wait_s} s: is a daemon running and reachable at {}?",
                    self.connect.join(", ")
                )));
            }
        }
        self.publishers.insert(key, p);
        Ok(())
    }

    async fn publish(&mut self, s: &Sample) -> CliResult {
        let key = MachineKey::of_sample(&self.prefix, s).to_string();
        let p = self
            .publishers
            .get(&key)
            .ok_or_else(|| CliError::failure(format!("no publisher on {key}.")))?;
        p.put(encode(s, self.enc))
            .await
            .map_err(|e| CliError::failure(format!("publishing on {key} failed: {e}.")))
    }

    async fn flush(&mut self) -> CliResult {
        // A query round trip on the same link: once it returns, every put before it has
        // left this process, so closing the session loses nothing.
        let status = MachineKey::new(&self.prefix, "*", Leaf::Status).to_string();
        if let Ok(replies) = self
            .session
            .get(status)
            .timeout(Duration::from_secs(5))
            .await
        {
            while replies.recv_async().await.is_ok() {}
        }
        Ok(())
    }

    fn describe(&self) -> Option<(&'static str, serde_json::Value, String, String)> {
        None
    }

    async fn close(self) {
        drop(self.publishers);
        let _ = self.session.close().await;
    }
}
