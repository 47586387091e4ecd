//! The optimal stiffness and pre-load of D3.2.2 §3.2 (eq. (46)-(49), Table 1, cases 1-3,
//! Remark 4) and the single-joint closed forms of §3.4.1.
//!
//! Everything here is `no_std`, allocation-free and never panics: bad input is a
//! [`ConfigError`] naming the field, a degenerate cost (no interior minimum) falls back to the
//! bounds.
//!
//! # SEA (eq. (46)-(49))
//! With `x = 1/K`, `J₂ = F_S x² + G_S x + H_S` (eq. (47)) is a parabola in `x`: its stationary
//! point is `K = −2F_S/G_S` (eq. (48)), a minimum when `F_S > 0` and `G_S < 0` (then `K > 0`).
//! [`sea_j2_optimum`] returns it when it lies in `[K_min, K_max]`, else the better bound
//! (eq. (49)); a parabola has no other minimum on the interval, so this is exact.
//!
//! `J₁ = A_S x⁴ + B_S x³ + C_S x² + D_S x + E_S`, so
//! `dJ₁/dK = −(4A_S + 3B_S K + 2C_S K² + D_S K³)/K⁵` and eq. (46) is the stationarity
//! condition (the paper's equation is right; its left side is `−K⁵ dJ₁/dK`).
//! [`sea_j1_optimum`] solves eq. (46) divided by `K³`, i.e. the cubic
//! `4A_S x³ + 3B_S x² + 2C_S x + D_S = 0` in `x` (its leading coefficient `4A_S = 4∫a²` is
//! the one that is never small for a moving joint, while eq. (46)'s `D_S` may vanish), by
//! [`real_cubic_roots`]; every root with `K = 1/x ∈ [K_min, K_max]` and both bounds are
//! compared by `J₁` and the smallest wins. A double root of the cubic (an inflection of `J₁`,
//! never a strict minimum) may be reported as one root or missed; that cannot change the
//! answer.
//!
//! # PEA (Table 1, cases 1-3)
//! With `u = K q_e`, both costs are quadratics in `(K, u)`:
//! `J₁ = A_P + C_P K − B_P u + F_P K² − E_P K u + D_P u²`,
//! `J₂ = N_P + I_P K − H_P u + L_P K² − M_P K u + T u²`,
//! positive semi-definite (each is `∫w (f + K q − u)²` with a weight `w ≥ 0`). The
//! stationarity system is linear in `(K, u)` and is solved in closed form; for `J₁` that is
//! Table 1's `K̂ = (B_P E_P − 2C_P D_P)/(4D_P F_P − E_P²)`,
//! `q̂_e = (C_P E_P − 2B_P F_P)/(2C_P D_P − B_P E_P)`; for `J₂` it solves Table 1's two coupled
//! equations together: `K̂ = (H_P M_P − 2I_P T)/(4L_P T − M_P²)`,
//! `q̂_e = (2L_P H_P − M_P I_P)/(H_P M_P − 2I_P T)`.
//!
//! When `(K̂, q̂_e)` is outside the box `[K_min, K_max] × [q_e,min, q_e,max]` (or the system is
//! singular), the box is a trapezoid in `(K, u)` — convex — and the cost convex on it, so the
//! constrained minimum lies on one of the four edges. [`pea_optimum`] minimizes the cost on
//! each edge exactly: on `K = K_min` and `K = K_max` the cost is a parabola in `q_e` whose
//! vertex is the conditional optimum `q̂_e(K) = (B_P + K E_P)/(2K D_P)` (`J₁`) or
//! `(H_P + K M_P)/(2K T)` (`J₂`, Table 1's second formula), clamped into the pre-load bounds;
//! on `q_e = q_e,min` and `q_e = q_e,max` it is a parabola in `K` with vertex
//! `K̂(q_e) = (q_e B_P − C_P)/(2(F_P − q_e E_P + q_e² D_P))` (`J₁`) or Table 1's first `J₂`
//! formula, clamped into the stiffness bounds. The best of the four is returned. This contains
//! the paper's cases 1 (`K` at a bound, `q_e` its conditional optimum), 2 (`q_e` at a bound,
//! `K` its conditional optimum) and 3 (the corners, reached when a clamp is active), but
//! always examines all four edges: the paper picks the case from which of `K̂`, `q̂_e` is out
//! of range, and the edge it then searches need not hold the constrained minimum (the
//! unconstrained `q̂_e` being in range does not make the optimum's `q_e` interior).
//!
//! # Nonlinear springs (Remark 4)
//! [`sea_nonlinear_optimum`] and [`pea_nonlinear_optimum`] take a spring `τ_e(φ, p)`
//! ([`SpringCurve`]: the qbmove's eq. (87) with the preset `d` as `p`, or the linear spring
//! with `K` as `p`) and per-sample slices of one cycle ([`CycleSamples`]) and minimize `J₁` or
//! `J₂` over `p` in the spring's input range: the cost on a uniform grid, then golden-section
//! search in the two grid cells around the best grid point. The costs are the rectangle rule
//! over the samples (exact to spectral accuracy for a periodic cycle sampled uniformly).
//!
//! SEA (eq. (50), (52)-(53)): with the deflection `φ = q − θ` and `f = −τ_e(φ)` (eq. (50),
//! the convention of [`crate::model::spring`]), `φ` solves `τ_e(φ) = −f` (bracketed root
//! finder), and differentiating `τ_e(φ(t)) = −f(t)` with `σ = ∂τ_e/∂φ`, `σ' = ∂σ/∂φ`:
//! `φ̇ = −ḟ/σ(φ)`, `φ̈ = −(f̈ + σ'(φ) φ̇²)/σ(φ)`; then `θ = q − φ`, `θ̇ = q̇ − φ̇`,
//! `θ̈ = q̈ − φ̈` and `τ = J_m θ̈ + f` (eq. (53)). For `τ_e = Kφ` these are eq. (41)-(44).
//!
//! PEA (eq. (54)): `τ = f + τ_e(q − q_e, p)` and `θ̇ = q̇`, with the pre-load `q_e` given
//! ([`pea_nonlinear_optimum`]) or searched too, nested inside the parameter search and within
//! pre-load bounds ([`pea_nonlinear_optimum_with_preload`]).
//!
//! # Single joint (§3.4.1)
//! For `q_d = B + A sin ωt` and the joint of eq. (62)-(63), with the Bessel functions
//! [`bessel_j`]: the PEA `J₁` optimum ([`pea_j1_single_joint`], as printed) and the PEA `J₂`
//! optimum ([`pea_j2_single_joint`]) `K̂ = ω²M + 2mgL J₁(A) sin B / A`,
//! `q̂_e = B + mgL J₀(A) cos B / K̂`. **The printed `J₂` pre-load is wrong**: it reads
//! `B + A mgL J₀(A) cos B / (A² ω² M + 2mgL J₁(A) sin B)`, whose denominator should have `A`,
//! not `A²` (the `J₂` optimum projects `τ` on `{1, sin ωt}`: `K(B − q_e)` cancels the mean of
//! `f`, `−mgL J₀(A) cos B`); the tests show the printed value is not stationary and the
//! corrected one is the numerical optimum. The small-amplitude limits:
//! [`pea_small_amplitude_stiffness`] `K = ω²M + mgL sin B` and
//! [`sea_j2_small_amplitude_stiffness`] `K = M J_m ω²/(M + J_m)` (`B = 0`, `c = 0`).

