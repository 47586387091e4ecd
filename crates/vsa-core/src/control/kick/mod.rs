//! Kick laws: maximize the link speed at a given position and a **fixed** terminal time.
//!
//! Source: Garabini, Passaglia, Belo, Salaris, Bicchi, "Optimality Principles in Stiffness
//! Control: The VSA Kick" (ICRA 2012), called *the VSA Kick paper* below
//! (`/work/shared/papers/001_0df8f91e9c2269cc.txt`).
//!
//! # The problem (VSA Kick paper, §II, eq. (1)-(3))
//! A link of inertia `m` is driven through a spring of stiffness `k` by a motor at `θ`:
//!
//! `q̈ + ω²(q − θ) = 0`, `ω = √(k/m)` (eq. (1); i.e. `m q̈ = k(θ − q)`),
//!
//! starting at rest at the origin (`x(0) = 0`: link and motor at 0, at rest). Over a fixed
//! horizon `T`, maximize `J = q̇(T)` (eq. (2)) subject to `q(T) = 0` (eq. (3)): hit the ball at the
//! rest position, at time `T`, as fast as possible (a *first-time kick*).
//!
//! # SEA models, one switching ([`sea`]; VSA Kick paper, §III-A, Table I, Proposition 1)
//! The bounded input `|u| ≤ u_max` is the motor's reference position (model P, `u = θ`), its
//! speed (model S, `u = θ̇`) or its acceleration (model A, `u = θ̈`). The Maximum Principle gives
//! a bang-bang input that ends at `+u_max`; with one switching (Proposition 1, eq. (8)) it is
//! `u = −u_max` on `[0, t₁)`, `+u_max` on `(t₁, T]`, and the terminal constraint (eq. (9))
//! fixes `t₁`. [`sea::plan`] returns `t₁`, the final speed `v_max` and the plan `u(t)`.
//!
//! # Root finding ([`root`])
//! The switching times of models S and A are roots of implicit equations; [`root::find_root`]
//! is a bracketed (Illinois, bisection-safeguarded) root finder: `no_std`, allocation-free,
//! never panics, and reports a bracket without a sign change as [`root::RootError::NoRoot`].
//!
//! # The optimal constant stiffness ([`optimal`])
//! For a given `T` (models S and A; for P the speed grows with the stiffness), and the
//! free-time optimum that defines it.
//!
//! # The hammer ([`hammer`])
//! The free-terminal-time law the paper cites from its ref. \[10\]: `k = k_max if q̇·q̈ > 0
//! else k_min` (corrected from the printed `q·q̈`, which lost a dot: D3.2.2 Remark 1 states it
//! as the opposite of the damping law) as a closed-loop [`crate::control::JointController`], and
//! the SEA model-S result that one motor switch brings the link to `4·u_max`.
//!
//! # Checking Theorem 1 ([`check`])
//! A multi-start search over bang-bang switching sequences for the same problem with one `θ`
//! reversal and `k(t)` free, and with both free, against [`vsa::plan`].
//!
//! # The VSA kick ([`vsa`]; Table II, Theorem 1, Propositions 2-6)
//! With `(θ, k)` as inputs: the stiff SEA for `T ≤ T_t = π√(m/k_max)`, else the sequence
//! `{S₂; S₁,₂}` with `S₂` at eq. (11) and the soft phase's length from eq. (12), **corrected**
//! (the printed one has `√k_min` for `√k_max` before its first sine, and `√m` for `√k_min`
//! before its `cos·cos` term; see [`vsa`]).
//!
//! # The SEA under motor limits ([`constrained`]; §III-B)
//! Model A with `|θ| ≤ θ_max`, `|θ̇| ≤ θ̇_max`, `|θ̈| ≤ θ̈_max`: the best one-reversal motor
//! motion (bang, saturate, bang), the optimal constant stiffness for each `T`, and what more
//! reversals give.
//!
//! # Checking Theorem 1 ([`check`])
//! The same problem with `θ(t)` and `k(t)` free (bang-bang, several switches): (a) one reversal
//! of `θ` with `k` free, (b) both free; where Theorem 1's structure is optimal and where not.
//!
//! # The kick by the iLQR ([`ilqr`])
//! The same problem on a grid of `N` periods, solved by the box-constrained iLQR of
//! [`crate::control::ilqr`] (Braun et al. §VI) over the exact oscillator step with exact
//! Jacobians, `q(T) = 0` by an augmented Lagrangian; from a neutral start it reaches class (b)'s
//! optimum at 1.5, 2 and 2.5 s, and from Theorem 1's plan it stops at the paper's structure at
//! 2.5 s (a local optimum).
pub mod check;
pub mod constrained;
pub mod hammer;
pub mod ilqr;
pub mod optimal;
pub mod root;
pub mod sea;
pub mod vsa;

use core::fmt;

use crate::error::ConfigError;

/// Why a kick plan could not be made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KickError {
    /// A parameter out of its range (names the field, the value and the allowed range).
    Config(ConfigError),
    /// The one-switch model has no switching time strictly inside `(0, T)` (see
    /// [`sea::plan`] for when this happens).
    NoSwitchingTime {
        /// The model.
        model: sea::SeaModel,
        /// The terminal time given (s).
        final_time_secs: f64,
        /// `ω = √(k/m)` (rad/s).
        omega_rad_per_sec: f64,
    },
    /// The root finder failed on the switching-time equation.
    Root(root::RootError),
    /// The VSA kick ([`vsa::plan`]): `T > T_t` but the corrected eq. (12) has no root for the
    /// soft phase (not seen for the Fig. 6 joint; possible when `k_min` is close to `k_max`).
    NoSoftPhase {
        /// The terminal time given (s).
        terminal_time_secs: f64,
    },
    /// [`check::search`]: no searched policy meets `q(T) = 0` (not seen: Theorem 1's plan is
    /// a seed).
    NoFeasiblePolicy {
        /// The terminal time given (s).
        terminal_time_secs: f64,
    },
    /// [`optimal`]: the model has no interior optimal constant stiffness (model P: a stiffer
    /// spring is always faster).
    NoInteriorOptimum {
        /// The model.
        model: sea::SeaModel,
    },
}

impl From<ConfigError> for KickError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl From<root::RootError> for KickError {
    fn from(e: root::RootError) -> Self {
        Self::Root(e)
    }
}

impl fmt::Display for KickError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            KickError::Config(e) => write!(f, "{e}"),
            KickError::NoSwitchingTime {
                model,
                final_time_secs,
                omega_rad_per_sec,
            } => write!(
                f,
                "SEA kick model {model:?}: no switching time in (0, T) for T = {final_time_secs} s, \
                 ω = {omega_rad_per_sec} rad/s (ω·T = {})",
                omega_rad_per_sec * final_time_secs
            ),
            KickError::Root(e) => write!(f, "switching time: {e}"),
            KickError::NoInteriorOptimum { model } => write!(
                f,
                "SEA kick model {model:?} has no optimal constant stiffness: the final speed \
                 grows with the stiffness"
            ),
            KickError::NoFeasiblePolicy { terminal_time_secs } => write!(
                f,
                "kick check: no searched policy reaches q(T) = 0 for T = {terminal_time_secs} s"
            ),
            KickError::NoSoftPhase { terminal_time_secs } => write!(
                f,
                "VSA kick: the corrected eq. (12) has no root for T = {terminal_time_secs} s \
                 (no soft phase ends at q(T) = 0)"
            ),
        }
    }
}

impl core::error::Error for KickError {}
