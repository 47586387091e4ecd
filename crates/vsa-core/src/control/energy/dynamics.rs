//! The link-side inverse dynamics `f(q̈, q̇, q)` of D3.2.2 eq. (26)-(27) along a trajectory,
//! with the time derivatives `ḟ, f̈` the SEA needs (eq. (42)-(44)).
//!
//! - [`SingleJoint`]: the joint of §3.4.1, eq. (62)-(63), `f = M q̈ + c q̇ + mgL cos q`, with
//!   `ḟ` and `f̈` analytic by the chain rule.
//! - The planar arm (eq. (59) with gravity): `f = M(q) q̈ + C(q, q̇) q̇ + G(q) + B q̇` from the
//!   core's [`PlanarArm`]. `ḟ` is analytic from the arm's exact partials
//!   ([`PlanarArm::inverse_dynamics_partials`]): with `b(q, q̇, a) = M(q) a + C(q, q̇) q̇ + G(q)`,
//!   `ḟ = M(q) q⃛ + ∂b/∂q · q̇ + ∂b/∂q̇ · q̈ + B q̈` (`∂b/∂q`, `∂b/∂q̇` at `a = q̈`).
//!   **`f̈` is spectral**: the arm has no exact second partials, so [`sample_arm_cycle`] samples
//!   `ḟ` over the cycle and [`arm_cycle_fdd`] differentiates it once more with
//!   [`SpectralDifferentiator`] (tested against finite differences of `f` at the samples).

use nalgebra::SVector;

use crate::error::{finite, non_negative, positive};
use crate::math::sin_cos;
use crate::model::arm::PlanarArm;
use crate::model::spring::Spring;

use super::error::{EnergyError, check_len, check_samples};
use super::spectral::SpectralDifferentiator;
use super::trajectory::{JointDerivatives, PeriodicTrajectory, common_period};

/// `f`, `ḟ`, `f̈` of one joint at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InverseDynamics {
    /// `f` (N m).
    pub f: f64,
    /// `ḟ` (N m/s).
    pub fd: f64,
    /// `f̈` (N m/s²).
    pub fdd: f64,
}

/// The single joint of D3.2.2 §3.4.1, eq. (62)-(63): `f = M q̈ + c q̇ + mgL cos q`
/// (`M = mL² + I`; gravity along −y, angles from +x).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SingleJoint {
    /// `M = mL² + I` (kg m²).
    pub inertia_kg_m2: f64,
    /// `mgL` (N m); 0 for a horizontal joint.
    pub mgl_nm: f64,
    /// Viscous damping `c` (N m s/rad).
    pub damping_nm_s_per_rad: f64,
}

impl SingleJoint {
    /// A checked joint: `M > 0`, `mgL` finite, `c ≥ 0`.
    pub fn new(
        inertia_kg_m2: f64,
        mgl_nm: f64,
        damping_nm_s_per_rad: f64,
    ) -> Result<Self, crate::error::ConfigError> {
        positive("inertia_kg_m2", inertia_kg_m2)?;
        finite("mgl_nm", mgl_nm)?;
        non_negative("damping_nm_s_per_rad", damping_nm_s_per_rad)?;
        Ok(Self {
            inertia_kg_m2,
            mgl_nm,
            damping_nm_s_per_rad,
        })
    }

    /// Eq. (62)'s link side and its chain-rule derivatives:
    /// `f = M q̈ + c q̇ + mgL cos q`,
    /// `ḟ = M q⃛ + c q̈ − mgL sin q · q̇`,
    /// `f̈ = M q⁗ + c q⃛ − mgL (cos q · q̇² + sin q · q̈)`.
    pub fn inverse_dynamics(&self, d: &JointDerivatives) -> InverseDynamics {
        let (m, c, g) = (self.inertia_kg_m2, self.damping_nm_s_per_rad, self.mgl_nm);
        let (s, co) = sin_cos(d.q);
        InverseDynamics {
            f: m * d.qdd + c * d.qd + g * co,
            fd: m * d.qddd + c * d.qdd - g * s * d.qd,
            fdd: m * d.qdddd + c * d.qddd - g * (co * d.qd * d.qd + s * d.qdd),
        }
    }
}

