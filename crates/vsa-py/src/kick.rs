//! Bindings of the kick and hammer laws (`vsa_core::control::kick`; Garabini, Passaglia, Belo,
//! Salaris, Bicchi, "Optimality Principles in Stiffness Control: The VSA Kick", ICRA 2012, the
//! *VSA Kick paper*): every model `vsa kick` plans, each returning a dict of numpy float64 arrays
//! (switching times, the final link speed, the plan on a time grid and its link state).
//!
//! The problem (VSA Kick paper §II, eqs. (1)-(3)): `m q̈ = k(θ − q)` from rest at 0; maximize
//! `q̇(T)` subject to `q(T) = 0` at a fixed `T`.

use std::f64::consts::PI;

use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vsa_core::control::ilqr::{IlqrError, IlqrWorkspace};
use vsa_core::control::kick::KickError;
use vsa_core::control::kick::check::{self, Policy, Relaxation};
use vsa_core::control::kick::constrained::{
    self, ConstrainedSeaError, ConstrainedSeaParams, ConstrainedSeaPlan, MotorLimits, StiffnessScan,
};
use vsa_core::control::kick::hammer::HammerSetup;
use vsa_core::control::kick::ilqr::{KickIlqrError, KickIlqrOptions, KickStart, plan_ilqr};
use vsa_core::control::kick::optimal;
use vsa_core::control::kick::sea::{self, SeaKickParams, SeaKickPlan, SeaModel};
use vsa_core::control::kick::vsa::{self as vsa_kick_core, VsaKickParams, VsaKickStructure};

use crate::errors::{self, Kind};

/// The most grid samples a plan is returned on.
const MAX_SAMPLES: usize = 10_000_000;
/// The most iLQR periods.
const MAX_STEPS: usize = 1_000_000;

fn kick_error(e: KickError) -> PyErr {
    match e {
        KickError::Config(c) => errors::from_config(c),
        // The input has no plan: a bad argument (the CLI's usage error), naming `T`.
        KickError::NoSwitchingTime { .. } => {
            errors::config("terminal_time_secs", format!("terminal_time_secs: {e}"))
        }
        KickError::NoInteriorOptimum { .. } => {
            errors::error(Kind::Unsupported, Some("model"), e.to_string())
        }
        KickError::Root(_) | KickError::NoSoftPhase { .. } | KickError::NoFeasiblePolicy { .. } => {
            errors::error(Kind::Convergence, None, e.to_string())
        }
    }
}

fn constrained_error(e: ConstrainedSeaError) -> PyErr {
    match e {
        ConstrainedSeaError::Config(c) => errors::from_config(c),
        ConstrainedSeaError::NoFeasiblePlan => errors::error(
            Kind::Convergence,
            None,
            format!("constrained SEA kick: {e}"),
        ),
    }
}

fn ilqr_error(e: KickIlqrError) -> PyErr {
    match e {
        KickIlqrError::Config(c) => errors::from_config(c),
        KickIlqrError::Kick(k) => kick_error(k),
        KickIlqrError::Ilqr(IlqrError::Config(c)) => errors::from_config(c),
        KickIlqrError::Ilqr(i) => errors::error(Kind::Other, None, format!("iLQR: {i}")),
    }
}

fn parse_model(model: &str) -> PyResult<SeaModel> {
    match model.to_ascii_lowercase().as_str() {
        "p" | "position" => Ok(SeaModel::Position),
        "s" | "speed" => Ok(SeaModel::Speed),
        "a" | "acceleration" | "accel" => Ok(SeaModel::Acceleration),
        _ => Err(errors::config(
            "model",
            format!(
                "model = {model:?}: expected \"position\" (\"P\"), \"speed\" (\"S\") or \
                 \"acceleration\" (\"A\")"
            ),
        )),
    }
}

fn model_name(m: SeaModel) -> &'static str {
    match m {
        SeaModel::Position => "position",
        SeaModel::Speed => "speed",
        SeaModel::Acceleration => "acceleration",
    }
}

fn default_u_max(m: SeaModel) -> f64 {
    match m {
        SeaModel::Position => PI,
        SeaModel::Speed => sea::DEFAULT_SPEED_U_MAX_RAD_PER_SEC,
        SeaModel::Acceleration => sea::DEFAULT_ACCEL_U_MAX_RAD_PER_SEC2,
    }
}

fn check_samples(samples: usize) -> PyResult<()> {
    if (2..=MAX_SAMPLES).contains(&samples) {
        Ok(())
    } else {
        Err(errors::config(
            "samples",
            format!("samples = {samples}: expected 2 ≤ samples ≤ {MAX_SAMPLES}"),
        ))
    }
}

/// `samples` instants from 0 to `t_end` inclusive.
fn grid(t_end: f64, samples: usize) -> Vec<f64> {
    let n = (samples - 1) as f64;
    (0..samples).map(|i| t_end * i as f64 / n).collect()
}

/// Sets `key` to a float64 array.
fn put(d: &Bound<'_, PyDict>, key: &str, v: Vec<f64>) -> PyResult<()> {
    d.set_item(key, v.into_pyarray(d.py()))
}

fn sea_dict<'py>(
    py: Python<'py>,
    p: &SeaKickPlan,
    stiffness: f64,
    inertia: f64,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let t = grid(p.final_time_secs, samples);
    let d = PyDict::new(py);
    d.set_item("model", model_name(p.model))?;
    put(&d, "switch_times_secs", vec![p.t1_secs])?;
    d.set_item("final_speed_rad_per_sec", p.final_speed_rad_per_sec)?;
    d.set_item("final_position_rad", p.link_state(p.final_time_secs).0)?;
    d.set_item("terminal_time_secs", p.final_time_secs)?;
    d.set_item("omega_rad_per_sec", p.omega_rad_per_sec)?;
    d.set_item("stiffness_nm_per_rad", stiffness)?;
    d.set_item("inertia_kg_m2", inertia)?;
    d.set_item("u_before", p.u_before)?;
    d.set_item("u_after", p.u_after)?;
    d.set_item("root_iterations", p.root_iterations)?;
    put(&d, "input", t.iter().map(|&s| p.sample(s)).collect())?;
    put(&d, "motor_rad", t.iter().map(|&s| p.motor_rad(s)).collect())?;
    if p.model.order() >= 1 {
        let u = p.u_after;
        let speed = t
            .iter()
            .map(|&s| match p.model.order() {
                1 => p.sample(s),
                _ => u * (2.0 * (s - p.t1_secs).max(0.0) - s),
            })
            .collect();
        put(&d, "motor_rad_per_sec", speed)?;
    }
    let (q, v): (Vec<f64>, Vec<f64>) = t.iter().map(|&s| p.link_state(s)).unzip();
    put(&d, "position_rad", q)?;
    put(&d, "velocity_rad_per_sec", v)?;
    put(&d, "time_secs", t)?;
    Ok(d)
}

