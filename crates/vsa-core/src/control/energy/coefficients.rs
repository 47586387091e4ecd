//! The coefficients of D3.2.2 §3 ([`SeaCoefficients`], eq. (45)-(47); [`PeaCoefficients`],
//! Table 1 and eq. (26)) accumulated sample by sample, without allocation.
//!
//! # Quadrature
//! Each coefficient is `∫₀ᵀ g(t) dt` of a product of the periodic signals. On the uniform
//! periodic grid `t_i = iT/n` (`i = 0 … n − 1`) the rectangle rule `Σ g(t_i) T/n` *is* the
//! trapezoid rule (the end point is the start again), and for a periodic integrand it is
//! spectrally accurate: exact for a trigonometric polynomial of degree `< n`, with an error
//! falling faster than any power of `n` for a smooth one (tested below). So a
//! [`CoefficientAccumulator`] takes one `dt` per sample and sums `g dt`: on a uniform grid over
//! exactly one period this is the spectrally accurate rule; on any other grid it is the
//! (first-order) left rectangle rule.
//!
//! # Entry points
//! - [`CoefficientAccumulator`]: feed `(q, q̇, q̈, f, ḟ, f̈)` and `dt` per sample, one joint.
//! - [`cycle_coefficients`]: one joint from sampled buffers of one cycle.
//! - [`single_joint_coefficients`]: the §3.4.1 joint on an analytic trajectory, no buffers.
//! - [`model_free_coefficients`] (§3.6.1): from a measured torque cycle `f_a`, its derivatives
//!   by low-passed spectral differentiation (see [`super::spectral`]);
//!   [`model_free_coefficients_resampled`] the same integrals on a coarse grid where the
//!   rectangle rule is still exact (band-limited integrands), so the trajectory and the sums
//!   cost `m ≪ n` samples.

use crate::error::{ConfigError, non_negative, positive};

use super::dynamics::SingleJoint;
use super::error::{EnergyError, check_len, check_samples};
use super::spectral::SpectralDifferentiator;
use super::trajectory::PeriodicTrajectory;
use super::{PeaCoefficients, SeaCoefficients};

/// One sample of one joint: the desired trajectory and the link-side inverse dynamics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CycleSample {
    /// `q_d` (rad).
    pub q: f64,
    /// `q̇_d` (rad/s).
    pub qd: f64,
    /// `q̈_d` (rad/s²).
    pub qdd: f64,
    /// `f` (N m).
    pub f: f64,
    /// `ḟ` (N m/s).
    pub fd: f64,
    /// `f̈` (N m/s²).
    pub fdd: f64,
}

/// Sums the SEA and PEA coefficient integrals of one joint over a cycle (see the
/// [module docs](self) for the quadrature).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoefficientAccumulator {
    joint: usize,
    motor_inertia_kg_m2: f64,
    torque_limit_nm: Option<f64>,
    samples: usize,
    sea: SeaCoefficients,
    pea: PeaCoefficients,
}

impl CoefficientAccumulator {
    /// An empty sum for joint `joint` (0-based, named in errors) with motor inertia `J_m ≥ 0`
    /// (kg m²) and an optional limit on `|f|` (N m, `> 0`) checked at every sample.
    pub fn new(
        joint: usize,
        motor_inertia_kg_m2: f64,
        torque_limit_nm: Option<f64>,
    ) -> Result<Self, ConfigError> {
        non_negative("motor_inertia_kg_m2", motor_inertia_kg_m2)?;
        if let Some(l) = torque_limit_nm {
            positive("torque_limit_nm", l)?;
        }
        Ok(Self {
            joint,
            motor_inertia_kg_m2,
            torque_limit_nm,
            samples: 0,
            sea: SeaCoefficients::default(),
            pea: PeaCoefficients::default(),
        })
    }

