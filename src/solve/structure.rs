//! The assembled structure of eq. (1): `M x'' + (C + Omega G) x' + K x = f`, kept in
//! node-block (block-tridiagonal) form for the fast solver, and expanded to dense
//! matrices for the reference solver.
//!
//! Shaft nodes carry 4 DOFs (h, v, a, b; see `model`). Pedestals add 2 DOFs each; the
//! fast path folds them into their bearing's node block exactly (Schur complement),
//! the dense path keeps them explicit. Supports hold translations rigidly: those DOFs
//! are removed (dense) or replaced by identity rows (blocks).

use num_complex::Complex64 as C64;

use crate::model::shaft::element_matrices;
use crate::model::{BearingCoefficients, DOF_PER_NODE, RotorModel};

/// A real 4x4 node block.
pub type Block = [[f64; 4]; 4];
/// A complex 4x4 node block.
pub type CBlock = [[C64; 4]; 4];

/// A real block-tridiagonal matrix over shaft nodes.
#[derive(Debug, Clone)]
pub struct BlockTridiag {
    /// `diag[k]`: node k with itself.
    pub diag: Vec<Block>,
    /// `upper[k]`: rows of node k, columns of node k+1.
    pub upper: Vec<Block>,
    /// `lower[k]`: rows of node k+1, columns of node k.
    pub lower: Vec<Block>,
}

impl BlockTridiag {
    fn zeros(n: usize) -> Self {
        BlockTridiag {
            diag: vec![[[0.0; 4]; 4]; n],
            upper: vec![[[0.0; 4]; 4]; n.saturating_sub(1)],
            lower: vec![[[0.0; 4]; 4]; n.saturating_sub(1)],
        }
    }

    /// `y = A x` for a vector laid out node by node (4 entries per node).
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let n = self.diag.len();
        let mut y = vec![0.0; n * DOF_PER_NODE];
        for k in 0..n {
            for i in 0..4 {
                let mut s = 0.0;
                for j in 0..4 {
                    s += self.diag[k][i][j] * x[4 * k + j];
                    if k + 1 < n {
                        s += self.upper[k][i][j] * x[4 * (k + 1) + j];
                    }
                    if k > 0 {
                        s += self.lower[k - 1][i][j] * x[4 * (k - 1) + j];
                    }
                }
                y[4 * k + i] = s;
            }
        }
        y
    }

    /// Entry at global DOF (r, c), zero outside the band.
    pub fn get(&self, r: usize, c: usize) -> f64 {
        let (kr, i) = (r / 4, r % 4);
        let (kc, j) = (c / 4, c % 4);
        if kr == kc {
            self.diag[kr][i][j]
        } else if kc == kr + 1 {
            self.upper[kr][i][j]
        } else if kr == kc + 1 {
            self.lower[kc][i][j]
        } else {
            0.0
        }
    }
}

/// A bearing's oil film at one operating point, with its pedestal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingState {
    /// Shaft node.
    pub node: usize,
    /// Film coefficients.
    pub film: BearingCoefficients,
    /// Pedestal (mass kg; k N/m and c N s/m, h and v) when the bearing has one.
    pub pedestal: Option<[f64; 5]>,
}

/// An operating point: shaft speed and oil inlet temperature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Shaft speed Omega, rad/s.
    pub speed_rad_s: f64,
    /// Oil inlet temperature, degC (None: each table's reference row).
    pub oil_c: Option<f64>,
}

/// The speed-independent structure of a model, ready for any operating point.
#[derive(Debug, Clone)]
pub struct Structure {
    /// Number of shaft nodes.
    pub nodes: usize,
    /// Mass, kg.
    pub m: BlockTridiag,
    /// Damping of springs/dampers to ground, N s/m.
    pub c: BlockTridiag,
    /// Gyroscopic matrix (times Omega), kg.
    pub g: BlockTridiag,
    /// Stiffness of rotor and ground springs (bearings added per operating point), N/m.
    pub k: BlockTridiag,
    /// Stiffness of the rotor alone, `K_R` of eq. (2).
    pub kr: BlockTridiag,
    /// Per node: are h and v held rigidly?
    pub fixed: Vec<[bool; 2]>,
}

