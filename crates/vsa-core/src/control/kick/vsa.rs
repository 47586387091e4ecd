//! The VSA kick: the link as fast as possible at `q(T) = 0` at a **fixed** terminal time `T`,
//! with the motor position `θ` and the stiffness `k` as inputs (Garabini et al., "Optimality
//! Principles in Stiffness Control: The VSA Kick", ICRA 2012, §IV, Table II, Theorem 1,
//! Propositions 2-6, eqs. (10)-(13)).
//!
//! # The problem (Table II, eqs. (1)-(3), (7))
//! `x = [q, q̇]`, `u = [θ, k]`, `ẋ = [q̇, (k/m)(θ − q)]` (i.e. `m q̈ = k(θ − q)`, eq. (1) with
//! `ω = √(k/m)`), `x(0) = 0`, `|θ| ≤ θ_max`, `k ∈ [k_min, k_max]`, `0 < k_min < k_max`;
//! maximize `q̇(T)` (eq. (2)) subject to `q(T) = 0` (eq. (3)), with one position switching
//! (§II). Write `ω_M = √(k_max/m)`, `ω_m = √(k_min/m)`, `ρ = ω_M/ω_m`.
//!
//! # Theorem 1
//! - `T ≤ T_t = π√(m/k_max) = π/ω_M`: `k = k_max` throughout and one `θ` switch (`{S₁}`): the
//!   SEA solution, Table I model (P) with `ω = ω_M` ([`VsaKickStructure::SeaStiff`]). With
//!   `θ = −θ_max` on `[0, t₁)` and `+θ_max` after, Table I (P):
//!   `t₁ = (Tω − acos((cos Tω + 1)/2))/ω`, `v = θ_max ω (2√(1 − cos⁴(Tω/2)) − sin Tω)`.
//!   (Derivation: after the switch the deflection `q − θ_max` starts at `−θ_max(2 − cos ωt₁)`
//!   with rate `−θ_max ω sin ωt₁`, so `q(T)/θ_max = 1 − 2 cos ωs + cos ωT`, `s = T − t₁`, and
//!   `q̇(T)/(θ_max ω) = 2 sin ωs − sin ωT`.) At `T = T_t` this gives `t₁ = π/(2ω_M) = t_S₂`, and
//!   the two structures meet. (Implemented here in a small private function; the crate's SEA
//!   module `kick::sea` will replace it at merge.)
//! - `T > T_t`: `{S₂; S₁,₂}` ([`VsaKickStructure::S2S12`]): `θ = −θ_max`, `k = k_max` until
//!   `S₂` at `t_S₂ = (π/2)√(m/k_max)` (eq. (11), where the link passes `θ = −θ_max`, `q̈ = 0`);
//!   `k = k_min` for a time `t₂` (the unknown of eq. (12)); then at `S₁,₂` both switch,
//!   `θ = +θ_max`, `k = k_max`, until `T`.
//!
//! # Propagation (Remark 1, eq. (10)) and the corrected eq. (12)
//! At `t_S₂`: `q = −θ_max`, `q̇ = −θ_max ω_M`. During the soft phase the deflection
//! `e = q + θ_max` is `−θ_max ρ sin ω_m τ` and `q̇ = −θ_max ω_M cos ω_m τ`. At `S₁,₂` the
//! deflection from the new equilibrium is `d₀ = −θ_max(ρ sin ω_m t₂ + 2)` with rate
//! `−θ_max ω_M cos ω_m t₂`, so after the last phase of length `s = T − t_S₂ − t₂`:
//!
//! `q(T)/θ_max = 1 − (ρ sin ω_m t₂ + 2) cos ω_M s − cos ω_m t₂ sin ω_M s`  (corrected eq. (12)),
//!
//! `q̇(T) = ω_M θ_max ((ρ sin ω_m t₂ + 2) sin ω_M s − cos ω_m t₂ cos ω_M s)`  (eq. (13)).
//!
//! Eq. (13) as printed is exactly this (its `(√k_max/√k_min) sin(…) + 2` is `ρ sin + 2`).
//!
//! **Correction of eq. (12).** Since `ω_M t_S₂ = π/2`, `cos ω_M s = sin ω_M(T − t₂)` and
//! `sin ω_M s = −cos ω_M(T − t₂)`; multiplied by `√k_min` the condition reads
//!
//! `√k_min − (√k_max sin(√k_min t₂/√m) + 2√k_min) sin(√k_max(T − t₂)/√m)
//!  + √k_min cos(√k_min t₂/√m) cos(√k_max(T − t₂)/√m) = 0`.
//!
//! The paper prints `√k_min sin(…)` for the first `√k_max sin(…)` (losing the `ρ` that its own
//! eq. (13) keeps) and `√m cos cos` for `√k_min cos cos` (dimensionally inconsistent; harmless
//! when `m = k_min`, as in Fig. 6). On the Fig. 6 joint at `T = 2 s` the printed root is
//! `t₂ = 0.78757 s`, which leaves `q(T) = −0.368 rad` in simulation, while the corrected root
//! is `t₂ = 0.77399 s` (`S₁,₂` at `t = 1.40231 s`), with `q(T) = 0` and `q̇(T) = 28.917 rad/s`
//! (tests `corrected_eq12_at_two_seconds`, `printed_eq12_misses_the_target`). Both forms are
//! exposed: [`corrected_eq12_residual`], [`printed_eq12_residual`].
//!
//! **Several roots.** The condition can have several roots in
//! `t₂ ∈ [0, min(T − t_S₂, π/ω_m)]` (Proposition 5: `S₁,₂` comes before the deflection returns
//! to zero at `t_S₂ + π/ω_m`); the root with the largest `q̇(T)` (eq. (13)) is kept (e.g. at
//! `T = 4 s`: roots `t₂ = 0.2343`, `3.0971` with `q̇(T) = 20.185`, `16.577`, and `1.3791` with
//! `−34.12` rad/s). The residual is strictly monotone between consecutive zeros of
//! `sin ω_M s`, alternates sign there, and the speed at a root grows with `sin ω_m t₂`, so the
//! fastest root is found among at most two refined roots (see [`plan`]).
//!
//! **No root.** For a stiffness range close to the SEA (`ρ` near 1) the condition can have no
//! root in that range for some `T` (e.g. `m = 1`, `k_min = 4`, `k_max = 4.84`, `T = 2.9 s`: the
//! residual stays above 1): [`plan`] then returns [`KickError::NoSoftPhase`] rather than
//! a plan that misses `q(T) = 0`. Not seen on the Fig. 6 joint (`T = T_t + 0.1 n` s up to
//! 9.2 s, and every `T` of the tests).
//!
//! **Finding: Theorem 1 is not the best two-switch plan for every `T`.** Brute force over both
//! `t_S₂` and `t₂` (test `eq11_switch_time_is_best_over_free_s2_times_up_to_three_seconds`)
//! confirms eq. (11) for `T ∈ {1.5, 2, 2.5, 3}` s on Fig. 6, but at `T = 3.9 s`, where the
//! plan's speed dips to 19.435 rad/s, softening at once (`S₂` at `t = 0⁺`, against
//! Proposition 2) and throwing at `t = 3.4245 s` reaches 21.901 rad/s, confirmed by RK4 (test
//! `near_four_seconds_softening_at_once_beats_theorem_1`). [`plan`] implements Theorem 1 as
//! stated; the paper's necessary conditions admit it but do not make it globally optimal there.
//! [`super::check`] searches the problem with `k(t)` free and with `θ(t)` free too: the theorem
//! is optimal up to the hammer time (2.738 s on Fig. 6) with one reversal, up to 2.432 s with
//! `θ` free, and far from optimal later (65.57 and 84.45 rad/s at 3.9 s).
//!
//! **Free-time check.** The best `T` is the hammer's: with `t₂ = π/(2ω_m)` (the soft swing
//! stops) and `ω_M s = acos(1/(2 + ρ))`, eq. (13) gives `ω_M θ_max √((2 + ρ)² − 1)`, the
//! hammer hit speed of [`super::hammer::HammerSetup::predict`] (34.459 rad/s on Fig. 6; test
//! `hammer_time_gives_hammer_speed`).

