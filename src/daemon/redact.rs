//! Error text fit to show an operator: zenoh's errors without the source locations of
//! the machine that built the binary ([`plain_error`]). Imports nothing of the crate, so
//! every file that shows a zenoh error can use it.

/// `text` (an error's display) without the source locations zenoh appends to its
/// errors (`... at /home/builder/.cargo/registry/src/.../zenoh-link-1.10.2/src/lib.rs:123.`):
/// they name files on the machine that built the binary, mean nothing to an operator
/// and leak the build host's layout. Each ` at PATH.rs:LINE.` is dropped (the
/// location's full stop goes with it: the caller ends the sentence); the rest is kept.
pub fn plain_error(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find(" at ") {
        let after = &rest[i + 4..];
        let end = after.find(char::is_whitespace).unwrap_or(after.len());
        let token = after[..end].trim_end_matches('.');
        let is_location = token.rsplit_once(':').is_some_and(|(file, line)| {
            file.ends_with(".rs") && !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit())
        });
        if is_location {
            out.push_str(&rest[..i]);
            // The location's own full stop goes with it (the caller ends the sentence).
            rest = &after[token.len()..];
            rest = rest.strip_prefix('.').unwrap_or(rest);
        } else {
            out.push_str(&rest[..i + 4]);
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::plain_error;

    #[test]
    fn zenoh_source_locations_are_dropped() {
        let z = "Invalid endpoint: xyz/127.0.0.1:17499 at /root/.cargo/registry/src/index.crates.io-1949cf8c6b5b557f/zenoh-link-1.10.2/src/lib.rs:156. - Caused by Unsupported protocol at /home/b/.cargo/registry/src/x/zenoh-1.10.2/src/net/runtime/orchestrator.rs:88.";
        let p = plain_error(z);
        assert_eq!(
            p,
            "Invalid endpoint: xyz/127.0.0.1:17499 - Caused by Unsupported protocol"
        );
        assert!(!p.contains(".cargo"));
        // Text that merely contains " at " stays.
        assert_eq!(plain_error("stale at 12:00 today"), "stale at 12:00 today");
        assert_eq!(plain_error("a at b.rs:x."), "a at b.rs:x.");
    }
}
