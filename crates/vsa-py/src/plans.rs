//! Bindings of energy-optimal stiffness and pre-load (D3.2.2 §3) and the throw planner
//! (Braun et al. §VII with two qbmoves, `docs/throw.md`).
//!
//! - `vsa.energy_optimum`: the optimal SEA stiffness (eq. (46)-(49)) or PEA stiffness and
//!   pre-load (Table 1, cases 1-3) per joint of a cycle, as `vsa energy` computes them
//!   (`vsa_cli::experiments::energy::run::{Cycle, linear_optimum}`);
//! - `vsa.energy_cost_map`: `J₁` (eq. (36)) and `J₂` (eq. (37)) of the same cycle over a grid of
//!   stiffness (and pre-load) values, from the cycle's coefficients;
//! - `vsa.energy_closed_forms`: the single-joint closed forms of §3.4.1;
//! - `vsa.plan_throw`: `vsa throw`'s plans (`vsa_cli::experiments::throw::run::plan_all`: the
//!   core's `plan_vsa` for the SEA presets and the VSA, `plan_rigid` for the rigid arm).

use std::sync::atomic::AtomicBool;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vsa_cli::config::Invalid;
use vsa_cli::experiments::energy::config::{
    ActuationKind, EnergyConfig, IndexKind, ModelKind, Resolved as EnergyResolved,
};
use vsa_cli::experiments::energy::run::{Cycle, cost_of, linear_optimum, point_mass_arm};
use vsa_cli::experiments::throw::config::{BandwidthKind, ThrowConfig, ThrowVariant};
use vsa_cli::experiments::throw::run::{Plan, ThrowRunError, plan_all, start_label, stop_label};
use vsa_core::control::energy::error::EnergyError;
use vsa_core::control::energy::optimal::{
    SingleJoint, Sinusoid, pea_j1_single_joint, pea_j2_single_joint, pea_small_amplitude_stiffness,
    sea_j2_small_amplitude_stiffness,
};
use vsa_core::control::energy::{PeaCoefficients, SeaCoefficients};
use vsa_core::control::ilqr::Stop;
use vsa_core::control::throw::arm::{FIDELITY_TOLERANCE, ThrowError};
use vsa_core::model::spring::Spring;

use crate::errors::{self, Kind};

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(energy_optimum, m)?)?;
    m.add_function(wrap_pyfunction!(energy_cost_map, m)?)?;
    m.add_function(wrap_pyfunction!(energy_closed_forms, m)?)?;
    m.add_function(wrap_pyfunction!(plan_throw, m)?)?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Errors

/// A configuration key the library refused, as the Python argument it came from.
fn invalid(e: Invalid, rename: &[(&str, &str)]) -> PyErr {
    let key = rename
        .iter()
        .find(|(from, _)| *from == e.key)
        .map_or(e.key.as_str(), |(_, to)| to)
        .to_owned();
    let message = e.to_string().replacen(&e.key, &key, 1);
    errors::config(&key, message)
}

fn energy_error(e: EnergyError) -> PyErr {
    match e {
        EnergyError::Config(c) => errors::from_config(c),
        EnergyError::NonFinite { quantity, .. } => {
            errors::error(Kind::Diverged, Some(quantity), e.to_string())
        }
        other => errors::error(Kind::Other, None, other.to_string()),
    }
}

fn throw_error(e: ThrowRunError) -> PyErr {
    match e {
        ThrowRunError::Plan { variant, source } => {
            let message = format!("planning the {variant} throw: {source}");
            match source {
                ThrowError::Setup(s) => match s {
                    vsa_core::control::throw::arm::ThrowSetupError::Config(c) => {
                        errors::config(c.field, message)
                    }
                    _ => errors::error(Kind::Other, None, message),
                },
                ThrowError::NoAccuratePlan { .. } => {
                    errors::error(Kind::Convergence, Some("steps"), message)
                }
                ThrowError::NoFinitePlan => errors::error(Kind::Diverged, None, message),
                ThrowError::Solver(_) => errors::error(Kind::Other, None, message),
            }
        }
        ThrowRunError::Config(c) => errors::from_config(c),
        other => errors::error(Kind::Other, None, other.to_string()),
    }
}

// ---------------------------------------------------------------------------------------------
// Energy

fn per_joint(v: Option<PyArrayLike1<'_, f64, AllowTypeChange>>) -> Option<Vec<f64>> {
    v.map(|a| a.as_array().to_vec())
}

/// The `vsa energy` configuration of these arguments, resolved (every default filled in).
#[allow(clippy::too_many_arguments)]
fn energy_config(
    model: &str,
    actuation: &str,
    index: &str,
    amplitude_rad: Option<Vec<f64>>,
    offset_rad: Option<Vec<f64>>,
    phase_rad: Option<Vec<f64>>,
    omega_rad_per_sec: Option<f64>,
    mass_kg: Option<Vec<f64>>,
    length_m: Option<Vec<f64>>,
    motor_inertia_kg_m2: Option<Vec<f64>>,
    damping_nm_s_per_rad: Option<Vec<f64>>,
    gravity_m_per_s2: Option<f64>,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
) -> PyResult<EnergyResolved> {
    let model = match model {
        "two-link" => ModelKind::TwoLink,
        "single-joint" => ModelKind::SingleJoint,
        other => {
            return Err(errors::config(
                "model",
                format!("model = {other:?}: expected \"two-link\" or \"single-joint\""),
            ));
        }
    };
    let actuation = match actuation {
        "sea" => ActuationKind::Sea,
        "pea" => ActuationKind::Pea,
        other => {
            return Err(errors::config(
                "actuation",
                format!("actuation = {other:?}: expected \"sea\" or \"pea\""),
            ));
        }
    };
    let index = match index {
        "j1" => IndexKind::J1,
        "j2" => IndexKind::J2,
        other => {
            return Err(errors::config(
                "index",
                format!("index = {other:?}: expected \"j1\" or \"j2\""),
            ));
        }
    };
    let cfg = EnergyConfig {
        model,
        actuation,
        index,
        amplitude_rad,
        offset_rad,
        phase_rad,
        omega_rad_per_sec,
        mass_kg,
        length_m,
        motor_inertia_kg_m2,
        damping_nm_s_per_rad,
        gravity_m_per_s2,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
        ..EnergyConfig::default()
    };
    cfg.resolve().map_err(|e| invalid(e, &[]))
}

