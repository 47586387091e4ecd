//! Bindings of models and simulation: the springs of D3.2.2 (the linear VSA of eq. (2), the
//! qbmove of eq. (87)), the 1-DoF joint of eq. (1) with `n = 1`, the planar arm of eq. (1)-(2)
//! (1 to 3 links), and `vsa.simulate` / `vsa.simulate_batch`: the core's plant
//! ([`vsa_core::model::plant::VsaPlant`], RK4) open loop under per-step inputs, or closed loop
//! under the damping law of eq. (23) (and its anticipated variant, §2.4.2) through the core's
//! tick loop ([`vsa_core::run::run`]) on the simulator ([`vsa_sim::Sim`]), as `vsa damp` runs it.

use std::sync::atomic::AtomicBool;

use numpy::ndarray::{ArrayD, ArrayViewD, Dimension, IxDyn};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyList, PySequence, PyTuple};
use rayon::prelude::*;
use vsa_core::ConfigError;
use vsa_core::control::damping::{AnticipatedDamping, ConstantStiffness, DampingLaw};
use vsa_core::control::{JointController, PerJoint};
use vsa_core::disturbance::{DisturbanceKind, Impact};
use vsa_core::error::{Allowed, non_negative, positive};
use vsa_core::hal::{JointCommand, JointState};
use vsa_core::integrate::check_step;
use vsa_core::model::actuation::Actuation;
use vsa_core::model::arm::{Link as CoreLink, PlanarArm};
use vsa_core::model::joint::{JointParams, JointTarget, target_for};
use vsa_core::model::links::{LinkDynamics, LinkState};
use vsa_core::model::plant::VsaPlant;
use vsa_core::model::spring::{
    LinearSpring as CoreLinear, QbmoveSpring as CoreQbmove, Spring, SpringModel,
};
use vsa_core::run::{Observer, RunError, RunSpec, StopReason, Tick};
use vsa_sim::{Plant, Sim, SimConfig, SimError};

use crate::errors::{self, Kind};

/// The largest number of links an [`Arm`] has (the core's `Arm{1,2,3}Model`).
const MAX_LINKS: usize = 3;

// ---------------------------------------------------------------------------------------------
// Array helpers
// ---------------------------------------------------------------------------------------------

/// `obj` as a float64 array (any shape), every entry finite; errors name `name`.
fn array_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<ArrayD<f64>> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> = obj.extract().map_err(|e| {
        errors::config(
            name,
            format!("{name} must be an array of numbers (float64): {e}"),
        )
    })?;
    let a = a.as_array().to_owned();
    check_finite(name, &a.view())?;
    Ok(a)
}

fn check_finite(name: &str, a: &ArrayViewD<'_, f64>) -> PyResult<()> {
    for (idx, &x) in a.indexed_iter() {
        if !x.is_finite() {
            let at: Vec<String> = idx.slice().iter().map(|i| i.to_string()).collect();
            return Err(errors::config(
                name,
                format!(
                    "{name}[{}] = {x} is not finite: every entry must be a finite number",
                    at.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

/// A shape as Python prints it.
fn shape_str(s: &[usize]) -> String {
    match s {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Evaluate `f` elementwise over the arguments broadcast together (numpy's rules); a float
/// when every argument is a scalar.
fn broadcast_map<'py>(
    py: Python<'py>,
    args: &[(&str, &Bound<'py, PyAny>)],
    f: impl Fn(&[f64]) -> f64,
) -> PyResult<Bound<'py, PyAny>> {
    let arrays: Vec<ArrayD<f64>> = args
        .iter()
        .map(|(n, o)| array_arg(n, o))
        .collect::<PyResult<_>>()?;
    let ndim = arrays.iter().map(|a| a.ndim()).max().unwrap_or(0);
    let mut shape = vec![1usize; ndim];
    for ((name, _), a) in args.iter().zip(&arrays) {
        let off = ndim - a.ndim();
        for (k, &d) in a.shape().iter().enumerate() {
            let s = &mut shape[off + k];
            if *s == 1 {
                *s = d;
            } else if d != 1 && d != *s {
                return Err(errors::config(
                    name,
                    format!(
                        "{name} has shape {}, which does not broadcast with the other arguments' {}",
                        shape_str(a.shape()),
                        shape_str(&shape)
                    ),
                ));
            }
        }
    }
    let views: Vec<ArrayViewD<'_, f64>> = arrays
        .iter()
        .map(|a| {
            a.broadcast(IxDyn(&shape))
                .ok_or_else(|| errors::config(args[0].0, "the arguments do not broadcast"))
        })
        .collect::<PyResult<_>>()?;
    let mut out = ArrayD::<f64>::zeros(IxDyn(&shape));
    let mut buf = vec![0.0; views.len()];
    for (idx, o) in out.indexed_iter_mut() {
        for (b, v) in buf.iter_mut().zip(&views) {
            *b = v[&idx];
        }
        *o = f(&buf);
    }
    if ndim == 0 {
        let v = out.iter().next().copied().unwrap_or(f64::NAN);
        return Ok(PyFloat::new(py, v).into_any());
    }
    Ok(out.into_pyarray(py).into_any())
}

/// A float or a sequence of `n` floats (one per joint), each finite.
fn per_joint(name: &str, obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if let Ok(v) = obj.extract::<f64>() {
        if !v.is_finite() {
            return Err(errors::config(
                name,
                format!("{name} = {v} is not finite: must be a finite number"),
            ));
        }
        return Ok(vec![v; n]);
    }
    let a = array_arg(name, obj)?;
    if a.ndim() != 1 || a.len() != n {
        return Err(errors::config(
            name,
            format!(
                "{name} has shape {}: expected a float or ({n},), one per joint",
                shape_str(a.shape())
            ),
        ));
    }
    Ok(a.iter().copied().collect())
}

// ---------------------------------------------------------------------------------------------
// Springs
// ---------------------------------------------------------------------------------------------

/// The ideal VSA spring of D3.2.2 §2, eq. (2): ``τ_e = k (q − θ)``, the stiffness ``k`` itself
/// the input, ``k ∈ [k_min, k_max]``.
///
/// Parameters
/// ----------
/// k_min_nm_per_rad, k_max_nm_per_rad : float, default 0.3 and 1.0
///     The stiffness range (N m/rad), ``0 < k_min ≤ k_max``: the §2.4.1 simulation's.
///
/// Raises
/// ------
/// ConfigError
///     A bound that is not finite, not positive, or ``k_min > k_max``.
#[pyclass(module = "vsa", name = "LinearSpring", frozen, eq)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpring {
    inner: CoreLinear,
}

#[pymethods]
impl LinearSpring {
    #[new]
    #[pyo3(signature = (*, k_min_nm_per_rad = 0.3, k_max_nm_per_rad = 1.0))]
    fn new(k_min_nm_per_rad: f64, k_max_nm_per_rad: f64) -> PyResult<Self> {
        Ok(Self {
            inner: CoreLinear::new(k_min_nm_per_rad, k_max_nm_per_rad)
                .map_err(errors::from_config)?,
        })
    }

    /// Minimum stiffness (N m/rad).
    #[getter]
    fn k_min_nm_per_rad(&self) -> f64 {
        self.inner.k_min_nm_per_rad
    }

    /// Maximum stiffness (N m/rad).
    #[getter]
    fn k_max_nm_per_rad(&self) -> f64 {
        self.inner.k_max_nm_per_rad
    }

    /// ``(k_min, k_max)`` (N m/rad).
    #[getter]
    fn stiffness_range(&self) -> (f64, f64) {
        let r = self.inner.stiffness_range();
        (r.min, r.max)
    }

    /// ``(min, max)`` of the stiffness input, here the stiffness itself (N m/rad).
    #[getter]
    fn input_range(&self) -> (f64, f64) {
        let r = self.inner.input_range();
        (r.min, r.max)
    }

    /// The restoring torque ``τ_e = k φ`` (N m), eq. (2); broadcast over arrays.
    ///
    /// Parameters
    /// ----------
    /// deflection_rad : array_like
    ///     ``φ = q − θ`` (rad).
    /// stiffness_nm_per_rad : array_like
    ///     ``k`` (N m/rad).
    fn torque<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        stiffness_nm_per_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("stiffness_nm_per_rad", stiffness_nm_per_rad),
            ],
            |v| s.torque(v[0], v[1]),
        )
    }

    /// The stiffness ``∂τ_e/∂q = k`` (N m/rad); broadcast over arrays.
    fn stiffness<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        stiffness_nm_per_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("stiffness_nm_per_rad", stiffness_nm_per_rad),
            ],
            |v| s.stiffness(v[0], v[1]),
        )
    }

    /// The elastic energy ``½ k φ²`` (J); broadcast over arrays.
    fn energy<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        stiffness_nm_per_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("stiffness_nm_per_rad", stiffness_nm_per_rad),
            ],
            |v| s.energy(v[0], v[1]),
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "LinearSpring(k_min_nm_per_rad={:?}, k_max_nm_per_rad={:?})",
            self.inner.k_min_nm_per_rad, self.inner.k_max_nm_per_rad
        )
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("k_min_nm_per_rad", self.inner.k_min_nm_per_rad)?;
        kw.set_item("k_max_nm_per_rad", self.inner.k_max_nm_per_rad)?;
        Ok((PyTuple::empty(py), kw))
    }
}