impl Structure {
    /// Assemble the speed-independent matrices of `model`.
    pub fn new(model: &RotorModel) -> Self {
        let n = model.node_count();
        let mut s = Structure {
            nodes: n,
            m: BlockTridiag::zeros(n),
            c: BlockTridiag::zeros(n),
            g: BlockTridiag::zeros(n),
            k: BlockTridiag::zeros(n),
            kr: BlockTridiag::zeros(n),
            fixed: vec![[false; 2]; n],
        };
        // Plane DOFs inside a node block: h-plane (h, a) = (0, 2), v-plane (v, b) = (1, 3).
        const HP: [usize; 2] = [0, 2];
        const VP: [usize; 2] = [1, 3];
        for (e, el) in model.elements.iter().enumerate() {
            let em = element_matrices(el, &model.materials[el.material], model.options);
            for li in 0..4 {
                for lj in 0..4 {
                    // Element-local index li: node (li / 2), plane DOF (li % 2).
                    let (ni, pi) = (li / 2, li % 2);
                    let (nj, pj) = (lj / 2, lj % 2);
                    for plane in [HP, VP] {
                        let (r, c) = (plane[pi], plane[pj]);
                        add(&mut s.k, e + ni, e + nj, r, c, em.k[li][lj]);
                        add(&mut s.kr, e + ni, e + nj, r, c, em.k[li][lj]);
                        add(&mut s.m, e + ni, e + nj, r, c, em.m[li][lj]);
                    }
                    add(&mut s.g, e + ni, e + nj, HP[pi], VP[pj], em.gp[li][lj]);
                    add(&mut s.g, e + ni, e + nj, VP[pi], HP[pj], -em.gp[li][lj]);
                }
            }
        }
        for d in &model.disks {
            let b = &mut s.m.diag[d.node];
            b[0][0] += d.mass_kg;
            b[1][1] += d.mass_kg;
            if model.options.rotary_inertia {
                b[2][2] += d.id_kg_m2;
                b[3][3] += d.id_kg_m2;
            }
            if model.options.gyroscopic {
                s.g.diag[d.node][2][3] += d.ip_kg_m2;
                s.g.diag[d.node][3][2] -= d.ip_kg_m2;
            }
        }
        for sp in &model.springs {
            s.k.diag[sp.node][0][0] += sp.kh;
            s.k.diag[sp.node][1][1] += sp.kv;
            s.c.diag[sp.node][0][0] += sp.ch;
            s.c.diag[sp.node][1][1] += sp.cv;
        }
        for &n in &model.supports {
            s.fixed[n] = [true, true];
        }
        s
    }

    /// Global index of DOF `i` (0..4) of node `k`.
    pub fn dof(k: usize, i: usize) -> usize {
        DOF_PER_NODE * k + i
    }

    /// Whether global shaft DOF `d` is held by a support.
    pub fn is_fixed(&self, d: usize) -> bool {
        let (k, i) = (d / 4, d % 4);
        i < 2 && self.fixed[k][i]
    }
}

fn add(m: &mut BlockTridiag, ni: usize, nj: usize, r: usize, c: usize, v: f64) {
    if ni == nj {
        m.diag[ni][r][c] += v;
    } else if nj == ni + 1 {
        m.upper[ni][r][c] += v;
    } else {
        m.lower[nj][r][c] += v;
    }
}

/// Bearing states of `model` at `op`; the flag says whether any table was clamped.
pub fn bearing_states(model: &RotorModel, op: &OperatingPoint) -> (Vec<BearingState>, bool) {
    let rpm = crate::sample::rad_s_to_rpm(op.speed_rad_s);
    let mut clamped = false;
    let states = model
        .bearings
        .iter()
        .map(|b| {
            let (film, ex) = b.table.at(rpm, op.oil_c);
            clamped |= ex;
            BearingState {
                node: b.node,
                film,
                pedestal: b
                    .pedestal
                    .as_ref()
                    .map(|p| [p.mass_kg, p.kh, p.kv, p.ch, p.cv]),
            }
        })
        .collect();
    (states, clamped)
}

