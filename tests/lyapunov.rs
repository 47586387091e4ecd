//! The Lyapunov argument of D3.2.2 §2.3 for the stiffness-switching damping law, checked on a
//! simulated 2-DoF planar arm.
//!
//! With `θ = q̂ = 0`, no gravity and `K_min = diag(k_min)`, the candidate
//! `V(x) = ½ q̇ᵀ M(q) q̇ + ½ qᵀ K_min q` has (eq. (24)-(25), using `Ṁ − 2C` skew)
//!
//! `V̇ = −q̇ᵀ B q̇ − q̇ᵀ (K − K_min) q`,
//!
//! and the law of eq. (23) applied per joint (`k_i = k_max` iff `q_i q̇_i > 0`) makes every term
//! of the second sum non-negative, so `V̇ ≤ −q̇ᵀ B q̇ ≤ 0`. The argument assumes each switch
//! happens exactly when `q_i q̇_i` changes sign; with the law sampled once per 1 ms control
//! period a joint can stay stiff for up to a period after `q̇_i` crossed zero, where
//! `−(k_max − k_min) q_i q̇_i > 0` injects energy. Hence the checks:
//!
//! 1. with event-located switching ([`ArmPlant::step_located`]), from many random initial states,
//!    `V` never increases from one evaluation point to the next beyond the integration
//!    tolerance, and it decreases overall;
//! 2. as controls that the check can fail: sampled at the period boundaries only (plain
//!    [`ArmPlant::step`]) `V` does increase for some initial states, and under the inverted law
//!    (stiff while coming back) it increases for all of them;
//! 3. the switching law settles (last time `max_i |q_i| > 0.05` rad) faster on average than the
//!    constant `k_max` of the "stiff case";
//! 4. at states visited by the simulations, `Ṁ − 2C` is skew-symmetric and `V̇` equals eq. (25).
//!
//! # Sliding on `q̇_i = 0`
//! In the arm (unlike the 1-DoF joint) the surface `q̇_i = 0` can attract from both sides: the
//! inertial coupling with the other joint makes `q̈_i` push `q̇_i` back to zero both under
//! `k_max` (stiff side) and under `k_min` (soft side). Evaluating the law just past each located
//! crossing then switches back and forth at the bisection's resolution without advancing (a
//! Zeno chatter: hundreds of events per period, each ~1e-17 s long). The event-located runs
//! here follow Filippov's sliding solution instead (joint `i` held at `q̇_i = 0` by the
//! equivalent stiffness in `[k_min, k_max]`), which is the limit of sampling the law ever faster
//! (checked by `sliding_is_the_limit_of_ever_faster_sampling`); on the surface joint `i`'s term
//! of eq. (25) vanishes for any `k_i`, so `V̇ ≤ −q̇ᵀBq̇` there too. Every run slides, several
//! times.
//!
//! Setup: link 1 a qbmove cube, link 2 the §2.4.1 link, linear springs `k ∈ [0.3, 1]` N m/rad,
//! `b = 0.01` N m s/rad per joint, instantaneous stiffness actuation, 1 ms control period.

use std::sync::OnceLock;

use nalgebra::{Matrix2, Vector2};
use vsa::base::control::damping::DampingLaw;
use vsa::base::integrate::{Dynamics, Filippov, rk4_step_sliding};
use vsa::base::metrics::SettlingMeter;
use vsa::base::model::actuation::Actuation;
use vsa::base::model::arm::{ArmPlant, Link, PlanarArm};
use vsa::base::model::joint::JointTarget;
use vsa::base::model::links::{LinkInput, LinkState};
use vsa::base::model::spring::LinearSpring;

type Plant = ArmPlant<2, LinearSpring>;

