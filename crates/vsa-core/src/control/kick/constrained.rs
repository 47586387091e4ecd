//! The SEA under motor state constraints: Garabini et al., "Optimality Principles in Stiffness
//! Control: The VSA Kick" (ICRA 2012), §III-B and Fig. 5.
//!
//! # The problem
//! Model (A) of the kick paper's Table I with the constraints of §III-B: state
//! `x = [q, q̇, θ, θ̇]`, input `u = θ̈`,
//!
//! `q̈ = ω²(θ − q)` (Table I (A), eq. (1) with `ω² = k/m`; `m = 1` here, so `ω` is the only link
//! parameter), `θ̈ = u`, `|u| ≤ θ̈_max`, `|θ̇| ≤ θ̇_max`, `|θ| ≤ θ_max`,
//!
//! from rest `x(0) = 0`, maximize `J = q̇(T)` (eq. (2)) subject to `q(T) = 0` (eq. (3)) at the
//! fixed terminal time `T`. The paper's limits were in a missing figure; the defaults here
//! ([`MotorLimits::default`]) are `θ_max = π`, `θ̇_max = 3 rad/s`, `θ̈_max = 30 rad/s²`.
//! The paper solved it with ACADO; here it is solved within a class of motor motions.
//!
//! # The class: one reversal of the motor ("bang, saturate, bang")
//! §II: "one switching only … as done by humans when they … dash an object"; Proposition 1,
//! eq. (8), for (A) without state constraints: `u = −θ̈_max` on `[0, t₁)`, `+θ̈_max` after.
//! With the state constraints the motor's motion is built from *time-optimal rest-to-rest
//! moves* (bang `±θ̈_max`, saturate at `∓θ̇_max` if the distance is long enough, bang back):
//!
//! 1. back: from `θ = 0` to the *turn position* `θ = −s`, `0 < s ≤ θ_max`;
//! 2. *dwell* `d ≥ 0` at rest at `−s` (with `d = 0` the braking bang of step 1 and the
//!    accelerating bang of step 3 merge into one `+θ̈_max` arc: exactly eq. (8) when the limits
//!    never bind);
//! 3. throw: from `−s` towards `+θ_max` (bang, saturate at `+θ̇_max`, and only if `+θ_max` is
//!    reached before `T`, brake and hold there), cut at `T`.
//!
//! Parametrization: `(s, d)`. Without the state constraints the unconstrained optimum has one
//! free parameter (`t₁`), fixed by `q(T) = 0` (eq. (9)); here `d = 0`, `s` solving `q(T) = 0` is
//! that solution, and the dwell adds the one freedom the position limit creates (the motor
//! waits at `−θ_max`). So: for each `s`, `q(T) = 0` is solved for `d` by bracketing on a grid
//! over `[0, T − t_back(s)]` and bisecting every sign change (the root with the largest `q̇(T)`
//! wins), and `q̇(T)` is maximized over `s` by a grid and a golden-section refinement. A second
//! family covers the motions whose back swing is still under way at `T` (the unconstrained
//! eq. (8) with `t₁ > T/2`, where the motor never stops): `d = 0` and `q(T) = 0` solved for `s`
//! directly (bisection on every sign change of a grid over `(0, θ_max]`). The better of the two
//! is the plan. With the defaults the first-lobe optima (below) are `d = 0` members, except
//! where the position limit binds (`T = 2.5 s`, `ω = 2.5 rad/s`: turn at `−θ_max`, dwell
//! 0.193 s); the later lobes over `ω` wait about one link period at the turn (`ω = 7`,
//! `T = 1.9 s`: 0.798 s). Test `position_limit_binds_with_a_dwell_at_theta_max`.
//! Every motion of the class satisfies all three limits by construction (each bang lasts at
//! most `θ̇_max/θ̈_max`, and every move is rest-to-rest within `±θ_max`); the tests check it on
//! the simulated plan.
//!
//! **Free reversals** ([`plan_with_reversals`]): `n` reversals are `n` turn positions of
//! alternating sign ending with a back swing (`+p₀, −p₁, +θ_max` throw for `n = 2`;
//! `−p₀, +p₁, −p₂, +θ_max` for `n = 3`), no dwell at the earlier turns, the dwell at the last
//! turn solving `q(T) = 0`; the `n` amplitudes are searched on a grid and refined coordinate by
//! coordinate (golden section).
//!
//! # Simulation
//! Classical RK4 ([`crate::integrate::rk4_step`]) with the steps split at every motor event
//! (each segment has a constant `u`, so the motor part is integrated exactly and only the
//! link's oscillation carries error). The search runs at `ω·h ≤ 0.05` and the reported plan is
//! re-solved at `ω·h ≤ 0.001` (RK4 phase error per step `≈ (ωh)⁵/120`, about `ωT·(ωh)⁴/120 ≈
//! 5e-14` rad over a plan).
//!
//! # Results (defaults; see the tests)
//! - `T = 1.9 s`: `ω = 3 rad/s` reaches **11.130 rad/s** and `ω = 2 rad/s` **5.611 rad/s**
//!   (−49.6 %: the paper's "bad selection … 2 rad/s instead of 3 rad/s for T = 1.9 s … up to
//!   the 50 %", §III-B). Both optima are the single switch of eq. (8) under the limits, no
//!   dwell, the position limit not binding: at `ω = 3`, `θ̈ = −30` for 0.1 s, coast at −3 rad/s
//!   for 0.658 s (turn at −2.275 rad), `θ̈ = +30` for 0.2 s, coast at +3 rad/s to `T`
//!   (`ω = 2`: coast 0.393 s, turn at −1.479 rad). Test
//!   `bad_stiffness_at_t_1_9_costs_half_the_speed`.
//! - Interior optimum for each `T` ([`optimal_constant_stiffness`]): `T = 1 s`: `ω* = 6.56`,
//!   11.52 rad/s; `T = 1.5 s`: 4.32, 11.79 (not pinned by a test); `T = 1.9 s`: 3.39, 11.87. `ω*·T ≈ 6.5`: the
//!   terminal time is the free-time optimum of that stiffness (the speed-input hammer's `2π/ω`,
//!   plus the motor's reversal time), the paper's closing remark of §III-B; the speeds approach
//!   `4·θ̇_max = 12 rad/s`, the model-(S) bound (see [`super::hammer`]). **Caveat:** `q̇(T)`
//!   over `ω` has further lobes near `ω·T ≈ 13` (one more link oscillation, during a dwell):
//!   11.60 rad/s at `ω = 7`, `T = 1.9 s`; at `T = 2.5 s` the second lobe (11.76 at `ω = 5`)
//!   even beats the first (11.54 at `ω = 2.5`), so "the" optimum is per lobe, and a scan over a
//!   wide range may land on a later one. Test
//!   `optimal_constant_stiffness_is_interior_for_each_terminal_time`.
//! - Free reversals (up to 3, [`plan_with_reversals`]), `T = 1.9 s`: `ω = 3, 4, 5, 6` give
//!   11.13, 13.33, 15.88, 18.35 rad/s (one reversal: 11.13, 10.14, 4.30, 9.17), so the speed
//!   keeps rising with `ω` while with one reversal it peaks near 3.4 rad/s. Beyond `ω ≈ 6`
//!   three reversals no longer suffice (and the coarse amplitude grid misses some plans):
//!   `ω = 8`: 15.59, `ω = 10`: 19.47. Test `free_reversals_keep_rising_with_omega`.
//! - Loose limits recover Table I (A) (its switching time and final speed; the printed
//!   switching-time equation is the one derived here times −1). Test
//!   `loose_limits_recover_table_i_model_a`.

