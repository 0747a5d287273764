//! Logging with `tracing`: to stderr, one line per event, key=value fields. Under
//! systemd (`JOURNAL_STREAM` set) timestamps and colours are left to journald, and each
//! line starts with its syslog priority (`<3>` error, `<4>` warning, `<6>` info, `<7>`
//! debug: the `sd-daemon(3)` prefix journald reads with `SyslogLevelPrefix=yes`, its
//! default), so `journalctl -p warning` shows the warnings and alarms. The filter can be
//! replaced at run time (SIGHUP with a new `log_level`). [`format_layer`] is the one
//! line format, also what the tests read.

use std::sync::OnceLock;

use tracing::Subscriber;
use tracing_subscriber::EnvFilter;
use tracing_subscriber::fmt::format::{self, FormatEvent, FormatFields, Writer};
use tracing_subscriber::fmt::{FmtContext, MakeWriter};
use tracing_subscriber::layer::{Layer, SubscriberExt};
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::reload;
use tracing_subscriber::util::SubscriberInitExt;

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
