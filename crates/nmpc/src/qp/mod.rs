//! The QP of one SQP iteration, posed to clarabel once and refreshed in place.
//!
//! Both forms share the inequality rows on the inputs `u = [a_0, δ_0, …, a_{N−1}, δ_{N−1}]`
//! (clarabel's `A z + s = b`, `s ≥ 0`), for input `k = 2j + c`:
//!
//! ```text
//! row k        :  u_k ≤ u_max,c       j = 0:  u_k ≤ hi_c = min(u_max,c,  u_applied,c + Δ_0,c)
//! row 2N + k   : −u_k ≤ u_max,c       j = 0: −u_k ≤ −lo_c, lo_c = max(−u_max,c, u_applied,c − Δ_0,c)
//! then, for j ≥ 1 and each c whose rate limit is not implied by the bounds (2 u_max,c > Δ_c):
//!                 u_k − u_{k−2} ≤ Δ_c,   −u_k + u_{k−2} ≤ Δ_c
//! ```
//!
//! (The bounds are `ws.bound`: the vehicle's `u_max`, and on `δ_0` the grip guard's when it is
//! on; its rows on the later stages follow the input rows, see `grip_rows`.)
//!
//! The first-step rate band from the input applied last and the bounds on `u_0` are one box
//! (`lo ≤ u_0 ≤ hi`, the bounds alone if the band misses them), so `u_0` has 2 rows per input,
//! not 4; only those 4 entries of `b` change from step to step.
//!
//! **Condensed** (default): `X_{i+1} ≈ X̄_{i+1} + Σ_{j≤i} S_{i,j} (u_j − ū_j)` with
//! `S_{i,i} = B_i`, `S_{i,j} = A_i S_{i−1,j}`; with `e_i = X_ref,i+1 − X̄_{i+1} + Σ_j S_{i,j} ū_j`
//! the cost is (halved) `½ uᵀ P u + qᵀ u`, `P = R̄ + Sᵀ Q̄ S` (dense, upper triangle, refreshed),
//! `q = −Sᵀ Q̄ e`; `A` is constant. Built in `O(N²)` by the backward recursion
//!
//! ```text
//! P̂_{N−1} = Q̄,  P̂_k = Q̄ + A_{k+1}ᵀ P̂_{k+1} A_{k+1}        (cost-to-go of a state change)
//! P_{jk} = B_jᵀ A_{j+1}ᵀ ⋯ A_kᵀ (P̂_k B_k)   (j ≤ k),   + R on the diagonal blocks
//! ĝ_{N−1} = Q̄ e_{N−1},  ĝ_k = Q̄ e_k + A_{k+1}ᵀ ĝ_{k+1},  q_k = −B_kᵀ ĝ_k
//! ```
//!
//! and `Σ_j S_{i,j} ū_j = d_i = A_i d_{i−1} + B_i ū_i` forward.
//!
//! **Screening** (condensed, `Settings::qp_screening`, default on): a second clarabel solver
//! holds the relaxation with only the 4 rows of the `u_0` box (a 20-variable, 4-row QP at
//! `N = 10` instead of 76 rows). Its optimum, when it satisfies every later bound and rate row,
//! is the optimum of the full QP (a relaxation's minimizer that is feasible is a minimizer);
//! otherwise the full QP is refreshed and solved. On a lap at speed the later rows are never
//! active, so the full QP is solved only when starting from rest or recovering.
//!
//! **Sparse**: variables `z = [u, X_1, …, X_N]`, `P = diag(R̄, Q̄)` constant, `q = [0, −Q X_ref]`;
//! `4N` equality rows first, `X_{i+1} − A_i X_i − B_i u_i = X̄_{i+1} − A_i X̄_i − B_i ū_i`
//! (`X_0` is data), whose Jacobian entries are refreshed in place. Always the full QP.
//!
//! Both patterns keep every structural zero (`CscMatrix::new` from explicit triplets), and
//! clarabel runs with `presolve_enable = false`, `input_sparse_dropzeros = false`, so the
//! `update_P/q/A/b` calls stay legal on every iteration.

