extern crate std;
use super::*;
use std::println;
use std::vec::Vec;

const TAU: f64 = core::f64::consts::TAU;

/// The test joint: eq. (62)-(63)'s constants and the motor inertia.
#[derive(Clone, Copy, Debug)]
struct TestJoint {
    inertia_kg_m2: f64,
    damping_nm_s_per_rad: f64,
    gravity_torque_nm: f64,
    motor_inertia_kg_m2: f64,
}

impl TestJoint {
    /// As the closed forms take it.
    fn joint(&self) -> SingleJoint {
        SingleJoint {
            inertia_kg_m2: self.inertia_kg_m2,
            mgl_nm: self.gravity_torque_nm,
            damping_nm_s_per_rad: self.damping_nm_s_per_rad,
        }
    }
}

/// The test task `q_d = B + A sin ωt`.
#[derive(Clone, Copy, Debug)]
struct Task {
    offset_rad: f64,
    amplitude_rad: f64,
    omega_rad_per_sec: f64,
}

impl Task {
    /// As the closed forms take it.
    fn sinusoid(&self) -> Sinusoid {
        Sinusoid {
            offset_rad: self.offset_rad,
            amplitude_rad: self.amplitude_rad,
            omega_rad_per_sec: self.omega_rad_per_sec,
            phase_rad: 0.0,
        }
    }
}

/// One cycle of `q_d = B + A sin ωt` for the joint of eq. (62)-(63): `f = M q̈ + c q̇ + mgL cos q`
/// and its derivatives, sampled at the midpoints of `n` cells.
struct Sampled {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    f: Vec<f64>,
    fd: Vec<f64>,
    fdd: Vec<f64>,
    dt: f64,
}

impl Sampled {
    fn new(j: &TestJoint, t: &Task, n: usize) -> Self {
        let (a, b, w) = (t.amplitude_rad, t.offset_rad, t.omega_rad_per_sec);
        let (m, c, mgl) = (j.inertia_kg_m2, j.damping_nm_s_per_rad, j.gravity_torque_nm);
        let dt = TAU / w / n as f64;
        let mut s = Self {
            q: Vec::new(),
            qd: Vec::new(),
            qdd: Vec::new(),
            f: Vec::new(),
            fd: Vec::new(),
            fdd: Vec::new(),
            dt,
        };
        for i in 0..n {
            let tt = (i as f64 + 0.5) * dt;
            let (sn, cs) = (w * tt).sin_cos();
            let x = b + a * sn;
            let v = a * w * cs;
            let acc = -a * w * w * sn;
            let jerk = -a * w * w * w * cs;
            let snap = a * w.powi(4) * sn;
            s.q.push(x);
            s.qd.push(v);
            s.qdd.push(acc);
            s.f.push(m * acc + c * v + mgl * x.cos());
            s.fd.push(m * jerk + c * acc - mgl * x.sin() * v);
            s.fdd
                .push(m * snap + c * jerk - mgl * (x.cos() * v * v + x.sin() * acc));
        }
        s
    }

