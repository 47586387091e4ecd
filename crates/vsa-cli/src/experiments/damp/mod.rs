//! `vsa damp`: the oscillation-damping experiment of D3.2.2 §2.4.1, on the simulator, a virtual
//! qbmove bus or real cubes.
//!
//! A link at rest is hit at `impact.at_secs`; each law then tries to bring it back into the
//! settling band. The laws:
//! - `kmin`, `kmax`: constant minimum / maximum stiffness (the paper's first two simulations);
//! - `switching`: the bang-bang damping law, eq. (23);
//! - `anticipated`: eq. (23) on the state predicted `τ_a` ahead, for slow stiffness actuation
//!   (§2.4.2; see [`vsa_core::control::damping`]);
//! - `pid`: PID on the motor equilibrium at constant mid-range stiffness
//!   ([`vsa_core::control::pid`]).
//!
//! - [`config`]: [`DampConfig`] (the TOML file and the flags, each field declared once) and its
//!   checked, derived form [`Resolved`];
//! - [`run()`]: each law on a fresh device from [`crate::device::open`], one log;
//! - [`topics`]: the log's topics and the observer that writes them;
//! - [`summary`]: the per-law [`LawSummary`], the [`DampReport`] and the terminal [`table`].
//!
//! Where the settling time counts from: the impact the device applied (the simulator's, or the
//! virtual bus's, which hits the cube `impact.at_secs` after its motors are switched on); on
//! real cubes, which cannot report a hit given by hand, the first sample outside the band.

pub mod config;
pub mod run;
pub mod summary;
pub mod topics;

pub use config::{AnticipatedConfig, DampConfig, Law, LawChoice, PidConfig, Resolved};
pub use run::{DampController, DampError, DampSim, run, run_with_notes};
pub use summary::{DampReport, DisturbanceSource, LawSummary, LoopStats, Status, table};
pub use topics::{LOG_TOPIC, LawTopics, SUMMARY_TOPIC, law_topics};
