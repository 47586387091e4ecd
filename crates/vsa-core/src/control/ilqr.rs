//! A box-constrained iterative LQR (control-limited DDP) for the optimal control problem of
//! Braun et al. (*Robots driven by compliant actuators: optimal control under actuation
//! constraints*) §VI, eq. (43)-(45): minimize `J = h(x_N) + Σ_k l_k(x_k, u_k)` (eq. (43), the
//! integral as a sum over control periods) subject to the discrete plant
//! `x_{k+1} = f_k(x_k, u_k)` (eq. (44)) and the box `u_lo ≤ u_k ≤ u_hi` (eq. (45)).
//!
//! `no_std`, allocation-free: the state and control sizes `NX`, `NU` are const generics, the
//! trajectories, gains and trial buffers live in caller slices ([`IlqrWorkspace`]), and nothing
//! panics on bad input: a malformed problem is an [`IlqrError`] before anything runs, and every
//! way an iteration can end is a [`Stop`] in the [`IlqrReport`] (with the iteration).
//!
//! # Method
//! Each iteration, at the current trajectory `(x̄, ū)`:
//! 1. **Backward pass** (iLQR: the dynamics to first order, the cost to second order):
//!    `V_x = h_x`, `V_xx = h_xx` at `x̄_N`, then for `k = N−1 … 0` with `(A, B) = ∂f_k`,
//!    `Q_x = l_x + AᵀV_x`, `Q_u = l_u + BᵀV_x`, `Q_xx = l_xx + AᵀV_xxA`,
//!    `Q_uu = l_uu + BᵀV_xxB`, `Q_ux = l_ux + BᵀV_xxA`, and `Q_uu` regularized by `μI`.
//! 2. **Box-QP** per step (Tassa, Erez & Todorov, *Control-limited differential dynamic
//!    programming*, ICRA 2014, Alg. 2): `δu* = argmin ½δuᵀQ_uuδu + Q_uᵀδu` subject to
//!    `u_lo − ū_k ≤ δu ≤ u_hi − ū_k`, by projected Newton over the free set (controls not
//!    clamped at a bound with the gradient pushing outward), with an Armijo projected line
//!    search, warm-started from the previous iteration's feed-forward. The feed-forward is
//!    `k_k = δu*`, the gain `K_k = Q_uu,ff⁻¹ Q_ux,f` on the free rows and **zero on the clamped
//!    rows**, and `V_x`, `V_xx` follow Tassa et al. eq. (11) with that `(k, K)`.
//! 3. **Forward pass** with a line search over `α ∈ {1, c, c², …}`:
//!    `u_k = clamp(ū_k + αk_k − K_k(x_k − x̄_k))`, `x_{k+1} = f_k(x_k, u_k)`; a trial is
//!    accepted when the actual reduction is at least `armijo` times the expected one,
//!    `ΔJ(α) = −(α Σ k_kᵀQ_u + ½α² Σ k_kᵀQ_uu k_k)`.
//! 4. **Regularization**: `μ` grows (by `mu_factor`, at least to `mu_min`) when a `Q_uu` on a
//!    free set is not positive definite or the line search fails, and shrinks after an
//!    accepted step (to 0 below `mu_min`).
//!
//! # Sign convention
//! As [`crate::control::lqr`] (and python-control): the feedback is `u = ū + αk − K(x − x̄)`,
//! so on a linear-quadratic problem `K_k` is the discrete TVLQR gain of
//! [`crate::control::lqr::discrete_tvlqr`]. `K_k` is stored row-major `NU × NX` at
//! `gains[k·NU·NX ..]`, like `discrete_tvlqr`'s `k_out`.
//!
//! # Convergence measure
//! The gradient of the total cost with respect to the controls is computed exactly at every
//! backward pass by the adjoint recursion `λ_N = h_x`, `g_k = l_u + B_kᵀλ_{k+1}`,
//! `λ_k = l_x + A_kᵀλ_{k+1}`. Its projection on the box keeps `g` on free controls, `min(g, 0)`
//! at a lower bound and `max(g, 0)` at an upper bound (the first-order change of any feasible
//! move is `≥ −Σ|pg|·|δu|`). [`IlqrReport::projected_gradient`] is `max |pg_{k,i}|`, and
//! [`IlqrReport::projected_gradient_relative`] is `max |pg_{k,i}|·w_{k,i} / |J|`, with `w` the
//! box width (`max(1, |u|)` for an unbounded control): the first-order change of `J` from
//! moving one control across its whole box, relative to `J`.

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

use core::fmt;

use nalgebra::{SMatrix, SVector};

use crate::error::{Allowed, ConfigError, positive};
use crate::model::discrete::{DiscreteModel, ModelError};
use crate::model::links::LinkDynamics;
use crate::model::torque::StateTorque;

// ---------------------------------------------------------------------------------------------
// Dynamics

/// The discrete plant `x_{k+1} = f_k(x_k, u_k)` of Braun et al. eq. (44), with its Jacobians.
pub trait Dynamics<const NX: usize, const NU: usize> {
    /// What a step or a linearization can fail with.
    type Error;

    /// `x_{k+1} = f_k(x, u)` at step `k`.
    fn step(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, Self::Error>;

    /// `(A_k, B_k) = (∂f_k/∂x, ∂f_k/∂u)` at `(x, u)`.
    #[allow(clippy::type_complexity)]
    fn jacobians(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), Self::Error>;
}

impl<T: Dynamics<NX, NU> + ?Sized, const NX: usize, const NU: usize> Dynamics<NX, NU> for &T {
    type Error = T::Error;
    fn step(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, Self::Error> {
        (**self).step(k, x, u)
    }
    fn jacobians(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), Self::Error> {
        (**self).jacobians(k, x, u)
    }
}

/// A [`DiscreteModel`] sampled at a fixed control period as [`Dynamics`]: `step` is
/// [`DiscreteModel::step`] over `h_secs` and `jacobians` its exact
/// [`DiscreteModel::jacobians`] (the same at every `k`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelDynamics<M> {
    /// The model.
    pub model: M,
    h_secs: f64,
}

impl<M> ModelDynamics<M> {
    /// The model at the control period `h_secs` (finite, `> 0`).
    pub fn new(model: M, h_secs: f64) -> Result<Self, ConfigError> {
        positive("h_secs", h_secs)?;
        Ok(Self { model, h_secs })
    }

