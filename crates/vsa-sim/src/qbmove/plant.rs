//! The physics of one virtual cube: link, spring, two servo motors, encoders, currents.
//!
//! - **Link**: [`JointPlant`] with inertia `I` and viscous friction `b` (default the damping
//!   link of D3.2.2 §2.4.1: `I = 0.00326` kg m², `b = 0.01` N m s/rad), integrated with RK4 in
//!   sub-steps of at most [`CubePlantConfig::max_step_secs`], an [`Impact`] on the link through
//!   [`JointPlant::advance_to`].
//! - **Impact**: [`CubePlantConfig::impact`] is timed *relative to each activation*: every time the
//!   motors go from off to on ([`CubePlant::set_powered`]; on the cube, ACTIVATE or the
//!   calibration routine powering them) the impact is armed at `activation + impact.at_secs` on
//!   the plant's clock ([`CubePlant::armed_impact`]), and it hits once per activation. A plant
//!   whose motors never go on is never hit. Switching the motors off does not disarm a pending
//!   impact (it is an external blow on the link); a new activation before it hit re-arms it from
//!   the new activation (the pending one is dropped), and a pulse still running is cut short.
//! - **Spring**: D3.2.2 eq. (87) with the constants of [`QbmoveSpring::PAPER_EQ_87`], wrapped in
//!   [`CubeSpring`] so that the preset may be *negative* (the firmware accepts negative
//!   stiffness words, and `SET_INPUTS` may put motor 2 above motor 1; `cosh` is even, so the
//!   spring is the same, and the motors are reported where they are).
//! - **Motors**: `(r, d) = ((m1 + m2)/2, (m1 − m2)/2)` each follow their command through the
//!   critically damped servo [`Actuation::servo_from_transition`] with
//!   [`CubePlantConfig::servo_transition_secs`] (default 0.1 s: the qbmove needs about 0.1 s from
//!   minimum to maximum stiffness, D3.2.2 §2.4.2; a linear servo reaches 95 % of any step in the
//!   same time, so this is also the motors' step time), optionally rate limited. Acting on
//!   `(r, d)` with equal linear servos is acting on `(m1, m2)`.
//!   **Stall**: the preset saturates at [`CubeSpring::preset_limit_rad`], where the modelled
//!   current reaches the firmware's current limit (1500 mA: 0.635 rad ≈ 3318 ticks); beyond it the
//!   motors cannot stretch the springs further and are reported at the stall.
//!   **Motors off**: the actuators stop where they are (velocity zeroed) and hold there: the
//!   qbmove's gear trains are treated as not back-drivable. This is a model choice.
//! - **Encoders** ([`encoder_raw`]): the AS5045-style sensor resolves 4096 counts per turn; the
//!   firmware scales them to 65536 internal ticks per turn (`16` per count) and reports
//!   `(i16)(internal >> res)`. Each reading gets ±1 count of noise from a seeded [`SplitMix64`]
//!   (`−1, 0, +1` with probabilities ¼, ½, ¼).
//! - **Currents** ([`CubePlant::currents_ma`]): *a model, not the real cube*: each motor's
//!   current is proportional to the torque its spring exerts on it,
//!   `i_j = [k·sinh(a·(q − θ_j)) + (m/2)·(q − r)] / K_t`, with `K_t` chosen so that the
//!   firmware's calibration threshold (1000 mA) is met at the factory maximum preset (3000 ticks
//!   at rest), clamped to ± the current limit, 0 with the motors off. The sign is the firmware's
//!   (its motor angles are the negated host angles).

use super::SplitMix64;
use vsa_core::ConfigError;
use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::error::{non_negative, positive};
use vsa_core::hal::Interval;
use vsa_core::model::actuation::{Actuation, ActuatorState};
use vsa_core::model::joint::{JointParams, JointPlant, JointTarget};
use vsa_core::model::spring::{QbmoveSpring, Spring};

/// Internal ticks per turn (the firmware's scale: 16 bits per turn).
pub const INTERNAL_TICKS_PER_TURN: i32 = 65536;
/// Counts per turn the position sensor really resolves (12 bits).
pub const SENSOR_COUNTS_PER_TURN: i32 = 4096;
/// The factory maximum preset: 3000 wire ticks at resolution 1 = 6000 internal ticks (rad).
pub const FACTORY_MAX_PRESET_RAD: f64 = QbmoveSpring::DEFAULT_PRESET_MAX_RAD;
/// The firmware's calibration current threshold (`CALIB_CURRENT`, mA).
pub const CALIBRATION_CURRENT_MA: f64 = 1000.0;

