//! A numerical check of Theorem 1's optimality (VSA Kick paper, §IV, Theorem 1; issue 11
//! item 4): the same optimal control problem (Table II, eqs. (1)-(3): maximize `q̇(T)` subject
//! to `q(T) = 0`, `x(0) = 0`, `m q̈ = k(θ − q)`, `|θ| ≤ θ_max`, `k ∈ [k_min, k_max]`) solved
//! with fewer structural assumptions than Theorem 1, by a multi-start search over switching
//! sequences.
//!
//! # Relaxations
//! - (a) [`Relaxation::OneReversal`]: `θ` switches once (either direction), `k(t)` free (up to
//!   [`MAX_K_SWITCHES`] switches, starting value free). This is Theorem 1's own hypothesis
//!   ("one position switching", §II) without its stiffness structure.
//! - (b) [`Relaxation::Free`]: `θ(t)` with up to [`MAX_THETA_SWITCHES`] switches (starting sign
//!   free) and `k(t)` as in (a).
//!
//! # Assumption: both inputs bang-bang
//! With `H = λ₁ q̇ + λ₂ (k/m)(θ − q)` the costate obeys `λ̇₁ = λ₂ k/m`, `λ̇₂ = −λ₁` (linear), and
//! the terminal conditions give `λ₂(T) = 1` (for `J = q̇(T)`). The switching function of `θ` is
//! `λ₂ k/m`: a singular arc needs `λ₂ ≡ 0` on an interval, hence `λ₁ ≡ 0` there and, the costate
//! equation being linear, everywhere, contradicting `λ₂(T) = 1`. So `θ ∈ {±θ_max}` (no interior
//! `θ`, in particular no "wait at rest with `θ = 0`"). The switching function of `k` is
//! `λ₂(θ − q)/m`; it vanishes on an interval only where `q ≡ θ` (the link at rest on the motor),
//! where `k` has no effect. So both inputs are taken bang-bang; the number of switches is
//! bounded here (3 for `θ`, 4 for `k`), which is the search's real restriction.
//!
//! # Method
//! Each constant-`(θ, k)` segment is propagated exactly by the closed form of Remark 1,
//! eq. (10) (as [`super::vsa::VsaKickPlan::state_at`]). The free variables are the `k` switch
//! times and all `θ` switch times but the last, on a common timeline in `[0, T]` (times may
//! coincide: two coincident switches cancel, so fewer switches are included). The last `θ`
//! switch enforces `q(T) = 0`: `q(T)` as a function of it is scanned on a grid over
//! `(previous θ switch, T)`, each sign change is refined by [`super::root::find_root`], and the
//! root with the largest `q̇(T)` is the policy's value (no root: infeasible). That value is
//! maximized by a coordinate search with halving steps (a compass search) from deterministic
//! seeds: Theorem 1's own plan ([`super::vsa::plan`], so the relaxations are never worse than
//! the theorem) and Halton points, for each starting `θ` sign and `k` value.
//!
//! The result is a lower bound on each relaxation's optimum (a local search), not a proof of
//! global optimality. The tests re-check every policy by RK4 and against the Maximum Principle
//! (both switching functions on the found trajectory and costate).
//!
//! # Findings (Fig. 6: `m = 1`, `θ_max = π`, `ω_M = 2.5`, `ω_m = 1` rad/s)
//! Speeds in rad/s (tests `theorem_1_is_optimal_at_one_and_two_seconds`,
//! `at_2_74_…`, `at_3_9_and_5_seconds_stiffness_pumping_wins`; ignored tests `table`,
//! `threshold_scan`, `threshold_bisection` print the rest):
//!
//! | T (s) | Theorem 1 | (a) | (b) | (b): θ start, θ switches; k start, k switches (s) |
//! |------|--------|--------|---------|-------------------------------------------------|
//! | 0.5  | 4.3797 | 4.3797 | 4.3797  | −π, 0.1588; k_max, none (the stiff SEA) |
//! | 1.0  | 10.9297 | 10.9297 | 10.9297 | −π, 0.4115; k_max, none |
//! | 2.0  | 28.9166 | 28.9166 | 28.9166 | −π, 1.4023; k_max, 0.6283, 1.4023 (Theorem 1) |
//! | 2.25 | 31.9443 | 31.9443 | 31.9443 | Theorem 1 |
//! | 2.5  | 33.8450 | 33.8450 | 35.1879 | +π, 0.3938, 1.8382; k_max, 1.2310, 1.8382 |
//! | 2.74 | 34.4592 | 34.4592 (+2.6e-5) | 42.5761 | +π, 0.5862, 2.0591; k_max, 1.4078, 2.0591 |
//! | 3.0  | 33.6918 | 34.0631 | 51.7694 | +π, 0.7711, 2.3194; k_max, 0.6283, 0.7711, 1.5586, 2.3194 |
//! | 3.5  | 27.9862 | 49.9999 | 70.4883 | +π, 1.1276, 2.8323; k_max, 0.6283, 1.1276, 1.8632, 2.8323 |
//! | 3.9  | 19.4347 | 65.5653 | 84.4535 | +π, 1.4136, 3.2482; k_max, 0.6283, 1.4136, 2.1162, 3.2482 |
//! | 4.5  | 28.7284 | 82.4304 | 109.7455 | −π, 0.6451, 2.1408, 3.7955; k_max, 1.4554, 2.1408, 2.8910, 3.7955 |
//! | 5.0  | 33.7753 | ≥ 96.640 | 147.2886 | −π, 0.8816, 2.5403, 4.3133; k_max, 1.6305, 2.5403, 3.2577, 4.3133 |
//!
//! - **Theorem 1 is optimal** (both relaxations agree to 1e-6 rad/s, and the theorem's plan
//!   is what (a) returns at 2 s) for `T ≤ 2.43204 s` (relaxation (b)) and for `T ≤ T_h = 2.7378 s`
//!   within relaxation (a), `T_h = π/(2ω_M) + π/(2ω_m) + acos(1/(2 + ρ))/ω_M` being the hammer
//!   time, where the theorem's speed peaks at the hammer speed `ω_M θ_max √((2 + ρ)² − 1) =
//!   34.459` (bisected: (a) first gains > 1e-7 at `T = 2.73793 s`, (b) at `2.43204 s`).
//! - **(b) beyond 2.432 s: a wind-up.** `θ = +θ_max` first (the link swings back), then the
//!   reversal, the theorem's soft phase and `S₁,₂`: two `θ` switches, which Theorem 1's
//!   one-switch hypothesis excludes (from about 4.5 s on, three). It overtakes the
//!   theorem at a finite wind-up (0.327 s at the threshold), i.e. another branch of extremals.
//! - **(a) beyond `T_h`: the theorem's speed falls** (34.459 at `T_h`, 19.435 at 3.9 s), while
//!   (a) keeps it by softening first (`k_min` on `[0, δ)`, then the theorem's sequence), and
//!   from about 3 s on pumps energy with the stiffness (stiffen near the deflection's
//!   extremes, soften near its zeros), far past the hammer speed. (b)'s speed is
//!   non-decreasing in `T` (test `free_speed_never_drops_with_t`); note that "waiting at rest"
//!   (`θ = 0`) is never optimal (no singular arc, above): moving does better than waiting.
//! - **Switch budget.** At 3.9 s (a), and at 5 s both, the `k` switching function
//!   `λ₂(θ − q)` asks for a fifth `k` switch (the Maximum Principle test): those speeds are
//!   bounded by [`MAX_K_SWITCHES`], not by the problem: a trial with 6 `k` switches (not
//!   kept: slower) found (a) 65.962 at 3.9 s (the fifth switch at 3.852 s, where the test
//!   flagged it), and (a) 98.786, (b) 149.002 at 5 s; (b) at 2.74 and 3.9 s unchanged. Theorem 1's speed is bounded by its stiffness sequence
//!   (Propositions 2-6: one soft phase), not by the one-reversal hypothesis: (a) pumps too.

