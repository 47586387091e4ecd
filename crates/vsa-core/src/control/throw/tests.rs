extern crate std;

use super::*;

fn arm() -> BallisticRelease<2> {
    // The throwing arm: link 1 0.10 m, link 2 0.15 m, shoulder 1.0 m above the floor.
    BallisticRelease::new([0.10, 0.15], 1.0, 9.81).unwrap()
}

/// The landing point by integrating the flight (semi-implicit Euler at 1 µs, then the crossing
/// interpolated): independent of the closed form.
fn flown(w: [f64; 4], g: f64) -> f64 {
    let [mut x, mut y, vx, mut vy] = w;
    let h = 1e-6;
    loop {
        let (px, py) = (x, y);
        vy -= g * h;
        x += vx * h;
        y += vy * h;
        if y <= 0.0 {
            let a = py / (py - y);
            return px + a * (x - px);
        }
    }
}

#[test]
fn the_distance_is_the_ballistic_flight_from_the_tip() {
    let r = arm();
    for (q, qd) in [
        ([-1.2, 0.4], [6.0, 9.0]),
        ([0.3, 0.5], [-2.0, 12.0]),
        ([-core::f64::consts::FRAC_PI_2, 0.0], [0.0, 0.0]),
        ([2.0, -0.7], [3.0, -4.0]),
    ] {
        let d = r.distance(&q, &qd);
        let f = flown(r.tip(&q, &qd), 9.81);
        assert!((d - f).abs() < 2e-5, "{q:?} {qd:?}: {d} vs {f}");
    }
    // Hanging at rest: the ball drops below the shoulder (x = 0 for a vertical arm).
    assert!(
        r.distance(&[-core::f64::consts::FRAC_PI_2, 0.0], &[0.0; 2])
            .abs()
            < 1e-12
    );
    // A tip released horizontally at height y with speed v lands at x + v √(2y/g).
    let one = BallisticRelease::new([0.5], 1.0, 9.81).unwrap();
    let d = one.distance(&[core::f64::consts::FRAC_PI_2], &[-4.0]);
    let expected = 2.0 * (2.0 * 1.5 / 9.81_f64).sqrt();
    assert!((d - expected).abs() < 1e-12, "{d} vs {expected}");
}

#[test]
fn the_gradient_and_hessian_are_the_distances_derivatives() {
    let r = arm();
    let mut worst_g = 0.0_f64;
    let mut worst_h = 0.0_f64;
    for (q, qd) in [
        ([-1.2, 0.4], [6.0, 9.0]),
        ([0.3, 0.5], [-2.0, 12.0]),
        ([2.0, -0.7], [3.0, -4.0]),
        ([0.9, 1.1], [10.0, 15.0]),
    ] {
        let (d, g, h) = r.distance_derivatives::<4>(&q, &qd);
        assert!((d - r.distance(&q, &qd)).abs() < 1e-15);
        let z0 = [q[0], q[1], qd[0], qd[1]];
        let at = |z: [f64; 4]| r.distance(&[z[0], z[1]], &[z[2], z[3]]);
        let grad_at = |z: [f64; 4]| r.distance_derivatives::<4>(&[z[0], z[1]], &[z[2], z[3]]).1;
        for a in 0..4 {
            let e = 1e-6;
            let (mut zp, mut zm) = (z0, z0);
            zp[a] += e;
            zm[a] -= e;
            let fd = (at(zp) - at(zm)) / (2.0 * e);
            worst_g = worst_g.max((fd - g[a]).abs() / g.norm());
            let (gp, gm) = (grad_at(zp), grad_at(zm));
            for b in 0..4 {
                let fd = (gp[b] - gm[b]) / (2.0 * e);
                worst_h = worst_h.max((fd - h[(a, b)]).abs() / h.norm());
                assert!((h[(a, b)] - h[(b, a)]).abs() < 1e-12, "symmetric");
            }
        }
    }
    std::println!("throw: gradient vs FD {worst_g:.2e}, Hessian vs FD {worst_h:.2e} (relative)");
    assert!(worst_g < 1e-8, "{worst_g}");
    assert!(worst_h < 1e-7, "{worst_h}");
}

#[test]
fn the_cost_is_minus_the_distance_plus_the_regularization() {
    let c = ThrowCost::new(arm(), 1e-6, 1e-3).unwrap();
    // An iLQR state of the servo arm: (q, q̇) first, then the actuator states.
    let mut x = SVector::<f64, 12>::zeros();
    x[0] = -1.2;
    x[1] = 0.4;
    x[2] = 6.0;
    x[3] = 9.0;
    x[7] = 5.0; // an actuator state: not in the cost
    let u = SVector::<f64, 4>::new(1.0, -2.0, 0.5, 0.0);
    let t = Cost::<12, 4>::terminal(&c, &x);
    assert!((t + c.release.distance(&[-1.2, 0.4], &[6.0, 9.0])).abs() < 1e-15);
    let (g, h) = Cost::<12, 4>::terminal_derivatives(&c, &x);
    let (_, dg, dh) = c
        .release
        .distance_derivatives::<4>(&[-1.2, 0.4], &[6.0, 9.0]);
    for a in 0..12 {
        let want = if a < 4 { -dg[a] } else { 0.0 };
        assert_eq!(g[a], want);
        for b in 0..12 {
            let want = if a < 4 && b < 4 { -dh[(a, b)] } else { 0.0 };
            assert_eq!(h[(a, b)], want);
        }
    }
    let l = Cost::<12, 4>::running(&c, 0, &x, &u);
    assert!((l - 0.5 * 1e-6 * 1e-3 * 5.25).abs() < 1e-20);
    let rd = Cost::<12, 4>::running_derivatives(&c, 0, &x, &u);
    assert_eq!(rd.l_u, u * 1e-9);
    assert_eq!(rd.l_uu, SMatrix::<f64, 4, 4>::identity() * 1e-9);
}

#[test]
fn bad_input_is_refused_and_a_tip_below_the_floor_is_not_a_distance() {
    assert_eq!(
        BallisticRelease::new([0.1, -0.1], 1.0, 9.81)
            .unwrap_err()
            .field,
        "length_m"
    );
    assert_eq!(
        BallisticRelease::new([0.0, 0.0], 1.0, 9.81)
            .unwrap_err()
            .field,
        "length_m"
    );
    assert_eq!(
        BallisticRelease::new([0.1], 1.0, 0.0).unwrap_err().field,
        "gravity_m_per_s2"
    );
    assert_eq!(
        BallisticRelease::new([0.1], f64::NAN, 9.81)
            .unwrap_err()
            .field,
        "shoulder_height_m"
    );
    assert_eq!(
        ThrowCost::new(arm(), -1.0, 1e-3).unwrap_err().field,
        "epsilon"
    );
    assert_eq!(
        ThrowCost::new(arm(), 1e-6, 0.0).unwrap_err().field,
        "dt_secs"
    );
    // Shoulder 0.05 m above the floor, arm pointing down: the tip is under the floor.
    let low = BallisticRelease::new([0.10, 0.15], 0.05, 9.81).unwrap();
    let down = [-core::f64::consts::FRAC_PI_2, 0.0];
    assert!(low.distance(&down, &[0.0; 2]).is_nan());
    let (d, g, h) = low.distance_derivatives::<4>(&down, &[0.0; 2]);
    assert!(d.is_nan() && g[0].is_nan() && h[(0, 0)].is_nan());
}