const SPRING: LinearSpring = LinearSpring::PAPER_2_4_1;
const K_MIN: f64 = SPRING.k_min_nm_per_rad;
const K_MAX: f64 = SPRING.k_max_nm_per_rad;
const B: f64 = 0.01;
/// Control period (s).
const PERIOD: f64 = 1e-3;
/// Number of random initial states: 120 by default, to keep the test near 10 s in a debug
/// build; `VSA_LYAPUNOV_STATES=2000 cargo test --release …` runs more.
fn state_count() -> usize {
    std::env::var("VSA_LYAPUNOV_STATES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(120)
}
/// Initial states and length (s) of the sampled-law control run: every state tried so far
/// shows an increase within the first few periods, so a subset suffices.
const SAMPLED_STATES: usize = 50;
const SAMPLED_SECS: f64 = 1.0;
/// Length of the Lyapunov check (s); the switching runs go on until they are certified settled.
const LYAPUNOV_SECS: f64 = 3.0;
/// Settling band (rad), D3.2.2 §2.4.1.
const BAND: f64 = 0.05;
/// Longest run of the settling comparison (s).
const SETTLE_MAX_SECS: f64 = 12.0;
/// Most located events in one control period before the run is declared to chatter.
const MAX_EVENTS_PER_PERIOD: usize = 64;
/// Spacing of the states kept for check 4 (control periods).
const SAMPLE_EVERY: usize = 100;

/// Allowed increase of `V` between two evaluation points.
///
/// RK4 at `h = 1 ms` on this arm: the fastest natural frequency is at most
/// `√(k_max tr M⁻¹) ≤ 40 rad/s` (at `q₂ = 0`), so `ω h ≤ 0.04`. On the linearized oscillator RK4
/// changes the energy by `−(ω h)⁶/72 ≈ −6·10⁻¹¹` of it per step (a loss); the
/// configuration-dependent terms vary at the rate `|q̇| ≲ 5 rad/s`, with a local error of order
/// `(|q̇| h)⁵/120 ≈ 3·10⁻¹⁴`. `10⁻⁹ V₀` per step is more than ten times both, and the absolute
/// `10⁻¹²` J covers the rounding of `V` (≈ 10⁻¹⁷ J) and the tail of a run where `V` is tiny.
/// The energy the sampled law injects is of order `(k_max − k_min)|q_i q̈_i| h²/2`, ~10⁻⁶ J near
/// a turning point at these amplitudes: four orders above the tolerance.
fn tolerance(v0: f64) -> f64 {
    1e-9 * v0 + 1e-12
}

fn arm() -> PlanarArm<2, LinearSpring> {
    PlanarArm::paper_two_link(0.0).expect("valid arm")
}

fn plant(x0: LinkState<2>) -> Plant {
    let mut p = ArmPlant::at_rest(
        arm(),
        Actuation::INSTANT,
        Actuation::INSTANT,
        [0.0; 2],
        [K_MIN; 2],
    );
    p.x = x0;
    p
}

/// `V(x) = ½ q̇ᵀ M(q) q̇ + ½ qᵀ K_min q` (θ = 0, U_g = 0).
fn lyapunov(arm: &PlanarArm<2, LinearSpring>, x: &LinkState<2>) -> f64 {
    arm.kinetic_energy(x) + 0.5 * K_MIN * x.q.norm_squared()
}

/// `max_i |q_i − θ_i|` with `θ = 0`.
fn max_error(x: &LinkState<2>) -> f64 {
    x.q.amax()
}

/// A stiffness policy: per joint, whether `k_max` is applied.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Law {
    /// Eq. (23) per joint.
    Switching,
    /// Eq. (23) the wrong way round: stiff while coming back.
    Inverted,
    /// Constant `k_max`: the stiff case.
    Stiff,
}

impl Law {
    fn decisions(self, x: &LinkState<2>) -> [bool; 2] {
        let mut d = [false; 2];
        for (i, s) in d.iter_mut().enumerate() {
            // θ_i = 0: the deflection is q_i − 0.
            *s = match self {
                Law::Switching => DampingLaw::is_stiff(x.q[i] - 0.0, x.qd[i]),
                Law::Inverted => DampingLaw::is_stiff(x.q[i] - 0.0, -x.qd[i]),
                Law::Stiff => true,
            };
        }
        d
    }
}

fn targets(decisions: [bool; 2]) -> [JointTarget; 2] {
    decisions.map(|stiff| JointTarget {
        equilibrium_rad: 0.0,
        stiffness_input: if stiff { K_MAX } else { K_MIN },
    })
}

/// The stiffness of eq. (25) for the decisions (the linear spring's input is the stiffness).
fn stiffness(decisions: [bool; 2]) -> [f64; 2] {
    decisions.map(|stiff| if stiff { K_MAX } else { K_MIN })
}

/// `q̈_i` as a function of joint `i`'s stiffness, the other joint's stiffness held: it is affine
/// in `k_i`, so two evaluations give it exactly.
fn qdd_at(
    arm: &PlanarArm<2, LinearSpring>,
    x: &LinkState<2>,
    i: usize,
    k_i: f64,
    k_other: f64,
) -> f64 {
    let mut k = [k_other; 2];
    k[i] = k_i;
    let u = LinkInput {
        equilibrium_rad: [0.0; 2],
        stiffness_input: k,
        external_torque_nm: [0.0; 2],
    };
    arm.derivative(0.0, x, &u).qd[i]
}

