//! Machine configuration (`config/machines/*.toml`): identity, probes, thresholds and the
//! tuning of the fit and the levels. Every field is documented with units in
//! `config/machines/README.md`; validation errors name the file and the field.
//!
//! The Monitor never reads files: the shell reads the text, calls
//! [`MachineConfig::from_toml_str`], loads the rotor model named by
//! [`MachineConfig::model`] itself and hands the Monitor a `Predictor`.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

mod detect;
mod diagnosis;
mod sensor;

pub use detect::{ChangeConfig, TrendConfig};
pub use diagnosis::DiagnosisConfig;
pub use sensor::SensorConfig;

/// A configuration error: one sentence naming the file (origin), the field and what is
/// wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: field `{}`: {}.", .origin, .field, .message.trim_end_matches('.'))]
pub struct ConfigError {
    /// Where the text came from (file path or a label such as `"<embedded>"`).
    pub origin: String,
    /// Dotted field path (`"levels.on_delay_s"`, `"probes[3].angle_deg"`), or the TOML
    /// location when the text does not parse.
    pub field: String,
    /// What is wrong, without the origin and field.
    pub message: String,
}

/// The machine's real sense of rotation in the (h, v, z) frame of PHYSICS.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Rotation {
    /// Shaft turns from +h toward +v (the positive sense of the code).
    HToV,
    /// Shaft turns from +v toward +h (the model mirrors its coordinates).
    VToH,
}

/// One vibration probe of a machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Probe id as it appears in the samples, e.g. `"B8X"`.
    pub id: String,
    /// Bearing tag of the rotor model the probe sits at (the node follows from the
    /// model); give this or `node`.
    #[serde(default)]
    pub bearing: Option<String>,
    /// Model node the probe reads, when it is not at a bearing; give this or `bearing`.
    #[serde(default)]
    pub node: Option<usize>,
    /// Probe angle from +h toward +v, degrees (it reads `cos(a) h + sin(a) v`).
    pub angle_deg: f64,
}

/// Tuning of the spiral fit (PHYSICS.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitConfig {
    /// Length of the data window the fit sees, s. Older data are forgotten.
    pub window_s: f64,
    /// Width of the finest history bins, s (recent data); older bins double in width
    /// level by level.
    pub resolution_s: f64,
    /// Bins kept per resolution level (memory per probe ~ 24 B x this x levels).
    pub bins_per_level: usize,
    /// Trace time between evaluations, s, on a grid of this interval (the fit is not
    /// redone on every sample): the step test, the model comparison and the level
    /// logic run at each; the spiral is refitted at each while anything is going on.
    pub refit_interval_s: f64,
    /// On a quiet machine (level normal, no increasing spiral, no recent change
    /// point) the spiral is refitted at least this often, s, and sooner as soon as the
    /// newest data leave the last fit's projection by more than the noise.
    pub quiet_refit_s: f64,
    /// Data span a segment needs before it is fitted at all, s.
    pub min_fit_s: f64,
    /// Smallest arc the spiral must have turned through the window before a rotation
    /// (period, direction) is claimed, degrees: a floor against degenerate fits; the
    /// claim itself rests on `rotation_z`.
    pub min_arc_deg: f64,
    /// A rotation is claimed as soon as the fit's interval on the rotation rate,
    /// +- this many standard deviations, excludes zero (1.96: 95 % confidence).
    pub rotation_z: f64,
    /// Single samples farther than this many robust sigmas from the running median of
    /// their probe are screened out as outliers.
    pub outlier_sigma: f64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            window_s: 7200.0,
            resolution_s: 15.0,
            bins_per_level: 8,
            refit_interval_s: 60.0,
            quiet_refit_s: 600.0,
            min_fit_s: 600.0,
            min_arc_deg: 30.0,
            rotation_z: 1.96,
            outlier_sigma: 6.0,
        }
    }
}