use crate::error::{Allowed, ConfigError, positive};
use crate::integrate::{Dynamics, rk4_step};
use core::f64::consts::PI;
use nalgebra::Vector4;

/// Most motor reversals [`plan_with_reversals`] searches.
pub const MAX_REVERSALS: usize = 3;

/// Most motor segments a plan holds (each rest-to-rest move is at most 3, plus a dwell and a
/// final hold).
pub const MAX_SEGMENTS: usize = 4 * (MAX_REVERSALS + 1) + 2;

/// `ω·h` bound of the search simulations.
const OMEGA_STEP_SEARCH: f64 = 0.05;
/// `ω·h` bound of the reported plan.
const OMEGA_STEP_FINE: f64 = 0.001;
/// Largest step whatever `ω` (s).
const STEP_MAX_SECS: f64 = 0.01;
/// Samples of the dwell bracket grid.
const DWELL_GRID: usize = 8;
/// Root-finder iterations at most (each at least halves the bracket within two steps).
const BISECTION_ITERATIONS: u32 = 60;
/// The root finder stops when the bracket is this narrow (s).
const BISECTION_TOLERANCE_SECS: f64 = 1e-12;

/// The motor's limits (§III-B: `|θ| ≤ θ_max`, `|θ̇| ≤ θ̇_max`, `|θ̈| ≤ θ̈_max`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotorLimits {
    /// `θ_max` (rad).
    pub theta_max_rad: f64,
    /// `θ̇_max` (rad/s).
    pub theta_dot_max_rad_per_sec: f64,
    /// `θ̈_max` (rad/s²).
    pub theta_ddot_max_rad_per_sec2: f64,
}

impl Default for MotorLimits {
    /// `θ_max = π`, `θ̇_max = 3 rad/s`, `θ̈_max = 30 rad/s²` (the paper's values were in a
    /// missing figure; these are the project's defaults, issue 11 item 2).
    fn default() -> Self {
        Self {
            theta_max_rad: PI,
            theta_dot_max_rad_per_sec: 3.0,
            theta_ddot_max_rad_per_sec2: 30.0,
        }
    }
}

impl MotorLimits {
    /// Every limit finite and `> 0`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("theta_max_rad", self.theta_max_rad)?;
        positive("theta_dot_max_rad_per_sec", self.theta_dot_max_rad_per_sec)?;
        positive(
            "theta_ddot_max_rad_per_sec2",
            self.theta_ddot_max_rad_per_sec2,
        )?;
        Ok(())
    }
}

