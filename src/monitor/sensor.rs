//! Sensor validation of one probe (transducer validation, API 670 practice): a
//! validator fed every accepted 1X sample of a running machine that tells a failing
//! probe from a changing shaft. It finds
//!
//! - a **frozen** signal: amplitude and phase identical, bit for bit, for
//!   `sensor.frozen_samples` consecutive samples (a stuck acquisition channel that
//!   repeats its last value);
//! - a **dead** probe: at speed, the amplitude below `sensor.dead_floor_um_pp` for
//!   `sensor.dead_samples` samples in a row, or the sample-to-sample change collapsed
//!   below `sensor.noise_collapse_ratio` times the probe's learnt change for as long
//!   (constant phase with the noise gone: an open or shorted transducer, a saturated
//!   proximitor);
//! - **spikes**: at least `sensor.burst_outliers` of the last
//!   `sensor.burst_window_samples` samples screened as outliers (a loose connector,
//!   electrical interference), more than a vector step gives while the screen follows it;
//! - a **jump**: at speed, the vector of one probe steps by more than
//!   `sensor.jump_sigma` of its learnt noise within one or two samples while the other
//!   probe of the same bearing stays put (a gap or calibration shift of that probe; a
//!   real change of the shaft's 1X vector shows in both probes). The comparison with
//!   the partner is made by the caller (`probe_check`) through [`SensorCheck::step_between`].
//!
//! A suspect probe is healthy again after `sensor.healthy_samples` consecutive
//! plausible samples (not repeated, above the floor, with noise, not screened).
//!
//! This file holds the state (kept per probe by `machine.rs`) and the per-probe logic;
//! it needs nothing of the machine, so the machine state can hold it without a cycle.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::config::SensorConfig;
use super::history::History;
use crate::sample::StampNs;

/// Entries of the ring of recent plausible samples the jump test looks at.
const RING: usize = 8;

/// Learnt sample-to-sample changes needed before the noise-based tests (collapse,
/// jump) are trusted.
const NOISE_WARMUP: u32 = 30;

/// Steady samples before the noise is learnt: the outlier screen needs 7 before it
/// sets any aside.
const SCREEN_WARMUP: u32 = 8;

/// Smallest learnt sample-to-sample change (rms, um pp) for which a collapse of the
/// noise means anything: noise-free (synthetic or heavily filtered) data never
/// "lose" their noise.
const MIN_NOISE_UM_PP: f64 = 0.05;

/// A jump happens within this many sample intervals (the step's sample, and the
/// up to 4 after it that the outlier screen sets aside until it follows the step).
const MAX_STEP_SPACINGS: i64 = 8;

/// Smallest step a jump must have whatever the learnt noise, um pp.
const MIN_JUMP_UM_PP: f64 = 2.0;

/// `1 / n` for the noise average's weights, n up to 32 (a division per sample was a
/// good part of the validator's cost; the values are the divisions', correctly
/// rounded either way).
const INV_N: [f64; 33] = {
    let mut t = [0.0; 33];
    let mut n = 1;
    while n < 33 {
        t[n] = 1.0 / n as f64;
        n += 1;
    }
    t
};

/// Why a probe is suspect (the `suspect_reason` of its status, snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SuspectReason {
    /// The same amplitude and phase, bit for bit, for `sensor.frozen_samples` samples.
    Frozen,
    /// Amplitude below `sensor.dead_floor_um_pp`, or the noise gone, at speed.
    Dead,
    /// A burst of samples screened as outliers.
    Spikes,
    /// A step the other probe of the bearing does not show.
    Jump,
}

impl SuspectReason {
    /// The snake-case key (status, counters).
    pub fn as_str(self) -> &'static str {
        match self {
            SuspectReason::Frozen => "frozen",
            SuspectReason::Dead => "dead",
            SuspectReason::Spikes => "spikes",
            SuspectReason::Jump => "jump",
        }
    }
}