    fn cycle(&self) -> CycleSamples<'_> {
        CycleSamples {
            q_rad: &self.q,
            q_dot_rad_per_sec: &self.qd,
            q_ddot_rad_per_sec2: &self.qdd,
            f_nm: &self.f,
            f_dot_nm_per_sec: &self.fd,
            f_ddot_nm_per_sec2: &self.fdd,
            dt_secs: self.dt,
        }
    }

    /// The paper's SEA coefficients by direct quadrature of their definitions (§3.2).
    fn sea(&self, jm: f64) -> SeaCoefficients {
        let mut c = SeaCoefficients::default();
        let dt = self.dt;
        for i in 0..self.f.len() {
            let (f, fd, fdd, qd, qdd) =
                (self.f[i], self.fd[i], self.fdd[i], self.qd[i], self.qdd[i]);
            let a = jm * fdd * fd;
            let b = jm * (fdd * qd + fd * qdd) + f * fd;
            let cc = jm * qdd * qd + f * qd;
            c.a_s += a * a * dt;
            c.b_s += 2.0 * a * b * dt;
            c.c_s += (2.0 * a * cc + b * b) * dt;
            c.d_s += 2.0 * b * cc * dt;
            c.e_s += cc * cc * dt;
            let g = jm * qdd + f;
            c.f_s += (jm * fdd).powi(2) * dt;
            c.g_s += 2.0 * jm * fdd * g * dt;
            c.h_s += g * g * dt;
        }
        c
    }

    /// Table 1's PEA coefficients (and the J₂ ones of the parent module) by quadrature.
    fn pea(&self) -> PeaCoefficients {
        let dt = self.dt;
        let mut c = PeaCoefficients {
            period_secs: dt * self.q.len() as f64,
            ..PeaCoefficients::default()
        };
        for i in 0..self.f.len() {
            let (q, f) = (self.q[i], self.f[i]);
            let v2 = self.qd[i] * self.qd[i];
            c.a_p += f * f * v2 * dt;
            c.b_p += 2.0 * f * v2 * dt;
            c.c_p += 2.0 * f * v2 * q * dt;
            c.d_p += v2 * dt;
            c.e_p += 2.0 * v2 * q * dt;
            c.f_p += v2 * q * q * dt;
            c.h_p += 2.0 * f * dt;
            c.i_p += 2.0 * f * q * dt;
            c.l_p += q * q * dt;
            c.m_p += 2.0 * q * dt;
            c.n_p += f * f * dt;
        }
        c
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

const JOINT: TestJoint = TestJoint {
    inertia_kg_m2: 0.01,
    damping_nm_s_per_rad: 0.002,
    gravity_torque_nm: 0.05,
    motor_inertia_kg_m2: 0.005,
};

const TASK: Task = Task {
    offset_rad: 0.3,
    amplitude_rad: 0.7,
    omega_rad_per_sec: 4.0,
};

fn wide() -> StiffnessBounds {
    StiffnessBounds::new(1e-4, 1e4).expect("valid")
}

fn wide_e() -> PreloadBounds {
    PreloadBounds::new(-10.0, 10.0).expect("valid")
}

#[test]
#[allow(clippy::excessive_precision)] // the references as printed, 18 digits
fn bessel_functions_match_reference_values() {
    // Power series evaluated with 80-digit decimal arithmetic.
    let table = [
        (
            0.001,
            9.99999750000015619e-01,
            4.99999937500002645e-04,
            1.24999989583333652e-07,
        ),
        (
            0.7,
            8.81200888607405308e-01,
            3.28995741540058950e-01,
            5.87869443641917122e-02,
        ),
        (
            1.0,
            7.65197686557966605e-01,
            4.40050585744933498e-01,
            1.14903484931900474e-01,
        ),
        (
            2.5,
            -4.83837764681979976e-02,
            4.97094102464274046e-01,
            4.46059058439617240e-01,
        ),
        (
            5.0,
            -1.77596771314338292e-01,
            -3.27579137591465230e-01,
            4.65651162777522137e-02,
        ),
        (
            10.0,
            -2.45935764451348349e-01,
            4.34727461688614383e-02,
            2.54630313685120624e-01,
        ),
        (
            30.0,
            -8.63679835810402113e-02,
            -1.18751062616622938e-01,
            7.84512460732653544e-02,
        ),
    ];
    let mut worst: f64 = 0.0;
    for (x, j0, j1, j2) in table {
        for (n, r) in [(0, j0), (1, j1), (2, j2)] {
            let v = bessel_j(n, x);
            worst = worst.max((v - r).abs());
            assert!((v - r).abs() <= 2e-15, "J{n}({x}) = {v:e} vs {r:e}");
            // Odd/even symmetry.
            let sign = if n % 2 == 0 { 1.0 } else { -1.0 };
            assert!((bessel_j(n, -x) - sign * r).abs() <= 2e-15);
        }
        if x < 0.01 {
            // Small arguments: relative accuracy (J₂(A)/A² of the closed forms).
            assert!(rel(bessel_j(2, x), j2) <= 1e-14);
        }
    }
    // The first zero of J₀ and the recurrence J₂ = 2J₁/x − J₀ on both sides of the switch.
    assert!(bessel_j(0, 2.404_825_557_695_773).abs() <= 1e-15);
    for x in [1.9, 1.999_999, 2.0, 2.1, 7.3] {
        let r = 2.0 * bessel_j(1, x) / x - bessel_j(0, x);
        assert!((bessel_j(2, x) - r).abs() <= 3e-15, "{x}");
    }
    assert!(bessel_j(0, f64::NAN).is_nan());
    // The integral and Hankel's expansion agree where they meet, and far out the expansion
    // is cheap (a bounded number of terms) and still satisfies the recurrence.
    for x in [20.0, 25.0, 31.7, 60.0] {
        for n in 0..3 {
            let (i, h) = (bessel_integral(n, x), bessel_asymptotic(n, x));
            assert!((i - h).abs() <= 2e-15, "J{n}({x}): {i:e} vs {h:e}");
        }
    }
    for x in [40.0, 1e3, 1e8, -77.7] {
        let r = 2.0 * bessel_j(1, x) / x - bessel_j(0, x);
        assert!(
            (bessel_j(2, x) - r).abs() <= 1e-15 * (1.0 + x.abs()).sqrt(),
            "{x}"
        );
    }
    println!("Bessel: worst |error| {worst:e}");
}

#[test]
fn cubic_roots_three_one_and_degenerate() {
    let poly_from = |r: [f64; 3]| {
        let b = -(r[0] + r[1] + r[2]);
        let c = r[0] * r[1] + r[0] * r[2] + r[1] * r[2];
        let d = -r[0] * r[1] * r[2];
        (b, c, d)
    };
    for r in [
        [1.0, 2.0, 3.0],
        [1e-3, 1.0, 1e3],
        [-5.0, 0.25, 0.5],
        [-2.0, 1.0, 1.0],
    ] {
        let (b, c, d) = poly_from(r);
        for scale in [1.0, -3e-7, 2e5] {
            let got = real_cubic_roots(scale, scale * b, scale * c, scale * d);
            assert_eq!(got.as_slice().len(), 3, "{r:?}");
            for (g, w) in got.as_slice().iter().zip(r) {
                let tol = if r == [-2.0, 1.0, 1.0] { 1e-7 } else { 1e-12 };
                assert!(rel(*g, w) <= tol, "{r:?}: {g} vs {w}");
            }
        }
    }
    // One real root: x³ + x + 1.
    let got = real_cubic_roots(1.0, 0.0, 1.0, 1.0);
    assert_eq!(got.as_slice().len(), 1);
    assert!(rel(got.as_slice()[0], -0.682_327_803_828_019_3) <= 1e-15);
    // A triple root is ill-conditioned (ε^⅓).
    let got = real_cubic_roots(1.0, -6.0, 12.0, -8.0);
    assert!(got.as_slice().iter().all(|x| (x - 2.0).abs() < 1e-4));
    assert!(!got.as_slice().is_empty());
    // Quadratic, linear, nothing.
    assert_eq!(
        real_cubic_roots(0.0, 1.0, -3.0, 2.0).as_slice(),
        &[1.0, 2.0]
    );
    assert_eq!(real_cubic_roots(0.0, 0.0, 2.0, -1.0).as_slice(), &[0.5]);
    assert!(real_cubic_roots(0.0, 0.0, 0.0, 1.0).as_slice().is_empty());
    assert!(
        real_cubic_roots(f64::NAN, 1.0, 1.0, 1.0)
            .as_slice()
            .is_empty()
    );
}

#[test]
fn sea_j2_is_eq_48_and_eq_49_at_the_bounds() {
    let s = Sampled::new(&JOINT, &TASK, 4000);
    let c = s.sea(JOINT.motor_inertia_kg_m2);
    assert!(c.g_s < 0.0 && c.f_s > 0.0);
    let o = sea_j2_optimum(&c, wide()).expect("valid");
    let k = -2.0 * c.f_s / c.g_s;
    assert_eq!(o.candidate, Candidate::Stationary);
    assert!(rel(o.stiffness_nm_per_rad, k) <= 1e-15);
    assert_eq!(o.stationary_nm_per_rad.as_slice(), &[k]);
    let h = 1e-5 * k;
    let slope = (c.j2(k + h) - c.j2(k - h)) / (2.0 * h);
    assert!(slope.abs() * k <= 1e-8 * o.cost, "{slope}");
    assert_eq!(o.cost_rigid, c.h_s);
    assert!(rel(o.saving_fraction, 1.0 - o.cost / c.h_s) <= 1e-15);
    assert!(o.cost < o.cost_at_k_min && o.cost < o.cost_at_k_max && o.cost < o.cost_rigid);
    // Outside: eq. (49).
    let below =
        sea_j2_optimum(&c, StiffnessBounds::new(k / 4.0, k / 2.0).expect("ok")).expect("valid");
    assert_eq!(below.candidate, Candidate::UpperBound);
    assert_eq!(below.stiffness_nm_per_rad, k / 2.0);
    let above =
        sea_j2_optimum(&c, StiffnessBounds::new(2.0 * k, 4.0 * k).expect("ok")).expect("valid");
    assert_eq!(above.candidate, Candidate::LowerBound);
    // No interior minimum (G_S > 0): the better bound, checked against a scan.
    let flipped = SeaCoefficients { g_s: -c.g_s, ..c };
    let b = StiffnessBounds::new(0.2 * k, 5.0 * k).expect("ok");
    let o = sea_j2_optimum(&flipped, b).expect("valid");
    let scan = (0..=1000)
        .map(|i| flipped.j2(0.2 * k + 4.8 * k * i as f64 / 1000.0))
        .fold(f64::INFINITY, f64::min);
    assert!(o.cost <= scan && o.candidate != Candidate::Stationary);
    // A maximum (F_S < 0) is reported as stationary but never chosen.
    let maxed = SeaCoefficients {
        f_s: -c.f_s,
        g_s: -c.g_s,
        ..c
    };
    let o = sea_j2_optimum(&maxed, b).expect("valid");
    assert_eq!(o.stationary_nm_per_rad.as_slice().len(), 1);
    assert_ne!(o.candidate, Candidate::Stationary);
}

#[test]
fn sea_j1_compares_all_roots_of_eq_46_and_the_bounds() {
    // dJ₁/dx = 4(x − ½)(x − 1)(x − 2): minima at x = 2 (K = ½, the global one) and x = ½
    // (K = 2), a maximum at K = 1.
    let c = SeaCoefficients {
        a_s: 1.0,
        b_s: -14.0 / 3.0,
        c_s: 7.0,
        d_s: -4.0,
        e_s: 3.0,
        ..SeaCoefficients::default()
    };
    let o = sea_j1_optimum(&c, StiffnessBounds::new(0.1, 10.0).expect("ok")).expect("valid");
    let roots = o.stationary_nm_per_rad;
    assert_eq!(roots.as_slice().len(), 3);
    for (r, w) in roots.as_slice().iter().zip([0.5, 1.0, 2.0]) {
        assert!(rel(*r, w) <= 1e-14, "{r}");
    }
    assert_eq!(o.candidate, Candidate::Stationary);
    assert!(rel(o.stiffness_nm_per_rad, 0.5) <= 1e-14);
    // Without the global minimum the other one (K = 2) wins over both bounds.
    let o = sea_j1_optimum(&c, StiffnessBounds::new(0.8, 10.0).expect("ok")).expect("valid");
    assert_eq!(o.candidate, Candidate::Stationary);
    assert!(rel(o.stiffness_nm_per_rad, 2.0) <= 1e-14);
    // Against a dense scan, for several intervals.
    for (lo, hi) in [
        (0.1, 10.0),
        (0.8, 10.0),
        (0.6, 1.9),
        (1.2, 1.5),
        (2.5, 9.0),
        (0.05, 0.3),
    ] {
        let o = sea_j1_optimum(&c, StiffnessBounds::new(lo, hi).expect("ok")).expect("valid");
        let scan = (0..=20_000)
            .map(|i| c.j1(lo * (hi / lo).powf(i as f64 / 20_000.0)))
            .fold(f64::INFINITY, f64::min);
        assert!(o.cost <= scan + 1e-15, "[{lo}, {hi}]: {} vs {scan}", o.cost);
        assert!(scan - o.cost <= 1e-6, "[{lo}, {hi}]");
    }
    // The physical joint: every reported root is stationary and the optimum beats a scan.
    let s = Sampled::new(&JOINT, &TASK, 4000);
    let c = s.sea(JOINT.motor_inertia_kg_m2);
    let o = sea_j1_optimum(&c, wide()).expect("valid");
    for &k in o.stationary_nm_per_rad.as_slice() {
        let lhs = 4.0 * c.a_s + 3.0 * c.b_s * k + 2.0 * c.c_s * k * k + c.d_s * k * k * k;
        let scale = 4.0 * c.a_s.abs() + (3.0 * c.b_s * k).abs() + (2.0 * c.c_s * k * k).abs();
        assert!(lhs.abs() <= 1e-10 * scale, "eq. (46) at {k}: {lhs}");
    }
    let scan = (0..=20_000)
        .map(|i| c.j1(1e-4 * 1e8_f64.powf(i as f64 / 20_000.0)))
        .fold(f64::INFINITY, f64::min);
    assert!(o.cost <= scan * (1.0 + 1e-12));
    println!(
        "SEA J1: roots {:?}, K̂ = {} ({:?}), J1 = {:e}, rigid {:e}, saving {:.4}",
        o.stationary_nm_per_rad.as_slice(),
        o.stiffness_nm_per_rad,
        o.candidate,
        o.cost,
        o.cost_rigid,
        o.saving_fraction
    );
}

#[test]
fn pea_table_1_meets_the_bessel_closed_forms() {
    for (b, a) in [(0.3, 0.7), (-0.8, 1.3), (0.0, 0.4), (1.2, 2.6)] {
        let task = Task {
            offset_rad: b,
            amplitude_rad: a,
            ..TASK
        };
        let c = Sampled::new(&JOINT, &task, 4000).pea();
        let o1 = pea_optimum(&c, Cost::SquaredPower, wide(), wide_e()).expect("valid");
        let o2 = pea_optimum(&c, Cost::SquaredTorque, wide(), wide_e()).expect("valid");
        assert_eq!((o1.case, o2.case), (PeaCase::Interior, PeaCase::Interior));
        let cf1 = pea_j1_single_joint(&JOINT.joint(), &task.sinusoid()).expect("valid");
        let cf2 = pea_j2_single_joint(&JOINT.joint(), &task.sinusoid()).expect("valid");
        println!(
            "B = {b}, A = {a}: J1 K̂ {} vs {}, q̂_e {} vs {}; J2 K̂ {} vs {}, q̂_e {} vs {}",
            o1.stiffness_nm_per_rad,
            cf1.stiffness_nm_per_rad,
            o1.preload_rad,
            cf1.preload_rad,
            o2.stiffness_nm_per_rad,
            cf2.stiffness_nm_per_rad,
            o2.preload_rad,
            cf2.preload_rad
        );
        assert!(rel(o1.stiffness_nm_per_rad, cf1.stiffness_nm_per_rad) <= 1e-10);
        assert!((o1.preload_rad - cf1.preload_rad).abs() <= 1e-10);
        assert!(rel(o2.stiffness_nm_per_rad, cf2.stiffness_nm_per_rad) <= 1e-10);
        assert!((o2.preload_rad - cf2.preload_rad).abs() <= 1e-10);
        // Table 1's printed J₁ formulas, literally.
        let k1 = (c.b_p * c.e_p - 2.0 * c.c_p * c.d_p) / (4.0 * c.d_p * c.f_p - c.e_p * c.e_p);
        let e1 = (c.c_p * c.e_p - 2.0 * c.b_p * c.f_p) / (2.0 * c.c_p * c.d_p - c.b_p * c.e_p);
        assert!(rel(o1.stiffness_nm_per_rad, k1) <= 1e-12);
        assert!((o1.preload_rad - e1).abs() <= 1e-12);
        // And Table 1's coupled J₂ pair holds at the closed-form solution.
        let (k, e) = (o2.stiffness_nm_per_rad, o2.preload_rad);
        let t = c.period_secs;
        let k_t1 = (e * c.h_p - c.i_p) / (2.0 * (e * e * t + c.l_p - e * c.m_p));
        let e_t1 = (c.h_p + k * c.m_p) / (2.0 * k * t);
        assert!(rel(k, k_t1) <= 1e-12 && (e - e_t1).abs() <= 1e-12);
        assert!(o2.cost < o2.cost_rigid && o1.cost < o1.cost_rigid);
    }
}

#[test]
fn the_printed_pea_j2_preload_is_wrong_and_the_corrected_one_is_optimal() {
    let c = Sampled::new(&JOINT, &TASK, 4000).pea();
    let (a, b, w) = (TASK.amplitude_rad, TASK.offset_rad, TASK.omega_rad_per_sec);
    let (m, mgl) = (JOINT.inertia_kg_m2, JOINT.gravity_torque_nm);
    let k = w * w * m + 2.0 * mgl * bessel_j(1, a) * b.sin() / a;
    let printed = b + a * mgl * bessel_j(0, a) * b.cos()
        / (a * a * w * w * m + 2.0 * mgl * bessel_j(1, a) * b.sin());
    let corrected = pea_j2_single_joint(&JOINT.joint(), &TASK.sinusoid())
        .expect("valid")
        .preload_rad;
    let numeric = pea_optimum(&c, Cost::SquaredTorque, wide(), wide_e()).expect("valid");
    let grad = |e: f64| (c.j2(k, e + 1e-6) - c.j2(k, e - 1e-6)) / 2e-6;
    println!(
        "PEA J2 pre-load: printed {printed}, corrected {corrected}, numerical optimum {}; \
         ∂J2/∂q_e: printed {:e}, corrected {:e}; J2: printed {:e}, corrected {:e}",
        numeric.preload_rad,
        grad(printed),
        grad(corrected),
        c.j2(k, printed),
        c.j2(k, corrected)
    );
    assert!((numeric.preload_rad - corrected).abs() <= 1e-10);
    assert!((numeric.preload_rad - printed).abs() >= 0.05);
    assert!(grad(corrected).abs() <= 1e-6 * grad(printed).abs());
    assert!(c.j2(k, printed) > 1.01 * c.j2(k, corrected));
    // For A = 1 the two agree: the error is invisible in a unit-amplitude check.
    let unit = Task {
        amplitude_rad: 1.0,
        ..TASK
    };
    let k1 = w * w * m + 2.0 * mgl * bessel_j(1, 1.0) * b.sin();
    let printed1 =
        b + mgl * bessel_j(0, 1.0) * b.cos() / (w * w * m + 2.0 * mgl * bessel_j(1, 1.0) * b.sin());
    let _ = k1;
    let corrected1 = pea_j2_single_joint(&JOINT.joint(), &unit.sinusoid())
        .expect("valid")
        .preload_rad;
    assert!((printed1 - corrected1).abs() <= 1e-15);
}

#[test]
fn small_amplitude_limits() {
    // PEA: both optima tend to ω²M + mgL sin B as O(A²).
    let lim = pea_small_amplitude_stiffness(&JOINT.joint(), &TASK.sinusoid()).expect("valid");
    let err = |a: f64, j1: bool| {
        let t = Task {
            amplitude_rad: a,
            ..TASK
        };
        let k = if j1 {
            pea_j1_single_joint(&JOINT.joint(), &t.sinusoid())
                .expect("valid")
                .stiffness_nm_per_rad
        } else {
            pea_j2_single_joint(&JOINT.joint(), &t.sinusoid())
                .expect("valid")
                .stiffness_nm_per_rad
        };
        (k - lim).abs() / lim
    };
    for j1 in [true, false] {
        let (e1, e2) = (err(0.02, j1), err(0.01, j1));
        assert!(e2 <= 1e-4, "{e2}");
        assert!((e1 / e2 - 4.0).abs() <= 0.01, "O(A²): {}", e1 / e2);
    }
    // SEA, B = 0, c = 0: the J₂ optimum of the coefficients tends to M J_m ω²/(M + J_m).
    let joint = TestJoint {
        damping_nm_s_per_rad: 0.0,
        ..JOINT
    };
    let lim = sea_j2_small_amplitude_stiffness(
        &joint.joint(),
        joint.motor_inertia_kg_m2,
        TASK.omega_rad_per_sec,
    )
    .expect("valid");
    let mut errs = [0.0; 2];
    for (i, a) in [0.02, 0.01].into_iter().enumerate() {
        let t = Task {
            offset_rad: 0.0,
            amplitude_rad: a,
            ..TASK
        };
        let c = Sampled::new(&joint, &t, 4000).sea(joint.motor_inertia_kg_m2);
        let o = sea_j2_optimum(&c, wide()).expect("valid");
        errs[i] = rel(o.stiffness_nm_per_rad, lim);
        println!(
            "SEA J2, A = {a}: K̂ = {} vs small-amplitude {lim}",
            o.stiffness_nm_per_rad
        );
    }
    assert!(errs[1] <= 1e-3, "{errs:?}");
    assert!(errs[0] > errs[1], "{errs:?}");
}

/// Brute force, independent of the coefficients: simulate the SEA joint of eq. (62) by RK4 over
/// one period, driven by the feed-forward of the motor trajectory `θ_d = q_d + f/K` (eq. (41);
/// `θ̇_d`, `θ̈_d` by 5-point finite differences) plus a motor PD, and integrate the applied
/// torque: `(J₁, J₂, max |q − q_d|)`.
fn simulate_sea(j: &TestJoint, t: &Task, k: f64, steps: usize) -> (f64, f64, f64) {
    let (a, b, w) = (t.amplitude_rad, t.offset_rad, t.omega_rad_per_sec);
    let (m, c, mgl, jm) = (
        j.inertia_kg_m2,
        j.damping_nm_s_per_rad,
        j.gravity_torque_nm,
        j.motor_inertia_kg_m2,
    );
    let qd = |tt: f64| b + a * (w * tt).sin();
    let theta_d = |tt: f64| {
        // f from a finite-difference q̈ too: nothing here shares the coefficients' algebra.
        let e = 1e-3;
        let (q0, qp, qm) = (qd(tt), qd(tt + e), qd(tt - e));
        let (qp2, qm2) = (qd(tt + 2.0 * e), qd(tt - 2.0 * e));
        let v = (8.0 * (qp - qm) - (qp2 - qm2)) / (12.0 * e);
        let acc = (-(qp2 + qm2) + 16.0 * (qp + qm) - 30.0 * q0) / (12.0 * e * e);
        q0 + (m * acc + c * v + mgl * q0.cos()) / k
    };
    let derivs = |tt: f64| {
        let e = 2e-3;
        let (p0, p1, m1, p2, m2) = (
            theta_d(tt),
            theta_d(tt + e),
            theta_d(tt - e),
            theta_d(tt + 2.0 * e),
            theta_d(tt - 2.0 * e),
        );
        (
            p0,
            (8.0 * (p1 - m1) - (p2 - m2)) / (12.0 * e),
            (-(p2 + m2) + 16.0 * (p1 + m1) - 30.0 * p0) / (12.0 * e * e),
        )
    };
    let (kp, kd) = (jm * 400.0 * w * w, jm * 40.0 * w);
    let torque = |tt: f64, x: [f64; 4]| {
        let (th, thd, thdd) = derivs(tt);
        jm * thdd + k * (th - qd(tt)) + kp * (th - x[2]) + kd * (thd - x[3])
    };
    let rhs = |tt: f64, x: [f64; 4]| {
        let tau = torque(tt, x);
        let spring = k * (x[0] - x[2]);
        [
            x[1],
            (-c * x[1] - mgl * x[0].cos() - spring) / m,
            x[3],
            (spring + tau) / jm,
        ]
    };
    let period = TAU / w;
    let h = period / steps as f64;
    let (th0, thd0, _) = derivs(0.0);
    let mut x = [qd(0.0), a * w, th0, thd0];
    let (mut j1, mut j2, mut err) = (0.0, 0.0, 0.0_f64);
    for i in 0..steps {
        let tt = i as f64 * h;
        let tau = torque(tt, x);
        j1 += (tau * x[3]).powi(2) * h;
        j2 += tau * tau * h;
        err = err.max((x[0] - qd(tt)).abs());
        let add = |x: [f64; 4], d: [f64; 4], s: f64| {
            [
                x[0] + s * d[0],
                x[1] + s * d[1],
                x[2] + s * d[2],
                x[3] + s * d[3],
            ]
        };
        let k1 = rhs(tt, x);
        let k2 = rhs(tt + 0.5 * h, add(x, k1, 0.5 * h));
        let k3 = rhs(tt + 0.5 * h, add(x, k2, 0.5 * h));
        let k4 = rhs(tt + h, add(x, k3, h));
        for n in 0..4 {
            x[n] += h / 6.0 * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]);
        }
    }
    (j1, j2, err)
}