/// One constrained-SEA problem (§III-B): the link's natural frequency, the terminal time and
/// the motor limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstrainedSeaParams {
    /// `ω = √(k/m)` (rad/s), `0 < ω ≤ 200`.
    pub omega_rad_per_sec: f64,
    /// `T` (s), `0 < T ≤ 20`.
    pub terminal_time_secs: f64,
    /// `θ_max` (rad).
    pub theta_max_rad: f64,
    /// `θ̇_max` (rad/s).
    pub theta_dot_max_rad_per_sec: f64,
    /// `θ̈_max` (rad/s²).
    pub theta_ddot_max_rad_per_sec2: f64,
}

impl ConstrainedSeaParams {
    /// The problem for `ω`, `T` and `limits`.
    pub fn new(omega_rad_per_sec: f64, terminal_time_secs: f64, limits: &MotorLimits) -> Self {
        Self {
            omega_rad_per_sec,
            terminal_time_secs,
            theta_max_rad: limits.theta_max_rad,
            theta_dot_max_rad_per_sec: limits.theta_dot_max_rad_per_sec,
            theta_ddot_max_rad_per_sec2: limits.theta_ddot_max_rad_per_sec2,
        }
    }

    /// The motor limits.
    pub fn limits(&self) -> MotorLimits {
        MotorLimits {
            theta_max_rad: self.theta_max_rad,
            theta_dot_max_rad_per_sec: self.theta_dot_max_rad_per_sec,
            theta_ddot_max_rad_per_sec2: self.theta_ddot_max_rad_per_sec2,
        }
    }

    /// Every field in range (the caps keep a simulation under ~10⁶ steps).
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_open_range("omega_rad_per_sec", self.omega_rad_per_sec, 200.0)?;
        in_open_range("terminal_time_secs", self.terminal_time_secs, 20.0)?;
        self.limits().validate()
    }
}

fn in_open_range(field: &'static str, x: f64, max: f64) -> Result<f64, ConfigError> {
    if x.is_finite() && x > 0.0 && x <= max {
        Ok(x)
    } else {
        Err(ConfigError::new(field, x, Allowed::Range { min: 0.0, max }))
    }
}

/// Why no plan came out.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ConstrainedSeaError {
    /// A parameter out of range.
    Config(ConfigError),
    /// No motion of the class reaches `q(T) = 0` with `q̇(T) > 0` (e.g. `T` too short for the
    /// motor to swing back and throw).
    NoFeasiblePlan,
}

impl From<ConfigError> for ConstrainedSeaError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

impl core::fmt::Display for ConstrainedSeaError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Config(e) => write!(f, "{e}"),
            Self::NoFeasiblePlan => {
                write!(
                    f,
                    "no motor motion of the class reaches q(T) = 0 with q̇(T) > 0"
                )
            }
        }
    }
}

impl core::error::Error for ConstrainedSeaError {}

/// One motor event: from `start_secs` on, for `duration_secs`, `θ̈ = acceleration`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorSegment {
    /// When the segment starts (s since the start).
    pub start_secs: f64,
    /// How long it lasts (s).
    pub duration_secs: f64,
    /// `θ̈` during it (rad/s²): `±θ̈_max` (bang) or 0 (saturated speed, dwell or hold).
    pub acceleration_rad_per_sec2: f64,
}

/// A motor motion of the class with its simulated outcome.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstrainedSeaPlan {
    /// Number of motor reversals (1 for the paper's class).
    pub reversals: usize,
    /// The signed turn positions (rad), `turn_positions_rad[..reversals]`; the last is the back
    /// swing `−s`.
    pub turn_positions_rad: [f64; MAX_REVERSALS],
    /// The dwell `d` at the last turn (s).
    pub dwell_secs: f64,
    /// The motor segments, `events[..event_count]`, covering `[0, T]`.
    pub events: [MotorSegment; MAX_SEGMENTS],
    /// How many of `events` are used.
    pub event_count: usize,
    /// `q̇(T)` (rad/s), simulated.
    pub final_speed_rad_per_sec: f64,
    /// `q(T)` (rad), simulated: the residual of eq. (3).
    pub final_position_rad: f64,
}

/// The motor's state at one instant of a [`ConstrainedSeaPlan`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorState {
    /// `θ` (rad).
    pub theta_rad: f64,
    /// `θ̇` (rad/s).
    pub theta_dot_rad_per_sec: f64,
    /// `θ̈`, the input `u` (rad/s²).
    pub theta_ddot_rad_per_sec2: f64,
}

impl ConstrainedSeaPlan {
    /// The used motor segments.
    pub fn events(&self) -> &[MotorSegment] {
        &self.events[..self.event_count.min(MAX_SEGMENTS)]
    }