use super::{PeaCoefficients, SeaCoefficients};
use crate::control::kick::root::{Tolerance, find_root};
use crate::error::{Allowed, ConfigError, finite, non_negative, positive};
use crate::math::{sin_cos, sinh_cosh, sqrt};
use crate::model::spring::{LinearSpring, QbmoveSpring, Spring};

#[cfg(test)]
mod tests;

/// Which cost index (eq. (36)-(37)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cost {
    /// `J₁ = ∫(τ θ̇)² dt`, squared power (eq. (36)).
    SquaredPower,
    /// `J₂ = ∫τ² dt`, squared torque (eq. (37)).
    SquaredTorque,
}

/// Stiffness bounds `0 < K_min < K_max` (N m/rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessBounds {
    /// `K_min` (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// `K_max` (N m/rad).
    pub k_max_nm_per_rad: f64,
}

impl StiffnessBounds {
    /// Checked bounds: both finite, `K_min > 0` and `K_min < K_max`.
    pub fn new(k_min_nm_per_rad: f64, k_max_nm_per_rad: f64) -> Result<Self, ConfigError> {
        positive("k_min_nm_per_rad", k_min_nm_per_rad)?;
        positive("k_max_nm_per_rad", k_max_nm_per_rad)?;
        if k_min_nm_per_rad >= k_max_nm_per_rad {
            return Err(ConfigError::new(
                "k_min_nm_per_rad",
                k_min_nm_per_rad,
                Allowed::AtMost {
                    max: k_max_nm_per_rad,
                    reason: "k_min must be below k_max",
                },
            ));
        }
        Ok(Self {
            k_min_nm_per_rad,
            k_max_nm_per_rad,
        })
    }

    fn check(&self) -> Result<(), ConfigError> {
        Self::new(self.k_min_nm_per_rad, self.k_max_nm_per_rad).map(|_| ())
    }
}

/// Pre-load bounds `q_e,min < q_e,max` (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PreloadBounds {
    /// `q_e,min` (rad).
    pub q_e_min_rad: f64,
    /// `q_e,max` (rad).
    pub q_e_max_rad: f64,
}

impl PreloadBounds {
    /// Checked bounds: both finite, `q_e,min < q_e,max`.
    pub fn new(q_e_min_rad: f64, q_e_max_rad: f64) -> Result<Self, ConfigError> {
        finite("q_e_min_rad", q_e_min_rad)?;
        finite("q_e_max_rad", q_e_max_rad)?;
        if q_e_min_rad >= q_e_max_rad {
            return Err(ConfigError::new(
                "q_e_min_rad",
                q_e_min_rad,
                Allowed::AtMost {
                    max: q_e_max_rad,
                    reason: "q_e_min must be below q_e_max",
                },
            ));
        }
        Ok(Self {
            q_e_min_rad,
            q_e_max_rad,
        })
    }

    fn check(&self) -> Result<(), ConfigError> {
        Self::new(self.q_e_min_rad, self.q_e_max_rad).map(|_| ())
    }
}

/// Up to three real numbers, ascending.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Roots {
    values: [f64; 3],
    len: usize,
}

impl Roots {
    /// The roots, ascending.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len.min(3)]
    }

    fn push(&mut self, x: f64) {
        if self.len < 3 && x.is_finite() {
            self.values[self.len] = x;
            self.len += 1;
        }
    }

    fn sort(&mut self) {
        let v = &mut self.values[..self.len.min(3)];
        for i in 1..v.len() {
            let mut j = i;
            while j > 0 && v[j - 1] > v[j] {
                v.swap(j - 1, j);
                j -= 1;
            }
        }
    }
}

/// Where a one-parameter optimum lies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Candidate {
    /// A stationary point inside the bounds (eq. (46)/(48), or the interior search minimum).
    Stationary,
    /// The lower bound (eq. (49)).
    LowerBound,
    /// The upper bound (eq. (49)).
    UpperBound,
}

/// The optimal SEA stiffness of one joint ([`sea_j1_optimum`], [`sea_j2_optimum`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaOptimum {
    /// `K̂` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// The cost at `K̂`.
    pub cost: f64,
    /// The cost at `K_min`.
    pub cost_at_k_min: f64,
    /// The cost at `K_max`.
    pub cost_at_k_max: f64,
    /// The rigid actuator's cost (`K → ∞`): `E_S` for `J₁`, `H_S` for `J₂`.
    pub cost_rigid: f64,
    /// `1 − cost/cost_rigid` (0 when the rigid cost is 0).
    pub saving_fraction: f64,
    /// Which candidate won.
    pub candidate: Candidate,
    /// Every real positive stationary stiffness (N m/rad), admissible or not: the positive
    /// roots of eq. (46) for `J₁`; eq. (48)'s `−2F_S/G_S` for `J₂` when positive (a maximum if
    /// `F_S < 0`).
    pub stationary_nm_per_rad: Roots,
}

fn saving(cost: f64, rigid: f64) -> f64 {
    if rigid > 0.0 { 1.0 - cost / rigid } else { 0.0 }
}

fn check_sea(c: &SeaCoefficients) -> Result<(), ConfigError> {
    finite("a_s", c.a_s)?;
    finite("b_s", c.b_s)?;
    finite("c_s", c.c_s)?;
    finite("d_s", c.d_s)?;
    finite("e_s", c.e_s)?;
    finite("f_s", c.f_s)?;
    finite("g_s", c.g_s)?;
    finite("h_s", c.h_s)?;
    Ok(())
}

fn check_pea(c: &PeaCoefficients) -> Result<(), ConfigError> {
    finite("period_secs", c.period_secs)?;
    finite("a_p", c.a_p)?;
    finite("b_p", c.b_p)?;
    finite("c_p", c.c_p)?;
    finite("d_p", c.d_p)?;
    finite("e_p", c.e_p)?;
    finite("f_p", c.f_p)?;
    finite("h_p", c.h_p)?;
    finite("i_p", c.i_p)?;
    finite("l_p", c.l_p)?;
    finite("m_p", c.m_p)?;
    finite("n_p", c.n_p)?;
    Ok(())
}

