//! `vsa-sim`: simulated VSA plants that implement [`vsa_core::hal::Actuator`],
//! [`vsa_core::hal::Clock`] and [`vsa_core::hal::Reset`], so the experiment runner drives them
//! exactly as it drives real cubes.
//!
//! [`Sim`] wraps the core's plant-backed device ([`vsa_core::device::PlantDevice`]: the one plant
//! type, a stepped clock, one impact, limits, reset) with what only a host needs:
//! - **Encoder quantization** (optional): positions are reported on a grid of
//!   `counts_per_turn`; the velocity is then the backward difference of quantized shaft positions
//!   between reads, as a real cube (which measures no velocity) would give it.
//!   [`Sim::with_encoder_noise`] adds the virtual qbmove's sensor noise to each reading of each
//!   encoder (shaft and both motors): `−N … N` counts, the sum of two uniform draws (¼, ½, ¼
//!   for `N = 1`), from a seeded [`qbmove::SplitMix64`], as `vsa_sim::qbmove`'s cubes draw it,
//!   so the simulator can be the same sensor as the virtual bus.
//! - [`Sim::joint`] / [`Sim::arm`]: the 1-DoF joint and the N-link arm
//!   ([`vsa_core::model::joint::JointPlant`], [`vsa_core::model::arm::ArmPlant`]).
//! - [`qbmove`]: the virtual qbmove (firmware emulation, pty server), and the chains of cubes
//!   (`qbmove::chain`), also as in-process plants for the ILC experiments.
//! - [`batch`]: many damping runs of D3.2.2 §2.4.1 (one per impulse) advanced in lock-step over
//!   arrays, chunks on rayon's pool, each equal bit for bit to `vsa damp`'s run of its impulse
//!   (for `vsa.simulate_damping_batch`).
//! - [`bar`]: a bar on the table the arm's tip can hit (D3.2.2 Experiment 3).
//! - [`energy`]: torque-driven SEA and PEA plants tracking a periodic trajectory, with the motor
//!   effort measured (D3.2.2 §3).
//!
//! Properties of the core device: deterministic stepped clock (time moves only in
//! [`Clock::wait_until_ns`], which integrates the plant up to the deadline; nothing reads the wall
//! clock); commands outside [`JointLimits`] are refused with [`ErrorKind::Limit`](vsa_core::hal::ErrorKind::Limit) and change
//! nothing; while disabled the actuators hold where they are.

use vsa_core::device::{DeviceConfig, PlantDevice};
use vsa_core::disturbance::Impact;
use vsa_core::hal::{Actuator, Clock, Interval, JointCommand, JointLimits, JointState, Reset};
use vsa_core::model::arm::ArmPlant;
use vsa_core::model::joint::JointPlant;
use vsa_core::model::spring::Spring;

pub use vsa_core::device::{Plant, QBMOVE_MOTOR_LIMIT_RAD, SimError};

pub mod bar;
pub mod batch;
pub mod energy;
pub mod qbmove;

/// How the simulator integrates and measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig {
    /// Largest integration step (s); checked against the RK4 stability bound.
    pub dt_secs: f64,
    /// Encoder resolution (counts per turn) for reported positions; `None` for exact values.
    pub counts_per_turn: Option<u32>,
    /// Largest deflection the stability check assumes (rad): a qbmove spring stiffens with
    /// deflection, so the fastest natural frequency depends on it.
    pub max_deflection_rad: f64,
    /// Motor angle range (rad), for both motors and the equilibrium.
    pub motor_range_rad: Interval,
}

impl Default for SimConfig {
    fn default() -> Self {
        let d = DeviceConfig::default();
        Self {
            dt_secs: d.dt_secs,
            counts_per_turn: None,
            max_deflection_rad: d.max_deflection_rad,
            motor_range_rad: d.motor_range_rad,
        }
    }
}

impl SimConfig {
    /// The part the core device takes.
    pub fn device(&self) -> DeviceConfig {
        DeviceConfig {
            dt_secs: self.dt_secs,
            max_deflection_rad: self.max_deflection_rad,
            motor_range_rad: self.motor_range_rad,
        }
    }
}

/// A simulated plant of `N` joints behind [`Actuator`] + [`Clock`] + [`Reset`]. See the
/// [crate docs](crate).
#[derive(Clone, Debug)]
pub struct Sim<P, const N: usize = 1> {
    device: PlantDevice<P, N>,
    counts_per_turn: Option<u32>,
    last_read: [Option<(u64, f64)>; N],
    noise: EncoderNoise,
}

