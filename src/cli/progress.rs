//! Progress of long work on stderr, and the one-line notes of what a command wrote.
//!
//! A [`Progress`] draws an indicatif bar on stderr only when stderr is a terminal (and
//! the command was not told `--no-progress`); otherwise it is hidden and costs a
//! branch per update, so piped output and logs never see control characters. Lines a
//! command prints while the bar is drawn go through [`Progress::suspend`], so they do
//! not tear the bar.

use std::io::IsTerminal;
use std::path::Path;
use std::time::Duration;

/// A progress bar on stderr (hidden when stderr is not a terminal).
#[derive(Clone)]
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

/// What the bar counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// Bytes of input read (traces).
    Bytes,
    /// Items of work (speeds of a diagram, samples).
    Items,
}

/// True when stderr is a terminal: the only case where progress is drawn.
pub fn stderr_is_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// True when stdout is a terminal: commands print tables for people then, JSON lines
/// otherwise.
pub fn stdout_is_terminal() -> bool {
    std::io::stdout().is_terminal()
}

impl Progress {
    /// A bar of `total` units, drawn when `enabled` and stderr is a terminal; `what`
    /// names the work (`"replay"`, `"campbell"`...).
    pub fn new(total: u64, unit: Unit, what: &str, enabled: bool) -> Self {
        if !(enabled && stderr_is_terminal()) {
            return Progress { bar: None };
        }
        let counts = match unit {
            Unit::Bytes => "{bytes}/{total_bytes}",
            Unit::Items => "{pos}/{len}",
        };
        let template = format!("{what} {{bar:30}} {counts} {{msg}} ({{elapsed}}, {{eta}} left)");
        let bar = indicatif::ProgressBar::with_draw_target(
            Some(total),
            indicatif::ProgressDrawTarget::stderr_with_hz(8),
        );
        bar.set_style(
            indicatif::ProgressStyle::with_template(&template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        // Redrawn on its own while a long step gives no update (elapsed time, eta).
        bar.enable_steady_tick(Duration::from_millis(250));
        Progress { bar: Some(bar) }
    }

    /// A bar that is never drawn.
    pub fn hidden() -> Self {
        Progress { bar: None }
    }

    /// Whether the bar is drawn.
    pub fn is_drawn(&self) -> bool {
        self.bar.is_some()
    }

    /// Moves the bar to `pos` units.
    pub fn set(&self, pos: u64) {
        if let Some(b) = &self.bar {
            b.set_position(pos);
        }
    }

    /// Sets the text after the counts (what is being done, rates); built only when the
    /// bar is drawn.
    pub fn message(&self, text: impl FnOnce() -> String) {
        if let Some(b) = &self.bar {
            b.set_message(text());
        }
    }

    /// Runs `f` with the bar taken off the terminal (for lines printed meanwhile).
    pub fn suspend<R>(&self, f: impl FnOnce() -> R) -> R {
        match &self.bar {
            Some(b) => b.suspend(f),
            None => f(),
        }
    }

    /// Removes the bar from the terminal.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Bytes as people read them: B, KB, MB, GB (powers of 1024, one decimal above B).
pub fn human_bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["KB", "MB", "GB", "TB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut v = n as f64 / 1024.0;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", UNITS[u])
}

/// Says on stderr what a command wrote: `spiralwatch <command>: wrote PATH (SIZE,
/// what)`. Files only; the size is read back (an unreadable size is left out).
pub fn wrote(command: &str, path: &Path, what: &str) {
    let size = std::fs::metadata(path)
        .map(|m| format!("{}, ", human_bytes(m.len())))
        .unwrap_or_default();
    eprintln!(
        "spiralwatch {command}: wrote {} ({size}{what}).",
        path.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_read_as_people_read_them() {
        assert_eq!(human_bytes(0), "0 B");
        assert_eq!(human_bytes(1023), "1023 B");
        assert_eq!(human_bytes(1536), "1.5 KB");
        assert_eq!(human_bytes(5 * 1024 * 1024), "5.0 MB");
    }

    #[test]
    fn a_hidden_bar_runs_what_it_suspends() {
        let p = Progress::hidden();
        assert!(!p.is_drawn());
        p.set(3);
        p.message(|| unreachable!("a hidden bar builds no message"));
        assert_eq!(p.suspend(|| 7), 7);
        p.finish();
    }
}