/// Of the candidates `(K, J)`, the one with the smallest `J` (the first on ties).
fn best_of(
    k_min: f64,
    j_min: f64,
    k_max: f64,
    j_max: f64,
    interior: &[(f64, f64)],
) -> (f64, f64, Candidate) {
    let mut best = (k_min, j_min, Candidate::LowerBound);
    if j_max < best.1 {
        best = (k_max, j_max, Candidate::UpperBound);
    }
    for &(k, j) in interior {
        if j < best.1 {
            best = (k, j, Candidate::Stationary);
        }
    }
    best
}

/// The SEA stiffness minimizing `J₂` (eq. (47)) in `[K_min, K_max]`: eq. (48)'s
/// `K̂ = −2F_S/G_S` when it is an admissible minimum, else the better bound (eq. (49)).
pub fn sea_j2_optimum(
    c: &SeaCoefficients,
    bounds: StiffnessBounds,
) -> Result<SeaOptimum, ConfigError> {
    check_sea(c)?;
    bounds.check()?;
    let (lo, hi) = (bounds.k_min_nm_per_rad, bounds.k_max_nm_per_rad);
    let mut stationary = Roots::default();
    let mut interior = [(0.0, 0.0); 1];
    let mut n = 0;
    if c.g_s != 0.0 {
        let k = -2.0 * c.f_s / c.g_s;
        if k > 0.0 {
            stationary.push(k);
            // A minimum of the parabola in x = 1/K needs F_S > 0 (then G_S < 0 as K > 0).
            if c.f_s > 0.0 && (lo..=hi).contains(&k) {
                interior[0] = (k, c.j2(k));
                n = 1;
            }
        }
    }
    let (j_lo, j_hi) = (c.j2(lo), c.j2(hi));
    let (k, j, candidate) = best_of(lo, j_lo, hi, j_hi, &interior[..n]);
    Ok(SeaOptimum {
        stiffness_nm_per_rad: k,
        cost: j,
        cost_at_k_min: j_lo,
        cost_at_k_max: j_hi,
        cost_rigid: c.h_s,
        saving_fraction: saving(j, c.h_s),
        candidate,
        stationary_nm_per_rad: stationary,
    })
}

/// The SEA stiffness minimizing `J₁` in `[K_min, K_max]`: the roots of eq. (46) and both
/// bounds compared by `J₁` (see the [module docs](self)).
pub fn sea_j1_optimum(
    c: &SeaCoefficients,
    bounds: StiffnessBounds,
) -> Result<SeaOptimum, ConfigError> {
    check_sea(c)?;
    bounds.check()?;
    let (lo, hi) = (bounds.k_min_nm_per_rad, bounds.k_max_nm_per_rad);
    // Eq. (46) / K³ in x = 1/K.
    let xs = real_cubic_roots(4.0 * c.a_s, 3.0 * c.b_s, 2.0 * c.c_s, c.d_s);
    let mut stationary = Roots::default();
    let mut interior = [(0.0, 0.0); 3];
    let mut n = 0;
    for &x in xs.as_slice().iter().rev() {
        if x > 0.0 {
            let k = 1.0 / x;
            stationary.push(k);
            if (lo..=hi).contains(&k) {
                interior[n] = (k, c.j1(k));
                n += 1;
            }
        }
    }
    stationary.sort();
    let (j_lo, j_hi) = (c.j1(lo), c.j1(hi));
    let (k, j, candidate) = best_of(lo, j_lo, hi, j_hi, &interior[..n]);
    Ok(SeaOptimum {
        stiffness_nm_per_rad: k,
        cost: j,
        cost_at_k_min: j_lo,
        cost_at_k_max: j_hi,
        cost_rigid: c.e_s,
        saving_fraction: saving(j, c.e_s),
        candidate,
        stationary_nm_per_rad: stationary,
    })
}

/// [`sea_j1_optimum`] or [`sea_j2_optimum`] by `cost`.
pub fn sea_optimum(
    c: &SeaCoefficients,
    cost: Cost,
    bounds: StiffnessBounds,
) -> Result<SeaOptimum, ConfigError> {
    match cost {
        Cost::SquaredPower => sea_j1_optimum(c, bounds),
        Cost::SquaredTorque => sea_j2_optimum(c, bounds),
    }
}

fn quadratic_roots(a: f64, b: f64, c: f64) -> Roots {
    let mut r = Roots::default();
    if a == 0.0 {
        if b != 0.0 {
            r.push(-c / b);
        }
        return r;
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return r;
    }
    let s = sqrt(disc);
    let q = -0.5 * (b + if b < 0.0 { -s } else { s });
    if q == 0.0 {
        // b = 0 and c = 0: a double root at 0.
        r.push(0.0);
        r.push(0.0);
    } else {
        r.push(q / a);
        r.push(c / q);
    }
    r.sort();
    r
}

/// The real roots of `a x³ + b x² + c x + d = 0`, ascending (a quadratic or linear equation
/// when the leading coefficients are 0; none when all are 0 or any is not finite).
///
/// The depressed cubic `t³ + p t + q` (`x = t − b/(3a)`) is solved by the trigonometric method
/// when it has three real roots and by Cardano's formula (the cancellation-free branch) when it
/// has one; each root is then polished by Newton's method on the original polynomial, a step
/// kept only when it lowers `|poly(x)|`.
pub fn real_cubic_roots(a: f64, b: f64, c: f64, d: f64) -> Roots {
    if !(a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite()) {
        return Roots::default();
    }
    if a == 0.0 {
        return quadratic_roots(b, c, d);
    }
    let (bb, cc, dd) = (b / a, c / a, d / a);
    let shift = bb / 3.0;
    let p = cc - bb * shift;
    let q = 2.0 * shift * shift * shift - cc * shift + dd;
    let mut r = Roots::default();
    let half_q = 0.5 * q;
    let third_p = p / 3.0;
    let disc = half_q * half_q + third_p * third_p * third_p;
    if disc > 0.0 {
        let s = sqrt(disc);
        let u = libm::cbrt(-half_q - if half_q < 0.0 { -s } else { s });
        let t = if u == 0.0 { 0.0 } else { u - third_p / u };
        r.push(t - shift);
    } else if p == 0.0 {
        r.push(libm::cbrt(-q) - shift);
    } else {
        let m = 2.0 * sqrt(-third_p);
        let arg = (3.0 * q / (p * m)).clamp(-1.0, 1.0);
        let phi = libm::acos(arg) / 3.0;
        for k in 0..3 {
            let ang = phi - 2.0 * core::f64::consts::PI * k as f64 / 3.0;
            r.push(m * libm::cos(ang) - shift);
        }
    }
    let poly = |x: f64| ((a * x + b) * x + c) * x + d;
    let dpoly = |x: f64| (3.0 * a * x + 2.0 * b) * x + c;
    for i in 0..r.len {
        let mut x = r.values[i];
        let mut px = poly(x);
        for _ in 0..8 {
            let dp = dpoly(x);
            if dp == 0.0 || px == 0.0 {
                break;
            }
            let xn = x - px / dp;
            let pn = poly(xn);
            if pn.is_nan() || pn.abs() >= px.abs() {
                break;
            }
            x = xn;
            px = pn;
        }
        r.values[i] = x;
    }
    r.sort();
    r
}

