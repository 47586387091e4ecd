use super::*;
extern crate std;
use std::string::ToString;
use std::vec::Vec;

use crate::integrate::rk4_step;
use crate::model::actuation::Actuation;
use crate::model::discrete::JointServoModel;
use crate::model::joint::JointParams;

const E: f64 = core::f64::consts::E;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

// ---------------------------------------------------------------------------------------------
// The bandwidth bound eq. (40)
// ---------------------------------------------------------------------------------------------

/// Eq. (29) of one coordinate as an RK4 system (state `[z, ż]`).
struct Canonical(RangeEmbedding);

impl Dynamics for Canonical {
    type State = SVector<f64, 2>;
    type Input = f64;
    fn derivative(&self, _t: f64, x: &Self::State, v: &f64) -> Self::State {
        let d = self.0.derivative(
            &CanonicalState {
                z: x[0],
                z_rate: x[1],
            },
            *v,
        );
        SVector::<f64, 2>::new(d.value[0], d.value[1])
    }
}

/// Peaks of a simulated motor trajectory.
#[derive(Debug, Default)]
struct Peaks {
    speed: f64,
    acceleration: f64,
    theta_min: f64,
    theta_max: f64,
}

/// RK4 at `h = 1e-3/α` from rest at `z0` under `v(k)` held over step `k`, for `steps` steps;
/// `θ̈` is evaluated at every step boundary with both the input that ends and the one that
/// starts there (the acceleration jumps at a switch).
fn simulate(e: &RangeEmbedding, z0: f64, steps: usize, v: impl Fn(usize, f64) -> f64) -> Peaks {
    let sys = Canonical(*e);
    let h = 1e-3 / e.alpha_per_sec();
    let mut x = SVector::<f64, 2>::new(z0, 0.0);
    let mut p = Peaks {
        theta_min: f64::INFINITY,
        theta_max: f64::NEG_INFINITY,
        ..Peaks::default()
    };
    let mut prev_v = v(0, 0.0);
    for k in 0..steps {
        let vk = v(k, k as f64 * h);
        for vv in [prev_v, vk] {
            let d = sys.derivative(0.0, &x, &vv);
            p.acceleration = p.acceleration.max((e.width() * d[1]).abs());
        }
        p.speed = p.speed.max((e.width() * x[1]).abs());
        let th = e.theta(x[0]);
        p.theta_min = p.theta_min.min(th);
        p.theta_max = p.theta_max.max(th);
        x = rk4_step(&sys, 0.0, &x, h, &[vk; 3]);
        prev_v = vk;
    }
    p
}

/// An input in `U`: `(name, start z at rest, v(step, t))`.
type Input = (
    &'static str,
    f64,
    std::boxed::Box<dyn Fn(usize, f64) -> f64>,
);

/// Extreme inputs in `U`, in steps of `h = 1e-3/α` (so `2/α` is 2000 steps).
fn extreme_inputs() -> Vec<Input> {
    let mut v: Vec<Input> = Vec::new();
    v.push((
        "step up from rest at 0",
        0.0,
        std::boxed::Box::new(|_, _| 1.0),
    ));
    v.push((
        "step down from rest at 1",
        1.0,
        std::boxed::Box::new(|_, _| 0.0),
    ));
    // The acceleration's worst case: held 1, then 0 for exactly 2/α, then 1.
    v.push((
        "pulse of 2/α",
        1.0,
        std::boxed::Box::new(move |k, _| if (1000..3000).contains(&k) { 0.0 } else { 1.0 }),
    ));
    v.push((
        "inverted pulse of 2/α",
        0.0,
        std::boxed::Box::new(move |k, _| if (1000..3000).contains(&k) { 1.0 } else { 0.0 }),
    ));
    for half_period in [0.3, 1.0, 2.0, core::f64::consts::PI, 4.0, 8.0] {
        let n = (half_period * 1000.0) as usize;
        v.push((
            "bang-bang",
            0.0,
            std::boxed::Box::new(move |k, _| if (k / n).is_multiple_of(2) { 1.0 } else { 0.0 }),
        ));
    }
    v.push((
        "chattering every step",
        0.5,
        std::boxed::Box::new(|k, _| (k % 2) as f64),
    ));
    // Pseudo-random switch times and levels (a fixed LCG).
    v.push((
        "random",
        0.3,
        std::boxed::Box::new(|k, _| {
            let block = (k / 173) as u64;
            let r = block
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((r >> 33) % 1000) as f64 / 999.0
        }),
    ));
    v
}

fn check_limits(e: &RangeEmbedding, speed_max: f64, accel_max: Option<f64>) -> (f64, f64) {
    let (mut worst_speed, mut worst_accel) = (0.0_f64, 0.0_f64);
    for (name, z0, v) in extreme_inputs() {
        let p = simulate(e, z0, 20_000, v);
        assert!(
            p.speed <= speed_max * (1.0 + 1e-9),
            "{name}: |θ̇| = {} > {speed_max}",
            p.speed
        );
        if let Some(a) = accel_max {
            assert!(
                p.acceleration <= a * (1.0 + 1e-9),
                "{name}: |θ̈| = {} > {a}",
                p.acceleration
            );
        }
        let slack = 1e-12 * e.width();
        assert!(
            p.theta_min >= e.theta_min() - slack && p.theta_max <= e.theta_max() + slack,
            "{name}: θ ∈ [{}, {}] leaves the range",
            p.theta_min,
            p.theta_max
        );
        worst_speed = worst_speed.max(p.speed);
        worst_accel = worst_accel.max(p.acceleration);
    }
    (worst_speed, worst_accel)
}