/// rad per internal tick.
pub const RAD_PER_INTERNAL_TICK: f64 = core::f64::consts::TAU / INTERNAL_TICKS_PER_TURN as f64;

/// Internal ticks (65536 per turn) → rad.
pub fn internal_ticks_to_rad(ticks: f64) -> f64 {
    ticks * RAD_PER_INTERNAL_TICK
}

/// The qbmove spring of eq. (87) taking a *signed* preset `d ∈ [−limit, limit]`.
///
/// Eq. (87) depends on `d` only through `cosh(a·d)`, so a negative preset is the same spring
/// with the motors' roles swapped; [`QbmoveSpring`] itself only takes `d ≥ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubeSpring {
    /// The spring constants.
    pub qbmove: QbmoveSpring,
    /// The largest preset magnitude the motors reach (rad): the stall.
    pub preset_limit_rad: f64,
}

impl CubeSpring {
    /// The cube's spring with its stall: the preset where `k·sinh(a·d) = K_t·I_limit`, the
    /// motors' torque at the firmware's current limit `current_limit_ma` with the torque
    /// constant `torque_constant_nm_per_a` (see the [module docs](self)).
    pub fn stalling_at(
        qbmove: QbmoveSpring,
        torque_constant_nm_per_a: f64,
        current_limit_ma: f64,
    ) -> Self {
        Self {
            qbmove,
            preset_limit_rad: libm::asinh(
                torque_constant_nm_per_a * current_limit_ma * 1e-3 / qbmove.k_nm,
            ) / qbmove.a_per_rad,
        }
    }

    /// The modelled motor currents (mA, firmware sign) at shaft angle `q_rad` and motor angles
    /// `motors_rad`, clamped to ±`limit_ma` (see the [module docs](self)).
    pub fn currents_ma(
        &self,
        q_rad: f64,
        motors_rad: [f64; 2],
        torque_constant_nm_per_a: f64,
        limit_ma: f64,
    ) -> [f64; 2] {
        let s = &self.qbmove;
        let r = 0.5 * (motors_rad[0] + motors_rad[1]);
        let mut out = [0.0; 2];
        for (o, th) in out.iter_mut().zip(motors_rad) {
            let tau = s.k_nm * libm::sinh(s.a_per_rad * (q_rad - th))
                + 0.5 * s.m_nm_per_rad * (q_rad - r);
            *o = (1e3 * tau / torque_constant_nm_per_a).clamp(-limit_ma, limit_ma);
        }
        out
    }
}

impl Spring for CubeSpring {
    #[inline]
    fn torque(&self, deflection_rad: f64, input: f64) -> f64 {
        self.qbmove.torque(deflection_rad, input)
    }
    #[inline]
    fn stiffness(&self, deflection_rad: f64, input: f64) -> f64 {
        self.qbmove.stiffness(deflection_rad, input)
    }
    #[inline]
    fn torque_coefficient(&self, input: f64) -> f64 {
        self.qbmove.torque_coefficient(input)
    }
    #[inline]
    fn torque_with(&self, deflection_rad: f64, coefficient: f64) -> f64 {
        self.qbmove.torque_with(deflection_rad, coefficient)
    }
    #[inline]
    fn torque_and_stiffness(&self, deflection_rad: f64, input: f64) -> (f64, f64) {
        self.qbmove.torque_and_stiffness(deflection_rad, input)
    }
    fn d_torque_d_input(&self, deflection_rad: f64, input: f64) -> f64 {
        self.qbmove.d_torque_d_input(deflection_rad, input)
    }
    fn energy(&self, deflection_rad: f64, input: f64) -> f64 {
        self.qbmove.energy(deflection_rad, input)
    }
    fn input_range(&self) -> Interval {
        Interval::new(-self.preset_limit_rad, self.preset_limit_rad)
    }
    fn preset_rad(&self, input: f64) -> f64 {
        input
    }
    fn input_for_preset(&self, preset_rad: f64) -> Option<f64> {
        Some(preset_rad)
    }
    fn input_for_stiffness(&self, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError> {
        self.qbmove.input_for_stiffness(stiffness_nm_per_rad)
    }
    fn stiffness_range(&self) -> Interval {
        Interval::new(
            self.stiffness_at_equilibrium(0.0),
            self.stiffness_at_equilibrium(self.preset_limit_rad),
        )
    }
}

/// How one cube's plant is built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CubePlantConfig {
    /// Link inertia (kg m²).
    pub inertia_kg_m2: f64,
    /// Viscous friction on the link (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// Spring constants (eq. (87)); `preset_max_rad` is ignored (the firmware's max_stiffness
    /// limits the preset of `SET_POS_STIFF`, the stall limits the motors).
    pub spring: QbmoveSpring,
    /// 95 % step time of the motor servos (s).
    pub servo_transition_secs: f64,
    /// Optional speed limit of `r` and `d` (rad/s).
    pub motor_rate_limit_rad_per_sec: Option<f64>,
    /// Largest RK4 sub-step (s).
    pub max_step_secs: f64,
    /// Encoder noise amplitude in sensor counts (0 = exact, 1 = ±1 count).
    pub encoder_noise_counts: u8,
    /// Motor torque per ampere (N m/A) of the current model; `None` for the default
    /// (calibration threshold at the factory maximum preset).
    pub torque_constant_nm_per_a: Option<f64>,
    /// An external impact on the link, its `at_secs` counted from each activation (each time
    /// the motors go from off to on); [`Impact::NONE`] for none. See the [module docs](self).
    pub impact: Impact,
}