/// The cycle of `res` and each joint's coefficients.
fn cycle(
    res: &EnergyResolved,
) -> Result<(Cycle, Vec<(SeaCoefficients, PeaCoefficients)>), EnergyError> {
    fn n<const N: usize>(
        res: &EnergyResolved,
    ) -> Result<(Cycle, Vec<(SeaCoefficients, PeaCoefficients)>), EnergyError> {
        let arm = point_mass_arm::<N>(
            core::array::from_fn(|j| res.mass_kg[j]),
            core::array::from_fn(|j| res.length_m[j]),
            core::array::from_fn(|j| res.damping_nm_s_per_rad[j]),
            res.gravity_m_per_s2,
        )?;
        let traj: [_; N] = core::array::from_fn(|j| res.trajectories[j]);
        let c = Cycle::sample(&arm, &traj)?;
        let coeffs = (0..N)
            .map(|j| c.coefficients(j, res.motor_inertia_kg_m2[j]))
            .collect::<Result<Vec<_>, _>>()?;
        Ok((c, coeffs))
    }
    match res.joints {
        1 => n::<1>(res),
        _ => n::<2>(res),
    }
}

/// The energy-optimal spring per joint of a periodic trajectory (D3.2.2 §3), as ``vsa energy``.
///
/// The cycle ``q_j = B_j + A_j sin(ωt + φ_j)`` is sampled on 2000 points through the arm's
/// inverse dynamics (eq. (62)-(63); ``f``, the exact ``ḟ``, the spectral ``f̈``), giving each
/// joint's cost coefficients (§3.2 ``A_S … H_S``, Table 1 ``A_P … N_P``). Then per joint:
///
/// - ``actuation="sea"``: the stiffness ``K̂`` in ``[k_min, k_max]`` minimizing ``J₁``
///   (every root of the cubic eq. (46) against the bounds) or ``J₂`` (eq. (48), the bounds by
///   eq. (49));
/// - ``actuation="pea"``: ``K̂, q̂_e`` minimizing ``J₁`` or ``J₂`` (Table 1 in closed form;
///   cases 1-3 of §3.2 by the exact minimum over the box's edges), the pre-load searched over
///   the joint's motion range widened by 3 rad.
///
/// ``J₁ = ∫(τ θ̇)² dt`` (eq. (36), W² s), ``J₂ = ∫τ² dt`` (eq. (37), N² m² s). The arm is point
/// masses at the link ends (``vsa energy``'s model, docs/energy.md).
///
/// Parameters
/// ----------
/// model : {"two-link", "single-joint"}, default "two-link"
///     Table 2's pick and place (§3.4.2: 0.34 and 0.135 kg, 0.1 m links, horizontal,
///     ``q₁ = 0.45 cos 4.5t + 1.5``, ``q₂ = 1.5 cos 4.5t + 0.1``) or one joint of eq. (62)-(63)
///     (0.135 kg at 0.1 m, 9.81 m/s², ``q = 0.5 sin 5t``).
/// actuation : {"sea", "pea"}, default "sea"
/// index : {"j1", "j2"}, default "j1"
///     The cost minimized.
/// amplitude_rad, offset_rad, phase_rad : array_like, shape (J,), optional
///     ``A_j``, ``B_j``, ``φ_j`` (rad); default the model's (Table 2's cosines are
///     ``φ = π/2``).
/// omega_rad_per_sec : float, optional
///     ``ω`` (rad/s), common to the joints; default the model's.
/// mass_kg, length_m, motor_inertia_kg_m2, damping_nm_s_per_rad : array_like, shape (J,), optional
///     Masses at the link ends (kg), link lengths (m), motor inertias ``J_m`` (kg m², default
///     1e-5), viscous damping (N m s/rad, default 0).
/// gravity_m_per_s2 : float, optional
///     Gravity in the arm's plane (m/s²); default 0 (two-link) or 9.81 (single joint).
/// k_min_nm_per_rad, k_max_nm_per_rad : float, default 1e-3, 100
///     The admissible stiffness (N m/rad).
///
/// Returns
/// -------
/// dict
///     Arrays of shape (J,), one entry per joint: ``stiffness_nm_per_rad`` (``K̂``),
///     ``preload_rad`` (``q̂_e``; NaN for the SEA), ``cost`` (at the optimum), ``cost_at_k_min``,
///     ``cost_at_k_max`` (PEA: the least over the pre-load range at that stiffness),
///     ``cost_rigid`` (SEA: ``K → ∞``; PEA: no spring), ``saving_vs_rigid``
///     (``1 − cost/cost_rigid``), ``preload_min_rad``, ``preload_max_rad`` (the PEA's pre-load
///     range; NaN for the SEA). Floats: ``saving_vs_rigid_total``
///     (``1 − Σ cost / Σ cost_rigid``, ``vsa energy``'s ``saving_vs_rigid``), ``period_secs``.
///     Strings: ``actuation``, ``index``.
///
/// Raises
/// ------
/// ConfigError
///     An unknown ``model``/``actuation``/``index``; a per-joint list of the wrong length, a
///     NaN, a value out of range (the message names the argument, the value and the range).
#[pyfunction]
#[pyo3(signature = (
    *,
    model = "two-link",
    actuation = "sea",
    index = "j1",
    amplitude_rad = None,
    offset_rad = None,
    phase_rad = None,
    omega_rad_per_sec = None,
    mass_kg = None,
    length_m = None,
    motor_inertia_kg_m2 = None,
    damping_nm_s_per_rad = None,
    gravity_m_per_s2 = None,
    k_min_nm_per_rad = 1e-3,
    k_max_nm_per_rad = 100.0
))]
#[allow(clippy::too_many_arguments)]
pub fn energy_optimum<'py>(
    py: Python<'py>,
    model: &str,
    actuation: &str,
    index: &str,
    amplitude_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    offset_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    phase_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    omega_rad_per_sec: Option<f64>,
    mass_kg: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    length_m: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    motor_inertia_kg_m2: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    damping_nm_s_per_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    gravity_m_per_s2: Option<f64>,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let res = energy_config(
        model,
        actuation,
        index,
        per_joint(amplitude_rad),
        per_joint(offset_rad),
        per_joint(phase_rad),
        omega_rad_per_sec,
        per_joint(mass_kg),
        per_joint(length_m),
        per_joint(motor_inertia_kg_m2),
        per_joint(damping_nm_s_per_rad),
        gravity_m_per_s2,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
    )?;
    let cfg = &res.config;
    let (act, cost) = (cfg.actuation, cost_of(cfg.index));
    let bounds = (cfg.k_min_nm_per_rad, cfg.k_max_nm_per_rad);
    let (period, answers, preload) = py
        .detach(|| {
            let (c, _) = cycle(&res)?;
            let mut answers = Vec::with_capacity(res.joints);
            let mut preload = Vec::with_capacity(res.joints);
            for j in 0..res.joints {
                let (a, _) = linear_optimum(&c, j, res.motor_inertia_kg_m2[j], act, cost, bounds)?;
                answers.push(a);
                preload.push(match act {
                    ActuationKind::Pea => {
                        let b = c.preload_bounds(j)?;
                        (b.q_e_min_rad, b.q_e_max_rad)
                    }
                    ActuationKind::Sea => (f64::NAN, f64::NAN),
                });
            }
            Ok::<_, EnergyError>((c.period_secs, answers, preload))
        })
        .map_err(energy_error)?;
    let col = |f: &dyn Fn(&vsa_cli::experiments::energy::JointAnswer) -> f64| {
        answers.iter().map(f).collect::<Vec<f64>>().into_pyarray(py)
    };
    let out = PyDict::new(py);
    out.set_item(
        "stiffness_nm_per_rad",
        col(&|a| a.optimal_stiffness_nm_per_rad),
    )?;
    out.set_item(
        "preload_rad",
        col(&|a| a.optimal_preload_rad.unwrap_or(f64::NAN)),
    )?;
    out.set_item("cost", col(&|a| a.cost_at_optimum))?;
    out.set_item("cost_at_k_min", col(&|a| a.cost_at_k_min))?;
    out.set_item("cost_at_k_max", col(&|a| a.cost_at_k_max))?;
    out.set_item("cost_rigid", col(&|a| a.cost_rigid))?;
    out.set_item("saving_vs_rigid", col(&|a| a.saving_vs_rigid))?;
    out.set_item(
        "preload_min_rad",
        preload
            .iter()
            .map(|p| p.0)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    out.set_item(
        "preload_max_rad",
        preload
            .iter()
            .map(|p| p.1)
            .collect::<Vec<_>>()
            .into_pyarray(py),
    )?;
    let best: f64 = answers.iter().map(|a| a.cost_at_optimum).sum();
    let rigid: f64 = answers.iter().map(|a| a.cost_rigid).sum();
    out.set_item(
        "saving_vs_rigid_total",
        if rigid > 0.0 { 1.0 - best / rigid } else { 0.0 },
    )?;
    out.set_item("period_secs", period)?;
    out.set_item(
        "actuation",
        match act {
            ActuationKind::Sea => "sea",
            ActuationKind::Pea => "pea",
        },
    )?;
    out.set_item(
        "index",
        match cfg.index {
            IndexKind::J1 => "j1",
            IndexKind::J2 => "j2",
        },
    )?;
    Ok(out)
}