/// The encoder noise of a quantized [`Sim`] ([`Sim::with_encoder_noise`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct EncoderNoise {
    counts: u8,
    seed: u64,
    rng: qbmove::SplitMix64,
}

impl EncoderNoise {
    const NONE: Self = Self {
        counts: 0,
        seed: 0,
        rng: qbmove::SplitMix64::new(0),
    };

    /// One offset in counts: `−N … N`, the sum of two uniform draws in `0..=N`, minus `N`.
    fn draw(&mut self) -> f64 {
        let n = u64::from(self.counts);
        if n == 0 {
            return 0.0;
        }
        (self.rng.below(n + 1) + self.rng.below(n + 1)) as f64 - n as f64
    }
}

impl<S: Spring + Clone> Sim<JointPlant<S>, 1> {
    /// A simulated 1-DoF joint.
    pub fn joint(
        plant: JointPlant<S>,
        config: SimConfig,
        impact: Impact,
    ) -> Result<Self, SimError> {
        Self::new(plant, config, impact)
    }
}

impl<const N: usize, S: Spring + Clone> Sim<ArmPlant<N, S>, N> {
    /// A simulated N-link arm.
    pub fn arm(plant: ArmPlant<N, S>, config: SimConfig, impact: Impact) -> Result<Self, SimError> {
        Self::new(plant, config, impact)
    }
}

impl<P: Plant<N> + Clone, const N: usize> Sim<P, N> {
    /// A simulator over any [`Plant`]; checks the step against the RK4 stability bound, the
    /// encoder resolution and the impact's fields.
    pub fn new(plant: P, config: SimConfig, impact: Impact) -> Result<Self, SimError> {
        let device = PlantDevice::new(plant, config.device(), impact)?;
        if let Some(c) = config.counts_per_turn {
            vsa_core::error::positive("counts_per_turn", f64::from(c))?;
        }
        Ok(Self {
            device,
            counts_per_turn: config.counts_per_turn,
            last_read: [None; N],
            noise: EncoderNoise::NONE,
        })
    }

    /// The same simulator with `counts` counts of encoder noise on every reading of every
    /// encoder, drawn from a generator seeded with `seed` (see the [crate docs](crate)); 0
    /// counts is none. Needs a quantized encoder ([`SimConfig::counts_per_turn`]) and
    /// `counts ≤ 8` (the virtual qbmove's range).
    pub fn with_encoder_noise(mut self, counts: u8, seed: u64) -> Result<Self, SimError> {
        if counts > 8 {
            return Err(SimError::Config(vsa_core::ConfigError::new(
                "encoder_noise_counts",
                f64::from(counts),
                vsa_core::error::Allowed::Range { min: 0.0, max: 8.0 },
            )));
        }
        if counts > 0 && self.counts_per_turn.is_none() {
            return Err(SimError::Config(vsa_core::ConfigError::new(
                "encoder_noise_counts",
                f64::from(counts),
                vsa_core::error::Allowed::AtMost {
                    max: 0.0,
                    reason: "without a quantized encoder (counts_per_turn), which the noise \
                             is counted in",
                },
            )));
        }
        self.noise = EncoderNoise {
            counts,
            seed,
            rng: qbmove::SplitMix64::new(seed),
        };
        Ok(self)
    }
}

impl<P: Plant<N>, const N: usize> Sim<P, N> {
    /// The plant (for inspection: energy, exact state).
    pub fn plant(&self) -> &P {
        self.device.plant()
    }

    /// The configured impact.
    pub fn impact(&self) -> &Impact {
        self.device.impact()
    }

    /// Whether the motors are on.
    pub fn is_enabled(&self) -> bool {
        self.device.is_enabled()
    }

    /// The core device this simulator wraps.
    pub fn device(&self) -> &PlantDevice<P, N> {
        &self.device
    }

    /// `x` on the encoder's grid, plus its noise.
    fn quantize(&mut self, x: f64) -> f64 {
        match self.counts_per_turn {
            None => x,
            Some(c) => {
                let res = core::f64::consts::TAU / f64::from(c);
                (libm::round(x / res) + self.noise.draw()) * res
            }
        }
    }
}

impl<P: Plant<N>, const N: usize> Actuator for Sim<P, N> {
    type Error = SimError;

    fn joints(&self) -> usize {
        N
    }

