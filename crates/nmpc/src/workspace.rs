//! Preallocated buffers of one controller: sized once for the horizon `N`, reused every step.

use kfc_bicycle::State;

use crate::grip::GripRow;
use nalgebra::{Matrix4, Matrix4x2};

/// Every per-step buffer of the SQP, sized for a horizon `N` at construction.
///
/// # Allocation
/// Only in [`Workspace::new`].
#[derive(Clone, Debug)]
pub(crate) struct Workspace {
    /// Horizon `N`.
    pub n: usize,
    /// `X_ref,i` for `i = 0..=N` as `[x, y, θ (unwrapped), v]`.
    pub xref: Vec<[f64; 4]>,
    /// Reference inputs `[a, δ]` at `t + i dt` (tangential acceleration, curvature steering):
    /// the initial guess when there is no previous plan.
    pub uref: Vec<[f64; 2]>,
    /// Linearization point: inputs `ū_j`, `j = 0..N`.
    pub ubar: Vec<[f64; 2]>,
    /// Linearization point: states `X̄_i`, `i = 0..=N`, the Euler rollout of `ū` from `X_0`.
    pub xbar: Vec<State>,
    /// The accepted plan of the previous step.
    pub plan: Vec<[f64; 2]>,
    /// Jacobians `A_i = ∂f/∂X` at `(X̄_i, ū_i)`.
    pub jac_a: Vec<Matrix4<f64>>,
    /// Jacobians `B_i = ∂f/∂u` at `(X̄_i, ū_i)`.
    pub jac_b: Vec<Matrix4x2<f64>>,
    /// The QP solution: inputs `u` (`2N`, `[a_0, δ_0, a_1, …]`).
    pub usol: Vec<f64>,
    /// Per stage, the magnitude bounds `[a, δ]` of the inputs: the vehicle's `u_max`, and the
    /// grip guard's steering box on stage 0 ([`crate::grip`]).
    pub bound: Vec<[f64; 2]>,
    /// Per stage, the grip guard's linearized steering bound (rows of the QP for `j ≥ 1`).
    pub grip: Vec<GripRow>,
}

impl Workspace {
    /// Buffers for horizon `n`.
    pub fn new(n: usize) -> Self {
        Self {
            n,
            xref: vec![[0.0; 4]; n + 1],
            uref: vec![[0.0; 2]; n + 1],
            ubar: vec![[0.0; 2]; n],
            xbar: vec![State::default(); n + 1],
            plan: vec![[0.0; 2]; n],
            jac_a: vec![Matrix4::identity(); n],
            jac_b: vec![Matrix4x2::zeros(); n],
            usol: vec![0.0; 2 * n],
            bound: vec![[f64::INFINITY; 2]; n],
            grip: vec![GripRow::default(); n],
        }
    }
}
