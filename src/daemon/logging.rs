//! Logging with `tracing`: to stderr, one line per event, key=value fields. Under
//! systemd (`JOURNAL_STREAM` set) timestamps and colours are left to journald, and each
//! line starts with its syslog priority (`<3>` error, `<4>` warning, `<6>` info, `<7>`
//! debug: the `sd-daemon(3)` prefix journald reads with `SyslogLevelPrefix=yes`, its
//! default), so `journalctl -p warning` shows the warnings and alarms. The filter can be
//! replaced at run time (SIGHUP with a new `log_level`). [`format_layer`] is the one
//! line format, also what the tests read.
//!
//! Lines of third-party crates (RustDDS, zenoh, ...: any target outside `spiralwatch`)
//! are capped per target with the daemon's [`LogLimiter`]
//! ([`limits::LOG_LINES_PER_WINDOW`] per [`limits::LOG_WINDOW`]): a peer that makes a
//! library log an error per datagram (RustDDS on a sample that never completes: 9 000
//! to 24 000 lines) costs at most that many lines, and one line per window and target
//! says how many were suppressed.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

use tracing::field::{Field, Visit};
use tracing_subscriber::layer::Context;

use tracing::Subscriber;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::{self, FormatEvent, FormatFields, Writer};
use tracing_subscriber::fmt::{FmtContext, MakeWriter};
use tracing_subscriber::layer::{Layer, SubscriberExt};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::reload;
use tracing_subscriber::util::SubscriberInitExt;

use super::limits::{self, LogLimiter, LogVerdict};

type Handle = reload::Handle<EnvFilter, tracing_subscriber::Registry>;

static HANDLE: OnceLock<Handle> = OnceLock::new();

/// Why a log filter was refused: one sentence naming the filter.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The filter does not parse.
    #[error("log_level {level:?} is not a valid filter: {source}.")]
    Filter {
        /// The filter as given.
        level: String,
        /// The parser's error.
        source: tracing_subscriber::filter::ParseError,
    },
    /// The running subscriber refused the new filter.
    #[error("the log filter cannot be replaced: {0}")]
    Reload(#[from] reload::Error),
}

fn filter(level: &str) -> Result<EnvFilter, LogError> {
    EnvFilter::try_new(level).map_err(|source| LogError::Filter {
        level: level.to_string(),
        source,
    })
}

/// The syslog priority of a tracing level (`sd-daemon(3)`).
pub fn syslog_priority(level: &tracing::Level) -> u8 {
    match *level {
        tracing::Level::ERROR => 3,
        tracing::Level::WARN => 4,
        tracing::Level::INFO => 6,
        _ => 7,
    }
}

/// The default line format behind a `<N>` syslog priority prefix (journald).
struct Priority<F>(F);

impl<S, N, F> FormatEvent<S, N> for Priority<F>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
    F: FormatEvent<S, N>,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut writer: Writer<'_>,
        event: &tracing::Event<'_>,
    ) -> std::fmt::Result {
        write!(writer, "<{}>", syslog_priority(event.metadata().level()))?;
        self.0.format_event(ctx, writer, event)
    }
}

/// The daemon's log line format writing to `writer`: one line per record with the
/// level, the target and key=value fields; under journald (`journald`) without the
/// time and colours, behind the syslog priority prefix.
pub fn format_layer<S, W>(writer: W, journald: bool, ansi: bool) -> Box<dyn Layer<S> + Send + Sync>
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    W: for<'w> MakeWriter<'w> + Send + Sync + 'static,
{
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(writer)
        .with_target(true);
    if journald {
        fmt.with_ansi(false)
            .event_format(Priority(
                format().without_time().with_target(true).with_ansi(false),
            ))
            .boxed()
    } else {
        fmt.with_ansi(ansi).boxed()
    }
}

/// The default event format.
fn format() -> format::Format {
    format::Format::default()
}

/// Installs the global subscriber (once; later calls only change the filter).
/// `RUST_LOG`, when set, wins over `level`.
pub fn init(level: &str) -> Result<(), LogError> {
    let level = std::env::var("RUST_LOG").unwrap_or_else(|_| level.to_string());
    let f = filter(&level)?;
    if let Some(h) = HANDLE.get() {
        return Ok(h.reload(f)?);
    }
    let (layer, handle) = reload::Layer::new(f);
    let journald = std::env::var_os("JOURNAL_STREAM").is_some();
    let ansi = !journald && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let ok = tracing_subscriber::registry()
        .with(layer)
        .with(ThirdPartyCap::default())
        .with(format_layer(std::io::stderr, journald, ansi))
        .try_init()
        .is_ok();
    if ok {
        let _ = HANDLE.set(handle);
    }
    Ok(())
}