    /// The motor's state at `t_secs` from rest at `θ = 0`: each segment's constant `θ̈`
    /// integrated exactly (`t_secs ≤ 0`: at rest; past the last segment `θ̈ = 0`, the motor
    /// coasting at its final speed, which is 0 for every plan of the class).
    pub fn motor_at(&self, t_secs: f64) -> MotorState {
        let (mut th, mut w) = (0.0, 0.0);
        for seg in self.events() {
            let a = seg.acceleration_rad_per_sec2;
            if t_secs < seg.start_secs + seg.duration_secs {
                let d = (t_secs - seg.start_secs).max(0.0);
                return MotorState {
                    theta_rad: th + w * d + 0.5 * a * d * d,
                    theta_dot_rad_per_sec: w + a * d,
                    theta_ddot_rad_per_sec2: if t_secs >= seg.start_secs { a } else { 0.0 },
                };
            }
            let d = seg.duration_secs;
            th += w * d + 0.5 * a * d * d;
            w += a * d;
        }
        let end = self
            .events()
            .last()
            .map_or(0.0, |s| s.start_secs + s.duration_secs);
        MotorState {
            theta_rad: th + w * (t_secs - end).max(0.0),
            theta_dot_rad_per_sec: w,
            theta_ddot_rad_per_sec2: 0.0,
        }
    }

    /// The link state `(q, q̇)` (rad, rad/s) at `t_secs` for a link of natural frequency
    /// `omega_rad_per_sec` (Table I (A), `q̈ = ω²(θ − q)`), in closed form: on a segment of
    /// constant `θ̈ = a` the motor is a quadratic in time and `q_p = θ − a/ω²` is a particular
    /// solution, so `y = q − q_p` oscillates freely, `ÿ = −ω²y`, and is propagated exactly
    /// (`q_p` is continuous in `q̇_p = θ̇`, and jumps by `Δa/ω²` where `a` changes). Agrees with
    /// the plan's RK4 `final_position_rad` / `final_speed_rad_per_sec` at `T` (test).
    pub fn link_state_at(&self, omega_rad_per_sec: f64, t_secs: f64) -> (f64, f64) {
        let w = omega_rad_per_sec;
        let w2 = w * w;
        let (mut q, mut v) = (0.0, 0.0);
        let (mut th, mut thd) = (0.0, 0.0);
        let mut t0 = 0.0;
        let advance = |a: f64, dt: f64, q: &mut f64, v: &mut f64, th: &mut f64, thd: &mut f64| {
            if dt <= 0.0 {
                return;
            }
            let (y, yd) = (*q - (*th - a / w2), *v - *thd);
            let (s, c) = (libm::sin(w * dt), libm::cos(w * dt));
            let th1 = *th + *thd * dt + 0.5 * a * dt * dt;
            let thd1 = *thd + a * dt;
            *q = th1 - a / w2 + y * c + yd / w * s;
            *v = thd1 + yd * c - y * w * s;
            *th = th1;
            *thd = thd1;
        };
        for seg in self.events() {
            if t_secs <= t0 {
                break;
            }
            let end = (seg.start_secs + seg.duration_secs).min(t_secs);
            advance(
                seg.acceleration_rad_per_sec2,
                end - t0,
                &mut q,
                &mut v,
                &mut th,
                &mut thd,
            );
            t0 = end;
        }
        if t_secs > t0 {
            advance(0.0, t_secs - t0, &mut q, &mut v, &mut th, &mut thd);
        }
        (q, v)
    }
}

/// The outcome of simulating a motor motion ([`simulate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeaOutcome {
    /// `q(T)` (rad).
    pub final_position_rad: f64,
    /// `q̇(T)` (rad/s).
    pub final_speed_rad_per_sec: f64,
    /// `max |θ|` over the steps (rad).
    pub peak_theta_rad: f64,
    /// `max |θ̇|` over the steps (rad/s).
    pub peak_theta_dot_rad_per_sec: f64,
    /// `max |θ̈|` over the segments (rad/s²).
    pub peak_theta_ddot_rad_per_sec2: f64,
}

/// Model (A) of Table I: `ẋ = [q̇, ω²(θ − q), θ̇, u]`.
struct ModelA {
    omega_sq: f64,
}

impl Dynamics for ModelA {
    type State = Vector4<f64>;
    type Input = f64;
    fn derivative(&self, _t_secs: f64, x: &Vector4<f64>, u: &f64) -> Vector4<f64> {
        Vector4::new(x[1], self.omega_sq * (x[2] - x[0]), x[3], *u)
    }
}

/// Simulates Table I (A) from rest under `events` with RK4, at most `max_step_secs` per step,
/// the steps split at every event. Non-finite or non-positive steps are replaced by 1 ms.
pub fn simulate(omega_rad_per_sec: f64, events: &[MotorSegment], max_step_secs: f64) -> SeaOutcome {
    let sys = ModelA {
        omega_sq: omega_rad_per_sec * omega_rad_per_sec,
    };
    let h_max = if max_step_secs.is_finite() && max_step_secs > 0.0 {
        max_step_secs
    } else {
        1e-3
    };
    let mut x = Vector4::zeros();
    let mut out = SeaOutcome {
        final_position_rad: 0.0,
        final_speed_rad_per_sec: 0.0,
        peak_theta_rad: 0.0,
        peak_theta_dot_rad_per_sec: 0.0,
        peak_theta_ddot_rad_per_sec2: 0.0,
    };
    for seg in events {
        if seg.duration_secs.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
            continue;
        }
        let u = seg.acceleration_rad_per_sec2;
        out.peak_theta_ddot_rad_per_sec2 = out.peak_theta_ddot_rad_per_sec2.max(abs(u));
        let n = libm::ceil(seg.duration_secs / h_max).clamp(1.0, 1e7) as usize;
        let h = seg.duration_secs / n as f64;
        let uu = [u, u, u];
        let mut t = seg.start_secs;
        for _ in 0..n {
            x = rk4_step(&sys, t, &x, h, &uu);
            t += h;
            out.peak_theta_rad = out.peak_theta_rad.max(abs(x[2]));
            out.peak_theta_dot_rad_per_sec = out.peak_theta_dot_rad_per_sec.max(abs(x[3]));
        }
    }
    out.final_position_rad = x[0];
    out.final_speed_rad_per_sec = x[1];
    out
}

