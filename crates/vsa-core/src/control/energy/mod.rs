//! Energy-optimal stiffness and pre-load for cyclic tasks: D3.2.2 §3
//! (`../shared/papers/000_31b10a5c3445dafe.txt`).
//!
//! Given a desired periodic link trajectory `q_d(t)` of period `T` and the link-side inverse
//! dynamics `f(q̈, q̇, q)`, the motor effort of a series-elastic (SEA, eq. (27)-(28)) or
//! parallel-elastic (PEA, eq. (26)) actuator is a rational function (SEA) or a polynomial (PEA)
//! of the stiffness `K` (and the pre-load `q_e`) whose coefficients are integrals over one
//! cycle. This module holds those coefficients and the costs they give; how they are
//! accumulated and how the optimum is found live in its submodules.
//!
//! # The two cost indices (eq. (36)-(37))
//! `J₁ = ∫(τ θ̇)² dt` (squared power) and `J₂ = ∫τ² dt` (squared torque), per joint.
//!
//! # SEA (§3.2, eq. (39)-(48))
//! `θ = f/K + q_d` (eq. (41)), `τ = J_m(f̈/K + q̈_d) + f` (eq. (44)), so with
//! `a = J_m f̈ ḟ`, `b = J_m(f̈ q̇_d + ḟ q̈_d) + f ḟ`, `c = J_m q̈_d q̇_d + f q̇_d`:
//!
//! `J₁(K) = ∫(a/K² + b/K + c)² dt = A_S/K⁴ + B_S/K³ + C_S/K² + D_S/K + E_S`,
//!
//! with `A_S = ∫a²`, `B_S = ∫2ab`, `C_S = ∫(2ac + b²)`, `D_S = ∫2bc` (the paper's) and
//! `E_S = ∫c²` (the rigid actuator's `J₁`, which the paper drops because it does not depend on
//! `K`; it is kept here so costs and savings can be reported); and (eq. (47))
//!
//! `J₂(K) = F_S/K² + G_S/K + H_S`, `F_S = ∫(J_m f̈)²`, `G_S = ∫2J_m f̈(J_m q̈_d + f)`,
//! `H_S = ∫(J_m q̈_d + f)²`.
//!
//! # PEA (eq. (26), Table 1)
//! `f = K(q_e − q) + τ`, so `τ = f + K(q − q_e)` and the motor turns with the link (`θ̇ = q̇`):
//!
//! `J₁(K, q_e) = A_P + K C_P − K q_e B_P + K² F_P − K² q_e E_P + K² q_e² D_P`,
//!
//! with Table 1's `A_P = ∫f² q̇²`, `B_P = ∫2f q̇²`, `C_P = ∫2f q̇² q`, `D_P = ∫q̇²`,
//! `E_P = ∫2q̇² q`, `F_P = ∫q̇² q²`; and
//!
//! `J₂(K, q_e) = N_P + K I_P − K q_e H_P + K² L_P − K² q_e M_P + K² q_e² T`,
//!
//! with the coefficients Table 1 uses but never defines, from eq. (26): `H_P = 2∫f`,
//! `I_P = 2∫f q`, `L_P = ∫q²`, `M_P = 2∫q`, and `N_P = ∫f²` (the joint without spring).
//! Table 1's `K̂ = (q̂_e H_P − I_P) / (2(q̂_e² T + L_P − q̂_e M_P))` and
//! `q̂_e = (H_P + K̂ M_P)/(2K̂ T)` are this `J₂`'s stationarity conditions (checked in the
//! tests).
//!
//! - [`optimal`]: the optimal `K̂` (and `q̂_e`) from these coefficients and bounds (eq. (46)-(49),
//!   Table 1, cases 1-3), nonlinear springs (Remark 4) and the single-joint closed forms of §3.4.1.

pub mod optimal;

pub mod coefficients;
pub mod dynamics;
pub mod error;
pub mod spectral;
pub mod trajectory;
pub mod trajopt;

/// The SEA cost coefficients of one joint over one cycle (see the [module docs](self)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SeaCoefficients {
    /// `A_S = ∫a² dt`.
    pub a_s: f64,
    /// `B_S = ∫2ab dt`.
    pub b_s: f64,
    /// `C_S = ∫(2ac + b²) dt`.
    pub c_s: f64,
    /// `D_S = ∫2bc dt`.
    pub d_s: f64,
    /// `E_S = ∫c² dt` (`J₁` of the rigid actuator, `K → ∞`).
    pub e_s: f64,
    /// `F_S = ∫(J_m f̈)² dt`.
    pub f_s: f64,
    /// `G_S = ∫2J_m f̈ (J_m q̈_d + f) dt`.
    pub g_s: f64,
    /// `H_S = ∫(J_m q̈_d + f)² dt` (`J₂` of the rigid actuator).
    pub h_s: f64,
}

