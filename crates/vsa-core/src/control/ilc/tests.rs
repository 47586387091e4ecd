// Index loops mirror the per-sample subscripts of the paper (x[k], S(t_k), b(t_k)).
#![allow(clippy::needless_range_loop)]

extern crate std;

use std::vec;
use std::vec::Vec;

use core::sync::atomic::AtomicBool;

use super::*;
use crate::device::{DeviceConfig, PlantDevice};
use crate::disturbance::Impact;
use crate::hal::{Actuator, Interval, Reset};
use crate::model::joint::JointPlant;
use crate::model::spring::QbmoveSpring;
use crate::run::{RunError, RunSpec, StopReason, run};

const A: f64 = 6.7328;
const K: f64 = 0.0222;
const M: f64 = 0.5;

/// Eq. (87)'s stiffness, written out: `2ak·cosh(ad)·cosh(a(q − r)) + m`.
fn sigma_eq_87(phi: f64, d: f64) -> f64 {
    2.0 * A * K * libm::cosh(A * d) * libm::cosh(A * phi) + M
}

fn joint(delta: f64) -> DecentralizedJoint<QbmoveSpring> {
    DecentralizedJoint::new(0.005, 0.02, QbmoveSpring::PAPER_EQ_87, delta).expect("valid")
}

#[test]
fn linearization_from_the_model_layer_matches_eq_87_closed_form() {
    let j = joint(0.0);
    for &(q, qd, r, d) in &[
        (0.0, 0.0, 0.0, 0.0),
        (0.2, 1.0, 0.1, 0.3),
        (-0.26, -0.4, -0.1, 0.5),
        (0.5, 2.0, 0.55, 0.17),
    ] {
        let l = j.linearize(q, qd, r, d).expect("in range");
        let sigma = sigma_eq_87(q - r, d);
        let tol = 1e-12 * sigma / 0.005;
        assert_eq!(l.a[0], [0.0, 1.0]);
        assert!((l.a[1][0] + sigma / 0.005).abs() < tol, "{l:?} σ = {sigma}");
        assert!((l.a[1][1] + 0.02 / 0.005).abs() < 1e-12, "{l:?}");
        assert!(
            (l.b_rad_per_s2_per_rad - sigma / 0.005).abs() < tol,
            "{l:?}"
        );
        assert!(l.b_rad_per_s2_per_rad > 0.0);
        // Stable: trace < 0, det > 0.
        assert!(l.a[1][1] < 0.0 && -l.a[1][0] > 0.0);
    }
}

#[test]
fn eq_72_with_the_link_torque_sign_is_what_the_linearization_differentiates() {
    // Finite differences of eq. (72) (τ = −τ_e) reproduce A and B; the opposite sign would
    // give +σ/I (an unstable model).
    let j = joint(1.5);
    let (q, qd, r, d) = (0.15, 0.7, 0.05, 0.25);
    let l = j.linearize(q, qd, r, d).expect("ok");
    let h = 1e-6;
    let f = |q: f64, qd: f64, r: f64| j.derivative(q, qd, r, d).expect("preset")[1];
    let dq = (f(q + h, qd, r) - f(q - h, qd, r)) / (2.0 * h);
    let dqd = (f(q, qd + h, r) - f(q, qd - h, r)) / (2.0 * h);
    let dr = (f(q, qd, r + h) - f(q, qd, r - h)) / (2.0 * h);
    assert!((dq - l.a[1][0]).abs() < 1e-5 * dq.abs(), "{dq} {l:?}");
    assert!((dqd - l.a[1][1]).abs() < 1e-6, "{dqd} {l:?}");
    assert!(
        (dr - l.b_rad_per_s2_per_rad).abs() < 1e-5 * dr.abs(),
        "{dr} {l:?}"
    );
    assert!(dq < 0.0);
    // At rest at the equilibrium only Δ acts.
    assert_eq!(j.derivative(0.3, 0.0, 0.3, d).expect("ok"), [0.0, 1.5]);
}

/// Eq. (88)'s trajectory `q_d = −(π/12) cos 2t` sampled at `period` for `n` samples.
fn eq_88(n: usize, period: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let w = 2.0;
    let amp = core::f64::consts::PI / 12.0;
    let t = |k: usize| k as f64 * period;
    (
        (0..n).map(|k| -amp * libm::cos(w * t(k))).collect(),
        (0..n).map(|k| amp * w * libm::sin(w * t(k))).collect(),
        (0..n).map(|k| amp * w * w * libm::cos(w * t(k))).collect(),
    )
}

