//! Writing a trace: one encoding, channels created as samples arrive, deterministic.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::io::key::{self, Leaf, MachineKey};
use crate::io::payload::{self, Encoding, MessageKind};
use crate::io::schema;
use crate::io::warning;
use crate::monitor::event::Event;
use crate::sample::{Sample, StampNs};

use super::source::source_id;
use super::*;

/// Writes a trace in one encoding: ROS 2 (`ros2` profile, CDR, `ros2msg` schemas, topics
/// `/spiral/vector1x`, `/spiral/oil_state`, `/spiral/warnings`) or JSON (Zenoh keys,
/// `jsonschema`). Log and publish time of each message are the sample's stamp. The
/// output is a deterministic function of the calls (no wall clock, one thread).
pub struct TraceWriter {
    pub(super) path: PathBuf,
    pub(super) enc: Encoding,
    pub(super) w: mcap::Writer<BufWriter<File>>,
    pub(super) schemas: HashMap<&'static str, u16>,
    pub(super) channels: HashMap<String, u16>,
    pub(super) sequence: u32,
}

/// rosbag2's default QoS, so `ros2 bag play` replays our traces without complaint.
const OFFERED_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

impl TraceWriter {
    /// Creates (truncates) the file, with 1 MiB chunks.
    pub fn create(path: &Path, enc: Encoding) -> Result<Self, TraceError> {
        Self::with_chunk_size(path, enc, 1 << 20)
    }

    /// Creates the file with chunks of about `chunk_bytes` uncompressed bytes. Smaller
    /// chunks lose less when a recorder is killed (only the unfinished chunk's CRC
    /// cannot be checked) and are skipped in smaller pieces when damaged.
    pub fn with_chunk_size(
        path: &Path,
        enc: Encoding,
        chunk_bytes: u64,
    ) -> Result<Self, TraceError> {
        let file = File::create(path).map_err(|e| TraceError {
            path: path.to_path_buf(),
            what: format!("cannot be created: {e}"),
            bad_input: true,
        })?;
        let opts = mcap::WriteOptions::new()
            .profile(match enc {
                Encoding::Cdr => "ros2",
                Encoding::Json => "",
            })
            .library(concat!("spiralwatch/", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(chunk_bytes.max(1)));
        let w = opts.create(BufWriter::new(file)).map_err(|e| TraceError {
            path: path.to_path_buf(),
            what: format!("cannot be written: {e}"),
            bad_input: false,
        })?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            enc,
            w,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
        })
    }

    pub(super) fn fail(&self, e: impl fmt::Display) -> TraceError {
        TraceError {
            path: self.path.clone(),
            what: format!("cannot be written: {e}"),
            bad_input: false,
        }
    }

    pub(super) fn channel(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        schema_encoding: &str,
        schema_text: impl FnOnce() -> String,
    ) -> Result<u16, TraceError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(schema_name) {
            _ if schema_name.is_empty() => 0,
            Some(&id) => id,
            None => {
                let id = self
                    .w
                    .add_schema(schema_name, schema_encoding, schema_text().as_bytes())
                    .map_err(|e| self.fail(e))?;
                self.schemas.insert(schema_name, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        if self.enc == Encoding::Cdr {
            meta.insert("offered_qos_profiles".to_string(), OFFERED_QOS.to_string());
        }
        let id = self
            .w
            .add_channel(schema_id, topic, self.enc.mcap_name(), &meta)
            .map_err(|e| self.fail(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    pub(super) fn log_time(&self, stamp_ns: StampNs) -> Result<u64, TraceError> {
        if stamp_ns < 0 || (self.enc == Encoding::Cdr && !payload::stamp_fits_ros_time(stamp_ns)) {
            return Err(TraceError {
                path: self.path.clone(),
                what: format!(
                    "cannot store stamp {stamp_ns} ns: traces need stamps from 1970 to 2038"
                ),
                bad_input: true,
            });
        }
        Ok(stamp_ns as u64)
    }

    pub(super) fn put(
        &mut self,
        channel_id: u16,
        log_time: u64,
        data: &[u8],
    ) -> Result<(), TraceError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| self.fail(e))
    }

    /// Appends one sample (values are written as given, even invalid ones, so that
    /// dirty-data traces can be made; the reader validates).
    pub fn write(&mut self, s: &Sample) -> Result<(), TraceError> {
        let log_time = self.log_time(s.stamp_ns())?;
        let kind = match s {
            Sample::Vector(_) => MessageKind::Vector1X,
            Sample::Oil(_) => MessageKind::OilState,
        };
        let bytes = payload::encode(s, self.enc);
        let id = self.input_channel(kind, s.machine(), source_id(s))?;
        self.put(id, log_time, &bytes)
    }

    pub(super) fn input_channel(
        &mut self,
        kind: MessageKind,
        machine: &str,
        id: &str,
    ) -> Result<u16, TraceError> {
        match self.enc {
            Encoding::Cdr => self.channel(
                schema::ros2_topic(kind),
                schema::ros2_type(kind),
                "ros2msg",
                || schema::ros2msg_schema(kind),
            ),
            Encoding::Json => {
                let topic = MachineKey::new(key::DEFAULT_PREFIX, machine, Leaf::input(kind, id))
                    .to_string();
                let name = match kind {
                    MessageKind::Vector1X => "spiral_msgs/Vector1X",
                    MessageKind::OilState => "spiral_msgs/OilState",
                };
                self.channel(&topic, name, "jsonschema", || schema::json_schema(kind))
            }
        }
    }

    /// Appends an arbitrary payload on the input channel of `kind` for `machine`/`id`
    /// (tests and dirty-data traces: malformed JSON or CDR as a faulty publisher sends).
    pub fn write_raw(
        &mut self,
        kind: MessageKind,
        machine: &str,
        id: &str,
        log_time_ns: StampNs,
        payload: &[u8],
    ) -> Result<(), TraceError> {
        let log_time = self.log_time(log_time_ns)?;
        let ch = self.input_channel(kind, machine, id)?;
        self.put(ch, log_time, payload)
    }

    /// Appends one monitor event (the daemon's recorder): `/spiral/warnings`
    /// (`spiral_msgs/msg/SpiralWarning`) in CDR traces, `spiral/<machine>/warning` in JSON.
    pub fn write_event(&mut self, e: &Event) -> Result<(), TraceError> {
        let log_time = self.log_time(e.stamp_ns)?;
        let ch = match self.enc {
            Encoding::Cdr => self.channel(
                schema::TOPIC_WARNINGS,
                "spiral_msgs/msg/SpiralWarning",
                "ros2msg",
                schema::warning_schema,
            )?,
            Encoding::Json => {
                let topic =
                    MachineKey::new(key::DEFAULT_PREFIX, &e.machine, Leaf::Warning).to_string();
                self.channel(&topic, "", "", String::new)?
            }
        };
        let bytes = warning::encode_event(e, self.enc);
        self.put(ch, log_time, &bytes)
    }

    /// Writes the summary and footer and flushes. A trace not finished is still readable
    /// up to its last complete chunk (see the module docs).
    pub fn finish(mut self) -> Result<(), TraceError> {
        self.w.finish().map_err(|e| self.fail(e))?;
        let path = self.path.clone();
        let buf = self.w.into_inner();
        buf.into_inner()
            .map_err(|e| TraceError {
                path: path.clone(),
                what: format!("cannot be written: {}", e.error()),
                bad_input: false,
            })?
            .sync_all()
            .map_err(|e| TraceError {
                path,
                what: format!("cannot be written: {e}"),
                bad_input: false,
            })
    }
}
