//! Periodic desired link trajectories `q_d(t)` of D3.2.2 §3 (`q(t) = q(t + T)`, eq. (38)) with
//! analytic time derivatives up to the fourth: `q̇_d, q̈_d` enter the coefficients directly
//! (eq. (41)-(48), Table 1), and the SEA's `ḟ, f̈` need `q⃛_d, q⁗_d` by the chain rule.
//!
//! - [`Sinusoid`]: `q = B + A sin(ωt + φ)`, §3.4.1's single-joint task (with a phase).
//! - [`FourierSeries`]: `q = a₀ + Σ_{h=1}^{H} (a_h cos hωt + b_h sin hωt)`, `ω = 2π/T`, up to
//!   [`MAX_HARMONICS`] harmonics, stored inline (no allocation).

use crate::error::{ConfigError, finite, positive};
use crate::math::sin_cos;

use super::error::EnergyError;

/// The largest number of harmonics a [`FourierSeries`] holds.
pub const MAX_HARMONICS: usize = 16;

/// `q_d` and its first four time derivatives at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointDerivatives {
    /// `q` (rad).
    pub q: f64,
    /// `q̇` (rad/s).
    pub qd: f64,
    /// `q̈` (rad/s²).
    pub qdd: f64,
    /// `q⃛` (rad/s³).
    pub qddd: f64,
    /// `q⁗` (rad/s⁴).
    pub qdddd: f64,
}

/// A periodic trajectory of one joint with analytic derivatives.
pub trait PeriodicTrajectory {
    /// The period `T > 0` (s).
    fn period_secs(&self) -> f64;
    /// `q` and its first four derivatives at `t_secs`.
    fn at(&self, t_secs: f64) -> JointDerivatives;
}

impl<T: PeriodicTrajectory + ?Sized> PeriodicTrajectory for &T {
    fn period_secs(&self) -> f64 {
        (**self).period_secs()
    }
    fn at(&self, t_secs: f64) -> JointDerivatives {
        (**self).at(t_secs)
    }
}

/// `q = B + A sin(ωt + φ)` (D3.2.2 §3.4.1: `q_d(t) = B + A sin(ωt)`, here with a phase `φ`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sinusoid {
    /// `B`, the angle the joint oscillates about (rad).
    pub offset_rad: f64,
    /// `A` (rad).
    pub amplitude_rad: f64,
    /// `ω > 0` (rad/s); the period is `2π/ω`.
    pub omega_rad_per_sec: f64,
    /// `φ` (rad).
    pub phase_rad: f64,
}

impl Sinusoid {
    /// A checked sinusoid (all finite, `ω > 0`).
    pub fn new(
        offset_rad: f64,
        amplitude_rad: f64,
        omega_rad_per_sec: f64,
        phase_rad: f64,
    ) -> Result<Self, ConfigError> {
        finite("offset_rad", offset_rad)?;
        finite("amplitude_rad", amplitude_rad)?;
        positive("omega_rad_per_sec", omega_rad_per_sec)?;
        finite("phase_rad", phase_rad)?;
        Ok(Self {
            offset_rad,
            amplitude_rad,
            omega_rad_per_sec,
            phase_rad,
        })
    }
}

impl PeriodicTrajectory for Sinusoid {
    fn period_secs(&self) -> f64 {
        core::f64::consts::TAU / self.omega_rad_per_sec
    }

    /// `q̇ = Aω cos`, `q̈ = −Aω² sin`, `q⃛ = −Aω³ cos`, `q⁗ = Aω⁴ sin` (of `ωt + φ`).
    fn at(&self, t_secs: f64) -> JointDerivatives {
        let w = self.omega_rad_per_sec;
        let (s, c) = sin_cos(w * t_secs + self.phase_rad);
        let a = self.amplitude_rad;
        let (aw, aw2) = (a * w, a * w * w);
        JointDerivatives {
            q: self.offset_rad + a * s,
            qd: aw * c,
            qdd: -aw2 * s,
            qddd: -aw2 * w * c,
            qdddd: aw2 * w * w * s,
        }
    }
}

/// `q = a₀ + Σ_{h=1}^{H} (a_h cos hωt + b_h sin hωt)`, `ω = 2π/T`, `H ≤` [`MAX_HARMONICS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FourierSeries {
    period_secs: f64,
    mean_rad: f64,
    cos_rad: [f64; MAX_HARMONICS],
    sin_rad: [f64; MAX_HARMONICS],
    harmonics: usize,
}