/// Whether the surface `q̇_i = 0` attracts from both sides under eq. (23): on the stiff side
/// (`q_i q̇_i > 0`) `k_max` drives `q̇_i` back to 0 and on the soft side `k_min` does too, i.e.
/// `q_i q̈_i(k_min) > 0 > q_i q̈_i(k_max)`. With one joint this cannot happen
/// (`q̈ = −k q / I`); in the arm the inertial coupling with the other joint can produce it.
fn attracts(arm: &PlanarArm<2, LinearSpring>, x: &LinkState<2>, i: usize, k_other: f64) -> bool {
    let s = x.q[i];
    s * qdd_at(arm, x, i, K_MIN, k_other) > 0.0 && s * qdd_at(arm, x, i, K_MAX, k_other) < 0.0
}

/// The arm sliding on `q̇_i = 0`: the core's Filippov combination
/// ([`vsa::base::integrate::Filippov`]) of joint `i` at `k_min` and at `k_max`, the other joint
/// at `k_other`. The arm with linear springs is affine in `k_i`, so the combination is the arm
/// under the equivalent stiffness that keeps `q̈_i = 0`.
fn sliding_inputs(i: usize, k_other: f64) -> (LinkInput<2>, LinkInput<2>) {
    let at = |k_i: f64| {
        let mut k = [k_other; 2];
        k[i] = k_i;
        LinkInput {
            equilibrium_rad: [0.0; 2],
            stiffness_input: k,
            external_torque_nm: [0.0; 2],
        }
    };
    (at(K_MIN), at(K_MAX))
}

/// What a located run did, over all its periods.
#[derive(Clone, Copy, Debug, Default)]
struct LocatedStats {
    /// Mode changes located (law switches, sliding entries and exits).
    events: usize,
    /// The most in one period.
    max_events_in_a_period: usize,
    /// Times a joint started sliding on `q̇_i = 0`.
    slides: usize,
    /// Total time spent sliding (s).
    sliding_secs: f64,
    /// Time and state at the start of the period in which the first slide began.
    first_slide_period: Option<(f64, LinkState<2>)>,
}

/// Event-located integration of one run: which joint, if any, is sliding.
#[derive(Clone, Copy, Debug, Default)]
struct Located {
    sliding: Option<usize>,
    stats: LocatedStats,
}

impl Located {
    /// One control period with event-located switching: step until the law's decisions change,
    /// re-evaluate the law on the state just past the change, go on with the rest of the
    /// period. `after` sees the plant after every sub-step (so at every event point and at the
    /// period's end).
    ///
    /// Where a switching surface `q̇_i = 0` attracts from both sides (see [`attracts`]),
    /// re-evaluating the law just past each crossing would switch back and forth at the
    /// bisection's resolution without advancing (a Zeno chatter); there the run follows
    /// Filippov's sliding solution instead ([`sliding_inputs`]) until the equivalent stiffness leaves
    /// `[k_min, k_max]` or the other joint's decision changes. On the surface `q̇_i = 0` the
    /// term of joint `i` in eq. (25) vanishes whatever `k_i`, so the Lyapunov argument holds
    /// there too.
    fn period(&mut self, plant: &mut Plant, law: Law, mut after: impl FnMut(&Plant)) {
        let arm = plant.links;
        let start = (plant.t_secs, plant.x);
        let mut remaining = PERIOD;
        let mut events = 0;
        loop {
            let before = law.decisions(&plant.x);
            let (taken, event) = match self.sliding {
                None => {
                    let mode = |x: &LinkState<2>| law.decisions(x);
                    plant.step_located(remaining, &targets(before), [0.0; 2], mode)
                }
                Some(i) => {
                    let j = 1 - i;
                    let (lo, hi) = sliding_inputs(i, stiffness(before)[j]);
                    let sys =
                        Filippov::new(&arm, lo, hi, |_x: &LinkState<2>, f: &LinkState<2>| f.qd[i]);
                    let mode = |x: &LinkState<2>| law.decisions(x)[j];
                    let r = rk4_step_sliding(&sys, plant.t_secs, &plant.x, remaining, mode);
                    plant.x = r.state;
                    plant.t_secs += r.taken_secs;
                    self.stats.sliding_secs += r.taken_secs;
                    (r.taken_secs, r.event)
                }
            };
            assert!(
                taken > 0.0 && taken <= remaining,
                "took {taken} of {remaining}"
            );
            remaining -= taken;
            after(plant);
            if event {
                events += 1;
                assert!(
                    events <= MAX_EVENTS_PER_PERIOD,
                    "more than {MAX_EVENTS_PER_PERIOD} events in one period at t = {} (x = {:?}, \
                     sliding {:?})",
                    plant.t_secs,
                    plant.x,
                    self.sliding
                );
                let now = law.decisions(&plant.x);
                let x = plant.x;
                match self.sliding {
                    // Off the surface; if it still attracts, only the other joint switched.
                    Some(i) if !attracts(&arm, &x, i, stiffness(now)[1 - i]) => {
                        self.sliding = None;
                    }
                    Some(_) => {}
                    None if law == Law::Switching => {
                        // A joint whose decision flipped at a velocity zero crossing (q̇_i ≈ 0,
                        // q_i ≠ 0) onto a surface that attracts from both sides starts sliding.
                        // Both surfaces cannot hold at once (with q̇ = 0, q̈ = −M⁻¹ diag(q) k ≠ 0
                        // for any k > 0); if both look attracting, the first is taken and the
                        // other is re-examined at the next event.
                        self.sliding = (0..2).find(|&i| {
                            now[i] != before[i]
                                && x.qd[i].abs() <= 1e-9
                                && x.q[i].abs() > 1e-9
                                && attracts(&arm, &x, i, stiffness(now)[1 - i])
                        });
                        if self.sliding.is_some() {
                            self.stats.slides += 1;
                            self.stats.first_slide_period.get_or_insert(start);
                        }
                    }
                    None => {}
                }
            }
            if !event || remaining <= 0.0 {
                break;
            }
        }
        self.stats.events += events;
        self.stats.max_events_in_a_period = self.stats.max_events_in_a_period.max(events);
    }
}