/// The SEA kick with one switching (VSA Kick paper §III-A, Table I, Proposition 1, eqs. (8)-(9)).
///
/// The bounded input ``|u| ≤ u_max`` is the motor position (model P), its speed (S) or its
/// acceleration (A); ``u = −u_max`` until the switching time ``t₁`` of eq. (9), then
/// ``+u_max``. The link state is the closed form of the plan (superposed step responses).
///
/// Parameters
/// ----------
/// model : {"position", "speed", "acceleration"} (or "P", "S", "A")
///     Which motor quantity is the input.
/// terminal_time_secs : float, default 2.0
///     The fixed terminal time ``T`` (s).
/// stiffness_nm_per_rad : float, default 6.25
///     The constant spring stiffness ``k`` (N m/rad): ``ω = √(k/m) = 2.5`` rad/s by default.
/// inertia_kg_m2 : float, default 1.0
///     The link inertia ``m`` (kg m²).
/// u_max : float, optional
///     The input bound in the model's unit (rad, rad/s, rad/s²); default π (P), 3 (S), 30 (A).
/// samples : int, default 1001
///     Points of the returned time grid over ``[0, T]``.
///
/// Returns
/// -------
/// dict
///     ``switch_times_secs`` (shape (1,): ``t₁``), ``final_speed_rad_per_sec`` and
///     ``final_position_rad`` (floats), ``omega_rad_per_sec``, ``u_before``, ``u_after``, and
///     on the grid (each shape (samples,)): ``time_secs``, ``input`` (``u(t)``), ``motor_rad``
///     (``θ(t)`` from rest), ``motor_rad_per_sec`` (models S and A), ``position_rad`` and
///     ``velocity_rad_per_sec`` (the link).
///
/// Raises
/// ------
/// ConfigError
///     A parameter that is not a finite number > 0, ``ω·T > 1e6``, an unknown model, or no
///     switching time inside ``(0, T)`` (model P with ``ωT`` a multiple of ``2π``; field
///     ``terminal_time_secs``).
#[pyfunction]
#[pyo3(signature = (
    model,
    *,
    terminal_time_secs = 2.0,
    stiffness_nm_per_rad = 6.25,
    inertia_kg_m2 = 1.0,
    u_max = None,
    samples = 1001
))]
pub fn sea_kick<'py>(
    py: Python<'py>,
    model: &str,
    terminal_time_secs: f64,
    stiffness_nm_per_rad: f64,
    inertia_kg_m2: f64,
    u_max: Option<f64>,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let m = parse_model(model)?;
    check_samples(samples)?;
    let params = SeaKickParams {
        model: m,
        stiffness_nm_per_rad,
        inertia_kg_m2,
        final_time_secs: terminal_time_secs,
        u_max: u_max.unwrap_or_else(|| default_u_max(m)),
    };
    let p = py.detach(|| sea::plan(&params)).map_err(|e| match e {
        KickError::Config(c) if c.field == "final_time_secs" => renamed(c, "terminal_time_secs"),
        e => kick_error(e),
    })?;
    sea_dict(py, &p, stiffness_nm_per_rad, inertia_kg_m2, samples)
}

fn vsa_params(
    terminal_time_secs: f64,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
) -> VsaKickParams {
    VsaKickParams {
        inertia_kg_m2,
        theta_max_rad,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
        terminal_time_secs,
    }
}

/// The VSA kick of Theorem 1 (VSA Kick paper §III-C, Table II, Theorem 1, eqs. (10)-(13)).
///
/// ``(θ, k)`` are the inputs, ``|θ| ≤ θ_max``, ``k ∈ [k_min, k_max]``. For
/// ``T ≤ T_t = π√(m/k_max)`` the plan is the stiff SEA (``k = k_max``, one ``θ`` switch);
/// beyond it the sequence ``{S₂; S₁,₂}``: ``k_max → k_min`` at ``S₂`` (eq. (11)), then ``θ``
/// ``−θ_max → +θ_max`` with ``k`` back to ``k_max`` at ``S₁,₂``, the soft phase's length from
/// eq. (12) **corrected** (the printed one has two typos, ``docs/kick.md``), the speed from
/// eq. (13).
///
/// Parameters
/// ----------
/// terminal_time_secs : float, default 2.0
///     ``T`` (s).
/// inertia_kg_m2, theta_max_rad, k_min_nm_per_rad, k_max_nm_per_rad : float
///     The joint: ``m`` (kg m², 1), ``θ_max`` (rad, π), ``k_min``, ``k_max`` (N m/rad, 1 and
///     6.25: the paper's Fig. 6 joint).
/// samples : int, default 1001
///     Points of the returned time grid over ``[0, T]``.
///
/// Returns
/// -------
/// dict
///     ``structure`` (``"sea_stiff"`` or ``"s2_s12"``), ``switch_times_secs`` (every switch of
///     ``θ`` or ``k``, increasing: (1,) or (2,)), ``theta_switch_secs``, ``soften_secs``,
///     ``stiffen_secs``, ``soft_duration_secs``, ``transition_time_secs`` (``T_t``),
///     ``final_speed_rad_per_sec``, ``final_position_rad``; on the grid (samples,):
///     ``time_secs``, ``motor_rad`` (``θ``), ``stiffness_nm_per_rad`` (``k``), ``position_rad``,
///     ``velocity_rad_per_sec`` (the link, exact).
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range (``T ≤ 0``, ``k_min ≥ k_max``, …).
/// ConvergenceError
///     The corrected eq. (12) has no root for the soft phase.
#[pyfunction]
#[pyo3(signature = (
    *,
    terminal_time_secs = 2.0,
    inertia_kg_m2 = 1.0,
    theta_max_rad = PI,
    k_min_nm_per_rad = 1.0,
    k_max_nm_per_rad = 6.25,
    samples = 1001
))]
pub fn vsa_kick<'py>(
    py: Python<'py>,
    terminal_time_secs: f64,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    check_samples(samples)?;
    let params = vsa_params(
        terminal_time_secs,
        inertia_kg_m2,
        theta_max_rad,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
    );
    let p = py
        .detach(|| vsa_kick_core::plan(&params))
        .map_err(kick_error)?;
    let t = grid(terminal_time_secs, samples);
    let d = PyDict::new(py);
    let mut switches = vec![p.theta_switch_secs];
    let structure = match p.structure {
        VsaKickStructure::SeaStiff => "sea_stiff",
        VsaKickStructure::S2S12 => {
            switches.insert(0, p.soften_secs);
            "s2_s12"
        }
    };
    d.set_item("structure", structure)?;
    put(&d, "switch_times_secs", switches)?;
    d.set_item("theta_switch_secs", p.theta_switch_secs)?;
    d.set_item("soften_secs", p.soften_secs)?;
    d.set_item("stiffen_secs", p.stiffen_secs)?;
    d.set_item("soft_duration_secs", p.soft_duration_secs)?;
    d.set_item("transition_time_secs", p.transition_time_secs)?;
    d.set_item("terminal_time_secs", p.terminal_time_secs)?;
    d.set_item("final_speed_rad_per_sec", p.final_speed_rad_per_sec)?;
    d.set_item(
        "final_position_rad",
        p.state_at(terminal_time_secs).position_rad,
    )?;
    put(&d, "motor_rad", t.iter().map(|&s| p.theta_at(s)).collect())?;
    put(
        &d,
        "stiffness_nm_per_rad",
        t.iter().map(|&s| p.stiffness_at(s)).collect(),
    )?;
    let (q, v): (Vec<f64>, Vec<f64>) = t
        .iter()
        .map(|&s| {
            let x = p.state_at(s);
            (x.position_rad, x.velocity_rad_per_sec)
        })
        .unzip();
    put(&d, "position_rad", q)?;
    put(&d, "velocity_rad_per_sec", v)?;
    put(&d, "time_secs", t)?;
    Ok(d)
}

