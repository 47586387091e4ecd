//! State-dependent joint torques: friction, parallel springs and joint-limit contacts, as hooks a
//! plant evaluates at every RK4 stage (so they act *inside* a step, not once per control period).
//!
//! A hook adds its torques `τ(t, q, q̇)` into the right-hand side of the joint equations, with
//! the driving sign: a positive torque drives `q` up, i.e. the 1-DoF joint becomes
//! `I q̈ = −τ_e(q − r, u) − b q̇ + τ_ext + τ(t, q, q̇)` and the arm
//! `M(q) q̈ + C q̇ + G = −τ_e − B q̇ + τ_ext + τ(t, q, q̇)`. It also adds its Jacobians `∂τ/∂q`
//! and `∂τ/∂q̇`, for linearizations and implicit methods.
//!
//! Hooks compose as pairs (`(A, B)`, nested for more), and `()` is the hook that does nothing,
//! with [`StateTorque::NONE`] true so that a plant can skip the call at compile time.
//!
//! # RK4 and stiff hooks
//! A hook's Jacobians add to the plant's: a parallel spring or a contact stiffness `k` raises
//! the fastest natural frequency to `√((σ_max + k)/I)`, which the step must keep within
//! [`crate::integrate::check_step`]'s bound; a slope `∂τ/∂q̇ = −β` acts as a viscous damping
//! `β`, whose decay rate `β/I` must keep `h β / I ≤ 2.78` (RK4's stability limit on the negative
//! real axis). For [`CoulombFriction`] the slope at rest is `β = F / v_s`.

// Per-joint loops mirror the formulas' subscripts (τ_i, F_i, k_i).
#![allow(clippy::needless_range_loop)]

use crate::error::{Allowed, ConfigError, finite, non_negative, positive};
use nalgebra::{SMatrix, SVector};

/// A joint torque that depends on the time and the joint state, evaluated at every RK4 stage.
///
/// See the [module docs](self) for the sign convention and the composition of hooks.
pub trait StateTorque<const N: usize> {
    /// True only for the do-nothing hook `()`, so a plant can skip it at compile time
    /// (`if !H::NONE { … }`).
    const NONE: bool = false;

    /// Add this hook's joint torques at `(t, q, q̇)` into `tau` (N m; positive drives `q` up).
    fn add_torque(
        &self,
        t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    );

    /// Add `∂τ/∂q` into `d_q` (N m/rad) and `∂τ/∂q̇` into `d_qd` (N m s/rad) at `(t, q, q̇)`;
    /// entry `(i, k)` is `∂τ_i/∂x_k`. Where `τ` is not differentiable (a contact's onset) the
    /// one-sided derivative of the branch [`add_torque`](Self::add_torque) takes is added.
    fn add_jacobian(
        &self,
        t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        d_q: &mut SMatrix<f64, N, N>,
        d_qd: &mut SMatrix<f64, N, N>,
    );

    /// Check the parameters (finite, in range) for a plant of `N` joints; the error names the
    /// offending field. Constructors call it, so this matters for hooks built field by field.
    fn validate(&self) -> Result<(), ConfigError>;
}

/// The hook that adds nothing.
impl<const N: usize> StateTorque<N> for () {
    const NONE: bool = true;

    #[inline]
    fn add_torque(&self, _: f64, _: &SVector<f64, N>, _: &SVector<f64, N>, _: &mut [f64; N]) {}

    #[inline]
    fn add_jacobian(
        &self,
        _: f64,
        _: &SVector<f64, N>,
        _: &SVector<f64, N>,
        _: &mut SMatrix<f64, N, N>,
        _: &mut SMatrix<f64, N, N>,
    ) {
    }

    fn validate(&self) -> Result<(), ConfigError> {
        Ok(())
    }
}

/// Two hooks together: their torques and Jacobians add. Nest pairs for more (`(A, (B, C))`).
impl<const N: usize, A: StateTorque<N>, B: StateTorque<N>> StateTorque<N> for (A, B) {
    const NONE: bool = A::NONE && B::NONE;

    #[inline]
    fn add_torque(
        &self,
        t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    ) {
        if !A::NONE {
            self.0.add_torque(t_secs, q, qd, tau);
        }
        if !B::NONE {
            self.1.add_torque(t_secs, q, qd, tau);
        }
    }