/// A suspect probe: why and since when.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Suspect {
    /// What was seen.
    pub reason: SuspectReason,
    /// First sample of what was seen (start of the frozen run, the step...), ns.
    pub since_ns: StampNs,
    /// When the probe was declared suspect, ns.
    pub declared_ns: StampNs,
}

/// One accepted sample as the validator sees it.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    /// Sample time, ns.
    pub stamp_ns: StampNs,
    /// Amplitude as received, um pp.
    pub amplitude_um_pp: f64,
    /// Phase lag as received, degrees.
    pub phase_lag_deg: f64,
    /// The phasor, um pp (lead convention).
    pub y: Complex64,
    /// The outlier screen set it aside.
    pub screened: bool,
    /// The machine runs steadily at speed (noise, spike and jump tests apply).
    pub steady: bool,
    /// Start of the current steady segment, ns (the jump ring does not reach before).
    pub segment_start_ns: StampNs,
}

/// What one sample showed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Seen {
    /// Nothing new.
    Nothing,
    /// A fault found now (the probe was healthy).
    Fault(Fault),
    /// A suspect probe has had `sensor.healthy_samples` plausible samples.
    Healthy {
        /// Plausible samples in a row.
        samples: u32,
    },
}

/// A fault as found: what, since when, and the figures for the operator's sentence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// What was seen.
    pub reason: SuspectReason,
    /// First sample of it, ns.
    pub since_ns: StampNs,
    /// Samples it has lasted (frozen, dead) or outliers in the window (spikes).
    pub samples: u32,
    /// Amplitude, um pp (frozen: the repeated one; dead: the latest).
    pub amplitude_um_pp: f64,
    /// Phase lag, degrees.
    pub phase_lag_deg: f64,
    /// Dead by lost noise: the latest change and the learnt rms change, um pp.
    pub noise_um_pp: Option<(f64, f64)>,
}

/// A one-probe step waiting for the partner probe's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PendingJump {
    /// Newest sample before the step, ns.
    pub before_ns: StampNs,
    /// First sample after the step, ns.
    pub after_ns: StampNs,
    /// The step, um pp (lead convention, `[re, im]`).
    pub step: [f64; 2],
    /// The step's size over its noise, sigmas.
    pub sigmas: f64,
    /// Samples of this probe left before the candidate is dropped unresolved.
    pub ttl: u32,
}

/// The validator's state for one probe (serialised with the snapshot).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SensorCheck {
    /// Previous sample as received: amplitude (um pp), phase lag (deg).
    last_raw: Option<(f64, f64)>,
    /// Previous phasor, um pp, and whether it was screened.
    last_y: [f64; 2],
    last_screened: bool,
    /// Identical samples in a row, and the first of them, ns.
    repeat_run: u32,
    repeat_since: StampNs,
    /// Samples in a row below the amplitude floor, and the first, ns.
    low_run: u32,
    low_since: StampNs,
    /// Samples in a row whose change collapsed below the learnt noise, and the first.
    quiet_run: u32,
    quiet_since: StampNs,
    /// Learnt mean square sample-to-sample change, um pp^2, and changes learnt.
    noise_ms: f64,
    noise_n: u32,
    /// Screened flags of the latest steady samples, newest in bit 0.
    outlier_bits: u64,
    /// Recent plausible (not screened) steady samples, oldest first: (ns, `[re, im]`).
    ring: Vec<(StampNs, [f32; 2])>,
    /// A step waiting for the partner's verdict.
    pub pending: Option<Box<PendingJump>>,
    /// Plausible samples in a row (counts while suspect).
    healthy_run: u32,
    /// Steady samples seen (the noise is learnt once the screen has filled).
    #[serde(default)]
    steady_seen: u32,
}

impl SensorCheck {
    /// Per-sample rms noise of the probe, um pp (complex), once learnt.
    pub fn noise_um_pp(&self) -> Option<f64> {
        (self.noise_n >= NOISE_WARMUP).then(|| (self.noise_ms / 2.0).sqrt())
    }

    /// Bytes on the heap (the ring).
    pub fn heap_bytes(&self) -> usize {
        self.ring.capacity() * std::mem::size_of::<(StampNs, [f32; 2])>()
            + self
                .pending
                .as_ref()
                .map_or(0, |_| std::mem::size_of::<PendingJump>())
    }