/// `Z(lambda) = lambda^2 M + lambda (C + Omega G) + K` in node-block form, pedestals
/// condensed into their bearing nodes and support rows/columns replaced by identity.
#[derive(Debug, Clone)]
pub struct ZBlocks {
    /// Diagonal blocks.
    pub diag: Vec<CBlock>,
    /// Upper blocks (k, k+1).
    pub upper: Vec<CBlock>,
    /// Lower blocks (k+1, k).
    pub lower: Vec<CBlock>,
}

impl ZBlocks {
    /// Storage for a structure of `nodes` nodes.
    pub fn new(nodes: usize) -> Self {
        let z = [[C64::new(0.0, 0.0); 4]; 4];
        ZBlocks {
            diag: vec![z; nodes],
            upper: vec![z; nodes.saturating_sub(1)],
            lower: vec![z; nodes.saturating_sub(1)],
        }
    }

    /// Fill with `Z(lambda)` of `s` with `bearings` at speed `omega` (rad/s).
    pub fn fill(&mut self, s: &Structure, bearings: &[BearingState], omega: f64, lambda: C64) {
        let l2 = lambda * lambda;
        let blk = |m: &Block, c: &Block, g: &Block, k: &Block, out: &mut CBlock| {
            for i in 0..4 {
                for j in 0..4 {
                    out[i][j] = l2 * m[i][j] + lambda * (c[i][j] + omega * g[i][j]) + k[i][j];
                }
            }
        };
        for n in 0..s.nodes {
            blk(
                &s.m.diag[n],
                &s.c.diag[n],
                &s.g.diag[n],
                &s.k.diag[n],
                &mut self.diag[n],
            );
        }
        for n in 0..s.nodes.saturating_sub(1) {
            blk(
                &s.m.upper[n],
                &s.c.upper[n],
                &s.g.upper[n],
                &s.k.upper[n],
                &mut self.upper[n],
            );
            blk(
                &s.m.lower[n],
                &s.c.lower[n],
                &s.g.lower[n],
                &s.k.lower[n],
                &mut self.lower[n],
            );
        }
        for b in bearings {
            let add = match b.pedestal {
                None => {
                    let mut zb = [[C64::new(0.0, 0.0); 2]; 2];
                    for i in 0..2 {
                        for j in 0..2 {
                            zb[i][j] = b.film.k[i][j] + lambda * b.film.c[i][j];
                        }
                    }
                    zb
                }
                // One formula for the film in series with the pedestal, shared with the
                // prepared (fast) path.
                Some(pedestal) => PedestalBearing {
                    node: b.node,
                    film: b.film,
                    pedestal,
                    fixed: [false; 2],
                }
                .condensed(lambda, l2),
            };
            for i in 0..2 {
                for j in 0..2 {
                    self.diag[b.node][i][j] += add[i][j];
                }
            }
        }
        // Supports: identity row and column for held translations.
        for n in 0..s.nodes {
            for i in 0..2 {
                if s.fixed[n][i] {
                    for j in 0..4 {
                        self.diag[n][i][j] = C64::new(0.0, 0.0);
                        self.diag[n][j][i] = C64::new(0.0, 0.0);
                        if n + 1 < s.nodes {
                            self.upper[n][i][j] = C64::new(0.0, 0.0);
                            self.lower[n][j][i] = C64::new(0.0, 0.0);
                        }
                        if n > 0 {
                            self.lower[n - 1][i][j] = C64::new(0.0, 0.0);
                            self.upper[n - 1][j][i] = C64::new(0.0, 0.0);
                        }
                    }
                    self.diag[n][i][i] = C64::new(1.0, 0.0);
                }
            }
        }
    }
}

/// A complex 4x4 node block stored as separate real and imaginary parts
/// (structure of arrays), so that row operations on it vectorise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoaBlock {
    /// Real parts, `re[row][col]`.
    pub re: Block,
    /// Imaginary parts, `im[row][col]`.
    pub im: Block,
}