fn abs(x: f64) -> f64 {
    if x < 0.0 { -x } else { x }
}

/// A fixed-capacity list of segments being built.
#[derive(Clone, Copy)]
struct Builder {
    events: [MotorSegment; MAX_SEGMENTS],
    count: usize,
    t: f64,
    theta: f64,
    horizon: f64,
}

impl Builder {
    fn new(horizon: f64) -> Self {
        Self {
            events: [MotorSegment::default(); MAX_SEGMENTS],
            count: 0,
            t: 0.0,
            theta: 0.0,
            horizon,
        }
    }

    /// Appends `u` for `dur`, cut at the horizon; `false` if out of room.
    fn push(&mut self, u: f64, dur: f64) -> bool {
        let dur = dur.min(self.horizon - self.t);
        if dur.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
            return true;
        }
        if self.count >= MAX_SEGMENTS {
            return false;
        }
        self.events[self.count] = MotorSegment {
            start_secs: self.t,
            duration_secs: dur,
            acceleration_rad_per_sec2: u,
        };
        self.count += 1;
        self.t += dur;
        true
    }

    /// The time-optimal rest-to-rest move to `target` under `lim` (bang, saturate, bang).
    fn move_to(&mut self, target: f64, lim: &MotorLimits) -> bool {
        let dist = target - self.theta;
        let (sigma, dist) = if dist < 0.0 {
            (-1.0, -dist)
        } else {
            (1.0, dist)
        };
        let a = lim.theta_ddot_max_rad_per_sec2;
        let v = lim.theta_dot_max_rad_per_sec;
        let (ta, tc) = if dist >= v * v / a {
            (v / a, (dist - v * v / a) / v)
        } else {
            (crate::math::sqrt(dist / a), 0.0)
        };
        self.theta = target;
        self.push(sigma * a, ta) && self.push(0.0, tc) && self.push(-sigma * a, ta)
    }
}

/// The motor motion for signed `turns` (the last one the back swing), dwell `dwell_secs` at the
/// last turn, then the throw to `+θ_max` and hold, cut at `T` (so with no dwell the turns may
/// still be under way at `T`). `None` if a dwell overruns `T`.
fn build(turns: &[f64], dwell_secs: f64, p: &ConstrainedSeaParams) -> Option<Builder> {
    let lim = p.limits();
    let mut b = Builder::new(p.terminal_time_secs);
    for &turn in turns {
        if !b.move_to(turn, &lim) {
            return None;
        }
    }
    if dwell_secs > 0.0 && b.t + dwell_secs > p.terminal_time_secs {
        return None;
    }
    let ok = b.push(0.0, dwell_secs)
        && b.move_to(lim.theta_max_rad, &lim)
        && b.push(0.0, p.terminal_time_secs);
    if ok { Some(b) } else { None }
}

/// Time left for the dwell after the turns (s), `≤ 0` if none.
fn dwell_room(turns: &[f64], p: &ConstrainedSeaParams) -> f64 {
    let lim = p.limits();
    let mut b = Builder::new(f64::INFINITY);
    for &turn in turns {
        let _ = b.move_to(turn, &lim);
    }
    p.terminal_time_secs - b.t
}

fn step_secs(p: &ConstrainedSeaParams, omega_h: f64) -> f64 {
    (omega_h / p.omega_rad_per_sec).min(STEP_MAX_SECS)
}

/// `(q(T), q̇(T))` for `turns` and dwell `d` at step `h`; `None` if infeasible.
fn outcome(turns: &[f64], d: f64, p: &ConstrainedSeaParams, h: f64) -> Option<(f64, f64)> {
    let b = build(turns, d, p)?;
    let o = simulate(p.omega_rad_per_sec, &b.events[..b.count], h);
    Some((o.final_position_rad, o.final_speed_rad_per_sec))
}

/// A root of `f` on `[lo, hi]` with `f(lo)·f(hi) ≤ 0`, to [`BISECTION_TOLERANCE_SECS`], by the
/// kick module's shared root finder ([`super::root::find_root`]); `None` if `f` fails (an
/// infeasible plan) or there is no sign change.
fn bisect<F: FnMut(f64) -> Option<f64>>(mut f: F, lo: f64, hi: f64) -> Option<f64> {
    let tol = super::root::Tolerance {
        x_abs: BISECTION_TOLERANCE_SECS,
        x_rel: 0.0,
        max_iterations: BISECTION_ITERATIONS,
    };
    super::root::find_root(|x| f(x).unwrap_or(f64::NAN), lo, hi, tol)
        .ok()
        .map(|r| r.x)
}

