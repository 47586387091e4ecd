extern crate std;
use super::*;
use crate::control::energy::spectral::open_cycle;
use crate::control::energy::trajectory::{FourierSeries, Sinusoid};
use nalgebra::Complex;
use std::vec;
use std::vec::Vec;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// The mod.rs tests' joint: `q = B + A sin ωt`, `f = M q̈ + mgL cos q`.
fn gravity_joint() -> (SingleJoint, Sinusoid) {
    (
        SingleJoint::new(0.00135, 0.13, 0.0).expect("valid"),
        Sinusoid::new(0.3, 0.7, 4.5, 0.0).expect("valid"),
    )
}

#[test]
fn the_costs_of_the_accumulated_coefficients_are_the_direct_integrals() {
    // The mod.rs tests' direct definitions: J₁ = ∫(τθ̇)², J₂ = ∫τ² with θ = f/K + q (eq. (41))
    // and τ = J_m θ̈ + f (eq. (40) with (39)) for the SEA, τ = f + K(q − q_e) (eq. (26)) for the
    // PEA, summed on the same grid.
    let (joint, tr) = gravity_joint();
    let jm = 1e-5;
    let n = 512;
    let (sea, pea) = single_joint_coefficients(&joint, &tr, jm, None, n).expect("ok");
    let t = tr.period_secs();
    assert!(rel(pea.period_secs, t) < 1e-14);
    let dt = t / n as f64;
    for k in [0.05, 0.3, 2.0, 50.0] {
        let (mut j1, mut j2) = (0.0, 0.0);
        for i in 0..n {
            let d = tr.at(i as f64 * dt);
            let id = joint.inverse_dynamics(&d);
            let theta_d = id.fd / k + d.qd;
            let tau = jm * (id.fdd / k + d.qdd) + id.f;
            j1 += (tau * theta_d).powi(2) * dt;
            j2 += tau * tau * dt;
        }
        assert!(rel(sea.j1(k), j1) < 1e-10, "{k}: {} vs {j1}", sea.j1(k));
        assert!(rel(sea.j2(k), j2) < 1e-10, "{k}");
    }
    for (k, e) in [(0.0, 0.0), (0.1, 0.4), (1.5, -0.2)] {
        let (mut j1, mut j2) = (0.0, 0.0);
        for i in 0..n {
            let d = tr.at(i as f64 * dt);
            let tau = joint.inverse_dynamics(&d).f + k * (d.q - e);
            j1 += (tau * d.qd).powi(2) * dt;
            j2 += tau * tau * dt;
        }
        assert!(rel(pea.j1(k, e), j1) < 1e-10, "{k} {e}");
        assert!(rel(pea.j2(k, e), j2) < 1e-10, "{k} {e}");
    }
    // The buffer path (one tight loop, sums scaled by dt at the end) agrees with the analytic
    // path (push per sample).
    let mut b: [Vec<f64>; 6] = core::array::from_fn(|_| vec![0.0; n]);
    for i in 0..n {
        let d = tr.at(i as f64 * dt);
        let id = joint.inverse_dynamics(&d);
        for (buf, x) in b.iter_mut().zip([d.q, d.qd, d.qdd, id.f, id.fd, id.fdd]) {
            buf[i] = x;
        }
    }
    let (gs, gp) =
        cycle_coefficients(0, jm, None, t, &b[0], &b[1], &b[2], &b[3], &b[4], &b[5]).expect("ok");
    let sv = |c: &SeaCoefficients| [c.a_s, c.b_s, c.c_s, c.d_s, c.e_s, c.f_s, c.g_s, c.h_s];
    let pv = |c: &PeaCoefficients| {
        [
            c.period_secs,
            c.a_p,
            c.b_p,
            c.c_p,
            c.d_p,
            c.e_p,
            c.f_p,
            c.h_p,
            c.i_p,
            c.l_p,
            c.m_p,
            c.n_p,
        ]
    };
    for (g, e) in sv(&gs)
        .into_iter()
        .zip(sv(&sea))
        .chain(pv(&gp).into_iter().zip(pv(&pea)))
    {
        assert!((g - e).abs() <= 1e-12 * e.abs().max(1e-9), "{g} vs {e}");
    }
    // A NaN or a torque beyond the limit in the buffers is found at its sample.
    let mut bad = b[4].clone();
    bad[37] = f64::NAN;
    assert_eq!(
        cycle_coefficients(1, jm, None, t, &b[0], &b[1], &b[2], &b[3], &bad, &b[5]),
        Err(EnergyError::NonFinite {
            quantity: "fd",
            joint: 1,
            sample: 37
        })
    );
    let mut big = b[3].clone();
    big[100] = 7.0;
    assert_eq!(
        cycle_coefficients(1, jm, Some(5.0), t, &b[0], &b[1], &b[2], &big, &b[4], &b[5]),
        Err(EnergyError::TorqueLimit {
            joint: 1,
            sample: 100,
            torque_nm: 7.0,
            limit_nm: 5.0
        })
    );
}

