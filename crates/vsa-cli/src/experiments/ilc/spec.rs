//! The experiments of D3.2.2 §4.7 as data: desired trajectories, stiffness profiles, weights,
//! and the two measures the paper plots (Fig. 34a: the error integral; Fig. 34b: the
//! feed-forward/feedback ratio).
//!
//! - **Experiment 1** (§4.7.1, eq. (88)): `q_1(t) = −(π/12) cos 2t`, `t ∈ [0, 20] s`, each next
//!   joint in phase opposition (`q_{i+1} = −q_i`, joint angles), `R = 3`, `Q = diag(1, 0)`, on
//!   chains of 1, 2 and 3 cubes, with a time-varying stiffness per joint. Fig. 33 (the profiles)
//!   is missing from the conversion; the project's profiles are
//!   `d_i(t) = 0.22 + 0.15 sin(2πt/10 + φ_i)` rad, `φ_i = 0, 2π/3, 4π/3` for joints 1-3
//!   (issue 12 item 2).
//! - **Experiment 2** (§4.7.2, eq. (89)): one cube, `q_1(t) = −(π/4) cos(4πt/30) + π/4`,
//!   `t ∈ [0, 30] s`, `R = 1`, a constant preset `d ∈ {0, 0.17, 0.44}` rad (low, medium, high
//!   stiffness; default 0). With the upright at `q_1 = π/4` the trajectory crosses it and the
//!   gravity torque changes sign.
//! - **Experiment 3** (§4.7.3): two cubes in a horizontal plane; the paper gives no trajectory,
//!   so Experiment 1's 2-DoF one is used, `R = 2`, a constant preset `d = 0` or `0.44` rad.

use core::f64::consts::{PI, TAU};

/// Which experiment of D3.2.2 §4.7.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Experiment {
    /// §4.7.1: chains of 1-3 cubes in a vertical plane, time-varying stiffness.
    One,
    /// §4.7.2: one cube crossing the upright, constant stiffness.
    Two,
    /// §4.7.3: two cubes in a horizontal plane, then an impact with a bar.
    Three,
}

impl Experiment {
    /// The final time `t_fin` (s): 20, 30, and Experiment 1's 20 for Experiment 3.
    pub const fn final_time_secs(self) -> f64 {
        match self {
            Experiment::One | Experiment::Three => 20.0,
            Experiment::Two => 30.0,
        }
    }

    /// The paper's input weight `R` (3, 1, 2).
    pub const fn input_weight(self) -> f64 {
        match self {
            Experiment::One => 3.0,
            Experiment::Two => 1.0,
            Experiment::Three => 2.0,
        }
    }

    /// The state weight `Q = diag(1, 0)` (§4.6: position measurements are far more accurate
    /// than velocity ones), as `[q_11, q_12, q_22]`.
    pub const fn state_weight(self) -> [f64; 3] {
        [1.0, 0.0, 0.0]
    }

    /// The desired `(q, q̇, q̈)` of joint `joint` (0-based) at `t_secs` (rad, rad/s, rad/s²).
    pub fn desired(self, joint: usize, t_secs: f64) -> (f64, f64, f64) {
        match self {
            Experiment::One | Experiment::Three => {
                // eq. (88), the sign alternating along the chain.
                let sign = if joint.is_multiple_of(2) { 1.0 } else { -1.0 };
                let a = -PI / 12.0 * sign;
                let (s, c) = (2.0 * t_secs).sin_cos();
                (a * c, -2.0 * a * s, -4.0 * a * c)
            }
            Experiment::Two => {
                // eq. (89).
                let w = 4.0 * PI / 30.0;
                let a = -PI / 4.0;
                let (s, c) = (w * t_secs).sin_cos();
                (a * c + PI / 4.0, -a * w * s, -a * w * w * c)
            }
        }
    }
}

/// Experiment 1's stiffness profile of joint `joint` (0-based): the preset
/// `d_i(t) = 0.22 + 0.15 sin(2πt/10 + φ_i)` rad, `φ_i = 2π i/3` (issue 12 item 2; Fig. 33 is
/// missing).
pub fn experiment_1_preset_rad(joint: usize, t_secs: f64) -> f64 {
    let phase = TAU * (joint % 3) as f64 / 3.0;
    0.22 + 0.15 * (TAU * t_secs / 10.0 + phase).sin()
}

/// The paper's error measure (Fig. 34a): the time-normalized L1 tracking error averaged over
/// joints, `(1/(N t_fin)) Σ_i ∫|e_i| dt`, by the trapezoidal rule over samples `dt_secs` apart.
/// `errors[i]` are joint `i`'s position errors `q_d − q` (rad) at the samples. Returns rad; 0
/// for no joints or fewer than two samples.
pub fn error_integral(errors: &[&[f64]], dt_secs: f64) -> f64 {
    let n = errors.len();
    let samples = errors.iter().map(|e| e.len()).min().unwrap_or(0);
    if n == 0 || samples < 2 {
        return 0.0;
    }
    let t_fin = dt_secs * (samples - 1) as f64;
    let mut total = 0.0;
    for e in errors {
        total += trapezoid_abs(&e[..samples], dt_secs);
    }
    total / (n as f64 * t_fin)
}