/// A 1-D grid, every value finite and at least `min` (`strict`: above it).
fn grid(
    name: &str,
    a: &PyArrayLike1<'_, f64, AllowTypeChange>,
    min: f64,
    strict: bool,
) -> PyResult<Vec<f64>> {
    let v = a.as_array().to_vec();
    if v.is_empty() {
        return Err(errors::config(
            name,
            format!("{name} is empty: give at least one value"),
        ));
    }
    for (i, &x) in v.iter().enumerate() {
        let ok = x.is_finite() && if strict { x > min } else { x >= min };
        if !ok {
            let rel = if strict { ">" } else { "≥" };
            return Err(errors::config(
                name,
                format!("{name}[{i}] = {x} is out of range: must be a finite number {rel} {min}"),
            ));
        }
    }
    Ok(v)
}

/// The most cells of a cost map (joints × stiffness × pre-load values).
const MAX_MAP_CELLS: usize = 50_000_000;

/// The costs ``J₁`` and ``J₂`` of a cycle over a grid of springs (D3.2.2 §3.2, Table 1).
///
/// The cycle, its model and its coefficients are those of :func:`energy_optimum` (same
/// arguments, same defaults). Then, per joint:
///
/// - ``actuation="sea"``: ``J₁(K) = A_S/K⁴ + B_S/K³ + C_S/K² + D_S/K + E_S`` (eq. (36), (46))
///   and ``J₂(K) = F_S/K² + G_S/K + H_S`` (eq. (47)) at each ``K`` of
///   ``stiffness_nm_per_rad``;
/// - ``actuation="pea"``: ``J₁(K, q_e)`` and ``J₂(K, q_e)`` (Table 1's polynomials) at each
///   ``K`` of ``stiffness_nm_per_rad`` and each ``q_e`` of ``preload_rad``.
///
/// The map's minimum over a grid lies at the grid point nearest :func:`energy_optimum`'s
/// ``K̂`` (and ``q̂_e``) when the grid is fine enough and covers it.
///
/// Parameters
/// ----------
/// stiffness_nm_per_rad : array_like, shape (nK,)
///     Stiffness values ``K`` (N m/rad): ``> 0`` for the SEA, ``≥ 0`` for the PEA.
/// preload_rad : array_like, shape (nE,), optional
///     Pre-load values ``q_e`` (rad); required for the PEA, refused for the SEA.
/// actuation : {"sea", "pea"}, default "sea"
/// model, amplitude_rad, …, gravity_m_per_s2
///     As :func:`energy_optimum`.
///
/// Returns
/// -------
/// dict
///     ``j1`` (W² s) and ``j2`` (N² m² s): shape (J, nK) for the SEA, (J, nK, nE) for the PEA,
///     ``[j, i, l]`` at joint ``j``, ``stiffness_nm_per_rad[i]``, ``preload_rad[l]``;
///     ``stiffness_nm_per_rad`` (nK,) and ``preload_rad`` (nE,; PEA only), the axes;
///     ``cost_rigid_j1``, ``cost_rigid_j2`` (J,), the rigid actuator's costs (SEA ``K → ∞``:
///     ``E_S``, ``H_S``; PEA no spring: ``A_P``, ``N_P``); ``period_secs``.
///
/// Raises
/// ------
/// ConfigError
///     An empty grid, a NaN or out-of-range grid value (its index is named), a grid of more
///     than 5e7 cells, a missing or unexpected ``preload_rad``, and what
///     :func:`energy_optimum` refuses.
#[pyfunction]
#[pyo3(signature = (
    stiffness_nm_per_rad,
    preload_rad = None,
    *,
    actuation = "sea",
    model = "two-link",
    amplitude_rad = None,
    offset_rad = None,
    phase_rad = None,
    omega_rad_per_sec = None,
    mass_kg = None,
    length_m = None,
    motor_inertia_kg_m2 = None,
    damping_nm_s_per_rad = None,
    gravity_m_per_s2 = None
))]
#[allow(clippy::too_many_arguments)]
pub fn energy_cost_map<'py>(
    py: Python<'py>,
    stiffness_nm_per_rad: PyArrayLike1<'py, f64, AllowTypeChange>,
    preload_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    actuation: &str,
    model: &str,
    amplitude_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    offset_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    phase_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    omega_rad_per_sec: Option<f64>,
    mass_kg: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    length_m: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    motor_inertia_kg_m2: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    damping_nm_s_per_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    gravity_m_per_s2: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let res = energy_config(
        model,
        actuation,
        "j1",
        per_joint(amplitude_rad),
        per_joint(offset_rad),
        per_joint(phase_rad),
        omega_rad_per_sec,
        per_joint(mass_kg),
        per_joint(length_m),
        per_joint(motor_inertia_kg_m2),
        per_joint(damping_nm_s_per_rad),
        gravity_m_per_s2,
        EnergyConfig::default().k_min_nm_per_rad,
        EnergyConfig::default().k_max_nm_per_rad,
    )?;
    let pea = res.config.actuation == ActuationKind::Pea;
    let ks = grid("stiffness_nm_per_rad", &stiffness_nm_per_rad, 0.0, !pea)?;
    let es = match (&preload_rad, pea) {
        (Some(p), true) => grid("preload_rad", p, f64::NEG_INFINITY, false)?,
        (None, true) => {
            return Err(errors::config(
                "preload_rad",
                "preload_rad is missing: the PEA's map is over stiffness and pre-load",
            ));
        }
        (Some(_), false) => {
            return Err(errors::config(
                "preload_rad",
                "preload_rad is given for actuation = \"sea\": the SEA has no pre-load",
            ));
        }
        (None, false) => vec![],
    };
    let joints = res.joints;
    let cells = joints
        .saturating_mul(ks.len())
        .saturating_mul(es.len().max(1));
    if cells > MAX_MAP_CELLS {
        return Err(errors::config(
            "stiffness_nm_per_rad",
            format!("the map has {cells} cells: at most {MAX_MAP_CELLS}"),
        ));
    }
    let out = PyDict::new(py);
    let (period, coeffs) = py
        .detach(|| cycle(&res).map(|(c, k)| (c.period_secs, k)))
        .map_err(energy_error)?;
    if pea {
        let (j1, j2) = py.detach(|| {
            let shape = (joints, ks.len(), es.len());
            let j1 = Array3::from_shape_fn(shape, |(j, i, l)| coeffs[j].1.j1(ks[i], es[l]));
            let j2 = Array3::from_shape_fn(shape, |(j, i, l)| coeffs[j].1.j2(ks[i], es[l]));
            (j1, j2)
        });
        out.set_item("j1", j1.into_pyarray(py))?;
        out.set_item("j2", j2.into_pyarray(py))?;
        rigid_costs(&out, coeffs.iter().map(|c| (c.1.a_p, c.1.n_p)))?;
        out.set_item("preload_rad", Array1::from(es).into_pyarray(py))?;
    } else {
        let (j1, j2) = py.detach(|| {
            let shape = (joints, ks.len());
            let j1 = Array2::from_shape_fn(shape, |(j, i)| coeffs[j].0.j1(ks[i]));
            let j2 = Array2::from_shape_fn(shape, |(j, i)| coeffs[j].0.j2(ks[i]));
            (j1, j2)
        });
        out.set_item("j1", j1.into_pyarray(py))?;
        out.set_item("j2", j2.into_pyarray(py))?;
        rigid_costs(&out, coeffs.iter().map(|c| (c.0.e_s, c.0.h_s)))?;
    }
    out.set_item("stiffness_nm_per_rad", Array1::from(ks).into_pyarray(py))?;
    out.set_item("period_secs", period)?;
    Ok(out)
}