/// One control period with the law sampled at its start only.
fn period_sampled(plant: &mut Plant, law: Law) {
    let t = targets(law.decisions(&plant.x));
    plant.step(PERIOD, &t, [0.0; 2]);
}

/// splitmix64: a tiny deterministic generator for the initial states.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[-a, a)`.
    fn symmetric(&mut self, a: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
        a * (2.0 * u - 1.0)
    }
}

/// `q_i ~ U(±1 rad)`, `q̇_i ~ U(±5 rad/s)`, fixed seed.
fn initial_states() -> Vec<LinkState<2>> {
    let mut rng = SplitMix64(0x5EED_D322_2024_0001);
    (0..state_count())
        .map(|_| {
            let q = Vector2::new(rng.symmetric(1.0), rng.symmetric(1.0));
            let qd = Vector2::new(rng.symmetric(5.0), rng.symmetric(5.0));
            LinkState { q, qd }
        })
        .collect()
}

/// Control periods in `secs`.
fn periods(secs: f64) -> usize {
    (secs / PERIOD + 0.5) as usize
}

/// Largest increase of `V` between consecutive evaluation points of a run.
#[derive(Clone, Copy, Debug, Default)]
struct Increase {
    /// Largest `V_{n+1} − V_n` (J); negative if `V` decreased everywhere.
    worst_j: f64,
    /// The same over `V₀`.
    worst_rel: f64,
    /// When it happened (s).
    at_secs: f64,
    /// How many steps exceeded the tolerance.
    violations: usize,
}

impl Increase {
    fn new() -> Self {
        Self {
            worst_j: f64::NEG_INFINITY,
            worst_rel: f64::NEG_INFINITY,
            at_secs: 0.0,
            violations: 0,
        }
    }
    fn record(&mut self, v0: f64, v_prev: f64, v: f64, t: f64) {
        let d = v - v_prev;
        if d > self.worst_j {
            self.worst_j = d;
            self.worst_rel = d / v0;
            self.at_secs = t;
        }
        if d > tolerance(v0) {
            self.violations += 1;
        }
    }
}

/// One event-located run of the switching law.
struct SwitchingRun {
    x0: LinkState<2>,
    v0: f64,
    /// `V` at `LYAPUNOV_SECS`.
    v_end: f64,
    /// Over the whole run (at least `LYAPUNOV_SECS`).
    increase: Increase,
    stats: LocatedStats,
    /// Certified settling time (s): the last time `max_i |q_i| > BAND`, with the run stopped once
    /// `V` guarantees it cannot leave the band again; `None` if not certified by
    /// `SETTLE_MAX_SECS`.
    settling_secs: Option<f64>,
    /// States visited, every `SAMPLE_EVERY` periods, for check 4.
    samples: Vec<LinkState<2>>,
}

/// `|q_i| ≤ √(2V/k_min)` for every `i` (since `T ≥ 0`), and `V` never increases: once the bound
/// is inside the band the response can no longer leave it (a small margin covers the tolerance).
fn certified_by_v(v: f64) -> bool {
    libm::sqrt(2.0 * v / K_MIN) <= 0.99 * BAND
}