use super::KickError;
use super::sea::{self, SeaKickParams};
use crate::error::{Allowed, ConfigError, positive};
use core::f64::consts::PI;

/// The VSA kick problem (Table II; Fig. 6: `m = 1`, `θ_max = π`, `k_max = 6.25`, `k_min = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VsaKickParams {
    /// Link inertia `m` (kg m²), `> 0`.
    pub inertia_kg_m2: f64,
    /// Motor position bound `θ_max` (rad), `> 0`.
    pub theta_max_rad: f64,
    /// Lowest stiffness `k_min` (N m/rad), `0 < k_min < k_max`.
    pub k_min_nm_per_rad: f64,
    /// Highest stiffness `k_max` (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// The fixed terminal time `T` (s), `> 0`.
    pub terminal_time_secs: f64,
}

/// Which switching sequence of Theorem 1 the plan uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VsaKickStructure {
    /// `T ≤ T_t`: `{S₁}`, `k = k_max` throughout, the SEA solution (Table I (P)).
    SeaStiff,
    /// `T > T_t`: `{S₂; S₁,₂}` (Theorem 1, eqs. (11)-(13)).
    S2S12,
}

/// The optimal plan of [`plan`]: `θ = −θ_max` before `theta_switch_secs`, `+θ_max` from then
/// on; `k = k_min` on `[soften_secs, stiffen_secs)`, `k_max` elsewhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VsaKickPlan {
    /// The sequence used.
    pub structure: VsaKickStructure,
    /// The `θ` switch `−θ_max → +θ_max` (s): `t₁` of Table I (P), or `S₁,₂ = t_S₂ + t₂`.
    pub theta_switch_secs: f64,
    /// `S₂`, `k_max → k_min` (s): `t_S₂` (eq. (11)); equals `stiffen_secs` for `SeaStiff`
    /// (no soft phase).
    pub soften_secs: f64,
    /// `S₁,₂`, `k_min → k_max` (s); equals `soften_secs` for `SeaStiff`.
    pub stiffen_secs: f64,
    /// The soft phase's length `t₂ = stiffen − soften` (s), the root of the corrected eq. (12)
    /// (0 for `SeaStiff`).
    pub soft_duration_secs: f64,
    /// The link speed at `q(T) = 0`: Table I (P) or eq. (13) (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// `T_t = π√(m/k_max)` (Theorem 1) (s).
    pub transition_time_secs: f64,
    /// `T` (s).
    pub terminal_time_secs: f64,
    /// `θ_max` (rad).
    pub theta_max_rad: f64,
    /// `k_min` (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// `k_max` (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// `m` (kg m²).
    pub inertia_kg_m2: f64,
}