/// Which of the paper's §3.2 cases the PEA optimum fell in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PeaCase {
    /// The unconstrained optimum (Table 1) lies in the box.
    Interior,
    /// Case 1: `K` at a bound, `q_e` the conditional optimum there (strictly inside its range).
    StiffnessAtBound,
    /// Case 2: `q_e` at a bound, `K` the conditional optimum there (strictly inside its range).
    PreloadAtBound,
    /// Case 3: a corner of the box.
    Corner,
}

/// The optimal PEA stiffness and pre-load of one joint ([`pea_optimum`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeaOptimum {
    /// `K̂` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// `q̂_e` (rad).
    pub preload_rad: f64,
    /// The cost at `(K̂, q̂_e)`.
    pub cost: f64,
    /// The least cost with `K = K_min` over the pre-load bounds.
    pub cost_at_k_min: f64,
    /// The least cost with `K = K_max` over the pre-load bounds.
    pub cost_at_k_max: f64,
    /// The cost without spring (`K = 0`): `A_P` for `J₁`, `N_P` for `J₂`.
    pub cost_rigid: f64,
    /// `1 − cost/cost_rigid` (0 when the rigid cost is 0).
    pub saving_fraction: f64,
    /// Which case applied.
    pub case: PeaCase,
    /// The unconstrained stationary point `(K, q_e)` of Table 1, when the stationarity system
    /// is regular and `K ≠ 0`.
    pub unconstrained: Option<(f64, f64)>,
}

/// `J = c0 + ck K + cu u + ckk K² + cku K u + cuu u²` with `u = K q_e`.
#[derive(Clone, Copy)]
struct Quad {
    c0: f64,
    ck: f64,
    cu: f64,
    ckk: f64,
    cku: f64,
    cuu: f64,
}

impl Quad {
    fn new(c: &PeaCoefficients, cost: Cost) -> Self {
        match cost {
            Cost::SquaredPower => Self {
                c0: c.a_p,
                ck: c.c_p,
                cu: -c.b_p,
                ckk: c.f_p,
                cku: -c.e_p,
                cuu: c.d_p,
            },
            Cost::SquaredTorque => Self {
                c0: c.n_p,
                ck: c.i_p,
                cu: -c.h_p,
                ckk: c.l_p,
                cku: -c.m_p,
                cuu: c.period_secs,
            },
        }
    }

    /// The unconstrained stationary `(K, q_e)`.
    fn stationary(&self) -> Option<(f64, f64)> {
        let det = 4.0 * self.ckk * self.cuu - self.cku * self.cku;
        if det.is_nan() || det <= 0.0 {
            return None;
        }
        let k = (self.cku * self.cu - 2.0 * self.ck * self.cuu) / det;
        let u = (self.cku * self.ck - 2.0 * self.cu * self.ckk) / det;
        if k == 0.0 {
            return None;
        }
        let e = u / k;
        if k.is_finite() && e.is_finite() {
            Some((k, e))
        } else {
            None
        }
    }
}

/// The minimum of `α + β x + γ x²` over `[lo, hi]`: `(x, is the vertex)`.
fn parabola_min(
    beta: f64,
    gamma: f64,
    lo: f64,
    hi: f64,
    value: impl Fn(f64) -> f64,
) -> (f64, bool) {
    if gamma > 0.0 {
        let v = -beta / (2.0 * gamma);
        if v > lo && v < hi {
            return (v, true);
        }
    }
    if value(hi) < value(lo) {
        (hi, false)
    } else {
        (lo, false)
    }
}

/// The PEA stiffness and pre-load minimizing `J₁` or `J₂` over the box: Table 1 in closed form,
/// else the exact minimum over the four edges (see the [module docs](self)).
pub fn pea_optimum(
    c: &PeaCoefficients,
    cost: Cost,
    k_bounds: StiffnessBounds,
    q_e_bounds: PreloadBounds,
) -> Result<PeaOptimum, ConfigError> {
    check_pea(c)?;
    k_bounds.check()?;
    q_e_bounds.check()?;
    let j = |k: f64, e: f64| match cost {
        Cost::SquaredPower => c.j1(k, e),
        Cost::SquaredTorque => c.j2(k, e),
    };
    let qd = Quad::new(c, cost);
    let (k_lo, k_hi) = (k_bounds.k_min_nm_per_rad, k_bounds.k_max_nm_per_rad);
    let (e_lo, e_hi) = (q_e_bounds.q_e_min_rad, q_e_bounds.q_e_max_rad);
    // Best q_e on the edge K = k: J(e) = … + e K(cu + cku K) + e² cuu K².
    let on_k = |k: f64| {
        let (e, vertex) = parabola_min(k * (qd.cu + qd.cku * k), qd.cuu * k * k, e_lo, e_hi, |e| {
            j(k, e)
        });
        (k, e, j(k, e), vertex)
    };
    // Best K on the edge q_e = e: J(K) = … + K(ck + cu e) + K²(ckk + cku e + cuu e²).
    let on_e = |e: f64| {
        let (k, vertex) = parabola_min(
            qd.ck + qd.cu * e,
            qd.ckk + e * (qd.cku + e * qd.cuu),
            k_lo,
            k_hi,
            |k| j(k, e),
        );
        (k, e, j(k, e), vertex)
    };
    let at_k_min = on_k(k_lo);
    let at_k_max = on_k(k_hi);
    let rigid = qd.c0;
    let unconstrained = qd.stationary();
    let (k, e, jv, case) = match unconstrained {
        Some((k, e)) if k >= k_lo && k <= k_hi && e >= e_lo && e <= e_hi => {
            (k, e, j(k, e), PeaCase::Interior)
        }
        _ => {
            let edges = [
                (at_k_min, PeaCase::StiffnessAtBound),
                (at_k_max, PeaCase::StiffnessAtBound),
                (on_e(e_lo), PeaCase::PreloadAtBound),
                (on_e(e_hi), PeaCase::PreloadAtBound),
            ];
            let mut best = edges[0];
            for &cand in &edges[1..] {
                if cand.0.2 < best.0.2 {
                    best = cand;
                }
            }
            let ((k, e, jv, vertex), case) = best;
            (k, e, jv, if vertex { case } else { PeaCase::Corner })
        }
    };
    Ok(PeaOptimum {
        stiffness_nm_per_rad: k,
        preload_rad: e,
        cost: jv,
        cost_at_k_min: at_k_min.2,
        cost_at_k_max: at_k_max.2,
        cost_rigid: rigid,
        saving_fraction: saving(jv, rigid),
        case,
        unconstrained,
    })
}