#[test]
fn nominal_feedforward_solves_the_inverse_dynamics_at_every_sample() {
    let (q, qd, qdd) = eq_88(400, 0.005);
    for (delta, d) in [(0.0, 0.0), (-3.0, 0.4)] {
        let j = joint(delta);
        let preset = vec![d; 400];
        let traj = Trajectory {
            q_rad: &q,
            qd_rad_per_sec: &qd,
            qdd_rad_per_s2: &qdd,
            preset_rad: &preset,
        };
        let mut r0 = vec![0.0; 400];
        j.nominal_feedforward(&traj, &NewtonConfig::default(), &mut r0)
            .expect("converges");
        for k in 0..400 {
            let xd = j.derivative(q[k], qd[k], r0[k], d).expect("ok");
            assert!(
                (xd[1] - qdd[k]).abs() < 1e-9,
                "sample {k}: {xd:?} vs {}",
                qdd[k]
            );
        }
        // Soft springs need a deflection to accelerate: r⁰ ≠ q_d.
        assert!(r0.iter().zip(&q).any(|(r, q)| (r - q).abs() > 2e-3));
    }
}

/// A spring whose torque saturates at ±0.1 N m (to make the Newton solve fail).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Saturating;

impl Spring for Saturating {
    fn torque(&self, phi: f64, _u: f64) -> f64 {
        0.1 * libm::tanh(phi)
    }
    fn stiffness(&self, phi: f64, _u: f64) -> f64 {
        let c = libm::cosh(phi);
        0.1 / (c * c)
    }
    fn torque_coefficient(&self, _u: f64) -> f64 {
        0.1
    }
    fn torque_with(&self, phi: f64, c: f64) -> f64 {
        c * libm::tanh(phi)
    }
    fn d_torque_d_input(&self, _phi: f64, _u: f64) -> f64 {
        0.0
    }
    fn energy(&self, phi: f64, _u: f64) -> f64 {
        0.1 * libm::log(libm::cosh(phi))
    }
    fn input_range(&self) -> Interval {
        Interval::new(0.0, 1.0)
    }
    fn preset_rad(&self, u: f64) -> f64 {
        u
    }
    fn input_for_preset(&self, d: f64) -> Option<f64> {
        Some(d)
    }
    fn input_for_stiffness(&self, _s: f64) -> Result<f64, ConfigError> {
        Ok(0.0)
    }
}

#[test]
fn newton_failures_name_the_sample_and_why() {
    let (q, qd, mut qdd) = eq_88(50, 0.01);
    let preset = vec![0.2; 50];
    let mut r0 = vec![0.0; 50];
    // Too few iterations for the sinh spring at a large torque.
    qdd[3] = 400.0;
    let traj = Trajectory {
        q_rad: &q,
        qd_rad_per_sec: &qd,
        qdd_rad_per_s2: &qdd,
        preset_rad: &preset,
    };
    let tight = NewtonConfig {
        tolerance_rad: 1e-12,
        max_iterations: 1,
    };
    let e = joint(0.0)
        .nominal_feedforward(&traj, &tight, &mut r0)
        .expect_err("one iteration is not enough");
    assert!(
        matches!(
            e,
            IlcError::Feedforward {
                sample: 0,
                failure: NewtonFailure::NotConverged { iterations: 1, .. }
            }
        ),
        "{e:?}"
    );
    // A torque the spring cannot give: no bracket, at sample 3 (2 N m > 0.1 N m).
    let sat = DecentralizedJoint::new(0.005, 0.02, Saturating, 0.0).expect("valid");
    let e = sat
        .nominal_feedforward(&traj, &NewtonConfig::default(), &mut r0)
        .expect_err("saturates");
    assert!(
        matches!(
            e,
            IlcError::Feedforward {
                sample: 3,
                failure: NewtonFailure::NoBracket { .. }
            }
        ),
        "{e:?}"
    );
    // A NaN in the trajectory.
    let mut nan = qdd.clone();
    nan[3] = f64::NAN;
    let traj = Trajectory {
        qdd_rad_per_s2: &nan,
        ..traj
    };
    let e = joint(0.0)
        .nominal_feedforward(&traj, &NewtonConfig::default(), &mut r0)
        .expect_err("NaN");
    assert!(
        matches!(
            e,
            IlcError::Feedforward {
                sample: 3,
                failure: NewtonFailure::NonFinite {
                    field: "qdd_rad_per_s2",
                    ..
                }
            }
        ),
        "{e:?}"
    );
    // A trajectory buffer shorter than the horizon.
    let mut long = vec![0.0; 51];
    let e = joint(0.0)
        .nominal_feedforward(&traj, &NewtonConfig::default(), &mut long)
        .expect_err("short");
    assert_eq!(
        e,
        IlcError::BufferLength {
            buffer: "q_rad",
            joint: None,
            len: 50,
            required: 51
        }
    );
    let mut a = vec![[[0.0; 2]; 2]; 50];
    let e = joint(0.0)
        .linearize_along(&traj, &r0[..10], &mut a, &mut r0.clone())
        .expect_err("short r0");
    assert!(
        matches!(
            e,
            IlcError::BufferLength {
                buffer: "r0_rad",
                ..
            }
        ),
        "{e:?}"
    );
}