/// `cost_rigid_j1`, `cost_rigid_j2` of a cost map: the rigid actuator's `(J₁, J₂)` per joint.
fn rigid_costs(out: &Bound<'_, PyDict>, costs: impl Iterator<Item = (f64, f64)>) -> PyResult<()> {
    let (j1, j2): (Vec<f64>, Vec<f64>) = costs.unzip();
    out.set_item("cost_rigid_j1", j1.into_pyarray(out.py()))?;
    out.set_item("cost_rigid_j2", j2.into_pyarray(out.py()))?;
    Ok(())
}

/// The single-joint closed forms of D3.2.2 §3.4.1, for ``q = B + A sin ωt`` on the joint
/// ``f = M q̈ + c q̇ + mgL cos q`` (eq. (62)-(63)).
///
/// - PEA, ``J₁``: ``K̂ = ω²M + 8mgL J₂(A) sin B / A²``,
///   ``q̂_e = B + 2mgL A J₁(A) cos B / (A² K̂)`` (as printed);
/// - PEA, ``J₂``, **corrected**: ``K̂ = ω²M + 2mgL J₁(A) sin B / A``,
///   ``q̂_e = B + mgL J₀(A) cos B / K̂`` (the paper prints ``A²ω²M`` in the last
///   denominator, docs/energy.md);
/// - the small-amplitude PEA stiffness ``ω²M + mgL sin B`` (both costs) and, with
///   ``motor_inertia_kg_m2``, the SEA ``J₂`` one ``M J_m ω²/(M + J_m)`` (for ``B = 0``,
///   ``c = 0``).
///
/// ``J_n`` are Bessel functions of the first kind. The damping ``c`` does not enter.
///
/// Parameters
/// ----------
/// amplitude_rad, offset_rad, omega_rad_per_sec : float
///     ``A > 0`` (rad), ``B`` (rad), ``ω > 0`` (rad/s).
/// inertia_kg_m2 : float
///     ``M > 0`` (kg m²).
/// mgl_nm : float
///     ``mgL`` (N m), the gravity torque's amplitude.
/// damping_nm_s_per_rad : float, default 0
///     ``c ≥ 0`` (checked only).
/// motor_inertia_kg_m2 : float, optional
///     ``J_m > 0`` (kg m²) for the SEA small-amplitude stiffness.
///
/// Returns
/// -------
/// dict[str, float]
///     ``pea_j1_stiffness_nm_per_rad``, ``pea_j1_preload_rad``, ``pea_j2_stiffness_nm_per_rad``,
///     ``pea_j2_preload_rad``, ``pea_small_amplitude_stiffness_nm_per_rad`` and, with
///     ``motor_inertia_kg_m2``, ``sea_j2_small_amplitude_stiffness_nm_per_rad``.
///
/// Raises
/// ------
/// ConfigError
///     A value out of range (named).
#[pyfunction]
#[pyo3(signature = (
    amplitude_rad,
    offset_rad,
    omega_rad_per_sec,
    *,
    inertia_kg_m2,
    mgl_nm,
    damping_nm_s_per_rad = 0.0,
    motor_inertia_kg_m2 = None
))]
#[allow(clippy::too_many_arguments)]
pub fn energy_closed_forms<'py>(
    py: Python<'py>,
    amplitude_rad: f64,
    offset_rad: f64,
    omega_rad_per_sec: f64,
    inertia_kg_m2: f64,
    mgl_nm: f64,
    damping_nm_s_per_rad: f64,
    motor_inertia_kg_m2: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let joint = SingleJoint {
        inertia_kg_m2,
        mgl_nm,
        damping_nm_s_per_rad,
    };
    let t = Sinusoid {
        offset_rad,
        amplitude_rad,
        omega_rad_per_sec,
        phase_rad: 0.0,
    };
    let j1 = pea_j1_single_joint(&joint, &t).map_err(errors::from_config)?;
    let j2 = pea_j2_single_joint(&joint, &t).map_err(errors::from_config)?;
    let small = pea_small_amplitude_stiffness(&joint, &t).map_err(errors::from_config)?;
    let out = PyDict::new(py);
    out.set_item("pea_j1_stiffness_nm_per_rad", j1.stiffness_nm_per_rad)?;
    out.set_item("pea_j1_preload_rad", j1.preload_rad)?;
    out.set_item("pea_j2_stiffness_nm_per_rad", j2.stiffness_nm_per_rad)?;
    out.set_item("pea_j2_preload_rad", j2.preload_rad)?;
    out.set_item("pea_small_amplitude_stiffness_nm_per_rad", small)?;
    if let Some(jm) = motor_inertia_kg_m2 {
        let k = sea_j2_small_amplitude_stiffness(&joint, jm, omega_rad_per_sec)
            .map_err(errors::from_config)?;
        out.set_item("sea_j2_small_amplitude_stiffness_nm_per_rad", k)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// Throw

/// The plan of one arm as a dict of arrays.
fn plan_dict<'py>(
    py: Python<'py>,
    plan: &Plan,
    arm: &vsa_core::control::throw::arm::ThrowArm,
    h: f64,
    n: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let r = &plan.report;
    d.set_item("distance_m", r.distance_m)?;
    d.set_item("refined_distance_m", r.refined_distance_m)?;
    d.set_item(
        "accurate",
        (r.refined_distance_m - r.distance_m).abs()
            <= FIDELITY_TOLERANCE * r.distance_m.abs().max(1.0),
    )?;
    d.set_item("iterations", r.report.iterations)?;
    d.set_item("total_iterations", r.total_iterations)?;
    d.set_item("starts", r.starts)?;
    d.set_item("rejected", r.rejected)?;
    d.set_item(
        "converged",
        matches!(r.report.stop, Stop::ConvergedCost | Stop::ConvergedGradient),
    )?;
    d.set_item("stop", stop_label(&r.report.stop))?;
    d.set_item("start", start_label(&r.start))?;
    d.set_item("cost", r.report.cost)?;
    d.set_item(
        "projected_gradient_relative",
        r.report.projected_gradient_relative,
    )?;
    d.set_item("max_omega_h", plan.max_omega_h)?;
    d.set_item("preset_rad", plan.preset_rad)?;
    let t = Array1::from_shape_fn(n + 1, |k| k as f64 * h);
    d.set_item("time_secs", t.into_pyarray(py))?;
    let link = |c: usize| Array2::from_shape_fn((n + 1, 2), |(k, j)| plan.link(k)[c + j]);
    d.set_item("link_position_rad", link(0).into_pyarray(py))?;
    d.set_item("link_speed_rad_per_sec", link(2).into_pyarray(py))?;
    let nu = plan.u.len() / n.max(1);
    let u = Array2::from_shape_fn((n, nu), |(k, i)| plan.u[k * nu + i]);
    d.set_item("commands", u.into_pyarray(py))?;
    if plan.variant != ThrowVariant::Rigid {
        // x = [q₁, q₂, q̇₁, q̇₂, r₁, ṙ₁, d₁, ḋ₁, r₂, ṙ₂, d₂, ḋ₂].
        let s = |k: usize, i: usize| plan.x[k * 12 + i];
        let eq = Array2::from_shape_fn((n + 1, 2), |(k, j)| s(k, 4 + 4 * j));
        let pre = Array2::from_shape_fn((n + 1, 2), |(k, j)| s(k, 6 + 4 * j));
        let motor = Array3::from_shape_fn((n + 1, 2, 2), |(k, j, i)| {
            let (r, p) = (s(k, 4 + 4 * j), s(k, 6 + 4 * j));
            if i == 0 { r + p } else { r - p }
        });
        let motor_speed = Array3::from_shape_fn((n + 1, 2, 2), |(k, j, i)| {
            let (r, p) = (s(k, 5 + 4 * j), s(k, 7 + 4 * j));
            if i == 0 { r + p } else { r - p }
        });
        let stiff = Array2::from_shape_fn((n + 1, 2), |(k, j)| {
            arm.spring
                .stiffness(s(k, j) - s(k, 4 + 4 * j), s(k, 6 + 4 * j).max(0.0))
        });
        let torque = Array2::from_shape_fn((n + 1, 2), |(k, j)| {
            arm.spring
                .torque(s(k, j) - s(k, 4 + 4 * j), s(k, 6 + 4 * j).max(0.0))
        });
        d.set_item("equilibrium_rad", eq.into_pyarray(py))?;
        d.set_item("preset_trajectory_rad", pre.into_pyarray(py))?;
        d.set_item("motor_rad", motor.into_pyarray(py))?;
        d.set_item("motor_speed_rad_per_sec", motor_speed.into_pyarray(py))?;
        d.set_item("stiffness_nm_per_rad", stiff.into_pyarray(py))?;
        d.set_item("spring_torque_nm", torque.into_pyarray(py))?;
    }
    Ok(d)
}