#[test]
fn bound_numbers_for_the_qbmove_arm() {
    // Equilibrium ±2.876 rad at 8 rad/s: α = 8e/5.752.
    let b = bandwidth_bound(-2.876, 2.876, 8.0, None).expect("valid");
    assert!(close(b.alpha_per_sec, 8.0 * E / 5.752, 1e-12));
    assert!(
        close(b.alpha_per_sec, 3.780_642, 1e-6),
        "{}",
        b.alpha_per_sec
    );
    assert_eq!(b.binding, BandwidthLimit::Speed);
    // Preset [0, 0.5752] rad at 8 rad/s: α ≈ 37.8/s, 95 % of a full step in ≈ 0.125 s.
    let d_max = QbmoveSpring::DEFAULT_PRESET_MAX_RAD;
    let b = bandwidth_bound(0.0, d_max, 8.0, None).expect("valid");
    assert!(
        close(b.alpha_per_sec, 37.803_611, 1e-5),
        "{}",
        b.alpha_per_sec
    );
    let t95 = crate::model::actuation::SERVO_95_PERCENT_KAPPA_T / b.alpha_per_sec;
    assert!(close(t95, 0.1255, 1e-3), "{t95}");
    // The factor of the acceleration term is 1 + e^{−2}.
    assert!(close(
        WORST_ACCELERATION_FACTOR,
        1.0 + libm::exp(-2.0),
        1e-16
    ));
}

#[test]
fn printed_eq_40_lets_a_full_range_step_exceed_the_acceleration_limit_e_squared_times() {
    // Speed far from binding, so the printed α = e√(θ̈_M/Δ).
    let (width, accel_max) = (1.0, 10.0);
    let b = bandwidth_bound(0.0, width, 100.0, Some(accel_max)).expect("valid");
    assert!(close(b.printed_eq_40_per_sec, E * libm::sqrt(10.0), 1e-12));
    let printed = RangeEmbedding::new(0.0, width, b.printed_eq_40_per_sec).expect("valid");
    let p = simulate(&printed, 0.0, 5000, |_, _| 1.0);
    assert!(
        close(p.acceleration / accel_max, E * E, 1e-6),
        "{}",
        p.acceleration / accel_max
    );
    // The corrected bound keeps the same step (and everything else) within the limit.
    let fixed = RangeEmbedding::new(0.0, width, b.alpha_per_sec).expect("valid");
    check_limits(&fixed, 100.0, Some(accel_max));
}

#[test]
fn corrected_bound_keeps_both_limits_for_extreme_inputs_and_is_tight() {
    // (range, speed, acceleration, the limit expected to bind)
    let cases = [
        (0.0, 0.575, 8.0, Some(200.0), BandwidthLimit::Acceleration),
        (-2.876, 2.876, 8.0, Some(100.0), BandwidthLimit::Speed),
        (-2.876, 2.876, 8.0, None, BandwidthLimit::Speed),
        (0.0, 0.575, 8.0, None, BandwidthLimit::Speed),
    ];
    for (lo, hi, speed, accel, binding) in cases {
        let b = bandwidth_bound(lo, hi, speed, accel).expect("valid");
        assert_eq!(b.binding, binding, "{lo} {hi}");
        let e = RangeEmbedding::new(lo, hi, b.alpha_per_sec).expect("valid");
        assert!(close(
            match binding {
                BandwidthLimit::Speed => e.worst_speed(),
                BandwidthLimit::Acceleration => e.worst_acceleration(),
            },
            match binding {
                BandwidthLimit::Speed => speed,
                BandwidthLimit::Acceleration => accel.unwrap_or(0.0),
            },
            1e-9
        ));
        let (ws, wa) = check_limits(&e, speed, accel);
        // Tight: the worst input reaches the binding limit.
        match binding {
            BandwidthLimit::Speed => assert!(ws >= speed * (1.0 - 1e-6), "{ws}"),
            BandwidthLimit::Acceleration => {
                assert!(wa >= accel.unwrap_or(0.0) * (1.0 - 1e-9), "{wa}")
            }
        }
        // 20 % more bandwidth violates the binding limit for some extreme input.
        let fast = RangeEmbedding::new(lo, hi, 1.2 * b.alpha_per_sec).expect("valid");
        let violated = extreme_inputs().into_iter().any(|(_, z0, v)| {
            let p = simulate(&fast, z0, 20_000, v);
            p.speed > speed * (1.0 + 1e-3)
                || accel.is_some_and(|a| p.acceleration > a * (1.0 + 1e-3))
        });
        assert!(violated, "{lo} {hi}: ×1.2 violated nothing");
    }
}

#[test]
fn the_step_only_acceleration_bound_is_exceeded_by_the_two_over_alpha_pulse() {
    // α = √(θ̈_M/Δ) keeps a step at θ̈_M exactly, but the pulse reaches (1 + e^{−2}) θ̈_M.
    let (width, accel) = (0.575, 200.0);
    let e = RangeEmbedding::new(0.0, width, libm::sqrt(accel / width)).expect("valid");
    let step = simulate(&e, 0.0, 5000, |_, _| 1.0);
    assert!(close(step.acceleration, accel, 1e-9 * accel));
    let pulse = simulate(&e, 1.0, 6000, |k, _| {
        if (1000..3000).contains(&k) { 0.0 } else { 1.0 }
    });
    assert!(
        close(pulse.acceleration / accel, WORST_ACCELERATION_FACTOR, 1e-6),
        "{}",
        pulse.acceleration / accel
    );
}