/// The stabilizing solution of the continuous ARE `AᵀS + SA − SBR⁻¹BᵀS + Q = 0` for
/// `A = [[0, 1], [−a, −c]]`, `B = [0, b]ᵀ`, `Q = diag(q₁, q₂)`, in closed form (with
/// `g = b²/R`): `s₁₂ = (−a + √(a² + g q₁))/g`, `s₂₂ = (−c + √(c² + g(2s₁₂ + q₂)))/g`,
/// `s₁₁ = a s₂₂ + c s₁₂ + g s₁₂ s₂₂`.
fn are_2x1(a: f64, c: f64, b: f64, q1: f64, q2: f64, r: f64) -> Mat2 {
    let g = b * b / r;
    let s12 = (-a + libm::sqrt(a * a + g * q1)) / g;
    let s22 = (-c + libm::sqrt(c * c + g * (2.0 * s12 + q2))) / g;
    let s11 = a * s22 + c * s12 + g * s12 * s22;
    [[s11, s12], [s12, s22]]
}

#[test]
fn the_are_closed_form_solves_the_are() {
    let (a, c, b, r) = (160.0, 4.0, 160.0, 3.0);
    let s = are_2x1(a, c, b, 1.0, 0.0, r);
    let am = [[0.0, 1.0], [-a, -c]];
    // Residual AᵀS + SA − S B R⁻¹ Bᵀ S + Q.
    for i in 0..2 {
        for j in 0..2 {
            let mut v = if i == 0 && j == 0 { 1.0 } else { 0.0 };
            for k in 0..2 {
                v += am[k][i] * s[k][j] + s[i][k] * am[k][j];
            }
            v -= s[i][1] * b * b / r * s[1][j];
            assert!(v.abs() < 1e-12, "({i}, {j}): {v}");
        }
    }
}

#[test]
fn offline_gains_follow_eq_83_85_86_and_converge_at_rate_epsilon() {
    // Time-varying coefficients (frozen-time ARE at each sample's a, b).
    let n = 300;
    let r = 3.0;
    let mut s = vec![[[0.0; 2]; 2]; n];
    let mut b = vec![0.0; n];
    for k in 0..n {
        let sigma = 0.8 + 0.5 * libm::sin(0.03 * k as f64).abs();
        b[k] = sigma / 0.005;
        s[k] = are_2x1(b[k], 4.0, b[k], 1.0, 0.0, r);
    }
    for eps in [0.0, 0.5, DEFAULT_EPSILON] {
        let mut k_off = vec![[0.0; 2]; n];
        let rep = offline_gains(&s, &b, r, eps, &mut k_off).expect("valid");
        let (mut ip, mut id) = (0.0, 0.0);
        for k in 0..n {
            let w = if k == 0 || k == n - 1 { 0.5 } else { 1.0 };
            ip += w * b[k] * s[k][1][0] / r;
            id += w * b[k] * s[k][1][1] / r;
        }
        assert!((rep.position_velocity_ratio_per_sec - ip / id).abs() < 1e-12 * ip / id);
        for k in 0..n {
            let alpha = eps * (1.0 + b[k] * b[k] * s[k][1][1] / r);
            let kd = (1.0 + alpha) / b[k];
            assert!((k_off[k][1] - kd).abs() < 1e-14 * kd, "{k}");
            assert!(
                (k_off[k][0] - ip / id * kd).abs() < 1e-12 * kd * ip / id,
                "{k}"
            );
            // K_off B = 1 + α: factor α/(1 + R⁻¹BᵀSB) = ε.
            let f = convergence_factor(k_off[k], b[k], &s[k], r);
            assert!((f - eps).abs() < 1e-12, "{k}: {f}");
        }
        assert!((rep.max_convergence_factor - eps).abs() < 1e-12, "{rep:?}");
    }
}