/// The qbmove maker pro's antagonistic spring, D3.2.2 §4.7 eq. (87):
///
/// ``τ_e = 2k·cosh(a·d)·sinh(a·(q − r)) + m·(q − r)``, stiffness
/// ``σ = 2ak·cosh(a·d)·cosh(a·(q − r)) + m``,
///
/// with the motor angles ``m1, m2``: equilibrium ``r = (m1 + m2)/2`` and preset
/// ``d = (m1 − m2)/2`` (the stiffness input). At zero deflection ``σ₀ ∈ [0.799, 7.69]`` N m/rad
/// for ``d ∈ [0, 0.575]`` rad.
///
/// Parameters
/// ----------
/// a_per_rad : float, default 6.7328
///     ``a`` (1/rad), > 0.
/// k_nm : float, default 0.0222
///     ``k`` (N m), > 0.
/// m_nm_per_rad : float, default 0.5
///     The cube's extra linear spring ``m`` (N m/rad), ≥ 0.
/// preset_max_rad : float, default 3000·π/16384 = 0.5752
///     The largest preset the device allows (rad), > 0.
///
/// Raises
/// ------
/// ConfigError
///     A constant out of range (the message names it).
#[pyclass(module = "vsa", name = "QbmoveSpring", frozen, eq)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QbmoveSpring {
    inner: CoreQbmove,
}

#[pymethods]
impl QbmoveSpring {
    #[new]
    #[pyo3(signature = (
        *,
        a_per_rad = 6.7328,
        k_nm = 0.0222,
        m_nm_per_rad = 0.5,
        preset_max_rad = CoreQbmove::DEFAULT_PRESET_MAX_RAD
    ))]
    fn new(a_per_rad: f64, k_nm: f64, m_nm_per_rad: f64, preset_max_rad: f64) -> PyResult<Self> {
        Ok(Self {
            inner: CoreQbmove::new(a_per_rad, k_nm, m_nm_per_rad, preset_max_rad)
                .map_err(errors::from_config)?,
        })
    }

    /// ``a`` (1/rad).
    #[getter]
    fn a_per_rad(&self) -> f64 {
        self.inner.a_per_rad
    }
    /// ``k`` (N m).
    #[getter]
    fn k_nm(&self) -> f64 {
        self.inner.k_nm
    }
    /// ``m`` (N m/rad).
    #[getter]
    fn m_nm_per_rad(&self) -> f64 {
        self.inner.m_nm_per_rad
    }
    /// The largest preset (rad).
    #[getter]
    fn preset_max_rad(&self) -> f64 {
        self.inner.preset_max_rad
    }
    /// ``(σ₀(0), σ₀(preset_max))``: the stiffness at zero deflection over the presets (N m/rad).
    #[getter]
    fn stiffness_range(&self) -> (f64, f64) {
        let r = self.inner.stiffness_range();
        (r.min, r.max)
    }
    /// ``(0, preset_max)``: the range of the stiffness input, the preset (rad).
    #[getter]
    fn input_range(&self) -> (f64, f64) {
        let r = self.inner.input_range();
        (r.min, r.max)
    }

    /// The restoring torque of eq. (87) (N m); broadcast over arrays.
    ///
    /// Parameters
    /// ----------
    /// deflection_rad : array_like
    ///     ``φ = q − r`` (rad).
    /// preset_rad : array_like
    ///     ``d = (m1 − m2)/2`` (rad).
    fn torque<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        preset_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("preset_rad", preset_rad),
            ],
            |v| s.torque(v[0], v[1]),
        )
    }

    /// The stiffness ``σ = ∂τ_e/∂q`` of eq. (87) (N m/rad); broadcast over arrays.
    fn stiffness<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        preset_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("preset_rad", preset_rad),
            ],
            |v| s.stiffness(v[0], v[1]),
        )
    }

    /// The elastic energy ``∫₀^φ τ_e`` of eq. (87) (J); broadcast over arrays.
    fn energy<'py>(
        &self,
        py: Python<'py>,
        deflection_rad: &Bound<'py, PyAny>,
        preset_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("deflection_rad", deflection_rad),
                ("preset_rad", preset_rad),
            ],
            |v| s.energy(v[0], v[1]),
        )
    }

    /// The torque of eq. (87) from the shaft and motor angles (N m): ``φ = q − (m1 + m2)/2``,
    /// ``d = (m1 − m2)/2``; broadcast over arrays.
    fn torque_from_motors<'py>(
        &self,
        py: Python<'py>,
        shaft_rad: &Bound<'py, PyAny>,
        motor_1_rad: &Bound<'py, PyAny>,
        motor_2_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("shaft_rad", shaft_rad),
                ("motor_1_rad", motor_1_rad),
                ("motor_2_rad", motor_2_rad),
            ],
            |v| s.torque(v[0] - 0.5 * (v[1] + v[2]), 0.5 * (v[1] - v[2])),
        )
    }

    /// The stiffness of eq. (87) from the shaft and motor angles (N m/rad); broadcast.
    fn stiffness_from_motors<'py>(
        &self,
        py: Python<'py>,
        shaft_rad: &Bound<'py, PyAny>,
        motor_1_rad: &Bound<'py, PyAny>,
        motor_2_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        broadcast_map(
            py,
            &[
                ("shaft_rad", shaft_rad),
                ("motor_1_rad", motor_1_rad),
                ("motor_2_rad", motor_2_rad),
            ],
            |v| s.stiffness(v[0] - 0.5 * (v[1] + v[2]), 0.5 * (v[1] - v[2])),
        )
    }

    /// The preset whose stiffness at zero deflection is ``stiffness_nm_per_rad`` (rad):
    /// ``d = acosh((σ − m)/(2ak))/a``, the inverse of ``σ₀(d)``; broadcast.
    ///
    /// Raises
    /// ------
    /// ConfigError
    ///     A stiffness outside :attr:`stiffness_range`.
    fn preset_for_stiffness<'py>(
        &self,
        py: Python<'py>,
        stiffness_nm_per_rad: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.inner;
        let r = s.stiffness_range();
        let a = array_arg("stiffness_nm_per_rad", stiffness_nm_per_rad)?;
        if let Some(bad) = a
            .iter()
            .find(|&&x| s.input_for_stiffness(x).is_err())
            .copied()
        {
            return Err(errors::config(
                "stiffness_nm_per_rad",
                format!(
                    "stiffness_nm_per_rad = {bad} is out of range: must be in [{}, {}] N m/rad",
                    r.min, r.max
                ),
            ));
        }
        broadcast_map(py, &[("stiffness_nm_per_rad", stiffness_nm_per_rad)], |v| {
            s.input_for_stiffness(v[0]).unwrap_or(f64::NAN)
        })
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "QbmoveSpring(a_per_rad={:?}, k_nm={:?}, m_nm_per_rad={:?}, preset_max_rad={:?})",
            s.a_per_rad, s.k_nm, s.m_nm_per_rad, s.preset_max_rad
        )
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let s = &self.inner;
        let kw = PyDict::new(py);
        kw.set_item("a_per_rad", s.a_per_rad)?;
        kw.set_item("k_nm", s.k_nm)?;
        kw.set_item("m_nm_per_rad", s.m_nm_per_rad)?;
        kw.set_item("preset_max_rad", s.preset_max_rad)?;
        Ok((PyTuple::empty(py), kw))
    }
}

fn spring_arg(name: &str, obj: Option<&Bound<'_, PyAny>>) -> PyResult<SpringModel> {
    match obj {
        None => Ok(SpringModel::Linear(CoreLinear::PAPER_2_4_1)),
        Some(o) => {
            if let Ok(s) = o.cast::<LinearSpring>() {
                Ok(SpringModel::Linear(s.get().inner))
            } else if let Ok(s) = o.cast::<QbmoveSpring>() {
                Ok(SpringModel::Qbmove(s.get().inner))
            } else {
                Err(errors::config(
                    name,
                    format!(
                        "{name} must be a vsa.LinearSpring or a vsa.QbmoveSpring, not {}",
                        o.get_type().name()?
                    ),
                ))
            }
        }
    }
}

fn spring_object(py: Python<'_>, s: &SpringModel) -> PyResult<Py<PyAny>> {
    Ok(match s {
        SpringModel::Linear(l) => Bound::new(py, LinearSpring { inner: *l })?.into_any(),
        SpringModel::Qbmove(q) => Bound::new(py, QbmoveSpring { inner: *q })?.into_any(),
    }
    .unbind())
}

fn spring_repr(s: &SpringModel) -> String {
    match s {
        SpringModel::Linear(l) => LinearSpring { inner: *l }.__repr__(),
        SpringModel::Qbmove(q) => QbmoveSpring { inner: *q }.__repr__(),
    }
}