fn parse_relaxation(relaxation: &str) -> PyResult<Relaxation> {
    match relaxation {
        "free" | "b" => Ok(Relaxation::Free),
        "one_reversal" | "a" => Ok(Relaxation::OneReversal),
        _ => Err(errors::config(
            "relaxation",
            format!(
                "relaxation = {relaxation:?}: expected \"free\" (class (b)) or \"one_reversal\" \
                 (class (a))"
            ),
        )),
    }
}

fn policy_dict<'py>(py: Python<'py>, p: &Policy, samples: usize) -> PyResult<Bound<'py, PyDict>> {
    let t = grid(p.terminal_time_secs, samples);
    let d = PyDict::new(py);
    let mut all: Vec<f64> = p
        .theta_switches()
        .iter()
        .chain(p.k_switches())
        .copied()
        .collect();
    all.sort_by(f64::total_cmp);
    all.dedup_by(|b, a| (*b - *a).abs() < 1e-9);
    put(&d, "switch_times_secs", all)?;
    put(&d, "theta_switch_times_secs", p.theta_switches().to_vec())?;
    put(&d, "stiffness_switch_times_secs", p.k_switches().to_vec())?;
    d.set_item("theta_start_rad", p.theta_start_rad)?;
    d.set_item("stiffness_start_nm_per_rad", p.k_start_nm_per_rad)?;
    d.set_item("final_speed_rad_per_sec", p.final_speed_rad_per_sec)?;
    d.set_item("final_position_rad", p.final_position_rad)?;
    d.set_item("terminal_time_secs", p.terminal_time_secs)?;
    put(&d, "motor_rad", t.iter().map(|&s| p.theta_at(s)).collect())?;
    put(
        &d,
        "stiffness_nm_per_rad",
        t.iter().map(|&s| p.stiffness_at(s)).collect(),
    )?;
    let (q, v): (Vec<f64>, Vec<f64>) = t
        .iter()
        .map(|&s| {
            let x = p.state_at(s);
            (x.position_rad, x.velocity_rad_per_sec)
        })
        .unzip();
    put(&d, "position_rad", q)?;
    put(&d, "velocity_rad_per_sec", v)?;
    put(&d, "time_secs", t)?;
    Ok(d)
}

/// The best bang-bang VSA kick found with ``θ(t)`` and ``k(t)`` free: the numerical optimum
/// that checks Theorem 1 (VSA Kick paper, Theorem 1; ``vsa_core::control::kick::check``).
///
/// A multi-start search over switching sequences (up to 3 ``θ`` and 4 ``k`` switches), in
/// continuous time, each policy's link state in closed form. ``relaxation="free"`` is class
/// (b) (``θ`` and ``k`` both free; what ``vsa kick`` plans for the VSA), ``"one_reversal"``
/// class (a) (one ``θ`` reversal, ``k`` free). Takes 0.2-0.7 s.
///
/// Parameters
/// ----------
/// terminal_time_secs : float, default 2.0
///     ``T`` (s).
/// relaxation : {"free", "one_reversal"}, default "free"
///     Class (b) or (a).
/// inertia_kg_m2, theta_max_rad, k_min_nm_per_rad, k_max_nm_per_rad : float
///     The joint (the paper's Fig. 6 joint by default).
/// samples : int, default 1001
///     Points of the returned time grid over ``[0, T]``.
///
/// Returns
/// -------
/// dict
///     ``switch_times_secs`` (every switch, increasing), ``theta_switch_times_secs``,
///     ``stiffness_switch_times_secs``, ``theta_start_rad``, ``stiffness_start_nm_per_rad``,
///     ``final_speed_rad_per_sec``, ``final_position_rad``; on the grid (samples,):
///     ``time_secs``, ``motor_rad``, ``stiffness_nm_per_rad``, ``position_rad``,
///     ``velocity_rad_per_sec``.
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range.
/// ConvergenceError
///     No searched policy meets ``q(T) = 0``.
#[pyfunction]
#[pyo3(signature = (
    *,
    terminal_time_secs = 2.0,
    relaxation = "free",
    inertia_kg_m2 = 1.0,
    theta_max_rad = PI,
    k_min_nm_per_rad = 1.0,
    k_max_nm_per_rad = 6.25,
    samples = 1001
))]
#[allow(clippy::too_many_arguments)]
pub fn kick_search<'py>(
    py: Python<'py>,
    terminal_time_secs: f64,
    relaxation: &str,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let r = parse_relaxation(relaxation)?;
    check_samples(samples)?;
    let params = vsa_params(
        terminal_time_secs,
        inertia_kg_m2,
        theta_max_rad,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
    );
    let p = py
        .detach(|| check::search(&params, r))
        .map_err(kick_error)?;
    let d = policy_dict(py, &p, samples)?;
    d.set_item(
        "relaxation",
        if r == Relaxation::Free {
            "free"
        } else {
            "one_reversal"
        },
    )?;
    Ok(d)
}

