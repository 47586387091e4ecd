//! `vsa kick`: the VSA Kick paper's experiments (Garabini et al., ICRA 2012,
//! `../shared/papers/001_0df8f91e9c2269cc.txt`): plan the fastest link speed at `q(T) = 0` at a
//! fixed terminal time with the core's planners ([`vsa_core::control::kick`]), play the plan
//! back on the simulated kick joint through `hal::Actuator`, and log plan, executed states,
//! switches and summary.
//!
//! - [`config`]: [`KickConfig`] (the TOML file and the flags, each field declared once) and its
//!   checked form [`Resolved`]; the playback's [`Grid`];
//! - [`plan`]: each model's plan in one shape ([`KickPlan`]: inputs and predicted link state at
//!   any time, switches with their levels);
//! - [`run()`]: the playback (commands at the control rate, sampled at the middle of each hold;
//!   see [`run`](mod@run)) and the log, [`KickReport`] and the terminal [`table`];
//! - [`sweep`]: `vsa kick sweep`, the data of Figs. 2-6 (final speed over `T` and `ω`, SEA vs
//!   VSA) as CSV, and [`plot`]: its PNG.
//!
//! The models: `sea-position`, `sea-speed`, `sea-accel` (Table I, one switch), `sea-constrained`
//! (§III-B), `vsa` (Table II: the best policy found with `θ` and `k` free, or Theorem 1 with
//! `--one-switch`), `hammer` (the free-time law in closed loop).

pub mod config;
pub mod plan;
pub mod plot;
pub mod run;
pub mod sweep;

pub use config::{Grid, KickConfig, KickModel, Resolved};
pub use plan::{KickPlan, PlanError, PlanPoint, PlannedSwitch, Schedule};
pub use run::{
    KickController, KickReport, KickRunError, KickTopics, Simulated, run, run_plan, table,
};
