//! Block-tridiagonal LU of `Z(lambda)` in node order (block Thomas algorithm), with
//! partial pivoting inside each 4x4 pivot block. A shaft train is a chain of nodes, so
//! this costs O(nodes) and a thermal eigenvalue of a 1000-DOF train a few
//! factorisations of a few tens of microseconds.
//!
//! The factorisation is *twisted* at a node `t`: nodes `0..t` are eliminated from the
//! start of the train, nodes `t+1..n` from its end, and the two meet in a 4x4 block at
//! `t`. It solves any right-hand side; when the right-hand side is zero outside a few
//! nodes and only node `t` (or a few nodes near it) is wanted, as for the thermal
//! receptance at a hot spot, the solve touches only those nodes.
//!
//! The blocks are filled from the prepared real coefficients inside the elimination
//! sweep (no separate fill pass), and stored as separate real and imaginary parts so
//! that the 4x4 row operations vectorise.

use num_complex::Complex64 as C64;

use super::structure::{PreparedZ, SoaBlock};

/// LU of one 4x4 block with row pivoting.
#[derive(Debug, Clone, Copy)]
struct Lu4 {
    /// Unit lower factor below the diagonal, upper factor on and above it.
    a: SoaBlock,
    piv: [u8; 4],
    /// Reciprocals of the pivots (real and imaginary parts): complex division is slow.
    inv_re: [f64; 4],
    inv_im: [f64; 4],
}

const LU_ZERO: Lu4 = Lu4 {
    a: SoaBlock::ZERO,
    piv: [0, 1, 2, 3],
    inv_re: [0.0; 4],
    inv_im: [0.0; 4],
};

/// `x -= (ar + i ai) y` on a row of 4 complex entries; with `FMA`, by fused
/// multiply-adds (only used where the CPU has them, see [`BlockLu::factor`]).
#[inline(always)]
fn row_sub<const FMA: bool>(
    xr: &mut [f64; 4],
    xi: &mut [f64; 4],
    ar: f64,
    ai: f64,
    yr: &[f64; 4],
    yi: &[f64; 4],
) {
    for j in 0..4 {
        if FMA {
            xr[j] = (-ar).mul_add(yr[j], ai.mul_add(yi[j], xr[j]));
            xi[j] = (-ar).mul_add(yi[j], (-ai).mul_add(yr[j], xi[j]));
        } else {
            xr[j] -= ar * yr[j] - ai * yi[j];
            xi[j] -= ar * yi[j] + ai * yr[j];
        }
    }
}

/// LU of `s` with row pivoting into `out` (written in place: a returned `Lu4` would
/// be copied by a `memcpy` call per node); false if a pivot is zero or not finite.
#[inline(always)]
fn lu4_into(out: &mut Lu4, s: &SoaBlock) -> bool {
    out.a = *s;
    let a = &mut out.a;
    let mut piv = [0u8, 1, 2, 3];
    let mut inv_re = [0.0; 4];
    let mut inv_im = [0.0; 4];
    for k in 0..4 {
        let mut p = k;
        let mut best = a.re[k][k] * a.re[k][k] + a.im[k][k] * a.im[k][k];
        for r in k + 1..4 {
            let v = a.re[r][k] * a.re[r][k] + a.im[r][k] * a.im[r][k];
            if v > best {
                best = v;
                p = r;
            }
        }
        if !(best > 0.0) || !best.is_finite() {
            return false;
        }
        if p != k {
            a.re.swap(p, k);
            a.im.swap(p, k);
            piv.swap(p, k);
        }
        let r2 = 1.0 / (a.re[k][k] * a.re[k][k] + a.im[k][k] * a.im[k][k]);
        let inv = C64::new(a.re[k][k] * r2, -a.im[k][k] * r2);
        inv_re[k] = inv.re;
        inv_im[k] = inv.im;
        for r in k + 1..4 {
            let (xr, xi) = (a.re[r][k], a.im[r][k]);
            let fr = xr * inv.re - xi * inv.im;
            let fi = xr * inv.im + xi * inv.re;
            a.re[r][k] = fr;
            a.im[r][k] = fi;
            for c in k + 1..4 {
                let (tr, ti) = (a.re[k][c], a.im[k][c]);
                a.re[r][c] -= fr * tr - fi * ti;
                a.im[r][c] -= fr * ti + fi * tr;
            }
        }
    }
    out.piv = piv;
    out.inv_re = inv_re;
    out.inv_im = inv_im;
    true
}

