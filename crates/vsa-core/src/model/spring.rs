//! Elastic transmissions: the spring between the motors and the link.
//!
//! A spring maps the deflection `φ = q − r` (link angle minus the motor-side equilibrium) and a
//! *stiffness input* `u` to the restoring torque `τ_e(φ, u)` on the link, so the link obeys
//! `I q̈ = −τ_e(φ, u) − b q̇ + τ_ext` (the convention of D3.2.2 eq. (87); D3.2.2 eq. (1)-(2)
//! write the driving torque `f = −τ_e`).
//!
//! What `u` is depends on the spring:
//! - [`LinearSpring`] is the ideal VSA of D3.2.2 §2 eq. (2): `τ_e = k (q − θ)` and the input *is*
//!   the stiffness `k` (N m/rad), set directly.
//! - [`QbmoveSpring`] is the antagonistic qbmove of D3.2.2 eq. (87): the input is the preset
//!   `d = (m1 − m2)/2` (rad, motor side).
//!
//! Every spring also gives its stiffness `σ = ∂τ_e/∂q` and the derivatives `∂τ_e/∂r = −σ` and
//! `∂τ_e/∂u` (needed by linearizations and optimal control).

use crate::error::{Allowed, ConfigError, positive};
use crate::hal::Interval;
use crate::math::{acosh, sinh_cosh};

/// An elastic transmission. See the [module docs](self) for the sign convention.
pub trait Spring {
    /// Restoring torque `τ_e(φ, u)` (N m) at deflection `φ = q − r` (rad) and input `u`.
    fn torque(&self, deflection_rad: f64, input: f64) -> f64;

    /// Stiffness `σ = ∂τ_e/∂q = ∂τ_e/∂φ` (N m/rad).
    fn stiffness(&self, deflection_rad: f64, input: f64) -> f64;

    /// The part of the torque that depends on the input only, computed once while the input is
    /// held (the linear spring's `k`; the qbmove's `2k·cosh(a·d)`), for
    /// [`torque_with`](Self::torque_with) in the integrator's inner loop.
    fn torque_coefficient(&self, input: f64) -> f64;

    /// `τ_e(φ, u)` from `c =` [`torque_coefficient`](Self::torque_coefficient)`(u)`.
    fn torque_with(&self, deflection_rad: f64, coefficient: f64) -> f64;

    /// Whether `τ_e = c·φ` exactly (so a step of the joint is an affine map of its state).
    fn is_linear(&self) -> bool {
        false
    }

    /// `(τ_e, σ)` together; implementations share the transcendental work.
    fn torque_and_stiffness(&self, deflection_rad: f64, input: f64) -> (f64, f64) {
        (
            self.torque(deflection_rad, input),
            self.stiffness(deflection_rad, input),
        )
    }

    /// `∂τ_e/∂r` (N m/rad): `−σ`, since `τ_e` depends on `q − r` only.
    fn d_torque_d_equilibrium(&self, deflection_rad: f64, input: f64) -> f64 {
        -self.stiffness(deflection_rad, input)
    }

    /// `∂τ_e/∂u`: for the qbmove the derivative with respect to the preset `d` (N m/rad); for
    /// the linear spring with respect to the stiffness `k` (rad, i.e. N m per N m/rad).
    fn d_torque_d_input(&self, deflection_rad: f64, input: f64) -> f64;

    /// Elastic potential energy `U(φ, u) = ∫₀^φ τ_e(s, u) ds` (J).
    fn energy(&self, deflection_rad: f64, input: f64) -> f64;

    /// The range of the input `u` the spring accepts.
    fn input_range(&self) -> Interval;

    /// The preset `d` (rad) that input `u` means, for a spring set by a preset (the qbmove:
    /// `d = u`); 0 for a spring set by its stiffness directly (the ideal linear VSA).
    fn preset_rad(&self, input: f64) -> f64;

    /// The input for preset `d` (rad), or `None` if the spring is not set by a preset.
    fn input_for_preset(&self, preset_rad: f64) -> Option<f64>;

