//! The free-time "hammer": the link as fast as possible at a given position, final time free
//! (Garabini et al., "Optimality Principles in Stiffness Control: The VSA Kick", ICRA 2012, §I
//! and the results it recalls from its ref. \[10\], "The VSA hammer", IROS 2011).
//!
//! All on the kick paper's model, eq. (1): `q̈ + ω²(q − θ) = 0`, `ω = √(k/m)`, start at rest
//! `x(0) = 0`, hit position `q(T) = 0` (eq. (3)), one switch of the motor (§II: "one switching
//! only … as done by humans when they … hammer a nail").
//!
//! # The hammer law (VSA, inputs θ and k)
//! `k = k_max if q̇·q̈ > 0 else k_min` — "stiff speed-up, soft slow down" (kick paper §I).
//!
//! **Correction (OCR / typesetting).** The kick paper prints the condition as `q·q̈ > 0`. That
//! lost a dot: D3.2.2 Remark 1 (after eq. (23)) writes the damping law (23) as
//! `k = k_max if q̈·q̇ < 0` and calls it "the opposite of the control law found \[12\] and \[6\]
//! where the objective was to maximize the link terminal speed", i.e. `k_max if q̇·q̈ > 0`; and
//! only the velocity form is "speed-up / slow-down". Simulation agrees: on the Fig. 6 joint the
//! printed `q·q̈` law keeps `k_min` during the throw (`q < 0`, `q̈ > 0`) and hits at 13.78 rad/s,
//! below even the constant-`k_max` SEA (22.21 rad/s), while `q̇·q̈` hits at 34.46 rad/s
//! (test `printed_q_qdd_law_does_worse`). [`Switching::AsPrinted`] keeps the printed form for
//! that comparison only.
//!
//! **Acceleration.** The law needs only the *sign* of `q̈`. It is taken from the spring, not
//! differentiated from velocity samples: `q̈ = −τ_e(q − θ)/I` (eq. (1); `τ_e = k(q − θ)` for
//! the linear spring), and for any restoring spring (`τ_e` odd, increasing: linear or the qbmove
//! of D3.2.2 eq. (87)) `sign q̈ = sign(θ − q)`, with `θ` the equilibrium being commanded in the
//! same step. This needs neither `I` nor `k`, has no sample lag (a finite difference of `q̇`
//! would lag one period, and at the throw `q̈` jumps), and is exact for the paper's frictionless
//! model; viscous friction `b q̇` (neglected) only shifts the `q̈ = 0` switch by `O(b)`.
//!
//! **Boundary.** Where `q̇ = 0` and `q̈ ≠ 0` (at rest at `t = 0`, at the turn of the backswing)
//! the link is about to speed up (`q̇(t⁺)·q̈ ≈ q̈² t > 0`), so the law takes `k_max` there:
//! kick paper Proposition 2, `u₂*(0) = k_max`.
//!
//! **The motor motion.** The hammer of ref. \[10\], as the kick paper recalls it in §IV (the
//! switching sequence `{S₂; S₁,₂}` of Theorem 1, with the free-time end): the motor holds the
//! back position `θ = −θ_max`; the link speeds up at `k_max` until it passes the equilibrium,
//! `q̈ = 0`, at `t_S₂ = (π/2)√(m/k_max)` (eq. (11)), slows down at `k_min`, and when it stops
//! (`q̇ = 0`; our reading of the free-time end: there `H ≡ 0`, so where `λ₂ = 0` also
//! `λ₁x₂ = 0`; the energy argument below agrees — the throw's deflection jump `2θ_max` adds
//! most energy where the deflection is largest) the motor throws to
//! `+θ_max` and the stiffness returns to `k_max` at the same instant (`S₁,₂`). This is
//! [`MotorReference::ThrowAtStop`]; [`MotorReference::Step`] is a throw at a fixed time (the
//! "same motor motion" for every law) and [`MotorReference::Hold`] a fixed equilibrium.
//!
//! **Hit speed** (energy, derived here; [`HammerSetup::predict`]). With `ρ = ω_max/ω_min`:
//! the backswing reaches `−θ_max` at speed `ω_max θ_max`, stops at `−θ_max(1 + ρ)` at
//! `t = π/(2ω_max) + π/(2ω_min)`; the throw leaves the deflection `−θ_max(2 + ρ)` at `k_max`,
//! and at `q = 0` (deflection `−θ_max`)
//!
//! `v_hit = ω_max θ_max √((2 + ρ)² − 1)`;
//!
//! a constant stiffness (SEA, `ρ = 1`, throw at its own stop `t = π/ω`) gives `2√2 ω θ_max`.
//! On the Fig. 6 values (`θ_max = π`, `ω_max = 2.5`, `ω_min = 1` rad/s) that is 34.459 rad/s
//! against 22.214 (constant `k_max`, +55.1 %) and 8.886 (constant `k_min`). Under one and the
//! same motor motion (the throw at the hammer's `t = π/5 + π/2`), a constant stiffness thrown
//! at phase `φ = ωt` hits at `2√2 ω θ_max |sin(φ/2)|`: 8.501 (`k_max`) and 7.917 (`k_min`).
//!
//! # The SEA with speed input, model (S): one switch reaches `4·u_max`
//! Kick paper Table I (S): `ẋ = [q̇, ω²(θ − q), u]`, `u = θ̇`, `|u| ≤ u_max`; Proposition 1,
//! eq. (8): `u = −u_max` on `[0, t₁)`, `+u_max` on `(t₁, T]`; §I: "a SEA performing a hammering
//! task can reach a speed up to four times that of the actuator's prime mover when using one
//! equilibrium position switching". Derivation ([`SeaSpeedModel::state_after_one_switch`]): in
//! the deflection `e = q − θ`, `ë = −ω²e` while `u` is constant, and `q̇ = ė + u`. From rest
//! with `u = −u_max`, `ė = u_max cos ωt`, so `q̇ = u_max(cos ωt − 1)`; switching `u` changes
//! `ė` by `−2u_max` and leaves `q̇` and `e` continuous. At `t ≥ t₁`:
//!
//! `q̇(t) = u_max (1 + cos ωt − 2 cos ω(t − t₁))` — Table I (S) "link final speed",
//!
//! `q(t) = (u_max/ω)(ω(t − 2t₁) + sin ωt − 2 sin ω(t − t₁))` — its zero is Table I (S)
//! "switching time" (eq. (9)).
//!
//! `q̇ ≤ 4u_max`, with equality iff `cos ωT = 1` and `cos ω(T − t₁) = −1`; the only such pair
//! with `q(T) = 0` and `0 < t₁ < T` is `t₁ = π/ω`, `T = 2π/ω`: the motor runs back for half a
//! period (the link swings back to `−π u_max/ω` with deflection 0 and relative speed `u_max`),
//! reverses exactly when the spring is relaxed (relative speed becomes `3u_max`), and half a
//! period later the link passes `q = 0` at exactly `4u_max` ([`SeaSpeedModel::free_time_plan`]).
//! "Up to": every other switch time gives less (the loss is quadratic: `t₁ = 1.01·π/ω` still
//! gives `3.9995·u_max`).

