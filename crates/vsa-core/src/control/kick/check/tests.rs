extern crate std;

use super::*;
use crate::control::kick::KickError;
use crate::integrate::{Dynamics, rk4_step};
use nalgebra::Vector2;
use std::println;

/// Fig. 6: m = 1, θ_max = π, ω_max = 2.5 rad/s (k_max = 6.25), ω_min = 1 rad/s (k_min = 1).
fn fig6(t_final: f64) -> VsaKickParams {
    VsaKickParams {
        inertia_kg_m2: 1.0,
        theta_max_rad: core::f64::consts::PI,
        k_min_nm_per_rad: 1.0,
        k_max_nm_per_rad: 6.25,
        terminal_time_secs: t_final,
    }
}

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

/// RK4 of a policy from its public fields only, steps of at most `h` split at the switches.
fn simulate(prm: &VsaKickParams, p: &Policy, h: f64) -> (f64, f64) {
    let sys = Link {
        m: prm.inertia_kg_m2,
    };
    let t_final = prm.terminal_time_secs;
    let th = &p.theta_switches_secs[..p.theta_switch_count];
    let ks = &p.k_switches_secs[..p.k_switch_count];
    let mut cuts: std::vec::Vec<f64> = th.iter().chain(ks.iter()).copied().collect();
    cuts.push(t_final);
    cuts.sort_by(|a, b| a.total_cmp(b));
    let other_k = |k: f64| {
        if k == prm.k_max_nm_per_rad {
            prm.k_min_nm_per_rad
        } else {
            prm.k_max_nm_per_rad
        }
    };
    let mut x = Vector2::zeros();
    let mut t0 = 0.0;
    for &c in &cuts {
        if c <= t0 {
            continue;
        }
        let mut theta = p.theta_start_rad;
        for &s in th {
            if s <= t0 {
                theta = -theta;
            }
        }
        let mut k = p.k_start_nm_per_rad;
        for &s in ks {
            if s <= t0 {
                k = other_k(k);
            }
        }
        let n = ((c - t0) / h).ceil().max(1.0) as usize;
        let dt = (c - t0) / n as f64;
        for i in 0..n {
            x = rk4_step(&sys, t0 + dt * i as f64, &x, dt, &[(theta, k); 3]);
        }
        t0 = c;
    }
    (x[0], x[1])
}

fn structure(p: &Policy) -> std::string::String {
    std::format!(
        "θ0 = {:+.3}, θ sw {:?}; k0 = {}, k sw {:?}",
        p.theta_start_rad,
        &p.theta_switches_secs[..p.theta_switch_count],
        p.k_start_nm_per_rad,
        &p.k_switches_secs[..p.k_switch_count]
    )
}

/// Checks (i) RK4 agreement, (ii) relaxed ≥ theorem, b ≥ a; returns the check.
fn checked(t_final: f64) -> KickCheck {
    let prm = fig6(t_final);
    let c = check(&prm).expect("Fig. 6 is valid");
    for p in [&c.relaxed_a, &c.relaxed_b] {
        let (q, v) = simulate(&prm, p, 1e-3);
        assert!(q.abs() <= 1e-6, "T = {t_final}: q(T) = {q} for {p:?}");
        assert!(
            (v - p.final_speed_rad_per_sec).abs() <= 1e-6,
            "T = {t_final}: RK4 {v} vs {p:?}"
        );
        assert!(p.final_position_rad.abs() <= 1e-9, "{p:?}");
        assert!(
            p.final_speed_rad_per_sec >= c.theorem_speed_rad_per_sec - 1e-9,
            "T = {t_final}: {p:?} below Theorem 1's {}",
            c.theorem_speed_rad_per_sec
        );
    }
    assert!(c.relaxed_a.theta_switch_count == 1, "{:?}", c.relaxed_a);
    assert!(
        c.relaxed_b.final_speed_rad_per_sec >= c.relaxed_a.final_speed_rad_per_sec - 1e-9,
        "{c:?}"
    );
    println!(
        "T = {t_final}: theorem {:.6}, (a) {:.6} [{}], (b) {:.6} [{}]",
        c.theorem_speed_rad_per_sec,
        c.relaxed_a.final_speed_rad_per_sec,
        structure(&c.relaxed_a),
        c.relaxed_b.final_speed_rad_per_sec,
        structure(&c.relaxed_b)
    );
    c
}