/// The iLQR's start (a string or an array).
enum Start {
    Neutral,
    Theorem1,
    ClassB,
    Given(Vec<f64>),
}

/// The VSA kick on a grid of ``steps`` periods by the box-constrained iLQR (Braun et al. §VI,
/// eqs. (43)-(45)) with ``q(T) = 0`` by an augmented Lagrangian (VSA Kick paper eqs. (1)-(3)).
///
/// ``x = [q, q̇]``, ``u = [θ, k]`` held over each period ``h = T/steps``; the step is the exact
/// oscillator about ``θ`` with ``ω = √(k/m)`` (eq. (10)); the cost
/// ``−q̇_N + ν q_N + ½ρ q_N² + Σ ½εh‖(u − u_c)/s‖²`` (``u_c`` the box centre, ``s`` its
/// half-widths), ``ν ← ν + ρ q_N`` until ``|q_N| ≤ position_tolerance_rad``. From the neutral
/// start (``θ = 0``, ``k`` mid-range) with the ``ε`` continuation (1, 1e-2, 1e-4, 1e-6) it
/// reaches class (b) (:func:`kick_search`) at 1.5, 2 and 2.5 s within 1.2e-4.
///
/// Parameters
/// ----------
/// terminal_time_secs : float, default 2.5
///     ``T`` (s).
/// steps : int, default 200
///     ``N``, the control periods.
/// start : {"neutral", "theorem_1", "class_b"} or array_like, shape (steps, 2), default "neutral"
///     Where the iLQR starts: neutral, Theorem 1's plan or class (b)'s policy (each period's
///     ``θ``, ``k`` the policy's average over it; ``"class_b"`` runs :func:`kick_search`
///     first), or the given controls ``[θ_k, k_k]`` (rad, N m/rad).
/// inertia_kg_m2, theta_max_rad, k_min_nm_per_rad, k_max_nm_per_rad : float
///     The joint (the paper's Fig. 6 joint by default).
/// continuation : bool, optional
///     The ``ε`` continuation; default: on for the neutral start, off otherwise (as the core's
///     tests and ``KickIlqrOptions::continuation``).
/// rho : float, default 10.0
///     The initial penalty ``ρ`` (per rad²).
/// epsilon : float, default 1e-6
///     The final regularization weight ``ε``.
/// position_tolerance_rad : float, default 1e-7
///     ``|q_N|`` at which the multiplier updates stop (rad).
/// max_outer_iterations : int, default 20
///     The most inner solves.
/// max_iterations : int, default 200
///     The most iLQR iterations per inner solve.
///
/// Returns
/// -------
/// dict
///     ``final_speed_rad_per_sec``, ``final_position_rad``, ``multiplier`` (``ν``),
///     ``converged``, ``iterations``, ``backward_passes``, ``outer_iterations``, ``h_secs``,
///     ``switch_times_secs`` (grid instants where ``θ`` changes sign or ``k`` crosses its
///     mid-range), ``theta_switch_times_secs``, ``stiffness_switch_times_secs``;
///     ``time_secs`` (steps + 1,), ``motor_rad`` and ``stiffness_nm_per_rad`` (steps,: the
///     control of each period), ``position_rad`` and ``velocity_rad_per_sec`` (steps + 1,).
///
/// Raises
/// ------
/// ConfigError
///     A parameter or option out of range, a ``start`` of the wrong shape or with NaN.
/// ConvergenceError
///     The iLQR did not reach ``|q_N| ≤ position_tolerance_rad`` with its last inner solve
///     converged.
#[pyfunction]
#[pyo3(signature = (
    *,
    terminal_time_secs = 2.5,
    steps = 200,
    start = None,
    inertia_kg_m2 = 1.0,
    theta_max_rad = PI,
    k_min_nm_per_rad = 1.0,
    k_max_nm_per_rad = 6.25,
    continuation = None,
    rho = 10.0,
    epsilon = 1e-6,
    position_tolerance_rad = 1e-7,
    max_outer_iterations = 20,
    max_iterations = 200
))]
#[allow(clippy::too_many_arguments)]
pub fn kick_ilqr<'py>(
    py: Python<'py>,
    terminal_time_secs: f64,
    steps: usize,
    start: Option<&Bound<'py, PyAny>>,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
    continuation: Option<bool>,
    rho: f64,
    epsilon: f64,
    position_tolerance_rad: f64,
    max_outer_iterations: usize,
    max_iterations: usize,
) -> PyResult<Bound<'py, PyDict>> {
    if !(1..=MAX_STEPS).contains(&steps) {
        return Err(errors::config(
            "steps",
            format!("steps = {steps}: expected 1 ≤ steps ≤ {MAX_STEPS}"),
        ));
    }
    if max_iterations == 0 {
        return Err(errors::config(
            "max_iterations",
            "max_iterations = 0: expected at least 1",
        ));
    }
    let start = match start {
        None => Start::Neutral,
        Some(s) => {
            if let Ok(name) = s.extract::<String>() {
                match name.as_str() {
                    "neutral" => Start::Neutral,
                    "theorem_1" => Start::Theorem1,
                    "class_b" => Start::ClassB,
                    _ => {
                        return Err(errors::config(
                            "start",
                            format!(
                                "start = {name:?}: expected \"neutral\", \"theorem_1\", \
                                 \"class_b\" or an array of shape (steps, 2)"
                            ),
                        ));
                    }
                }
            } else {
                let a: PyArrayLike2<'py, f64, AllowTypeChange> = s.extract().map_err(|_| {
                    errors::config(
                        "start",
                        "start: expected \"neutral\", \"theorem_1\", \"class_b\" or an array \
                         of float64 of shape (steps, 2)",
                    )
                })?;
                let v = a.as_array();
                if v.shape() != [steps, 2] {
                    return Err(errors::config(
                        "start",
                        format!(
                            "start has shape {:?}: expected ({steps}, 2), [θ_k, k_k] per period",
                            v.shape()
                        ),
                    ));
                }
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(errors::config(
                        "start",
                        format!(
                            "start[{}, {}] = {}: expected finite values",
                            i / 2,
                            i % 2,
                            v.iter().nth(i).copied().unwrap_or(f64::NAN)
                        ),
                    ));
                }
                Start::Given(v.iter().copied().collect())
            }
        }
    };
    let params = vsa_params(
        terminal_time_secs,
        inertia_kg_m2,
        theta_max_rad,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
    );
    let neutral = matches!(start, Start::Neutral);
    let mut options = if continuation.unwrap_or(neutral) {
        KickIlqrOptions::continuation()
    } else {
        KickIlqrOptions::default()
    };
    options.rho = rho;
    options.epsilon = epsilon;
    options.epsilon_start = options.epsilon_start.max(epsilon);
    options.position_tolerance_rad = position_tolerance_rad;
    options.max_outer_iterations = max_outer_iterations;
    options.solver.max_iterations = max_iterations;
    let n = steps;
    let mut x = vec![0.0; 2 * (n + 1)];
    let mut u = vec![0.0; 2 * n];
    let mut gains = vec![0.0; 4 * n];
    let mut ff = vec![0.0; 2 * n];
    let mut xt = vec![0.0; 2 * (n + 1)];
    let mut ut = vec![0.0; 2 * n];
    let result = py.detach(|| -> Result<_, PyErr> {
        let kick_start = match start {
            Start::Neutral => KickStart::Neutral,
            Start::Theorem1 => KickStart::Theorem1,
            Start::ClassB => {
                KickStart::Policy(check::search(&params, Relaxation::Free).map_err(kick_error)?)
            }
            Start::Given(g) => {
                u.copy_from_slice(&g);
                KickStart::Given
            }
        };
        let mut ws = IlqrWorkspace {
            x: &mut x,
            u: &mut u,
            gains: &mut gains,
            feedforward: &mut ff,
            x_trial: &mut xt,
            u_trial: &mut ut,
        };
        plan_ilqr(&params, n, &kick_start, &options, &mut ws).map_err(ilqr_error)
    })?;
    if !result.converged {
        return Err(errors::error(
            Kind::Convergence,
            None,
            format!(
                "kick iLQR: not converged after {} inner solves ({} iterations): q(T) = {:e} rad \
                 (tolerance {position_tolerance_rad:e}), q̇(T) = {} rad/s, last stop {:?}",
                result.outer_iterations,
                result.iterations,
                result.final_position_rad,
                result.final_speed_rad_per_sec,
                result.report.stop
            ),
        ));
    }
    let h = result.h_secs;
    let theta: Vec<f64> = u.iter().step_by(2).copied().collect();
    let k: Vec<f64> = u.iter().skip(1).step_by(2).copied().collect();
    let k_mid = 0.5 * (k_min_nm_per_rad + k_max_nm_per_rad);
    let theta_sw: Vec<f64> = (1..n)
        .filter(|&i| (theta[i] > 0.0) != (theta[i - 1] > 0.0))
        .map(|i| h * i as f64)
        .collect();
    let k_sw: Vec<f64> = (1..n)
        .filter(|&i| (k[i] > k_mid) != (k[i - 1] > k_mid))
        .map(|i| h * i as f64)
        .collect();
    let mut all: Vec<f64> = theta_sw.iter().chain(&k_sw).copied().collect();
    all.sort_by(f64::total_cmp);
    all.dedup();
    let d = PyDict::new(py);
    d.set_item("final_speed_rad_per_sec", result.final_speed_rad_per_sec)?;
    d.set_item("final_position_rad", result.final_position_rad)?;
    d.set_item("multiplier", result.multiplier)?;
    d.set_item("converged", result.converged)?;
    d.set_item("iterations", result.iterations)?;
    d.set_item("backward_passes", result.backward_passes)?;
    d.set_item("outer_iterations", result.outer_iterations)?;
    d.set_item("steps", n)?;
    d.set_item("h_secs", h)?;
    d.set_item("terminal_time_secs", terminal_time_secs)?;
    put(&d, "switch_times_secs", all)?;
    put(&d, "theta_switch_times_secs", theta_sw)?;
    put(&d, "stiffness_switch_times_secs", k_sw)?;
    put(&d, "time_secs", (0..=n).map(|i| h * i as f64).collect())?;
    put(&d, "motor_rad", theta)?;
    put(&d, "stiffness_nm_per_rad", k)?;
    put(&d, "position_rad", x.iter().step_by(2).copied().collect())?;
    put(
        &d,
        "velocity_rad_per_sec",
        x.iter().skip(1).step_by(2).copied().collect(),
    )?;
    Ok(d)
}

