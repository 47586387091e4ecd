//! Trajectory and stiffness together: D3.2.2 §3.3 (eq. (57)-(61)) and §3.5 (§3.5.1, §3.5.2,
//! Table 3), `no_std` and allocation-free.
//!
//! With the optimal SEA stiffness of eq. (48) substituted into eq. (47), each joint's squared
//! torque depends on the trajectory alone (the paper's unnumbered display after eq. (58), and
//! eq. (61) `J₂,ⱼ = −x₄²/(4x₃) + x₅`):
//! `J₂,ⱼ = H_S,ⱼ − G_S,ⱼ²/(4F_S,ⱼ)` when `K̂ⱼ = −2F_S,ⱼ/G_S,ⱼ` is admissible, and eq. (47) at the
//! better bound otherwise (eq. (49)). (The display's first line,
//! `G²/(4F) − G²/(2F) + H`, is this; its second line, which writes the integrals out, puts
//! `H_S`'s integral where `G_S`'s belongs and is not.) Problem (57) becomes "minimize `Σⱼ J₂,ⱼ` over periodic
//! trajectories through the task points". The paper states it in Bolza form (eq. (59)-(61))
//! and solves it with GPOPS-II (a pseudospectral optimal-control package). Here:
//!
//! # The parameterization ([`TaskTrajectory`])
//! Each joint is a truncated Fourier series of `H` harmonics (`ω = 2π/T`)
//! `q(t) = a₀ + Σ_{h=1}^{H} (a_h cos hωt + b_h sin hωt)`, so periodicity (`q(0) = q(T)`,
//! `q̇(0) = q̇(T)`) holds by construction. Table 3's four task conditions are linear in the
//! coefficients and are eliminated exactly, leaving `2H − 3` free parameters (none for `H = 1`):
//!
//! - `q(0) = q_s`, `q(T/2) = q_m`: with `E = Σ_{h even} a_h`, `O = Σ_{h odd} a_h`,
//!   `q(0) = a₀ + E + O` and `q(T/2) = a₀ + E − O`, so `a₁ = (q_s − q_m)/2 − Σ_{odd h ≥ 3} a_h`
//!   and `a₀ = (q_s + q_m)/2 − Σ_{even h ≥ 2} a_h`;
//! - `q̇(0) = ω Σ h b_h = 0`, `q̇(T/2) = ω Σ (−1)^h h b_h = 0`: the odd and the even sums vanish
//!   separately, so `b₁ = −Σ_{odd h ≥ 3} h b_h` and `b₂ = −½ Σ_{even h ≥ 4} h b_h`.
//!
//! The free parameters are `(a₂, …, a_H, b₃, …, b_H)` in this order (rad). Every vector of them
//! gives a series meeting the constraints to rounding, and every `H`-harmonic series meeting
//! them has exactly one such vector (the constraints are independent for `H ≥ 2`). All zero is
//! the paper's baseline sinusoid `q = (q_s + q_m)/2 + (q_s − q_m)/2 · cos ωt`
//! ([`TaskTrajectory::sinusoid`]).
//!
//! # The objective ([`ArmProblem`], [`SingleJointProblem`])
//! The series are sampled on `n` points of the cycle; the arm's `f, ḟ` come from its inverse
//! dynamics ([`super::dynamics::sample_arm_cycle`]) and `f̈` spectrally
//! ([`super::dynamics::arm_cycle_fdd`]), all in a caller-owned [`ArmWorkspace`]; the single
//! joint's by the chain rule ([`super::coefficients::single_joint_coefficients`]). The
//! coefficients of eq. (47) ([`super::coefficients::cycle_coefficients`]) give each joint's
//! optimum within its [`StiffnessBounds`] ([`sea_j2_optimum`]), and the cost is the sum of the
//! joints' optimal `J₂`.
//!
//! # The optimizer ([`minimize`])
//! BFGS on the inverse Hessian with central finite-difference gradients and a backtracking
//! (Armijo) line search, dimension at most [`MAX_PARAMETERS`], all state in fixed arrays. The
//! first step and every restart scale the identity so the step is at most
//! [`BfgsOptions::max_step`]; after the first accepted step the identity is rescaled by
//! `sᵀy/yᵀy` (Nocedal & Wright (6.20)). A failed line search, or a quasi-Newton step that
//! lowers the cost by less than [`BfgsOptions::cost_tolerance`], restarts from the identity;
//! the same right after a restart stops. The [`Report`] says how many iterations and
//! evaluations it took and why it stopped ([`Stop`]).
//!
//! # Deviations from the paper
//! GPOPS-II discretizes the state (eq. (60)) on collocation points of two phases; here the
//! trajectory is a Fourier series of `H` harmonics, smooth and periodic by construction, and the
//! integrals are the rectangle rule on the uniform periodic grid (spectrally accurate; 256 and
//! 512 samples agree to `1e-9` in the tests). The optimum is a local one within that family;
//! the families are nested (`H = 4` inside `H = 6`), so more harmonics never cost more. The arm is this project's model of §3.4.2 (point masses
//! at the link ends, horizontal, no damping; see `docs/energy.md`), not the paper's unstated
//! one.