fn run_switching(x0: LinkState<2>) -> SwitchingRun {
    let mut p = plant(x0);
    let arm = p.links;
    let v0 = lyapunov(&arm, &p.x);
    let mut increase = Increase::new();
    let mut v_prev = v0;
    let mut meter = SettlingMeter::new(BAND, 0.0);
    meter.update(0.0, max_error(&p.x));
    let mut v_end = f64::NAN;
    let mut located = Located::default();
    let mut samples = Vec::new();
    let mut settling_secs = None;
    for k in 0..periods(SETTLE_MAX_SECS) {
        located.period(&mut p, Law::Switching, |p| {
            let v = lyapunov(&arm, &p.x);
            increase.record(v0, v_prev, v, p.t_secs);
            v_prev = v;
            meter.update(p.t_secs, max_error(&p.x));
        });
        if k % SAMPLE_EVERY == 0 {
            samples.push(p.x);
        }
        if k + 1 == periods(LYAPUNOV_SECS) {
            v_end = v_prev;
        }
        if k + 1 >= periods(LYAPUNOV_SECS) && certified_by_v(v_prev) {
            settling_secs = meter.settling_time_secs();
            break;
        }
    }
    SwitchingRun {
        x0,
        v0,
        v_end,
        increase,
        stats: located.stats,
        settling_secs,
        samples,
    }
}

/// The switching runs, shared by the tests that need them (computed once).
fn switching_runs() -> &'static [SwitchingRun] {
    static RUNS: OnceLock<Vec<SwitchingRun>> = OnceLock::new();
    RUNS.get_or_init(|| {
        // Split over the available cores: the other tests wait for these runs.
        let states = initial_states();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let chunk = states.len().div_ceil(threads).max(1);
        std::thread::scope(|s| {
            let handles: Vec<_> = states
                .chunks(chunk)
                .map(|c| s.spawn(move || c.iter().map(|x| run_switching(*x)).collect::<Vec<_>>()))
                .collect();
            handles
                .into_iter()
                .flat_map(|h| h.join().expect("switching runs"))
                .collect()
        })
    })
}

#[test]
fn v_never_increases_with_event_located_switching() {
    let runs = switching_runs();
    let worst = runs
        .iter()
        .max_by(|a, b| a.increase.worst_rel.total_cmp(&b.increase.worst_rel))
        .expect("runs");
    let events: usize = runs.iter().map(|r| r.stats.events).sum();
    let max_events = runs
        .iter()
        .map(|r| r.stats.max_events_in_a_period)
        .max()
        .unwrap_or(0);
    let slides: usize = runs.iter().map(|r| r.stats.slides).sum();
    let sliding_runs = runs.iter().filter(|r| r.stats.slides > 0).count();
    let sliding_secs: f64 = runs.iter().map(|r| r.stats.sliding_secs).sum();
    let decay = runs.iter().map(|r| r.v_end / r.v0).fold(0.0_f64, f64::max);
    eprintln!(
        "event location: {} runs, {events} events (at most {max_events} in a period), \
         {slides} sliding episodes in {sliding_runs} runs ({sliding_secs:.3} s in all); worst \
         V increase {:.3e} J = {:.3e} V0 at t = {:.4} s (x0 = {:?}); largest \
         V({LYAPUNOV_SECS} s)/V0 = {decay:.3e}",
        runs.len(),
        worst.increase.worst_j,
        worst.increase.worst_rel,
        worst.increase.at_secs,
        worst.x0,
    );
    for r in runs {
        assert!(
            r.increase.violations == 0,
            "V increased beyond the tolerance {:.1e} V0 + 1e-12 J in {} steps from x0 = {:?}: \
             worst {:.3e} J = {:.3e} V0 at t = {:.4} s",
            1e-9,
            r.increase.violations,
            r.x0,
            r.increase.worst_j,
            r.increase.worst_rel,
            r.increase.at_secs
        );
        assert!(
            r.v_end < 0.1 * r.v0,
            "V did not decay: V({LYAPUNOV_SECS} s) = {:.3e}, V0 = {:.3e} (x0 = {:?})",
            r.v_end,
            r.v0,
            r.x0
        );
    }
    // The law switched often enough for the check to mean something.
    assert!(events > 10 * runs.len(), "only {events} events");
}

