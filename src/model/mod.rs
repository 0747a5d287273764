//! The finite-element rotor model: what the machine is (materials, shaft elements,
//! disks, bearings on pedestals, springs, supports, hot spots), validated and in SI
//! units. One loader for every command ([`RotorModel::load`]).
//!
//! Node numbering: node 0 at z = 0, node k at the end of element k-1. Degrees of freedom
//! per node, in this order: `h`, `v` (translations, m) and `a = dh/dz`, `b = dv/dz`
//! (cross-section rotations expressed as slopes in the h-z and v-z planes, rad). Using
//! slopes in both planes keeps the two bending planes identical; the physical rotations
//! of PHYSICS.md §1 are `th_v = a`, `th_h = -b`.

mod bearing;
mod file;
mod hot_spot;
mod load;
mod range;
pub mod shaft;

pub use bearing::{BearingCoefficients, CoefficientTable};
pub use hot_spot::{HeatParams, HotSpot, NoBowAtHotSpot, ThermalShape};
pub use load::ModelError;

use crate::physics::HeatLaw;

/// A shaft material.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Name from the model file.
    pub name: String,
    /// Young's modulus, Pa.
    pub e_pa: f64,
    /// Poisson's ratio, -.
    pub poisson: f64,
    /// Density, kg/m^3 (0: massless shaft).
    pub density_kg_m3: f64,
    /// Linear thermal expansion, 1/K (None: not given).
    pub expansion_per_k: Option<f64>,
}

impl Material {
    /// Shear modulus, Pa.
    pub fn g_pa(&self) -> f64 {
        self.e_pa / (2.0 * (1.0 + self.poisson))
    }
}

/// One shaft element between node `i` and node `i + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Length, m.
    pub length_m: f64,
    /// Outer diameter, m.
    pub od_m: f64,
    /// Inner diameter, m.
    pub id_m: f64,
    /// Index into [`RotorModel::materials`].
    pub material: usize,
}

/// A lumped disk at a node.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// Node index.
    pub node: usize,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Polar moment of inertia, kg m^2.
    pub ip_kg_m2: f64,
    /// Diametral moment of inertia, kg m^2.
    pub id_kg_m2: f64,
    /// Label from the file.
    pub tag: String,
}

/// A pedestal: a mass with springs and dampers to ground (paper §7).
#[derive(Debug, Clone, PartialEq)]
pub struct Pedestal {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Horizontal stiffness to ground, N/m.
    pub kh: f64,
    /// Vertical stiffness to ground, N/m.
    pub kv: f64,
    /// Horizontal damping to ground, N s/m.
    pub ch: f64,
    /// Vertical damping to ground, N s/m.
    pub cv: f64,
}

/// A journal bearing: 8 speed- and oil-dependent coefficients between a shaft node and
/// its pedestal (or ground when it has none).
#[derive(Debug, Clone, PartialEq)]
pub struct Bearing {
    /// Bearing id, e.g. `"B8"`.
    pub tag: String,
    /// Shaft node.
    pub node: usize,
    /// Coefficients against speed and oil inlet temperature.
    pub table: CoefficientTable,
    /// The pedestal the bearing sits on.
    pub pedestal: Option<Pedestal>,
}

/// A spring/damper from a node to ground (h and v).
#[derive(Debug, Clone, PartialEq)]
pub struct GroundSpring {
    /// Node index.
    pub node: usize,
    /// Stiffness, N/m.
    pub kh: f64,
    /// Stiffness, N/m.
    pub kv: f64,
    /// Damping, N s/m.
    pub ch: f64,
    /// Damping, N s/m.
    pub cv: f64,
}

/// Beam-theory switches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamOptions {
    /// Timoshenko shear deformation.
    pub shear: bool,
    /// Rotary inertia of the shaft and of disks.
    pub rotary_inertia: bool,
    /// Gyroscopic coupling (proportional to speed).
    pub gyroscopic: bool,
}

