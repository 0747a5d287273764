//! Tuning of the sensor validation: the `[sensor]` table of a machine file (see
//! `monitor/sensor.rs` for what each check sees).

use serde::{Deserialize, Serialize};

use super::{ConfigError, check_nonneg, err};

/// Sensor validation per probe (`[sensor]`, see `sensor.rs`): frozen, dead, spiking
/// and jumping probes are left out of the fit. A count of 0 turns its test off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Identical amplitude and phase for this many consecutive samples is a frozen
    /// signal (20: reported 190 s after the freeze at 10 s sampling).
    pub frozen_samples: u32,
    /// At speed, an amplitude below this is implausibly near zero (a dead probe), um pp.
    pub dead_floor_um_pp: f64,
    /// Samples in a row below the floor, or with the noise collapsed, that make a
    /// dead probe.
    pub dead_samples: u32,
    /// The noise has collapsed when a sample differs from the previous one by less
    /// than this fraction of the probe's learnt rms sample-to-sample change.
    pub noise_collapse_ratio: f64,
    /// Window of the spike count, samples (at most 64).
    pub burst_window_samples: u32,
    /// This many samples screened as outliers within the window are a burst of spikes.
    pub burst_outliers: u32,
    /// A step of one probe larger than this many of its noise sigmas, within one or
    /// two samples, while the other probe of its bearing stays put, is a probe jump
    /// (0: off).
    pub jump_sigma: f64,
    /// A suspect probe is healthy again after this many plausible samples in a row.
    pub healthy_samples: u32,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            frozen_samples: 20,
            dead_floor_um_pp: 0.25,
            dead_samples: 20,
            noise_collapse_ratio: 0.1,
            burst_window_samples: 30,
            burst_outliers: 10,
            jump_sigma: 8.0,
            healthy_samples: 30,
        }
    }
}

impl SensorConfig {
    /// Validate the `[sensor]` table; `o` names the file.
    pub(super) fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let s = self;
        for (field, n) in [
            ("sensor.frozen_samples", s.frozen_samples),
            ("sensor.dead_samples", s.dead_samples),
        ] {
            if n == 1 {
                return Err(err(
                    o,
                    field,
                    "must be 0 (off) or at least 2 samples, got 1",
                ));
            }
        }
        check_nonneg(o, "sensor.dead_floor_um_pp", s.dead_floor_um_pp)?;
        if !(s.noise_collapse_ratio.is_finite() && (0.0..1.0).contains(&s.noise_collapse_ratio)) {
            return Err(err(
                o,
                "sensor.noise_collapse_ratio",
                format!("must be in [0, 1), got {}", s.noise_collapse_ratio),
            ));
        }
        if !(1..=64).contains(&s.burst_window_samples) {
            return Err(err(
                o,
                "sensor.burst_window_samples",
                format!(
                    "must be between 1 and 64 samples, got {}",
                    s.burst_window_samples
                ),
            ));
        }
        if s.burst_outliers > s.burst_window_samples {
            return Err(err(
                o,
                "sensor.burst_outliers",
                format!(
                    "must not exceed sensor.burst_window_samples ({}), got {}",
                    s.burst_window_samples, s.burst_outliers
                ),
            ));
        }
        if !(s.jump_sigma == 0.0 || (s.jump_sigma.is_finite() && s.jump_sigma >= 4.0)) {
            return Err(err(
                o,
                "sensor.jump_sigma",
                format!(
                    "must be 0 (off) or a finite number >= 4 sigmas, got {}",
                    s.jump_sigma
                ),
            ));
        }
        if s.healthy_samples == 0 {
            return Err(err(
                o,
                "sensor.healthy_samples",
                "must be at least 1 sample, got 0",
            ));
        }
        Ok(())
    }
}