#[test]
fn bad_gain_inputs_name_what_and_where() {
    let s = vec![are_2x1(160.0, 4.0, 160.0, 1.0, 0.0, 3.0); 10];
    let mut b = vec![160.0; 10];
    let mut k = vec![[0.0; 2]; 10];
    for r in [0.0, -1.0, f64::NAN] {
        let e = offline_gains(&s, &b, r, 0.9, &mut k).expect_err("R ≤ 0");
        assert!(
            matches!(e, IlcError::Config(ConfigError { field: "r", .. })),
            "{e:?}"
        );
    }
    for eps in [1.0, -0.1, 1.5, f64::NAN] {
        let e = offline_gains(&s, &b, 3.0, eps, &mut k).expect_err("ε outside [0, 1)");
        assert!(
            matches!(
                e,
                IlcError::Config(ConfigError {
                    field: "epsilon",
                    ..
                })
            ),
            "{e:?}"
        );
    }
    let e = offline_gains(&s[..9], &b, 3.0, 0.9, &mut k).expect_err("short S");
    assert_eq!(
        e,
        IlcError::BufferLength {
            buffer: "s",
            joint: None,
            len: 9,
            required: 10
        }
    );
    b[4] = 0.0;
    let e = offline_gains(&s, &b, 3.0, 0.9, &mut k).expect_err("b = 0");
    assert!(
        matches!(
            e,
            IlcError::BadSample {
                buffer: "b",
                sample: 4,
                ..
            }
        ),
        "{e:?}"
    );
    // Q = 0: no velocity gain, eq. (86) undefined.
    let zero = vec![[[0.0; 2]; 2]; 10];
    let e = offline_gains(&zero, &[160.0; 10], 3.0, 0.9, &mut k).expect_err("∫K_don = 0");
    assert_eq!(
        e,
        IlcError::Eq86Undefined {
            k_pon_integral: 0.0,
            k_don_integral: 0.0
        }
    );
}

#[test]
fn update_is_eq_69_71_sample_by_sample() {
    let applied = [0.1, 0.2, 0.3];
    let measured = [[0.0, 1.0], [0.5, -1.0], [1.0, 0.0]];
    let q = [0.1, 0.4, 1.0];
    let qd = [1.5, -1.0, 2.0];
    let k = [[2.0, 0.5], [1.0, 1.0], [3.0, 0.25]];
    let mut out = [0.0; 3];
    update(&applied, &measured, &q, &qd, &k, &mut out).expect("ok");
    let expect = [
        0.1 + 2.0 * 0.1 + 0.5 * 0.5,
        0.2 + 1.0 * -0.1,
        0.3 + 0.25 * 2.0,
    ];
    for i in 0..3 {
        assert!((out[i] - expect[i]).abs() < 1e-15, "{out:?} {expect:?}");
    }
    let bad = [[0.0, 1.0], [f64::NAN, -1.0], [1.0, 0.0]];
    let e = update(&applied, &bad, &q, &qd, &k, &mut out).expect_err("NaN");
    assert!(matches!(e, IlcError::BadSample { sample: 1, .. }), "{e:?}");
    let e = update(&applied[..2], &measured, &q, &qd, &k, &mut out).expect_err("short");
    assert!(
        matches!(
            e,
            IlcError::BufferLength {
                buffer: "applied_rad",
                len: 2,
                required: 3,
                ..
            }
        ),
        "{e:?}"
    );
}