#[test]
#[ignore = "table over T ∈ [0.5, 5] s; run with --release --ignored --nocapture"]
fn table() {
    for i in 0..=18 {
        checked(0.5 + 0.25 * f64::from(i));
    }
}

/// `|x − pinned| ≤ 1e-5 · max(1, |pinned|)`.
fn pinned(x: f64, pin: f64) -> bool {
    (x - pin).abs() <= 1e-5 * pin.abs().max(1.0)
}

#[test]
fn theorem_1_is_optimal_at_one_and_two_seconds() {
    // T ≤ T_t = 1.2566 s ({S₁}, the stiff SEA) and T = 2 s ({S₂; S₁,₂}): neither relaxation
    // finds anything faster (within 1e-6), and (a)'s policy is the theorem's own.
    for (t, v) in [(1.0, 10.929737), (2.0, 28.916630)] {
        let c = checked(t);
        assert!(pinned(c.theorem_speed_rad_per_sec, v), "{c:?}");
        for p in [&c.relaxed_a, &c.relaxed_b] {
            assert!(
                (p.final_speed_rad_per_sec - c.theorem_speed_rad_per_sec).abs() <= 1e-6,
                "T = {t}: {p:?}"
            );
        }
    }
    let c = checked(2.0);
    let plan = vsa::plan(&fig6(2.0)).expect("valid");
    let a = &c.relaxed_a;
    assert_eq!((a.theta_switch_count, a.k_switch_count), (1, 2), "{a:?}");
    assert!(
        (a.k_switches_secs[0] - plan.soften_secs).abs() < 1e-6,
        "{a:?}"
    );
    assert!(
        (a.theta_switches_secs[0] - plan.theta_switch_secs).abs() < 1e-6,
        "{a:?}"
    );
}

#[test]
fn at_2_74_one_reversal_barely_beats_theorem_1_and_a_wind_up_beats_it_widely() {
    // Just past the hammer time T_h = 2.7379 s (where Theorem 1's speed peaks at the hammer
    // speed 34.459): (a) softens at t = 0 for 1.26 ms (+2.6e-5 rad/s); (b) first swings the
    // link the other way (θ = +θ_max until 0.586 s) and gains 8.1 rad/s.
    let c = checked(2.74);
    assert!(pinned(c.theorem_speed_rad_per_sec, 34.459151), "{c:?}");
    assert!(
        pinned(c.relaxed_a.final_speed_rad_per_sec, 34.459177),
        "{c:?}"
    );
    assert!(c.relaxed_a.final_speed_rad_per_sec - c.theorem_speed_rad_per_sec > 2e-5);
    assert!(
        pinned(c.relaxed_b.final_speed_rad_per_sec, 42.576147),
        "{c:?}"
    );
    let b = &c.relaxed_b;
    assert_eq!((b.theta_switch_count, b.k_switch_count), (2, 2), "{b:?}");
    assert!(
        b.theta_start_rad > 0.0 && b.k_start_nm_per_rad == 6.25,
        "{b:?}"
    );
}

#[test]
fn at_3_9_and_5_seconds_stiffness_pumping_wins() {
    // Theorem 1: 19.435 (3.9 s), 33.775 (5 s). With k free the stiffness pumps energy
    // (stiffen at the deflection's extremes, soften at its zeros) well past the hammer speed.
    let c = checked(3.9);
    assert!(pinned(c.theorem_speed_rad_per_sec, 19.434661), "{c:?}");
    assert!(
        pinned(c.relaxed_a.final_speed_rad_per_sec, 65.565339),
        "{c:?}"
    );
    assert!(
        pinned(c.relaxed_b.final_speed_rad_per_sec, 84.453458),
        "{c:?}"
    );
    // The vsa module's finding (21.901 rad/s by softening at 0⁺) is beaten too.
    assert!(c.relaxed_a.final_speed_rad_per_sec > 21.901);
    let c = checked(5.0);
    assert!(pinned(c.theorem_speed_rad_per_sec, 33.775310), "{c:?}");
    // (a) at 5 s is the one value a 4× larger seed set improves (96.650282): a lower bound.
    let a = c.relaxed_a.final_speed_rad_per_sec;
    assert!((96.640271 - 1e-5..96.651).contains(&a), "{c:?}");
    assert!(
        pinned(c.relaxed_b.final_speed_rad_per_sec, 147.288640),
        "{c:?}"
    );
    // Every k switch is used: the search's switch budget, not the problem, bounds these.
    assert_eq!(c.relaxed_a.k_switch_count, MAX_K_SWITCHES);
    assert_eq!(c.relaxed_b.k_switch_count, MAX_K_SWITCHES);
}

