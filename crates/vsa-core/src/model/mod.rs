//! Physical models: springs, actuation dynamics, the link side of a body (the 1-DoF joint, the
//! planar arm), the one plant type that steps them, and the discrete planning model with its
//! Jacobians.
//!
//! - [`spring`]: elastic transmissions (the ideal linear VSA, the qbmove of D3.2.2 eq. (87)).
//! - [`actuation`]: how the equilibrium and the stiffness input follow their commands (instant,
//!   rate limit, Braun et al.'s servo eq. (25)).
//! - [`links`]: the [`links::LinkDynamics`] trait (D3.2.2 eq. (1)), implemented by
//!   [`joint::JointParams`] (`N = 1`) and [`arm::PlanarArm`].
//! - [`torque`]: state-dependent torques evaluated at every RK4 stage (Coulomb friction,
//!   parallel springs, contacts), with a do-nothing default.
//! - [`plant`]: [`plant::VsaPlant`], the one plant type (aliases [`joint::JointPlant`],
//!   [`arm::ArmPlant`]): actuators, impacts, RK4 with the fast paths, event location.
//! - [`discrete`]: [`discrete::DiscreteModel`], the plant's step as a map `x⁺ = f(x, u)` with its
//!   exact Jacobians, for LQR/TVLQR, ILC and iLQR.
//! - [`embedding`]: Braun et al.'s minimalistic model (eq. (24)-(25)), the actuator's torque
//!   and stiffness characteristics with the controllability conditions (eq. (16)-(19)), and the
//!   embedding of actuation constraints into the dynamics (eq. (27)-(42), the corrected
//!   bandwidth bound of eq. (40)).
pub mod actuation;
pub mod arm;
pub mod discrete;
pub mod embedding;
pub mod joint;
pub mod links;
pub mod plant;
pub mod spring;
pub mod torque;
