//! The dense reference solver: the whole first-order system of eq. (11), condensed
//! exactly where DOFs carry no mass, balanced, and solved by a dense eigenvalue
//! decomposition (faer). The picked thermal root is then polished on the 2x2 (2n x 2n)
//! characteristic equation with `H` from a dense LU of `Z(lambda)` over all free DOFs,
//! pedestals explicit — an assembly and factorisation path independent of the fast
//! solver's block form.
//!
//! Meant for validation and small models: the cost is O(N^3) in the number of DOFs.

use faer::Mat;
use faer::linalg::solvers::Solve;
use nalgebra::DMatrix;
use num_complex::Complex64 as C64;

use super::structure::{OperatingPoint, Structure, bearing_states};
use super::thermal::{
    SolveError, ThermalEigenvalue, ThermalSpec, check_specs, kr_times_shape, track_exponent,
};
use crate::model::{DOF_PER_NODE, RotorModel};

/// Dense real matrices of the structure over its free DOFs (shaft DOFs not held by
/// supports, then two per pedestal).
#[derive(Debug, Clone)]
pub struct DenseStructure {
    /// Mass, kg.
    pub m: Vec<Vec<f64>>,
    /// Damping including `Omega G`, N s/m.
    pub d: Vec<Vec<f64>>,
    /// Stiffness, N/m.
    pub k: Vec<Vec<f64>>,
    /// Global shaft DOF of each free DOF (None for pedestal DOFs).
    pub shaft_dof: Vec<Option<usize>>,
    /// Free-DOF index of each global shaft DOF (None when held).
    pub free_of: Vec<Option<usize>>,
}

/// Assemble the dense structure of `model` at `op`.
pub fn dense_structure(model: &RotorModel, op: &OperatingPoint) -> DenseStructure {
    let s = Structure::new(model);
    let (bearings, _) = bearing_states(model, op);
    let omega = op.speed_rad_s;
    let n_shaft = s.nodes * DOF_PER_NODE;
    let mut free_of = vec![None; n_shaft];
    let mut shaft_dof = Vec::new();
    for (d, f) in free_of.iter_mut().enumerate() {
        if !s.is_fixed(d) {
            *f = Some(shaft_dof.len());
            shaft_dof.push(Some(d));
        }
    }
    let n_ped = bearings.iter().filter(|b| b.pedestal.is_some()).count();
    let n = shaft_dof.len() + 2 * n_ped;
    for _ in 0..2 * n_ped {
        shaft_dof.push(None);
    }
    let mut m = vec![vec![0.0; n]; n];
    let mut d = vec![vec![0.0; n]; n];
    let mut k = vec![vec![0.0; n]; n];
    for r in 0..n_shaft {
        let Some(fr) = free_of[r] else { continue };
        let lo = (r / 4).saturating_sub(1) * 4;
        let hi = ((r / 4 + 2) * 4).min(n_shaft);
        for c in lo..hi {
            let Some(fc) = free_of[c] else { continue };
            m[fr][fc] = s.m.get(r, c);
            d[fr][fc] = s.c.get(r, c) + omega * s.g.get(r, c);
            k[fr][fc] = s.k.get(r, c);
        }
    }
    let mut next_ped = n - 2 * n_ped;
    for b in &bearings {
        let nd = [
            free_of[DOF_PER_NODE * b.node],
            free_of[DOF_PER_NODE * b.node + 1],
        ];
        let Some(pedestal) = b.pedestal else {
            for i in 0..2 {
                for j in 0..2 {
                    if let (Some(r), Some(c)) = (nd[i], nd[j]) {
                        k[r][c] += b.film.k[i][j];
                        d[r][c] += b.film.c[i][j];
                    }
                }
            }
            continue;
        };
        let pd = [next_ped, next_ped + 1];
        next_ped += 2;
        let [pm, kh, kv, ch, cv] = pedestal;
        for i in 0..2 {
            for j in 0..2 {
                let (kb, cb) = (b.film.k[i][j], b.film.c[i][j]);
                if let (Some(r), Some(c)) = (nd[i], nd[j]) {
                    k[r][c] += kb;
                    d[r][c] += cb;
                }
                if let Some(r) = nd[i] {
                    k[r][pd[j]] -= kb;
                    d[r][pd[j]] -= cb;
                }
                if let Some(c) = nd[j] {
                    k[pd[i]][c] -= kb;
                    d[pd[i]][c] -= cb;
                }
                k[pd[i]][pd[j]] += kb;
                d[pd[i]][pd[j]] += cb;
            }
        }
        m[pd[0]][pd[0]] += pm;
        m[pd[1]][pd[1]] += pm;
        k[pd[0]][pd[0]] += kh;
        k[pd[1]][pd[1]] += kv;
        d[pd[0]][pd[0]] += ch;
        d[pd[1]][pd[1]] += cv;
    }
    DenseStructure {
        m,
        d,
        k,
        shaft_dof,
        free_of,
    }
}

