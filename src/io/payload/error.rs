//! Why a payload was refused: [`DecodeError`], one sentence naming the message, the
//! field and what is wrong, with what was readable of the sample kept for attribution,
//! and its stable category [`DecodeErrorKind`] for counters.

use super::MessageKind;
use crate::io::cdr::CdrError;
use crate::monitor::RejectReason;
use crate::sample::StampNs;

/// Short, stable category of a [`DecodeError`], for counters (the sentence varies).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DecodeErrorKind {
    /// Larger than `MAX_PAYLOAD_BYTES`.
    TooLarge,
    /// Not parseable JSON or CDR, or a field is missing or has the wrong type.
    Malformed,
    /// A number is NaN or infinite where a finite value is required.
    NonFinite,
    /// A number is outside its credible range.
    OutOfRange,
    /// An id is empty, too long or contains characters not allowed in a Zenoh key.
    BadId,
    /// The payload names another machine or probe than its key or topic.
    KeyMismatch,
}

impl DecodeErrorKind {
    /// Snake-case name for counters and JSON (`"out_of_range"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            DecodeErrorKind::TooLarge => "too_large",
            DecodeErrorKind::Malformed => "malformed",
            DecodeErrorKind::NonFinite => "non_finite",
            DecodeErrorKind::OutOfRange => "out_of_range",
            DecodeErrorKind::BadId => "bad_id",
            DecodeErrorKind::KeyMismatch => "key_mismatch",
        }
    }

    /// The Monitor's rejection reason for this category (same key).
    pub fn reject_reason(&self) -> RejectReason {
        match self {
            DecodeErrorKind::TooLarge => RejectReason::TooLarge,
            DecodeErrorKind::Malformed => RejectReason::Malformed,
            DecodeErrorKind::NonFinite => RejectReason::NonFinite,
            DecodeErrorKind::OutOfRange => RejectReason::OutOfRange,
            DecodeErrorKind::BadId => RejectReason::BadId,
            DecodeErrorKind::KeyMismatch => RejectReason::KeyMismatch,
        }
    }
}

/// A payload that could not be turned into a valid sample. Display is one sentence
/// naming the message, the field and what is wrong; what was readable of the sample
/// (stamp, machine, probe/bearing) is kept so the rejection can be attributed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.sentence())]
pub struct DecodeError {
    /// Category, for counters.
    pub kind: DecodeErrorKind,
    /// Message expected.
    pub message: MessageKind,
    /// Field at fault, if one field is.
    pub field: Option<&'static str>,
    /// What is wrong with it (completes the sentence "field ... `<what>`").
    pub what: String,
    /// Sample stamp, if it was readable.
    pub stamp_ns: Option<StampNs>,
    /// Machine id, if it was readable.
    pub machine: Option<String>,
    /// Probe (Vector1X) or bearing (OilState) id, if it was readable.
    pub source_id: Option<String>,
}

impl DecodeError {
    pub(super) fn new(
        kind: DecodeErrorKind,
        message: MessageKind,
        field: Option<&'static str>,
        what: impl Into<String>,
    ) -> Self {
        DecodeError {
            kind,
            message,
            field,
            what: what.into(),
            stamp_ns: None,
            machine: None,
            source_id: None,
        }
    }

    pub(super) fn from_cdr(message: MessageKind, e: CdrError) -> Self {
        DecodeError::new(DecodeErrorKind::Malformed, message, Some(e.field), e.what)
    }

    /// The reason without the context prefix, e.g. "amplitude_um_pp is -3, below 0".
    pub fn reason(&self) -> String {
        match self.field {
            Some(f) => format!("{f} {}", self.what),
            None => self.what.clone(),
        }
    }
}

impl DecodeError {
    /// The one sentence: message kind, machine/probe when known, field, what is wrong.
    fn sentence(&self) -> String {
        let mut s = format!("{} ", self.message.name());
        if let (Some(m), Some(p)) = (&self.machine, &self.source_id) {
            // Escaped: an id refused for a newline or a control character is still
            // named here, and the sentence stays one line.
            s += &format!("of {}/{} ", m.escape_debug(), p.escape_debug());
        }
        match self.field {
            Some(field) => s += &format!("field {field} {}", self.what),
            None => s += &format!("payload {}", self.what),
        }
        s
    }
}
