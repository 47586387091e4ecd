//! Exact first derivatives of the arm model of D3.2.2 eq. (1) (see the [arm docs](super)):
//! `∂M/∂q`, `∂(C q̇)/∂(q, q̇)`, `∂G/∂q`, and the partials of the inverse-dynamics bias
//! `b(q, q̇, a) = M(q) a + C(q, q̇) q̇ + G(q)` that forward-dynamics Jacobians need:
//! from `M q̈ + C q̇ + G = τ(q, q̇)`, `∂q̈/∂q = M⁻¹(∂τ/∂q − ∂b/∂q)` and
//! `∂q̈/∂q̇ = M⁻¹(∂τ/∂q̇ − ∂b/∂q̇)`, with `b`'s partials taken at `a = q̈` (for this arm,
//! `∂τ/∂q = −diag(σ_i)` and `∂τ/∂q̇ = −B`).
//!
//! # The one derivative everything rests on
//! With `φ = L q`, `∂φ_j/∂q_m = [m ≤ j]` (an Iverson bracket), so the relative angles move by
//! `∂(φ_j − φ_k)/∂q_m = [m ≤ j] − [m ≤ k] =: Δᵐ_jk` (`+1` for `k < m ≤ j`, `−1` for
//! `j < m ≤ k`, else 0). With `S_jk = sin(φ_j − φ_k)`, `C_jk = cos(φ_j − φ_k)` and `ω = L q̇`:
//! - `∂H_jk/∂q_m = −W_jk S_jk Δᵐ_jk`, hence `∂M/∂q_m = Lᵀ (∂H/∂q_m) L` (`L` is constant);
//! - `C q̇ = Lᵀ h`, `h_j = Σ_k W_jk S_jk ω_k²`: `∂h_j/∂q_m = Σ_k W_jk C_jk ω_k² Δᵐ_jk` and
//!   `∂h_j/∂q̇_m = Σ_k 2 W_jk S_jk ω_k [m ≤ k]` (since `∂ω_k/∂q̇_m = [m ≤ k]`);
//! - `G = Lᵀ γ`, `γ_j = g wg_j cos φ_j`: `∂γ_j/∂q_m = −g wg_j sin φ_j [m ≤ j]`.
//!
//! A sum `Σ_k X_jk Δᵐ_jk` is `[m ≤ j] Σ_k X_jk − Σ_{k ≥ m} X_jk`: one row sum and one suffix sum
//! per row, so every Jacobian here costs `O(N²)` after the trigonometry (the `N` matrices
//! `∂M/∂q_m` cost `O(N³)`). The diagonal `k = j` drops out (`Δᵐ_jj = 0`) and is skipped.
//! `∂/∂q_1` of `M` and `C q̇` vanishes (`Δ¹ = 0`: turning the whole arm changes no relative
//! angle); only gravity sees `q_1`.

// Index loops mirror the formulas' subscripts, as in the parent module.
#![allow(clippy::needless_range_loop)]

use super::{PlanarArm, Trig, abs_rates, congruence_lower, suffix_sums};
use crate::math::sin_cos;
use crate::model::spring::Spring;
use nalgebra::{SMatrix, SVector};

/// `Lᵀ Y`: `(Lᵀ Y)_im = Σ_{j ≥ i} Y_jm` (suffix sums down each column).
#[inline]
fn lower_transpose_times<const N: usize>(y: &[[f64; N]; N]) -> SMatrix<f64, N, N> {
    let mut out = SMatrix::<f64, N, N>::zeros();
    for m in 0..N {
        let mut acc = 0.0;
        for j in (0..N).rev() {
            acc += y[j][m];
            out[(j, m)] = acc;
        }
    }
    out
}

/// `Y_jm = Σ_{k ≠ j} X_jk Δᵐ_jk = [m ≤ j] Σ_{k ≠ j} X_jk − Σ_{k ≥ m, k ≠ j} X_jk`.
#[inline]
fn contract_relative<const N: usize>(x: &[[f64; N]; N]) -> [[f64; N]; N] {
    let mut y = [[0.0; N]; N];
    for j in 0..N {
        // Suffix sums of row j, from the right; at m = 0 the suffix is the whole row.
        let mut suffix = 0.0;
        let mut tail = [0.0; N];
        for k in (0..N).rev() {
            if k != j {
                suffix += x[j][k];
            }
            tail[k] = suffix;
        }
        let row = suffix;
        for m in 0..N {
            y[j][m] = if m <= j { row - tail[m] } else { -tail[m] };
        }
    }
    y
}