use clarabel::algebra::CscMatrix;
use clarabel::solver::implementations::default::{DataUpdateError, SolverError};
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

use crate::QpStatus;
use crate::problem::{Limits, QpForm, Settings};
use crate::workspace::Workspace;

mod grip_rows;

use grip_rows::GripRows;

/// Where the variable Jacobian entries of stage `i` sit in the sparse `A`'s values: `A_i(0,2)`,
/// `A_i(0,3)`, `A_i(1,2)`, `A_i(1,3)`, `A_i(2,3)` (absent for `i = 0`), `B_i(2,1)`, `B_i(3,0)`.
const A_ENTRIES: [(usize, usize); 5] = [(0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
const NONE: usize = usize::MAX;

/// A screened solution may exceed a later-stage bound or rate limit by this much (input units)
/// and still be taken as the full QP's.
const SCREEN_TOL: f64 = 1e-9;

/// Data of the first-step rate rows: the input applied last and the allowed change `Δ_0`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FirstRate {
    pub u_applied: [f64; 2],
    pub delta0: [f64; 2],
}

impl FirstRate {
    /// The box `[lo_c, hi_c]` of `u_0`: the rate band intersected with the bounds `±u_max`;
    /// the bounds alone when the band misses them (a previous input outside the bounds).
    pub fn u0_box(&self, u_max: [f64; 2]) -> [(f64, f64); 2] {
        core::array::from_fn(|c| {
            let lo = (-u_max[c]).max(self.u_applied[c] - self.delta0[c]);
            let hi = u_max[c].min(self.u_applied[c] + self.delta0[c]);
            if lo <= hi { (lo, hi) } else { (-u_max[c], u_max[c]) }
        })
    }

    /// [`FirstRate::u0_box`] within the first stage's bounds `±bound` (the grip guard's, which
    /// always reach the box's point nearest zero: [`crate::grip`]); the box alone if they miss.
    pub fn u0_box_within(&self, u_max: [f64; 2], bound: [f64; 2]) -> [(f64, f64); 2] {
        let b = self.u0_box(u_max);
        core::array::from_fn(|c| {
            let (lo, hi) = (b[c].0.max(-bound[c]), b[c].1.min(bound[c]));
            if lo <= hi { (lo, hi) } else { b[c] }
        })
    }
}

/// How one QP of an SQP iteration was solved.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct QpOutcome {
    pub status: QpStatus,
    /// clarabel iterations, summed over the screened and the full QP.
    pub iterations: u32,
    /// The full QP was solved (no screening, or the screened solution was rejected).
    pub full: bool,
}

/// A QP in one of the two forms and its clarabel solvers.
pub(crate) struct Qp {
    d: QpData,
    /// Every row.
    full: DefaultSolver<f64>,
    /// Condensed form with screening: the relaxation with only the `u_0` box, and its `b`.
    screened: Option<(DefaultSolver<f64>, Vec<f64>)>,
}

/// The value buffers the QP is refreshed from.
struct QpData {
    form: QpForm,
    n: usize,
    p_vals: Vec<f64>,
    q: Vec<f64>,
    a_vals: Vec<f64>,
    b: Vec<f64>,
    /// Sparse form: per stage, value indices of the 5 `A` entries and `B(2,1)`, `B(3,0)`.
    jac_idx: Vec<[usize; 7]>,
    /// Condensed form: `e_i`, `i = 0..N`.
    e: Vec<Vector4<f64>>,
    q_diag: [f64; 4],
    r_diag: [f64; 2],
    /// Weight of the steering's change between stages and from the one applied last.
    r_change: f64,
    /// The input applied last (the first stage's rate band and change cost).
    u_applied: [f64; 2],
    /// `Δ = rate · dt`, the change allowed between stages.
    delta: [f64; 2],
    /// Prediction step `dt`, s.
    dt: f64,
    /// Per input component: the rate rows between stages exist (not implied by the bounds).
    rate_rows: [bool; 2],
    u_max: [f64; 2],
    /// The grip guard's rows, when it is on.
    grip: Option<GripRows>,
}