    /// The control period (s).
    pub fn h_secs(&self) -> f64 {
        self.h_secs
    }
}

impl<L, H, const N: usize, const NX: usize, const NU: usize> Dynamics<NX, NU>
    for ModelDynamics<DiscreteModel<L, N, NX, NU, H>>
where
    L: LinkDynamics<N>,
    H: StateTorque<N>,
{
    type Error = ModelError;
    fn step(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, ModelError> {
        self.model.step(x, u, self.h_secs)
    }
    fn jacobians(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), ModelError> {
        self.model.jacobians(x, u, self.h_secs)
    }
}

/// `(A, B)` of `dynamics` at step `k` by central differences of its `step`: column `j` of
/// `z = (x, u)` is perturbed by `±rel_step·max(1, |z_j|)` (the perturbation actually applied,
/// after rounding, is the divisor). Error `O(rel_step²)` plus rounding `O(ε/rel_step)`;
/// `rel_step ≈ 1e-5` suits smooth dynamics. A perturbed point outside the model's domain is
/// the model's error.
#[allow(clippy::type_complexity)]
pub fn finite_difference_jacobians<D, const NX: usize, const NU: usize>(
    dynamics: &D,
    k: usize,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    rel_step: f64,
) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), D::Error>
where
    D: Dynamics<NX, NU> + ?Sized,
{
    let mut a = SMatrix::<f64, NX, NX>::zeros();
    let mut b = SMatrix::<f64, NX, NU>::zeros();
    for j in 0..NX {
        let e = rel_step * x[j].abs().max(1.0);
        let (mut p, mut m) = (*x, *x);
        p[j] += e;
        m[j] -= e;
        let d = (dynamics.step(k, &p, u)? - dynamics.step(k, &m, u)?) / (p[j] - m[j]);
        a.set_column(j, &d);
    }
    for j in 0..NU {
        let e = rel_step * u[j].abs().max(1.0);
        let (mut p, mut m) = (*u, *u);
        p[j] += e;
        m[j] -= e;
        let d = (dynamics.step(k, x, &p)? - dynamics.step(k, x, &m)?) / (p[j] - m[j]);
        b.set_column(j, &d);
    }
    Ok((a, b))
}

/// The check of analytic Jacobians against [`finite_difference_jacobians`]: the normwise
/// relative differences `‖A_fd − A‖_F / max(‖A‖_F, 1)` and the same for `B` (the floor 1 keeps
/// a zero Jacobian from dividing by zero). Both finite and below `1e-6` with `rel_step = 1e-5`
/// is what a correct analytic Jacobian of a smooth step gives.
pub fn jacobian_mismatch<D, const NX: usize, const NU: usize>(
    dynamics: &D,
    k: usize,
    x: &SVector<f64, NX>,
    u: &SVector<f64, NU>,
    rel_step: f64,
) -> Result<(f64, f64), D::Error>
where
    D: Dynamics<NX, NU> + ?Sized,
{
    let (a, b) = dynamics.jacobians(k, x, u)?;
    let (fa, fb) = finite_difference_jacobians(dynamics, k, x, u, rel_step)?;
    Ok((
        (fa - a).norm() / a.norm().max(1.0),
        (fb - b).norm() / b.norm().max(1.0),
    ))
}

/// `dynamics` with its Jacobians replaced by [`finite_difference_jacobians`] (the fallback for a
/// model without analytic derivatives; check it against an analytic one where one exists with
/// [`jacobian_mismatch`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiniteDifferences<D> {
    /// The dynamics whose `step` is differenced.
    pub dynamics: D,
    /// The relative step (see [`finite_difference_jacobians`]).
    pub rel_step: f64,
}

impl<D: Dynamics<NX, NU>, const NX: usize, const NU: usize> Dynamics<NX, NU>
    for FiniteDifferences<D>
{
    type Error = D::Error;
    fn step(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, D::Error> {
        self.dynamics.step(k, x, u)
    }
    fn jacobians(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), D::Error> {
        finite_difference_jacobians(&self.dynamics, k, x, u, self.rel_step)
    }
}

// ---------------------------------------------------------------------------------------------
// Cost

/// The derivatives of a running cost `l_k(x, u)` at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunningDerivatives<const NX: usize, const NU: usize> {
    /// `∂l/∂x`.
    pub l_x: SVector<f64, NX>,
    /// `∂l/∂u`.
    pub l_u: SVector<f64, NU>,
    /// `∂²l/∂x²` (symmetric).
    pub l_xx: SMatrix<f64, NX, NX>,
    /// `∂²l/∂u²` (symmetric).
    pub l_uu: SMatrix<f64, NU, NU>,
    /// `∂²l/∂u∂x` (`NU × NX`).
    pub l_ux: SMatrix<f64, NU, NX>,
}

/// The cost of Braun et al. eq. (43), discretized: running costs `l_k(x_k, u_k)` for
/// `k = 0 … N−1` (the integral's `c(t, x, u)·dt`) and a terminal cost `h(x_N)`, with their
/// gradients and Hessians. A value or derivative that is not finite stops the solver with
/// [`Stop::NonFinite`].
pub trait Cost<const NX: usize, const NU: usize> {
    /// `l_k(x, u)`.
    fn running(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64;
    /// The derivatives of `l_k` at `(x, u)`.
    fn running_derivatives(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningDerivatives<NX, NU>;
    /// `h(x)`.
    fn terminal(&self, x: &SVector<f64, NX>) -> f64;
    /// `(h_x, h_xx)` at `x`.
    fn terminal_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>);
}

impl<T: Cost<NX, NU> + ?Sized, const NX: usize, const NU: usize> Cost<NX, NU> for &T {
    fn running(&self, k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        (**self).running(k, x, u)
    }
    fn running_derivatives(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningDerivatives<NX, NU> {
        (**self).running_derivatives(k, x, u)
    }
    fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        (**self).terminal(x)
    }
    fn terminal_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        (**self).terminal_derivatives(x)
    }
}

/// The time-invariant quadratic cost
/// `l(x, u) = ½(x − x_ref)ᵀQ(x − x_ref) + ½(u − u_ref)ᵀR(u − u_ref)`,
/// `h(x) = ½(x − x_ref)ᵀQ_f(x − x_ref)`. `Q`, `R`, `Q_f` are used as given (pass them
/// symmetric). The discrete TVLQR cost of [`crate::control::lqr::discrete_tvlqr`] is this one
/// with `Q = Q_c·dt`, `R = R_c·dt`, `Q_f = Q_N` (up to the common factor ½, which changes no
/// gain).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuadraticCost<const NX: usize, const NU: usize> {
    /// `Q`.
    pub q: SMatrix<f64, NX, NX>,
    /// `R`.
    pub r: SMatrix<f64, NU, NU>,
    /// `Q_f`.
    pub q_final: SMatrix<f64, NX, NX>,
    /// `x_ref` (0 by default), for the running and the terminal cost.
    pub x_ref: SVector<f64, NX>,
    /// `u_ref` (0 by default).
    pub u_ref: SVector<f64, NU>,
}

impl<const NX: usize, const NU: usize> QuadraticCost<NX, NU> {
    /// The cost with zero references.
    pub fn new(
        q: SMatrix<f64, NX, NX>,
        r: SMatrix<f64, NU, NU>,
        q_final: SMatrix<f64, NX, NX>,
    ) -> Self {
        Self {
            q,
            r,
            q_final,
            x_ref: SVector::zeros(),
            u_ref: SVector::zeros(),
        }
    }