#[test]
fn free_speed_never_drops_with_t() {
    // Waiting costs nothing in (b) (the optimum is non-decreasing in T), so a speed that
    // dropped with T would be a search failure. Theorem 1 drops: 34.459 → 33.692 → 27.986.
    let mut last = 0.0;
    for t in [2.5, 2.75, 3.0, 3.5] {
        let v = search(&fig6(t), Relaxation::Free)
            .expect("valid")
            .final_speed_rad_per_sec;
        assert!(v >= last - 1e-9, "T = {t}: {v} < {last}");
        last = v;
    }
    assert!(last > 70.0, "{last}");
}

#[test]
fn bad_parameters_are_config_errors() {
    let bad = VsaKickParams {
        k_min_nm_per_rad: 7.0,
        ..fig6(2.0)
    };
    assert!(matches!(check(&bad), Err(KickError::Config(_))));
    let bad = VsaKickParams {
        terminal_time_secs: -1.0,
        ..fig6(2.0)
    };
    assert!(matches!(
        search(&bad, Relaxation::Free),
        Err(KickError::Config(_))
    ));
}

#[test]
fn normalize_merges_cancels_and_flips() {
    let (start, out, n) = normalize::<4>(&[0.0, 0.5, 0.5, 1.0, 2.0], true, 2.0, 0.0);
    assert!(!start);
    assert_eq!((n, out[0]), (1, 1.0));
    let (start, out, n) = normalize::<4>(&[1e-9, 0.5, 0.5 + 1e-8, 1.0], true, 2.0, 1e-6);
    assert!(!start);
    assert_eq!((n, out[0]), (1, 1.0));
}

#[test]
#[ignore = "where the relaxations first beat Theorem 1; run with --release --ignored --nocapture"]
fn threshold_scan() {
    for i in 0..=25 {
        let t = 2.25 + 0.02 * f64::from(i);
        let c = check(&fig6(t)).expect("valid");
        println!(
            "T = {t:.2}: theorem {:.9}, (a) − theorem {:.3e}, (b) − theorem {:.3e}",
            c.theorem_speed_rad_per_sec,
            c.relaxed_a.final_speed_rad_per_sec - c.theorem_speed_rad_per_sec,
            c.relaxed_b.final_speed_rad_per_sec - c.theorem_speed_rad_per_sec
        );
    }
}

#[test]
#[ignore = "bisects the T where each relaxation first beats Theorem 1 (gain > 1e-7 rad/s)"]
fn threshold_bisection() {
    let w_max: f64 = 2.5;
    let rho: f64 = 2.5;
    let t_hammer = core::f64::consts::PI / (2.0 * w_max)
        + core::f64::consts::PI / 2.0
        + libm::acos(1.0 / (2.0 + rho)) / w_max;
    println!("hammer time T_h = {t_hammer:.9}");
    for (relax, lo0, hi0) in [
        (Relaxation::Free, 2.43, 2.45),
        (Relaxation::OneReversal, 2.73, 2.745),
    ] {
        let gain = |t: f64| {
            let prm = fig6(t);
            search(&prm, relax).expect("valid").final_speed_rad_per_sec
                - vsa::plan(&prm).expect("valid").final_speed_rad_per_sec
        };
        let (mut lo, mut hi) = (lo0, hi0);
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if gain(mid) > 1e-7 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let p = search(&fig6(hi), relax).expect("valid");
        println!(
            "{relax:?}: threshold in [{lo:.6}, {hi:.6}]; at hi: {}",
            structure(&p)
        );
    }
}