/// The link state of [`VsaKickPlan::state_at`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VsaKickState {
    /// `q` (rad).
    pub position_rad: f64,
    /// `q̇` (rad/s).
    pub velocity_rad_per_sec: f64,
}

/// The checked frequencies `(ω_M, ω_m)` (rad/s).
fn frequencies(p: &VsaKickParams) -> Result<(f64, f64), KickError> {
    positive("inertia_kg_m2", p.inertia_kg_m2)?;
    positive("theta_max_rad", p.theta_max_rad)?;
    positive("k_min_nm_per_rad", p.k_min_nm_per_rad)?;
    positive("k_max_nm_per_rad", p.k_max_nm_per_rad)?;
    positive("terminal_time_secs", p.terminal_time_secs)?;
    if p.k_min_nm_per_rad >= p.k_max_nm_per_rad {
        return Err(ConfigError::new(
            "k_min_nm_per_rad",
            p.k_min_nm_per_rad,
            Allowed::AtMost {
                max: p.k_max_nm_per_rad,
                reason: "must be < k_max_nm_per_rad",
            },
        )
        .into());
    }
    let w_max = libm::sqrt(p.k_max_nm_per_rad / p.inertia_kg_m2);
    let w_min = libm::sqrt(p.k_min_nm_per_rad / p.inertia_kg_m2);
    // Guard against over/underflow of the ratio (e.g. k ≈ 1e-300 with m ≈ 1e300).
    positive("k_max_nm_per_rad / inertia_kg_m2", w_max)?;
    positive("k_min_nm_per_rad / inertia_kg_m2", w_min)?;
    Ok((w_max, w_min))
}

