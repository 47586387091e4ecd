//! The LQRs against closed forms and independent computations: the scalar and double-integrator
//! CAREs in closed form; the CARE residual, the gain, the closed-loop eigenvalues (against the
//! power sums `tr((A − BK)^k) = Σ λ^k`, Newton's identities) on pseudo-random systems of every
//! size; the continuous sweep against the steady state, a fine-step reference and an
//! independent matrix integration with the exact `A(t)`; the discrete recursion against the
//! discrete ARE and against the continuous sweep on the model layer's exact discretization of
//! a qbmove joint; and the typed errors.

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

extern crate std;

use std::println;
use std::string::ToString;
use std::vec;
use std::vec::Vec;

use nalgebra::{Matrix2, SVector, Vector2};

use super::*;
use crate::model::actuation::Actuation;
use crate::model::discrete::JointModel;
use crate::model::joint::JointParams;
use crate::model::spring::QbmoveSpring;

/// A deterministic pseudo-random sequence (64-bit LCG, top bits), uniform in `[-1, 1)`.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A pseudo-random system `(A, B, Q, R)`, row-major: `A` uniform entries plus `shift·I`
/// (unstable for `shift > 0`), `Q = CᵀC` with `C` of `rank_q × n`, `R = MMᵀ + I/2`.
fn system(
    rng: &mut Lcg,
    n: usize,
    m: usize,
    shift: f64,
    rank_q: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut a: Vec<f64> = (0..n * n).map(|_| rng.next()).collect();
    for i in 0..n {
        a[i * n + i] += shift;
    }
    let b: Vec<f64> = (0..n * m).map(|_| rng.next()).collect();
    let c: Vec<f64> = (0..rank_q * n).map(|_| rng.next()).collect();
    let mut q = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            for k in 0..rank_q {
                q[i * n + j] += c[k * n + i] * c[k * n + j];
            }
        }
    }
    let mm: Vec<f64> = (0..m * m).map(|_| rng.next()).collect();
    let mut r = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                r[i * m + j] += mm[i * m + k] * mm[j * m + k];
            }
        }
        r[i * m + i] += 0.5;
    }
    (a, b, q, r)
}

fn matmul(x: &[f64], y: &[f64], r: usize, k: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for j in 0..c {
            for l in 0..k {
                out[i * c + j] += x[i * k + l] * y[l * c + j];
            }
        }
    }
    out
}

fn transpose(x: &[f64], r: usize, c: usize) -> Vec<f64> {
    let mut out = vec![0.0; r * c];
    for i in 0..r {
        for j in 0..c {
            out[j * r + i] = x[i * c + j];
        }
    }
    out
}

/// `[1.234e-5, …]`.
fn exps(x: &[f64]) -> std::string::String {
    let parts: Vec<std::string::String> = x.iter().map(|v| std::format!("{v:.3e}")).collect();
    std::format!("[{}]", parts.join(", "))
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn flat_k(l: &Lqr) -> Vec<f64> {
    (0..l.inputs()).flat_map(|i| l.k_row(i).to_vec()).collect()
}

fn flat_s(l: &Lqr) -> Vec<f64> {
    (0..l.states()).flat_map(|i| l.s_row(i).to_vec()).collect()
}

/// The CARE residual relative to the rounding of its terms,
/// `‖Res‖_F / (‖Q‖_F + 2‖A‖_F‖S‖_F + ‖G‖_F‖S‖_F²)`, computed here from the returned `S` alone.
fn care_relative_residual(
    n: usize,
    m: usize,
    a: &[f64],
    b: &[f64],
    q: &[f64],
    r: &[f64],
    s: &[f64],
) -> f64 {
    // G = B R⁻¹ Bᵀ, R⁻¹ by Gauss-Jordan (not the crate's Cholesky).
    let rinv = invert(r, m);
    let g = matmul(&matmul(b, &rinv, n, m, m), &transpose(b, n, m), n, m, n);
    let sa = matmul(s, a, n, n, n);
    let ats = transpose(&sa, n, n);
    let sgs = matmul(&matmul(s, &g, n, n, n), s, n, n, n);
    let res: Vec<f64> = (0..n * n).map(|i| ats[i] + sa[i] - sgs[i] + q[i]).collect();
    norm(&res) / (norm(q) + 2.0 * norm(a) * norm(s) + norm(&g) * norm(s) * norm(s))
}

/// `X⁻¹` by Gauss-Jordan with partial pivoting (test-side, independent of the crate's LU).
fn invert(x: &[f64], n: usize) -> Vec<f64> {
    let mut a = x.to_vec();
    let mut inv = vec![0.0; n * n];
    for i in 0..n {
        inv[i * n + i] = 1.0;
    }
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs()))
            .unwrap_or(c);
        for j in 0..n {
            a.swap(c * n + j, p * n + j);
            inv.swap(c * n + j, p * n + j);
        }
        let d = a[c * n + c];
        for j in 0..n {
            a[c * n + j] /= d;
            inv[c * n + j] /= d;
        }
        for i in 0..n {
            if i != c {
                let f = a[i * n + c];
                for j in 0..n {
                    a[i * n + j] -= f * a[c * n + j];
                    inv[i * n + j] -= f * inv[c * n + j];
                }
            }
        }
    }
    inv
}