/// A CSC matrix from triplets `(col, row, value)` by clarabel's `new_from_triplets`, which keeps
/// every entry, zeros included (the in-place updates need the structural zeros).
fn csc_from_triplets(m: usize, n: usize, t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    let mut rows = Vec::with_capacity(t.len());
    let mut cols = Vec::with_capacity(t.len());
    let mut vals = Vec::with_capacity(t.len());
    for (c, r, v) in t {
        cols.push(c);
        rows.push(r);
        vals.push(v);
    }
    CscMatrix::new_from_triplets(m, n, rows, cols, vals)
}

/// Value index of entry `(row, col)` of a CSC matrix built by [`csc_from_triplets`].
fn index_of(m: &CscMatrix<f64>, row: usize, col: usize) -> usize {
    let (lo, hi) = (m.colptr[col], m.colptr[col + 1]);
    match m.rowval[lo..hi].binary_search(&row) {
        Ok(k) => lo + k,
        Err(_) => NONE,
    }
}

impl QpData {
    /// Inequality rows on the inputs (module doc), from row `r0`: their triplets and count.
    fn input_rows(&self, r0: usize, t: &mut Vec<(usize, usize, f64)>) -> usize {
        let nu = 2 * self.n;
        for k in 0..nu {
            t.push((k, r0 + k, 1.0));
            t.push((k, r0 + nu + k, -1.0));
        }
        let mut r = r0 + 2 * nu;
        for k in 2..nu {
            if self.rate_rows[k % 2] {
                t.extend([(k, r, 1.0), (k - 2, r, -1.0), (k, r + 1, -1.0), (k - 2, r + 1, 1.0)]);
                r += 2;
            }
        }
        r - r0
    }

    /// The input rows' right-hand sides, from row `r0` of `b`.
    fn fill_bounds(&mut self, r0: usize, first: FirstRate) {
        let nu = 2 * self.n;
        let b = &mut self.b[r0..];
        for k in 0..nu {
            b[k] = self.u_max[k % 2];
            b[nu + k] = self.u_max[k % 2];
        }
        let bound0 = self.u_max;
        let mut r = 2 * nu;
        for k in 2..nu {
            if self.rate_rows[k % 2] {
                b[r] = self.delta[k % 2];
                b[r + 1] = self.delta[k % 2];
                r += 2;
            }
        }
        self.fill_first(r0, first, bound0);
    }

    /// The 4 entries of the `u_0` box within the first stage's bounds `bound0`, from row `r0`
    /// of `b`.
    fn fill_first(&mut self, r0: usize, first: FirstRate, bound0: [f64; 2]) {
        let nu = 2 * self.n;
        self.u_applied = first.u_applied;
        for (c, (lo, hi)) in first.u0_box_within(self.u_max, bound0).into_iter().enumerate() {
            self.b[r0 + c] = hi;
            self.b[r0 + nu + c] = -lo;
        }
    }

    /// The bounds of the stages `j ≥ 1` (`±ws.bound[j]`), from row `r0` of `b`.
    fn fill_stage_bounds(&mut self, r0: usize, ws: &Workspace) {
        let nu = 2 * self.n;
        for k in 2..nu {
            let bound = ws.bound[k / 2][k % 2];
            self.b[r0 + k] = bound;
            self.b[r0 + nu + k] = bound;
        }
    }

    /// True when `u` satisfies every bound and rate row of the stages `j ≥ 1` (condensed form:
    /// the bounds are rows `k` and `2N + k` of `b`).
    fn satisfies_later_rows(&self, u: &[f64]) -> bool {
        let nu = 2 * self.n;
        (2..nu).all(|k| {
            let c = k % 2;
            u[k] <= self.b[k] + SCREEN_TOL
                && -u[k] <= self.b[nu + k] + SCREEN_TOL
                && (!self.rate_rows[c] || (u[k] - u[k - 2]).abs() <= self.delta[c] + SCREEN_TOL)
        }) && self.grip.as_ref().is_none_or(|g| g.satisfied(u, &self.b, SCREEN_TOL))
    }

