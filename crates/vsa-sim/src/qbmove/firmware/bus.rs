//! The bus: several [`VirtualCube`]s on one wire, with its timing. Every cube sees every host
//! byte; replies leave a latency after the byte that completed their request, paced at the baud
//! rate and queued one after the other on the half-duplex wire.

use super::cube::{AppliedImpact, CYCLE_NS, CubeConfig, VirtualCube};
use super::receiver::FrameCounter;
use super::{Emitted, ReplyFormat};
use thiserror::Error;
use vsa_core::ConfigError;

/// The bus: its cubes, its speed, the firmware's reply latency.
#[derive(Clone, Debug, PartialEq)]
pub struct VirtualBusConfig {
    /// The cubes (distinct IDs, none 0).
    pub cubes: Vec<CubeConfig>,
    /// Baud rate the bytes are paced at (10 bits per byte). Default 2 000 000.
    pub baud_rate: u32,
    /// Time from the last byte of a request to the first byte of its reply (ns). Default
    /// 100 µs.
    pub latency_ns: u64,
}

impl VirtualBusConfig {
    /// Cubes with these IDs and the defaults.
    pub fn with_ids(ids: &[u8]) -> Self {
        Self {
            cubes: ids.iter().map(|&id| CubeConfig::new(id)).collect(),
            baud_rate: 2_000_000,
            latency_ns: 100_000,
        }
    }
}

impl Default for VirtualBusConfig {
    fn default() -> Self {
        Self::with_ids(&[1])
    }
}

/// Why a bus cannot be built.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum VirtualBusConfigError {
    /// No cubes.
    #[error("the bus needs at least one cube")]
    NoCubes,
    /// ID 0 is the broadcast address.
    #[error("cube ID 0 is the broadcast address: use 1 … 255")]
    BroadcastId,
    /// Two cubes with one ID.
    #[error("cube ID {id} is given twice")]
    DuplicateId {
        /// The ID.
        id: u8,
    },
    /// A plant or bus parameter out of range.
    #[error("cube {id}: {source}")]
    Plant {
        /// The cube.
        id: u8,
        /// What is wrong.
        source: ConfigError,
    },
    /// The baud rate is 0.
    #[error("baud_rate = 0 is out of range: must be > 0")]
    BaudRate,
}

/// Bytes a cube puts on the wire, with the simulated time they are due (the bus's answer to
/// host bytes, [`VirtualBus::receive`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DueReply {
    /// The (listening) ID of the cube that answered.
    pub cube_id: u8,
    /// When the first byte starts on the wire (simulated ns).
    pub due_ns: u64,
    /// The bytes.
    pub bytes: Vec<u8>,
    /// Their framing.
    pub format: ReplyFormat,
}

impl DueReply {
    /// When the last byte has left, at `byte_ns` per byte.
    pub fn end_ns(&self, byte_ns: u64) -> u64 {
        self.due_ns + self.bytes.len() as u64 * byte_ns
    }
}

/// Several [`VirtualCube`]s on one bus, with the wire's timing. See the [module docs](super).
#[derive(Clone, Debug)]
pub struct VirtualBus {
    cubes: Vec<VirtualCube>,
    now_ns: u64,
    next_cycle_ns: u64,
    byte_ns: u64,
    latency_ns: u64,
    rx_free_ns: u64,
    tx_free_ns: u64,
    frames: FrameCounter,
    requests: u64,
    collisions: u64,
    on_wire: std::collections::VecDeque<(u64, u64)>,
    scratch: Vec<Emitted>,
}

impl VirtualBus {
    /// A bus at time 0 with its cubes powered on.
    pub fn new(config: &VirtualBusConfig) -> Result<Self, VirtualBusConfigError> {
        if config.cubes.is_empty() {
            return Err(VirtualBusConfigError::NoCubes);
        }
        if config.baud_rate == 0 {
            return Err(VirtualBusConfigError::BaudRate);
        }
        let mut cubes = Vec::with_capacity(config.cubes.len());
        for (k, c) in config.cubes.iter().enumerate() {
            if c.id == 0 {
                return Err(VirtualBusConfigError::BroadcastId);
            }
            if config.cubes[..k].iter().any(|o| o.id == c.id) {
                return Err(VirtualBusConfigError::DuplicateId { id: c.id });
            }
            cubes.push(
                VirtualCube::new(c)
                    .map_err(|source| VirtualBusConfigError::Plant { id: c.id, source })?,
            );
        }
        Ok(Self {
            cubes,
            now_ns: 0,
            next_cycle_ns: 0,
            byte_ns: (10_000_000_000u64).div_ceil(u64::from(config.baud_rate)),
            latency_ns: config.latency_ns,
            rx_free_ns: 0,
            tx_free_ns: 0,
            frames: FrameCounter::new(),
            requests: 0,
            collisions: 0,
            on_wire: std::collections::VecDeque::new(),
            scratch: Vec::new(),
        })
    }

    /// Simulated time (ns).
    pub fn now_ns(&self) -> u64 {
        self.now_ns
    }

    /// Wire time of one byte (10 bits at the baud rate, ns).
    pub fn byte_ns(&self) -> u64 {
        self.byte_ns
    }

    /// The firmware's reply latency (ns).
    pub fn latency_ns(&self) -> u64 {
        self.latency_ns
    }

    /// The cubes.
    pub fn cubes(&self) -> &[VirtualCube] {
        &self.cubes
    }

