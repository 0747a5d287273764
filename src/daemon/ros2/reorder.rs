//! The merge of the two DDS input topics into one stream in sample-time order.
//!
//! DDS keeps the order of one writer's samples on one topic, and nothing across
//! topics: `/spiral/vector1x` and `/spiral/oil_state` arrive in two reader caches, and
//! whichever the daemon looks at first would go first. The Monitor's predictions
//! depend on which oil temperature was current when a vector came, so `replay` (which
//! reads a trace in sample-stamp order) and a daemon fed the same trace over DDS would
//! disagree. This stage puts the two topics back into one order:
//!
//! - the key of an item is (sample stamp, DDS source timestamp, arrival): stamps
//!   first, as `replay` orders; at equal stamps, the writers' write times (`play
//!   --ros2` writes in the trace's order, so this is the trace's order), then arrival;
//! - an item is released only after the *other* topic's reader has been read empty at
//!   least once since the item was taken. RustDDS puts the samples of one sending
//!   participant into the caches in the order they came off the wire, so by then
//!   everything sent before the item on the other topic is held here too and goes
//!   first. That costs no waiting (the next pass of the loop, microseconds);
//! - and it is held at least the hold-back window (`[ros2] reorder_window_s`, 2 ms by
//!   default) after it was taken, which puts samples of independent publishers (a
//!   vibration front end and an oil-system gateway, each with its own latency) in
//!   order when they are at most that far apart. The window is the latency it adds
//!   to every input; 0 turns it off (the empty-reader rule above still holds).
//!
//! A sample later than the window could repair is passed on late, in arrival order,
//! and the Monitor counts it as it would from any transport (`out_of_order`). At most
//! `max_held` items are held; beyond that the oldest key goes at once (memory stays
//! bounded when the input outruns the daemon).

use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

/// One held item.
struct Held<T> {
    key: (i64, u64, u64),
    topic: usize,
    pass: u64,
    taken: Instant,
    item: T,
}

impl<T> PartialEq for Held<T> {
    fn eq(&self, o: &Self) -> bool {
        self.key == o.key
    }
}
impl<T> Eq for Held<T> {}
impl<T> PartialOrd for Held<T> {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for Held<T> {
    fn cmp(&self, o: &Self) -> Ordering {
        self.key.cmp(&o.key)
    }
}

/// The merge of two topics (indices 0 and 1) by sample stamp with a hold-back window.
/// The caller reads the topics in passes ([`Reorder::begin_pass`], [`Reorder::push`]
/// for each item taken, [`Reorder::read_empty`] when the reader had no more), and
/// takes what is ready with [`Reorder::pop_ready`].
pub struct Reorder<T> {
    window: Duration,
    max_held: usize,
    heap: BinaryHeap<Reverse<Held<T>>>,
    arrivals: u64,
    pass: u64,
    /// Per topic: the pass of its latest read that ended with the reader empty.
    emptied: [u64; 2],
    /// Per topic: the stamp of its latest item (for items without one), ns.
    last_stamp: [i64; 2],
}

impl<T> Reorder<T> {
    /// A merge that holds items at least `window` and at most `max_held` items
    /// (at least 1).
    pub fn new(window: Duration, max_held: usize) -> Self {
        Reorder {
            window,
            max_held: max_held.max(1),
            heap: BinaryHeap::new(),
            arrivals: 0,
            pass: 0,
            emptied: [0, 0],
            last_stamp: [i64::MIN, i64::MIN],
        }
    }

    /// Starts reading a topic; returns the pass number to give [`Reorder::read_empty`].
    pub fn begin_pass(&mut self) -> u64 {
        self.pass += 1;
        self.pass
    }

    /// One item of `topic` taken now (in the current pass): its sample stamp (None:
    /// a message that did not decode; it keeps its place after its topic's previous
    /// item), ns, and its DDS source timestamp (the writer's clock; None sorts first
    /// at equal stamps).
    pub fn push(
        &mut self,
        topic: usize,
        stamp_ns: Option<i64>,
        source_ts: Option<u64>,
        item: T,
        now: Instant,
    ) {
        let t = topic.min(1);
        let stamp = stamp_ns.unwrap_or(self.last_stamp[t]);
        self.last_stamp[t] = stamp;
        self.arrivals += 1;
        self.heap.push(Reverse(Held {
            key: (stamp, source_ts.unwrap_or(0), self.arrivals),
            topic: t,
            pass: self.pass,
            taken: now,
            item,
        }));
    }