    /// Feed one accepted sample of a running machine; `suspect`: the probe is suspect
    /// now (then only its recovery is followed).
    pub fn observe(&mut self, o: &Observation, cfg: &SensorConfig, suspect: bool) -> Seen {
        let y = [o.y.re, o.y.im];
        let raw = (o.amplitude_um_pp, o.phase_lag_deg);
        let repeated = self.last_raw == Some(raw);
        let d2 = match self.last_raw {
            Some(_) => (o.y - Complex64::new(self.last_y[0], self.last_y[1])).norm_sqr(),
            None => f64::NAN,
        };
        // Runs: identical, below the floor (at speed), noise collapsed (at speed).
        if repeated && self.repeat_run > 0 {
            self.repeat_run += 1;
        } else {
            self.repeat_run = 1;
            self.repeat_since = o.stamp_ns;
        }
        let low = o.steady && o.amplitude_um_pp < cfg.dead_floor_um_pp;
        run(&mut self.low_run, &mut self.low_since, low, o.stamp_ns);
        let learnt = self.noise_n >= NOISE_WARMUP && self.noise_ms > 2.0 * MIN_NOISE_UM_PP.powi(2);
        let ratio2 = cfg.noise_collapse_ratio * cfg.noise_collapse_ratio;
        let quiet = o.steady && learnt && d2 < ratio2 * self.noise_ms;
        run(
            &mut self.quiet_run,
            &mut self.quiet_since,
            quiet,
            o.stamp_ns,
        );
        // A single quiet change happens by chance (about 1 % of samples): a run of 3 is not.
        let plausible = !repeated && !low && self.quiet_run < 3 && !o.screened;
        self.healthy_run = if plausible {
            self.healthy_run.saturating_add(1)
        } else {
            0
        };
        // Learning (healthy, steady, neither this sample nor the last screened), once
        // the outlier screen has filled (it screens nothing before 7 samples).
        if o.steady {
            self.steady_seen = self.steady_seen.saturating_add(1);
        }
        if !suspect
            && o.steady
            && self.steady_seen > SCREEN_WARMUP
            && d2.is_finite()
            && !o.screened
            && !self.last_screened
            && !quiet
        {
            self.noise_n = self.noise_n.saturating_add(1);
            let a = INV_N[self.noise_n.min(32) as usize];
            // Winsorised once learnt, so a step does not inflate the noise.
            let d2c = if learnt {
                d2.min(9.0 * self.noise_ms)
            } else {
                d2
            };
            self.noise_ms += a * (d2c - self.noise_ms);
        }
        if o.steady {
            self.outlier_bits = (self.outlier_bits << 1) | u64::from(o.screened);
        }
        self.last_raw = Some(raw);
        self.last_y = y;
        self.last_screened = o.screened;
        if suspect {
            if self.healthy_run >= cfg.healthy_samples.max(1) {
                let samples = self.healthy_run;
                self.reset_runs();
                return Seen::Healthy { samples };
            }
            return Seen::Nothing;
        }
        if let Some(f) = self.fault(o, cfg, d2) {
            self.reset_runs();
            return Seen::Fault(f);
        }
        self.follow_steps(o, cfg);
        Seen::Nothing
    }