/// The corrected eq. (12) residual `q(T)/θ_max` for a soft phase of length `t₂` (see the
/// [module docs](self)): `1 − (ρ sin ω_m t₂ + 2) cos ω_M s − cos ω_m t₂ sin ω_M s`,
/// `s = T − π/(2ω_M) − t₂` (dimensionless).
pub fn corrected_eq12_residual(
    params: &VsaKickParams,
    soft_duration_secs: f64,
) -> Result<f64, KickError> {
    let (w_max, w_min) = frequencies(params)?;
    Ok(residual(
        w_max,
        w_min,
        params.terminal_time_secs,
        soft_duration_secs,
    ))
}

/// Eq. (12) exactly as printed (N m^½ rad^-½, with the `√m` term mixing units):
/// `√k_min − (√k_min sin(√k_min t/√m) + 2√k_min) sin(√k_max(T − t)/√m)
/// + √m cos(√k_min t/√m) cos(√k_max(T − t)/√m)`, `t` the soft phase's length. For
/// comparison only: its roots do not give `q(T) = 0` (see the [module docs](self)).
pub fn printed_eq12_residual(
    params: &VsaKickParams,
    soft_duration_secs: f64,
) -> Result<f64, KickError> {
    frequencies(params)?;
    let skmin = libm::sqrt(params.k_min_nm_per_rad);
    let skmax = libm::sqrt(params.k_max_nm_per_rad);
    let sm = libm::sqrt(params.inertia_kg_m2);
    let t = soft_duration_secs;
    let late = skmax * (params.terminal_time_secs - t) / sm;
    let soft = skmin * t / sm;
    Ok(
        skmin - (skmin * libm::sin(soft) + 2.0 * skmin) * libm::sin(late)
            + sm * libm::cos(soft) * libm::cos(late),
    )
}

/// Eq. (13): the final speed for a soft phase of length `t₂`,
/// `ω_M θ_max ((ρ sin ω_m t₂ + 2) sin ω_M s − cos ω_m t₂ cos ω_M s)`,
/// `s = T − π/(2ω_M) − t₂` (rad/s). Meaningful where `t₂` solves the corrected eq. (12).
pub fn eq13_final_speed(params: &VsaKickParams, soft_duration_secs: f64) -> Result<f64, KickError> {
    let (w_max, w_min) = frequencies(params)?;
    Ok(params.theta_max_rad
        * speed_factor(w_max, w_min, params.terminal_time_secs, soft_duration_secs))
}

fn residual(w_max: f64, w_min: f64, t_final: f64, t2: f64) -> f64 {
    let s0 = t_final - 0.5 * PI / w_max;
    residual_and_slope(w_max, w_min, w_max / w_min, s0, t2).0
}