    /// The same weights about the references `x_ref`, `u_ref`.
    pub fn with_reference(self, x_ref: SVector<f64, NX>, u_ref: SVector<f64, NU>) -> Self {
        Self {
            x_ref,
            u_ref,
            ..self
        }
    }
}

impl<const NX: usize, const NU: usize> Cost<NX, NU> for QuadraticCost<NX, NU> {
    fn running(&self, _k: usize, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> f64 {
        let dx = x - self.x_ref;
        let du = u - self.u_ref;
        0.5 * (dx.dot(&(self.q * dx)) + du.dot(&(self.r * du)))
    }
    fn running_derivatives(
        &self,
        _k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> RunningDerivatives<NX, NU> {
        let dx = x - self.x_ref;
        let du = u - self.u_ref;
        let qs = (self.q + self.q.transpose()) * 0.5;
        let rs = (self.r + self.r.transpose()) * 0.5;
        RunningDerivatives {
            l_x: qs * dx,
            l_u: rs * du,
            l_xx: qs,
            l_uu: rs,
            l_ux: SMatrix::zeros(),
        }
    }
    fn terminal(&self, x: &SVector<f64, NX>) -> f64 {
        let dx = x - self.x_ref;
        0.5 * dx.dot(&(self.q_final * dx))
    }
    fn terminal_derivatives(
        &self,
        x: &SVector<f64, NX>,
    ) -> (SVector<f64, NX>, SMatrix<f64, NX, NX>) {
        let qs = (self.q_final + self.q_final.transpose()) * 0.5;
        (qs * (x - self.x_ref), qs)
    }
}

// ---------------------------------------------------------------------------------------------
// Problem, workspace, options, report

/// One problem: Braun et al. eq. (43)-(45) over `horizon` control periods.
#[derive(Clone, Copy, Debug)]
pub struct Problem<'a, D, C, const NX: usize> {
    /// The plant, eq. (44).
    pub dynamics: D,
    /// The cost, eq. (43).
    pub cost: C,
    /// `x_0`.
    pub x0: SVector<f64, NX>,
    /// Lower bounds of eq. (45): `NU` entries (the same at every step) or `horizon·NU` (step
    /// `k`'s at `[k·NU ..]`); `−∞` for none.
    pub u_lo: &'a [f64],
    /// Upper bounds, laid out as `u_lo`; `+∞` for none.
    pub u_hi: &'a [f64],
    /// `N ≥ 1`, the number of control periods.
    pub horizon: usize,
}

/// The caller's buffers. Each must be at least as long as stated for the problem's horizon `N`
/// (longer is fine, the rest is left alone).
#[derive(Debug)]
pub struct IlqrWorkspace<'a> {
    /// `x_k`, `k = 0 … N`, at `[k·NX ..]`: `(N+1)·NX`. Written: the final trajectory.
    pub x: &'a mut [f64],
    /// `u_k`, `k = 0 … N−1`, at `[k·NU ..]`: `N·NU`. Read as the initial guess (projected on
    /// the box), written with the result.
    pub u: &'a mut [f64],
    /// `K_k` row-major `NU × NX` at `[k·NU·NX ..]`: `N·NU·NX` (`u = ū + αk − K(x − x̄)`).
    pub gains: &'a mut [f64],
    /// `k_k` at `[k·NU ..]`: `N·NU`. Read as the box-QP warm start (zeros are fine).
    pub feedforward: &'a mut [f64],
    /// Trial states of the line search: `(N+1)·NX`.
    pub x_trial: &'a mut [f64],
    /// Trial controls of the line search: `N·NU`.
    pub u_trial: &'a mut [f64],
}

/// The solver's options. Each field's default is in its doc ([`Ilqr::default`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ilqr {
    /// The most iterations (backward pass + line search), `≥ 1`; default 100.
    pub max_iterations: usize,
    /// Stop when [`IlqrReport::projected_gradient_relative`] is at most this, `≥ 0`; default
    /// `1e-10`.
    pub tol_gradient: f64,
    /// Stop when an accepted step, or the expected one, reduces the cost by at most this
    /// times `|J|`, `≥ 0`; default `1e-14`.
    pub tol_cost: f64,
    /// `μ` at the start, `≥ 0`; default 0 (the first backward pass is the unregularized one).
    pub mu_init: f64,
    /// The smallest nonzero `μ`, `> 0`: an increase goes at least here, a decrease below it
    /// goes to 0; default `1e-8`.
    pub mu_min: f64,
    /// Stop when `μ` would exceed this, `> mu_min`; default `1e10`.
    pub mu_max: f64,
    /// `μ` is multiplied (increase) or divided (decrease) by this, `> 1`; default 10.
    pub mu_factor: f64,
    /// The line search's steps: `α = 1, c, c², …`, `line_search_steps ≥ 1` of them; default 12.
    pub line_search_steps: usize,
    /// `c`, in `(0, 1)`; default 0.5.
    pub line_search_factor: f64,
    /// Accept a trial when the actual reduction is at least this times the expected one, in
    /// `(0, 1)`; default `1e-4`.
    pub armijo: f64,
    /// The box-QP's projected-Newton iterations per step, `≥ 1`; default 50.
    pub qp_max_iterations: usize,
    /// Stop with [`Stop::Diverged`] when `|J|` exceeds this, `> 0`; default `1e30`.
    pub divergence_limit: f64,
}

impl Default for Ilqr {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tol_gradient: 1e-10,
            tol_cost: 1e-14,
            mu_init: 0.0,
            mu_min: 1e-8,
            mu_max: 1e10,
            mu_factor: 10.0,
            line_search_steps: 12,
            line_search_factor: 0.5,
            armijo: 1e-4,
            qp_max_iterations: 50,
            divergence_limit: 1e30,
        }
    }
}

/// Which quantity was not finite ([`Stop::NonFinite`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// A state of the rollout.
    State,
    /// A running or terminal cost.
    Cost,
    /// A cost gradient or Hessian.
    CostDerivatives,
    /// A Jacobian of the dynamics.
    Jacobians,
    /// The value function `V_x`, `V_xx` of the backward pass.
    ValueFunction,
    /// Every trial of a line search (the cost or a state of each was NaN or infinite).
    LineSearch,
}

/// Why the iteration stopped. `iteration` counts backward passes from 1; 0 is the initial
/// rollout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stop<E> {
    /// The relative projected gradient reached [`Ilqr::tol_gradient`].
    ConvergedGradient,
    /// The cost reduction (actual or expected) fell to [`Ilqr::tol_cost`] relative.
    ConvergedCost,
    /// [`Ilqr::max_iterations`] done.
    MaxIterations,
    /// No trial step was accepted even with `μ` at [`Ilqr::mu_max`].
    LineSearchFailed {
        /// The iteration.
        iteration: usize,
    },
    /// `Q_uu` on the free set stayed indefinite up to [`Ilqr::mu_max`].
    RegularizationLimit {
        /// The iteration.
        iteration: usize,
        /// The step `k` whose `Q_uu` failed last.
        step: usize,
    },
    /// A value was NaN or infinite.
    NonFinite {
        /// The iteration.
        iteration: usize,
        /// The step `k` (the horizon `N` for the terminal cost).
        step: usize,
        /// What.
        quantity: Quantity,
    },
    /// `|J|` exceeded [`Ilqr::divergence_limit`] (the problem is unbounded, or the cost grew
    /// without bound on the initial rollout).
    Diverged {
        /// The iteration.
        iteration: usize,
        /// The cost.
        cost: f64,
    },
    /// The dynamics failed on the nominal trajectory (on a trial of the line search a model
    /// error only rejects that trial).
    Model {
        /// The iteration.
        iteration: usize,
        /// The step `k`.
        step: usize,
        /// The model's error.
        error: E,
    },
}