/// Brute force for the PEA joint of eq. (63): RK4 of the link with the parallel spring, the
/// motor torque from the simulated state (inverse dynamics of eq. (63) plus a PD), integrated.
fn simulate_pea(j: &TestJoint, t: &Task, k: f64, e: f64, steps: usize) -> (f64, f64) {
    let (a, b, w) = (t.amplitude_rad, t.offset_rad, t.omega_rad_per_sec);
    let (m, c, mgl) = (j.inertia_kg_m2, j.damping_nm_s_per_rad, j.gravity_torque_nm);
    let des = |tt: f64| {
        let (s, cs) = (w * tt).sin_cos();
        (b + a * s, a * w * cs, -a * w * w * s)
    };
    let (kp, kd) = (m * 400.0 * w * w, m * 40.0 * w);
    let torque = |tt: f64, x: [f64; 2]| {
        let (q, v, acc) = des(tt);
        m * acc + c * x[1] + mgl * x[0].cos() + k * (x[0] - e) + kp * (q - x[0]) + kd * (v - x[1])
    };
    let rhs = |tt: f64, x: [f64; 2]| {
        let tau = torque(tt, x);
        [
            x[1],
            (tau - c * x[1] - mgl * x[0].cos() - k * (x[0] - e)) / m,
        ]
    };
    let h = TAU / w / steps as f64;
    let mut x = [b, a * w];
    let (mut j1, mut j2) = (0.0, 0.0);
    for i in 0..steps {
        let tt = i as f64 * h;
        let tau = torque(tt, x);
        j1 += (tau * x[1]).powi(2) * h;
        j2 += tau * tau * h;
        let k1 = rhs(tt, x);
        let k2 = rhs(
            tt + 0.5 * h,
            [x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]],
        );
        let k3 = rhs(
            tt + 0.5 * h,
            [x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]],
        );
        let k4 = rhs(tt + h, [x[0] + h * k3[0], x[1] + h * k3[1]]);
        for n in 0..2 {
            x[n] += h / 6.0 * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]);
        }
    }
    (j1, j2)
}

