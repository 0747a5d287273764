//! Loading and validating a rotor-model file. Every error names the file, the field
//! and what is wrong, in one sentence.

use std::path::{Path, PathBuf};

use super::bearing::{COEFFICIENT_NAMES, CoefficientTable};
use super::file::*;
use super::hot_spot::{HeatParams, HotSpot, ThermalShape};
use super::*;

/// Most shaft elements of a model (the sum of the `count`s), checked before anything
/// is assembled: 1000 elements are 4004 degrees of freedom, four times the tg9 model
/// (231 elements); a model beyond it would take the solvers' dense matrices to
/// gigabytes (`count = 1e9` used to take `run --check` to 3.4 GB in 20 s).
pub const MAX_SHAFT_ELEMENTS: usize = 1000;

/// Most degrees of freedom of a model: [`MAX_SHAFT_ELEMENTS`] + 1 nodes.
pub const MAX_DOFS: usize = (MAX_SHAFT_ELEMENTS + 1) * DOF_PER_NODE;

/// A rotor-model file that cannot be used: which file, which field, what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.sentence())]
pub struct ModelError {
    /// The file (or other origin) of the model.
    pub origin: String,
    /// The field at fault, e.g. `shaft[3].length_m`.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl ModelError {
    /// The one sentence: `origin: field 'f': message` (no field part without a field).
    fn sentence(&self) -> String {
        if self.field.is_empty() {
            format!("{}: {}", self.origin, self.message)
        } else {
            format!("{}: field '{}': {}", self.origin, self.field, self.message)
        }
    }
}

struct Ctx<'a> {
    origin: &'a str,
    base: Option<&'a Path>,
}

impl Ctx<'_> {
    fn err(&self, field: impl Into<String>, message: impl Into<String>) -> ModelError {
        ModelError {
            origin: self.origin.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a positive number, got {v}")))
        }
    }
    fn non_negative(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be zero or positive, got {v}")))
        }
    }
    fn finite(&self, field: &str, v: f64) -> Result<f64, ModelError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }
    fn ascending(&self, field: &str, v: &[f64]) -> Result<(), ModelError> {
        if v.is_empty() {
            return Err(self.err(field, "must list at least one value"));
        }
        for (i, x) in v.iter().enumerate() {
            self.finite(&format!("{field}[{i}]"), *x)?;
        }
        if let Some(i) = v.windows(2).position(|w| w[1] <= w[0]) {
            return Err(self.err(
                field,
                format!(
                    "must be strictly increasing, but entry {} ({}) does not exceed entry {} ({})",
                    i + 1,
                    v[i + 1],
                    i,
                    v[i]
                ),
            ));
        }
        Ok(())
    }
}

impl RotorModel {
    /// Load and validate a model file (TOML). Bearing CSV tables are read relative to it.
    pub fn load(path: &Path) -> Result<RotorModel, ModelError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError {
            origin: origin.clone(),
            field: String::new(),
            message: format!("cannot read the model file ({e})"),
        })?;
        Self::from_toml_str(&text, &origin, path.parent())
    }

    /// Parse and validate a model from TOML text; `origin` names it in errors, `base`
    /// resolves relative table files (None: tables must be inline).
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        base: Option<&Path>,
    ) -> Result<RotorModel, ModelError> {
        let ctx = Ctx { origin, base };
        let file: ModelFile = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let field = msg
                .strip_prefix("missing field `")
                .and_then(|r| r.split('`').next())
                .map(str::to_string)
                .unwrap_or_default();
            let at = e
                .span()
                .map(|s| line_of(text, s.start))
                .map(|l| format!(" (line {l})"))
                .unwrap_or_default();
            ctx.err(field, format!("{msg}{at}").replace('\n', " "))
        })?;
        build(&ctx, file)
    }
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