    /// Samples added so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Adds `g(t_i) dt` of every integrand, with `a = J_m f̈ ḟ`,
    /// `b = J_m(f̈ q̇ + ḟ q̈) + f ḟ`, `c = J_m q̈ q̇ + f q̇` (eq. (45)) and `g = J_m q̈ + f`
    /// (eq. (47)). Errors: a non-finite input ([`EnergyError::NonFinite`]), `dt ≤ 0`, or
    /// `|f|` beyond the limit ([`EnergyError::TorqueLimit`]); the sum is unchanged then.
    pub fn push(&mut self, s: &CycleSample, dt_secs: f64) -> Result<(), EnergyError> {
        positive("dt_secs", dt_secs)?;
        for (quantity, x) in [
            ("q", s.q),
            ("qd", s.qd),
            ("qdd", s.qdd),
            ("f", s.f),
            ("fd", s.fd),
            ("fdd", s.fdd),
        ] {
            if !x.is_finite() {
                return Err(EnergyError::NonFinite {
                    quantity,
                    joint: self.joint,
                    sample: self.samples,
                });
            }
        }
        if let Some(limit) = self.torque_limit_nm
            && s.f.abs() > limit
        {
            return Err(EnergyError::TorqueLimit {
                joint: self.joint,
                sample: self.samples,
                torque_nm: s.f,
                limit_nm: limit,
            });
        }
        let jm = self.motor_inertia_kg_m2;
        let dt = dt_secs;
        // SEA, eq. (45)-(47).
        let a = jm * s.fdd * s.fd;
        let b = jm * (s.fdd * s.qd + s.fd * s.qdd) + s.f * s.fd;
        let c = jm * s.qdd * s.qd + s.f * s.qd;
        let g = jm * s.qdd + s.f;
        let jf = jm * s.fdd;
        let sea = &mut self.sea;
        sea.a_s += a * a * dt;
        sea.b_s += 2.0 * a * b * dt;
        sea.c_s += (2.0 * a * c + b * b) * dt;
        sea.d_s += 2.0 * b * c * dt;
        sea.e_s += c * c * dt;
        sea.f_s += jf * jf * dt;
        sea.g_s += 2.0 * jf * g * dt;
        sea.h_s += g * g * dt;
        // PEA, Table 1 and eq. (26).
        let v2 = s.qd * s.qd;
        let p = &mut self.pea;
        p.period_secs += dt;
        p.a_p += s.f * s.f * v2 * dt;
        p.b_p += 2.0 * s.f * v2 * dt;
        p.c_p += 2.0 * s.f * v2 * s.q * dt;
        p.d_p += v2 * dt;
        p.e_p += 2.0 * v2 * s.q * dt;
        p.f_p += v2 * s.q * s.q * dt;
        p.h_p += 2.0 * s.f * dt;
        p.i_p += 2.0 * s.f * s.q * dt;
        p.l_p += s.q * s.q * dt;
        p.m_p += 2.0 * s.q * dt;
        p.n_p += s.f * s.f * dt;
        self.samples += 1;
        Ok(())
    }

