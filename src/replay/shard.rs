//! `replay --threads N`: the machines of a replay spread over N Monitors, each on a
//! thread of its own; the caller's thread merges the files, each of which (when there
//! are several) is read and decoded on a thread of its own.
//!
//! A machine goes to a shard when it is first seen (round robin in order of first
//! appearance), and all its items go there after it, in trace order; its rotor model
//! goes with its first item. Machines never interact inside the Monitor, so each
//! machine's events are the ones a single Monitor gives. Every item carries its place
//! in the trace, and each round's events are written in that order: the output is
//! byte for byte that of one thread, whatever N. At the end the shards' machines are
//! brought back into one Monitor (for the report and the counters).

use std::collections::HashMap;
use std::sync::mpsc;

use super::{Consumer, Counts, ReplayError, TraceItem, feed};
use crate::io::trace::TraceReader;
use crate::monitor::Monitor;
use crate::monitor::config::MonitorConfig;
use crate::monitor::event::Event;
use crate::monitor::predict::Predictor;

/// Items read per round, over all shards.
const ROUND: usize = 8192;
/// Rounds in flight before the oldest one's events are written: deep enough that the
/// reading thread and the shards (more threads than cores when N = cores) rarely wait
/// for each other (2 left the cores idle ~20 % of a 20-machine replay on two cores; 8
/// costs some 70 000 items in memory).
const DEPTH: usize = 8;

/// What a shard is given in one round: its items with their place in the trace, and
/// the models of machines it sees for the first time.
struct Round {
    items: Vec<(u64, TraceItem)>,
    models: Vec<(String, Box<dyn Predictor>)>,
}

/// What a shard gives back for a round: its events with the place of the item that
/// caused them, and the emptied item vector for reuse.
struct Done {
    events: Vec<(u64, Event)>,
    items: Vec<(u64, TraceItem)>,
}

/// The machine an item belongs to (None: a rejection that names none).
fn machine_of(item: &TraceItem) -> Option<&str> {
    match item {
        Ok(s) => Some(s.machine()),
        Err(r) => r.machine.as_deref(),
    }
}

