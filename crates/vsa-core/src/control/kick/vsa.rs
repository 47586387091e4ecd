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
//! **Several roots.** The condition is scanned for sign changes on a grid of
//! `t₂ ∈ [0, min(T − t_S₂, π/ω_m)]` (Proposition 5: `S₁,₂` comes before the deflection returns
//! to zero at `t_S₂ + π/ω_m`), each bracket is refined by a bracketed root finder, and the root
//! with the largest `q̇(T)` (eq. (13)) is kept (e.g. at `T = 4 s`: roots `t₂ = 0.2343`,
//! `3.0971` with `q̇(T) = 20.185`, `16.577`, and `1.3791` with `−34.12` rad/s).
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
use super::root::{self, Tolerance};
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
    let s = t_final - 0.5 * PI / w_max - t2;
    let (sa, ca) = (libm::sin(w_min * t2), libm::cos(w_min * t2));
    let (sb, cb) = (libm::sin(w_max * s), libm::cos(w_max * s));
    1.0 - (w_max / w_min * sa + 2.0) * cb - ca * sb
}

/// `q̇(T)/θ_max` of eq. (13).
fn speed_factor(w_max: f64, w_min: f64, t_final: f64, t2: f64) -> f64 {
    let s = t_final - 0.5 * PI / w_max - t2;
    let (sa, ca) = (libm::sin(w_min * t2), libm::cos(w_min * t2));
    let (sb, cb) = (libm::sin(w_max * s), libm::cos(w_max * s));
    w_max * ((w_max / w_min * sa + 2.0) * sb - ca * cb)
}

/// The soft phase's length to 1e-13 s (a picosecond moves `q(T)` by about `ω_M θ_max · 1e-12`,
/// far below the 1e-9 rad the plan is checked to).
const SOFT_PHASE_TOLERANCE: Tolerance = Tolerance {
    x_abs: 1e-13,
    x_rel: 4.0 * f64::EPSILON,
    max_iterations: 200,
};

/// Grid intervals for the root scan: 32 per period of the residual's fastest component. The
/// residual is a sum of products of `sin/cos(ω_m t₂)` and `sin/cos(ω_M s)`, so its fastest
/// frequency is `ω_M + ω_m`: `(ρ + 1)/2` periods over the scanned `π/ω_m`, i.e. `16(ρ + 1)`
/// intervals; at least 64, at most 2²⁰. Two roots closer than a sixteenth of that period (a
/// near-tangency, where both give nearly the tangent point's speed) may be missed.
fn scan_intervals(rho: f64) -> u32 {
    let n = 16.0 * (rho + 1.0);
    if n >= (1u32 << 20) as f64 {
        1 << 20
    } else if n > 64.0 {
        n as u32
    } else {
        64
    }
}

/// The optimal VSA kick plan of Theorem 1 (see the [module docs](self)). Errors name the
/// field: `inertia_kg_m2`, `theta_max_rad`, `k_min_nm_per_rad`, `k_max_nm_per_rad`,
/// `terminal_time_secs` positive and `k_min < k_max`.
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
    let hi = (t_final - t_s2).min(PI / w_min);
    let f = |t2: f64| residual(w_max, w_min, t_final, t2);
    let n = scan_intervals(w_max / w_min);
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |t2: f64| {
        let v = speed_factor(w_max, w_min, t_final, t2);
        if best.is_none_or(|(_, bv)| v > bv) {
            best = Some((t2, v));
        }
    };
    // The scan evaluates the residual on the grid with its sines and cosines advanced by
    // rotations (angle addition) instead of four trig calls per point; the rounding this
    // accumulates over the grid (~n·ε) only moves the brackets, whose roots are then solved on
    // the exact residual `f`.
    let h = hi / f64::from(n);
    let (rot_a_s, rot_a_c) = (libm::sin(w_min * h), libm::cos(w_min * h));
    let (rot_b_s, rot_b_c) = (libm::sin(w_max * h), libm::cos(w_max * h));
    let s0 = t_final - t_s2;
    let (mut sa, mut ca) = (0.0, 1.0);
    let (mut sb, mut cb) = (libm::sin(w_max * s0), libm::cos(w_max * s0));
    let rho = w_max / w_min;
    let mut a = 0.0;
    let mut fa = f(a);
    if fa == 0.0 {
        consider(a);
    }
    for i in 1..=n {
        let b = h * f64::from(i);
        // t₂ += h: rotate (sin, cos)(ω_m t₂) forward and (sin, cos)(ω_M s) back.
        (sa, ca) = (sa * rot_a_c + ca * rot_a_s, ca * rot_a_c - sa * rot_a_s);
        (sb, cb) = (sb * rot_b_c - cb * rot_b_s, cb * rot_b_c + sb * rot_b_s);
        let fb = if i == n {
            f(b)
        } else {
            1.0 - (rho * sa + 2.0) * cb - ca * sb
        };
        if fb == 0.0 {
            consider(b);
        } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
            consider(root::find_root(f, a, b, SOFT_PHASE_TOLERANCE)?.x);
        }
        a = b;
        fa = fb;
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