use super::KickError;
use super::root::{self, Tolerance};
use super::vsa::{self, VsaKickParams, VsaKickState};

/// Most `θ` switches searched in relaxation (b).
pub const MAX_THETA_SWITCHES: usize = 3;
/// Most `k` switches searched in both relaxations.
pub const MAX_K_SWITCHES: usize = 4;

/// Which problem [`search`] solves (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Relaxation {
    /// (a): one `θ` reversal, `k(t)` free.
    OneReversal,
    /// (b): `θ(t)` and `k(t)` both free (bang-bang, bounded switch counts).
    Free,
}

/// A bang-bang policy: `θ = theta_start_rad` until the first of `theta_switches_secs`, its
/// sign flipping at each; `k = k_start_nm_per_rad` until the first of `k_switches_secs`,
/// flipping between `k_min` and `k_max` at each. Only the first `*_count` entries are used
/// (strictly increasing, inside `(0, T]`); the rest are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Policy {
    /// `q̇(T)` under the policy (closed form, eq. (10)) (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// `q(T)` under the policy (closed form), 0 up to the root tolerance (rad).
    pub final_position_rad: f64,
    /// `θ` switch instants (s).
    pub theta_switches_secs: [f64; MAX_THETA_SWITCHES],
    /// How many of `theta_switches_secs` are used.
    pub theta_switch_count: usize,
    /// `θ` on `[0, first switch)`: `±θ_max` (rad).
    pub theta_start_rad: f64,
    /// `k` switch instants (s).
    pub k_switches_secs: [f64; MAX_K_SWITCHES],
    /// How many of `k_switches_secs` are used.
    pub k_switch_count: usize,
    /// `k` on `[0, first switch)`: `k_min` or `k_max` (N m/rad).
    pub k_start_nm_per_rad: f64,
    /// `θ_max` (rad): `θ` is `±θ_max` throughout.
    pub theta_max_rad: f64,
    /// `k_min` (N m/rad).
    pub k_min_nm_per_rad: f64,
    /// `k_max` (N m/rad).
    pub k_max_nm_per_rad: f64,
    /// Link inertia `m` (kg m²).
    pub inertia_kg_m2: f64,
    /// `T` (s).
    pub terminal_time_secs: f64,
}

