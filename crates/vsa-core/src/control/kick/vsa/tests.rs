use super::*;
use crate::control::kick::hammer::HammerSetup;
use crate::integrate::{Dynamics, rk4_step};
use nalgebra::Vector2;

/// Fig. 6: m = 1 kg m², θ_max = π, ω_max = 2.5 rad/s (k_max = 6.25), ω_min = 1 rad/s (k_min = 1).
fn fig6(t_final: f64) -> VsaKickParams {
    VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: 6.25,
        terminal_time_secs: t_final,
    }
}

/// Table II dynamics `ẋ = [q̇, (k/m)(θ − q)]`, input `(θ, k)`.
struct Link {
    m: f64,
}

impl Dynamics for Link {
    type State = Vector2<f64>;
    type Input = (f64, f64);
    fn derivative(&self, _t: f64, x: &Vector2<f64>, u: &(f64, f64)) -> Vector2<f64> {
        Vector2::new(x[1], u.1 / self.m * (u.0 - x[0]))
    }
}

/// RK4 of the plan from rest to `T`, steps of at most `h` split exactly at the switches;
/// `(q(T), q̇(T))`.
fn simulate(p: &VsaKickPlan, h: f64) -> (f64, f64) {
    let sys = Link { m: p.inertia_kg_m2 };
    let mut cuts = [
        p.soften_secs,
        p.stiffen_secs,
        p.theta_switch_secs,
        p.terminal_time_secs,
    ];
    cuts.sort_by(|a, b| a.total_cmp(b));
    let mut x = Vector2::zeros();
    let mut t0 = 0.0;
    for &end in cuts.iter() {
        let end = end.min(p.terminal_time_secs);
        if end <= t0 {
            continue;
        }
        // The input of this segment, sampled at its middle.
        let mid = 0.5 * (t0 + end);
        let u = (p.theta_at(mid), p.stiffness_at(mid));
        let n = ((end - t0) / h).ceil().max(1.0) as usize;
        let step = (end - t0) / n as f64;
        for i in 0..n {
            let t = t0 + i as f64 * step;
            x = rk4_step(&sys, t, &x, step, &[u; 3]);
        }
        t0 = end;
    }
    (x[0], x[1])
}

/// Independent propagation of `{S₂; S₁,₂}` with `S₂` at `t_s2` and soft length `t2` by
/// Remark 1, eq. (10), segment by segment: `(q(T), q̇(T))`.
fn propagate_general(prm: &VsaKickParams, t_s2: f64, t2: f64) -> (f64, f64) {
    let segment = |x1: f64, x2: f64, u1: f64, u2: f64, dt: f64| {
        let w = libm::sqrt(u2 / prm.inertia_kg_m2);
        let (s, c) = (libm::sin(w * dt), libm::cos(w * dt));
        (u1 + (x1 - u1) * c + x2 / w * s, x2 * c + w * (u1 - x1) * s)
    };
    let th = prm.theta_max_rad;
    let (q, v) = segment(0.0, 0.0, -th, prm.k_max_nm_per_rad, t_s2);
    let (q, v) = segment(q, v, -th, prm.k_min_nm_per_rad, t2);
    segment(
        q,
        v,
        th,
        prm.k_max_nm_per_rad,
        prm.terminal_time_secs - t_s2 - t2,
    )
}

/// [`propagate_general`] with `S₂` at eq. (11)'s `t_S₂ = (π/2)√(m/k_max)`.
fn propagate_eq10(prm: &VsaKickParams, t2: f64) -> (f64, f64) {
    let t_s2 = 0.5 * PI * libm::sqrt(prm.inertia_kg_m2 / prm.k_max_nm_per_rad);
    propagate_general(prm, t_s2, t2)
}