#[test]
fn q_filter_is_zero_phase_with_the_butterworth_magnitude_squared() {
    let period = 0.005;
    let n = 4000;
    let r0: Vec<f64> = (0..n).map(|k| 0.3 * libm::sin(0.01 * k as f64)).collect();
    // Off: unchanged.
    let mut ff = r0.clone();
    ff[7] += 1.0;
    let before = ff.clone();
    q_filter(&mut ff, &r0, None, period).expect("off");
    assert_eq!(ff, before);
    // A constant learned part passes exactly (initial-state matching at both edges).
    let mut ff: Vec<f64> = r0.iter().map(|r| r + 0.25).collect();
    q_filter(&mut ff, &r0, Some(1.5), period).expect("ok");
    for k in 0..n {
        assert!(
            (ff[k] - r0[k] - 0.25).abs() < 1e-12,
            "{k}: {}",
            ff[k] - r0[k]
        );
    }
    // Sinusoids: gain |H(f)|² = 1/(1 + (f/f_c)⁴) (pre-warped, so exact at f_c), zero phase.
    let fc = 1.5;
    for (f, gain) in [
        (0.3, 1.0 / (1.0 + 0.2f64.powi(4))),
        (1.5, 0.5),
        (6.0, 1.0 / 257.0),
    ] {
        let w = 2.0 * core::f64::consts::PI * f;
        let x: Vec<f64> = (0..n).map(|k| libm::sin(w * k as f64 * period)).collect();
        let mut y = x.clone();
        q_filter(&mut y, &vec![0.0; n], Some(fc), period).expect("ok");
        // Project the middle half on sin and cos: the cos part is the phase error.
        let (mut s, mut c, mut norm) = (0.0, 0.0, 0.0);
        for k in n / 4..3 * n / 4 {
            let t = k as f64 * period;
            s += y[k] * libm::sin(w * t);
            c += y[k] * libm::cos(w * t);
            norm += libm::sin(w * t) * libm::sin(w * t);
        }
        let (g, ph) = (s / norm, c / norm);
        let warp = libm::tan(core::f64::consts::PI * f * period)
            / libm::tan(core::f64::consts::PI * fc * period);
        let exact = 1.0 / (1.0 + warp.powi(4));
        assert!((g - exact).abs() < 2e-3, "f = {f}: gain {g} vs {exact}");
        assert!((g - gain).abs() < 0.02, "f = {f}: gain {g} vs {gain}");
        assert!(ph.abs() < 2e-3, "f = {f}: phase part {ph}");
    }
    let e = q_filter(&mut ff, &r0, Some(100.0), period).expect_err("at Nyquist");
    assert!(
        matches!(
            e,
            IlcError::Config(ConfigError {
                field: "cutoff_hz",
                ..
            })
        ),
        "{e:?}"
    );
    let e = q_filter(&mut ff, &r0[..10], Some(1.0), period).expect_err("short r0");
    assert!(
        matches!(
            e,
            IlcError::BufferLength {
                buffer: "r0_rad",
                ..
            }
        ),
        "{e:?}"
    );
}

fn limits(eq: f64) -> JointLimits {
    JointLimits {
        motor_rad: Interval::new(-2.0, 2.0),
        equilibrium_rad: Interval::new(-eq, eq),
        preset_rad: Interval::new(0.0, 0.5),
        stiffness_nm_per_rad: Interval::new(0.8, 7.0),
        stiffness_change_time_secs: 0.0,
    }
}

#[test]
fn the_trial_controller_commands_records_holds_and_refuses() {
    let q = [0.0, 0.1, 0.2];
    let qd = [1.0, 1.0, 1.0];
    let preset = [0.1, 0.2, 0.3];
    let ff = [0.05, 0.15, 0.25];
    let k_on = [[0.5, 0.1], [0.5, 0.1], [0.5, 0.1]];
    let mut applied = [0.0; 4];
    let mut measured = [[0.0; 2]; 4];
    let period = 5_000_000;
    let j = IlcJoint {
        q_rad: &q,
        qd_rad_per_sec: &qd,
        preset_rad: &preset,
        feedforward_rad: &ff,
        k_on: &k_on,
        limits: limits(1.0),
        applied_rad: &mut applied,
        measured: &mut measured,
    };
    let mut c = IlcTrial::new([j], period).expect("valid");
    c.reset();
    assert!(
        c.joint(0)
            .expect("j0")
            .applied_rad
            .iter()
            .all(|v| v.is_nan())
    );
    let mut cmd = [JointCommand::Motors {
        motor_1_rad: 0.0,
        motor_2_rad: 0.0,
    }];
    let st = |q: f64, v: f64| JointState {
        shaft_rad: q,
        shaft_rad_per_sec: v,
        ..JointState::default()
    };
    // A tick 2 ms late still lands on sample 1 (round).
    c.step(period + 2_000_000, &[st(0.0, 0.0)], &mut cmd)
        .expect("ok");
    let r1 = 0.15 + 0.5 * 0.1 + 0.1 * 1.0;
    assert_eq!(
        cmd[0],
        JointCommand::EquilibriumPreset {
            equilibrium_rad: r1,
            preset_rad: 0.2
        }
    );
    // Past the horizon: the last sample holds, recorded at index 3.
    c.step(3 * period, &[st(0.2, 1.0)], &mut cmd).expect("ok");
    assert_eq!(
        cmd[0],
        JointCommand::EquilibriumPreset {
            equilibrium_rad: 0.25,
            preset_rad: 0.3
        }
    );
    let j = c.joint(0).expect("j0");
    assert_eq!(j.applied_rad[1], r1);
    assert_eq!(j.measured[3], [0.2, 1.0]);
    assert!(j.applied_rad[0].is_nan() && j.applied_rad[2].is_nan());
    // Beyond the records.
    let e = c
        .step(4 * period, &[st(0.2, 1.0)], &mut cmd)
        .expect_err("beyond");
    assert_eq!(
        e,
        IlcError::TickBeyondBuffers {
            joint: 0,
            buffer: "applied_rad",
            sample: 4,
            len: 4
        }
    );
    // Outside the equilibrium range: refused, named, nothing written.
    let before = cmd;
    let e = c.step(0, &[st(-3.0, 0.0)], &mut cmd).expect_err("limit");
    assert!(
        matches!(
            e,
            IlcError::Limit {
                joint: 0,
                sample: 0,
                field: "equilibrium_rad",
                min: -1.0,
                max: 1.0,
                ..
            }
        ),
        "{e:?}"
    );
    assert_eq!(cmd, before);
    assert!(c.joint(0).expect("j0").applied_rad[0].is_nan());
    // Construction checks the buffers.
    let mut a2 = [0.0; 3];
    let mut m2 = [[0.0; 2]; 3];
    let e = IlcTrial::new(
        [IlcJoint {
            q_rad: &q[..2],
            qd_rad_per_sec: &qd,
            preset_rad: &preset,
            feedforward_rad: &ff,
            k_on: &k_on,
            limits: limits(1.0),
            applied_rad: &mut a2,
            measured: &mut m2,
        }],
        period,
    )
    .expect_err("short q");
    assert_eq!(
        e,
        IlcError::BufferLength {
            buffer: "q_rad",
            joint: Some(0),
            len: 2,
            required: 3
        }
    );
}

