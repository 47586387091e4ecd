//! `vsa-qbmove`: the qbmove wire protocol, byte-compatible with qbrobotics' C library (qbAPI) and
//! the qbmove firmwares (fact sheet: the repository's `docs/qbmove-protocol.md` sources).
//!
//! - [`codec`] (`no_std`, no allocation): request encoding, a streaming reply decoder that
//!   resynchronizes, reply interpretation with the firmware quirks.
//! - [`units`]: wire ticks and mA to SI and back. Hardware units stay inside this crate.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod codec;
pub mod units;
