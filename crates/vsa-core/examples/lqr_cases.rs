//! Prints, as JSON, LQR problems of every size `n = 1 … 8` states × `m = 1 … 4` inputs with the
//! steady-state LQR `(K, S, E)` that `vsa_core::control::lqr::lqr` computes for each, for
//! `tests/python/check_lqr.py` to recompute with python-control's `control.lqr`.
//!
//! ```text
//! cargo run -q -p vsa-core --example lqr_cases > lqr_cases.json
//! ```
//!
//! The systems are pseudo-random and deterministic (a fixed-seed LCG): `A` with entries in
//! `[−1, 1)` plus a diagonal shift (`+0.6` for every other system, so those are unstable),
//! `B` in `[−1, 1)`, `Q = CᵀC + 0.05·I`, `R = MMᵀ + 0.5·I`; plus the double integrator with
//! `Q = I`, `R = 1`. Each line of the list is one system with its matrices row-major.

use std::fmt::Write as _;
use std::process::ExitCode;

use vsa_core::control::lqr::{MAX_INPUTS, MAX_STATES, lqr};

/// A 64-bit LCG, uniform in `[−1, 1)` from its top 53 bits.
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

/// `[x0, x1, …]` with every number in Rust's shortest round-trip form (valid JSON).
fn list(x: &[f64]) -> String {
    let mut s = String::from("[");
    for (i, v) in x.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{v:?}");
    }
    s.push(']');
    s
}

type System = (usize, usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn random_system(rng: &mut Lcg, n: usize, m: usize, shift: f64) -> System {
    let mut a: Vec<f64> = (0..n * n).map(|_| rng.next()).collect();
    for i in 0..n {
        a[i * n + i] += shift;
    }
    let b: Vec<f64> = (0..n * m).map(|_| rng.next()).collect();
    let c: Vec<f64> = (0..n * n).map(|_| rng.next()).collect();
    let mut q = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                q[i * n + j] += c[k * n + i] * c[k * n + j];
            }
        }
        q[i * n + i] += 0.05;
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
    (n, m, a, b, q, r)
}

fn main() -> ExitCode {
    let mut rng = Lcg(0x1a2b_3c4d);
    let mut systems: Vec<System> = vec![(
        2,
        1,
        vec![0.0, 1.0, 0.0, 0.0],
        vec![0.0, 1.0],
        vec![1.0, 0.0, 0.0, 1.0],
        vec![1.0],
    )];
    let mut count = 0;
    for n in 1..=MAX_STATES {
        for m in 1..=MAX_INPUTS {
            for _ in 0..2 {
                let shift = if count % 2 == 0 { 0.6 } else { 0.0 };
                systems.push(random_system(&mut rng, n, m, shift));
                count += 1;
            }
        }
    }
    let mut out = String::from("[\n");
    for (idx, (n, m, a, b, q, r)) in systems.iter().enumerate() {
        let sol = match lqr(*n, *m, a, b, q, r) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("system {idx} (n = {n}, m = {m}): {e}");
                return ExitCode::FAILURE;
            }
        };
        let k: Vec<f64> = (0..*m).flat_map(|i| sol.k_row(i).to_vec()).collect();
        let s: Vec<f64> = (0..*n).flat_map(|i| sol.s_row(i).to_vec()).collect();
        let e: Vec<String> = sol
            .eigenvalues()
            .iter()
            .map(|(re, im)| format!("[{re:?}, {im:?}]"))
            .collect();
        let _ = write!(
            out,
            "  {{\"n\": {n}, \"m\": {m}, \"a\": {}, \"b\": {}, \"q\": {}, \"r\": {}, \
             \"k\": {}, \"s\": {}, \"e\": [{}], \"relative_residual\": {:?}}}",
            list(a),
            list(b),
            list(q),
            list(r),
            list(&k),
            list(&s),
            e.join(", "),
            sol.relative_residual()
        );
        out.push_str(if idx + 1 < systems.len() { ",\n" } else { "\n" });
    }
    out.push_str("]\n");
    print!("{out}");
    ExitCode::SUCCESS
}