// ---------------------------------------------------------------------------------------------
// Joint, Link, Arm
// ---------------------------------------------------------------------------------------------

/// The 1-DoF compliant joint of D3.2.2 §2.1 eq. (1) with ``n = 1``:
/// ``I q̈ = −τ_e(q − r, u) − b q̇`` (with eq. (2)'s linear spring the §2.4.1 simulation).
///
/// State ``x = [q, q̇]`` (rad, rad/s); inputs ``u = [r, u]``: the equilibrium (rad) and the
/// spring's stiffness input (``k`` in N m/rad for a :class:`LinearSpring`, the preset ``d`` in
/// rad for a :class:`QbmoveSpring`).
///
/// Parameters
/// ----------
/// inertia_kg_m2 : float, default 0.00326
///     ``I`` (kg m²), > 0: the §2.4.1 link, ``0.001 + 0.226·0.1²``.
/// damping_nm_s_per_rad : float, default 0.01
///     Viscous friction ``b`` (N m s/rad), ≥ 0.
/// spring : LinearSpring or QbmoveSpring, default LinearSpring()
///     The elastic transmission (default ``k ∈ [0.3, 1]`` N m/rad).
///
/// Raises
/// ------
/// ConfigError
///     A parameter out of range (the message names it).
#[pyclass(module = "vsa", name = "Joint", frozen, eq)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    params: JointParams<SpringModel>,
}

#[pymethods]
impl Joint {
    #[new]
    #[pyo3(signature = (*, inertia_kg_m2 = 0.00326, damping_nm_s_per_rad = 0.01, spring = None))]
    fn new(
        inertia_kg_m2: f64,
        damping_nm_s_per_rad: f64,
        spring: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let spring = spring_arg("spring", spring)?;
        Ok(Self {
            params: JointParams::new(inertia_kg_m2, damping_nm_s_per_rad, spring)
                .map_err(errors::from_config)?,
        })
    }
    /// ``I`` (kg m²).
    #[getter]
    fn inertia_kg_m2(&self) -> f64 {
        self.params.inertia_kg_m2
    }
    /// ``b`` (N m s/rad).
    #[getter]
    fn damping_nm_s_per_rad(&self) -> f64 {
        self.params.damping_nm_s_per_rad
    }
    /// The spring.
    #[getter]
    fn spring(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        spring_object(py, &self.params.spring)
    }
    /// Degrees of freedom: 1.
    #[getter]
    fn dof(&self) -> usize {
        1
    }
    /// State size: 2 (``[q, q̇]``).
    #[getter]
    fn nx(&self) -> usize {
        2
    }
    /// Input size: 2 (``[r, u]``).
    #[getter]
    fn nu(&self) -> usize {
        2
    }
    fn __repr__(&self) -> String {
        format!(
            "Joint(inertia_kg_m2={:?}, damping_nm_s_per_rad={:?}, spring={})",
            self.params.inertia_kg_m2,
            self.params.damping_nm_s_per_rad,
            spring_repr(&self.params.spring)
        )
    }
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("inertia_kg_m2", self.params.inertia_kg_m2)?;
        kw.set_item("damping_nm_s_per_rad", self.params.damping_nm_s_per_rad)?;
        kw.set_item("spring", self.spring(py)?)?;
        Ok((PyTuple::empty(py), kw))
    }
}

/// One rigid link of a planar arm (D3.2.2 §2.1).
///
/// Parameters
/// ----------
/// mass_kg : float, default 0.226
///     Mass (kg), ≥ 0.
/// com_m : float, default 0.1
///     Distance of the centre of mass from the link's joint (m).
/// inertia_kg_m2 : float, default 0.001
///     Inertia about the centre of mass (kg m²), ≥ 0.
/// length_m : float, default 0.1
///     Joint-to-joint length (m), ≥ 0.
///
/// The defaults are the §2.4.1 link; :meth:`qbmove_cube` is the cube the arm's base is.
#[pyclass(module = "vsa", name = "Link", frozen, eq)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    inner: CoreLink,
}

#[pymethods]
impl Link {
    #[new]
    #[pyo3(signature = (*, mass_kg = 0.226, com_m = 0.1, inertia_kg_m2 = 0.001, length_m = 0.1))]
    fn new(mass_kg: f64, com_m: f64, inertia_kg_m2: f64, length_m: f64) -> PyResult<Self> {
        Ok(Self {
            inner: CoreLink::new(mass_kg, com_m, inertia_kg_m2, length_m)
                .map_err(errors::from_config)?,
        })
    }
    /// A qbmove cube: 0.6 kg, centre of mass at 0.05 m, 0.001 kg m² about it, 0.1 m long.
    #[staticmethod]
    fn qbmove_cube() -> Self {
        Self {
            inner: CoreLink::QBMOVE_CUBE,
        }
    }
    /// A uniform rod: centre of mass at half length, ``I = m l²/12``.
    #[staticmethod]
    #[pyo3(signature = (*, mass_kg, length_m))]
    fn rod(mass_kg: f64, length_m: f64) -> PyResult<Self> {
        let l = CoreLink::rod(mass_kg, length_m);
        Self::new(l.mass_kg, l.com_m, l.inertia_kg_m2, l.length_m)
    }
    /// A point mass at the link's end.
    #[staticmethod]
    #[pyo3(signature = (*, mass_kg, length_m))]
    fn point_mass(mass_kg: f64, length_m: f64) -> PyResult<Self> {
        let l = CoreLink::point_mass(mass_kg, length_m);
        Self::new(l.mass_kg, l.com_m, l.inertia_kg_m2, l.length_m)
    }
    /// Mass (kg).
    #[getter]
    fn mass_kg(&self) -> f64 {
        self.inner.mass_kg
    }
    /// Centre of mass from the joint (m).
    #[getter]
    fn com_m(&self) -> f64 {
        self.inner.com_m
    }
    /// Inertia about the centre of mass (kg m²).
    #[getter]
    fn inertia_kg_m2(&self) -> f64 {
        self.inner.inertia_kg_m2
    }
    /// Length (m).
    #[getter]
    fn length_m(&self) -> f64 {
        self.inner.length_m
    }
    fn __repr__(&self) -> String {
        let l = &self.inner;
        format!(
            "Link(mass_kg={:?}, com_m={:?}, inertia_kg_m2={:?}, length_m={:?})",
            l.mass_kg, l.com_m, l.inertia_kg_m2, l.length_m
        )
    }
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let l = &self.inner;
        let kw = PyDict::new(py);
        kw.set_item("mass_kg", l.mass_kg)?;
        kw.set_item("com_m", l.com_m)?;
        kw.set_item("inertia_kg_m2", l.inertia_kg_m2)?;
        kw.set_item("length_m", l.length_m)?;
        Ok((PyTuple::empty(py), kw))
    }
}

/// An arm of 1 to 3 links, by number of links.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
enum AnyArm {
    One(PlanarArm<1, SpringModel>),
    Two(PlanarArm<2, SpringModel>),
    Three(PlanarArm<3, SpringModel>),
}

macro_rules! with_arm {
    ($arm:expr, $a:ident => $e:expr) => {
        match $arm {
            AnyArm::One($a) => $e,
            AnyArm::Two($a) => $e,
            AnyArm::Three($a) => $e,
        }
    };
}

fn build_arm<const N: usize>(
    links: &[CoreLink],
    damping: &[f64],
    springs: &[SpringModel],
    gravity: f64,
    base: f64,
) -> Result<PlanarArm<N, SpringModel>, ConfigError> {
    let l: [CoreLink; N] = core::array::from_fn(|i| links[i]);
    let b: [f64; N] = core::array::from_fn(|i| damping[i]);
    let s: [SpringModel; N] = core::array::from_fn(|i| springs[i]);
    PlanarArm::new(l, b, s, gravity)?.with_base_angle_rad(base)
}

/// The planar serial arm of D3.2.2 §2.1 eq. (1)-(2) with a VSA in every joint:
/// ``M(q) q̈ + C(q, q̇) q̇ + G(q) = −τ_e(q − r, u) − B q̇``, 1 to 3 links.
///
/// Joint angles are relative (``q_i`` is link ``i`` against link ``i − 1``); gravity acts along
/// −y, angles from +x turned by ``base_angle_rad``. State ``x = [q_1 … q_N, q̇_1 … q̇_N]``;
/// inputs ``u = [r_1, u_1, …, r_N, u_N]`` (equilibrium in rad, stiffness input: ``k`` for a
/// linear spring, the preset ``d`` for a qbmove).
///
/// Parameters
/// ----------
/// links : sequence of Link, default [Link.qbmove_cube(), Link()]
///     The links, base first (1 to 3).
/// springs : LinearSpring, QbmoveSpring or a sequence of them, default QbmoveSpring()
///     One spring for every joint, or one per joint (default the qbmove of eq. (87)).
/// damping_nm_s_per_rad : float or sequence, default 0.01
///     Viscous friction per joint (N m s/rad), ≥ 0.
/// gravity_m_per_s2 : float, default 0.0
///     Gravity along −y (m/s²); 0 for a horizontal arm.
/// base_angle_rad : float, default 0.0
///     The direction ``q_1 = 0`` points in, from +x (rad).
///
/// Raises
/// ------
/// ConfigError
///     No link or more than 3, a parameter out of range, a singular inertia matrix.
#[pyclass(module = "vsa", name = "Arm", frozen, eq)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm {
    arm: AnyArm,
}