    /// Condensed form: `P = R̄ + Sᵀ Q̄ S` (upper triangle, column-major) and `q = −Sᵀ Q̄ e`, by the
    /// `O(N²)` recursions of the module doc.
    fn condense(&mut self, ws: &Workspace) {
        let n = self.n;
        let qd = Vector4::from(self.q_diag);
        let qm = Matrix4::from_diagonal(&qd);
        // e_i = X_ref,i+1 − X̄_{i+1} + d_i,  d_i = A_i d_{i−1} + B_i ū_i.
        let mut d = Vector4::zeros();
        for i in 0..n {
            let u = ws.ubar[i];
            d = ws.jac_a[i] * d + ws.jac_b[i] * Vector2::new(u[0], u[1]);
            let (xr, xb) = (ws.xref[i + 1], &ws.xbar[i + 1]);
            self.e[i] = Vector4::new(xr[0] - xb.x_m, xr[1] - xb.y_m, xr[2] - xb.theta_rad, xr[3] - xb.v_mps) + d;
        }
        let mut p_hat = qm;
        let mut g = qd.component_mul(&self.e[n - 1]);
        for k in (0..n).rev() {
            if k + 1 < n {
                let a = &ws.jac_a[k + 1];
                p_hat = qm + a.tr_mul(&(p_hat * a));
                g = qd.component_mul(&self.e[k]) + a.tr_mul(&g);
            }
            let gk = ws.jac_b[k].tr_mul(&g);
            self.q[2 * k] = -gk[0];
            self.q[2 * k + 1] = -gk[1];
            // Column block k: v = A_{j+1}ᵀ ⋯ A_kᵀ P̂_k B_k, P_{jk} = B_jᵀ v, j = k, k−1, …, 0.
            let mut v = p_hat * ws.jac_b[k];
            for j in (0..=k).rev() {
                if j < k {
                    v = ws.jac_a[j + 1].tr_mul(&v);
                }
                let mut h: Matrix2<f64> = ws.jac_b[j].tr_mul(&v);
                if j == k {
                    h[(0, 0)] += self.r_diag[0];
                    h[(1, 1)] += self.r_diag[1] + self.change_diag(k);
                } else if j + 1 == k {
                    h[(1, 1)] -= self.r_change;
                }
                for cc in 0..2 {
                    let col = 2 * k + cc;
                    let base = col * (col + 1) / 2 + 2 * j;
                    self.p_vals[base] = h[(0, cc)];
                    if j < k || cc == 1 {
                        self.p_vals[base + 1] = h[(1, cc)];
                    }
                }
            }
        }
        self.q[1] -= self.r_change * self.u_applied[1];
    }

    /// The steering-change cost's diagonal entry at stage `j`: `w` for its change from the stage
    /// before (from the steering applied last at `j = 0`), `w` more for the change to the next.
    fn change_diag(&self, j: usize) -> f64 {
        self.r_change * if j + 1 < self.n { 2.0 } else { 1.0 }
    }

    /// Sparse form: Jacobian entries of `A`, the equality right-hand sides and `q`.
    fn fill_sparse(&mut self, ws: &Workspace) {
        let n = self.n;
        let nu = 2 * n;
        for i in 0..n {
            let (ja, jb) = (&ws.jac_a[i], &ws.jac_b[i]);
            let idx = self.jac_idx[i];
            for (e, &(r, c)) in A_ENTRIES.iter().enumerate() {
                if idx[e] != NONE {
                    self.a_vals[idx[e]] = -ja[(r, c)];
                }
            }
            self.a_vals[idx[5]] = -jb[(2, 1)];
            self.a_vals[idx[6]] = -jb[(3, 0)];
            let ub = ws.ubar[i];
            let xb = ws.xbar[i].to_vector();
            let xn = ws.xbar[i + 1].to_vector();
            let mut c = xn - jb * Vector2::new(ub[0], ub[1]);
            if i > 0 {
                c -= ja * xb;
            }
            for r in 0..4 {
                self.b[4 * i + r] = c[r];
                self.q[nu + 4 * i + r] = -self.q_diag[r] * ws.xref[i + 1][r];
            }
        }
        self.q[1] = -self.r_change * self.u_applied[1];
    }
}