/// The root `x ∈ [lo, hi]` of `f(x).0 = q(T)` with the largest `f(x).1 = q̇(T) > 0`: every
/// sign change on a `grid`-interval grid is bisected. `(x, q̇(T))`.
fn best_root<F: Fn(f64) -> Option<(f64, f64)>>(
    f: F,
    lo: f64,
    hi: f64,
    grid: usize,
) -> Option<(f64, f64)> {
    let mut best: Option<(f64, f64)> = None;
    let mut prev: Option<(f64, f64)> = None;
    for i in 0..=grid {
        let x = lo + (hi - lo) * i as f64 / grid as f64;
        let Some((q, _)) = f(x) else {
            prev = None;
            continue;
        };
        if let Some((x0, q0)) = prev
            && ((q0 < 0.0) != (q < 0.0) || q == 0.0)
            && let Some(r) = bisect(|y| f(y).map(|o| o.0), x0, x)
            && let Some((_, v)) = f(r)
            && v > 0.0
            && best.is_none_or(|b| v > b.1)
        {
            best = Some((r, v));
        }
        prev = Some((x, q));
    }
    best
}

/// For `turns`, the dwell `d ∈ [0, room]` with `q(T) = 0` and the largest `q̇(T) > 0`, at step
/// `h`: `(d, q̇(T))`.
fn best_dwell(turns: &[f64], p: &ConstrainedSeaParams, h: f64) -> Option<(f64, f64)> {
    let room = dwell_room(turns, p);
    if room.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
        return None;
    }
    // Keep the last grid point strictly inside (the dwell may not consume all of T).
    let d_max = room * (1.0 - 1e-9);
    best_root(|d| outcome(turns, d, p, h), 0.0, d_max, DWELL_GRID)
}

/// Samples of the no-dwell back-swing grid.
const SWING_GRID: usize = 40;

/// The no-dwell one-reversal family (eq. (8) under the limits: the back swing may still be
/// under way at `T`): the back swing `s ∈ (0, θ_max]` with `q(T) = 0` and the largest
/// `q̇(T) > 0`, searched in `[lo, hi]` on `grid` intervals at step `h`: `(s, q̇(T))`.
fn best_swing(
    p: &ConstrainedSeaParams,
    lo: f64,
    hi: f64,
    grid: usize,
    h: f64,
) -> Option<(f64, f64)> {
    best_root(|s| outcome(&[-s], 0.0, p, h), lo, hi, grid)
}

/// Golden-section maximization of `f` on `[lo, hi]` (`None` counts as `−∞`): the best point
/// seen and its value.
fn golden<F: FnMut(f64) -> Option<f64>>(
    mut f: F,
    mut lo: f64,
    mut hi: f64,
    iters: u32,
) -> Option<(f64, f64)> {
    let r = 0.618_033_988_749_894_9;
    let val = |v: Option<f64>| v.unwrap_or(f64::NEG_INFINITY);
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let mut f1 = val(f(x1));
    let mut f2 = val(f(x2));
    let mut best = if f1 >= f2 { (x1, f1) } else { (x2, f2) };
    for _ in 0..iters {
        if f1 >= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = val(f(x1));
            if f1 > best.1 {
                best = (x1, f1);
            }
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = val(f(x2));
            if f2 > best.1 {
                best = (x2, f2);
            }
        }
    }
    if best.1.is_finite() { Some(best) } else { None }
}

/// Signed turns from magnitudes: alternating, the last negative (the back swing).
fn signed(mags: &[f64; MAX_REVERSALS], n: usize) -> [f64; MAX_REVERSALS] {
    let mut out = [0.0; MAX_REVERSALS];
    for i in 0..n.min(MAX_REVERSALS) {
        let from_last = n - 1 - i;
        out[i] = if from_last.is_multiple_of(2) {
            -mags[i]
        } else {
            mags[i]
        };
    }
    out
}

/// The best motion of the class with exactly one motor reversal (the paper's class, §III-B;
/// see the [module docs](self)).
pub fn plan_one_reversal(
    p: &ConstrainedSeaParams,
) -> Result<ConstrainedSeaPlan, ConstrainedSeaError> {
    plan_exact_reversals(p, 1)
}

/// The best motion with at most `reversals` motor reversals, `1 ≤ reversals ≤ MAX_REVERSALS`:
/// the best of [`plan_exact_reversals`] over `1..=reversals` (see the [module docs](self)).
pub fn plan_with_reversals(
    p: &ConstrainedSeaParams,
    reversals: usize,
) -> Result<ConstrainedSeaPlan, ConstrainedSeaError> {
    check_reversals(reversals)?;
    let mut best: Result<ConstrainedSeaPlan, ConstrainedSeaError> =
        Err(ConstrainedSeaError::NoFeasiblePlan);
    for n in 1..=reversals {
        match plan_exact_reversals(p, n) {
            Ok(pl) => {
                let better = match &best {
                    Ok(b) => pl.final_speed_rad_per_sec > b.final_speed_rad_per_sec,
                    Err(_) => true,
                };
                if better {
                    best = Ok(pl);
                }
            }
            Err(e @ ConstrainedSeaError::Config(_)) => return Err(e),
            Err(ConstrainedSeaError::NoFeasiblePlan) => {}
        }
    }
    best
}

