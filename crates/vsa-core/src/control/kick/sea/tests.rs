//! Tests of the one-switch SEA kick plans against the VSA Kick paper's Table I and against RK4
//! simulation of the plan.

use super::*;
use crate::integrate::{Dynamics, rk4_step};
use core::f64::consts::PI;
use nalgebra::SVector;

type X = SVector<f64, 4>;

/// `[q, q̇, θ, θ̇]` under model `model` (VSA Kick paper, Table I, "State space definition"),
/// with `q̈ = ω²(θ − q)` (eq. (1)); for P, `θ = u` directly.
struct Sea {
    model: SeaModel,
    omega2: f64,
}

impl Dynamics for Sea {
    type State = X;
    type Input = f64;
    fn derivative(&self, _t: f64, x: &X, u: &f64) -> X {
        match self.model {
            SeaModel::Position => X::new(x[1], self.omega2 * (u - x[0]), 0.0, 0.0),
            SeaModel::Speed => X::new(x[1], self.omega2 * (x[2] - x[0]), *u, 0.0),
            SeaModel::Acceleration => X::new(x[1], self.omega2 * (x[2] - x[0]), x[3], *u),
        }
    }
}

/// RK4 over `[0, t1]` under `−u_max` then `[t1, T]` under `+u_max` (the step split at the
/// switch), `steps` in all; returns `(q(T), q̇(T))`.
fn simulate(model: SeaModel, w: f64, t_secs: f64, t1: f64, u_max: f64, steps: usize) -> (f64, f64) {
    let sys = Sea {
        model,
        omega2: w * w,
    };
    let mut x = X::zeros();
    let mut t = 0.0;
    let n1 = ((steps as f64 * t1 / t_secs).ceil() as usize).max(1);
    let n2 = ((steps as f64 * (t_secs - t1) / t_secs).ceil() as usize).max(1);
    for (len, n, u) in [(t1, n1, -u_max), (t_secs - t1, n2, u_max)] {
        let h = len / n as f64;
        let t0 = t;
        for i in 0..n {
            x = rk4_step(&sys, t0 + i as f64 * h, &x, h, &[u, u, u]);
        }
        t = t0 + len;
    }
    (x[0], x[1])
}

/// `(k, m, T)`: `ωT` from 0.75 to 9 (past `2π`), `ω` from 0.5 to 10 rad/s.
const CASES: [(f64, f64, f64); 6] = [
    (1.0, 1.0, 0.75),
    (1.0, 1.0, 2.0),
    (1.0, 1.0, 4.0),
    (4.0, 1.0, 3.0),
    (10.0, 0.1, 0.9),
    (0.5, 2.0, 3.0),
];

fn params(model: SeaModel, k: f64, m: f64, t: f64) -> SeaKickParams {
    match model {
        SeaModel::Position => SeaKickParams::position(k, m, t, 1.0),
        SeaModel::Speed => SeaKickParams::speed(k, m, t),
        SeaModel::Acceleration => SeaKickParams::acceleration(k, m, t),
    }
}

const MODELS: [SeaModel; 3] = [SeaModel::Position, SeaModel::Speed, SeaModel::Acceleration];

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

#[test]
fn model_p_matches_the_printed_closed_forms_of_table_i() {
    // VSA Kick paper, Table I, model P: t1 = (Tω − arccos((cos Tω + 1)/2))/ω,
    // v_max = u_max ω (2√(1 − cos⁴(Tω/2)) − sin Tω).
    for (k, m, t) in CASES {
        let p = SeaKickParams::position(k, m, t, 0.7);
        let plan = plan(&p).expect("plan");
        let w = sqrt(k / m);
        let tw = t * w;
        let t1_paper = (tw - libm::acos(0.5 * (libm::cos(tw) + 1.0))) / w;
        let c = libm::cos(0.5 * tw);
        let v_paper = 0.7 * w * (2.0 * sqrt(1.0 - c * c * c * c) - libm::sin(tw));
        assert!(
            (plan.t1_secs - t1_paper).abs() <= 1e-9 * t,
            "{t1_paper} {plan:?}"
        );
        assert!(
            rel(plan.final_speed_rad_per_sec, v_paper) <= 1e-9,
            "{v_paper} {plan:?}"
        );
        assert_eq!(plan.root_iterations, 0);
    }
}