impl Qp {
    /// Pose the QP once, from the representative linearization already in `ws` (its values set
    /// clarabel's equilibration, which every later update reuses).
    pub fn new(settings: &Settings, limits: &Limits, ws: &Workspace, first: FirstRate) -> Result<Self, SolverError> {
        let n = settings.horizon;
        let clarabel_settings = DefaultSettings {
            max_iter: settings.qp_max_iter,
            verbose: false,
            tol_gap_abs: settings.qp_tol,
            tol_gap_rel: settings.qp_tol,
            tol_feas: settings.qp_tol,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            iterative_refinement_enable: settings.qp_iterative_refinement,
            equilibrate_enable: settings.qp_equilibrate,
            ..DefaultSettings::default()
        };
        let delta = [limits.rate[0] * settings.dt_s, limits.rate[1] * settings.dt_s];
        let qp = QpData {
            form: settings.form,
            n,
            p_vals: Vec::new(),
            q: Vec::new(),
            a_vals: Vec::new(),
            b: Vec::new(),
            jac_idx: Vec::new(),
            e: Vec::new(),
            q_diag: settings.q_diag(),
            r_diag: settings.r_diag(),
            r_change: settings.r_steer_change,
            u_applied: first.u_applied,
            delta,
            dt: settings.dt_s,
            rate_rows: [2.0 * limits.u_max[0] > delta[0], 2.0 * limits.u_max[1] > delta[1]],
            u_max: limits.u_max,
            grip: None,
        };
        let grip = settings.grip_fraction > 0.0;
        match settings.form {
            QpForm::Condensed => Self::condensed(qp, settings, ws, first, clarabel_settings, grip),
            QpForm::Sparse => Self::sparse(qp, ws, first, clarabel_settings, grip),
        }
    }

    /// The condensed QP over the inputs only (and its screened twin with the first stage's
    /// bounds alone).
    fn condensed(
        mut qp: QpData,
        settings: &Settings,
        ws: &Workspace,
        first: FirstRate,
        clarabel_settings: DefaultSettings<f64>,
        grip: bool,
    ) -> Result<Self, SolverError> {
        let (n, nu) = (qp.n, 2 * qp.n);
        let mut t = Vec::new();
        let mut colptr = Vec::with_capacity(nu + 1);
        let mut rowval = Vec::with_capacity(nu * (nu + 1) / 2);
        colptr.push(0);
        for c in 0..nu {
            rowval.extend(0..=c);
            colptr.push(rowval.len());
        }
        qp.p_vals = vec![0.0; rowval.len()];
        qp.q = vec![0.0; nu];
        qp.e = vec![Vector4::zeros(); n];
        let m_in = qp.input_rows(0, &mut t);
        let m = m_in + if grip { GripRows::triplets(n, m_in, None, &mut t) } else { 0 };
        let mut a = csc_from_triplets(m, nu, t);
        qp.b = vec![0.0; m];
        qp.fill_bounds(0, first);
        if grip {
            qp.grip = Some(GripRows::new(&a, n, m_in, None, qp.dt));
            qp.a_vals = a.nzval.clone();
            qp.fill_grip(ws);
            a.nzval.copy_from_slice(&qp.a_vals);
        }
        qp.condense(ws);
        let p = CscMatrix::new(nu, nu, colptr, rowval, qp.p_vals.clone());
        let cones = [SupportedConeT::NonnegativeConeT(m)];
        let full = DefaultSolver::new(&p, &qp.q, &a, &qp.b, &cones, clarabel_settings.clone())?;
        let screened = if settings.qp_screening {
            // Rows c: u_0,c ≤ hi_c; rows 2 + c: −u_0,c ≤ −lo_c.
            let a = csc_from_triplets(4, nu, vec![(0, 0, 1.0), (1, 1, 1.0), (0, 2, -1.0), (1, 3, -1.0)]);
            let b = vec![qp.b[0], qp.b[1], qp.b[nu], qp.b[nu + 1]];
            let cones = [SupportedConeT::NonnegativeConeT(4)];
            Some((DefaultSolver::new(&p, &qp.q, &a, &b, &cones, clarabel_settings)?, b))
        } else {
            None
        };
        Ok(Self { d: qp, full, screened })
    }