#[test]
fn every_joint_is_checked_before_any_is_recorded_or_commanded() {
    let q = [0.0; 2];
    let preset = [0.1; 2];
    let k_on = [[0.0; 2]; 2];
    let (mut a0, mut a1) = ([0.0; 2], [0.0; 2]);
    let (mut m0, mut m1) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
    let joint = |ff: &'static [f64; 2], a, m| IlcJoint {
        q_rad: &q,
        qd_rad_per_sec: &q,
        preset_rad: &preset,
        feedforward_rad: ff,
        k_on: &k_on,
        limits: limits(0.5),
        applied_rad: a,
        measured: m,
    };
    let ok: &'static [f64; 2] = &[0.2; 2];
    let bad: &'static [f64; 2] = &[0.9; 2];
    let mut c = IlcTrial::new(
        [joint(ok, &mut a0, &mut m0), joint(bad, &mut a1, &mut m1)],
        1000,
    )
    .expect("valid");
    assert_eq!(Controller::joints(&c), Some(2));
    c.reset();
    let mut cmds = [JointCommand::Motors {
        motor_1_rad: 0.0,
        motor_2_rad: 0.0,
    }; 2];
    let e = c
        .step(0, &[JointState::default(); 2], &mut cmds)
        .expect_err("joint 1 out of range");
    assert!(
        matches!(
            e,
            IlcError::Limit {
                joint: 1,
                sample: 0,
                value: 0.9,
                ..
            }
        ),
        "{e:?}"
    );
    let [j0, _] = c.into_joints();
    assert!(j0.applied_rad[0].is_nan() && j0.measured[0][0].is_nan());
    assert!(matches!(cmds[0], JointCommand::Motors { .. }));
}

// ---------------------------------------------------------------------------------------------
// The learning loop on a simulated qbmove joint.

/// The simulated joint: I = 0.005 kg m², β = 0.02 N m s/rad, eq. (87)'s spring, the
/// equilibrium driven by a 40 rad/s servo (Braun et al. eq. (25)), the preset instant.
const INERTIA: f64 = 0.005;
const DAMPING: f64 = 0.02;
const SERVO_RAD_PER_SEC: f64 = 40.0;

struct Learning {
    n: usize,
    period_ns: u64,
    q: Vec<f64>,
    qd: Vec<f64>,
    preset: Vec<f64>,
    r0: Vec<f64>,
    k_on: Vec<[f64; 2]>,
    k_off: Vec<[f64; 2]>,
    device: PlantDevice<JointPlant<QbmoveSpring>, 1>,
}

