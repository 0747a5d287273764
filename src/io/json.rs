//! A small exact reader for the flat JSON messages (Vector1X, OilState, `stamp_ns` form).
//!
//! Why not serde_json: without its `float_roundtrip` feature (which we cannot turn on
//! without rebuilding every crate that shares serde_json, zenoh included) it may round
//! the last bit of a float, and then the same trace in JSON and CDR would give different
//! events. Here numbers are parsed with the standard library's correctly rounded
//! `f64::from_str`, so a value printed by serde_json (shortest round-trip form) comes back
//! bit for bit. Unknown fields (any JSON value) are skipped, as INTERFACES.md lets
//! producers add fields.

/// Deepest nesting skipped inside unknown fields (guards the scanner against hostile
/// input; the scanner is iterative, so this is about time, not the stack).
const MAX_DEPTH: usize = 64;

/// A top-level value of a message object, as found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Value<'a> {
    /// A number, as written (validated against the JSON grammar).
    Number(&'a str),
    /// A string, raw between the quotes (escapes not yet decoded).
    Str { raw: &'a str, escaped: bool },
    /// `null`.
    Null,
    /// `true`, `false`, an object or an array (not used by our messages).
    Other(&'static str),
}

/// What is wrong, completing the sentence "payload ..." or "field X ...".
pub(crate) type JsonError = String;

pub(crate) struct Scanner<'a> {
    s: &'a str,
    b: &'a [u8],
    i: usize,
}

impl<'a> Scanner<'a> {
    pub fn new(bytes: &'a [u8]) -> Result<Self, JsonError> {
        let s = std::str::from_utf8(bytes).map_err(|e| {
            format!(
                "is not valid UTF-8 (byte {} is not part of a character)",
                e.valid_up_to()
            )
        })?;
        Ok(Scanner {
            s,
            b: s.as_bytes(),
            i: 0,
        })
    }

    fn ws(&mut self) {
        while self.i < self.b.len() && matches!(self.b[self.i], b' ' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn expected(&self, what: &str) -> JsonError {
        match self.b.get(self.i) {
            Some(&c) => format!(
                "is not valid JSON: expected {what} at byte {}, found {:?}",
                self.i, c as char
            ),
            None => format!(
                "is not valid JSON: expected {what} at byte {}, found the end",
                self.i
            ),
        }
    }

    /// Peeks the first significant byte.
    pub fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.b.get(self.i).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        self.ws();
        if self.b.get(self.i) == Some(&c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    /// After the last value: only whitespace may follow.
    pub fn end(&mut self) -> Result<(), JsonError> {
        self.ws();
        if self.i == self.b.len() {
            Ok(())
        } else {
            Err(self.expected("the end of the payload"))
        }
    }

    /// Enters a batch: `[`. Then call [`Self::next_element`] before each object.
    pub fn open_array(&mut self) -> Result<(), JsonError> {
        if self.eat(b'[') {
            Ok(())
        } else {
            Err(self.expected("'['"))
        }
    }

    /// True if another element follows (consumes the separating comma), false at `]`.
    pub fn next_element(&mut self, first: bool) -> Result<bool, JsonError> {
        if self.eat(b']') {
            return Ok(false);
        }
        if !first && !self.eat(b',') {
            return Err(self.expected("',' or ']'"));
        }
        Ok(true)
    }

    /// Reads one object, calling `field(key, value)` for each member.
    pub fn object(
        &mut self,
        mut field: impl FnMut(&str, Value<'a>) -> Result<(), JsonError>,
    ) -> Result<(), JsonError> {
        if !self.eat(b'{') {
            return Err(self.expected("'{' (a message object)"));
        }
        if self.eat(b'}') {
            return Ok(());
        }
        loop {
            self.ws();
            let (raw, escaped) = self.string()?;
            // Keys are compared, not kept: only an escaped one needs a copy.
            let key: std::borrow::Cow<'_, str> = if escaped {
                std::borrow::Cow::Owned(unescape(raw)?)
            } else {
                std::borrow::Cow::Borrowed(raw)
            };
            if !self.eat(b':') {
                return Err(self.expected("':'"));
            }
            let v = self.value()?;
            field(&key, v)?;
            if self.eat(b'}') {
                return Ok(());
            }
            if !self.eat(b',') {
                return Err(self.expected("',' or '}'"));
            }
        }
    }

    /// A string at the cursor: returns the raw text between the quotes.
    fn string(&mut self) -> Result<(&'a str, bool), JsonError> {
        if self.b.get(self.i) != Some(&b'"') {
            return Err(self.expected("a string"));
        }
        let start = self.i + 1;
        let mut j = start;
        let mut escaped = false;
        while j < self.b.len() {
            match self.b[j] {
                b'"' => {
                    self.i = j + 1;
                    return Ok((&self.s[start..j], escaped));
                }
                b'\\' => {
                    escaped = true;
                    j += 2;
                }
                c if c < 0x20 => {
                    self.i = j;
                    return Err(self.expected("no control character inside a string"));
                }
                _ => j += 1,
            }
        }
        self.i = self.b.len();
        Err(self.expected("the closing '\"' of a string"))
    }

    fn number(&mut self) -> Result<&'a str, JsonError> {
        let start = self.i;
        let b = self.b;
        let mut j = self.i;
        let digits = |j: &mut usize| {
            let s = *j;
            while *j < b.len() && b[*j].is_ascii_digit() {
                *j += 1;
            }
            *j > s
        };
        if b.get(j) == Some(&b'-') {
            j += 1;
        }
        if b.get(j) == Some(&b'0') {
            j += 1;
        } else if !digits(&mut j) {
            self.i = j;
            return Err(self.expected("a digit"));
        }
        if b.get(j) == Some(&b'.') {
            j += 1;
            if !digits(&mut j) {
                self.i = j;
                return Err(self.expected("a digit after '.'"));
            }
        }
        if matches!(b.get(j), Some(b'e' | b'E')) {
            j += 1;
            if matches!(b.get(j), Some(b'+' | b'-')) {
                j += 1;
            }
            if !digits(&mut j) {
                self.i = j;
                return Err(self.expected("a digit in the exponent"));
            }
        }
        self.i = j;
        Ok(&self.s[start..j])
    }

    fn literal(&mut self, word: &'static str) -> Result<(), JsonError> {
        if self.s[self.i..].starts_with(word) {
            self.i += word.len();
            Ok(())
        } else {
            Err(self.expected("a JSON value"))
        }
    }

    fn value(&mut self) -> Result<Value<'a>, JsonError> {
        self.ws();
        match self.b.get(self.i) {
            Some(b'"') => {
                let (raw, escaped) = self.string()?;
                Ok(Value::Str { raw, escaped })
            }
            Some(b'-' | b'0'..=b'9') => Ok(Value::Number(self.number()?)),
            Some(b'n') => self.literal("null").map(|_| Value::Null),
            Some(b't') => self.literal("true").map(|_| Value::Other("a boolean")),
            Some(b'f') => self.literal("false").map(|_| Value::Other("a boolean")),
            Some(b'{' | b'[') => {
                let kind = if self.b[self.i] == b'{' {
                    "an object"
                } else {
                    "an array"
                };
                self.skip_nested()?;
                Ok(Value::Other(kind))
            }
            _ => Err(self.expected("a JSON value")),
        }
    }

    /// Skips an object or array (iteratively; depth bounded).
    fn skip_nested(&mut self) -> Result<(), JsonError> {
        let mut stack: Vec<u8> = Vec::new();
        loop {
            self.ws();
            match self.b.get(self.i) {
                Some(&c @ (b'{' | b'[')) => {
                    if stack.len() >= MAX_DEPTH {
                        return Err(format!(
                            "is nested deeper than {MAX_DEPTH} levels at byte {}",
                            self.i
                        ));
                    }
                    stack.push(if c == b'{' { b'}' } else { b']' });
                    self.i += 1;
                }
                Some(&c @ (b'}' | b']')) => {
                    if stack.pop() != Some(c) {
                        return Err(self.expected("a matching bracket"));
                    }
                    self.i += 1;
                    if stack.is_empty() {
                        return Ok(());
                    }
                }
                Some(b',' | b':') => self.i += 1,
                Some(b'"') => {
                    self.string()?;
                }
                Some(_) => {
                    self.value()?;
                }
                None => return Err(self.expected("the end of an object or array")),
            }
        }
    }
}

/// Decodes the escapes of a raw JSON string.
pub(crate) fn unescape(raw: &str) -> Result<String, JsonError> {
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        let e = chars.next().ok_or("has a string ending in a backslash")?;
        out.push(match e {
            '"' => '"',
            '\\' => '\\',
            '/' => '/',
            'b' => '\u{8}',
            'f' => '\u{c}',
            'n' => '\n',
            'r' => '\r',
            't' => '\t',
            'u' => {
                let hex = |chars: &mut std::str::Chars| -> Result<u32, JsonError> {
                    let h: String = chars.by_ref().take(4).collect();
                    if h.len() != 4 {
                        return Err("has a short \\u escape".into());
                    }
                    u32::from_str_radix(&h, 16).map_err(|_| format!("has a bad \\u escape {h:?}"))
                };
                let hi = hex(&mut chars)?;
                let code = if (0xD800..0xDC00).contains(&hi) {
                    if chars.next() != Some('\\') || chars.next() != Some('u') {
                        return Err("has an unpaired surrogate escape".into());
                    }
                    let lo = hex(&mut chars)?;
                    if !(0xDC00..0xE000).contains(&lo) {
                        return Err("has an unpaired surrogate escape".into());
                    }
                    0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00)
                } else {
                    hi
                };
                char::from_u32(code).ok_or("has a \\u escape that is not a character")?
            }
            other => return Err(format!("has an unknown escape \\{other}")),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fields(text: &str) -> Result<Vec<(String, String)>, JsonError> {
        let mut s = Scanner::new(text.as_bytes())?;
        let mut out = vec![];
        s.object(|k, v| {
            out.push((k.to_string(), format!("{v:?}")));
            Ok(())
        })?;
        s.end()?;
        Ok(out)
    }

    #[test]
    fn scans_flat_objects_and_skips_nested_unknowns() {
        let f = fields(r#" {"a": -1.5e-3, "b\"": "x\u00e9", "c": {"d": [1, {"e": null}], "f": "]"}, "g": true} "#)
            .unwrap();
        assert_eq!(f.len(), 4);
        assert_eq!(f[0], ("a".into(), "Number(\"-1.5e-3\")".into()));
        assert_eq!(f[1].0, "b\"");
        assert_eq!(unescape(r"x\u00e9\ud83d\ude00").unwrap(), "xé😀");
        assert!(fields(r#"{"a": 01}"#).is_err());
        assert!(fields(r#"{"a": 1,}"#).is_err());
        assert!(fields(r#"{"a": 1} x"#).is_err());
        assert!(fields(r#"{"a": [1, 2}"#).is_err());
        assert!(fields(r#"{"a": "unterminated}"#).is_err());
        let deep = format!("{{\"a\": {}{}}}", "[".repeat(100), "]".repeat(100));
        assert!(fields(&deep).unwrap_err().contains("nested deeper"));
        assert!(fields("").is_err());
    }
}