/// The closed forms for `q = A sin ωt`, `f = M q̈` (no gravity, no damping, `B = 0`): with
/// `s c = ½ sin 2ωt`, `∫s² = ∫c² = T/2`, `∫s²c² = T/8`,
/// `a = −J_m M²A²ω⁷ sc`, `b = (2J_m M + M²)A²ω⁵ sc`, `c = −(J_m + M)A²ω³ sc`.
#[test]
fn a_linear_joint_has_the_closed_form_coefficients() {
    let (a, w, m, jm) = (0.7, 4.5, 0.00135, 3e-4);
    let joint = SingleJoint::new(m, 0.0, 0.0).expect("valid");
    let tr = Sinusoid::new(0.0, a, w, 0.0).expect("valid");
    let t = core::f64::consts::TAU / w;
    let (a2, a4, t8) = (a * a, a.powi(4), t / 8.0);
    let (ka, kb, kc) = (-jm * m * m, 2.0 * jm * m + m * m, -(jm + m));
    let sea_expected = SeaCoefficients {
        a_s: ka * ka * a4 * w.powi(14) * t8,
        b_s: 2.0 * ka * kb * a4 * w.powi(12) * t8,
        c_s: (2.0 * ka * kc + kb * kb) * a4 * w.powi(10) * t8,
        d_s: 2.0 * kb * kc * a4 * w.powi(8) * t8,
        e_s: kc * kc * a4 * w.powi(6) * t8,
        f_s: jm * jm * m * m * a2 * w.powi(8) * t / 2.0,
        g_s: -jm * m * (jm + m) * a2 * w.powi(6) * t,
        h_s: (jm + m).powi(2) * a2 * w.powi(4) * t / 2.0,
    };
    let pea_expected = PeaCoefficients {
        period_secs: t,
        a_p: m * m * a4 * w.powi(6) * t8,
        b_p: 0.0,
        c_p: -m * a4 * w.powi(4) * t / 4.0,
        d_p: a2 * w * w * t / 2.0,
        e_p: 0.0,
        f_p: a4 * w * w * t8,
        h_p: 0.0,
        i_p: -m * a2 * w * w * t,
        l_p: a2 * t / 2.0,
        m_p: 0.0,
        n_p: m * m * a2 * w.powi(4) * t / 2.0,
    };
    // Every integrand is a trigonometric polynomial of degree ≤ 4: 8 samples are exact.
    for n in [8, 9, 64] {
        let (sea, pea) = single_joint_coefficients(&joint, &tr, jm, None, n).expect("ok");
        let s = |c: &SeaCoefficients| [c.a_s, c.b_s, c.c_s, c.d_s, c.e_s, c.f_s, c.g_s, c.h_s];
        for (i, (g, e)) in s(&sea).iter().zip(s(&sea_expected)).enumerate() {
            assert!(rel(*g, e) < 1e-12, "n = {n}, SEA {i}: {g} vs {e}");
        }
        let p = |c: &PeaCoefficients| {
            [
                c.period_secs,
                c.a_p,
                c.b_p,
                c.c_p,
                c.d_p,
                c.e_p,
                c.f_p,
                c.h_p,
                c.i_p,
                c.l_p,
                c.m_p,
                c.n_p,
            ]
        };
        let scale = p(&pea_expected).iter().fold(0.0f64, |s, x| s.max(x.abs()));
        for (i, (g, e)) in p(&pea).iter().zip(p(&pea_expected)).enumerate() {
            if e == 0.0 {
                assert!(g.abs() < 1e-15 * scale, "n = {n}, PEA {i}: {g}");
            } else {
                assert!(rel(*g, e) < 1e-12, "n = {n}, PEA {i}: {g} vs {e}");
            }
        }
        // eq. (48): K̂ = −2F/G = J_m M ω²/(J_m + M); Table 1's PEA J₁ K̂ = Mω² (resonance).
        let k48 = -2.0 * sea.f_s / sea.g_s;
        assert!(rel(k48, jm * m * w * w / (jm + m)) < 1e-12, "{k48}");
        let kp = (pea.b_p * pea.e_p - 2.0 * pea.c_p * pea.d_p)
            / (4.0 * pea.d_p * pea.f_p - pea.e_p * pea.e_p);
        assert!(rel(kp, m * w * w) < 1e-12, "{kp}");
    }
}

