extern crate std;

use super::*;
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

#[test]
fn one_second() {
    checked(1.0);
}

#[test]
fn two_seconds() {
    checked(2.0);
}

#[test]
fn t_2_74() {
    checked(2.74);
}

#[test]
fn t_3_9() {
    checked(3.9);
}

#[test]
fn five_seconds() {
    checked(5.0);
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
