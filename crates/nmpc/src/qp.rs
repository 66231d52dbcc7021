//! The QP of one SQP iteration, posed to clarabel once and refreshed in place.
//!
//! Both forms share the inequality rows on the inputs `u = [a_0, δ_0, …, a_{N−1}, δ_{N−1}]`
//! (clarabel's `A z + s = b`, `s ≥ 0`), for input `k = 2j + c`:
//!
//! ```text
//! row k        :  u_k ≤ u_max,c
//! row 2N + k   : −u_k ≤ u_max,c                      (u_min = −u_max)
//! row 4N + k   :  u_k − u_{k−2} ≤ Δ_c,   j = 0:  u_k ≤ u_applied,c + Δ_0,c
//! row 6N + k   : −u_k + u_{k−2} ≤ Δ_c,   j = 0: −u_k ≤ −u_applied,c + Δ_0,c
//! ```
//!
//! **Condensed** (default): `X_{i+1} ≈ X̄_{i+1} + Σ_{j≤i} S_{i,j} (u_j − ū_j)` with
//! `S_{i,i} = B_i`, `S_{i,j} = A_i S_{i−1,j}`; with `e_i = X_ref,i+1 − X̄_{i+1} + Σ_j S_{i,j} ū_j`
//! the cost is (halved) `½ uᵀ P u + qᵀ u`, `P = R̄ + Sᵀ Q̄ S` (dense, upper triangle, refreshed),
//! `q = −Sᵀ Q̄ e`; `A` is constant, only the `Δ_0` rows of `b` change.
//!
//! **Sparse**: variables `z = [u, X_1, …, X_N]`, `P = diag(R̄, Q̄)` constant, `q = [0, −Q X_ref]`;
//! `4N` equality rows first, `X_{i+1} − A_i X_i − B_i u_i = X̄_{i+1} − A_i X̄_i − B_i ū_i`
//! (`X_0` is data), whose Jacobian entries are refreshed in place.
//!
//! Both patterns keep every structural zero (`CscMatrix::new` from explicit triplets), and
//! clarabel runs with `presolve_enable = false`, `input_sparse_dropzeros = false`, so the
//! `update_P/q/A/b` calls stay legal on every iteration.

use clarabel::algebra::CscMatrix;
use clarabel::solver::implementations::default::SolverError;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SupportedConeT};
use nalgebra::{Matrix2, Matrix4x2, Vector4};

use crate::QpStatus;
use crate::problem::{Limits, QpForm, Settings};
use crate::workspace::Workspace;