#[test]
fn the_periodic_rectangle_rule_converges_spectrally() {
    // With gravity the integrands hold every harmonic (cos(B + A sin ωt)); the error against a
    // 4096-sample reference falls faster than any power of n.
    let (joint, tr) = gravity_joint();
    let jm = 1e-5;
    let reference = single_joint_coefficients(&joint, &tr, jm, None, 4096)
        .expect("ok")
        .0;
    let err = |n: usize| {
        let c = single_joint_coefficients(&joint, &tr, jm, None, n)
            .expect("ok")
            .0;
        [
            rel(c.a_s, reference.a_s),
            rel(c.c_s, reference.c_s),
            rel(c.f_s, reference.f_s),
            rel(c.g_s, reference.g_s),
            rel(c.h_s, reference.h_s),
        ]
        .into_iter()
        .fold(0.0, f64::max)
    };
    let errors: Vec<f64> = [8usize, 12, 16, 24, 32].into_iter().map(err).collect();
    std::eprintln!("rectangle-rule errors at n = 8, 12, 16, 24, 32: {errors:?}");
    assert!(errors[0] > 1e-6, "8 samples alias: {errors:?}");
    for w in errors.windows(2) {
        assert!(w[1] < 0.1 * w[0] || w[1] < 1e-13, "{errors:?}");
    }
    assert!(errors[4] < 1e-12, "{errors:?}");
    // The left rectangle rule on a grid that is not one period is only first order: half a
    // sample more is visible.
    let mut acc = CoefficientAccumulator::new(0, jm, None).expect("ok");
    let n = 1024;
    let dt = tr.period_secs() / (n as f64 - 0.5);
    for i in 0..n {
        let d = tr.at(i as f64 * dt);
        let id = joint.inverse_dynamics(&d);
        let s = CycleSample {
            q: d.q,
            qd: d.qd,
            qdd: d.qdd,
            f: id.f,
            fd: id.fd,
            fdd: id.fdd,
        };
        acc.push(&s, dt).expect("ok");
    }
    assert!(rel(acc.finish().expect("ok").0.h_s, reference.h_s) > 1e-5);
}

#[test]
fn torque_beyond_the_limit_is_refused_naming_joint_sample_and_value() {
    let (joint, tr) = gravity_joint();
    let n = 64;
    let dt = tr.period_secs() / n as f64;
    let f: Vec<f64> = (0..n)
        .map(|i| joint.inverse_dynamics(&tr.at(i as f64 * dt)).f)
        .collect();
    let peak = f.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    // Within the limit: fine.
    assert!(single_joint_coefficients(&joint, &tr, 1e-5, Some(peak * 1.0001), n).is_ok());
    let limit = 0.9 * peak;
    let first = f.iter().position(|x| x.abs() > limit).expect("exceeds");
    assert_eq!(
        single_joint_coefficients(&joint, &tr, 1e-5, Some(limit), n),
        Err(EnergyError::TorqueLimit {
            joint: 0,
            sample: first,
            torque_nm: f[first],
            limit_nm: limit
        })
    );
    let mut acc = CoefficientAccumulator::new(3, 1e-5, Some(0.01)).expect("ok");
    let s = CycleSample {
        f: -0.02,
        ..CycleSample::default()
    };
    acc.push(&CycleSample::default(), 0.1).expect("ok");
    assert_eq!(
        acc.push(&s, 0.1),
        Err(EnergyError::TorqueLimit {
            joint: 3,
            sample: 1,
            torque_nm: -0.02,
            limit_nm: 0.01
        })
    );
    assert_eq!(acc.samples(), 1, "a refused sample is not summed");
}