    /// The sparse QP over inputs and states, with the dynamics as equality rows.
    fn sparse(
        mut qp: QpData,
        ws: &Workspace,
        first: FirstRate,
        clarabel_settings: DefaultSettings<f64>,
        grip: bool,
    ) -> Result<Self, SolverError> {
        let (n, nu) = (qp.n, 2 * qp.n);
        let mut t = Vec::new();
        let nz = nu + 4 * n;
        let mut colptr = Vec::with_capacity(nz + 1);
        colptr.push(0);
        let mut rowval = Vec::with_capacity(nz);
        let mut vals = Vec::with_capacity(nz);
        for k in 0..nz {
            // The steering-change cost couples δ_j with δ_{j−1} (row k − 2 of column k).
            if k < nu && k % 2 == 1 && k >= 3 && qp.r_change > 0.0 {
                rowval.push(k - 2);
                vals.push(-qp.r_change);
            }
            rowval.push(k);
            vals.push(match k {
                k if k < nu && k % 2 == 1 => qp.r_diag[1] + qp.change_diag(k / 2),
                k if k < nu => qp.r_diag[0],
                k => qp.q_diag[(k - nu) % 4],
            });
            colptr.push(rowval.len());
        }
        let p = CscMatrix::new(nz, nz, colptr, rowval, vals);
        let m_eq = 4 * n;
        for j in 0..n {
            // −B_j(3,0) in column a_j, −B_j(2,1) in column δ_j.
            t.push((2 * j, 4 * j + 3, 0.0));
            t.push((2 * j + 1, 4 * j + 2, 0.0));
        }
        let m_in = qp.input_rows(m_eq, &mut t);
        let m_grip = if grip { GripRows::triplets(n, m_eq + m_in, Some(nu), &mut t) } else { 0 };
        for i in 0..n {
            for s in 0..4 {
                let col = nu + 4 * i + s;
                t.push((col, 4 * i + s, 1.0));
                if i + 1 < n {
                    // −A_{i+1}(r, s): diagonal −1, and the structural entries of column s.
                    t.push((col, 4 * (i + 1) + s, -1.0));
                    for &(r, c) in &A_ENTRIES {
                        if c == s {
                            t.push((col, 4 * (i + 1) + r, 0.0));
                        }
                    }
                }
            }
        }
        let mut a = csc_from_triplets(m_eq + m_in + m_grip, nz, t);
        qp.jac_idx = (0..n)
            .map(|i| {
                let mut idx = [NONE; 7];
                if i > 0 {
                    for (e, &(r, c)) in A_ENTRIES.iter().enumerate() {
                        idx[e] = index_of(&a, 4 * i + r, nu + 4 * (i - 1) + c);
                    }
                }
                idx[5] = index_of(&a, 4 * i + 2, 2 * i + 1);
                idx[6] = index_of(&a, 4 * i + 3, 2 * i);
                idx
            })
            .collect();
        if grip {
            qp.grip = Some(GripRows::new(&a, n, m_eq + m_in, Some(nu), qp.dt));
        }
        qp.a_vals = a.nzval.clone();
        qp.q = vec![0.0; nz];
        qp.b = vec![0.0; m_eq + m_in + m_grip];
        qp.fill_bounds(m_eq, first);
        qp.fill_sparse(ws);
        qp.fill_grip(ws);
        a.nzval.copy_from_slice(&qp.a_vals);
        let cones = [SupportedConeT::ZeroConeT(m_eq), SupportedConeT::NonnegativeConeT(m_in + m_grip)];
        let full = DefaultSolver::new(&p, &qp.q, &a, &qp.b, &cones, clarabel_settings)?;
        Ok(Self { d: qp, full, screened: None })
    }

