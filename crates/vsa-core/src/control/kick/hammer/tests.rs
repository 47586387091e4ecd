use super::*;
use crate::integrate::{rk4_step, rk4_step_located};
use crate::model::actuation::Actuation;
use crate::model::joint::{JointParams, JointPlant, JointTarget};
use crate::model::spring::LinearSpring;

// ---------------------------------------------------------------------------------------------
// The hammer law on the core plant.
// ---------------------------------------------------------------------------------------------

/// Kick paper Fig. 6: θ_max = π rad, ω_max = 2.5 rad/s, ω_min = 1 rad/s; with m = 1 kg m²,
/// k_max = 6.25, k_min = 1 N m/rad. Frictionless, as eq. (1).
const THETA_MAX: f64 = PI;
const K_MIN: f64 = 1.0;
const K_MAX: f64 = 6.25;
const DT_NS: u64 = 100_000; // 10 kHz control and integration

fn setup(k_min: f64, k_max: f64) -> HammerSetup {
    HammerSetup {
        inertia_kg_m2: 1.0,
        amplitude_rad: THETA_MAX,
        k_min_nm_per_rad: k_min,
        k_max_nm_per_rad: k_max,
    }
}

fn throw_at_stop() -> MotorReference {
    MotorReference::ThrowAtStop {
        back_rad: -THETA_MAX,
        throw_rad: THETA_MAX,
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Shot {
    /// Link speed when it passes q = 0 upwards after the throw (interpolated in the step).
    hit_speed: f64,
    hit_time: f64,
    /// Largest |q̇| up to the hit.
    peak_speed: f64,
    /// (time, new stiffness) at every change of the commanded stiffness after t = 0.
    switches: [(f64, f64); 8],
    n_switches: usize,
    /// Every switch landed on a sample where the sign of q̇·q̈ (q̈ = −k(q − θ)/I from the
    /// plant's state and the commanded θ) differs from the previous sample's.
    switches_at_sign_changes: bool,
    /// First sample with the throw equilibrium commanded.
    throw_time: f64,
}

/// Run `law` on the frictionless linear joint (k ∈ [K_MIN, K_MAX], I = 1) from rest at q = 0
/// until the link passes q = 0 upwards with θ = +θ_max commanded (or 10 s).
fn shoot<C: JointController>(law: &mut C) -> Shot {
    let spring = LinearSpring::new(K_MIN, K_MAX).expect("valid");
    let p = JointParams::new(1.0, 0.0, spring).expect("valid");
    let mut plant = JointPlant::at_rest(p, Actuation::INSTANT, Actuation::INSTANT, [0.0], [K_MAX]);
    law.reset();
    let dt = DT_NS as f64 * 1e-9;
    let mut shot = Shot {
        switches_at_sign_changes: true,
        throw_time: f64::NAN,
        ..Shot::default()
    };
    let mut prev_k = f64::NAN;
    let mut prev_sign = None;
    for n in 0..100_000u64 {
        let t_ns = n * DT_NS;
        let t = t_ns as f64 * 1e-9;
        let state = plant.joint_state(0, t_ns);
        let JointCommand::EquilibriumStiffness {
            equilibrium_rad: theta,
            stiffness_nm_per_rad: k,
        } = law.step(t_ns, &state)
        else {
            panic!("hammer law commands equilibrium and stiffness");
        };
        let (q0, v0) = (plant.q_rad(), plant.qd_rad_per_sec());
        let qdd = -k * (q0 - theta);
        let sign = v0 * qdd > 0.0;
        if n > 0 && k != prev_k {
            if shot.n_switches < shot.switches.len() {
                shot.switches[shot.n_switches] = (t, k);
            }
            shot.n_switches += 1;
            if prev_sign == Some(sign) {
                shot.switches_at_sign_changes = false;
            }
        }
        prev_k = k;
        prev_sign = Some(sign);
        if theta > 0.0 && shot.throw_time.is_nan() {
            shot.throw_time = t;
        }
        shot.peak_speed = shot.peak_speed.max(v0.abs());
        plant.step(
            dt,
            &[JointTarget {
                equilibrium_rad: theta,
                stiffness_input: k,
            }],
            [0.0],
        );
        let (q1, v1) = (plant.q_rad(), plant.qd_rad_per_sec());
        if theta > 0.0 && q0 < 0.0 && q1 >= 0.0 {
            let f = -q0 / (q1 - q0);
            shot.hit_speed = v0 + f * (v1 - v0);
            shot.hit_time = t + f * dt;
            shot.peak_speed = shot.peak_speed.max(shot.hit_speed);
            return shot;
        }
    }
    shot
}

#[test]
fn hammer_prediction_fig6_numbers() {
    let h = setup(K_MIN, K_MAX).predict().expect("valid");
    // ρ = 2.5: v_hit = 2.5 π √(4.5² − 1) = 2.5 π √19.25.
    assert!((h.hit_speed_rad_per_sec - 2.5 * PI * libm::sqrt(19.25)).abs() < 1e-12);
    assert!((h.hit_speed_rad_per_sec - 34.4592).abs() < 1e-4, "{h:?}");
    assert!((h.soften_at_secs - PI / 5.0).abs() < 1e-15); // eq. (11): (π/2)√(m/k_max)
    assert!((h.throw_at_secs - (PI / 5.0 + PI / 2.0)).abs() < 1e-15);
    assert!((h.backswing_rad + 3.5 * PI).abs() < 1e-12);
    // The SEA (k_min = k_max) is 2√2 ω θ_max.
    let sea = setup(K_MAX, K_MAX).predict().expect("valid");
    assert!((sea.hit_speed_rad_per_sec - 2.0 * libm::sqrt(2.0) * 2.5 * PI).abs() < 1e-12);
    assert!((sea.throw_at_secs - PI / 2.5).abs() < 1e-15);
    let e = setup(2.0, 1.0).predict().expect_err("k_min > k_max");
    assert_eq!(e.field, "k_min_nm_per_rad");
    let e = HammerSetup {
        amplitude_rad: 0.0,
        ..setup(K_MIN, K_MAX)
    }
    .predict()
    .expect_err("no amplitude");
    assert_eq!(e.field, "amplitude_rad");
}

#[test]
fn hammer_law_in_closed_loop_reaches_the_predicted_hit_speed() {
    let mut law = HammerLaw::new(K_MIN, K_MAX, throw_at_stop()).expect("valid");
    let shot = shoot(&mut law);
    let h = setup(K_MIN, K_MAX).predict().expect("valid");
    // Sampled at 10 kHz: switch instants are late by < 0.1 ms, but both land on extrema (of
    // q̇ at q̈ = 0, of q at q̇ = 0), so the loss is second order.
    let rel = (shot.hit_speed - h.hit_speed_rad_per_sec).abs() / h.hit_speed_rad_per_sec;
    assert!(rel < 1e-6, "{shot:?} vs {h:?}: {rel}");
    assert!((shot.hit_time - h.hit_at_secs).abs() < 2e-4, "{shot:?}");
    assert!((shot.peak_speed - shot.hit_speed).abs() < 1e-12);
    assert!(law.has_thrown());
}

#[test]
fn hammer_law_switches_where_qd_qdd_changes_sign() {
    let mut law = HammerLaw::new(K_MIN, K_MAX, throw_at_stop()).expect("valid");
    let shot = shoot(&mut law);
    let h = setup(K_MIN, K_MAX).predict().expect("valid");
    let dt = DT_NS as f64 * 1e-9;
    // Two switches: S₂ (k_max → k_min) at q̈ = 0, eq. (11), then S₁,₂ (k_min → k_max together
    // with the motor's throw) at the backswing's stop.
    assert_eq!(shot.n_switches, 2, "{shot:?}");
    assert!(shot.switches_at_sign_changes, "{shot:?}");
    let (t_soft, k_soft) = shot.switches[0];
    assert_eq!(k_soft, K_MIN);
    assert!(
        t_soft >= h.soften_at_secs && t_soft - h.soften_at_secs <= dt,
        "{t_soft} vs eq. (11) {}",
        h.soften_at_secs
    );
    let (t_stiff, k_stiff) = shot.switches[1];
    assert_eq!(k_stiff, K_MAX);
    assert_eq!(t_stiff, shot.throw_time, "S₁,₂: k and θ switch together");
    assert!(
        t_stiff >= h.throw_at_secs && t_stiff - h.throw_at_secs <= 2.0 * dt,
        "{t_stiff} vs {}",
        h.throw_at_secs
    );
}

#[test]
fn hammer_law_beats_constant_stiffness() {
    let hammer = shoot(&mut HammerLaw::new(K_MIN, K_MAX, throw_at_stop()).expect("valid"));
    // Each constant stiffness with its own best one-switch throw (at its own stop).
    let stiff = shoot(&mut HammerLaw::new(K_MAX, K_MAX, throw_at_stop()).expect("valid"));
    let soft = shoot(&mut HammerLaw::new(K_MIN, K_MIN, throw_at_stop()).expect("valid"));
    let sqrt8 = libm::sqrt(8.0);
    assert!(
        (stiff.hit_speed - sqrt8 * 2.5 * PI).abs() < 1e-4,
        "{stiff:?}"
    ); // 22.214
    assert!((soft.hit_speed - sqrt8 * PI).abs() < 1e-4, "{soft:?}"); // 8.886
    // √19.25/√8 = 1.5512: +55.1 % over constant k_max; ×3.878 over constant k_min.
    let gain = hammer.hit_speed / stiff.hit_speed;
    assert!((gain - libm::sqrt(19.25 / 8.0)).abs() < 1e-5, "{gain}");
    assert!(hammer.hit_speed / soft.hit_speed > 3.87);
    assert!(hammer.peak_speed > stiff.peak_speed && hammer.peak_speed > soft.peak_speed);

    // The same motor motion for all three: θ steps from −θ_max to +θ_max at the hammer's throw
    // time π/5 + π/2 = 2.1991 s.
    let step = MotorReference::Step {
        from_rad: -THETA_MAX,
        to_rad: THETA_MAX,
        at_secs: PI / 5.0 + PI / 2.0,
    };
    let hammer_s = shoot(&mut HammerLaw::new(K_MIN, K_MAX, step).expect("valid"));
    let stiff_s = shoot(&mut HammerLaw::new(K_MAX, K_MAX, step).expect("valid"));
    let soft_s = shoot(&mut HammerLaw::new(K_MIN, K_MIN, step).expect("valid"));
    assert!(
        (hammer_s.hit_speed - hammer.hit_speed).abs() < 1e-3,
        "{hammer_s:?}"
    );
    // A constant stiffness thrown at phase φ = ω t_s (link at q = −θ(1 − cos φ), speed
    // −θω sin φ) hits at v = 2√2 ω θ_max |sin(φ/2)| (energy; φ = π is its best, 2√2 ω θ_max):
    // constant k_max throws at φ = 1.75π, still moving forwards: 8.501 rad/s; constant k_min
    // at φ = 2.199 rad, before its stop: 7.917 rad/s. The hammer law: 34.459, ×4.05 and ×4.35.
    let sea_hit = |omega: f64| {
        let phi = omega * (PI / 5.0 + PI / 2.0);
        2.0 * libm::sqrt(2.0) * omega * THETA_MAX * libm::sin(0.5 * phi).abs()
    };
    assert!(
        (stiff_s.hit_speed - sea_hit(2.5)).abs() < 1e-2,
        "{stiff_s:?}"
    );
    assert!((soft_s.hit_speed - sea_hit(1.0)).abs() < 1e-2, "{soft_s:?}");
    assert!(hammer_s.hit_speed > 4.0 * stiff_s.hit_speed, "{stiff_s:?}");
    assert!(hammer_s.hit_speed > 4.3 * soft_s.hit_speed, "{soft_s:?}");
}

#[test]
fn printed_q_qdd_law_does_worse() {
    // The kick paper §I prints `k_max if q·q̈ > 0`. On the same joint and motor motion it is
    // soft during the whole throw (q < 0, q̈ > 0): v_hit = ω_min θ_max √((2 + ρ)² − 1).
    let mut printed_law = HammerLaw::new(K_MIN, K_MAX, throw_at_stop())
        .expect("valid")
        .as_printed(0.0)
        .expect("valid");
    let printed = shoot(&mut printed_law);
    let law = shoot(&mut HammerLaw::new(K_MIN, K_MAX, throw_at_stop()).expect("valid"));
    let stiff = shoot(&mut HammerLaw::new(K_MAX, K_MAX, throw_at_stop()).expect("valid"));
    let predicted = 1.0 * PI * libm::sqrt(19.25); // 13.784
    assert!((printed.hit_speed - predicted).abs() < 1e-4, "{printed:?}");
    assert!(printed.hit_speed < 0.41 * law.hit_speed); // exactly 1/ρ = 0.4
    assert!(printed.hit_speed < stiff.hit_speed); // worse than no stiffness control at all
    assert!(
        HammerLaw::new(K_MIN, K_MAX, throw_at_stop())
            .expect("valid")
            .as_printed(f64::NAN)
            .is_err()
    );
}

#[test]
fn law_truth_table_and_checked_construction() {
    // Speeding up (q̇, q̈ same sign): stiff; slowing down: soft; from rest: stiff.
    assert!(HammerLaw::is_stiff(1.0, 2.0));
    assert!(HammerLaw::is_stiff(-1.0, -2.0));
    assert!(!HammerLaw::is_stiff(1.0, -2.0));
    assert!(!HammerLaw::is_stiff(-1.0, 2.0));
    assert!(HammerLaw::is_stiff(0.0, -2.0));
    assert!(!HammerLaw::is_stiff(0.0, 0.0));
    let mut law = HammerLaw::new(
        K_MIN,
        K_MAX,
        MotorReference::Hold {
            equilibrium_rad: 0.5,
        },
    )
    .expect("valid");
    let s = JointState {
        shaft_rad: 0.2,
        shaft_rad_per_sec: 1.0, // moving towards θ = 0.5: speeding up
        ..JointState::default()
    };
    assert_eq!(
        law.step(0, &s),
        JointCommand::EquilibriumStiffness {
            equilibrium_rad: 0.5,
            stiffness_nm_per_rad: K_MAX
        }
    );
    let e = HammerLaw::new(2.0, 1.0, throw_at_stop()).expect_err("k_min > k_max");
    assert_eq!(e.field, "k_min_nm_per_rad");
    let e = HammerLaw::new(
        1.0,
        2.0,
        MotorReference::Step {
            from_rad: 0.0,
            to_rad: 1.0,
            at_secs: -1.0,
        },
    )
    .expect_err("negative time");
    assert_eq!(e.field, "at_secs");
    let e = HammerLaw::new(
        1.0,
        2.0,
        MotorReference::ThrowAtStop {
            back_rad: f64::INFINITY,
            throw_rad: 1.0,
        },
    )
    .expect_err("infinite");
    assert_eq!(e.field, "back_rad");
}

// ---------------------------------------------------------------------------------------------
// SEA, model (S): one switch reaches 4·u_max.
// ---------------------------------------------------------------------------------------------

/// The kick paper's experimental SEA frequency (§V-B b: 0.44 Hz); u_max = 1 rad/s (the result
/// scales with u_max).
fn sea() -> SeaSpeedModel {
    SeaSpeedModel::new(2.0 * PI * 0.44, 1.0).expect("valid")
}

/// RK4 on Table I (S) from rest: `−u_max` until `t1` (a step ends exactly there), then
/// `+u_max` until q crosses 0 upwards (located by bisection). Returns (T, q̇(T), θ(T)).
fn simulate_one_switch(m: &SeaSpeedModel, t1: f64, h: f64) -> (f64, f64, f64) {
    let u = m.max_motor_speed_rad_per_sec;
    let mut x = Vector3::zeros();
    let mut t = 0.0;
    while t < t1 {
        let step = h.min(t1 - t);
        x = rk4_step(m, t, &x, step, &[-u; 3]);
        t += step;
    }
    t = t1;
    for _ in 0..10_000_000 {
        let r = rk4_step_located(m, t, &x, h, &u, |s: &Vector3<f64>| s[0] >= 0.0);
        x = r.state;
        t += r.taken_secs;
        if r.event {
            return (t, x[1], x[2]);
        }
    }
    (f64::NAN, f64::NAN, f64::NAN)
}

#[test]
fn sea_speed_plan_is_four_u_max_in_closed_form() {
    let m = sea();
    let p = m.free_time_plan();
    let w = m.natural_frequency_rad_per_sec;
    assert_eq!(p.final_speed_rad_per_sec, 4.0);
    assert!((p.switch_time_secs - 1.0 / 0.88).abs() < 1e-12); // π/ω = 1.13636 s
    assert!((p.final_time_secs - 2.0 / 0.88).abs() < 1e-12); // 2π/ω = 2.27273 s
    assert!((p.backswing_rad + PI / w).abs() < 1e-12);
    // Table I (S): final speed 4·u_max, switching equation satisfied.
    assert!((m.final_speed(p.switch_time_secs, p.final_time_secs) - 4.0).abs() < 1e-12);
    assert!(
        m.switching_residual(p.switch_time_secs, p.final_time_secs)
            .abs()
            < 1e-12
    );
    // The closed-form state: q(T) = 0, q̇(T) = 4 u_max, θ(T) = 0; at t₁ the spring is relaxed.
    let end = m.state_after_one_switch(p.switch_time_secs, p.final_time_secs);
    assert!(
        end.position_rad.abs() < 1e-12 && end.motor_rad.abs() < 1e-12,
        "{end:?}"
    );
    assert!((end.velocity_rad_per_sec - 4.0).abs() < 1e-12);
    let at = m.state_after_one_switch(p.switch_time_secs, p.switch_time_secs);
    assert!((at.position_rad - at.motor_rad).abs() < 1e-12);
    assert!((at.velocity_rad_per_sec + 2.0).abs() < 1e-12);
    // The closed form is Table I's formulas for any (t₁, T): speed and ω q(T)/u_max.
    for (t1, tt) in [(0.3, 0.9), (0.7, 2.1), (1.5, 1.9), (0.2, 3.0)] {
        let s = m.state_after_one_switch(t1, tt);
        assert!((s.velocity_rad_per_sec - m.final_speed(t1, tt)).abs() < 1e-12);
        assert!((w * s.position_rad - m.switching_residual(t1, tt)).abs() < 1e-12);
    }
    let e = SeaSpeedModel::new(0.0, 1.0).expect_err("ω = 0");
    assert_eq!(e.field, "natural_frequency_rad_per_sec");
    let e = SeaSpeedModel::new(1.0, f64::NAN).expect_err("NaN");
    assert_eq!(e.field, "max_motor_speed_rad_per_sec");
}

#[test]
fn sea_speed_closed_form_matches_rk4() {
    let m = sea();
    let u = m.max_motor_speed_rad_per_sec;
    for t1 in [0.25, 0.8, 1.3] {
        let h = t1 / 500.0;
        let mut x = Vector3::zeros();
        for n in 0..1500 {
            let t = n as f64 * h;
            let input = if n < 500 { -u } else { u };
            x = rk4_step(&m, t, &x, h, &[input; 3]);
            let c = m.state_after_one_switch(t1, t + h);
            let err = (x[0] - c.position_rad)
                .abs()
                .max((x[1] - c.velocity_rad_per_sec).abs())
                .max((x[2] - c.motor_rad).abs());
            assert!(err < 1e-9, "t₁ = {t1}, t = {}: {err}", t + h);
        }
    }
}

#[test]
fn sea_speed_one_switch_simulation_reaches_four_u_max_and_no_switch_time_beats_it() {
    let m = sea();
    let p = m.free_time_plan();
    // The plan, simulated: T = 2π/ω and q̇(T) = 4·u_max to RK4 accuracy.
    let (tt, v, theta) = simulate_one_switch(&m, p.switch_time_secs, 1e-3);
    assert!((tt - p.final_time_secs).abs() < 1e-9, "T = {tt}");
    assert!((v - 4.0).abs() < 1e-9, "q̇(T) = {v}");
    assert!(theta.abs() < 1e-9);
    // Every other one-switch time, to the first hit of q = 0: less, best at t₁ = π/ω.
    let period = 2.0 * PI / m.natural_frequency_rad_per_sec;
    let (mut best_v, mut best_t1) = (0.0, 0.0);
    for i in 1..200 {
        let t1 = period * i as f64 / 200.0;
        let (tt, v, _) = simulate_one_switch(&m, t1, 2e-3);
        assert!(v <= 4.0 + 1e-9, "t₁ = {t1}: {v}");
        assert!(m.switching_residual(t1, tt).abs() < 1e-8);
        assert!((v - m.final_speed(t1, tt)).abs() < 1e-8);
        if v > best_v {
            (best_v, best_t1) = (v, t1);
        }
    }
    assert!((best_t1 - p.switch_time_secs).abs() < 1e-12, "{best_t1}");
    assert!((best_v - 4.0).abs() < 1e-9);
    // Half-way between grid points it is already lower: t₁ = π/ω ± 1 % gives q̇(T) < 3.999.
    let (_, v, _) = simulate_one_switch(&m, 1.01 * p.switch_time_secs, 1e-3);
    assert!(v < 4.0 - 4e-4 && v > 3.999, "{v}");
}

#[test]
fn sea_speed_in_the_joint_plant_with_a_rate_limited_motor() {
    // Model (S) in the core plant: the equilibrium actuator rate-limited to u_max and commanded
    // far away, so θ̇ = ±u_max; k = m ω² at I = 1, no friction.
    let m = sea();
    let p = m.free_time_plan();
    let w = m.natural_frequency_rad_per_sec;
    let k = w * w;
    let spring = LinearSpring::new(k, k).expect("valid");
    let params = JointParams::new(1.0, 0.0, spring).expect("valid");
    let motor = Actuation::new(None, Some(1.0)).expect("valid");
    let mut plant = JointPlant::at_rest(params, motor, Actuation::INSTANT, [0.0], [k]);
    let h = p.switch_time_secs / 2000.0;
    let mut hit = None;
    for n in 0..6000 {
        let far = if n < 2000 { -1e3 } else { 1e3 };
        let (q0, v0) = (plant.q_rad(), plant.qd_rad_per_sec());
        plant.step(
            h,
            &[JointTarget {
                equilibrium_rad: far,
                stiffness_input: k,
            }],
            [0.0],
        );
        let (q1, v1) = (plant.q_rad(), plant.qd_rad_per_sec());
        if n >= 2000 && q0 < 0.0 && q1 >= 0.0 {
            let f = -q0 / (q1 - q0);
            hit = Some(((n as f64 + f) * h, v0 + f * (v1 - v0)));
            break;
        }
    }
    let (tt, v) = hit.expect("the link reaches q = 0");
    assert!((tt - p.final_time_secs).abs() < 1e-6, "T = {tt}");
    assert!((v - 4.0).abs() < 1e-6, "q̇(T) = {v}");
}