fn constrained_dict<'py>(
    py: Python<'py>,
    p: &ConstrainedSeaPlan,
    omega: f64,
    terminal_time_secs: f64,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let ev = p.events();
    let switches: Vec<f64> = ev
        .windows(2)
        .filter(|w| w[0].acceleration_rad_per_sec2 != w[1].acceleration_rad_per_sec2)
        .map(|w| w[1].start_secs)
        .collect();
    put(&d, "switch_times_secs", switches)?;
    d.set_item("final_speed_rad_per_sec", p.final_speed_rad_per_sec)?;
    d.set_item("final_position_rad", p.final_position_rad)?;
    d.set_item("reversals", p.reversals)?;
    put(
        &d,
        "turn_positions_rad",
        p.turn_positions_rad[..p.reversals].to_vec(),
    )?;
    d.set_item("dwell_secs", p.dwell_secs)?;
    d.set_item("omega_rad_per_sec", omega)?;
    d.set_item("terminal_time_secs", terminal_time_secs)?;
    put(
        &d,
        "segment_start_secs",
        ev.iter().map(|s| s.start_secs).collect(),
    )?;
    put(
        &d,
        "segment_duration_secs",
        ev.iter().map(|s| s.duration_secs).collect(),
    )?;
    put(
        &d,
        "segment_acceleration_rad_per_sec2",
        ev.iter().map(|s| s.acceleration_rad_per_sec2).collect(),
    )?;
    let t = grid(terminal_time_secs, samples);
    let m: Vec<_> = t.iter().map(|&s| p.motor_at(s)).collect();
    put(&d, "motor_rad", m.iter().map(|s| s.theta_rad).collect())?;
    put(
        &d,
        "motor_rad_per_sec",
        m.iter().map(|s| s.theta_dot_rad_per_sec).collect(),
    )?;
    put(
        &d,
        "motor_rad_per_sec2",
        m.iter().map(|s| s.theta_ddot_rad_per_sec2).collect(),
    )?;
    let (q, v): (Vec<f64>, Vec<f64>) = t.iter().map(|&s| p.link_state_at(omega, s)).unzip();
    put(&d, "position_rad", q)?;
    put(&d, "velocity_rad_per_sec", v)?;
    put(&d, "time_secs", t)?;
    Ok(d)
}