#[test]
fn models_s_and_a_solve_the_printed_implicit_equations_of_table_i() {
    for (k, m, t) in CASES {
        let w = sqrt(k / m);
        let tw = t * w;
        // Model S: ω(T − 2t1) − 2 sin(ω(T − t1)) + sin Tω = 0,
        // v_max = u_max (−2 cos(ω(T − t1)) + cos Tω + 1).
        let s = plan(&SeaKickParams::speed(k, m, t)).expect("plan S");
        let t1 = s.t1_secs;
        let g = w * (t - 2.0 * t1) - 2.0 * libm::sin(w * (t - t1)) + libm::sin(tw);
        assert!(g.abs() <= 1e-12 * tw, "S residual {g}");
        let v = 3.0 * (-2.0 * libm::cos(w * (t - t1)) + libm::cos(tw) + 1.0);
        assert!(rel(s.final_speed_rad_per_sec, v) <= 1e-9, "{v} {s:?}");
        // Model A: −ω²(T² − 4Tt1 + 2t1²) − 4 cos(ω(T − t1)) + 2 cos Tω + 2 = 0,
        // v_max = (u_max/ω)(ω(T − 2t1) − 2 sin(ω(T − t1)) + sin Tω).
        let a = plan(&SeaKickParams::acceleration(k, m, t)).expect("plan A");
        let t1 = a.t1_secs;
        let h = -w * w * (t * t - 4.0 * t * t1 + 2.0 * t1 * t1) - 4.0 * libm::cos(w * (t - t1))
            + 2.0 * libm::cos(tw)
            + 2.0;
        assert!(h.abs() <= 1e-12 * tw * tw, "A residual {h}");
        let v = 30.0 / w * (w * (t - 2.0 * t1) - 2.0 * libm::sin(w * (t - t1)) + libm::sin(tw));
        assert!(rel(a.final_speed_rad_per_sec, v) <= 1e-9, "{v} {a:?}");
        assert!(s.root_iterations > 0 && s.root_iterations < 40, "{s:?}");
        assert!(a.root_iterations > 0 && a.root_iterations < 40, "{a:?}");
    }
}

#[test]
fn speed_model_reaches_four_times_the_motor_speed_at_omega_t_two_pi() {
    // VSA Kick paper, §I (from its ref. [10]): one switching gives a SEA "a speed up to four
    // times that of the actuator's prime mover". Closed form: at ωT = 2π, s = π solves
    // 2(s − sin s) = ωT − sin ωT, so t1 = T/2 and v_max = u_max(1 + 1 + 2) = 4 u_max.
    let p = plan(&SeaKickParams::speed(1.0, 1.0, 2.0 * PI)).expect("plan");
    assert!((p.t1_secs - PI).abs() <= 1e-12, "{p:?}");
    assert!(rel(p.final_speed_rad_per_sec, 4.0 * 3.0) <= 1e-12, "{p:?}");
    // ... and never more: v = u_max(1 + cos ωT − 2 cos s) ≤ 4 u_max for every ωT.
    for i in 1..400 {
        let t = 0.05 * i as f64;
        let v = plan(&SeaKickParams::speed(1.0, 1.0, t))
            .expect("plan")
            .final_speed_rad_per_sec;
        assert!(v <= 12.0 * (1.0 + 1e-12), "T = {t}: {v}");
    }
}

