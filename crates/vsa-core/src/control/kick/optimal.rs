//! The optimal constant stiffness of a SEA for a given terminal time, and the free-time optimum
//! it is defined by (the VSA Kick paper's main SEA result, §III-A, Figs. 2-4).
//!
//! With one switching (Table I, [`super::sea`]) the final speed of model `n` (`P`: 0, `S`: 1,
//! `A`: 2) is `v = u_max ω^{1−n} g_n(ωT)`, `g_n` a function of `τ = ωT` alone. Hence:
//! - **S**: `v = u_max g₁(τ)`, largest at `τ = 2π`: for every `T` the optimal stiffness is
//!   `ω* = 2π/T` and the speed `4 u_max` (the free-time optimum of [`super::hammer`]);
//! - **A**: `v = u_max T g₂(τ)/τ`: the optimum `τ*` is the same for every `T`, `ω* = τ*/T`;
//! - **P**: `v = u_max g₀(τ) τ/T` grows with `τ` over the one-switch range: a stiffer spring is
//!   always faster ([`KickError::NoInteriorOptimum`]).
//!
//! The search runs over `τ ∈ (0, τ_lim]`, `τ_lim` the largest `ωT` at which the one-switch plan
//! still meets the Maximum Principle (S: `2π`, A: [`ONE_SWITCH_LIMIT_ACCEL`]; see
//! [`super::sea`]): a grid, then golden-section refinement around its best point. Plain structs
//! in, plain results out; no allocation.

use super::KickError;
use super::sea::{self, SeaKickParams, SeaKickPlan, SeaModel};
use crate::error::positive;

/// The largest `ωT` for which model A's one-switch plan meets the Maximum Principle (found
/// numerically, [`super::sea`]).
pub const ONE_SWITCH_LIMIT_ACCEL: f64 = 7.3554;

/// Grid points of the search before the refinement.
const GRID: u32 = 256;
/// Golden-section iterations (the bracket shrinks by 0.618 each: 1e-13 of it after 60).
const GOLDEN_ITERATIONS: u32 = 60;

/// The optimal constant stiffness for a terminal time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OptimalStiffness {
    /// `ω* = √(k*/m)` (rad/s).
    pub omega_rad_per_sec: f64,
    /// `k* = m ω*²` (N m/rad).
    pub stiffness_nm_per_rad: f64,
    /// The final speed of the one-switch plan at `k*` (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// That plan.
    pub plan: SeaKickPlan,
}

/// The free-time optimum of a SEA of given stiffness.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeTimeOptimum {
    /// The best terminal time `T*` (s).
    pub final_time_secs: f64,
    /// The final speed at `T*` (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// That plan.
    pub plan: SeaKickPlan,
}

fn tau_limit(model: SeaModel) -> Result<f64, KickError> {
    match model {
        SeaModel::Speed => Ok(core::f64::consts::TAU),
        SeaModel::Acceleration => Ok(ONE_SWITCH_LIMIT_ACCEL),
        SeaModel::Position => Err(KickError::NoInteriorOptimum { model }),
    }
}

/// Maximize `speed(τ)` over `(0, hi]`: grid, then golden section around the best point.
fn maximize<F: FnMut(f64) -> Option<f64>>(mut speed: F, hi: f64) -> Option<(f64, f64)> {
    let mut best: Option<(u32, f64)> = None;
    for i in 1..=GRID {
        let tau = hi * f64::from(i) / f64::from(GRID);
        if let Some(v) = speed(tau)
            && best.is_none_or(|(_, b)| v > b)
        {
            best = Some((i, v));
        }
    }
    let (i, _) = best?;
    let step = hi / f64::from(GRID);
    let mut a = step * f64::from(i.saturating_sub(1)).max(1e-3);
    let mut b = (step * f64::from(i + 1)).min(hi);
    const R: f64 = 0.618_033_988_749_894_8;
    let mut c = b - R * (b - a);
    let mut d = a + R * (b - a);
    let mut fc = speed(c).unwrap_or(f64::NEG_INFINITY);
    let mut fd = speed(d).unwrap_or(f64::NEG_INFINITY);
    for _ in 0..GOLDEN_ITERATIONS {
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - R * (b - a);
            fc = speed(c).unwrap_or(f64::NEG_INFINITY);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + R * (b - a);
            fd = speed(d).unwrap_or(f64::NEG_INFINITY);
        }
    }
    let tau = 0.5 * (a + b);
    speed(tau).map(|v| (tau, v))
}

/// The constant stiffness that makes the one-switch kick of `model` fastest at the terminal
/// time `final_time_secs` (VSA Kick paper, §III-A; see the [module docs](self)), for a link of
/// `inertia_kg_m2` and the input bound `u_max` (unit per model, [`SeaModel::u_max_unit`]).
pub fn optimal_constant_stiffness(
    model: SeaModel,
    inertia_kg_m2: f64,
    final_time_secs: f64,
    u_max: f64,
) -> Result<OptimalStiffness, KickError> {
    positive("inertia_kg_m2", inertia_kg_m2)?;
    positive("final_time_secs", final_time_secs)?;
    positive("u_max", u_max)?;
    let hi = tau_limit(model)?;
    let params = |tau: f64| {
        let w = tau / final_time_secs;
        SeaKickParams {
            model,
            stiffness_nm_per_rad: inertia_kg_m2 * w * w,
            inertia_kg_m2,
            final_time_secs,
            u_max,
        }
    };
    let (tau, _) = maximize(
        |tau| {
            sea::plan(&params(tau))
                .ok()
                .map(|p| p.final_speed_rad_per_sec)
        },
        hi,
    )
    .ok_or(KickError::NoInteriorOptimum { model })?;
    let plan = sea::plan(&params(tau))?;
    Ok(OptimalStiffness {
        omega_rad_per_sec: plan.omega_rad_per_sec,
        stiffness_nm_per_rad: inertia_kg_m2 * plan.omega_rad_per_sec * plan.omega_rad_per_sec,
        final_speed_rad_per_sec: plan.final_speed_rad_per_sec,
        plan,
    })
}