impl<const N: usize, S: Spring> PlanarArm<N, S> {
    /// `∂M/∂q_m` for each joint `m` (element `m` of the array), exactly.
    ///
    /// From D3.2.2 eq. (1)'s `M = Lᵀ H L` with `H_jk = W_jk cos(φ_j − φ_k) + δ_jk I_j`:
    /// `∂H_jk/∂q_m = −W_jk sin(φ_j − φ_k) ([m ≤ j] − [m ≤ k])`, a symmetric matrix nonzero only
    /// where exactly one of `j, k` is `≥ m`, and `∂M/∂q_m = Lᵀ (∂H/∂q_m) L`. The first is zero.
    ///
    /// Cost: `N(N − 1)/2` `sin_cos` evaluations (the relative angles only), `O(N³)` flops.
    pub fn mass_matrix_partials(&self, q: &SVector<f64, N>) -> [SMatrix<f64, N, N>; N] {
        let t = self.trig_with(q, false);
        let mut out = [SMatrix::<f64, N, N>::zeros(); N];
        for (m, dm) in out.iter_mut().enumerate() {
            let mut dh = [[0.0; N]; N];
            for j in 0..N {
                for k in 0..N {
                    let delta = f64::from(u8::from(m <= j)) - f64::from(u8::from(m <= k));
                    dh[j][k] = -self.w[j][k] * t.s[j][k] * delta;
                }
            }
            *dm = congruence_lower(&dh);
        }
        out
    }

    /// `(∂(C q̇)/∂q, ∂(C q̇)/∂q̇)`, entry `(i, k) = ∂(C q̇)_i/∂x_k`, exactly.
    ///
    /// From D3.2.2 eq. (1)'s Coriolis vector `C q̇ = Lᵀ h`, `h_j = Σ_k W_jk sin(φ_j − φ_k) ω_k²`
    /// (`ω = L q̇`):
    /// - `∂h_j/∂q_m = Σ_k P_jk ([m ≤ j] − [m ≤ k]) = [m ≤ j] Σ_k P_jk − Σ_{k ≥ m} P_jk` with
    ///   `P_jk = W_jk cos(φ_j − φ_k) ω_k²`;
    /// - `∂h_j/∂q̇_m = Σ_{k ≥ m} Q_jk` with `Q_jk = 2 W_jk sin(φ_j − φ_k) ω_k`;
    ///
    /// and both Jacobians are `Lᵀ ∂h/∂x`.
    ///
    /// Cost: `N(N − 1)/2` `sin_cos` evaluations, `O(N²)` flops.
    pub fn coriolis_vector_jacobians(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
        let t = self.trig_with(q, false);
        let w = abs_rates(qd);
        let mut p = [[0.0; N]; N];
        for j in 0..N {
            for k in 0..N {
                p[j][k] = self.w[j][k] * t.c[j][k] * w[k] * w[k];
            }
        }
        (
            lower_transpose_times(&contract_relative(&p)),
            self.coriolis_velocity_jacobian_from(&t, &w),
        )
    }

    /// `∂(C q̇)/∂q̇ = Lᵀ Z`, `Z_jm = Σ_{k ≥ m} 2 W_jk sin(φ_j − φ_k) ω_k`.
    #[inline]
    fn coriolis_velocity_jacobian_from(&self, t: &Trig<N>, w: &[f64; N]) -> SMatrix<f64, N, N> {
        let mut z = [[0.0; N]; N];
        for j in 0..N {
            let mut acc = 0.0;
            for m in (0..N).rev() {
                acc += 2.0 * self.w[j][m] * t.s[j][m] * w[m];
                z[j][m] = acc;
            }
        }
        lower_transpose_times(&z)
    }

