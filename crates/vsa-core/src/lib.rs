//! `vsa-core`: models, integrators and control laws for variable-stiffness actuators (VSAs).
//!
//! `#![no_std]` and allocation-free: everything here builds for `thumbv7em-none-eabihf` and runs
//! the same, bit for bit, on a microcontroller and on a host (all transcendental functions come
//! from the `libm` crate, never from the platform's C library).
//!
//! # Layers
//! - [`model`]: springs ([`model::spring`]), actuation dynamics ([`model::actuation`]), the link
//!   side of a body ([`model::links`]: the 1-DoF joint [`model::joint`] and the planar arm
//!   [`model::arm`]), state-dependent torques ([`model::torque`]), the one plant type
//!   ([`model::plant::VsaPlant`]) and the discrete model with exact Jacobians
//!   ([`model::discrete`]).
//! - [`integrate`]: fixed-step RK4 over fixed-size state, with optional event location.
//! - [`control`]: the whole-arm [`control::Controller`] trait and [`control::PerJoint`] (one
//!   one-joint law per joint); the bang-bang damping law of D3.2.2 §2 and its anticipated
//!   variant, a PID baseline; the VSA kick paper's laws ([`control::kick`]): open-loop kick
//!   plans and the free-time hammer law ([`control::kick::hammer`]); the anticipatory ILC of
//!   D3.2.2 §4 ([`control::ilc`]) and the step-response estimation of a joint's inertia and
//!   damping it starts from ([`control::estimate`]).
//! - [`disturbance`], [`metrics`]: impacts to inject and the streaming measures of a response.
//! - [`closed_loop`]: a plant and a law run together in core alone (used by the firmware, the
//!   Lyapunov test and the host reference of the firmware runs).
//! - [`hal`]: the [`hal::Actuator`], [`hal::Clock`] and [`hal::Reset`] traits every device
//!   implements.
//! - [`device`]: [`device::PlantDevice`], a plant behind those traits (no_std; the simulator
//!   and the firmware run it).
//! - [`run`]: the one tick loop over any `Actuator + Clock` ([`run::run`], and
//!   [`run::read_only`] for monitoring), with composable [`run::Observer`]s; the CLI's
//!   experiments and `vsa read` run this loop.
//!
//! # Features
//! - `alloc` (off by default): `Box<T>` as a [`control::Controller`] / [`control::JointController`]
//!   and `Vec<J>` inside [`control::PerJoint`]. Without it nothing here allocates.
//!
//! # Sign and unit conventions
//! - `τ_e` is the spring's *restoring* torque on the link: `I q̈ = −τ_e(q − r, u) − b q̇ + τ_ext`,
//!   and the stiffness is `σ = ∂τ_e/∂q > 0`. D3.2.2 eq. (87) is written this way. Where a paper
//!   writes the driving torque (D3.2.2 eq. (1)-(2): `f = −K(q − θ)`; Braun et al. eq. (24):
//!   `τ(q, θ)` with `K = −∂τ/∂q`), its torque is `−τ_e`.
//! - The preset `d = (m1 − m2)/2` is in rad on the motor side; the equilibrium `r = (m1 + m2)/2`.
//! - SI units everywhere, in the names of bare numbers (`dt_secs`, `stiffness_nm_per_rad`).
#![no_std]
#![deny(missing_docs)]

#[cfg(feature = "alloc")]
extern crate alloc;

pub mod closed_loop;
pub mod control;
pub mod device;
pub mod disturbance;
pub mod error;
pub mod hal;
pub mod integrate;
pub mod math;
pub mod metrics;
pub mod model;
pub mod run;

pub use error::ConfigError;