impl Default for CubePlantConfig {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.00326,
            damping_nm_s_per_rad: 0.01,
            spring: QbmoveSpring::PAPER_EQ_87,
            servo_transition_secs: 0.1,
            motor_rate_limit_rad_per_sec: None,
            max_step_secs: 0.5e-3,
            encoder_noise_counts: 1,
            torque_constant_nm_per_a: None,
            impact: Impact::NONE,
        }
    }
}

impl CubePlantConfig {
    /// The default torque constant: `k·sinh(a·d_factory) / 1 A`, so that at rest at the factory
    /// maximum preset each motor draws the calibration threshold, 1000 mA.
    pub fn default_torque_constant(spring: &QbmoveSpring) -> f64 {
        spring.k_nm * libm::sinh(spring.a_per_rad * FACTORY_MAX_PRESET_RAD)
            / (CALIBRATION_CURRENT_MA * 1e-3)
    }
}

/// The impact an activation armed, on the plant's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmedImpact {
    /// Which activation armed it (1 for the first time the motors went on).
    pub activation: u32,
    /// Plant time of that activation (s).
    pub activated_at_secs: f64,
    /// The impact as the plant applies it: [`CubePlantConfig::impact`] with `at_secs` moved to
    /// `activated_at_secs + impact.at_secs` (plant time).
    pub impact: Impact,
    /// Whether it has been applied: the plant has integrated past `impact.at_secs` (for a
    /// pulse: the pulse has started).
    pub applied: bool,
}

/// One cube's plant with its held motor targets. See the [module docs](self).
#[derive(Clone, Debug)]
pub struct CubePlant {
    joint: JointPlant<CubeSpring>,
    config: CubePlantConfig,
    torque_constant_nm_per_a: f64,
    target: JointTarget,
    powered: bool,
    diverged: u32,
    activations: u32,
    armed: Option<ArmedImpact>,
}

