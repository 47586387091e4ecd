//! The physics of a **virtual chain of cubes**: `n` qbmoves bolted into one planar arm, each
//! cube's spring and motors driving its own joint, integrated together as the core's
//! [`ArmPlant`] (D3.2.2 eq. (1): `M(q) q̈ + C(q, q̇) q̇ + G(q) + B q̇ + τ_f(q̇) = −τ_e(q − r, d)`,
//! the springs of eq. (87)).
//!
//! Each joint has what a single [`CubePlant`](super::plant::CubePlant) has — the cube's spring
//! with its signed preset and stall ([`CubeSpring`]), both motors as critically damped servos on
//! `(r, d)` that hold where they are when switched off — and the links couple them: the
//! inertia a joint sees depends on the pose of the others, gravity loads every joint below the
//! tip, and a hit on one link moves the chain. Friction is viscous plus regularized Coulomb
//! ([`CoulombFriction`]) in every joint.
//!
//! Angles are the core's: joint `i`'s angle is relative to link `i − 1`, and the first link's
//! is measured from the direction [`ChainConfig::base_angle_rad`] (from the horizontal +x:
//! 0 for [`ChainConfig::qbmove_chain`], so a chain at `q = 0` sticks out horizontally and sags
//! under its weight); gravity, in a vertical chain, points along −y; a horizontal chain, moving
//! in a horizontal plane, has no gravity.
//!
//! # The ILC experiments' chain ([`ChainConfig::ilc`], D3.2.2 §4.7, issue 12 item 2)
//! `qbmove_chain` plus what the ILC controller does not model: Coulomb friction 0.01 N m in
//! every joint, the motors as critically damped servos of 40 rad/s, the upright vertical at
//! `q_1 = π/4` (base turned by π/4, so that Experiment 2's `q_1 ∈ [0, π/2]` crosses it and the
//! gravity torque changes sign, as the paper says), and for three cubes in a vertical plane a
//! linear parallel spring of 1.5 N m/rad at joint 1, relaxed at the vertical (Fig. 32c; about
//! the chain's gravity stiffness). The in-process plant of the same chain, with the core's
//! spring, is [`ChainConfig::plant`].

use vsa_core::ConfigError;
use vsa_core::disturbance::Impact;
use vsa_core::error::{non_negative, positive};
use vsa_core::model::actuation::{Actuation, ActuatorState};
use vsa_core::model::arm::{ArmPlant, Link, PlanarArm};
use vsa_core::model::joint::JointTarget;
use vsa_core::model::spring::QbmoveSpring;
use vsa_core::model::spring::Spring as _;
use vsa_core::model::torque::{CoulombFriction, ParallelSpring};

use super::plant::{ArmedImpact, CubePlantConfig, CubeSpring, FACTORY_MAX_PRESET_RAD};
use vsa_core::disturbance::DisturbanceKind;

/// The most cubes a chain may have.
pub const MAX_CHAIN_CUBES: usize = 6;

/// How the chain moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// In a vertical plane: gravity `9.81 m/s²` along −y.
    Vertical,
    /// In a horizontal plane: no gravity.
    Horizontal,
}

impl Orientation {
    /// Gravity (m/s²) in the arm's plane.
    pub const fn gravity_m_per_s2(self) -> f64 {
        match self {
            Orientation::Vertical => 9.81,
            Orientation::Horizontal => 0.0,
        }
    }
}

/// How a chain is built: one [`Link`] per cube, base first.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainConfig {
    /// The links, base first (one per cube).
    pub links: Vec<Link>,
    /// Gravity in the arm's plane (m/s²): 9.81 vertical, 0 horizontal.
    pub gravity_m_per_s2: f64,
    /// Viscous friction in every joint (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// Coulomb friction in every joint while sliding (N m).
    pub coulomb_nm: f64,
    /// The cubes' spring constants (eq. (87)).
    pub spring: QbmoveSpring,
    /// 95 % step time of the motor servos (s).
    pub servo_transition_secs: f64,
    /// Largest RK4 sub-step (s).
    pub max_step_secs: f64,
    /// The direction joint 1's angle is measured from, from the horizontal +x (rad).
    pub base_angle_rad: f64,
    /// A linear spring in parallel with joint `i`'s VSA (`τ = −k_i (q_i − q0_i)` on the link),
    /// one per joint or none (empty); a stiffness of 0 is no spring.
    pub parallel_springs: Vec<JointSpring>,
}