#[test]
fn sliding_is_the_limit_of_ever_faster_sampling() {
    // The Filippov sliding solution used on attracting surfaces q̇_i = 0 is what the law gives
    // when sampled ever faster: from the start of the period in which the first run first
    // slides, compare the located run (through entry, sliding and exit) with the
    // law sampled every h = 10 µs and 1 µs. The sampled runs chatter on the surface; their
    // distance to the located run shrinks in proportion to h.
    let run = &switching_runs()[0];
    let (t0, x0) = run.stats.first_slide_period.expect("the first run slides");
    let mut located = Located::default();
    let mut p = plant(x0);
    // Until 5 ms after the slide ended.
    let mut window = 0;
    let mut after_exit = 0;
    while after_exit < 5 {
        located.period(&mut p, Law::Switching, |_| {});
        window += 1;
        if located.stats.slides > 0 && located.sliding.is_none() {
            after_exit += 1;
        }
        assert!(window < 500, "slide did not end within 0.5 s");
    }
    assert_eq!(located.stats.slides, 1, "{:?}", located.stats);
    let window_secs = window as f64 * PERIOD;
    let reference = p.x;
    let mut errors = Vec::new();
    for h in [1e-5, 1e-6] {
        let mut p = plant(x0);
        let mut switches = [0; 2];
        let mut last = Law::Switching.decisions(&p.x);
        for _ in 0..(window_secs / h + 0.5) as usize {
            let d = Law::Switching.decisions(&p.x);
            for i in 0..2 {
                switches[i] += usize::from(d[i] != last[i]);
            }
            last = d;
            p.step(h, &targets(d), [0.0; 2]);
        }
        let err = (p.x.q - reference.q)
            .amax()
            .max((p.x.qd - reference.qd).amax());
        eprintln!(
            "sliding from t = {t0:.3} s ({:.4} s of it): sampled every {h:.0e} s the law switched \
             {switches:?} times in {window_secs:.3} s, distance to the located run {err:.3e}",
            located.stats.sliding_secs
        );
        // Chattering: far more switches than the two per joint of a crossing.
        assert!(switches.iter().any(|&n| n > 20), "{switches:?}");
        errors.push(err);
    }
    assert!(errors[1] < 0.3 * errors[0], "no convergence: {errors:?}");
    assert!(errors[1] < 2e-4, "{errors:?}");
}

#[test]
fn plain_reevaluation_chatters_on_a_sliding_surface() {
    // Why the sliding solution is needed: from the same period as the previous test, the loop
    // "step_located, re-evaluate the law just past the event, go on" without it. On the
    // attracting surface every event flips the stiff joint's decision back, a few femtoseconds
    // later: 200 events advance time by almost nothing.
    let run = &switching_runs()[0];
    let (_, x0) = run.stats.first_slide_period.expect("the first run slides");
    let mut p = plant(x0);
    let law = Law::Switching;
    let mode = |x: &LinkState<2>| law.decisions(x);
    let mut remaining = PERIOD;
    let mut events = 0;
    let mut advanced_in_last_100 = 0.0;
    while events < 200 && remaining > 0.0 {
        let (taken, event) = p.step_located(remaining, &targets(mode(&p.x)), [0.0; 2], mode);
        remaining -= taken;
        if !event {
            // The period ended without a chatter: go on with the next one.
            remaining = PERIOD;
            continue;
        }
        events += 1;
        if events > 100 {
            advanced_in_last_100 += taken;
        }
    }
    eprintln!(
        "plain re-evaluation: {events} events by {:.4} s into the period, the last 100 advancing time by \
         {advanced_in_last_100:.3e} s in all, q̇ = {:?}",
        p.t_secs, p.x.qd
    );
    assert_eq!(events, 200);
    assert!(advanced_in_last_100 < 1e-12, "{advanced_in_last_100:e} s");
}

#[test]
fn v_increases_when_the_law_is_only_sampled_at_the_period() {
    // The same law, evaluated once per period at its start and held (plain `ArmPlant::step`);
    // `V` evaluated at the period boundaries.
    let mut worst = Increase::new();
    let mut worst_x0 = None;
    let mut failing = 0;
    let mut steps_up = 0;
    let mut per_run = Vec::new();
    let states: Vec<_> = initial_states().into_iter().take(SAMPLED_STATES).collect();
    for x0 in &states {
        let mut p = plant(*x0);
        let arm = p.links;
        let v0 = lyapunov(&arm, &p.x);
        let mut inc = Increase::new();
        let mut v_prev = v0;
        for _ in 0..periods(SAMPLED_SECS) {
            period_sampled(&mut p, Law::Switching);
            let v = lyapunov(&arm, &p.x);
            inc.record(v0, v_prev, v, p.t_secs);
            v_prev = v;
        }
        failing += usize::from(inc.violations > 0);
        steps_up += inc.violations;
        per_run.push(inc.worst_rel);
        if inc.worst_rel > worst.worst_rel {
            worst = inc;
            worst_x0 = Some(*x0);
        }
    }
    per_run.sort_by(f64::total_cmp);
    eprintln!(
        "sampled law ({SAMPLED_SECS} s): V increased beyond the tolerance from {failing}/{} \
         initial states ({steps_up} of {} periods); worst increase {:.3e} J = {:.3e} V0 at \
         t = {:.4} s (x0 = {:?}); median over the runs of the worst increase {:.3e} V0",
        states.len(),
        states.len() * periods(SAMPLED_SECS),
        worst.worst_j,
        worst.worst_rel,
        worst.at_secs,
        worst_x0,
        per_run[per_run.len() / 2],
    );
    assert!(
        failing > 0,
        "the sampled law never increased V: the check could not fail"
    );
    // Far beyond the tolerance, not a rounding artefact.
    assert!(
        worst.worst_rel > 1e3 * 1e-9,
        "worst increase only {:.3e} V0",
        worst.worst_rel
    );
}