// ---------------------------------------------------------------------------------------------
// The embedding maps and dynamics
// ---------------------------------------------------------------------------------------------

#[test]
fn range_map_eq_39_round_trips_and_rejects_out_of_range() {
    let e = RangeEmbedding::new(-2.876, 2.876, 3.0).expect("valid");
    for th in [-2.876, -1.0, 0.0, 2.5, 2.876] {
        let s = e.canonical(th, 0.7).expect("in range");
        assert!(close(e.theta(s.z), th, 1e-15));
        assert!(close(s.z_rate * e.d_theta_d_z(), 0.7, 1e-15));
        assert!((0.0..=1.0).contains(&s.z));
    }
    let err = e.canonical(3.0, 0.0).expect_err("out of range");
    assert_eq!(err.field, "theta");
    assert_eq!(err.value, 3.0);
    assert!(e.canonical(0.0, f64::NAN).is_err());
}

#[test]
fn canonical_derivative_and_exact_step_have_exact_jacobians() {
    let e = RangeEmbedding::new(0.0, 0.575, 37.8).expect("valid");
    let s = CanonicalState {
        z: 0.3,
        z_rate: -1.7,
    };
    let v = 0.8;
    let d = e.derivative(&s, v);
    let a = e.alpha_per_sec();
    assert_eq!(d.value, [-1.7, a * a * (0.8 - 0.3) + 2.0 * a * 1.7]);
    let fd = |f: &dyn Fn(f64, f64, f64) -> [f64; 2], i: usize| -> [f64; 2] {
        let h = 1e-6;
        let mut p = [s.z, s.z_rate, v];
        let mut m = p;
        p[i] += h;
        m[i] -= h;
        let (fp, fm) = (f(p[0], p[1], p[2]), f(m[0], m[1], m[2]));
        [(fp[0] - fm[0]) / (2.0 * h), (fp[1] - fm[1]) / (2.0 * h)]
    };
    let deriv = |z, zd, v| e.derivative(&CanonicalState { z, z_rate: zd }, v).value;
    let dt = 0.01;
    let stepf = |z, zd, v| {
        let n = e.step(&CanonicalState { z, z_rate: zd }, v, dt).next;
        [n.z, n.z_rate]
    };
    let st = e.step(&s, v, dt);
    for (i, col) in (0..3).map(|i| (i, fd(&deriv, i))) {
        for (r, &c) in col.iter().enumerate() {
            let exact = if i < 2 { d.d_state[r][i] } else { d.d_input[r] };
            assert!(close(exact, c, 1e-6 * exact.abs().max(1.0)), "{r} {i}");
        }
    }
    for (i, col) in (0..3).map(|i| (i, fd(&stepf, i))) {
        for (r, &c) in col.iter().enumerate() {
            let exact = if i < 2 {
                st.d_state[r][i]
            } else {
                st.d_input[r]
            };
            assert!(close(exact, c, 1e-7 * exact.abs().max(1.0)), "{r} {i}");
        }
    }
    // The closed-form step equals RK4 of eq. (29) at a fine step.
    let sys = Canonical(e);
    let mut x = SVector::<f64, 2>::new(s.z, s.z_rate);
    for _ in 0..1000 {
        x = rk4_step(&sys, 0.0, &x, dt / 1000.0, &[v; 3]);
    }
    assert!(close(x[0], st.next.z, 1e-12) && close(x[1], st.next.z_rate, 1e-10));
}

#[test]
fn deflection_embedding_eq_42_is_explicit_and_matches_the_newton_solve() {
    let e = DeflectionEmbedding::new(-0.3, 0.3, 20.0).expect("valid");
    let q = 0.4;
    for z in [0.0, 0.25, 0.9, 1.0] {
        let th = e.theta(q, z);
        assert!(close(e.z_of(q, th).expect("in range"), z, 1e-15));
        let inv = solve_inverse(
            |t| ConstraintValue {
                psi: t - q,
                d_psi_d_theta: 1.0,
                d_psi_d_q: -1.0,
                lower: -0.3,
                d_lower_d_theta: 0.0,
                upper: 0.3,
                d_upper_d_theta: 0.0,
            },
            z,
            -3.0,
            3.0,
            0.0,
            NewtonTolerance::DEFAULT,
        )
        .expect("solved");
        assert!(close(inv.theta, th, 1e-12), "{} vs {th}", inv.theta);
        assert!(close(inv.d_theta_d_z, e.d_theta().1, 1e-12));
        assert!(close(inv.d_theta_d_q, e.d_theta().0, 1e-12));
    }
    assert_eq!(e.z_of(q, q + 0.5).expect_err("beyond").field, "deformation");
}

/// A nonlinear `ψ` with a `θ`-dependent upper bound: `ψ = θ + 0.3 sin θ − q`,
/// `ψ_m = −1`, `ψ_M = 1 + 0.1 θ`.
fn nonlinear(q: f64) -> impl Fn(f64) -> ConstraintValue {
    move |t: f64| ConstraintValue {
        psi: t + 0.3 * libm::sin(t) - q,
        d_psi_d_theta: 1.0 + 0.3 * libm::cos(t),
        d_psi_d_q: -1.0,
        lower: -1.0,
        d_lower_d_theta: 0.0,
        upper: 1.0 + 0.1 * t,
        d_upper_d_theta: 0.1,
    }
}

