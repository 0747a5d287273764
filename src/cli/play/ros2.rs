//! `play --ros2`: publishes traces as ROS 2 messages, Vector1X on `/spiral/vector1x`
//! and OilState on `/spiral/oil_state`, over DDS (RustDDS) or the rmw_zenoh wire
//! format, paced by the same loop as over Zenoh (`--rate realtime|max|FACTOR`). Reliable, keep all: a writer waits for the reader's
//! acknowledgements when its window is full, so nothing is lost at `--rate max`, and
//! at the end `play` waits until every sample has been acknowledged.
//!
//! DDS orders each topic, not the two together. So that the daemon sees the trace's
//! order across topics, `play` over DDS waits for the acknowledgement of what it wrote
//! on one topic before it writes on the other (the samples are then in the daemon's
//! reader before the next one is sent; the daemon merges the topics by stamp, see
//! `daemon/ros2/reorder.rs`), and stamps each sample with its write time (the DDS
//! source timestamp, which orders samples of equal stamps as in the trace).

use std::time::Duration;

use ::zenoh::bytes::ZBytes;
use ::zenoh::qos::CongestionControl;

use ros2_client::dds::rustdds::Timestamp;

use super::{PlayArgs, Publisher, wait_until};
use crate::cli::{CliError, CliResult};

use crate::daemon::ros2::dds::{DdsError, DdsNode, RawCdr, RawWriter, wait_for_reader};
use crate::daemon::ros2::msgs::{self, Topic};
use crate::daemon::ros2::rmw_zenoh::{
    Attachment, EntityKind, data_key, domain_tokens, gid_of, liveliness_token,
};
use crate::daemon::ros2::settings::{Ros2Backend, Ros2Settings};
use crate::daemon::ros2::{sample_cdr, settings};
use crate::io::payload::MessageKind;
use crate::sample::Sample;

/// Longest a DDS write waits for room in the writer's history (the reader is slower).
const MAX_BLOCKING: Duration = Duration::from_secs(30);

/// The ROS 2 settings of `play`: domain from `--ros2-domain`, else ROS_DOMAIN_ID, else 0.
fn settings_of(args: &PlayArgs) -> Result<Ros2Settings, CliError> {
    let mut t = toml::Table::new();
    if let Some(ns) = &args.ros2_namespace {
        t.insert("namespace".into(), toml::Value::String(ns.clone()));
    }
    t.insert(
        "node_name".into(),
        toml::Value::String(format!("spiralwatch_play_{}", std::process::id())),
    );
    t.insert("interfaces".into(), args.ros2_interface.clone().into());
    t.insert("zenoh_connect".into(), args.connect.clone().into());
    let raw: settings::RawRos2 = t
        .try_into()
        .map_err(|e| CliError::input(format!("play --ros2: {e}")))?;
    raw.settings(
        "play --ros2",
        &args.ros2.overrides(),
        std::env::var("ROS_DOMAIN_ID").ok().as_deref(),
    )
    .map_err(|e| CliError::input(e.to_string()))
}

/// How long `play` over DDS keeps its writers after the last acknowledgement, so that
/// subscribers take what they received before the writers leave (see the end of `run`).
const DDS_LINGER: Duration = Duration::from_secs(2);