use crate::error::{Allowed, ConfigError, finite, in_range, non_negative, positive};
use crate::math::sqrt;
use crate::model::arm::PlanarArm;
use crate::model::spring::Spring;

use super::coefficients::{cycle_coefficients, single_joint_coefficients};
use super::dynamics::{SingleJoint, arm_cycle_fdd, sample_arm_cycle};
use super::error::{EnergyError, check_len};
use super::optimal::{Candidate, Roots, SeaOptimum, StiffnessBounds, sea_j2_optimum};
use super::spectral::SpectralDifferentiator;
use super::trajectory::{FourierSeries, MAX_HARMONICS};

#[cfg(test)]
mod tests;

/// The most free parameters [`minimize`] handles (two joints of 8 harmonics need 26).
pub const MAX_PARAMETERS: usize = 32;

/// One joint's periodic task of D3.2.2 §3.5 (Table 3): period `T`, `q(0) = q(T) = q_s`,
/// `q(T/2) = q_m`, `q̇(0) = q̇(T/2) = q̇(T) = 0`, as a Fourier series of `H` harmonics whose
/// `2H − 3` free parameters meet the task exactly (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskTrajectory {
    period_secs: f64,
    start_rad: f64,
    half_period_rad: f64,
    harmonics: usize,
}

impl TaskTrajectory {
    /// A checked task: `T > 0`, `q_s = start_rad` and `q_m = half_period_rad` finite,
    /// `1 ≤ harmonics ≤` [`MAX_HARMONICS`].
    pub fn new(
        period_secs: f64,
        start_rad: f64,
        half_period_rad: f64,
        harmonics: usize,
    ) -> Result<Self, ConfigError> {
        positive("period_secs", period_secs)?;
        finite("start_rad", start_rad)?;
        finite("half_period_rad", half_period_rad)?;
        if !(1..=MAX_HARMONICS).contains(&harmonics) {
            return Err(ConfigError::new(
                "harmonics",
                harmonics as f64,
                Allowed::Range {
                    min: 1.0,
                    max: MAX_HARMONICS as f64,
                },
            ));
        }
        Ok(Self {
            period_secs,
            start_rad,
            half_period_rad,
            harmonics,
        })
    }

    /// The period `T` (s).
    pub fn period_secs(&self) -> f64 {
        self.period_secs
    }

    /// `q_s = q(0) = q(T)` (rad).
    pub fn start_rad(&self) -> f64 {
        self.start_rad
    }

    /// `q_m = q(T/2)` (rad).
    pub fn half_period_rad(&self) -> f64 {
        self.half_period_rad
    }

