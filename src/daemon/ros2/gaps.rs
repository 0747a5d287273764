//! Samples a ROS 2 writer numbered but the daemon never got, shared by both backends:
//! a DDS writer numbers its samples 1, 2, 3... (RTPS sequence numbers), an rmw_zenoh
//! publisher likewise (the attachment's sequence number). A jump is that many samples
//! lost before the daemon took them, counted in `inputs_lost`: the reader's history
//! overrun (DDS), a sample the writer gave up, or one that never arrived whole because
//! the transport refused it (a DDS sample refused by the socket filter, a Zenoh message
//! over `transport/link/rx/max_message_size`, which zenoh drops while reassembling
//! without a counter of its own).
//!
//! [`LossNote`] caps the daemon's log line about them: said at once, then at most once
//! per `LOG_WINDOW` with the sum, so a writer that skips every other number cannot
//! flood the log.

use std::collections::HashMap;
use std::hash::Hash;
use std::time::Instant;

use crate::daemon::limits::LOG_WINDOW;

/// Most writers whose sequence numbers are followed (a peer inventing writers cannot
/// grow the map further; writers beyond it are not followed).
pub const MAX_WRITERS_FOLLOWED: usize = 4096;

/// The last sequence number seen of each writer.
#[derive(Debug)]
pub struct Gaps<K> {
    last: HashMap<K, i64>,
}

impl<K> Default for Gaps<K> {
    fn default() -> Self {
        Gaps {
            last: HashMap::new(),
        }
    }
}

impl<K: Hash + Eq> Gaps<K> {
    /// The samples lost before `sn` of `writer`: 0 for the first one seen, for a
    /// repeated or older number (a retransmission, a restarted writer) and for a writer
    /// not followed; otherwise the numbers skipped since the highest one seen.
    pub fn lost_before(&mut self, writer: K, sn: i64) -> u64 {
        match self.last.get_mut(&writer) {
            Some(last) => {
                // i128: any two i64 numbers, no overflow.
                let lost = (i128::from(sn) - i128::from(*last) - 1).max(0);
                *last = (*last).max(sn);
                u64::try_from(lost).unwrap_or(u64::MAX)
            }
            None => {
                if self.last.len() < MAX_WRITERS_FOLLOWED {
                    self.last.insert(writer, sn);
                }
                0
            }
        }
    }
}

/// A capped log note about lost samples: [`LossNote::add`] says when to log and the sum
/// since the last line.
#[derive(Debug, Default)]
pub struct LossNote {
    unsaid: u64,
    said_at: Option<Instant>,
}

impl LossNote {
    /// Adds `n` lost at `now`; Some(sum not yet said) when a line is due: the first
    /// loss, then at most once per `LOG_WINDOW`.
    pub fn add(&mut self, n: u64, now: Instant) -> Option<u64> {
        self.unsaid = self.unsaid.saturating_add(n);
        let due = self
            .said_at
            .is_none_or(|t| now.duration_since(t) >= LOG_WINDOW);
        if self.unsaid > 0 && due {
            self.said_at = Some(now);
            Some(std::mem::take(&mut self.unsaid))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jumps_are_counted_per_writer_whatever_the_numbers() {
        let mut g = Gaps::default();
        assert_eq!(g.lost_before(1u8, 1), 0);
        assert_eq!(g.lost_before(1, 2), 0);
        assert_eq!(g.lost_before(1, 5), 2);
        assert_eq!(g.lost_before(2, 40), 0, "another writer starts anywhere");
        assert_eq!(g.lost_before(1, 3), 0, "an older number is no loss");
        assert_eq!(g.lost_before(1, 6), 0);
        // Hostile numbers: no overflow, no panic.
        assert_eq!(g.lost_before(3, i64::MIN), 0);
        assert_eq!(g.lost_before(3, i64::MAX), u64::MAX - 1);
        assert_eq!(g.lost_before(3, i64::MIN), 0);
    }

    #[test]
    fn the_loss_note_is_said_at_once_then_once_per_window() {
        let mut n = LossNote::default();
        let t = Instant::now();
        assert_eq!(n.add(0, t), None);
        assert_eq!(n.add(3, t), Some(3));
        assert_eq!(n.add(4, t + LOG_WINDOW / 2), None);
        assert_eq!(n.add(1, t + LOG_WINDOW / 2), None);
        assert_eq!(n.add(2, t + LOG_WINDOW), Some(7));
    }
}