    /// A fault the runs and the outlier window show now, most specific first.
    fn fault(&self, o: &Observation, cfg: &SensorConfig, d2: f64) -> Option<Fault> {
        let base = Fault {
            reason: SuspectReason::Frozen,
            since_ns: self.repeat_since,
            samples: self.repeat_run,
            amplitude_um_pp: o.amplitude_um_pp,
            phase_lag_deg: o.phase_lag_deg,
            noise_um_pp: None,
        };
        if cfg.frozen_samples > 0 && self.repeat_run >= cfg.frozen_samples {
            return Some(base);
        }
        if cfg.dead_samples > 0 && self.low_run >= cfg.dead_samples {
            return Some(Fault {
                reason: SuspectReason::Dead,
                since_ns: self.low_since,
                samples: self.low_run,
                ..base
            });
        }
        if cfg.dead_samples > 0 && self.quiet_run >= cfg.dead_samples {
            return Some(Fault {
                reason: SuspectReason::Dead,
                since_ns: self.quiet_since,
                samples: self.quiet_run,
                noise_um_pp: Some((d2.max(0.0).sqrt(), self.noise_ms.sqrt())),
                ..base
            });
        }
        let w = cfg.burst_window_samples.min(64);
        let mask = if w >= 64 { u64::MAX } else { (1u64 << w) - 1 };
        let spikes = (self.outlier_bits & mask).count_ones();
        if cfg.burst_outliers > 0 && spikes >= cfg.burst_outliers {
            return Some(Fault {
                reason: SuspectReason::Spikes,
                since_ns: o.stamp_ns,
                samples: spikes,
                ..base
            });
        }
        None
    }

    /// The ring of plausible steady samples and a one-probe step candidate in it: the
    /// mean of the 2 newest against the mean of the 3 before the one in between, each
    /// group consistent within its noise, the step above `sensor.jump_sigma` sigmas.
    fn follow_steps(&mut self, o: &Observation, cfg: &SensorConfig) {
        if !o.steady || o.screened {
            return;
        }
        // Plain loops, not iterator chains: this runs for every steady sample.
        let start = o.segment_start_ns;
        let ring = &mut self.ring;
        if ring.iter().any(|e| e.0 < start) {
            ring.retain(|e| e.0 >= start);
        }
        let entry = (o.stamp_ns, [o.y.re as f32, o.y.im as f32]);
        if ring.len() == RING {
            ring.copy_within(1.., 0);
            ring[RING - 1] = entry;
        } else {
            ring.push(entry);
        }
        if let Some(p) = self.pending.as_mut() {
            p.ttl = p.ttl.saturating_sub(1);
            if p.ttl == 0 {
                self.settle_step();
            }
            return;
        }
        let (Some(sigma), true) = (self.noise_um_pp(), cfg.jump_sigma > 0.0) else {
            return;
        };
        let n = self.ring.len();
        if n < 6 {
            return;
        }
        let r = &self.ring[n - 6..];
        let (pre, post) = ([r[0], r[1], r[2]], [r[4], r[5]]);
        let c = |e: (StampNs, [f32; 2])| (e.1[0] as f64, e.1[1] as f64);
        let (p0, p1, p2, q0, q1) = (c(pre[0]), c(pre[1]), c(pre[2]), c(post[0]), c(post[1]));
        // The sums in the order (and from the zero) of `Iterator::sum`, bit for bit.
        let pre_mean = (
            ((0.0 + p0.0) + p1.0 + p2.0) / 3.0,
            ((0.0 + p0.1) + p1.1 + p2.1) / 3.0,
        );
        // Halving is exact: a product by 0.5 is the quotient by 2.
        let post_mean = (((0.0 + q0.0) + q1.0) * 0.5, ((0.0 + q0.1) + q1.1) * 0.5);
        let step = Complex64::new(post_mean.0 - pre_mean.0, post_mean.1 - pre_mean.1);
        let floor = (cfg.jump_sigma * sigma).max(MIN_JUMP_UM_PP);
        // Squared distances, no square root. The usual sample (no step, or a NaN one)
        // is settled by the step's size alone, before the other tests.
        let big = step.norm_sqr() > floor * floor;
        if !big {
            return;
        }
        let d2 =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0) * (a.0 - b.0) + (a.1 - b.1) * (a.1 - b.1);
        let lim = 9.0 * sigma * sigma;
        let pre_ok = [p0, p1, p2].iter().all(|&p| d2(p, pre_mean) <= lim);
        let post_ok = d2(q0, q1) <= 16.0 * sigma * sigma;
        // Within a couple of samples (and the few the screen sets aside after a
        // step), not across a silence: the vector moves over a gap.
        let dt = (pre[2].0 - pre[0].0) / 2;
        let sudden = post[0].0.saturating_sub(pre[2].0) <= MAX_STEP_SPACINGS * dt.max(1);
        if post_mean.0 * post_mean.0 + post_mean.1 * post_mean.1
            < cfg.dead_floor_um_pp * cfg.dead_floor_um_pp
        {
            return; // a fall to nothing is a dead probe, found by its own test
        }
        if sudden && pre_ok && post_ok {
            let size = step.norm();
            self.pending = Some(Box::new(PendingJump {
                before_ns: pre[2].0,
                after_ns: post[0].0,
                step: [step.re, step.im],
                sigmas: size / sigma,
                ttl: RING as u32,
            }));
        }
    }

    /// The pending step is decided (either way): forget it and the samples before it,
    /// so the same step is not found again.
    pub fn settle_step(&mut self) {
        if let Some(p) = self.pending.take() {
            self.ring.retain(|e| e.0 >= p.after_ns);
        }
    }

    /// How far this probe moved across `(before_ns, after_ns)`: the mean of its up to 3
    /// newest plausible samples at or before `before_ns` against the mean of its first 2
    /// at or after `after_ns`, um pp, with its noise (None: not enough samples either
    /// side yet, or the noise not learnt).
    pub fn step_between(&self, before_ns: StampNs, after_ns: StampNs) -> Option<(f64, f64)> {
        let sigma = self.noise_um_pp()?;
        let c = |e: &(StampNs, [f32; 2])| Complex64::new(e.1[0] as f64, e.1[1] as f64);
        let pre: Vec<Complex64> = self
            .ring
            .iter()
            .filter(|e| e.0 <= before_ns)
            .map(c)
            .collect();
        let post: Vec<Complex64> = self
            .ring
            .iter()
            .filter(|e| e.0 >= after_ns)
            .map(c)
            .collect();
        if pre.is_empty() || post.len() < 2 {
            return None;
        }
        let pre = &pre[pre.len().saturating_sub(3)..];
        let a = pre.iter().sum::<Complex64>() / pre.len() as f64;
        let b = (post[0] + post[1]) / 2.0;
        Some(((b - a).norm(), sigma))
    }

    /// Whether this probe can be judged against a partner now (steady samples reach
    /// back before `before_ns`).
    pub fn reaches_before(&self, before_ns: StampNs) -> bool {
        self.ring.first().is_some_and(|e| e.0 <= before_ns)
    }

    /// Forget the runs, the outlier window, the ring and any pending step (a fault was
    /// declared, or the probe is healthy again); the learnt noise stays.
    fn reset_runs(&mut self) {
        self.repeat_run = 0;
        self.low_run = 0;
        self.quiet_run = 0;
        self.outlier_bits = 0;
        self.healthy_run = 0;
        self.ring.clear();
        self.pending = None;
    }
}