#[test]
fn rk4_simulation_of_the_plan_hits_q_zero_at_t_with_v_max() {
    for model in MODELS {
        for (k, m, t) in CASES {
            let p = plan(&params(model, k, m, t)).expect("plan");
            let w = p.omega_rad_per_sec;
            let steps = ((w * t / 2e-4).ceil() as usize).max(4000);
            let (q, qd) = simulate(model, w, t, p.t1_secs, p.u_after, steps);
            assert!(q.abs() <= 1e-9, "{model:?} {k} {m} {t}: q(T) = {q}");
            assert!(
                rel(qd, p.final_speed_rad_per_sec) <= 1e-6,
                "{model:?} {k} {m} {t}: q̇(T) = {qd}, v_max = {}",
                p.final_speed_rad_per_sec
            );
            // The closed-form state agrees too.
            let (q_cf, qd_cf) = p.link_state(t);
            assert!(q_cf.abs() <= 1e-9, "{q_cf}");
            assert!(rel(qd_cf, p.final_speed_rad_per_sec) <= 1e-12);
        }
    }
}

/// Over a grid of switching times (each plan simulated with RK4, split at its switch), every
/// sign change of `q(T)` is refined by bisection; returns the best `(q̇(T), t1)` among them.
fn brute_force(model: SeaModel, w: f64, t: f64, u_max: f64) -> Option<(f64, f64)> {
    const GRID: usize = 200;
    const STEPS: usize = 2000;
    let sim = |t1: f64| simulate(model, w, t, t1, u_max, STEPS);
    let mut best: Option<(f64, f64)> = None;
    let mut prev = (t / GRID as f64, sim(t / GRID as f64).0);
    for j in 2..GRID {
        let t1 = t * j as f64 / GRID as f64;
        let q = sim(t1).0;
        if (q < 0.0) != (prev.1 < 0.0) {
            let (mut a, mut qa, mut b) = (prev.0, prev.1, t1);
            for _ in 0..45 {
                let c = 0.5 * (a + b);
                let qc = sim(c).0;
                if (qc < 0.0) == (qa < 0.0) {
                    a = c;
                    qa = qc;
                } else {
                    b = c;
                }
            }
            let c = 0.5 * (a + b);
            let v = sim(c).1;
            if best.is_none_or(|(bv, _)| v > bv) {
                best = Some((v, c));
            }
        }
        prev = (t1, q);
    }
    best
}

#[test]
fn brute_force_over_the_switching_time_finds_no_better_feasible_speed() {
    for model in MODELS {
        for (k, m, t) in [CASES[1], CASES[3], CASES[4]] {
            let p = plan(&params(model, k, m, t)).expect("plan");
            let w = p.omega_rad_per_sec;
            let (v, t1) = brute_force(model, w, t, p.u_after).expect("a feasible switch");
            let v_max = p.final_speed_rad_per_sec;
            assert!(
                v <= v_max * (1.0 + 1e-6),
                "{model:?} {k} {m} {t}: brute force {v} > {v_max}"
            );
            assert!(
                v >= v_max * (1.0 - 1e-6),
                "{model:?} {k} {m} {t}: brute force {v} < {v_max}"
            );
            // Past ωT = 2π model P has ties (same speed at s + 2πj); elsewhere t1 is unique.
            if model != SeaModel::Position || w * t < 2.0 * PI {
                assert!((t1 - p.t1_secs).abs() <= 1e-6 * t, "{t1} vs {p:?}");
            }
        }
    }
}

#[test]
fn speed_and_acceleration_models_have_a_switch_for_every_omega_t() {
    // f(s) = 2Rₙ(s) − Rₙ(ωT) is monotone with a sign change on (0, ωT) for every ωT > 0.
    for model in [SeaModel::Speed, SeaModel::Acceleration] {
        for i in -40..=40 {
            let t = libm::pow(10.0, 0.1 * i as f64);
            let p = plan(&params(model, 1.0, 1.0, t)).expect("plan");
            assert!(p.t1_secs > 0.0 && p.t1_secs < t, "{p:?}");
            assert!(p.final_speed_rad_per_sec > 0.0, "{p:?}");
            // Small ωT: s → ωT/2^{1/(n+2)} (Rₙ ~ x^{n+2}); q(T) vanishes to rounding.
            let (q, _) = p.link_state(t);
            let n = model.order() as i32;
            let scale = p.u_after * libm::pow(t, (n + 2) as f64);
            assert!(q.abs() <= 1e-12 * scale.max(1e-300), "T = {t}: q = {q}");
        }
    }
}