/// Level logic (INTERFACES.md "Levels"): delays, deadband, horizon.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LevelConfig {
    /// A higher level must hold this long before it is raised, s.
    pub on_delay_s: f64,
    /// A lower level must hold this long before the level drops, s.
    pub off_delay_s: f64,
    /// Hysteresis on the growth test: once raised, warning holds while the growth
    /// rate's z-score stays above 1.96 minus this, sigmas.
    pub deadband_sigma: f64,
    /// Hysteresis on amplitudes: an alarm raised at the alert amplitude holds down to
    /// this many percent below it, %.
    pub deadband_pct: f64,
    /// Alarm when the danger amplitude is projected within this horizon, s.
    pub horizon_s: f64,
    /// Physical floor on "growing", s: a growth rate whose interval excludes zero
    /// counts as growth (warning) only when the amplitude would double
    /// (`ln 2 / alpha <= growth_horizon_s`) or reach the danger amplitude within this
    /// time. Once at warning the doubling test holds down to twice this time
    /// (hysteresis). A steady spiral fits rates of order 1e-6 1/s (doubling in days)
    /// that are statistically but not physically significant; without this floor
    /// they chatter watch -> warning -> watch.
    pub growth_horizon_s: f64,
    /// At most one diagnosis update (reason `diagnosis`) per this interval per
    /// machine, counted from its last spiral event, s.
    pub diagnosis_interval_s: f64,
}

impl Default for LevelConfig {
    fn default() -> Self {
        LevelConfig {
            on_delay_s: 300.0,
            off_delay_s: 600.0,
            deadband_sigma: 0.5,
            deadband_pct: 5.0,
            horizon_s: 7200.0,
            growth_horizon_s: 86_400.0,
            diagnosis_interval_s: 600.0,
        }
    }
}

/// Operating-state tracking and input plausibility.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatingConfig {
    /// A speed farther than this from the segment's speed starts a new segment, rpm.
    pub speed_tolerance_rpm: f64,
    /// Below this speed the machine counts as stopped and nothing is fitted, rpm
    /// (None: 10% of the speed class).
    pub min_speed_rpm: Option<f64>,
    /// An oil inlet temperature step larger than this starts a new segment, degC: the
    /// change against a reference following the oil with the time constant
    /// `oil_step_window_s` (so a control loop's slow oscillation is no step).
    pub oil_step_c: f64,
    /// Time constant of the oil step test's reference, s.
    pub oil_step_window_s: f64,
    /// A probe without samples for this long is reported stale, s.
    pub stale_after_s: f64,
    /// The model is re-evaluated when the speed moved this much since, rpm.
    pub predict_speed_tolerance_rpm: f64,
    /// The model is re-evaluated when the oil inlet temperature moved this much, degC.
    pub predict_oil_tolerance_c: f64,
    /// Amplitudes above this are rejected as implausible, um pp.
    pub max_amplitude_um_pp: f64,
    /// Machine state (`run_state.rs`): below this speed the machine is stopped, rpm.
    pub slow_roll_min_rpm: f64,
    /// Machine state: a steady speed up to this is slow roll (the 1X vector is the
    /// probe's runout, learnt per probe), rpm.
    pub slow_roll_max_rpm: f64,
    /// Machine state: a steady speed within this of `speed_class_rpm` is at speed, rpm
    /// (None: 10 % of the speed class).
    pub at_speed_band_rpm: Option<f64>,
    /// Machine state: a robust speed slope beyond this is a run-up or coast-down, which
    /// ends when the slope falls below half of it, rpm/min.
    pub ramp_rpm_per_min: f64,
    /// Subtract each probe's learnt slow-roll (runout) vector from every vector before
    /// it enters the history (slow-roll compensation); off by default.
    pub slow_roll_compensation: bool,
}

impl Default for OperatingConfig {
    fn default() -> Self {
        OperatingConfig {
            speed_tolerance_rpm: 30.0,
            min_speed_rpm: None,
            oil_step_c: 3.0,
            oil_step_window_s: 300.0,
            stale_after_s: 120.0,
            predict_speed_tolerance_rpm: 5.0,
            predict_oil_tolerance_c: 0.5,
            max_amplitude_um_pp: 5000.0,
            slow_roll_min_rpm: 50.0,
            slow_roll_max_rpm: 300.0,
            at_speed_band_rpm: None,
            ramp_rpm_per_min: 60.0,
            slow_roll_compensation: false,
        }
    }
}