impl<E> Stop<E> {
    /// Whether this is one of the two convergence reasons.
    pub fn converged(&self) -> bool {
        matches!(self, Stop::ConvergedGradient | Stop::ConvergedCost)
    }
}

/// What [`Ilqr::solve`] did. The workspace holds the best trajectory found (the last accepted
/// one), whatever the stop reason.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IlqrReport<E> {
    /// Why it stopped.
    pub stop: Stop<E>,
    /// Accepted steps (a linear-quadratic problem with an inactive box takes one).
    pub iterations: usize,
    /// Backward passes done (including retries with a larger `μ`).
    pub backward_passes: usize,
    /// The cost of the initial (projected) guess.
    pub initial_cost: f64,
    /// The cost of the returned trajectory.
    pub cost: f64,
    /// The last accepted step's cost reduction (0 if none).
    pub last_reduction: f64,
    /// `max |pg_{k,i}|` at the returned trajectory (module docs); NaN when no backward pass
    /// completed there (a stop on the nominal trajectory's model error or non-finite value).
    pub projected_gradient: f64,
    /// `max |pg_{k,i}|·w_{k,i} / |J|` (module docs); NaN as `projected_gradient`.
    pub projected_gradient_relative: f64,
    /// The controls at a bound at the returned trajectory.
    pub active: usize,
    /// `μ` at the end.
    pub mu: f64,
}

/// One iteration of [`Ilqr::solve_observed`]: after its backward pass and line search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IlqrProgress {
    /// The iteration (from 1).
    pub iteration: usize,
    /// The cost after it (unchanged if the line search found no step).
    pub cost: f64,
    /// The accepted step size `α` (0: none accepted, `μ` is raised).
    pub step: f64,
    /// `μ` of its backward pass.
    pub mu: f64,
    /// The relative projected gradient before its step ([`IlqrReport`]).
    pub projected_gradient_relative: f64,
    /// Controls at a bound before its step.
    pub active: usize,
}

/// A malformed problem or option, found before anything runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IlqrError {
    /// An option out of range (names the field, the value and the allowed range).
    Config(ConfigError),
    /// `horizon` is 0.
    EmptyHorizon,
    /// A buffer shorter than the horizon needs.
    BufferTooShort {
        /// The workspace field (`"x"`, `"u"`, `"gains"`, …).
        field: &'static str,
        /// The length the horizon needs.
        required: usize,
        /// The length given.
        available: usize,
    },
    /// A bound slice whose length is neither `NU` nor `horizon·NU`.
    BoundLength {
        /// `"u_lo"` or `"u_hi"`.
        field: &'static str,
        /// `NU`.
        per_step: usize,
        /// `horizon·NU`.
        whole: usize,
        /// The length given.
        actual: usize,
    },
    /// `u_lo[index] > u_hi[index]`, or a NaN bound (an empty box: no feasible control).
    InfeasibleBox {
        /// The index into the bound slices.
        index: usize,
        /// `u_lo[index]`.
        lo: f64,
        /// `u_hi[index]`.
        hi: f64,
    },
    /// `x0[index]` is not finite.
    NonFiniteInitialState {
        /// The component.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// `u[index]` of the initial guess is not finite.
    NonFiniteGuess {
        /// The index into `u`.
        index: usize,
        /// Its value.
        value: f64,
    },
}

impl fmt::Display for IlqrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            IlqrError::Config(e) => write!(f, "{e}"),
            IlqrError::EmptyHorizon => write!(f, "horizon = 0 is out of range: must be ≥ 1"),
            IlqrError::BufferTooShort {
                field,
                required,
                available,
            } => write!(
                f,
                "{field} has {available} entries, the horizon needs {required}"
            ),
            IlqrError::BoundLength {
                field,
                per_step,
                whole,
                actual,
            } => write!(
                f,
                "{field} has {actual} entries: must be {per_step} (every step) or {whole} (per step)"
            ),
            IlqrError::InfeasibleBox { index, lo, hi } => write!(
                f,
                "u_lo[{index}] = {lo} > u_hi[{index}] = {hi}: the box is empty"
            ),
            IlqrError::NonFiniteInitialState { index, value } => {
                write!(f, "x0[{index}] = {value} is not finite")
            }
            IlqrError::NonFiniteGuess { index, value } => {
                write!(f, "u[{index}] = {value} is not finite")
            }
        }
    }
}

impl core::error::Error for IlqrError {}

impl From<ConfigError> for IlqrError {
    fn from(e: ConfigError) -> Self {
        IlqrError::Config(e)
    }
}

// ---------------------------------------------------------------------------------------------
// Buffer access

fn get_vec<const R: usize>(s: &[f64], k: usize) -> SVector<f64, R> {
    SVector::<f64, R>::from_fn(|i, _| s.get(k * R + i).copied().unwrap_or(f64::NAN))
}

fn put_vec<const R: usize>(s: &mut [f64], k: usize, v: &SVector<f64, R>) {
    for i in 0..R {
        if let Some(o) = s.get_mut(k * R + i) {
            *o = v[i];
        }
    }
}

fn get_gain<const NU: usize, const NX: usize>(s: &[f64], k: usize) -> SMatrix<f64, NU, NX> {
    SMatrix::<f64, NU, NX>::from_fn(|i, j| {
        s.get(k * NU * NX + i * NX + j).copied().unwrap_or(f64::NAN)
    })
}

fn put_gain<const NU: usize, const NX: usize>(s: &mut [f64], k: usize, g: &SMatrix<f64, NU, NX>) {
    for i in 0..NU {
        for j in 0..NX {
            if let Some(o) = s.get_mut(k * NU * NX + i * NX + j) {
                *o = g[(i, j)];
            }
        }
    }
}

/// The box at step `k`.
struct Bounds<'a, const NU: usize> {
    lo: &'a [f64],
    hi: &'a [f64],
}

impl<const NU: usize> Bounds<'_, NU> {
    fn at(&self, k: usize) -> (SVector<f64, NU>, SVector<f64, NU>) {
        let pick = |s: &[f64], i: usize| {
            let idx = if s.len() == NU { i } else { k * NU + i };
            s.get(idx).copied().unwrap_or(f64::NAN)
        };
        (
            SVector::<f64, NU>::from_fn(|i, _| pick(self.lo, i)),
            SVector::<f64, NU>::from_fn(|i, _| pick(self.hi, i)),
        )
    }
}