    /// The read of `topic` begun at `pass` ended with its reader empty.
    pub fn read_empty(&mut self, topic: usize, pass: u64) {
        let t = topic.min(1);
        self.emptied[t] = self.emptied[t].max(pass);
    }

    /// The next item in order, if it may go now: the other topic has been read empty
    /// since it was taken and it was held the window, or too many are held.
    pub fn pop_ready(&mut self, now: Instant) -> Option<T> {
        let head = &self.heap.peek()?.0;
        let safe = self.emptied[1 - head.topic] > head.pass
            && now.saturating_duration_since(head.taken) >= self.window;
        if safe || self.heap.len() > self.max_held {
            return self.heap.pop().map(|h| h.0.item);
        }
        None
    }

    /// When the head item's window ends (None: nothing held). The caller wakes then
    /// (or at once, to read the readers again, when that has passed).
    pub fn deadline(&self) -> Option<Instant> {
        self.heap.peek().map(|h| h.0.taken + self.window)
    }

    /// Items held.
    pub fn len(&self) -> usize {
        self.heap.len()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.heap.is_empty()
    }

    /// Everything held, in order (at shutdown: the daemon delivers it before it stops).
    pub fn drain(&mut self) -> Vec<T> {
        let mut out = Vec::with_capacity(self.heap.len());
        while let Some(h) = self.heap.pop() {
            out.push(h.0.item);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: Duration = Duration::from_millis(5);

    /// Everything ready at `now`, in order.
    fn ready(r: &mut Reorder<&'static str>, now: Instant) -> Vec<&'static str> {
        let mut out = Vec::new();
        while let Some(x) = r.pop_ready(now) {
            out.push(x);
        }
        out
    }

    #[test]
    fn the_other_topic_must_be_read_empty_and_the_window_pass() {
        let t0 = Instant::now();
        let mut r = Reorder::new(W, 100);
        // Topic 0 is read first and has v2 (stamp 20); topic 1's o1 (stamp 10) is read
        // after it: o1 goes first.
        let p = r.begin_pass();
        r.push(0, Some(20), Some(2), "v2", t0);
        r.read_empty(0, p);
        assert!(ready(&mut r, t0 + W).is_empty(), "topic 1 not read yet");
        let p = r.begin_pass();
        r.push(1, Some(10), Some(1), "o1", t0);
        r.read_empty(1, p);
        assert!(ready(&mut r, t0).is_empty(), "inside the window");
        // o1 (topic 1) needs topic 0 read empty after it.
        assert!(ready(&mut r, t0 + W).is_empty());
        let p = r.begin_pass();
        r.read_empty(0, p);
        assert_eq!(ready(&mut r, t0 + W), vec!["o1", "v2"]);
        assert!(r.is_empty());
    }

    #[test]
    fn equal_stamps_go_in_source_time_then_arrival_order() {
        let t0 = Instant::now();
        let mut r = Reorder::new(Duration::ZERO, 100);
        let p = r.begin_pass();
        r.push(0, Some(5), Some(30), "v-late", t0);
        r.push(0, Some(5), None, "v-no-ts", t0);
        r.read_empty(0, p);
        let p = r.begin_pass();
        r.push(1, Some(5), Some(20), "o", t0);
        r.push(1, None, Some(40), "bad-after-o", t0);
        r.read_empty(1, p);
        let p = r.begin_pass();
        r.read_empty(0, p);
        assert_eq!(
            ready(&mut r, t0),
            vec!["v-no-ts", "o", "v-late", "bad-after-o"]
        );
    }

    #[test]
    fn a_full_buffer_releases_the_oldest_key() {
        let t0 = Instant::now();
        let mut r = Reorder::new(Duration::from_secs(3600), 2);
        r.begin_pass();
        for (i, s) in ["a", "b", "c"].into_iter().enumerate() {
            r.push(0, Some(i as i64), None, s, t0);
        }
        assert_eq!(ready(&mut r, t0), vec!["a"], "one over the limit goes");
        assert_eq!(r.len(), 2);
        assert_eq!(r.deadline(), Some(t0 + Duration::from_secs(3600)));
        assert_eq!(r.drain(), vec!["b", "c"]);
    }
}
