//! The inertia `I_i` and damping `β_i` of a joint from a step response, as D3.2.2 §4.7 does
//! "in the first phase of each experiment" before the ILC of [`crate::control::ilc`] (whose
//! decentralized model eq. (72)-(73) needs them).
//!
//! # The experiment ([`record_step`])
//! Hold the joint at its current equilibrium `r₀` with the given preset `d` for a settling
//! time, then step the equilibrium command to `r₀ + Δr` and record the joint's state at the
//! control period into a caller buffer. Other joints hold where they are. Every command is
//! checked against the device's [`JointLimits`] *before the motors are switched on*: a step or
//! preset outside them is refused ([`EstimateError::Limit`]), never sent. The motors are
//! switched off at the end, whatever happened.
//!
//! # The fit ([`fit_step_response`])
//! A linear least-squares fit of the joint's own equation (D3.2.2 eq. (72) with `τ = −τ_e`)
//!
//! `I q̈_k + β q̇_k + c = −τ_e(q_k − r_k, d_k)`
//!
//! over the recorded samples, with `q̇_k`, `q̈_k` the central differences of the recorded
//! angle, `r_k`, `d_k` the *measured* equilibrium and preset (so a servo's lag is in the data,
//! not an error of the fit), `τ_e` the spring model (eq. (87) for a qbmove: the
//! stiffening with deflection is modelled, not linearized), and `c` a constant torque (a
//! gravity or offset load, `c = −I Δ` of eq. (73); reported). Chosen over the logarithmic
//! decrement of the peaks because it uses every sample, needs no linear spring (the qbmove's
//! stiffness at a 0.2 rad deflection is twice its value at rest, so the ringing frequency
//! changes as it decays), and needs no peak detection; and because it is exact for the model
//! it identifies: on noise-free samples its only error is the central differences'
//! `O(ω²T²)` (below 0.1 % at `ωT = 0.1`).
//!
//! Reported besides `I`, `β`: `ω_n = √(σ/I)` and `ζ = β/(2√(σI))` with `σ` the stiffness at
//! zero deflection at the preset, and the relative RMS residual of the equation.
//!
//! # Checks
//! The response must move (the final value at least 20 % of the step away from the start),
//! oscillate (an overshoot of at least 2 % of the move: an over-damped response determines
//! `I` poorly) and settle (over the last 10 % of the record within 5 % of the move). A record
//! shorter than [`MIN_SAMPLES`] is refused.
//!
//! # What spoils it
//! - **Coulomb friction** is not in the model: the fit absorbs it into `β` (an equivalent
//!   viscous damping, too large for small oscillations) and the residual grows; the response
//!   also stops short of its equilibrium (inside the dead band `|φ| ≤ F/σ`), which the
//!   constant `c` partly absorbs.
//! - **Encoder quantization** of step `δ` adds noise of about `δ/√12` to `q`, amplified by
//!   the second difference into `q̈` noise of about `δ/T²`: sampling faster makes it worse.
//!   The fit stays unbiased in `I` only while that noise is small against `ω²·amplitude`;
//!   choose `T` so that `δ/T² ≪ ω² Δr` (a 14-bit encoder, `δ = 2π/2¹⁴ = 3.8e-4` rad, at
//!   `T = 2` ms gives 96 rad/s², against `ω² Δr ≈ 45` rad/s² for `ω = 15`, `Δr = 0.2`: too
//!   noisy; at `T = 10` ms, 3.8 rad/s²).

use core::fmt;

use crate::error::{Allowed, ConfigError};
use crate::hal::{Actuator, Clock, JointCommand, JointLimits, JointState};
use crate::math::sqrt;
use crate::model::spring::Spring;
use crate::run::DeviceOp;

/// The fewest samples [`fit_step_response`] accepts.
pub const MIN_SAMPLES: usize = 32;