    /// Stiffness at zero deflection for input `u` (N m/rad).
    fn stiffness_at_equilibrium(&self, input: f64) -> f64 {
        self.stiffness(0.0, input)
    }

    /// The input whose stiffness at zero deflection is `σ` (inverse of
    /// [`stiffness_at_equilibrium`](Self::stiffness_at_equilibrium)). Errors when `σ` is outside
    /// [`stiffness_range`](Self::stiffness_range) by more than rounding; the result is clamped
    /// into [`input_range`](Self::input_range).
    fn input_for_stiffness(&self, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError>;

    /// The range of stiffness at zero deflection over the input range (N m/rad).
    fn stiffness_range(&self) -> Interval {
        let r = self.input_range();
        Interval::new(
            self.stiffness_at_equilibrium(r.min),
            self.stiffness_at_equilibrium(r.max),
        )
    }
}

/// Relative slack allowed when inverting a stiffness at the end of the range (rounding).
const STIFFNESS_SLACK: f64 = 1e-9;

fn check_stiffness_in(range: Interval, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError> {
    let slack = STIFFNESS_SLACK * range.max.abs();
    if stiffness_nm_per_rad.is_finite()
        && stiffness_nm_per_rad >= range.min - slack
        && stiffness_nm_per_rad <= range.max + slack
    {
        Ok(range.clamp(stiffness_nm_per_rad))
    } else {
        Err(ConfigError::new(
            "stiffness_nm_per_rad",
            stiffness_nm_per_rad,
            Allowed::Range {
                min: range.min,
                max: range.max,
            },
        ))
    }
}

/// The ideal VSA spring of D3.2.2 §2, eq. (2): `τ_e = k (q − θ)`, with the stiffness `k` itself
/// as the input, `k ∈ [k_min, k_max]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpring {
    /// Minimum stiffness (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// Maximum stiffness (N m/rad).
    pub k_max_nm_per_rad: f64,
}

impl LinearSpring {
    /// The §2.4.1 simulation's range: `k ∈ [0.3, 1]` N m/rad.
    pub const PAPER_2_4_1: Self = Self {
        k_min_nm_per_rad: 0.3,
        k_max_nm_per_rad: 1.0,
    };

    /// A checked linear spring: `0 < k_min ≤ k_max`, both finite.
    pub fn new(k_min_nm_per_rad: f64, k_max_nm_per_rad: f64) -> Result<Self, ConfigError> {
        crate::error::stiffness_pair(k_min_nm_per_rad, k_max_nm_per_rad)?;
        Ok(Self {
            k_min_nm_per_rad,
            k_max_nm_per_rad,
        })
    }
}

impl Spring for LinearSpring {
    #[inline]
    fn torque(&self, deflection_rad: f64, input: f64) -> f64 {
        input * deflection_rad
    }
    #[inline]
    fn torque_coefficient(&self, input: f64) -> f64 {
        input
    }
    #[inline]
    fn torque_with(&self, deflection_rad: f64, coefficient: f64) -> f64 {
        coefficient * deflection_rad
    }
    fn is_linear(&self) -> bool {
        true
    }
    #[inline]
    fn stiffness(&self, _deflection_rad: f64, input: f64) -> f64 {
        input
    }
    #[inline]
    fn torque_and_stiffness(&self, deflection_rad: f64, input: f64) -> (f64, f64) {
        (input * deflection_rad, input)
    }
    fn d_torque_d_input(&self, deflection_rad: f64, _input: f64) -> f64 {
        deflection_rad
    }
    fn energy(&self, deflection_rad: f64, input: f64) -> f64 {
        0.5 * input * deflection_rad * deflection_rad
    }
    fn input_range(&self) -> Interval {
        Interval::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad)
    }
    fn preset_rad(&self, _input: f64) -> f64 {
        0.0
    }
    fn input_for_preset(&self, _preset_rad: f64) -> Option<f64> {
        None
    }
    fn input_for_stiffness(&self, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError> {
        check_stiffness_in(self.input_range(), stiffness_nm_per_rad)
    }
}

/// The qbmove maker pro's antagonistic spring, D3.2.2 §4.7 eq. (87):
///
/// `τ_e = 2k·cosh(a·d)·sinh(a·(q − r)) + m·(q − r)`,
///
/// with `a = 6.7328 rad⁻¹`, `k = 0.0222 N m`, `m = 0.5 N m/rad`, `r = (m1 + m2)/2` and the preset
/// `d = (m1 − m2)/2` as the input. The first term is the two antagonistic springs
/// `k·sinh(a(φ − d)) + k·sinh(a(φ + d))` summed; `m` is that cube's extra linear spring.
/// Its stiffness is `σ = 2ak·cosh(a·d)·cosh(a·φ) + m`, so at zero deflection
/// `σ₀(d) = 2ak·cosh(a·d) + m` ∈ [0.799, 7.69] N m/rad for `d ∈ [0, 0.575]` rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QbmoveSpring {
    /// `a` (1/rad).
    pub a_per_rad: f64,
    /// `k` (N m).
    pub k_nm: f64,
    /// `m` (N m/rad).
    pub m_nm_per_rad: f64,
    /// The largest preset the device allows (rad): 3000 wire ticks at resolution 1 by default
    /// (`3000·π/16384 = 0.5752` rad); calibration changes it.
    pub preset_max_rad: f64,
}