    fn add_jacobian(
        &self,
        t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        d_q: &mut SMatrix<f64, N, N>,
        d_qd: &mut SMatrix<f64, N, N>,
    ) {
        if !A::NONE {
            self.0.add_jacobian(t_secs, q, qd, d_q, d_qd);
        }
        if !B::NONE {
            self.1.add_jacobian(t_secs, q, qd, d_q, d_qd);
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        self.0.validate()?;
        self.1.validate()
    }
}

/// Default regularization speed `v_s` of [`CoulombFriction`] (rad/s).
pub const DEFAULT_SMOOTHING_RAD_PER_S: f64 = 0.01;

/// Regularized Coulomb friction in every joint: `τ_i = −F_i tanh(q̇_i / v_s)`.
///
/// - `F_i` ([`coulomb_nm`](Self::coulomb_nm), N m, `≥ 0`, no default): the friction torque of
///   joint `i` while it slides.
/// - `v_s` ([`smoothing_rad_per_s`](Self::smoothing_rad_per_s), rad/s, `> 0`, default
///   [`DEFAULT_SMOOTHING_RAD_PER_S`] = 0.01): the speed over which the torque goes from `−F_i`
///   to `F_i`.
///
/// **Why regularized.** The ideal model `−F_i sign(q̇_i)` is discontinuous at `q̇_i = 0`: a
/// fixed-step RK4 straddling a velocity reversal drops to first order (or chatters), and the
/// Jacobian is undefined there. The `tanh` is smooth, so RK4 keeps its order wherever the step
/// resolves `v_s`, and `∂τ_i/∂q̇_i = −(F_i / v_s)(1 − tanh²(q̇_i / v_s))` exists everywhere. It
/// departs from the ideal model by `F_i (1 − tanh(|q̇_i| / v_s)) = 2 F_i / (e^{2|q̇_i|/v_s} + 1)`:
/// below 0.5 % of `F_i` once `|q̇_i| ≥ 3 v_s` (2/(e⁶ + 1) ≈ 0.0049), falling by `e²` per further
/// `v_s`. The price: no true stiction (a joint under a steady load `|τ_load| < F_i` creeps at
/// `v_s atanh(τ_load / F_i)` instead of sticking), and near rest the friction is a viscous
/// damping `F_i / v_s`, whose rate `F_i / (v_s I)` must stay within RK4's stability limit (see
/// the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoulombFriction<const N: usize> {
    /// Friction torque `F_i` of each joint while sliding (N m, `≥ 0`).
    pub coulomb_nm: [f64; N],
    /// Regularization speed `v_s` (rad/s, `> 0`; default [`DEFAULT_SMOOTHING_RAD_PER_S`]).
    pub smoothing_rad_per_s: f64,
}

impl<const N: usize> CoulombFriction<N> {
    /// Checked friction of `coulomb_nm[i]` (N m, `≥ 0`) in joint `i`, regularized over
    /// `smoothing_rad_per_s` (rad/s, `> 0`).
    pub fn new(coulomb_nm: [f64; N], smoothing_rad_per_s: f64) -> Result<Self, ConfigError> {
        let f = Self {
            coulomb_nm,
            smoothing_rad_per_s,
        };
        f.validate()?;
        Ok(f)
    }

    /// Checked friction of `coulomb_nm[i]` (N m) with the default regularization speed
    /// [`DEFAULT_SMOOTHING_RAD_PER_S`].
    pub fn with_default_smoothing(coulomb_nm: [f64; N]) -> Result<Self, ConfigError> {
        Self::new(coulomb_nm, DEFAULT_SMOOTHING_RAD_PER_S)
    }
}

impl<const N: usize> StateTorque<N> for CoulombFriction<N> {
    fn add_torque(
        &self,
        _t_secs: f64,
        _q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    ) {
        for i in 0..N {
            tau[i] -= self.coulomb_nm[i] * libm::tanh(qd[i] / self.smoothing_rad_per_s);
        }
    }

