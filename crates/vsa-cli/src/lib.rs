//! The `vsa` experiment runner as a library: the experiments ([`experiments`], one folder
//! each), their shared configuration ([`config`]), the device factory ([`device`]: simulator,
//! in-process virtual qbmove bus, serial cubes), the safety envelope of hardware runs
//! ([`safety`]), the runner ([`runner`], a thin layer over the core's tick loop
//! [`vsa_core::run`]) and the qbmove bus commands ([`hw`]). Logs are written with [`vsa_log`].
//!
//! The library has no command-line dependencies: built with `--no-default-features` it pulls
//! in neither clap nor indicatif nor ctrlc, installs no signal handler and never exits the
//! process. A run takes the caller's stop flag (an `AtomicBool`) and progress sink
//! ([`progress::Progress`]) and returns typed errors. With the default `cli` feature the
//! configuration structs also derive `clap::Args`, and the `vsa` binary is a thin layer of
//! argument parsing and printing over this library.

pub mod config;
pub mod device;
pub mod experiments;
pub mod hw;
pub mod play;
mod plot;
pub mod progress;
pub mod realtime;
pub mod report;
pub mod runner;
pub mod safety;
pub mod sweep;

pub use experiments::{damp, kick};

/// `vsa`'s version with the git revision it was built from, e.g. `0.1.0 (3f2a9c1d7e0b)`.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (", env!("VSA_GIT_REV"), ")");