/// `max_k |tr(M^k) − Σ λ^k| / (n ‖M‖_F^k)` for `k = 1 … n`: zero iff the eigenvalues have
/// the characteristic polynomial of `M` (Newton's identities), to rounding.
fn power_sum_mismatch(mat: &[f64], n: usize, e: &[(f64, f64)]) -> f64 {
    let nf = norm(mat);
    let mut p = mat.to_vec();
    let mut worst = 0.0_f64;
    let mut pw: Vec<(f64, f64)> = e.to_vec();
    for k in 1..=n {
        let tr: f64 = (0..n).map(|i| p[i * n + i]).sum();
        let (sr, si): (f64, f64) = pw.iter().fold((0.0, 0.0), |s, z| (s.0 + z.0, s.1 + z.1));
        let scale = n as f64 * nf.powi(k as i32);
        worst = worst.max(((tr - sr).abs() + si.abs()) / scale);
        p = matmul(&p, mat, n, n, n);
        for (z, l) in pw.iter_mut().zip(e) {
            *z = (z.0 * l.0 - z.1 * l.1, z.0 * l.1 + z.1 * l.0);
        }
    }
    worst
}

// ---------------------------------------------------------------------------------------------
// Steady state

#[test]
fn scalar_lqr_has_the_closed_form() {
    for &(a, b, q, r) in &[
        (0.0_f64, 1.0_f64, 1.0_f64, 1.0_f64),
        (2.0, 0.5, 3.0, 0.2),
        (-1.5, -2.0, 0.7, 4.0),
        (5.0, 1.0, 0.0, 1.0),
        (-3.0, 1.0, 0.0, 1.0),
    ] {
        let s_exact = (a + (a * a + b * b * q / r).sqrt()) * r / (b * b);
        let l = lqr(1, 1, &[a], &[b], &[q], &[r]).expect("scalar LQR");
        let s = l.s_row(0)[0];
        let k = l.k_row(0)[0];
        assert!(
            (s - s_exact).abs() <= 1e-13 * s_exact.abs().max(1.0),
            "a={a}: S = {s}, exact {s_exact}"
        );
        assert!((k - b * s_exact / r).abs() <= 1e-13 * (b * s_exact / r).abs().max(1.0));
        let pole = a - b * k;
        let exact_pole = -(a * a + b * b * q / r).sqrt();
        assert!((l.eigenvalues()[0].0 - exact_pole).abs() <= 1e-12 * exact_pole.abs());
        assert_eq!(l.eigenvalues()[0].1, 0.0);
        assert!((pole - exact_pole).abs() <= 1e-12 * exact_pole.abs());
    }
}

#[test]
fn double_integrator_has_the_closed_form() {
    let l = lqr(
        2,
        1,
        &[0.0, 1.0, 0.0, 0.0],
        &[0.0, 1.0],
        &[1.0, 0.0, 0.0, 1.0],
        &[1.0],
    )
    .expect("double integrator");
    let r3 = 3.0_f64.sqrt();
    let s = flat_s(&l);
    let k = flat_k(&l);
    for (got, want) in s.iter().zip([r3, 1.0, 1.0, r3]) {
        assert!((got - want).abs() <= 1e-14, "S = {s:?}");
    }
    for (got, want) in k.iter().zip([1.0, r3]) {
        assert!((got - want).abs() <= 1e-14, "K = {k:?}");
    }
    // Poles of s² + √3 s + 1: −√3/2 ± i/2, sorted (re, −im) first.
    let e = l.eigenvalues();
    assert!(
        (e[0].0 + r3 / 2.0).abs() < 1e-14 && (e[0].1 + 0.5).abs() < 1e-14,
        "{e:?}"
    );
    assert!(
        (e[1].0 + r3 / 2.0).abs() < 1e-14 && (e[1].1 - 0.5).abs() < 1e-14,
        "{e:?}"
    );
    assert!(l.relative_residual() < 1e-15);
}