/// Runs the replay of `reader` over `shards` Monitors built from `config` (the
/// consumer's own Monitor is replaced by the merged one at the end). Returns the
/// reader-side counts.
pub(super) fn run(
    c: &mut Consumer<'_>,
    config: &MonitorConfig,
    mut models: HashMap<String, Box<dyn Predictor>>,
    reader: &mut TraceReader,
    progress: &mut (impl FnMut(&TraceReader, u64) + Send),
    shards: usize,
) -> Result<Counts, ReplayError> {
    let shards = shards.max(1);
    // Files opened from here on are decoded on threads of their own: this thread only
    // merges and hands out (it would otherwise be the slowest of the 1 + N).
    reader.set_read_ahead(true);
    let mut owner: rustc_hash::FxHashMap<String, usize> = Default::default();
    let mut owned: Vec<Vec<String>> = vec![Vec::new(); shards];
    let mut counts = Counts::default();
    std::thread::scope(|scope| -> Result<Counts, ReplayError> {
        let mut to: Vec<mpsc::SyncSender<Round>> = Vec::with_capacity(shards);
        let mut back: Vec<mpsc::Receiver<Done>> = Vec::with_capacity(shards);
        let mut handles = Vec::with_capacity(shards);
        for _ in 0..shards {
            let (tx, rx) = mpsc::sync_channel::<Round>(DEPTH + 1);
            let (dtx, drx) = mpsc::channel::<Done>();
            to.push(tx);
            back.push(drx);
            let cfg = config.clone();
            handles.push(scope.spawn(move || {
                let mut mon = Monitor::new(cfg, HashMap::new());
                let mut reason = String::new();
                let mut evs = Vec::new();
                // The shard counts its own machines' samples (off the reading thread).
                let mut counts = Counts::default();
                for mut round in rx.iter() {
                    for (name, p) in round.models.drain(..) {
                        mon.insert_predictor(&name, p);
                    }
                    let mut events = Vec::new();
                    // The items go back whole: the reading thread allocated them and
                    // frees them there (cheaper than freeing across threads).
                    for (seq, item) in &round.items {
                        counts.add(item);
                        feed(&mut mon, item, &mut reason, &mut evs);
                        events.extend(evs.drain(..).map(|e| (*seq, e)));
                    }
                    if dtx
                        .send(Done {
                            events,
                            items: round.items,
                        })
                        .is_err()
                    {
                        break;
                    }
                }
                (mon, counts)
            }));
        }
        let mut spare: Vec<Vec<(u64, TraceItem)>> = Vec::new();
        let mut in_flight = 0usize;
        let mut seq: u64 = 0;
        let mut next_shard = 0usize;
        let mut merged: Vec<(u64, Event)> = Vec::new();
        let mut failed: Option<ReplayError> = None;
        // Writes the events of the oldest round in flight, in trace order.
        let collect = |c: &mut Consumer<'_>,
                       spare: &mut Vec<Vec<(u64, TraceItem)>>,
                       merged: &mut Vec<(u64, Event)>|
         -> Result<(), ReplayError> {
            merged.clear();
            for b in &back {
                let done = b.recv().map_err(|_| ReplayError::ShardPanicked)?;
                merged.extend(done.events);
                let mut items = done.items;
                items.clear();
                spare.push(items);
            }
            // Stable: the events of one item (all from one shard) keep their order.
            merged.sort_by_key(|(s, _)| *s);
            c.events.extend(merged.drain(..).map(|(_, e)| e));
            c.write_events()
        };
        let mut done_reading = false;
        while !done_reading {
            let mut rounds: Vec<Round> = (0..shards)
                .map(|_| Round {
                    items: spare.pop().unwrap_or_default(),
                    models: Vec::new(),
                })
                .collect();
            let mut n = 0;
            while n < ROUND {
                let Some(item) = reader.next_item() else {
                    done_reading = true;
                    break;
                };
                if let (Ok(s), Some(r)) = (&item, c.report.as_deref_mut()) {
                    r.add_sample(s);
                }
                let k = match machine_of(&item) {
                    None => 0,
                    Some(m) => match owner.get(m) {
                        Some(&k) => k,
                        None => {
                            let k = next_shard;
                            next_shard = (next_shard + 1) % shards;
                            owner.insert(m.to_string(), k);
                            owned[k].push(m.to_string());
                            if let Some(p) = models.remove(m) {
                                rounds[k].models.push((m.to_string(), p));
                            }
                            k
                        }
                    },
                };
                seq += 1;
                rounds[k].items.push((seq, item));
                n += 1;
                if seq % 65536 == 0 {
                    progress(reader, seq);
                }
            }
            for (k, round) in rounds.into_iter().enumerate() {
                if to[k].send(round).is_err() {
                    return Err(ReplayError::ShardPanicked);
                }
            }
            in_flight += 1;
            if in_flight > DEPTH {
                in_flight -= 1;
                if let Err(e) = collect(c, &mut spare, &mut merged) {
                    failed = Some(e);
                    break;
                }
            }
        }
        while failed.is_none() && in_flight > 0 {
            in_flight -= 1;
            if let Err(e) = collect(c, &mut spare, &mut merged) {
                failed = Some(e);
            }
        }
        drop(to);
        let mut monitors = Vec::with_capacity(shards);
        for h in handles {
            let (mon, shard_counts) = h.join().map_err(|_| ReplayError::ShardPanicked)?;
            counts.merge(shard_counts);
            monitors.push(mon);
        }
        if let Some(e) = failed {
            return Err(e);
        }
        let mut it = monitors.into_iter().zip(owned);
        if let Some((mut first, _)) = it.next() {
            for (m, names) in it {
                first.absorb(m, &names);
            }
            c.monitor = first;
        }
        Ok(std::mem::take(&mut counts))
    })
}