#[test]
fn guarded_newton_solves_eq_31_with_implicit_derivatives() {
    let solve = |q: f64, z: f64| {
        solve_inverse(nonlinear(q), z, -5.0, 5.0, 4.9, NewtonTolerance::DEFAULT).expect("solved")
    };
    let (q, z) = (0.2, 0.6);
    let inv = solve(q, z);
    let c = nonlinear(q)(inv.theta);
    assert!((c.psi - (c.upper - c.lower) * z - c.lower).abs() <= 1e-12);
    assert!(inv.iterations < 20, "{}", inv.iterations);
    let h = 1e-6;
    let dz = (solve(q, z + h).theta - solve(q, z - h).theta) / (2.0 * h);
    let dq = (solve(q + h, z).theta - solve(q - h, z).theta) / (2.0 * h);
    assert!(
        close(inv.d_theta_d_z, dz, 1e-7),
        "{} vs {dz}",
        inv.d_theta_d_z
    );
    assert!(
        close(inv.d_theta_d_q, dq, 1e-7),
        "{} vs {dq}",
        inv.d_theta_d_q
    );
}

#[test]
fn guarded_newton_reports_instead_of_failing_silently() {
    let t = NewtonTolerance::DEFAULT;
    // No root in the bracket.
    assert!(matches!(
        solve_inverse(nonlinear(0.0), 0.5, 3.0, 5.0, 4.0, t),
        Err(InverseError::NoBracket { .. })
    ));
    // A root where ∂Ψ/∂θ = 0: eq. (33) fails.
    let cubic = |th: f64| ConstraintValue {
        psi: (th - 0.5) * (th - 0.5) * (th - 0.5),
        d_psi_d_theta: 3.0 * (th - 0.5) * (th - 0.5),
        d_psi_d_q: 0.0,
        lower: -1.0,
        d_lower_d_theta: 0.0,
        upper: 1.0,
        d_upper_d_theta: 0.0,
    };
    let e = solve_inverse(cubic, 0.5, 0.0, 1.3, 1.0, t).expect_err("singular");
    assert!(matches!(e, InverseError::Singular { .. }), "{e:?}");
    assert!(e.to_string().contains("eq. (33)"));
    // An exact root at an end of the bracket (and Ψ of one sign inside) is found there.
    let at_end = |th: f64| ConstraintValue {
        psi: th * th - 1.0,
        d_psi_d_theta: 2.0 * th,
        ..cubic(0.0)
    };
    let inv = solve_inverse(at_end, 0.5, 1.0, 2.0, 1.5, t).expect("root at the lower end");
    assert_eq!((inv.theta, inv.residual), (1.0, 0.0));
    let few = NewtonTolerance {
        max_iterations: 2,
        ..t
    };
    assert!(matches!(
        solve_inverse(nonlinear(0.2), 0.6, -5.0, 5.0, 4.9, few),
        Err(InverseError::NoConvergence { .. })
    ));
    let nan = |_: f64| ConstraintValue {
        psi: f64::NAN,
        ..cubic(0.0)
    };
    assert!(matches!(
        solve_inverse(nan, 0.5, 0.0, 1.0, 0.5, t),
        Err(InverseError::NotFinite { .. })
    ));
    for (lo, hi, z) in [(1.0, 1.0, 0.5), (f64::NAN, 1.0, 0.5), (0.0, 1.0, 1.5)] {
        assert!(matches!(
            solve_inverse(cubic, z, lo, hi, 0.5, t),
            Err(InverseError::Config(_))
        ));
    }
}

// ---------------------------------------------------------------------------------------------
// Actuator characteristics eq. (16)-(19)
// ---------------------------------------------------------------------------------------------

fn characteristics_fd<A: ActuatorModel<N, M>, const N: usize, const M: usize>(
    a: &A,
    q: SVector<f64, N>,
    th: SVector<f64, M>,
) {
    let c = a.characteristics(&q, &th);
    let h = 1e-6;
    for j in 0..N {
        let (mut qp, mut qm) = (q, q);
        qp[j] += h;
        qm[j] -= h;
        let (cp, cm) = (a.characteristics(&qp, &th), a.characteristics(&qm, &th));
        for i in 0..N {
            let k = -(cp.torque_nm[i] - cm.torque_nm[i]) / (2.0 * h);
            assert!(close(
                c.stiffness_nm_per_rad[(i, j)],
                k,
                1e-6 * k.abs().max(1.0)
            ));
        }
    }
    for j in 0..M {
        let (mut tp, mut tm) = (th, th);
        tp[j] += h;
        tm[j] -= h;
        let (cp, cm) = (a.characteristics(&q, &tp), a.characteristics(&q, &tm));
        for i in 0..N {
            let d = (cp.torque_nm[i] - cm.torque_nm[i]) / (2.0 * h);
            assert!(close(
                c.d_torque_d_theta[(i, j)],
                d,
                1e-6 * d.abs().max(1.0)
            ));
            for l in 0..N {
                let dk =
                    (cp.stiffness_nm_per_rad[(i, l)] - cm.stiffness_nm_per_rad[(i, l)]) / (2.0 * h);
                let exact = c.d_stiffness_d_theta[j][(i, l)];
                assert!(close(exact, dk, 1e-5 * dk.abs().max(1.0)), "{exact} {dk}");
            }
        }
    }
}