impl Lu4 {
    /// `S^-1 B` for a 4x4 block `B`, row operations on whole rows.
    #[inline(always)]
    fn solve_block_into<const FMA: bool>(&self, b: &SoaBlock, x: &mut SoaBlock) {
        for i in 0..4 {
            x.re[i] = b.re[self.piv[i] as usize];
            x.im[i] = b.im[self.piv[i] as usize];
        }
        for r in 1..4 {
            for c in 0..r {
                let (ar, ai) = (self.a.re[r][c], self.a.im[r][c]);
                let (yr, yi) = (x.re[c], x.im[c]);
                row_sub::<FMA>(&mut x.re[r], &mut x.im[r], ar, ai, &yr, &yi);
            }
        }
        for r in (0..4).rev() {
            for c in r + 1..4 {
                let (ar, ai) = (self.a.re[r][c], self.a.im[r][c]);
                let (yr, yi) = (x.re[c], x.im[c]);
                row_sub::<FMA>(&mut x.re[r], &mut x.im[r], ar, ai, &yr, &yi);
            }
            let (vr, vi) = (self.inv_re[r], self.inv_im[r]);
            for j in 0..4 {
                let (xr, xi) = (x.re[r][j], x.im[r][j]);
                x.re[r][j] = xr * vr - xi * vi;
                x.im[r][j] = xr * vi + xi * vr;
            }
        }
    }

    /// `S^-1 b` for one vector of 4 entries.
    #[inline]
    fn solve(&self, b: &[C64; 4]) -> [C64; 4] {
        let mut x = [
            b[self.piv[0] as usize],
            b[self.piv[1] as usize],
            b[self.piv[2] as usize],
            b[self.piv[3] as usize],
        ];
        for r in 1..4 {
            for c in 0..r {
                let t = self.a.get(r, c) * x[c];
                x[r] -= t;
            }
        }
        for r in (0..4).rev() {
            for c in r + 1..4 {
                let t = self.a.get(r, c) * x[c];
                x[r] -= t;
            }
            x[r] *= C64::new(self.inv_re[r], self.inv_im[r]);
        }
        x
    }
}

/// Whether the row permutation `piv` of a 4x4 pivot block is odd (its determinant
/// changes sign).
fn odd_permutation(piv: [u8; 4]) -> bool {
    let mut p = piv;
    let mut odd = false;
    for i in 0..4 {
        while p[i] as usize != i {
            let j = p[i] as usize;
            p.swap(i, j);
            odd = !odd;
        }
    }
    odd
}

/// The binary exponent of a positive finite `x` (`x = m 2^e`, `1 <= m < 2`; subnormals
/// give the exponent of the smallest normal, which is fine for rescaling).
#[inline]
pub(crate) fn ilogb(x: f64) -> i32 {
    ((x.to_bits() >> 52) & 0x7ff) as i32 - 1023
}