/// The experiment of [`record_step`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepTest {
    /// The joint to identify (0-based).
    pub joint: usize,
    /// The preset `d` held during the test (rad).
    pub preset_rad: f64,
    /// The equilibrium step `Δr` (rad), from the joint's equilibrium at the start.
    pub step_rad: f64,
    /// The control (and recording) period (ns).
    pub period_ns: u64,
    /// How long the joint is held before the step (ns).
    pub settle_ns: u64,
}

/// What [`fit_step_response`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepEstimate {
    /// `I` (kg m²).
    pub inertia_kg_m2: f64,
    /// `β` (N m s/rad).
    pub damping_nm_s_per_rad: f64,
    /// The constant torque `c` of the fit (N m; `−I Δ` of eq. (73)).
    pub constant_torque_nm: f64,
    /// `σ`, the stiffness at zero deflection at the preset (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// `ω_n = √(σ/I)` (rad/s).
    pub natural_frequency_rad_per_sec: f64,
    /// `ζ = β/(2√(σI))`.
    pub damping_ratio: f64,
    /// RMS of the equation's residual over RMS of its right-hand side (0 for a perfect fit).
    pub relative_residual: f64,
    /// Samples used.
    pub samples: usize,
}

/// Why an estimation failed. `E` is the device's error.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum EstimateError<E> {
    /// The device failed.
    Device {
        /// What was being done.
        op: DeviceOp,
        /// When (ns, on the device's clock).
        t_ns: u64,
        /// The device's own error.
        error: E,
    },
    /// A parameter of the test out of range (the joint index, the period).
    Config(ConfigError),
    /// A caller buffer of the wrong length.
    BufferTooShort {
        /// `"states"` or `"record"`.
        buffer: &'static str,
        /// Its length.
        len: usize,
        /// The length it needs.
        required: usize,
    },
    /// The test would command outside the joint's limits; nothing was sent.
    Limit {
        /// `"equilibrium_rad"` or `"preset_rad"`.
        field: &'static str,
        /// The value.
        value: f64,
        /// The allowed range's lower end.
        min: f64,
        /// The allowed range's upper end.
        max: f64,
    },
    /// The spring is not set by a preset.
    SpringWithoutPreset,
    /// The joint did not follow the step: its final value moved less than 20 % of the step.
    NoResponse {
        /// The move (final minus initial angle, rad).
        moved_rad: f64,
    },
    /// The response does not oscillate: overshoot below 2 % of the move.
    NoOscillation {
        /// The overshoot as a fraction of the move.
        overshoot_fraction: f64,
    },
    /// The response has not settled within the record: the last 10 % of it moves more than
    /// 5 % of the move (record longer, or step smaller).
    NotSettled {
        /// The largest excursion over the last 10 %, as a fraction of the move.
        excursion_fraction: f64,
    },
    /// The fit is degenerate (a record without motion) or non-physical (`I ≤ 0` or `β < 0`).
    BadFit {
        /// The inertia the fit gave (kg m²).
        inertia_kg_m2: f64,
        /// The damping the fit gave (N m s/rad).
        damping_nm_s_per_rad: f64,
    },
}

impl<E> From<ConfigError> for EstimateError<E> {
    fn from(e: ConfigError) -> Self {
        EstimateError::Config(e)
    }
}