/// The Bessel function of the first kind `J_n(x)`, accurate to a few `1e-16` absolute for
/// every finite `x` (and relative to the value for `|x| < 2`); NaN for a non-finite `x`.
///
/// - `|x| < 2`: the power series `Σ_k (−1)^k (x/2)^{2k+n} / (k!(k+n)!)` (accurate relative to
///   the value, which matters for `J₂(A)/A²` at small `A`);
/// - `2 ≤ |x| < 25`: Bessel's integral `J_n(x) = (1/2π)∫₀^{2π} cos(nτ − x sin τ) dτ` by the
///   trapezoidal rule on `N ≥ |x| + n + 40` points. The integrand is periodic and entire, so
///   the rule's error is the aliased `J_{N±n}(x)`, below `1e-20` for that `N`;
/// - `|x| ≥ 25`: Hankel's asymptotic expansion
///   `J_n(x) = √(2/(πx)) (P cos χ − Q sin χ)`, `χ = x − nπ/2 − π/4`, summed up to its smallest
///   term (about `e^{−2|x|}`, below `1e-21`). (For `n ≳ √|x|` the switch points should move
///   up; this crate needs `n ≤ 2`.)
pub fn bessel_j(n: u32, x: f64) -> f64 {
    if !x.is_finite() {
        return f64::NAN;
    }
    let ax = x.abs();
    if ax < 2.0 {
        bessel_series(n, x)
    } else if ax < BESSEL_ASYMPTOTIC_FROM {
        bessel_integral(n, x)
    } else {
        // J_n(−x) = (−1)^n J_n(x).
        let v = bessel_asymptotic(n, ax);
        if x < 0.0 && n % 2 == 1 { -v } else { v }
    }
}

/// Where [`bessel_j`] switches to the asymptotic expansion.
const BESSEL_ASYMPTOTIC_FROM: f64 = 25.0;

fn bessel_series(n: u32, x: f64) -> f64 {
    let h = 0.5 * x;
    let mut term = 1.0;
    for i in 1..=n {
        term *= h / i as f64;
    }
    let h2 = h * h;
    let mut sum = 0.0;
    let mut k = 0u32;
    while k < 60 {
        sum += term;
        k += 1;
        term *= -h2 / (k as f64 * (k + n) as f64);
        if term.abs() <= 1e-18 * sum.abs() {
            break;
        }
    }
    sum + term
}

fn bessel_integral(n: u32, x: f64) -> f64 {
    let count = (x.abs() + n as f64 + 40.0) as u64 + 1;
    let step = core::f64::consts::TAU / count as f64;
    let mut sum = 0.0;
    for i in 0..count {
        let tau = i as f64 * step;
        let (s, _) = sin_cos(tau);
        sum += libm::cos(n as f64 * tau - x * s);
    }
    sum / count as f64
}

/// Hankel's expansion for `x > 0`: the terms `a_k/x^k`, `a_k = Π_{j≤k}(4n² − (2j−1)²)/(k! 8^k)`,
/// alternate between `P` (even `k`, signs `+ − + …`) and `Q` (odd `k`).
fn bessel_asymptotic(n: u32, x: f64) -> f64 {
    let mu = 4.0 * (n as f64) * (n as f64);
    let (mut p, mut q) = (0.0, 0.0);
    let mut term: f64 = 1.0; // a_k / x^k
    let mut last = f64::INFINITY;
    for k in 0..200u32 {
        if term.abs() >= last {
            break;
        }
        last = term.abs();
        // (−1)^⌊k/2⌋ goes into P for even k and into Q for odd k.
        let sign = if (k / 2) % 2 == 0 { 1.0 } else { -1.0 };
        if k % 2 == 0 {
            p += sign * term;
        } else {
            q += sign * term;
        }
        let j = (2 * k + 1) as f64;
        term *= (mu - j * j) / ((k + 1) as f64 * 8.0 * x);
        if term == 0.0 {
            break;
        }
    }
    let chi = x - (n as f64 * 0.5 + 0.25) * core::f64::consts::PI;
    let (s, c) = sin_cos(chi);
    sqrt(2.0 / (core::f64::consts::PI * x)) * (p * c - q * s)
}

pub use super::dynamics::SingleJoint;
pub use super::trajectory::Sinusoid;

/// A PEA stiffness and pre-load from a closed form.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessPreload {
    /// `K` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// `q_e` (rad); not finite if `K = 0`.
    pub preload_rad: f64,
}

fn check_joint(j: &SingleJoint, t: &Sinusoid) -> Result<(), ConfigError> {
    positive("inertia_kg_m2", j.inertia_kg_m2)?;
    non_negative("damping_nm_s_per_rad", j.damping_nm_s_per_rad)?;
    finite("mgl_nm", j.mgl_nm)?;
    finite("offset_rad", t.offset_rad)?;
    positive("amplitude_rad", t.amplitude_rad)?;
    positive("omega_rad_per_sec", t.omega_rad_per_sec)?;
    Ok(())
}

/// §3.4.1's PEA `J₁` optimum: `K̂ = ω²M + 8mgL J₂(A) sin B / A²`,
/// `q̂_e = B + 2mgL A J₁(A) cos B / (A²ω²M + 8mgL J₂(A) sin B)` (as printed; the damping `c`
/// does not enter).
pub fn pea_j1_single_joint(j: &SingleJoint, t: &Sinusoid) -> Result<StiffnessPreload, ConfigError> {
    check_joint(j, t)?;
    let (a, b, w) = (t.amplitude_rad, t.offset_rad, t.omega_rad_per_sec);
    let (sb, cb) = sin_cos(b);
    let mgl = j.mgl_nm;
    let k = w * w * j.inertia_kg_m2 + 8.0 * mgl * bessel_j(2, a) * sb / (a * a);
    Ok(StiffnessPreload {
        stiffness_nm_per_rad: k,
        preload_rad: b + 2.0 * mgl * a * bessel_j(1, a) * cb / (a * a * k),
    })
}

/// §3.4.1's PEA `J₂` optimum, **corrected**: `K̂ = ω²M + 2mgL J₁(A) sin B / A`,
/// `q̂_e = B + mgL J₀(A) cos B / K̂ = B + A mgL J₀(A) cos B / (A ω² M + 2mgL J₁(A) sin B)`
/// (the paper prints `A²ω²M` in the last denominator; see the [module docs](self)).
pub fn pea_j2_single_joint(j: &SingleJoint, t: &Sinusoid) -> Result<StiffnessPreload, ConfigError> {
    check_joint(j, t)?;
    let (a, b, w) = (t.amplitude_rad, t.offset_rad, t.omega_rad_per_sec);
    let (sb, cb) = sin_cos(b);
    let mgl = j.mgl_nm;
    let k = w * w * j.inertia_kg_m2 + 2.0 * mgl * bessel_j(1, a) * sb / a;
    Ok(StiffnessPreload {
        stiffness_nm_per_rad: k,
        preload_rad: b + mgl * bessel_j(0, a) * cb / k,
    })
}