#[test]
fn position_model_at_omega_t_a_multiple_of_two_pi_has_no_switching_time() {
    for (k, m, t) in [(1.0, 1.0, 2.0 * PI), (4.0, 1.0, PI), (1.0, 1.0, 4.0 * PI)] {
        let e = plan(&SeaKickParams::position(k, m, t, 1.0));
        assert!(
            matches!(
                e,
                Err(KickError::NoSwitchingTime {
                    model: SeaModel::Position,
                    ..
                })
            ),
            "{e:?}"
        );
    }
    // Just off it there is a (late) switch with a small positive speed.
    let p = plan(&SeaKickParams::position(1.0, 1.0, 2.0 * PI + 1e-3, 1.0)).expect("plan");
    assert!(p.t1_secs < p.final_time_secs && p.final_speed_rad_per_sec > 0.0);
}

#[test]
fn bad_inputs_are_typed_errors_naming_the_field() {
    let ok = SeaKickParams::speed(1.0, 1.0, 1.0);
    let field = |p: SeaKickParams| match plan(&p) {
        Err(KickError::Config(e)) => e.field,
        other => panic!("expected a config error, got {other:?}"),
    };
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            field(SeaKickParams {
                final_time_secs: bad,
                ..ok
            }),
            "final_time_secs"
        );
        assert_eq!(
            field(SeaKickParams {
                stiffness_nm_per_rad: bad,
                ..ok
            }),
            "stiffness_nm_per_rad"
        );
        assert_eq!(
            field(SeaKickParams {
                inertia_kg_m2: bad,
                ..ok
            }),
            "inertia_kg_m2"
        );
        assert_eq!(field(SeaKickParams { u_max: bad, ..ok }), "u_max");
    }
    // ω·T beyond 1e6 rad.
    let e = plan(&SeaKickParams {
        final_time_secs: 2e6,
        ..ok
    });
    assert!(matches!(
        e,
        Err(KickError::Config(ConfigError {
            field: "final_time_secs",
            allowed: Allowed::AtMost { .. },
            ..
        }))
    ));
    // Tiny inertia over huge stiffness: ω overflows, refused the same way, never a NaN.
    let e = plan(&SeaKickParams {
        stiffness_nm_per_rad: 1e300,
        inertia_kg_m2: 1e-300,
        ..ok
    });
    assert!(matches!(
        e,
        Err(KickError::Config(ConfigError {
            field: "final_time_secs",
            ..
        }))
    ));
}

#[test]
fn samples_are_the_two_levels_of_eq_8() {
    let p = plan(&SeaKickParams::acceleration(1.0, 1.0, 2.0)).expect("plan");
    assert_eq!(p.sample(0.0), -30.0);
    assert_eq!(p.sample(p.t1_secs * 0.999), -30.0);
    assert_eq!(p.sample(p.t1_secs), 30.0);
    assert_eq!(p.sample(2.0), 30.0);
    let mut buf = [0.0; 21];
    p.sample_into(0.0, 0.1, &mut buf);
    for (i, u) in buf.iter().enumerate() {
        assert_eq!(*u, p.sample(0.1 * i as f64));
    }
    // The motor trajectory: θ̈ = u, from rest at 0.
    let t1 = p.t1_secs;
    assert!((p.motor_rad(t1) + 15.0 * t1 * t1).abs() <= 1e-12);
    let th_t = -15.0 * 4.0 + 30.0 * (2.0 - t1) * (2.0 - t1);
    assert!((p.motor_rad(2.0) - th_t).abs() <= 1e-12);
}

#[test]
fn series_and_closed_forms_of_the_responses_agree_at_the_seam() {
    for x in [0.999_999, 1.0, 1.000_001] {
        let r1 = x - libm::sin(x);
        let h = libm::sin(0.5 * x);
        let r2 = 0.5 * x * x - 2.0 * h * h;
        assert!(rel(x_minus_sin_series(x), r1) <= 1e-14);
        assert!(rel(half_x2_minus_versine_series(x), r2) <= 1e-13);
    }
    // Small x: the leading terms.
    assert!(rel(response(1, 1e-5), 1e-15 / 6.0) <= 1e-9);
    assert!(rel(response(2, 1e-5), 1e-20 / 24.0) <= 1e-9);
}