/// Checks a filter without installing it (config validation).
pub fn check(level: &str) -> Result<(), LogError> {
    filter(level).map(|_| ())
}

/// Third-party log lines suppressed by the cap since the start, all targets.
static THIRD_PARTY_SUPPRESSED: AtomicU64 = AtomicU64::new(0);

/// Third-party log lines suppressed since the daemon started (every target).
pub fn third_party_suppressed() -> u64 {
    THIRD_PARTY_SUPPRESSED.load(Ordering::Relaxed)
}

/// Whether a target is the daemon's own (never capped here; its per-machine lines have
/// their own limiter).
fn own(target: &str) -> bool {
    target == "spiralwatch" || target.starts_with("spiralwatch::")
}

/// The `log.target` field of an event that came from the `log` crate (RustDDS logs
/// through it; `tracing-log` turns its records into events of target `log`).
#[derive(Default)]
struct LogTarget(Option<String>);

impl Visit for LogTarget {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "log.target" {
            self.0 = Some(value.to_string());
        }
    }
    fn record_debug(&mut self, _field: &Field, _value: &dyn std::fmt::Debug) {}
}

/// The cap on third-party lines: per target, [`limits::LOG_LINES_PER_WINDOW`] per
/// [`limits::LOG_WINDOW`]; what it suppresses is summed per target and said once per
/// window (by a thread, started at the first suppression: an event cannot be logged
/// from inside the subscriber's own filtering).
#[derive(Default)]
pub struct ThirdPartyCap {
    limiter: Mutex<LogLimiter>,
    /// Lines suppressed per target since the last summary.
    pending: std::sync::Arc<Mutex<BTreeMap<String, u64>>>,
    reporter: OnceLock<()>,
}

impl ThirdPartyCap {
    /// Whether a line of `target` may be written at `now`; counts it when not.
    pub fn allow(&self, target: &str, now: Instant) -> bool {
        if own(target) {
            return true;
        }
        let verdict = self
            .limiter
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .check_at(target, now);
        if verdict != LogVerdict::Suppress {
            return true;
        }
        THIRD_PARTY_SUPPRESSED.fetch_add(1, Ordering::Relaxed);
        {
            let mut p = self.pending.lock().unwrap_or_else(|p| p.into_inner());
            // Bounded like the limiter: further targets share one entry.
            let key = if p.contains_key(target) || p.len() < limits::LIMITER_KEYS {
                target.to_string()
            } else {
                "(other targets)".to_string()
            };
            *p.entry(key).or_insert(0) += 1;
        }
        self.reporter.get_or_init(|| {
            let pending = self.pending.clone();
            let _ = std::thread::Builder::new()
                .name("log-cap".into())
                .spawn(move || report_suppressed(pending));
        });
        false
    }
}

/// Once per [`limits::LOG_WINDOW`]: one line per target whose lines were suppressed.
fn report_suppressed(pending: std::sync::Arc<Mutex<BTreeMap<String, u64>>>) {
    loop {
        std::thread::sleep(limits::LOG_WINDOW);
        let taken = std::mem::take(&mut *pending.lock().unwrap_or_else(|p| p.into_inner()));
        for (target, n) in taken {
            tracing::warn!(
                suppressed = n,
                "{n} log line(s) of {target} suppressed in the last {} s (at most {} per target are written)",
                limits::LOG_WINDOW.as_secs(),
                limits::LOG_LINES_PER_WINDOW
            );
        }
    }
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for ThirdPartyCap {
    fn event_enabled(&self, event: &tracing::Event<'_>, _ctx: Context<'_, S>) -> bool {
        let meta = event.metadata();
        if meta.target() == "log" {
            let mut t = LogTarget::default();
            event.record(&mut t);
            return self.allow(t.0.as_deref().unwrap_or("log"), Instant::now());
        }
        self.allow(meta.target(), Instant::now())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn third_party_lines_are_capped_per_target_and_own_lines_never() {
        let cap = ThirdPartyCap::default();
        let t = Instant::now();
        let before = third_party_suppressed();
        let allowed = (0..1000)
            .filter(|_| cap.allow("rustdds::rtps::reader", t))
            .count();
        assert_eq!(allowed, limits::LOG_LINES_PER_WINDOW as usize);
        assert!(
            cap.allow("zenoh::net", t),
            "another target has its own window"
        );
        assert!((0..1000).all(|_| cap.allow("spiralwatch::daemon::shell", t)));
        assert!(cap.allow("rustdds::rtps::reader", t + limits::LOG_WINDOW));
        assert!(third_party_suppressed() >= before + 980);
        let p = cap.pending.lock().unwrap();
        assert_eq!(p.get("rustdds::rtps::reader"), Some(&980));
    }
}
