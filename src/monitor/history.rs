//! Bounded, multi-resolution 1X history of one probe.
//!
//! Samples accumulate into an open bin of the finest width; closed bins go to level 0;
//! when a level holds `bins_per_level` bins its two oldest merge into one bin of the
//! next level (twice as wide). Bins older than the fit window are dropped. So memory
//! is `O(bins_per_level * log2(window / resolution))` whatever the run length, and
//! each sample costs O(1) amortised.
//!
//! A bin keeps the sample count, the mean phasor and the mean and variance of its
//! sample times. Those moments merge exactly, and they let the fit model the bin's
//! mean of `exp(s t)` to second order in the spread of its times (see `fit.rs`), so
//! that bins of different widths do not bias the spiral.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// One closed bin. f32 is plenty for the phasor means (um pp) and the time spread;
/// the mean time is f64 (seconds from the segment origin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    /// Mean sample time, s since the segment origin.
    pub t: f64,
    /// Variance of the sample times in the bin, s^2.
    pub tvar: f32,
    /// Mean phasor, real part, um pp.
    pub re: f32,
    /// Mean phasor, imaginary part, um pp.
    pub im: f32,
    /// Number of samples.
    pub n: u32,
}

impl Bin {
    /// Mean phasor, um pp.
    pub fn y(&self) -> Complex64 {
        Complex64::new(self.re as f64, self.im as f64)
    }

    fn merge(a: &Bin, b: &Bin) -> Bin {
        let na = a.n as f64;
        let nb = b.n as f64;
        let n = na + nb;
        let t = (na * a.t + nb * b.t) / n;
        let tvar = (na * (a.tvar as f64 + (a.t - t).powi(2))
            + nb * (b.tvar as f64 + (b.t - t).powi(2)))
            / n;
        Bin {
            t,
            tvar: tvar as f32,
            re: ((na * a.re as f64 + nb * b.re as f64) / n) as f32,
            im: ((na * a.im as f64 + nb * b.im as f64) / n) as f32,
            n: a.n + b.n,
        }
    }
}

/// The open (finest) bin, accumulated in f64 with Welford updates so that
/// out-of-order samples inside it are harmless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct OpenBin {
    /// Start of the bin, s since the segment origin.
    pub start: f64,
    /// Samples so far.
    pub n: u32,
    /// Mean time, s.
    pub t: f64,
    /// Sum of squared time deviations, s^2.
    pub m2: f64,
    /// Mean phasor, real part.
    pub re: f64,
    /// Mean phasor, imaginary part.
    pub im: f64,
}

impl OpenBin {
    fn add(&mut self, t: f64, y: Complex64) {
        self.n += 1;
        let n = self.n as f64;
        let dt = t - self.t;
        self.t += dt / n;
        self.m2 += dt * (t - self.t);
        self.re += (y.re - self.re) / n;
        self.im += (y.im - self.im) / n;
    }

    fn close(&self) -> Bin {
        Bin {
            t: self.t,
            tvar: (self.m2 / self.n as f64).max(0.0) as f32,
            re: self.re as f32,
            im: self.im as f32,
            n: self.n,
        }
    }
}

/// Multi-resolution history: `levels[0]` newest and finest, each level's bins in time
/// order, higher levels older.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct History {
    /// Closed bins per level.
    pub levels: Vec<Vec<Bin>>,
    /// The bin being filled.
    pub open: OpenBin,
}

impl History {
    /// Add one sample at `t` (s since the segment origin). `t` must not precede the
    /// open bin's start (the caller rejects late samples, see [`History::accepts`]).
    pub fn push(&mut self, t: f64, y: Complex64, resolution_s: f64, per_level: usize) {
        if self.open.n > 0 && t >= self.open.start + resolution_s {
            let closed = self.open.close();
            self.insert(closed, per_level);
            self.open = OpenBin::default();
        }
        if self.open.n == 0 {
            // Bins start on a grid so that equal-width bins stay aligned after gaps.
            self.open.start = (t / resolution_s).floor() * resolution_s;
            self.open.t = t;
        }
        self.open.add(t, y);
    }