/// A validated rotor model, SI units throughout.
#[derive(Debug, Clone)]
pub struct RotorModel {
    /// Model name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Rated speed, rpm.
    pub rated_speed_rpm: Option<f64>,
    /// Beam-theory switches.
    pub options: BeamOptions,
    /// Materials referenced by elements.
    pub materials: Vec<Material>,
    /// Shaft elements in order along z.
    pub elements: Vec<Element>,
    /// Axial position of each node, m (`elements.len() + 1` entries).
    pub node_z_m: Vec<f64>,
    /// Lumped disks.
    pub disks: Vec<Disk>,
    /// Journal bearings.
    pub bearings: Vec<Bearing>,
    /// Springs and dampers to ground.
    pub springs: Vec<GroundSpring>,
    /// Nodes whose translations are held rigidly (simple supports).
    pub supports: Vec<usize>,
    /// Hot-spot candidates.
    pub hot_spots: Vec<HotSpot>,
}

/// Degrees of freedom per shaft node.
pub const DOF_PER_NODE: usize = 4;

/// A hot spot asked for by name is not in the model: names the model, the name and
/// the hot spots it has.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("model '{model}' has no hot spot named '{name}' (it has: {})", known_list(.known))]
pub struct UnknownHotSpot {
    /// The model's name.
    pub model: String,
    /// The name asked for.
    pub name: String,
    /// The model's hot spots.
    pub known: Vec<String>,
}

fn known_list(known: &[String]) -> String {
    if known.is_empty() {
        "none".to_string()
    } else {
        known.join(", ")
    }
}

impl RotorModel {
    /// Number of shaft nodes.
    pub fn node_count(&self) -> usize {
        self.node_z_m.len()
    }

    /// Index of the hot spot named `name`; the error lists the names the model has.
    pub fn hot_spot_index(&self, name: &str) -> Result<usize, UnknownHotSpot> {
        self.hot_spots
            .iter()
            .position(|h| h.name == name)
            .ok_or_else(|| UnknownHotSpot {
                model: self.name.clone(),
                name: name.to_string(),
                known: self.hot_spots.iter().map(|h| h.name.clone()).collect(),
            })
    }

    /// Index of the bearing tagged `tag`.
    pub fn bearing_index(&self, tag: &str) -> Option<usize> {
        self.bearings.iter().position(|b| b.tag == tag)
    }

    /// Nodes that carry the rotor (bearings and rigid supports), sorted, deduplicated.
    pub fn bearing_nodes(&self) -> Vec<usize> {
        let mut n: Vec<usize> = self
            .bearings
            .iter()
            .map(|b| b.node)
            .chain(self.supports.iter().copied())
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }
}

impl HeatLaw {
    /// Heat-law angle phi of `P = -p Omega R(phi)` in radians (PHYSICS.md §3); the
    /// acceleration law uses phi = 0 with `p = -p* Omega^2`.
    pub fn angle_rad(&self) -> f64 {
        match self {
            HeatLaw::Displacement | HeatLaw::Acceleration => 0.0,
            HeatLaw::Velocity => std::f64::consts::FRAC_PI_2,
            HeatLaw::Angle(deg) => deg.to_radians(),
        }
    }

    /// The effective p of `P = -p Omega R(phi)` for the law's own parameter `param`
    /// (p, or p* for the acceleration law) at speed `omega_rad_s`.
    pub fn effective_p(&self, param: f64, omega_rad_s: f64) -> f64 {
        match self {
            HeatLaw::Acceleration => -param * omega_rad_s * omega_rad_s,
            _ => param,
        }
    }

    /// The name of the law's own parameter, for messages and CSV headers.
    pub fn param_name(&self) -> &'static str {
        match self {
            HeatLaw::Acceleration => "p*",
            _ => "p",
        }
    }
}

/// The records of a small hand-written CSV table in `text`: no header row, cells
/// trimmed, rows of any length, lines starting with `comment` (if given) skipped and
/// rows whose cells are all empty dropped. For the bearing tables of a model file and
/// the heat-up history of `estimate`.
pub(crate) fn csv_records(
    text: &str,
    comment: Option<u8>,
) -> impl Iterator<Item = Result<csv::StringRecord, csv::Error>> + '_ {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(comment)
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes())
        .into_records()
        .filter(|r| r.as_ref().map_or(true, |r| r.iter().any(|c| !c.is_empty())))
}