/// A linear spring in parallel with one joint ([`ChainConfig::parallel_springs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSpring {
    /// Stiffness (N m/rad), `≥ 0`.
    pub stiffness_nm_per_rad: f64,
    /// The joint angle at which it is relaxed (rad).
    pub rest_rad: f64,
}

/// The ILC chains' motor servo bandwidth `κ` (rad/s): critically damped, 40 rad/s (issue 12).
pub const ILC_SERVO_KAPPA_PER_SEC: f64 = 40.0;
/// The ILC chains' Coulomb friction per joint (N m).
pub const ILC_COULOMB_NM: f64 = 0.01;
/// The ILC chains' encoder resolution (counts per turn), for the in-process simulator.
pub const ILC_COUNTS_PER_TURN: u32 = 4096;
/// The 3-cube ILC chain's parallel spring at joint 1 (N m/rad), D3.2.2 Fig. 32c.
pub const ILC_PARALLEL_SPRING_NM_PER_RAD: f64 = 1.5;

/// The qbmove cube as a link of a chain (the ILC experiments' chains, D3.2.2 §4): 0.6 kg, centre
/// of mass 0.05 m from its axis, 0.001 kg m² about it, the next axis 0.1 m away.
pub const CHAIN_CUBE: Link = Link::QBMOVE_CUBE;

/// The bar at the chain's end: 0.1 kg at the last cube's far end (0.1 m from its axis).
pub const END_BAR_KG: f64 = 0.1;

/// `link` with a point mass `mass_kg` added at its far end (`length_m` from its axis): the
/// combined mass, centre of mass and inertia about the new centre of mass (parallel axes).
pub fn with_end_mass(link: Link, mass_kg: f64) -> Link {
    let m = link.mass_kg + mass_kg;
    if m <= 0.0 {
        return link;
    }
    let c = (link.mass_kg * link.com_m + mass_kg * link.length_m) / m;
    let i = link.inertia_kg_m2
        + link.mass_kg * (link.com_m - c).powi(2)
        + mass_kg * (link.length_m - c).powi(2);
    Link {
        mass_kg: m,
        com_m: c,
        inertia_kg_m2: i,
        length_m: link.length_m,
    }
}

impl ChainConfig {
    /// The ILC issue's chain of `cubes` qbmoves ([`CHAIN_CUBE`], a [`END_BAR_KG`] bar at the
    /// end), moving as `orientation` says, with the single cube's viscous friction, servos and
    /// sub-step, and no Coulomb friction.
    pub fn qbmove_chain(cubes: usize, orientation: Orientation) -> Self {
        let cube = CubePlantConfig::default();
        let mut links = vec![CHAIN_CUBE; cubes];
        if let Some(last) = links.last_mut() {
            *last = with_end_mass(*last, END_BAR_KG);
        }
        Self {
            links,
            gravity_m_per_s2: orientation.gravity_m_per_s2(),
            damping_nm_s_per_rad: cube.damping_nm_s_per_rad,
            coulomb_nm: 0.0,
            spring: cube.spring,
            servo_transition_secs: cube.servo_transition_secs,
            max_step_secs: cube.max_step_secs,
            base_angle_rad: 0.0,
            parallel_springs: Vec::new(),
        }
    }

    /// The ILC experiments' chain of `cubes` (see the [module docs](self)): `qbmove_chain` with
    /// Coulomb friction [`ILC_COULOMB_NM`], servos of [`ILC_SERVO_KAPPA_PER_SEC`], the upright
    /// vertical at `q_1 = π/4`, and for 3 cubes in a vertical plane the parallel spring
    /// [`ILC_PARALLEL_SPRING_NM_PER_RAD`] at joint 1, relaxed at the vertical.
    pub fn ilc(cubes: usize, orientation: Orientation) -> Self {
        let mut c = Self::qbmove_chain(cubes, orientation);
        c.coulomb_nm = ILC_COULOMB_NM;
        c.servo_transition_secs =
            vsa_core::model::actuation::SERVO_95_PERCENT_KAPPA_T / ILC_SERVO_KAPPA_PER_SEC;
        let upright = core::f64::consts::FRAC_PI_4;
        if orientation == Orientation::Vertical {
            c.base_angle_rad = core::f64::consts::FRAC_PI_2 - upright;
            if cubes == 3 {
                c.parallel_springs = vec![
                    JointSpring {
                        stiffness_nm_per_rad: 0.0,
                        rest_rad: 0.0,
                    };
                    cubes
                ];
                c.parallel_springs[0] = JointSpring {
                    stiffness_nm_per_rad: ILC_PARALLEL_SPRING_NM_PER_RAD,
                    rest_rad: upright,
                };
            }
        }
        c
    }

