//! The papers' experiments, one folder each: its configuration (`config`), how it runs
//! (`run`), the log's topics (`topics`) and what it reports (`summary`). Each runs on any
//! device of the factory ([`crate::device`]) through the core's tick loop, takes the caller's
//! stop flag and progress sink, and returns typed results; the `vsa` binary only parses flags
//! and prints.

pub mod any;
pub mod catalog;
pub mod damp;
pub mod energy;
pub mod ilc;
pub mod kick;
pub mod throw;