impl CubePlant {
    /// At rest at zero, motors off. `current_limit_ma` sets the stall preset.
    pub fn new(config: CubePlantConfig, current_limit_ma: f64) -> Result<Self, ConfigError> {
        positive("inertia_kg_m2", config.inertia_kg_m2)?;
        non_negative("damping_nm_s_per_rad", config.damping_nm_s_per_rad)?;
        positive("max_step_secs", config.max_step_secs)?;
        positive("current_limit_ma", current_limit_ma)?;
        if config.encoder_noise_counts > 8 {
            return Err(ConfigError::new(
                "encoder_noise_counts",
                f64::from(config.encoder_noise_counts),
                vsa_core::error::Allowed::Range { min: 0.0, max: 8.0 },
            ));
        }
        let spring = QbmoveSpring::new(
            config.spring.a_per_rad,
            config.spring.k_nm,
            config.spring.m_nm_per_rad,
            FACTORY_MAX_PRESET_RAD,
        )?;
        let kt = match config.torque_constant_nm_per_a {
            Some(kt) => positive("torque_constant_nm_per_a", kt)?,
            None => CubePlantConfig::default_torque_constant(&spring),
        };
        let cube_spring = CubeSpring::stalling_at(spring, kt, current_limit_ma);
        let params = JointParams::new(
            config.inertia_kg_m2,
            config.damping_nm_s_per_rad,
            cube_spring,
        )?;
        // RK4 stability at the stall preset with up to 1 rad of deflection.
        params.check_step(config.max_step_secs, 1.0)?;
        let servo = Actuation::servo_from_transition(config.servo_transition_secs)?;
        let act = Actuation::new(servo.kappa_per_sec, config.motor_rate_limit_rad_per_sec)?;
        config.impact.validate(1)?;
        Ok(Self {
            joint: JointPlant::at_rest(params, act, act, [0.0], [0.0]),
            config,
            torque_constant_nm_per_a: kt,
            target: JointTarget {
                equilibrium_rad: 0.0,
                stiffness_input: 0.0,
            },
            powered: false,
            diverged: 0,
            activations: 0,
            armed: None,
        })
    }

    /// The joint plant (exact state, for inspection).
    pub fn joint(&self) -> &JointPlant<CubeSpring> {
        &self.joint
    }

    /// The configuration.
    pub fn config(&self) -> &CubePlantConfig {
        &self.config
    }

    /// Simulated time (s).
    pub fn t_secs(&self) -> f64 {
        self.joint.t_secs
    }

    /// Motor angles `[m1, m2] = [r + d, r − d]` (rad, host sign).
    pub fn motors_rad(&self) -> [f64; 2] {
        let r = self.joint.equilibrium[0].value;
        let d = self.joint.stiffness[0].value;
        [r + d, r - d]
    }

    /// Shaft angle `q` (rad).
    pub fn shaft_rad(&self) -> f64 {
        self.joint.q_rad()
    }

    /// Whether the motors are powered.
    pub fn is_powered(&self) -> bool {
        self.powered
    }

    /// How many times the state became non-finite and was reset (0 in any sane run).
    pub fn divergences(&self) -> u32 {
        self.diverged
    }

    /// How many times the motors went from off to on.
    pub fn activations(&self) -> u32 {
        self.activations
    }

    /// The impact the latest activation armed (applied or not); `None` before the first
    /// activation or without an impact ([`CubePlantConfig::impact`] of kind `None`).
    pub fn armed_impact(&self) -> Option<&ArmedImpact> {
        self.armed.as_ref()
    }

    /// Power the motors on or off. Off: the actuators stop where they are and hold. Off → on is
    /// an activation: it arms [`CubePlantConfig::impact`] at `now + impact.at_secs`.
    pub fn set_powered(&mut self, on: bool) {
        if !self.powered && on {
            self.activations = self.activations.saturating_add(1);
            let relative = self.config.impact;
            self.armed = (relative.kind != DisturbanceKind::None).then_some(ArmedImpact {
                activation: self.activations,
                activated_at_secs: self.joint.t_secs,
                impact: Impact {
                    at_secs: self.joint.t_secs + relative.at_secs,
                    ..relative
                },
                applied: false,
            });
        }
        if self.powered && !on {
            self.joint.equilibrium[0] = ActuatorState::at_rest(self.joint.equilibrium[0].value);
            self.joint.stiffness[0] = ActuatorState::at_rest(self.joint.stiffness[0].value);
        }
        if !on {
            self.target = JointTarget {
                equilibrium_rad: self.joint.equilibrium[0].value,
                stiffness_input: self.joint.stiffness[0].value,
            };
        }
        self.powered = on;
    }

    /// The motor angles to servo to (rad, host sign); ignored while the motors are off.
    pub fn set_motor_targets(&mut self, motors_rad: [f64; 2]) {
        if self.powered {
            self.target = JointTarget {
                equilibrium_rad: 0.5 * (motors_rad[0] + motors_rad[1]),
                stiffness_input: 0.5 * (motors_rad[0] - motors_rad[1]),
            };
        }
    }

