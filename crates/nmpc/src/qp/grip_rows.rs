//! The grip guard's rows of the QP ([`crate::grip`]), after the input rows, present only when
//! the guard is on (so the paper's QP keeps its pattern to the entry). For each stage
//! `j = 1..N−1`, two rows:
//!
//! ```text
//!  ±δ_j + g_v (v_j − v̄_j) + g_a (a_j − ā_j) ≤ h_j
//! condensed (v_j − v̄_j = dt Σ_{i<j} (a_i − ā_i), exact for the Euler model):
//!  ±δ_j + g_v dt Σ_{i<j} a_i + g_a a_j ≤ h_j + g_v dt Σ_{i<j} ā_i + g_a ā_j
//! sparse (v_j the state's speed):
//!  ±δ_j + g_v v_j + g_a a_j ≤ h_j + g_v v̄_j + g_a ā_j
//! ```
//!
//! The coefficients change with the linearization: their entries of `A` are refreshed in place.

use clarabel::algebra::CscMatrix;

use super::{QpData, index_of};
use crate::workspace::Workspace;

/// Where the grip rows sit and what they hold.
pub(super) struct GripRows {
    /// First row.
    r0: usize,
    /// Sparse form: the column of `X_1` (the speed `v_j` is column `x1 + 4 (j − 1) + 3`);
    /// `None` for the condensed form.
    x1_col: Option<usize>,
    dt: f64,
    /// Value indices in `A` of the coefficient entries, per stage `j ≥ 1` and row (`+δ`, `−δ`):
    /// condensed `a_0 … a_{j−1}, a_j`; sparse `a_j, v_j`.
    idx: Vec<usize>,
    /// Per stage: the coefficient of `Σ_{i<j} a_i` (condensed) or of `v_j` (sparse), and of `a_j`.
    coef: Vec<[f64; 2]>,
}

/// The columns of stage `j`'s coefficient entries, in [`GripRows::idx`] order.
fn coef_cols(j: usize, x1_col: Option<usize>) -> impl Iterator<Item = usize> {
    let (cond, sparse) = match x1_col {
        None => (0..=j, None),
        Some(x1) => (j..=j, Some(x1 + 4 * (j - 1) + 3)),
    };
    cond.map(|i| 2 * i).chain(sparse)
}

impl GripRows {
    /// The rows' triplets `(col, row, value)` from row `r0`, coefficients as structural zeros;
    /// their count.
    pub(super) fn triplets(n: usize, r0: usize, x1_col: Option<usize>, t: &mut Vec<(usize, usize, f64)>) -> usize {
        for j in 1..n {
            let r = r0 + 2 * (j - 1);
            t.extend([(2 * j + 1, r, 1.0), (2 * j + 1, r + 1, -1.0)]);
            for c in coef_cols(j, x1_col) {
                t.extend([(c, r, 0.0), (c, r + 1, 0.0)]);
            }
        }
        2 * n.saturating_sub(1)
    }

    /// The rows of `a` (built from [`GripRows::triplets`]) from row `r0`.
    pub(super) fn new(a: &CscMatrix<f64>, n: usize, r0: usize, x1_col: Option<usize>, dt: f64) -> Self {
        let mut idx = Vec::new();
        for j in 1..n {
            let r = r0 + 2 * (j - 1);
            for row in [r, r + 1] {
                idx.extend(coef_cols(j, x1_col).map(|c| index_of(a, row, c)));
            }
        }
        Self { r0, x1_col, dt, idx, coef: vec![[0.0; 2]; n] }
    }

    /// True when the condensed inputs `u` satisfy every grip row of `b` (within `tol`).
    pub(super) fn satisfied(&self, u: &[f64], b: &[f64], tol: f64) -> bool {
        let mut sum_a = 0.0;
        (1..self.coef.len()).all(|j| {
            sum_a += u[2 * (j - 1)];
            let [cv, ca] = self.coef[j];
            let lhs = cv * sum_a + ca * u[2 * j];
            let r = self.r0 + 2 * (j - 1);
            u[2 * j + 1] + lhs <= b[r] + tol && -u[2 * j + 1] + lhs <= b[r + 1] + tol
        })
    }
}

impl QpData {
    /// The grip rows' coefficients (in `a_vals`) and right-hand sides from `ws.grip` and the
    /// linearization; nothing when the guard is off.
    pub(super) fn fill_grip(&mut self, ws: &Workspace) {
        let Some(g) = &mut self.grip else { return };
        let mut k = 0;
        let mut sum_abar = 0.0;
        for j in 1..ws.n {
            sum_abar += ws.ubar[j - 1][0];
            let row = ws.grip[j];
            let abar = ws.ubar[j][0];
            let (cv, rhs) = match g.x1_col {
                None => (row.g_v * g.dt, row.h + row.g_v * g.dt * sum_abar + row.g_a * abar),
                Some(_) => (row.g_v, row.h + row.g_v * ws.xbar[j].v_mps + row.g_a * abar),
            };
            g.coef[j] = [cv, row.g_a];
            let r = g.r0 + 2 * (j - 1);
            self.b[r] = rhs;
            self.b[r + 1] = rhs;
            for _ in 0..2 {
                for c in coef_cols(j, g.x1_col) {
                    let is_aj = c == 2 * j;
                    self.a_vals[g.idx[k]] = if is_aj { row.g_a } else { cv };
                    k += 1;
                }
            }
        }
    }
}