fn check_reversals(reversals: usize) -> Result<(), ConfigError> {
    if reversals == 0 || reversals > MAX_REVERSALS {
        return Err(ConfigError::new(
            "reversals",
            reversals as f64,
            Allowed::Range {
                min: 1.0,
                max: MAX_REVERSALS as f64,
            },
        ));
    }
    Ok(())
}

/// The best motion with exactly `reversals` motor reversals, `1 ≤ reversals ≤ MAX_REVERSALS`
/// (see the [module docs](self)).
pub fn plan_exact_reversals(
    p: &ConstrainedSeaParams,
    reversals: usize,
) -> Result<ConstrainedSeaPlan, ConstrainedSeaError> {
    p.validate()?;
    check_reversals(reversals)?;
    let n = reversals;
    let th = p.theta_max_rad;
    let h = step_secs(p, OMEGA_STEP_SEARCH);
    let eval = |mags: &[f64; MAX_REVERSALS]| -> Option<f64> {
        let t = signed(mags, n);
        best_dwell(&t[..n], p, h).map(|b| b.1)
    };
    // Grid over the amplitudes in (0, θ_max].
    let grid: usize = match n {
        1 => 20,
        2 => 10,
        _ => 7,
    };
    let spacing = th / grid as f64;
    let mut best: Option<([f64; MAX_REVERSALS], f64)> = None;
    let mut idx = [0usize; MAX_REVERSALS];
    loop {
        let mut mags = [0.0; MAX_REVERSALS];
        for i in 0..n {
            mags[i] = spacing * (idx[i] + 1) as f64;
        }
        if let Some(v) = eval(&mags)
            && best.is_none_or(|b| v > b.1)
        {
            best = Some((mags, v));
        }
        // Next grid index (odometer).
        let mut k = 0;
        loop {
            if k == n {
                break;
            }
            idx[k] += 1;
            if idx[k] < grid {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
        if k == n {
            break;
        }
    }
    let (mut mags, mut value) = best.unwrap_or(([th; MAX_REVERSALS], f64::NEG_INFINITY));
    if best.is_some() {
        refine(&eval, n, th, spacing, &mut mags, &mut value);
    }
    if n == 1 {
        // The no-dwell family, whose back swing may last past T (loose limits, eq. (8)).
        let h = step_secs(p, OMEGA_STEP_SEARCH);
        if let Some((s, v)) = best_swing(p, th * 1e-6, th, SWING_GRID, h)
            && v > value
        {
            let h_fine = step_secs(p, OMEGA_STEP_FINE);
            let w = th / SWING_GRID as f64;
            let fine = best_swing(p, (s - w).max(th * 1e-6), (s + w).min(th), 4, h_fine);
            if let Some((s, _)) = fine {
                return finish_with(p, 1, &[-s, 0.0, 0.0], 0.0, h_fine);
            }
        }
    }
    if best.is_none() {
        return Err(ConstrainedSeaError::NoFeasiblePlan);
    }
    finish(p, n, &mags)
}

/// Coordinate-wise golden refinement of the grid's best amplitudes.
fn refine<F: Fn(&[f64; MAX_REVERSALS]) -> Option<f64>>(
    eval: &F,
    n: usize,
    th: f64,
    spacing: f64,
    mags: &mut [f64; MAX_REVERSALS],
    value: &mut f64,
) {
    // Coordinate-wise golden refinement within ± one grid spacing.
    let sweeps = if n == 1 { 1 } else { 3 };
    let mut width = spacing;
    for _ in 0..sweeps {
        for i in 0..n {
            let lo = (mags[i] - width).max(th * 1e-6);
            let hi = (mags[i] + width).min(th);
            let base = *mags;
            let found = golden(
                |x| {
                    let mut m = base;
                    m[i] = x;
                    eval(&m)
                },
                lo,
                hi,
                30,
            );
            if let Some((x, v)) = found
                && v > *value
            {
                mags[i] = x;
                *value = v;
            }
        }
        width *= 0.5;
    }
    // The upper end θ_max itself (the position limit binds) is not a golden interior point.
    for i in 0..n {
        let mut m = *mags;
        m[i] = th;
        if let Some(v) = eval(&m)
            && v > *value
        {
            *mags = m;
            *value = v;
        }
    }
}

/// Simulates the motion of `turns` with dwell `d` at step `h` as a plan.
fn finish_with(
    p: &ConstrainedSeaParams,
    n: usize,
    turns: &[f64; MAX_REVERSALS],
    d: f64,
    h: f64,
) -> Result<ConstrainedSeaPlan, ConstrainedSeaError> {
    let Some(b) = build(&turns[..n], d, p) else {
        return Err(ConstrainedSeaError::NoFeasiblePlan);
    };
    let o = simulate(p.omega_rad_per_sec, &b.events[..b.count], h);
    Ok(ConstrainedSeaPlan {
        reversals: n,
        turn_positions_rad: *turns,
        dwell_secs: d,
        events: b.events,
        event_count: b.count,
        final_speed_rad_per_sec: o.final_speed_rad_per_sec,
        final_position_rad: o.final_position_rad,
    })
}

/// Re-solves the dwell at the fine step and simulates the plan.
fn finish(
    p: &ConstrainedSeaParams,
    n: usize,
    mags: &[f64; MAX_REVERSALS],
) -> Result<ConstrainedSeaPlan, ConstrainedSeaError> {
    let h = step_secs(p, OMEGA_STEP_FINE);
    let turns = signed(mags, n);
    let Some((d, _)) = best_dwell(&turns[..n], p, h) else {
        return Err(ConstrainedSeaError::NoFeasiblePlan);
    };
    finish_with(p, n, &turns, d, h)
}

/// A scan of constant stiffnesses for one terminal time ([`optimal_constant_stiffness`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessScan {
    /// `T` (s).
    pub terminal_time_secs: f64,
    /// The motor limits.
    pub limits: MotorLimits,
    /// Lower end of the scanned `ω` (rad/s).
    pub omega_min_rad_per_sec: f64,
    /// Upper end of the scanned `ω` (rad/s).
    pub omega_max_rad_per_sec: f64,
    /// Grid points over `[ω_min, ω_max]` before the golden refinement, `3 ≤ samples ≤ 200`.
    pub samples: usize,
    /// Motor reversals allowed (1: the paper's class).
    pub reversals: usize,
}

impl StiffnessScan {
    /// The paper's class (one reversal) over `ω ∈ [0.5, 8] rad/s`, 16 samples.
    pub fn new(terminal_time_secs: f64, limits: &MotorLimits) -> Self {
        Self {
            terminal_time_secs,
            limits: *limits,
            omega_min_rad_per_sec: 0.5,
            omega_max_rad_per_sec: 8.0,
            samples: 16,
            reversals: 1,
        }
    }
}

/// The best constant stiffness of a [`StiffnessScan`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessOptimum {
    /// `ω* = √(k*/m)` (rad/s).
    pub omega_rad_per_sec: f64,
    /// `q̇(T)` at `ω*` (rad/s).
    pub final_speed_rad_per_sec: f64,
}