#[test]
fn v_increases_under_the_inverted_law() {
    // Stiff while coming back: −(k_max − k_min) q_i q̇_i > 0 wherever a joint is stiff. Event
    // located, so only the law differs from the first test.
    let states = initial_states();
    let mut least = f64::INFINITY;
    for x0 in states.iter().take(20) {
        let mut p = plant(*x0);
        let arm = p.links;
        let v0 = lyapunov(&arm, &p.x);
        let mut inc = Increase::new();
        let mut v_prev = v0;
        let mut located = Located::default();
        for _ in 0..periods(1.0) {
            located.period(&mut p, Law::Inverted, |p| {
                let v = lyapunov(&arm, &p.x);
                inc.record(v0, v_prev, v, p.t_secs);
                v_prev = v;
            });
        }
        assert!(
            inc.violations > 0,
            "the inverted law never increased V from x0 = {x0:?}: worst {:.3e} V0",
            inc.worst_rel
        );
        least = least.min(inc.worst_rel);
    }
    eprintln!("inverted law: every run increased V, the smallest worst increase {least:.3e} V0");
}

/// Integration step of the constant-`k_max` runs (s). No law is sampled there, so the step is
/// only a matter of accuracy: `ω h ≤ 0.12`, and the mean settling time over the initial states
/// differs from 1 ms steps by less than 1e-4 s (checked when this test was written), at a
/// quarter of the cost.
const STIFF_STEP_SECS: f64 = 4e-3;

/// Settling time of the stiff case from `x0` (s), and whether it is certified.
///
/// The energy `E = T + ½ k_max |q|²` only decreases (`Ė = −q̇ᵀBq̇`) and `|q_i| ≤ √(2E/k_max)`,
/// which certifies settling as `V` does for the switching law. A run not certified by
/// `SETTLE_MAX_SECS` returns a lower bound of its settling time (the last exit seen, or
/// `SETTLE_MAX_SECS` if still outside), which can only favour the stiff case.
fn stiff_settling(x0: LinkState<2>, step_secs: f64) -> (f64, bool) {
    let mut p = plant(x0);
    let mut meter = SettlingMeter::new(BAND, 0.0);
    meter.update(0.0, max_error(&p.x));
    for _ in 0..(SETTLE_MAX_SECS / step_secs + 0.5) as usize {
        p.step(step_secs, &targets(Law::Stiff.decisions(&p.x)), [0.0; 2]);
        meter.update(p.t_secs, max_error(&p.x));
        let e = p.links.kinetic_energy(&p.x) + 0.5 * K_MAX * p.x.q.norm_squared();
        if libm::sqrt(2.0 * e / K_MAX) <= 0.99 * BAND
            && let Some(t) = meter.settling_time_secs()
        {
            return (t, true);
        }
    }
    (meter.settling_time_secs().unwrap_or(SETTLE_MAX_SECS), false)
}

