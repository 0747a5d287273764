//! Logging with `tracing`: to stderr, one line per event, key=value fields. Under
//! systemd (`JOURNAL_STREAM` set) timestamps and colours are left to journald. The
//! filter can be replaced at run time (SIGHUP with a new `log_level`).

use std::sync::OnceLock;

use tracing_subscriber::EnvFilter;
use tracing_subscriber::layer::SubscriberExt;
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
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(!journald && std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_target(true);
    let registry = tracing_subscriber::registry().with(layer);
    let ok = if journald {
        registry.with(fmt.without_time()).try_init().is_ok()
    } else {
        registry.with(fmt).try_init().is_ok()
    };
    if ok {
        let _ = HANDLE.set(handle);
    }
    Ok(())
}

/// Checks a filter without installing it (config validation).
pub fn check(level: &str) -> Result<(), LogError> {
    filter(level).map(|_| ())
}