use crate::control::JointController;
use crate::error::{ConfigError, finite, non_negative, positive, stiffness_pair};
use crate::hal::{JointCommand, JointState};
use crate::integrate::Dynamics;
use core::f64::consts::PI;
use nalgebra::Vector3;

/// Which product of link quantities the hammer law switches on (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Switching {
    /// `k_max if q̇·q̈ > 0`: the law (D3.2.2 Remark 1; the kick paper's §I with the lost dot
    /// restored).
    SpeedAcceleration,
    /// `k_max if q·q̈ > 0`, as the kick paper's §I prints it, with `q` measured from
    /// `origin_rad` (the hit position). An OCR/typesetting error, kept to show that it does worse.
    AsPrinted {
        /// The position `q = 0` of the printed formula (rad).
        origin_rad: f64,
    },
}

/// The motor equilibrium `θ(t)` the hammer law commands (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MotorReference {
    /// A fixed equilibrium.
    Hold {
        /// `θ` (rad).
        equilibrium_rad: f64,
    },
    /// `θ = from_rad` before `at_secs`, `to_rad` from then on.
    Step {
        /// `θ` before the step (rad).
        from_rad: f64,
        /// `θ` after the step (rad).
        to_rad: f64,
        /// When it steps (s since the run's start).
        at_secs: f64,
    },
    /// The free-time hammer of ref. \[10\] (kick paper §IV, sequence `{S₂; S₁,₂}`): hold
    /// `back_rad` until the link, having moved towards it, stops (the first sample with
    /// `q̇·(back − throw) ≤ 0`); then `throw_rad`. Never throws if `back_rad = throw_rad`.
    ThrowAtStop {
        /// The backswing equilibrium, `−θ_max` (rad).
        back_rad: f64,
        /// The throw equilibrium, `+θ_max` (rad).
        throw_rad: f64,
    },
}

