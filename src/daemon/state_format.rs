//! The byte layout of the state file (format version 3), kept apart from the IO so that
//! it can be fuzzed: a fixed header, then the body.
//!
//! | bytes | field |
//! |---|---|
//! | 0..8 | magic `SPWSTATE` |
//! | 8..12 | format version, u32 little endian ([`VERSION`]) |
//! | 12..20 | body length, u64 LE (at most [`MAX_STATE_BYTES`] minus the header) |
//! | 20..24 | CRC-32 of the body (ISO-HDLC, as zlib), u32 LE |
//! | 24.. | body: CBOR of the write time, the journal mark and the Monitor snapshot |
//!
//! Any flipped bit is caught: in the magic (not a state file), the version (another
//! version), the length (the file is not as long as it says) or the CRC and the body
//! (checksum mismatch). Files of versions 1 and 2 (plain CBOR, no header) are named by
//! their version.

use serde::{Deserialize, Serialize};

use super::journal::JournalMark;
use crate::monitor::MonitorSnapshot;

/// The first 8 bytes of a state file.
pub const MAGIC: [u8; 8] = *b"SPWSTATE";

/// Format version of the state file; bumped when the layout changes incompatibly.
/// Version 3: a header with the body's length and CRC-32, and the journal mark.
/// Version 2: plain CBOR of the Monitor's state structs. Version 1: a JSON tree.
pub const VERSION: u32 = 3;

/// Bytes of the header.
pub const HEADER_BYTES: usize = 24;

/// Largest state file this build writes or reads, bytes (256 MiB): checked from the
/// file's metadata before it is read, so a huge or sparse file is refused without being
/// read. The Monitor's state is bounded per probe (about 1 KB per probe-hour of
/// history): this is two orders of magnitude above a large site.
pub const MAX_STATE_BYTES: u64 = 256 << 20;

/// The body of a state file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// Wall-clock time of the write, ns since the Unix epoch.
    pub written_unix_ns: i64,
    /// The journal segments that hold what came after this snapshot (None: written
    /// without a journal).
    pub journal: Option<JournalMark>,
    /// The Monitor's state.
    pub monitor: MonitorSnapshot,
}

/// Why bytes are not a state file of this build: one clause (the caller names the file).
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// Not a spiralwatch state file at all.
    #[error("it is not a spiralwatch state file (no {:?} header)", std::str::from_utf8(&MAGIC).unwrap_or("?"))]
    NoHeader,
    /// Another format version (an older or newer build wrote it).
    #[error("it has format version {0}, this build reads {VERSION}")]
    Version(u32),
    /// The body is not as long as the header says.
    #[error(
        "it is {got} bytes where its header says {expected} (the file is truncated or damaged)"
    )]
    Length {
        /// Bytes the header promises (header included).
        expected: u64,
        /// Bytes there are.
        got: u64,
    },
    /// The header states a body beyond [`MAX_STATE_BYTES`].
    #[error("its header states {0} bytes, more than the limit of {MAX_STATE_BYTES}")]
    TooLarge(u64),
    /// The body's CRC-32 is not the stored one.
    #[error(
        "its checksum does not match (stored {stored:#010x}, computed {computed:#010x}): the file is damaged"
    )]
    Checksum {
        /// The CRC in the header.
        stored: u32,
        /// The CRC of the body.
        computed: u32,
    },
    /// The body passes its checksum but does not decode (a build's bug, or a forgery).
    #[error("its body does not decode: {0}")]
    Body(#[source] ciborium::de::Error<std::io::Error>),
}

/// The version field of a headerless (version 1 or 2) file.
#[derive(Deserialize)]
struct VersionOnly {
    version: u32,
}