/// One sample of a run of samples with a property (`on`): counted, with the stamp of
/// its first, or ended.
fn run(count: &mut u32, since: &mut StampNs, on: bool, stamp: StampNs) {
    if !on {
        *count = 0;
        return;
    }
    if *count == 0 {
        *since = stamp;
    }
    *count = count.saturating_add(1);
}

/// Drops the data of `h` from `t` on (s since the segment origin): every bin whose
/// newest sample may be at or after `t`, so a frozen or dead span does not stay in the
/// fit's history (bins that straddle `t` go too).
pub fn forget_since(h: &mut History, t: f64) {
    let end = |b: &super::history::Bin| b.t + (3.0 * b.tvar as f64).sqrt();
    for level in h.levels.iter_mut() {
        if let Some(i) = level.iter().position(|b| end(b) >= t) {
            level.truncate(i);
        }
    }
    if h.open.n > 0 {
        let spread = (3.0 * h.open.m2 / h.open.n as f64).max(0.0).sqrt();
        if h.open.t + spread >= t || h.open.start >= t {
            h.open = Default::default();
        }
    }
}

/// `HH:MM` UTC of a stamp (the operator's clock in the sentences).
pub(super) fn clock(stamp_ns: StampNs) -> String {
    chrono::DateTime::from_timestamp_nanos(stamp_ns)
        .format("%H:%M")
        .to_string()
}