/// The feed-forward/feedback ratio (Fig. 34b): `∫|r_ff − r⁰| dt / ∫|r_fb| dt`, summed over
/// joints (the learned part of the feed-forward against the feedback's share of the input);
/// `None` when the feedback integral is 0.
pub fn feedforward_ratio(learned: &[&[f64]], feedback: &[&[f64]], dt_secs: f64) -> Option<f64> {
    let ff: f64 = learned.iter().map(|x| trapezoid_abs(x, dt_secs)).sum();
    let fb: f64 = feedback.iter().map(|x| trapezoid_abs(x, dt_secs)).sum();
    (fb > 0.0).then_some(ff / fb)
}

/// `∫|x| dt` by the trapezoidal rule.
fn trapezoid_abs(x: &[f64], dt_secs: f64) -> f64 {
    x.windows(2)
        .map(|w| 0.5 * (w[0].abs() + w[1].abs()) * dt_secs)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trajectories_are_the_papers_and_their_derivatives_agree() {
        let e1 = Experiment::One;
        assert!((e1.desired(0, 0.0).0 + PI / 12.0).abs() < 1e-15);
        assert_eq!(
            e1.desired(1, 0.7).0,
            -e1.desired(0, 0.7).0,
            "phase opposition"
        );
        assert_eq!(e1.desired(2, 0.7).0, e1.desired(0, 0.7).0);
        let e2 = Experiment::Two;
        assert!(e2.desired(0, 0.0).0.abs() < 1e-15);
        // 0 → π/2 → 0 twice, crossing the upright π/4 four times.
        assert!(
            (e2.desired(0, 3.75).0 - PI / 4.0).abs() < 1e-12,
            "crosses the upright"
        );
        assert!((e2.desired(0, 7.5).0 - PI / 2.0).abs() < 1e-12);
        assert!(e2.desired(0, 15.0).0.abs() < 1e-12);
        for e in [Experiment::One, Experiment::Two, Experiment::Three] {
            for j in 0..3 {
                for t in [0.3, 4.1, 11.9] {
                    let h = 1e-5;
                    let (q0, v0, a0) = e.desired(j, t);
                    let (qp, vp, _) = e.desired(j, t + h);
                    let (qm, vm, _) = e.desired(j, t - h);
                    assert!(((qp - qm) / (2.0 * h) - v0).abs() < 1e-8, "{e:?} {j} {t}");
                    assert!(((vp - vm) / (2.0 * h) - a0).abs() < 1e-6, "{e:?} {j} {t}");
                    let _ = q0;
                }
            }
        }
        assert_eq!(
            (
                e1.input_weight(),
                e2.input_weight(),
                Experiment::Three.input_weight()
            ),
            (3.0, 1.0, 2.0)
        );
        assert_eq!(e2.final_time_secs(), 30.0);
    }

    #[test]
    fn the_stiffness_profiles_stay_in_the_qbmoves_preset_range() {
        for j in 0..3 {
            for k in 0..=1000 {
                let d = experiment_1_preset_rad(j, k as f64 * 0.02);
                assert!((0.07 - 1e-12..=0.37 + 1e-12).contains(&d), "{d}");
            }
        }
        assert!((experiment_1_preset_rad(0, 0.0) - 0.22).abs() < 1e-15);
        assert!((experiment_1_preset_rad(0, 2.5) - 0.37).abs() < 1e-12);
        let d1 = experiment_1_preset_rad(1, 0.0);
        assert!((d1 - (0.22 + 0.15 * (TAU / 3.0).sin())).abs() < 1e-15);
    }

    #[test]
    fn the_error_integral_normalizes_by_time_and_joints() {
        // |e| = 0.1 on one joint, 0.3 on the other: the mean is 0.2 rad.
        let a = vec![0.1; 101];
        let b = vec![-0.3; 101];
        let v = error_integral(&[&a, &b], 0.01);
        assert!((v - 0.2).abs() < 1e-12, "{v}");
        // A ramp 0 → 1 over 1 s: ∫|e| = 0.5.
        let r: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
        assert!((error_integral(&[&r], 0.01) - 0.5).abs() < 1e-12);
        assert_eq!(error_integral(&[], 0.01), 0.0);
        let fb = vec![0.2; 11];
        let ff = vec![0.4; 11];
        assert_eq!(feedforward_ratio(&[&ff], &[&fb], 0.1), Some(2.0));
        assert_eq!(feedforward_ratio(&[&ff], &[&[0.0; 11]], 0.1), None);
    }
}