fn build(ctx: &Ctx, f: ModelFile) -> Result<RotorModel, ModelError> {
    if f.name.trim().is_empty() {
        return Err(ctx.err("name", "must not be empty"));
    }
    if let Some(r) = f.rated_speed_rpm {
        ctx.positive("rated_speed_rpm", r)?;
    }
    // Materials.
    if f.materials.is_empty() {
        return Err(ctx.err("materials", "must define at least one material"));
    }
    let mut materials = Vec::new();
    for (name, m) in &f.materials {
        let fld = |s: &str| format!("materials.{name}.{s}");
        ctx.positive(&fld("e_pa"), m.e_pa)?;
        if !(m.poisson.is_finite() && m.poisson > -1.0 && m.poisson < 0.5) {
            return Err(ctx.err(
                fld("poisson"),
                format!("must lie between -1 and 0.5, got {}", m.poisson),
            ));
        }
        ctx.non_negative(&fld("density_kg_m3"), m.density_kg_m3)?;
        if let Some(a) = m.expansion_per_k {
            ctx.positive(&fld("expansion_per_k"), a)?;
        }
        materials.push(Material {
            name: name.clone(),
            e_pa: m.e_pa,
            poisson: m.poisson,
            density_kg_m3: m.density_kg_m3,
            expansion_per_k: m.expansion_per_k,
        });
    }
    let material_index = |field: &str, name: &str| -> Result<usize, ModelError> {
        materials
            .iter()
            .position(|m| m.name == name)
            .ok_or_else(|| {
                ctx.err(
                field,
                format!(
                    "names material '{name}', which is not defined under [materials] (defined: {})",
                    materials.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            )
            })
    };
    let default_material = match &f.default_material {
        Some(n) => Some(material_index("default_material", n)?),
        None if materials.len() == 1 => Some(0),
        None => None,
    };
    // Shaft.
    if f.shaft.is_empty() {
        return Err(ctx.err("shaft", "must list at least one element"));
    }
    // The size first, before a single element is expanded.
    let mut total = 0usize;
    for (i, e) in f.shaft.iter().enumerate() {
        total = total.saturating_add(e.count);
        if total > MAX_SHAFT_ELEMENTS {
            return Err(ctx.err(
                format!("shaft[{i}].count"),
                format!(
                    "brings the shaft to {total} elements or more, beyond the limit of {MAX_SHAFT_ELEMENTS} ({MAX_DOFS} degrees of freedom)"
                ),
            ));
        }
    }
    let mut elements = Vec::with_capacity(total);
    for (i, e) in f.shaft.iter().enumerate() {
        let fld = |s: &str| format!("shaft[{i}].{s}");
        ctx.positive(&fld("length_m"), e.length_m)?;
        ctx.positive(&fld("od_m"), e.od_m)?;
        ctx.non_negative(&fld("id_m"), e.id_m)?;
        if e.id_m >= e.od_m {
            return Err(ctx.err(
                fld("id_m"),
                format!(
                    "inner diameter {} m must be smaller than the outer diameter {} m",
                    e.id_m, e.od_m
                ),
            ));
        }
        if e.count == 0 {
            return Err(ctx.err(fld("count"), "must be at least 1"));
        }
        let material = match &e.material {
            Some(n) => material_index(&fld("material"), n)?,
            None => default_material.ok_or_else(|| {
                ctx.err(
                    fld("material"),
                    "is missing and the model has several materials but no default_material",
                )
            })?,
        };
        for _ in 0..e.count {
            elements.push(Element {
                length_m: e.length_m,
                od_m: e.od_m,
                id_m: e.id_m,
                material,
            });
        }
    }
    let mut node_z_m = vec![0.0];
    for e in &elements {
        node_z_m.push(node_z_m.last().unwrap() + e.length_m);
    }
    let n_nodes = node_z_m.len();
    let node_ok = |field: String, n: usize| -> Result<usize, ModelError> {
        if n < n_nodes {
            Ok(n)
        } else {
            Err(ctx.err(
                field,
                format!("node {n} is off the shaft (nodes are 0 to {})", n_nodes - 1),
            ))
        }
    };
    // Disks.
    let mut disks = Vec::new();
    for (i, d) in f.disks.iter().enumerate() {
        let fld = |s: &str| format!("disks[{i}].{s}");
        disks.push(Disk {
            node: node_ok(fld("node"), d.node)?,
            mass_kg: ctx.non_negative(&fld("mass_kg"), d.mass_kg)?,
            ip_kg_m2: ctx.non_negative(&fld("ip_kg_m2"), d.ip_kg_m2)?,
            id_kg_m2: ctx.non_negative(&fld("id_kg_m2"), d.id_kg_m2)?,
            tag: d.tag.clone(),
        });
    }
    // Bearings.
    let mut bearings: Vec<Bearing> = Vec::new();
    for (i, b) in f.bearings.iter().enumerate() {
        let fld = |s: &str| format!("bearings[{i}].{s}");
        if b.tag.trim().is_empty() {
            return Err(ctx.err(fld("tag"), "must not be empty"));
        }
        if bearings.iter().any(|o| o.tag == b.tag) {
            return Err(ctx.err(fld("tag"), format!("bearing tag '{}' is used twice", b.tag)));
        }
        let node = node_ok(fld("node"), b.node)?;
        let table = bearing_table(ctx, i, b)?;
        let pedestal = match &b.pedestal {
            None => None,
            Some(p) => Some(Pedestal {
                mass_kg: ctx.positive(&fld("pedestal.mass_kg"), p.mass_kg)?,
                kh: ctx.positive(&fld("pedestal.kx"), p.kx)?,
                kv: ctx.positive(&fld("pedestal.ky"), p.ky)?,
                ch: ctx.non_negative(&fld("pedestal.cx"), p.cx)?,
                cv: ctx.non_negative(&fld("pedestal.cy"), p.cy)?,
            }),
        };
        bearings.push(Bearing {
            tag: b.tag.clone(),
            node,
            table,
            pedestal,
        });
    }
    let mut springs = Vec::new();
    for (i, s) in f.springs.iter().enumerate() {
        let fld = |n: &str| format!("springs[{i}].{n}");
        springs.push(GroundSpring {
            node: node_ok(fld("node"), s.node)?,
            kh: ctx.non_negative(&fld("kx"), s.kx)?,
            kv: ctx.non_negative(&fld("ky"), s.ky)?,
            ch: ctx.non_negative(&fld("cx"), s.cx)?,
            cv: ctx.non_negative(&fld("cy"), s.cy)?,
        });
    }
    let mut supports = Vec::new();
    for (i, s) in f.supports.iter().enumerate() {
        supports.push(node_ok(format!("supports[{i}].node"), s.node)?);
    }
    if bearings.is_empty() && supports.is_empty() && springs.is_empty() {
        return Err(ctx.err(
            "bearings",
            "the rotor has no bearings, supports or springs, so it is not held at all",
        ));
    }
    let options = BeamOptions {
        shear: f.options.shear,
        rotary_inertia: f.options.rotary_inertia,
        gyroscopic: f.options.gyroscopic,
    };
    let mut model = RotorModel {
        name: f.name,
        description: f.description,
        rated_speed_rpm: f.rated_speed_rpm,
        options,
        materials,
        elements,
        node_z_m,
        disks,
        bearings,
        springs,
        supports,
        hot_spots: Vec::new(),
    };
    for (i, h) in f.hot_spots.iter().enumerate() {
        let hs = hot_spot(ctx, &model, i, h)?;
        if model.hot_spots.iter().any(|o| o.name == hs.name) {
            return Err(ctx.err(
                format!("hot_spots[{i}].name"),
                format!("hot spot name '{}' is used twice", hs.name),
            ));
        }
        model.hot_spots.push(hs);
    }
    Ok(model)
}

fn bearing_table(ctx: &Ctx, i: usize, b: &BearingFile) -> Result<CoefficientTable, ModelError> {
    let fld = |s: &str| format!("bearings[{i}].{s}");
    let inline = [
        &b.kxx, &b.kxy, &b.kyx, &b.kyy, &b.cxx, &b.cxy, &b.cyx, &b.cyy,
    ];
    if let Some(t) = &b.table {
        if inline.iter().any(|c| c.is_some()) || b.speeds_rpm.is_some() || b.oil_c.is_some() {
            return Err(ctx.err(
                fld("table"),
                "give either a table file or inline coefficients, not both",
            ));
        }
        return csv_table(ctx, &fld("table"), t);
    }
    let speeds = b.speeds_rpm.clone().unwrap_or_else(|| vec![0.0]);
    ctx.ascending(&fld("speeds_rpm"), &speeds)?;
    let oil = b.oil_c.clone().unwrap_or_else(|| vec![0.0]);
    ctx.ascending(&fld("oil_c"), &oil)?;
    let (ns, no) = (speeds.len(), oil.len());
    let mut values: [Vec<f64>; 8] = Default::default();
    for (n, c) in inline.iter().enumerate() {
        let name = COEFFICIENT_NAMES[n];
        let f = fld(name);
        let grid: Vec<f64> = match c {
            None => return Err(ctx.err(f, "is missing (give all 8 coefficients, or a table file)")),
            Some(Coefficient::Constant(v)) => vec![ctx.finite(&f, *v)?; ns * no],
            Some(Coefficient::OverSpeed(v)) => {
                if v.len() != ns {
                    return Err(ctx.err(
                        f,
                        format!("lists {} values but speeds_rpm has {ns}", v.len()),
                    ));
                }
                let mut g = Vec::with_capacity(ns * no);
                for _ in 0..no {
                    g.extend_from_slice(v);
                }
                g
            }
            Some(Coefficient::Grid(rows)) => {
                if rows.len() != no {
                    return Err(ctx.err(f, format!("has {} rows but oil_c has {no}", rows.len())));
                }
                let mut g = Vec::with_capacity(ns * no);
                for (r, row) in rows.iter().enumerate() {
                    if row.len() != ns {
                        return Err(ctx.err(
                            format!("{f}[{r}]"),
                            format!("lists {} values but speeds_rpm has {ns}", row.len()),
                        ));
                    }
                    g.extend_from_slice(row);
                }
                g
            }
        };
        for (k, v) in grid.iter().enumerate() {
            ctx.finite(&format!("{f}[{k}]"), *v)?;
        }
        if n == 0 || n == 3 {
            if let Some(v) = grid.iter().find(|v| **v <= 0.0) {
                return Err(ctx.err(f, format!("direct stiffness must be positive, got {v}")));
            }
        }
        values[n] = grid;
    }
    Ok(CoefficientTable {
        speeds_rpm: speeds,
        oil_c: oil,
        values,
    })
}

fn csv_table(ctx: &Ctx, field: &str, name: &str) -> Result<CoefficientTable, ModelError> {
    let path: PathBuf = match ctx.base {
        Some(b) => b.join(name),
        None => PathBuf::from(name),
    };
    let text = std::fs::read_to_string(&path).map_err(|e| {
        ctx.err(
            field,
            format!("cannot read bearing table '{}' ({e})", path.display()),
        )
    })?;
    // Comment lines start with '#'; blank lines are skipped; cells are trimmed.
    let mut records = csv_records(&text, Some(b'#'));
    let bad_csv = |e: csv::Error| {
        ctx.err(
            field,
            format!("bearing table '{}' is not valid CSV ({e})", path.display()),
        )
    };
    let header: Vec<String> = match records.next() {
        Some(h) => h.map_err(bad_csv)?.iter().map(str::to_string).collect(),
        None => {
            return Err(ctx.err(
                field,
                format!("bearing table '{}' is empty", path.display()),
            ));
        }
    };
    let want = ["speed_rpm", "oil_c"]
        .iter()
        .chain(COEFFICIENT_NAMES.iter())
        .map(|s| s.to_string())
        .collect::<Vec<_>>();
    if header != want {
        return Err(ctx.err(
            field,
            format!(
                "bearing table '{}' must have the header '{}'",
                path.display(),
                want.join(",")
            ),
        ));
    }
    let mut rows: Vec<[f64; 10]> = Vec::new();
    for rec in records {
        let rec = rec.map_err(bad_csv)?;
        let ln = rec.position().map_or(0, |p| p.line());
        if rec.len() != 10 {
            return Err(ctx.err(
                field,
                format!(
                    "bearing table '{}' line {}: expected 10 columns, found {}",
                    path.display(),
                    ln,
                    rec.len()
                ),
            ));
        }
        let mut r = [0.0; 10];
        for (k, c) in rec.iter().enumerate() {
            r[k] = c
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    ctx.err(
                        field,
                        format!(
                            "bearing table '{}' line {}: column '{}' is not a number ('{}')",
                            path.display(),
                            ln,
                            want[k],
                            c
                        ),
                    )
                })?;
        }
        rows.push(r);
    }
    let mut speeds: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    speeds.sort_by(f64::total_cmp);
    speeds.dedup();
    let mut oil: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    oil.sort_by(f64::total_cmp);
    oil.dedup();
    let (ns, no) = (speeds.len(), oil.len());
    if rows.len() != ns * no {
        return Err(ctx.err(field, format!("bearing table '{}' must be a full grid: {ns} speeds x {no} temperatures need {} rows, found {}", path.display(), ns * no, rows.len())));
    }
    let mut values: [Vec<f64>; 8] = Default::default();
    for v in values.iter_mut() {
        *v = vec![f64::NAN; ns * no];
    }
    for r in &rows {
        let s = speeds.iter().position(|x| *x == r[0]).unwrap();
        let o = oil.iter().position(|x| *x == r[1]).unwrap();
        for n in 0..8 {
            values[n][o * ns + s] = r[2 + n];
        }
    }
    if values.iter().any(|v| v.iter().any(|x| x.is_nan())) {
        return Err(ctx.err(
            field,
            format!(
                "bearing table '{}' repeats a (speed, temperature) pair",
                path.display()
            ),
        ));
    }
    Ok(CoefficientTable {
        speeds_rpm: speeds,
        oil_c: oil,
        values,
    })
}