/// The bytes of a state file holding `body`. Err: the body cannot be serialised, or it
/// would be larger than [`MAX_STATE_BYTES`] (its length in bytes).
pub fn encode(body: &Body) -> Result<Vec<u8>, EncodeError> {
    let mut cbor = Vec::new();
    ciborium::into_writer(body, &mut cbor).map_err(EncodeError::Cbor)?;
    let total = (HEADER_BYTES + cbor.len()) as u64;
    if total > MAX_STATE_BYTES {
        return Err(EncodeError::TooLarge(total));
    }
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(cbor.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&cbor).to_le_bytes());
    out.extend_from_slice(&cbor);
    Ok(out)
}

/// Why a state cannot be encoded.
#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    /// CBOR serialisation failed.
    #[error("cannot serialise the monitor state: {0}")]
    Cbor(#[source] ciborium::ser::Error<std::io::Error>),
    /// The file would be over the limit.
    #[error("the monitor state takes {0} bytes, more than the limit of {MAX_STATE_BYTES}")]
    TooLarge(u64),
}

/// Decodes the bytes of a state file. Never panics, whatever the bytes.
pub fn decode(bytes: &[u8]) -> Result<Body, FormatError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        // A headerless file of an older build says its version in CBOR.
        return match ciborium::from_reader::<VersionOnly, _>(bytes) {
            Ok(v) => Err(FormatError::Version(v.version)),
            Err(_) => Err(FormatError::NoHeader),
        };
    }
    let got = bytes.len() as u64;
    if bytes.len() < HEADER_BYTES {
        return Err(FormatError::Length {
            expected: HEADER_BYTES as u64,
            got,
        });
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap_or_default());
    let version = u32_at(8);
    if version != VERSION {
        return Err(FormatError::Version(version));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap_or_default());
    if len > MAX_STATE_BYTES {
        return Err(FormatError::TooLarge(len));
    }
    let expected = HEADER_BYTES as u64 + len;
    if got != expected {
        return Err(FormatError::Length { expected, got });
    }
    let body = &bytes[HEADER_BYTES..];
    let stored = u32_at(20);
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(FormatError::Checksum { stored, computed });
    }
    ciborium::from_reader(body).map_err(FormatError::Body)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> Body {
        Body {
            written_unix_ns: 1_765_584_000_000_000_000,
            journal: Some(JournalMark { id: 42, seq: 3 }),
            monitor: MonitorSnapshot {
                version: crate::monitor::snapshot::SNAPSHOT_VERSION,
                state: (0..200u32).map(|i| (i * 7) as u8).collect(),
            },
        }
    }

    #[test]
    fn a_state_file_decodes_back() {
        let b = body();
        assert_eq!(decode(&encode(&b).unwrap()).unwrap(), b);
    }

    /// Every single-bit flip anywhere in the file is refused (14 of 40 flipped files
    /// used to be accepted as valid, without a checksum).
    #[test]
    fn every_flipped_bit_is_refused() {
        let bytes = encode(&body()).unwrap();
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut b = bytes.clone();
                b[i] ^= 1 << bit;
                assert!(decode(&b).is_err(), "byte {i} bit {bit} accepted");
            }
        }
        let mut b = bytes.clone();
        b[HEADER_BYTES + 5] ^= 4;
        let e = decode(&b).unwrap_err().to_string();
        assert!(e.starts_with("its checksum does not match"), "{e}");
    }

    #[test]
    fn truncated_extended_and_foreign_files_are_named() {
        let bytes = encode(&body()).unwrap();
        let e = decode(&bytes[..bytes.len() - 1]).unwrap_err();
        assert!(matches!(e, FormatError::Length { .. }), "{e}");
        let mut long = bytes.clone();
        long.push(0);
        assert!(matches!(decode(&long), Err(FormatError::Length { .. })));
        assert!(matches!(
            decode(b"not cbor at all"),
            Err(FormatError::NoHeader)
        ));
        assert!(matches!(decode(b""), Err(FormatError::NoHeader)));
        let mut huge = bytes[..HEADER_BYTES].to_vec();
        huge[12..20].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(matches!(decode(&huge), Err(FormatError::TooLarge(_))));
    }
}
