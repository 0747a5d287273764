//! The daemon's one stop signal (mini-redis style): an object passed down to every
//! task. Whoever holds a clone may trigger it (SIGTERM, SIGINT, an in-process caller
//! through [`super::ServeOptions::stop`]); sources stop taking input when it fires,
//! the shell drains, and sinks keep going until the output ring closes.

use std::sync::Arc;

use tokio::sync::watch;

/// The stop signal; clones share it.
#[derive(Debug, Clone)]
pub struct Shutdown {
    tx: Arc<watch::Sender<bool>>,
    rx: watch::Receiver<bool>,
}

impl Default for Shutdown {
    fn default() -> Self {
        Self::new()
    }
}

impl Shutdown {
    /// A new signal, not triggered.
    pub fn new() -> Shutdown {
        let (tx, rx) = watch::channel(false);
        Shutdown {
            tx: Arc::new(tx),
            rx,
        }
    }

    /// Asks every holder to stop (idempotent).
    pub fn trigger(&self) {
        self.tx.send_replace(true);
    }

    /// Resolves once shutdown has been requested.
    pub async fn wait(&mut self) {
        let _ = self.rx.wait_for(|v| *v).await;
    }

    /// Whether shutdown has been requested.
    pub fn is_set(&self) -> bool {
        *self.rx.borrow()
    }
}