/// One machine: identity, probes, model, thresholds and tuning (TOML, validated).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineConfig {
    /// Machine id as it appears in the samples, e.g. `"tg1"`.
    pub machine: String,
    /// Free text for people.
    #[serde(default)]
    pub description: String,
    /// Real sense of rotation (PHYSICS.md §1).
    pub rotation: Rotation,
    /// Rotor model file, relative to the machine file; None: model-free monitoring.
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// Hot-spot candidates of the model to evaluate (empty: all the model has).
    #[serde(default)]
    pub hot_spots: Vec<String>,
    /// Bearing whose oil inlet temperature drives predictions and segmenting.
    #[serde(default)]
    pub oil_bearing: Option<String>,
    /// Nominal speed class, rpm (selects the ISO 20816-2 defaults).
    pub speed_class_rpm: f64,
    /// Alert amplitude (zone B/C), um pp; filled from the speed class when omitted.
    #[serde(default)]
    pub alert_um_pp: Option<f64>,
    /// Danger amplitude (zone C/D), um pp; filled from the speed class when omitted.
    #[serde(default)]
    pub danger_um_pp: Option<f64>,
    /// Spiral-fit tuning.
    #[serde(default)]
    pub fit: FitConfig,
    /// Level logic tuning.
    #[serde(default)]
    pub levels: LevelConfig,
    /// Operating-state tracking and plausibility limits.
    #[serde(default)]
    pub operating: OperatingConfig,
    /// What counts as a spiral, and when inputs enter the fit.
    #[serde(default)]
    pub trend: TrendConfig,
    /// Change points (steps) and vector-change events.
    #[serde(default)]
    pub change: ChangeConfig,
    /// Sensor validation (frozen, dead, spiking, jumping probes).
    #[serde(default)]
    pub sensor: SensorConfig,
    /// Attribution to a hot spot and the advice's margin.
    #[serde(default)]
    pub diagnosis: DiagnosisConfig,
    /// The machine's probes (at least one).
    #[serde(default)]
    pub probes: Vec<ProbeConfig>,
}

/// ISO 20816-2:2017 (relative shaft vibration of large land-based steam turbine
/// generator sets, zone boundaries carried over from ISO 7919-2:2009), upper values
/// of the recommended ranges, um pp: `(speed class rpm, A/B, B/C = alert, C/D = danger)`.
/// The 3000 rpm row (165 / 240) is the one SPEC.md quotes.
pub const ISO_20816_2_SHAFT_ZONES: [(f64, f64, f64, f64); 4] = [
    (1500.0, 100.0, 200.0, 320.0),
    (1800.0, 95.0, 185.0, 290.0),
    (3000.0, 90.0, 165.0, 240.0),
    (3600.0, 80.0, 150.0, 220.0),
];

/// The highest ISO 20816-2 speed class of [`ISO_20816_2_SHAFT_ZONES`], rpm.
pub const MAX_ISO_CLASS_RPM: f64 = 3600.0;

/// Default (alert, danger) amplitudes for a speed class, um pp: the nearest ISO
/// 20816-2 class within 10%, else None.
pub fn iso_defaults(speed_class_rpm: f64) -> Option<(f64, f64)> {
    ISO_20816_2_SHAFT_ZONES
        .iter()
        .find(|row| (row.0 - speed_class_rpm).abs() <= 0.1 * row.0)
        .map(|row| (row.2, row.3))
}

/// The ISO speed class nearest to a measured speed (model-free machines), rpm.
pub fn nearest_speed_class(speed_rpm: f64) -> f64 {
    let mut best = ISO_20816_2_SHAFT_ZONES[0].0;
    for row in ISO_20816_2_SHAFT_ZONES.iter() {
        if (row.0 - speed_rpm).abs() < (best - speed_rpm).abs() {
            best = row.0;
        }
    }
    best
}

pub(super) fn err(
    origin: &str,
    field: impl Into<String>,
    message: impl Into<String>,
) -> ConfigError {
    ConfigError {
        origin: origin.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

pub(super) fn check_pos(origin: &str, field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(err(
            origin,
            field,
            format!("must be a finite number > 0, got {v}"),
        ))
    }
}

pub(super) fn check_nonneg(origin: &str, field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(err(
            origin,
            field,
            format!("must be a finite number >= 0, got {v}"),
        ))
    }
}