/// The two input topics' publishers of one backend (one value per `play`: the size
/// difference of the variants does not matter).
#[allow(clippy::large_enum_variant)]
enum Writers {
    Dds {
        _node: DdsNode,
        w: [RawWriter; 2],
        /// The topic written last (its samples are acknowledged before the other's).
        last: Option<usize>,
    },
    Zenoh {
        session: ::zenoh::Session,
        publishers: [::zenoh::pubsub::Publisher<'static>; 2],
        gids: [[u8; 16]; 2],
        seq: [i64; 2],
        _tokens: Vec<::zenoh::liveliness::LivelinessToken>,
        domain: u16,
    },
}

fn index(kind: MessageKind) -> usize {
    match kind {
        MessageKind::Vector1X => 0,
        MessageKind::OilState => 1,
    }
}

const TOPICS: [Topic; 2] = [msgs::TOPIC_VECTOR1X, msgs::TOPIC_OIL_STATE];

impl Writers {
    async fn open(s: &Ros2Settings) -> Result<Writers, CliError> {
        match s.backend {
            Ros2Backend::Dds => {
                let fail = |e: DdsError| CliError::failure(e.to_string());
                let node = DdsNode::new(s.domain_id, &s.namespace, &s.node_name, &s.interfaces)
                    .map_err(fail)?;
                let w = [
                    node.writer(&TOPICS[0], None, MAX_BLOCKING).map_err(fail)?,
                    node.writer(&TOPICS[1], None, MAX_BLOCKING).map_err(fail)?,
                ];
                Ok(Writers::Dds {
                    _node: node,
                    w,
                    last: None,
                })
            }
            Ros2Backend::Zenoh => {
                let session = crate::daemon::ros2::rmw_zenoh::open_session(
                    s,
                    crate::io::payload::MAX_PAYLOAD_BYTES,
                )
                .await
                .map_err(|e| CliError::failure(e.to_string()))?;
                let zid = session.zid().to_string();
                let mut tokens = Vec::new();
                let mut gids = [[0u8; 16]; 2];
                let node_t = liveliness_token(s, &zid, 0, EntityKind::Node, None);
                tokens.push(declare_token(&session, node_t).await?);
                let mut pubs = Vec::new();
                for (i, t) in TOPICS.iter().enumerate() {
                    let tok = liveliness_token(
                        s,
                        &zid,
                        1 + i as u32,
                        EntityKind::Publisher,
                        Some((t, 1000)),
                    );
                    gids[i] = gid_of(&tok);
                    tokens.push(declare_token(&session, tok).await?);
                    let key = data_key(s.domain_id, &s.namespace, t);
                    pubs.push(
                        session
                            .declare_publisher(key.clone())
                            .congestion_control(CongestionControl::Block)
                            .await
                            .map_err(|e| {
                                CliError::failure(format!(
                                    "cannot declare a publisher on {key}: {e}."
                                ))
                            })?,
                    );
                }
                let publishers: [_; 2] = pubs
                    .try_into()
                    .map_err(|_| CliError::failure("publishers"))?;
                Ok(Writers::Zenoh {
                    session,
                    publishers,
                    gids,
                    seq: [0, 0],
                    _tokens: tokens,
                    domain: s.domain_id,
                })
            }
        }
    }

    /// Waits up to `wait_s` for a subscriber of `kind`'s topic.
    async fn wait(&self, kind: MessageKind, wait_s: f64) -> bool {
        match self {
            Writers::Dds { w, .. } => {
                wait_for_reader(&w[index(kind)], Duration::from_secs_f64(wait_s)).await
            }
            Writers::Zenoh { publishers, .. } => {
                let matching = || async {
                    publishers[index(kind)]
                        .matching_status()
                        .await
                        .map(|m| m.matching())
                        .unwrap_or(false)
                };
                wait_until(wait_s, Duration::from_millis(20), matching).await
            }
        }
    }

    async fn publish(&mut self, s: &Sample) -> Result<(), String> {
        let i = index(kind_of(s));
        let cdr = sample_cdr(s);
        match self {
            Writers::Dds { w, last, .. } => {
                if let Some(j) = *last
                    && j != i
                {
                    acknowledged(&w[j], j, "its samples").await?;
                }
                *last = Some(i);
                w[i].async_write(RawCdr(cdr), Some(Timestamp::now()))
                    .await
                    .map_err(|e| format!("DDS write on {}: {e}", TOPICS[i].name))
            }
            Writers::Zenoh {
                publishers,
                gids,
                seq,
                ..
            } => {
                seq[i] += 1;
                let att = Attachment {
                    sequence_number: seq[i],
                    source_timestamp_ns: s.stamp_ns(),
                    gid: gids[i],
                };
                publishers[i]
                    .put(cdr)
                    .attachment(ZBytes::from(att.encode().to_vec()))
                    .await
                    .map_err(|e| format!("zenoh put on {}: {e}", publishers[i].key_expr()))
            }
        }
    }