/// `2^e` for `|e| <= 1022` (exactly), as a real scale factor.
#[inline]
pub(crate) fn pow2(e: i32) -> f64 {
    let e = e.clamp(-1022, 1023);
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// `s -= a x` for 4x4 blocks.
#[inline(always)]
fn sub_product<const FMA: bool>(s: &mut SoaBlock, a: &SoaBlock, x: &SoaBlock) {
    for r in 0..4 {
        for p in 0..4 {
            let (ar, ai) = (a.re[r][p], a.im[r][p]);
            row_sub::<FMA>(&mut s.re[r], &mut s.im[r], ar, ai, &x.re[p], &x.im[p]);
        }
    }
}

/// `r -= a x` for a block and a vector of 4.
#[inline(always)]
fn sub_mat_vec(r: &mut [C64], a: &SoaBlock, x: &[C64]) {
    for (i, ri) in r.iter_mut().enumerate().take(4) {
        let mut acc = C64::new(0.0, 0.0);
        for p in 0..4 {
            acc += a.get(i, p) * x[p];
        }
        *ri -= acc;
    }
}

/// A factorised `Z(lambda)`: reusable storage, no allocation per factorisation.
#[derive(Debug, Clone)]
pub struct BlockLu {
    /// Twist node.
    t: usize,
    /// Pivot blocks: forward Schur complements `S_k` (k < t), the meeting block `W`
    /// (k = t), backward Schur complements `T_k` (k > t).
    lu: Vec<Lu4>,
    /// `X_k = S_k^-1 U_k` (k < t), `Y_k = T_k^-1 L_{k-1}` (k > t).
    x: Vec<SoaBlock>,
    /// The couplings the right-hand side passes through: `L_k` (rows k+1, columns k)
    /// for k < t, `U_k` (rows k, columns k+1) for k >= t.
    off: Vec<SoaBlock>,
}

/// `Z(lambda)` is singular (lambda is an eigenvalue of the structure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular;

impl BlockLu {
    /// Storage for `nodes` nodes.
    pub fn new(nodes: usize) -> Self {
        BlockLu {
            t: nodes.saturating_sub(1),
            lu: vec![LU_ZERO; nodes],
            x: vec![SoaBlock::ZERO; nodes],
            off: vec![SoaBlock::ZERO; nodes],
        }
    }

    /// The twist node of the last factorisation.
    pub fn twist(&self) -> usize {
        self.t
    }

    /// Factorise `Z(lambda)` of `z`, twisted at node `twist` (clamped to the last
    /// node), in place of any earlier factorisation.
    ///
    /// On x86-64 CPUs with AVX2 and FMA (detected at run time; the crate itself is
    /// built for the SSE2 baseline) the sweep runs in a copy compiled for those, where
    /// a row of a block is one 4-wide register and products fuse with their sums.
    pub fn factor(&mut self, z: &PreparedZ, lambda: C64, twist: usize) -> Result<(), Singular> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU has AVX2 and FMA, checked just above.
                return unsafe { self.factor_avx2_fma(z, lambda, twist) };
            }
        }
        self.factor_sweep::<false>(z, lambda, twist)
    }

    /// [`Self::factor`] always with the SSE2-baseline sweep (what CPUs without AVX2 and
    /// FMA run), for benchmarks and tests comparing the two.
    pub fn factor_baseline(
        &mut self,
        z: &PreparedZ,
        lambda: C64,
        twist: usize,
    ) -> Result<(), Singular> {
        self.factor_sweep::<false>(z, lambda, twist)
    }

    /// Which sweep [`Self::factor`] runs on this CPU: `"avx2+fma"` or `"baseline"`.
    pub fn sweep_kernel() -> &'static str {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return "avx2+fma";
            }
        }
        "baseline"
    }

    /// [`Self::factor_sweep`] compiled for AVX2 and FMA.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn factor_avx2_fma(
        &mut self,
        z: &PreparedZ,
        lambda: C64,
        twist: usize,
    ) -> Result<(), Singular> {
        self.factor_sweep::<true>(z, lambda, twist)
    }

    /// The elimination sweeps of [`Self::factor`].
    #[inline(always)]
    fn factor_sweep<const FMA: bool>(
        &mut self,
        z: &PreparedZ,
        lambda: C64,
        twist: usize,
    ) -> Result<(), Singular> {
        let n = z.len();
        if n == 0 {
            return Ok(());
        }
        let t = twist.min(n - 1);
        self.t = t;
        let l2 = lambda * lambda;
        let lw = lambda * z.omega;
        let (lus, xs, offs) = (&mut self.lu, &mut self.x, &mut self.off);
        // Everything is written in place (no block is returned by value and copied).
        // Forward: S_0 = D_0, X_k = S_k^-1 U_k, S_{k+1} = D_{k+1} - L_k X_k.
        let mut s = z.diag::<FMA>(0, lambda, l2);
        for k in 0..t {
            if !lu4_into(&mut lus[k], &s) {
                return Err(Singular);
            }
            let nc = &z.nodes[k];
            let u = nc.upper.eval::<FMA>(lw, l2);
            nc.lower.eval_into::<FMA>(lw, l2, &mut offs[k]);
            lus[k].solve_block_into::<FMA>(&u, &mut xs[k]);
            s = z.diag::<FMA>(k + 1, lambda, l2);
            sub_product::<FMA>(&mut s, &offs[k], &xs[k]);
        }
        // Backward: T_{n-1} = D_{n-1}, Y_k = T_k^-1 L_{k-1}, T_{k-1} = D_{k-1} - U_{k-1} Y_k;
        // the last update goes into S_t, giving W.
        if t + 1 < n {
            let mut tb = z.diag::<FMA>(n - 1, lambda, l2);
            for k in (t + 1..n).rev() {
                if !lu4_into(&mut lus[k], &tb) {
                    return Err(Singular);
                }
                let nc = &z.nodes[k - 1];
                let l = nc.lower.eval::<FMA>(lw, l2);
                nc.upper.eval_into::<FMA>(lw, l2, &mut offs[k - 1]);
                lus[k].solve_block_into::<FMA>(&l, &mut xs[k]);
                if k - 1 > t {
                    tb = z.diag::<FMA>(k - 1, lambda, l2);
                    sub_product::<FMA>(&mut tb, &offs[k - 1], &xs[k]);
                } else {
                    sub_product::<FMA>(&mut s, &offs[k - 1], &xs[k]);
                }
            }
        }
        if !lu4_into(&mut lus[t], &s) {
            return Err(Singular);
        }
        Ok(())
    }

    /// Natural logarithm of the determinant of the factorised matrix (complex; its
    /// imaginary part, the phase, is defined modulo 2 pi; used to find natural
    /// frequencies as roots of `det Z`).
    ///
    /// The pivots are multiplied, not their logarithms summed: one complex logarithm in
    /// all instead of four per node (a logarithm costs as much as the node's
    /// elimination). The running product is rescaled by a power of two after each node
    /// (exact), so it neither overflows nor underflows.
    pub fn log_det(&self) -> C64 {
        let mut prod = C64::new(1.0, 0.0);
        let mut exp2: i64 = 0;
        let mut negative = false;
        for lu in &self.lu {
            negative ^= odd_permutation(lu.piv);
            for i in 0..4 {
                prod *= lu.a.get(i, i);
            }
            let big = prod.re.abs().max(prod.im.abs());
            if !(big > 0.0 && big.is_finite()) {
                // A zero (or overflowed) pivot: fall back to the logarithms.
                return self.log_det_by_sums();
            }
            let e = ilogb(big).clamp(-1022, 1022);
            if e != 0 {
                prod *= pow2(-e);
                exp2 += e as i64;
            }
        }
        let mut acc = prod.ln() + C64::new(exp2 as f64 * std::f64::consts::LN_2, 0.0);
        if negative {
            acc += C64::new(0.0, std::f64::consts::PI);
        }
        acc
    }

    /// [`Self::log_det`] as the sum of the pivots' logarithms.
    fn log_det_by_sums(&self) -> C64 {
        let mut acc = C64::new(0.0, 0.0);
        for lu in &self.lu {
            for i in 0..4 {
                acc += lu.a.get(i, i).ln();
            }
            if odd_permutation(lu.piv) {
                acc += C64::new(0.0, std::f64::consts::PI);
            }
        }
        acc
    }

    /// Solve `Z x = b` in place (`b` node by node, 4 entries per node).
    pub fn solve_in_place(&self, b: &mut [C64]) {
        let n = self.lu.len();
        if n > 0 {
            self.solve_sparse(b, 0, n - 1, 0, n - 1);
        }
    }

    /// Solve `Z x = b` in place when `b` is zero outside nodes `first..=last`, giving
    /// `x` only at nodes `lo..=hi` (the other entries of `b` are left meaningless).
    /// Cost proportional to the nodes between these and the twist node.
    pub fn solve_sparse(&self, b: &mut [C64], first: usize, last: usize, lo: usize, hi: usize) {
        let n = self.lu.len();
        if n == 0 {
            return;
        }
        let t = self.t;
        let last = last.min(n - 1);
        let hi = hi.min(n - 1);
        let node = |b: &mut [C64], k: usize| -> [C64; 4] {
            [b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]]
        };
        // Forward over the nonzero part before t: y_k = S_k^-1 (b_k - L_{k-1} y_{k-1}).
        let fwd = first < t;
        if fwd {
            for k in first..t {
                if k > first {
                    let (prev, cur) = b.split_at_mut(4 * k);
                    sub_mat_vec(&mut cur[..4], &self.off[k - 1], &prev[4 * (k - 1)..]);
                }
                let y = self.lu[k].solve(&node(b, k));
                b[4 * k..4 * k + 4].copy_from_slice(&y);
            }
        }
        // Backward over the nonzero part after t: z_k = T_k^-1 (b_k - U_k z_{k+1}).
        let bwd = last > t;
        if bwd {
            for k in (t + 1..=last).rev() {
                if k < last {
                    let (cur, next) = b.split_at_mut(4 * (k + 1));
                    sub_mat_vec(&mut cur[4 * k..], &self.off[k], next);
                }
                let y = self.lu[k].solve(&node(b, k));
                b[4 * k..4 * k + 4].copy_from_slice(&y);
            }
        }
        // The meeting block.
        if t > 0 && fwd {
            let (prev, cur) = b.split_at_mut(4 * t);
            sub_mat_vec(&mut cur[..4], &self.off[t - 1], &prev[4 * (t - 1)..]);
        }
        if t + 1 < n && bwd {
            let (cur, next) = b.split_at_mut(4 * (t + 1));
            sub_mat_vec(&mut cur[4 * t..], &self.off[t], next);
        }
        let y = self.lu[t].solve(&node(b, t));
        b[4 * t..4 * t + 4].copy_from_slice(&y);
        // Outward: x_k = y_k - X_k x_{k+1} (k < t), x_k = z_k - Y_k x_{k-1} (k > t).
        // Nodes before `first` (after `last`) have y_k = 0 (z_k = 0).
        for k in (lo..t).rev() {
            if k < first {
                b[4 * k..4 * k + 4].fill(C64::new(0.0, 0.0));
            }
            let (cur, next) = b.split_at_mut(4 * (k + 1));
            sub_mat_vec(&mut cur[4 * k..], &self.x[k], next);
        }
        for k in t + 1..=hi {
            if k > last {
                b[4 * k..4 * k + 4].fill(C64::new(0.0, 0.0));
            }
            let (prev, cur) = b.split_at_mut(4 * k);
            sub_mat_vec(&mut cur[..4], &self.x[k], &prev[4 * (k - 1)..]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RotorModel;
    use crate::solve::structure::{OperatingPoint, Structure, ZBlocks, bearing_states};

    fn tg9() -> (Structure, PreparedZ, ZBlocks, C64) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/models/tg9.toml");
        let model = RotorModel::load(&path).expect("tg9 model");
        let s = Structure::new(&model);
        let op = OperatingPoint {
            speed_rad_s: 314.159,
            oil_c: Some(45.0),
        };
        let (b, _) = bearing_states(&model, &op);
        let lambda = C64::new(-2e-3, 314.0);
        let mut z = ZBlocks::new(s.nodes);
        z.fill(&s, &b, op.speed_rad_s, lambda);
        let p = PreparedZ::new(&s, &b, op.speed_rad_s);
        (s, p, z, lambda)
    }

    /// `Z x` with the reference blocks.
    fn mul(z: &ZBlocks, x: &[C64]) -> Vec<C64> {
        let n = z.diag.len();
        let mut y = vec![C64::new(0.0, 0.0); 4 * n];
        for k in 0..n {
            for i in 0..4 {
                for j in 0..4 {
                    y[4 * k + i] += z.diag[k][i][j] * x[4 * k + j];
                    if k + 1 < n {
                        y[4 * k + i] += z.upper[k][i][j] * x[4 * (k + 1) + j];
                        y[4 * (k + 1) + i] += z.lower[k][i][j] * x[4 * k + j];
                    }
                }
            }
        }
        y
    }

    #[test]
    fn prepared_blocks_are_the_reference_fill() {
        let (_, p, z, lambda) = tg9();
        let l2 = lambda * lambda;
        for k in 0..p.len() {
            let d = p.diag::<false>(k, lambda, l2);
            for i in 0..4 {
                for j in 0..4 {
                    let r = z.diag[k][i][j];
                    assert!(
                        (d.get(i, j) - r).norm() <= 1e-12 * (r.norm() + 1.0),
                        "node {k}"
                    );
                    if k + 1 < p.len() {
                        let u = p.nodes[k]
                            .upper
                            .eval::<false>(lambda * p.omega, l2)
                            .get(i, j);
                        let l = p.nodes[k]
                            .lower
                            .eval::<false>(lambda * p.omega, l2)
                            .get(i, j);
                        assert!((u - z.upper[k][i][j]).norm() <= 1e-12 * (u.norm() + 1.0));
                        assert!((l - z.lower[k][i][j]).norm() <= 1e-12 * (l.norm() + 1.0));
                    }
                }
            }
        }
    }

    #[test]
    fn twisted_solves_have_small_residual_and_agree_for_every_twist() {
        let (_, p, z, lambda) = tg9();
        let n = p.len();
        let b: Vec<C64> = (0..4 * n)
            .map(|i| C64::new((i as f64 * 0.37).sin() * 1e6, (i as f64 * 0.11).cos() * 1e6))
            .collect();
        let mut lu = BlockLu::new(n);
        let mut reference: Option<(Vec<C64>, C64)> = None;
        for t in [0, 1, n / 3, n - 2, n - 1, n + 5] {
            lu.factor(&p, lambda, t).unwrap();
            let mut x = b.clone();
            lu.solve_in_place(&mut x);
            let r = mul(&z, &x);
            let bn = b.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let err = r
                .iter()
                .zip(&b)
                .map(|(a, c)| (a - c).norm())
                .fold(0.0, f64::max);
            assert!(err <= 1e-9 * bn, "residual {err} at twist {t}");
            let ld = lu.log_det();
            match &reference {
                None => reference = Some((x, ld)),
                Some((x0, ld0)) => {
                    let xn = x0.iter().map(|v| v.norm()).fold(0.0, f64::max);
                    let d = x
                        .iter()
                        .zip(x0)
                        .map(|(a, c)| (a - c).norm())
                        .fold(0.0, f64::max);
                    assert!(d <= 1e-9 * xn, "twist {t} differs by {d}");
                    // Same determinant (log up to multiples of 2 pi i).
                    assert!((ld.re - ld0.re).abs() <= 1e-9 * ld0.re.abs());
                    let turns = (ld.im - ld0.im) / (2.0 * std::f64::consts::PI);
                    assert!((turns - turns.round()).abs() <= 1e-6);
                }
            }
        }
    }

    #[test]
    fn sparse_solve_gives_the_full_solution_at_the_wanted_nodes() {
        let (_, p, _, lambda) = tg9();
        let n = p.len();
        let mut lu = BlockLu::new(n);
        for (first, last, t, lo, hi) in [
            (10, 14, 12, 12, 12),
            (10, 14, 40, 40, 40),
            (100, 104, 40, 30, 50),
            (0, 3, n - 1, n - 1, n - 1),
            (n - 3, n - 1, 0, 0, 2),
        ] {
            let mut b = vec![C64::new(0.0, 0.0); 4 * n];
            for (i, v) in b
                .iter_mut()
                .enumerate()
                .take(4 * (last + 1))
                .skip(4 * first)
            {
                *v = C64::new(1e5 * (i as f64).sin(), 3e4);
            }
            lu.factor(&p, lambda, t).unwrap();
            let mut full = b.clone();
            lu.solve_in_place(&mut full);
            let mut sparse = b.clone();
            lu.solve_sparse(&mut sparse, first, last, lo, hi);
            let xn = full.iter().map(|v| v.norm()).fold(0.0, f64::max);
            for k in lo..=hi {
                for i in 0..4 {
                    let d = (full[4 * k + i] - sparse[4 * k + i]).norm();
                    assert!(
                        d <= 1e-12 * xn,
                        "node {k} of case {first}..{last} twist {t}"
                    );
                }
            }
        }
    }

    #[test]
    fn baseline_and_dispatched_sweeps_agree() {
        let (_, p, _, lambda) = tg9();
        let n = p.len();
        let b: Vec<C64> = (0..4 * n).map(|i| C64::new(1.0 + i as f64, -0.5)).collect();
        let mut plain = BlockLu::new(n);
        plain.factor_sweep::<false>(&p, lambda, n / 2).unwrap();
        let mut fast = BlockLu::new(n);
        fast.factor(&p, lambda, n / 2).unwrap();
        let (mut x0, mut x1) = (b.clone(), b);
        plain.solve_in_place(&mut x0);
        fast.solve_in_place(&mut x1);
        let xn = x0.iter().map(|v| v.norm()).fold(0.0, f64::max);
        let d = x0
            .iter()
            .zip(&x1)
            .map(|(a, c)| (a - c).norm())
            .fold(0.0, f64::max);
        assert!(d <= 1e-10 * xn, "sweeps differ by {d} of {xn}");
    }

    #[test]
    fn singular_block_is_reported() {
        let (_, p, _, _) = tg9();
        let mut lu = BlockLu::new(p.len());
        // lambda = NaN makes every block unusable.
        assert_eq!(lu.factor(&p, C64::new(f64::NAN, 0.0), 3), Err(Singular));
    }
}