/// The minimum of `g` over a log grid `[lo, hi]`, refined by golden-section search (in log K)
/// between the best grid point's neighbours; asserts the minimum is not at the grid's edge.
fn grid_min(lo: f64, hi: f64, n: usize, g: impl Fn(f64) -> f64) -> (f64, f64) {
    let ks: Vec<f64> = (0..n)
        .map(|i| lo * (hi / lo).powf(i as f64 / (n - 1) as f64))
        .collect();
    let js: Vec<f64> = ks.iter().map(|&k| g(k)).collect();
    let i = (0..n)
        .min_by(|&x, &y| js[x].total_cmp(&js[y]))
        .expect("non-empty");
    assert!(
        i > 0 && i < n - 1,
        "grid minimum at its edge: K = {}",
        ks[i]
    );
    let (mut a, mut b) = (ks[i - 1].ln(), ks[i + 1].ln());
    let r = 0.5 * (5.0_f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - r * (b - a), a + r * (b - a));
    let (mut f1, mut f2) = (g(x1.exp()), g(x2.exp()));
    for _ in 0..50 {
        if f1 <= f2 {
            (b, x2, f2) = (x2, x1, f1);
            x1 = b - r * (b - a);
            f1 = g(x1.exp());
        } else {
            (a, x1, f1) = (x1, x2, f2);
            x2 = a + r * (b - a);
            f2 = g(x2.exp());
        }
    }
    if f1 <= f2 {
        (x1.exp(), f1)
    } else {
        (x2.exp(), f2)
    }
}