/// The fastest zero of `q(T)` over the soft length for `S₂` at `t_s2`, by a grid of `n` and
/// bisection of each sign change: `(t2, q̇(T))`.
fn best_soft_length(prm: &VsaKickParams, t_s2: f64, n: usize) -> Option<(f64, f64)> {
    let hi = prm.terminal_time_secs - t_s2;
    let q = |t2: f64| propagate_general(prm, t_s2, t2).0;
    let mut best: Option<(f64, f64)> = None;
    let mut a = 0.0;
    for i in 1..=n {
        let b = hi * i as f64 / n as f64;
        if q(a) * q(b) <= 0.0 {
            let (mut lo, mut up) = (a, b);
            for _ in 0..80 {
                let c = 0.5 * (lo + up);
                if q(lo) * q(c) <= 0.0 {
                    up = c;
                } else {
                    lo = c;
                }
            }
            let t2 = 0.5 * (lo + up);
            let v = propagate_general(prm, t_s2, t2).1;
            if best.is_none_or(|(_, bv)| v > bv) {
                best = Some((t2, v));
            }
        }
        a = b;
    }
    best
}

#[test]
fn transition_time_is_pi_over_omega_max() {
    let p = plan(&fig6(1.0)).expect("valid Fig. 6 parameters");
    assert!((p.transition_time_secs - PI / 2.5).abs() < 1e-15);
    // Theorem 1: T_t = π√(m/k_max) for another joint too.
    let prm = VsaKickParams {
        inertia_kg_m2: 0.3,
        k_max_nm_per_rad: 12.0,
        ..fig6(1.0)
    };
    let p = plan(&prm).expect("valid Fig. 6 parameters");
    assert!((p.transition_time_secs - PI * libm::sqrt(0.3 / 12.0)).abs() < 1e-15);
}

#[test]
fn below_transition_time_the_plan_is_the_stiff_sea() {
    let w = 2.5;
    for &t_final in &[0.2, 0.5, 0.8, 1.0, 1.2, PI / 2.5] {
        let p = plan(&fig6(t_final)).expect("valid Fig. 6 parameters");
        assert_eq!(p.structure, VsaKickStructure::SeaStiff);
        for i in 0..=100 {
            let t = t_final * i as f64 / 100.0;
            assert_eq!(p.stiffness_at(t), 6.25);
        }
        // Table I (P), ω = ω_max.
        let t1 = (t_final * w - libm::acos(0.5 * (libm::cos(t_final * w) + 1.0))) / w;
        let c = libm::cos(0.5 * t_final * w);
        let v = PI * w * (2.0 * libm::sqrt(1.0 - c * c * c * c) - libm::sin(t_final * w));
        assert!((p.theta_switch_secs - t1).abs() < 1e-12, "T = {t_final}");
        assert!((p.final_speed_rad_per_sec - v).abs() < 1e-12 * v);
        assert_eq!(p.theta_at(0.0), -PI);
        assert_eq!(p.theta_at(t_final), PI);
        let (q, qd) = simulate(&p, 1e-4);
        assert!(q.abs() <= 1e-9, "T = {t_final}: q(T) = {q:e}");
        assert!((qd - v).abs() <= 1e-6 * v, "T = {t_final}: {qd} vs {v}");
        // Brute force over the single θ switch: no other zero of q(T) is faster.
        let sea = |t1: f64| {
            let x = PI * (1.0 - 2.0 * libm::cos(w * (t_final - t1)) + libm::cos(w * t_final));
            let v = PI * w * (2.0 * libm::sin(w * (t_final - t1)) - libm::sin(w * t_final));
            (x, v)
        };
        let n = 20_000;
        for i in 0..n {
            let (a, b) = (
                t_final * i as f64 / n as f64,
                t_final * (i + 1) as f64 / n as f64,
            );
            let ((qa, va), (qb, vb)) = (sea(a), sea(b));
            if qa * qb <= 0.0 {
                assert!(va.max(vb) <= v * (1.0 + 1e-6) + 1e-3, "T = {t_final}");
            }
        }
    }
}

#[test]
fn stiff_sea_closed_form_checks() {
    // At T = T_t the SEA switch is at t_S₂ and the speed ω θ_max (2 − 0) = 2ωθ_max.
    let p = plan(&fig6(PI / 2.5)).expect("valid Fig. 6 parameters");
    assert!((p.theta_switch_secs - 0.5 * PI / 2.5).abs() < 1e-12);
    assert!((p.final_speed_rad_per_sec - 2.0 * 2.5 * PI).abs() < 1e-12);
}