    /// The number of harmonics `H`.
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }

    /// The number of free parameters: `2H − 3` for `H ≥ 2`, 0 for `H = 1`.
    pub fn free_parameters(&self) -> usize {
        if self.harmonics >= 2 {
            2 * self.harmonics - 3
        } else {
            0
        }
    }

    /// The series of the free parameters `(a₂, …, a_H, b₃, …, b_H)` (rad; length
    /// [`Self::free_parameters`], each finite), with `a₀, a₁, b₁, b₂` from the task (see the
    /// [module docs](self)).
    pub fn series(&self, parameters: &[f64]) -> Result<FourierSeries, EnergyError> {
        let h_max = self.harmonics;
        check_len("parameters", parameters.len(), self.free_parameters())?;
        if let Some(p) = parameters.iter().find(|p| !p.is_finite()) {
            return Err(ConfigError::new("parameters", *p, Allowed::Finite).into());
        }
        let mut a = [0.0; MAX_HARMONICS];
        let mut b = [0.0; MAX_HARMONICS];
        let (cos_free, sin_free) = parameters.split_at(h_max.saturating_sub(1));
        // a[h − 1] = a_h.
        for (k, &p) in cos_free.iter().enumerate() {
            a[k + 1] = p;
        }
        for (k, &p) in sin_free.iter().enumerate() {
            b[k + 2] = p;
        }
        let (mut odd_a, mut even_a, mut odd_hb, mut even_hb) = (0.0, 0.0, 0.0, 0.0);
        for h in 2..=h_max {
            let i = h - 1;
            if h % 2 == 0 {
                even_a += a[i];
            } else {
                odd_a += a[i];
            }
            if h >= 3 {
                if h % 2 == 0 {
                    even_hb += h as f64 * b[i];
                } else {
                    odd_hb += h as f64 * b[i];
                }
            }
        }
        let (qs, qm) = (self.start_rad, self.half_period_rad);
        a[0] = 0.5 * (qs - qm) - odd_a;
        let mean = 0.5 * (qs + qm) - even_a;
        b[0] = -odd_hb;
        if h_max >= 2 {
            b[1] = -0.5 * even_hb;
        }
        FourierSeries::new(self.period_secs, mean, &a[..h_max], &b[..h_max])
    }

    /// The paper's baseline (§3.5.2): the sinusoid through the task,
    /// `q = (q_s + q_m)/2 + (q_s − q_m)/2 · cos ωt` (every free parameter 0).
    pub fn sinusoid(&self) -> Result<FourierSeries, EnergyError> {
        let zeros = [0.0; 2 * MAX_HARMONICS];
        self.series(&zeros[..self.free_parameters()])
    }
}

/// The §3.5.1 single-joint problem: one [`TaskTrajectory`] on the joint of eq. (62) with a
/// motor inertia and stiffness bounds; its cost is `min_K J₂(K)` (eq. (47)-(49)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleJointProblem {
    /// The joint (eq. (62)).
    pub joint: SingleJoint,
    /// The task and its parameterization.
    pub task: TaskTrajectory,
    /// `J_m ≥ 0` (kg m²).
    pub motor_inertia_kg_m2: f64,
    /// The admissible `K`.
    pub bounds: StiffnessBounds,
    /// Samples per cycle (`≥ 8`) for the integrals.
    pub samples: usize,
}

impl SingleJointProblem {
    /// The optimal stiffness and its `J₂` for the free parameters `parameters` (see
    /// [`TaskTrajectory::series`]).
    pub fn evaluate(&self, parameters: &[f64]) -> Result<SeaOptimum, EnergyError> {
        let series = self.task.series(parameters)?;
        let (sea, _) = single_joint_coefficients(
            &self.joint,
            &series,
            self.motor_inertia_kg_m2,
            None,
            self.samples,
        )?;
        Ok(sea_j2_optimum(&sea, self.bounds)?)
    }
}

