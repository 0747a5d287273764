//! Tuning of the trend classification and of the change-point (step) detection: the
//! `[trend]` and `[change]` tables of a machine file. Defaults are the values the
//! README's operator section states.

use serde::{Deserialize, Serialize};

use super::{ConfigError, check_nonneg, check_pos, err};

/// Trend classification (`[trend]`): what counts as a material spiral, and when the
/// measured inputs enter the fit as covariates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrendConfig {
    /// Arc the fitted spiral must have swept over the fit window before it can be
    /// called a spiral (and warned of), degrees.
    pub rotation_arc_deg: f64,
    /// ... and its rotation rate must be this many standard deviations clear of zero.
    pub rotation_z: f64,
    /// Material growth: the spiral radius must have grown within the window by this
    /// many noise sigmas (per sample and component) of the probe, ...
    pub growth_noise_sigmas: f64,
    /// ... and by this fraction of the probe's fixed point |X0|, ...
    pub growth_rel_x0: f64,
    /// ... and by at least this much, um pp.
    pub growth_min_um_pp: f64,
    /// For this long after a change point a trend without rotation is reported as
    /// the step it follows, s.
    pub step_memory_s: f64,
    /// The oil inlet temperature enters the fit as a covariate when its standard
    /// deviation over the window is at least this, degC.
    pub oil_covariate_min_c: f64,
    /// The speed enters the fit as a covariate when its standard deviation over the
    /// window is at least this, rpm.
    pub speed_covariate_min_rpm: f64,
}

impl Default for TrendConfig {
    fn default() -> Self {
        TrendConfig {
            rotation_arc_deg: 45.0,
            rotation_z: 1.96,
            growth_noise_sigmas: 4.0,
            growth_rel_x0: 0.05,
            growth_min_um_pp: 2.0,
            step_memory_s: 3600.0,
            oil_covariate_min_c: 0.25,
            speed_covariate_min_rpm: 3.0,
        }
    }
}

impl TrendConfig {
    /// Validate the `[trend]` table; `o` names the file.
    pub(super) fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let t = self;
        if !(t.rotation_arc_deg.is_finite()
            && t.rotation_arc_deg > 0.0
            && t.rotation_arc_deg <= 720.0)
        {
            return Err(err(
                o,
                "trend.rotation_arc_deg",
                format!("must be in (0, 720] degrees, got {}", t.rotation_arc_deg),
            ));
        }
        if !(t.rotation_z.is_finite() && (1.0..=6.0).contains(&t.rotation_z)) {
            return Err(err(
                o,
                "trend.rotation_z",
                format!(
                    "must be in [1, 6] standard deviations, got {}",
                    t.rotation_z
                ),
            ));
        }
        check_nonneg(o, "trend.growth_noise_sigmas", t.growth_noise_sigmas)?;
        if !(t.growth_rel_x0.is_finite() && (0.0..=1.0).contains(&t.growth_rel_x0)) {
            return Err(err(
                o,
                "trend.growth_rel_x0",
                format!("must be in [0, 1], got {}", t.growth_rel_x0),
            ));
        }
        check_nonneg(o, "trend.growth_min_um_pp", t.growth_min_um_pp)?;
        check_nonneg(o, "trend.step_memory_s", t.step_memory_s)?;
        check_pos(o, "trend.oil_covariate_min_c", t.oil_covariate_min_c)?;
        check_pos(
            o,
            "trend.speed_covariate_min_rpm",
            t.speed_covariate_min_rpm,
        )?;
        Ok(())
    }
}

/// Change points and vector-change events (`[change]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChangeConfig {
    /// Recent data the step test looks at, s.
    pub window_s: f64,
    /// Data a step needs before it, s.
    pub min_before_s: f64,
    /// Data a step needs after it before it is declared, s.
    pub min_after_s: f64,
    /// Likelihood-ratio threshold of the step test (chi-square units of the probe's
    /// noise): a jump must explain this much more than a smooth local trend.
    pub threshold: f64,
    /// Smallest step declared, um pp.
    pub min_step_um_pp: f64,
    /// The smooth trend plus the jump must fit the local data this well (residual
    /// chi-square per degree of freedom at most this), else the motion is not a step.
    pub max_misfit: f64,
    /// After a change point the spiral level may rise but not fall for this long, s
    /// (the new fit needs data before it can judge a spiral going on through the
    /// step).
    pub hold_s: f64,
    /// A drift is reported once the fitted vector moved this far from where it was
    /// last reported, um pp.
    pub report_drift_um_pp: f64,
    /// At most one vector-change event per machine per this interval, s (what is held
    /// back is told, summed, with the next).
    pub report_interval_s: f64,
}

impl Default for ChangeConfig {
    fn default() -> Self {
        ChangeConfig {
            window_s: 900.0,
            min_before_s: 300.0,
            min_after_s: 60.0,
            threshold: 50.0,
            min_step_um_pp: 3.0,
            max_misfit: 4.0,
            hold_s: 1800.0,
            report_drift_um_pp: 10.0,
            report_interval_s: 3600.0,
        }
    }
}

impl ChangeConfig {
    /// Validate the `[change]` table; `o` names the file.
    pub(super) fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let c = self;
        check_pos(o, "change.window_s", c.window_s)?;
        check_pos(o, "change.min_before_s", c.min_before_s)?;
        check_pos(o, "change.min_after_s", c.min_after_s)?;
        if c.min_before_s + c.min_after_s > c.window_s {
            return Err(err(
                o,
                "change.window_s",
                format!(
                    "must hold change.min_before_s + change.min_after_s ({}), got {}",
                    c.min_before_s + c.min_after_s,
                    c.window_s
                ),
            ));
        }
        check_pos(o, "change.threshold", c.threshold)?;
        check_pos(o, "change.min_step_um_pp", c.min_step_um_pp)?;
        check_pos(o, "change.max_misfit", c.max_misfit)?;
        check_nonneg(o, "change.hold_s", c.hold_s)?;
        check_pos(o, "change.report_drift_um_pp", c.report_drift_um_pp)?;
        check_nonneg(o, "change.report_interval_s", c.report_interval_s)?;
        Ok(())
    }
}