/// `(f, ḟ)` of every joint of a planar arm at one instant (see the [module docs](self)):
/// `f = M q̈ + C q̇ + G + B q̇`, `ḟ = M q⃛ + ∂b/∂q q̇ + ∂b/∂q̇ q̈ + B q̈`.
pub fn arm_inverse_dynamics<const N: usize, S: Spring>(
    arm: &PlanarArm<N, S>,
    d: &[JointDerivatives; N],
) -> ([f64; N], [f64; N]) {
    let q = SVector::<f64, N>::from_fn(|i, _| d[i].q);
    let qd = SVector::<f64, N>::from_fn(|i, _| d[i].qd);
    let qdd = SVector::<f64, N>::from_fn(|i, _| d[i].qdd);
    let qddd = SVector::<f64, N>::from_fn(|i, _| d[i].qddd);
    let m = arm.mass_matrix(&q);
    let damping = SVector::<f64, N>::from_fn(|i, _| arm.damping_nm_s_per_rad[i]);
    let f = m * qdd + arm.coriolis_vector(&q, &qd) + arm.gravity(&q) + damping.component_mul(&qd);
    let (bq, bqd) = arm.inverse_dynamics_partials(&q, &qd, &qdd);
    let fd = m * qddd + bq * qd + bqd * qdd + damping.component_mul(&qdd);
    (
        core::array::from_fn(|i| f[i]),
        core::array::from_fn(|i| fd[i]),
    )
}

/// Samples an arm's cycle on the grid `t_i = iT/n` into joint-major buffers (joint `j`'s
/// sample `i` at `[j n + i]`, each buffer of length `N n`, `n ≥ 8`): the trajectory's `q, q̇,
/// q̈` and the inverse dynamics' `f, ḟ` ([`arm_inverse_dynamics`]). Returns the period `T`.
#[allow(clippy::too_many_arguments)]
pub fn sample_arm_cycle<const N: usize, S: Spring, T: PeriodicTrajectory>(
    arm: &PlanarArm<N, S>,
    trajectories: &[T; N],
    n: usize,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
    f: &mut [f64],
    fd: &mut [f64],
) -> Result<f64, EnergyError> {
    check_samples(n)?;
    let period = common_period(trajectories)?;
    for (name, len) in [
        ("q", q.len()),
        ("qd", qd.len()),
        ("qdd", qdd.len()),
        ("f", f.len()),
        ("fd", fd.len()),
    ] {
        check_len(name, len, N * n)?;
    }
    let dt = period / n as f64;
    for i in 0..n {
        let t = i as f64 * dt;
        let d: [JointDerivatives; N] = core::array::from_fn(|j| trajectories[j].at(t));
        let (fi, fdi) = arm_inverse_dynamics(arm, &d);
        for j in 0..N {
            let k = j * n + i;
            q[k] = d[j].q;
            qd[k] = d[j].qd;
            qdd[k] = d[j].qdd;
            f[k] = fi[j];
            fd[k] = fdi[j];
        }
    }
    Ok(period)
}