#[test]
fn characteristics_are_braun_s_driving_torque_and_match_finite_differences() {
    let qb = SpringActuators {
        springs: [QbmoveSpring::PAPER_EQ_87],
    };
    let q = SVector::<f64, 1>::new(0.3);
    let th = SVector::<f64, 2>::new(0.25, 0.4);
    let c: Characteristics<1, 2> = qb.characteristics(&q, &th);
    // τ = −τ_e, K = σ.
    let s = QbmoveSpring::PAPER_EQ_87;
    assert!(close(c.torque_nm[0], -s.torque(0.05, 0.4), 1e-15));
    assert!(close(
        c.stiffness_nm_per_rad[(0, 0)],
        s.stiffness(0.05, 0.4),
        1e-15
    ));
    characteristics_fd(&qb, q, th);
    let lin = SpringActuators {
        springs: [LinearSpring::PAPER_2_4_1, LinearSpring::PAPER_2_4_1],
    };
    characteristics_fd::<_, 2, 4>(
        &lin,
        SVector::<f64, 2>::new(0.2, -0.1),
        SVector::<f64, 4>::new(0.1, 0.5, 0.3, 0.9),
    );
    let models = SpringActuators {
        springs: [
            SpringModel::Qbmove(QbmoveSpring::PAPER_EQ_87),
            SpringModel::Linear(LinearSpring::PAPER_2_4_1),
        ],
    };
    characteristics_fd::<_, 2, 4>(
        &models,
        SVector::<f64, 2>::new(-0.2, 0.4),
        SVector::<f64, 4>::new(0.1, 0.3, 0.3, 0.6),
    );
}

#[test]
fn controllability_conditions_eq_17_and_19() {
    let tol = 1e-12;
    let qb = SpringActuators {
        springs: [QbmoveSpring::PAPER_EQ_87, QbmoveSpring::PAPER_EQ_87],
    };
    let q = SVector::<f64, 2>::new(0.1, -0.2);
    // Preset 0 on both: torque controllable, but the stiffness is flat in d (r = 0).
    let c: Characteristics<2, 4> =
        qb.characteristics(&q, &SVector::<f64, 4>::new(0.0, 0.0, 0.0, 0.0));
    assert!(c.is_torque_controllable(tol));
    assert!(c.torque_gram_determinant() > 0.0);
    assert_eq!(c.stiffness_modulation_rank(tol), Some(0));
    // One joint preset: r = 1; both: r = 2.
    let c: Characteristics<2, 4> =
        qb.characteristics(&q, &SVector::<f64, 4>::new(0.0, 0.3, 0.0, 0.0));
    assert_eq!(c.stiffness_modulation_rank(tol), Some(1));
    let c: Characteristics<2, 4> =
        qb.characteristics(&q, &SVector::<f64, 4>::new(0.0, 0.3, 0.0, 0.2));
    assert_eq!(c.stiffness_modulation_rank(tol), Some(2));
    // A series elastic actuator (m = n): I − A⁺A = 0, so r = 0 (§IV-B).
    let sea = Characteristics::<1, 1> {
        torque_nm: SVector::<f64, 1>::new(0.0),
        stiffness_nm_per_rad: SMatrix::<f64, 1, 1>::new(5.0),
        d_torque_d_theta: SMatrix::<f64, 1, 1>::new(5.0),
        d_stiffness_d_theta: [SMatrix::<f64, 1, 1>::new(1.0)],
    };
    assert!(sea.is_torque_controllable(tol));
    assert_eq!(sea.stiffness_modulation_rank(tol), Some(0));
    // No torque authority: eq. (17) fails, d = 0, and eq. (19) is not evaluated.
    let dead = Characteristics::<1, 2> {
        d_torque_d_theta: SMatrix::<f64, 1, 2>::zeros(),
        ..c_one()
    };
    assert!(!dead.is_torque_controllable(tol));
    assert_eq!(dead.torque_gram_determinant(), 0.0);
    assert_eq!(dead.stiffness_modulation_rank(tol), None);
    // The linear VSA modulates its stiffness independently anywhere (r = 1).
    let lin = SpringActuators {
        springs: [LinearSpring::PAPER_2_4_1],
    };
    let c: Characteristics<1, 2> = lin.characteristics(
        &SVector::<f64, 1>::new(0.4),
        &SVector::<f64, 2>::new(0.1, 0.5),
    );
    assert_eq!(c.stiffness_modulation_rank(tol), Some(1));
}

fn c_one() -> Characteristics<1, 2> {
    SpringActuators {
        springs: [QbmoveSpring::PAPER_EQ_87],
    }
    .characteristics(
        &SVector::<f64, 1>::new(0.1),
        &SVector::<f64, 2>::new(0.0, 0.3),
    )
}

// ---------------------------------------------------------------------------------------------
// The minimalistic model eq. (24)-(25)
// ---------------------------------------------------------------------------------------------

#[test]
fn servo_step_response_is_the_closed_form() {
    let s = Servo::new(47.0).expect("valid");
    // Integrate eq. (25) directly.
    struct Eq25(Servo);
    impl Dynamics for Eq25 {
        type State = SVector<f64, 2>;
        type Input = f64;
        fn derivative(&self, _t: f64, x: &Self::State, u: &f64) -> Self::State {
            SVector::<f64, 2>::new(x[1], self.0.acceleration(x[0], x[1], *u))
        }
    }
    let sys = Eq25(s);
    let mut x = SVector::<f64, 2>::zeros();
    let h = 1e-5;
    for k in 1..=20_000 {
        x = rk4_step(&sys, 0.0, &x, h, &[1.0; 3]);
        let t = k as f64 * h;
        assert!(close(x[0], s.step_response(t), 1e-12), "{t}");
    }
}