fn clamp<const NU: usize>(
    u: &SVector<f64, NU>,
    lo: &SVector<f64, NU>,
    hi: &SVector<f64, NU>,
) -> SVector<f64, NU> {
    SVector::<f64, NU>::from_fn(|i, _| u[i].max(lo[i]).min(hi[i]))
}

fn all_finite(s: &[f64]) -> bool {
    s.iter().all(|v| v.is_finite())
}

// ---------------------------------------------------------------------------------------------
// The box-QP (Tassa, Erez & Todorov 2014, Alg. 2)

/// Cholesky `LLᵀ` of `H` restricted to the indices `idx[..n]`, into the top-left `n × n` of
/// `l`; `false` if not positive definite.
fn cholesky_sub<const NU: usize>(
    h: &SMatrix<f64, NU, NU>,
    idx: &[usize; NU],
    n: usize,
    l: &mut SMatrix<f64, NU, NU>,
) -> bool {
    *l = SMatrix::zeros();
    for i in 0..n {
        for j in 0..=i {
            let mut s = h[(idx[i], idx[j])];
            for p in 0..j {
                s -= l[(i, p)] * l[(j, p)];
            }
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return false;
                }
                l[(i, i)] = libm::sqrt(s);
            } else {
                l[(i, j)] = s / l[(j, j)];
            }
        }
    }
    true
}