impl FourierSeries {
    /// A checked series: `T > 0`, every coefficient finite, `cos_rad[h − 1] = a_h` and
    /// `sin_rad[h − 1] = b_h` of equal length `H ≤` [`MAX_HARMONICS`].
    pub fn new(
        period_secs: f64,
        mean_rad: f64,
        cos_rad: &[f64],
        sin_rad: &[f64],
    ) -> Result<Self, EnergyError> {
        positive("period_secs", period_secs)?;
        finite("mean_rad", mean_rad)?;
        super::error::check_len("sin_rad", sin_rad.len(), cos_rad.len())?;
        if cos_rad.len() > MAX_HARMONICS {
            return Err(ConfigError::new(
                "harmonics",
                cos_rad.len() as f64,
                crate::error::Allowed::Range {
                    min: 0.0,
                    max: MAX_HARMONICS as f64,
                },
            )
            .into());
        }
        let mut c = [0.0; MAX_HARMONICS];
        let mut s = [0.0; MAX_HARMONICS];
        for (h, (&a, &b)) in cos_rad.iter().zip(sin_rad).enumerate() {
            c[h] = finite("cos_rad", a)?;
            s[h] = finite("sin_rad", b)?;
        }
        Ok(Self {
            period_secs,
            mean_rad,
            cos_rad: c,
            sin_rad: s,
            harmonics: cos_rad.len(),
        })
    }

    /// The number of harmonics `H`.
    pub fn harmonics(&self) -> usize {
        self.harmonics
    }

    /// `ω = 2π/T` (rad/s).
    pub fn omega_rad_per_sec(&self) -> f64 {
        core::f64::consts::TAU / self.period_secs
    }
}

impl PeriodicTrajectory for FourierSeries {
    fn period_secs(&self) -> f64 {
        self.period_secs
    }

