//! Measuring helpers shared by the benchmarks: the raw MCAP read that the replay
//! benches use as their baseline, best-of-N timing, percentiles and the deterministic
//! noise of their synthetic traces; in `daemon`, what the daemon benches share.

#![allow(dead_code)] // each bench uses part of it

pub mod daemon;

use std::io::Read;
use std::path::Path;
use std::time::Instant;

/// The baseline of the replay benches: every record of the files through mcap's sans-IO
/// reader (chunks decompressed, nothing decoded). Returns the message records read.
pub fn raw_read<P: AsRef<Path>>(paths: &[P]) -> u64 {
    let mut messages = 0u64;
    let mut bytes = 0u64;
    for path in paths {
        let mut f = std::fs::File::open(path).expect("open");
        let mut r = mcap::sans_io::LinearReader::new();
        while let Some(ev) = r.next_event() {
            match ev.expect("valid bench trace") {
                mcap::sans_io::LinearReadEvent::ReadRequest(n) => {
                    let k = f.read(r.insert(n.max(256 * 1024))).expect("read");
                    r.notify_read(k);
                }
                mcap::sans_io::LinearReadEvent::Record { opcode, data } => {
                    if opcode == mcap::records::op::MESSAGE {
                        messages += 1;
                        bytes += data.len() as u64;
                    }
                }
            }
        }
    }
    std::hint::black_box(bytes);
    messages
}

/// Best of `reps` runs of `f` (at least one): the shortest wall time, s, and the last
/// result. On a shared machine the best run is the one least disturbed.
pub fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("at least one run"))
}

/// The `q` quantile (0..=1) of `v` by nearest rank (sorts `v`; NaN last).
pub fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * q).round() as usize]
}

/// Deterministic noise (xorshift), uniform in [-0.5, 0.5): the same traces on every
/// run and machine, no RNG state shared with anything else.
pub struct Noise(pub u64);

impl Noise {
    /// The next value, in [-0.5, 0.5).
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}