#[test]
fn corrected_eq12_at_two_seconds() {
    let prm = fig6(2.0);
    let p = plan(&prm).expect("valid Fig. 6 parameters");
    assert_eq!(p.structure, VsaKickStructure::S2S12);
    assert!((p.soften_secs - PI / 5.0).abs() < 1e-15);
    assert!((p.soft_duration_secs - 0.77399).abs() < 5e-5, "{p:?}");
    assert!((p.stiffen_secs - 1.40231).abs() < 5e-5);
    assert_eq!(p.theta_switch_secs, p.stiffen_secs);
    assert!((p.final_speed_rad_per_sec - 28.9166).abs() < 1e-3);
    assert!(
        corrected_eq12_residual(&prm, p.soft_duration_secs)
            .expect("valid Fig. 6 parameters")
            .abs()
            < 1e-13
    );
    // Inputs sampled.
    assert_eq!((p.theta_at(0.3), p.stiffness_at(0.3)), (-PI, 6.25));
    assert_eq!((p.theta_at(1.0), p.stiffness_at(1.0)), (-PI, 1.0));
    assert_eq!((p.theta_at(1.5), p.stiffness_at(1.5)), (PI, 6.25));
    let (q, qd) = simulate(&p, 1e-4);
    assert!(q.abs() <= 1e-9, "q(T) = {q:e}");
    assert!((qd - p.final_speed_rad_per_sec).abs() <= 1e-6 * qd);
}