    /// Check what both plants need: 1 to [`MAX_CHAIN_CUBES`] links, a positive sub-step and
    /// servo time, non-negative friction, a finite base angle, parallel springs one per joint
    /// (or none) with stiffness `≥ 0` and a finite rest angle. Keys are `chain.<field>`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let n = self.links.len();
        if !(1..=MAX_CHAIN_CUBES).contains(&n) {
            return Err(ConfigError::new(
                "chain.cubes",
                n as f64,
                vsa_core::error::Allowed::Range {
                    min: 1.0,
                    max: MAX_CHAIN_CUBES as f64,
                },
            ));
        }
        positive("chain.max_step_secs", self.max_step_secs)?;
        positive("chain.servo_transition_secs", self.servo_transition_secs)?;
        non_negative("chain.coulomb_nm", self.coulomb_nm)?;
        vsa_core::error::finite("chain.base_angle_rad", self.base_angle_rad)?;
        if !self.parallel_springs.is_empty() && self.parallel_springs.len() != n {
            return Err(ConfigError::new(
                "chain.parallel_springs",
                self.parallel_springs.len() as f64,
                vsa_core::error::Allowed::Range {
                    min: n as f64,
                    max: n as f64,
                },
            ));
        }
        for p in &self.parallel_springs {
            non_negative(
                "chain.parallel_springs.stiffness_nm_per_rad",
                p.stiffness_nm_per_rad,
            )?;
            vsa_core::error::finite("chain.parallel_springs.rest_rad", p.rest_rad)?;
        }
        Ok(())
    }

    /// The torques the controller does not see: Coulomb friction and the parallel springs.
    fn torques<const N: usize>(&self) -> Result<ChainTorques<N>, ConfigError> {
        let friction = CoulombFriction::with_default_smoothing([self.coulomb_nm; N])?;
        let mut k = [0.0; N];
        let mut rest = [0.0; N];
        for (i, p) in self.parallel_springs.iter().enumerate().take(N) {
            k[i] = p.stiffness_nm_per_rad;
            rest[i] = p.rest_rad;
        }
        Ok((friction, ParallelSpring::new(k, rest)?))
    }

    /// The chain as the core's plant with the core's eq. (87) spring (`links.len()` must be
    /// `N`): for the in-process simulator ([`crate::Sim::new`]), at rest at `q = 0` with the
    /// equilibria at 0 and the presets at `preset_rad`.
    pub fn plant<const N: usize>(&self, preset_rad: f64) -> Result<ChainSimPlant<N>, ConfigError> {
        self.plant_at::<N>(preset_rad, [0.0; N])
    }

    /// [`Self::plant`] at rest at `q = r = start_rad` (not in balance: gravity acts from the
    /// first step; [`settle`] it first for a start at rest under load).
    pub fn plant_at<const N: usize>(
        &self,
        preset_rad: f64,
        start_rad: [f64; N],
    ) -> Result<ChainSimPlant<N>, ConfigError> {
        Ok(self
            .bare::<N>(preset_rad, start_rad)?
            .with_torques(self.torques::<N>()?))
    }

    /// [`Self::plant`] with the 2-link horizontal arm's tip touching a bar lying at
    /// `bar_position_m` (Experiment 3, [`crate::bar`]).
    pub fn plant_with_bar<const N: usize>(
        &self,
        preset_rad: f64,
        bar: crate::bar::BarConfig,
        bar_position_m: [f64; 2],
    ) -> Result<crate::bar::WithBar<PlanarArm<N, QbmoveSpring>, N, ChainTorques<N>>, ConfigError>
    {
        let base = self.bare::<N>(preset_rad, [0.0; N])?;
        let lengths: [f64; N] = core::array::from_fn(|i| self.links[i].length_m);
        let contact =
            crate::bar::BarContact::new(bar, lengths, self.base_angle_rad, bar_position_m)?;
        Ok(crate::bar::WithBar {
            plant: base.with_torques((self.torques::<N>()?, contact)),
        })
    }

    /// The arm without its torque hooks, checked.
    fn bare<const N: usize>(
        &self,
        preset_rad: f64,
        start_rad: [f64; N],
    ) -> Result<vsa_core::model::plant::VsaPlant<PlanarArm<N, QbmoveSpring>, N>, ConfigError> {
        self.validate()?;
        if self.links.len() != N {
            return Err(ConfigError::new(
                "chain.cubes",
                self.links.len() as f64,
                vsa_core::error::Allowed::Range {
                    min: N as f64,
                    max: N as f64,
                },
            ));
        }
        let links: [Link; N] = core::array::from_fn(|i| self.links[i]);
        let arm = PlanarArm::new(
            links,
            [self.damping_nm_s_per_rad; N],
            [self.spring; N],
            self.gravity_m_per_s2,
        )?
        .with_base_angle_rad(self.base_angle_rad)?;
        let act = Actuation::servo_from_transition(self.servo_transition_secs)?;
        let out_of_range = || {
            ConfigError::new(
                "preset_rad",
                preset_rad,
                vsa_core::error::Allowed::Range {
                    min: 0.0,
                    max: self.spring.preset_max_rad,
                },
            )
        };
        if !(0.0..=self.spring.preset_max_rad).contains(&preset_rad) {
            return Err(out_of_range());
        }
        let u0 = self
            .spring
            .input_for_preset(preset_rad)
            .ok_or_else(out_of_range)?;
        for &q in &start_rad {
            vsa_core::error::finite("start_rad", q)?;
        }
        Ok(vsa_core::model::plant::VsaPlant::at_rest(
            arm, act, act, start_rad, [u0; N],
        ))
    }
}