    /// Integrate to `t_secs` with the held targets (and the armed impact, if any). Returns the
    /// armed impact if it was applied in this interval (the plant's time passed its time).
    pub fn advance_to(&mut self, t_secs: f64) -> Option<ArmedImpact> {
        if t_secs <= self.joint.t_secs {
            return None;
        }
        let impact = self.armed.map_or(Impact::NONE, |a| a.impact);
        self.joint
            .advance_to(t_secs, self.config.max_step_secs, &[self.target], &impact);
        let mut hit = None;
        if let Some(armed) = self.armed.as_mut()
            && !armed.applied
            && self.joint.t_secs > armed.impact.at_secs
        {
            armed.applied = true;
            hit = Some(*armed);
        }
        if !self.joint.is_finite() {
            // Blown up (an absurd impact): restart at rest where the motors are.
            self.diverged += 1;
            self.joint.x.q[0] = self.joint.equilibrium[0].value;
            self.joint.x.qd[0] = 0.0;
        }
        hit
    }

    /// The modelled motor currents (mA, firmware sign), clamped to ±`limit_ma`; 0 when off.
    pub fn currents_ma(&self, limit_ma: f64) -> [f64; 2] {
        if !self.powered {
            return [0.0; 2];
        }
        self.joint.links.spring.currents_ma(
            self.joint.q_rad(),
            self.motors_rad(),
            self.torque_constant_nm_per_a,
            limit_ma,
        )
    }

    /// One noisy encoder count offset: `−N … N`, triangular for `N = 1` (¼, ½, ¼).
    pub fn noise_counts(&self, rng: &mut SplitMix64) -> i32 {
        let n = u64::from(self.config.encoder_noise_counts);
        if n == 0 {
            return 0;
        }
        (rng.below(n + 1) + rng.below(n + 1)) as i32 - n as i32
    }
}