/// The buffers of one sampled arm cycle: `6 N n` numbers (`q, q̇, q̈, f, ḟ, f̈`, joint-major)
/// and a spectral differentiator of length `n` for `f̈`.
#[derive(Debug)]
pub struct ArmWorkspace<'a> {
    joints: usize,
    buffer: &'a mut [f64],
    spectral: SpectralDifferentiator<'a>,
}

impl<'a> ArmWorkspace<'a> {
    /// The number of `f64` a workspace for `joints` joints and `samples` samples needs.
    pub const fn buffer_len(joints: usize, samples: usize) -> usize {
        joints.saturating_mul(samples).saturating_mul(6)
    }

    /// A workspace for `joints` joints over `buffer` (length
    /// [`Self::buffer_len`]`(joints, n)`, `n = spectral.len()`).
    pub fn new(
        joints: usize,
        buffer: &'a mut [f64],
        spectral: SpectralDifferentiator<'a>,
    ) -> Result<Self, EnergyError> {
        check_len(
            "buffer",
            buffer.len(),
            Self::buffer_len(joints, spectral.len()),
        )?;
        Ok(Self {
            joints,
            buffer,
            spectral,
        })
    }

    /// Samples per cycle `n`.
    pub fn samples(&self) -> usize {
        self.spectral.len()
    }

    /// The joints it holds.
    pub fn joints(&self) -> usize {
        self.joints
    }
}

/// The §3.5.2 problem: `N` joints of a planar arm, each with its task, motor inertia and
/// stiffness bounds; the cost is `Σⱼ min_{Kⱼ} J₂,ⱼ(Kⱼ)` (Table 3's `J₂ = J₂,₁ + J₂,₂`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmProblem<'p, const N: usize, S> {
    /// The arm (eq. (59)).
    pub arm: &'p PlanarArm<N, S>,
    /// Each joint's task and parameterization (all of one period).
    pub tasks: [TaskTrajectory; N],
    /// `J_m,ⱼ ≥ 0` (kg m²).
    pub motor_inertia_kg_m2: [f64; N],
    /// Each joint's admissible `K`.
    pub bounds: [StiffnessBounds; N],
}

/// The cost of an [`ArmProblem`] at one parameter vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmCost<const N: usize> {
    /// `Σⱼ J₂,ⱼ(K̂ⱼ)` (N² m² s).
    pub total: f64,
    /// Each joint's optimum (`K̂ⱼ`, its `J₂,ⱼ`, the bounds' and the rigid actuator's).
    pub joints: [SeaOptimum; N],
}

