//! `vsa throw`: the ball-throwing arm of Braun et al. §VII (issue 14 item 4): two qbmoves,
//! planned with the core's box-constrained iLQR ([`vsa_core::control::throw::arm`]) as a VSA,
//! as an SEA at each of several frozen presets and as a rigid arm; the VSA's and the best SEA's
//! plans executed open loop on the simulator through `hal::Actuator`; plans, executed states and
//! summaries logged; the stiffness and link-speed profiles drawn.
//!
//! - [`config`]: [`ThrowConfig`] (the TOML file and the flags, each field declared once) and its
//!   checked form [`Resolved`];
//! - [`run()`]: planning, execution, the log, [`ThrowReport`] and the terminal [`table`];
//! - [`plot`]: the PNG.

pub mod config;
pub mod plot;
pub mod run;

pub use config::{BandwidthKind, Resolved, ThrowConfig, ThrowVariant};
pub use run::{
    IterationReport, StartReport, ThrowProgress, ThrowReport, ThrowRunError, VariantReport, run,
    table,
};
