use super::*;
extern crate std;

/// Re-simulates a plan at `ω·h = 2.5e-4` (independent of the planner's step) and checks
/// `q(T) = 0` within 1e-9 and every motor limit; returns `q̇(T)`.
fn verify(p: &ConstrainedSeaParams, plan: &ConstrainedSeaPlan) -> f64 {
    let ev = plan.events();
    // The segments tile [0, T] exactly.
    let mut t = 0.0;
    for s in ev {
        assert!((s.start_secs - t).abs() < 1e-12, "gap at {t}: {s:?}");
        t += s.duration_secs;
    }
    assert!((t - p.terminal_time_secs).abs() < 1e-12, "plan ends at {t}");
    let o = simulate(p.omega_rad_per_sec, ev, 2.5e-4 / p.omega_rad_per_sec);
    assert!(
        o.final_position_rad.abs() < 1e-9,
        "q(T) = {:e} for {p:?}",
        o.final_position_rad
    );
    let tol = 1e-9;
    assert!(o.peak_theta_rad <= p.theta_max_rad + tol, "{o:?}");
    assert!(
        o.peak_theta_dot_rad_per_sec <= p.theta_dot_max_rad_per_sec + tol,
        "{o:?}"
    );
    assert!(
        o.peak_theta_ddot_rad_per_sec2 <= p.theta_ddot_max_rad_per_sec2 + tol,
        "{o:?}"
    );
    assert!(
        (o.final_speed_rad_per_sec - plan.final_speed_rad_per_sec).abs() < 1e-8,
        "{} vs {}",
        o.final_speed_rad_per_sec,
        plan.final_speed_rad_per_sec
    );
    o.final_speed_rad_per_sec
}

#[test]
fn bad_stiffness_at_t_1_9_costs_half_the_speed() {
    // §III-B: "a bad selection (e.g., 2 rad/s instead of 3 rad/s for T = 1.9 s) leads to a
    // performance reduction of up to the 50%".
    let lim = MotorLimits::default();
    let p3 = ConstrainedSeaParams::new(3.0, 1.9, &lim);
    let p2 = ConstrainedSeaParams::new(2.0, 1.9, &lim);
    let a = plan_one_reversal(&p3).expect("ω = 3 feasible");
    let b = plan_one_reversal(&p2).expect("ω = 2 feasible");
    let v3 = verify(&p3, &a);
    let v2 = verify(&p2, &b);
    std::println!("T = 1.9 s: ω = 3 → {v3:.4} rad/s ({a:?}); ω = 2 → {v2:.4} rad/s ({b:?})");
    assert!((v3 - 11.130).abs() < 0.01, "{v3}");
    assert!((v2 - 5.611).abs() < 0.01, "{v2}");
    let loss = 1.0 - v2 / v3;
    assert!((0.48..0.52).contains(&loss), "loss {loss}");
    // Both optima are the paper's single switch (eq. (8)): no dwell, one back swing short of
    // θ_max (−2.275 and −1.479 rad).
    assert!(a.dwell_secs < 1e-6 && b.dwell_secs < 1e-6);
    assert!((a.turn_positions_rad[0] + 2.2751).abs() < 1e-3, "{a:?}");
    assert!((b.turn_positions_rad[0] + 1.4785).abs() < 1e-3, "{b:?}");
}

/// Table I (A): `q(T) = 0` ⇔ `ω²(T² − 4Tt₁ + 2t₁²) − 2 − 2cos ωT + 4cos ω(T − t₁) = 0` (the
/// printed switching-time equation times −1) and `q̇(T) = (u/ω)(ω(T − 2t₁) − 2 sin ω(T − t₁)
/// + sin ωT)`.
fn table_i_a(omega: f64, t: f64, u_max: f64) -> f64 {
    let g = |t1: f64| {
        omega * omega * (t * t - 4.0 * t * t1 + 2.0 * t1 * t1) - 2.0 - 2.0 * libm::cos(omega * t)
            + 4.0 * libm::cos(omega * (t - t1))
    };
    let v = |t1: f64| {
        u_max / omega
            * (omega * (t - 2.0 * t1) - 2.0 * libm::sin(omega * (t - t1)) + libm::sin(omega * t))
    };
    let mut best = f64::NEG_INFINITY;
    let n = 4000;
    for i in 0..n {
        let (a, b) = (t * i as f64 / n as f64, t * (i + 1) as f64 / n as f64);
        if (g(a) < 0.0) != (g(b) < 0.0) {
            let r = bisect(|x| Some(g(x)), a, b).expect("root");
            best = best.max(v(r));
        }
    }
    best
}