impl<E: fmt::Display> fmt::Display for EstimateError<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EstimateError::Device { op, t_ns, error } => {
                write!(f, "{} at {t_ns} ns: {error}", op.doing())
            }
            EstimateError::Config(e) => write!(f, "{e}"),
            EstimateError::BufferTooShort {
                buffer,
                len,
                required,
            } => write!(f, "buffer {buffer} has {len} entries, needs {required}"),
            EstimateError::Limit {
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "step test: {}; refused",
                ConfigError::new(
                    field,
                    *value,
                    Allowed::Range {
                        min: *min,
                        max: *max
                    }
                )
            ),
            EstimateError::SpringWithoutPreset => {
                write!(f, "the spring is not set by a preset")
            }
            EstimateError::NoResponse { moved_rad } => {
                write!(
                    f,
                    "the joint moved {moved_rad} rad: less than 20 % of the step"
                )
            }
            EstimateError::NoOscillation { overshoot_fraction } => write!(
                f,
                "the response does not oscillate (overshoot {overshoot_fraction} of the move, \
                 needs 0.02)"
            ),
            EstimateError::NotSettled { excursion_fraction } => write!(
                f,
                "the response has not settled (last 10 % moves {excursion_fraction} of the move, \
                 needs < 0.05): record longer"
            ),
            EstimateError::BadFit {
                inertia_kg_m2,
                damping_nm_s_per_rad,
            } => write!(
                f,
                "degenerate or non-physical fit: I = {inertia_kg_m2} kg m², \
                 β = {damping_nm_s_per_rad} N m s/rad"
            ),
        }
    }
}

impl<E: fmt::Debug + fmt::Display> core::error::Error for EstimateError<E> {}

fn check_in<E>(
    field: &'static str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), EstimateError<E>> {
    if value >= min && value <= max {
        Ok(())
    } else {
        Err(EstimateError::Limit {
            field,
            value,
            min,
            max,
        })
    }
}

/// Run the step test on `device` and record joint `test.joint`'s state at every period into
/// `record` (`record[0]` is read as the step is commanded; `record.len()` samples, at least
/// [`MIN_SAMPLES`]). `states` must hold one entry per joint. See the [module docs](self).
pub fn record_step<D>(
    device: &mut D,
    test: &StepTest,
    states: &mut [JointState],
    record: &mut [JointState],
) -> Result<(), EstimateError<D::Error>>
where
    D: Actuator + Clock + ?Sized,
{
    let joints = device.joints();
    if test.joint >= joints {
        return Err(EstimateError::Config(ConfigError::new(
            "joint",
            test.joint as f64,
            Allowed::Range {
                min: 0.0,
                max: joints as f64 - 1.0,
            },
        )));
    }
    if test.period_ns == 0 {
        return Err(EstimateError::Config(ConfigError::new(
            "period_ns",
            0.0,
            Allowed::Positive,
        )));
    }
    crate::error::finite("step_rad", test.step_rad)?;
    crate::error::finite("preset_rad", test.preset_rad)?;
    if joints > MAX_JOINTS {
        return Err(EstimateError::Config(ConfigError::new(
            "joints",
            joints as f64,
            Allowed::Range {
                min: 1.0,
                max: MAX_JOINTS as f64,
            },
        )));
    }
    if states.len() != joints {
        return Err(EstimateError::BufferTooShort {
            buffer: "states",
            len: states.len(),
            required: joints,
        });
    }
    if record.len() < MIN_SAMPLES {
        return Err(EstimateError::BufferTooShort {
            buffer: "record",
            len: record.len(),
            required: MIN_SAMPLES,
        });
    }
    let device_error = |op, t_ns, error| EstimateError::Device { op, t_ns, error };
    device
        .read(states)
        .map_err(|e| device_error(DeviceOp::Read, device.now_ns(), e))?;
    let limits: JointLimits = device.limits(test.joint);
    let r0 = states[test.joint].equilibrium_rad();
    let target = r0 + test.step_rad;
    check_in(
        "preset_rad",
        test.preset_rad,
        limits.preset_rad.min,
        limits.preset_rad.max,
    )?;
    for r in [r0, target] {
        check_in(
            "equilibrium_rad",
            r,
            limits.equilibrium_rad.min,
            limits.equilibrium_rad.max,
        )?;
    }
    let result: Result<(), EstimateError<D::Error>> = (|| {
        device
            .set_enabled(true)
            .map_err(|e| device_error(DeviceOp::Enable, device.now_ns(), e))?;
        let start = device.now_ns();
        command_all(device, states, test, r0)?;
        let step_at = start.saturating_add(test.settle_ns);
        device.wait_until_ns(step_at);
        device
            .read(states)
            .map_err(|e| device_error(DeviceOp::Read, device.now_ns(), e))?;
        record[0] = states[test.joint];
        command_all(device, states, test, target)?;
        for (k, slot) in record.iter_mut().enumerate().skip(1) {
            let t = step_at.saturating_add((k as u64).saturating_mul(test.period_ns));
            device.wait_until_ns(t);
            device
                .read(states)
                .map_err(|e| device_error(DeviceOp::Read, t, e))?;
            *slot = states[test.joint];
        }
        Ok(())
    })();
    let off = device.set_enabled(false);
    result?;
    off.map_err(|e| device_error(DeviceOp::Disable, device.now_ns(), e))
}