impl MachineConfig {
    /// Parse and validate one machine file. `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut cfg: MachineConfig = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|r| text[..r.start.min(text.len())].matches('\n').count() + 1);
            let field = match line {
                Some(l) => format!("line {l}"),
                None => "(document)".to_string(),
            };
            err(origin, field, e.message().replace('\n', " "))
        })?;
        cfg.validate(origin)?;
        Ok(cfg)
    }

    /// A model-free machine with default tuning and ISO thresholds for the speed class
    /// nearest `speed_rpm` (used for unconfigured machines; probes are learnt from the
    /// data).
    pub fn model_free(machine: &str, speed_rpm: f64) -> Self {
        let class = nearest_speed_class(speed_rpm);
        let (alert, danger) = iso_defaults(class).unwrap_or((165.0, 240.0));
        MachineConfig {
            machine: machine.to_string(),
            description: "unconfigured machine, monitored from the data alone".into(),
            rotation: Rotation::HToV,
            model: None,
            hot_spots: Vec::new(),
            oil_bearing: None,
            speed_class_rpm: class,
            alert_um_pp: Some(alert),
            danger_um_pp: Some(danger),
            fit: FitConfig::default(),
            levels: LevelConfig::default(),
            operating: OperatingConfig::default(),
            trend: TrendConfig::default(),
            change: ChangeConfig::default(),
            sensor: SensorConfig::default(),
            diagnosis: DiagnosisConfig::default(),
            probes: Vec::new(),
        }
    }

    /// Alert amplitude (zone B/C), um pp.
    pub fn alert(&self) -> f64 {
        self.alert_um_pp.unwrap_or(165.0)
    }

    /// Danger amplitude (zone C/D), um pp.
    pub fn danger(&self) -> f64 {
        self.danger_um_pp.unwrap_or(240.0)
    }

    /// Speed below which the machine counts as stopped, rpm.
    pub fn min_speed(&self) -> f64 {
        self.operating
            .min_speed_rpm
            .unwrap_or(0.1 * self.speed_class_rpm)
    }

    /// Half-width of the at-speed band around `speed_class_rpm`, rpm.
    pub fn at_speed_band(&self) -> f64 {
        self.operating
            .at_speed_band_rpm
            .unwrap_or(0.1 * self.speed_class_rpm)
    }

    /// Validate every field and fill the ISO defaults; `origin` names the file.
    /// Fields are checked in file order; the first error is returned.
    pub fn validate(&mut self, origin: &str) -> Result<(), ConfigError> {
        self.validate_thresholds(origin)?;
        self.fit.validate(origin)?;
        self.levels.validate(origin)?;
        self.operating.validate(origin)?;
        self.trend.validate(origin)?;
        self.change.validate(origin)?;
        self.sensor.validate(origin)?;
        self.diagnosis.validate(origin)?;
        self.validate_probes(origin)?;
        self.validate_model(origin)
    }

    /// Machine id, speed class, and the alert and danger amplitudes (ISO defaults
    /// filled in).
    fn validate_thresholds(&mut self, o: &str) -> Result<(), ConfigError> {
        let id = self.machine.trim();
        if id.is_empty() || id.contains('/') || id.contains('*') || id.len() > 64 {
            return Err(err(
                o,
                "machine",
                format!(
                    "must be a non-empty id of at most 64 characters without '/' or '*', got {:?}",
                    self.machine
                ),
            ));
        }
        check_pos(o, "speed_class_rpm", self.speed_class_rpm)?;
        let iso = iso_defaults(self.speed_class_rpm);
        let alert = match (self.alert_um_pp, iso) {
            (Some(a), _) => a,
            (None, Some((a, _))) => a,
            (None, None) => {
                return Err(err(
                    o,
                    "alert_um_pp",
                    format!(
                        "is required because speed_class_rpm {} is not an ISO 20816-2 class (1500, 1800, 3000, 3600)",
                        self.speed_class_rpm
                    ),
                ));
            }
        };
        let danger = match (self.danger_um_pp, iso) {
            (Some(d), _) => d,
            (None, Some((_, d))) => d,
            (None, None) => {
                return Err(err(
                    o,
                    "danger_um_pp",
                    format!(
                        "is required because speed_class_rpm {} is not an ISO 20816-2 class (1500, 1800, 3000, 3600)",
                        self.speed_class_rpm
                    ),
                ));
            }
        };
        check_pos(o, "alert_um_pp", alert)?;
        check_pos(o, "danger_um_pp", danger)?;
        if danger <= alert {
            return Err(err(
                o,
                "danger_um_pp",
                format!("must exceed alert_um_pp ({alert}), got {danger}"),
            ));
        }
        self.alert_um_pp = Some(alert);
        self.danger_um_pp = Some(danger);
        Ok(())
    }

    /// Probe ids (unique), their bearing or node, and angles.
    fn validate_probes(&self, o: &str) -> Result<(), ConfigError> {
        if self.probes.is_empty() {
            return Err(err(o, "probes", "must list at least one probe"));
        }
        for (i, pr) in self.probes.iter().enumerate() {
            let field = |name: &str| format!("probes[{i}].{name}");
            if pr.id.trim().is_empty() || pr.id.contains('/') || pr.id.len() > 64 {
                return Err(err(
                    o,
                    field("id"),
                    format!(
                        "must be a non-empty id of at most 64 characters without '/', got {:?}",
                        pr.id
                    ),
                ));
            }
            if self.probes[..i].iter().any(|q| q.id == pr.id) {
                return Err(err(o, field("id"), format!("repeats probe id {:?}", pr.id)));
            }
            match (&pr.bearing, pr.node) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        o,
                        field("node"),
                        "must not be given together with bearing (the node follows from the bearing tag)",
                    ));
                }
                (None, None) => {
                    return Err(err(o, field("bearing"), "is required (or give node)"));
                }
                (Some(b), None) if b.trim().is_empty() => {
                    return Err(err(o, field("bearing"), "must not be empty"));
                }
                _ => {}
            }
            if !(pr.angle_deg.is_finite() && pr.angle_deg.abs() <= 360.0) {
                return Err(err(
                    o,
                    field("angle_deg"),
                    format!("must be in [-360, 360] degrees, got {}", pr.angle_deg),
                ));
            }
        }
        Ok(())
    }

    /// Hot-spot names, their need of a model, and the oil bearing.
    fn validate_model(&self, o: &str) -> Result<(), ConfigError> {
        for (i, h) in self.hot_spots.iter().enumerate() {
            if h.trim().is_empty() {
                return Err(err(o, format!("hot_spots[{i}]"), "must not be empty"));
            }
        }
        if !self.hot_spots.is_empty() && self.model.is_none() {
            return Err(err(
                o,
                "hot_spots",
                "needs a model (the candidates are evaluated on the rotor model)",
            ));
        }
        if let Some(b) = &self.oil_bearing
            && b.trim().is_empty()
        {
            return Err(err(o, "oil_bearing", "must not be empty"));
        }
        Ok(())
    }
}

