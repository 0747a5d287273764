//! Block-tridiagonal LU of `Z(lambda)` in node order (block Thomas algorithm), with
//! partial pivoting inside each 4x4 pivot block. A shaft train is a chain of nodes, so
//! this costs O(nodes) and a thermal eigenvalue of a 1000-DOF train a few
//! factorisations of a few tens of microseconds.

use num_complex::Complex64 as C64;

use super::structure::{CBlock, ZBlocks};

const ZERO: C64 = C64 { re: 0.0, im: 0.0 };

/// LU of one 4x4 block with row pivoting.
#[derive(Debug, Clone, Copy)]
struct Lu4 {
    a: CBlock,
    piv: [usize; 4],
    /// Reciprocals of the pivots: complex division is slow, and each factorisation
    /// would otherwise divide 20 times per node.
    inv: [C64; 4],
}

fn lu4(mut a: CBlock) -> Option<Lu4> {
    let mut piv = [0, 1, 2, 3];
    let mut invs = [ZERO; 4];
    for k in 0..4 {
        let mut p = k;
        let mut best = a[k][k].norm_sqr();
        for (r, row) in a.iter().enumerate().skip(k + 1) {
            let v = row[k].norm_sqr();
            if v > best {
                best = v;
                p = r;
            }
        }
        if !(best > 0.0) || !best.is_finite() {
            return None;
        }
        if p != k {
            a.swap(p, k);
            piv.swap(p, k);
        }
        let inv = C64::new(1.0, 0.0) / a[k][k];
        invs[k] = inv;
        for r in k + 1..4 {
            let f = a[r][k] * inv;
            a[r][k] = f;
            for c in k + 1..4 {
                let t = a[k][c];
                a[r][c] -= f * t;
            }
        }
    }
    Some(Lu4 { a, piv, inv: invs })
}

impl Lu4 {
    fn solve(&self, b: &[C64; 4]) -> [C64; 4] {
        let mut x = [
            b[self.piv[0]],
            b[self.piv[1]],
            b[self.piv[2]],
            b[self.piv[3]],
        ];
        for r in 1..4 {
            for c in 0..r {
                let t = self.a[r][c] * x[c];
                x[r] -= t;
            }
        }
        for r in (0..4).rev() {
            for c in r + 1..4 {
                let t = self.a[r][c] * x[c];
                x[r] -= t;
            }
            x[r] *= self.inv[r];
        }
        x
    }
}

/// A factorised `Z(lambda)`: reusable storage, no allocation per factorisation.
#[derive(Debug, Clone)]
pub struct BlockLu {
    lu: Vec<Lu4>,
    /// `S_k^-1 U_k`.
    x: Vec<CBlock>,
    lower: Vec<CBlock>,
}

/// `Z(lambda)` is singular (lambda is an eigenvalue of the structure).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Singular;

impl BlockLu {
    /// Storage for `nodes` nodes.
    pub fn new(nodes: usize) -> Self {
        let lu = Lu4 {
            a: [[ZERO; 4]; 4],
            piv: [0, 1, 2, 3],
            inv: [ZERO; 4],
        };
        BlockLu {
            lu: vec![lu; nodes],
            x: vec![[[ZERO; 4]; 4]; nodes.saturating_sub(1)],
            lower: vec![[[ZERO; 4]; 4]; nodes.saturating_sub(1)],
        }
    }

    /// Factorise `z` in place of any earlier factorisation.
    pub fn factor(&mut self, z: &ZBlocks) -> Result<(), Singular> {
        let n = z.diag.len();
        let mut s = z.diag[0];
        for k in 0..n {
            self.lu[k] = lu4(s).ok_or(Singular)?;
            if k + 1 == n {
                break;
            }
            // X_k = S_k^-1 U_k, column by column.
            let u = &z.upper[k];
            let mut xk = [[ZERO; 4]; 4];
            for c in 0..4 {
                let col = self.lu[k].solve(&[u[0][c], u[1][c], u[2][c], u[3][c]]);
                for r in 0..4 {
                    xk[r][c] = col[r];
                }
            }
            self.x[k] = xk;
            self.lower[k] = z.lower[k];
            // S_{k+1} = D_{k+1} - L_k X_k.
            s = z.diag[k + 1];
            let l = &z.lower[k];
            for r in 0..4 {
                for c in 0..4 {
                    let mut acc = ZERO;
                    for p in 0..4 {
                        acc += l[r][p] * xk[p][c];
                    }
                    s[r][c] -= acc;
                }
            }
        }
        Ok(())
    }

    /// Natural logarithm of the determinant of the factorised matrix (complex, so that
    /// it varies continuously with lambda; used to find natural frequencies as roots
    /// of `det Z`).
    pub fn log_det(&self) -> C64 {
        let mut acc = C64::new(0.0, 0.0);
        for lu in &self.lu {
            let mut sign = 1.0;
            let mut p = lu.piv;
            for i in 0..4 {
                while p[i] != i {
                    let j = p[i];
                    p.swap(i, j);
                    sign = -sign;
                }
            }
            for i in 0..4 {
                acc += lu.a[i][i].ln();
            }
            if sign < 0.0 {
                acc += C64::new(0.0, std::f64::consts::PI);
            }
        }
        acc
    }

    /// Solve `Z x = b` in place (`b` node by node, 4 entries per node).
    pub fn solve_in_place(&self, b: &mut [C64]) {
        let n = self.lu.len();
        // Forward: y_k = S_k^-1 (b_k - L_{k-1} y_{k-1}).
        for k in 0..n {
            let mut r = [b[4 * k], b[4 * k + 1], b[4 * k + 2], b[4 * k + 3]];
            if k > 0 {
                let l = &self.lower[k - 1];
                for (i, ri) in r.iter_mut().enumerate() {
                    for p in 0..4 {
                        *ri -= l[i][p] * b[4 * (k - 1) + p];
                    }
                }
            }
            let y = self.lu[k].solve(&r);
            b[4 * k..4 * k + 4].copy_from_slice(&y);
        }
        // Backward: x_k = y_k - X_k x_{k+1}.
        for k in (0..n.saturating_sub(1)).rev() {
            let x = &self.x[k];
            for i in 0..4 {
                let mut acc = ZERO;
                for p in 0..4 {
                    acc += x[i][p] * b[4 * (k + 1) + p];
                }
                b[4 * k + i] -= acc;
            }
        }
    }
}