impl<const N: usize, S: Spring> ArmProblem<'_, N, S> {
    /// The number of free parameters, `Σⱼ (2Hⱼ − 3)` (joint 0's first).
    pub fn dimension(&self) -> usize {
        self.tasks.iter().map(TaskTrajectory::free_parameters).sum()
    }

    /// Each joint's series from the concatenated free parameters (length [`Self::dimension`]).
    pub fn trajectories(&self, parameters: &[f64]) -> Result<[FourierSeries; N], EnergyError> {
        check_len("parameters", parameters.len(), self.dimension())?;
        let mut out = [FourierSeries::new(1.0, 0.0, &[], &[])?; N];
        let mut rest = parameters;
        for (o, task) in out.iter_mut().zip(&self.tasks) {
            let (mine, tail) = rest.split_at(task.free_parameters());
            *o = task.series(mine)?;
            rest = tail;
        }
        Ok(out)
    }

    /// The baseline: every joint's [`TaskTrajectory::sinusoid`] (all parameters 0).
    pub fn sinusoids(&self) -> Result<[FourierSeries; N], EnergyError> {
        let zeros = [0.0; MAX_PARAMETERS];
        let d = self.dimension();
        if d > MAX_PARAMETERS {
            return Err(too_many(d).into());
        }
        self.trajectories(&zeros[..d])
    }

    /// The cost of the given trajectories (one period for all joints), sampled into `ws`.
    pub fn evaluate_trajectories(
        &self,
        trajectories: &[FourierSeries; N],
        ws: &mut ArmWorkspace<'_>,
    ) -> Result<ArmCost<N>, EnergyError> {
        let n = ws.samples();
        check_len("workspace joints", ws.joints, N)?;
        let m = N * n;
        let (q, rest) = ws.buffer.split_at_mut(m);
        let (qd, rest) = rest.split_at_mut(m);
        let (qdd, rest) = rest.split_at_mut(m);
        let (f, rest) = rest.split_at_mut(m);
        let (fd, fdd) = rest.split_at_mut(m);
        let period = sample_arm_cycle(self.arm, trajectories, n, q, qd, qdd, f, fd)?;
        arm_cycle_fdd(&mut ws.spectral, period, N, fd, fdd)?;
        // Every entry is overwritten below.
        let mut joints = [SeaOptimum {
            stiffness_nm_per_rad: 0.0,
            cost: 0.0,
            cost_at_k_min: 0.0,
            cost_at_k_max: 0.0,
            cost_rigid: 0.0,
            saving_fraction: 0.0,
            candidate: Candidate::Stationary,
            stationary_nm_per_rad: Roots::default(),
        }; N];
        let mut total = 0.0;
        for (j, slot) in joints.iter_mut().enumerate() {
            let r = j * n..(j + 1) * n;
            let (sea, _) = cycle_coefficients(
                j,
                self.motor_inertia_kg_m2[j],
                None,
                period,
                &q[r.clone()],
                &qd[r.clone()],
                &qdd[r.clone()],
                &f[r.clone()],
                &fd[r.clone()],
                &fdd[r],
            )?;
            *slot = sea_j2_optimum(&sea, self.bounds[j])?;
            total += slot.cost;
        }
        Ok(ArmCost { total, joints })
    }

    /// The cost at the free parameters `parameters` ([`Self::trajectories`]).
    pub fn evaluate(
        &self,
        parameters: &[f64],
        ws: &mut ArmWorkspace<'_>,
    ) -> Result<ArmCost<N>, EnergyError> {
        let tr = self.trajectories(parameters)?;
        self.evaluate_trajectories(&tr, ws)
    }
}

impl<const N: usize, S: Spring> ArmProblem<'_, N, S> {
    /// Minimizes the cost over the free parameters from `parameters` (in: the start, e.g. all
    /// 0 for the sinusoids; out: the optimum) with [`minimize`]; returns its report and the
    /// cost (with each joint's `K̂ⱼ`) at the optimum.
    pub fn optimize(
        &self,
        ws: &mut ArmWorkspace<'_>,
        parameters: &mut [f64],
        options: &BfgsOptions,
    ) -> Result<(Report, ArmCost<N>), EnergyError> {
        check_len("parameters", parameters.len(), self.dimension())?;
        let report = minimize(|x| Ok(self.evaluate(x, ws)?.total), parameters, options)?;
        let cost = self.evaluate(parameters, ws)?;
        Ok((report, cost))
    }
}

impl SingleJointProblem {
    /// [`ArmProblem::optimize`] for the single joint.
    pub fn optimize(
        &self,
        parameters: &mut [f64],
        options: &BfgsOptions,
    ) -> Result<(Report, SeaOptimum), EnergyError> {
        check_len("parameters", parameters.len(), self.task.free_parameters())?;
        let report = minimize(|x| Ok(self.evaluate(x)?.cost), parameters, options)?;
        let cost = self.evaluate(parameters)?;
        Ok((report, cost))
    }
}

fn too_many(d: usize) -> ConfigError {
    ConfigError::new(
        "dimension",
        d as f64,
        Allowed::Range {
            min: 1.0,
            max: MAX_PARAMETERS as f64,
        },
    )
}