/// The root of the printed eq. (12) near the corrected one, by bisection on `[0.7, 0.85]`.
fn printed_root(prm: &VsaKickParams) -> f64 {
    let f = |t: f64| printed_eq12_residual(prm, t).expect("valid Fig. 6 parameters");
    let (mut a, mut b) = (0.7, 0.85);
    assert!(f(a) * f(b) < 0.0);
    for _ in 0..100 {
        let c = 0.5 * (a + b);
        if f(a) * f(c) <= 0.0 {
            b = c;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

#[test]
fn printed_eq12_misses_the_target() {
    let prm = fig6(2.0);
    let t_printed = printed_root(&prm);
    assert!((t_printed - 0.78757).abs() < 5e-5, "{t_printed}");
    let best = plan(&prm).expect("valid Fig. 6 parameters");
    // The printed root used as the soft phase: simulate, q(T) ≠ 0.
    let p = VsaKickPlan {
        stiffen_secs: best.soften_secs + t_printed,
        theta_switch_secs: best.soften_secs + t_printed,
        soft_duration_secs: t_printed,
        ..best
    };
    let (q, _) = simulate(&p, 1e-4);
    assert!((q - (-0.3683)).abs() < 1e-3, "q(T) = {q}");
    // …and it is the corrected residual times θ_max.
    let r = corrected_eq12_residual(&prm, t_printed).expect("valid Fig. 6 parameters");
    assert!((q - PI * r).abs() < 1e-9);
    // The correction: ρ in the sin term, √k_min for √m. With m = k_min the second is inert,
    // so the printed form with ρ restored has the corrected root.
    let fixed = |t: f64| {
        let (skmin, skmax) = (1.0, 2.5);
        skmin - (skmax * libm::sin(t) + 2.0 * skmin) * libm::sin(2.5 * (2.0 - t))
            + skmin * libm::cos(t) * libm::cos(2.5 * (2.0 - t))
    };
    assert!(fixed(best.soft_duration_secs).abs() < 1e-12);
}

#[test]
fn corrected_and_rewritten_forms_agree_off_fig6() {
    // m ≠ k_min: the corrected printed-style form √k_min − (√k_max sin + 2√k_min) sin(ω_M(T−t))
    // + √k_min cos cos equals √k_min · residual for any t.
    let prm = VsaKickParams {
        inertia_kg_m2: 0.4,
        theta_max_rad: 1.3,
        k_min_nm_per_rad: 0.7,
        k_max_nm_per_rad: 9.0,
        terminal_time_secs: 1.9,
    };
    let (skmin, skmax, sm) = (libm::sqrt(0.7), 3.0, libm::sqrt(0.4));
    for i in 0..50 {
        let t = 0.02 * i as f64;
        let late = skmax * (1.9 - t) / sm;
        let soft = skmin * t / sm;
        let form = skmin - (skmax * libm::sin(soft) + 2.0 * skmin) * libm::sin(late)
            + skmin * libm::cos(soft) * libm::cos(late);
        let r = corrected_eq12_residual(&prm, t).expect("valid Fig. 6 parameters");
        assert!((form - skmin * r).abs() < 1e-12);
        // …and the residual is q(T)/θ_max of the propagation.
        let (q, v) = propagate_eq10(&prm, t);
        assert!((q - 1.3 * r).abs() < 1e-12);
        assert!((v - eq13_final_speed(&prm, t).expect("valid Fig. 6 parameters")).abs() < 1e-12);
    }
    let p = plan(&prm).expect("valid Fig. 6 parameters");
    let (q, qd) = simulate(&p, 1e-4);
    assert!(q.abs() <= 1e-9, "{q:e}");
    assert!((qd - p.final_speed_rad_per_sec).abs() <= 1e-6 * qd.abs());
}

#[test]
fn simulation_matches_plan_over_t_after_transition() {
    let t_t = PI / 2.5;
    for &t_final in &[
        t_t + 1e-3,
        1.4,
        1.7,
        2.0,
        2.4,
        2.74,
        3.0,
        3.3,
        3.9,
        4.0,
        4.5,
        5.0,
    ] {
        let prm = fig6(t_final);
        let p = plan(&prm).expect("valid Fig. 6 parameters");
        assert_eq!(p.structure, VsaKickStructure::S2S12);
        assert!(p.soft_duration_secs > 0.0 && p.stiffen_secs < t_final);
        let (q, qd) = simulate(&p, 1e-4);
        assert!(q.abs() <= 1e-9, "T = {t_final}: q(T) = {q:e}");
        let v13 = eq13_final_speed(&prm, p.soft_duration_secs).expect("valid Fig. 6 parameters");
        assert_eq!(v13, p.final_speed_rad_per_sec);
        assert!(
            (qd - v13).abs() <= 1e-6 * v13.abs(),
            "T = {t_final}: {qd} vs {v13}"
        );
        // The closed-form state agrees with the simulation too.
        let s = p.state_at(t_final);
        assert!((s.position_rad - q).abs() < 1e-9);
        assert!((s.velocity_rad_per_sec - qd).abs() < 1e-6 * qd.abs());
    }
}

#[test]
fn brute_force_over_the_s12_time_finds_nothing_better() {
    for &t_final in &[1.4, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0] {
        let prm = fig6(t_final);
        let p = plan(&prm).expect("valid Fig. 6 parameters");
        let t_s2 = PI / 5.0;
        // Every S₁,₂ time in (t_S₂, T), without the Proposition 5 limit.
        let hi = t_final - t_s2;
        let n = 50_000;
        let mut found = false;
        let mut prev = propagate_eq10(&prm, 0.0);
        for i in 1..=n {
            let t2 = hi * i as f64 / n as f64;
            let cur = propagate_eq10(&prm, t2);
            if prev.0 * cur.0 <= 0.0 {
                let v = prev.1.max(cur.1);
                assert!(
                    v <= p.final_speed_rad_per_sec + 1e-2,
                    "T = {t_final}: t2 ≈ {t2} gives {v} > {}",
                    p.final_speed_rad_per_sec
                );
                if (t2 - p.soft_duration_secs).abs() < 2.0 * hi / n as f64 {
                    found = true;
                }
            }
            prev = cur;
        }
        assert!(found, "T = {t_final}: brute force misses the plan's root");
    }
}

#[test]
fn several_roots_keep_the_fastest() {
    let prm = fig6(4.0);
    let p = plan(&prm).expect("valid Fig. 6 parameters");
    assert!((p.soft_duration_secs - 0.2343).abs() < 1e-4, "{p:?}");
    assert!((p.final_speed_rad_per_sec - 20.185).abs() < 1e-3);
    // The other roots exist and are slower.
    for &(t2, v) in &[(1.3791, -34.123), (3.0971, 16.577)] {
        let f = |t: f64| corrected_eq12_residual(&prm, t).expect("valid Fig. 6 parameters");
        assert!(f(t2 - 1e-3) * f(t2 + 1e-3) < 0.0);
        assert!((eq13_final_speed(&prm, t2).expect("valid Fig. 6 parameters") - v).abs() < 1e-2);
    }
}

#[test]
fn continuous_at_the_transition_time() {
    let t_t = PI / 2.5;
    let below = plan(&fig6(t_t * (1.0 - 1e-9))).expect("valid Fig. 6 parameters");
    let above = plan(&fig6(t_t * (1.0 + 1e-9))).expect("valid Fig. 6 parameters");
    assert_eq!(below.structure, VsaKickStructure::SeaStiff);
    assert_eq!(above.structure, VsaKickStructure::S2S12);
    assert!((below.final_speed_rad_per_sec - above.final_speed_rad_per_sec).abs() < 1e-6);
    assert!((below.theta_switch_secs - above.theta_switch_secs).abs() < 1e-6);
}

#[test]
fn beats_the_stiff_sea_after_transition() {
    // The constant-k_max SEA with one switch (Table I (P) formula is for ωT ≤ π; here the
    // best of all single-switch zeros by brute force).
    let w = 2.5;
    for i in 1..=36 {
        let t_final = PI / 2.5 + 0.1 * i as f64;
        let p = plan(&fig6(t_final)).expect("valid Fig. 6 parameters");
        let mut best_sea = f64::NEG_INFINITY;
        let n = 20_000;
        let q = |t1: f64| 1.0 - 2.0 * libm::cos(w * (t_final - t1)) + libm::cos(w * t_final);
        let v = |t1: f64| PI * w * (2.0 * libm::sin(w * (t_final - t1)) - libm::sin(w * t_final));
        for j in 0..n {
            let (a, b) = (
                t_final * j as f64 / n as f64,
                t_final * (j + 1) as f64 / n as f64,
            );
            if q(a) * q(b) <= 0.0 {
                best_sea = best_sea.max(v(a).max(v(b)));
            }
        }
        assert!(
            p.final_speed_rad_per_sec >= best_sea - 1e-2,
            "T = {t_final}: VSA {} < SEA {best_sea}",
            p.final_speed_rad_per_sec
        );
    }
}

#[test]
fn hammer_time_gives_hammer_speed() {
    let h = HammerSetup {
        inertia_kg_m2: 1.0,
        amplitude_rad: PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: 6.25,
    }
    .predict()
    .expect("valid Fig. 6 parameters");
    let p = plan(&fig6(h.hit_at_secs)).expect("valid Fig. 6 parameters");
    assert!((p.soft_duration_secs - 0.5 * PI).abs() < 1e-9, "{p:?}");
    assert!((p.stiffen_secs - h.throw_at_secs).abs() < 1e-9);
    assert!((p.final_speed_rad_per_sec - h.hit_speed_rad_per_sec).abs() < 1e-9);
    assert!((p.final_speed_rad_per_sec - 34.459).abs() < 1e-3);
    // …and it is the best over T (scan).
    for i in 0..400 {
        let t = 1.3 + 0.01 * i as f64;
        let v = plan(&fig6(t))
            .expect("valid Fig. 6 parameters")
            .final_speed_rad_per_sec;
        assert!(v <= h.hit_speed_rad_per_sec + 1e-9, "T = {t}: {v}");
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let field = |prm: VsaKickParams| match plan(&prm) {
        Err(KickError::Config(e)) => e.field,
        other => panic!("{other:?}"),
    };
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            field(VsaKickParams {
                terminal_time_secs: bad,
                ..fig6(2.0)
            }),
            "terminal_time_secs"
        );
        assert_eq!(
            field(VsaKickParams {
                inertia_kg_m2: bad,
                ..fig6(2.0)
            }),
            "inertia_kg_m2"
        );
        assert_eq!(
            field(VsaKickParams {
                theta_max_rad: bad,
                ..fig6(2.0)
            }),
            "theta_max_rad"
        );
        assert_eq!(
            field(VsaKickParams {
                k_min_nm_per_rad: bad,
                ..fig6(2.0)
            }),
            "k_min_nm_per_rad"
        );
    }
    for k_min in [6.25, 7.0] {
        let e = plan(&VsaKickParams {
            k_min_nm_per_rad: k_min,
            ..fig6(2.0)
        });
        assert_eq!(
            e,
            Err(KickError::Config(ConfigError::new(
                "k_min_nm_per_rad",
                k_min,
                Allowed::AtMost {
                    max: 6.25,
                    reason: "must be < k_max_nm_per_rad"
                }
            )))
        );
    }
    assert!(corrected_eq12_residual(&fig6(-1.0), 0.5).is_err());
    assert!(printed_eq12_residual(&fig6(-1.0), 0.5).is_err());
    assert!(eq13_final_speed(&fig6(0.0), 0.5).is_err());
}

#[test]
fn never_nan_over_wide_inputs() {
    for &m in &[1e-6, 1.0, 1e6] {
        for &(kmin, kmax) in &[(1e-3, 1e3), (1.0, 1.0001), (0.5, 50.0)] {
            for &t in &[1e-6, 0.1, 1.0, 10.0, 1e4] {
                let prm = VsaKickParams {
                    inertia_kg_m2: m,
                    theta_max_rad: 1.0,
                    k_min_nm_per_rad: kmin,
                    k_max_nm_per_rad: kmax,
                    terminal_time_secs: t,
                };
                match plan(&prm) {
                    Ok(p) => {
                        assert!(p.final_speed_rad_per_sec.is_finite(), "{prm:?}");
                        assert!(p.theta_switch_secs.is_finite());
                        let s = p.state_at(t);
                        assert!(
                            s.position_rad.abs() < 1e-6 * (1.0 + s.velocity_rad_per_sec.abs() * t),
                            "{prm:?} {s:?}"
                        );
                    }
                    Err(KickError::NoSoftPhase { .. }) => {}
                    Err(e) => panic!("{prm:?}: {e}"),
                }
            }
        }
    }
}

#[test]
fn eq11_switch_time_is_best_over_free_s2_times_up_to_three_seconds() {
    // Within {S₂; S₁,₂} with S₂ free too: no (t_S₂, t₂) beats the plan for these T.
    for &t_final in &[1.5, 2.0, 2.5, 3.0] {
        let prm = fig6(t_final);
        let p = plan(&prm).expect("valid Fig. 6 parameters");
        for i in 0..150 {
            let t_s2 = t_final * i as f64 / 150.0;
            if let Some((t2, v)) = best_soft_length(&prm, t_s2, 1000) {
                assert!(
                    v <= p.final_speed_rad_per_sec + 1e-6,
                    "T = {t_final}: S₂ at {t_s2}, t₂ = {t2} gives {v} > {}",
                    p.final_speed_rad_per_sec
                );
            }
        }
    }
}

#[test]
fn near_four_seconds_softening_at_once_beats_theorem_1() {
    // A finding, not a claim of the paper: at T = 3.9 s the Theorem 1 structure (S₂ at
    // eq. (11)) gives 19.435 rad/s, while S₂ at t = 0⁺ (k_min from the start, against
    // Proposition 2's u₂*(0) = k_max) then S₁,₂ at 3.4245 s gives 21.901 rad/s, checked by
    // RK4. The necessary conditions admit the plan; they do not make it the global optimum
    // under the one-position-switch hypothesis for every T.
    let prm = fig6(3.9);
    let p = plan(&prm).expect("valid Fig. 6 parameters");
    assert!((p.final_speed_rad_per_sec - 19.435).abs() < 1e-3, "{p:?}");
    let (t2, v) = best_soft_length(&prm, 0.0, 4000).expect("a root");
    assert!(
        (v - 21.9006).abs() < 1e-3 && (t2 - 3.42450).abs() < 1e-4,
        "{t2} {v}"
    );
    let other = VsaKickPlan {
        soften_secs: 0.0,
        stiffen_secs: t2,
        theta_switch_secs: t2,
        soft_duration_secs: t2,
        final_speed_rad_per_sec: v,
        ..p
    };
    let (q, qd) = simulate(&other, 1e-4);
    assert!(q.abs() < 1e-9 && (qd - v).abs() < 1e-6 * v, "{q} {qd}");
    assert!(qd > p.final_speed_rad_per_sec + 1.5);
}

proptest::proptest! {
    #[test]
    fn plan_hits_the_target_for_random_joints(
        m in 0.1f64..10.0,
        theta in 0.1f64..3.0,
        k_min in 0.1f64..5.0,
        ratio in 1.1f64..20.0,
        t_final in 0.05f64..10.0,
    ) {
        let prm = VsaKickParams {
            inertia_kg_m2: m,
            theta_max_rad: theta,
            k_min_nm_per_rad: k_min,
            k_max_nm_per_rad: k_min * ratio,
            terminal_time_secs: t_final,
        };
        match plan(&prm) {
            Ok(p) => {
                let s = p.state_at(t_final);
                let v = p.final_speed_rad_per_sec;
                proptest::prop_assert!(s.position_rad.abs() <= 1e-9 * (1.0 + v.abs()), "{p:?} {s:?}");
                proptest::prop_assert!((s.velocity_rad_per_sec - v).abs() <= 1e-9 * (1.0 + v.abs()));
                proptest::prop_assert!(p.soften_secs <= p.stiffen_secs && p.stiffen_secs <= t_final);
                proptest::prop_assert_eq!(p.theta_switch_secs, p.stiffen_secs);
            }
            Err(KickError::NoSoftPhase { .. }) => {}
            Err(e) => proptest::prop_assert!(false, "{e}"),
        }
    }
}

#[test]
fn no_root_is_a_typed_error() {
    // ρ = 1.1 (k_min = 4, k_max = 4.84, m = 1): at T = 2.9 s the corrected eq. (12) stays
    // positive (min ≈ 1.6) on the whole Proposition 5 range, so {S₂; S₁,₂} cannot reach q(T) = 0.
    let prm = VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: 1.0,
        k_min_nm_per_rad: 4.0,
        k_max_nm_per_rad: 4.84,
        terminal_time_secs: 2.9,
    };
    assert_eq!(
        plan(&prm),
        Err(KickError::NoSoftPhase {
            terminal_time_secs: 2.9
        })
    );
    for i in 0..=1000 {
        let t2 = (2.9 - 0.5 * PI / 2.2).min(PI / 2.0) * i as f64 / 1000.0;
        assert!(corrected_eq12_residual(&prm, t2).expect("valid") > 1.0);
    }
}

#[test]
fn eq12_slope_is_the_derivative_of_the_residual() {
    // residual_and_slope's f' = −sin b ((ρω_M − ω_m) sin a + 2ω_M) against central differences
    // of the residual, on joints off Fig. 6 too.
    for &(m, k_min, k_max, t_final) in &[
        (1.0, 1.0, 6.25, 2.0),
        (0.4, 0.7, 9.0, 3.7),
        (2.0, 0.3, 30.0, 9.0),
    ] {
        let prm = VsaKickParams {
            inertia_kg_m2: m,
            theta_max_rad: 1.0,
            k_min_nm_per_rad: k_min,
            k_max_nm_per_rad: k_max,
            terminal_time_secs: t_final,
        };
        let (w_max, w_min) = frequencies(&prm).expect("valid");
        let s0 = t_final - 0.5 * PI / w_max;
        let hi = s0.min(PI / w_min);
        let h = 1e-6;
        for i in 1..200 {
            let t = hi * i as f64 / 200.0;
            let (f, df) = residual_and_slope(w_max, w_min, w_max / w_min, s0, t);
            assert_eq!(f, residual(w_max, w_min, t_final, t));
            let fd = (residual(w_max, w_min, t_final, t + h)
                - residual(w_max, w_min, t_final, t - h))
                / (2.0 * h);
            assert!(
                (df - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{prm:?} t = {t}: {df} vs {fd}"
            );
        }
    }
}

/// The fastest root of the corrected eq. (12) by brute force: `n` grid intervals over
/// `[0, min(T − t_S₂, π/ω_m)]`, every sign change bisected to the resolution of `f64`, the
/// largest eq. (13) kept; also the number of roots seen.
fn brute_force_root(prm: &VsaKickParams, n: u32) -> (Option<(f64, f64)>, u32) {
    let (w_max, w_min) = frequencies(prm).expect("valid");
    let t_final = prm.terminal_time_secs;
    let hi = (t_final - 0.5 * PI / w_max).min(PI / w_min);
    let f = |t: f64| residual(w_max, w_min, t_final, t);
    let mut best: Option<(f64, f64)> = None;
    let mut roots = 0;
    let mut consider = |t: f64| {
        roots += 1;
        let v = speed_factor(w_max, w_min, t_final, t);
        if best.is_none_or(|(_, bv)| v > bv) {
            best = Some((t, v));
        }
    };
    let (mut a, mut fa) = (0.0, f(0.0));
    if fa == 0.0 {
        consider(0.0);
    }
    for i in 1..=n {
        let b = if i == n {
            hi
        } else {
            hi * f64::from(i) / f64::from(n)
        };
        let fb = f(b);
        if fb == 0.0 {
            consider(b);
        } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
            let (mut lo, mut up, mut f_lo) = (a, b, fa);
            loop {
                let c = 0.5 * (lo + up);
                if c <= lo || c >= up {
                    break;
                }
                let fc = f(c);
                if fc == 0.0 {
                    (lo, up) = (c, c);
                    break;
                }
                if (fc < 0.0) == (f_lo < 0.0) {
                    (lo, f_lo) = (c, fc);
                } else {
                    up = c;
                }
            }
            consider(if f(lo).abs() <= f(up).abs() { lo } else { up });
        }
        (a, fa) = (b, fb);
    }
    (best, roots)
}

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn piecewise_search_matches_dense_brute_force() {
    // Random-ish joints: m ∈ [0.1, 10], k_min ∈ [0.1, 10], k_max/k_min ∈ [1.01, 100]
    // (log-uniform), θ_max ∈ [0.1, 3], T ∈ (T_t, 10]; plus the Fig. 6 joint and the ratio ends.
    let mut rng = Lcg(0x9E37_79B9_7F4A_7C15);
    let mut cases = std::vec::Vec::new();
    for _ in 0..1500 {
        let m = 0.1 * libm::pow(100.0, rng.next());
        let k_min = 0.1 * libm::pow(100.0, rng.next());
        let ratio = 1.01 * libm::pow(100.0 / 1.01, rng.next());
        let k_max = k_min * ratio;
        let t_t = PI * libm::sqrt(m / k_max);
        if t_t >= 10.0 {
            continue;
        }
        let t_final = 10.0 - (10.0 - t_t) * rng.next();
        cases.push(VsaKickParams {
            inertia_kg_m2: m,
            theta_max_rad: 0.1 + 2.9 * rng.next(),
            k_min_nm_per_rad: k_min,
            k_max_nm_per_rad: k_max,
            terminal_time_secs: t_final,
        });
    }
    for &ratio in &[1.01, 1.1, 2.0, 6.25, 20.0, 100.0] {
        for i in 1..=40 {
            let t_t = PI / libm::sqrt(ratio);
            cases.push(VsaKickParams {
                k_max_nm_per_rad: ratio,
                ..fig6(t_t + (10.0 - t_t) * i as f64 / 40.0)
            });
        }
    }
    let (mut several, mut none) = (0, 0);
    for prm in &cases {
        let (brute, roots) = brute_force_root(prm, 20_000);
        if roots >= 3 {
            several += 1;
        }
        match (plan(prm), brute) {
            (Ok(p), Some((t2, v))) => {
                assert!(
                    (p.soft_duration_secs - t2).abs() <= 1e-12,
                    "{prm:?}: t₂ = {} vs brute force {t2} ({roots} roots)",
                    p.soft_duration_secs
                );
                let v = prm.theta_max_rad * v;
                assert!(
                    (p.final_speed_rad_per_sec - v).abs() <= 1e-12 * v.abs().max(1.0),
                    "{prm:?}: q̇(T) = {} vs brute force {v}",
                    p.final_speed_rad_per_sec
                );
            }
            (Err(KickError::NoSoftPhase { .. }), None) => none += 1,
            (got, brute) => panic!("{prm:?}: plan {got:?}, brute force {brute:?}"),
        }
    }
    // The range exercises the choice among several roots, and the no-root case.
    assert!(several > 300, "{several} cases with ≥ 3 roots");
    assert!(none > 0, "no case without a root");
    extern crate std;
    std::println!(
        "{} cases, {several} with >= 3 roots, {none} without",
        cases.len()
    );
}