    fn add_jacobian(
        &self,
        _t_secs: f64,
        _q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        _d_q: &mut SMatrix<f64, N, N>,
        d_qd: &mut SMatrix<f64, N, N>,
    ) {
        let v_s = self.smoothing_rad_per_s;
        for i in 0..N {
            let th = libm::tanh(qd[i] / v_s);
            d_qd[(i, i)] -= self.coulomb_nm[i] / v_s * (1.0 - th * th);
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        for &f in &self.coulomb_nm {
            non_negative("coulomb_nm", f)?;
        }
        positive("smoothing_rad_per_s", self.smoothing_rad_per_s)?;
        Ok(())
    }
}

/// A linear spring in parallel with each joint's VSA: `τ_i = −k_i (q_i − q0_i)`.
///
/// Parallel elastic actuation (PEA, as in D3.2.2 §3): a fixed spring between link and base
/// that carries part of the load (gravity, the mean of a periodic motion), so the VSA's series
/// spring and motors work around it. The joint's total stiffness becomes `σ + k_i`.
///
/// - `k_i` ([`stiffness_nm_per_rad`](Self::stiffness_nm_per_rad), N m/rad, `≥ 0`, no default;
///   0 leaves joint `i` without a parallel spring).
/// - `q0_i` ([`rest_rad`](Self::rest_rad), rad, finite, no default): the link angle at which
///   the spring is relaxed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParallelSpring<const N: usize> {
    /// Stiffness `k_i` of each joint's parallel spring (N m/rad, `≥ 0`).
    pub stiffness_nm_per_rad: [f64; N],
    /// Rest angle `q0_i` of each joint's parallel spring (rad).
    pub rest_rad: [f64; N],
}

impl<const N: usize> ParallelSpring<N> {
    /// Checked parallel springs of stiffness `stiffness_nm_per_rad[i]` (N m/rad, `≥ 0`),
    /// relaxed at `rest_rad[i]` (rad, finite).
    pub fn new(stiffness_nm_per_rad: [f64; N], rest_rad: [f64; N]) -> Result<Self, ConfigError> {
        let s = Self {
            stiffness_nm_per_rad,
            rest_rad,
        };
        s.validate()?;
        Ok(s)
    }
}

impl<const N: usize> StateTorque<N> for ParallelSpring<N> {
    fn add_torque(
        &self,
        _t_secs: f64,
        q: &SVector<f64, N>,
        _qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    ) {
        for i in 0..N {
            tau[i] -= self.stiffness_nm_per_rad[i] * (q[i] - self.rest_rad[i]);
        }
    }

    fn add_jacobian(
        &self,
        _t_secs: f64,
        _q: &SVector<f64, N>,
        _qd: &SVector<f64, N>,
        d_q: &mut SMatrix<f64, N, N>,
        _d_qd: &mut SMatrix<f64, N, N>,
    ) {
        for i in 0..N {
            d_q[(i, i)] -= self.stiffness_nm_per_rad[i];
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        for &k in &self.stiffness_nm_per_rad {
            non_negative("stiffness_nm_per_rad", k)?;
        }
        for &q0 in &self.rest_rad {
            finite("rest_rad", q0)?;
        }
        Ok(())
    }
}

/// Penalty contacts at the joint limits `[lower_i, upper_i]`: beyond a limit, a spring-damper
/// (Kelvin–Voigt) pushes the joint back, and it never pulls.
///
/// With the penetration `p_i = q_i − upper_i > 0` beyond the upper limit,
/// `τ_i = min(0, −k_c p_i − b_c q̇_i)`; with `p_i = lower_i − q_i > 0` beyond the lower limit,
/// `τ_i = max(0, k_c p_i − b_c q̇_i)`; inside the limits (and at them) `τ_i = 0`. The clamp
/// stops the damper from pulling the joint into the stop while it leaves (the torque would
/// otherwise hold the link at the wall: a sticky contact).
///
/// - `lower_i`, `upper_i` ([`lower_rad`](Self::lower_rad), [`upper_rad`](Self::upper_rad), rad,
///   `lower_i ≤ upper_i`, no default): the limits; `−∞` / `+∞` leave that side free.
/// - `k_c` ([`stiffness_nm_per_rad`](Self::stiffness_nm_per_rad), N m/rad, `> 0`, no default):
///   the stop's stiffness; the steady penetration under a load `τ` is `τ / k_c`, and the
///   contact's natural frequency `√((σ + k_c)/I)` must stay within the step's RK4 bound.
/// - `b_c` ([`damping_nm_s_per_rad`](Self::damping_nm_s_per_rad), N m s/rad, `≥ 0`, no
///   default): the stop's damping, which sets how much energy an impact loses.
///
/// The torque jumps by `b_c |q̇_i|` at the onset of contact (the damper acts at once on
/// entry), so a step that contains an onset is only first-order accurate; a caller can locate
/// it with [`crate::integrate::rk4_step_located`] and the mode `(q_i > upper_i, q_i < lower_i)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimitContact<const N: usize> {
    /// Lower limit `lower_i` of each joint (rad; `−∞` for none).
    pub lower_rad: [f64; N],
    /// Upper limit `upper_i` of each joint (rad; `+∞` for none).
    pub upper_rad: [f64; N],
    /// Contact stiffness `k_c` (N m/rad, `> 0`).
    pub stiffness_nm_per_rad: f64,
    /// Contact damping `b_c` (N m s/rad, `≥ 0`).
    pub damping_nm_s_per_rad: f64,
}

