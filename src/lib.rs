//! `vsa`: control of variable-stiffness actuators, from the papers to the robot.
//!
//! This umbrella crate re-exports the workspace's crates so that cross-crate tests, benchmarks
//! and users can depend on one name:
//! - [`base`]: vsa-core, the `#![no_std]` base: models, integrators, control laws and the
//!   hardware traits (named `base`, not `core`, so that it does not shadow the language's
//!   `core` crate in `use` paths);
//! - [`qbmove`]: the qbmove wire protocol;
//! - [`sim`]: simulated plants implementing [`base::hal::Actuator`];
//! - [`log`]: the log format: typed MCAP messages, the recorder and the reader;
//! - [`cli`]: the experiment runner and the `vsa` binary's commands.

pub use vsa_cli as cli;
pub use vsa_core as base;
pub use vsa_log as log;
pub use vsa_qbmove as qbmove;
pub use vsa_sim as sim;