/// Where the variable Jacobian entries of stage `i` sit in the sparse `A`'s values: `A_i(0,2)`,
/// `A_i(0,3)`, `A_i(1,2)`, `A_i(1,3)`, `A_i(2,3)` (absent for `i = 0`), `B_i(2,1)`, `B_i(3,0)`.
const A_ENTRIES: [(usize, usize); 5] = [(0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
const NONE: usize = usize::MAX;

/// Data of the first-step rate rows: the input applied last and the allowed change `Δ_0`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FirstRate {
    pub u_applied: [f64; 2],
    pub delta0: [f64; 2],
}

/// A QP in one of the two forms and its clarabel solver.
pub(crate) struct Qp {
    d: QpData,
    solver: DefaultSolver<f64>,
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
    /// Condensed form: `S_{i,j}` at `i N + j` (`j ≤ i`), and `Q̄ S_{i,j}`.
    s: Vec<Matrix4x2<f64>>,
    w: Vec<Matrix4x2<f64>>,
    q_diag: [f64; 4],
    r_diag: [f64; 2],
    dt: f64,
    rate: [f64; 2],
    u_max: [f64; 2],
}

/// A CSC matrix from triplets `(col, row, value)`, keeping every entry (zeros included).
fn csc_from_triplets(m: usize, n: usize, mut t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    t.sort_by_key(|e| (e.0, e.1));
    let mut colptr = vec![0usize; n + 1];
    for &(c, _, _) in &t {
        colptr[c + 1] += 1;
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let rowval = t.iter().map(|e| e.1).collect();
    let nzval = t.iter().map(|e| e.2).collect();
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

/// Value index of entry `(row, col)` of a CSC matrix built by [`csc_from_triplets`].
fn index_of(m: &CscMatrix<f64>, row: usize, col: usize) -> usize {
    let (lo, hi) = (m.colptr[col], m.colptr[col + 1]);
    match m.rowval[lo..hi].binary_search(&row) {
        Ok(k) => lo + k,
        Err(_) => NONE,
    }
}

/// The inequality triplets on the inputs, rows offset by `r0`.
fn input_rows(n: usize, r0: usize, t: &mut Vec<(usize, usize, f64)>) {
    let nu = 2 * n;
    for k in 0..nu {
        t.push((k, r0 + k, 1.0));
        t.push((k, r0 + nu + k, -1.0));
        t.push((k, r0 + 2 * nu + k, 1.0));
        t.push((k, r0 + 3 * nu + k, -1.0));
        if k + 2 < nu {
            t.push((k, r0 + 2 * nu + k + 2, -1.0));
            t.push((k, r0 + 3 * nu + k + 2, 1.0));
        }
    }
}

impl Qp {
    /// Pose the QP once, from the representative linearization already in `ws` (its values set
    /// clarabel's equilibration, which every later update reuses).
    pub fn new(settings: &Settings, limits: &Limits, ws: &Workspace, first: FirstRate) -> Result<Self, SolverError> {
        let n = settings.horizon;
        let nu = 2 * n;
        let n_ineq = 4 * nu;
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
        let mut qp = QpData {
            form: settings.form,
            n,
            p_vals: Vec::new(),
            q: Vec::new(),
            a_vals: Vec::new(),
            b: Vec::new(),
            jac_idx: Vec::new(),
            s: Vec::new(),
            w: Vec::new(),
            q_diag: settings.q_diag(),
            r_diag: settings.r_diag(),
            dt: settings.dt_s,
            rate: limits.rate,
            u_max: limits.u_max,
        };
        let (p, a, cones) = match settings.form {
            QpForm::Condensed => {
                let mut colptr = Vec::with_capacity(nu + 1);
                let mut rowval = Vec::with_capacity(nu * (nu + 1) / 2);
                colptr.push(0);
                for c in 0..nu {
                    rowval.extend(0..=c);
                    colptr.push(rowval.len());
                }
                let nnz = rowval.len();
                qp.p_vals = vec![0.0; nnz];
                qp.q = vec![0.0; nu];
                qp.s = vec![Matrix4x2::zeros(); n * n];
                qp.w = vec![Matrix4x2::zeros(); n * n];
                let mut t = Vec::new();
                input_rows(n, 0, &mut t);
                let a = csc_from_triplets(n_ineq, nu, t);
                qp.b = vec![0.0; n_ineq];
                qp.condense(ws);
                let p = CscMatrix::new(nu, nu, colptr, rowval, qp.p_vals.clone());
                (p, a, vec![SupportedConeT::NonnegativeConeT(n_ineq)])
            }
            QpForm::Sparse => {
                let nz = nu + 4 * n;
                let mut colptr = Vec::with_capacity(nz + 1);
                colptr.push(0);
                let mut rowval = Vec::with_capacity(nz);
                let mut vals = Vec::with_capacity(nz);
                for k in 0..nz {
                    rowval.push(k);
                    vals.push(if k < nu { qp.r_diag[k % 2] } else { qp.q_diag[(k - nu) % 4] });
                    colptr.push(k + 1);
                }
                let p = CscMatrix::new(nz, nz, colptr, rowval, vals);
                let m_eq = 4 * n;
                let mut t = Vec::new();
                for j in 0..n {
                    // −B_j(3,0) in column a_j, −B_j(2,1) in column δ_j.
                    t.push((2 * j, 4 * j + 3, 0.0));
                    t.push((2 * j + 1, 4 * j + 2, 0.0));
                }
                input_rows(n, m_eq, &mut t);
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
                let a = csc_from_triplets(m_eq + n_ineq, nz, t);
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
                qp.a_vals = a.nzval.clone();
                qp.q = vec![0.0; nz];
                qp.b = vec![0.0; m_eq + n_ineq];
                let cones = vec![SupportedConeT::ZeroConeT(m_eq), SupportedConeT::NonnegativeConeT(n_ineq)];
                (p, a, cones)
            }
        };
        let mut a = a;
        qp.fill_bounds(first);
        if settings.form == QpForm::Sparse {
            qp.fill_sparse(ws);
            a.nzval.copy_from_slice(&qp.a_vals);
        }
        let solver = DefaultSolver::new(&p, &qp.q, &a, &qp.b, &cones, clarabel_settings)?;
        Ok(Self { d: qp, solver })
    }

    /// Refresh the QP from the linearization in `ws` and the first-step rate data, in place.
    pub fn load(&mut self, ws: &Workspace, first: FirstRate) -> Result<(), QpStatus> {
        let d = &mut self.d;
        let nu = 2 * d.n;
        let r0 = if d.form == QpForm::Sparse { 4 * d.n } else { 0 };
        for c in 0..2 {
            d.b[r0 + 2 * nu + c] = first.u_applied[c] + first.delta0[c];
            d.b[r0 + 3 * nu + c] = -first.u_applied[c] + first.delta0[c];
        }
        let ok = match d.form {
            QpForm::Condensed => {
                d.condense(ws);
                d.p_vals.iter().chain(&d.q).chain(&d.b).all(|v| v.is_finite())
            }
            QpForm::Sparse => {
                d.fill_sparse(ws);
                d.a_vals.iter().chain(&d.q).chain(&d.b).all(|v| v.is_finite())
            }
        };
        if !ok {
            return Err(QpStatus::NonFinite);
        }
        let s = &mut self.solver;
        let r = match d.form {
            QpForm::Condensed => s.update_P(&d.p_vals).and_then(|_| s.update_q(&d.q)),
            QpForm::Sparse => s.update_A(&d.a_vals).and_then(|_| s.update_q(&d.q)),
        };
        r.and_then(|_| s.update_b(&d.b)).map_err(|_| QpStatus::NumericalError)
    }

    /// Solve; the inputs go to `ws.usol`. Returns the status and clarabel's iteration count.
    pub fn solve(&mut self, ws: &mut Workspace) -> (QpStatus, u32) {
        self.solver.solve();
        let sol = &self.solver.solution;
        let mut status = QpStatus::from_clarabel(sol.status);
        let nu = 2 * self.d.n;
        if status.is_ok() {
            if sol.x.len() >= nu && sol.x[..nu].iter().all(|v| v.is_finite()) {
                ws.usol.copy_from_slice(&sol.x[..nu]);
            } else {
                status = QpStatus::NonFinite;
            }
        }
        (status, sol.iterations)
    }
}

impl QpData {
    /// The rows of `b` on the inputs (offset by the equality rows in the sparse form).
    fn fill_bounds(&mut self, first: FirstRate) {
        let nu = 2 * self.n;
        let r0 = if self.form == QpForm::Sparse { 4 * self.n } else { 0 };
        let b = &mut self.b[r0..];
        for k in 0..nu {
            let c = k % 2;
            b[k] = self.u_max[c];
            b[nu + k] = self.u_max[c];
            if k < 2 {
                b[2 * nu + k] = first.u_applied[c] + first.delta0[c];
                b[3 * nu + k] = -first.u_applied[c] + first.delta0[c];
            } else {
                b[2 * nu + k] = self.rate[c] * self.dt;
                b[3 * nu + k] = self.rate[c] * self.dt;
            }
        }
    }

    /// Condensed form: `S`, `P = R̄ + Sᵀ Q̄ S` (upper triangle, column-major) and `q = −Sᵀ Q̄ e`.
    fn condense(&mut self, ws: &Workspace) {
        let n = self.n;
        let qd = self.q_diag;
        for i in 0..n {
            for j in 0..=i {
                let sij = if i == j { ws.jac_b[i] } else { ws.jac_a[i] * self.s[(i - 1) * n + j] };
                self.s[i * n + j] = sij;
                let mut w = sij;
                for r in 0..4 {
                    for c in 0..2 {
                        w[(r, c)] *= qd[r];
                    }
                }
                self.w[i * n + j] = w;
            }
        }
        // P blocks H_{jk}, j ≤ k: δ_jk R + Σ_{i ≥ k} S_{i,j}ᵀ Q̄ S_{i,k}.
        for k in 0..n {
            for j in 0..=k {
                let mut h = Matrix2::zeros();
                for i in k..n {
                    h += self.s[i * n + j].tr_mul(&self.w[i * n + k]);
                }
                if j == k {
                    h[(0, 0)] += self.r_diag[0];
                    h[(1, 1)] += self.r_diag[1];
                }
                for cc in 0..2 {
                    let col = 2 * k + cc;
                    let base = col * (col + 1) / 2;
                    for rr in 0..2 {
                        let row = 2 * j + rr;
                        if row <= col {
                            self.p_vals[base + row] = h[(rr, cc)];
                        }
                    }
                }
            }
        }
        // e_i and q_j = −Σ_{i ≥ j} W_{i,j}ᵀ e_i.
        for v in self.q.iter_mut() {
            *v = 0.0;
        }
        for i in 0..n {
            let xr = ws.xref[i + 1];
            let xb = &ws.xbar[i + 1];
            let mut e = Vector4::new(xr[0] - xb.x_m, xr[1] - xb.y_m, xr[2] - xb.theta_rad, xr[3] - xb.v_mps);
            for j in 0..=i {
                let u = ws.ubar[j];
                e += self.s[i * n + j] * nalgebra::Vector2::new(u[0], u[1]);
            }
            for j in 0..=i {
                let g = self.w[i * n + j].tr_mul(&e);
                self.q[2 * j] -= g[0];
                self.q[2 * j + 1] -= g[1];
            }
        }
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
            let mut c = xn - jb * nalgebra::Vector2::new(ub[0], ub[1]);
            if i > 0 {
                c -= ja * xb;
            }
            for r in 0..4 {
                self.b[4 * i + r] = c[r];
                self.q[nu + 4 * i + r] = -self.q_diag[r] * ws.xref[i + 1][r];
            }
        }
    }
}