/// The free-time hammer law `k = k_max if q̇·q̈ > 0 else k_min` with the motor following a
/// [`MotorReference`], commanding `EquilibriumStiffness`. See the [module docs](self).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HammerLaw {
    /// Stiffness while the link slows down (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// Stiffness while the link speeds up (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// The motor equilibrium.
    pub reference: MotorReference,
    /// The switching product ([`Switching::SpeedAcceleration`] unless comparing with the
    /// printed form).
    pub switching: Switching,
    moved: bool,
    thrown: bool,
}

impl HammerLaw {
    /// A checked law: `0 < k_min ≤ k_max` (`k_min = k_max` is the SEA under the same motor
    /// motion), finite reference values, `at_secs ≥ 0`.
    pub fn new(
        k_min_nm_per_rad: f64,
        k_max_nm_per_rad: f64,
        reference: MotorReference,
    ) -> Result<Self, ConfigError> {
        stiffness_pair(k_min_nm_per_rad, k_max_nm_per_rad)?;
        match reference {
            MotorReference::Hold { equilibrium_rad } => {
                finite("equilibrium_rad", equilibrium_rad)?;
            }
            MotorReference::Step {
                from_rad,
                to_rad,
                at_secs,
            } => {
                finite("from_rad", from_rad)?;
                finite("to_rad", to_rad)?;
                non_negative("at_secs", at_secs)?;
            }
            MotorReference::ThrowAtStop {
                back_rad,
                throw_rad,
            } => {
                finite("back_rad", back_rad)?;
                finite("throw_rad", throw_rad)?;
            }
        }
        Ok(Self {
            k_min_nm_per_rad,
            k_max_nm_per_rad,
            reference,
            switching: Switching::SpeedAcceleration,
            moved: false,
            thrown: false,
        })
    }

    /// The same law switching on the printed `q·q̈` (`q` from `origin_rad`), for comparison.
    pub fn as_printed(self, origin_rad: f64) -> Result<Self, ConfigError> {
        finite("origin_rad", origin_rad)?;
        Ok(Self {
            switching: Switching::AsPrinted { origin_rad },
            ..self
        })
    }

    /// Whether the law selects `k_max` for the product `x·q̈` (`x = q̇` for the law): `x·q̈ > 0`,
    /// or `x = 0` with `q̈ ≠ 0` (about to speed up, see the [module docs](self)). Only the signs
    /// matter, so `accel` may be anything with the sign of `q̈` (e.g. `θ − q`).
    #[inline]
    pub fn is_stiff(x: f64, accel: f64) -> bool {
        x * accel > 0.0 || (x == 0.0 && accel != 0.0)
    }

    /// Whether a [`MotorReference::ThrowAtStop`] has thrown (false for the other references).
    pub fn has_thrown(&self) -> bool {
        self.thrown
    }

    /// The equilibrium for a sample at `t_secs` with link velocity `velocity_rad_per_sec`,
    /// advancing the throw detection.
    fn equilibrium_rad(&mut self, t_secs: f64, velocity_rad_per_sec: f64) -> f64 {
        match self.reference {
            MotorReference::Hold { equilibrium_rad } => equilibrium_rad,
            MotorReference::Step {
                from_rad,
                to_rad,
                at_secs,
            } => {
                if t_secs < at_secs {
                    from_rad
                } else {
                    to_rad
                }
            }
            MotorReference::ThrowAtStop {
                back_rad,
                throw_rad,
            } => {
                if !self.thrown {
                    let towards_back = velocity_rad_per_sec * (back_rad - throw_rad);
                    if towards_back > 0.0 {
                        self.moved = true;
                    } else if self.moved {
                        self.thrown = true;
                    }
                }
                if self.thrown { throw_rad } else { back_rad }
            }
        }
    }
}

impl JointController for HammerLaw {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        let t_secs = t_ns as f64 * 1e-9;
        let q = state.shaft_rad;
        let v = state.shaft_rad_per_sec;
        let theta = self.equilibrium_rad(t_secs, v);
        // sign q̈ = sign(θ − q) for a restoring spring, with the θ commanded now.
        let accel = theta - q;
        let x = match self.switching {
            Switching::SpeedAcceleration => v,
            Switching::AsPrinted { origin_rad } => q - origin_rad,
        };
        let stiffness_nm_per_rad = if Self::is_stiff(x, accel) {
            self.k_max_nm_per_rad
        } else {
            self.k_min_nm_per_rad
        };
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: theta,
            stiffness_nm_per_rad,
        }
    }
    fn reset(&mut self) {
        self.moved = false;
        self.thrown = false;
    }
}