#[test]
fn every_size_solves_the_care_with_a_stable_closed_loop() {
    let mut rng = Lcg(0x5eed);
    let mut worst_res = 0.0_f64;
    let mut worst_eig = 0.0_f64;
    let mut worst_k = 0.0_f64;
    for n in 1..=MAX_STATES {
        for m in 1..=MAX_INPUTS {
            for (shift, rank_q) in [(0.0, n), (0.8, n), (-0.3, 1)] {
                let (a, b, q, r) = system(&mut rng, n, m, shift, rank_q);
                let l = lqr(n, m, &a, &b, &q, &r)
                    .unwrap_or_else(|e| panic!("n={n} m={m} shift={shift}: {e}"));
                let s = flat_s(&l);
                let k = flat_k(&l);
                let res = care_relative_residual(n, m, &a, &b, &q, &r, &s);
                assert!(res <= 1e-10, "n={n} m={m}: relative residual {res}");
                assert!(
                    l.relative_residual() <= 1e-13,
                    "n={n} m={m}: {}",
                    l.relative_residual()
                );
                // S symmetric, K = R⁻¹BᵀS.
                for i in 0..n {
                    for j in 0..n {
                        assert_eq!(s[i * n + j], s[j * n + i]);
                    }
                }
                let k_ref = matmul(
                    &invert(&r, m),
                    &matmul(&transpose(&b, n, m), &s, m, n, n),
                    m,
                    m,
                    n,
                );
                let dk: Vec<f64> = k.iter().zip(&k_ref).map(|(x, y)| x - y).collect();
                worst_k = worst_k.max(norm(&dk) / norm(&k_ref));
                assert!(norm(&dk) <= 1e-10 * norm(&k_ref), "n={n} m={m}: K ≠ R⁻¹BᵀS");
                // E: stable, sorted, and the eigenvalues of A − BK.
                let bk = matmul(&b, &k, n, m, n);
                let acl: Vec<f64> = a.iter().zip(&bk).map(|(x, y)| x - y).collect();
                let e = l.eigenvalues();
                assert_eq!(e.len(), n);
                assert!(e.iter().all(|z| z.0 < 0.0), "n={n} m={m}: {e:?}");
                assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
                let mis = power_sum_mismatch(&acl, n, e);
                worst_eig = worst_eig.max(mis);
                assert!(mis <= 1e-10, "n={n} m={m}: power sums off by {mis}");
                worst_res = worst_res.max(res);
            }
        }
    }
    println!(
        "96 systems (n 1..8 × m 1..4 × 3): worst CARE residual {worst_res:.2e}, \
         K vs R⁻¹BᵀS {worst_k:.2e}, eigenvalue power sums {worst_eig:.2e}"
    );
}

#[test]
fn bad_steady_state_inputs_are_named_errors() {
    let a2 = [0.0, 1.0, 0.0, 0.0];
    let b2 = [0.0, 1.0];
    let q2 = [1.0, 0.0, 0.0, 1.0];
    let too_big = [0.0; 81];
    assert_eq!(
        lqr(9, 1, &too_big, &[0.0; 9], &too_big, &[1.0]),
        Err(LqrError::Size {
            field: "states",
            value: 9,
            min: 1,
            max: 8
        })
    );
    assert_eq!(
        lqr(2, 5, &a2, &[0.0; 10], &q2, &[0.0; 25]).map(|_| ()),
        Err(LqrError::Size {
            field: "inputs",
            value: 5,
            min: 1,
            max: 4
        })
    );
    assert!(matches!(
        lqr(0, 1, &[], &[], &[], &[1.0]),
        Err(LqrError::Size {
            field: "states",
            value: 0,
            ..
        })
    ));
    assert_eq!(
        lqr(2, 1, &a2, &[0.0, 1.0, 2.0], &q2, &[1.0]).map(|_| ()),
        Err(LqrError::Length {
            field: "b",
            expected: 2,
            actual: 3
        })
    );
    assert_eq!(
        lqr(2, 1, &[0.0, 1.0, f64::NAN, 0.0], &b2, &q2, &[1.0])
            .map(|_| ())
            .map_err(|e| e.to_string()),
        Err("a[1][0] = NaN is not finite".to_string())
    );
    let e = lqr(2, 1, &a2, &b2, &[1.0, 0.5, 0.0, 1.0], &[1.0]).map(|_| ());
    assert!(
        matches!(
            e,
            Err(LqrError::NotSymmetric {
                field: "q",
                row: 0,
                col: 1,
                ..
            })
        ),
        "{e:?}"
    );
    let e = lqr(2, 1, &a2, &b2, &q2, &[0.0]).map(|_| ());
    assert!(
        matches!(e, Err(LqrError::NotPositiveDefinite { field: "r", .. })),
        "{e:?}"
    );
    let e = lqr(2, 1, &a2, &b2, &q2, &[-1.0]).map(|_| ());
    assert!(
        matches!(e, Err(LqrError::NotPositiveDefinite { field: "r", .. })),
        "{e:?}"
    );
    // Q = [[1, 2], [2, 1]] has eigenvalue −1.
    let e = lqr(2, 1, &a2, &b2, &[1.0, 2.0, 2.0, 1.0], &[1.0]).map(|_| ());
    match e {
        Err(LqrError::NotPositiveSemidefinite {
            field: "q",
            min_eigenvalue,
            ..
        }) => {
            assert!((min_eigenvalue + 1.0).abs() < 1e-14)
        }
        other => panic!("{other:?}"),
    }
    // An unstable mode (λ = 1) the input cannot reach.
    let e = lqr(2, 1, &[1.0, 0.0, 0.0, -1.0], &b2, &q2, &[1.0]).map(|_| ());
    assert!(matches!(e, Err(LqrError::NotStabilizable { .. })), "{e:?}");
    // A mode on the imaginary axis the input cannot reach (λ = 0, B = 0).
    let e = lqr(1, 1, &[0.0], &[0.0], &[1.0], &[1.0]).map(|_| ());
    assert!(matches!(e, Err(LqrError::ImaginaryAxis { .. })), "{e:?}");
    // An undamped oscillator, Q = 0: the Hamiltonian has ±i.
    let e = lqr(2, 1, &[0.0, 1.0, -1.0, 0.0], &b2, &[0.0; 4], &[1.0]).map(|_| ());
    assert!(matches!(e, Err(LqrError::ImaginaryAxis { .. })), "{e:?}");
    assert_eq!(
        LqrError::Size {
            field: "states",
            value: 9,
            min: 1,
            max: 8
        }
        .to_string(),
        "states = 9 is out of range: must be in [1, 8] (fixed storage)"
    );
}