/// `plant` left to come to rest holding its equilibria at `hold_rad` (presets unchanged) for
/// `settle_secs`, its clock then set back to 0: a start at rest under its own weight, as a real
/// chain is before a trial (friction makes "at rest" approximate; the chain is lightly
/// damped, so give it several seconds).
pub fn settle<const N: usize>(
    plant: &mut ChainSimPlant<N>,
    hold_rad: [f64; N],
    settle_secs: f64,
    max_step_secs: f64,
) {
    let mut targets = plant.current_targets();
    for (t, &r) in targets.iter_mut().zip(&hold_rad) {
        t.equilibrium_rad = r;
    }
    let t_end = plant.t_secs + settle_secs.max(0.0);
    plant.advance_to(t_end, max_step_secs, &targets, &Impact::NONE);
    plant.t_secs = 0.0;
}

/// The torques of a chain besides its springs: Coulomb friction and parallel springs.
pub type ChainTorques<const N: usize> = (CoulombFriction<N>, ParallelSpring<N>);

/// The in-process plant of a chain ([`ChainConfig::plant`]): the core's arm with the core's
/// eq. (87) spring, servo motors and [`ChainTorques`].
pub type ChainSimPlant<const N: usize> =
    vsa_core::model::plant::VsaPlant<PlanarArm<N, QbmoveSpring>, N, ChainTorques<N>>;

type Arm<const N: usize> =
    vsa_core::model::plant::VsaPlant<PlanarArm<N, CubeSpring>, N, ChainTorques<N>>;

/// The arm of each size (boxed: a 6-joint arm with its cached step map is a few kB).
#[derive(Clone, Debug)]
enum Body {
    C1(Box<Arm<1>>),
    C2(Box<Arm<2>>),
    C3(Box<Arm<3>>),
    C4(Box<Arm<4>>),
    C5(Box<Arm<5>>),
    C6(Box<Arm<6>>),
}

/// Run `$body` with `$p` bound to the arm of whatever size.
macro_rules! with_arm {
    ($self:expr, $p:ident => $body:expr) => {
        match $self {
            Body::C1($p) => $body,
            Body::C2($p) => $body,
            Body::C3($p) => $body,
            Body::C4($p) => $body,
            Body::C5($p) => $body,
            Body::C6($p) => $body,
        }
    };
}

/// The targets of `N` joints from a slice (missing ones at rest).
fn targets_of<const N: usize>(t: &[JointTarget]) -> [JointTarget; N] {
    core::array::from_fn(|i| {
        t.get(i).copied().unwrap_or(JointTarget {
            equilibrium_rad: 0.0,
            stiffness_input: 0.0,
        })
    })
}

