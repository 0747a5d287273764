//! The helper thread: a second evaluator, prepared like the solver's own, that takes
//! part of a solve on a second core.
//!
//! Two parts of a solve are independent enough to split: the seeds and the real-axis
//! scan of a solve from nothing (see [`super::seeds`]), and the two halves of the top
//! edge of a count (see [`super::count`]). Both run through [`side_by_side`]. The
//! helper's evaluations are added to the solver's when it is handed back, so the
//! figures count both threads.

use std::sync::Arc;

use super::eval::Evaluator;
use crate::model::RotorModel;

/// Whether solves split over two threads, and the evaluator for the second.
pub(super) struct Helper {
    model: Arc<RotorModel>,
    on: bool,
    /// Made on first use, kept between solves (its factorisation storage).
    spare: Option<Box<Evaluator>>,
}

impl Helper {
    /// On where the machine has two cores or more.
    pub fn new(model: Arc<RotorModel>) -> Self {
        Helper {
            model,
            on: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            spare: None,
        }
    }

    /// Split solves over two threads or not (dropping the second evaluator).
    pub fn set(&mut self, on: bool) {
        self.on = on;
        if !on {
            self.spare = None;
        }
    }

    /// The second evaluator, prepared like `ev` with its divisors and no evaluations
    /// counted; None when solves do not split. Hand it back with [`Self::put`].
    pub fn take(&mut self, ev: &Evaluator) -> Option<Box<Evaluator>> {
        if !self.on {
            return None;
        }
        let mut h = self
            .spare
            .take()
            .unwrap_or_else(|| Box::new(Evaluator::new(&self.model)));
        h.prepare_like(ev);
        Some(h)
    }

    /// Take back the evaluator of [`Self::take`], adding its evaluations to `ev`'s.
    pub fn put(&mut self, ev: &mut Evaluator, h: Box<Evaluator>) {
        ev.evaluations += h.evaluations;
        self.spare = Some(h);
    }
}

/// Run `there` on a second thread while `here` runs on this one; both results, in
/// that order. A panic on the second thread resumes on this one.
pub(super) fn side_by_side<A: Send, B>(
    there: impl FnOnce() -> A + Send,
    here: impl FnOnce() -> B,
) -> (A, B) {
    std::thread::scope(|scope| {
        let h = scope.spawn(there);
        let b = here();
        (h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)), b)
    })
}