    /// `∂G/∂q`, exactly (zeros when gravity is 0).
    ///
    /// From D3.2.2 eq. (1)'s `G_k = Σ_{j ≥ k} g wg_j cos φ_j`:
    /// `∂G_k/∂q_m = −Σ_{j ≥ max(k, m)} g wg_j sin φ_j = −σ_{max(k, m)}`, with `σ` the suffix sums
    /// of `g wg_j sin φ_j`. Symmetric: it is the Hessian of the potential `U_g`.
    ///
    /// Cost: `N` `sin_cos` evaluations (the absolute angles; none without gravity), `O(N²)`
    /// flops.
    pub fn gravity_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        if self.gravity_m_per_s2 == 0.0 {
            return SMatrix::zeros();
        }
        let mut sin_abs = [0.0; N];
        let mut phi = self.base_angle_rad;
        for j in 0..N {
            phi += q[j];
            sin_abs[j] = sin_cos(phi).0;
        }
        self.gravity_jacobian_from(&sin_abs)
    }

    #[inline]
    fn gravity_jacobian_from(&self, sin_abs: &[f64; N]) -> SMatrix<f64, N, N> {
        if self.gravity_m_per_s2 == 0.0 {
            return SMatrix::zeros();
        }
        let mut v = [0.0; N];
        for j in 0..N {
            v[j] = self.gravity_m_per_s2 * self.wg[j] * sin_abs[j];
        }
        let sigma = suffix_sums(&v);
        SMatrix::from_fn(|k, m| -sigma[k.max(m)])
    }

    /// `(∂b/∂q, ∂b/∂q̇)` of the inverse-dynamics bias `b(q, q̇, a) = M(q) a + C(q, q̇) q̇ + G(q)`
    /// at fixed `a = qdd`, exactly; forward dynamics then has
    /// `∂q̈/∂q = M⁻¹(∂τ/∂q − ∂b/∂q)` and `∂q̈/∂q̇ = M⁻¹(∂τ/∂q̇ − ∂b/∂q̇)` at `a = q̈`.
    ///
    /// From D3.2.2 eq. (1): `M a = Lᵀ H α` with `α = L a`, so
    /// `b = Lᵀ (H α + h) + G` and, with `E_jk = W_jk (cos(φ_j − φ_k) ω_k² − sin(φ_j − φ_k) α_k)`,
    /// - `∂b/∂q = Lᵀ Y + ∂G/∂q`, `Y_jm = [m ≤ j] Σ_k E_jk − Σ_{k ≥ m} E_jk` (the `∂M/∂q_m · a`
    ///   terms contracted directly, no `N × N × N` tensor);
    /// - `∂b/∂q̇ = ∂(C q̇)/∂q̇` (`M a` and `G` do not see `q̇`), as in
    ///   [`coriolis_vector_jacobians`](Self::coriolis_vector_jacobians).
    ///
    /// Cost: one shared trigonometry, `N(N − 1)/2` `sin_cos` evaluations plus `N` with gravity
    /// (as many as one evaluation of the dynamics), `O(N²)` flops.
    pub fn inverse_dynamics_partials(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
        let t = self.trig(q);
        let w = abs_rates(qd);
        let alpha = abs_rates(qdd);
        let mut e = [[0.0; N]; N];
        for j in 0..N {
            for k in 0..N {
                e[j][k] = self.w[j][k] * (t.c[j][k] * w[k] * w[k] - t.s[j][k] * alpha[k]);
            }
        }
        let dq =
            lower_transpose_times(&contract_relative(&e)) + self.gravity_jacobian_from(&t.sin_abs);
        (dq, self.coriolis_velocity_jacobian_from(&t, &w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::Dynamics;
    use crate::model::arm::Link;
    use crate::model::links::{LinkInput as ArmInput, LinkState as ArmState};
    use crate::model::spring::{LinearSpring, QbmoveSpring};

    const H: f64 = 1e-6;
    const LINKS: [Link; 3] = [
        Link::QBMOVE_CUBE,
        Link::rod(0.3, 0.2),
        Link::point_mass(0.1, 0.15),
    ];
    /// Non-trivial states (first `N` entries used).
    const STATES: [([f64; 3], [f64; 3], [f64; 3]); 3] = [
        ([0.2, -0.7, 1.4], [-1.0, 0.5, 2.0], [3.0, -2.0, 0.7]),
        ([1.3, 2.1, -0.4], [0.8, -1.7, 0.3], [-0.5, 4.0, -1.2]),
        ([-2.5, 0.9, 2.8], [2.2, 1.1, -2.4], [1.5, 0.25, 3.5]),
    ];

    fn arm<const N: usize>(g: f64) -> PlanarArm<N, LinearSpring> {
        let links: [Link; N] = core::array::from_fn(|i| LINKS[i]);
        PlanarArm::new(links, [0.01; N], [LinearSpring::PAPER_2_4_1; N], g).expect("valid")
    }

    fn vec<const N: usize>(v: &[f64; 3]) -> SVector<f64, N> {
        SVector::from_fn(|i, _| v[i])
    }

    /// Central differences of `f` at `x`: column `m` is `∂f/∂x_m`.
    fn fd<const N: usize>(
        f: impl Fn(&SVector<f64, N>) -> SVector<f64, N>,
        x: &SVector<f64, N>,
    ) -> SMatrix<f64, N, N> {
        let mut out = SMatrix::<f64, N, N>::zeros();
        for m in 0..N {
            let mut e = SVector::<f64, N>::zeros();
            e[m] = H;
            out.set_column(m, &((f(&(x + e)) - f(&(x - e))) / (2.0 * H)));
        }
        out
    }

    /// `|analytic − fd| ≤ 1e-6 · scale` entrywise, `scale` the largest entry of either.
    fn assert_close<const N: usize>(
        what: &str,
        analytic: &SMatrix<f64, N, N>,
        fd: &SMatrix<f64, N, N>,
        scale: f64,
    ) {
        let err = (analytic - fd).amax();
        assert!(
            err <= 1e-6 * scale,
            "{what}: error {err:e} at scale {scale:e}\nanalytic {analytic}fd {fd}"
        );
    }

    fn check<const N: usize>(g: f64) {
        let arm = arm::<N>(g);
        for (q, qd, a) in &STATES {
            let (q, qd, a) = (vec::<N>(q), vec::<N>(qd), vec::<N>(a));

            // ∂M/∂q_m against differences of M, column by column of M.
            let dm = arm.mass_matrix_partials(&q);
            let mut fd_m = [SMatrix::<f64, N, N>::zeros(); N];
            for m in 0..N {
                let mut e = SVector::<f64, N>::zeros();
                e[m] = H;
                fd_m[m] = (arm.mass_matrix(&(q + e)) - arm.mass_matrix(&(q - e))) / (2.0 * H);
            }
            let scale = dm.iter().chain(&fd_m).map(|x| x.amax()).fold(0.0, f64::max);
            if N > 1 {
                assert!(scale > 1e-3, "trivial ∂M/∂q: {scale}");
            }
            for m in 0..N {
                assert_close("∂M/∂q", &dm[m], &fd_m[m], scale);
                assert!(
                    (dm[m] - dm[m].transpose()).amax() <= 1e-15 * scale,
                    "∂M/∂q symmetric"
                );
            }
            assert_eq!(
                dm[0],
                SMatrix::<f64, N, N>::zeros(),
                "∂M/∂q_1 is exactly zero"
            );

            // ∂(C q̇)/∂q, ∂(C q̇)/∂q̇.
            let (cq, cqd) = arm.coriolis_vector_jacobians(&q, &qd);
            let fq = fd(|x| arm.coriolis_vector(x, &qd), &q);
            let fqd = fd(|x| arm.coriolis_vector(&q, x), &qd);
            let scale = cq.amax().max(fq.amax()).max(cqd.amax()).max(fqd.amax());
            if N > 1 {
                assert!(scale > 1e-3, "trivial ∂(Cq̇): {scale}");
            }
            assert_close("∂(Cq̇)/∂q", &cq, &fq, scale);
            assert_close("∂(Cq̇)/∂q̇", &cqd, &fqd, scale);

            // ∂G/∂q (symmetric).
            let gq = arm.gravity_jacobian(&q);
            let fg = fd(|x| arm.gravity(x), &q);
            let scale = gq.amax().max(fg.amax());
            if g != 0.0 {
                assert!(scale > 1e-2, "trivial ∂G/∂q: {scale}");
            } else {
                assert_eq!(gq, SMatrix::<f64, N, N>::zeros());
            }
            assert_close("∂G/∂q", &gq, &fg, scale);
            assert_eq!(gq, gq.transpose());

            // ∂b/∂q, ∂b/∂q̇ against differences of M a + C q̇ + G.
            let b = |x: &SVector<f64, N>, v: &SVector<f64, N>| {
                arm.mass_matrix(x) * a + arm.coriolis_vector(x, v) + arm.gravity(x)
            };
            let (bq, bqd) = arm.inverse_dynamics_partials(&q, &qd, &a);
            let fbq = fd(|x| b(x, &qd), &q);
            let fbqd = fd(|v| b(&q, v), &qd);
            let scale = bq.amax().max(fbq.amax()).max(bqd.amax()).max(fbqd.amax());
            assert_close("∂b/∂q", &bq, &fbq, scale);
            assert_close("∂b/∂q̇", &bqd, &fbqd, scale);
            assert_eq!(bqd, cqd, "∂b/∂q̇ is ∂(Cq̇)/∂q̇");

            // And the contraction agrees with the pieces: column m is ∂M/∂q_m a + ….
            let mut pieces = cq + gq;
            for m in 0..N {
                let col = pieces.column(m) + dm[m] * a;
                pieces.set_column(m, &col);
            }
            assert!(
                (bq - pieces).amax() <= 1e-13 * scale.max(1.0),
                "{bq} vs {pieces}"
            );
        }
    }

    #[test]
    fn one_link_derivatives_match_finite_differences() {
        check::<1>(0.0);
        check::<1>(9.81);
    }

    #[test]
    fn two_link_derivatives_match_finite_differences() {
        check::<2>(0.0);
        check::<2>(9.81);
    }

    #[test]
    fn three_link_derivatives_match_finite_differences() {
        check::<3>(0.0);
        check::<3>(9.81);
    }

    #[test]
    fn one_link_has_only_the_gravity_derivative() {
        // One link: M is constant, there is no Coriolis term, G = g wg cos q.
        let q = SVector::<f64, 1>::new(0.7);
        let qd = SVector::<f64, 1>::new(-1.9);
        let a = SVector::<f64, 1>::new(2.4);
        for g in [0.0, 9.81] {
            let arm = arm::<1>(g);
            assert_eq!(arm.mass_matrix_partials(&q)[0][(0, 0)], 0.0);
            let (cq, cqd) = arm.coriolis_vector_jacobians(&q, &qd);
            assert_eq!((cq[(0, 0)], cqd[(0, 0)]), (0.0, 0.0));
            let l = Link::QBMOVE_CUBE;
            let expected = -g * l.mass_kg * l.com_m * libm::sin(0.7);
            let gq = arm.gravity_jacobian(&q)[(0, 0)];
            assert!((gq - expected).abs() <= 1e-15, "{gq} vs {expected}");
            let (bq, bqd) = arm.inverse_dynamics_partials(&q, &qd, &a);
            assert_eq!((bq[(0, 0)], bqd[(0, 0)]), (gq, 0.0));
        }
    }

    #[test]
    fn two_link_partials_match_the_textbook_form() {
        // M11 = … + 2 m2 l1 c2 cos q2, M12 = … + m2 l1 c2 cos q2: ∂M/∂q2 = −m2 l1 c2 sin q2 [[2, 1],
        // [1, 0]].
        let arm = arm::<2>(0.0);
        let q = SVector::<f64, 2>::new(0.3, -1.1);
        let (a, b) = (LINKS[0], LINKS[1]);
        let k = -b.mass_kg * a.length_m * b.com_m * libm::sin(q[1]);
        let expected = SMatrix::<f64, 2, 2>::new(2.0 * k, k, k, 0.0);
        let dm = arm.mass_matrix_partials(&q);
        assert!((dm[1] - expected).amax() < 1e-15, "{} vs {expected}", dm[1]);
    }

    #[test]
    fn forward_dynamics_jacobian_matches_finite_differences() {
        // ∂q̈/∂q = M⁻¹(−diag σ − ∂b/∂q), ∂q̈/∂q̇ = M⁻¹(−B − ∂b/∂q̇), b's partials at a = q̈.
        let arm = PlanarArm::new(
            LINKS,
            [0.02, 0.01, 0.005],
            [QbmoveSpring::PAPER_EQ_87; 3],
            9.81,
        )
        .expect("valid");
        let u = ArmInput {
            equilibrium_rad: [0.1, -0.5, 1.2],
            stiffness_input: [0.2, 0.4, 0.3],
            external_torque_nm: [0.05, 0.0, -0.02],
        };
        let (q, qd) = (vec::<3>(&STATES[0].0), vec::<3>(&STATES[0].1));
        let qdd = |q: &SVector<f64, 3>, qd: &SVector<f64, 3>| {
            arm.derivative(0.0, &ArmState { q: *q, qd: *qd }, &u).qd
        };
        let a = qdd(&q, &qd);
        let (bq, bqd) = arm.inverse_dynamics_partials(&q, &qd, &a);
        let mut tq = SMatrix::<f64, 3, 3>::zeros();
        let mut tqd = SMatrix::<f64, 3, 3>::zeros();
        for i in 0..3 {
            tq[(i, i)] =
                -arm.springs[i].stiffness(q[i] - u.equilibrium_rad[i], u.stiffness_input[i]);
            tqd[(i, i)] = -arm.damping_nm_s_per_rad[i];
        }
        let ch = arm.mass_matrix(&q).cholesky().expect("spd");
        let jq = ch.solve(&(tq - bq));
        let jqd = ch.solve(&(tqd - bqd));
        let fq = fd(|x| qdd(x, &qd), &q);
        let fqd = fd(|v| qdd(&q, v), &qd);
        let scale = jq.amax().max(fq.amax()).max(jqd.amax()).max(fqd.amax());
        assert!(scale > 1.0, "trivial: {scale}");
        assert_close("∂q̈/∂q", &jq, &fq, scale);
        assert_close("∂q̈/∂q̇", &jqd, &fqd, scale);
    }
}