fn build<const N: usize>(
    c: &ChainConfig,
    spring: CubeSpring,
    act: Actuation,
) -> Result<Arm<N>, ConfigError> {
    let links: [Link; N] = core::array::from_fn(|i| c.links[i]);
    let arm = PlanarArm::new(
        links,
        [c.damping_nm_s_per_rad; N],
        [spring; N],
        c.gravity_m_per_s2,
    )?
    .with_base_angle_rad(c.base_angle_rad)?;
    Ok(ArmPlant::at_rest(arm, act, act, [0.0; N], [0.0; N]).with_torques(c.torques::<N>()?))
}

/// A chain of cubes with their held motor targets. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct ChainPlant {
    body: Body,
    config: ChainConfig,
    targets: Vec<JointTarget>,
    powered: Vec<bool>,
    torque_constant_nm_per_a: f64,
    diverged: u32,
    /// Each joint's impact, timed from its cube's activations (`Impact::NONE`: none).
    impacts: Vec<Impact>,
    activations: Vec<u32>,
    /// The impact armed last, on which joint (one at a time: the core's step takes one).
    armed: Option<(usize, ArmedImpact)>,
}

impl ChainPlant {
    /// At rest at `q = 0` (every link along +x), motors off. `current_limit_ma` sets the stall
    /// preset as on a single cube (the torque constant is the single cube's default).
    pub fn new(config: ChainConfig, current_limit_ma: f64) -> Result<Self, ConfigError> {
        let n = config.links.len();
        config.validate()?;
        positive("current_limit_ma", current_limit_ma)?;
        let qb = QbmoveSpring::new(
            config.spring.a_per_rad,
            config.spring.k_nm,
            config.spring.m_nm_per_rad,
            FACTORY_MAX_PRESET_RAD,
        )?;
        let kt = CubePlantConfig::default_torque_constant(&qb);
        let spring = CubeSpring::stalling_at(qb, kt, current_limit_ma);
        let act = Actuation::servo_from_transition(config.servo_transition_secs)?;
        let body = match n {
            1 => Body::C1(Box::new(build::<1>(&config, spring, act)?)),
            2 => Body::C2(Box::new(build::<2>(&config, spring, act)?)),
            3 => Body::C3(Box::new(build::<3>(&config, spring, act)?)),
            4 => Body::C4(Box::new(build::<4>(&config, spring, act)?)),
            5 => Body::C5(Box::new(build::<5>(&config, spring, act)?)),
            _ => Body::C6(Box::new(build::<6>(&config, spring, act)?)),
        };
        Ok(Self {
            body,
            targets: vec![
                JointTarget {
                    equilibrium_rad: 0.0,
                    stiffness_input: 0.0,
                };
                n
            ],
            powered: vec![false; n],
            torque_constant_nm_per_a: kt,
            diverged: 0,
            impacts: vec![Impact::NONE; n],
            activations: vec![0; n],
            armed: None,
            config,
        })
    }

    /// The number of cubes (joints).
    pub fn joints(&self) -> usize {
        self.powered.len()
    }

    /// The configuration.
    pub fn config(&self) -> &ChainConfig {
        &self.config
    }

    /// Simulated time (s).
    pub fn t_secs(&self) -> f64 {
        with_arm!(&self.body, p => p.t_secs)
    }

    /// Joint `j`'s angle `q_j` (rad, relative to the previous link).
    pub fn shaft_rad(&self, j: usize) -> f64 {
        with_arm!(&self.body, p => p.x.q[j])
    }

    /// Joint `j`'s velocity (rad/s).
    pub fn shaft_rad_per_sec(&self, j: usize) -> f64 {
        with_arm!(&self.body, p => p.x.qd[j])
    }

    /// Joint `j`'s motor angles `[r + d, r − d]` (rad, host sign).
    pub fn motors_rad(&self, j: usize) -> [f64; 2] {
        let (r, d) = with_arm!(&self.body, p => (p.equilibrium[j].value, p.stiffness[j].value));
        [r + d, r - d]
    }

    /// Whether cube `j`'s motors are powered.
    pub fn is_powered(&self, j: usize) -> bool {
        self.powered[j]
    }

