//! The `vsa` experiment runner's library: the runner ([`runner`], a thin layer over the core's
//! tick loop [`vsa_core::run`]) and the experiments ([`damp`]); logs are written with
//! [`vsa_log`]. The binary `vsa` is a thin layer of argument parsing over these; vsa-py and the
//! hardware commands ([`hw`], whose `read` runs the core loop read-only) reuse them, so there is
//! one loop.
pub mod damp;
pub mod hw;
pub mod interrupt;
pub mod runner;

/// `vsa`'s version with the git revision it was built from, e.g. `0.1.0 (3f2a9c1d7e0b)`.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("VSA_GIT_REV"), ")");