/// The corrected eq. (12) residual `f(t₂) = 1 − (ρ sin a + 2) cos b − cos a sin b`,
/// `a = ω_m t₂`, `b = ω_M (s₀ − t₂)`, `s₀ = T − t_S₂`, and its derivative
///
/// `f'(t₂) = −sin b · ((ρ ω_M − ω_m) sin a + 2 ω_M)`
///
/// (the `cos a cos b` terms cancel since `ρ ω_m = ω_M`). On the Proposition 5 range
/// `a ∈ [0, π]`, `sin a ≥ 0`, so the bracket is `≥ 2ω_M > 0` and `f` is strictly monotone
/// between consecutive zeros of `sin b` (see [`plan`]).
fn residual_and_slope(w_max: f64, w_min: f64, rho: f64, s0: f64, t2: f64) -> (f64, f64) {
    let (sa, ca) = libm::sincos(w_min * t2);
    let (sb, cb) = libm::sincos(w_max * (s0 - t2));
    let f = 1.0 - (rho * sa + 2.0) * cb - ca * sb;
    let df = -sb * ((rho * w_max - w_min) * sa + 2.0 * w_max);
    (f, df)
}

/// `q̇(T)/θ_max` of eq. (13).
fn speed_factor(w_max: f64, w_min: f64, t_final: f64, t2: f64) -> f64 {
    let s = t_final - 0.5 * PI / w_max - t2;
    let (sa, ca) = libm::sincos(w_min * t2);
    let (sb, cb) = libm::sincos(w_max * s);
    w_max * ((w_max / w_min * sa + 2.0) * sb - ca * cb)
}

/// The soft phase's length to 1e-13 s (a picosecond moves `q(T)` by about `ω_M θ_max · 1e-12`,
/// far below the 1e-9 rad the plan is checked to): the root is returned once a Newton step is
/// below `SOFT_PHASE_ABS + SOFT_PHASE_REL·|t₂|` (the root then is known to a few ulps, the
/// convergence being quadratic) or the bracket is that narrow.
const SOFT_PHASE_ABS: f64 = 1e-13;
/// See [`SOFT_PHASE_ABS`].
const SOFT_PHASE_REL: f64 = 4.0 * f64::EPSILON;
/// Newton/bisection steps at most per root (bisection alone halves the bracket each step).
const SOFT_PHASE_ITERATIONS: u32 = 200;
/// Pieces tried by each of the two directed searches of [`plan`] (three always suffice: the
/// piece holding `t_c`, then at most one end piece without a root, then an interior piece,
/// which always holds one).
const PIECES_PER_SEARCH: u32 = 4;

/// The corrected eq. (12) on one monotone piece `[lo, up]` of `t₂` (see [`plan`]).
#[derive(Clone, Copy)]
struct Eq12 {
    w_max: f64,
    w_min: f64,
    rho: f64,
    s0: f64,
}

impl Eq12 {
    /// The root of `f` in `[lo, up]`, where `f` is strictly monotone, decreasing iff
    /// `decreasing`, with `f(lo)`, `f(up)` of opposite signs (or one of them 0, then that end):
    /// Newton's method on the analytic `f'` of [`residual_and_slope`], safeguarded by the
    /// bracket (a bisection step whenever the Newton point leaves it or the step does not
    /// halve: Numerical Recipes' `rtsafe`). Never fails: after [`SOFT_PHASE_ITERATIONS`] steps
    /// (not reached in the tests) the last iterate is returned.
    fn root(&self, mut lo: f64, mut up: f64, decreasing: bool) -> f64 {
        // g = ±f, increasing: g(lo) < 0 < g(up).
        let g = |t: f64| {
            let (f, df) = residual_and_slope(self.w_max, self.w_min, self.rho, self.s0, t);
            if decreasing { (-f, -df) } else { (f, df) }
        };
        let mut x = 0.5 * (lo + up);
        let mut dx_old = up - lo;
        let mut dx = dx_old;
        let (mut gx, mut dgx) = g(x);
        for _ in 0..SOFT_PHASE_ITERATIONS {
            if gx == 0.0 {
                return x;
            }
            if gx < 0.0 {
                lo = x;
            } else {
                up = x;
            }
            let tol = SOFT_PHASE_ABS + SOFT_PHASE_REL * lo.abs().max(up.abs());
            if up - lo <= tol {
                return x;
            }
            let newton = x - gx / dgx;
            // Converged: the Newton correction is below the tolerance (it may round onto an
            // end of the bracket, so this comes before the bracket test).
            if (x - newton).abs() <= tol {
                return newton.max(lo).min(up);
            }
            if !(newton > lo && newton < up) || (2.0 * gx).abs() > (dx_old * dgx).abs() {
                dx_old = dx;
                dx = 0.5 * (up - lo);
                x = lo + dx;
            } else {
                dx_old = dx;
                dx = x - newton;
                x = newton;
            }
            if dx.abs() <= tol {
                return x;
            }
            (gx, dgx) = g(x);
        }
        x
    }
}