impl Arm {
    fn links_vec(&self) -> Vec<CoreLink> {
        with_arm!(&self.arm, a => a.links.to_vec())
    }
    fn springs_vec(&self) -> Vec<SpringModel> {
        with_arm!(&self.arm, a => a.springs.to_vec())
    }
    fn damping_vec(&self) -> Vec<f64> {
        with_arm!(&self.arm, a => a.damping_nm_s_per_rad.to_vec())
    }
    fn n(&self) -> usize {
        with_arm!(&self.arm, a => a.links.len())
    }
}

#[pymethods]
impl Arm {
    #[new]
    #[pyo3(signature = (
        links = None,
        *,
        springs = None,
        damping_nm_s_per_rad = None,
        gravity_m_per_s2 = 0.0,
        base_angle_rad = 0.0
    ))]
    fn new(
        links: Option<&Bound<'_, PyAny>>,
        springs: Option<&Bound<'_, PyAny>>,
        damping_nm_s_per_rad: Option<&Bound<'_, PyAny>>,
        gravity_m_per_s2: f64,
        base_angle_rad: f64,
    ) -> PyResult<Self> {
        let links: Vec<CoreLink> = match links {
            None => vec![CoreLink::QBMOVE_CUBE, CoreLink::PAPER_2_4_1],
            Some(seq) => {
                let seq = seq
                    .cast::<PySequence>()
                    .map_err(|_| errors::config("links", "links must be a sequence of vsa.Link"))?;
                let mut v = Vec::new();
                for (i, item) in seq.try_iter()?.enumerate() {
                    let item = item?;
                    let l = item.cast::<Link>().map_err(|_| {
                        errors::config("links", format!("links[{i}] must be a vsa.Link"))
                    })?;
                    v.push(l.get().inner);
                }
                v
            }
        };
        let n = links.len();
        if !(1..=MAX_LINKS).contains(&n) {
            return Err(errors::config(
                "links",
                format!("links has {n} links: an Arm has 1 to {MAX_LINKS}"),
            ));
        }
        let springs: Vec<SpringModel> = match springs {
            None => vec![SpringModel::Qbmove(CoreQbmove::PAPER_EQ_87); n],
            Some(o) if o.cast::<LinearSpring>().is_ok() || o.cast::<QbmoveSpring>().is_ok() => {
                vec![spring_arg("springs", Some(o))?; n]
            }
            Some(o) => {
                let seq = o.cast::<PySequence>().map_err(|_| {
                    errors::config(
                        "springs",
                        "springs must be a spring or a sequence of one spring per joint",
                    )
                })?;
                let mut v = Vec::new();
                for item in seq.try_iter()? {
                    v.push(spring_arg("springs", Some(&item?))?);
                }
                if v.len() != n {
                    return Err(errors::config(
                        "springs",
                        format!(
                            "springs has {} springs: expected {n}, one per joint",
                            v.len()
                        ),
                    ));
                }
                v
            }
        };
        let damping = match damping_nm_s_per_rad {
            None => vec![0.01; n],
            Some(o) => per_joint("damping_nm_s_per_rad", o, n)?,
        };
        let arm = match n {
            1 => AnyArm::One(
                build_arm::<1>(&links, &damping, &springs, gravity_m_per_s2, base_angle_rad)
                    .map_err(errors::from_config)?,
            ),
            2 => AnyArm::Two(
                build_arm::<2>(&links, &damping, &springs, gravity_m_per_s2, base_angle_rad)
                    .map_err(errors::from_config)?,
            ),
            _ => AnyArm::Three(
                build_arm::<3>(&links, &damping, &springs, gravity_m_per_s2, base_angle_rad)
                    .map_err(errors::from_config)?,
            ),
        };
        Ok(Self { arm })
    }

    /// The links, base first.
    #[getter]
    fn links(&self) -> Vec<Link> {
        self.links_vec()
            .into_iter()
            .map(|inner| Link { inner })
            .collect()
    }
    /// The springs, one per joint.
    #[getter]
    fn springs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let v: Vec<Py<PyAny>> = self
            .springs_vec()
            .iter()
            .map(|s| spring_object(py, s))
            .collect::<PyResult<_>>()?;
        PyList::new(py, v)
    }
    /// Viscous friction per joint (N m s/rad), shape (N,).
    #[getter]
    fn damping_nm_s_per_rad<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.damping_vec().into_pyarray(py)
    }
    /// Gravity along −y (m/s²).
    #[getter]
    fn gravity_m_per_s2(&self) -> f64 {
        with_arm!(&self.arm, a => a.gravity_m_per_s2)
    }
    /// The base's direction (rad).
    #[getter]
    fn base_angle_rad(&self) -> f64 {
        with_arm!(&self.arm, a => a.base_angle_rad)
    }
    /// Degrees of freedom N.
    #[getter]
    fn dof(&self) -> usize {
        self.n()
    }
    /// State size 2N.
    #[getter]
    fn nx(&self) -> usize {
        2 * self.n()
    }
    /// Input size 2N.
    #[getter]
    fn nu(&self) -> usize {
        2 * self.n()
    }

    /// The inertia matrix ``M(q)`` (kg m²), shape (N, N), at joint angles ``q`` (N,).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let n = self.n();
        let q = per_joint("q", q, n)?;
        let flat: Vec<f64> = with_arm!(&self.arm, a => {
            let m = a.mass_matrix(&nalgebra::SVector::from_fn(|i, _| q[i]));
            let mut v = Vec::with_capacity(n * n);
            for i in 0..n {
                for j in 0..n {
                    v.push(m[(i, j)]);
                }
            }
            v
        });
        to_array2(py, n, n, flat)
    }

    fn __repr__(&self) -> String {
        let links: Vec<String> = self.links().iter().map(|l| l.__repr__()).collect();
        let springs: Vec<String> = self.springs_vec().iter().map(spring_repr).collect();
        format!(
            "Arm([{}], springs=[{}], damping_nm_s_per_rad={:?}, gravity_m_per_s2={:?}, \
             base_angle_rad={:?})",
            links.join(", "),
            springs.join(", "),
            self.damping_vec(),
            self.gravity_m_per_s2(),
            self.base_angle_rad()
        )
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        let links = PyList::new(py, self.links())?;
        kw.set_item("springs", self.springs(py)?)?;
        kw.set_item("damping_nm_s_per_rad", self.damping_vec())?;
        kw.set_item("gravity_m_per_s2", self.gravity_m_per_s2())?;
        kw.set_item("base_angle_rad", self.base_angle_rad())?;
        Ok((PyTuple::new(py, [links])?, kw))
    }
}

fn to_array2(
    py: Python<'_>,
    rows: usize,
    cols: usize,
    v: Vec<f64>,
) -> PyResult<Bound<'_, numpy::PyArray2<f64>>> {
    let a = numpy::ndarray::Array2::from_shape_vec((rows, cols), v)
        .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
    Ok(a.into_pyarray(py))
}

// ---------------------------------------------------------------------------------------------
// Simulation
// ---------------------------------------------------------------------------------------------

/// A model the simulation runs (copied into each member's run: its size does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
enum Body {
    Joint(JointParams<SpringModel>),
    Arm(AnyArm),
}

impl Body {
    fn dof(&self) -> usize {
        match self {
            Body::Joint(_) => 1,
            Body::Arm(a) => with_arm!(a, x => x.links.len()),
        }
    }
}

fn body_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Body> {
    if let Ok(j) = obj.cast::<Joint>() {
        Ok(Body::Joint(j.get().params))
    } else if let Ok(a) = obj.cast::<Arm>() {
        Ok(Body::Arm(a.get().arm))
    } else {
        Err(errors::config(
            name,
            format!(
                "{name} must be a vsa.Joint or a vsa.Arm, not {}",
                obj.get_type().name()?
            ),
        ))
    }
}

/// The closed-loop law of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum LawKind {
    Kmin,
    Kmax,
    Switching,
    Anticipated,
}

impl LawKind {
    fn from_name(name: &str) -> PyResult<Self> {
        match name {
            "kmin" => Ok(LawKind::Kmin),
            "kmax" => Ok(LawKind::Kmax),
            "switching" => Ok(LawKind::Switching),
            "anticipated" => Ok(LawKind::Anticipated),
            other => Err(errors::config(
                "law",
                format!(
                    "law = {other:?} is not a law: must be one of switching, anticipated, kmin, kmax"
                ),
            )),
        }
    }
}