/// §3.4.1's small-amplitude PEA stiffness (both costs): `K = ω²M + mgL sin B`, the resonance
/// of the joint linearized at `q = B`.
pub fn pea_small_amplitude_stiffness(j: &SingleJoint, t: &Sinusoid) -> Result<f64, ConfigError> {
    check_joint(j, t)?;
    let w = t.omega_rad_per_sec;
    Ok(w * w * j.inertia_kg_m2 + j.mgl_nm * sin_cos(t.offset_rad).0)
}

/// §3.4.1's small-amplitude SEA `J₂` stiffness for `B = 0`, `c = 0`:
/// `K = M J_m ω²/(M + J_m)`.
pub fn sea_j2_small_amplitude_stiffness(
    j: &SingleJoint,
    motor_inertia_kg_m2: f64,
    omega_rad_per_sec: f64,
) -> Result<f64, ConfigError> {
    positive("inertia_kg_m2", j.inertia_kg_m2)?;
    positive("motor_inertia_kg_m2", motor_inertia_kg_m2)?;
    positive("omega_rad_per_sec", omega_rad_per_sec)?;
    let (m, jm) = (j.inertia_kg_m2, motor_inertia_kg_m2);
    Ok(m * jm * omega_rad_per_sec * omega_rad_per_sec / (m + jm))
}

/// A spring torque `τ_e(φ, p)` with its first two derivatives in the deflection, for Remark 4.
pub trait SpringCurve {
    /// `(τ_e, σ = ∂τ_e/∂φ, σ' = ∂²τ_e/∂φ²)` at deflection `φ` (rad) and parameter `p`.
    fn torque_stiffness_slope(&self, deflection_rad: f64, parameter: f64) -> (f64, f64, f64);
    /// The parameter's range `[p_min, p_max]`.
    fn parameter_range(&self) -> (f64, f64);
    /// The stiffness at zero deflection for parameter `p` (N m/rad).
    fn stiffness_at_zero(&self, parameter: f64) -> f64 {
        self.torque_stiffness_slope(0.0, parameter).1
    }
}

/// The qbmove's eq. (87), parameter = the preset `d` (rad):
/// `σ' = 2a²k cosh(ad) sinh(aφ)`.
impl SpringCurve for QbmoveSpring {
    fn torque_stiffness_slope(&self, deflection_rad: f64, parameter: f64) -> (f64, f64, f64) {
        let (tau, sigma) = self.torque_and_stiffness(deflection_rad, parameter);
        let (_, ch_d) = sinh_cosh(self.a_per_rad * parameter);
        let (sh_p, _) = sinh_cosh(self.a_per_rad * deflection_rad);
        let slope = 2.0 * self.a_per_rad * self.a_per_rad * self.k_nm * ch_d * sh_p;
        (tau, sigma, slope)
    }
    fn parameter_range(&self) -> (f64, f64) {
        let r = self.input_range();
        (r.min, r.max)
    }
}

/// `τ_e = Kφ`, parameter = `K` (N m/rad).
impl SpringCurve for LinearSpring {
    fn torque_stiffness_slope(&self, deflection_rad: f64, parameter: f64) -> (f64, f64, f64) {
        (parameter * deflection_rad, parameter, 0.0)
    }
    fn parameter_range(&self) -> (f64, f64) {
        (self.k_min_nm_per_rad, self.k_max_nm_per_rad)
    }
}

/// One cycle of a joint sampled uniformly: the desired trajectory and the link-side inverse
/// dynamics `f(q̈, q̇, q)` with its time derivatives, all of one length.
#[derive(Clone, Copy, Debug)]
pub struct CycleSamples<'a> {
    /// `q_d` (rad).
    pub q_rad: &'a [f64],
    /// `q̇_d` (rad/s).
    pub q_dot_rad_per_sec: &'a [f64],
    /// `q̈_d` (rad/s²).
    pub q_ddot_rad_per_sec2: &'a [f64],
    /// `f` (N m).
    pub f_nm: &'a [f64],
    /// `ḟ` (N m/s).
    pub f_dot_nm_per_sec: &'a [f64],
    /// `f̈` (N m/s²).
    pub f_ddot_nm_per_sec2: &'a [f64],
    /// The sample spacing (s); the cost is `Σ g_i dt`.
    pub dt_secs: f64,
}

impl CycleSamples<'_> {
    fn check(&self) -> Result<usize, ConfigError> {
        positive("dt_secs", self.dt_secs)?;
        let n = self.q_rad.len();
        if n == 0 {
            return Err(ConfigError::new(
                "q_rad",
                0.0,
                Allowed::AtLeast {
                    min: 1.0,
                    reason: "samples needed",
                },
            ));
        }
        let lens = [
            ("q_dot_rad_per_sec", self.q_dot_rad_per_sec.len()),
            ("q_ddot_rad_per_sec2", self.q_ddot_rad_per_sec2.len()),
            ("f_nm", self.f_nm.len()),
            ("f_dot_nm_per_sec", self.f_dot_nm_per_sec.len()),
            ("f_ddot_nm_per_sec2", self.f_ddot_nm_per_sec2.len()),
        ];
        for (field, len) in lens {
            if len != n {
                return Err(ConfigError::new(
                    field,
                    len as f64,
                    Allowed::Range {
                        min: n as f64,
                        max: n as f64,
                    },
                ));
            }
        }
        Ok(n)
    }
}

/// The motor of a SEA with a nonlinear spring at one sample: `(θ, θ̇, θ̈)` (rad, rad/s, rad/s²)
/// from the link's `q, q̇, q̈` and `f, ḟ, f̈` (see the [module docs](self): `φ` solves
/// `τ_e(φ) = −f`, `φ̇ = −ḟ/σ`, `φ̈ = −(f̈ + σ'φ̇²)/σ`, `θ = q − φ`). Errors (field `f_nm`) when
/// the spring cannot deliver `−f` or its stiffness there is not positive.
pub fn sea_nonlinear_motor<S: SpringCurve>(
    spring: &S,
    parameter: f64,
    q: [f64; 3],
    f: [f64; 3],
) -> Result<[f64; 3], ConfigError> {
    let phi = invert_spring(spring, parameter, -f[0])?;
    let (_, sigma, slope) = spring.torque_stiffness_slope(phi, parameter);
    if !sigma.is_finite() || sigma <= 0.0 {
        return Err(ConfigError::new("f_nm", f[0], Allowed::Finite));
    }
    let phi_dot = -f[1] / sigma;
    let phi_ddot = -(f[2] + slope * phi_dot * phi_dot) / sigma;
    Ok([q[0] - phi, q[1] - phi_dot, q[2] - phi_ddot])
}