/// The ideal hammer shot of the [module docs](self): link inertia and stiffness range, the motor
/// holding `−amplitude_rad` then throwing to `+amplitude_rad`, hit at `q = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HammerSetup {
    /// Link inertia `m` of eq. (1) (kg m²).
    pub inertia_kg_m2: f64,
    /// `θ_max` (rad).
    pub amplitude_rad: f64,
    /// `k_min` (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// `k_max` (N m/rad); `k_min = k_max` is the SEA.
    pub k_max_nm_per_rad: f64,
}

/// What [`HammerSetup::predict`] gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HammerPrediction {
    /// The `k_max → k_min` switch `S₂`, at `q̈ = 0`: `π/(2ω_max)`, kick paper eq. (11) (s).
    pub soften_at_secs: f64,
    /// The backswing's stop, where the motor throws and `k` returns to `k_max` (`S₁,₂`):
    /// `π/(2ω_max) + π/(2ω_min)` (s).
    pub throw_at_secs: f64,
    /// Where the backswing stops: `−θ_max(1 + ρ)` (rad).
    pub backswing_rad: f64,
    /// When the link passes `q = 0`: `throw_at + acos(1/(2 + ρ))/ω_max` (s).
    pub hit_at_secs: f64,
    /// Link speed at `q = 0`: `ω_max θ_max √((2 + ρ)² − 1)` (rad/s), the stroke's peak so far.
    pub hit_speed_rad_per_sec: f64,
}

impl HammerSetup {
    /// The closed form of the ideal (frictionless, exactly switched) shot under the hammer law
    /// with [`MotorReference::ThrowAtStop`] (derived in the [module docs](self)). Errors name
    /// the field: `inertia_kg_m2`, `amplitude_rad` positive, `0 < k_min ≤ k_max`.
    pub fn predict(&self) -> Result<HammerPrediction, ConfigError> {
        positive("inertia_kg_m2", self.inertia_kg_m2)?;
        positive("amplitude_rad", self.amplitude_rad)?;
        stiffness_pair(self.k_min_nm_per_rad, self.k_max_nm_per_rad)?;
        let w_max = libm::sqrt(self.k_max_nm_per_rad / self.inertia_kg_m2);
        let w_min = libm::sqrt(self.k_min_nm_per_rad / self.inertia_kg_m2);
        let rho = w_max / w_min;
        let a = self.amplitude_rad;
        let soften_at_secs = 0.5 * PI / w_max;
        let throw_at_secs = soften_at_secs + 0.5 * PI / w_min;
        Ok(HammerPrediction {
            soften_at_secs,
            throw_at_secs,
            backswing_rad: -a * (1.0 + rho),
            hit_at_secs: throw_at_secs + libm::acos(1.0 / (2.0 + rho)) / w_max,
            hit_speed_rad_per_sec: w_max * a * libm::sqrt((2.0 + rho) * (2.0 + rho) - 1.0),
        })
    }
}

/// The SEA with the motor speed as input, kick paper Table I model (S):
/// `ẋ = [q̇, ω²(θ − q), u]`, `x = [q, q̇, θ]`, `u = θ̇`, `|u| ≤ u_max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaSpeedModel {
    /// `ω = √(k/m)` (rad/s).
    pub natural_frequency_rad_per_sec: f64,
    /// `u_max`, the motor's top speed (rad/s).
    pub max_motor_speed_rad_per_sec: f64,
}

/// The state of [`SeaSpeedModel`] at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaSpeedState {
    /// Link position `q` (rad).
    pub position_rad: f64,
    /// Link speed `q̇` (rad/s).
    pub velocity_rad_per_sec: f64,
    /// Motor position `θ` (rad).
    pub motor_rad: f64,
}

/// The optimal one-switch plan of [`SeaSpeedModel::free_time_plan`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneSwitchPlan {
    /// Motor at `−u_max` until here, then `+u_max`: `t₁ = π/ω` (s).
    pub switch_time_secs: f64,
    /// The hit, `q(T) = 0`: `T = 2π/ω` (s).
    pub final_time_secs: f64,
    /// The link at the switch: `q(t₁) = −π u_max/ω` (rad), with the spring relaxed.
    pub backswing_rad: f64,
    /// The link speed at the hit: `4·u_max` (rad/s).
    pub final_speed_rad_per_sec: f64,
}