/// The SEA kick (model A) under the motor's limits (VSA Kick paper §III-B, Fig. 5).
///
/// ``|θ| ≤ θ_max``, ``|θ̇| ≤ θ̇_max``, ``|θ̈| ≤ θ̈_max``: the best motor motion with up to
/// ``reversals`` reversals (bang, saturate, bang; 1 is the paper's class), at the constant
/// stiffness ``k``; the link state in closed form.
///
/// Parameters
/// ----------
/// terminal_time_secs : float, default 2.0
///     ``T`` (s).
/// stiffness_nm_per_rad : float, default 6.25
///     ``k`` (N m/rad).
/// inertia_kg_m2 : float, default 1.0
///     ``m`` (kg m²).
/// theta_max_rad, motor_speed_max_rad_per_sec, motor_accel_max_rad_per_sec2 : float
///     The motor limits (π rad, 3 rad/s, 30 rad/s²).
/// reversals : int, default 1
///     The most motor reversals, 1 to 3.
/// samples : int, default 1001
///     Points of the returned time grid over ``[0, T]``.
///
/// Returns
/// -------
/// dict
///     ``switch_times_secs`` (the ``θ̈`` switches), ``final_speed_rad_per_sec``,
///     ``final_position_rad``, ``reversals`` (used), ``turn_positions_rad`` (reversals,),
///     ``dwell_secs``, ``omega_rad_per_sec``; the motor segments ``segment_start_secs``,
///     ``segment_duration_secs``, ``segment_acceleration_rad_per_sec2`` (each (segments,));
///     on the grid (samples,): ``time_secs``, ``motor_rad``, ``motor_rad_per_sec``,
///     ``motor_rad_per_sec2``, ``position_rad``, ``velocity_rad_per_sec``.
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range (``reversals`` outside 1-3, a limit ≤ 0, …).
/// ConvergenceError
///     No motion of the class reaches ``q(T) = 0`` with ``q̇(T) > 0``.
#[pyfunction]
#[pyo3(signature = (
    *,
    terminal_time_secs = 2.0,
    stiffness_nm_per_rad = 6.25,
    inertia_kg_m2 = 1.0,
    theta_max_rad = PI,
    motor_speed_max_rad_per_sec = 3.0,
    motor_accel_max_rad_per_sec2 = 30.0,
    reversals = 1,
    samples = 1001
))]
#[allow(clippy::too_many_arguments)]
pub fn constrained_sea_kick<'py>(
    py: Python<'py>,
    terminal_time_secs: f64,
    stiffness_nm_per_rad: f64,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    motor_speed_max_rad_per_sec: f64,
    motor_accel_max_rad_per_sec2: f64,
    reversals: usize,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    check_samples(samples)?;
    for (name, v) in [
        ("stiffness_nm_per_rad", stiffness_nm_per_rad),
        ("inertia_kg_m2", inertia_kg_m2),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(errors::config(
                name,
                format!("{name} = {v}: expected a finite number > 0"),
            ));
        }
    }
    let limits = MotorLimits {
        theta_max_rad,
        theta_dot_max_rad_per_sec: motor_speed_max_rad_per_sec,
        theta_ddot_max_rad_per_sec2: motor_accel_max_rad_per_sec2,
    };
    let w = (stiffness_nm_per_rad / inertia_kg_m2).sqrt();
    let params = ConstrainedSeaParams::new(w, terminal_time_secs, &limits);
    let p = py
        .detach(|| constrained::plan_with_reversals(&params, reversals))
        .map_err(|e| match e {
            ConstrainedSeaError::Config(c) => limit_name(c),
            e => constrained_error(e),
        })?;
    constrained_dict(py, &p, w, terminal_time_secs, samples)
}

/// The core's limit field names spelled as this binding's arguments.
fn limit_name(c: vsa_core::ConfigError) -> PyErr {
    match c.field {
        "theta_dot_max_rad_per_sec" => renamed(c, "motor_speed_max_rad_per_sec"),
        "theta_ddot_max_rad_per_sec2" => renamed(c, "motor_accel_max_rad_per_sec2"),
        _ => errors::from_config(c),
    }
}

/// The core's configuration error under this binding's name for the argument (the message
/// names it too).
fn renamed(c: vsa_core::ConfigError, field: &str) -> PyErr {
    errors::config(field, c.to_string().replacen(c.field, field, 1))
}