/// Phase lag wrapped to [0, 360) degrees.
fn lag360(deg: f64) -> f64 {
    deg.rem_euclid(360.0)
}

/// The operator's sentence for a probe found suspect (`cfg`: the thresholds it names).
pub(super) fn suspect_message(machine: &str, probe: &str, f: &Fault, cfg: &SensorConfig) -> String {
    let floor = cfg.dead_floor_um_pp;
    let since = clock(f.since_ns);
    let tail = "left out of the spiral fit until it is plausible again";
    match (f.reason, f.noise_um_pp) {
        (SuspectReason::Frozen, _) => format!(
            "Probe {machine}/{probe} repeats {:.1} um pp at {:.0} deg for {} samples since {since} UTC: frozen signal; {tail}.",
            f.amplitude_um_pp,
            lag360(f.phase_lag_deg),
            f.samples
        ),
        (SuspectReason::Dead, Some((now, learnt))) => format!(
            "Probe {machine}/{probe} has lost its noise since {since} UTC: {} samples changed by at most {now:.3} um pp where it used to change by {learnt:.2} um pp rms: dead probe or stuck signal; {tail}.",
            f.samples
        ),
        (SuspectReason::Dead, None) => format!(
            "Probe {machine}/{probe} reads {:.2} um pp, below the {floor} um pp floor, for {} samples since {since} UTC at speed: dead probe; {tail}.",
            f.amplitude_um_pp, f.samples
        ),
        (SuspectReason::Spikes, _) => format!(
            "Probe {machine}/{probe} gave {} spikes (samples screened as outliers) in its last {} samples up to {since} UTC: burst of spikes; {tail}.",
            f.samples, cfg.burst_window_samples
        ),
        (SuspectReason::Jump, _) => {
            format!("Probe {machine}/{probe} jumped at {since} UTC; {tail}.")
        }
    }
}

/// The operator's sentence for a one-probe jump: the step (size, angle), when, and
/// how little the partner moved, um pp.
pub(super) fn jump_message(
    machine: &str,
    probe: &str,
    partner: &str,
    j: &PendingJump,
    partner_step: f64,
) -> String {
    let step = Complex64::new(j.step[0], j.step[1]);
    format!(
        "Probe {machine}/{probe} jumped {:.1} um pp at {:.0} deg at {} UTC ({:.0} sigma) while {partner} of the same bearing moved {partner_step:.1} um pp: a probe fault, not a change of the shaft's vibration; its history restarts and it is left out of the spiral fit until it is plausible again.",
        step.norm(),
        lag360((-step.arg()).to_degrees()),
        clock(j.after_ns),
        j.sigmas
    )
}