/// The settings of [`minimize`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BfgsOptions {
    /// The most iterations (line searches).
    pub max_iterations: usize,
    /// The most objective evaluations (gradients included, `2d` each).
    pub max_evaluations: usize,
    /// Stop when `‖∇J‖∞ ≤ gradient_tolerance · |J(x₀)|` (relative to the starting cost, so
    /// the test does not depend on the cost's units).
    pub gradient_tolerance: f64,
    /// Stop when a step from the (scaled) identity lowers the cost by at most
    /// `cost_tolerance · |J|` (after a quasi-Newton step that small, restart once).
    pub cost_tolerance: f64,
    /// The central-difference step: `h_i = fd_step · max(1, |x_i|)`.
    pub fd_step: f64,
    /// The largest step `‖Δx‖∞` a line search starts from (the parameters' units, rad here).
    pub max_step: f64,
}

impl Default for BfgsOptions {
    /// 200 iterations, 100 000 evaluations, gradient `1e-7` relative, cost `1e-13`, difference
    /// step `1e-5`, step `0.2`.
    fn default() -> Self {
        Self {
            max_iterations: 200,
            max_evaluations: 100_000,
            gradient_tolerance: 1e-7,
            cost_tolerance: 1e-13,
            fd_step: 1e-5,
            max_step: 0.2,
        }
    }
}

impl BfgsOptions {
    fn check(&self) -> Result<(), ConfigError> {
        in_range(
            "max_iterations",
            self.max_iterations as f64,
            1.0,
            f64::INFINITY,
        )?;
        in_range(
            "max_evaluations",
            self.max_evaluations as f64,
            1.0,
            f64::INFINITY,
        )?;
        non_negative("gradient_tolerance", self.gradient_tolerance)?;
        non_negative("cost_tolerance", self.cost_tolerance)?;
        positive("fd_step", self.fd_step)?;
        positive("max_step", self.max_step)?;
        Ok(())
    }
}

/// Why [`minimize`] stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// `‖∇J‖∞` fell below [`BfgsOptions::gradient_tolerance`] (converged).
    Gradient,
    /// A step from the identity lowered `J` by less than [`BfgsOptions::cost_tolerance`]
    /// (converged, or stalled where the difference gradient is no longer accurate).
    Cost,
    /// No step along the steepest-descent direction lowers `J` (a minimum to within the
    /// accuracy of the difference gradient, or a kink).
    NoDescent,
    /// [`BfgsOptions::max_iterations`] reached.
    MaxIterations,
    /// [`BfgsOptions::max_evaluations`] reached.
    MaxEvaluations,
}

/// What [`minimize`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// Iterations (line searches) done.
    pub iterations: usize,
    /// Objective evaluations done.
    pub evaluations: usize,
    /// Restarts from the identity (a failed line search or a stalled step).
    pub restarts: usize,
    /// `J(x₀)`.
    pub initial_cost: f64,
    /// `J` at the returned point (the best found).
    pub cost: f64,
    /// `‖∇J‖∞` (difference gradient) at the returned point.
    pub gradient_norm: f64,
    /// Why it stopped.
    pub stop: Stop,
}

/// Counts evaluations and stops at the budget.
struct Counted<F> {
    objective: F,
    evaluations: usize,
    budget: usize,
}

impl<F: FnMut(&[f64]) -> Result<f64, EnergyError>> Counted<F> {
    /// `Ok(None)` when the budget is spent; a non-finite value is `+∞`.
    fn eval(&mut self, x: &[f64]) -> Result<Option<f64>, EnergyError> {
        if self.evaluations >= self.budget {
            return Ok(None);
        }
        self.evaluations += 1;
        let v = (self.objective)(x)?;
        Ok(Some(if v.is_finite() { v } else { f64::INFINITY }))
    }