/// The closed-loop part of a run.
#[derive(Clone, Debug, PartialEq)]
struct LawSpec {
    kind: LawKind,
    k_min: Option<f64>,
    k_max: Option<f64>,
    equilibrium_rad: Vec<f64>,
    horizon_secs: f64,
    accel_filter_secs: f64,
    impact_at_secs: f64,
    impact_joint: usize,
    band_rad: f64,
    period_ns: u64,
}

/// What every member of a run shares.
#[derive(Clone, Debug, PartialEq)]
struct RunShared {
    dt_secs: f64,
    steps: usize,
    max_deflection_rad: f64,
    law: Option<LawSpec>,
}

/// One member's own data.
#[derive(Clone, Copy, Debug)]
struct MemberData<'a> {
    /// The initial state (nx), or `None`: at rest at the equilibrium.
    x0: Option<&'a [f64]>,
    /// Open loop: `steps × nu` row-major, or `nu` held over every step.
    inputs: Option<&'a [f64]>,
    /// The impulse (N m s) of a closed-loop run.
    impulse_nm_s: f64,
}

/// One member's trajectory.
#[derive(Clone, Debug, Default, PartialEq)]
struct Trajectory {
    state: Vec<f64>,
    inputs: Vec<f64>,
    stiffness: Vec<f64>,
    settling_time_secs: f64,
    peak_deflection_rad: f64,
    stiffness_switches: u32,
}

/// Why a member failed.
#[derive(Clone, Debug, PartialEq)]
enum Fail {
    Config { field: String, message: String },
    Diverged(String),
    Other(String),
}

impl From<ConfigError> for Fail {
    fn from(e: ConfigError) -> Self {
        Fail::Config {
            field: e.field.to_owned(),
            message: e.to_string(),
        }
    }
}

impl Fail {
    fn into_py(self, member: Option<usize>) -> PyErr {
        let prefix = member.map_or(String::new(), |i| format!("member {i}: "));
        match self {
            Fail::Config { field, message } => errors::config(&field, format!("{prefix}{message}")),
            Fail::Diverged(m) => errors::error(Kind::Diverged, None, format!("{prefix}{m}")),
            Fail::Other(m) => errors::error(Kind::Other, None, format!("{prefix}{m}")),
        }
    }
}

fn sim_fail(e: SimError) -> Fail {
    match e {
        SimError::Config(c) => c.into(),
        SimError::Diverged { .. } => Fail::Diverged(e.to_string()),
        other => Fail::Other(other.to_string()),
    }
}

/// A per-joint law of a closed-loop run.
#[derive(Clone, Copy, Debug)]
enum JointLaw {
    Switching(DampingLaw),
    Anticipated(AnticipatedDamping),
    Constant(ConstantStiffness),
}

impl JointController for JointLaw {
    fn step(&mut self, t_ns: u64, state: &JointState) -> JointCommand {
        match self {
            JointLaw::Switching(l) => l.step(t_ns, state),
            JointLaw::Anticipated(l) => l.step(t_ns, state),
            JointLaw::Constant(l) => l.step(t_ns, state),
        }
    }
    fn reset(&mut self) {
        match self {
            JointLaw::Switching(l) => l.reset(),
            JointLaw::Anticipated(l) => l.reset(),
            JointLaw::Constant(l) => l.reset(),
        }
    }
}

/// Records every tick: the states, the inputs the commands mean, the measured stiffness.
struct Recorder<const N: usize> {
    springs: [SpringModel; N],
    traj: Trajectory,
}

impl<const N: usize> Observer for Recorder<N> {
    type Error = core::convert::Infallible;
    fn on_tick(&mut self, tick: &Tick<'_>) -> Result<(), Self::Error> {
        for s in tick.states {
            self.traj.state.push(s.shaft_rad);
        }
        for s in tick.states {
            self.traj.state.push(s.shaft_rad_per_sec);
        }
        for s in tick.states {
            self.traj.stiffness.push(s.stiffness_nm_per_rad);
        }
        if let Some(cmds) = tick.commands {
            for (spring, c) in self.springs.iter().zip(cmds) {
                match target_for(spring, c) {
                    Ok(t) => {
                        self.traj.inputs.push(t.equilibrium_rad);
                        self.traj.inputs.push(t.stiffness_input);
                    }
                    Err(_) => self.traj.inputs.extend([f64::NAN, f64::NAN]),
                }
            }
        }
        Ok(())
    }
}

fn run_body<L, const N: usize>(
    links: L,
    shared: &RunShared,
    m: &MemberData<'_>,
) -> Result<Trajectory, Fail>
where
    L: LinkDynamics<N, Spring = SpringModel> + Clone,
{
    let springs: [SpringModel; N] = core::array::from_fn(|i| *links.spring(i));
    let set_x0 = |plant: &mut VsaPlant<L, N>| {
        if let Some(x0) = m.x0 {
            plant.x = LinkState::new(
                core::array::from_fn(|i| x0[i]),
                core::array::from_fn(|i| x0[N + i]),
            );
        }
    };
    match &shared.law {
        None => {
            let inputs = m.inputs.unwrap_or(&[]);
            let nu = 2 * N;
            let held = inputs.len() == nu;
            let row = |k: usize| if held { 0 } else { k * nu };
            // Inputs in range (the plant would clamp a stiffness input silently).
            for k in 0..shared.steps {
                for (i, s) in springs.iter().enumerate() {
                    let u = inputs[row(k) + 2 * i + 1];
                    let r = s.input_range();
                    if !r.contains(u) {
                        let at = if held {
                            format!("{}", 2 * i + 1)
                        } else {
                            format!("{k}, {}", 2 * i + 1)
                        };
                        return Err(Fail::Config {
                            field: "inputs".into(),
                            message: format!(
                                "inputs[{at}] = {u} is out of range: joint {i}'s stiffness input \
                                 must be in [{}, {}] ({})",
                                r.min,
                                r.max,
                                match s {
                                    SpringModel::Linear(_) => "the stiffness, N m/rad",
                                    SpringModel::Qbmove(_) => "the preset, rad",
                                }
                            ),
                        });
                    }
                }
            }
            let eq0: [f64; N] = core::array::from_fn(|i| inputs[2 * i]);
            let u0: [f64; N] = core::array::from_fn(|i| inputs[2 * i + 1]);
            let mut plant =
                VsaPlant::at_rest(links, Actuation::INSTANT, Actuation::INSTANT, eq0, u0);
            set_x0(&mut plant);
            check_step(
                "dt_secs",
                shared.dt_secs,
                Plant::max_natural_frequency(&plant, shared.max_deflection_rad),
            )?;
            let nx = 2 * N;
            let mut traj = Trajectory {
                state: Vec::with_capacity((shared.steps + 1) * nx),
                inputs: Vec::with_capacity(shared.steps * nu),
                settling_time_secs: f64::NAN,
                peak_deflection_rad: f64::NAN,
                ..Trajectory::default()
            };
            let push = |traj: &mut Trajectory, x: &LinkState<N>| {
                traj.state.extend(x.q.iter());
                traj.state.extend(x.qd.iter());
            };
            push(&mut traj, &plant.x);
            for k in 0..shared.steps {
                let u = &inputs[row(k)..row(k) + nu];
                let targets: [JointTarget; N] = core::array::from_fn(|i| JointTarget {
                    equilibrium_rad: u[2 * i],
                    stiffness_input: u[2 * i + 1],
                });
                plant.step(shared.dt_secs, &targets, [0.0; N]);
                if !plant.is_finite() {
                    return Err(Fail::Diverged(format!(
                        "the simulated state diverged (non-finite) at step {} (t = {} s)",
                        k + 1,
                        (k + 1) as f64 * shared.dt_secs
                    )));
                }
                traj.inputs.extend_from_slice(u);
                push(&mut traj, &plant.x);
            }
            Ok(traj)
        }
        Some(law) => {
            let mut laws = [JointLaw::Constant(ConstantStiffness {
                stiffness_nm_per_rad: 0.0,
                equilibrium_rad: 0.0,
            }); N];
            let mut initial_input = [0.0; N];
            for i in 0..N {
                let range = springs[i].stiffness_range();
                let k_min = law.k_min.unwrap_or(range.min);
                let k_max = law.k_max.unwrap_or(range.max);
                let eq = law.equilibrium_rad[i];
                let dl = DampingLaw::new(k_min, k_max, eq)?;
                // Both ends must be reachable by joint i's spring.
                springs[i].input_for_stiffness(k_max).map_err(|mut e| {
                    e.field = "k_max_nm_per_rad";
                    e
                })?;
                initial_input[i] = springs[i].input_for_stiffness(k_min).map_err(|mut e| {
                    e.field = "k_min_nm_per_rad";
                    e
                })?;
                laws[i] = match law.kind {
                    LawKind::Kmin => JointLaw::Constant(ConstantStiffness {
                        stiffness_nm_per_rad: k_min,
                        equilibrium_rad: eq,
                    }),
                    LawKind::Kmax => JointLaw::Constant(ConstantStiffness {
                        stiffness_nm_per_rad: k_max,
                        equilibrium_rad: eq,
                    }),
                    LawKind::Switching => JointLaw::Switching(dl),
                    LawKind::Anticipated => JointLaw::Anticipated(
                        AnticipatedDamping::new(dl, law.horizon_secs)?
                            .with_accel_filter(law.accel_filter_secs)?,
                    ),
                };
            }
            let eq: [f64; N] = core::array::from_fn(|i| law.equilibrium_rad[i]);
            let mut plant = VsaPlant::at_rest(
                links,
                Actuation::INSTANT,
                Actuation::INSTANT,
                eq,
                initial_input,
            );
            set_x0(&mut plant);
            let impact = Impact {
                at_secs: law.impact_at_secs,
                joint: law.impact_joint,
                kind: DisturbanceKind::Impulse {
                    impulse_nms: m.impulse_nm_s,
                },
            };
            let config = SimConfig {
                dt_secs: shared.dt_secs,
                max_deflection_rad: shared.max_deflection_rad,
                ..SimConfig::default()
            };
            let mut sim = Sim::new(plant, config, impact).map_err(sim_fail)?;
            let periods = shared.steps as u64;
            let spec = RunSpec::new(law.period_ns, periods * law.period_ns);
            let mut meters = vsa_core::metrics::ResponseMeters::new(
                law.impact_joint,
                law.equilibrium_rad[law.impact_joint],
                law.band_rad,
                law.impact_at_secs,
            );
            let nx = 2 * N;
            let mut rec = Recorder {
                springs,
                traj: Trajectory {
                    state: Vec::with_capacity((shared.steps + 1) * nx),
                    inputs: Vec::with_capacity(shared.steps * nx),
                    stiffness: Vec::with_capacity((shared.steps + 1) * N),
                    ..Trajectory::default()
                },
            };
            let stop = AtomicBool::new(false);
            let mut states = [JointState::default(); N];
            let mut commands = [JointCommand::EquilibriumStiffness {
                equilibrium_rad: 0.0,
                stiffness_nm_per_rad: 0.0,
            }; N];
            let outcome = vsa_core::run::run(
                &mut sim,
                PerJoint(laws),
                &spec,
                &stop,
                &mut states,
                &mut commands,
                (&mut meters, &mut rec),
            )
            .map_err(|_| Fail::Other("an observer failed".into()))?;
            match outcome.stop {
                StopReason::Completed => {}
                StopReason::Failed(RunError::Device { error, .. }) => return Err(sim_fail(error)),
                StopReason::Failed(e) => return Err(Fail::Other(format!("{e:?}"))),
                StopReason::Interrupted => return Err(Fail::Other("interrupted".into())),
            }
            let mut traj = rec.traj;
            traj.settling_time_secs = meters.settling_time_secs().unwrap_or(f64::NAN);
            traj.peak_deflection_rad = meters.peak_deflection_rad();
            traj.stiffness_switches = meters.stiffness_switches();
            Ok(traj)
        }
    }
}