#[test]
fn eq_13_position_gain_is_kappa_squared() {
    // Eq. (12)-(13) per unit motor inertia: θ̈ = −g_k(θ − θ_d) − g_b θ̇ with g_k = J⁻¹K_m,
    // g_b = J⁻¹B_m. With g_k = 100/s², critical damping is κ = 10/s (g_b = 20/s), not 100.
    let (gk, gb) = (100.0, 20.0);
    let s = Servo::from_gains(gk).expect("valid");
    assert!(close(s.kappa_per_sec(), 10.0, 1e-15));
    for (th, thd, target) in [(0.3, -1.0, 1.0), (0.0, 2.0, -0.5)] {
        let raw = -gk * (th - target) - gb * thd;
        assert!(close(s.acceleration(th, thd, target), raw, 1e-12));
        // The printed κ = J⁻¹K_m would be a different servo.
        let printed = Servo::new(gk).expect("valid");
        assert!(!close(printed.acceleration(th, thd, target), raw, 1.0));
    }
}

fn linear_joint() -> JointParams<LinearSpring> {
    JointParams {
        inertia_kg_m2: 0.00326,
        damping_nm_s_per_rad: 0.0,
        spring: LinearSpring::PAPER_2_4_1,
    }
}

#[test]
fn minimal_model_linear_spring_link_has_the_closed_form() {
    // Servo at rest on its command: I q̈ = −k(q − r), q(t) = r + (q₀ − r) cos ωt.
    let m = MinimalModel {
        links: linear_joint(),
        equilibrium_servo: Servo::new(30.0).expect("valid"),
        stiffness_servo: Servo::new(30.0).expect("valid"),
    };
    let (r, k, q0) = (0.2, 0.8, -0.1);
    let mut x = SVector::<f64, 6>::from_column_slice(&[q0, 0.0, r, 0.0, k, 0.0]);
    let u = SVector::<f64, 2>::new(r, k);
    let sys = MinimalSystem::<_, 1, 6, 2>(&m);
    let w = libm::sqrt(k / 0.00326);
    let h = 1e-4;
    for n in 1..=10_000 {
        x = rk4_step(&sys, 0.0, &x, h, &[u; 3]);
        let t = n as f64 * h;
        let exact = r + (q0 - r) * libm::cos(w * t);
        assert!(close(x[0], exact, 1e-9), "{t}: {} vs {exact}", x[0]);
    }
}

#[test]
fn minimal_model_matches_the_discrete_servo_model() {
    // Same state layout and inputs as model::discrete's servo models (Braun eq. (25) there in
    // closed form): their steps agree with RK4 of eq. (24)-(25) at a fine step.
    let joint = JointParams {
        inertia_kg_m2: 0.0025,
        damping_nm_s_per_rad: 0.01,
        spring: QbmoveSpring::PAPER_EQ_87,
    };
    let (ke, ks) = (30.0, 40.0);
    let dm: JointServoModel<QbmoveSpring> = JointServoModel::new(
        joint,
        Actuation::new(Some(ke), None).expect("valid"),
        Actuation::new(Some(ks), None).expect("valid"),
    )
    .expect("valid");
    let m = MinimalModel {
        links: joint,
        equilibrium_servo: Servo::new(ke).expect("valid"),
        stiffness_servo: Servo::new(ks).expect("valid"),
    };
    let sys = MinimalSystem::<_, 1, 6, 2>(&m);
    let mut xd = SVector::<f64, 6>::from_column_slice(&[0.1, 0.0, 0.0, 0.0, 0.1, 0.0]);
    let mut xm = xd;
    let u = SVector::<f64, 2>::new(0.5, 0.4);
    let h = 1e-3;
    for _ in 0..300 {
        xd = dm.step(&xd, &u, h).expect("valid");
        for _ in 0..10 {
            xm = rk4_step(&sys, 0.0, &xm, h / 10.0, &[u; 3]);
        }
    }
    for i in 0..6 {
        assert!(
            close(xd[i], xm[i], 1e-6 * xm[i].abs().max(1.0)),
            "{i}: {} vs {}",
            xd[i],
            xm[i]
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The embedded state space eq. (36)-(37)
// ---------------------------------------------------------------------------------------------

fn embedded() -> EmbeddedModel<JointParams<QbmoveSpring>, 1> {
    EmbeddedModel {
        links: JointParams {
            inertia_kg_m2: 0.0025,
            damping_nm_s_per_rad: 0.01,
            spring: QbmoveSpring::PAPER_EQ_87,
        },
        equilibrium: [RangeEmbedding::at_bandwidth_bound(-2.876, 2.876, 8.0, None).expect("ok")],
        stiffness: [RangeEmbedding::at_bandwidth_bound(
            0.0,
            QbmoveSpring::DEFAULT_PRESET_MAX_RAD,
            8.0,
            None,
        )
        .expect("ok")],
    }
}

#[test]
fn embedded_model_is_the_minimal_model_with_kappa_equal_to_alpha() {
    // §VI-C1: with range embedding, θ = σ(z) obeys the servo eq. (25) with κ = α and
    // θ_d = σ(v); the third row of eq. (36) is ż (x₄).
    let em = embedded();
    let (er, eu) = (em.equilibrium[0], em.stiffness[0]);
    let mm = MinimalModel {
        links: em.links,
        equilibrium_servo: Servo::new(er.alpha_per_sec()).expect("valid"),
        stiffness_servo: Servo::new(eu.alpha_per_sec()).expect("valid"),
    };
    let mut xe = SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, 0.5, 0.0, 0.2, 0.0]);
    let mut xm =
        SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, er.theta(0.5), 0.0, eu.theta(0.2), 0.0]);
    let (se, sm) = (
        EmbeddedSystem::<_, 1, 6, 2>(&em),
        MinimalSystem::<_, 1, 6, 2>(&mm),
    );
    let h = 1e-4;
    for k in 0..20_000 {
        let v = SVector::<f64, 2>::new(if k < 8000 { 1.0 } else { 0.0 }, ((k / 3000) % 2) as f64);
        let ud = SVector::<f64, 2>::new(er.theta(v[0]), eu.theta(v[1]));
        xe = rk4_step(&se, 0.0, &xe, h, &[v; 3]);
        xm = rk4_step(&sm, 0.0, &xm, h, &[ud; 3]);
        let (r, u) = em.motors(&xe)[0];
        assert!(close(r, xm[2], 1e-9) && close(u, xm[4], 1e-9), "{k}");
        assert!(close(xe[0], xm[0], 1e-7), "{k}: q {} vs {}", xe[0], xm[0]);
        assert!((0.0..=1.0).contains(&xe[2]) && (0.0..=1.0).contains(&xe[4]));
    }
}

