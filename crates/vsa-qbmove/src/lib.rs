//! `vsa-qbmove`: the qbmove wire protocol, byte-compatible with qbrobotics' C library (qbAPI) and
//! the qbmove firmwares (fact sheet: the repository's `docs/qbmove-protocol.md` sources).
//!
//! - [`codec`] (`no_std`, no allocation): request encoding, a streaming reply decoder that
//!   resynchronizes, reply interpretation with the firmware quirks.
//! - [`units`]: wire ticks and mA to SI and back. Hardware units stay inside this crate.
//!
//! With feature `std`, the host-side driver:
//! - `transport`: the [`Transport`](transport::Transport) trait — a byte pipe that owns its
//!   time (its instant, deadlines, waiting) and its error type — the serial port behind it,
//!   and the [`Bus`](transport::Bus) (request/response with per-request deadlines on the
//!   transport's clock, explicit retries and statistics; port listing; bus scan; the USB-serial
//!   latency timer). `vsa_sim::qbmove::VirtualTransport` is the other implementation: the
//!   virtual firmware in the same process, in virtual time, which the driver's tests run on.
//! - `device`: one cube's API, SI at the surface and raw wire values alongside, commands
//!   checked against the cube's limits before they are sent; the firmware quirks.
//! - `params`, `info`: the parameter list and the GET_INFO text.
//! - `actuator`: [`vsa_core::hal::Actuator`] + `Clock` for a bus of N cubes
//!   (`QbmoveBus`): nothing moves on connect, motors off on drop, watchdog on during runs; its
//!   clock is the transport's.
//! - `error`: one error enum with structured fields, implementing `vsa_core::hal::Error`; a
//!   transport's error is mapped into it once, kept as the source.
//!
//! ```no_run
//! # #[cfg(feature = "std")]
//! # fn main() -> Result<(), vsa_qbmove::error::Error> {
//! use vsa_core::hal::{Actuator, JointCommand, JointState};
//! use vsa_qbmove::actuator::{QbmoveBus, QbmoveBusConfig};
//! use vsa_qbmove::transport::BaudRate;
//!
//! let mut cubes = QbmoveBus::open("/dev/ttyUSB0", BaudRate::B2000000, &[1, 2, 3],
//!                                 QbmoveBusConfig::default())?;
//! cubes.set_enabled(true)?; // references = measured positions, watchdog on, motors on
//! let mut states = [JointState::default(); 3];
//! cubes.read(&mut states)?;
//! let hold = states.map(|s| JointCommand::EquilibriumPreset {
//!     equilibrium_rad: s.equilibrium_rad(), preset_rad: 0.2 });
//! cubes.command(&hold)?;
//! cubes.shutdown()?; // motors off (also on drop)
//! # Ok(()) }
//! # #[cfg(not(feature = "std"))] fn main() {}
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod codec;
pub mod units;

#[cfg(feature = "std")]
pub mod actuator;
#[cfg(feature = "std")]
pub mod device;
#[cfg(feature = "std")]
pub mod error;
#[cfg(feature = "std")]
pub mod home;
#[cfg(feature = "std")]
pub mod info;
#[cfg(feature = "std")]
pub mod params;
#[cfg(feature = "std")]
pub mod transport;