fn run_member(body: &Body, shared: &RunShared, m: &MemberData<'_>) -> Result<Trajectory, Fail> {
    match body {
        Body::Joint(p) => run_body::<_, 1>(*p, shared, m),
        Body::Arm(AnyArm::One(a)) => run_body::<_, 1>(*a, shared, m),
        Body::Arm(AnyArm::Two(a)) => run_body::<_, 2>(*a, shared, m),
        Body::Arm(AnyArm::Three(a)) => run_body::<_, 3>(*a, shared, m),
    }
}

/// The parsed arguments of `simulate` / `simulate_batch`.
struct Parsed {
    bodies: Vec<Body>,
    shared: RunShared,
    /// Per member (len 1 or `members`), flat.
    x0: Option<(Vec<f64>, bool)>,
    inputs: Option<(Vec<f64>, bool)>,
    impulses: (Vec<f64>, bool),
    members: usize,
    nx: usize,
    nu: usize,
    dof: usize,
}

/// The number of steps `duration_secs` is at `dt_secs` (a whole number), as the damping batch
/// checks it.
fn whole_steps(duration_secs: f64, dt_secs: f64) -> PyResult<usize> {
    positive("duration_secs", duration_secs).map_err(errors::from_config)?;
    let steps = duration_secs / dt_secs;
    let n = steps.round();
    if n < 1.0 || (steps - n).abs() > 1e-9 * n.max(1.0) {
        return Err(errors::config(
            "duration_secs",
            format!(
                "duration_secs = {duration_secs} is out of range: must be a whole number of \
                 dt_secs = {dt_secs} steps (e.g. {})",
                n.max(1.0) * dt_secs
            ),
        ));
    }
    Ok(n as usize)
}