/// The terminal time at which a SEA of stiffness `stiffness_nm_per_rad` kicks fastest with one
/// switching (the maximum over `T` of Table I's speeds, which defines the optimal constant
/// stiffness; see the [module docs](self)).
pub fn free_time_optimum(
    model: SeaModel,
    inertia_kg_m2: f64,
    stiffness_nm_per_rad: f64,
    u_max: f64,
) -> Result<FreeTimeOptimum, KickError> {
    positive("inertia_kg_m2", inertia_kg_m2)?;
    positive("stiffness_nm_per_rad", stiffness_nm_per_rad)?;
    positive("u_max", u_max)?;
    let hi = tau_limit(model)?;
    let w = libm::sqrt(stiffness_nm_per_rad / inertia_kg_m2);
    positive("stiffness_nm_per_rad / inertia_kg_m2", w)?;
    let params = |tau: f64| SeaKickParams {
        model,
        stiffness_nm_per_rad,
        inertia_kg_m2,
        final_time_secs: tau / w,
        u_max,
    };
    let (tau, _) = maximize(
        |tau| {
            sea::plan(&params(tau))
                .ok()
                .map(|p| p.final_speed_rad_per_sec)
        },
        hi,
    )
    .ok_or(KickError::NoInteriorOptimum { model })?;
    let plan = sea::plan(&params(tau))?;
    Ok(FreeTimeOptimum {
        final_time_secs: plan.final_time_secs,
        final_speed_rad_per_sec: plan.final_speed_rad_per_sec,
        plan,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    #[test]
    fn model_s_is_fastest_at_omega_t_two_pi_with_four_u_max() {
        for t in [0.5, 1.0, 1.9, 3.0] {
            let o = optimal_constant_stiffness(SeaModel::Speed, 1.0, t, 3.0).expect("optimum");
            assert!(
                (o.omega_rad_per_sec * t - TAU).abs() < 1e-6,
                "T = {t}: {o:?}"
            );
            assert!((o.final_speed_rad_per_sec - 12.0).abs() < 1e-9, "{o:?}");
        }
        let f = free_time_optimum(SeaModel::Speed, 1.0, 4.0, 3.0).expect("optimum");
        assert!((f.final_time_secs - TAU / 2.0).abs() < 1e-6, "{f:?}");
        assert!((f.final_speed_rad_per_sec - 12.0).abs() < 1e-9);
    }

    #[test]
    fn model_a_has_one_optimal_omega_t_for_every_t_and_a_grid_finds_nothing_better() {
        let o1 = optimal_constant_stiffness(SeaModel::Acceleration, 1.0, 1.0, 30.0).expect("T=1");
        let o2 = optimal_constant_stiffness(SeaModel::Acceleration, 1.0, 2.0, 30.0).expect("T=2");
        let tau1 = o1.omega_rad_per_sec * 1.0;
        let tau2 = o2.omega_rad_per_sec * 2.0;
        assert!((tau1 - tau2).abs() < 1e-6, "{tau1} vs {tau2}");
        // v = u_max T g(τ*)/τ*: twice the time, twice the speed.
        assert!((o2.final_speed_rad_per_sec - 2.0 * o1.final_speed_rad_per_sec).abs() < 1e-8);
        // Interior: not at the search's ends.
        assert!(tau1 > 0.5 && tau1 < ONE_SWITCH_LIMIT_ACCEL - 0.01, "{tau1}");
        for i in 1..=2000 {
            let w = ONE_SWITCH_LIMIT_ACCEL * f64::from(i) / 2000.0;
            if let Ok(p) = sea::plan(&SeaKickParams::acceleration(w * w, 1.0, 1.0)) {
                assert!(p.final_speed_rad_per_sec <= o1.final_speed_rad_per_sec + 1e-9);
            }
        }
        // And the free-time optimum at that stiffness is that T.
        let f = free_time_optimum(SeaModel::Acceleration, 1.0, o1.stiffness_nm_per_rad, 30.0)
            .expect("free time");
        assert!(f.final_speed_rad_per_sec >= o1.final_speed_rad_per_sec - 1e-9);
    }

    #[test]
    fn model_p_has_no_interior_optimum_and_bad_input_is_typed() {
        assert_eq!(
            optimal_constant_stiffness(SeaModel::Position, 1.0, 1.0, 1.0),
            Err(KickError::NoInteriorOptimum {
                model: SeaModel::Position
            })
        );
        // For P the speed grows with ω over the one-switch range.
        let v = |w: f64| {
            sea::plan(&SeaKickParams::position(w * w, 1.0, 1.0, 1.0))
                .map(|p| p.final_speed_rad_per_sec)
                .unwrap_or(0.0)
        };
        assert!(v(1.0) < v(2.0) && v(2.0) < v(4.0));
        match optimal_constant_stiffness(SeaModel::Speed, 1.0, -1.0, 3.0) {
            Err(KickError::Config(e)) => assert_eq!(e.field, "final_time_secs"),
            other => panic!("{other:?}"),
        }
        match free_time_optimum(SeaModel::Speed, 0.0, 1.0, 3.0) {
            Err(KickError::Config(e)) => assert_eq!(e.field, "inertia_kg_m2"),
            other => panic!("{other:?}"),
        }
    }
}
