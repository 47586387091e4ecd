//! The **virtual qbmove**: one or more emulated qbmove cubes on one serial bus, answering as the
//! qbmove advanced firmware (`QBADV`) does, each backed by the qbmove plant of vsa-core.
//!
//! It is the reference device qbmove clients are tested against, so it is faithful on the wire
//! (the fact sheet `qbmove-protocol.md`, and the ADV sources it cites) and honest in time
//! (replies leave after a latency and are paced at the baud rate).
//!
//! # Layers
//! - [`plant`]: the physics of one cube: a [`JointPlant`](vsa_core::model::joint::JointPlant) with
//!   the spring of D3.2.2 eq. (87) ([`plant::CubeSpring`]), both motors as critically damped
//!   servos, the link (default the damping link: `I = 0.00326` kg m², `b = 0.01`), 4096-count
//!   encoders with ±1 count noise, a motor-current model, and an optional impact on the link
//!   timed from each activation of the motors (armed `at_secs` after every off → on, once per
//!   activation; never before the first one).
//! - [`firmware`]: a **pure, deterministic** emulation of the firmware, with no I/O and no wall
//!   clock: [`firmware::VirtualCube`] (one ID) and [`firmware::VirtualBus`] (several cubes on one
//!   bus) take host bytes with the simulated time they arrive at and return the reply bytes with
//!   the simulated time each reply is due.
//! - [`faults`]: fault injection on the replies (drop, corrupt one byte, delay, disconnect), each
//!   with a rate and a seed, and the parser of the `--faults` string.
//! - [`server`]: the pseudo-terminal server: [`server::serve`] opens a pty pair, prints nothing,
//!   returns a [`server::VirtualBusServer`] whose [`path`](server::VirtualBusServer::path) is the
//!   device a client opens; a thread advances the plants in real time and writes the replies.
//! - [`virtual_transport`]: the same bus in the client's process, in **virtual time**:
//!   [`VirtualTransport`] implements vsa-qbmove's `Transport`, so its driver (`Bus`, `QbmoveBus`)
//!   talks to the firmware emulation directly — no pty, no thread, no wall clock; time moves only
//!   when the driver waits, deterministically. The driver's own tests run on it.
//!
//! # Example
//! ```no_run
//! use vsa_sim::qbmove::server::{ServeConfig, serve};
//! let ids = ServeConfig::parse_ids("1,2,3").expect("valid IDs");
//! let server = serve(ServeConfig::with_ids(&ids)).expect("pty");
//! println!("virtual qbmove bus on {}", server.path());
//! // ... a client opens server.path() at 2 Mbaud ...
//! let counters = server.stop().expect("clean stop");
//! println!("{} requests, {} replies", counters.requests, counters.replies_sent);
//! ```

pub mod chain;
pub mod faults;
pub mod firmware;
pub mod plant;
#[cfg(unix)]
pub mod server;
pub mod virtual_transport;

pub use faults::{CorruptScope, Disconnect, Fate, FaultConfig, FaultInjector, FaultParseError};
pub use firmware::{
    AppliedImpact, CubeConfig, DueReply, Memory, ReplyFormat, VirtualBus, VirtualBusConfig,
    VirtualBusConfigError, VirtualCube,
};
pub use plant::{ArmedImpact, CubePlant, CubePlantConfig, CubeSpring};
#[cfg(unix)]
pub use server::{Counters, CubeSnapshot, ServeConfig, ServeError, VirtualBusServer, serve};
pub use virtual_transport::{
    DisconnectCause, HostWrite, ReplyHook, TransportCounters, VirtualInstant, VirtualTransport,
    VirtualTransportError,
};

/// A tiny deterministic RNG (splitmix64, Steele et al. 2014): the encoder noise and the fault
/// injection draw from it, so a seed reproduces a run bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub const fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in `0..n` (`n > 0`; the modulo bias is below 2⁻⁵⁰ for the small `n` used here).
    pub fn below(&mut self, n: u64) -> u64 {
        if n == 0 { 0 } else { self.next_u64() % n }
    }

    /// `true` with probability `p` (clamped to `[0, 1]`).
    pub fn chance(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Reference values of splitmix64 seeded with 0 (Vigna's splitmix64.c).
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(r.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        assert_eq!(r.next_u64(), 0x06C4_5D18_8009_454F);
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        for _ in 0..100 {
            let x = a.next_f64();
            assert!((0.0..1.0).contains(&x));
            assert_eq!(x, b.next_f64());
        }
    }
}