fn learning(preset_rad: f64, servo: bool) -> Learning {
    let period_ns = 5_000_000; // 200 Hz
    let period = period_ns as f64 * 1e-9;
    let n = 1200; // 6 s
    let (q, qd, qdd) = eq_88(n, period);
    let preset = vec![preset_rad; n];
    let model = joint(0.0);
    let traj = Trajectory {
        q_rad: &q,
        qd_rad_per_sec: &qd,
        qdd_rad_per_s2: &qdd,
        preset_rad: &preset,
    };
    let mut r0 = vec![0.0; n];
    model
        .nominal_feedforward(&traj, &NewtonConfig::default(), &mut r0)
        .expect("r0");
    let mut a = vec![[[0.0; 2]; 2]; n];
    let mut b = vec![0.0; n];
    model
        .linearize_along(&traj, &r0, &mut a, &mut b)
        .expect("linearized");
    // Frozen-time LQR as a stand-in for the TVLQR of control::lqr: the steady-state ARE at
    // each sample's (A(t), B(t)), Q = diag(1, 0) and R = 3 as in Experiment 1.
    let r = 3.0;
    let s: Vec<Mat2> = (0..n)
        .map(|k| are_2x1(-a[k][1][0], -a[k][1][1], b[k], 1.0, 0.0, r))
        .collect();
    let k_on: Vec<[f64; 2]> = (0..n)
        .map(|k| [b[k] * s[k][1][0] / r, b[k] * s[k][1][1] / r])
        .collect();
    let mut k_off = vec![[0.0; 2]; n];
    let rep = offline_gains(&s, &b, r, DEFAULT_EPSILON, &mut k_off).expect("gains");
    assert!((rep.max_convergence_factor - DEFAULT_EPSILON).abs() < 1e-12);
    let params = JointParams::new(INERTIA, DAMPING, QbmoveSpring::PAPER_EQ_87).expect("valid");
    let act = if servo {
        Actuation::new(Some(SERVO_RAD_PER_SEC), None).expect("valid")
    } else {
        Actuation::INSTANT
    };
    // At rest at q_d(0) = −π/12 with the equilibrium there.
    let plant = JointPlant::at_rest(params, act, Actuation::INSTANT, [q[0]], [preset_rad]);
    let device = PlantDevice::new(plant, DeviceConfig::default(), Impact::NONE).expect("device");
    Learning {
        n,
        period_ns,
        q,
        qd,
        preset,
        r0,
        k_on,
        k_off,
        device,
    }
}

/// Run `trials` ILC iterations, returning the RMS position error of each (rad); `None` for a
/// trial whose run failed (a refused command: the law diverged).
fn learn(l: &mut Learning, trials: usize, cutoff_hz: Option<f64>) -> Vec<Option<f64>> {
    let mut ff = l.r0.clone();
    let mut applied = vec![0.0; l.n];
    let mut measured = vec![[0.0; 2]; l.n];
    let mut errors = Vec::new();
    let limits = l.device.limits(0);
    for _ in 0..trials {
        l.device.reset().expect("reset");
        let trial = IlcTrial::new(
            [IlcJoint {
                q_rad: &l.q,
                qd_rad_per_sec: &l.qd,
                preset_rad: &l.preset,
                feedforward_rad: &ff,
                k_on: &l.k_on,
                limits,
                applied_rad: &mut applied,
                measured: &mut measured,
            }],
            l.period_ns,
        )
        .expect("trial");
        let mut states = [JointState::default()];
        let mut cmds = [JointCommand::Motors {
            motor_1_rad: 0.0,
            motor_2_rad: 0.0,
        }];
        let out = run(
            &mut l.device,
            trial,
            &RunSpec::new(l.period_ns, l.n as u64 * l.period_ns),
            &AtomicBool::new(false),
            &mut states,
            &mut cmds,
            (),
        )
        .expect("no observer");
        match out.stop {
            StopReason::Completed => {}
            // The law asked for an equilibrium outside the device's range: refused by the
            // controller, never sent.
            StopReason::Failed(RunError::Controller {
                error:
                    IlcError::Limit {
                        field: "equilibrium_rad",
                        ..
                    },
                ..
            }) => {
                errors.push(None);
                break;
            }
            other => panic!("trial failed otherwise: {other:?}"),
        }
        let rms = libm::sqrt(
            measured
                .iter()
                .zip(&l.q)
                .map(|(x, q)| (q - x[0]) * (q - x[0]))
                .sum::<f64>()
                / l.n as f64,
        );
        errors.push(Some(rms));
        let mut next = vec![0.0; l.n];
        if update(&applied, &measured, &l.q, &l.qd, &l.k_off, &mut next).is_err() {
            errors.push(None);
            break;
        }
        q_filter(&mut next, &l.r0, cutoff_hz, l.period_ns as f64 * 1e-9).expect("filter");
        ff = next;
    }
    errors
}