/// Solve `LLᵀ y = b` in the compressed coordinates `0 … n−1`, in place.
fn cholesky_solve_sub<const NU: usize>(l: &SMatrix<f64, NU, NU>, n: usize, b: &mut [f64; NU]) {
    for i in 0..n {
        let mut s = b[i];
        for p in 0..i {
            s -= l[(i, p)] * b[p];
        }
        b[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for p in i + 1..n {
            s -= l[(p, i)] * b[p];
        }
        b[i] = s / l[(i, i)];
    }
}

/// The box-QP's result: the minimizer, which controls are clamped, and the Cholesky factor of
/// `H` on the free set (`idx[..n_free]`).
struct QpSolution<const NU: usize> {
    x: SVector<f64, NU>,
    idx: [usize; NU],
    n_free: usize,
    chol: SMatrix<f64, NU, NU>,
}

/// `argmin ½xᵀHx + gᵀx` over `lower ≤ x ≤ upper` by projected Newton (Tassa et al. 2014,
/// Alg. 2), from `x0` (projected). `None` when `H` on a free set is not positive definite.
fn box_qp<const NU: usize>(
    h: &SMatrix<f64, NU, NU>,
    g: &SVector<f64, NU>,
    lower: &SVector<f64, NU>,
    upper: &SVector<f64, NU>,
    x0: &SVector<f64, NU>,
    max_iterations: usize,
) -> Option<QpSolution<NU>> {
    const MIN_GRAD: f64 = 1e-13;
    const MIN_REL_IMPROVE: f64 = 1e-15;
    const STEP_DEC: f64 = 0.6;
    const MIN_STEP: f64 = 1e-22;
    const ARMIJO: f64 = 0.1;
    let value = |x: &SVector<f64, NU>| x.dot(g) + 0.5 * x.dot(&(h * x));
    let mut x = clamp(x0, lower, upper);
    if !all_finite(x.as_slice()) {
        x = clamp(&SVector::zeros(), lower, upper);
    }
    let mut old_value = 0.0;
    let mut clamped = [false; NU];
    let mut idx = [0usize; NU];
    let mut n_free = 0;
    let mut chol = SMatrix::<f64, NU, NU>::zeros();
    let mut factored = false;
    let classify = |x: &SVector<f64, NU>, grad: &SVector<f64, NU>| {
        let mut c = [false; NU];
        for i in 0..NU {
            c[i] = (x[i] == lower[i] && grad[i] > 0.0) || (x[i] == upper[i] && grad[i] < 0.0);
        }
        c
    };
    for iter in 0..max_iterations.max(1) {
        let val = value(&x);
        if iter > 0 && (old_value - val) < MIN_REL_IMPROVE * val.abs() {
            break;
        }
        old_value = val;
        let grad = g + h * x;
        let new_clamped = classify(&x, &grad);
        if new_clamped.iter().all(|&c| c) {
            clamped = new_clamped;
            n_free = 0;
            factored = true;
            break;
        }
        if !factored || new_clamped != clamped {
            clamped = new_clamped;
            n_free = 0;
            for i in 0..NU {
                if !clamped[i] {
                    idx[n_free] = i;
                    n_free += 1;
                }
            }
            if !cholesky_sub(h, &idx, n_free, &mut chol) {
                return None;
            }
            factored = true;
        }
        let mut gnorm = 0.0_f64;
        for p in 0..n_free {
            gnorm = gnorm.max(grad[idx[p]].abs());
        }
        if gnorm < MIN_GRAD * (1.0 + g.amax()) {
            break;
        }
        // Newton step on the free set, the clamped controls held.
        let mut xc = SVector::<f64, NU>::zeros();
        for i in 0..NU {
            if clamped[i] {
                xc[i] = x[i];
            }
        }
        let gc = g + h * xc;
        let mut rhs = [0.0; NU];
        for p in 0..n_free {
            rhs[p] = -gc[idx[p]];
        }
        cholesky_solve_sub(&chol, n_free, &mut rhs);
        let mut search = SVector::<f64, NU>::zeros();
        for p in 0..n_free {
            search[idx[p]] = rhs[p] - x[idx[p]];
        }
        let sdotg = search.dot(&grad);
        if sdotg.is_nan() || sdotg >= 0.0 {
            break;
        }
        // Armijo projected line search.
        let mut step = 1.0;
        let mut xn = clamp(&(x + search * step), lower, upper);
        let mut vn = value(&xn);
        while (vn - val) / (step * sdotg) < ARMIJO {
            step *= STEP_DEC;
            if step < MIN_STEP {
                break;
            }
            xn = clamp(&(x + search * step), lower, upper);
            vn = value(&xn);
        }
        if step < MIN_STEP {
            break;
        }
        x = xn;
    }
    // The free set and its factor at the returned point.
    let grad = g + h * x;
    let final_clamped = classify(&x, &grad);
    if !factored || final_clamped != clamped {
        clamped = final_clamped;
        n_free = 0;
        for i in 0..NU {
            if !clamped[i] {
                idx[n_free] = i;
                n_free += 1;
            }
        }
        if !cholesky_sub(h, &idx, n_free, &mut chol) {
            return None;
        }
    }
    Some(QpSolution {
        x,
        idx,
        n_free,
        chol,
    })
}

// ---------------------------------------------------------------------------------------------
// The solver

/// The backward pass's result.
struct Backward {
    /// `Σ kᵀQ_u`.
    dv1: f64,
    /// `Σ ½kᵀQ_uu k`.
    dv2: f64,
    /// Whether every `Q_uu` was positive definite on its free set (the gains are valid).
    ok: bool,
    /// The last step whose `Q_uu` failed.
    failed_step: usize,
    /// `max |pg|`, `max |pg|·w`, controls at a bound.
    pg: f64,
    pg_weighted: f64,
    active: usize,
}

enum BackwardStop<E> {
    Model { step: usize, error: E },
    NonFinite { step: usize, quantity: Quantity },
}

/// The projected gradient of one control and its weight (the box width, or `max(1, |u|)`).
fn projected(g: f64, u: f64, lo: f64, hi: f64) -> (f64, f64, bool) {
    let at_lo = u <= lo;
    let at_hi = u >= hi;
    let pg = if at_lo && at_hi {
        0.0
    } else if at_lo {
        g.min(0.0)
    } else if at_hi {
        g.max(0.0)
    } else {
        g
    };
    let w = hi - lo;
    let w = if w.is_finite() { w } else { u.abs().max(1.0) };
    (pg, w, at_lo || at_hi)
}

impl Ilqr {
    /// Check the options.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let at_least_one = |field, v: usize| {
            if v >= 1 {
                Ok(())
            } else {
                Err(ConfigError::new(
                    field,
                    v as f64,
                    Allowed::AtLeast {
                        min: 1.0,
                        reason: "at least one",
                    },
                ))
            }
        };
        at_least_one("max_iterations", self.max_iterations)?;
        at_least_one("line_search_steps", self.line_search_steps)?;
        at_least_one("qp_max_iterations", self.qp_max_iterations)?;
        crate::error::non_negative("tol_gradient", self.tol_gradient)?;
        crate::error::non_negative("tol_cost", self.tol_cost)?;
        crate::error::non_negative("mu_init", self.mu_init)?;
        positive("mu_min", self.mu_min)?;
        positive("mu_max", self.mu_max)?;
        if self.mu_max <= self.mu_min {
            return Err(ConfigError::new(
                "mu_max",
                self.mu_max,
                Allowed::AtLeast {
                    min: self.mu_min,
                    reason: "mu_max must exceed mu_min",
                },
            ));
        }
        if !(self.mu_factor.is_finite() && self.mu_factor > 1.0) {
            return Err(ConfigError::new(
                "mu_factor",
                self.mu_factor,
                Allowed::AtLeast {
                    min: 1.0,
                    reason: "must exceed 1",
                },
            ));
        }
        for (field, v) in [
            ("line_search_factor", self.line_search_factor),
            ("armijo", self.armijo),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(ConfigError::new(
                    field,
                    v,
                    Allowed::Range { min: 0.0, max: 1.0 },
                ));
            }
        }
        positive("divergence_limit", self.divergence_limit)?;
        Ok(())
    }

    /// Solve `problem` (Braun et al. eq. (43)-(45)) by the box-constrained iLQR of the
    /// [module docs](self), from the initial guess in `ws.u` (projected on the box).
    ///
    /// `Err` only for a malformed problem or options ([`IlqrError`]), before anything runs;
    /// otherwise the [`IlqrReport`] says why the iteration stopped, and `ws` holds the best
    /// trajectory found, its gains and feed-forward (those of the last complete backward pass).
    pub fn solve<D, C, const NX: usize, const NU: usize>(
        &self,
        problem: &Problem<'_, D, C, NX>,
        ws: &mut IlqrWorkspace<'_>,
    ) -> Result<IlqrReport<D::Error>, IlqrError>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        self.solve_observed(problem, ws, &mut |_| {})
    }

    /// [`Ilqr::solve`], calling `observer` after every iteration (backward pass and line
    /// search) with its [`IlqrProgress`]: a planner's progress per iteration.
    pub fn solve_observed<D, C, const NX: usize, const NU: usize>(
        &self,
        problem: &Problem<'_, D, C, NX>,
        ws: &mut IlqrWorkspace<'_>,
        observer: &mut dyn FnMut(&IlqrProgress),
    ) -> Result<IlqrReport<D::Error>, IlqrError>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        self.validate()?;
        let n = problem.horizon;
        if n == 0 {
            return Err(IlqrError::EmptyHorizon);
        }
        for (field, len, need) in [
            ("x", ws.x.len(), (n + 1) * NX),
            ("u", ws.u.len(), n * NU),
            ("gains", ws.gains.len(), n * NU * NX),
            ("feedforward", ws.feedforward.len(), n * NU),
            ("x_trial", ws.x_trial.len(), (n + 1) * NX),
            ("u_trial", ws.u_trial.len(), n * NU),
        ] {
            if len < need {
                return Err(IlqrError::BufferTooShort {
                    field,
                    required: need,
                    available: len,
                });
            }
        }
        for (field, s) in [("u_lo", problem.u_lo), ("u_hi", problem.u_hi)] {
            if s.len() != NU && s.len() != n * NU {
                return Err(IlqrError::BoundLength {
                    field,
                    per_step: NU,
                    whole: n * NU,
                    actual: s.len(),
                });
            }
        }
        let box_len = problem.u_lo.len().max(problem.u_hi.len());
        for index in 0..box_len {
            let pick = |s: &[f64]| {
                if s.len() == NU {
                    s[index % NU]
                } else {
                    s[index]
                }
            };
            let (lo, hi) = (pick(problem.u_lo), pick(problem.u_hi));
            if lo.is_nan() || hi.is_nan() || lo > hi || lo == f64::INFINITY || hi == -f64::INFINITY
            {
                return Err(IlqrError::InfeasibleBox { index, lo, hi });
            }
        }
        for (index, &value) in problem.x0.iter().enumerate() {
            if !value.is_finite() {
                return Err(IlqrError::NonFiniteInitialState { index, value });
            }
        }
        if let Some((index, &value)) = ws.u[..n * NU]
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite())
        {
            return Err(IlqrError::NonFiniteGuess { index, value });
        }
        for v in ws.feedforward[..n * NU].iter_mut() {
            if !v.is_finite() {
                *v = 0.0;
            }
        }
        let bounds = Bounds::<NU> {
            lo: problem.u_lo,
            hi: problem.u_hi,
        };
        for k in 0..n {
            let (lo, hi) = bounds.at(k);
            let u = clamp(&get_vec::<NU>(ws.u, k), &lo, &hi);
            put_vec(ws.u, k, &u);
        }
        Ok(self.iterate(problem, &bounds, ws, observer))
    }

    /// The nominal rollout of `ws.u` into `ws.x`: its cost, or why it failed.
    fn rollout<D, C, const NX: usize, const NU: usize>(
        problem: &Problem<'_, D, C, NX>,
        ws: &mut IlqrWorkspace<'_>,
    ) -> Result<f64, (usize, Result<Quantity, D::Error>)>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        let n = problem.horizon;
        let mut x = problem.x0;
        put_vec(ws.x, 0, &x);
        let mut j = 0.0;
        for k in 0..n {
            let u = get_vec::<NU>(ws.u, k);
            let l = problem.cost.running(k, &x, &u);
            if !l.is_finite() {
                return Err((k, Ok(Quantity::Cost)));
            }
            j += l;
            x = problem.dynamics.step(k, &x, &u).map_err(|e| (k, Err(e)))?;
            if !all_finite(x.as_slice()) {
                return Err((k + 1, Ok(Quantity::State)));
            }
            put_vec(ws.x, k + 1, &x);
        }
        let h = problem.cost.terminal(&x);
        if !h.is_finite() {
            return Err((n, Ok(Quantity::Cost)));
        }
        Ok(j + h)
    }

    /// One backward pass with regularization `mu`, with the adjoint gradient alongside.
    fn backward<D, C, const NX: usize, const NU: usize>(
        &self,
        problem: &Problem<'_, D, C, NX>,
        bounds: &Bounds<'_, NU>,
        ws: &mut IlqrWorkspace<'_>,
        mu: f64,
    ) -> Result<Backward, BackwardStop<D::Error>>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        let n = problem.horizon;
        let xn = get_vec::<NX>(ws.x, n);
        let (hx, hxx) = problem.cost.terminal_derivatives(&xn);
        if !(all_finite(hx.as_slice()) && all_finite(hxx.as_slice())) {
            return Err(BackwardStop::NonFinite {
                step: n,
                quantity: Quantity::CostDerivatives,
            });
        }
        let mut vx = hx;
        let mut vxx = hxx;
        let mut lambda = hx;
        let mut out = Backward {
            dv1: 0.0,
            dv2: 0.0,
            ok: true,
            failed_step: 0,
            pg: 0.0,
            pg_weighted: 0.0,
            active: 0,
        };
        for k in (0..n).rev() {
            let x = get_vec::<NX>(ws.x, k);
            let u = get_vec::<NU>(ws.u, k);
            let (a, b) = problem
                .dynamics
                .jacobians(k, &x, &u)
                .map_err(|error| BackwardStop::Model { step: k, error })?;
            if !(all_finite(a.as_slice()) && all_finite(b.as_slice())) {
                return Err(BackwardStop::NonFinite {
                    step: k,
                    quantity: Quantity::Jacobians,
                });
            }
            let d = problem.cost.running_derivatives(k, &x, &u);
            if !(all_finite(d.l_x.as_slice())
                && all_finite(d.l_u.as_slice())
                && all_finite(d.l_xx.as_slice())
                && all_finite(d.l_uu.as_slice())
                && all_finite(d.l_ux.as_slice()))
            {
                return Err(BackwardStop::NonFinite {
                    step: k,
                    quantity: Quantity::CostDerivatives,
                });
            }
            // The adjoint gradient of J w.r.t. u_k, and its projection on the box.
            let (lo, hi) = bounds.at(k);
            let g = d.l_u + b.transpose() * lambda;
            for i in 0..NU {
                let (pg, w, at_bound) = projected(g[i], u[i], lo[i], hi[i]);
                out.pg = out.pg.max(pg.abs());
                out.pg_weighted = out.pg_weighted.max(pg.abs() * w);
                out.active += usize::from(at_bound);
            }
            lambda = d.l_x + a.transpose() * lambda;
            if !out.ok {
                // Only the adjoint continues once a step's Q_uu failed.
                continue;
            }
            let qx = d.l_x + a.transpose() * vx;
            let qu = d.l_u + b.transpose() * vx;
            let vxx_a = vxx * a;
            let qxx = d.l_xx + a.transpose() * vxx_a;
            let mut quu = d.l_uu + b.transpose() * (vxx * b);
            let qux = d.l_ux + b.transpose() * vxx_a;
            quu = (quu + quu.transpose()) * 0.5;
            let mut quu_reg = quu;
            for i in 0..NU {
                quu_reg[(i, i)] += mu;
            }
            let warm = get_vec::<NU>(ws.feedforward, k);
            let Some(qp) = box_qp(
                &quu_reg,
                &qu,
                &(lo - u),
                &(hi - u),
                &warm,
                self.qp_max_iterations,
            ) else {
                out.ok = false;
                out.failed_step = k;
                continue;
            };
            let kff = qp.x;
            // K on the free rows: Q_uu,ff⁻¹ Q_ux,f (u = ū + αk − K δx); clamped rows zero.
            let mut gain = SMatrix::<f64, NU, NX>::zeros();
            for j in 0..NX {
                let mut col = [0.0; NU];
                for p in 0..qp.n_free {
                    col[p] = qux[(qp.idx[p], j)];
                }
                cholesky_solve_sub(&qp.chol, qp.n_free, &mut col);
                for p in 0..qp.n_free {
                    gain[(qp.idx[p], j)] = col[p];
                }
            }
            // Tassa et al. eq. (11) with the iLQR sign of K (Kt = −K).
            let kt = -gain;
            out.dv1 += kff.dot(&qu);
            out.dv2 += 0.5 * kff.dot(&(quu * kff));
            vx = qx + kt.transpose() * (quu * kff) + kt.transpose() * qu + qux.transpose() * kff;
            vxx = qxx + kt.transpose() * (quu * kt) + kt.transpose() * qux + qux.transpose() * kt;
            vxx = (vxx + vxx.transpose()) * 0.5;
            if !(all_finite(vx.as_slice()) && all_finite(vxx.as_slice())) {
                return Err(BackwardStop::NonFinite {
                    step: k,
                    quantity: Quantity::ValueFunction,
                });
            }
            put_vec(ws.feedforward, k, &kff);
            put_gain(ws.gains, k, &gain);
        }
        Ok(out)
    }

    /// A trial rollout at step size `alpha` into the trial buffers; its cost, or `None` if it
    /// failed (a model error or a non-finite value).
    fn forward<D, C, const NX: usize, const NU: usize>(
        problem: &Problem<'_, D, C, NX>,
        bounds: &Bounds<'_, NU>,
        ws: &mut IlqrWorkspace<'_>,
        alpha: f64,
    ) -> Option<f64>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        let n = problem.horizon;
        let mut x = problem.x0;
        put_vec(ws.x_trial, 0, &x);
        let mut j = 0.0;
        for k in 0..n {
            let (lo, hi) = bounds.at(k);
            let xb = get_vec::<NX>(ws.x, k);
            let ub = get_vec::<NU>(ws.u, k);
            let kff = get_vec::<NU>(ws.feedforward, k);
            let gain = get_gain::<NU, NX>(ws.gains, k);
            let u = clamp(&(ub + kff * alpha - gain * (x - xb)), &lo, &hi);
            if !all_finite(u.as_slice()) {
                return None;
            }
            put_vec(ws.u_trial, k, &u);
            let l = problem.cost.running(k, &x, &u);
            if !l.is_finite() {
                return None;
            }
            j += l;
            x = problem.dynamics.step(k, &x, &u).ok()?;
            if !all_finite(x.as_slice()) {
                return None;
            }
            put_vec(ws.x_trial, k + 1, &x);
        }
        let h = problem.cost.terminal(&x);
        let j = j + h;
        j.is_finite().then_some(j)
    }

    fn iterate<D, C, const NX: usize, const NU: usize>(
        &self,
        problem: &Problem<'_, D, C, NX>,
        bounds: &Bounds<'_, NU>,
        ws: &mut IlqrWorkspace<'_>,
        observer: &mut dyn FnMut(&IlqrProgress),
    ) -> IlqrReport<D::Error>
    where
        D: Dynamics<NX, NU>,
        C: Cost<NX, NU>,
    {
        let n = problem.horizon;
        let mut report = IlqrReport {
            stop: Stop::MaxIterations,
            iterations: 0,
            backward_passes: 0,
            initial_cost: f64::NAN,
            cost: f64::NAN,
            last_reduction: 0.0,
            projected_gradient: f64::NAN,
            projected_gradient_relative: f64::NAN,
            active: 0,
            mu: self.mu_init,
        };
        let mut cost = match Self::rollout(problem, ws) {
            Ok(j) => j,
            Err((step, what)) => {
                report.stop = match what {
                    Ok(quantity) => Stop::NonFinite {
                        iteration: 0,
                        step,
                        quantity,
                    },
                    Err(error) => Stop::Model {
                        iteration: 0,
                        step,
                        error,
                    },
                };
                return report;
            }
        };
        report.initial_cost = cost;
        report.cost = cost;
        if cost.abs() > self.divergence_limit {
            report.stop = Stop::Diverged { iteration: 0, cost };
            return report;
        }
        let mut mu = self.mu_init;
        let mut cost_converged = false;
        let mut iteration = 0;
        loop {
            iteration += 1;
            // Backward pass, regularized until every Q_uu is positive definite on its free set.
            let bp = loop {
                report.backward_passes += 1;
                let bp = match self.backward(problem, bounds, ws, mu) {
                    Ok(bp) => bp,
                    Err(BackwardStop::Model { step, error }) => {
                        report.stop = Stop::Model {
                            iteration,
                            step,
                            error,
                        };
                        report.mu = mu;
                        return report;
                    }
                    Err(BackwardStop::NonFinite { step, quantity }) => {
                        report.stop = Stop::NonFinite {
                            iteration,
                            step,
                            quantity,
                        };
                        report.mu = mu;
                        return report;
                    }
                };
                report.projected_gradient = bp.pg;
                report.projected_gradient_relative =
                    bp.pg_weighted / cost.abs().max(f64::MIN_POSITIVE);
                report.active = bp.active;
                if bp.ok {
                    break bp;
                }
                mu = (mu * self.mu_factor).max(self.mu_min);
                if mu > self.mu_max {
                    report.stop = Stop::RegularizationLimit {
                        iteration,
                        step: bp.failed_step,
                    };
                    report.mu = mu;
                    return report;
                }
            };
            report.mu = mu;
            if report.projected_gradient_relative <= self.tol_gradient {
                report.stop = Stop::ConvergedGradient;
                return report;
            }
            if cost_converged {
                report.stop = Stop::ConvergedCost;
                return report;
            }
            if iteration > self.max_iterations {
                report.stop = Stop::MaxIterations;
                return report;
            }
            // Line search.
            let tol = self.tol_cost * cost.abs();
            let full = -(bp.dv1 + bp.dv2);
            if full <= tol {
                report.stop = Stop::ConvergedCost;
                return report;
            }
            let mut alpha = 1.0;
            let mut accepted = None;
            let mut any_finite = false;
            for _ in 0..self.line_search_steps {
                let expected = -(alpha * bp.dv1 + alpha * alpha * bp.dv2);
                if let Some(j) = Self::forward(problem, bounds, ws, alpha) {
                    any_finite = true;
                    let actual = cost - j;
                    if expected > 0.0 && actual >= self.armijo * expected {
                        accepted = Some(j);
                        break;
                    }
                }
                alpha *= self.line_search_factor;
            }
            observer(&IlqrProgress {
                iteration,
                cost: accepted.unwrap_or(cost),
                step: if accepted.is_some() { alpha } else { 0.0 },
                mu,
                projected_gradient_relative: report.projected_gradient_relative,
                active: report.active,
            });
            match accepted {
                Some(j) => {
                    ws.x[..(n + 1) * NX].copy_from_slice(&ws.x_trial[..(n + 1) * NX]);
                    ws.u[..n * NU].copy_from_slice(&ws.u_trial[..n * NU]);
                    report.iterations += 1;
                    report.last_reduction = cost - j;
                    cost_converged = cost - j <= tol;
                    cost = j;
                    report.cost = cost;
                    mu /= self.mu_factor;
                    if mu < self.mu_min {
                        mu = 0.0;
                    }
                    report.mu = mu;
                    if cost.abs() > self.divergence_limit {
                        report.stop = Stop::Diverged { iteration, cost };
                        return report;
                    }
                }
                None => {
                    if !any_finite {
                        report.stop = Stop::NonFinite {
                            iteration,
                            step: n,
                            quantity: Quantity::LineSearch,
                        };
                        return report;
                    }
                    mu = (mu * self.mu_factor).max(self.mu_min);
                    report.mu = mu;
                    if mu > self.mu_max {
                        report.stop = Stop::LineSearchFailed { iteration };
                        return report;
                    }
                }
            }
        }
    }
}