    /// The cube listening on `id`.
    pub fn cube(&self, id: u8) -> Option<&VirtualCube> {
        self.cubes.iter().find(|c| c.id() == id)
    }

    /// Complete frames seen on the bus (any ID, any checksum).
    pub fn requests_seen(&self) -> u64 {
        self.requests
    }

    /// Host bytes that arrived while a cube was transmitting. On the real half-duplex RS-485
    /// bus both would be garbled; the virtual bus only counts them (a client that does not wait
    /// for each reply before sending works here and fails on hardware).
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    /// The impacts the cubes' plants have applied so far, all cubes, in the order they hit
    /// (by [`AppliedImpact::at_secs`]; ties in the order of the cubes).
    pub fn applied_impacts(&self) -> Vec<AppliedImpact> {
        let mut all: Vec<AppliedImpact> = self
            .cubes
            .iter()
            .flat_map(|c| c.applied_impacts().iter().copied())
            .collect();
        all.sort_by(|a, b| a.at_secs.total_cmp(&b.at_secs));
        all
    }

    /// Run the firmware cycles and the plants up to `t_ns` (never backwards).
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.next_cycle_ns <= t_ns {
            let t = self.next_cycle_ns;
            for c in &mut self.cubes {
                c.cycle(t);
            }
            self.next_cycle_ns += CYCLE_NS;
        }
        self.now_ns = self.now_ns.max(t_ns);
    }

    /// Host bytes that have arrived by `t_ns` (a chunk as read from a port). They are taken to
    /// have come back to back, the last one completing at `t_ns`, the one before a byte time
    /// earlier, and so on, but never sooner than a byte time after the previous byte on the
    /// wire, nor before a reply that had ended by `t_ns` (the host may have waited for it), nor
    /// before [`now_ns`](Self::now_ns). Every cube sees every byte; returns the replies, each
    /// due `latency` after the byte that completed its request, queued one after the other on
    /// the (half-duplex) wire. Bytes that arrive while a reply is still on the wire are
    /// [`collisions`](Self::collisions).
    pub fn receive(&mut self, t_ns: u64, bytes: &[u8]) -> Vec<DueReply> {
        let mut replies = Vec::new();
        let n = bytes.len() as u64;
        // The end of the last reply that was over when these bytes were read.
        let mut ended = None;
        while let Some(&(_, end)) = self.on_wire.front() {
            if end > t_ns {
                break;
            }
            ended = Some(end);
            self.on_wire.pop_front();
        }
        for (k, &b) in bytes.iter().enumerate() {
            let back_to_back = t_ns.saturating_sub((n - 1 - k as u64) * self.byte_ns);
            let after_reply = ended.map_or(0, |e| e + self.byte_ns * (k as u64 + 1));
            let tk = back_to_back
                .max(self.rx_free_ns + self.byte_ns)
                .max(after_reply)
                .max(self.now_ns);
            self.rx_free_ns = tk;
            self.advance_to(tk);
            // A byte completing while a reply is on the wire collided with it.
            if self.on_wire.iter().any(|&(s, e)| s < tk && tk <= e) {
                self.collisions += 1;
            }
            if self.frames.push(b) {
                self.requests += 1;
            }
            for cube in &mut self.cubes {
                cube.on_byte(b, tk, &mut self.scratch);
                let cube_id = cube.id();
                for (bytes, format) in self.scratch.drain(..) {
                    let due_ns = (tk + self.latency_ns).max(self.tx_free_ns);
                    self.tx_free_ns = due_ns + bytes.len() as u64 * self.byte_ns;
                    self.on_wire.push_back((due_ns, self.tx_free_ns));
                    replies.push(DueReply {
                        cube_id,
                        due_ns,
                        bytes,
                        format,
                    });
                }
            }
        }
        replies
    }
}

#[cfg(test)]
mod tests {
    use crate::qbmove::firmware::test_util::*;

    #[test]
    fn ping_is_answered_with_the_fact_sheet_bytes_after_the_latency() {
        let mut b = bus(&[1]);
        let replies = b.receive(5 * MS, &req(Request::Ping, 1));
        assert_eq!(replies.len(), 1);
        assert_eq!(replies[0].bytes, [0x3A, 0x3A, 0x01, 0x02, 0x00, 0x00]);
        // The request's last byte arrived at 5 ms; + 100 µs latency.
        assert_eq!(replies[0].due_ns, 5 * MS + 100_000);
        assert_eq!(replies[0].end_ns(b.byte_ns()), replies[0].due_ns + 30_000);
    }

    #[test]
    fn bad_bus_configs_are_refused() {
        assert_eq!(
            VirtualBus::new(&VirtualBusConfig::with_ids(&[])).err(),
            Some(VirtualBusConfigError::NoCubes)
        );
        assert_eq!(
            VirtualBus::new(&VirtualBusConfig::with_ids(&[0])).err(),
            Some(VirtualBusConfigError::BroadcastId)
        );
        assert_eq!(
            VirtualBus::new(&VirtualBusConfig::with_ids(&[1, 2, 1])).err(),
            Some(VirtualBusConfigError::DuplicateId { id: 1 })
        );
        let mut cfg = VirtualBusConfig::with_ids(&[3]);
        cfg.cubes[0].plant.inertia_kg_m2 = -1.0;
        let e = VirtualBus::new(&cfg).expect_err("refused");
        assert!(e.to_string().contains("cube 3: inertia_kg_m2"), "{e}");
    }
}