impl FitConfig {
    /// Validate the `[fit]` table; `o` names the file.
    fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let f = self;
        check_pos(o, "fit.window_s", f.window_s)?;
        check_pos(o, "fit.resolution_s", f.resolution_s)?;
        if f.resolution_s * 4.0 > f.window_s {
            return Err(err(
                o,
                "fit.resolution_s",
                format!(
                    "must be at most a quarter of fit.window_s ({}), got {}",
                    f.window_s, f.resolution_s
                ),
            ));
        }
        if !(2..=256).contains(&f.bins_per_level) {
            return Err(err(
                o,
                "fit.bins_per_level",
                format!("must be between 2 and 256, got {}", f.bins_per_level),
            ));
        }
        check_pos(o, "fit.refit_interval_s", f.refit_interval_s)?;
        check_pos(o, "fit.quiet_refit_s", f.quiet_refit_s)?;
        if f.quiet_refit_s < f.refit_interval_s {
            return Err(err(
                o,
                "fit.quiet_refit_s",
                format!(
                    "must not be less than fit.refit_interval_s ({}), got {}",
                    f.refit_interval_s, f.quiet_refit_s
                ),
            ));
        }
        check_nonneg(o, "fit.min_fit_s", f.min_fit_s)?;
        if f.min_fit_s > f.window_s {
            return Err(err(
                o,
                "fit.min_fit_s",
                format!(
                    "must not exceed fit.window_s ({}), got {}",
                    f.window_s, f.min_fit_s
                ),
            ));
        }
        if !(f.min_arc_deg.is_finite() && f.min_arc_deg > 0.0 && f.min_arc_deg <= 720.0) {
            return Err(err(
                o,
                "fit.min_arc_deg",
                format!("must be in (0, 720] degrees, got {}", f.min_arc_deg),
            ));
        }
        if !(f.rotation_z.is_finite() && (1.0..=6.0).contains(&f.rotation_z)) {
            return Err(err(
                o,
                "fit.rotation_z",
                format!(
                    "must be in [1, 6] standard deviations, got {}",
                    f.rotation_z
                ),
            ));
        }
        if !(f.outlier_sigma.is_finite() && f.outlier_sigma >= 3.0) {
            return Err(err(
                o,
                "fit.outlier_sigma",
                format!("must be a finite number >= 3, got {}", f.outlier_sigma),
            ));
        }

        Ok(())
    }
}