#[test]
fn loose_limits_recover_table_i_model_a() {
    // θ̈_max = 1 and limits on θ, θ̇ that never bind: the class's optimum is eq. (8) with the
    // switch t₁ of Table I (A).
    for (omega, t) in [(3.0, 1.9), (2.0, 1.5)] {
        let p = ConstrainedSeaParams {
            omega_rad_per_sec: omega,
            terminal_time_secs: t,
            theta_max_rad: 4.0,
            theta_dot_max_rad_per_sec: 10.0,
            theta_ddot_max_rad_per_sec2: 1.0,
        };
        let plan = plan_one_reversal(&p).expect("feasible");
        let v = verify(&p, &plan);
        let expect = table_i_a(omega, t, 1.0);
        assert!(
            (v - expect).abs() < 1e-6 * expect,
            "{v} vs Table I (A) {expect}"
        );
        assert!(plan.dwell_secs < 1e-6, "{plan:?}");
    }
}

#[test]
fn optimal_constant_stiffness_is_interior_for_each_terminal_time() {
    // §III-B: "for each terminal time there exist an optimal frequency"; and it is the one
    // whose free-time optimum takes T: ω*·T ≈ 6.5 (2π of the speed-input hammer plus the
    // motor's reversal time).
    let lim = MotorLimits::default();
    for (t, w_expect, v_expect) in [(1.0, 6.56, 11.52), (1.9, 3.39, 11.87)] {
        // The scan covers the first lobe of q̇(T) over ω (ω·T ≈ 6.5); the next lobe, near
        // ω·T ≈ 13 (the link oscillates once more during a dwell), comes close (11.60 rad/s at
        // ω = 7 for T = 1.9 s) but not above.
        let scan = StiffnessScan {
            samples: 10,
            omega_max_rad_per_sec: 9.0 / t,
            ..StiffnessScan::new(t, &lim)
        };
        let o = optimal_constant_stiffness(&scan).expect("feasible");
        std::println!(
            "T = {t} s: ω* = {:.3} rad/s, q̇(T) = {:.3} rad/s",
            o.omega_rad_per_sec,
            o.final_speed_rad_per_sec
        );
        assert!((o.omega_rad_per_sec - w_expect).abs() < 0.1, "{o:?}");
        assert!((o.final_speed_rad_per_sec - v_expect).abs() < 0.03, "{o:?}");
        assert!((6.3..6.7).contains(&(o.omega_rad_per_sec * t)));
        // Interior: both ends of the scan and ±25 % of ω* do worse.
        for w in [0.5, 0.75 * o.omega_rad_per_sec, 1.25 * o.omega_rad_per_sec] {
            let p = ConstrainedSeaParams::new(w, t, &lim);
            let v = plan_one_reversal(&p)
                .map(|x| x.final_speed_rad_per_sec)
                .unwrap_or(0.0);
            assert!(v < o.final_speed_rad_per_sec - 0.3, "ω = {w}: {v} vs {o:?}");
        }
        let p = ConstrainedSeaParams::new(o.omega_rad_per_sec, t, &lim);
        let plan = plan_one_reversal(&p).expect("feasible");
        verify(&p, &plan);
    }
}

#[test]
fn free_reversals_keep_rising_with_omega() {
    // One reversal: the optimum at T = 1.9 s is ω ≈ 3.4 rad/s (11.87 rad/s), and ω = 4, 5, 6
    // do worse. With up to three reversals the motor pumps the spring and the speed keeps
    // rising with ω over the same range.
    let lim = MotorLimits::default();
    let mut prev = 0.0;
    for (w, one_expect, free_expect) in [
        (3.0, 11.13, 11.13),
        (4.0, 10.14, 13.33),
        (5.0, 4.30, 15.88),
        (6.0, 9.17, 18.35),
    ] {
        let p = ConstrainedSeaParams::new(w, 1.9, &lim);
        let one = plan_one_reversal(&p).expect("feasible");
        let free = plan_with_reversals(&p, MAX_REVERSALS).expect("feasible");
        let v1 = verify(&p, &one);
        let vf = verify(&p, &free);
        std::println!(
            "ω = {w}: one reversal {v1:.3}, up to 3: {vf:.3} ({} reversals)",
            free.reversals
        );
        assert!((v1 - one_expect).abs() < 0.02, "{v1}");
        assert!((vf - free_expect).abs() < 0.05, "{vf}");
        assert!(vf > prev);
        prev = vf;
    }
    assert!(prev > 1.5 * 11.87);
}

#[test]
fn errors_name_the_field() {
    let lim = MotorLimits::default();
    let mut p = ConstrainedSeaParams::new(-1.0, 1.9, &lim);
    match plan_one_reversal(&p) {
        Err(ConstrainedSeaError::Config(e)) => assert_eq!(e.field, "omega_rad_per_sec"),
        r => panic!("{r:?}"),
    }
    p.omega_rad_per_sec = 3.0;
    p.theta_dot_max_rad_per_sec = f64::NAN;
    match plan_one_reversal(&p) {
        Err(ConstrainedSeaError::Config(e)) => assert_eq!(e.field, "theta_dot_max_rad_per_sec"),
        r => panic!("{r:?}"),
    }
    let p = ConstrainedSeaParams::new(3.0, 1.9, &lim);
    match plan_with_reversals(&p, 4) {
        Err(ConstrainedSeaError::Config(e)) => {
            assert_eq!(e.field, "reversals");
            assert_eq!(e.value, 4.0);
        }
        r => panic!("{r:?}"),
    }
    let scan = StiffnessScan {
        omega_max_rad_per_sec: 0.1,
        ..StiffnessScan::new(1.9, &lim)
    };
    match optimal_constant_stiffness(&scan) {
        Err(ConstrainedSeaError::Config(e)) => assert_eq!(e.field, "omega_max_rad_per_sec"),
        r => panic!("{r:?}"),
    }
    // Very short and soft: whatever comes out, no panic.
    let p = ConstrainedSeaParams::new(0.5, 0.05, &lim);
    let _ = plan_one_reversal(&p);
}