/// The first 1-based iteration whose error exceeds the first trial's, or whose run was
/// refused (the law asked for an equilibrium outside the device's range).
fn diverged_at(errors: &[Option<f64>]) -> Option<usize> {
    let first = errors[0].expect("first trial runs");
    errors
        .iter()
        .position(|e| e.is_none_or(|e| e > first))
        .map(|i| i + 1)
}

#[test]
fn the_literal_law_diverges_with_a_40_rad_per_s_servo() {
    // Instant actuation (the model of eq. (76)): the literal law converges.
    let mut l = learning(0.0, false);
    let e = learn(&mut l, 10, None);
    let (first, last) = (e[0].expect("runs"), e[9].expect("runs"));
    assert!(last < 0.1 * first, "{e:?}");
    // A 40 rad/s servo on the equilibrium: it first improves, then diverges, at low and at
    // high stiffness (d = 0.4 rad, near the paper's 0.44).
    for d in [0.0, 0.4] {
        let mut l = learning(d, true);
        let e = learn(&mut l, 25, None);
        let at = diverged_at(&e);
        assert!(
            at.is_some_and(|i| (2..=20).contains(&i)),
            "d = {d}: {at:?} {e:?}"
        );
        assert!(e[1].expect("runs") < e[0].expect("runs"), "{e:?}");
    }
    // Read in discrete time (B_d = B T: K_off 1/T = 200 times larger) it diverges at once.
    let mut l = learning(0.0, false);
    let period = l.period_ns as f64 * 1e-9;
    for k in &mut l.k_off {
        *k = [k[0] / period, k[1] / period];
    }
    let e = learn(&mut l, 2, None);
    assert_eq!(diverged_at(&e), Some(2), "{e:?}");
}

#[test]
fn the_q_filtered_law_converges_with_the_servo() {
    // Cut-off 1.5 Hz for the π s-period trajectory of eq. (88): 35 iterations.
    for d in [0.0, 0.4] {
        let mut l = learning(d, true);
        let e: Vec<f64> = learn(&mut l, 35, Some(1.5))
            .into_iter()
            .map(|e| e.expect("every trial runs"))
            .collect();
        assert_eq!(e.len(), 35);
        let last = e[34];
        assert!(last < 0.1 * e[0], "d = {d}: {e:?}");
        let mut best = e[0];
        for (i, &x) in e.iter().enumerate() {
            assert!(
                x <= 2.0 * best,
                "d = {d}: iteration {}: {x} > 2 × {best}",
                i + 1
            );
            best = best.min(x);
        }
    }
}

/// Issue 12: "even with an ideal motor its error grows again after about 20 iterations at
/// high stiffness": the literal law's error reaches a minimum and rises again; the Q-filter
/// holds its minimum.
#[test]
fn at_high_stiffness_the_literal_law_rises_again_even_with_an_ideal_motor() {
    let trials = 60;
    let mut l = learning(0.4, false);
    let e: Vec<f64> = learn(&mut l, trials, None)
        .into_iter()
        .map(|e| e.unwrap_or(f64::INFINITY))
        .collect();
    let (at, min) =
        e.iter().copied().enumerate().fold(
            (0, f64::INFINITY),
            |b, (i, x)| if x < b.1 { (i, x) } else { b },
        );
    assert!(at + 1 < trials - 5, "a minimum before the end: {e:?}");
    assert!(e[e.len() - 1] > 1.2 * min, "it rises again: {e:?}");
    let mut l = learning(0.4, false);
    let f: Vec<f64> = learn(&mut l, trials, Some(1.5))
        .into_iter()
        .map(|e| e.unwrap_or(f64::INFINITY))
        .collect();
    let fmin = f.iter().copied().fold(f64::INFINITY, f64::min);
    // The filtered law settles at a fixed point near its minimum (it trades a little of it
    // for stability) instead of rising without bound: the literal law ends 75 times above its
    // minimum, the filtered one within twice it, its last ten iterations unchanged to 1 %.
    let last = f[f.len() - 1];
    assert!(last <= 2.0 * fmin, "the filter holds it: {f:?}");
    assert!(
        f[f.len() - 10..]
            .iter()
            .all(|x| (x - last).abs() <= 0.01 * last),
        "settled: {f:?}"
    );
    assert!(e[e.len() - 1] > 10.0 * last, "{e:?} vs {f:?}");
}