impl QbmoveSpring {
    /// The preset maximum of a factory qbmove: 3000 ticks at 32768 ticks per turn (rad).
    pub const DEFAULT_PRESET_MAX_RAD: f64 = 3000.0 * core::f64::consts::PI / 16384.0;

    /// The constants of D3.2.2 eq. (87).
    pub const PAPER_EQ_87: Self = Self {
        a_per_rad: 6.7328,
        k_nm: 0.0222,
        m_nm_per_rad: 0.5,
        preset_max_rad: Self::DEFAULT_PRESET_MAX_RAD,
    };

    /// A checked qbmove spring (all constants finite, `a, k, preset_max > 0`, `m ≥ 0`).
    pub fn new(
        a_per_rad: f64,
        k_nm: f64,
        m_nm_per_rad: f64,
        preset_max_rad: f64,
    ) -> Result<Self, ConfigError> {
        positive("a_per_rad", a_per_rad)?;
        positive("k_nm", k_nm)?;
        crate::error::non_negative("m_nm_per_rad", m_nm_per_rad)?;
        positive("preset_max_rad", preset_max_rad)?;
        Ok(Self {
            a_per_rad,
            k_nm,
            m_nm_per_rad,
            preset_max_rad,
        })
    }
}

impl Spring for QbmoveSpring {
    #[inline]
    fn torque(&self, deflection_rad: f64, input: f64) -> f64 {
        self.torque_with(deflection_rad, self.torque_coefficient(input))
    }
    #[inline]
    fn torque_coefficient(&self, input: f64) -> f64 {
        2.0 * self.k_nm * sinh_cosh(self.a_per_rad * input).1
    }
    /// `c·sinh(a·φ) + m·φ`, with `sinh` from one `exp`: `(eˣ − e⁻ˣ)/2`. Its absolute error near
    /// `φ = 0` is ~1e-16 N m, far below any torque that matters; the stiffness and energy use
    /// the `expm1` form, accurate relative to their value.
    #[inline]
    fn torque_with(&self, deflection_rad: f64, coefficient: f64) -> f64 {
        let e = libm::exp(self.a_per_rad * deflection_rad);
        coefficient * 0.5 * (e - 1.0 / e) + self.m_nm_per_rad * deflection_rad
    }
    #[inline]
    fn stiffness(&self, deflection_rad: f64, input: f64) -> f64 {
        self.torque_and_stiffness(deflection_rad, input).1
    }
    #[inline]
    fn torque_and_stiffness(&self, deflection_rad: f64, input: f64) -> (f64, f64) {
        let (_, ch_d) = sinh_cosh(self.a_per_rad * input);
        let (sh_p, ch_p) = sinh_cosh(self.a_per_rad * deflection_rad);
        let two_k_ch = 2.0 * self.k_nm * ch_d;
        (
            two_k_ch * sh_p + self.m_nm_per_rad * deflection_rad,
            self.a_per_rad * two_k_ch * ch_p + self.m_nm_per_rad,
        )
    }
    fn d_torque_d_input(&self, deflection_rad: f64, input: f64) -> f64 {
        let (sh_d, _) = sinh_cosh(self.a_per_rad * input);
        let (sh_p, _) = sinh_cosh(self.a_per_rad * deflection_rad);
        2.0 * self.a_per_rad * self.k_nm * sh_d * sh_p
    }
    fn energy(&self, deflection_rad: f64, input: f64) -> f64 {
        let (_, ch_d) = sinh_cosh(self.a_per_rad * input);
        let (sh_half, _) = sinh_cosh(0.5 * self.a_per_rad * deflection_rad);
        // cosh(aφ) − 1 = 2 sinh²(aφ/2), exact near φ = 0.
        2.0 * self.k_nm * ch_d * 2.0 * sh_half * sh_half / self.a_per_rad
            + 0.5 * self.m_nm_per_rad * deflection_rad * deflection_rad
    }
    fn input_range(&self) -> Interval {
        Interval::new(0.0, self.preset_max_rad)
    }
    fn preset_rad(&self, input: f64) -> f64 {
        input
    }
    fn input_for_preset(&self, preset_rad: f64) -> Option<f64> {
        Some(preset_rad)
    }
    fn input_for_stiffness(&self, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError> {
        let s = check_stiffness_in(self.stiffness_range(), stiffness_nm_per_rad)?;
        let c = (s - self.m_nm_per_rad) / (2.0 * self.a_per_rad * self.k_nm);
        let d = if c <= 1.0 {
            0.0
        } else {
            acosh(c) / self.a_per_rad
        };
        Ok(self.input_range().clamp(d))
    }
}

/// A spring chosen at run time (configuration files, the CLI): either model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SpringModel {
    /// [`LinearSpring`].
    Linear(LinearSpring),
    /// [`QbmoveSpring`].
    Qbmove(QbmoveSpring),
}