// ---------------------------------------------------------------------------------------------
// Time-varying, continuous

/// The joint's data from closures of `t`.
fn joint_samples(
    n: usize,
    dt: f64,
    a: impl Fn(f64) -> [[f64; 2]; 2],
    b: impl Fn(f64) -> [f64; 2],
) -> (Vec<[[f64; 2]; 2]>, Vec<[f64; 2]>) {
    let t = |k: usize| k as f64 * dt;
    (
        (0..n).map(|k| a(t(k))).collect(),
        (0..n).map(|k| b(t(k))).collect(),
    )
}

fn sweep(dt: f64, a: &[[[f64; 2]; 2]], b: &[[f64; 2]], r: f64) -> (Vec<[f64; 3]>, Vec<[f64; 2]>) {
    let n = a.len();
    let mut s = vec![[0.0; 3]; n];
    let mut k = vec![[0.0; 2]; n];
    tvlqr_joint(
        &JointSweep {
            dt_secs: dt,
            a: PerSample::Samples(a),
            b: PerSample::Samples(b),
            q: PerSample::Constant([[1.0, 0.0], [0.0, 0.0]]),
            r: PerSample::Constant(r),
        },
        &mut s,
        &mut k,
    )
    .expect("sweep");
    (s, k)
}

/// A joint's `A`, `B` (eq. (77)) for `σ/I = w2`, `β/I = c`, `B = [0, g]`.
fn joint_ab(w2: f64, c: f64, g: f64) -> ([[f64; 2]; 2], [f64; 2]) {
    ([[0.0, 1.0], [-w2, -c]], [0.0, g])
}

#[test]
fn long_horizon_sweep_reaches_the_steady_state_lqr() {
    // A qbmove-like joint: σ/I = 250 s⁻², β/I = 2 s⁻¹, B = σ/I (∂τ/∂r = σ), Q = diag(1, 0).
    for r in [1.0, 2.0, 3.0] {
        let (a, b) = joint_ab(250.0, 2.0, 250.0);
        let ss = lqr(
            2,
            1,
            &[0.0, 1.0, -250.0, -2.0],
            &[0.0, 250.0],
            &[1.0, 0.0, 0.0, 0.0],
            &[r],
        )
        .expect("CARE");
        let dt = 1e-3;
        let n = 20_001;
        let mut s = vec![[0.0; 3]; n];
        let mut k = vec![[0.0; 2]; n];
        tvlqr_joint(
            &JointSweep {
                dt_secs: dt,
                a: PerSample::Constant(a),
                b: PerSample::Constant(b),
                q: PerSample::Constant([[1.0, 0.0], [0.0, 0.0]]),
                r: PerSample::Constant(r),
            },
            &mut s,
            &mut k,
        )
        .expect("sweep");
        assert_eq!(s[n - 1], [0.0; 3]);
        assert_eq!(k[n - 1], [0.0; 2]);
        let want = [ss.s_row(0)[0], ss.s_row(0)[1], ss.s_row(1)[1]];
        let err: f64 = (0..3)
            .map(|i| (s[0][i] - want[i]).abs())
            .fold(0.0, f64::max);
        let scale = want.iter().map(|x| x.abs()).fold(0.0, f64::max);
        assert!(
            err <= 1e-9 * scale,
            "R = {r}: S(0) = {:?}, CARE {want:?}",
            s[0]
        );
        let kerr = (k[0][0] - ss.k_row(0)[0])
            .abs()
            .max((k[0][1] - ss.k_row(0)[1]).abs());
        assert!(kerr <= 1e-9 * ss.k_row(0)[0].abs().max(ss.k_row(0)[1].abs()));
        println!(
            "R = {r}: S(0) vs CARE relative {:.2e}, K {:?}",
            err / scale,
            k[0]
        );
    }
}

/// Worst `|S − S_ref|` over the coarse samples, the reference on a grid `f` times finer.
fn worst_vs_fine(coarse: &[[f64; 3]], fine: &[[f64; 3]], f: usize) -> f64 {
    coarse
        .iter()
        .enumerate()
        .flat_map(|(k, s)| (0..3).map(move |i| (k, i, s[i])))
        .map(|(k, i, v)| (v - fine[k * f][i]).abs())
        .fold(0.0, f64::max)
}