/// The operator's sentence for a probe healthy again after `samples` plausible ones.
pub(super) fn healthy_message(
    machine: &str,
    probe: &str,
    was: SuspectReason,
    samples: u32,
) -> String {
    let what = match was {
        SuspectReason::Frozen => "a frozen signal",
        SuspectReason::Dead => "a dead signal",
        SuspectReason::Spikes => "a burst of spikes",
        SuspectReason::Jump => "a jump",
    };
    format!(
        "Probe {machine}/{probe} is plausible again after {what}: {samples} good samples in a row; back in the spiral fit."
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    const SEC: i64 = 1_000_000_000;
    const T0: i64 = 1_765_584_000_000_000_000;

    /// Feeds `n` samples at 10 s from sample `k0` on: `f(k)` gives the phasor and
    /// whether it was screened. Returns what was seen, with the sample index.
    fn feed(
        c: &mut SensorCheck,
        cfg: &SensorConfig,
        suspect: &mut bool,
        k0: i64,
        n: i64,
        mut f: impl FnMut(i64) -> (Complex64, bool),
    ) -> Vec<(i64, Seen)> {
        let mut out = Vec::new();
        for k in k0..k0 + n {
            let (y, screened) = f(k);
            let o = Observation {
                stamp_ns: T0 + k * 10 * SEC,
                amplitude_um_pp: y.norm(),
                phase_lag_deg: -y.arg().to_degrees(),
                y,
                screened,
                steady: true,
                segment_start_ns: T0,
            };
            let seen = c.observe(&o, cfg, *suspect);
            match seen {
                Seen::Fault(_) => *suspect = true,
                Seen::Healthy { .. } => *suspect = false,
                Seen::Nothing => continue,
            }
            out.push((k, seen));
        }
        out
    }

    fn noisy(rng: &mut StdRng, base: Complex64, sigma: f64) -> Complex64 {
        base + Complex64::new(
            rng.random_range(-1.0..1.0) * sigma * 1.7,
            rng.random_range(-1.0..1.0) * sigma * 1.7,
        )
    }

    #[test]
    fn the_table_of_weights_is_the_divisions() {
        for n in 1..=32u32 {
            assert_eq!(INV_N[n as usize].to_bits(), (1.0 / f64::from(n)).to_bits());
        }
    }

    #[test]
    fn frozen_is_found_after_its_run_and_healthy_again_after_plausible_samples() {
        let cfg = SensorConfig::default();
        let mut c = SensorCheck::default();
        let mut rng = StdRng::seed_from_u64(1);
        let base = Complex64::new(40.0, -20.0);
        let mut sus = false;
        let seen = feed(&mut c, &cfg, &mut sus, 0, 100, |_| {
            (noisy(&mut rng, base, 0.4), false)
        });
        assert!(seen.is_empty(), "{seen:?}");
        let stuck = noisy(&mut rng, base, 0.4);
        let seen = feed(&mut c, &cfg, &mut sus, 100, 40, |_| (stuck, false));
        // The first repeat of the run is sample 100: the 20th identical one is 119.
        assert_eq!(seen.len(), 1, "{seen:?}");
        let (k, Seen::Fault(f)) = seen[0] else {
            panic!("{seen:?}")
        };
        assert_eq!((k, f.reason, f.samples), (119, SuspectReason::Frozen, 20));
        assert_eq!(f.since_ns, T0 + 100 * 10 * SEC);
        let seen = feed(&mut c, &cfg, &mut sus, 140, 60, |_| {
            (noisy(&mut rng, base, 0.4), false)
        });
        assert_eq!(seen.len(), 1, "{seen:?}");
        assert_eq!(seen[0], (169, Seen::Healthy { samples: 30 }));
        assert!(!sus);
    }

    #[test]
    fn a_probe_near_zero_or_without_noise_is_dead() {
        let cfg = SensorConfig::default();
        let mut rng = StdRng::seed_from_u64(2);
        let base = Complex64::new(40.0, -20.0);
        // Below the floor (with noise of its own: not frozen).
        let mut c = SensorCheck::default();
        let mut sus = false;
        feed(&mut c, &cfg, &mut sus, 0, 100, |_| {
            (noisy(&mut rng, base, 0.4), false)
        });
        let seen = feed(&mut c, &cfg, &mut sus, 100, 30, |_| {
            (noisy(&mut rng, Complex64::new(0.08, 0.04), 0.02), false)
        });
        let (k, Seen::Fault(f)) = seen[0] else {
            panic!("{seen:?}")
        };
        assert_eq!(
            (k, f.reason, f.noise_um_pp),
            (119, SuspectReason::Dead, None)
        );
        // Constant phase, the noise gone (changes of 1e-3 um pp where it was ~0.5).
        let mut c = SensorCheck::default();
        let mut sus = false;
        feed(&mut c, &cfg, &mut sus, 0, 100, |_| {
            (noisy(&mut rng, base, 0.4), false)
        });
        let seen = feed(&mut c, &cfg, &mut sus, 100, 30, |k| {
            (base * (1.0 + 1e-5 * (k % 3) as f64), false)
        });
        // The first quiet change is 100 -> 101: the 20th is at 120.
        let (k, Seen::Fault(f)) = seen[0] else {
            panic!("{seen:?}")
        };
        assert_eq!((k, f.reason), (120, SuspectReason::Dead));
        let (now, learnt) = f.noise_um_pp.unwrap();
        assert!(now < 1e-2 && learnt > 0.3, "{now} {learnt}");
        // Noise-free data never lose their noise.
        let mut c = SensorCheck::default();
        let mut sus = false;
        let seen = feed(&mut c, &cfg, &mut sus, 0, 200, |k| {
            (base * Complex64::from_polar(1.0, 1e-6 * k as f64), false)
        });
        assert!(seen.is_empty(), "{seen:?}");
    }

    #[test]
    fn a_burst_of_spikes_is_found_but_not_a_few_outliers_or_a_step() {
        let cfg = SensorConfig::default();
        let mut c = SensorCheck::default();
        let mut sus = false;
        let mut rng = StdRng::seed_from_u64(3);
        let base = Complex64::new(40.0, -20.0);
        // 2 % scattered outliers and a step the screen follows after 4: nothing.
        let seen = feed(&mut c, &cfg, &mut sus, 0, 300, |k| {
            (
                noisy(&mut rng, base, 0.4),
                k % 50 == 7 || (200..204).contains(&k),
            )
        });
        assert!(seen.is_empty(), "{seen:?}");
        // Every other sample a spike: found once 10 are in the window of 30.
        let seen = feed(&mut c, &cfg, &mut sus, 300, 30, |k| {
            (noisy(&mut rng, base, 0.4), k % 2 == 0)
        });
        let (k, Seen::Fault(f)) = seen[0] else {
            panic!("{seen:?}")
        };
        assert_eq!((k, f.reason, f.samples), (318, SuspectReason::Spikes, 10));
    }

    #[test]
    fn a_step_waits_for_the_partner_and_the_partner_measures_its_own() {
        let cfg = SensorConfig::default();
        let (mut a, mut b) = (SensorCheck::default(), SensorCheck::default());
        let mut rng = StdRng::seed_from_u64(4);
        let base = Complex64::new(40.0, -20.0);
        let (mut sa, mut sb) = (false, false);
        for k in 0..100 {
            feed(&mut a, &cfg, &mut sa, k, 1, |_| {
                (noisy(&mut rng, base, 0.4), false)
            });
            feed(&mut b, &cfg, &mut sb, k, 1, |_| {
                (noisy(&mut rng, base, 0.4), false)
            });
        }
        assert!(a.pending.is_none());
        let stepped = base + Complex64::new(0.0, 10.0);
        for k in 100..104 {
            feed(&mut a, &cfg, &mut sa, k, 1, |_| {
                (noisy(&mut rng, stepped, 0.4), false)
            });
            feed(&mut b, &cfg, &mut sb, k, 1, |_| {
                (noisy(&mut rng, base, 0.4), false)
            });
        }
        let j = *a
            .pending
            .clone()
            .expect("a step of 10 um pp at 0.4 um noise is a candidate");
        assert!((j.step[1] - 10.0).abs() < 1.5 && j.sigmas > 8.0, "{j:?}");
        let (moved, sigma) = b.step_between(j.before_ns, j.after_ns).unwrap();
        assert!(moved < 4.0 * sigma, "{moved} {sigma}");
        assert!(b.pending.is_none());
        let (self_moved, _) = a.step_between(j.before_ns, j.after_ns).unwrap();
        assert!((self_moved - 10.0).abs() < 1.5, "{self_moved}");
    }

    #[test]
    fn forgetting_drops_the_bins_from_a_time_on() {
        let mut h = History::default();
        for k in 0..400 {
            h.push(k as f64 * 10.0, Complex64::new(k as f64, 0.0), 15.0, 8);
        }
        let before = h.samples();
        forget_since(&mut h, 3800.0);
        let mut bins = Vec::new();
        h.bins(&mut bins);
        assert!(bins.iter().all(|b| b.t < 3800.0), "{bins:?}");
        assert!(
            h.samples() < before && h.samples() >= 300,
            "{}",
            h.samples()
        );
        forget_since(&mut h, -1.0);
        assert_eq!(h.samples(), 0);
    }
}