/// The Maximum Principle on a policy (Table II: `H = λ₁ q̇ + λ₂ (k/m)(θ − q)`,
/// `λ̇₁ = λ₂ k/m`, `λ̇₂ = −λ₁`, `λ(T) = (ν, 1)`): with `ν` fixed by `λ₂ = 0` at the last `θ`
/// switch, counts the grid instants (farther than 2 ms from every switch) where `θ` is not
/// `θ_max sign λ₂`, and those where `k` is not `k_max` exactly when `λ₂(θ − q) > 0`. Returns
/// (θ violations, k violations, instants checked). (`λ₂ = 0` at an interior `θ` switch is
/// also the first-order condition on that switch's time, so it holds in relaxation (a) too.)
fn pmp_violations(prm: &VsaKickParams, p: &Policy) -> (usize, usize, usize) {
    let n = 20_000usize;
    let t_final = prm.terminal_time_secs;
    let h = t_final / n as f64;
    let th = &p.theta_switches_secs[..p.theta_switch_count];
    let ks = &p.k_switches_secs[..p.k_switch_count];
    let theta_at = |t: f64| {
        th.iter()
            .filter(|&&s| s <= t)
            .fold(p.theta_start_rad, |a, _| -a)
    };
    let k_at = |t: f64| {
        ks.iter()
            .filter(|&&s| s <= t)
            .fold(p.k_start_nm_per_rad, |a, _| {
                if a == prm.k_max_nm_per_rad {
                    prm.k_min_nm_per_rad
                } else {
                    prm.k_max_nm_per_rad
                }
            })
    };
    // Forward state and backward costate basis on the grid (exact per step at the mid-step k).
    let mut q = std::vec![0.0; n + 1];
    let (mut x, mut v) = (0.0, 0.0);
    for i in 0..n {
        let tm = (i as f64 + 0.5) * h;
        let (th_i, w) = (theta_at(tm), libm::sqrt(k_at(tm) / prm.inertia_kg_m2));
        let (s, c) = (libm::sin(w * h), libm::cos(w * h));
        let x1 = th_i + (x - th_i) * c + v / w * s;
        v = v * c + w * (th_i - x) * s;
        x = x1;
        q[i + 1] = x;
    }
    let back = |y0: f64, dy0: f64| {
        let mut y = std::vec![0.0; n + 1];
        let (mut a, mut da) = (y0, dy0);
        y[n] = a;
        for i in (0..n).rev() {
            let tm = (i as f64 + 0.5) * h;
            let w = libm::sqrt(k_at(tm) / prm.inertia_kg_m2);
            let (s, c) = (libm::sin(w * h), libm::cos(w * h));
            (a, da) = (a * c - da * s / w, a * w * s + da * c);
            y[i] = a;
        }
        y
    };
    let a = back(1.0, 0.0); // ν = 0
    let b = back(0.0, -1.0); // ∂/∂ν (λ̇₂(T) = −ν)
    let last = th[th.len() - 1];
    let il = (last / h).round() as usize;
    let nu = -a[il] / b[il];
    let (mut bad_theta, mut bad_k, mut checked) = (0, 0, 0);
    for i in 1..n {
        let t = i as f64 * h;
        if th.iter().chain(ks.iter()).any(|&s| (s - t).abs() < 2e-3) {
            continue;
        }
        let l2 = a[i] + nu * b[i];
        let theta = theta_at(t);
        let sk = l2 * (theta - q[i]);
        checked += 1;
        if l2.abs() > 1e-6 && (l2 > 0.0) != (theta > 0.0) {
            bad_theta += 1;
        }
        if sk.abs() > 1e-6 && (sk > 0.0) != (k_at(t) == prm.k_max_nm_per_rad) {
            bad_k += 1;
        }
    }
    (bad_theta, bad_k, checked)
}