impl SoaBlock {
    /// The zero block.
    pub const ZERO: SoaBlock = SoaBlock {
        re: [[0.0; 4]; 4],
        im: [[0.0; 4]; 4],
    };

    /// Entry (r, c) as a complex number.
    pub fn get(&self, r: usize, c: usize) -> C64 {
        C64::new(self.re[r][c], self.im[r][c])
    }

    /// Add `v` to entry (r, c).
    pub fn add(&mut self, r: usize, c: usize, v: C64) {
        self.re[r][c] += v.re;
        self.im[r][c] += v.im;
    }
}

/// The real, speed-independent coefficient blocks `(M, G, K)` of one node coupling:
/// its part of `Z(lambda) = lambda^2 M + lambda Omega G + K` (dampers to ground and
/// bearings, which sit on diagonal blocks only, are added apart).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coeffs {
    /// Mass, kg (kg m^2 for rotations).
    pub m: Block,
    /// Gyroscopic matrix, kg (multiplied by `lambda Omega`).
    pub g: Block,
    /// Stiffness, N/m.
    pub k: Block,
}

impl Coeffs {
    const ZERO: Coeffs = Coeffs {
        m: [[0.0; 4]; 4],
        g: [[0.0; 4]; 4],
        k: [[0.0; 4]; 4],
    };

    /// `lambda^2 M + lambda Omega G + K` with `lw = lambda Omega`, `l2 = lambda^2`; with
    /// `FMA`, by fused multiply-adds (only where the CPU has them: see `blocklu`).
    #[inline(always)]
    pub fn eval<const FMA: bool>(&self, lw: C64, l2: C64) -> SoaBlock {
        let mut out = SoaBlock::ZERO;
        self.eval_into::<FMA>(lw, l2, &mut out);
        out
    }

    /// [`Self::eval`] into `out`.
    #[inline(always)]
    pub fn eval_into<const FMA: bool>(&self, lw: C64, l2: C64, out: &mut SoaBlock) {
        for i in 0..4 {
            for j in 0..4 {
                let (m, g, k) = (self.m[i][j], self.g[i][j], self.k[i][j]);
                if FMA {
                    out.re[i][j] = l2.re.mul_add(m, lw.re.mul_add(g, k));
                    out.im[i][j] = l2.im.mul_add(m, lw.im * g);
                } else {
                    out.re[i][j] = l2.re * m + lw.re * g + k;
                    out.im[i][j] = l2.im * m + lw.im * g;
                }
            }
        }
    }
}

/// The node blocks of one node: its diagonal block and its couplings to the next node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeCoeffs {
    /// Node k with itself.
    pub diag: Coeffs,
    /// Rows of node k, columns of node k+1 (zero for the last node).
    pub upper: Coeffs,
    /// Rows of node k+1, columns of node k (zero for the last node).
    pub lower: Coeffs,
}

/// A bearing with a pedestal, whose condensed dynamic stiffness is rational in lambda
/// and so is added per lambda.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PedestalBearing {
    /// Shaft node.
    pub node: usize,
    /// Film coefficients.
    pub film: BearingCoefficients,
    /// Pedestal mass kg; kh, kv N/m; ch, cv N s/m.
    pub pedestal: [f64; 5],
    /// Whether h and v of the node are held (then the entry is not added).
    pub fixed: [bool; 2],
}