/// The state `x_k` from a trajectory buffer laid out as [`IlqrWorkspace::x`] (NaN entries
/// past the buffer's end).
pub fn state_at<const NX: usize>(x: &[f64], k: usize) -> SVector<f64, NX> {
    get_vec::<NX>(x, k)
}

/// The control `u_k` (or feed-forward `k_k`) from a buffer laid out as [`IlqrWorkspace::u`].
pub fn control_at<const NU: usize>(u: &[f64], k: usize) -> SVector<f64, NU> {
    get_vec::<NU>(u, k)
}

/// The gain `K_k` from a buffer laid out as [`IlqrWorkspace::gains`].
pub fn gain_at<const NU: usize, const NX: usize>(gains: &[f64], k: usize) -> SMatrix<f64, NU, NX> {
    get_gain::<NU, NX>(gains, k)
}

/// The total cost `J = Σ_k l_k(x_k, u_k) + h(x_N)` of the controls `u` (laid out as
/// [`IlqrWorkspace::u`], `horizon·NU` entries) from `x0`: the objective the solver minimizes,
/// for checks. `Ok(NaN)` if a value is not finite.
pub fn total_cost<D, C, const NX: usize, const NU: usize>(
    dynamics: &D,
    cost: &C,
    x0: &SVector<f64, NX>,
    u: &[f64],
    horizon: usize,
) -> Result<f64, D::Error>
where
    D: Dynamics<NX, NU> + ?Sized,
    C: Cost<NX, NU> + ?Sized,
{
    let mut x = *x0;
    let mut j = 0.0;
    for k in 0..horizon {
        let uk = get_vec::<NU>(u, k);
        j += cost.running(k, &x, &uk);
        x = dynamics.step(k, &x, &uk)?;
    }
    Ok(j + cost.terminal(&x))
}

#[cfg(test)]
mod tests;