/// The reference result: the raw dense root and the polished one, per hot spot.
#[derive(Debug, Clone)]
pub struct DenseResult {
    /// Polished thermal eigenvalues, in the order of the specs.
    pub eigenvalues: Vec<ThermalEigenvalue>,
    /// The roots as the dense eigen solve gave them, `lambda` in 1/s.
    pub raw: Vec<C64>,
    /// Size of the first-order system that was solved.
    pub state_size: usize,
}

/// All eigenvalues of the first-order form of `M q'' + D q' + K q = 0`, with massless
/// DOFs handled exactly: DOFs with neither mass nor damping are condensed statically,
/// DOFs with damping but no mass stay first order.
pub fn quadratic_eigenvalues(
    m: &[Vec<f64>],
    d: &[Vec<f64>],
    k: &[Vec<f64>],
) -> Result<Vec<C64>, SolveError> {
    let n = m.len();
    let row_nonzero = |a: &[Vec<f64>], r: usize| a[r].iter().any(|v| *v != 0.0);
    let a_idx: Vec<usize> = (0..n).filter(|&r| row_nonzero(m, r)).collect();
    let b_idx: Vec<usize> = (0..n)
        .filter(|&r| !row_nonzero(m, r) && row_nonzero(d, r))
        .collect();
    let c_idx: Vec<usize> = (0..n)
        .filter(|&r| !row_nonzero(m, r) && !row_nonzero(d, r))
        .collect();
    let r_idx: Vec<usize> = a_idx.iter().chain(b_idx.iter()).copied().collect();
    let (na, nb, nr) = (a_idx.len(), b_idx.len(), r_idx.len());
    let sub = |a: &[Vec<f64>], rows: &[usize], cols: &[usize]| {
        Mat::<f64>::from_fn(rows.len(), cols.len(), |i, j| a[rows[i]][cols[j]])
    };
    // Static condensation: q_c = T q_r with T = -K_cc^-1 K_cr.
    let t = if c_idx.is_empty() {
        Mat::<f64>::zeros(0, nr)
    } else {
        let kcc = sub(k, &c_idx, &c_idx);
        let kcr = sub(k, &c_idx, &r_idx);
        let lu = kcc.partial_piv_lu();
        let mut t = lu.solve(&kcr);
        t *= faer::Scale(-1.0);
        if t.col_iter().any(|c| c.iter().any(|v| !v.is_finite())) {
            return Err(SolveError::Singular);
        }
        t
    };
    let reduce = |a: &[Vec<f64>]| -> Mat<f64> {
        let mut out = sub(a, &r_idx, &r_idx);
        if !c_idx.is_empty() {
            out += sub(a, &r_idx, &c_idx) * &t;
        }
        out
    };
    let (mr, dr, kr) = (reduce(m), reduce(d), reduce(k));
    // First-order state y = [q_a, q_b, v_a]; E [v_a'; q_b'] = -(D v_a + K q_r) on rows a, b.
    let ns = na + nr;
    let mut e = Mat::<f64>::zeros(nr, nr);
    for i in 0..nr {
        for j in 0..na {
            e[(i, j)] = mr[(i, j)];
        }
        for j in 0..nb {
            e[(i, na + j)] = dr[(i, na + j)];
        }
    }
    let mut rhs = Mat::<f64>::zeros(nr, ns);
    for i in 0..nr {
        for j in 0..nr {
            rhs[(i, j)] = -kr[(i, j)];
        }
        for j in 0..na {
            rhs[(i, nr + j)] = -dr[(i, j)];
        }
    }
    let sol = e.partial_piv_lu().solve(&rhs);
    let mut a = Mat::<f64>::zeros(ns, ns);
    for j in 0..na {
        a[(j, nr + j)] = 1.0;
    }
    for i in 0..na {
        for j in 0..ns {
            a[(nr + i, j)] = sol[(i, j)];
        }
    }
    for i in 0..nb {
        for j in 0..ns {
            a[(na + i, j)] = sol[(na + i, j)];
        }
    }
    balance(&mut a);
    a.eigenvalues()
        .map_err(|e| SolveError::NoConvergence(format!("dense eigenvalues: {e:?}")))
}