    /// Adds a whole uniformly sampled stretch (`dt_secs` per sample, six buffers of one
    /// length): the same sums as [`Self::push`] sample by sample, in one tight loop. Errors as
    /// [`Self::push`] (a non-finite input is found after the loop, which then rescans for its
    /// first sample); on error nothing is added.
    #[allow(clippy::too_many_arguments)]
    pub fn push_uniform(
        &mut self,
        dt_secs: f64,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        f: &[f64],
        fd: &[f64],
        fdd: &[f64],
    ) -> Result<(), EnergyError> {
        let n = q.len();
        positive("dt_secs", dt_secs)?;
        for (name, len) in [
            ("qd", qd.len()),
            ("qdd", qdd.len()),
            ("f", f.len()),
            ("fd", fd.len()),
            ("fdd", fdd.len()),
        ] {
            check_len(name, len, n)?;
        }
        let jm = self.motor_inertia_kg_m2;
        let limit = self.torque_limit_nm.unwrap_or(f64::INFINITY);
        let mut sum = [0.0f64; 20];
        // Any NaN or ±∞ among the inputs makes this NaN (∞·0 = NaN).
        let mut poison = 0.0f64;
        for i in 0..n {
            let (x, v, acc, fi, fdi, fddi) = (q[i], qd[i], qdd[i], f[i], fd[i], fdd[i]);
            if fi.abs() > limit {
                return Err(EnergyError::TorqueLimit {
                    joint: self.joint,
                    sample: self.samples + i,
                    torque_nm: fi,
                    limit_nm: limit,
                });
            }
            poison += (x + v + acc + fi + fdi + fddi) * 0.0;
            let a = jm * fddi * fdi;
            let b = jm * (fddi * v + fdi * acc) + fi * fdi;
            let c = jm * acc * v + fi * v;
            let g = jm * acc + fi;
            let jf = jm * fddi;
            let v2 = v * v;
            sum[0] += a * a;
            sum[1] += a * b;
            sum[2] += 2.0 * a * c + b * b;
            sum[3] += b * c;
            sum[4] += c * c;
            sum[5] += jf * jf;
            sum[6] += jf * g;
            sum[7] += g * g;
            sum[8] += fi * fi * v2;
            sum[9] += fi * v2;
            sum[10] += fi * v2 * x;
            sum[11] += v2;
            sum[12] += v2 * x;
            sum[13] += v2 * x * x;
            sum[14] += fi;
            sum[15] += fi * x;
            sum[16] += x * x;
            sum[17] += x;
            sum[18] += fi * fi;
        }
        if !poison.is_finite() {
            for i in 0..n {
                let s = CycleSample {
                    q: q[i],
                    qd: qd[i],
                    qdd: qdd[i],
                    f: f[i],
                    fd: fd[i],
                    fdd: fdd[i],
                };
                let mut probe = *self;
                probe.samples += i;
                probe.push(&s, dt_secs)?;
            }
        }
        let dt = dt_secs;
        let sea = &mut self.sea;
        sea.a_s += sum[0] * dt;
        sea.b_s += 2.0 * sum[1] * dt;
        sea.c_s += sum[2] * dt;
        sea.d_s += 2.0 * sum[3] * dt;
        sea.e_s += sum[4] * dt;
        sea.f_s += sum[5] * dt;
        sea.g_s += 2.0 * sum[6] * dt;
        sea.h_s += sum[7] * dt;
        let p = &mut self.pea;
        p.period_secs += n as f64 * dt;
        p.a_p += sum[8] * dt;
        p.b_p += 2.0 * sum[9] * dt;
        p.c_p += 2.0 * sum[10] * dt;
        p.d_p += sum[11] * dt;
        p.e_p += 2.0 * sum[12] * dt;
        p.f_p += sum[13] * dt;
        p.h_p += 2.0 * sum[14] * dt;
        p.i_p += 2.0 * sum[15] * dt;
        p.l_p += sum[16] * dt;
        p.m_p += 2.0 * sum[17] * dt;
        p.n_p += sum[18] * dt;
        self.samples += n;
        Ok(())
    }

    /// The coefficients (the PEA's `period_secs` is `Σ dt`); [`EnergyError::TooFewSamples`]
    /// below 8 samples.
    pub fn finish(&self) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
        check_samples(self.samples)?;
        Ok((self.sea, self.pea))
    }
}

/// The coefficients of joint `joint` from one cycle sampled on `t_i = iT/n` (all six buffers
/// of length `n ≥ 8`; the end point is not repeated).
#[allow(clippy::too_many_arguments)]
pub fn cycle_coefficients(
    joint: usize,
    motor_inertia_kg_m2: f64,
    torque_limit_nm: Option<f64>,
    period_secs: f64,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    f: &[f64],
    fd: &[f64],
    fdd: &[f64],
) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
    let n = q.len();
    check_samples(n)?;
    positive("period_secs", period_secs)?;
    for (name, len) in [
        ("qd", qd.len()),
        ("qdd", qdd.len()),
        ("f", f.len()),
        ("fd", fd.len()),
        ("fdd", fdd.len()),
    ] {
        check_len(name, len, n)?;
    }
    let mut acc = CoefficientAccumulator::new(joint, motor_inertia_kg_m2, torque_limit_nm)?;
    acc.push_uniform(period_secs / n as f64, q, qd, qdd, f, fd, fdd)?;
    acc.finish()
}

/// The coefficients of the §3.4.1 joint (eq. (62)-(63)) on an analytic trajectory, from
/// `n ≥ 8` samples on `t_i = iT/n` with `f, ḟ, f̈` by the chain rule
/// ([`SingleJoint::inverse_dynamics`]); no buffers.
pub fn single_joint_coefficients<T: PeriodicTrajectory + ?Sized>(
    joint: &SingleJoint,
    trajectory: &T,
    motor_inertia_kg_m2: f64,
    torque_limit_nm: Option<f64>,
    n: usize,
) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
    check_samples(n)?;
    let period = positive("period_secs", trajectory.period_secs())?;
    let mut acc = CoefficientAccumulator::new(0, motor_inertia_kg_m2, torque_limit_nm)?;
    let dt = period / n as f64;
    for i in 0..n {
        let d = trajectory.at(i as f64 * dt);
        let id = joint.inverse_dynamics(&d);
        acc.push(
            &CycleSample {
                q: d.q,
                qd: d.qd,
                qdd: d.qdd,
                f: id.f,
                fd: id.fd,
                fdd: id.fdd,
            },
            dt,
        )?;
    }
    acc.finish()
}

