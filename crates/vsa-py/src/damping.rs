//! `vsa.simulate_damping_batch`: the damping experiment of D3.2.2 §2.4.1 over many impulses at
//! once ([`vsa_sim::batch::DampingBatch`]: members advanced in lock-step over arrays, chunks
//! over all cores, each member bit for bit what `vsa damp` gives for its impulse).

use numpy::{AllowTypeChange, IntoPyArray, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vsa_sim::batch::{BatchLaw, DampingBatch, DampingBatchError};

use crate::errors::{self, Kind};

fn batch_error(e: DampingBatchError) -> PyErr {
    let field = e.field().to_owned();
    match &e {
        DampingBatchError::Sim(s) => errors::error(
            Kind::from(vsa_core::hal::Error::kind(s)),
            Some(&field),
            e.to_string(),
        ),
        _ => errors::config(&field, e.to_string()),
    }
}

/// Simulate the damping experiment (D3.2.2 §2.4.1) for every impulse, in Rust, in parallel.
///
/// The joint ``I q̈ = −k(q − θ) − b q̇`` at rest at ``θ = 0`` is hit by ``impulse_nm_s`` at
/// ``impact_at_secs``; the law (eq. (23) for ``"switching"``) sets the stiffness each tick of
/// ``dt_secs``, RK4 integrates, and the settling time into ``|q| ≤ 0.05`` rad is measured from
/// the impact. Each member equals ``vsa damp --law LAW --impulse X --rate 1/dt`` bit for bit.
///
/// Parameters
/// ----------
/// impulse_nm_s : array_like, shape (N,)
///     The impulses (N m s); the paper's is 0.0683.
/// law : {"switching", "anticipated", "kmin", "kmax"}, default "switching"
///     The stiffness law (``"anticipated"`` with ``vsa damp``'s horizon for an instant
///     stiffness actuator, 0 s: the same as ``"switching"``).
/// inertia_kg_m2, k_min_nm_per_rad, k_max_nm_per_rad, damping_nm_s_per_rad : float
///     The joint (the paper's 0.00326 kg m², 0.3 and 1.0 N m/rad, 0.01 N m s/rad).
/// impact_at_secs : float, default 0.2
///     When the impulse hits (s).
/// duration_secs : float, default 5.0
///     Simulated time (s), a whole number of steps.
/// dt_secs : float, default 1e-3
///     Control period and integration step (s).
///
/// Returns
/// -------
/// dict[str, numpy.ndarray]
///     Each of shape (N,): ``settling_time_secs`` (float64; NaN where a member does not
///     settle), ``peak_deflection_rad``, ``residual_energy_j`` (float64),
///     ``stiffness_switches`` (int64) and ``impulse_nm_s`` (the input).
///
/// Raises
/// ------
/// ConfigError
///     A NaN or infinite impulse (its index is named), a parameter out of range, a step the
///     RK4 stability bound refuses, a duration that is not a whole number of steps.
#[pyfunction]
#[pyo3(signature = (
    impulse_nm_s,
    *,
    law = "switching",
    inertia_kg_m2 = 0.00326,
    k_min_nm_per_rad = 0.3,
    k_max_nm_per_rad = 1.0,
    damping_nm_s_per_rad = 0.01,
    impact_at_secs = 0.2,
    duration_secs = 5.0,
    dt_secs = 1e-3
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_damping_batch<'py>(
    py: Python<'py>,
    impulse_nm_s: PyArrayLike1<'py, f64, AllowTypeChange>,
    law: &str,
    inertia_kg_m2: f64,
    k_min_nm_per_rad: f64,
    k_max_nm_per_rad: f64,
    damping_nm_s_per_rad: f64,
    impact_at_secs: f64,
    duration_secs: f64,
    dt_secs: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let impulses: Vec<f64> = impulse_nm_s.as_array().to_vec();
    let batch = DampingBatch {
        law: BatchLaw::from_name(law).map_err(batch_error)?,
        inertia_kg_m2,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
        damping_nm_s_per_rad,
        impact_at_secs,
        duration_secs,
        dt_secs,
    };
    let r = py.detach(|| batch.run(&impulses)).map_err(batch_error)?;
    let out = PyDict::new(py);
    out.set_item("settling_time_secs", r.settling_time_secs.into_pyarray(py))?;
    out.set_item(
        "peak_deflection_rad",
        r.peak_deflection_rad.into_pyarray(py),
    )?;
    out.set_item("residual_energy_j", r.residual_energy_j.into_pyarray(py))?;
    let switches: Vec<i64> = r.stiffness_switches.iter().map(|&s| i64::from(s)).collect();
    out.set_item("stiffness_switches", switches.into_pyarray(py))?;
    out.set_item("impulse_nm_s", impulses.into_pyarray(py))?;
    Ok(out)
}