#[test]
fn switching_settles_faster_than_constant_k_max() {
    let runs = switching_runs();
    let switching: Vec<f64> = runs
        .iter()
        .map(|r| {
            r.settling_secs.unwrap_or_else(|| {
                panic!(
                    "switching run from {:?} not certified settled by {SETTLE_MAX_SECS} s",
                    r.x0
                )
            })
        })
        .collect();
    let mut stiff = Vec::with_capacity(runs.len());
    let mut censored = 0;
    for r in runs {
        let (t, certified) = stiff_settling(r.x0, STIFF_STEP_SECS);
        censored += usize::from(!certified);
        stiff.push(t);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let wins = switching.iter().zip(&stiff).filter(|(s, k)| s < k).count();
    eprintln!(
        "settling (band {BAND} rad, {} initial states): mean switching {:.3} s, mean constant \
         k_max {:.3} s ({censored} stiff runs not certified by {SETTLE_MAX_SECS} s, counted as a \
         lower bound); switching faster in {wins}/{} runs; max switching {:.3} s, max stiff {:.3} s",
        runs.len(),
        mean(&switching),
        mean(&stiff),
        runs.len(),
        switching.iter().copied().fold(0.0, f64::max),
        stiff.iter().copied().fold(0.0, f64::max),
    );
    assert!(
        mean(&switching) < mean(&stiff),
        "switching {:.3} s vs stiff {:.3} s",
        mean(&switching),
        mean(&stiff)
    );
}

#[test]
fn mdot_minus_2c_is_skew_and_vdot_is_eq_25_along_the_trajectories() {
    let arm = arm();
    let mut worst_skew: f64 = 0.0;
    let mut worst_vdot: f64 = 0.0;
    let mut n = 0;
    for r in switching_runs() {
        for x in &r.samples {
            // Ṁ along q̇ by central differences, against C(q, q̇).
            // A step of 1e-5 rad along the unit direction of q̇ keeps both the truncation
            // (~1e-10) and the rounding (~1e-13 |q̇|) error far below the tolerance; errors are
            // measured against the size of the Coriolis coefficient m₂ l₁ c₂ |q̇|, which does not
            // vanish with sin q₂ as Ṁ and C do.
            let speed = x.qd.amax();
            if speed == 0.0 {
                continue;
            }
            let dir = x.qd / speed;
            let delta = 1e-5;
            let mdot: Matrix2<f64> = (arm.mass_matrix(&(x.q + dir * delta))
                - arm.mass_matrix(&(x.q - dir * delta)))
                * (speed / (2.0 * delta));
            let c = arm.coriolis_matrix(&x.q, &x.qd);
            let nm = mdot - 2.0 * c;
            let (l1, l2) = (Link::QBMOVE_CUBE, Link::PAPER_2_4_1);
            let scale = l2.mass_kg * l1.length_m * l2.com_m * speed;
            let skew = (nm + nm.transpose()).amax() / scale;
            assert!(
                skew < 1e-7,
                "Ṁ − 2C not skew at {x:?}: |N + Nᵀ| = {skew:.3e} of {scale:.3e}\n{nm}"
            );
            worst_skew = worst_skew.max(skew);

            // V̇ along the vector field under the law's stiffness, by central differences of V,
            // against eq. (25): −q̇ᵀBq̇ − q̇ᵀ(K − K_min)(q − θ).
            let d = Law::Switching.decisions(x);
            let k = stiffness(d);
            let u = LinkInput {
                equilibrium_rad: [0.0; 2],
                stiffness_input: k,
                external_torque_nm: [0.0; 2],
            };
            let f = arm.derivative(0.0, x, &u);
            let h = 1e-7;
            let shift = |s: f64| LinkState {
                q: x.q + f.q * s,
                qd: x.qd + f.qd * s,
            };
            let vdot_fd = (lyapunov(&arm, &shift(h)) - lyapunov(&arm, &shift(-h))) / (2.0 * h);
            let mut vdot_25 = -B * x.qd.norm_squared();
            let mut scale = B * x.qd.norm_squared();
            for (i, &k_i) in k.iter().enumerate() {
                vdot_25 -= x.qd[i] * (k_i - K_MIN) * x.q[i];
                scale +=
                    ((k_i - K_MIN) * x.q[i] * x.qd[i]).abs() + K_MIN * (x.q[i] * x.qd[i]).abs();
            }
            // Truncation of the central difference ~h²·V⃛ ≪ 1e-6 of the scale; its rounding
            // ~2ε·V/h does not shrink with the scale (at turning points), hence the floor.
            let v = lyapunov(&arm, x);
            let tol = 1e-6 * scale + 100.0 * f64::EPSILON * v / h;
            let err = (vdot_fd - vdot_25).abs() / tol;
            assert!(
                err <= 1.0,
                "V̇ = {vdot_fd:.6e} by differences, eq. (25) gives {vdot_25:.6e} at {x:?}"
            );
            assert!(vdot_25 <= 0.0, "eq. (25) positive under the law at {x:?}");
            worst_vdot = worst_vdot.max(err);
            n += 1;
        }
    }
    eprintln!(
        "{n} visited states: worst |Ṁ − 2C + (Ṁ − 2C)ᵀ| = {worst_skew:.2e} of the scale, worst \
         |V̇ − eq. (25)| = {worst_vdot:.2e} of its tolerance"
    );
    assert!(n >= 1000, "only {n} states sampled");
}