#[test]
fn sweep_is_fourth_order_on_data_linear_in_time() {
    // A(t), B(t) affine in t (stiffness ramping up): the midpoint interpolation is exact, so
    // only RK4's own error is left.
    let t_fin = 0.5_f64;
    let a = |t: f64| joint_ab(100.0 + 300.0 * t, 2.0, 100.0 + 300.0 * t).0;
    let b = |t: f64| joint_ab(100.0 + 300.0 * t, 2.0, 100.0 + 300.0 * t).1;
    let mut errs = Vec::new();
    for dt in [4e-3, 2e-3, 1e-3] {
        let n = (t_fin / dt).round() as usize + 1;
        let (ac, bc) = joint_samples(n, dt, a, b);
        let (sc, _) = sweep(dt, &ac, &bc, 2.0);
        let nf = 16 * (n - 1) + 1;
        let (af, bf) = joint_samples(nf, dt / 16.0, a, b);
        let (sf, _) = sweep(dt / 16.0, &af, &bf, 2.0);
        errs.push(worst_vs_fine(&sc, &sf, 16));
    }
    let r1 = errs[0] / errs[1];
    let r2 = errs[1] / errs[2];
    println!(
        "affine A(t): errors {} vs dt/16, ratios {r1:.2} {r2:.2} (16 for O(dt⁴))",
        exps(&errs)
    );
    assert!(errs[2] > 0.0 && errs[2] < 1e-8, "{errs:?}");
    assert!(
        (13.0..19.0).contains(&r1) && (13.0..19.0).contains(&r2),
        "{r1} {r2}"
    );
}