    fn limits(&self, joint: usize) -> JointLimits {
        self.device.limits(joint)
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), SimError> {
        self.device.set_enabled(on)
    }

    fn read(&mut self, out: &mut [JointState]) -> Result<(), SimError> {
        self.device.read(out)?;
        if self.counts_per_turn.is_some() {
            let now = self.device.now_ns();
            for (i, s) in out.iter_mut().enumerate() {
                s.shaft_rad = self.quantize(s.shaft_rad);
                s.motor_1_rad = self.quantize(s.motor_1_rad);
                s.motor_2_rad = self.quantize(s.motor_2_rad);
                s.shaft_rad_per_sec = match self.last_read[i] {
                    Some((t0, q0)) if now > t0 => (s.shaft_rad - q0) / ((now - t0) as f64 * 1e-9),
                    Some((_, _)) | None => 0.0,
                };
                self.last_read[i] = Some((now, s.shaft_rad));
            }
        }
        Ok(())
    }

    fn command(&mut self, cmds: &[JointCommand]) -> Result<(), SimError> {
        self.device.command(cmds)
    }
}

impl<P: Plant<N>, const N: usize> Clock for Sim<P, N> {
    fn now_ns(&self) -> u64 {
        self.device.now_ns()
    }

    fn wait_until_ns(&mut self, deadline_ns: u64) {
        self.device.wait_until_ns(deadline_ns);
    }
}