/// The deflection `φ` with `τ_e(φ, p) = target`.
fn invert_spring<S: SpringCurve>(spring: &S, p: f64, target: f64) -> Result<f64, ConfigError> {
    let bad = ConfigError::new(
        "f_nm",
        -target,
        Allowed::AtMost {
            max: f64::INFINITY,
            reason: "the spring cannot deliver this torque",
        },
    );
    if !target.is_finite() {
        return Err(ConfigError::new("f_nm", -target, Allowed::Finite));
    }
    let g = |phi: f64| spring.torque_stiffness_slope(phi, p).0 - target;
    let g0 = g(0.0);
    if g0 == 0.0 {
        return Ok(0.0);
    }
    let s0 = spring.stiffness_at_zero(p);
    let mut width = if s0 > 0.0 && s0.is_finite() {
        (target / s0).abs().max(1e-9)
    } else {
        1e-3
    };
    // τ_e is increasing: the root is above 0 when g(0) < 0.
    let dir = if g0 < 0.0 { 1.0 } else { -1.0 };
    let mut found = None;
    for _ in 0..80 {
        let end = dir * width;
        let ge = g(end);
        if !ge.is_finite() {
            break;
        }
        if (ge < 0.0) != (g0 < 0.0) || ge == 0.0 {
            found = Some(end);
            break;
        }
        width *= 2.0;
    }
    let end = found.ok_or(bad)?;
    let (lo, hi) = if end < 0.0 { (end, 0.0) } else { (0.0, end) };
    let tol = Tolerance {
        x_abs: 1e-15,
        ..Tolerance::DEFAULT
    };
    find_root(g, lo, hi, tol).map(|r| r.x).map_err(|_| bad)
}

/// The SEA cost with a nonlinear spring at parameter `p` (Remark 4, eq. (52)-(53)).
pub fn sea_nonlinear_cost<S: SpringCurve>(
    spring: &S,
    parameter: f64,
    cycle: &CycleSamples<'_>,
    motor_inertia_kg_m2: f64,
    cost: Cost,
) -> Result<f64, ConfigError> {
    let n = cycle.check()?;
    positive("motor_inertia_kg_m2", motor_inertia_kg_m2)?;
    let mut sum = 0.0;
    for i in 0..n {
        let q = [
            cycle.q_rad[i],
            cycle.q_dot_rad_per_sec[i],
            cycle.q_ddot_rad_per_sec2[i],
        ];
        let f = [
            cycle.f_nm[i],
            cycle.f_dot_nm_per_sec[i],
            cycle.f_ddot_nm_per_sec2[i],
        ];
        let th = sea_nonlinear_motor(spring, parameter, q, f)?;
        let tau = motor_inertia_kg_m2 * th[2] + f[0];
        sum += match cost {
            Cost::SquaredPower => (tau * th[1]) * (tau * th[1]),
            Cost::SquaredTorque => tau * tau,
        };
    }
    Ok(sum * cycle.dt_secs)
}

/// The PEA cost with a nonlinear spring at parameter `p` and pre-load `q_e` (eq. (54)):
/// `τ = f + τ_e(q − q_e, p)`, `θ̇ = q̇`.
pub fn pea_nonlinear_cost<S: SpringCurve>(
    spring: &S,
    parameter: f64,
    preload_rad: f64,
    cycle: &CycleSamples<'_>,
    cost: Cost,
) -> Result<f64, ConfigError> {
    let n = cycle.check()?;
    finite("preload_rad", preload_rad)?;
    let mut sum = 0.0;
    for i in 0..n {
        let tau = cycle.f_nm[i]
            + spring
                .torque_stiffness_slope(cycle.q_rad[i] - preload_rad, parameter)
                .0;
        sum += match cost {
            Cost::SquaredPower => {
                let p = tau * cycle.q_dot_rad_per_sec[i];
                p * p
            }
            Cost::SquaredTorque => tau * tau,
        };
    }
    let j = sum * cycle.dt_secs;
    if j.is_finite() {
        Ok(j)
    } else {
        Err(ConfigError::new("parameter", parameter, Allowed::Finite))
    }
}

/// The optimum of a nonlinear spring's parameter ([`sea_nonlinear_optimum`],
/// [`pea_nonlinear_optimum`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NonlinearOptimum {
    /// `p̂` (the qbmove's preset `d` in rad; the linear spring's `K`).
    pub parameter: f64,
    /// The stiffness at zero deflection at `p̂` (N m/rad).
    pub stiffness_at_zero_nm_per_rad: f64,
    /// The cost at `p̂`.
    pub cost: f64,
    /// The cost at `p_min`.
    pub cost_at_min: f64,
    /// The cost at `p_max`.
    pub cost_at_max: f64,
    /// The rigid SEA (`∫(J_m q̈ + f)²` or `∫((J_m q̈ + f) q̇)²`), or the PEA without spring.
    pub cost_rigid: f64,
    /// `1 − cost/cost_rigid` (0 when the rigid cost is 0).
    pub saving_fraction: f64,
    /// Interior minimum or a bound.
    pub candidate: Candidate,
}

/// Grid points below this are refused (the golden-section search needs a bracket).
const MIN_GRID_POINTS: u32 = 3;

/// Minimize `cost(p)` over `[lo, hi]`: a uniform grid of `grid_points`, then golden-section
/// search in the two cells around the best grid point.
fn grid_golden(
    lo: f64,
    hi: f64,
    grid_points: u32,
    cost: impl Fn(f64) -> Result<f64, ConfigError>,
) -> Result<(f64, f64, f64, f64, Candidate), ConfigError> {
    if grid_points < MIN_GRID_POINTS {
        return Err(ConfigError::new(
            "grid_points",
            grid_points as f64,
            Allowed::AtLeast {
                min: MIN_GRID_POINTS as f64,
                reason: "a bracket needs three points",
            },
        ));
    }
    let last = grid_points - 1;
    let at = |i: u32| {
        if i == last {
            hi
        } else {
            lo + (hi - lo) * i as f64 / last as f64
        }
    };
    let (j_lo, j_hi) = (cost(lo)?, cost(hi)?);
    let (mut best_i, mut best_j) = (0, j_lo);
    for i in 1..=last {
        let v = if i == last { j_hi } else { cost(at(i))? };
        if v < best_j {
            best_i = i;
            best_j = v;
        }
    }
    let (mut a, mut b) = (at(best_i.saturating_sub(1)), at((best_i + 1).min(last)));
    let r = 0.5 * (sqrt(5.0) - 1.0);
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (cost(x1)?, cost(x2)?);
    let tol = 1e-12 * (hi - lo);
    let mut iterations = 0;
    while b - a > tol && iterations < 200 {
        iterations += 1;
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = cost(x1)?;
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = cost(x2)?;
        }
    }
    let (xg, fg) = if f1 <= f2 { (x1, f1) } else { (x2, f2) };
    let mut out = (lo, j_lo, Candidate::LowerBound);
    if j_hi < out.1 {
        out = (hi, j_hi, Candidate::UpperBound);
    }
    if fg < out.1 {
        out = (xg, fg, Candidate::Stationary);
    }
    Ok((out.0, out.1, j_lo, j_hi, out.2))
}