impl SeaCoefficients {
    /// `J₁(K)` (W² s) for a stiffness `k_nm_per_rad > 0`.
    pub fn j1(&self, k_nm_per_rad: f64) -> f64 {
        let x = 1.0 / k_nm_per_rad;
        (((self.a_s * x + self.b_s) * x + self.c_s) * x + self.d_s) * x + self.e_s
    }

    /// `J₂(K)` (N² m² s) for a stiffness `k_nm_per_rad > 0`, eq. (47).
    pub fn j2(&self, k_nm_per_rad: f64) -> f64 {
        let x = 1.0 / k_nm_per_rad;
        (self.f_s * x + self.g_s) * x + self.h_s
    }
}

/// The PEA cost coefficients of one joint over one cycle (see the [module docs](self)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PeaCoefficients {
    /// The period `T` (s).
    pub period_secs: f64,
    /// `A_P = ∫f² q̇² dt` (`J₁` of the joint without spring).
    pub a_p: f64,
    /// `B_P = ∫2f q̇² dt`.
    pub b_p: f64,
    /// `C_P = ∫2f q̇² q dt`.
    pub c_p: f64,
    /// `D_P = ∫q̇² dt`.
    pub d_p: f64,
    /// `E_P = ∫2q̇² q dt`.
    pub e_p: f64,
    /// `F_P = ∫q̇² q² dt`.
    pub f_p: f64,
    /// `H_P = 2∫f dt`.
    pub h_p: f64,
    /// `I_P = 2∫f q dt`.
    pub i_p: f64,
    /// `L_P = ∫q² dt`.
    pub l_p: f64,
    /// `M_P = 2∫q dt`.
    pub m_p: f64,
    /// `N_P = ∫f² dt` (`J₂` of the joint without spring).
    pub n_p: f64,
}

impl PeaCoefficients {
    /// `J₁(K, q_e)` for stiffness `k_nm_per_rad ≥ 0` and pre-load `q_e_rad`.
    pub fn j1(&self, k_nm_per_rad: f64, q_e_rad: f64) -> f64 {
        let (k, e) = (k_nm_per_rad, q_e_rad);
        self.a_p
            + k * (self.c_p - e * self.b_p)
            + k * k * (self.f_p - e * self.e_p + e * e * self.d_p)
    }