/// Eq. (36) with the third row as printed (`x₃`).
struct PrintedEq36<'a>(&'a EmbeddedModel<JointParams<QbmoveSpring>, 1>);

impl Dynamics for PrintedEq36<'_> {
    type State = SVector<f64, 6>;
    type Input = SVector<f64, 2>;
    fn derivative(&self, _t: f64, x: &Self::State, v: &Self::Input) -> Self::State {
        let mut f = self.0.derivative_of(x, v);
        f[2] = x[2];
        f[4] = x[4];
        f
    }
}

#[test]
fn eq_36_third_row_is_x4_and_the_printed_x3_leaves_the_range() {
    let em = embedded();
    let x = SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, 0.5, 0.7, 0.2, -0.3]);
    let f = em.derivative_of(&x, &SVector::<f64, 2>::new(0.5, 0.2));
    assert_eq!((f[2], f[4]), (0.7, -0.3), "the z rows are x₄ = ż");
    // Bang-bang inputs for 3 s: the corrected model keeps z in [0, 1], the printed one does not.
    let x0 = SVector::<f64, 6>::from_column_slice(&[0.0, 0.0, 0.5, 0.0, 0.5, 0.0]);
    let (mut xc, mut xp) = (x0, x0);
    let (sc, sp) = (EmbeddedSystem::<_, 1, 6, 2>(&em), PrintedEq36(&em));
    let (mut left_c, mut left_p) = (false, false);
    let h = 1e-4;
    for k in 0..30_000 {
        let b = ((k / 2500) % 2) as f64;
        let v = SVector::<f64, 2>::new(b, 1.0 - b);
        xc = rk4_step(&sc, 0.0, &xc, h, &[v; 3]);
        xp = rk4_step(&sp, 0.0, &xp, h, &[v; 3]);
        let out = |z: f64| !(-1e-12..=1.0 + 1e-12).contains(&z);
        left_c |= out(xc[2]) || out(xc[4]);
        left_p |= out(xp[2]) || out(xp[4]);
    }
    assert!(!left_c, "corrected eq. (36) left [0, 1]");
    assert!(left_p, "printed eq. (36) stayed in [0, 1]");
}

#[test]
fn embedded_actuator_torque_eq_37_has_exact_derivatives() {
    let em = embedded();
    let x = SVector::<f64, 6>::from_column_slice(&[0.3, 0.0, 0.45, 0.0, 0.6, 0.0]);
    let t = em.actuator_torque(&x)[0];
    let s = QbmoveSpring::PAPER_EQ_87;
    let (r, u) = em.motors(&x)[0];
    assert!(close(t.torque_nm, -s.torque(0.3 - r, u), 1e-15));
    let h = 1e-6;
    for (k, idx) in [(None, 0), (Some(0), 2), (Some(1), 4)] {
        let (mut p, mut m) = (x, x);
        p[idx] += h;
        m[idx] -= h;
        let d =
            (em.actuator_torque(&p)[0].torque_nm - em.actuator_torque(&m)[0].torque_nm) / (2.0 * h);
        let exact = k.map_or(t.d_torque_d_q, |k| t.d_torque_d_z[k]);
        assert!(
            close(exact, d, 1e-6 * d.abs().max(1.0)),
            "{idx}: {exact} vs {d}"
        );
    }
}

fn check_embedded_jacobians<
    L: LinkDynamics<N>,
    const N: usize,
    const NX: usize,
    const NU: usize,
>(
    em: &EmbeddedModel<L, N>,
    x: SVector<f64, NX>,
    v: SVector<f64, NU>,
) {
    let (a, b) = em.jacobians(&x, &v).expect("regular");
    let h = 1e-6;
    for c in 0..NX + NU {
        let (mut xp, mut xm, mut vp, mut vm) = (x, x, v, v);
        if c < NX {
            xp[c] += h;
            xm[c] -= h;
        } else {
            vp[c - NX] += h;
            vm[c - NX] -= h;
        }
        let d = (em.derivative_of(&xp, &vp) - em.derivative_of(&xm, &vm)) / (2.0 * h);
        for r in 0..NX {
            let exact = if c < NX { a[(r, c)] } else { b[(r, c - NX)] };
            assert!(
                close(exact, d[r], 1e-6 * d[r].abs().max(1.0)),
                "({r}, {c}): {exact} vs {}",
                d[r]
            );
        }
    }
}