/// An independent integration of eq. (80) in matrix form (nalgebra), RK4 with the exact
/// `A(t)`, `B(t)` at every stage, step `h`, from `t_fin` back to 0; `S(0)`.
fn matrix_reference(
    t_fin: f64,
    h: f64,
    a: impl Fn(f64) -> [[f64; 2]; 2],
    b: impl Fn(f64) -> [f64; 2],
    q: Matrix2<f64>,
    r: impl Fn(f64) -> f64,
) -> Matrix2<f64> {
    let f = |t: f64, s: &Matrix2<f64>| {
        let am = a(t);
        let am = Matrix2::new(am[0][0], am[0][1], am[1][0], am[1][1]);
        let bv = b(t);
        let bv = Vector2::new(bv[0], bv[1]);
        // dS/dt = −SA − AᵀS + SBR⁻¹BᵀS − Q.
        -(s * am) - am.transpose() * s + s * bv * bv.transpose() * s / r(t) - q
    };
    let steps = (t_fin / h).round() as usize;
    let mut s = Matrix2::zeros();
    for i in (0..steps).rev() {
        let t1 = (i + 1) as f64 * h;
        let k1 = f(t1, &s);
        let k2 = f(t1 - 0.5 * h, &(s - k1 * (0.5 * h)));
        let k3 = f(t1 - 0.5 * h, &(s - k2 * (0.5 * h)));
        let k4 = f(t1 - h, &(s - k3 * h));
        s -= (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    s
}

#[test]
fn time_varying_sweep_matches_an_independent_integration() {
    // Stiffness, input gain and R varying smoothly (a qbmove joint moving through deflections).
    let w2 = |t: f64| 150.0 + 80.0 * libm::sin(6.0 * t);
    let a = move |t: f64| joint_ab(w2(t), 1.5, 0.0).0;
    let b = move |t: f64| [0.0, 120.0 + 60.0 * libm::cos(4.0 * t)];
    let r = |t: f64| 3.0 + libm::sin(5.0 * t);
    let t_fin = 1.0;
    let q = Matrix2::new(1.0, 0.0, 0.0, 0.0);
    let reference = matrix_reference(t_fin, 1e-5, a, b, q, r);
    let mut errs = Vec::new();
    for dt in [4e-3, 2e-3, 1e-3] {
        let n = (t_fin / dt).round() as usize + 1;
        let (ac, bc) = joint_samples(n, dt, a, b);
        let rs: Vec<f64> = (0..n).map(|k| r(k as f64 * dt)).collect();
        let mut s = vec![[0.0; 3]; n];
        let mut k = vec![[0.0; 2]; n];
        tvlqr_joint(
            &JointSweep {
                dt_secs: dt,
                a: PerSample::Samples(&ac),
                b: PerSample::Samples(&bc),
                q: PerSample::Constant([[1.0, 0.0], [0.0, 0.0]]),
                r: PerSample::Samples(&rs),
            },
            &mut s,
            &mut k,
        )
        .expect("sweep");
        // eq. (79) at every sample.
        for i in 0..n {
            let kp = bc[i][1] * s[i][1] / rs[i];
            let kd = bc[i][1] * s[i][2] / rs[i];
            assert!((k[i][0] - kp).abs() <= 1e-14 * kp.abs().max(1e-300));
            assert!((k[i][1] - kd).abs() <= 1e-14 * kd.abs().max(1e-300));
        }
        let e = (s[0][0] - reference[(0, 0)])
            .abs()
            .max((s[0][1] - reference[(0, 1)]).abs())
            .max((s[0][2] - reference[(1, 1)]).abs());
        errs.push(e / reference.abs().max());
    }
    let r1 = errs[0] / errs[1];
    let r2 = errs[1] / errs[2];
    println!(
        "smooth A(t), B(t), R(t): S(0) relative errors {} vs the exact-data matrix RK4, \
         ratios {r1:.2} {r2:.2} (4 for the O(dt²) midpoint interpolation)",
        exps(&errs)
    );
    assert!(errs[2] < 1e-5, "{errs:?}");
    assert!(
        (3.0..5.5).contains(&r1) && (3.0..5.5).contains(&r2),
        "{r1} {r2}"
    );
}

#[test]
fn per_sample_weights_equal_constant_ones() {
    let (a, b) = joint_ab(200.0, 2.0, 200.0);
    let n = 500;
    let qs = vec![[[1.0, 0.0], [0.0, 0.0]]; n];
    let rs = vec![2.0; n];
    let as_ = vec![a; n];
    let bs = vec![b; n];
    let run = |p: JointSweep<'_>| {
        let mut s = vec![[0.0; 3]; n];
        let mut k = vec![[0.0; 2]; n];
        tvlqr_joint(&p, &mut s, &mut k).expect("sweep");
        (s, k)
    };
    let constant = run(JointSweep {
        dt_secs: 1e-3,
        a: PerSample::Constant(a),
        b: PerSample::Constant(b),
        q: PerSample::Constant(qs[0]),
        r: PerSample::Constant(2.0),
    });
    let samples = run(JointSweep {
        dt_secs: 1e-3,
        a: PerSample::Samples(&as_),
        b: PerSample::Samples(&bs),
        q: PerSample::Samples(&qs),
        r: PerSample::Samples(&rs),
    });
    assert_eq!(constant, samples);
    assert!(constant.0[0][0] > 0.0);
}

#[test]
fn bad_sweep_inputs_are_named_errors() {
    let (a, b) = joint_ab(100.0, 1.0, 100.0);
    let good = JointSweep {
        dt_secs: 1e-3,
        a: PerSample::Constant(a),
        b: PerSample::Constant(b),
        q: PerSample::Constant([[1.0, 0.0], [0.0, 0.0]]),
        r: PerSample::Constant(1.0),
    };
    let mut s = vec![[0.0; 3]; 10];
    let mut k = vec![[0.0; 2]; 10];
    assert!(tvlqr_joint(&good, &mut s, &mut k).is_ok());
    let mut k9 = vec![[0.0; 2]; 9];
    assert_eq!(
        tvlqr_joint(&good, &mut s, &mut k9),
        Err(LqrError::Length {
            field: "k_out",
            expected: 10,
            actual: 9
        })
    );
    let a11 = vec![a; 11];
    let e = tvlqr_joint(
        &JointSweep {
            a: PerSample::Samples(&a11),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert_eq!(
        e,
        Err(LqrError::Length {
            field: "a",
            expected: 10,
            actual: 11
        })
    );
    let mut rs = vec![1.0; 10];
    rs[4] = 0.0;
    let e = tvlqr_joint(
        &JointSweep {
            r: PerSample::Samples(&rs),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(
            e,
            Err(LqrError::NotPositiveDefinite {
                field: "r",
                sample: Some(4),
                ..
            })
        ),
        "{e:?}"
    );
    let e = tvlqr_joint(
        &JointSweep {
            r: PerSample::Constant(-2.0),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(
            e,
            Err(LqrError::NotPositiveDefinite {
                field: "r",
                sample: None,
                ..
            })
        ),
        "{e:?}"
    );
    let e = tvlqr_joint(
        &JointSweep {
            q: PerSample::Constant([[1.0, 0.0], [0.0, -0.5]]),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(e, Err(LqrError::NotPositiveSemidefinite { field: "q", .. })),
        "{e:?}"
    );
    let mut bs = vec![b; 10];
    bs[7][1] = f64::INFINITY;
    let e = tvlqr_joint(
        &JointSweep {
            b: PerSample::Samples(&bs),
            ..good
        },
        &mut s,
        &mut k,
    )
    .map_err(|e| e.to_string());
    assert_eq!(
        e,
        Err("b[0][1] at sample 7 = inf is not finite".to_string())
    );
    let e = tvlqr_joint(
        &JointSweep {
            dt_secs: 0.0,
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(
            e,
            Err(LqrError::Config(ConfigError {
                field: "dt_secs",
                ..
            }))
        ),
        "{e:?}"
    );
    let e = tvlqr_joint(&good, &mut [], &mut []);
    assert!(
        matches!(e, Err(LqrError::Length { field: "s_out", .. })),
        "{e:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Time-varying, discrete

#[test]
fn long_discrete_recursion_solves_the_discrete_are() {
    let mut rng = Lcg(0xd15c);
    let mut worst = 0.0_f64;
    for (n, m) in [(1, 1), (2, 1), (3, 2), (4, 2), (6, 3), (8, 4)] {
        let (a, b, q, r) = system(&mut rng, n, m, 0.0, n);
        let steps = 400;
        let mut s_out = vec![0.0; (steps + 1) * n * n];
        let mut k_out = vec![0.0; steps * m * n];
        discrete_tvlqr(
            &DiscreteSweep {
                states: n,
                inputs: m,
                steps,
                dt_secs: 1.0,
                a: Stacked::Constant(&a),
                b: Stacked::Constant(&b),
                q: Stacked::Constant(&q),
                r: Stacked::Constant(&r),
                q_final: None,
            },
            &mut s_out,
            &mut k_out,
        )
        .expect("recursion");
        assert!(s_out[steps * n * n..].iter().all(|&x| x == 0.0));
        assert!(k_out[(steps - 1) * m * n..].iter().all(|&x| x == 0.0));
        // S = Q + AᵀSA − AᵀSB(R + BᵀSB)⁻¹BᵀSA at S = S_0.
        let s = &s_out[..n * n];
        let at = transpose(&a, n, n);
        let bt = transpose(&b, n, m);
        let sa = matmul(s, &a, n, n, n);
        let sb = matmul(s, &b, n, n, m);
        let atsa = matmul(&at, &sa, n, n, n);
        let btsb = matmul(&bt, &sb, m, n, m);
        let mm: Vec<f64> = r.iter().zip(&btsb).map(|(x, y)| x + y).collect();
        let k = matmul(&invert(&mm, m), &matmul(&bt, &sa, m, n, n), m, m, n);
        let corr = matmul(&matmul(&at, &sb, n, n, m), &k, n, m, n);
        let res: Vec<f64> = (0..n * n)
            .map(|i| q[i] + atsa[i] - corr[i] - s[i])
            .collect();
        let rel = norm(&res) / (norm(&q) + norm(&atsa) + norm(&corr) + norm(s));
        worst = worst.max(rel);
        assert!(rel <= 1e-12, "n={n} m={m}: DARE residual {rel}");
        let dk: Vec<f64> = k.iter().zip(&k_out[..m * n]).map(|(x, y)| x - y).collect();
        assert!(norm(&dk) <= 1e-10 * norm(&k), "n={n} m={m}");
    }
    println!("discrete recursion, 400 steps: worst DARE residual {worst:.2e}");
}

/// A qbmove joint (eq. (87) spring) moving along `q_d(t) = 0.4 sin 2t` with the equilibrium
/// lagging by a deflection `0.1 sin 3t`, preset `d = 0.2` rad; `x = [q, q̇]`, `u = [r, d]`.
fn qbmove_point(t: f64) -> (SVector<f64, 2>, SVector<f64, 2>) {
    let q = 0.4 * libm::sin(2.0 * t);
    let qd = 0.8 * libm::cos(2.0 * t);
    let r = q - 0.1 * libm::sin(3.0 * t);
    (SVector::from([q, qd]), SVector::from([r, 0.2]))
}

#[test]
fn discrete_gains_tend_to_the_continuous_sweep_at_first_order() {
    let params = JointParams::new(0.01, 0.02, QbmoveSpring::PAPER_EQ_87).expect("params");
    let model = JointModel::new(params, Actuation::INSTANT, Actuation::INSTANT).expect("model");
    let t_fin = 1.0_f64;
    let q = [1.0, 0.0, 0.0, 0.0];
    let r = 3.0;
    let mut diffs = Vec::new();
    let mut s_diffs = Vec::new();
    for dt in [2e-3, 1e-3, 5e-4] {
        let n = (t_fin / dt).round() as usize + 1;
        let mut ac = Vec::with_capacity(n);
        let mut bc = Vec::with_capacity(n);
        let mut ad = Vec::with_capacity(4 * (n - 1));
        let mut bd = Vec::with_capacity(2 * (n - 1));
        for k in 0..n {
            let (x, u) = qbmove_point(k as f64 * dt);
            let (a, b) = model.continuous(&x, &u).expect("linearization");
            ac.push([[a[(0, 0)], a[(0, 1)]], [a[(1, 0)], a[(1, 1)]]]);
            bc.push([b[(0, 0)], b[(1, 0)]]);
            if k + 1 < n {
                // The exact Jacobians of the model's step over dt (column 0: the equilibrium).
                let (a, b) = model.jacobians(&x, &u, dt).expect("jacobians");
                ad.extend_from_slice(&[a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]]);
                bd.extend_from_slice(&[b[(0, 0)], b[(1, 0)]]);
            }
        }
        let (sc, kc) = sweep(dt, &ac, &bc, r);
        let steps = n - 1;
        let mut s_out = vec![0.0; (steps + 1) * 4];
        let mut k_out = vec![0.0; steps * 2];
        discrete_tvlqr(
            &DiscreteSweep {
                states: 2,
                inputs: 1,
                steps,
                dt_secs: dt,
                a: Stacked::PerStep(&ad),
                b: Stacked::PerStep(&bd),
                q: Stacked::Constant(&q),
                r: Stacked::Constant(&[r]),
                q_final: None,
            },
            &mut s_out,
            &mut k_out,
        )
        .expect("discrete");
        // Compare at t = 0 and t = 0.5 s.
        let mut d = 0.0_f64;
        let mut ds = 0.0_f64;
        for t in [0.0, 0.5] {
            let k = (t / dt).round() as usize;
            for j in 0..2 {
                d = d.max((k_out[2 * k + j] - kc[k][j]).abs() / kc[k][j].abs().max(1e-3));
            }
            let sd = [s_out[4 * k], s_out[4 * k + 1], s_out[4 * k + 3]];
            for j in 0..3 {
                ds = ds.max((sd[j] - sc[k][j]).abs() / sc[k][0].abs());
            }
        }
        diffs.push(d);
        s_diffs.push(ds);
    }
    let r1 = diffs[0] / diffs[1];
    let r2 = diffs[1] / diffs[2];
    println!(
        "qbmove joint: discrete vs continuous gains, relative differences {}, \
         ratios {r1:.3} {r2:.3} (2 for O(dt)); S differences {}",
        exps(&diffs),
        exps(&s_diffs)
    );
    assert!(diffs[2] < 0.05, "{diffs:?}");
    assert!(
        (1.8..2.2).contains(&r1) && (1.8..2.2).contains(&r2),
        "{r1} {r2}"
    );
    assert!(s_diffs[2] < s_diffs[0] && s_diffs[2] < 0.05, "{s_diffs:?}");
}

#[test]
fn discrete_terminal_weight_and_errors() {
    let a = [1.0, 0.01, 0.0, 1.0];
    let b = [0.0, 0.01];
    let q = [1.0, 0.0, 0.0, 0.0];
    let qf = [2.0, 0.5, 0.5, 1.0];
    let good = DiscreteSweep {
        states: 2,
        inputs: 1,
        steps: 5,
        dt_secs: 0.01,
        a: Stacked::Constant(&a),
        b: Stacked::Constant(&b),
        q: Stacked::Constant(&q),
        r: Stacked::Constant(&[1.0]),
        q_final: Some(&qf),
    };
    let mut s = vec![0.0; 24];
    let mut k = vec![0.0; 10];
    discrete_tvlqr(&good, &mut s, &mut k).expect("ok");
    assert_eq!(&s[20..], &qf);
    // K_4 by hand from S_5 = Q_N: (R dt + bᵀQ_N b)⁻¹ bᵀQ_N A.
    let btq = [b[0] * qf[0] + b[1] * qf[2], b[0] * qf[1] + b[1] * qf[3]];
    let den = 0.01 + btq[0] * b[0] + btq[1] * b[1];
    let k4 = [btq[0] * a[0] + btq[1] * a[2], btq[0] * a[1] + btq[1] * a[3]];
    assert!((k[8] - k4[0] / den).abs() < 1e-15 && (k[9] - k4[1] / den).abs() < 1e-15);
    let mut s_short = vec![0.0; 23];
    assert_eq!(
        discrete_tvlqr(&good, &mut s_short, &mut k),
        Err(LqrError::Length {
            field: "s_out",
            expected: 24,
            actual: 23
        })
    );
    let e = discrete_tvlqr(
        &DiscreteSweep {
            a: Stacked::PerStep(&a),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert_eq!(
        e,
        Err(LqrError::Length {
            field: "a",
            expected: 20,
            actual: 4
        })
    );
    let e = discrete_tvlqr(&DiscreteSweep { states: 9, ..good }, &mut s, &mut k);
    assert!(
        matches!(
            e,
            Err(LqrError::Size {
                field: "states",
                value: 9,
                ..
            })
        ),
        "{e:?}"
    );
    let e = discrete_tvlqr(
        &DiscreteSweep {
            r: Stacked::Constant(&[0.0]),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(e, Err(LqrError::NotPositiveDefinite { field: "r", .. })),
        "{e:?}"
    );
    let mut rs = [1.0; 5];
    rs[2] = -1.0;
    let e = discrete_tvlqr(
        &DiscreteSweep {
            r: Stacked::PerStep(&rs),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(
            e,
            Err(LqrError::NotPositiveDefinite {
                field: "r",
                sample: Some(2),
                ..
            })
        ),
        "{e:?}"
    );
    let e = discrete_tvlqr(
        &DiscreteSweep {
            q_final: Some(&[1.0, 0.0, 0.0, -1.0]),
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(
        matches!(
            e,
            Err(LqrError::NotPositiveSemidefinite {
                field: "q_final",
                ..
            })
        ),
        "{e:?}"
    );
    let e = discrete_tvlqr(
        &DiscreteSweep {
            dt_secs: f64::NAN,
            ..good
        },
        &mut s,
        &mut k,
    );
    assert!(matches!(e, Err(LqrError::Config(_))), "{e:?}");
    let e = discrete_tvlqr(&DiscreteSweep { steps: 0, ..good }, &mut s, &mut k)
        .map_err(|e| e.to_string());
    assert_eq!(e, Err("steps = 0 is out of range: must be ≥ 1".to_string()));
}