/// The optimal constant stiffness of the one-switch SEA kick for a terminal time (VSA Kick
/// paper §III-A), and the free-time optimum that defines it.
///
/// Model S: ``ω* = 2π/T``, speed ``4 u_max``; model A: one ``ω*T`` for every ``T``; model P has
/// none (a stiffer spring is always faster). ``free_time_optimum`` is the terminal time at
/// which the given stiffness kicks fastest.
///
/// Parameters
/// ----------
/// model : {"speed", "acceleration"} (or "S", "A"; "position" raises UnsupportedError)
///     Which motor quantity is the input.
/// terminal_time_secs : float, default 2.0
///     ``T`` (s).
/// inertia_kg_m2 : float, default 1.0
///     ``m`` (kg m²).
/// u_max : float, optional
///     The input bound (3 rad/s for S, 30 rad/s² for A).
/// samples : int, default 1001
///     Points of the returned plan's time grid.
///
/// Returns
/// -------
/// dict
///     ``omega_rad_per_sec`` (``ω*``), ``stiffness_nm_per_rad`` (``m ω*²``),
///     ``final_speed_rad_per_sec``, ``switch_times_secs`` (1,), and ``plan``: the
///     :func:`sea_kick` dict of that stiffness.
///
/// Raises
/// ------
/// ConfigError
///     A parameter that is not a finite number > 0.
/// UnsupportedError
///     Model P (no interior optimum).
#[pyfunction]
#[pyo3(signature = (model, *, terminal_time_secs = 2.0, inertia_kg_m2 = 1.0, u_max = None, samples = 1001))]
pub fn optimal_constant_stiffness<'py>(
    py: Python<'py>,
    model: &str,
    terminal_time_secs: f64,
    inertia_kg_m2: f64,
    u_max: Option<f64>,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let m = parse_model(model)?;
    check_samples(samples)?;
    let u = u_max.unwrap_or_else(|| default_u_max(m));
    let o = py
        .detach(|| optimal::optimal_constant_stiffness(m, inertia_kg_m2, terminal_time_secs, u))
        .map_err(|e| match e {
            KickError::Config(c) if c.field == "final_time_secs" => {
                renamed(c, "terminal_time_secs")
            }
            e => kick_error(e),
        })?;
    let d = PyDict::new(py);
    d.set_item("omega_rad_per_sec", o.omega_rad_per_sec)?;
    d.set_item("stiffness_nm_per_rad", o.stiffness_nm_per_rad)?;
    d.set_item("final_speed_rad_per_sec", o.final_speed_rad_per_sec)?;
    put(&d, "switch_times_secs", vec![o.plan.t1_secs])?;
    d.set_item(
        "plan",
        sea_dict(py, &o.plan, o.stiffness_nm_per_rad, inertia_kg_m2, samples)?,
    )?;
    Ok(d)
}

/// The free-time optimum of the one-switch SEA kick (VSA Kick paper §III-A, the "upper bound
/// contour" of Figs. 3-4): the terminal time at which a SEA of the given stiffness kicks
/// fastest.
///
/// Parameters
/// ----------
/// model : {"speed", "acceleration"} (or "S", "A"; "position" raises UnsupportedError)
///     Which motor quantity is the input.
/// stiffness_nm_per_rad : float, default 6.25
///     ``k`` (N m/rad).
/// inertia_kg_m2 : float, default 1.0
///     ``m`` (kg m²).
/// u_max : float, optional
///     The input bound (3 rad/s for S, 30 rad/s² for A).
/// samples : int, default 1001
///     Points of the returned plan's time grid.
///
/// Returns
/// -------
/// dict
///     ``terminal_time_secs`` (``T*``), ``final_speed_rad_per_sec``, ``switch_times_secs``
///     (1,), and ``plan``: the :func:`sea_kick` dict at ``T*``.
///
/// Raises
/// ------
/// ConfigError
///     A parameter that is not a finite number > 0.
/// UnsupportedError
///     Model P.
#[pyfunction]
#[pyo3(signature = (model, *, stiffness_nm_per_rad = 6.25, inertia_kg_m2 = 1.0, u_max = None, samples = 1001))]
pub fn free_time_optimum<'py>(
    py: Python<'py>,
    model: &str,
    stiffness_nm_per_rad: f64,
    inertia_kg_m2: f64,
    u_max: Option<f64>,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let m = parse_model(model)?;
    check_samples(samples)?;
    let u = u_max.unwrap_or_else(|| default_u_max(m));
    let o = py
        .detach(|| optimal::free_time_optimum(m, inertia_kg_m2, stiffness_nm_per_rad, u))
        .map_err(kick_error)?;
    let d = PyDict::new(py);
    d.set_item("terminal_time_secs", o.final_time_secs)?;
    d.set_item("final_speed_rad_per_sec", o.final_speed_rad_per_sec)?;
    put(&d, "switch_times_secs", vec![o.plan.t1_secs])?;
    d.set_item(
        "plan",
        sea_dict(py, &o.plan, stiffness_nm_per_rad, inertia_kg_m2, samples)?,
    )?;
    Ok(d)
}

/// The optimal constant stiffness of the constrained SEA kick for a terminal time (VSA Kick
/// paper §III-B: "for each terminal time there exist an optimal frequency that maximizes the
/// final speed", Fig. 5): a grid over ``[ω_min, ω_max]`` then a golden section, each ``ω``
/// planned as :func:`constrained_sea_kick`.
///
/// Parameters
/// ----------
/// terminal_time_secs : float, default 1.9
///     ``T`` (s).
/// theta_max_rad, motor_speed_max_rad_per_sec, motor_accel_max_rad_per_sec2 : float
///     The motor limits (π rad, 3 rad/s, 30 rad/s²).
/// omega_min_rad_per_sec, omega_max_rad_per_sec : float
///     The scanned range of ``ω = √(k/m)`` (0.5 and 8 rad/s).
/// grid_samples : int, default 16
///     Grid points before the refinement, 3 to 200.
/// reversals : int, default 1
///     The most motor reversals, 1 to 3.
///
/// Returns
/// -------
/// dict
///     ``omega_rad_per_sec`` (``ω*``), ``final_speed_rad_per_sec``.
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range.
/// ConvergenceError
///     No ``ω`` of the scan has a feasible plan.
#[pyfunction]
#[pyo3(signature = (
    *,
    terminal_time_secs = 1.9,
    theta_max_rad = PI,
    motor_speed_max_rad_per_sec = 3.0,
    motor_accel_max_rad_per_sec2 = 30.0,
    omega_min_rad_per_sec = 0.5,
    omega_max_rad_per_sec = 8.0,
    grid_samples = 16,
    reversals = 1
))]
#[allow(clippy::too_many_arguments)]
pub fn constrained_optimal_stiffness<'py>(
    py: Python<'py>,
    terminal_time_secs: f64,
    theta_max_rad: f64,
    motor_speed_max_rad_per_sec: f64,
    motor_accel_max_rad_per_sec2: f64,
    omega_min_rad_per_sec: f64,
    omega_max_rad_per_sec: f64,
    grid_samples: usize,
    reversals: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let limits = MotorLimits {
        theta_max_rad,
        theta_dot_max_rad_per_sec: motor_speed_max_rad_per_sec,
        theta_ddot_max_rad_per_sec2: motor_accel_max_rad_per_sec2,
    };
    let scan = StiffnessScan {
        omega_min_rad_per_sec,
        omega_max_rad_per_sec,
        samples: grid_samples,
        reversals,
        ..StiffnessScan::new(terminal_time_secs, &limits)
    };
    let o = py
        .detach(|| constrained::optimal_constant_stiffness(&scan))
        .map_err(|e| match e {
            ConstrainedSeaError::Config(c) if c.field == "samples" => renamed(c, "grid_samples"),
            ConstrainedSeaError::Config(c) => limit_name(c),
            e => constrained_error(e),
        })?;
    let d = PyDict::new(py);
    d.set_item("omega_rad_per_sec", o.omega_rad_per_sec)?;
    d.set_item("final_speed_rad_per_sec", o.final_speed_rad_per_sec)?;
    Ok(d)
}

