//! `vsa ilc`: anticipatory control of D3.2.2 §4, a TVLQR feedback and a
//! feed-forward learned by iterative learning control, on chains of qbmoves.
//!
//! - [`config`]: [`IlcConfig`], the TOML file and the flags; [`run()`]: the experiment on the
//!   simulated chain, logged; [`table`]: the terminal report;
//! - [`spec`]: the experiments of §4.7 as data (trajectories, stiffness profiles, weights) and
//!   the paper's measures (the error integral of Fig. 34a, the feed-forward/feedback ratio of
//!   Fig. 34b);
//! - [`learn`]: the learning loop on any `Actuator + Clock + Reset` (plans per joint: `r⁰`, the
//!   linearization, the TVLQR, the off-line gains; each trial one run of the core's loop).

pub mod bar;
pub mod config;
pub mod learn;
pub mod run;
pub mod spec;

pub use config::{IlcConfig, Resolved};
pub use run::{IlcReport, IlcRunError, run, table};