impl Policy {
    /// The used `θ` switch instants (s), increasing.
    pub fn theta_switches(&self) -> &[f64] {
        &self.theta_switches_secs[..self.theta_switch_count.min(MAX_THETA_SWITCHES)]
    }

    /// The used `k` switch instants (s), increasing.
    pub fn k_switches(&self) -> &[f64] {
        &self.k_switches_secs[..self.k_switch_count.min(MAX_K_SWITCHES)]
    }

    /// `θ(t)` (rad): `theta_start_rad`, its sign flipped at every switch instant `≤ t` (a level
    /// holds from its switch on, as in the closed-form propagation).
    pub fn theta_at(&self, t_secs: f64) -> f64 {
        let flips = self
            .theta_switches()
            .iter()
            .filter(|&&s| s <= t_secs)
            .count();
        if flips % 2 == 0 {
            self.theta_start_rad
        } else {
            -self.theta_start_rad
        }
    }

    /// `k(t)` (N m/rad): `k_start_nm_per_rad`, flipped between `k_min` and `k_max` at every
    /// switch instant `≤ t`.
    pub fn stiffness_at(&self, t_secs: f64) -> f64 {
        let flips = self.k_switches().iter().filter(|&&s| s <= t_secs).count();
        let start_is_max = self.k_start_nm_per_rad == self.k_max_nm_per_rad;
        if start_is_max == (flips % 2 == 0) {
            self.k_max_nm_per_rad
        } else {
            self.k_min_nm_per_rad
        }
    }

