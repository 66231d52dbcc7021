//! Outcomes of a QP solve and of a control step. None of these is an error: every step still
//! yields a safe command.

use clarabel::solver::SolverStatus;
use serde::Serialize;

/// How one QP solve ended (clarabel's `SolverStatus`, folded, plus our own checks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum QpStatus {
    /// No QP solved yet.
    #[default]
    Unsolved,
    /// Solved to `qp_tol`.
    Solved,
    /// Solved to clarabel's reduced accuracy; accepted.
    AlmostSolved,
    /// Primal or dual infeasible (also at reduced accuracy).
    Infeasible,
    /// Iteration or time limit reached.
    IterationLimit,
    /// Numerical error or insufficient progress inside clarabel.
    NumericalError,
    /// The QP data or its solution had a NaN or infinite entry.
    NonFinite,
}

impl QpStatus {
    /// True when the solution is used.
    pub fn is_ok(self) -> bool {
        matches!(self, Self::Solved | Self::AlmostSolved)
    }

    pub(crate) fn from_clarabel(s: SolverStatus) -> Self {
        match s {
            SolverStatus::Solved => Self::Solved,
            SolverStatus::AlmostSolved => Self::AlmostSolved,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => Self::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => Self::IterationLimit,
            SolverStatus::Unsolved => Self::Unsolved,
            _ => Self::NumericalError,
        }
    }
}

/// What the last control step did, beyond the [`kfc_core::Status`] it returned.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StepInfo {
    /// SQP iterations (QPs solved or attempted).
    pub sqp_iterations: u16,
    /// clarabel interior-point iterations, summed over the SQP iterations.
    pub qp_iterations: u32,
    /// QPs solved with every inequality row: screening off (sparse form), or the screened QP's
    /// solution violated a later-stage bound or rate limit (see [`crate::qp`]).
    pub full_qp_solves: u16,
    /// Status of the last QP.
    pub qp_status: QpStatus,
    /// `max |u_k − u_{k−1}|` of the last SQP iteration (inputs in m/s² and rad).
    pub step_norm: f64,
    /// The SQP stopped on `sqp_step_tol` (false for a real-time iteration that did not).
    pub converged: bool,
    /// A QP failed: the shifted previous plan was applied.
    pub failed: bool,
    /// Time governor: how far the governed clock is behind the step's time, s (0 when off).
    pub governor_lag_s: f64,
    /// Time governor: the governed clock's rate against the reference's own (1 when off).
    pub governor_rate: f64,
}