#[test]
fn errors_display_what_went_wrong() {
    extern crate std;
    use std::string::ToString;
    let e = plan(&SeaKickParams::speed(1.0, 1.0, -1.0)).expect_err("bad T");
    assert_eq!(
        e.to_string(),
        "final_time_secs = -1 is out of range: must be a finite number > 0"
    );
    let e = plan(&SeaKickParams::position(1.0, 1.0, 2.0 * PI, 1.0)).expect_err("no switch");
    assert!(e.to_string().contains("no switching time in (0, T)"), "{e}");
}

/// The switching function of Table I ("Switching function" row) at `t`, with `ν` chosen so that
/// it vanishes at `t1` (VSA Kick paper, Proposition 1 proof: "imposing λₙ(t₁) = 0").
fn switching_function(model: SeaModel, w: f64, t_end: f64, t1: f64, t: f64) -> f64 {
    // λ = a(t) + ν b(t); ν = −a(t1)/b(t1).
    let ab = |t: f64| {
        let x = w * (t_end - t);
        match model {
            SeaModel::Position => (libm::cos(x), libm::sin(x) / w),
            SeaModel::Speed => (w * libm::sin(x), 1.0 - libm::cos(x)),
            SeaModel::Acceleration => (1.0 - libm::cos(x), (t_end - t) - libm::sin(x) / w),
        }
    };
    let (a1, b1) = ab(t1);
    let nu = -a1 / b1;
    let (a, b) = ab(t);
    a + nu * b
}

/// Whether `u = u_max·sign(λₙ)` reproduces the plan on a fine grid of `[0, T)` (the switch's
/// neighbourhood excluded).
fn pmp_sign_holds(model: SeaModel, p: &SeaKickPlan) -> bool {
    let (w, t) = (p.omega_rad_per_sec, p.final_time_secs);
    (0..2000).all(|i| {
        let ti = t * i as f64 / 2000.0; // t = T excluded: λ₃(T) = λ₄(T) = 0 by eq. (6)
        if (ti - p.t1_secs).abs() < 1e-3 * t {
            return true;
        }
        let l = switching_function(model, w, t, p.t1_secs, ti);
        let u = if l > 0.0 { p.u_after } else { p.u_before };
        u == p.sample(ti)
    })
}

#[test]
fn switching_functions_of_table_i_change_sign_once_at_t1() {
    // Proposition 1: u = u_max sign(λₙ) is −u_max before t1 and +u_max after, up to the ωT
    // limits found numerically (module docs, "Note on optimality"), and not beyond them.
    for (model, limit) in [
        (SeaModel::Position, 4.3726),
        (SeaModel::Speed, 2.0 * PI),
        (SeaModel::Acceleration, 7.3554),
    ] {
        for (k, m, t) in [CASES[0], CASES[1], CASES[5]] {
            let p = plan(&params(model, k, m, t)).expect("plan");
            assert!(pmp_sign_holds(model, &p), "{model:?} {k} {m} {t}");
        }
        for i in 1..=40 {
            let t = (limit - 0.01) * i as f64 / 40.0;
            let p = plan(&params(model, 1.0, 1.0, t)).expect("plan");
            assert!(pmp_sign_holds(model, &p), "{model:?} ωT = {t}");
        }
        let p = plan(&params(model, 1.0, 1.0, limit + 0.05)).expect("plan");
        assert!(!pmp_sign_holds(model, &p), "{model:?} past the limit");
    }
    // Model P's limit is ωT = s + π.
    let p = plan(&params(SeaModel::Position, 1.0, 1.0, 4.3726)).expect("plan");
    assert!((4.3726 - p.switch_phase_rad - PI).abs() < 1e-3, "{p:?}");
}