#[test]
fn sea_optima_match_a_brute_force_simulation() {
    let s = Sampled::new(&JOINT, &TASK, 4000);
    let c = s.sea(JOINT.motor_inertia_kg_m2);
    let o2 = sea_j2_optimum(&c, wide()).expect("valid");
    let o1 = sea_j1_optimum(&c, wide()).expect("valid");
    assert_eq!(
        (o1.candidate, o2.candidate),
        (Candidate::Stationary, Candidate::Stationary)
    );
    let (_, _, err) = simulate_sea(&JOINT, &TASK, o2.stiffness_nm_per_rad, 4000);
    assert!(err <= 1e-6, "tracking error {err}");
    let k_ref = o2.stiffness_nm_per_rad;
    let (k2, j2) = grid_min(0.2 * k_ref, 5.0 * k_ref, 81, |k| {
        simulate_sea(&JOINT, &TASK, k, 2000).1
    });
    let (k1, j1) = grid_min(0.2 * k_ref, 5.0 * k_ref, 81, |k| {
        simulate_sea(&JOINT, &TASK, k, 2000).0
    });
    println!(
        "SEA J2: solver K̂ {} (J2 {:e}), brute force K {k2} (J2 {j2:e}); \
         J1: solver K̂ {} (J1 {:e}), brute force K {k1} (J1 {j1:e})",
        o2.stiffness_nm_per_rad, o2.cost, o1.stiffness_nm_per_rad, o1.cost
    );
    assert!(rel(k2, o2.stiffness_nm_per_rad) <= 1e-3);
    assert!(rel(k1, o1.stiffness_nm_per_rad) <= 1e-3);
    assert!(rel(j2, o2.cost) <= 1e-5 && rel(j1, o1.cost) <= 1e-5);
}