/// Diagonal similarity scaling by powers of two (Parlett-Reinsch), so that rows and
/// columns have comparable norms: stiffness near 1e12 beside masses near 1e3 would
/// otherwise cost digits in alpha.
pub fn balance(a: &mut Mat<f64>) {
    let n = a.nrows();
    let mut converged = false;
    let mut sweeps = 0;
    while !converged && sweeps < 100 {
        converged = true;
        sweeps += 1;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += a[(j, i)].abs();
                    r += a[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let (mut cc, mut rr) = (c, r);
            while cc < rr / 2.0 {
                f *= 2.0;
                cc *= 2.0;
                rr /= 2.0;
            }
            while cc >= rr * 2.0 {
                f /= 2.0;
                cc /= 2.0;
                rr *= 2.0;
            }
            if (cc + rr) < 0.95 * s {
                converged = false;
                for j in 0..n {
                    a[(i, j)] /= f;
                    a[(j, i)] *= f;
                }
            }
        }
    }
}

/// The reference thermal eigenvalues at `op` for `specs` acting together.
pub fn thermal_eigenvalues(
    model: &RotorModel,
    op: &OperatingPoint,
    specs: &[ThermalSpec],
) -> Result<DenseResult, SolveError> {
    check_specs(model, op, specs)?;
    let omega = op.speed_rad_s;
    let ds = dense_structure(model, op);
    let structure = Structure::new(model);
    let n = ds.m.len();
    let nh = specs.len();
    let nt = n + 2 * nh;
    // The extended system (11): q = [x; x_T].
    let mut m = vec![vec![0.0; nt]; nt];
    let mut d = vec![vec![0.0; nt]; nt];
    let mut k = vec![vec![0.0; nt]; nt];
    for i in 0..n {
        m[i][..n].copy_from_slice(&ds.m[i]);
        d[i][..n].copy_from_slice(&ds.d[i]);
        k[i][..n].copy_from_slice(&ds.k[i]);
    }
    let mut kri_cols = Vec::new();
    for (h, spec) in specs.iter().enumerate() {
        let hs = &model.hot_spots[spec.hot_spot];
        let cols = kr_times_shape(&structure, &hs.shape.deflection, &hs.shape.slope);
        let t0 = n + 2 * h;
        for (c, col) in cols.iter().enumerate() {
            for (g, v) in col.iter().enumerate() {
                if let Some(f) = ds.free_of[g] {
                    k[f][t0 + c] = -v.re;
                }
            }
        }
        kri_cols.push(cols);
        let hsd = [
            ds.free_of[DOF_PER_NODE * hs.node],
            ds.free_of[DOF_PER_NODE * hs.node + 1],
        ];
        let (Some(xh), Some(xv)) = (hsd[0], hsd[1]) else {
            return Err(SolveError::Input(format!(
                "hot spot '{}' sits on a rigid support, where the shaft cannot move",
                hs.name
            )));
        };
        let (sn, cs) = spec.law.angle_rad().sin_cos();
        let pe = spec.effective_p(omega) * omega;
        // P = -p Omega R(phi) on the hot-spot translations; Q = [[q, Omega], [-Omega, q]].
        k[t0][xh] = -pe * cs;
        k[t0][xv] = pe * sn;
        k[t0 + 1][xh] = -pe * sn;
        k[t0 + 1][xv] = -pe * cs;
        k[t0][t0] = spec.q_per_s;
        k[t0][t0 + 1] = omega;
        k[t0 + 1][t0] = -omega;
        k[t0 + 1][t0 + 1] = spec.q_per_s;
        d[t0][t0] = 1.0;
        d[t0 + 1][t0 + 1] = 1.0;
    }
    let ev = quadratic_eigenvalues(&m, &d, &k)?;
    let state_size = ev.len();
    // Polish on the characteristic equation with a dense complex LU of Z(lambda).
    let receptance = |s: C64| -> Result<DMatrix<C64>, SolveError> {
        let lam = C64::new(0.0, omega) + s;
        let z = Mat::<C64>::from_fn(n, n, |i, j| {
            lam * lam * ds.m[i][j] + lam * ds.d[i][j] + ds.k[i][j]
        });
        let mut rhs = Mat::<C64>::zeros(n, 2 * nh);
        for (h, cols) in kri_cols.iter().enumerate() {
            for (c, col) in cols.iter().enumerate() {
                for (g, v) in col.iter().enumerate() {
                    if let Some(f) = ds.free_of[g] {
                        rhs[(f, 2 * h + c)] = *v;
                    }
                }
            }
        }
        let x = z.partial_piv_lu().solve(&rhs);
        let mut hm = DMatrix::<C64>::zeros(2 * nh, 2 * nh);
        for (i, spec) in specs.iter().enumerate() {
            let node = model.hot_spots[spec.hot_spot].node;
            for r in 0..2 {
                let f =
                    ds.free_of[DOF_PER_NODE * node + r].expect("hot spot translations are free");
                for c in 0..2 * nh {
                    hm[(2 * i + r, c)] = x[(f, c)];
                }
            }
        }
        if hm.iter().any(|v| !v.re.is_finite() || !v.im.is_finite()) {
            return Err(SolveError::Singular);
        }
        Ok(hm)
    };
    // With one hot spot the dense root starts the polishing; with several, each root is
    // followed from p = 0 (see track_exponent) and the dense root nearest it reported.
    let mut taken = vec![false; ev.len()];
    let mut raw = Vec::new();
    let mut eigenvalues = Vec::new();
    for (kk, spec) in specs.iter().enumerate() {
        let start = if nh == 1 {
            let target = C64::new(-spec.q_per_s, omega);
            let best = ev
                .iter()
                .copied()
                .min_by(|a, b| (a - target).norm().total_cmp(&(b - target).norm()))
                .ok_or_else(|| {
                    SolveError::NoConvergence("the dense solve returned no eigenvalues".into())
                })?;
            best - C64::new(0.0, omega)
        } else {
            C64::new(-spec.q_per_s, 0.0)
        };
        let (s, it) = track_exponent(specs, kk, omega, &receptance, start)?;
        let lam = C64::new(0.0, omega) + s;
        let (best, _) = ev
            .iter()
            .enumerate()
            .filter(|(i, _)| !taken[*i])
            .min_by(|a, b| (a.1 - lam).norm().total_cmp(&(b.1 - lam).norm()))
            .ok_or_else(|| SolveError::NoConvergence("no eigenvalue left to pick".into()))?;
        taken[best] = true;
        raw.push(ev[best]);
        eigenvalues.push(ThermalEigenvalue {
            alpha_per_s: s.re,
            spiral_rate_rad_s: s.im,
            speed_rad_s: omega,
            hot_spot: spec.hot_spot,
            iterations: it,
        });
    }
    Ok(DenseResult {
        eigenvalues,
        raw,
        state_size,
    })
}