    /// Refresh the QP data from the linearization in `ws` and the first-step rate data; the
    /// solver that [`Qp::solve`] runs first (the screened one when there is one) is updated in
    /// place, the full one only when it is needed.
    pub fn load(&mut self, ws: &Workspace, first: FirstRate) -> Result<(), QpStatus> {
        let d = &mut self.d;
        let nu = 2 * d.n;
        let ok = match d.form {
            QpForm::Condensed => {
                d.fill_first(0, first, ws.bound[0]);
                d.fill_stage_bounds(0, ws);
                d.fill_grip(ws);
                d.condense(ws);
                d.p_vals.iter().chain(&d.q).all(|v| v.is_finite())
                    && (d.grip.is_none() || d.a_vals.iter().chain(&d.b).all(|v| v.is_finite()))
            }
            QpForm::Sparse => {
                d.fill_first(4 * d.n, first, ws.bound[0]);
                d.fill_stage_bounds(4 * d.n, ws);
                d.fill_sparse(ws);
                d.fill_grip(ws);
                d.a_vals.iter().chain(&d.q).chain(&d.b).all(|v| v.is_finite())
            }
        };
        if !ok {
            return Err(QpStatus::NonFinite);
        }
        let r = match (&mut self.screened, d.form) {
            (Some((s, b)), _) => {
                b.copy_from_slice(&[d.b[0], d.b[1], d.b[nu], d.b[nu + 1]]);
                s.update_P(&d.p_vals).and_then(|_| s.update_q(&d.q)).and_then(|_| s.update_b(b))
            }
            (None, QpForm::Condensed) => Self::load_full(&mut self.full, d),
            (None, QpForm::Sparse) => {
                let s = &mut self.full;
                s.update_A(&d.a_vals).and_then(|_| s.update_q(&d.q)).and_then(|_| s.update_b(&d.b))
            }
        };
        r.map_err(|_| QpStatus::NumericalError)
    }

    /// Refresh the full condensed QP from the data.
    fn load_full(s: &mut DefaultSolver<f64>, d: &QpData) -> Result<(), DataUpdateError> {
        if d.grip.is_some() {
            s.update_A(&d.a_vals)?;
        }
        s.update_P(&d.p_vals).and_then(|_| s.update_q(&d.q)).and_then(|_| s.update_b(&d.b))
    }

    /// Solve (the screened QP first, when there is one); the inputs go to `ws.usol`.
    pub fn solve(&mut self, ws: &mut Workspace) -> QpOutcome {
        let nu = 2 * self.d.n;
        let mut out = QpOutcome::default();
        if let Some((s, _)) = &mut self.screened {
            let status = solve_into(s, nu, ws);
            out.iterations = s.solution.iterations;
            if status.is_ok() && self.d.satisfies_later_rows(&ws.usol) {
                out.status = status;
                return out;
            }
            // Rejected (a later row is violated) or failed: the full QP decides.
            if Self::load_full(&mut self.full, &self.d).is_err() {
                out.status = QpStatus::NumericalError;
                return out;
            }
        }
        out.full = true;
        out.status = solve_into(&mut self.full, nu, ws);
        out.iterations += self.full.solution.iterations;
        out
    }
}

/// Run `s`; on success its first `nu` variables (the inputs) go to `ws.usol`.
fn solve_into(s: &mut DefaultSolver<f64>, nu: usize, ws: &mut Workspace) -> QpStatus {
    s.solve();
    let sol = &s.solution;
    let status = QpStatus::from_clarabel(sol.status);
    if !status.is_ok() {
        return status;
    }
    if sol.x.len() >= nu && sol.x[..nu].iter().all(|v| v.is_finite()) {
        ws.usol.copy_from_slice(&sol.x[..nu]);
        status
    } else {
        QpStatus::NonFinite
    }
}