macro_rules! dispatch {
    ($self:ident, $s:ident => $e:expr) => {
        match $self {
            SpringModel::Linear($s) => $e,
            SpringModel::Qbmove($s) => $e,
        }
    };
}

impl Spring for SpringModel {
    #[inline]
    fn torque(&self, deflection_rad: f64, input: f64) -> f64 {
        dispatch!(self, s => s.torque(deflection_rad, input))
    }
    #[inline]
    fn torque_coefficient(&self, input: f64) -> f64 {
        dispatch!(self, s => s.torque_coefficient(input))
    }
    #[inline]
    fn torque_with(&self, deflection_rad: f64, coefficient: f64) -> f64 {
        dispatch!(self, s => s.torque_with(deflection_rad, coefficient))
    }
    fn is_linear(&self) -> bool {
        dispatch!(self, s => s.is_linear())
    }
    #[inline]
    fn stiffness(&self, deflection_rad: f64, input: f64) -> f64 {
        dispatch!(self, s => s.stiffness(deflection_rad, input))
    }
    #[inline]
    fn torque_and_stiffness(&self, deflection_rad: f64, input: f64) -> (f64, f64) {
        dispatch!(self, s => s.torque_and_stiffness(deflection_rad, input))
    }
    fn d_torque_d_input(&self, deflection_rad: f64, input: f64) -> f64 {
        dispatch!(self, s => s.d_torque_d_input(deflection_rad, input))
    }
    fn energy(&self, deflection_rad: f64, input: f64) -> f64 {
        dispatch!(self, s => s.energy(deflection_rad, input))
    }
    fn input_range(&self) -> Interval {
        dispatch!(self, s => s.input_range())
    }
    fn preset_rad(&self, input: f64) -> f64 {
        dispatch!(self, s => s.preset_rad(input))
    }
    fn input_for_preset(&self, preset_rad: f64) -> Option<f64> {
        dispatch!(self, s => s.input_for_preset(preset_rad))
    }
    fn input_for_stiffness(&self, stiffness_nm_per_rad: f64) -> Result<f64, ConfigError> {
        dispatch!(self, s => s.input_for_stiffness(stiffness_nm_per_rad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn qbmove_matches_eq_87_and_the_two_spring_sum() {
        let s = QbmoveSpring::PAPER_EQ_87;
        for &(phi, d) in &[(0.0, 0.0), (0.1, 0.2), (-0.4, 0.5), (0.7, 0.0)] {
            let eq87 = 2.0 * 0.0222 * libm::cosh(6.7328 * d) * libm::sinh(6.7328 * phi) + 0.5 * phi;
            let two = 0.0222 * libm::sinh(6.7328 * (phi - d))
                + 0.0222 * libm::sinh(6.7328 * (phi + d))
                + 0.5 * phi;
            assert!(close(s.torque(phi, d), eq87, 1e-14), "{phi} {d}");
            assert!(close(s.torque(phi, d), two, 1e-13), "{phi} {d}");
        }
    }

    #[test]
    fn qbmove_stiffness_range_matches_fact_sheet() {
        // qbmove-protocol.md §7: at p = 0 the springs give 0.30 N m/rad, + m = 0.80;
        // at 3000 ticks 7.19 + 0.5.
        let r = QbmoveSpring::PAPER_EQ_87.stiffness_range();
        assert!(close(r.min, 0.2989 + 0.5, 1e-3), "{r:?}");
        assert!(close(r.max, 7.19 + 0.5, 0.01), "{r:?}");
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let springs = [
            SpringModel::Qbmove(QbmoveSpring::PAPER_EQ_87),
            SpringModel::Linear(LinearSpring::PAPER_2_4_1),
        ];
        for s in springs {
            for &(phi, u) in &[(0.05, 0.3), (-0.3, 0.45), (0.2, 0.9)] {
                let h = 1e-6;
                let dq = (s.torque(phi + h, u) - s.torque(phi - h, u)) / (2.0 * h);
                let du = (s.torque(phi, u + h) - s.torque(phi, u - h)) / (2.0 * h);
                let de = (s.energy(phi + h, u) - s.energy(phi - h, u)) / (2.0 * h);
                assert!(close(s.stiffness(phi, u), dq, 1e-6 * dq.abs().max(1.0)));
                assert!(close(
                    s.d_torque_d_input(phi, u),
                    du,
                    1e-6 * du.abs().max(1.0)
                ));
                assert!(close(
                    s.d_torque_d_equilibrium(phi, u),
                    -dq,
                    1e-6 * dq.abs().max(1.0)
                ));
                assert!(close(s.torque(phi, u), de, 1e-6));
            }
        }
    }

    #[test]
    fn inverse_stiffness_round_trips_and_rejects_out_of_range() {
        let s = QbmoveSpring::PAPER_EQ_87;
        for &sigma in &[0.8, 1.0, 3.0, 7.0] {
            let d = s.input_for_stiffness(sigma).expect("in range");
            assert!(close(s.stiffness_at_equilibrium(d), sigma, 1e-12));
        }
        let r = s.stiffness_range();
        assert_eq!(s.input_for_stiffness(r.max).expect("max"), s.preset_max_rad);
        let e = s.input_for_stiffness(0.3).expect_err("below range");
        assert_eq!(e.field, "stiffness_nm_per_rad");
        assert!(LinearSpring::new(1.0, 0.3).is_err());
        assert!(LinearSpring::new(f64::NAN, 0.3).is_err());
    }
}