/// Plan the farthest throw of Braun et al. §VII with two qbmoves, as ``vsa throw`` plans it
/// (docs/throw.md, docs/throw-cli.md), without executing it.
///
/// The two-link arm in the vertical plane (qbmove springs of D3.2.2 eq. (87); equilibrium
/// ``r`` and preset ``d`` per joint embedded as servos, eq. (27)-(29), (39), the corrected
/// eq. (40)) releases the ball at ``T = horizon_secs``; the cost is eq. (48): ``−d`` (the
/// ballistic distance) plus ``½ε‖u‖²dt`` (plus ``½w‖F‖²dt`` and the soft deflection limit).
/// Each arm is a multi-start box-constrained iLQR (``plan_vsa`` / ``plan_rigid``):
///
/// - ``"sea"``: the presets frozen, planned at each of ``sea_presets_rad`` (three equilibrium
///   guesses each), the best kept (among the plans within RK4's stability bound);
/// - ``"vsa"``: preset guesses ``d_max/2`` and ``d_max`` (three guesses each) plus a warm start
///   from the best SEA plan when ``"sea"`` is planned;
/// - ``"rigid"``: ``q = m`` under the motors' speed bound (§VII-C-4).
///
/// A start's plan is kept only if its distance re-simulated at a quarter of the control period
/// is within 1 %. The call is deterministic. With the defaults it takes about 50 s in a debug
/// build (20 s release); ``variants=["rigid"]`` takes well under a second.
///
/// Parameters
/// ----------
/// variants : sequence of {"vsa", "sea", "rigid"}, optional
///     The arms to plan; default all three.
/// sea_presets_rad : array_like, shape (P,), optional
///     The SEA's presets (rad), each in ``[0, preset_max_rad]``; default 5 evenly spaced.
/// horizon_secs : float, default 1.0
///     The release time ``T`` (s), in ``(0, 10]``.
/// steps : int, default 200
///     Control periods in ``T``; at least ``⌈T·ω_max/2.8⌉`` (124 for the default arm).
/// max_iterations : int, default 200
///     iLQR iterations per start.
/// epsilon, effort_weight : float, default 1e-6, 0
///     ``ε`` and ``w`` of eq. (48).
/// deflection_limit_rad : float, optional
///     A soft limit on the springs' deflection ``|q − r|`` (rad), weight ``deflection_weight``
///     (default 1e7 per rad² s).
/// bandwidth : {"bound", "per-coordinate", "paper", "fixed"}, default "bound"
///     How ``α_r``, ``α_d`` are chosen: ``preset_speed_share`` (0.2) of the motor speed to the
///     preset; the whole speed to each; the paper's 25 and 15 s⁻¹; or
///     ``equilibrium_alpha_per_sec``, ``preset_alpha_per_sec``.
/// upper_length_m, elbow_mass_kg, elbow_inertia_kg_m2, forearm_length_m, forearm_mass_kg,
/// ball_mass_kg, damping_nm_s_per_rad, gravity_m_per_s2, base_angle_rad, shoulder_height_m : float
///     The arm (0.10 m, 0.6 kg, 0.001 kg m², 0.15 m, 0.05 kg, 0.06 kg, 0, 9.81 m/s², −π/2,
///     1.0 m); ``base_angle_rad=None`` is −π/2 (the arm hangs at ``q = 0``).
/// spring_a_per_rad, spring_k_nm, spring_m_nm_per_rad, preset_max_rad : float
///     The eq. (87) spring (6.7328 1/rad, 0.0222 N m, 0.5 N m/rad) and the preset range
///     (0.5752 rad).
/// motor_limit_rad, motor_speed_max_rad_per_sec : float
///     Each motor's range ``±2.876`` rad and speed limit 8 rad/s.
///
/// Returns
/// -------
/// dict
///     ``"vsa"``, ``"sea"`` (the best preset), ``"rigid"`` for the arms planned, each a dict:
///     ``distance_m`` (planned, signed, forward positive), ``refined_distance_m``,
///     ``accurate``, ``iterations`` (the best start's), ``total_iterations``, ``starts``,
///     ``rejected``, ``converged``, ``stop``, ``start``, ``cost``,
///     ``projected_gradient_relative``, ``max_omega_h``, ``preset_rad`` (the SEA's, else
///     None); arrays ``time_secs`` (N+1,), ``link_position_rad`` and
///     ``link_speed_rad_per_sec`` (N+1, 2), ``commands`` (N, 4) ``[r₁*, d₁*, r₂*, d₂*]`` or
///     (N, 2) for the rigid arm; for the VSA and SEA also ``equilibrium_rad``,
///     ``preset_trajectory_rad``, ``stiffness_nm_per_rad`` (the spring's ``∂τ/∂φ`` at the
///     planned deflection and preset), ``spring_torque_nm`` (N+1, 2), ``motor_rad`` and
///     ``motor_speed_rad_per_sec`` (N+1, 2, 2), ``[k, j, i]`` motor ``i`` of joint ``j``,
///     ``m₁,₂ = r ± d``. Also ``release_time_secs``, ``sea_presets`` (per preset:
///     ``preset_rad``, ``distance_m``, ``iterations``, ``stop``, ``max_omega_h``) and
///     ``progress`` (per start: ``variant``, ``preset_rad``, ``start``, ``iterations``,
///     ``cost``, ``stop``, ``distance_m``, ``refined_distance_m``, ``accurate``), and
///     ``bandwidths`` (``equilibrium_per_sec``, ``preset_per_sec``,
///     ``motor_speed_bound_rad_per_sec``).
///
/// Raises
/// ------
/// ConfigError
///     A value out of range, an unknown variant or bandwidth, too few steps for RK4's
///     stability bound (named).
/// ConvergenceError
///     No start of the VSA or rigid arm passes the refinement check (``field="steps"``:
///     more steps are needed).
/// DivergedError
///     No start gave a finite distance.
#[pyfunction]
#[pyo3(signature = (
    *,
    variants = None,
    sea_presets_rad = None,
    horizon_secs = 1.0,
    steps = 200,
    max_iterations = 200,
    epsilon = 1e-6,
    effort_weight = 0.0,
    deflection_limit_rad = None,
    deflection_weight = 1e7,
    bandwidth = "bound",
    preset_speed_share = 0.2,
    equilibrium_alpha_per_sec = 25.0,
    preset_alpha_per_sec = 15.0,
    upper_length_m = 0.1,
    elbow_mass_kg = 0.6,
    elbow_inertia_kg_m2 = 0.001,
    forearm_length_m = 0.15,
    forearm_mass_kg = 0.05,
    ball_mass_kg = 0.06,
    damping_nm_s_per_rad = 0.0,
    gravity_m_per_s2 = 9.81,
    base_angle_rad = None,
    shoulder_height_m = 1.0,
    spring_a_per_rad = 6.7328,
    spring_k_nm = 0.0222,
    spring_m_nm_per_rad = 0.5,
    preset_max_rad = 0.5752427954571154,
    motor_limit_rad = 2.8762139772855773,
    motor_speed_max_rad_per_sec = 8.0
))]
#[allow(clippy::too_many_arguments)]
pub fn plan_throw<'py>(
    py: Python<'py>,
    variants: Option<Vec<String>>,
    sea_presets_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    horizon_secs: f64,
    steps: usize,
    max_iterations: usize,
    epsilon: f64,
    effort_weight: f64,
    deflection_limit_rad: Option<f64>,
    deflection_weight: f64,
    bandwidth: &str,
    preset_speed_share: f64,
    equilibrium_alpha_per_sec: f64,
    preset_alpha_per_sec: f64,
    upper_length_m: f64,
    elbow_mass_kg: f64,
    elbow_inertia_kg_m2: f64,
    forearm_length_m: f64,
    forearm_mass_kg: f64,
    ball_mass_kg: f64,
    damping_nm_s_per_rad: f64,
    gravity_m_per_s2: f64,
    base_angle_rad: Option<f64>,
    shoulder_height_m: f64,
    spring_a_per_rad: f64,
    spring_k_nm: f64,
    spring_m_nm_per_rad: f64,
    preset_max_rad: f64,
    motor_limit_rad: f64,
    motor_speed_max_rad_per_sec: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let variants = variants.unwrap_or_else(|| vec!["vsa".into(), "sea".into(), "rigid".into()]);
    let mut vs = Vec::with_capacity(variants.len());
    for v in &variants {
        vs.push(match v.as_str() {
            "vsa" => ThrowVariant::Vsa,
            "sea" => ThrowVariant::Sea,
            "rigid" => ThrowVariant::Rigid,
            other => {
                return Err(errors::config(
                    "variants",
                    format!("variants has {other:?}: expected \"vsa\", \"sea\" or \"rigid\""),
                ));
            }
        });
    }
    if vs.is_empty() {
        return Err(errors::config(
            "variants",
            "variants is empty: plan at least one of \"vsa\", \"sea\", \"rigid\"",
        ));
    }
    let bandwidth = match bandwidth {
        "bound" => BandwidthKind::Bound,
        "per-coordinate" => BandwidthKind::PerCoordinate,
        "paper" => BandwidthKind::Paper,
        "fixed" => BandwidthKind::Fixed,
        other => {
            return Err(errors::config(
                "bandwidth",
                format!(
                    "bandwidth = {other:?}: expected \"bound\", \"per-coordinate\", \"paper\" or \"fixed\""
                ),
            ));
        }
    };
    let cfg = ThrowConfig {
        upper_length_m,
        elbow_mass_kg,
        elbow_inertia_kg_m2,
        forearm_length_m,
        forearm_mass_kg,
        ball_mass_kg,
        damping_nm_s_per_rad,
        gravity_m_per_s2,
        base_angle_rad: base_angle_rad.unwrap_or(-std::f64::consts::FRAC_PI_2),
        shoulder_height_m,
        spring_a_per_rad,
        spring_k_nm,
        spring_m_nm_per_rad,
        preset_max_rad,
        motor_limit_rad,
        motor_speed_max_rad_per_sec,
        bandwidth,
        preset_speed_share,
        equilibrium_alpha_per_sec,
        preset_alpha_per_sec,
        horizon_secs,
        steps,
        epsilon,
        effort_weight,
        deflection_limit_rad,
        deflection_weight,
        max_iterations,
        sea_presets: sea_presets_rad.map(|a| a.as_array().to_vec()),
        variants: vs,
        ..ThrowConfig::default()
    };
    let res = cfg
        .resolve()
        .map_err(|e| invalid(e, &[("sea_presets", "sea_presets_rad")]))?;
    let stop = AtomicBool::new(false);
    let mut progress = Vec::new();
    let (plans, sea) = py
        .detach(|| plan_all(&res, &stop, &mut progress, &mut |_| {}))
        .map_err(throw_error)?;
    let n = res.config.steps;
    let h = res.h_secs();
    let out = PyDict::new(py);
    for p in &plans {
        out.set_item(p.variant.name(), plan_dict(py, p, &res.arm, h, n)?)?;
    }
    let presets = PyList::empty(py);
    for p in &sea {
        let d = PyDict::new(py);
        d.set_item("preset_rad", p.preset_rad)?;
        d.set_item("distance_m", p.report.distance_m)?;
        d.set_item("iterations", p.report.report.iterations)?;
        d.set_item("stop", stop_label(&p.report.report.stop))?;
        d.set_item("max_omega_h", p.max_omega_h)?;
        presets.append(d)?;
    }
    out.set_item("sea_presets", presets)?;
    let prog = PyList::empty(py);
    for s in &progress {
        let d = PyDict::new(py);
        d.set_item("variant", s.variant)?;
        d.set_item("preset_rad", s.preset_rad)?;
        d.set_item("index", s.index)?;
        d.set_item("start", s.start.as_str())?;
        d.set_item("iterations", s.iterations)?;
        d.set_item("cost", s.cost)?;
        d.set_item("stop", s.stop.as_str())?;
        d.set_item("distance_m", s.distance_m)?;
        d.set_item("refined_distance_m", s.refined_distance_m)?;
        d.set_item("accurate", s.accurate)?;
        prog.append(d)?;
    }
    out.set_item("progress", prog)?;
    let bw = PyDict::new(py);
    bw.set_item("equilibrium_per_sec", res.bandwidths.equilibrium_per_sec)?;
    bw.set_item("preset_per_sec", res.bandwidths.preset_per_sec)?;
    bw.set_item(
        "motor_speed_bound_rad_per_sec",
        res.motor_speed_bound_rad_per_sec,
    )?;
    out.set_item("bandwidths", bw)?;
    out.set_item("release_time_secs", res.config.horizon_secs)?;
    out.set_item("steps", n)?;
    Ok(out)
}