    /// Term by term, `d^k/dt^k (a cos θ + b sin θ)` with `θ = hωt`, `ν = hω`:
    /// `ν(−a sin + b cos)`, `ν²(−a cos − b sin)`, `ν³(a sin − b cos)`, `ν⁴(a cos + b sin)`.
    /// `(sin hωt, cos hωt)` come from one `sin_cos` by the angle-addition recurrence.
    fn at(&self, t_secs: f64) -> JointDerivatives {
        let w = self.omega_rad_per_sec();
        let (s1, c1) = sin_cos(w * t_secs);
        let (mut s, mut c) = (s1, c1);
        let mut d = JointDerivatives {
            q: self.mean_rad,
            ..JointDerivatives::default()
        };
        for h in 0..self.harmonics {
            let nu = (h + 1) as f64 * w;
            let (a, b) = (self.cos_rad[h], self.sin_rad[h]);
            let even = a * c + b * s;
            let odd = b * c - a * s;
            let nu2 = nu * nu;
            d.q += even;
            d.qd += nu * odd;
            d.qdd -= nu2 * even;
            d.qddd -= nu2 * nu * odd;
            d.qdddd += nu2 * nu2 * even;
            (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
        }
        d
    }
}

/// The common period of `N` joints' trajectories (joint 0's), or
/// [`EnergyError::PeriodMismatch`] if another differs by more than `1e-12` relative.
pub fn common_period<T: PeriodicTrajectory, const N: usize>(
    joints: &[T; N],
) -> Result<f64, EnergyError> {
    let Some(first) = joints.first() else {
        return Err(EnergyError::TooFewSamples { samples: 0, min: 1 });
    };
    let t0 = positive("period_secs", first.period_secs())?;
    for (joint, j) in joints.iter().enumerate().skip(1) {
        let t = j.period_secs();
        // NaN periods fail too.
        let close = (t - t0).abs() <= 1e-12 * t0;
        if !close {
            return Err(EnergyError::PeriodMismatch {
                joint,
                period_secs: t,
                expected_secs: t0,
            });
        }
    }
    Ok(t0)
}

/// Samples a trajectory on the periodic grid `t_i = i T / n`, `i = 0 … n − 1` (the end point
/// `t = T` is the start again and is not repeated), into `q, qd, qdd` (each of length `n ≥ 8`).
pub fn sample_cycle<T: PeriodicTrajectory + ?Sized>(
    trajectory: &T,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
) -> Result<(), EnergyError> {
    let n = q.len();
    super::error::check_samples(n)?;
    super::error::check_len("qd", qd.len(), n)?;
    super::error::check_len("qdd", qdd.len(), n)?;
    let t = positive("period_secs", trajectory.period_secs())?;
    let dt = t / n as f64;
    for i in 0..n {
        let d = trajectory.at(i as f64 * dt);
        q[i] = d.q;
        qd[i] = d.qd;
        qdd[i] = d.qdd;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences of `g` at `t` with step `h` (fourth-order).
    fn diff(g: impl Fn(f64) -> f64, t: f64, h: f64) -> f64 {
        (-g(t + 2.0 * h) + 8.0 * g(t + h) - 8.0 * g(t - h) + g(t - 2.0 * h)) / (12.0 * h)
    }

    fn check_derivatives(tr: &dyn PeriodicTrajectory) {
        let h = 1e-4;
        for k in 0..7 {
            let t = 0.37 * k as f64 - 0.2;
            let d = tr.at(t);
            type Pick = fn(&JointDerivatives) -> f64;
            let pairs: [(Pick, f64); 4] = [
                (|d| d.q, d.qd),
                (|d| d.qd, d.qdd),
                (|d| d.qdd, d.qddd),
                (|d| d.qddd, d.qdddd),
            ];
            for (lower, upper) in pairs {
                let fd = diff(|s| lower(&tr.at(s)), t, h);
                let scale = upper.abs().max(1.0);
                assert!((fd - upper).abs() <= 1e-7 * scale, "{t}: {fd} vs {upper}");
            }
            // Periodic.
            let e = tr.at(t + tr.period_secs());
            assert!((e.q - d.q).abs() <= 1e-12 && (e.qdddd - d.qdddd).abs() <= 1e-9 * scale(&d));
        }
    }

    fn scale(d: &JointDerivatives) -> f64 {
        d.qdddd.abs().max(1.0)
    }

    #[test]
    fn derivatives_are_those_of_the_position() {
        check_derivatives(&Sinusoid::new(0.3, 0.7, 4.5, 0.2).expect("valid"));
        let fs = FourierSeries::new(1.3, 0.1, &[0.4, -0.2, 0.05], &[0.3, 0.1, -0.07]).expect("ok");
        assert_eq!(fs.harmonics(), 3);
        check_derivatives(&fs);
    }

    #[test]
    fn a_one_harmonic_series_is_a_sinusoid() {
        let w = 2.0;
        let s = Sinusoid::new(0.5, 0.8, w, 0.0).expect("valid");
        let f = FourierSeries::new(core::f64::consts::TAU / w, 0.5, &[0.0], &[0.8]).expect("ok");
        for i in 0..10 {
            let t = 0.31 * i as f64;
            let (a, b) = (s.at(t), f.at(t));
            assert!((a.q - b.q).abs() < 1e-14 && (a.qdddd - b.qdddd).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_trajectories_are_refused() {
        assert_eq!(
            Sinusoid::new(0.0, 1.0, 0.0, 0.0).map_err(|e| e.field),
            Err("omega_rad_per_sec")
        );
        assert!(matches!(
            FourierSeries::new(-1.0, 0.0, &[], &[]),
            Err(EnergyError::Config(ConfigError {
                field: "period_secs",
                ..
            }))
        ));
        assert!(matches!(
            FourierSeries::new(1.0, 0.0, &[1.0; 17], &[1.0; 17]),
            Err(EnergyError::Config(ConfigError {
                field: "harmonics",
                value: 17.0,
                ..
            }))
        ));
        assert_eq!(
            FourierSeries::new(1.0, 0.0, &[1.0; 2], &[1.0; 3]),
            Err(EnergyError::LengthMismatch {
                buffer: "sin_rad",
                len: 3,
                expected: 2
            })
        );
        let a = Sinusoid::new(0.0, 1.0, 2.0, 0.0).expect("valid");
        let b = Sinusoid::new(0.0, 1.0, 2.1, 0.0).expect("valid");
        assert!(matches!(
            common_period(&[a, b]),
            Err(EnergyError::PeriodMismatch { joint: 1, .. })
        ));
        assert_eq!(common_period(&[a, a]), Ok(core::f64::consts::PI));
        let (mut q, mut qd, mut qdd) = ([0.0; 7], [0.0; 7], [0.0; 7]);
        assert_eq!(
            sample_cycle(&a, &mut q, &mut qd, &mut qdd),
            Err(EnergyError::TooFewSamples { samples: 7, min: 8 })
        );
        let (mut q, mut qd, mut qdd) = ([0.0; 8], [0.0; 8], [0.0; 9]);
        assert_eq!(
            sample_cycle(&a, &mut q, &mut qd, &mut qdd),
            Err(EnergyError::LengthMismatch {
                buffer: "qdd",
                len: 9,
                expected: 8
            })
        );
    }
}