    /// The central-difference gradient into `g`; `Ok(false)` when the budget ran out.
    fn gradient(&mut self, x: &mut [f64], step: f64, g: &mut [f64]) -> Result<bool, EnergyError> {
        for i in 0..x.len() {
            let xi = x[i];
            let h = step * xi.abs().max(1.0);
            x[i] = xi + h;
            let up = self.eval(x)?;
            x[i] = xi - h;
            let down = self.eval(x)?;
            x[i] = xi;
            let (Some(up), Some(down)) = (up, down) else {
                return Ok(false);
            };
            g[i] = (up - down) / (2.0 * h);
            if !g[i].is_finite() {
                // A point beside x is infeasible: no usable slope in this coordinate.
                g[i] = 0.0;
            }
        }
        Ok(true)
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm_inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn set_identity(h: &mut [[f64; MAX_PARAMETERS]; MAX_PARAMETERS], d: usize, scale: f64) {
    for (i, row) in h.iter_mut().enumerate().take(d) {
        for (j, v) in row.iter_mut().enumerate().take(d) {
            *v = if i == j { scale } else { 0.0 };
        }
    }
}

/// Minimizes `objective` from `x` (in: the start; out: the best point found), `1 ≤ x.len() ≤`
/// [`MAX_PARAMETERS`], by BFGS with difference gradients (see the [module docs](self)).
///
/// Errors: a bad dimension or option ([`EnergyError::Config`] naming it), a non-finite cost
/// at the start, or any error of the objective (returned as is). A non-finite cost elsewhere
/// counts as `+∞` (the line search backs off).
pub fn minimize<F>(
    objective: F,
    x: &mut [f64],
    options: &BfgsOptions,
) -> Result<Report, EnergyError>
where
    F: FnMut(&[f64]) -> Result<f64, EnergyError>,
{
    let d = x.len();
    if !(1..=MAX_PARAMETERS).contains(&d) {
        return Err(too_many(d).into());
    }
    options.check()?;
    if let Some(v) = x.iter().find(|v| !v.is_finite()) {
        return Err(ConfigError::new("x", *v, Allowed::Finite).into());
    }
    let mut obj = Counted {
        objective,
        evaluations: 0,
        budget: options.max_evaluations,
    };
    let Some(f0) = obj.eval(x)? else {
        return Err(ConfigError::new(
            "max_evaluations",
            0.0,
            Allowed::AtLeast {
                min: 1.0,
                reason: "the start must be evaluated",
            },
        )
        .into());
    };
    if !f0.is_finite() {
        return Err(ConfigError::new("initial_cost", f0, Allowed::Finite).into());
    }
    let mut report = Report {
        iterations: 0,
        evaluations: 0,
        restarts: 0,
        initial_cost: f0,
        cost: f0,
        gradient_norm: f64::INFINITY,
        stop: Stop::MaxIterations,
    };
    let mut hinv = [[0.0; MAX_PARAMETERS]; MAX_PARAMETERS];
    let mut g = [0.0; MAX_PARAMETERS];
    let mut g_new = [0.0; MAX_PARAMETERS];
    let mut p = [0.0; MAX_PARAMETERS];
    let mut trial = [0.0; MAX_PARAMETERS];
    let mut s = [0.0; MAX_PARAMETERS];
    let mut y = [0.0; MAX_PARAMETERS];
    let mut hy = [0.0; MAX_PARAMETERS];
    let mut f = f0;
    let g_stop = options.gradient_tolerance * f0.abs();
    if !obj.gradient(x, options.fd_step, &mut g[..d])? {
        report.stop = Stop::MaxEvaluations;
        report.evaluations = obj.evaluations;
        return Ok(report);
    }
    // `fresh`: `hinv` is a (scaled) identity not yet improved by an update.
    let mut fresh = true;
    let mut scaled = false;
    let start_scale = |g: &[f64]| options.max_step / norm_inf(g).max(f64::MIN_POSITIVE);
    set_identity(&mut hinv, d, start_scale(&g[..d]));
    loop {
        report.gradient_norm = norm_inf(&g[..d]);
        if report.gradient_norm <= g_stop {
            report.stop = Stop::Gradient;
            break;
        }
        if report.iterations >= options.max_iterations {
            report.stop = Stop::MaxIterations;
            break;
        }
        report.iterations += 1;
        // p = −H g, a descent direction or the (scaled) steepest descent.
        for i in 0..d {
            p[i] = -dot(&hinv[i][..d], &g[..d]);
        }
        let mut slope = dot(&p[..d], &g[..d]);
        if slope >= 0.0 || slope.is_nan() {
            set_identity(&mut hinv, d, start_scale(&g[..d]));
            fresh = true;
            for i in 0..d {
                p[i] = -hinv[i][i] * g[i];
            }
            slope = dot(&p[..d], &g[..d]);
        }
        let pn = norm_inf(&p[..d]);
        let mut alpha = if pn > options.max_step {
            options.max_step / pn
        } else {
            1.0
        };
        // Backtracking with the Armijo condition J(x + αp) ≤ J + 1e-4 α pᵀg.
        let mut accepted = None;
        for _ in 0..60 {
            for i in 0..d {
                trial[i] = x[i] + alpha * p[i];
            }
            let Some(ft) = obj.eval(&trial[..d])? else {
                report.stop = Stop::MaxEvaluations;
                report.cost = f;
                report.evaluations = obj.evaluations;
                return Ok(report);
            };
            if ft <= f + 1e-4 * alpha * slope {
                accepted = Some(ft);
                break;
            }
            alpha *= 0.5;
        }
        let Some(f_new) = accepted else {
            if fresh {
                report.stop = Stop::NoDescent;
                break;
            }
            report.restarts += 1;
            set_identity(&mut hinv, d, start_scale(&g[..d]));
            fresh = true;
            continue;
        };
        for i in 0..d {
            s[i] = trial[i] - x[i];
        }
        x[..d].copy_from_slice(&trial[..d]);
        let decrease = f - f_new;
        f = f_new;
        report.cost = f;
        if !obj.gradient(x, options.fd_step, &mut g_new[..d])? {
            report.stop = Stop::MaxEvaluations;
            break;
        }
        for i in 0..d {
            y[i] = g_new[i] - g[i];
        }
        g[..d].copy_from_slice(&g_new[..d]);
        if decrease <= options.cost_tolerance * f.abs() {
            if fresh {
                report.gradient_norm = norm_inf(&g[..d]);
                report.stop = Stop::Cost;
                break;
            }
            // A stalled quasi-Newton step: try once more from the identity.
            report.restarts += 1;
            set_identity(&mut hinv, d, start_scale(&g[..d]));
            fresh = true;
            continue;
        }
        let sy = dot(&s[..d], &y[..d]);
        let yy = dot(&y[..d], &y[..d]);
        if sy > 1e-12 * sqrt(dot(&s[..d], &s[..d]) * yy) && sy.is_finite() {
            if !scaled || fresh {
                set_identity(&mut hinv, d, sy / yy);
                scaled = true;
            }
            // H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ
            //   = H − ρ(s (Hy)ᵀ + (Hy) sᵀ) + (ρ² yᵀHy + ρ) s sᵀ (H symmetric).
            let rho = 1.0 / sy;
            for i in 0..d {
                hy[i] = dot(&hinv[i][..d], &y[..d]);
            }
            let yhy = dot(&y[..d], &hy[..d]);
            let c = rho * rho * yhy + rho;
            for i in 0..d {
                for j in 0..d {
                    hinv[i][j] += -rho * (s[i] * hy[j] + hy[i] * s[j]) + c * s[i] * s[j];
                }
            }
            fresh = false;
        }
    }
    report.cost = f;
    report.evaluations = obj.evaluations;
    Ok(report)
}
