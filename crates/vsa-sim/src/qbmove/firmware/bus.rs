//! The bus: several [`VirtualCube`]s on one wire, with its timing. Every cube sees every host
//! byte; replies leave a latency after the byte that completed their request, paced at the baud
//! rate and queued one after the other on the half-duplex wire.

use super::cube::{AppliedImpact, CYCLE_NS, CubeConfig, VirtualCube};
use super::receiver::FrameCounter;
use super::{Emitted, ReplyFormat};
use crate::qbmove::chain::{ChainConfig, ChainPlant};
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
    /// Run the cubes as one arm ([`ChainPlant`]): one link per cube, in the order of
    /// [`Self::cubes`] (base first), each cube answering for its own joint. `None` (the
    /// default): independent cubes, each on its own plant. In a chain a cube's link, friction
    /// and servo come from the chain; its own plant configuration gives its impact (armed by
    /// its activations) and encoder noise.
    pub chain: Option<ChainConfig>,
}

impl VirtualBusConfig {
    /// Cubes with these IDs and the defaults.
    pub fn with_ids(ids: &[u8]) -> Self {
        Self {
            cubes: ids.iter().map(|&id| CubeConfig::new(id)).collect(),
            baud_rate: 2_000_000,
            latency_ns: 100_000,
            chain: None,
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
    /// A chain whose links are not the bus's cubes (one link per cube).
    #[error(
        "the chain has {links} links for {cubes} cubes on the bus: give one link per cube, base first"
    )]
    ChainCubes {
        /// Links in the chain.
        links: usize,
        /// Cubes on the bus.
        cubes: usize,
    },
    /// The chain's parameters out of range.
    #[error("chain: {0}")]
    Chain(ConfigError),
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
    chain: Option<ChainPlant>,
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
        let chain = match &config.chain {
            None => None,
            Some(c) if c.links.len() != cubes.len() => {
                return Err(VirtualBusConfigError::ChainCubes {
                    links: c.links.len(),
                    cubes: cubes.len(),
                });
            }
            Some(c) => {
                let limit = cubes
                    .first()
                    .map_or(1500.0, |cube| f64::from(cube.memory().current_limit));
                let mut plant =
                    ChainPlant::new(c.clone(), limit).map_err(VirtualBusConfigError::Chain)?;
                for (j, (cube, cfg)) in cubes.iter_mut().zip(&config.cubes).enumerate() {
                    cube.joint = Some(j);
                    plant.set_impact(j, cfg.plant.impact);
                }
                Some(plant)
            }
        };
        Ok(Self {
            cubes,
            chain,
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

    /// The chain, when the bus runs its cubes as one arm ([`VirtualBusConfig::chain`]).
    pub fn chain(&self) -> Option<&ChainPlant> {
        self.chain.as_ref()
    }

    /// Run the firmware cycles and the plants up to `t_ns` (never backwards). In a chain the arm
    /// is integrated once per cycle, then each cube reads and commands its joint.
    pub fn advance_to(&mut self, t_ns: u64) {
        while self.next_cycle_ns <= t_ns {
            let t = self.next_cycle_ns;
            if let Some(ch) = self.chain.as_mut()
                && let Some((j, hit)) = ch.advance_to(t as f64 * 1e-9)
                && let Some(cube) = self.cubes.get_mut(j)
            {
                cube.record_impact(AppliedImpact {
                    id: cube.id(),
                    activation: hit.activation,
                    at_secs: hit.impact.at_secs,
                    since_activation_secs: hit.impact.at_secs - hit.activated_at_secs,
                    impact: hit.impact,
                });
            }
            for c in &mut self.cubes {
                c.cycle(t, self.chain.as_mut());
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

    mod chain {
        use crate::qbmove::chain::{ChainConfig, Orientation};
        use crate::qbmove::firmware::test_util::*;
        use vsa_core::disturbance::DisturbanceKind;

        fn chain_bus(ids: &[u8], orientation: Orientation) -> VirtualBus {
            let mut cfg = VirtualBusConfig::with_ids(ids);
            for c in &mut cfg.cubes {
                c.plant.encoder_noise_counts = 0;
            }
            let mut chain = ChainConfig::qbmove_chain(ids.len(), orientation);
            chain.damping_nm_s_per_rad = 0.2;
            cfg.chain = Some(chain);
            VirtualBus::new(&cfg).expect("valid")
        }

        /// The shaft reading (rad) of cube `id` over the wire.
        fn shaft(b: &mut VirtualBus, t: u64, id: u8) -> f64 {
            // Wire ticks are internal ticks (65536 per turn) shifted right by the resolution.
            let res = b.cube(id).expect("cube").memory().res[2];
            let per_tick = core::f64::consts::TAU / 65536.0 * f64::from(1u32 << res);
            f64::from(measurements(b, t, id)[2]) * per_tick
        }

        #[test]
        fn each_cube_answers_for_its_joint_of_a_vertical_chain() {
            let mut b = chain_bus(&[1, 2, 3], Orientation::Vertical);
            for id in 1..=3 {
                ask(
                    &mut b,
                    MS + u64::from(id) * 100_000,
                    &req(Request::Activate(true), id),
                );
                // Stiff: the factory maximum preset (stiffness 32767 = max), at r = 0.
                ask(
                    &mut b,
                    2 * MS + u64::from(id) * 100_000,
                    &req(
                        Request::SetPosStiff {
                            position: 0,
                            stiffness: 32767,
                        },
                        id,
                    ),
                );
            }
            let t = 8000 * MS;
            let q: Vec<f64> = (1..=3)
                .map(|id| shaft(&mut b, t + u64::from(id) * MS, id))
                .collect();
            let chain = b.chain().expect("a chain");
            // Gravity pulls every link down (q < 0), the base joint carries the most.
            assert!(q[0] < q[1] && q[1] < q[2] && q[2] < 0.0, "{q:?}");
            for (j, qj) in q.iter().enumerate() {
                // The wire reads the chain's joint, to the encoder's count (1.5 mrad).
                assert!(
                    (qj - chain.shaft_rad(j)).abs() < 3e-3,
                    "joint {j}: {qj} vs {}",
                    chain.shaft_rad(j)
                );
            }
            // Every cube's own plant stands still: the chain is the physics.
            assert_eq!(b.cube(2).expect("cube").plant().shaft_rad(), 0.0);
            assert_eq!(b.cube(2).expect("cube").joint(), Some(1));
        }

        #[test]
        fn a_hit_on_the_tip_cube_moves_the_base_cube_through_the_links() {
            let mut cfg = VirtualBusConfig::with_ids(&[1, 2]);
            cfg.cubes[1].plant.impact = Impact {
                at_secs: 0.2,
                joint: 0,
                kind: DisturbanceKind::Impulse { impulse_nms: 0.05 },
            };
            cfg.chain = Some(ChainConfig::qbmove_chain(2, Orientation::Horizontal));
            let mut b = VirtualBus::new(&cfg).expect("valid");
            ask(&mut b, MS, &req(Request::Activate(true), 1));
            ask(&mut b, MS + 200_000, &req(Request::Activate(true), 2));
            let before = b.chain().expect("chain").shaft_rad(0);
            b.advance_to(400 * MS);
            let hits = b.applied_impacts();
            assert_eq!(hits.len(), 1, "{hits:?}");
            assert_eq!(hits[0].id, 2);
            assert!(
                (hits[0].since_activation_secs - 0.2).abs() < 1e-9,
                "{hits:?}"
            );
            let after = b.chain().expect("chain").shaft_rad(0);
            assert!(
                (after - before).abs() > 1e-3,
                "the base joint moved: {before} → {after}"
            );
        }

        #[test]
        fn a_chain_that_does_not_match_the_cubes_is_refused() {
            let mut cfg = VirtualBusConfig::with_ids(&[1, 2]);
            cfg.chain = Some(ChainConfig::qbmove_chain(3, Orientation::Vertical));
            let e = VirtualBus::new(&cfg).expect_err("3 links, 2 cubes");
            assert_eq!(e, VirtualBusConfigError::ChainCubes { links: 3, cubes: 2 });
            assert!(e.to_string().contains("3 links for 2 cubes"), "{e}");
            let mut cfg = VirtualBusConfig::with_ids(&[1]);
            let mut chain = ChainConfig::qbmove_chain(1, Orientation::Vertical);
            chain.coulomb_nm = -1.0;
            cfg.chain = Some(chain);
            assert!(matches!(
                VirtualBus::new(&cfg),
                Err(VirtualBusConfigError::Chain(_))
            ));
        }
    }
}