fn check_range<S: SpringCurve>(spring: &S) -> Result<(f64, f64), ConfigError> {
    let (lo, hi) = spring.parameter_range();
    finite("parameter_min", lo)?;
    finite("parameter_max", hi)?;
    if lo >= hi {
        return Err(ConfigError::new(
            "parameter_min",
            lo,
            Allowed::AtMost {
                max: hi,
                reason: "the range must not be empty",
            },
        ));
    }
    Ok((lo, hi))
}

/// The SEA spring parameter minimizing `J₁` or `J₂` over the spring's range (Remark 4; see
/// the [module docs](self)).
pub fn sea_nonlinear_optimum<S: SpringCurve>(
    spring: &S,
    cycle: &CycleSamples<'_>,
    motor_inertia_kg_m2: f64,
    cost: Cost,
    grid_points: u32,
) -> Result<NonlinearOptimum, ConfigError> {
    let n = cycle.check()?;
    positive("motor_inertia_kg_m2", motor_inertia_kg_m2)?;
    let (lo, hi) = check_range(spring)?;
    let (p, j, j_lo, j_hi, candidate) = grid_golden(lo, hi, grid_points, |p| {
        sea_nonlinear_cost(spring, p, cycle, motor_inertia_kg_m2, cost)
    })?;
    let mut rigid = 0.0;
    for i in 0..n {
        let tau = motor_inertia_kg_m2 * cycle.q_ddot_rad_per_sec2[i] + cycle.f_nm[i];
        let g = match cost {
            Cost::SquaredPower => tau * cycle.q_dot_rad_per_sec[i],
            Cost::SquaredTorque => tau,
        };
        rigid += g * g;
    }
    rigid *= cycle.dt_secs;
    Ok(NonlinearOptimum {
        parameter: p,
        stiffness_at_zero_nm_per_rad: spring.stiffness_at_zero(p),
        cost: j,
        cost_at_min: j_lo,
        cost_at_max: j_hi,
        cost_rigid: rigid,
        saving_fraction: saving(j, rigid),
        candidate,
    })
}

/// The PEA spring parameter minimizing `J₁` or `J₂` at a given pre-load `q_e` over the
/// spring's range (Remark 4, eq. (54); see the [module docs](self)).
pub fn pea_nonlinear_optimum<S: SpringCurve>(
    spring: &S,
    preload_rad: f64,
    cycle: &CycleSamples<'_>,
    cost: Cost,
    grid_points: u32,
) -> Result<NonlinearOptimum, ConfigError> {
    let n = cycle.check()?;
    finite("preload_rad", preload_rad)?;
    let (lo, hi) = check_range(spring)?;
    let (p, j, j_lo, j_hi, candidate) = grid_golden(lo, hi, grid_points, |p| {
        pea_nonlinear_cost(spring, p, preload_rad, cycle, cost)
    })?;
    let mut rigid = 0.0;
    for i in 0..n {
        let g = match cost {
            Cost::SquaredPower => cycle.f_nm[i] * cycle.q_dot_rad_per_sec[i],
            Cost::SquaredTorque => cycle.f_nm[i],
        };
        rigid += g * g;
    }
    rigid *= cycle.dt_secs;
    Ok(NonlinearOptimum {
        parameter: p,
        stiffness_at_zero_nm_per_rad: spring.stiffness_at_zero(p),
        cost: j,
        cost_at_min: j_lo,
        cost_at_max: j_hi,
        cost_rigid: rigid,
        saving_fraction: saving(j, rigid),
        candidate,
    })
}

/// The optimum of a nonlinear PEA spring's parameter and pre-load
/// ([`pea_nonlinear_optimum_with_preload`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NonlinearPeaOptimum {
    /// The parameter's optimum; its `cost_at_min`/`cost_at_max` are the least costs over the
    /// pre-load bounds at `p_min`/`p_max`, its `candidate` where `p̂` lies.
    pub optimum: NonlinearOptimum,
    /// `q̂_e` (rad).
    pub preload_rad: f64,
    /// Where `q̂_e` lies in its bounds.
    pub preload_candidate: Candidate,
}

/// The PEA spring parameter *and* pre-load minimizing `J₁` or `J₂` (Remark 4, eq. (54)): for
/// each parameter the pre-load is minimized by the same grid and golden-section search over
/// `q_e_bounds`, and the parameter by the outer search over the spring's range (nested, so the
/// cost is evaluated about `(grid_points + 60)²` times).
pub fn pea_nonlinear_optimum_with_preload<S: SpringCurve>(
    spring: &S,
    q_e_bounds: PreloadBounds,
    cycle: &CycleSamples<'_>,
    cost: Cost,
    grid_points: u32,
) -> Result<NonlinearPeaOptimum, ConfigError> {
    q_e_bounds.check()?;
    let (e_lo, e_hi) = (q_e_bounds.q_e_min_rad, q_e_bounds.q_e_max_rad);
    let best_preload = |p: f64| {
        grid_golden(e_lo, e_hi, grid_points, |e| {
            pea_nonlinear_cost(spring, p, e, cycle, cost)
        })
    };
    let n = cycle.check()?;
    let (lo, hi) = check_range(spring)?;
    let (p, j, j_lo, j_hi, candidate) =
        grid_golden(lo, hi, grid_points, |p| best_preload(p).map(|r| r.1))?;
    let (e, _, _, _, preload_candidate) = best_preload(p)?;
    let mut rigid = 0.0;
    for i in 0..n {
        let g = match cost {
            Cost::SquaredPower => cycle.f_nm[i] * cycle.q_dot_rad_per_sec[i],
            Cost::SquaredTorque => cycle.f_nm[i],
        };
        rigid += g * g;
    }
    rigid *= cycle.dt_secs;
    Ok(NonlinearPeaOptimum {
        optimum: NonlinearOptimum {
            parameter: p,
            stiffness_at_zero_nm_per_rad: spring.stiffness_at_zero(p),
            cost: j,
            cost_at_min: j_lo,
            cost_at_max: j_hi,
            cost_rigid: rigid,
            saving_fraction: saving(j, rigid),
            candidate,
        },
        preload_rad: e,
        preload_candidate,
    })
}