impl SeaSpeedModel {
    /// A checked model: `ω > 0`, `u_max > 0`.
    pub fn new(
        natural_frequency_rad_per_sec: f64,
        max_motor_speed_rad_per_sec: f64,
    ) -> Result<Self, ConfigError> {
        positive(
            "natural_frequency_rad_per_sec",
            natural_frequency_rad_per_sec,
        )?;
        positive("max_motor_speed_rad_per_sec", max_motor_speed_rad_per_sec)?;
        Ok(Self {
            natural_frequency_rad_per_sec,
            max_motor_speed_rad_per_sec,
        })
    }

    /// The state at `t_secs` from rest at 0 under eq. (8): `u = −u_max` before `switch_time_secs`,
    /// `+u_max` after (closed form derived in the [module docs](self); for `t < t₁`,
    /// `q̇ = u_max(cos ωt − 1)`, `q = u_max(sin ωt/ω − t)`, `θ = −u_max t`).
    pub fn state_after_one_switch(&self, switch_time_secs: f64, t_secs: f64) -> SeaSpeedState {
        let w = self.natural_frequency_rad_per_sec;
        let u = self.max_motor_speed_rad_per_sec;
        if t_secs < switch_time_secs {
            return SeaSpeedState {
                position_rad: u * (libm::sin(w * t_secs) / w - t_secs),
                velocity_rad_per_sec: u * (libm::cos(w * t_secs) - 1.0),
                motor_rad: -u * t_secs,
            };
        }
        let s = t_secs - switch_time_secs;
        let motor_rad = u * (t_secs - 2.0 * switch_time_secs);
        SeaSpeedState {
            position_rad: motor_rad + u / w * (libm::sin(w * t_secs) - 2.0 * libm::sin(w * s)),
            velocity_rad_per_sec: u * (1.0 + libm::cos(w * t_secs) - 2.0 * libm::cos(w * s)),
            motor_rad,
        }
    }

    /// Table I (S), "link final speed": `u_max(−2 cos ω(T − t₁) + cos ωT + 1)` (rad/s).
    pub fn final_speed(&self, switch_time_secs: f64, final_time_secs: f64) -> f64 {
        let w = self.natural_frequency_rad_per_sec;
        self.max_motor_speed_rad_per_sec
            * (-2.0 * libm::cos(w * (final_time_secs - switch_time_secs))
                + libm::cos(w * final_time_secs)
                + 1.0)
    }

    /// Table I (S), "switching time" (eq. (9), `q(T) = 0`): the residual
    /// `ω(T − 2t₁) − 2 sin ω(T − t₁) + sin ωT`, which is `ω q(T)/u_max` (dimensionless).
    pub fn switching_residual(&self, switch_time_secs: f64, final_time_secs: f64) -> f64 {
        let w = self.natural_frequency_rad_per_sec;
        w * (final_time_secs - 2.0 * switch_time_secs)
            - 2.0 * libm::sin(w * (final_time_secs - switch_time_secs))
            + libm::sin(w * final_time_secs)
    }

    /// The free-final-time optimum with one switch: `t₁ = π/ω`, `T = 2π/ω`, final speed
    /// `4·u_max` (kick paper §I; derivation in the [module docs](self)).
    pub fn free_time_plan(&self) -> OneSwitchPlan {
        let w = self.natural_frequency_rad_per_sec;
        let u = self.max_motor_speed_rad_per_sec;
        OneSwitchPlan {
            switch_time_secs: PI / w,
            final_time_secs: 2.0 * PI / w,
            backswing_rad: -PI * u / w,
            final_speed_rad_per_sec: 4.0 * u,
        }
    }
}

impl Dynamics for SeaSpeedModel {
    /// `[q, q̇, θ]`.
    type State = Vector3<f64>;
    /// The motor speed `u = θ̇` (rad/s), limited to `[−u_max, u_max]`.
    type Input = f64;
    fn derivative(&self, _t_secs: f64, x: &Vector3<f64>, u: &f64) -> Vector3<f64> {
        let w = self.natural_frequency_rad_per_sec;
        let u_max = self.max_motor_speed_rad_per_sec;
        Vector3::new(x[1], w * w * (x[2] - x[0]), u.max(-u_max).min(u_max))
    }
}

#[cfg(test)]
mod tests;