    /// Whether a sample at `t` can still be placed (not older than the open bin).
    pub fn accepts(&self, t: f64) -> bool {
        self.open.n == 0 || t >= self.open.start
    }

    fn insert(&mut self, bin: Bin, per_level: usize) {
        let mut carry = Some(bin);
        let mut k = 0;
        while let Some(b) = carry.take() {
            if self.levels.len() <= k {
                self.levels.push(Vec::with_capacity(per_level));
            }
            let level = &mut self.levels[k];
            // Merge the two oldest before pushing, so a level never exceeds its
            // capacity (no reallocation, memory exactly per_level bins).
            if level.len() >= per_level {
                let a = level.remove(0);
                let c = level.remove(0);
                carry = Some(Bin::merge(&a, &c));
            }
            level.push(b);
            k += 1;
        }
    }

    /// Drop bins whose mean time is before `t_min` (older than the window).
    pub fn forget_before(&mut self, t_min: f64) {
        for level in self.levels.iter_mut().rev() {
            let keep_from = level.iter().position(|b| b.t >= t_min);
            match keep_from {
                Some(0) => break,
                Some(i) => {
                    level.drain(..i);
                    break;
                }
                None => level.clear(),
            }
        }
        while self.levels.last().is_some_and(|l| l.is_empty()) && self.levels.len() > 1 {
            self.levels.pop();
        }
    }

    /// All bins oldest first, the open bin last (if it has samples).
    pub fn bins(&self, out: &mut Vec<Bin>) {
        out.clear();
        for level in self.levels.iter().rev() {
            out.extend_from_slice(level);
        }
        if self.open.n > 0 {
            out.push(self.open.close());
        }
    }

    /// The bins newer than `t` (s since the segment origin), newest first, the open
    /// bin included: what arrived since a fit whose newest data were at `t`.
    pub fn newer_than(&self, t: f64) -> impl Iterator<Item = Bin> + '_ {
        let open = (self.open.n > 0).then(|| self.open.close());
        open.into_iter()
            .chain(self.levels.iter().flat_map(|l| l.iter().rev().copied()))
            .take_while(move |b| b.t > t)
    }

    /// Number of samples held.
    pub fn samples(&self) -> u64 {
        self.levels
            .iter()
            .flatten()
            .map(|b| b.n as u64)
            .sum::<u64>()
            + self.open.n as u64
    }

    /// Time of the oldest and newest data, s.
    pub fn span(&self) -> Option<(f64, f64)> {
        let first = self
            .levels
            .iter()
            .rev()
            .find_map(|l| l.first())
            .map(|b| b.t - (3.0 * b.tvar as f64).sqrt());
        let last = if self.open.n > 0 {
            Some(self.open.t + (3.0 * self.open.m2 / self.open.n as f64).sqrt())
        } else {
            self.levels
                .first()
                .and_then(|l| l.last())
                .map(|b| b.t + (3.0 * b.tvar as f64).sqrt())
        };
        match (first, last) {
            (Some(a), Some(b)) => Some((a, b)),
            (None, Some(b)) => Some((
                self.open.t - (3.0 * self.open.m2 / self.open.n as f64).sqrt(),
                b,
            )),
            _ => None,
        }
    }

    /// Heap bytes held (for the memory benchmark; the inline size is the caller's).
    pub fn heap_bytes(&self) -> usize {
        self.levels.capacity() * std::mem::size_of::<Vec<Bin>>()
            + self
                .levels
                .iter()
                .map(|l| l.capacity() * std::mem::size_of::<Bin>())
                .sum::<usize>()
    }

    /// Forget everything (new segment).
    pub fn clear(&mut self) {
        self.levels.clear();
        self.open = OpenBin::default();
    }
}

/// Running-median outlier screen of single samples (a Hampel filter on the complex
/// phasor): the last 7 samples' component-wise median, and a robust running scale of
/// the deviations from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Screen {
    ring: Vec<[f64; 2]>,
    next: usize,
    scale: f64,
}

const SCREEN_LEN: usize = 7;

