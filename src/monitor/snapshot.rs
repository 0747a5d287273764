//! The whole Monitor state for persistence: the state structs serialised straight to
//! CBOR (serde derive), which keeps every f64 bit for bit (NaN payloads, infinities,
//! subnormals and -0.0 included), so a restored Monitor emits byte-identical events.

use std::collections::HashMap;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use super::Monitor;
use super::config::MonitorConfig;
use super::counters::Counters;
use super::machine::{MachineState, ProbeState};
use super::predict::Predictor;
use super::quality::UnknownSources;

/// Snapshot format version; bumped when the state layout changes incompatibly.
/// Version 1 held the state as a JSON tree with hex-encoded floats.
pub const SNAPSHOT_VERSION: u32 = 2;

/// The whole Monitor state, for persistence. Restore with [`Monitor::restore`], giving
/// the configuration and the predictors again.
///
/// `state` is the CBOR encoding of the state structs: exact in any carrier (CBOR
/// writes it as a byte string, JSON as an array of bytes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonitorSnapshot {
    /// Snapshot format version ([`SNAPSHOT_VERSION`] when written by this build).
    pub version: u32,
    /// The state, CBOR.
    #[serde(serialize_with = "ser_bytes", deserialize_with = "de_bytes")]
    pub state: Vec<u8>,
}

/// Why a snapshot cannot be restored (one sentence).
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// Written by a build with another state layout.
    #[error(
        "The monitor snapshot has version {found}, this build reads version {}.",
        SNAPSHOT_VERSION
    )]
    Version {
        /// Version found in the snapshot.
        found: u32,
    },
    /// The state does not decode into this build's state structs.
    #[error("The monitor snapshot does not match this build's state: {0}.")]
    State(#[source] ciborium::de::Error<std::io::Error>),
}

impl SnapshotError {
    /// Whether the error is a version mismatch (an older or newer build wrote it).
    pub fn is_version(&self) -> bool {
        matches!(self, SnapshotError::Version { .. })
    }
}

/// The state proper.
#[derive(Serialize, Deserialize)]
struct SnapshotState {
    machines: Vec<MachineState>,
    counters: Counters,
    unknown_dq: UnknownSources,
}

/// Borrowed form of [`SnapshotState`] for writing (no clone of the state).
#[derive(Serialize)]
struct SnapshotRef<'a> {
    machines: Vec<&'a MachineState>,
    counters: &'a Counters,
    unknown_dq: &'a UnknownSources,
}

fn ser_bytes<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
    s.serialize_bytes(v)
}

fn de_bytes<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
    struct V;
    impl<'de> serde::de::Visitor<'de> for V {
        type Value = Vec<u8>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a byte string or an array of bytes")
        }
        fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
            Ok(v.to_vec())
        }
        fn visit_byte_buf<E: serde::de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
            Ok(v)
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Vec<u8>, A::Error> {
            let mut out = Vec::with_capacity(a.size_hint().unwrap_or(0).min(1 << 20));
            while let Some(b) = a.next_element::<u8>()? {
                out.push(b);
            }
            Ok(out)
        }
    }
    d.deserialize_byte_buf(V)
}

impl Monitor {
    /// Whole state for persistence; restore needs the predictors again.
    pub fn snapshot(&self) -> MonitorSnapshot {
        let counters = self.counters();
        let state = SnapshotRef {
            machines: self.machines.values().collect(),
            counters: &counters,
            unknown_dq: &self.unknown_dq,
        };
        let mut bytes = Vec::new();
        // Writing plain data (string map keys, no custom serialisers that fail) into a
        // Vec cannot fail.
        let _ = ciborium::into_writer(&state, &mut bytes);
        MonitorSnapshot {
            version: SNAPSHOT_VERSION,
            state: bytes,
        }
    }

    /// Rebuild a Monitor from a snapshot. Configured machines take the (possibly
    /// reloaded) configuration; their probes keep their history where the id is still
    /// configured. Unconfigured machines survive if `accept_unconfigured` is on.
    pub fn restore(
        config: MonitorConfig,
        predictors: HashMap<String, Box<dyn Predictor>>,
        snap: MonitorSnapshot,
    ) -> Result<Self, SnapshotError> {
        if snap.version != SNAPSHOT_VERSION {
            return Err(SnapshotError::Version {
                found: snap.version,
            });
        }
        let state: SnapshotState =
            ciborium::from_reader(snap.state.as_slice()).map_err(SnapshotError::State)?;
        let mut mon = Monitor::new(config, predictors);
        for ms in state.machines {
            mon.restore_machine(ms);
        }
        // The machines' counters go back to their states (a machine gone from the
        // Monitor takes its counters with it; a new one starts at zero).
        let mut counters = state.counters;
        for m in mon.machines.values_mut() {
            m.counts = counters
                .machines
                .remove(&m.config.machine)
                .unwrap_or_default();
        }
        counters.machines.clear();
        mon.counters = counters;
        mon.unknown_dq = state.unknown_dq;
        Ok(mon)
    }

    /// Takes one saved machine into a fresh Monitor: a configured machine gets the
    /// current configuration and keeps the history of the probes still configured; an
    /// unconfigured one is kept only while unconfigured machines are accepted.
    fn restore_machine(&mut self, mut ms: MachineState) {
        let id = ms.config.machine.clone();
        if let Some(fresh) = self.machines.get(&id) {
            let cfg = fresh.config.clone();
            let mut probes = Vec::with_capacity(cfg.probes.len());
            for pc in &cfg.probes {
                match ms.probes.iter().position(|p| p.id == pc.id) {
                    Some(i) => probes.push(ms.probes.swap_remove(i)),
                    None => probes.push(ProbeState::new(&pc.id)),
                }
            }
            ms.probes = probes;
            ms.config = cfg;
            ms.unconfigured = false;
            self.machines.insert(ms);
        } else if ms.unconfigured && self.config.accept_unconfigured {
            self.machines.insert(ms);
        }
    }
}