#[allow(clippy::too_many_arguments)]
fn parse<'py>(
    model: &Bound<'py, PyAny>,
    inputs: Option<&Bound<'py, PyAny>>,
    x0: Option<&Bound<'py, PyAny>>,
    dt_secs: f64,
    duration_secs: Option<f64>,
    law: Option<&str>,
    k_min_nm_per_rad: Option<f64>,
    k_max_nm_per_rad: Option<f64>,
    equilibrium_rad: Option<&Bound<'py, PyAny>>,
    horizon_secs: f64,
    accel_filter_secs: f64,
    impulse_nm_s: &Bound<'py, PyAny>,
    impact_at_secs: f64,
    impact_joint: i64,
    band_rad: f64,
    max_deflection_rad: f64,
    batch: bool,
) -> PyResult<Parsed> {
    // The model(s).
    let bodies: Vec<Body> = if batch
        && model.cast::<Joint>().is_err()
        && model.cast::<Arm>().is_err()
        && let Ok(seq) = model.cast::<PySequence>()
    {
        let mut v = Vec::new();
        for item in seq.try_iter()? {
            v.push(body_arg("model", &item?)?);
        }
        if v.is_empty() {
            return Err(errors::config("model", "model is an empty sequence"));
        }
        v
    } else {
        vec![body_arg("model", model)?]
    };
    let dof = bodies[0].dof();
    if let Some(b) = bodies.iter().find(|b| b.dof() != dof) {
        return Err(errors::config(
            "model",
            format!(
                "the models have {dof} and {} degrees of freedom: every member must have the same",
                b.dof()
            ),
        ));
    }
    let (nx, nu) = (2 * dof, 2 * dof);
    positive("dt_secs", dt_secs).map_err(errors::from_config)?;
    non_negative("max_deflection_rad", max_deflection_rad).map_err(errors::from_config)?;
    let mut members: Option<(usize, &str)> = (bodies.len() > 1).then_some((bodies.len(), "model"));
    let mut agree = |n: usize, name: &'static str| -> PyResult<()> {
        match members {
            Some((m, other)) if m != n => Err(errors::config(
                name,
                format!("{name} has {n} members but {other} has {m}: they must agree"),
            )),
            _ => {
                members = Some((n, name));
                Ok(())
            }
        }
    };
    // x0: (nx,) shared, or (N, nx) per member in a batch.
    let x0 = match x0 {
        None => None,
        Some(o) => {
            let a = array_arg("x0", o)?;
            let per = match (a.ndim(), batch) {
                (1, _) if a.len() == nx => false,
                (2, true) if a.shape()[1] == nx => {
                    agree(a.shape()[0], "x0")?;
                    true
                }
                _ => {
                    return Err(errors::config(
                        "x0",
                        format!(
                            "x0 has shape {}: expected ({nx},){}, the state [q, q̇] of {dof} joint(s)",
                            shape_str(a.shape()),
                            if batch {
                                format!(" or (N, {nx})")
                            } else {
                                String::new()
                            }
                        ),
                    ));
                }
            };
            Some((a.iter().copied().collect::<Vec<_>>(), per))
        }
    };
    let (shared_law, steps, inputs) = match law {
        None => {
            // The closed loop's parameters mean nothing here: given, they are refused rather
            // than ignored.
            let law_only = [
                ("k_min_nm_per_rad", k_min_nm_per_rad.is_some()),
                ("k_max_nm_per_rad", k_max_nm_per_rad.is_some()),
                ("equilibrium_rad", equilibrium_rad.is_some()),
                ("horizon_secs", horizon_secs != 0.0),
                ("accel_filter_secs", accel_filter_secs != 0.0),
                ("impact_at_secs", impact_at_secs != 0.2),
                ("impact_joint", impact_joint != 0),
                ("band_rad", band_rad != 0.05),
            ];
            if let Some((name, _)) = law_only.iter().find(|(_, given)| *given) {
                return Err(errors::config(
                    name,
                    format!(
                        "{name} applies to a closed-loop run (law=...) only: an open-loop run \
                         takes its inputs from `inputs`"
                    ),
                ));
            }
            let Some(o) = inputs else {
                return Err(errors::config(
                    "inputs",
                    "inputs is required without a law: an array (T, nu) of per-step inputs, or \
                     (nu,) held for duration_secs",
                ));
            };
            let a = array_arg("inputs", o)?;
            let shape = a.shape().to_vec();
            let (steps, per) = match (shape.as_slice(), batch) {
                ([n], _) if *n == nu => {
                    let Some(d) = duration_secs else {
                        return Err(errors::config(
                            "duration_secs",
                            "duration_secs is required with inputs of shape (nu,), held over the run",
                        ));
                    };
                    (whole_steps(d, dt_secs)?, false)
                }
                ([t, n], _) if *n == nu && *t >= 1 => (*t, false),
                ([m, t, n], true) if *n == nu && *t >= 1 => {
                    agree(*m, "inputs")?;
                    (*t, true)
                }
                _ => {
                    return Err(errors::config(
                        "inputs",
                        format!(
                            "inputs has shape {}: expected (T, {nu}){} with T ≥ 1 (or ({nu},) held), \
                             per step [r_1, u_1, …] of {dof} joint(s)",
                            shape_str(&shape),
                            if batch {
                                format!(" or (N, T, {nu})")
                            } else {
                                String::new()
                            }
                        ),
                    ));
                }
            };
            if let Some(d) = duration_secs
                && shape.len() >= 2
                && whole_steps(d, dt_secs)? != steps
            {
                return Err(errors::config(
                    "duration_secs",
                    format!(
                        "duration_secs = {d} is {} steps of dt_secs = {dt_secs}, but inputs has \
                         {steps} rows: give one or make them agree",
                        whole_steps(d, dt_secs)?
                    ),
                ));
            }
            (
                None,
                steps,
                Some((a.iter().copied().collect::<Vec<_>>(), per)),
            )
        }
        Some(name) => {
            let kind = LawKind::from_name(name)?;
            if inputs.is_some() {
                return Err(errors::config(
                    "inputs",
                    "inputs must be None with a law: the law sets the inputs",
                ));
            }
            let steps = whole_steps(duration_secs.unwrap_or(5.0), dt_secs)?;
            let period_ns = (dt_secs * 1e9).round() as u64;
            if period_ns == 0 {
                return Err(errors::from_config(ConfigError::new(
                    "dt_secs",
                    dt_secs,
                    Allowed::AtLeast {
                        min: 1e-9,
                        reason: "the control period must be at least 1 ns",
                    },
                )));
            }
            if let Some(k) = k_min_nm_per_rad {
                positive("k_min_nm_per_rad", k).map_err(errors::from_config)?;
            }
            if let Some(k) = k_max_nm_per_rad {
                positive("k_max_nm_per_rad", k).map_err(errors::from_config)?;
            }
            non_negative("horizon_secs", horizon_secs).map_err(errors::from_config)?;
            non_negative("accel_filter_secs", accel_filter_secs).map_err(errors::from_config)?;
            non_negative("impact_at_secs", impact_at_secs).map_err(errors::from_config)?;
            positive("band_rad", band_rad).map_err(errors::from_config)?;
            if impact_joint < 0 || impact_joint as u64 >= dof as u64 {
                return Err(errors::config(
                    "impact_joint",
                    format!(
                        "impact_joint = {impact_joint} is out of range: the model has {dof} joint(s), 0 to {}",
                        dof - 1
                    ),
                ));
            }
            (
                Some(LawSpec {
                    kind,
                    k_min: k_min_nm_per_rad,
                    k_max: k_max_nm_per_rad,
                    equilibrium_rad: match equilibrium_rad {
                        Some(e) => per_joint("equilibrium_rad", e, dof)?,
                        None => vec![0.0; dof],
                    },
                    horizon_secs,
                    accel_filter_secs,
                    impact_at_secs,
                    impact_joint: impact_joint as usize,
                    band_rad,
                    period_ns,
                }),
                steps,
                None,
            )
        }
    };
    let impulses: (Vec<f64>, bool) = {
        let a = array_arg("impulse_nm_s", impulse_nm_s)?;
        match (a.ndim(), batch) {
            (0, _) => (a.iter().copied().collect(), false),
            (1, true) => {
                agree(a.len(), "impulse_nm_s")?;
                (a.iter().copied().collect(), true)
            }
            _ => {
                return Err(errors::config(
                    "impulse_nm_s",
                    format!(
                        "impulse_nm_s has shape {}: expected a float{}",
                        shape_str(a.shape()),
                        if batch { " or (N,)" } else { "" }
                    ),
                ));
            }
        }
    };
    if shared_law.is_none() && (impulses.1 || impulses.0.iter().any(|&j| j != 0.0)) {
        return Err(errors::config(
            "impulse_nm_s",
            "impulse_nm_s applies to a closed-loop run (law=...) only",
        ));
    }
    let members = members.map_or(1, |(m, _)| m);
    Ok(Parsed {
        bodies,
        shared: RunShared {
            dt_secs,
            steps,
            max_deflection_rad,
            law: shared_law,
        },
        x0,
        inputs,
        impulses,
        members,
        nx,
        nu,
        dof,
    })
}

impl Parsed {
    fn member(&self, i: usize) -> (&Body, MemberData<'_>) {
        let body = &self.bodies[if self.bodies.len() > 1 { i } else { 0 }];
        let x0 = self.x0.as_ref().map(|(v, per)| {
            let j = if *per { i } else { 0 };
            &v[j * self.nx..(j + 1) * self.nx]
        });
        let inputs = self.inputs.as_ref().map(|(v, per)| {
            if *per {
                let len = self.shared.steps * self.nu;
                &v[i * len..(i + 1) * len]
            } else {
                &v[..]
            }
        });
        let impulse_nm_s = if self.impulses.1 {
            self.impulses.0[i]
        } else {
            self.impulses.0.first().copied().unwrap_or(0.0)
        };
        (
            body,
            MemberData {
                x0,
                inputs,
                impulse_nm_s,
            },
        )
    }

    fn time(&self) -> Vec<f64> {
        let n = self.shared.steps;
        match &self.shared.law {
            // The loop's tick times.
            Some(l) => (0..=n as u64)
                .map(|k| (k * l.period_ns) as f64 * 1e-9)
                .collect(),
            None => (0..=n).map(|k| k as f64 * self.shared.dt_secs).collect(),
        }
    }
}