#[test]
fn found_policies_satisfy_the_maximum_principle() {
    // Necessary conditions: every (b) policy found is a PMP extremal, θ and k bang-bang by
    // the switching functions λ₂ and λ₂(θ − q); (a)'s k obeys its switching function (its θ,
    // held to one reversal, need not: at 3.9 s λ₂ changes sign again).
    for t in [2.0, 2.74, 3.9, 5.0] {
        let prm = fig6(t);
        let c = check(&prm).expect("valid");
        for (name, p) in [("a", &c.relaxed_a), ("b", &c.relaxed_b)] {
            let (bt, bk, n) = pmp_violations(&prm, p);
            println!("T = {t}, ({name}): θ violations {bt}, k violations {bk} of {n}");
            assert!(n > 10_000, "{n}");
            if name == "b" {
                assert_eq!(bt, 0, "T = {t} (b): {p:?}");
            }
            // k breaks its switching function only when the switch budget is spent (a
            // further switch would pay).
            assert!(
                bk == 0 || p.k_switch_count == MAX_K_SWITCHES,
                "T = {t} ({name}): {bk} of {n}: {p:?}"
            );
            // Where the budget binds: (a) at 3.9 s and both at 5 s want a fifth k switch
            // (k_max near the end where λ₂(θ − q) < 0), so those speeds are lower bounds.
            let binding = (t == 3.9 && name == "a") || t == 5.0;
            assert_eq!(bk > 0, binding, "T = {t} ({name}): {bk}");
            // (b) below 3.9 s is a full extremal; (a)'s one reversal is active past 3 s.
            if name == "a" {
                assert_eq!(bt == 0, t < 3.0, "T = {t} (a): {bt}");
            }
        }
    }
}

#[test]
fn a_policy_evaluates_its_inputs_and_state_as_its_switch_lists_say() {
    for t_final in [2.0, 3.9] {
        let prm = fig6(t_final);
        let p = search(&prm, Relaxation::Free).expect("a policy");
        // The closed form at T is the policy's own final state.
        let s = p.state_at(t_final);
        assert!(
            (s.position_rad - p.final_position_rad).abs() < 1e-12,
            "{s:?}"
        );
        assert!(
            (s.velocity_rad_per_sec - p.final_speed_rad_per_sec).abs() < 1e-9,
            "{s:?} vs {p:?}"
        );
        // And agrees at an intermediate time with RK4 driven by `theta_at` / `stiffness_at`
        // (steps split at every switch).
        let t_mid = 0.6 * t_final;
        let sys = Link {
            m: prm.inertia_kg_m2,
        };
        let mut cuts: std::vec::Vec<f64> = p
            .theta_switches()
            .iter()
            .chain(p.k_switches())
            .copied()
            .filter(|&c| c < t_mid)
            .collect();
        cuts.push(t_mid);
        cuts.sort_by(|a, b| a.total_cmp(b));
        let (mut x, mut t0) = (Vector2::zeros(), 0.0);
        for &c in &cuts {
            let u = (p.theta_at(t0), p.stiffness_at(t0));
            let n = ((c - t0) / 1e-4).ceil().max(1.0) as usize;
            let dt = (c - t0) / n as f64;
            for i in 0..n {
                x = rk4_step(&sys, t0 + dt * i as f64, &x, dt, &[u; 3]);
            }
            t0 = c;
        }
        let s = p.state_at(t_mid);
        assert!((s.position_rad - x[0]).abs() < 1e-8, "{s:?} vs {x:?}");
        assert!(
            (s.velocity_rad_per_sec - x[1]).abs() < 1e-8,
            "{s:?} vs {x:?}"
        );
        // θ flips at each θ switch, k at each k switch (the new level from the switch on).
        for &sw in p.theta_switches() {
            assert_eq!(p.theta_at(sw), -p.theta_at(sw - 1e-9));
            assert_eq!(p.theta_at(sw).abs(), prm.theta_max_rad);
        }
        for &sw in p.k_switches() {
            assert_ne!(p.stiffness_at(sw), p.stiffness_at(sw - 1e-9));
        }
        assert_eq!(p.theta_at(0.0), p.theta_start_rad);
        assert_eq!(p.stiffness_at(0.0), p.k_start_nm_per_rad);
        assert_eq!(p.state_at(-1.0).position_rad, 0.0);
    }
}