fn hot_spot(
    ctx: &Ctx,
    model: &RotorModel,
    i: usize,
    h: &HotSpotFile,
) -> Result<HotSpot, ModelError> {
    let fld = |s: &str| format!("hot_spots[{i}].{s}");
    if h.name.trim().is_empty() {
        return Err(ctx.err(fld("name"), "must not be empty"));
    }
    let n_nodes = model.node_count();
    let z_end = *model.node_z_m.last().unwrap();
    let node = match (h.node, h.z_m) {
        (Some(_), Some(_)) => return Err(ctx.err(fld("node"), "give either node or z_m, not both")),
        (Some(n), None) if n < n_nodes => n,
        (Some(n), None) => {
            return Err(ctx.err(
                fld("node"),
                format!("node {n} is off the shaft (nodes are 0 to {})", n_nodes - 1),
            ));
        }
        (None, Some(z)) => {
            if !(z.is_finite() && z >= 0.0 && z <= z_end) {
                return Err(ctx.err(
                    fld("z_m"),
                    format!("position {z} m is off the shaft (0 to {z_end} m)"),
                ));
            }
            (0..n_nodes)
                .min_by(|&a, &b| {
                    (model.node_z_m[a] - z)
                        .abs()
                        .total_cmp(&(model.node_z_m[b] - z).abs())
                })
                .unwrap()
        }
        (None, None) => return Err(ctx.err(fld("node"), "is missing (give node or z_m)")),
    };
    let law = match h.law.as_str() {
        "displacement" => HeatLaw::Displacement,
        "velocity" => HeatLaw::Velocity,
        "acceleration" => HeatLaw::Acceleration,
        "angle" => HeatLaw::Angle(h.angle_deg.filter(|a| a.is_finite()).ok_or_else(|| {
            ctx.err(
                fld("angle_deg"),
                "is required (a finite number of degrees) when law = \"angle\"",
            )
        })?),
        other => {
            return Err(ctx.err(
                fld("law"),
                format!(
                    "unknown heat law '{other}' (use displacement, velocity, acceleration or angle)"
                ),
            ));
        }
    };
    let (param_field, param) = match (law, &h.p, &h.p_star) {
        (HeatLaw::Acceleration, _, Some(v)) => ("p_star", v),
        (HeatLaw::Acceleration, _, None) => {
            return Err(ctx.err(
                fld("p_star"),
                "is required for the acceleration law (p* in s^2)",
            ));
        }
        (_, Some(v), None) => ("p", v),
        (_, _, Some(_)) => {
            return Err(ctx.err(
                fld("p_star"),
                "is only used by the acceleration law; give p instead",
            ));
        }
        (_, None, None) => return Err(ctx.err(fld("p"), "is missing")),
    };
    let oil = h.oil_c.clone();
    if let Some(o) = &oil {
        ctx.ascending(&fld("oil_c"), o)?;
    }
    let expand = |name: &str, v: &HeatValue| -> Result<Vec<f64>, ModelError> {
        let f = fld(name);
        let out = match (v, &oil) {
            (HeatValue::Constant(c), Some(o)) => vec![*c; o.len()],
            (HeatValue::Constant(c), None) => vec![*c],
            (HeatValue::OverOil(l), Some(o)) if l.len() == o.len() => l.clone(),
            (HeatValue::OverOil(l), Some(o)) => {
                return Err(ctx.err(
                    f,
                    format!("lists {} values but oil_c has {}", l.len(), o.len()),
                ));
            }
            (HeatValue::OverOil(_), None) => {
                return Err(ctx.err(
                    f,
                    "is a list, which needs oil_c to say at which temperatures",
                ));
            }
        };
        for (k, x) in out.iter().enumerate() {
            ctx.finite(&format!("{f}[{k}]"), *x)?;
        }
        Ok(out)
    };
    let param_v = expand(param_field, param)?;
    let q_v = expand("q", &h.q)?;
    if let Some(q) = q_v.iter().find(|q| **q <= 0.0) {
        return Err(ctx.err(
            fld("q"),
            format!("heat removal q must be positive (1/s), got {q}"),
        ));
    }
    let params = HeatParams {
        oil_c: oil.unwrap_or_else(|| vec![0.0]),
        param: param_v,
        q_per_s: q_v,
    };
    let oil_bearing = match &h.oil_bearing {
        Some(t) => Some(model.bearing_index(t).ok_or_else(|| {
            ctx.err(
                fld("oil_bearing"),
                format!("names bearing '{t}', which the model does not have"),
            )
        })?),
        None => model.bearings.iter().position(|b| b.node == node),
    };
    let shape = thermal_shape(ctx, model, i, node, &h.shape)?;
    Ok(HotSpot {
        name: h.name.clone(),
        node,
        law,
        params,
        oil_bearing,
        shape,
        note: h.note.clone(),
    })
}

