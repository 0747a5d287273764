//! The Timoshenko shaft element (Nelson 1980; Friswell et al., *Dynamics of Rotating
//! Machines*, 2010, ch. 5): stiffness with shear deformation, consistent translational
//! and rotary mass, and the gyroscopic matrix.
//!
//! One bending plane has element DOFs `(w1, s1, w2, s2)`, deflections and slopes at the
//! two nodes; both planes use the same matrices because the model writes rotations as
//! slopes (see `model`). The gyroscopic coupling between the planes is `G[h-plane,
//! v-plane] = +Gp`, `G[v-plane, h-plane] = -Gp`, where `Gp` is the rotary-inertia
//! matrix with the polar instead of the diametral inertia.

use super::{BeamOptions, Element, Material};

/// A 4x4 element matrix over `(w1, s1, w2, s2)` of one plane.
pub type PlaneMatrix = [[f64; 4]; 4];

/// The matrices of one shaft element, per plane.
#[derive(Debug, Clone, PartialEq)]
pub struct ElementMatrices {
    /// Stiffness, N/m (and N, N m in the slope rows/columns).
    pub k: PlaneMatrix,
    /// Consistent mass (translational + rotary), kg.
    pub m: PlaneMatrix,
    /// Gyroscopic block `Gp` (multiplied by Omega), kg.
    pub gp: PlaneMatrix,
}

/// Cowper's shear coefficient of a hollow circular section.
pub fn shear_coefficient(od: f64, id: f64, poisson: f64) -> f64 {
    let m = id / od;
    let m2 = m * m;
    let a = (1.0 + m2) * (1.0 + m2);
    6.0 * (1.0 + poisson) * a / ((7.0 + 6.0 * poisson) * a + (20.0 + 12.0 * poisson) * m2)
}

/// Matrices of `el` (material `mat`) with the given beam options.
pub fn element_matrices(el: &Element, mat: &Material, opt: BeamOptions) -> ElementMatrices {
    use std::f64::consts::PI;
    let l = el.length_m;
    let (ro, ri) = (0.5 * el.od_m, 0.5 * el.id_m);
    let area = PI * (ro * ro - ri * ri);
    let inertia = PI / 4.0 * (ro.powi(4) - ri.powi(4));
    let ei = mat.e_pa * inertia;
    let phi = if opt.shear {
        12.0 * ei / (shear_coefficient(el.od_m, el.id_m, mat.poisson) * mat.g_pa() * area * l * l)
    } else {
        0.0
    };
    let c = ei / (l * l * l * (1.0 + phi));
    let k = [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [
            6.0 * l * c,
            (4.0 + phi) * l * l * c,
            -6.0 * l * c,
            (2.0 - phi) * l * l * c,
        ],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [
            6.0 * l * c,
            (2.0 - phi) * l * l * c,
            -6.0 * l * c,
            (4.0 + phi) * l * l * c,
        ],
    ];
    let rho = mat.density_kg_m3;
    let p2 = phi * phi;
    let mt = rho * area * l / ((1.0 + phi) * (1.0 + phi));
    let m1 = 13.0 / 35.0 + 7.0 * phi / 10.0 + p2 / 3.0;
    let m2 = (11.0 / 210.0 + 11.0 * phi / 120.0 + p2 / 24.0) * l;
    let m3 = 9.0 / 70.0 + 3.0 * phi / 10.0 + p2 / 6.0;
    let m4 = -(13.0 / 420.0 + 3.0 * phi / 40.0 + p2 / 24.0) * l;
    let m5 = (1.0 / 105.0 + phi / 60.0 + p2 / 120.0) * l * l;
    let m6 = -(1.0 / 140.0 + phi / 60.0 + p2 / 120.0) * l * l;
    let mtr = [
        [m1, m2, m3, m4],
        [m2, m5, -m4, m6],
        [m3, -m4, m1, -m2],
        [m4, m6, -m2, m5],
    ];
    // Rotary-inertia pattern, per unit of rho*I/(L (1+phi)^2).
    let r1 = 6.0 / 5.0;
    let r2 = (1.0 / 10.0 - phi / 2.0) * l;
    let r3 = (2.0 / 15.0 + phi / 6.0 + p2 / 3.0) * l * l;
    let r4 = (-1.0 / 30.0 - phi / 6.0 + p2 / 6.0) * l * l;
    let rot = [
        [r1, r2, -r1, r2],
        [r2, r3, -r2, r4],
        [-r1, -r2, r1, -r2],
        [r2, r4, -r2, r3],
    ];
    let mr = rho * inertia / (l * (1.0 + phi) * (1.0 + phi));
    let mut m = [[0.0; 4]; 4];
    let mut gp = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = mt * mtr[i][j]
                + if opt.rotary_inertia {
                    mr * rot[i][j]
                } else {
                    0.0
                };
            // Polar inertia of a circular section is twice the diametral one.
            gp[i][j] = if opt.gyroscopic {
                2.0 * mr * rot[i][j]
            } else {
                0.0
            };
        }
    }
    ElementMatrices { k, m, gp }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steel() -> Material {
        Material {
            name: "s".into(),
            e_pa: 2.1e11,
            poisson: 0.3,
            density_kg_m3: 7800.0,
            expansion_per_k: None,
        }
    }

    #[test]
    fn mass_matrix_carries_the_element_mass_in_translation() {
        let el = Element {
            length_m: 0.5,
            od_m: 0.2,
            id_m: 0.05,
            material: 0,
        };
        let opt = BeamOptions {
            shear: true,
            rotary_inertia: true,
            gyroscopic: true,
        };
        let e = element_matrices(&el, &steel(), opt);
        // A rigid translation (w = 1, s = 0 at both nodes) has kinetic energy of the
        // whole element mass: u^T M u = m.
        let u = [1.0, 0.0, 1.0, 0.0];
        let mut e_kin = 0.0;
        for i in 0..4 {
            for j in 0..4 {
                e_kin += u[i] * e.m[i][j] * u[j];
            }
        }
        let mass = 7800.0 * std::f64::consts::PI * (0.1f64.powi(2) - 0.025f64.powi(2)) * 0.5;
        assert!((e_kin - mass).abs() < 1e-9 * mass, "{e_kin} vs {mass}");
        // Rigid-body motions are stress-free.
        let rot = [0.0, 1.0, 0.5, 1.0];
        for row in &e.k {
            let f: f64 = row.iter().zip(u.iter()).map(|(a, b)| a * b).sum();
            let g: f64 = row.iter().zip(rot.iter()).map(|(a, b)| a * b).sum();
            assert!(f.abs() < 1e-6 && g.abs() < 1e-3, "{f} {g}");
        }
    }

    #[test]
    fn cowper_coefficient_of_a_solid_section() {
        assert!((shear_coefficient(1.0, 0.0, 0.3) - 6.0 * 1.3 / 8.8).abs() < 1e-12);
    }
}