/// The most joints [`record_step`] commands (its command buffer is a fixed array: no
/// allocation).
pub const MAX_JOINTS: usize = 16;

/// Command every joint: the tested one to `(r, preset)`, the others to hold their measured
/// equilibrium and preset.
fn command_all<D>(
    device: &mut D,
    states: &[JointState],
    test: &StepTest,
    r: f64,
) -> Result<(), EstimateError<D::Error>>
where
    D: Actuator + Clock + ?Sized,
{
    let mut cmds = [JointCommand::EquilibriumPreset {
        equilibrium_rad: 0.0,
        preset_rad: 0.0,
    }; MAX_JOINTS];
    let n = states.len().min(MAX_JOINTS);
    for (i, (c, s)) in cmds.iter_mut().zip(states).enumerate() {
        *c = if i == test.joint {
            JointCommand::EquilibriumPreset {
                equilibrium_rad: r,
                preset_rad: test.preset_rad,
            }
        } else {
            JointCommand::EquilibriumPreset {
                equilibrium_rad: s.equilibrium_rad(),
                preset_rad: s.preset_rad(),
            }
        };
    }
    device
        .command(&cmds[..n])
        .map_err(|error| EstimateError::Device {
            op: DeviceOp::Command,
            t_ns: device.now_ns(),
            error,
        })
}