    /// The link state at `t_secs ≥ 0` under the policy, from rest at 0, by the closed form of
    /// Remark 1, eq. (10), per constant-`(θ, k)` segment (`t_secs ≤ 0` gives the rest state).
    pub fn state_at(&self, t_secs: f64) -> VsaKickState {
        let mut cuts = [f64::INFINITY; MAX_THETA_SWITCHES + MAX_K_SWITCHES];
        let (th, ks) = (self.theta_switches(), self.k_switches());
        cuts[..th.len()].copy_from_slice(th);
        cuts[th.len()..th.len() + ks.len()].copy_from_slice(ks);
        sort(&mut cuts);
        let (mut q, mut v, mut t0) = (0.0, 0.0, 0.0);
        for end in cuts.iter().copied().chain(core::iter::once(f64::INFINITY)) {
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

/// The result of [`check`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KickCheck {
    /// Theorem 1's speed ([`vsa::plan`]) (rad/s).
    pub theorem_speed_rad_per_sec: f64,
    /// Relaxation (a): one `θ` reversal, `k(t)` free.
    pub relaxed_a: Policy,
    /// Relaxation (b): `θ(t)` and `k(t)` free.
    pub relaxed_b: Policy,
}

/// The joint's constants.
#[derive(Clone, Copy)]
struct Joint {
    w_min: f64,
    w_max: f64,
    k_min: f64,
    k_max: f64,
    theta: f64,
    t_final: f64,
    inertia: f64,
}

/// A raw search point: starting levels and unsorted switch times (all in `[0, T]`).
#[derive(Clone, Copy)]
struct Raw {
    theta_positive: bool,
    k_max_first: bool,
    /// `k` switch times, then the free `θ` switch times.
    x: [f64; DIM_MAX],
}

const N_THETA_FREE_MAX: usize = MAX_THETA_SWITCHES - 1;
const DIM_MAX: usize = MAX_K_SWITCHES + N_THETA_FREE_MAX;

/// The last `θ` switch to 1e-13 s.
const SWITCH_TOLERANCE: Tolerance = Tolerance {
    x_abs: 1e-13,
    x_rel: 4.0 * f64::EPSILON,
    max_iterations: 200,
};

/// Grid intervals for the scan of `q(T)` against the last `θ` switch.
const SCAN_INTERVALS: u32 = 48;

/// Sorts a short slice (insertion sort; no allocation).
fn sort(v: &mut [f64]) {
    for i in 1..v.len() {
        let mut j = i;
        while j > 0 && v[j - 1] > v[j] {
            v.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// `(q(T), q̇(T))` from rest, by eq. (10) per constant segment. `theta_times` and `k_times`
/// are sorted; a level flips at each time (times `≤ 0` flip the start value).
fn final_state(
    j: &Joint,
    theta_positive: bool,
    theta_times: &[f64],
    k_max_first: bool,
    k_times: &[f64],
) -> (f64, f64) {
    let mut cuts = [0.0; MAX_THETA_SWITCHES + MAX_K_SWITCHES + 1];
    let n = theta_times.len() + k_times.len();
    cuts[..theta_times.len()].copy_from_slice(theta_times);
    cuts[theta_times.len()..n].copy_from_slice(k_times);
    cuts[n] = j.t_final;
    sort(&mut cuts[..=n]);
    let (mut q, mut v, mut t0) = (0.0, 0.0, 0.0);
    for &c in &cuts[..=n] {
        let end = c.min(j.t_final);
        if end > t0 {
            let flips_theta = theta_times.iter().filter(|&&t| t <= t0).count();
            let flips_k = k_times.iter().filter(|&&t| t <= t0).count();
            let theta = if theta_positive == (flips_theta % 2 == 0) {
                j.theta
            } else {
                -j.theta
            };
            let w = if k_max_first == (flips_k % 2 == 0) {
                j.w_max
            } else {
                j.w_min
            };
            let dt = end - t0;
            let (s, co) = (libm::sin(w * dt), libm::cos(w * dt));
            let q1 = theta + (q - theta) * co + v / w * s;
            v = v * co + w * (theta - q) * s;
            q = q1;
            t0 = end;
        }
    }
    (q, v)
}

/// The best feasible last `θ` switch for a raw point: `(time, q̇(T))`, or `None`.
fn evaluate(j: &Joint, r: &Raw, n_theta_free: usize) -> Option<(f64, f64)> {
    let mut k_times = [0.0; MAX_K_SWITCHES];
    k_times.copy_from_slice(&r.x[..MAX_K_SWITCHES]);
    sort(&mut k_times);
    let mut th = [0.0; MAX_THETA_SWITCHES];
    th[..n_theta_free].copy_from_slice(&r.x[MAX_K_SWITCHES..MAX_K_SWITCHES + n_theta_free]);
    sort(&mut th[..n_theta_free]);
    let lo = if n_theta_free > 0 {
        th[n_theta_free - 1]
    } else {
        0.0
    };
    let hi = j.t_final;
    if hi <= lo {
        return None;
    }
    let f = |tau: f64| {
        let mut t = th;
        t[n_theta_free] = tau;
        final_state(
            j,
            r.theta_positive,
            &t[..=n_theta_free],
            r.k_max_first,
            &k_times,
        )
    };
    let mut best: Option<(f64, f64)> = None;
    let mut consider = |tau: f64, v: f64| {
        if v.is_finite() && best.is_none_or(|(_, bv)| v > bv) {
            best = Some((tau, v));
        }
    };
    let h = (hi - lo) / f64::from(SCAN_INTERVALS);
    let mut a = lo;
    let (mut fa, va) = f(a);
    if fa == 0.0 {
        consider(a, va);
    }
    for i in 1..=SCAN_INTERVALS {
        let b = if i == SCAN_INTERVALS {
            hi
        } else {
            lo + h * f64::from(i)
        };
        let (fb, vb) = f(b);
        if fb == 0.0 {
            consider(b, vb);
        } else if fa != 0.0
            && (fa < 0.0) != (fb < 0.0)
            && let Ok(rt) = root::find_root(|t| f(t).0, a, b, SWITCH_TOLERANCE)
        {
            let (_, v) = f(rt.x);
            consider(rt.x, v);
        }
        a = b;
        fa = fb;
    }
    best
}

/// Radical inverse in base `b` (Halton sequence).
fn halton(mut i: u32, b: u32) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= f64::from(b);
        r += f * f64::from(i % b);
        i /= b;
    }
    r
}

const PRIMES: [u32; DIM_MAX] = [2, 3, 5, 7, 11, 13];

/// Compass search from `r`: each coordinate `± step` (clamped to `[0, T]`), halving the step
/// when no move improves, down to `1e-11 T` or the evaluation budget.
fn local_search(j: &Joint, mut r: Raw, dim: usize, n_theta_free: usize) -> Option<(Raw, f64)> {
    let mut val = evaluate(j, &r, n_theta_free)?.1;
    let mut step = 0.125 * j.t_final;
    let mut budget = 4000u32;
    while step > 1e-11 * j.t_final && budget > 0 {
        let mut improved = false;
        for i in 0..dim {
            for dir in [1.0, -1.0] {
                let mut c = r;
                c.x[i] = (c.x[i] + dir * step).clamp(0.0, j.t_final);
                if c.x[i] == r.x[i] {
                    continue;
                }
                budget = budget.saturating_sub(1);
                if let Some((_, v)) = evaluate(j, &c, n_theta_free)
                    && v > val
                {
                    r = c;
                    val = v;
                    improved = true;
                    break;
                }
            }
        }
        if !improved {
            step *= 0.5;
        }
    }
    Some((r, val))
}

/// Switches closer than this to each other, to 0 or to `T` (s) are merged in the reported
/// policy, when the merged policy (its last `θ` switch solved again) is no slower (1e-9 rad/s).
const MERGE_SECS: f64 = 1e-6;

/// The reported policy of a raw point: switch lists normalized (times at 0 flip the start,
/// coincident pairs cancel, times at `T` dropped; see [`MERGE_SECS`]), the speed recomputed.
fn to_policy(j: &Joint, r: &Raw, n_theta_free: usize) -> Option<Policy> {
    let exact = policy_of(j, r, n_theta_free, 0.0)?;
    let merged = policy_of(j, r, n_theta_free, MERGE_SECS)?;
    if merged.theta_switch_count == 0 || merged.theta_switch_count > n_theta_free + 1 {
        return Some(exact);
    }
    // The merged lists as a raw point: the last θ switch is solved again.
    let mut x = [j.t_final; DIM_MAX];
    x[..merged.k_switch_count].copy_from_slice(&merged.k_switches_secs[..merged.k_switch_count]);
    let free = merged.theta_switch_count - 1;
    let pads = n_theta_free - free;
    for d in 0..n_theta_free {
        x[MAX_K_SWITCHES + d] = if d < free {
            merged.theta_switches_secs[d]
        } else {
            0.0
        };
    }
    let raw = Raw {
        theta_positive: (merged.theta_start_rad > 0.0) != (pads % 2 == 1),
        k_max_first: merged.k_start_nm_per_rad == j.k_max,
        x,
    };
    match policy_of(j, &raw, n_theta_free, 0.0) {
        Some(p) if p.final_speed_rad_per_sec >= exact.final_speed_rad_per_sec - 1e-9 => Some(p),
        _ => Some(exact),
    }
}

/// [`to_policy`] without the re-solve: switches within `tol` merged.
fn policy_of(j: &Joint, r: &Raw, n_theta_free: usize, tol: f64) -> Option<Policy> {
    let (tau, _) = evaluate(j, r, n_theta_free)?;
    let mut th = [0.0; MAX_THETA_SWITCHES];
    th[..n_theta_free].copy_from_slice(&r.x[MAX_K_SWITCHES..MAX_K_SWITCHES + n_theta_free]);
    th[n_theta_free] = tau;
    sort(&mut th[..=n_theta_free]);
    let mut k = [0.0; MAX_K_SWITCHES];
    k.copy_from_slice(&r.x[..MAX_K_SWITCHES]);
    sort(&mut k);
    let (theta_positive, th_out, th_n) =
        normalize::<MAX_THETA_SWITCHES>(&th[..=n_theta_free], r.theta_positive, j.t_final, tol);
    let (k_max_first, k_out, k_n) = normalize::<MAX_K_SWITCHES>(&k, r.k_max_first, j.t_final, tol);
    let (q, v) = final_state(
        j,
        theta_positive,
        &th_out[..th_n],
        k_max_first,
        &k_out[..k_n],
    );
    Some(Policy {
        final_speed_rad_per_sec: v,
        final_position_rad: q,
        theta_switches_secs: th_out,
        theta_switch_count: th_n,
        theta_start_rad: if theta_positive { j.theta } else { -j.theta },
        k_switches_secs: k_out,
        k_switch_count: k_n,
        k_start_nm_per_rad: if k_max_first { j.k_max } else { j.k_min },
        theta_max_rad: j.theta,
        k_min_nm_per_rad: j.k_min,
        k_max_nm_per_rad: j.k_max,
        inertia_kg_m2: j.inertia,
        terminal_time_secs: j.t_final,
    })
}

/// Sorted times → (start level, effective switches, count); times within `tol` of 0 flip
/// the start, within `tol` of `T` are dropped, pairs within `tol` cancel.
fn normalize<const N: usize>(
    sorted: &[f64],
    start: bool,
    t_final: f64,
    tol: f64,
) -> (bool, [f64; N], usize) {
    let mut start = start;
    let mut out = [0.0; N];
    let mut n = 0usize;
    for &t in sorted {
        if t <= tol {
            start = !start;
        } else if t >= t_final - tol {
            // A switch at T changes nothing on [0, T).
        } else if n > 0 && out[n - 1] >= t - tol {
            n -= 1;
            out[n] = 0.0;
        } else if n < N {
            out[n] = t;
            n += 1;
        }
    }
    (start, out, n)
}

/// The best policy found for one relaxation (see the [module docs](self)). Errors: the
/// parameters' ([`KickError::Config`]), and those of [`vsa::plan`], whose plan is a seed.
pub fn search(params: &VsaKickParams, relaxation: Relaxation) -> Result<Policy, KickError> {
    let theorem = vsa::plan(params)?;
    let j = Joint {
        w_min: libm::sqrt(params.k_min_nm_per_rad / params.inertia_kg_m2),
        w_max: libm::sqrt(params.k_max_nm_per_rad / params.inertia_kg_m2),
        k_min: params.k_min_nm_per_rad,
        k_max: params.k_max_nm_per_rad,
        theta: params.theta_max_rad,
        t_final: params.terminal_time_secs,
        inertia: params.inertia_kg_m2,
    };
    let (n_theta_free, seeds) = match relaxation {
        Relaxation::OneReversal => (0usize, 24u32),
        Relaxation::Free => (N_THETA_FREE_MAX, 32u32),
    };
    let dim = MAX_K_SWITCHES + n_theta_free;
    let t = j.t_final;
    // Theorem 1's plan: θ = −θ_max, k_max; k_min on [soften, stiffen); θ switch solved.
    let mut x = [t; DIM_MAX];
    x[0] = theorem.soften_secs;
    x[1] = theorem.stiffen_secs;
    let theorem_raw = Raw {
        theta_positive: false,
        k_max_first: true,
        x,
    };
    let mut best: Option<(Raw, f64)> = local_search(&j, theorem_raw, dim, n_theta_free);
    let keep = |cand: Option<(Raw, f64)>, best: &mut Option<(Raw, f64)>| {
        if let Some((r, v)) = cand
            && best.as_ref().is_none_or(|&(_, bv)| v > bv)
        {
            *best = Some((r, v));
        }
    };
    for combo in 0..4u32 {
        let theta_positive = combo & 1 == 1;
        let k_max_first = combo & 2 == 2;
        for i in 1..=seeds {
            let mut x = [t; DIM_MAX];
            for (d, xd) in x.iter_mut().enumerate().take(dim) {
                *xd = t * halton(i + 7 * combo, PRIMES[d]);
            }
            let r = Raw {
                theta_positive,
                k_max_first,
                x,
            };
            keep(local_search(&j, r, dim, n_theta_free), &mut best);
        }
    }
    let Some((r, _)) = best else {
        return Err(KickError::NoFeasiblePolicy {
            terminal_time_secs: t,
        });
    };
    to_policy(&j, &r, n_theta_free).ok_or(KickError::NoFeasiblePolicy {
        terminal_time_secs: t,
    })
}

/// Theorem 1 against relaxations (a) and (b) at `params` (see the [module docs](self)).
pub fn check(params: &VsaKickParams) -> Result<KickCheck, KickError> {
    let theorem = vsa::plan(params)?;
    Ok(KickCheck {
        theorem_speed_rad_per_sec: theorem.final_speed_rad_per_sec,
        relaxed_a: search(params, Relaxation::OneReversal)?,
        relaxed_b: search(params, Relaxation::Free)?,
    })
}

#[cfg(test)]
mod tests;