#[test]
fn pea_optima_match_a_brute_force_simulation() {
    let c = Sampled::new(&JOINT, &TASK, 4000).pea();
    for (cost, pick) in [(Cost::SquaredPower, 0), (Cost::SquaredTorque, 1)] {
        let o = pea_optimum(&c, cost, wide(), wide_e()).expect("valid");
        let sim = |k: f64, e: f64| {
            let r = simulate_pea(&JOINT, &TASK, k, e, 1000);
            if pick == 0 { r.0 } else { r.1 }
        };
        // A grid about the linearized resonance and q_e = B (not the answer), refined twice.
        let (mut k0, mut e0) = (
            pea_small_amplitude_stiffness(&JOINT.joint(), &TASK.sinusoid()).expect("valid"),
            TASK.offset_rad,
        );
        let (mut dk, mut de) = (0.5 * k0, 1.0);
        let mut best = f64::INFINITY;
        for _ in 0..7 {
            let (mut bk, mut be) = (k0, e0);
            for i in 0..=20 {
                for l in 0..=20 {
                    let k = k0 + dk * (i as f64 / 10.0 - 1.0);
                    let e = e0 + de * (l as f64 / 10.0 - 1.0);
                    let v = sim(k, e);
                    if v < best {
                        (best, bk, be) = (v, k, e);
                    }
                }
            }
            assert!(
                (bk - k0).abs() < 0.99 * dk && (be - e0).abs() < 0.99 * de,
                "edge"
            );
            (k0, e0, dk, de) = (bk, be, 0.2 * dk, 0.2 * de);
        }
        println!(
            "PEA {cost:?}: solver (K̂ {}, q̂_e {}, J {:e}), brute force (K {k0}, q_e {e0}, J {best:e})",
            o.stiffness_nm_per_rad, o.preload_rad, o.cost
        );
        assert!(rel(k0, o.stiffness_nm_per_rad) <= 1e-4);
        assert!((e0 - o.preload_rad).abs() <= 1e-4);
        assert!(rel(best, o.cost) <= 3e-5);
    }
}

#[test]
fn pea_box_constraints_match_a_dense_scan() {
    let c = Sampled::new(&JOINT, &TASK, 4000).pea();
    let mut seen = [false; 4];
    for cost in [Cost::SquaredPower, Cost::SquaredTorque] {
        let free = pea_optimum(&c, cost, wide(), wide_e()).expect("valid");
        let (k, e) = (free.stiffness_nm_per_rad, free.preload_rad);
        let boxes = [
            (0.5 * k, 2.0 * k, e - 0.1, e + 0.1),
            (1.5 * k, 3.0 * k, e - 0.5, e + 0.5),
            (0.2 * k, 0.6 * k, e - 1.0, e + 1.0),
            (0.5 * k, 2.0 * k, e + 0.05, e + 0.6),
            (0.5 * k, 2.0 * k, e - 0.6, e - 0.2),
            (1.5 * k, 3.0 * k, e + 0.2, e + 0.4),
            (0.1 * k, 0.3 * k, e - 0.3, e - 0.1),
            (1.1 * k, 1.3 * k, e - 0.02, e + 0.3),
        ];
        for (k_lo, k_hi, e_lo, e_hi) in boxes {
            let kb = StiffnessBounds::new(k_lo, k_hi).expect("ok");
            let eb = PreloadBounds::new(e_lo, e_hi).expect("ok");
            let o = pea_optimum(&c, cost, kb, eb).expect("valid");
            let n = 400;
            let mut scan = f64::INFINITY;
            for i in 0..=n {
                for l in 0..=n {
                    let kk = k_lo + (k_hi - k_lo) * i as f64 / n as f64;
                    let ee = e_lo + (e_hi - e_lo) * l as f64 / n as f64;
                    scan = scan.min(match cost {
                        Cost::SquaredPower => c.j1(kk, ee),
                        Cost::SquaredTorque => c.j2(kk, ee),
                    });
                }
            }
            assert!(o.stiffness_nm_per_rad >= k_lo && o.stiffness_nm_per_rad <= k_hi);
            assert!(o.preload_rad >= e_lo && o.preload_rad <= e_hi);
            assert!(
                o.cost <= scan * (1.0 + 1e-12),
                "{cost:?} {k_lo} {e_lo}: {} > {scan}",
                o.cost
            );
            let at = match cost {
                Cost::SquaredPower => c.j1(o.stiffness_nm_per_rad, o.preload_rad),
                Cost::SquaredTorque => c.j2(o.stiffness_nm_per_rad, o.preload_rad),
            };
            assert_eq!(o.cost, at);
            assert!(
                scan - o.cost <= 1e-3 * o.cost,
                "{cost:?}: scan {scan:e} vs {:e}",
                o.cost
            );
            let i = match o.case {
                PeaCase::Interior => 0,
                PeaCase::StiffnessAtBound => 1,
                PeaCase::PreloadAtBound => 2,
                PeaCase::Corner => 3,
            };
            seen[i] = true;
            // The paper's case by which unconstrained value is out of range, vs where it is.
            let k_out = !(k_lo..=k_hi).contains(&k);
            let e_out = !(e_lo..=e_hi).contains(&e);
            println!(
                "{cost:?} box K [{k_lo:.4}, {k_hi:.4}] q_e [{e_lo:.3}, {e_hi:.3}]: K̂ out {k_out}, \
                 q̂_e out {e_out} -> {:?} at ({:.5}, {:.5})",
                o.case, o.stiffness_nm_per_rad, o.preload_rad
            );
        }
    }
    assert_eq!(seen, [true; 4], "every case exercised");
    // The paper picks the case from which unconstrained value is out of range: here only K̂ is
    // (its case 1: K at a bound, q_e interior), yet the optimum is a corner.
    let free = pea_optimum(&c, Cost::SquaredPower, wide(), wide_e()).expect("valid");
    let (k, e) = (free.stiffness_nm_per_rad, free.preload_rad);
    let kb = StiffnessBounds::new(1.1 * k, 1.3 * k).expect("ok");
    let eb = PreloadBounds::new(e - 0.02, e + 0.3).expect("ok");
    let o = pea_optimum(&c, Cost::SquaredPower, kb, eb).expect("valid");
    assert_eq!(o.case, PeaCase::Corner);
    assert_eq!((o.stiffness_nm_per_rad, o.preload_rad), (1.1 * k, e - 0.02));
    // Case 1 with the conditional optimum q̂_e(K_min) left unclamped leaves the box.
    let e_cond = (c.b_p + 1.1 * k * c.e_p) / (2.0 * 1.1 * k * c.d_p);
    assert!(e_cond < e - 0.02, "{e_cond}");
}