/// Median of up to 7 values; a branch-free sorting network for the full ring (the
/// per-sample hot path), a sort otherwise.
fn median7(v: &mut [f64]) -> f64 {
    if v.len() == SCREEN_LEN {
        let mut a = [v[0], v[1], v[2], v[3], v[4], v[5], v[6]];
        for (i, j) in MEDIAN7_NET {
            let (x, y) = (a[i], a[j]);
            a[i] = x.min(y);
            a[j] = x.max(y);
        }
        return a[3];
    }
    v.sort_unstable_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A sorting network for 7 values (16 compare-exchanges); the median lands in slot 3.
const MEDIAN7_NET: [(usize, usize); 16] = [
    (0, 6),
    (2, 3),
    (4, 5),
    (0, 2),
    (1, 4),
    (3, 6),
    (0, 1),
    (2, 5),
    (3, 4),
    (1, 2),
    (4, 6),
    (2, 3),
    (4, 5),
    (1, 2),
    (3, 4),
    (5, 6),
];

/// The sorting network of [`median7`] on both components of 7 points at once (the
/// per-sample hot path): one two-lane min/max per compare-exchange, no branches.
#[cfg(target_arch = "x86_64")]
fn median7_pairs(v: &[[f64; 2]]) -> [f64; 2] {
    use std::arch::x86_64::{__m128d, _mm_max_pd, _mm_min_pd, _mm_set_pd, _mm_storeu_pd};
    let mut out = [0.0; 2];
    let v = &v[..SCREEN_LEN];
    // SAFETY: SSE2 is part of every x86_64 CPU (the target's baseline), and the one
    // store writes the 16 bytes of `out`.
    unsafe {
        let [mut a0, mut a1, mut a2, mut a3, mut a4, mut a5, mut a6]: [__m128d; SCREEN_LEN] =
            std::array::from_fn(|i| _mm_set_pd(v[i][1], v[i][0]));
        // The compare-exchanges of MEDIAN7_NET, written out so the seven values stay in
        // registers (a loop over the table indexes an array in memory, and the
        // store-to-load chain through it was most of the screen's cost).
        macro_rules! cx {
            ($x:ident, $y:ident) => {
                let (x, y) = ($x, $y);
                $x = _mm_min_pd(x, y);
                $y = _mm_max_pd(x, y);
            };
        }
        cx!(a0, a6);
        cx!(a2, a3);
        cx!(a4, a5);
        cx!(a0, a2);
        cx!(a1, a4);
        cx!(a3, a6);
        cx!(a0, a1);
        cx!(a2, a5);
        cx!(a3, a4);
        cx!(a1, a2);
        cx!(a4, a6);
        cx!(a2, a3);
        cx!(a4, a5);
        cx!(a1, a2);
        cx!(a3, a4);
        cx!(a5, a6);
        let _ = (a0, a1, a2, a4, a5, a6);
        _mm_storeu_pd(out.as_mut_ptr(), a3);
    }
    out
}

/// The sorting network of [`median7`] on both components of 7 points at once.
#[cfg(not(target_arch = "x86_64"))]
fn median7_pairs(v: &[[f64; 2]]) -> [f64; 2] {
    let mut a: [[f64; 2]; SCREEN_LEN] = [[0.0; 2]; SCREEN_LEN];
    a.copy_from_slice(&v[..SCREEN_LEN]);
    for (i, j) in MEDIAN7_NET {
        let (x, y) = (a[i], a[j]);
        a[i] = [x[0].min(y[0]), x[1].min(y[1])];
        a[j] = [x[0].max(y[0]), x[1].max(y[1])];
    }
    a[3]
}

impl Screen {
    /// Feed a sample; true if it is an outlier (more than `k` robust sigmas from the
    /// running median). Every sample enters the ring so a real step is followed
    /// after a few samples.
    pub fn is_outlier(&mut self, y: Complex64, k: f64) -> bool {
        let full = self.ring.len() == SCREEN_LEN;
        let mut verdict = false;
        if self.ring.len() >= 3 {
            let med = if full {
                let m = median7_pairs(&self.ring);
                Complex64::new(m[0], m[1])
            } else {
                let mut re = [0.0; SCREEN_LEN];
                let mut im = [0.0; SCREEN_LEN];
                let n = self.ring.len();
                for (i, p) in self.ring.iter().enumerate() {
                    re[i] = p[0];
                    im[i] = p[1];
                }
                Complex64::new(median7(&mut re[..n]), median7(&mut im[..n]))
            };
            let dev = (y - med).norm_sqr().sqrt();
            // Floor: 0.5 um pp plus 0.5% of the amplitude (noise-free data).
            let floor = 0.5 + 0.005 * med.norm_sqr().sqrt();
            let scale = self.scale.max(floor / 3.0);
            if full && dev > k * scale {
                verdict = true;
            }
            // Gated update so that outliers do not inflate the scale. 1.2533 * mean
            // |dev| is sigma for a Rayleigh deviation's per-component scale.
            let d = dev.min(3.0 * scale.max(dev.min(floor)));
            if self.scale == 0.0 {
                self.scale = d;
            } else {
                self.scale += 0.05 * (d / 1.2533 - self.scale);
            }
        }
        if full {
            self.ring[self.next] = [y.re, y.im];
            self.next = (self.next + 1) % SCREEN_LEN;
        } else {
            self.ring.push([y.re, y.im]);
        }
        verdict
    }

    /// Heap bytes held (the inline size is the caller's).
    pub fn heap_bytes(&self) -> usize {
        self.ring.capacity() * std::mem::size_of::<[f64; 2]>()
    }

    /// Forget (new segment or long gap).
    pub fn clear(&mut self) {
        self.ring.clear();
        self.next = 0;
        self.scale = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_is_bounded_and_moments_preserved() {
        let mut h = History::default();
        let mut total = Complex64::new(0.0, 0.0);
        let mut tsum = 0.0;
        for i in 0..100_000 {
            let t = i as f64;
            let y = Complex64::new((t * 1e-3).sin(), 1.0);
            h.push(t, y, 15.0, 8);
            total += y;
            tsum += t;
        }
        let mut bins = Vec::new();
        h.bins(&mut bins);
        // 100000 s at 15 s resolution without forgetting: log2 levels only.
        assert!(bins.len() <= 8 * 14, "{}", bins.len());
        assert_eq!(h.samples(), 100_000);
        let n: f64 = bins.iter().map(|b| b.n as f64).sum();
        let mean_t: f64 = bins.iter().map(|b| b.n as f64 * b.t).sum::<f64>() / n;
        assert!((mean_t - tsum / 1e5).abs() < 1e-6 * mean_t);
        let mean_y: Complex64 = bins.iter().map(|b| b.y() * b.n as f64).sum::<Complex64>() / n;
        assert!((mean_y - total / 1e5).norm() < 1e-5);
        h.forget_before(100_000.0 - 7200.0);
        h.bins(&mut bins);
        assert!(bins[0].t >= 100_000.0 - 7200.0);
        assert!(bins.len() <= 8 * 7);
    }

    #[test]
    fn median_network_is_a_median() {
        let mut seed = 3u64;
        for _ in 0..1000 {
            let mut v = [0.0; 7];
            for x in v.iter_mut() {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                *x = (seed >> 40) as f64;
            }
            let mut sorted = v;
            sorted.sort_by(|a, b| a.total_cmp(b));
            // The two-lane network on (v, -v) gives the median and its negative.
            let pairs: Vec<[f64; 2]> = v.iter().map(|&x| [x, -x]).collect();
            assert_eq!(median7_pairs(&pairs), [sorted[3], -sorted[3]]);
            assert_eq!(median7(&mut v), sorted[3]);
        }
    }

    #[test]
    fn screen_flags_spikes_not_steps() {
        let mut s = Screen::default();
        let mut flagged = 0;
        for i in 0..200 {
            let noise = ((i * 7919) % 13) as f64 * 0.1 - 0.6;
            let base = if i < 100 { 50.0 } else { 80.0 };
            let mut y = Complex64::new(base + noise, 10.0 - noise);
            if i == 50 {
                y = Complex64::new(300.0, -200.0);
            }
            if s.is_outlier(y, 6.0) {
                flagged += 1;
                assert!(i == 50 || (100..104).contains(&i), "sample {i}");
            }
        }
        assert!(flagged >= 1);
    }
}