/// `f̈` of every joint of a sampled arm cycle: `fd` (joint-major, `N n`, from
/// [`sample_arm_cycle`]) differentiated once spectrally into `fdd` (same layout); the
/// differentiator's length is `n`.
pub fn arm_cycle_fdd(
    spectral: &mut SpectralDifferentiator<'_>,
    period_secs: f64,
    joints: usize,
    fd: &[f64],
    fdd: &mut [f64],
) -> Result<(), EnergyError> {
    let n = spectral.len();
    check_len("fd", fd.len(), joints * n)?;
    check_len("fdd", fdd.len(), joints * n)?;
    for (src, dst) in fd.chunks_exact(n).zip(fdd.chunks_exact_mut(n)) {
        spectral.differentiate(period_secs, 1, None, src, dst)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::control::energy::trajectory::{FourierSeries, Sinusoid};
    use crate::model::arm::Link;
    use crate::model::spring::LinearSpring;
    use nalgebra::Complex;
    use std::vec;

    fn fourth_order(g: impl Fn(f64) -> f64, t: f64, h: f64) -> f64 {
        (-g(t + 2.0 * h) + 8.0 * g(t + h) - 8.0 * g(t - h) + g(t - 2.0 * h)) / (12.0 * h)
    }

    #[test]
    fn single_joint_derivatives_are_the_chain_rule() {
        let joint = SingleJoint::new(0.00135, 0.13, 0.004).expect("valid");
        let tr = FourierSeries::new(1.4, 0.3, &[0.5, -0.1, 0.05], &[0.2, 0.15, 0.0]).expect("ok");
        for i in 0..9 {
            let t = 0.153 * i as f64;
            let id = joint.inverse_dynamics(&tr.at(t));
            let h = 1e-4;
            let fd = fourth_order(|s| joint.inverse_dynamics(&tr.at(s)).f, t, h);
            let fdd = fourth_order(|s| joint.inverse_dynamics(&tr.at(s)).fd, t, h);
            assert!(
                (fd - id.fd).abs() <= 1e-8 * id.fd.abs().max(1.0),
                "{fd} {}",
                id.fd
            );
            assert!(
                (fdd - id.fdd).abs() <= 1e-8 * id.fdd.abs().max(1.0),
                "{fdd} {}",
                id.fdd
            );
        }
        assert_eq!(
            SingleJoint::new(0.0, 0.0, 0.0).map_err(|e| e.field),
            Err("inertia_kg_m2")
        );
    }

    #[test]
    fn single_joint_spectral_derivatives_match_the_analytic_ones() {
        // f = M q̈ + c q̇ + mgL cos q is not band-limited (cos q), but its harmonics decay
        // faster than geometrically: 256 samples resolve it to rounding.
        let joint = SingleJoint::new(0.00135, 0.13, 0.004).expect("valid");
        let tr = FourierSeries::new(1.4, 0.3, &[0.5, -0.1, 0.05], &[0.2, 0.15, 0.0]).expect("ok");
        let n = 256;
        let dt = 1.4 / n as f64;
        let exact: std::vec::Vec<InverseDynamics> = (0..n)
            .map(|i| joint.inverse_dynamics(&tr.at(i as f64 * dt)))
            .collect();
        let f: std::vec::Vec<f64> = exact.iter().map(|e| e.f).collect();
        let mut tw = vec![Complex::new(0.0, 0.0); n];
        let mut ws = vec![Complex::new(0.0, 0.0); 3 * n];
        let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
        let (mut ff, mut fd, mut fdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        sd.derivatives(1.4, None, &f, &mut ff, &mut fd, &mut fdd)
            .expect("ok");
        let s1 = exact.iter().map(|e| e.fd.abs()).fold(0.0, f64::max);
        let s2 = exact.iter().map(|e| e.fdd.abs()).fold(0.0, f64::max);
        for i in 0..n {
            assert!(
                (fd[i] - exact[i].fd).abs() <= 1e-9 * s1,
                "{i}: {} vs {}",
                fd[i],
                exact[i].fd
            );
            assert!(
                (fdd[i] - exact[i].fdd).abs() <= 1e-9 * s2,
                "{i}: {} vs {}",
                fdd[i],
                exact[i].fdd
            );
        }
    }

    fn two_link() -> PlanarArm<2, LinearSpring> {
        PlanarArm::new(
            [Link::QBMOVE_CUBE, Link::PAPER_2_4_1],
            [0.01, 0.02],
            [LinearSpring::PAPER_2_4_1; 2],
            9.81,
        )
        .expect("valid")
    }

    fn two_link_task() -> [FourierSeries; 2] {
        [
            FourierSeries::new(1.2, 0.4, &[0.6, 0.1], &[0.3, -0.05]).expect("ok"),
            FourierSeries::new(1.2, -0.8, &[-0.2, 0.0, 0.05], &[0.5, 0.1, 0.0]).expect("ok"),
        ]
    }

    #[test]
    fn arm_fd_is_the_derivative_of_f() {
        let (arm, tr) = (two_link(), two_link_task());
        let f_at = |t: f64| arm_inverse_dynamics(&arm, &[tr[0].at(t), tr[1].at(t)]);
        for i in 0..7 {
            let t = 0.17 * i as f64;
            let (_, fd) = f_at(t);
            for (j, &fdj) in fd.iter().enumerate() {
                let num = fourth_order(|s| f_at(s).0[j], t, 1e-4);
                assert!(
                    (num - fdj).abs() <= 1e-8 * fdj.abs().max(1.0),
                    "{j}: {num} {fdj}"
                );
            }
        }
        // With one link the arm is the single joint (M = m c² + I, mgL = m g c, c = b).
        let one = PlanarArm::new(
            [Link::PAPER_2_4_1],
            [0.01],
            [LinearSpring::PAPER_2_4_1],
            9.81,
        )
        .expect("valid");
        let l = Link::PAPER_2_4_1;
        let joint = SingleJoint::new(
            l.mass_kg * l.com_m * l.com_m + l.inertia_kg_m2,
            l.mass_kg * 9.81 * l.com_m,
            0.01,
        )
        .expect("valid");
        let s = Sinusoid::new(0.2, 0.9, 3.0, 0.1).expect("valid");
        for i in 0..5 {
            let d = s.at(0.3 * i as f64);
            let (f, fd) = arm_inverse_dynamics(&one, &[d]);
            let e = joint.inverse_dynamics(&d);
            assert!(
                (f[0] - e.f).abs() < 1e-14 && (fd[0] - e.fd).abs() < 1e-13,
                "{f:?} {e:?}"
            );
        }
    }

    #[test]
    fn arm_spectral_derivatives_match_analytic_and_finite_differences() {
        let (arm, tr) = (two_link(), two_link_task());
        let n = 256;
        let (mut q, mut qd, mut qdd, mut f, mut fd, mut fdd) = (
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
            vec![0.0; 2 * n],
        );
        let period =
            sample_arm_cycle(&arm, &tr, n, &mut q, &mut qd, &mut qdd, &mut f, &mut fd).expect("ok");
        assert_eq!(period, 1.2);
        let mut tw = vec![Complex::new(0.0, 0.0); n];
        let mut ws = vec![Complex::new(0.0, 0.0); 3 * n];
        let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
        arm_cycle_fdd(&mut sd, period, 2, &fd, &mut fdd).expect("ok");
        let dt = period / n as f64;
        let f_at = |t: f64| arm_inverse_dynamics(&arm, &[tr[0].at(t), tr[1].at(t)]).0;
        for j in 0..2 {
            // Spectral ḟ from f agrees with the analytic ḟ.
            let mut sfd = vec![0.0; n];
            sd.differentiate(period, 1, None, &f[j * n..(j + 1) * n], &mut sfd)
                .expect("ok");
            let s1 = fd[j * n..(j + 1) * n]
                .iter()
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            let s2 = fdd[j * n..(j + 1) * n]
                .iter()
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            assert!(s1 > 0.1 && s2 > 1.0, "trivial: {s1} {s2}");
            for i in 0..n {
                assert!((sfd[i] - fd[j * n + i]).abs() <= 1e-9 * s1, "{j} {i}");
                // f̈ against the 4th-order second difference of f at the sample.
                let (t, h) = (i as f64 * dt, 1e-3);
                let g = |s: f64| f_at(s)[j];
                let num = (-g(t + 2.0 * h) + 16.0 * g(t + h) - 30.0 * g(t) + 16.0 * g(t - h)
                    - g(t - 2.0 * h))
                    / (12.0 * h * h);
                assert!(
                    (num - fdd[j * n + i]).abs() <= 1e-6 * s2,
                    "{j} {i}: {num} {}",
                    fdd[j * n + i]
                );
            }
        }
        // Bad buffers.
        let mut short = vec![0.0; 2 * n - 1];
        assert_eq!(
            sample_arm_cycle(&arm, &tr, n, &mut q, &mut qd, &mut qdd, &mut f, &mut short),
            Err(EnergyError::LengthMismatch {
                buffer: "fd",
                len: 2 * n - 1,
                expected: 2 * n
            })
        );
        assert_eq!(
            arm_cycle_fdd(&mut sd, period, 3, &fd, &mut fdd),
            Err(EnergyError::LengthMismatch {
                buffer: "fd",
                len: 2 * n,
                expected: 3 * n
            })
        );
    }
}