/// Model-free coefficients (D3.2.2 §3.6.1): from a measured link torque `f_a` over one cycle
/// (`measured`, `n` samples on `t_i = iT/n` of the desired trajectory's period; for a closed
/// record use [`super::spectral::open_cycle`] first) and the desired trajectory. `f, ḟ, f̈`
/// are the spectral derivatives of `f_a` low-passed to `cutoff_harmonic` harmonics
/// ([`SpectralDifferentiator::derivatives`]), written to `f, fd, fdd` (length `n`, the
/// differentiator's); `q, q̇, q̈` come from the trajectory.
#[allow(clippy::too_many_arguments)]
pub fn model_free_coefficients<T: PeriodicTrajectory + ?Sized>(
    spectral: &mut SpectralDifferentiator<'_>,
    trajectory: &T,
    cutoff_harmonic: usize,
    measured: &[f64],
    motor_inertia_kg_m2: f64,
    torque_limit_nm: Option<f64>,
    f: &mut [f64],
    fd: &mut [f64],
    fdd: &mut [f64],
) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
    let period = positive("period_secs", trajectory.period_secs())?;
    spectral.derivatives(period, Some(cutoff_harmonic), measured, f, fd, fdd)?;
    let n = measured.len();
    let mut acc = CoefficientAccumulator::new(0, motor_inertia_kg_m2, torque_limit_nm)?;
    let dt = period / n as f64;
    for i in 0..n {
        let d = trajectory.at(i as f64 * dt);
        acc.push(
            &CycleSample {
                q: d.q,
                qd: d.qd,
                qdd: d.qdd,
                f: f[i],
                fd: fd[i],
                fdd: fdd[i],
            },
            dt,
        )?;
    }
    acc.finish()
}

/// [`model_free_coefficients`] on a coarse grid: the measured cycle (`n` samples) is
/// transformed once, low-passed to `H = cutoff_harmonic` harmonics and synthesized on
/// `m = coarse.len()` samples ([`SpectralDifferentiator::resampled_derivatives`]; `f, fd, fdd`
/// of length `m`), where the trajectory is evaluated and the coefficients summed.
///
/// **Exactness:** the low-passed `f, ḟ, f̈` have `H` harmonics; if `q_d` has `Q` (a
/// [`super::trajectory::Sinusoid`] 1, a [`super::trajectory::FourierSeries`] its count),
/// every integrand has degree `≤ 4 max(H, Q)`, and with `m > 4 max(H, Q)` the rectangle rule
/// on `m` points gives the `n`-point sums of [`model_free_coefficients`] up to rounding (both
/// are exact). For a trajectory that is not band-limited it is an approximation. The torque
/// limit is checked at the `m` coarse samples only.
#[allow(clippy::too_many_arguments)]
pub fn model_free_coefficients_resampled<T: PeriodicTrajectory + ?Sized>(
    spectral: &mut SpectralDifferentiator<'_>,
    coarse: &mut SpectralDifferentiator<'_>,
    trajectory: &T,
    cutoff_harmonic: usize,
    measured: &[f64],
    motor_inertia_kg_m2: f64,
    torque_limit_nm: Option<f64>,
    f: &mut [f64],
    fd: &mut [f64],
    fdd: &mut [f64],
) -> Result<(SeaCoefficients, PeaCoefficients), EnergyError> {
    let period = positive("period_secs", trajectory.period_secs())?;
    spectral.resampled_derivatives(coarse, period, cutoff_harmonic, measured, f, fd, fdd)?;
    let m = coarse.len();
    let mut acc = CoefficientAccumulator::new(0, motor_inertia_kg_m2, torque_limit_nm)?;
    let dt = period / m as f64;
    for i in 0..m {
        let d = trajectory.at(i as f64 * dt);
        acc.push(
            &CycleSample {
                q: d.q,
                qd: d.qd,
                qdd: d.qdd,
                f: f[i],
                fd: fd[i],
                fdd: fdd[i],
            },
            dt,
        )?;
    }
    acc.finish()
}

#[cfg(test)]
mod tests;