    /// Waits until what was published has reached the subscribers.
    async fn flush(&self) -> Result<(), String> {
        match self {
            Writers::Dds { w, .. } => {
                for (i, w) in w.iter().enumerate() {
                    acknowledged(w, i, "every sample").await?;
                }
                Ok(())
            }
            Writers::Zenoh {
                session, domain, ..
            } => {
                // A liveliness query round trip on the same link: once it returns,
                // every put before it has left this process.
                if let Ok(replies) = session
                    .liveliness()
                    .get(domain_tokens(*domain))
                    .timeout(Duration::from_secs(5))
                    .await
                {
                    while replies.recv_async().await.is_ok() {}
                }
                Ok(())
            }
        }
    }
}

/// Waits until the subscribers of topic `i` have acknowledged what `w` wrote; Err names
/// the topic and `what` was not acknowledged.
async fn acknowledged(w: &RawWriter, i: usize, what: &str) -> Result<(), String> {
    match w.async_wait_for_acknowledgments().await {
        Ok(true) => Ok(()),
        Ok(false) => Err(format!(
            "the subscribers of {} did not acknowledge {what}",
            TOPICS[i].name
        )),
        Err(e) => Err(format!("waiting for acknowledgements: {e}")),
    }
}

/// Declares the liveliness token `key` (the ROS graph entry of the node or a publisher).
async fn declare_token(
    session: &::zenoh::Session,
    key: String,
) -> Result<::zenoh::liveliness::LivelinessToken, CliError> {
    session
        .liveliness()
        .declare_token(key)
        .await
        .map_err(|e| CliError::failure(format!("liveliness token: {e}.")))
}

/// `play --ros2`: the two topics' writers of the chosen backend.
pub(super) struct Ros2Publisher {
    settings: Ros2Settings,
    w: Writers,
    /// Whether the first subscriber of each topic has been waited for.
    waited: [bool; 2],
}

impl Ros2Publisher {
    /// Joins the ROS 2 domain of `args` with writers on both input topics.
    pub(super) async fn open(args: &PlayArgs) -> Result<Self, CliError> {
        let settings = settings_of(args)?;
        let w = Writers::open(&settings).await?;
        Ok(Ros2Publisher {
            settings,
            w,
            waited: [false; 2],
        })
    }
}

impl Publisher for Ros2Publisher {
    async fn prepare(&mut self, s: &Sample, wait_s: f64) -> CliResult {
        let kind = kind_of(s);
        if self.waited[index(kind)] {
            return Ok(());
        }
        self.waited[index(kind)] = true;
        if self.w.wait(kind, wait_s).await {
            return Ok(());
        }
        let st = &self.settings;
        Err(CliError::failure(format!(
            "no subscriber of {} on ROS 2 domain {} ({}) within {} s: is a daemon running with --ros2 on that domain?",
            TOPICS[index(kind)].qualified(&st.namespace),
            st.domain_id,
            st.backend.as_str(),
            wait_s
        )))
    }

    async fn publish(&mut self, s: &Sample) -> CliResult {
        self.w.publish(s).await.map_err(CliError::failure)
    }

    async fn flush(&mut self) -> CliResult {
        self.w.flush().await.map_err(CliError::failure)
    }

    fn describe(&self) -> Option<(&'static str, serde_json::Value, String, String)> {
        let st = &self.settings;
        Some((
            "ros2",
            serde_json::json!({"backend": st.backend.as_str(), "domain": st.domain_id}),
            " as ROS 2 messages".into(),
            format!("{} on domain {}; ", st.backend.as_str(), st.domain_id),
        ))
    }

    async fn close(self) {
        // DDS: the participant leaves when `w` drops, after every sample was
        // acknowledged and after DDS_LINGER: a RustDDS reader acknowledges a sample when
        // it receives it, not when its application takes it, and hides the samples of a
        // writer that has left, so a subscriber still busy taking the last burst would
        // lose its tail.
        if matches!(self.w, Writers::Dds { .. }) {
            tokio::time::sleep(DDS_LINGER).await;
        }
        drop(self.w);
    }
}

fn kind_of(s: &Sample) -> MessageKind {
    match s {
        Sample::Vector(_) => MessageKind::Vector1X,
        Sample::Oil(_) => MessageKind::OilState,
    }
}