    /// Put `impact` (its `at_secs` relative to an activation, its `joint` ignored) on joint `j`:
    /// as on a single cube ([`CubePlantConfig::impact`]), each time cube `j`'s motors go on it
    /// is armed `at_secs` later and hits once. One impact is armed at a time in the chain: a
    /// later activation's replaces a pending one.
    pub fn set_impact(&mut self, j: usize, impact: Impact) {
        self.impacts[j] = Impact { joint: j, ..impact };
    }

    /// The impact armed last and its joint (applied or not).
    pub fn armed_impact(&self) -> Option<(usize, &ArmedImpact)> {
        self.armed.as_ref().map(|(j, a)| (*j, a))
    }

    /// How many times cube `j`'s motors went on.
    pub fn activations(&self, j: usize) -> u32 {
        self.activations[j]
    }

    /// Power cube `j`'s motors on or off; off: its actuators stop where they are and hold. Off
    /// → on is an activation: it arms joint `j`'s impact ([`Self::set_impact`]).
    pub fn set_powered(&mut self, j: usize, on: bool) {
        if !self.powered[j] && on {
            self.activations[j] = self.activations[j].saturating_add(1);
            let relative = self.impacts[j];
            if relative.kind != DisturbanceKind::None {
                let now = self.t_secs();
                self.armed = Some((
                    j,
                    ArmedImpact {
                        activation: self.activations[j],
                        activated_at_secs: now,
                        impact: Impact {
                            at_secs: now + relative.at_secs,
                            ..relative
                        },
                        applied: false,
                    },
                ));
            }
        }
        if self.powered[j] && !on {
            with_arm!(&mut self.body, p => {
                p.equilibrium[j] = ActuatorState::at_rest(p.equilibrium[j].value);
                p.stiffness[j] = ActuatorState::at_rest(p.stiffness[j].value);
            });
        }
        if !on {
            let (r, d) = with_arm!(&self.body, p => (p.equilibrium[j].value, p.stiffness[j].value));
            self.targets[j] = JointTarget {
                equilibrium_rad: r,
                stiffness_input: d,
            };
        }
        self.powered[j] = on;
    }

    /// Cube `j`'s motor angles to servo to (rad, host sign); ignored while its motors are off.
    pub fn set_motor_targets(&mut self, j: usize, motors_rad: [f64; 2]) {
        if self.powered[j] {
            self.targets[j] = JointTarget {
                equilibrium_rad: 0.5 * (motors_rad[0] + motors_rad[1]),
                stiffness_input: 0.5 * (motors_rad[0] - motors_rad[1]),
            };
        }
    }

    /// How many times the state stopped being finite and was reset (0 in any sane run).
    pub fn divergences(&self) -> u32 {
        self.diverged
    }

    /// Joint `j`'s spring deflection `q_j − r_j` (rad).
    pub fn deflection_rad(&self, j: usize) -> f64 {
        with_arm!(&self.body, p => p.deflection_rad(j))
    }

    /// The mechanical energy of the chain: kinetic, gravitational and elastic (J).
    pub fn energy_j(&self) -> f64 {
        with_arm!(&self.body, p => p.energy_j())
    }

    /// Cube `j`'s modelled motor currents (mA, firmware sign) as on a single cube
    /// ([`CubePlant::currents_ma`](super::plant::CubePlant::currents_ma)), clamped to
    /// ±`limit_ma`; 0 when its motors are off.
    pub fn currents_ma(&self, j: usize, limit_ma: f64) -> [f64; 2] {
        if !self.powered[j] {
            return [0.0; 2];
        }
        let spring = CubeSpring {
            qbmove: self.config.spring,
            preset_limit_rad: 0.0,
        };
        spring.currents_ma(
            self.shaft_rad(j),
            self.motors_rad(j),
            self.torque_constant_nm_per_a,
            limit_ma,
        )
    }

    /// Integrate the whole chain to `t_secs` with the held targets and the armed impact, if any.
    /// Returns the joint and the impact if it was applied in this interval. A chain whose state
    /// stopped being finite (an absurd impact) restarts at rest where its motors are; the count
    /// is [`Self::divergences`].
    pub fn advance_to(&mut self, t_secs: f64) -> Option<(usize, ArmedImpact)> {
        let impact = self.armed.map_or(Impact::NONE, |(_, a)| a.impact);
        self.advance_with(t_secs, &impact);
        let now = self.t_secs();
        match self.armed.as_mut() {
            Some((j, a)) if !a.applied && now > a.impact.at_secs => {
                a.applied = true;
                Some((*j, *a))
            }
            _ => None,
        }
    }