/// `(q, q̇)` after `dt` of the oscillator `q̈ = ω²(θ − q)` (eq. (10)).
fn oscillate(q: f64, v: f64, theta: f64, w: f64, dt: f64) -> (f64, f64) {
    let (s, c) = (w * dt).sin_cos();
    let d = q - theta;
    (theta + d * c + v * s / w, v * c - w * d * s)
}

/// The free-time hammer (the VSA Kick paper's ref. \[10\]; D3.2.2 Remark 1): the law
/// ``k = k_max if q̇·q̈ > 0 else k_min`` (corrected from the printed ``q·q̈``) with the motor
/// holding ``−θ_max`` until the backswing stops, then throwing to ``+θ_max``, in closed form.
///
/// It softens at ``S₂ = π/(2ω_max)`` (eq. (11)), throws (``θ → +θ_max``, ``k → k_max``) at
/// ``π/(2ω_max) + π/(2ω_min)`` where the backswing stops at ``−θ_max(1 + ρ)``, ``ρ =
/// ω_max/ω_min``, and hits ``q = 0`` at ``q̇ = ω_max θ_max √((2 + ρ)² − 1)``.
///
/// Parameters
/// ----------
/// inertia_kg_m2, theta_max_rad, k_min_nm_per_rad, k_max_nm_per_rad : float
///     The joint (the paper's Fig. 6 joint by default; ``k_min = k_max`` is the SEA).
/// samples : int, default 1001
///     Points of the returned time grid over ``[0, hit]``.
///
/// Returns
/// -------
/// dict
///     ``switch_times_secs`` (2,: soften, throw), ``soften_at_secs``, ``throw_at_secs``,
///     ``backswing_rad``, ``hit_at_secs``, ``final_speed_rad_per_sec`` (the hit speed),
///     ``final_position_rad`` (``q`` at the hit, 0 to rounding); on the grid (samples,):
///     ``time_secs``, ``motor_rad``, ``stiffness_nm_per_rad``, ``position_rad``,
///     ``velocity_rad_per_sec`` (the link, exact).
///
/// Raises
/// ------
/// ConfigError
///     ``inertia_kg_m2``, ``theta_max_rad`` not > 0, or not ``0 < k_min ≤ k_max``.
#[pyfunction]
#[pyo3(signature = (
    *,
    inertia_kg_m2 = 1.0,
    theta_max_rad = PI,
    k_min_nm_per_rad = 1.0,
    k_max_nm_per_rad = 6.25,
    samples = 1001
))]
pub fn hammer<'py>(
    py: Python<'py>,
    inertia_kg_m2: f64,
    theta_max_rad: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
    samples: usize,
) -> PyResult<Bound<'py, PyDict>> {
    check_samples(samples)?;
    let setup = HammerSetup {
        inertia_kg_m2,
        amplitude_rad: theta_max_rad,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
    };
    let p = setup.predict().map_err(|c| {
        if c.field == "amplitude_rad" {
            renamed(c, "theta_max_rad")
        } else {
            errors::from_config(c)
        }
    })?;
    let a = theta_max_rad;
    let w_max = (k_max_nm_per_rad / inertia_kg_m2).sqrt();
    let w_min = (k_min_nm_per_rad / inertia_kg_m2).sqrt();
    // The state at the two switches, then each sample from the last switch before it.
    let (q1, v1) = oscillate(0.0, 0.0, -a, w_max, p.soften_at_secs);
    let (q2, v2) = oscillate(q1, v1, -a, w_min, p.throw_at_secs - p.soften_at_secs);
    let state = |t: f64| -> (f64, f64, f64, f64) {
        if t < p.soften_at_secs {
            let (q, v) = oscillate(0.0, 0.0, -a, w_max, t);
            (-a, k_max_nm_per_rad, q, v)
        } else if t < p.throw_at_secs {
            let (q, v) = oscillate(q1, v1, -a, w_min, t - p.soften_at_secs);
            (-a, k_min_nm_per_rad, q, v)
        } else {
            let (q, v) = oscillate(q2, v2, a, w_max, t - p.throw_at_secs);
            (a, k_max_nm_per_rad, q, v)
        }
    };
    let t = grid(p.hit_at_secs, samples);
    let s: Vec<_> = t.iter().map(|&x| state(x)).collect();
    let d = PyDict::new(py);
    put(
        &d,
        "switch_times_secs",
        vec![p.soften_at_secs, p.throw_at_secs],
    )?;
    d.set_item("soften_at_secs", p.soften_at_secs)?;
    d.set_item("throw_at_secs", p.throw_at_secs)?;
    d.set_item("backswing_rad", p.backswing_rad)?;
    d.set_item("hit_at_secs", p.hit_at_secs)?;
    d.set_item("final_speed_rad_per_sec", p.hit_speed_rad_per_sec)?;
    d.set_item("final_position_rad", state(p.hit_at_secs).2)?;
    put(&d, "motor_rad", s.iter().map(|x| x.0).collect())?;
    put(&d, "stiffness_nm_per_rad", s.iter().map(|x| x.1).collect())?;
    put(&d, "position_rad", s.iter().map(|x| x.2).collect())?;
    put(&d, "velocity_rad_per_sec", s.iter().map(|x| x.3).collect())?;
    put(&d, "time_secs", t)?;
    Ok(d)
}

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(sea_kick, m)?)?;
    m.add_function(wrap_pyfunction!(vsa_kick, m)?)?;
    m.add_function(wrap_pyfunction!(kick_search, m)?)?;
    m.add_function(wrap_pyfunction!(kick_ilqr, m)?)?;
    m.add_function(wrap_pyfunction!(constrained_sea_kick, m)?)?;
    m.add_function(wrap_pyfunction!(optimal_constant_stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(free_time_optimum, m)?)?;
    m.add_function(wrap_pyfunction!(constrained_optimal_stiffness, m)?)?;
    m.add_function(wrap_pyfunction!(hammer, m)?)?;
    Ok(())
}