#[test]
fn nonlinear_search_with_a_linear_spring_is_the_closed_form() {
    let s = Sampled::new(&JOINT, &TASK, 2000);
    let cy = s.cycle();
    let c = s.sea(JOINT.motor_inertia_kg_m2);
    let spring = LinearSpring::new(0.01, 2.0).expect("ok");
    let b = StiffnessBounds::new(0.01, 2.0).expect("ok");
    for cost in [Cost::SquaredPower, Cost::SquaredTorque] {
        let closed = sea_optimum(&c, cost, b).expect("valid");
        let nl = sea_nonlinear_optimum(&spring, &cy, JOINT.motor_inertia_kg_m2, cost, 41)
            .expect("valid");
        assert_eq!(nl.candidate, Candidate::Stationary);
        assert!(
            rel(nl.parameter, closed.stiffness_nm_per_rad) <= 1e-6,
            "{cost:?}"
        );
        assert!(rel(nl.cost, closed.cost) <= 1e-10);
        assert!(rel(nl.cost_rigid, closed.cost_rigid) <= 1e-12);
        assert!(rel(nl.cost_at_min, closed.cost_at_k_min) <= 1e-10);
        // PEA at the optimal pre-load: the same K as Table 1.
        let p = s.pea();
        let closed = pea_optimum(&p, cost, b, wide_e()).expect("valid");
        let nl = pea_nonlinear_optimum(&spring, closed.preload_rad, &cy, cost, 41).expect("valid");
        assert!(
            rel(nl.parameter, closed.stiffness_nm_per_rad) <= 1e-6,
            "{cost:?}"
        );
        assert!(rel(nl.cost, closed.cost) <= 1e-10);
        assert!(rel(nl.cost_rigid, closed.cost_rigid) <= 1e-12);
    }
}

#[test]
fn nonlinear_pea_with_preload_search_is_table_1_for_a_linear_spring() {
    let s = Sampled::new(&JOINT, &TASK, 400);
    let cy = s.cycle();
    let p = s.pea();
    let spring = LinearSpring::new(0.01, 2.0).expect("ok");
    let b = StiffnessBounds::new(0.01, 2.0).expect("ok");
    for (e_lo, e_hi) in [(-1.0, 2.0), (0.0, 0.5)] {
        let eb = PreloadBounds::new(e_lo, e_hi).expect("ok");
        for cost in [Cost::SquaredPower, Cost::SquaredTorque] {
            let closed = pea_optimum(&p, cost, b, eb).expect("valid");
            let nl = pea_nonlinear_optimum_with_preload(&spring, eb, &cy, cost, 11).expect("valid");
            println!(
                "nonlinear PEA search, linear spring, {cost:?}, q_e in [{e_lo}, {e_hi}]: \
                 (K {}, q_e {}) vs pea_optimum (K {}, q_e {}, {:?})",
                nl.optimum.parameter,
                nl.preload_rad,
                closed.stiffness_nm_per_rad,
                closed.preload_rad,
                closed.case
            );
            assert!(
                rel(nl.optimum.parameter, closed.stiffness_nm_per_rad) <= 1e-6,
                "{cost:?}"
            );
            assert!(
                (nl.preload_rad - closed.preload_rad).abs() <= 1e-6,
                "{cost:?}"
            );
            assert!(rel(nl.optimum.cost, closed.cost) <= 1e-9);
            assert!(rel(nl.optimum.cost_at_min, closed.cost_at_k_min) <= 1e-9);
            assert!(rel(nl.optimum.cost_at_max, closed.cost_at_k_max) <= 1e-9);
            let at_bound = closed.case == PeaCase::PreloadAtBound || closed.case == PeaCase::Corner;
            assert_eq!(nl.preload_candidate != Candidate::Stationary, at_bound);
        }
    }
}

#[test]
fn nonlinear_qbmove_spring_search_and_motor_derivatives() {
    let joint = TestJoint {
        inertia_kg_m2: 0.1,
        damping_nm_s_per_rad: 0.01,
        gravity_torque_nm: 0.3,
        motor_inertia_kg_m2: 0.1,
    };
    let task = Task {
        offset_rad: 0.2,
        amplitude_rad: 0.3,
        omega_rad_per_sec: 8.0,
    };
    let s = Sampled::new(&joint, &task, 1000);
    let cy = s.cycle();
    let spring = QbmoveSpring::PAPER_EQ_87;
    let (lo, hi) = spring.parameter_range();
    for cost in [Cost::SquaredPower, Cost::SquaredTorque] {
        let o = sea_nonlinear_optimum(&spring, &cy, joint.motor_inertia_kg_m2, cost, 21)
            .expect("valid");
        let scan = (0..=400)
            .map(|i| {
                sea_nonlinear_cost(
                    &spring,
                    lo + (hi - lo) * i as f64 / 400.0,
                    &cy,
                    joint.motor_inertia_kg_m2,
                    cost,
                )
                .expect("valid")
            })
            .fold(f64::INFINITY, f64::min);
        println!(
            "qbmove SEA {cost:?}: d̂ = {} (σ₀ = {}), J {:e}, scan min {scan:e}, rigid {:e}, {:?}",
            o.parameter, o.stiffness_at_zero_nm_per_rad, o.cost, o.cost_rigid, o.candidate
        );
        assert!(o.cost <= scan * (1.0 + 1e-12));
        assert!(o.cost < o.cost_rigid);
        let e =
            pea_nonlinear_optimum(&spring, task.offset_rad + 0.05, &cy, cost, 21).expect("valid");
        let scan = (0..=400)
            .map(|i| {
                pea_nonlinear_cost(
                    &spring,
                    lo + (hi - lo) * i as f64 / 400.0,
                    task.offset_rad + 0.05,
                    &cy,
                    cost,
                )
                .expect("valid")
            })
            .fold(f64::INFINITY, f64::min);
        assert!(e.cost <= scan * (1.0 + 1e-12), "{cost:?} PEA");
    }
    // θ̇ and θ̈ of the documented formulas against finite differences of θ(t).
    let d = 0.2;
    let (m, c, mgl) = (
        joint.inertia_kg_m2,
        joint.damping_nm_s_per_rad,
        joint.gravity_torque_nm,
    );
    let (a, b, w) = (task.amplitude_rad, task.offset_rad, task.omega_rad_per_sec);
    let at = |tt: f64| {
        let (sn, cs) = (w * tt).sin_cos();
        let (x, v, acc, jerk, snap) = (
            b + a * sn,
            a * w * cs,
            -a * w * w * sn,
            -a * w.powi(3) * cs,
            a * w.powi(4) * sn,
        );
        let f = [
            m * acc + c * v + mgl * x.cos(),
            m * jerk + c * acc - mgl * x.sin() * v,
            m * snap + c * jerk - mgl * (x.cos() * v * v + x.sin() * acc),
        ];
        sea_nonlinear_motor(&spring, d, [x, v, acc], f).expect("valid")
    };
    for tt in [0.0, 0.1, 0.37, 0.6] {
        // The stiffening spring makes θ(t) steep: h⁴ truncation needs a small h.
        let h = 2e-4;
        let th = at(tt);
        let (p1, m1) = (at(tt + h)[0], at(tt - h)[0]);
        let (p2, m2) = (at(tt + 2.0 * h)[0], at(tt - 2.0 * h)[0]);
        let fd_v = (8.0 * (p1 - m1) - (p2 - m2)) / (12.0 * h);
        let fd_a = (-(p2 + m2) + 16.0 * (p1 + m1) - 30.0 * th[0]) / (12.0 * h * h);
        assert!(
            (th[1] - fd_v).abs() <= 1e-8 * (1.0 + th[1].abs()),
            "{tt}: {} vs {fd_v}",
            th[1]
        );
        assert!(
            (th[2] - fd_a).abs() <= 1e-7 * (1.0 + th[2].abs()),
            "{tt}: {} vs {fd_a}",
            th[2]
        );
        // The spring balances f: τ_e(q − θ) = −f.
        let (sn, _) = (w * tt).sin_cos();
        let q = b + a * sn;
        let tau_e = spring.torque(q - th[0], d);
        let f = m * (-a * w * w * sn) + c * a * w * (w * tt).cos() + mgl * q.cos();
        assert!((tau_e + f).abs() <= 1e-12 * (1.0 + f.abs()));
    }
}