impl PedestalBearing {
    /// `Zb - Zb (Zb + Zp)^-1 Zb` on the node's translations: the film in series with
    /// the pedestal's own dynamic stiffness `Zp`.
    #[inline]
    pub fn condensed(&self, lambda: C64, l2: C64) -> [[C64; 2]; 2] {
        let mut zb = [[C64::new(0.0, 0.0); 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                zb[i][j] = self.film.k[i][j] + lambda * self.film.c[i][j];
            }
        }
        let [m, kh, kv, ch, cv] = self.pedestal;
        let zp = [l2 * m + lambda * ch + kh, l2 * m + lambda * cv + kv];
        let a = [[zb[0][0] + zp[0], zb[0][1]], [zb[1][0], zb[1][1] + zp[1]]];
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let inv = [
            [a[1][1] / det, -a[0][1] / det],
            [-a[1][0] / det, a[0][0] / det],
        ];
        let mut t = [[C64::new(0.0, 0.0); 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let mut acc = C64::new(0.0, 0.0);
                for p in 0..2 {
                    for q in 0..2 {
                        acc += zb[i][p] * inv[p][q] * zb[q][j];
                    }
                }
                t[i][j] = zb[i][j] - acc;
            }
        }
        t
    }
}

/// Terms of a diagonal block that are not in [`Coeffs`]: dampers to ground and
/// bearings without pedestal, `K + lambda C` (support rows and columns cleared).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiagExtra {
    /// Shaft node.
    pub node: usize,
    /// Stiffness, N/m.
    pub k: Block,
    /// Damping, N s/m.
    pub c: Block,
}

/// `Z(lambda)` of a structure at one operating point (speed and bearing states), as
/// real coefficient blocks. The speed-independent blocks (`M`, `G`, `K`, supports
/// folded in) are built once; an operating point changes only the speed and the few
/// bearing and damper terms, so preparing one costs almost nothing and each lambda
/// one `lambda^2 M + lambda Omega G + K` per block plus those terms. Same matrix as
/// [`ZBlocks::fill`].
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedZ {
    /// Speed Omega, rad/s, this was prepared for.
    pub omega: f64,
    /// Bearing states this was prepared for.
    pub bearings: Vec<BearingState>,
    /// Per node, speed-independent.
    pub nodes: Vec<NodeCoeffs>,
    /// Dampers to ground and bearings without pedestal.
    pub extras: Vec<DiagExtra>,
    /// Bearings with pedestals, added per lambda.
    pub pedestals: Vec<PedestalBearing>,
    /// Per node: does an extra or a pedestal term sit there?
    has_extra: Vec<bool>,
}

impl PreparedZ {
    /// Prepare `Z` of `s` with `bearings` at speed `omega` (rad/s).
    pub fn new(s: &Structure, bearings: &[BearingState], omega: f64) -> Self {
        let n = s.nodes;
        let combine = |m: &Block, g: &Block, k: &Block| Coeffs {
            m: *m,
            g: *g,
            k: *k,
        };
        let mut nodes: Vec<NodeCoeffs> = (0..n)
            .map(|k| {
                let last = k + 1 >= n;
                NodeCoeffs {
                    diag: combine(&s.m.diag[k], &s.g.diag[k], &s.k.diag[k]),
                    upper: if last {
                        Coeffs::ZERO
                    } else {
                        combine(&s.m.upper[k], &s.g.upper[k], &s.k.upper[k])
                    },
                    lower: if last {
                        Coeffs::ZERO
                    } else {
                        combine(&s.m.lower[k], &s.g.lower[k], &s.k.lower[k])
                    },
                }
            })
            .collect();
        // Supports: identity row and column for held translations.
        let clear_row = |c: &mut Coeffs, i: usize| {
            for j in 0..4 {
                c.m[i][j] = 0.0;
                c.g[i][j] = 0.0;
                c.k[i][j] = 0.0;
            }
        };
        let clear_col = |c: &mut Coeffs, j: usize| {
            for i in 0..4 {
                c.m[i][j] = 0.0;
                c.g[i][j] = 0.0;
                c.k[i][j] = 0.0;
            }
        };
        for k in 0..n {
            for i in 0..2 {
                if s.fixed[k][i] {
                    clear_row(&mut nodes[k].diag, i);
                    clear_col(&mut nodes[k].diag, i);
                    if k + 1 < n {
                        clear_row(&mut nodes[k].upper, i);
                        clear_col(&mut nodes[k].lower, i);
                    }
                    if k > 0 {
                        clear_row(&mut nodes[k - 1].lower, i);
                        clear_col(&mut nodes[k - 1].upper, i);
                    }
                    nodes[k].diag.k[i][i] = 1.0;
                }
            }
        }
        let mut p = PreparedZ {
            omega,
            bearings: Vec::new(),
            nodes,
            extras: Vec::new(),
            pedestals: Vec::new(),
            has_extra: vec![false; n],
        };
        p.refill(s, bearings, omega);
        p
    }