impl<P: Plant<N> + Clone, const N: usize> Reset for Sim<P, N> {
    /// The core device's reset (the initial plant, exactly), the encoder's velocity estimate
    /// forgets its last reading, and its noise starts again from its seed.
    fn reset(&mut self) -> Result<(), SimError> {
        self.device.reset()?;
        self.last_read = [None; N];
        self.noise.rng = qbmove::SplitMix64::new(self.noise.seed);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::closed_loop::{RunConfig, run_joint};
    use vsa_core::control::JointController;
    use vsa_core::control::PerJoint;
    use vsa_core::control::damping::DampingLaw;
    use vsa_core::hal::Error as _;
    use vsa_core::hal::ErrorKind;
    use vsa_core::model::actuation::Actuation;
    use vsa_core::model::joint::JointParams;
    use vsa_core::model::spring::{LinearSpring, QbmoveSpring};

    fn paper_sim() -> Sim<JointPlant<LinearSpring>> {
        let plant = JointPlant::paper_2_4_1();
        Sim::joint(plant, SimConfig::default(), Impact::PAPER_IMPULSE).expect("valid")
    }

    #[test]
    fn driving_the_sim_through_the_traits_equals_the_core_closed_loop() {
        // The same law on the same plant, once through Actuator + Clock, once in core.
        let mut sim = paper_sim();
        let mut law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        sim.set_enabled(true).expect("on");
        let mut st = [JointState::default()];
        for k in 0..5000u64 {
            sim.wait_until_ns(k * 1_000_000);
            sim.read(&mut st).expect("read");
            let cmd = law.step(k * 1_000_000, &st[0]);
            sim.command(&[cmd]).expect("command");
        }
        sim.wait_until_ns(5_000_000_000);
        let mut plant = JointPlant::paper_2_4_1();
        let law = DampingLaw::new(0.3, 1.0, 0.0).expect("valid");
        run_joint(&mut plant, PerJoint([law]), &RunConfig::PAPER_2_4_1, ()).expect("run");
        assert_eq!(sim.plant().x, plant.x);
    }

    #[test]
    fn out_of_range_commands_are_refused_and_change_nothing() {
        let mut sim = paper_sim();
        sim.set_enabled(true).expect("on");
        let bad = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.0,
            stiffness_nm_per_rad: 5.0,
        };
        let e = sim.command(&[bad]).expect_err("k above range");
        assert_eq!(e.kind(), ErrorKind::Limit);
        assert!(e.to_string().contains("stiffness_nm_per_rad = 5"), "{e}");
        let far = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 4.0,
            stiffness_nm_per_rad: 0.5,
        };
        assert_eq!(sim.command(&[far]).expect_err("r").kind(), ErrorKind::Limit);
        let motors = JointCommand::Motors {
            motor_1_rad: 0.1,
            motor_2_rad: 0.0,
        };
        assert_eq!(
            sim.command(&[motors]).expect_err("linear").kind(),
            ErrorKind::Unsupported
        );
        assert!(sim.command(&[bad, bad]).is_err());
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert_eq!(st[0].stiffness_nm_per_rad, 0.3);
    }

    #[test]
    fn qbmove_plant_takes_presets_and_reports_motors() {
        let spring = QbmoveSpring::PAPER_EQ_87;
        let params = JointParams::new(0.00326, 0.01, spring).expect("valid");
        let plant =
            JointPlant::at_rest(params, Actuation::INSTANT, Actuation::INSTANT, [0.0], [0.0]);
        let mut sim = Sim::joint(plant, SimConfig::default(), Impact::NONE).expect("valid");
        sim.set_enabled(true).expect("on");
        sim.command(&[JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.2,
            preset_rad: 0.3,
        }])
        .expect("in range");
        sim.wait_until_ns(3_000_000_000);
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert!((st[0].motor_1_rad - 0.5).abs() < 1e-12 && (st[0].motor_2_rad + 0.1).abs() < 1e-12);
        assert!(
            (st[0].shaft_rad - 0.2).abs() < 1e-3,
            "settles at the equilibrium"
        );
        let too_much = JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.0,
            preset_rad: 0.9,
        };
        assert_eq!(
            sim.command(&[too_much]).expect_err("preset").kind(),
            ErrorKind::Limit
        );
    }

    #[test]
    fn quantized_encoder_reports_grid_positions_and_differenced_velocity() {
        let plant = JointPlant::paper_2_4_1();
        let cfg = SimConfig {
            counts_per_turn: Some(4096),
            ..SimConfig::default()
        };
        let mut sim = Sim::joint(plant, cfg, Impact::PAPER_IMPULSE).expect("valid");
        let res = core::f64::consts::TAU / 4096.0;
        let mut st = [JointState::default()];
        let mut prev = 0.0;
        for k in 0..400u64 {
            sim.wait_until_ns(k * 1_000_000);
            sim.read(&mut st).expect("read");
            let counts = st[0].shaft_rad / res;
            assert!((counts - libm::round(counts)).abs() < 1e-9);
            if k > 0 {
                assert!((st[0].shaft_rad_per_sec - (st[0].shaft_rad - prev) / 1e-3).abs() < 1e-6);
            }
            prev = st[0].shaft_rad;
        }
    }

    /// The virtual qbmove's sensor noise: whole counts, −1, 0, +1 with ¼, ½, ¼ on each encoder,
    /// the same sequence after a reset; refused without a quantized encoder or above 8 counts.
    #[test]
    fn encoder_noise_is_the_virtual_cubes_and_restarts_with_a_reset() {
        let cfg = SimConfig {
            counts_per_turn: Some(4096),
            ..SimConfig::default()
        };
        let res = core::f64::consts::TAU / 4096.0;
        let mut sim = Sim::joint(JointPlant::paper_2_4_1(), cfg, Impact::NONE)
            .expect("valid")
            .with_encoder_noise(1, 7)
            .expect("valid");
        let mut hist = [0u32; 3];
        let mut first = Vec::new();
        let mut st = [JointState::default()];
        for k in 0..4000u64 {
            sim.wait_until_ns(k * 1_000_000);
            sim.read(&mut st).expect("read");
            // At rest at 0: every reading is the noise alone.
            for x in [st[0].shaft_rad, st[0].motor_1_rad, st[0].motor_2_rad] {
                let c = x / res;
                assert!(
                    (c - libm::round(c)).abs() < 1e-9 && c.abs() <= 1.0 + 1e-9,
                    "{c}"
                );
                hist[(libm::round(c) + 1.0) as usize] += 1;
            }
            if k < 20 {
                first.push(st[0].shaft_rad);
            }
        }
        let n: f64 = 12000.0;
        for (got, p) in hist.iter().zip([0.25, 0.5, 0.25]) {
            // 5 standard deviations of a binomial count.
            let sd: f64 = libm::sqrt(n * p * (1.0 - p));
            assert!((f64::from(*got) - n * p).abs() < 5.0 * sd, "{hist:?}");
        }
        sim.reset().expect("reset");
        for (k, want) in first.iter().enumerate() {
            sim.wait_until_ns(k as u64 * 1_000_000);
            sim.read(&mut st).expect("read");
            assert_eq!(st[0].shaft_rad, *want, "reading {k} after the reset");
        }
        let exact = Sim::joint(
            JointPlant::paper_2_4_1(),
            SimConfig::default(),
            Impact::NONE,
        )
        .expect("valid");
        let e = exact.clone().with_encoder_noise(1, 7).expect_err("no grid");
        assert!(e.to_string().contains("counts_per_turn"), "{e}");
        assert!(exact.clone().with_encoder_noise(0, 7).is_ok());
        let quantized = Sim::joint(JointPlant::paper_2_4_1(), cfg, Impact::NONE).expect("valid");
        let e = quantized.with_encoder_noise(9, 7).expect_err("too much");
        assert!(e.to_string().contains("encoder_noise_counts = 9"), "{e}");
    }

    #[test]
    fn a_too_coarse_step_is_refused_and_divergence_is_reported() {
        let plant = JointPlant::paper_2_4_1();
        let cfg = SimConfig {
            dt_secs: 0.2,
            ..SimConfig::default()
        };
        let e = Sim::joint(plant, cfg, Impact::NONE).expect_err("unstable");
        assert!(e.to_string().contains("dt_secs = 0.2"), "{e}");
        // A qbmove spring released far beyond the checked deflection stiffens past the bound.
        let params = JointParams::new(0.00326, 0.0, QbmoveSpring::PAPER_EQ_87).expect("valid");
        let plant = JointPlant::at_rest(
            params,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0],
            [0.575],
        );
        let release = Impact {
            at_secs: 0.0,
            joint: 0,
            kind: vsa_core::disturbance::DisturbanceKind::Release {
                deflection_rad: 2.0,
            },
        };
        let mut sim = Sim::joint(plant, SimConfig::default(), release).expect("valid");
        sim.wait_until_ns(1_000_000_000);
        let mut st = [JointState::default()];
        let e = sim.read(&mut st).expect_err("diverged");
        assert_eq!(e.kind(), ErrorKind::Diverged);
    }

    #[test]
    fn a_two_link_arm_through_the_traits_is_damped_by_the_per_joint_law() {
        use vsa_core::model::arm::PlanarArm;
        let arm = PlanarArm::paper_two_link(0.0).expect("valid");
        let plant = ArmPlant::at_rest(
            arm,
            Actuation::INSTANT,
            Actuation::INSTANT,
            [0.0; 2],
            [0.3; 2],
        );
        let impact = Impact {
            at_secs: 0.1,
            joint: 1,
            kind: vsa_core::disturbance::DisturbanceKind::Impulse { impulse_nms: 0.05 },
        };
        let run = |switching: bool| {
            let mut sim = Sim::arm(plant, SimConfig::default(), impact).expect("valid");
            assert_eq!(sim.joints(), 2);
            let mut laws = [DampingLaw::new(0.3, 1.0, 0.0).expect("valid"); 2];
            sim.set_enabled(true).expect("on");
            let mut st = [JointState::default(); 2];
            let mut last_out = 0.0;
            let mut peak: f64 = 0.0;
            for k in 0..6000u64 {
                sim.wait_until_ns(k * 1_000_000);
                sim.read(&mut st).expect("read");
                let e = st[0].shaft_rad.abs().max(st[1].shaft_rad.abs());
                peak = peak.max(e);
                if e > 0.05 {
                    last_out = k as f64 * 1e-3;
                }
                let mut cmds = [JointCommand::EquilibriumStiffness {
                    equilibrium_rad: 0.0,
                    stiffness_nm_per_rad: 1.0,
                }; 2];
                if switching {
                    for i in 0..2 {
                        cmds[i] = laws[i].step(k * 1_000_000, &st[i]);
                    }
                }
                sim.command(&cmds).expect("command");
            }
            (last_out, peak)
        };
        let (sw, peak) = run(true);
        let (stiff, _) = run(false);
        assert!(peak > 0.2, "the impact moved the arm: {peak}");
        assert!(
            sw < stiff,
            "switching settles at {sw} s, stiff at {stiff} s"
        );
        assert!(sw < 3.0, "{sw}");
    }

    #[test]
    fn disabled_motors_hold_their_position() {
        let mut sim = paper_sim();
        let cmd = JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.5,
            stiffness_nm_per_rad: 1.0,
        };
        sim.command(&[cmd]).expect("accepted");
        sim.wait_until_ns(100_000_000);
        let mut st = [JointState::default()];
        sim.read(&mut st).expect("read");
        assert_eq!(st[0].equilibrium_rad(), 0.0);
        assert_eq!(st[0].stiffness_nm_per_rad, 0.3);
    }
}
