//! The rotor-model file as written by people (TOML, SI units), before validation.
//! Field meanings and units are documented in `config/models/README.md`; validation
//! into a [`super::RotorModel`] happens in `super::load`.

use std::collections::BTreeMap;

use serde::Deserialize;

/// Top level of a rotor-model file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Rated speed, rpm (used as a default speed by some commands).
    pub rated_speed_rpm: Option<f64>,
    #[serde(default)]
    pub options: Options,
    /// Name of the material shaft elements use when they name none.
    pub default_material: Option<String>,
    pub materials: BTreeMap<String, MaterialFile>,
    pub shaft: Vec<ElementFile>,
    #[serde(default)]
    pub disks: Vec<DiskFile>,
    #[serde(default)]
    pub bearings: Vec<BearingFile>,
    #[serde(default)]
    pub springs: Vec<SpringFile>,
    #[serde(default)]
    pub supports: Vec<SupportFile>,
    #[serde(default)]
    pub hot_spots: Vec<HotSpotFile>,
}

/// Beam-theory switches (PHYSICS.md §2). All on by default (Timoshenko).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Options {
    #[serde(default = "yes")]
    pub shear: bool,
    #[serde(default = "yes")]
    pub rotary_inertia: bool,
    #[serde(default = "yes")]
    pub gyroscopic: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            shear: true,
            rotary_inertia: true,
            gyroscopic: true,
        }
    }
}

fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialFile {
    /// Young's modulus, Pa.
    pub e_pa: f64,
    /// Poisson's ratio, -.
    pub poisson: f64,
    /// Density, kg/m^3 (0 allowed: massless shaft).
    pub density_kg_m3: f64,
    /// Thermal expansion coefficient, 1/K (needed only by computed thermal shapes).
    pub expansion_per_k: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElementFile {
    /// Element length, m.
    pub length_m: f64,
    /// Outer diameter, m.
    pub od_m: f64,
    /// Inner (bore) diameter, m.
    #[serde(default)]
    pub id_m: f64,
    pub material: Option<String>,
    /// Number of identical consecutive elements this entry stands for.
    #[serde(default = "one")]
    pub count: usize,
}

fn one() -> usize {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiskFile {
    pub node: usize,
    pub mass_kg: f64,
    /// Polar moment of inertia, kg m^2.
    #[serde(default)]
    pub ip_kg_m2: f64,
    /// Diametral moment of inertia, kg m^2.
    #[serde(default)]
    pub id_kg_m2: f64,
    #[serde(default)]
    pub tag: String,
}

/// A coefficient given as a constant, a list over speeds, or a grid [oil][speed].
#[derive(Debug, Deserialize, Clone)]
#[serde(untagged)]
pub enum Coefficient {
    Constant(f64),
    OverSpeed(Vec<f64>),
    Grid(Vec<Vec<f64>>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingFile {
    pub tag: String,
    pub node: usize,
    /// Speeds of the table's columns, rpm (ascending).
    pub speeds_rpm: Option<Vec<f64>>,
    /// Oil inlet temperatures of the table's rows, degC (ascending).
    pub oil_c: Option<Vec<f64>>,
    /// A CSV file (relative to the model file) with columns
    /// `speed_rpm,oil_c,kxx,kxy,kyx,kyy,cxx,cxy,cyx,cyy`, instead of inline coefficients.
    pub table: Option<String>,
    pub kxx: Option<Coefficient>,
    pub kxy: Option<Coefficient>,
    pub kyx: Option<Coefficient>,
    pub kyy: Option<Coefficient>,
    pub cxx: Option<Coefficient>,
    pub cxy: Option<Coefficient>,
    pub cyx: Option<Coefficient>,
    pub cyy: Option<Coefficient>,
    pub pedestal: Option<PedestalFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PedestalFile {
    pub mass_kg: f64,
    /// Stiffness to ground, N/m, horizontal and vertical.
    pub kx: f64,
    pub ky: f64,
    /// Damping to ground, N s/m.
    #[serde(default)]
    pub cx: f64,
    #[serde(default)]
    pub cy: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpringFile {
    pub node: usize,
    #[serde(default)]
    pub kx: f64,
    #[serde(default)]
    pub ky: f64,
    #[serde(default)]
    pub cx: f64,
    #[serde(default)]
    pub cy: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportFile {
    pub node: usize,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HotSpotFile {
    pub name: String,
    pub node: Option<usize>,
    /// Axial position, m (nearest node), instead of `node`.
    pub z_m: Option<f64>,
    /// `displacement`, `velocity`, `acceleration` or `angle`.
    pub law: String,
    pub angle_deg: Option<f64>,
    /// Heat parameter p, - (displacement, velocity, angle laws): constant or over `oil_c`.
    pub p: Option<HeatValue>,
    /// Heat parameter p*, s^2 (acceleration law).
    pub p_star: Option<HeatValue>,
    /// Heat removal q, 1/s.
    pub q: HeatValue,
    /// Oil inlet temperatures for tabulated p/p*/q, degC (ascending).
    pub oil_c: Option<Vec<f64>>,
    /// Bearing whose oil inlet temperature governs this hot spot.
    pub oil_bearing: Option<String>,
    pub shape: ShapeFile,
    #[serde(default)]
    pub note: String,
}

#[derive(Debug, Deserialize, Clone)]
#[serde(untagged)]
pub enum HeatValue {
    Constant(f64),
    OverOil(Vec<f64>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeFile {
    /// `vector` (given per node) or `thermal` (computed from a temperature difference).
    pub kind: String,
    pub nodes: Option<Vec<usize>>,
    /// Bow deflection at `nodes`, any unit (normalised on load).
    pub deflection: Option<Vec<f64>>,
    /// Bow slope at `nodes`, same unit per metre (optional; zero when absent).
    pub slope: Option<Vec<f64>>,
    /// Temperature difference across the diameter, K.
    pub delta_t_k: Option<f64>,
    /// Heated length centred on the hot spot, m.
    pub heated_length_m: Option<f64>,
}