    /// Prepare again, for `bearings` at `omega` (the structure `s` must be the one
    /// this was made from: only the speed, bearing and damper terms are redone).
    pub fn refill(&mut self, s: &Structure, bearings: &[BearingState], omega: f64) {
        let n = s.nodes;
        // Dampers to ground act on one node each: C has diagonal blocks only.
        debug_assert!(
            s.c.upper
                .iter()
                .chain(&s.c.lower)
                .all(|b| b.iter().flatten().all(|v| *v == 0.0))
        );
        self.extras.clear();
        self.pedestals.clear();
        for (k, c) in s.c.diag.iter().enumerate() {
            if c.iter().flatten().any(|v| *v != 0.0) {
                self.extras.push(DiagExtra {
                    node: k,
                    k: [[0.0; 4]; 4],
                    c: *c,
                });
            }
        }
        for b in bearings {
            match b.pedestal {
                None => {
                    let mut e = DiagExtra {
                        node: b.node,
                        k: [[0.0; 4]; 4],
                        c: [[0.0; 4]; 4],
                    };
                    for i in 0..2 {
                        for j in 0..2 {
                            e.k[i][j] = b.film.k[i][j];
                            e.c[i][j] = b.film.c[i][j];
                        }
                    }
                    self.extras.push(e);
                }
                Some(p) => self.pedestals.push(PedestalBearing {
                    node: b.node,
                    film: b.film,
                    pedestal: p,
                    fixed: s.fixed[b.node],
                }),
            }
        }
        // Supports hold: clear the extras' rows and columns of held translations.
        for e in &mut self.extras {
            for i in 0..2 {
                if s.fixed[e.node][i] {
                    for j in 0..4 {
                        e.k[i][j] = 0.0;
                        e.k[j][i] = 0.0;
                        e.c[i][j] = 0.0;
                        e.c[j][i] = 0.0;
                    }
                }
            }
        }
        self.has_extra.clear();
        self.has_extra.resize(n, false);
        for e in &self.extras {
            self.has_extra[e.node] = true;
        }
        for p in &self.pedestals {
            self.has_extra[p.node] = true;
        }
        self.omega = omega;
        self.bearings.clear();
        self.bearings.extend_from_slice(bearings);
    }

    /// Diagonal block of node `k` of `Z(lambda)`, `l2 = lambda^2`.
    #[inline(always)]
    pub fn diag<const FMA: bool>(&self, k: usize, lambda: C64, l2: C64) -> SoaBlock {
        let mut z = self.nodes[k].diag.eval::<FMA>(lambda * self.omega, l2);
        if self.has_extra[k] {
            self.add_extras(k, lambda, l2, &mut z);
        }
        z
    }

    /// Add the extra and pedestal terms of node `k` to `z` (rare: kept out of line).
    #[inline(never)]
    fn add_extras(&self, k: usize, lambda: C64, l2: C64, z: &mut SoaBlock) {
        for e in self.extras.iter().filter(|e| e.node == k) {
            for i in 0..4 {
                for j in 0..4 {
                    z.add(i, j, e.k[i][j] + lambda * e.c[i][j]);
                }
            }
        }
        for p in self.pedestals.iter().filter(|p| p.node == k) {
            let add = p.condensed(lambda, l2);
            for i in 0..2 {
                for j in 0..2 {
                    if !p.fixed[i] && !p.fixed[j] {
                        z.add(i, j, add[i][j]);
                    }
                }
            }
        }
    }

    /// Whether this was prepared for `bearings` at `omega`.
    pub fn is_for(&self, bearings: &[BearingState], omega: f64) -> bool {
        self.omega == omega && self.bearings == bearings
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
}