/// The constant stiffness `ω*` maximizing the final speed at terminal time `T` (§III-B: "for
/// each terminal time there exist an optimal frequency that maximizes the final speed"): a
/// grid over `[ω_min, ω_max]`, then golden section between the best point's neighbours. The
/// speed at each `ω` is that of [`plan_with_reversals`].
pub fn optimal_constant_stiffness(
    scan: &StiffnessScan,
) -> Result<StiffnessOptimum, ConstrainedSeaError> {
    scan.limits.validate()?;
    in_open_range("omega_min_rad_per_sec", scan.omega_min_rad_per_sec, 200.0)?;
    if !(scan.omega_max_rad_per_sec > scan.omega_min_rad_per_sec
        && scan.omega_max_rad_per_sec <= 200.0)
    {
        return Err(ConfigError::new(
            "omega_max_rad_per_sec",
            scan.omega_max_rad_per_sec,
            Allowed::Range {
                min: scan.omega_min_rad_per_sec,
                max: 200.0,
            },
        )
        .into());
    }
    if scan.samples < 3 || scan.samples > 200 {
        return Err(ConfigError::new(
            "samples",
            scan.samples as f64,
            Allowed::Range {
                min: 3.0,
                max: 200.0,
            },
        )
        .into());
    }
    let speed = |w: f64| -> Option<f64> {
        let p = ConstrainedSeaParams::new(w, scan.terminal_time_secs, &scan.limits);
        plan_with_reversals(&p, scan.reversals)
            .ok()
            .map(|pl| pl.final_speed_rad_per_sec)
    };
    // Surface a configuration error (T, reversals) before scanning.
    let probe = ConstrainedSeaParams::new(
        scan.omega_min_rad_per_sec,
        scan.terminal_time_secs,
        &scan.limits,
    );
    probe.validate()?;
    check_reversals(scan.reversals)?;
    let (w0, w1) = (scan.omega_min_rad_per_sec, scan.omega_max_rad_per_sec);
    let dw = (w1 - w0) / (scan.samples - 1) as f64;
    let mut best: Option<(usize, f64)> = None;
    for i in 0..scan.samples {
        if let Some(v) = speed(w0 + dw * i as f64)
            && best.is_none_or(|b| v > b.1)
        {
            best = Some((i, v));
        }
    }
    let Some((i, v)) = best else {
        return Err(ConstrainedSeaError::NoFeasiblePlan);
    };
    let wi = w0 + dw * i as f64;
    let mut out = StiffnessOptimum {
        omega_rad_per_sec: wi,
        final_speed_rad_per_sec: v,
    };
    let lo = (wi - dw).max(w0);
    let hi = (wi + dw).min(w1);
    if let Some((w, s)) = golden(speed, lo, hi, 14)
        && s > out.final_speed_rad_per_sec
    {
        out = StiffnessOptimum {
            omega_rad_per_sec: w,
            final_speed_rad_per_sec: s,
        };
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