/// The optimal VSA kick plan of Theorem 1 (see the [module docs](self)). Errors name the
/// field: `inertia_kg_m2`, `theta_max_rad`, `k_min_nm_per_rad`, `k_max_nm_per_rad`,
/// `terminal_time_secs` positive and `k_min < k_max`.
///
/// # The root search (corrected eq. (12), eq. (13))
/// Write `s₀ = T − t_S₂`, `a = ω_m t₂`, `b = ω_M (s₀ − t₂)`, `A = ρ sin a + 2`, `B = cos a`,
/// `t₂ ∈ [0, t_hi]`, `t_hi = min(s₀, π/ω_m)` (Proposition 5), so `sin a ≥ 0`, `A ≥ 2`.
/// 1. **Pieces.** `f' = −sin b ((ρω_M − ω_m) sin a + 2ω_M)` (`residual_and_slope`) has the
///    sign of `−sin b`: `f` is strictly monotone on each piece `k`, `b ∈ [kπ, (k+1)π]`, i.e.
///    `t₂ ∈ [s₀ − (k+1)π/ω_M, s₀ − kπ/ω_M]` — decreasing for even `k`, increasing for odd `k` —
///    so each piece holds at most one root. At the piece ends `sin b = 0`, `cos b = ±1` and
///    `f = 1 ∓ A`: `≤ −1` where `k` is even, `≥ 3` where odd. Every interior piece therefore
///    holds exactly one root, well inside it; only the two end pieces (cut at `t₂ = 0` and
///    `t_hi`) need `f(0)`, `f(t_hi)` to tell.
/// 2. **Speed of a root.** Where `A cos b + B sin b = 1`, eq. (13)'s `V = A sin b − B cos b`
///    obeys `V sin b = A − cos b ≥ 1` and `V² = A² + B² − 1 = (ρ² − 1) sin²a + 4ρ sin a + 4`.
///    So a root has `q̇(T) > 0` iff its piece is even, and `|q̇(T)|` grows with `sin a`.
/// 3. **The fastest root.** If any even piece holds a root, the fastest root is the positive
///    one with the largest `sin ω_m t₂`: the last positive root `≤ t_c = min(π/(2ω_m), t_hi)`
///    or the first one after it (`sin` rises up to `π/2`, then falls). Two directed searches
///    from the piece of `t_c` find them, each trying at most `PIECES_PER_SEARCH` pieces, and
///    the larger eq. (13) of the two is kept (the smaller `t₂` on a tie). Otherwise there are at most
///    three pieces (of four or more, the two interior ones after the first include an even
///    one), and the negative roots of the odd pieces are compared by eq. (13). No root at all is [`KickError::NoSoftPhase`].
///
/// Each root is refined by Newton's method on the exact residual inside its piece (`Eq12`).
/// The test `piecewise_search_matches_dense_brute_force` checks the choice against a
/// 20 000-point sign-change scan with bisection over a wide range of joints.
pub fn plan(params: &VsaKickParams) -> Result<VsaKickPlan, KickError> {
    let (w_max, w_min) = frequencies(params)?;
    let t_final = params.terminal_time_secs;
    let theta = params.theta_max_rad;
    let t_t = PI / w_max;
    let base = VsaKickPlan {
        structure: VsaKickStructure::SeaStiff,
        theta_switch_secs: 0.0,
        soften_secs: 0.0,
        stiffen_secs: 0.0,
        soft_duration_secs: 0.0,
        final_speed_rad_per_sec: 0.0,
        transition_time_secs: t_t,
        terminal_time_secs: t_final,
        theta_max_rad: theta,
        k_min_nm_per_rad: params.k_min_nm_per_rad,
        k_max_nm_per_rad: params.k_max_nm_per_rad,
        inertia_kg_m2: params.inertia_kg_m2,
    };
    if t_final <= t_t {
        // The stiff SEA: Table I (P) at k = k_max ([`sea::plan`]).
        let sea = sea::plan(&SeaKickParams::position(
            params.k_max_nm_per_rad,
            params.inertia_kg_m2,
            t_final,
            theta,
        ))?;
        return Ok(VsaKickPlan {
            theta_switch_secs: sea.t1_secs,
            soften_secs: sea.t1_secs,
            stiffen_secs: sea.t1_secs,
            final_speed_rad_per_sec: sea.final_speed_rad_per_sec,
            ..base
        });
    }
    let t_s2 = 0.5 * PI / w_max;
    let s0 = t_final - t_s2;
    let hi = s0.min(PI / w_min);
    let eq = Eq12 {
        w_max,
        w_min,
        rho: w_max / w_min,
        s0,
    };
    let f_start = residual_and_slope(w_max, w_min, eq.rho, s0, 0.0).0;
    let f_end = residual_and_slope(w_max, w_min, eq.rho, s0, hi).0;
    // Piece indices (f64 integers) of t₂ = 0 and t₂ = t_hi: b = ω_M s₀ and ω_M (s₀ − t_hi).
    let k_first = libm::floor(w_max * s0 / PI);
    let k_last = libm::floor((w_max * (s0 - hi) / PI).max(0.0)).min(k_first);
    let is_even = |k: f64| libm::fmod(k, 2.0) == 0.0;
    // The root of piece k, if any (step 1 of the docs).
    let root_of = |k: f64| -> Option<f64> {
        if !(k >= k_last && k <= k_first) {
            return None;
        }
        // A breakpoint's f has the sign of −1 (even index) or +1 (odd index).
        let known = |j: f64| if is_even(j) { -1.0 } else { 1.0 };
        let (lo, f_lo) = if k == k_first {
            (0.0, f_start)
        } else {
            ((s0 - (k + 1.0) * t_t).max(0.0), known(k + 1.0))
        };
        let (up, f_up) = if k == k_last {
            (hi, f_end)
        } else {
            ((s0 - k * t_t).min(hi), known(k))
        };
        if f_lo == 0.0 {
            return Some(lo);
        }
        if f_up == 0.0 {
            return Some(up);
        }
        if lo.partial_cmp(&up) != Some(core::cmp::Ordering::Less) || (f_lo < 0.0) == (f_up < 0.0) {
            return None;
        }
        Some(eq.root(lo, up, is_even(k)))
    };
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |t2: f64| {
        let v = speed_factor(w_max, w_min, t_final, t2);
        if best.is_none_or(|(_, bv)| v > bv) {
            best = Some((t2, v));
        }
    };
    // Step 3: the last positive root ≤ t_c (pieces of larger k lie at smaller t₂) and the
    // first one after it.
    let t_c = (0.5 * PI / w_min).min(hi);
    let k_c = libm::floor(w_max * (s0 - t_c) / PI)
        .max(k_last)
        .min(k_first);
    let (mut before, mut after): (Option<f64>, Option<f64>) = (None, None);
    let mut k = if is_even(k_c) { k_c } else { k_c + 1.0 };
    for _ in 0..PIECES_PER_SEARCH {
        if k > k_first {
            break;
        }
        if let Some(r) = root_of(k) {
            if r <= t_c {
                before = Some(r);
                break;
            }
            after = Some(after.map_or(r, |a: f64| a.min(r)));
        }
        k += 2.0;
    }
    if after.is_none() {
        let mut k = if is_even(k_c) { k_c - 2.0 } else { k_c - 1.0 };
        for _ in 0..PIECES_PER_SEARCH {
            if k < k_last {
                break;
            }
            if let Some(r) = root_of(k) {
                after = Some(r);
                break;
            }
            k -= 2.0;
        }
    }
    // In increasing t₂, so that a tie keeps the earlier root.
    let (first, second) = match (before, after) {
        (Some(b), Some(a)) if a < b => (Some(a), Some(b)),
        pair => pair,
    };
    if let Some(t2) = first {
        consider(t2);
    }
    if let Some(t2) = second {
        consider(t2);
    }
    if first.is_none() && second.is_none() {
        // No positive root: at most three pieces; the odd ones, in increasing t₂.
        let mut k = if is_even(k_first) {
            k_first - 1.0
        } else {
            k_first
        };
        for _ in 0..2 {
            if k < k_last {
                break;
            }
            if let Some(t2) = root_of(k) {
                consider(t2);
            }
            k -= 2.0;
        }
    }
    let Some((t2, v)) = best else {
        return Err(KickError::NoSoftPhase {
            terminal_time_secs: t_final,
        });
    };
    Ok(VsaKickPlan {
        structure: VsaKickStructure::S2S12,
        theta_switch_secs: t_s2 + t2,
        soften_secs: t_s2,
        stiffen_secs: t_s2 + t2,
        soft_duration_secs: t2,
        final_speed_rad_per_sec: theta * v,
        ..base
    })
}