    /// `J₂(K, q_e)` for stiffness `k_nm_per_rad ≥ 0` and pre-load `q_e_rad`.
    pub fn j2(&self, k_nm_per_rad: f64, q_e_rad: f64) -> f64 {
        let (k, e) = (k_nm_per_rad, q_e_rad);
        self.n_p
            + k * (self.i_p - e * self.h_p)
            + k * k * (self.l_p - e * self.m_p + e * e * self.period_secs)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    /// A sampled cycle of a single joint: `q = B + A sin ωt`, `f = M q̈ + mgL cos q` (a link
    /// with inertia `M` about its axis, gravity along −y), by the midpoint rule.
    #[allow(clippy::type_complexity)]
    fn cycle(
        n: usize,
    ) -> (
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        f64,
    ) {
        let (a, b, w, m, mgl) = (0.7, 0.3, 4.5, 0.00135, 0.13);
        let t = core::f64::consts::TAU / w;
        let dt = t / n as f64;
        let (mut q, mut qd, mut qdd, mut f, mut fd, mut fdd) = (
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
            Vec::new(),
        );
        for i in 0..n {
            let tt = (i as f64 + 0.5) * dt;
            let (s, c) = (w * tt).sin_cos();
            let (x, v, acc, jerk, snap) = (
                b + a * s,
                a * w * c,
                -a * w * w * s,
                -a * w * w * w * c,
                a * w.powi(4) * s,
            );
            q.push(x);
            qd.push(v);
            qdd.push(acc);
            f.push(m * acc + mgl * x.cos());
            fd.push(m * jerk - mgl * x.sin() * v);
            fdd.push(m * snap - mgl * (x.cos() * v * v + x.sin() * acc));
        }
        (q, qd, qdd, f, fd, fdd, dt)
    }

    #[test]
    fn the_sea_costs_are_the_integrals_of_their_torque_and_power() {
        let (q, qd, qdd, f, fd, fdd, dt) = cycle(4000);
        let _ = q;
        let jm = 1e-5;
        let mut c = SeaCoefficients::default();
        for i in 0..f.len() {
            let a = jm * fdd[i] * fd[i];
            let b = jm * (fdd[i] * qd[i] + fd[i] * qdd[i]) + f[i] * fd[i];
            let cc = jm * qdd[i] * qd[i] + f[i] * qd[i];
            c.a_s += a * a * dt;
            c.b_s += 2.0 * a * b * dt;
            c.c_s += (2.0 * a * cc + b * b) * dt;
            c.d_s += 2.0 * b * cc * dt;
            c.e_s += cc * cc * dt;
            let g = jm * qdd[i] + f[i];
            c.f_s += (jm * fdd[i]).powi(2) * dt;
            c.g_s += 2.0 * jm * fdd[i] * g * dt;
            c.h_s += g * g * dt;
        }
        for k in [0.05, 0.3, 2.0, 50.0] {
            // Direct: θ = f/K + q, τ = J_m θ̈ + K(θ − q) (eq. (40) with eq. (41)).
            let (mut j1, mut j2) = (0.0, 0.0);
            for i in 0..f.len() {
                let theta_d = fd[i] / k + qd[i];
                let theta_dd = fdd[i] / k + qdd[i];
                let tau = jm * theta_dd + f[i];
                j1 += (tau * theta_d).powi(2) * dt;
                j2 += tau * tau * dt;
            }
            assert!(
                (c.j1(k) - j1).abs() <= 1e-9 * j1.abs().max(1e-12),
                "{k}: {} vs {j1}",
                c.j1(k)
            );
            assert!((c.j2(k) - j2).abs() <= 1e-9 * j2.abs().max(1e-12), "{k}");
        }
        // K → ∞: the rigid actuator.
        assert!((c.j1(1e12) - c.e_s).abs() <= 1e-9 * c.e_s);
        assert!((c.j2(1e12) - c.h_s).abs() <= 1e-9 * c.h_s);
    }

    #[test]
    fn the_pea_costs_and_table_1s_j2_conditions() {
        let (q, qd, _, f, _, _, dt) = cycle(4000);
        let t = dt * q.len() as f64;
        let mut c = PeaCoefficients {
            period_secs: t,
            ..PeaCoefficients::default()
        };
        for i in 0..f.len() {
            let v2 = qd[i] * qd[i];
            c.a_p += f[i] * f[i] * v2 * dt;
            c.b_p += 2.0 * f[i] * v2 * dt;
            c.c_p += 2.0 * f[i] * v2 * q[i] * dt;
            c.d_p += v2 * dt;
            c.e_p += 2.0 * v2 * q[i] * dt;
            c.f_p += v2 * q[i] * q[i] * dt;
            c.h_p += 2.0 * f[i] * dt;
            c.i_p += 2.0 * f[i] * q[i] * dt;
            c.l_p += q[i] * q[i] * dt;
            c.m_p += 2.0 * q[i] * dt;
            c.n_p += f[i] * f[i] * dt;
        }
        for (k, e) in [(0.0, 0.0), (0.1, 0.4), (1.5, -0.2)] {
            let (mut j1, mut j2) = (0.0, 0.0);
            for i in 0..f.len() {
                let tau = f[i] + k * (q[i] - e);
                j1 += (tau * qd[i]).powi(2) * dt;
                j2 += tau * tau * dt;
            }
            assert!(
                (c.j1(k, e) - j1).abs() <= 1e-9 * j1.abs().max(1e-12),
                "{k} {e}"
            );
            assert!(
                (c.j2(k, e) - j2).abs() <= 1e-9 * j2.abs().max(1e-12),
                "{k} {e}"
            );
        }
        // Table 1's J₂ pair is stationary: solve it by fixed point and check the gradient.
        let (mut k, mut e) = (0.1, 0.3);
        for _ in 0..200 {
            k = (e * c.h_p - c.i_p) / (2.0 * (e * e * t + c.l_p - e * c.m_p));
            e = (c.h_p + k * c.m_p) / (2.0 * k * t);
        }
        let h = 1e-6;
        let dk = (c.j2(k + h, e) - c.j2(k - h, e)) / (2.0 * h);
        let de = (c.j2(k, e + h) - c.j2(k, e - h)) / (2.0 * h);
        assert!(dk.abs() < 1e-6 && de.abs() < 1e-6, "{k} {e}: {dk} {de}");
    }
}