/// Simulate a model with RK4 (the core's plant step), open loop under per-step inputs or closed
/// loop under the damping law of D3.2.2 eq. (23) (or its anticipated variant, §2.4.2).
///
/// **Open loop** (``law=None``): the inputs of step ``k`` are held over ``[k·dt, (k+1)·dt]``
/// (zero-order hold, instant actuators) and RK4 advances the model one step of ``dt_secs``.
///
/// **Closed loop** (``law="switching"`` …): the core's tick loop runs the law on the simulator
/// at period ``dt_secs`` (integration step ``dt_secs`` too), per joint
/// ``k = k_max if (q − θ)·q̇ > 0 else k_min`` (eq. (23)), an ideal impulse ``impulse_nm_s`` hits
/// joint ``impact_joint`` at ``impact_at_secs``, and the response is metered from the impact
/// (settling into ``|q − θ| ≤ band_rad``): for the default :class:`Joint` this is
/// ``vsa damp`` and ``vsa.simulate_damping_batch`` for that impulse, bit for bit.
///
/// Parameters
/// ----------
/// model : Joint or Arm
///     The model; ``nx = nu = 2N`` for ``N`` joints.
/// inputs : array_like, shape (T, nu) or (nu,), optional
///     Open loop: per step ``[r_1, u_1, …, r_N, u_N]`` (equilibrium in rad, stiffness input:
///     ``k`` in N m/rad for a linear spring, the preset in rad for a qbmove, inside the spring's
///     ``input_range``); a (nu,) row is held for ``duration_secs``. Must be None with a law.
/// x0 : array_like, shape (nx,), optional
///     Initial state ``[q_1 … q_N, q̇_1 … q̇_N]`` (rad, rad/s). Default: at rest at the first
///     input's equilibria (open loop) or at ``equilibrium_rad`` (closed loop).
/// dt_secs : float, default 1e-3
///     The step (s): RK4's step and the control period, within RK4's stability bound
///     ``ω·dt ≤ 2.8`` at the stiffest spring (deflections up to ``max_deflection_rad``).
/// duration_secs : float, optional
///     Run length (s), a whole number of steps; open loop it defaults to ``T·dt``, closed loop
///     to 5.0.
/// law : {"switching", "anticipated", "kmin", "kmax"}, optional
///     The closed-loop law; None: open loop.
/// k_min_nm_per_rad, k_max_nm_per_rad : float, optional
///     The law's stiffness pair (N m/rad); default each joint's spring's ``stiffness_range``.
/// equilibrium_rad : float or array_like (N,), default 0.0
///     ``θ`` the law holds (rad).
/// horizon_secs : float, default 0.0
///     The anticipated law's horizon ``τ_a`` (s); 0 is eq. (23) exactly.
/// accel_filter_secs : float, default 0.0
///     The anticipated law's low-pass on its acceleration estimate (s).
/// impulse_nm_s : float, default 0.0
///     The impulse of a closed-loop run (N m s); the paper's is 0.0683.
/// impact_at_secs : float, default 0.2
///     When it hits (s).
/// impact_joint : int, default 0
///     Which joint it hits; also the joint metered.
/// band_rad : float, default 0.05
///     The settling band (rad).
/// max_deflection_rad : float, default 0.5
///     Largest deflection the step check assumes (rad).
///
/// Returns
/// -------
/// dict[str, numpy.ndarray]
///     ``time_secs`` (T+1,) (s; closed loop the loop's tick times ``k·T_ns·1e-9``),
///     ``state`` (T+1, nx): row ``k`` the state at ``time_secs[k]``, columns
///     ``[q_1 … q_N, q̇_1 … q̇_N]``; ``inputs`` (T, nu): the inputs held over step ``k``.
///     Closed loop also ``stiffness_nm_per_rad`` (T+1, N), the joints' stiffness measured at
///     each tick, and the metered joint's ``settling_time_secs`` (NaN: not settled),
///     ``peak_deflection_rad`` and ``stiffness_switches`` as 0-d arrays.
///
/// Raises
/// ------
/// ConfigError
///     A wrong shape, a NaN, an input or parameter out of range, a step RK4's stability bound
///     refuses, a duration that is not a whole number of steps (the message names the argument).
/// DivergedError
///     The state stopped being finite.
#[pyfunction]
#[pyo3(signature = (
    model,
    inputs = None,
    *,
    x0 = None,
    dt_secs = 1e-3,
    duration_secs = None,
    law = None,
    k_min_nm_per_rad = None,
    k_max_nm_per_rad = None,
    equilibrium_rad = None,
    horizon_secs = 0.0,
    accel_filter_secs = 0.0,
    impulse_nm_s = None,
    impact_at_secs = 0.2,
    impact_joint = 0,
    band_rad = 0.05,
    max_deflection_rad = 0.5
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    inputs: Option<&Bound<'py, PyAny>>,
    x0: Option<&Bound<'py, PyAny>>,
    dt_secs: f64,
    duration_secs: Option<f64>,
    law: Option<&str>,
    k_min_nm_per_rad: Option<f64>,
    k_max_nm_per_rad: Option<f64>,
    equilibrium_rad: Option<&Bound<'py, PyAny>>,
    horizon_secs: f64,
    accel_filter_secs: f64,
    impulse_nm_s: Option<&Bound<'py, PyAny>>,
    impact_at_secs: f64,
    impact_joint: i64,
    band_rad: f64,
    max_deflection_rad: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let zero = PyFloat::new(py, 0.0).into_any();
    let p = parse(
        model,
        inputs,
        x0,
        dt_secs,
        duration_secs,
        law,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
        equilibrium_rad,
        horizon_secs,
        accel_filter_secs,
        impulse_nm_s.unwrap_or(&zero),
        impact_at_secs,
        impact_joint,
        band_rad,
        max_deflection_rad,
        false,
    )?;
    let traj = py
        .detach(|| {
            let (body, m) = p.member(0);
            run_member(body, &p.shared, &m)
        })
        .map_err(|e| e.into_py(None))?;
    let t = p.shared.steps;
    let out = PyDict::new(py);
    out.set_item("time_secs", p.time().into_pyarray(py))?;
    out.set_item("state", to_array2(py, t + 1, p.nx, traj.state)?)?;
    out.set_item("inputs", to_array2(py, t, p.nu, traj.inputs)?)?;
    if p.shared.law.is_some() {
        out.set_item(
            "stiffness_nm_per_rad",
            to_array2(py, t + 1, p.dof, traj.stiffness)?,
        )?;
        let scalar = |v: f64| numpy::ndarray::arr0(v).into_pyarray(py);
        out.set_item("settling_time_secs", scalar(traj.settling_time_secs))?;
        out.set_item("peak_deflection_rad", scalar(traj.peak_deflection_rad))?;
        out.set_item(
            "stiffness_switches",
            numpy::ndarray::arr0(i64::from(traj.stiffness_switches)).into_pyarray(py),
        )?;
    }
    Ok(out)
}

/// :func:`simulate` over many members at once, in Rust, the GIL released, members spread over
/// all cores (rayon). Member ``i`` equals ``simulate`` with member ``i``'s arguments exactly.
///
/// The members are given by any of these (the others shared by every member; their leading
/// sizes must agree):
///
/// - ``model``: a sequence of N models of the same number of joints (a parameter batch);
/// - ``x0``: shape (N, nx);
/// - ``inputs``: shape (N, T, nu) (open loop);
/// - ``impulse_nm_s``: shape (N,) (closed loop).
///
/// Every other argument is :func:`simulate`'s.
///
/// Returns
/// -------
/// dict[str, numpy.ndarray]
///     ``time_secs`` (T+1,), ``state`` (N, T+1, nx), ``inputs`` (N, T, nu); closed loop also
///     ``stiffness_nm_per_rad`` (N, T+1, N_joints), ``settling_time_secs`` (N,),
///     ``peak_deflection_rad`` (N,), ``stiffness_switches`` (N,) int64.
///
/// Raises
/// ------
/// ConfigError
///     As :func:`simulate`; sizes that disagree; a member's failure names the member.
/// DivergedError
///     A member's state stopped being finite (the message names the member).
#[pyfunction]
#[pyo3(signature = (
    model,
    inputs = None,
    *,
    x0 = None,
    dt_secs = 1e-3,
    duration_secs = None,
    law = None,
    k_min_nm_per_rad = None,
    k_max_nm_per_rad = None,
    equilibrium_rad = None,
    horizon_secs = 0.0,
    accel_filter_secs = 0.0,
    impulse_nm_s = None,
    impact_at_secs = 0.2,
    impact_joint = 0,
    band_rad = 0.05,
    max_deflection_rad = 0.5
))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    model: &Bound<'py, PyAny>,
    inputs: Option<&Bound<'py, PyAny>>,
    x0: Option<&Bound<'py, PyAny>>,
    dt_secs: f64,
    duration_secs: Option<f64>,
    law: Option<&str>,
    k_min_nm_per_rad: Option<f64>,
    k_max_nm_per_rad: Option<f64>,
    equilibrium_rad: Option<&Bound<'py, PyAny>>,
    horizon_secs: f64,
    accel_filter_secs: f64,
    impulse_nm_s: Option<&Bound<'py, PyAny>>,
    impact_at_secs: f64,
    impact_joint: i64,
    band_rad: f64,
    max_deflection_rad: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let zero = PyFloat::new(py, 0.0).into_any();
    let p = parse(
        model,
        inputs,
        x0,
        dt_secs,
        duration_secs,
        law,
        k_min_nm_per_rad,
        k_max_nm_per_rad,
        equilibrium_rad,
        horizon_secs,
        accel_filter_secs,
        impulse_nm_s.unwrap_or(&zero),
        impact_at_secs,
        impact_joint,
        band_rad,
        max_deflection_rad,
        true,
    )?;
    let n = p.members;
    let results: Vec<Result<Trajectory, Fail>> = py.detach(|| {
        (0..n)
            .into_par_iter()
            .map(|i| {
                let (body, m) = p.member(i);
                run_member(body, &p.shared, &m)
            })
            .collect()
    });
    let t = p.shared.steps;
    let mut state = Vec::with_capacity(n * (t + 1) * p.nx);
    let mut inputs_out = Vec::with_capacity(n * t * p.nu);
    let mut stiffness = Vec::new();
    let mut settling = Vec::with_capacity(n);
    let mut peak = Vec::with_capacity(n);
    let mut switches = Vec::with_capacity(n);
    for (i, r) in results.into_iter().enumerate() {
        let tr = r.map_err(|e| e.into_py(Some(i)))?;
        state.extend(tr.state);
        inputs_out.extend(tr.inputs);
        stiffness.extend(tr.stiffness);
        settling.push(tr.settling_time_secs);
        peak.push(tr.peak_deflection_rad);
        switches.push(i64::from(tr.stiffness_switches));
    }
    let arr3 = |shape: (usize, usize, usize), v: Vec<f64>| -> PyResult<_> {
        numpy::ndarray::Array3::from_shape_vec(shape, v)
            .map(|a| a.into_pyarray(py))
            .map_err(|e| errors::error(Kind::Other, None, e.to_string()))
    };
    let out = PyDict::new(py);
    out.set_item("time_secs", p.time().into_pyarray(py))?;
    out.set_item("state", arr3((n, t + 1, p.nx), state)?)?;
    out.set_item("inputs", arr3((n, t, p.nu), inputs_out)?)?;
    if p.shared.law.is_some() {
        out.set_item("stiffness_nm_per_rad", arr3((n, t + 1, p.dof), stiffness)?)?;
        out.set_item("settling_time_secs", settling.into_pyarray(py))?;
        out.set_item("peak_deflection_rad", peak.into_pyarray(py))?;
        out.set_item("stiffness_switches", switches.into_pyarray(py))?;
    }
    Ok(out)
}

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<LinearSpring>()?;
    m.add_class::<QbmoveSpring>()?;
    m.add_class::<Joint>()?;
    m.add_class::<Link>()?;
    m.add_class::<Arm>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_batch, m)?)?;
    Ok(())
}