/// What the position sensor's SSI word gives after the firmware's scaling
/// (`((d & 0x3FFC0) − 0x20000) >> 2`, ADV `encoder_reading`): the angle within one turn as
/// `16·c − 32768` for the 12-bit count `c`, i.e. `16·n` wrapped into `[−32768, 32752]` where
/// `n = sign·round(θ·4096/2π) + noise` (rounded to the nearest count; `sign` is how the sensor
/// is mounted: −1 for the motors, whose encoders read opposite to the host convention, +1 for
/// the shaft).
pub fn encoder_raw(angle_rad: f64, sign: i32, noise_counts: i32) -> i32 {
    let counts =
        libm::round(angle_rad * f64::from(SENSOR_COUNTS_PER_TURN) / core::f64::consts::TAU);
    // Angles beyond ±2^31 counts are not physical; saturate instead of overflowing.
    let n = (counts.clamp(-1e9, 1e9) as i64) * i64::from(sign) + i64::from(noise_counts);
    let c = (n + 2048).rem_euclid(i64::from(SENSOR_COUNTS_PER_TURN));
    (16 * c - 32768) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_raw_is_16_ticks_per_count_wrapped_to_one_turn() {
        let tick = core::f64::consts::TAU / 4096.0;
        assert_eq!(encoder_raw(0.0, 1, 0), 0);
        assert_eq!(encoder_raw(125.0 * tick, 1, 0), 2000);
        assert_eq!(encoder_raw(125.0 * tick, -1, 0), -2000);
        assert_eq!(encoder_raw(125.4 * tick, 1, 1), 2016);
        // Half a turn wraps to the bottom of the window; a full turn comes back to 0.
        assert_eq!(encoder_raw(2048.0 * tick, 1, 0), -32768);
        assert_eq!(encoder_raw(4096.0 * tick, 1, 0), 0);
        assert_eq!(encoder_raw(2047.0 * tick, 1, 0), 32752);
    }

    #[test]
    fn cube_spring_is_even_in_the_preset_and_stalls_at_the_current_limit() {
        let p = CubePlant::new(CubePlantConfig::default(), 1500.0).expect("valid");
        let s = p.joint().links.spring;
        assert_eq!(s.torque(0.1, 0.3), s.torque(0.1, -0.3));
        // 1500 mA: sinh(a·d) = 1.5·sinh(a·0.5752) → d ≈ 0.6354 rad.
        assert!(
            (s.preset_limit_rad - 0.6354).abs() < 1e-3,
            "{}",
            s.preset_limit_rad
        );
        let kt = CubePlantConfig::default_torque_constant(&QbmoveSpring::PAPER_EQ_87);
        assert!((kt - 0.5337).abs() < 1e-3, "{kt}");
    }

    #[test]
    fn motors_follow_targets_with_the_servo_time_and_hold_when_off() {
        let mut p = CubePlant::new(CubePlantConfig::default(), 1500.0).expect("valid");
        p.set_motor_targets([0.5, 0.1]);
        p.advance_to(0.2);
        assert_eq!(p.motors_rad(), [0.0, 0.0], "off: targets are ignored");
        p.set_powered(true);
        p.set_motor_targets([0.5, 0.1]);
        p.advance_to(0.3);
        // 95 % of the step 0.1 s after it started.
        let m = p.motors_rad();
        assert!(
            (m[0] - 0.95 * 0.5).abs() < 1e-9 && (m[1] - 0.95 * 0.1).abs() < 1e-9,
            "{m:?}"
        );
        p.advance_to(0.5);
        p.set_powered(false);
        let held = p.motors_rad();
        p.set_motor_targets([-1.0, -1.0]);
        p.advance_to(1.0);
        assert_eq!(p.motors_rad(), held);
        assert_eq!(p.currents_ma(1500.0), [0.0; 2]);
    }

    #[test]
    fn currents_reach_the_calibration_threshold_at_the_factory_preset() {
        let mut p = CubePlant::new(CubePlantConfig::default(), 1500.0).expect("valid");
        p.set_powered(true);
        let d = FACTORY_MAX_PRESET_RAD;
        p.set_motor_targets([-d, d]);
        p.advance_to(3.0);
        let i = p.currents_ma(1500.0);
        assert!(
            (i[0] - 1000.0).abs() < 5.0 && (i[1] + 1000.0).abs() < 5.0,
            "{i:?}"
        );
        assert!(p.shaft_rad().abs() < 1e-3);
    }

    #[test]
    fn an_impact_is_armed_by_each_activation_and_applied_once() {
        // A pulse of 1 N m for 68 ms, 0.1 s after each activation.
        let pulse = DisturbanceKind::Pulse {
            torque_nm: 1.0,
            duration_secs: 0.068,
        };
        let config = CubePlantConfig {
            encoder_noise_counts: 0,
            impact: Impact {
                at_secs: 0.1,
                joint: 0,
                kind: pulse,
            },
            ..CubePlantConfig::default()
        };
        let mut p = CubePlant::new(config, 1500.0).expect("valid");
        // Never powered: never hit, however long it runs.
        assert_eq!(p.advance_to(1.0), None);
        assert_eq!((p.activations(), p.armed_impact()), (0, None));
        assert_eq!(p.joint().qd_rad_per_sec(), 0.0);
        p.set_powered(true);
        p.set_powered(true);
        assert_eq!(p.activations(), 1, "on → on is not an activation");
        let armed = *p.armed_impact().expect("armed");
        assert_eq!(armed.activated_at_secs, 1.0);
        assert!((armed.impact.at_secs - 1.1).abs() < 1e-12, "{armed:?}");
        assert_eq!(armed.impact.kind, pulse);
        assert_eq!(p.advance_to(1.099), None);
        assert_eq!(p.joint().qd_rad_per_sec(), 0.0);
        // Applied as soon as the pulse has started: after 1 ms of it, q̇ ≈ τ·t/I.
        let hit = p.advance_to(1.101).expect("the pulse started");
        assert!(hit.applied && hit.activation == 1, "{hit:?}");
        let qd = p.joint().qd_rad_per_sec();
        assert!((qd - 1e-3 / 0.00326).abs() < 0.01, "{qd}");
        assert_eq!(p.advance_to(1.5), None, "once per activation");
        // Off (the pending or running impact stays armed), then on again: armed anew.
        p.set_powered(false);
        p.advance_to(2.0);
        p.set_powered(true);
        assert_eq!(p.activations(), 2);
        let again = *p.armed_impact().expect("armed");
        assert_eq!((again.activation, again.activated_at_secs), (2, 2.0));
        assert!(!again.applied);
        let hit = p.advance_to(2.2).expect("hit again");
        assert!((hit.impact.at_secs - 2.1).abs() < 1e-12, "{hit:?}");
    }

    #[test]
    fn without_an_impact_activations_arm_nothing() {
        let mut p = CubePlant::new(CubePlantConfig::default(), 1500.0).expect("valid");
        p.set_powered(true);
        assert_eq!(p.activations(), 1);
        assert_eq!(p.armed_impact(), None);
        assert_eq!(p.advance_to(1.0), None);
    }
}