#[test]
fn bad_input_is_refused() {
    let (joint, tr) = gravity_joint();
    assert_eq!(
        single_joint_coefficients(&joint, &tr, 1e-5, None, 7),
        Err(EnergyError::TooFewSamples { samples: 7, min: 8 })
    );
    let x = [0.0; 8];
    let y = [0.0; 9];
    assert_eq!(
        cycle_coefficients(0, 1e-5, None, 1.0, &x, &x, &x, &x, &y, &x),
        Err(EnergyError::LengthMismatch {
            buffer: "fd",
            len: 9,
            expected: 8
        })
    );
    assert!(matches!(
        cycle_coefficients(0, 1e-5, None, 0.0, &x, &x, &x, &x, &x, &x),
        Err(EnergyError::Config(ConfigError {
            field: "period_secs",
            ..
        }))
    ));
    assert!(matches!(
        cycle_coefficients(0, -1.0, None, 1.0, &x, &x, &x, &x, &x, &x),
        Err(EnergyError::Config(ConfigError {
            field: "motor_inertia_kg_m2",
            ..
        }))
    ));
    assert!(matches!(
        CoefficientAccumulator::new(0, 1e-5, Some(0.0)),
        Err(ConfigError {
            field: "torque_limit_nm",
            ..
        })
    ));
    let mut acc = CoefficientAccumulator::new(2, 1e-5, None).expect("ok");
    for _ in 0..7 {
        acc.push(&CycleSample::default(), 0.1).expect("ok");
    }
    assert_eq!(
        acc.finish(),
        Err(EnergyError::TooFewSamples { samples: 7, min: 8 })
    );
    assert_eq!(
        acc.push(
            &CycleSample {
                fdd: f64::INFINITY,
                ..CycleSample::default()
            },
            0.1
        ),
        Err(EnergyError::NonFinite {
            quantity: "fdd",
            joint: 2,
            sample: 7
        })
    );
    assert!(matches!(
        acc.push(&CycleSample::default(), 0.0),
        Err(EnergyError::Config(ConfigError {
            field: "dt_secs",
            ..
        }))
    ));
}

/// A reproducible uniform noise of standard deviation `sigma` (xorshift64*).
struct Noise(u64);
impl Noise {
    fn next(&mut self, sigma: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64;
        (2.0 * u - 1.0) * sigma * libm::sqrt(3.0)
    }
}