#[test]
fn bisection_finds_roots_and_never_panics() {
    let r = bisect(|x| Some(x * x - 2.0), 0.0, 2.0).expect("root");
    assert!((r - core::f64::consts::SQRT_2).abs() < 1e-12);
    assert_eq!(bisect(|_| None, 0.0, 1.0), None);
    let g = golden(|x| Some(-(x - 0.3) * (x - 0.3)), 0.0, 1.0, 60).expect("max");
    assert!((g.0 - 0.3).abs() < 1e-6);
}

#[test]
fn position_limit_binds_with_a_dwell_at_theta_max() {
    // T = 2.5 s, ω = 2.5 rad/s: the back swing wants more than θ_max; the motor waits at
    // −θ_max (0.193 s) and throws. Second lobe: ω = 7, T = 1.9 s waits about a link period
    // (0.798 s) at the turn.
    let lim = MotorLimits::default();
    for (w, t, v_expect, turn, dwell) in [
        (2.5, 2.5, 11.544, -PI, 0.1926),
        (7.0, 1.9, 11.604, -1.509, 0.7976),
    ] {
        let p = ConstrainedSeaParams::new(w, t, &lim);
        let plan = plan_one_reversal(&p).expect("feasible");
        let v = verify(&p, &plan);
        assert!((v - v_expect).abs() < 0.01, "{v} {plan:?}");
        assert!((plan.turn_positions_rad[0] - turn).abs() < 2e-3, "{plan:?}");
        assert!((plan.dwell_secs - dwell).abs() < 2e-3, "{plan:?}");
    }
}

#[test]
fn the_closed_form_link_state_and_motor_state_agree_with_the_simulation() {
    for (w, t) in [(3.0, 1.9), (2.5, 2.5), (7.0, 1.9)] {
        let p = ConstrainedSeaParams::new(w, t, &MotorLimits::default());
        let plan = plan_one_reversal(&p).expect("feasible");
        let (q, v) = plan.link_state_at(w, t);
        assert!(
            (q - plan.final_position_rad).abs() < 1e-9,
            "{q} vs {plan:?}"
        );
        assert!(
            (v - plan.final_speed_rad_per_sec).abs() < 1e-8,
            "{v} vs {plan:?}"
        );
        // An intermediate time against RK4 of the events cut there.
        let t_mid = 0.55 * t;
        let cut: std::vec::Vec<MotorSegment> = plan
            .events()
            .iter()
            .filter(|s| s.start_secs < t_mid)
            .map(|s| MotorSegment {
                duration_secs: s.duration_secs.min(t_mid - s.start_secs),
                ..*s
            })
            .collect();
        let o = simulate(w, &cut, 1e-4);
        let (q, v) = plan.link_state_at(w, t_mid);
        assert!((q - o.final_position_rad).abs() < 1e-9, "{q} vs {o:?}");
        assert!((v - o.final_speed_rad_per_sec).abs() < 1e-9, "{v} vs {o:?}");
        // The motor: continuous, within its limits, ending at rest at +θ_max or still moving
        // at T; θ̇ is the derivative of θ.
        let lim = MotorLimits::default();
        let mut last = plan.motor_at(0.0);
        assert_eq!(last.theta_rad, 0.0);
        for i in 1..=2000 {
            let ti = t * f64::from(i) / 2000.0;
            let m = plan.motor_at(ti);
            assert!(m.theta_rad.abs() <= lim.theta_max_rad + 1e-9, "{m:?}");
            assert!(m.theta_dot_rad_per_sec.abs() <= lim.theta_dot_max_rad_per_sec + 1e-9);
            assert!(m.theta_ddot_rad_per_sec2.abs() <= lim.theta_ddot_max_rad_per_sec2);
            let dt = t / 2000.0;
            let mean_speed = 0.5 * (m.theta_dot_rad_per_sec + last.theta_dot_rad_per_sec);
            // Exact within a segment; a kink of θ̇ inside the step costs up to θ̈_max·dt/8.
            assert!(
                ((m.theta_rad - last.theta_rad) / dt - mean_speed).abs()
                    <= lim.theta_ddot_max_rad_per_sec2 * dt / 8.0 + 1e-9,
                "{last:?} → {m:?}"
            );
            last = m;
        }
    }
}