#[test]
fn embedded_model_jacobians_match_finite_differences() {
    check_embedded_jacobians::<_, 1, 6, 2>(
        &embedded(),
        SVector::<f64, 6>::from_column_slice(&[0.3, -1.0, 0.45, 0.2, 0.6, -0.4]),
        SVector::<f64, 2>::new(0.9, 0.1),
    );
    let d_max = QbmoveSpring::DEFAULT_PRESET_MAX_RAD;
    let arm = crate::model::arm::PlanarArm::new(
        [
            crate::model::arm::Link::QBMOVE_CUBE,
            crate::model::arm::Link::rod(0.3, 0.2),
        ],
        [0.01, 0.02],
        [QbmoveSpring::PAPER_EQ_87; 2],
        9.81,
    )
    .expect("valid");
    let eq = RangeEmbedding::at_bandwidth_bound(-2.876, 2.876, 8.0, None).expect("ok");
    let st = RangeEmbedding::at_bandwidth_bound(0.0, d_max, 8.0, None).expect("ok");
    let em = EmbeddedModel {
        links: arm,
        equilibrium: [eq; 2],
        stiffness: [st; 2],
    };
    check_embedded_jacobians::<_, 2, 12, 4>(
        &em,
        SVector::<f64, 12>::from_column_slice(&[
            0.4, -0.7, 1.2, -0.5, 0.55, 0.3, 0.4, -0.2, 0.35, -0.1, 0.7, 0.5,
        ]),
        SVector::<f64, 4>::new(0.2, 1.0, 0.0, 0.6),
    );
}

#[test]
fn an_array_of_embeddings_acts_per_coordinate() {
    let d_max = QbmoveSpring::DEFAULT_PRESET_MAX_RAD;
    let e = RangeEmbeddings::<2>::at_bandwidth_bounds(
        [(-2.876, 2.876), (0.0, d_max)],
        [8.0, 8.0],
        [None, None],
    )
    .expect("valid");
    let th = [1.0, 0.2];
    let s = e.canonical(&th, &[0.5, -1.0]).expect("in range");
    let back = e.theta(&[s[0].z, s[1].z]);
    assert!(close(back[0], 1.0, 1e-15) && close(back[1], 0.2, 1e-15));
    let d = e.derivative(&s, &[1.0, 0.0]);
    let st = e.step(&s, &[1.0, 0.0], 0.01);
    for j in 0..2 {
        assert_eq!(d[j], e.coordinates[j].derivative(&s[j], [1.0, 0.0][j]));
        assert_eq!(st[j], e.coordinates[j].step(&s[j], [1.0, 0.0][j], 0.01));
    }
    assert!(close(
        e.coordinates[0].alpha_per_sec(),
        8.0 * E / 5.752,
        1e-12
    ));
    let err = RangeEmbeddings::<2>::at_bandwidth_bounds(
        [(-2.876, 2.876), (0.0, d_max)],
        [8.0, -1.0],
        [None, None],
    )
    .expect_err("bad speed");
    assert_eq!((err.field, err.value), ("speed_max", -1.0));
    assert_eq!(
        e.canonical(&[3.0, 0.2], &[0.0, 0.0])
            .expect_err("range")
            .field,
        "theta"
    );
}

// ---------------------------------------------------------------------------------------------
// Bad input
// ---------------------------------------------------------------------------------------------

#[test]
fn bad_parameters_name_field_value_and_range() {
    let e = RangeEmbedding::new(1.0, 1.0, 3.0).expect_err("empty range");
    assert_eq!((e.field, e.value), ("theta_max", 1.0));
    assert!(
        e.to_string()
            .contains("theta_max = 1 is out of range: must be ≥ 1"),
        "{e}"
    );
    let e = RangeEmbedding::new(2.0, -2.0, 3.0).expect_err("inverted");
    assert_eq!(e.field, "theta_max");
    let e = RangeEmbedding::new(f64::NAN, 1.0, 3.0).expect_err("nan");
    assert_eq!(e.field, "theta_min");
    let e = RangeEmbedding::new(0.0, f64::INFINITY, 3.0).expect_err("inf");
    assert_eq!(e.field, "theta_max");
    let e = RangeEmbedding::new(0.0, 1.0, 0.0).expect_err("alpha");
    assert_eq!((e.field, e.allowed), ("alpha_per_sec", Allowed::Positive));
    for (speed, accel, field) in [
        (0.0, None, "speed_max"),
        (-8.0, None, "speed_max"),
        (f64::NAN, None, "speed_max"),
        (8.0, Some(0.0), "acceleration_max"),
        (8.0, Some(f64::INFINITY), "acceleration_max"),
    ] {
        let e = bandwidth_bound(0.0, 1.0, speed, accel).expect_err("bad limit");
        assert_eq!(e.field, field);
        assert!(e.to_string().starts_with(field), "{e}");
    }
    assert_eq!(
        bandwidth_bound(1.0, 0.0, 8.0, None)
            .expect_err("range")
            .field,
        "theta_max"
    );
    assert_eq!(
        DeflectionEmbedding::new(0.3, -0.3, 1.0)
            .expect_err("range")
            .field,
        "phi_max"
    );
    assert_eq!(Servo::new(-1.0).expect_err("kappa").field, "kappa_per_sec");
    assert_eq!(
        Servo::from_gains(f64::NAN).expect_err("gain").field,
        "position_gain_per_sec2"
    );
    assert!(matches!(
        solve_inverse(
            nonlinear(0.0),
            0.5,
            0.0,
            1.0,
            0.5,
            NewtonTolerance {
                residual: 0.0,
                ..NewtonTolerance::DEFAULT
            }
        ),
        Err(InverseError::Config(ConfigError {
            field: "residual",
            ..
        }))
    ));
}