impl LevelConfig {
    /// Validate the `[levels]` table; `o` names the file.
    fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let l = self;
        check_nonneg(o, "levels.on_delay_s", l.on_delay_s)?;
        check_nonneg(o, "levels.off_delay_s", l.off_delay_s)?;
        if !(l.deadband_sigma.is_finite() && (0.0..=1.9).contains(&l.deadband_sigma)) {
            return Err(err(
                o,
                "levels.deadband_sigma",
                format!("must be in [0, 1.9] sigmas, got {}", l.deadband_sigma),
            ));
        }
        if !(l.deadband_pct.is_finite() && (0.0..50.0).contains(&l.deadband_pct)) {
            return Err(err(
                o,
                "levels.deadband_pct",
                format!("must be in [0, 50) percent, got {}", l.deadband_pct),
            ));
        }
        check_pos(o, "levels.horizon_s", l.horizon_s)?;
        check_pos(o, "levels.growth_horizon_s", l.growth_horizon_s)?;
        check_pos(o, "levels.diagnosis_interval_s", l.diagnosis_interval_s)?;

        Ok(())
    }
}

impl OperatingConfig {
    /// Validate the `[operating]` table; `o` names the file.
    fn validate(&self, o: &str) -> Result<(), ConfigError> {
        let p = self;
        check_pos(o, "operating.speed_tolerance_rpm", p.speed_tolerance_rpm)?;
        if let Some(m) = p.min_speed_rpm {
            check_nonneg(o, "operating.min_speed_rpm", m)?;
        }
        check_pos(o, "operating.oil_step_c", p.oil_step_c)?;
        check_pos(o, "operating.oil_step_window_s", p.oil_step_window_s)?;
        check_pos(o, "operating.stale_after_s", p.stale_after_s)?;
        check_pos(
            o,
            "operating.predict_speed_tolerance_rpm",
            p.predict_speed_tolerance_rpm,
        )?;
        check_pos(
            o,
            "operating.predict_oil_tolerance_c",
            p.predict_oil_tolerance_c,
        )?;
        check_pos(o, "operating.max_amplitude_um_pp", p.max_amplitude_um_pp)?;
        check_nonneg(o, "operating.slow_roll_min_rpm", p.slow_roll_min_rpm)?;
        check_pos(o, "operating.slow_roll_max_rpm", p.slow_roll_max_rpm)?;
        if p.slow_roll_max_rpm <= p.slow_roll_min_rpm {
            return Err(err(
                o,
                "operating.slow_roll_max_rpm",
                format!(
                    "must exceed operating.slow_roll_min_rpm ({}), got {}",
                    p.slow_roll_min_rpm, p.slow_roll_max_rpm
                ),
            ));
        }
        if let Some(b) = p.at_speed_band_rpm {
            check_pos(o, "operating.at_speed_band_rpm", b)?;
        }
        check_pos(o, "operating.ramp_rpm_per_min", p.ramp_rpm_per_min)?;

        Ok(())
    }
}

/// Everything the Monitor is configured with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonitorConfig {
    /// Configured machines (ids unique).
    pub machines: Vec<MachineConfig>,
    /// Monitor machines that are not configured, model-free with default thresholds
    /// (the default for `replay` without `--config`); otherwise their samples are
    /// rejected.
    pub accept_unconfigured: bool,
    /// At most one data-quality event per machine and reason within this time, s.
    pub data_quality_interval_s: f64,
    /// Bound on machines learnt from the data (memory safety against bad input).
    pub max_unconfigured_machines: usize,
    /// Bound on probes learnt per unconfigured machine.
    pub max_unconfigured_probes: usize,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            machines: Vec::new(),
            accept_unconfigured: true,
            data_quality_interval_s: 600.0,
            max_unconfigured_machines: 64,
            max_unconfigured_probes: 64,
        }
    }
}

impl MonitorConfig {
    /// Configured machines only, unconfigured ones rejected. Errors name a repeated
    /// machine id.
    pub fn new(machines: Vec<MachineConfig>) -> Result<Self, ConfigError> {
        for (i, m) in machines.iter().enumerate() {
            if machines[..i].iter().any(|n| n.machine == m.machine) {
                return Err(err(
                    "monitor configuration",
                    format!("machines[{i}].machine"),
                    format!("repeats machine id {:?}", m.machine),
                ));
            }
        }
        Ok(MonitorConfig {
            machines,
            accept_unconfigured: false,
            ..MonitorConfig::default()
        })
    }
}

#[cfg(test)]
mod tests;
