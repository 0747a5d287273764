//! Plain CDR (OMG XCDR1 and XCDR2 "plain" forms) as ROS 2 carries it: a 4-byte
//! encapsulation header, then the fields of a *final* struct, each aligned to its size
//! relative to the end of the header (XCDR2: at most 4).
//!
//! Hand-written rather than through serde because the messages are small and fixed, the
//! decoder must name the field that is wrong, and this sits on the replay hot path.

/// Encapsulation kinds we read (the first two bytes of the header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Scheme {
    /// `00 00` CDR big endian, `00 01` CDR little endian (XCDR1, the ROS 2 default).
    Cdr1 { little_endian: bool },
    /// `00 06` / `00 07` PLAIN_CDR2 big / little endian (8-byte values aligned to 4).
    Cdr2 { little_endian: bool },
}

/// Why a CDR buffer could not be read: the message field being read and what is wrong
/// with it (completes "field `<field>` ...").
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("field {field} {what}")]
pub struct CdrError {
    /// The field being read (e.g. `stamp.sec`).
    pub field: &'static str,
    /// What is wrong.
    pub what: String,
}

fn err(field: &'static str, what: impl Into<String>) -> CdrError {
    CdrError {
        field,
        what: what.into(),
    }
}

/// Reads the fields of one message after its encapsulation header.
pub(crate) struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little_endian: bool,
    max_align: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and positions the reader on the first field.
    pub fn new(bytes: &'a [u8]) -> Result<Self, CdrError> {
        if bytes.len() < 4 {
            return Err(err(
                "encapsulation header",
                format!(
                    "is missing (payload has {} bytes, the header alone needs 4)",
                    bytes.len()
                ),
            ));
        }
        let scheme = match (bytes[0], bytes[1]) {
            (0, 0) => Scheme::Cdr1 {
                little_endian: false,
            },
            (0, 1) => Scheme::Cdr1 {
                little_endian: true,
            },
            (0, 6) => Scheme::Cdr2 {
                little_endian: false,
            },
            (0, 7) => Scheme::Cdr2 {
                little_endian: true,
            },
            (a, b) => {
                return Err(err(
                    "encapsulation header",
                    format!(
                        "is {a:02x} {b:02x}, not plain CDR (00 00/00 01) or plain CDR2 (00 06/00 07)"
                    ),
                ));
            }
        };
        let (little_endian, max_align) = match scheme {
            Scheme::Cdr1 { little_endian } => (little_endian, 8),
            Scheme::Cdr2 { little_endian } => (little_endian, 4),
        };
        Ok(CdrReader {
            body: &bytes[4..],
            pos: 0,
            little_endian,
            max_align,
        })
    }

    fn take(&mut self, field: &'static str, size: usize) -> Result<&'a [u8], CdrError> {
        let a = size.min(self.max_align);
        let start = (self.pos + a - 1) & !(a - 1);
        let end = start
            .checked_add(size)
            .ok_or_else(|| err(field, "overflows"))?;
        if end > self.body.len() {
            return Err(err(
                field,
                format!(
                    "is cut off (message ends at byte {} of the body, the field needs {} more)",
                    self.body.len(),
                    end - self.body.len().min(end)
                ),
            ));
        }
        self.pos = end;
        Ok(&self.body[start..end])
    }

    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(field, 4)?.try_into().expect("4 bytes");
        Ok(if self.little_endian {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1)?[0])
    }

    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(field)? as i32)
    }

    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let b: [u8; 8] = self.take(field, 8)?.try_into().expect("8 bytes");
        Ok(if self.little_endian {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A CDR string: u32 length including the terminating NUL, the bytes, the NUL.
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let len = self.u32(field)? as usize;
        if len == 0 {
            // Some writers encode the empty string with length 0 and no NUL.
            return Ok("");
        }
        if len > self.body.len() - self.pos {
            return Err(err(
                field,
                format!(
                    "claims {len} bytes but only {} remain in the message",
                    self.body.len() - self.pos
                ),
            ));
        }
        let bytes = &self.body[self.pos..self.pos + len];
        self.pos += len;
        let (text, nul) = bytes.split_at(len - 1);
        if nul != [0] {
            return Err(err(field, "is not NUL-terminated"));
        }
        std::str::from_utf8(text).map_err(|_| err(field, "is not valid UTF-8"))
    }
}

/// Writes one message as CDR little endian (XCDR1), header `00 01 00 00`.
pub(crate) struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    pub fn new(capacity: usize) -> Self {
        let mut buf = Vec::with_capacity(capacity + 4);
        buf.extend_from_slice(&[0, 1, 0, 0]);
        CdrWriter { buf }
    }

    fn align(&mut self, a: usize) {
        let pos = self.buf.len() - 4;
        let pad = (a - pos % a) % a;
        self.buf.extend(std::iter::repeat_n(0u8, pad));
    }

    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }

    pub fn bool(&mut self, v: bool) {
        self.buf.push(v as u8);
    }

    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}