#[test]
fn model_free_coefficients_from_a_noisy_torque_are_close_to_the_noise_free_ones() {
    // §3.6.1: the torque f_a(t) measured over one closed cycle (n + 1 samples), 1 % noise.
    let joint = SingleJoint::new(0.00135, 0.13, 0.002).expect("valid");
    let tr = FourierSeries::new(1.4, 0.3, &[0.5, -0.1], &[0.2, 0.15]).expect("ok");
    let (jm, n, cutoff) = (1e-5, 1024usize, 6usize);
    let t = tr.period_secs();
    let exact = single_joint_coefficients(&joint, &tr, jm, None, n).expect("ok");
    let clean: Vec<f64> = (0..=n)
        .map(|i| joint.inverse_dynamics(&tr.at(i as f64 * t / n as f64)).f)
        .collect();
    let peak = clean.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15);
    let noisy: Vec<f64> = clean.iter().map(|x| x + noise.next(0.01 * peak)).collect();

    let mut tw = vec![Complex::new(0.0, 0.0); n];
    let mut ws = vec![Complex::new(0.0, 0.0); 3 * n];
    let mut sd = SpectralDifferentiator::new(&mut tw, &mut ws).expect("ok");
    let (mut f, mut fd, mut fdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);

    // Noise-free, the model-free path reproduces the model's coefficients.
    let open = open_cycle("f_a", &clean, 1e-12).expect("periodic");
    let (sea0, pea0) =
        model_free_coefficients(&mut sd, &tr, 40, open, jm, None, &mut f, &mut fd, &mut fdd)
            .expect("ok");
    assert!(rel(sea0.f_s, exact.0.f_s) < 1e-9 && rel(sea0.g_s, exact.0.g_s) < 1e-9);
    assert!(rel(sea0.a_s, exact.0.a_s) < 1e-9 && rel(pea0.n_p, exact.1.n_p) < 1e-9);

    // Noisy: a record whose end misses its start by more than the tolerance is refused.
    assert!(matches!(
        open_cycle("f_a", &noisy, 1e-6),
        Err(EnergyError::NotPeriodic { signal: "f_a", .. })
    ));
    let open = open_cycle("f_a", &noisy, 0.05 * peak).expect("within the noise");
    let (sea, pea) = model_free_coefficients(
        &mut sd, &tr, cutoff, open, jm, None, &mut f, &mut fd, &mut fdd,
    )
    .expect("ok");
    let (es, ep) = exact;
    // eq. (48)'s K̂ = −2F/G and Table 1's PEA J₂ stationary point, by the fixed point of the
    // mod.rs test.
    let k48 = |c: &SeaCoefficients| -2.0 * c.f_s / c.g_s;
    let pea_j2 = |c: &PeaCoefficients| {
        let (mut k, mut e) = (0.1, 0.3);
        for _ in 0..500 {
            k = (e * c.h_p - c.i_p) / (2.0 * (e * e * c.period_secs + c.l_p - e * c.m_p));
            e = (c.h_p + k * c.m_p) / (2.0 * k * c.period_secs);
        }
        (k, e)
    };
    for (name, g, e) in [
        ("A_S", sea.a_s, es.a_s),
        ("C_S", sea.c_s, es.c_s),
        ("E_S", sea.e_s, es.e_s),
        ("F_S", sea.f_s, es.f_s),
        ("G_S", sea.g_s, es.g_s),
        ("H_S", sea.h_s, es.h_s),
        ("A_P", pea.a_p, ep.a_p),
        ("N_P", pea.n_p, ep.n_p),
        ("K̂ (48)", k48(&sea), k48(&es)),
        ("K̂ PEA J₂", pea_j2(&pea).0, pea_j2(&ep).0),
        ("q̂_e PEA J₂", pea_j2(&pea).1, pea_j2(&ep).1),
        ("J₂(K̂)", sea.j2(k48(&sea)), es.j2(k48(&es))),
    ] {
        std::eprintln!("model-free {name}: {:.3} %", 100.0 * rel(g, e));
        assert!(
            rel(g, e) < 0.03,
            "{name}: {g} vs {e} ({:.2} %)",
            100.0 * rel(g, e)
        );
    }
    // On a coarse grid of m = 32 > 4 max(H = 6, Q = 2) samples the same integrals, exactly.
    let mut tw_c = vec![Complex::new(0.0, 0.0); 32];
    let mut ws_c = vec![Complex::new(0.0, 0.0); 96];
    let mut coarse = SpectralDifferentiator::new(&mut tw_c, &mut ws_c).expect("ok");
    let (mut fc, mut fdc, mut fddc) = (vec![0.0; 32], vec![0.0; 32], vec![0.0; 32]);
    let (sea_c, pea_c) = model_free_coefficients_resampled(
        &mut sd,
        &mut coarse,
        &tr,
        cutoff,
        open,
        jm,
        None,
        &mut fc,
        &mut fdc,
        &mut fddc,
    )
    .expect("ok");
    for (g, e) in [
        (sea_c.a_s, sea.a_s),
        (sea_c.b_s, sea.b_s),
        (sea_c.c_s, sea.c_s),
        (sea_c.d_s, sea.d_s),
        (sea_c.e_s, sea.e_s),
        (sea_c.f_s, sea.f_s),
        (sea_c.g_s, sea.g_s),
        (sea_c.h_s, sea.h_s),
        (pea_c.a_p, pea.a_p),
        (pea_c.c_p, pea.c_p),
        (pea_c.f_p, pea.f_p),
        (pea_c.i_p, pea.i_p),
        (pea_c.n_p, pea.n_p),
        (pea_c.period_secs, pea.period_secs),
    ] {
        assert!(rel(g, e) < 1e-10, "coarse {g} vs fine {e}");
    }
    // Too coarse a grid for the cut-off is refused.
    let mut tw_s = vec![Complex::new(0.0, 0.0); 12];
    let mut ws_s = vec![Complex::new(0.0, 0.0); 36];
    let mut small = SpectralDifferentiator::new(&mut tw_s, &mut ws_s).expect("ok");
    let (mut a, mut b, mut c) = ([0.0; 12], [0.0; 12], [0.0; 12]);
    assert!(matches!(
        sd.resampled_derivatives(&mut small, t, 6, open, &mut a, &mut b, &mut c),
        Err(EnergyError::Config(ConfigError {
            field: "cutoff_harmonic",
            value: 6.0,
            ..
        }))
    ));
    // Without the low-pass the noise, amplified by ν² in f̈, swamps F_S.
    let (raw, _) = model_free_coefficients(
        &mut sd,
        &tr,
        n / 2,
        open,
        jm,
        None,
        &mut f,
        &mut fd,
        &mut fdd,
    )
    .expect("ok");
    std::eprintln!(
        "model-free F_S without low-pass: {:.1} % off",
        100.0 * rel(raw.f_s, es.f_s)
    );
    assert!(rel(raw.f_s, es.f_s) > 1.0, "{} vs {}", raw.f_s, es.f_s);
}