impl<const N: usize> JointLimitContact<N> {
    /// Checked contacts at `[lower_rad[i], upper_rad[i]]` (rad, `lower ≤ upper`, infinite only
    /// outwards), of stiffness `stiffness_nm_per_rad` (N m/rad, `> 0`) and damping
    /// `damping_nm_s_per_rad` (N m s/rad, `≥ 0`).
    pub fn new(
        lower_rad: [f64; N],
        upper_rad: [f64; N],
        stiffness_nm_per_rad: f64,
        damping_nm_s_per_rad: f64,
    ) -> Result<Self, ConfigError> {
        let c = Self {
            lower_rad,
            upper_rad,
            stiffness_nm_per_rad,
            damping_nm_s_per_rad,
        };
        c.validate()?;
        Ok(c)
    }

    /// Joint `i`'s contact torque and its two partial derivatives `(τ_i, ∂τ_i/∂q_i, ∂τ_i/∂q̇_i)`.
    fn joint(&self, i: usize, q: f64, qd: f64) -> (f64, f64, f64) {
        let (k, b) = (self.stiffness_nm_per_rad, self.damping_nm_s_per_rad);
        if q > self.upper_rad[i] {
            let tau = -k * (q - self.upper_rad[i]) - b * qd;
            if tau < 0.0 {
                return (tau, -k, -b);
            }
        } else if q < self.lower_rad[i] {
            let tau = k * (self.lower_rad[i] - q) - b * qd;
            if tau > 0.0 {
                return (tau, -k, -b);
            }
        }
        (0.0, 0.0, 0.0)
    }
}

impl<const N: usize> StateTorque<N> for JointLimitContact<N> {
    fn add_torque(
        &self,
        _t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &mut [f64; N],
    ) {
        for i in 0..N {
            tau[i] += self.joint(i, q[i], qd[i]).0;
        }
    }

    fn add_jacobian(
        &self,
        _t_secs: f64,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        d_q: &mut SMatrix<f64, N, N>,
        d_qd: &mut SMatrix<f64, N, N>,
    ) {
        for i in 0..N {
            let (_, dq, dqd) = self.joint(i, q[i], qd[i]);
            d_q[(i, i)] += dq;
            d_qd[(i, i)] += dqd;
        }
    }