    /// Integrate the whole chain to `t_secs` under `impact` (on joint `impact.joint`), whatever
    /// is armed.
    pub fn advance_with(&mut self, t_secs: f64, impact: &Impact) {
        let step = self.config.max_step_secs;
        let held = &self.targets;
        let blown = with_arm!(&mut self.body, p => {
            if t_secs > p.t_secs {
                p.advance_to(t_secs, step, &targets_of(held), impact);
            }
            if p.is_finite() {
                false
            } else {
                for j in 0..p.x.q.len() {
                    p.x.q[j] = p.equilibrium[j].value;
                    p.x.qd[j] = 0.0;
                }
                true
            }
        });
        if blown {
            self.diverged += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vsa_core::disturbance::DisturbanceKind;
    use vsa_core::model::spring::Spring;

    fn settle(p: &mut ChainPlant, secs: f64) {
        let t = p.t_secs() + secs;
        p.advance_with(t, &Impact::NONE);
    }

    #[test]
    fn the_ilc_chain_is_three_cubes_with_a_bar_at_the_end() {
        let c = ChainConfig::qbmove_chain(3, Orientation::Vertical);
        assert_eq!(c.links.len(), 3);
        assert_eq!(c.links[0], CHAIN_CUBE);
        let end = c.links[2];
        assert!((end.mass_kg - 0.7).abs() < 1e-12);
        // (0.6·0.05 + 0.1·0.1)/0.7
        assert!((end.com_m - 0.04 / 0.7).abs() < 1e-12);
        // 0.001 + 0.6·(0.05 − c)² + 0.1·(0.1 − c)²
        let cm: f64 = 0.04 / 0.7;
        let i = 0.001 + 0.6 * (0.05 - cm).powi(2) + 0.1 * (0.1 - cm).powi(2);
        assert!((end.inertia_kg_m2 - i).abs() < 1e-15);
        assert_eq!(c.gravity_m_per_s2, 9.81);
        assert_eq!(
            ChainConfig::qbmove_chain(2, Orientation::Horizontal).gravity_m_per_s2,
            0.0
        );
    }

    #[test]
    fn a_horizontal_chain_at_rest_stays_and_a_vertical_one_sags_to_its_static_balance() {
        let mut h = ChainPlant::new(
            ChainConfig::qbmove_chain(3, Orientation::Horizontal),
            1500.0,
        )
        .expect("valid");
        settle(&mut h, 1.0);
        for j in 0..3 {
            assert!(h.shaft_rad(j).abs() < 1e-12, "{}", h.shaft_rad(j));
        }
        // Vertical, motors on at the factory maximum preset, held at r = 0: the links sag until
        // every spring carries the gravity torque of the links beyond it, τ_e(q − r) = −G(q).
        let mut cfg = ChainConfig::qbmove_chain(2, Orientation::Vertical);
        cfg.damping_nm_s_per_rad = 0.2; // settles in a few seconds
        let mut v = ChainPlant::new(cfg.clone(), 1500.0).expect("valid");
        for j in 0..2 {
            v.set_powered(j, true);
            v.set_motor_targets(j, [FACTORY_MAX_PRESET_RAD, -FACTORY_MAX_PRESET_RAD]);
        }
        settle(&mut v, 10.0);
        let q = [v.shaft_rad(0), v.shaft_rad(1)];
        assert!(q[0] < -0.01 && v.shaft_rad_per_sec(0).abs() < 1e-6, "{q:?}");
        let arm = PlanarArm::new(
            [cfg.links[0], cfg.links[1]],
            [0.0; 2],
            [CubeSpring {
                qbmove: cfg.spring,
                preset_limit_rad: 1.0,
            }; 2],
            9.81,
        )
        .expect("arm");
        let g = arm.gravity(&q.into());
        for j in 0..2 {
            let d = 0.5 * (v.motors_rad(j)[0] - v.motors_rad(j)[1]);
            let tau_e = arm.springs[j].torque(v.deflection_rad(j), d);
            assert!(
                (tau_e + g[j]).abs() < 1e-6,
                "joint {j}: τ_e {tau_e} vs G {}",
                g[j]
            );
        }
    }

    #[test]
    fn a_hit_on_the_tip_moves_the_whole_chain_and_energy_decays() {
        let mut p = ChainPlant::new(
            ChainConfig::qbmove_chain(3, Orientation::Horizontal),
            1500.0,
        )
        .expect("valid");
        for j in 0..3 {
            p.set_powered(j, true);
            p.set_motor_targets(j, [0.2, -0.2]);
        }
        settle(&mut p, 1.0);
        let hit = Impact {
            at_secs: p.t_secs() + 0.01,
            joint: 2,
            kind: DisturbanceKind::Impulse { impulse_nms: 0.05 },
        };
        let t = p.t_secs() + 0.1;
        p.advance_with(t, &hit);
        assert!(
            p.shaft_rad(0).abs() > 1e-4,
            "the base joint moved: {}",
            p.shaft_rad(0)
        );
        assert!(p.shaft_rad(2).abs() > 1e-3);
        let e0 = p.energy_j();
        settle(&mut p, 5.0);
        assert!(p.energy_j() < 0.5 * e0, "{} → {}", e0, p.energy_j());
        assert_eq!(p.divergences(), 0);
    }

    #[test]
    fn motors_off_hold_and_ignore_targets() {
        let mut p = ChainPlant::new(
            ChainConfig::qbmove_chain(2, Orientation::Horizontal),
            1500.0,
        )
        .expect("valid");
        p.set_motor_targets(1, [0.5, 0.1]);
        settle(&mut p, 0.2);
        assert_eq!(p.motors_rad(1), [0.0, 0.0]);
        p.set_powered(1, true);
        p.set_motor_targets(1, [0.5, 0.1]);
        settle(&mut p, 0.1);
        let m = p.motors_rad(1);
        assert!(
            (m[0] - 0.95 * 0.5).abs() < 1e-6 && (m[1] - 0.95 * 0.1).abs() < 1e-6,
            "{m:?}"
        );
        p.set_powered(1, false);
        let held = p.motors_rad(1);
        settle(&mut p, 0.5);
        assert_eq!(p.motors_rad(1), held);
        assert_eq!(p.currents_ma(1, 1500.0), [0.0; 2]);
        assert_eq!(p.motors_rad(0), [0.0, 0.0], "cube 1 never powered");
    }

    #[test]
    fn bad_chains_name_the_field() {
        let mut c = ChainConfig::qbmove_chain(1, Orientation::Vertical);
        c.links.clear();
        assert_eq!(
            ChainPlant::new(c.clone(), 1500.0).expect_err("empty").field,
            "chain.cubes"
        );
        c.links = vec![CHAIN_CUBE; 7];
        assert!(ChainPlant::new(c.clone(), 1500.0).is_err());
        let mut c = ChainConfig::qbmove_chain(2, Orientation::Vertical);
        c.coulomb_nm = -1.0;
        assert_eq!(
            ChainPlant::new(c, 1500.0).expect_err("friction").field,
            "chain.coulomb_nm"
        );
    }
}

#[cfg(test)]
mod impact_tests {
    use super::*;

    #[test]
    fn an_impact_is_armed_by_its_cubes_activation_and_hits_its_joint_once() {
        let mut p = ChainPlant::new(
            ChainConfig::qbmove_chain(2, Orientation::Horizontal),
            1500.0,
        )
        .expect("valid");
        p.set_impact(
            1,
            Impact {
                at_secs: 0.2,
                joint: 0,
                kind: DisturbanceKind::Impulse { impulse_nms: 0.02 },
            },
        );
        assert_eq!(p.advance_to(1.0), None, "no activation, no hit");
        p.set_powered(0, true);
        assert_eq!(p.advance_to(2.0), None, "cube 1's activation arms nothing");
        p.set_powered(1, true);
        assert!(p.advance_to(2.1).is_none());
        assert!(p.shaft_rad_per_sec(1).abs() < 1e-12);
        let (j, hit) = p.advance_to(2.3).expect("hit at 2.2");
        assert_eq!((j, hit.activation), (1, 1));
        assert!((hit.impact.at_secs - 2.2).abs() < 1e-12);
        assert!(p.shaft_rad_per_sec(1).abs() > 0.1);
        assert!(p.advance_to(3.0).is_none(), "once per activation");
        assert_eq!(p.activations(1), 1);
    }
}