/// Fit `I`, `β` (and a constant torque) to a recorded step response `record` sampled every
/// `period_secs`, with the joint's spring model `spring`. See the [module docs](self).
#[allow(clippy::needless_range_loop)] // the normal equations' subscripts
pub fn fit_step_response<S: Spring, E>(
    spring: &S,
    record: &[JointState],
    period_secs: f64,
) -> Result<StepEstimate, EstimateError<E>> {
    crate::error::positive("period_secs", period_secs)?;
    let n = record.len();
    if n < MIN_SAMPLES {
        return Err(EstimateError::BufferTooShort {
            buffer: "record",
            len: n,
            required: MIN_SAMPLES,
        });
    }
    // Shape checks: moved, oscillated, settled.
    let tail = n / 10;
    let q_final = record[n - tail..].iter().map(|s| s.shaft_rad).sum::<f64>() / tail as f64;
    let q_start = record[0].shaft_rad;
    let moved = q_final - q_start;
    let step = record[n - 1].equilibrium_rad() - record[0].equilibrium_rad();
    if !(moved.is_finite() && moved.abs() >= 0.2 * step.abs() && moved != 0.0) {
        return Err(EstimateError::NoResponse { moved_rad: moved });
    }
    let overshoot = record
        .iter()
        .map(|s| (s.shaft_rad - q_final) / moved)
        .fold(f64::NEG_INFINITY, f64::max);
    if overshoot.is_nan() || overshoot < 0.02 {
        return Err(EstimateError::NoOscillation {
            overshoot_fraction: overshoot,
        });
    }
    let excursion = record[n - tail..]
        .iter()
        .map(|s| ((s.shaft_rad - q_final) / moved).abs())
        .fold(0.0, f64::max);
    if excursion.is_nan() || excursion >= 0.05 {
        return Err(EstimateError::NotSettled {
            excursion_fraction: excursion,
        });
    }
    // Least squares: [q̈, q̇, 1]·[I, β, c] = −τ_e, normal equations accumulated in place.
    let mut ata = [[0.0f64; 3]; 3];
    let mut atb = [0.0f64; 3];
    let mut yy = 0.0;
    let h = period_secs;
    for w in record.windows(3) {
        let (q0, q1, q2) = (w[0].shaft_rad, w[1].shaft_rad, w[2].shaft_rad);
        let qd = (q2 - q0) / (2.0 * h);
        let qdd = (q2 - 2.0 * q1 + q0) / (h * h);
        let u = spring
            .input_for_preset(w[1].preset_rad())
            .ok_or(EstimateError::SpringWithoutPreset)?;
        let y = -spring.torque(q1 - w[1].equilibrium_rad(), u);
        let row = [qdd, qd, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                ata[i][j] += row[i] * row[j];
            }
            atb[i] += row[i] * y;
        }
        yy += y * y;
    }
    let x = solve3(ata, atb);
    let (inertia, damping) = (x[0], x[1]);
    if !(inertia.is_finite() && inertia > 0.0 && damping.is_finite() && damping >= 0.0) {
        return Err(EstimateError::BadFit {
            inertia_kg_m2: inertia,
            damping_nm_s_per_rad: damping,
        });
    }
    // Residual Σ(a·x − y)² = xᵀAᵀAx − 2xᵀAᵀy + yᵀy.
    let mut rr = yy;
    for i in 0..3 {
        rr -= 2.0 * x[i] * atb[i];
        for j in 0..3 {
            rr += x[i] * ata[i][j] * x[j];
        }
    }
    let u = spring
        .input_for_preset(record[n - 1].preset_rad())
        .ok_or(EstimateError::SpringWithoutPreset)?;
    let sigma = spring.stiffness(0.0, u);
    Ok(StepEstimate {
        inertia_kg_m2: inertia,
        damping_nm_s_per_rad: damping,
        constant_torque_nm: x[2],
        stiffness_nm_per_rad: sigma,
        natural_frequency_rad_per_sec: sqrt(sigma / inertia),
        damping_ratio: damping / (2.0 * sqrt(sigma * inertia)),
        relative_residual: if yy > 0.0 {
            sqrt(rr.max(0.0) / yy)
        } else {
            0.0
        },
        samples: n - 2,
    })
}

/// `A x = b` for a symmetric 3×3 `A`, by Gaussian elimination with partial pivoting; NaN
/// entries for a singular `A`.
#[allow(clippy::needless_range_loop)] // a[r][c] as in the textbook elimination
fn solve3(mut a: [[f64; 3]; 3], mut b: [f64; 3]) -> [f64; 3] {
    let scale = a.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for col in 0..3 {
        let mut p = col;
        for r in col + 1..3 {
            if a[r][col].abs() > a[p][col].abs() {
                p = r;
            }
        }
        if a[p][col].abs() <= 1e-14 * scale || scale == 0.0 {
            return [f64::NAN; 3];
        }
        a.swap(col, p);
        b.swap(col, p);
        for r in col + 1..3 {
            let f = a[r][col] / a[col][col];
            for c in col..3 {
                a[r][c] -= f * a[col][c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        let mut v = b[r];
        for c in r + 1..3 {
            v -= a[r][c] * x[c];
        }
        x[r] = v / a[r][r];
    }
    x
}

/// [`record_step`] then [`fit_step_response`] with `spring`, the model of the tested joint's
/// spring (at the test's preset).
pub fn estimate_step_response<D, S>(
    device: &mut D,
    spring: &S,
    test: &StepTest,
    states: &mut [JointState],
    record: &mut [JointState],
) -> Result<StepEstimate, EstimateError<D::Error>>
where
    D: Actuator + Clock + ?Sized,
    S: Spring,
{
    record_step(device, test, states, record)?;
    fit_step_response(spring, record, test.period_ns as f64 * 1e-9)
}

#[cfg(test)]
mod tests;