    fn validate(&self) -> Result<(), ConfigError> {
        for i in 0..N {
            let (lo, hi) = (self.lower_rad[i], self.upper_rad[i]);
            if lo != f64::NEG_INFINITY {
                finite("lower_rad", lo)?;
            }
            if hi != f64::INFINITY {
                finite("upper_rad", hi)?;
            }
            if lo > hi {
                return Err(ConfigError::new(
                    "lower_rad",
                    lo,
                    Allowed::AtMost {
                        max: hi,
                        reason: "a joint's lower limit must not exceed its upper limit",
                    },
                ));
            }
        }
        positive("stiffness_nm_per_rad", self.stiffness_nm_per_rad)?;
        non_negative("damping_nm_s_per_rad", self.damping_nm_s_per_rad)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    type V = Vector2<f64>;

    fn torque<H: StateTorque<2>>(h: &H, q: V, qd: V) -> [f64; 2] {
        let mut tau = [0.0; 2];
        h.add_torque(0.0, &q, &qd, &mut tau);
        tau
    }

    fn jacobian<H: StateTorque<2>>(h: &H, q: V, qd: V) -> (Matrix2<f64>, Matrix2<f64>) {
        let (mut d_q, mut d_qd) = (Matrix2::zeros(), Matrix2::zeros());
        h.add_jacobian(0.0, &q, &qd, &mut d_q, &mut d_qd);
        (d_q, d_qd)
    }

    /// Central differences of `add_torque` in `q` and `q̇` (step `eps`), against `add_jacobian`,
    /// relative to `scale`.
    fn check_jacobian<H: StateTorque<2>>(h: &H, q: V, qd: V, eps: f64, scale: f64) {
        let (d_q, d_qd) = jacobian(h, q, qd);
        for k in 0..2 {
            let e = V::ith(k, eps);
            let (tq_p, tq_m) = (torque(h, q + e, qd), torque(h, q - e, qd));
            let (tv_p, tv_m) = (torque(h, q, qd + e), torque(h, q, qd - e));
            for i in 0..2 {
                let fd_q = (tq_p[i] - tq_m[i]) / (2.0 * eps);
                let fd_qd = (tv_p[i] - tv_m[i]) / (2.0 * eps);
                assert!(
                    (fd_q - d_q[(i, k)]).abs() <= 1e-6 * scale,
                    "∂τ_{i}/∂q_{k} at q = {q}, q̇ = {qd}: {} vs differences {fd_q}",
                    d_q[(i, k)]
                );
                assert!(
                    (fd_qd - d_qd[(i, k)]).abs() <= 1e-6 * scale,
                    "∂τ_{i}/∂q̇_{k} at q = {q}, q̇ = {qd}: {} vs differences {fd_qd}",
                    d_qd[(i, k)]
                );
            }
        }
    }

    fn friction() -> CoulombFriction<2> {
        CoulombFriction::new([0.2, 0.05], 0.01).expect("valid")
    }

    fn spring() -> ParallelSpring<2> {
        ParallelSpring::new([0.5, 2.0], [0.1, -0.3]).expect("valid")
    }

    fn contact() -> JointLimitContact<2> {
        JointLimitContact::new([-1.0, -0.5], [1.0, 0.5], 100.0, 2.0).expect("valid")
    }

    #[test]
    fn unit_hook_adds_nothing() {
        let q = V::new(0.3, -2.0);
        let qd = V::new(-1.0, 4.0);
        let mut tau = [1.5, -2.5];
        ().add_torque(0.0, &q, &qd, &mut tau);
        assert_eq!(tau, [1.5, -2.5]);
        let (mut d_q, mut d_qd) = (Matrix2::repeat(3.0), Matrix2::repeat(-1.0));
        ().add_jacobian(0.0, &q, &qd, &mut d_q, &mut d_qd);
        assert_eq!((d_q, d_qd), (Matrix2::repeat(3.0), Matrix2::repeat(-1.0)));
        // NONE is a constant: checked at compile time.
        const { assert!(<() as StateTorque<2>>::NONE) };
        const { assert!(<((), ()) as StateTorque<2>>::NONE) };
        const { assert!(!<CoulombFriction<2> as StateTorque<2>>::NONE) };
        const { assert!(!<((), ParallelSpring<2>) as StateTorque<2>>::NONE) };
        assert!(StateTorque::<2>::validate(&()).is_ok());
    }

    #[test]
    fn coulomb_friction_is_minus_f_tanh() {
        let f = friction();
        let q = V::new(0.7, -0.2);
        for qd in [V::new(0.004, -0.013), V::new(-2.0, 0.0), V::new(1e-6, 3.0)] {
            let tau = torque(&f, q, qd);
            for i in 0..2 {
                let expect = -f.coulomb_nm[i] * libm::tanh(qd[i] / 0.01);
                assert_eq!(tau[i], expect);
            }
        }
        // Sliding fast it is the ideal Coulomb torque; at rest nothing; the regularization error
        // at 3 v_s is 2/(e⁶ + 1) of F.
        assert_eq!(torque(&f, q, V::new(2.0, -2.0)), [-0.2, 0.05]);
        assert_eq!(torque(&f, q, V::zeros()), [0.0, 0.0]);
        let err = 1.0 - torque(&f, q, V::new(-0.03, 0.0))[0] / 0.2;
        assert!((err - 2.0 / (libm::exp(6.0) + 1.0)).abs() < 1e-12 && err < 0.005);
        assert_eq!(
            CoulombFriction::with_default_smoothing([0.2, 0.05]),
            Ok(CoulombFriction {
                coulomb_nm: [0.2, 0.05],
                smoothing_rad_per_s: 0.01
            })
        );
    }

    #[test]
    fn parallel_spring_is_minus_k_times_the_offset() {
        let s = spring();
        let tau = torque(&s, V::new(0.4, 0.2), V::new(5.0, -3.0));
        assert!((tau[0] - -0.5 * 0.3).abs() < 1e-15, "{tau:?}");
        assert!((tau[1] - -2.0 * 0.5).abs() < 1e-15, "{tau:?}");
        assert_eq!(torque(&s, V::new(0.1, -0.3), V::new(1.0, 1.0)), [0.0, 0.0]);
    }

    #[test]
    fn contact_pushes_back_beyond_the_limits_only_and_never_pulls() {
        let c = contact();
        // Inside, and exactly at, the limits: nothing.
        assert_eq!(
            torque(&c, V::new(0.9, -0.5), V::new(10.0, -10.0)),
            [0.0, 0.0]
        );
        // Beyond the upper limit of joint 0 by 0.01, entering at 1 rad/s: −100·0.01 − 2·1;
        // beyond the lower limit of joint 1 by 0.02, at rest: +100·0.02.
        let tau = torque(&c, V::new(1.01, -0.52), V::new(1.0, 0.0));
        assert!((tau[0] - -3.0).abs() < 1e-12, "{tau:?}");
        assert!((tau[1] - 2.0).abs() < 1e-12, "{tau:?}");
        // Leaving fast the damper would pull: clamped to 0.
        assert_eq!(
            torque(&c, V::new(1.01, -0.52), V::new(-1.0, 2.0)),
            [0.0, 0.0]
        );
        let (d_q, d_qd) = jacobian(&c, V::new(1.01, -0.52), V::new(-1.0, 2.0));
        assert_eq!((d_q, d_qd), (Matrix2::zeros(), Matrix2::zeros()));
        // Leaving slowly it still pushes: −100·0.01 + 2·0.4 = −0.2.
        let tau = torque(&c, V::new(1.01, 0.0), V::new(-0.4, 0.0));
        assert!((tau[0] - -0.2).abs() < 1e-12, "{tau:?}");
        // Never pulls anywhere on a grid.
        for a in -40..=40 {
            for v in -20..=20 {
                let (q, qd) = (a as f64 * 0.05, v as f64 * 0.5);
                let tau = torque(&c, V::new(q, q), V::new(qd, qd));
                assert!(tau[0] <= 0.0 || q < -1.0, "pulls at q = {q}, q̇ = {qd}");
                assert!(tau[0] >= 0.0 || q > 1.0, "pulls at q = {q}, q̇ = {qd}");
                assert!(tau[1] <= 0.0 || q < -0.5, "pulls at q = {q}, q̇ = {qd}");
                assert!(tau[1] >= 0.0 || q > 0.5, "pulls at q = {q}, q̇ = {qd}");
            }
        }
        // An infinite limit leaves that side free.
        let free = JointLimitContact::new([f64::NEG_INFINITY; 2], [1.0, f64::INFINITY], 100.0, 0.0)
            .expect("valid");
        assert_eq!(torque(&free, V::new(-1e9, 1e9), V::zeros()), [0.0, 0.0]);
    }

    #[test]
    fn jacobians_match_central_differences() {
        // Friction near v_s, where the tanh bends (not its flat tails).
        let f = friction();
        for qd in [
            V::new(0.004, -0.013),
            V::new(-0.008, 0.002),
            V::new(0.0, 0.02),
        ] {
            check_jacobian(&f, V::new(0.5, -1.0), qd, 1e-7, 0.2 / 0.01);
        }
        let s = spring();
        check_jacobian(&s, V::new(0.4, 0.2), V::new(1.0, -1.0), 1e-6, 2.0);
        // Contacts well inside the penetrating, pushing branch, and outside contact.
        let c = contact();
        for (q, qd) in [
            (V::new(1.02, -0.53), V::new(0.5, -0.3)),
            (V::new(-1.05, 0.56), V::new(-0.2, 0.1)),
            (V::new(0.3, -0.2), V::new(3.0, -3.0)),
        ] {
            check_jacobian(&c, q, qd, 1e-6, 100.0);
        }
        let (d_q, d_qd) = jacobian(&c, V::new(1.02, -0.53), V::new(0.5, -0.3));
        assert_eq!(d_q, Matrix2::from_diagonal(&V::new(-100.0, -100.0)));
        assert_eq!(d_qd, Matrix2::from_diagonal(&V::new(-2.0, -2.0)));
        // All three together.
        let all = (f, (s, c));
        check_jacobian(
            &all,
            V::new(1.02, -0.53),
            V::new(0.004, -0.013),
            1e-7,
            100.0,
        );
    }

    #[test]
    fn a_pair_sums_its_hooks() {
        let (f, s, c) = (friction(), spring(), contact());
        let all = (f, (s, c));
        let (q, qd) = (V::new(1.02, -0.4), V::new(0.006, -0.3));
        let (tf, ts, tc) = (torque(&f, q, qd), torque(&s, q, qd), torque(&c, q, qd));
        let tau = torque(&all, q, qd);
        for i in 0..2 {
            assert!(tf[i] != 0.0 && ts[i] != 0.0);
            assert!((tau[i] - (tf[i] + ts[i] + tc[i])).abs() < 1e-15, "{tau:?}");
        }
        assert!(tc[0] != 0.0);
        let (jq, jqd) = jacobian(&all, q, qd);
        let parts = [
            jacobian(&f, q, qd),
            jacobian(&s, q, qd),
            jacobian(&c, q, qd),
        ];
        let sum_q: Matrix2<f64> = parts.iter().map(|p| p.0).sum();
        let sum_qd: Matrix2<f64> = parts.iter().map(|p| p.1).sum();
        assert!((jq - sum_q).amax() < 1e-12 && (jqd - sum_qd).amax() < 1e-12);
        // Adding into non-zero accumulators.
        let mut acc = [1.0, -1.0];
        all.add_torque(0.0, &q, &qd, &mut acc);
        assert!(
            (acc[0] - (1.0 + tau[0])).abs() < 1e-15 && (acc[1] - (-1.0 + tau[1])).abs() < 1e-15
        );
        assert!(all.validate().is_ok());
    }

    #[test]
    fn constructors_name_the_bad_field() {
        let field = |e: Result<(), ConfigError>| e.expect_err("invalid").field;
        let e = CoulombFriction::new([0.1, -0.1], 0.01).expect_err("negative F");
        assert_eq!(
            (e.field, e.value, e.allowed),
            ("coulomb_nm", -0.1, Allowed::NonNegative)
        );
        assert_eq!(
            field(CoulombFriction::new([0.1; 2], 0.0).map(|_| ())),
            "smoothing_rad_per_s"
        );
        assert_eq!(
            field(CoulombFriction::new([f64::NAN; 2], 0.01).map(|_| ())),
            "coulomb_nm"
        );
        assert_eq!(
            field(ParallelSpring::new([-1.0; 2], [0.0; 2]).map(|_| ())),
            "stiffness_nm_per_rad"
        );
        assert_eq!(
            field(ParallelSpring::new([1.0; 2], [0.0, f64::INFINITY]).map(|_| ())),
            "rest_rad"
        );
        let c = |lo: f64, hi: f64, k: f64, b: f64| {
            JointLimitContact::new([lo; 2], [hi; 2], k, b).map(|_| ())
        };
        assert_eq!(field(c(1.0, -1.0, 1.0, 0.0)), "lower_rad");
        assert_eq!(field(c(f64::INFINITY, 1.0, 1.0, 0.0)), "lower_rad");
        assert_eq!(field(c(f64::NAN, 1.0, 1.0, 0.0)), "lower_rad");
        assert_eq!(field(c(-1.0, f64::NEG_INFINITY, 1.0, 0.0)), "upper_rad");
        assert_eq!(field(c(-1.0, 1.0, 0.0, 0.0)), "stiffness_nm_per_rad");
        assert_eq!(field(c(-1.0, 1.0, 1.0, -0.1)), "damping_nm_s_per_rad");
        assert!(c(0.5, 0.5, 1.0, 0.0).is_ok());
        // validate re-checks a hook built field by field.
        let bad = (
            friction(),
            ParallelSpring {
                stiffness_nm_per_rad: [1.0; 2],
                rest_rad: [f64::NAN; 2],
            },
        );
        assert_eq!(field(bad.validate()), "rest_rad");
    }
}