impl VsaKickPlan {
    /// The motor position at `t_secs`: `−θ_max` before `theta_switch_secs`, `+θ_max` from then.
    pub fn theta_at(&self, t_secs: f64) -> f64 {
        if t_secs < self.theta_switch_secs {
            -self.theta_max_rad
        } else {
            self.theta_max_rad
        }
    }

    /// The stiffness at `t_secs`: `k_min` on `[soften_secs, stiffen_secs)`, `k_max` elsewhere.
    pub fn stiffness_at(&self, t_secs: f64) -> f64 {
        if t_secs >= self.soften_secs && t_secs < self.stiffen_secs {
            self.k_min_nm_per_rad
        } else {
            self.k_max_nm_per_rad
        }
    }

    /// The link state at `t_secs ∈ [0, ∞)` under the plan, from rest at 0, by the piecewise
    /// closed form of Remark 1, eq. (10) (`t_secs < 0` gives the rest state).
    pub fn state_at(&self, t_secs: f64) -> VsaKickState {
        let mut q = 0.0;
        let mut v = 0.0;
        let mut t0 = 0.0;
        // Switch instants in order; each segment holds (θ, k) of its start.
        let cuts = [self.soften_secs, self.stiffen_secs, self.theta_switch_secs];
        let mut sorted = cuts;
        sorted.sort_unstable_by(|a, b| a.total_cmp(b));
        for end in sorted
            .iter()
            .copied()
            .chain(core::iter::once(f64::INFINITY))
        {
            let stop = if t_secs < end { t_secs } else { end };
            if stop > t0 {
                let theta = self.theta_at(t0);
                let w = libm::sqrt(self.stiffness_at(t0) / self.inertia_kg_m2);
                let dt = stop - t0;
                let (s, c) = (libm::sin(w * dt), libm::cos(w * dt));
                let q1 = theta + (q - theta) * c + v / w * s;
                v = v * c + w * (theta - q) * s;
                q = q1;
                t0 = stop;
            }
            if t_secs <= end {
                break;
            }
        }
        VsaKickState {
            position_rad: q,
            velocity_rad_per_sec: v,
        }
    }
}

#[cfg(test)]
mod tests;