#[test]
fn bad_input_names_the_field() {
    let field = |r: Result<StiffnessBounds, ConfigError>| r.map(|_| ()).map_err(|e| e.field);
    assert_eq!(
        field(StiffnessBounds::new(0.0, 1.0)),
        Err("k_min_nm_per_rad")
    );
    assert_eq!(
        field(StiffnessBounds::new(-1.0, 1.0)),
        Err("k_min_nm_per_rad")
    );
    assert_eq!(
        field(StiffnessBounds::new(1.0, 1.0)),
        Err("k_min_nm_per_rad")
    );
    assert_eq!(
        field(StiffnessBounds::new(2.0, 1.0)),
        Err("k_min_nm_per_rad")
    );
    assert_eq!(
        field(StiffnessBounds::new(1.0, f64::INFINITY)),
        Err("k_max_nm_per_rad")
    );
    let e = PreloadBounds::new(0.5, -0.5)
        .map(|_| ())
        .map_err(|e| e.field);
    assert_eq!(e, Err("q_e_min_rad"));
    let e = PreloadBounds::new(0.0, f64::NAN)
        .map(|_| ())
        .map_err(|e| e.field);
    assert_eq!(e, Err("q_e_max_rad"));
    // Bounds built by hand are checked too.
    let raw = StiffnessBounds {
        k_min_nm_per_rad: 0.0,
        k_max_nm_per_rad: 1.0,
    };
    let sea = SeaCoefficients {
        f_s: 1.0,
        g_s: -1.0,
        ..SeaCoefficients::default()
    };
    assert_eq!(
        sea_j2_optimum(&sea, raw).map_err(|e| e.field),
        Err("k_min_nm_per_rad")
    );
    let bad = SeaCoefficients {
        c_s: f64::NAN,
        ..sea
    };
    assert_eq!(
        sea_j1_optimum(&bad, wide()).map_err(|e| e.field),
        Err("c_s")
    );
    let bad = SeaCoefficients {
        h_s: f64::INFINITY,
        ..sea
    };
    assert_eq!(
        sea_j2_optimum(&bad, wide()).map_err(|e| e.field),
        Err("h_s")
    );
    let pea = PeaCoefficients {
        m_p: f64::NAN,
        ..PeaCoefficients::default()
    };
    assert_eq!(
        pea_optimum(&pea, Cost::SquaredTorque, wide(), wide_e()).map_err(|e| e.field),
        Err("m_p")
    );
    let raw_e = PreloadBounds {
        q_e_min_rad: 1.0,
        q_e_max_rad: 0.0,
    };
    assert_eq!(
        pea_optimum(
            &PeaCoefficients::default(),
            Cost::SquaredPower,
            wide(),
            raw_e
        )
        .map_err(|e| e.field),
        Err("q_e_min_rad")
    );
    // Closed forms and the nonlinear search.
    let t = Task {
        amplitude_rad: 0.0,
        ..TASK
    };
    assert_eq!(
        pea_j2_single_joint(&JOINT.joint(), &t.sinusoid()).map_err(|e| e.field),
        Err("amplitude_rad")
    );
    let j = TestJoint {
        inertia_kg_m2: -1.0,
        ..JOINT
    };
    assert_eq!(
        pea_j1_single_joint(&j.joint(), &TASK.sinusoid()).map_err(|e| e.field),
        Err("inertia_kg_m2")
    );
    let s = Sampled::new(&JOINT, &TASK, 50);
    let mut cy = s.cycle();
    let spring = LinearSpring::new(0.1, 1.0).expect("ok");
    assert_eq!(
        sea_nonlinear_optimum(&spring, &cy, 0.1, Cost::SquaredTorque, 2).map_err(|e| e.field),
        Err("grid_points")
    );
    assert_eq!(
        sea_nonlinear_optimum(&spring, &cy, 0.0, Cost::SquaredTorque, 5).map_err(|e| e.field),
        Err("motor_inertia_kg_m2")
    );
    cy.f_ddot_nm_per_sec2 = &s.fdd[..10];
    assert_eq!(
        pea_nonlinear_optimum(&spring, 0.0, &cy, Cost::SquaredTorque, 5).map_err(|e| e.field),
        Err("f_ddot_nm_per_sec2")
    );
    // A degenerate PEA (no motion: every coefficient 0) falls back to a corner, no panic.
    let o = pea_optimum(
        &PeaCoefficients::default(),
        Cost::SquaredPower,
        wide(),
        wide_e(),
    )
    .expect("valid");
    assert_eq!(
        (o.case, o.cost, o.saving_fraction),
        (PeaCase::Corner, 0.0, 0.0)
    );
}
