//! `vsa`: control of variable-stiffness actuators, from the papers to the robot.
//!
//! This umbrella crate re-exports the workspace's crates so that cross-crate tests, benchmarks
//! and users can depend on one name:
//! - [`core`]: `#![no_std]` models, integrators, control laws and the hardware traits;
//! - [`qbmove`]: the qbmove wire protocol;
//! - [`sim`]: simulated plants implementing [`core::hal::Actuator`];
//! - [`log`]: the log format: typed MCAP messages, the recorder and the reader;
//! - [`cli`]: the experiment runner and the `vsa` binary's commands.

pub use vsa_cli as cli;
pub use vsa_core as core;
pub use vsa_log as log;
pub use vsa_qbmove as qbmove;
pub use vsa_sim as sim;