fn thermal_shape(
    ctx: &Ctx,
    model: &RotorModel,
    i: usize,
    node: usize,
    s: &ShapeFile,
) -> Result<ThermalShape, ModelError> {
    let fld = |f: &str| format!("hot_spots[{i}].shape.{f}");
    let n_nodes = model.node_count();
    let raw = match s.kind.as_str() {
        "vector" => {
            let nodes = s
                .nodes
                .as_ref()
                .ok_or_else(|| ctx.err(fld("nodes"), "is required for a vector shape"))?;
            let defl = s
                .deflection
                .as_ref()
                .ok_or_else(|| ctx.err(fld("deflection"), "is required for a vector shape"))?;
            if defl.len() != nodes.len() {
                return Err(ctx.err(
                    fld("deflection"),
                    format!("lists {} values for {} nodes", defl.len(), nodes.len()),
                ));
            }
            if let Some(sl) = &s.slope {
                if sl.len() != nodes.len() {
                    return Err(ctx.err(
                        fld("slope"),
                        format!("lists {} values for {} nodes", sl.len(), nodes.len()),
                    ));
                }
            }
            let mut shape = ThermalShape {
                deflection: vec![0.0; n_nodes],
                slope: vec![0.0; n_nodes],
            };
            for (k, &n) in nodes.iter().enumerate() {
                if n >= n_nodes {
                    return Err(ctx.err(
                        format!("{}[{k}]", fld("nodes")),
                        format!("node {n} is off the shaft (nodes are 0 to {})", n_nodes - 1),
                    ));
                }
                shape.deflection[n] =
                    ctx.finite(&format!("{}[{k}]", fld("deflection")), defl[k])?;
                if let Some(sl) = &s.slope {
                    shape.slope[n] = ctx.finite(&format!("{}[{k}]", fld("slope")), sl[k])?;
                }
            }
            shape
        }
        "thermal" => {
            let dt = ctx.positive(
                &fld("delta_t_k"),
                s.delta_t_k
                    .ok_or_else(|| ctx.err(fld("delta_t_k"), "is required for a thermal shape"))?,
            )?;
            let len = ctx.positive(
                &fld("heated_length_m"),
                s.heated_length_m.ok_or_else(|| {
                    ctx.err(fld("heated_length_m"), "is required for a thermal shape")
                })?,
            )?;
            let zc = model.node_z_m[node];
            let mut kappa = vec![0.0; model.elements.len()];
            let mut heated = 0;
            for (e, el) in model.elements.iter().enumerate() {
                let zm = 0.5 * (model.node_z_m[e] + model.node_z_m[e + 1]);
                if (zm - zc).abs() <= 0.5 * len {
                    let a = model.materials[el.material]
                        .expansion_per_k
                        .ok_or_else(|| {
                            ctx.err(
                                fld("kind"),
                                format!(
                                    "a thermal shape needs expansion_per_k for material '{}'",
                                    model.materials[el.material].name
                                ),
                            )
                        })?;
                    kappa[e] = a * dt / el.od_m;
                    heated += 1;
                }
            }
            if heated == 0 {
                return Err(ctx.err(fld("heated_length_m"), format!("{len} m heats no element around node {node}; make it at least one element long")));
            }
            let lengths: Vec<f64> = model.elements.iter().map(|e| e.length_m).collect();
            ThermalShape::from_curvature(&lengths, &kappa)
        }
        other => {
            return Err(ctx.err(
                fld("kind"),
                format!("unknown shape kind '{other}' (use vector or thermal)"),
            ));
        }
    };
    raw.normalised(node, &model.bearing_nodes(), &model.node_z_m)
        .map_err(|e| ctx.err(fld("kind"), e.to_string()))
}
