//! Bindings of TVLQR, ILC and iLQR: `vsa.tvlqr` (the continuous backward Riccati sweep of
//! D3.2.2 eq. (79)-(80) for the joint, [`vsa_core::control::lqr::tvlqr_joint`]),
//! `vsa.discrete_tvlqr` (the backward Riccati recursion up to 8 × 4,
//! [`vsa_core::control::lqr::discrete_tvlqr`]), `vsa.IlcLearner` (the off-line learning law
//! of D3.2.2 eq. (69)-(71), (83)-(86), [`vsa_core::control::ilc`], stepped trial by trial) and
//! `vsa.ilqr` (the box-constrained iLQR of Braun et al. eq. (43)-(45),
//! [`vsa_core::control::ilqr`], on a linear plant with a quadratic cost).

use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLike1, PyArrayLike2,
    PyArrayLikeDyn,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use vsa_core::control::ilc::{self, IlcError, Mat2};
use vsa_core::control::ilqr::{
    Dynamics, Ilqr, IlqrError, IlqrProgress, Problem, QuadraticCost, Stop,
};
use vsa_core::control::lqr::{
    DiscreteSweep, JointSweep, MAX_INPUTS, MAX_STATES, PerSample, Stacked, tvlqr_joint,
};

use crate::errors::{self, Kind};
use crate::lqr::lqr_error;

fn other(e: impl ToString) -> PyErr {
    errors::error(Kind::Other, None, e.to_string())
}

/// A matrix argument given once `(rows, cols)` or per sample `(N, rows, cols)`, row-major,
/// every entry checked finite. `rows`/`cols` `None` take the given size.
struct Stack {
    rows: usize,
    cols: usize,
    /// `None`: one matrix for every sample.
    samples: Option<usize>,
    data: Vec<f64>,
}

fn stack(
    name: &str,
    x: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    rows: Option<usize>,
    cols: Option<usize>,
    what: &str,
) -> PyResult<Stack> {
    let view = x.as_array();
    let shape = view.shape().to_vec();
    let (samples, r, c) = match shape.as_slice() {
        [r, c] => (None, *r, *c),
        [n, r, c] => (Some(*n), *r, *c),
        _ => {
            return Err(errors::config(
                name,
                format!(
                    "{name} has shape {shape:?}: expected {what} as (rows, cols) for every \
                     sample or (N, rows, cols) per sample"
                ),
            ));
        }
    };
    if rows.is_some_and(|w| w != r) || cols.is_some_and(|w| w != c) {
        return Err(errors::config(
            name,
            format!("{name} has shape {shape:?}: expected {what}"),
        ));
    }
    if samples == Some(0) {
        return Err(errors::config(
            name,
            format!("{name} has shape {shape:?}: at least one sample is needed"),
        ));
    }
    // Row-major order (as `indexed_iter`, without its per-element index).
    // A contiguous array is one copy; iterating a dynamic-dimension view is slow per element.
    let data: Vec<f64> = match view.as_slice() {
        Some(x) => x.to_vec(),
        None => view.iter().copied().collect(),
    };
    if let Some(pos) = data.iter().position(|v| !v.is_finite()) {
        let mut rest = pos;
        let mut idx = vec![0; shape.len()];
        for (i, &d) in shape.iter().enumerate().rev() {
            idx[i] = rest % d.max(1);
            rest /= d.max(1);
        }
        let idx: Vec<String> = idx.iter().map(|i| i.to_string()).collect();
        return Err(errors::config(
            name,
            format!(
                "{name}[{}] = {} is not finite: every entry must be a finite number",
                idx.join(", "),
                data[pos]
            ),
        ));
    }
    Ok(Stack {
        rows: r,
        cols: c,
        samples,
        data,
    })
}

/// The common number of samples of the per-sample arguments and of `given` (a keyword).
fn common_samples(
    given: Option<(&str, usize)>,
    stacks: &[(&str, &Stack)],
    unit: &str,
) -> PyResult<usize> {
    let mut found: Option<(&str, usize)> = given;
    for &(name, s) in stacks {
        if let Some(n) = s.samples {
            match found {
                Some((other, m)) if m != n => {
                    return Err(errors::config(
                        name,
                        format!("{name} has {n} {unit} but {other} has {m}: they must agree"),
                    ));
                }
                None => found = Some((name, n)),
                _ => {}
            }
        }
    }
    match found {
        Some((_, n)) if n >= 1 => Ok(n),
        Some((name, n)) => Err(errors::config(
            name,
            format!("{name} = {n} is out of range: must be ≥ 1"),
        )),
        None => Err(errors::config(
            given.map_or("samples", |g| g.0),
            format!(
                "every matrix is constant: give the number of {unit} (keyword) or one \
                 argument per sample"
            ),
        )),
    }
}

fn finite_positive(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(errors::config(
            name,
            format!("{name} = {v} is out of range: must be a finite number > 0"),
        ))
    }
}

fn m2(d: &[f64]) -> [[f64; 2]; 2] {
    [[d[0], d[1]], [d[2], d[3]]]
}

// ---------------------------------------------------------------------------------------------
// TVLQR

/// `(K, S)`: `K` (N, m, n), `S` (N or N+1, n, n).
type Gains<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray3<f64>>);

/// Time-varying continuous LQR of the joint: the backward Riccati sweep of D3.2.2 §4.5.
///
/// Integrates eq. (80), ``Ṡ = −SA − AᵀS + SBR⁻¹BᵀS − Q`` with ``S(t_fin) = 0``, backward by
/// RK4 over the samples ``t_k = k·dt_secs``, ``k = 0 … N−1`` (``t_fin = (N−1)·dt_secs``), the
/// data linearly interpolated at the half steps (fourth order in ``dt`` for data linear in
/// ``t`` between samples, constant data included; second order for general smooth data), and
/// returns the gain of eq. (79), ``K_on = R⁻¹BᵀS`` (``u = −K_on x``). This is the core's sweep
/// for the decentralized joint of eq. (76)-(77): 2 states ``[q, q̇]``, one input. For other
/// sizes use :func:`discrete_tvlqr` (the discrete recursion, up to 8 × 4).
///
/// Parameters
/// ----------
/// A : array_like, shape (2, 2) or (N, 2, 2)
///     ``A(t_k)`` (1/s, 1/s²), constant or per sample.
/// B : array_like, shape (2, 1) or (N, 2, 1)
///     ``B(t_k)``.
/// Q : array_like, shape (2, 2) or (N, 2, 2)
///     State weight of eq. (78), symmetric positive semidefinite.
/// R : array_like, shape (1, 1) or (N, 1, 1)
///     Input weight of eq. (78), positive.
/// dt_secs : float
///     The sample period (s), ``> 0``.
/// samples : int, optional
///     ``N``; needed only when every matrix is constant (otherwise it must agree).
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (N, 1, 2)
///     ``K_on(t_k)``; ``K[N−1] = 0``.
/// S : numpy.ndarray, shape (N, 2, 2)
///     ``S(t_k)``; ``S[N−1] = 0``.
///
/// Raises
/// ------
/// ConfigError
///     A shape other than the joint's (2 states, 1 input), mismatched sample counts, a NaN, an
///     asymmetric or indefinite ``Q``, ``R ≤ 0``, ``dt_secs ≤ 0``.
/// DivergedError
///     ``S`` overflowed.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, *, dt_secs, samples=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn tvlqr<'py>(
    py: Python<'py>,
    A: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    B: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    Q: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    R: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    dt_secs: f64,
    samples: Option<usize>,
) -> PyResult<Gains<'py>> {
    const JOINT: &str = "the joint's size of D3.2.2 eq. (76)-(77) (2 states, 1 input; \
                         vsa.discrete_tvlqr takes up to 8 states × 4 inputs)";
    let a = stack("A", &A, Some(2), Some(2), &format!("(2, 2): {JOINT}"))?;
    let b = stack("B", &B, Some(2), Some(1), &format!("(2, 1): {JOINT}"))?;
    let q = stack("Q", &Q, Some(2), Some(2), "(2, 2), the shape of A")?;
    let r = stack("R", &R, Some(1), Some(1), &format!("(1, 1): {JOINT}"))?;
    let dt = finite_positive("dt_secs", dt_secs)?;
    let n = common_samples(
        samples.map(|s| ("samples", s)),
        &[("A", &a), ("B", &b), ("Q", &q), ("R", &r)],
        "samples",
    )?;
    let a2: Vec<Mat2> = a.data.chunks_exact(4).map(m2).collect();
    let b2: Vec<[f64; 2]> = b.data.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let q2: Vec<Mat2> = q.data.chunks_exact(4).map(m2).collect();
    let r1: Vec<f64> = r.data.clone();
    let sweep = JointSweep {
        dt_secs: dt,
        a: if a.samples.is_some() {
            PerSample::Samples(&a2)
        } else {
            PerSample::Constant(a2[0])
        },
        b: if b.samples.is_some() {
            PerSample::Samples(&b2)
        } else {
            PerSample::Constant(b2[0])
        },
        q: if q.samples.is_some() {
            PerSample::Samples(&q2)
        } else {
            PerSample::Constant(q2[0])
        },
        r: if r.samples.is_some() {
            PerSample::Samples(&r1)
        } else {
            PerSample::Constant(r1[0])
        },
    };
    let mut s_out = vec![[0.0; 3]; n];
    let mut k_out = vec![[0.0; 2]; n];
    py.detach(|| tvlqr_joint(&sweep, &mut s_out, &mut k_out))
        .map_err(lqr_error)?;
    let k = Array3::from_shape_vec((n, 1, 2), k_out.iter().flatten().copied().collect())
        .map_err(other)?;
    let s = Array3::from_shape_vec(
        (n, 2, 2),
        s_out
            .iter()
            .flat_map(|x| [x[0], x[1], x[1], x[2]])
            .collect(),
    )
    .map_err(other)?;
    Ok((k.into_pyarray(py), s.into_pyarray(py)))
}

/// Time-varying discrete LQR: the backward Riccati recursion (Anderson & Moore, *Optimal
/// Control* (1990) §2.4), the discrete-time counterpart of D3.2.2 eq. (79)-(80).
///
/// For ``x_{k+1} = A_k x_k + B_k u_k``, ``k = 0 … N−1``, and the cost
/// ``Σ_k (x_kᵀQ_d x_k + u_kᵀR_d u_k) + x_NᵀQf x_N`` with ``Q_d = Q·dt_secs``,
/// ``R_d = R·dt_secs`` (eq. (78) by the rectangle rule): ``S_N = Qf``,
/// ``K_k = (R_d + B_kᵀS_{k+1}B_k)⁻¹B_kᵀS_{k+1}A_k``, ``S_k = Q_d + A_kᵀS_{k+1}(A_k − B_kK_k)``;
/// the control is ``u_k = −K_k x_k``. With the exact discretization of a continuous model,
/// ``K_k`` tends to the continuous gain of :func:`tvlqr` as ``dt → 0`` (``O(dt)``).
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n) or (N, n, n)
///     ``A_k``, ``1 ≤ n ≤ 8``, constant or per step.
/// B : array_like, shape (n, m) or (N, n, m)
///     ``B_k``, ``1 ≤ m ≤ 4``.
/// Q : array_like, shape (n, n) or (N, n, n)
///     Continuous-time state weight, symmetric positive semidefinite.
/// R : array_like, shape (m, m) or (N, m, m)
///     Continuous-time input weight, symmetric positive definite.
/// dt_secs : float
///     The control period (s), ``> 0``.
/// Qf : array_like, shape (n, n), optional
///     Terminal weight ``Q_N`` (used as is), symmetric PSD; default 0.
/// steps : int, optional
///     ``N``; needed only when every matrix is constant (otherwise it must agree).
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (N, m, n)
///     ``K_k``.
/// S : numpy.ndarray, shape (N+1, n, n)
///     ``S_k``, ``S_N = Qf``.
///
/// Raises
/// ------
/// ConfigError
///     A wrong shape, a size beyond 8 states or 4 inputs, a NaN, an asymmetric or indefinite
///     weight, ``dt_secs ≤ 0``.
/// DivergedError
///     ``S`` overflowed.
#[pyfunction]
#[pyo3(signature = (A, B, Q, R, *, dt_secs, Qf=None, steps=None))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn discrete_tvlqr<'py>(
    py: Python<'py>,
    A: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    B: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    Q: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    R: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    dt_secs: f64,
    Qf: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    steps: Option<usize>,
) -> PyResult<Gains<'py>> {
    let (a, b) = dynamics(&A, &B)?;
    let (n, m) = (a.rows, b.cols);
    let q = stack(
        "Q",
        &Q,
        Some(n),
        Some(n),
        &format!("({n}, {n}), the shape of A"),
    )?;
    let r = stack(
        "R",
        &R,
        Some(m),
        Some(m),
        &format!("({m}, {m}), one row per input"),
    )?;
    let qf = match &Qf {
        Some(x) => {
            let (rows, cols, v) = crate::lqr::matrix("Qf", x)?;
            if (rows, cols) != (n, n) {
                return Err(errors::config(
                    "Qf",
                    format!("Qf has shape ({rows}, {cols}): expected ({n}, {n}), the shape of A"),
                ));
            }
            Some(v)
        }
        None => None,
    };
    let dt = finite_positive("dt_secs", dt_secs)?;
    let steps = common_samples(
        steps.map(|s| ("steps", s)),
        &[("A", &a), ("B", &b), ("Q", &q), ("R", &r)],
        "steps",
    )?;
    let st = |s: &Stack| -> Vec<f64> { s.data.clone() };
    let (av, bv, qv, rv) = (st(&a), st(&b), st(&q), st(&r));
    fn stacked<'v>(s: &Stack, v: &'v [f64]) -> Stacked<'v> {
        if s.samples.is_some() {
            Stacked::PerStep(v)
        } else {
            Stacked::Constant(v)
        }
    }
    let sweep = DiscreteSweep {
        states: n,
        inputs: m,
        steps,
        dt_secs: dt,
        a: stacked(&a, &av),
        b: stacked(&b, &bv),
        q: stacked(&q, &qv),
        r: stacked(&r, &rv),
        q_final: qf.as_deref(),
    };
    let mut s_out = vec![0.0; (steps + 1) * n * n];
    let mut k_out = vec![0.0; steps * m * n];
    py.detach(|| vsa_core::control::lqr::discrete_tvlqr(&sweep, &mut s_out, &mut k_out))
        .map_err(lqr_error)?;
    let k = Array3::from_shape_vec((steps, m, n), k_out).map_err(other)?;
    let s = Array3::from_shape_vec((steps + 1, n, n), s_out).map_err(other)?;
    Ok((k.into_pyarray(py), s.into_pyarray(py)))
}

/// `A` (n × n, or a stack of them) and `B` (n × m, or a stack), their sizes within what the core's
/// fixed storage holds (`MAX_STATES` × `MAX_INPUTS`).
fn dynamics(
    a_in: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    b_in: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
) -> PyResult<(Stack, Stack)> {
    let a = stack("A", a_in, None, None, "a square (n, n) matrix")?;
    let n = a.rows;
    if a.cols != n {
        return Err(errors::config(
            "A",
            format!(
                "A has {} rows and {} columns: expected a square (n, n) matrix",
                a.rows, a.cols
            ),
        ));
    }
    size_check("A", "states", n, MAX_STATES)?;
    let b = stack(
        "B",
        b_in,
        Some(n),
        None,
        &format!("({n}, m), as many rows as A"),
    )?;
    size_check("B", "inputs", b.cols, MAX_INPUTS)?;
    Ok((a, b))
}

fn size_check(name: &str, what: &str, v: usize, max: usize) -> PyResult<()> {
    if (1..=max).contains(&v) {
        Ok(())
    } else {
        Err(errors::config(
            name,
            format!("{name} has {v} {what}: 1 to {max} {what} are supported (fixed storage)"),
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// ILC

fn ilc_error(e: IlcError) -> PyErr {
    let message = e.to_string();
    match e {
        IlcError::Config(c) => errors::from_config(c),
        IlcError::BadSample {
            buffer: "ff_next", ..
        } => errors::error(Kind::Diverged, Some("error"), message),
        IlcError::BufferLength { buffer, .. } | IlcError::BadSample { buffer, .. } => {
            errors::config(buffer, message)
        }
        IlcError::Eq86Undefined { .. } => errors::error(Kind::Config, None, message),
        _ => errors::error(Kind::Other, None, message),
    }
}

fn vector(
    name: &str,
    x: &PyArrayLike1<'_, f64, AllowTypeChange>,
    len: usize,
) -> PyResult<Vec<f64>> {
    let view = x.as_array();
    if view.len() != len {
        return Err(errors::config(
            name,
            format!(
                "{name} has shape ({},): expected ({len},), one entry per sample",
                view.len()
            ),
        ));
    }
    let mut out = Vec::with_capacity(len);
    for (i, &v) in view.iter().enumerate() {
        if !v.is_finite() {
            return Err(errors::config(
                name,
                format!("{name}[{i}] = {v} is not finite: every entry must be a finite number"),
            ));
        }
        out.push(v);
    }
    Ok(out)
}

/// The iterative learning controller of D3.2.2 §4 (eq. (69)-(71), (79)-(86)) for one joint,
/// stepped trial by trial.
///
/// At construction, along the desired trajectory ``q_d(t_k)``, ``q̇_d(t_k)`` and the joint's
/// linearization eq. (76)-(77) (``ẋ = A(t)x + B(t)r``, ``B = [0, b]ᵀ``): the TVLQR of
/// eq. (79)-(80) (:func:`tvlqr`: ``S(t)``, the on-line gain ``K_on = R⁻¹BᵀS``) and the off-line
/// gains of eq. (83), (85), (86) (``K_doff = (1 + α)/b``, ``α = ε(1 + R⁻¹BᵀSB)``,
/// ``K_poff = (∫K_pon/∫K_don)·K_doff``), all in continuous-time units (docs/ilc.md). Trial
/// ``k`` plays ``r^k = ff^k + K_on e^k`` (``e = x_d − x``); :meth:`update` then learns
/// ``ff^{k+1} = r^k + K_off e^k`` (eq. (69)-(71)), followed by the zero-phase Q-filter
/// ``ff ← r⁰ + Q(ff − r⁰)`` when ``q_filter_hz`` is given (the robust variant of docs/ilc.md).
/// The eq. (82) convergence factor ``|1 − K_off B| / |1 + R⁻¹BᵀSB|`` is ``ε`` at every sample.
///
/// Parameters
/// ----------
/// q_rad, qd_rad_per_sec : array_like, shape (N,)
///     The desired trajectory (rad, rad/s) at ``t_k = k·dt_secs``.
/// A : array_like, shape (2, 2) or (N, 2, 2)
///     ``A(t_k)`` of eq. (77), ``[[0, 1], [−σ/I, −β/I]]``.
/// b_rad_per_s2_per_rad : array_like, shape () or (N,)
///     ``b(t_k) = σ/I`` of ``B = [0, b]ᵀ``, nonzero.
/// dt_secs : float
///     The control period (s).
/// q_weight : array_like, shape (2, 2)
///     ``Q`` of eq. (78), symmetric PSD.
/// r_weight : float
///     ``R`` of eq. (78), ``> 0`` (the paper's experiments: 3, 1, 2).
/// epsilon : float, default 0.9
///     ``ε ∈ [0, 1)`` of eq. (85).
/// feedforward_rad : array_like, shape (N,), optional
///     ``r⁰``, the first trial's feed-forward and the Q-filter's reference (rad); default 0.
/// q_filter_hz : float, optional
///     The Q-filter's cut-off (Hz), below Nyquist; ``None``: the literal law.
///
/// Raises
/// ------
/// ConfigError
///     Wrong shapes, NaN, ``R ≤ 0``, ``ε ∉ [0, 1)``, ``b = 0``, a cut-off at or above Nyquist.
#[pyclass(module = "vsa._vsa", name = "IlcLearner")]
pub struct IlcLearner {
    q_rad: Vec<f64>,
    qd_rad_per_sec: Vec<f64>,
    a: Vec<Mat2>,
    b: Vec<f64>,
    dt_secs: f64,
    q_weight: [f64; 4],
    r_weight: f64,
    epsilon: f64,
    r0_rad: Vec<f64>,
    q_filter_hz: Option<f64>,
    s: Vec<Mat2>,
    k_on: Vec<[f64; 2]>,
    k_off: Vec<[f64; 2]>,
    report: ilc::GainReport,
    ff_rad: Vec<f64>,
    iteration: usize,
}

fn array2(rows: usize, cols: usize, v: Vec<f64>) -> PyResult<Array2<f64>> {
    Array2::from_shape_vec((rows, cols), v).map_err(other)
}

#[pymethods]
impl IlcLearner {
    #[new]
    #[pyo3(signature = (
        q_rad, qd_rad_per_sec, A, b_rad_per_s2_per_rad, *, dt_secs, q_weight, r_weight,
        epsilon = 0.9, feedforward_rad = None, q_filter_hz = None
    ))]
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        q_rad: PyArrayLike1<'_, f64, AllowTypeChange>,
        qd_rad_per_sec: PyArrayLike1<'_, f64, AllowTypeChange>,
        A: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        b_rad_per_s2_per_rad: PyArrayLikeDyn<'_, f64, AllowTypeChange>,
        dt_secs: f64,
        q_weight: PyArrayLike2<'_, f64, AllowTypeChange>,
        r_weight: f64,
        epsilon: f64,
        feedforward_rad: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        q_filter_hz: Option<f64>,
    ) -> PyResult<Self> {
        let n = q_rad.as_array().len();
        if n == 0 {
            return Err(errors::config(
                "q_rad",
                "q_rad is empty: the trajectory needs at least one sample",
            ));
        }
        let q = vector("q_rad", &q_rad, n)?;
        let qd = vector("qd_rad_per_sec", &qd_rad_per_sec, n)?;
        let a = stack("A", &A, Some(2), Some(2), "(2, 2) or (N, 2, 2), eq. (77)")?;
        if a.samples.is_some_and(|s| s != n) {
            return Err(errors::config(
                "A",
                format!(
                    "A has {} samples: expected {n}, those of q_rad",
                    a.samples.unwrap_or(0)
                ),
            ));
        }
        let a: Vec<Mat2> = if a.samples.is_some() {
            a.data.chunks_exact(4).map(m2).collect()
        } else {
            vec![m2(&a.data); n]
        };
        let bv = b_rad_per_s2_per_rad.as_array();
        let b: Vec<f64> = match bv.ndim() {
            0 => vec![bv.iter().copied().next().unwrap_or(f64::NAN); n],
            1 if bv.len() == n => bv.iter().copied().collect(),
            _ => {
                return Err(errors::config(
                    "b_rad_per_s2_per_rad",
                    format!(
                        "b_rad_per_s2_per_rad has shape {:?}: expected a number or ({n},)",
                        bv.shape()
                    ),
                ));
            }
        };
        for (i, &v) in b.iter().enumerate() {
            if !(v.is_finite() && v != 0.0) {
                return Err(errors::config(
                    "b_rad_per_s2_per_rad",
                    format!(
                        "b_rad_per_s2_per_rad[{i}] = {v}: must be finite and nonzero \
                         (B = [0, b]ᵀ of eq. (77))"
                    ),
                ));
            }
        }
        let dt = finite_positive("dt_secs", dt_secs)?;
        let (qr, qc, qw) = crate::lqr::matrix("q_weight", &q_weight)?;
        if (qr, qc) != (2, 2) {
            return Err(errors::config(
                "q_weight",
                format!("q_weight has shape ({qr}, {qc}): expected (2, 2)"),
            ));
        }
        let r0 = match &feedforward_rad {
            Some(f) => vector("feedforward_rad", f, n)?,
            None => vec![0.0; n],
        };
        if let Some(fc) = q_filter_hz {
            ilc::Butterworth2::new(fc, dt).map_err(|e| {
                errors::config(
                    "q_filter_hz",
                    e.to_string().replace("cutoff_hz", "q_filter_hz"),
                )
            })?;
        }
        let qw = [qw[0], qw[1], qw[2], qw[3]];
        let (s, k_on, k_off, report) = py.detach(|| gains(&a, &b, dt, qw, r_weight, epsilon))?;
        Ok(Self {
            q_rad: q,
            qd_rad_per_sec: qd,
            a,
            b,
            dt_secs: dt,
            q_weight: qw,
            r_weight,
            epsilon,
            ff_rad: r0.clone(),
            r0_rad: r0,
            q_filter_hz,
            s,
            k_on,
            k_off,
            report,
            iteration: 0,
        })
    }

    /// Learn the next feed-forward from trial ``k``'s error (eq. (69)-(71)).
    ///
    /// ``ff^{k+1} = r^k + K_off e^k``, then the Q-filter if the learner has one; the learner's
    /// feed-forward becomes ``ff^{k+1}`` and :attr:`iteration` grows by one.
    ///
    /// Parameters
    /// ----------
    /// error : array_like, shape (N, 2)
    ///     ``e^k(t_j) = x_d(t_j) − x(t_j)``: ``[q_d − q, q̇_d − q̇]`` (rad, rad/s) at each sample.
    /// applied_rad : array_like, shape (N,), optional
    ///     ``r^k``, the input actually applied (rad); default ``ff^k + K_on e^k``, the law of
    ///     eq. (69)-(70) the trial played (give it when the device clamped or delayed it).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (N,)
    ///     ``ff^{k+1}`` (rad).
    #[pyo3(signature = (error, *, applied_rad = None))]
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        error: PyArrayLike2<'py, f64, AllowTypeChange>,
        applied_rad: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let n = self.q_rad.len();
        let (rows, cols, e) = crate::lqr::matrix("error", &error)?;
        if (rows, cols) != (n, 2) {
            return Err(errors::config(
                "error",
                format!(
                    "error has shape ({rows}, {cols}): expected ({n}, 2), [q_d − q, q̇_d − q̇] \
                     per sample"
                ),
            ));
        }
        let applied: Vec<f64> = match &applied_rad {
            Some(a) => vector("applied_rad", a, n)?,
            None => (0..n)
                .map(|j| {
                    self.ff_rad[j] + self.k_on[j][0] * e[2 * j] + self.k_on[j][1] * e[2 * j + 1]
                })
                .collect(),
        };
        // The core's update with x_d = 0 and x = −e: (0 − (−e)) is e exactly.
        let measured: Vec<[f64; 2]> = e.chunks_exact(2).map(|c| [-c[0], -c[1]]).collect();
        let zeros = vec![0.0; n];
        let mut next = vec![0.0; n];
        py.detach(|| {
            ilc::update(&applied, &measured, &zeros, &zeros, &self.k_off, &mut next)?;
            ilc::q_filter(&mut next, &self.r0_rad, self.q_filter_hz, self.dt_secs)
        })
        .map_err(ilc_error)?;
        self.ff_rad.clone_from(&next);
        self.iteration += 1;
        Ok(next.into_pyarray(py))
    }

    /// The current feed-forward ``ff^k`` (rad), shape (N,).
    #[getter]
    fn feedforward_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.ff_rad.clone().into_pyarray(py)
    }

    /// ``r⁰``, the first trial's feed-forward (rad), shape (N,).
    #[getter]
    fn nominal_feedforward_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.r0_rad.clone().into_pyarray(py)
    }

    /// The number of updates done (0 before the first).
    #[getter]
    fn iteration(&self) -> usize {
        self.iteration
    }

    /// The horizon ``N`` (samples).
    #[getter]
    fn samples(&self) -> usize {
        self.q_rad.len()
    }

    /// The control period (s).
    #[getter]
    fn dt_secs(&self) -> f64 {
        self.dt_secs
    }

    /// ``K_on(t_k) = R⁻¹BᵀS`` of eq. (79), shape (N, 2): the on-line feedback ``K_on e``.
    #[getter]
    fn k_on<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.k_on.len();
        Ok(array2(n, 2, self.k_on.iter().flatten().copied().collect())?.into_pyarray(py))
    }

    /// ``K_off(t_k) = [K_poff, K_doff]`` of eq. (83), (85), (86), shape (N, 2).
    #[getter]
    fn k_off<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.k_off.len();
        Ok(array2(n, 2, self.k_off.iter().flatten().copied().collect())?.into_pyarray(py))
    }

    /// ``S(t_k)`` of eq. (80), shape (N, 2, 2).
    #[getter]
    fn s<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let n = self.s.len();
        Ok(Array3::from_shape_vec(
            (n, 2, 2),
            self.s.iter().flatten().flatten().copied().collect(),
        )
        .map_err(other)?
        .into_pyarray(py))
    }

    /// The largest eq. (82) convergence factor over the horizon (``ε`` for eq. (83), (85)).
    #[getter]
    fn convergence_factor(&self) -> f64 {
        self.report.max_convergence_factor
    }

    /// ``∫K_pon dt / ∫K_don dt`` of eq. (86) (1/s).
    #[getter]
    fn position_velocity_ratio_per_sec(&self) -> f64 {
        self.report.position_velocity_ratio_per_sec
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let n = self.q_rad.len();
        let a = Array3::from_shape_vec(
            (n, 2, 2),
            self.a.iter().flatten().flatten().copied().collect(),
        )
        .map_err(other)?;
        let args = PyTuple::new(
            py,
            [
                self.q_rad.clone().into_pyarray(py).into_any(),
                self.qd_rad_per_sec.clone().into_pyarray(py).into_any(),
                a.into_pyarray(py).into_any(),
                self.b.clone().into_pyarray(py).into_any(),
            ],
        )?;
        let kw = PyDict::new(py);
        kw.set_item("dt_secs", self.dt_secs)?;
        kw.set_item(
            "q_weight",
            array2(2, 2, self.q_weight.to_vec())?.into_pyarray(py),
        )?;
        kw.set_item("r_weight", self.r_weight)?;
        kw.set_item("epsilon", self.epsilon)?;
        kw.set_item("feedforward_rad", self.r0_rad.clone().into_pyarray(py))?;
        kw.set_item("q_filter_hz", self.q_filter_hz)?;
        Ok((args, kw))
    }

    fn __getstate__<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, usize) {
        (self.ff_rad.clone().into_pyarray(py), self.iteration)
    }

    fn __setstate__(
        &mut self,
        state: (PyArrayLike1<'_, f64, AllowTypeChange>, usize),
    ) -> PyResult<()> {
        let ff = vector("feedforward_rad", &state.0, self.q_rad.len())?;
        self.ff_rad = ff;
        self.iteration = state.1;
        Ok(())
    }

    fn __repr__(&self) -> String {
        format!(
            "IlcLearner(samples={}, dt_secs={}, r_weight={}, epsilon={}, q_filter_hz={:?}, \
             iteration={})",
            self.q_rad.len(),
            self.dt_secs,
            self.r_weight,
            self.epsilon,
            self.q_filter_hz,
            self.iteration
        )
    }
}

type GainSet = (Vec<Mat2>, Vec<[f64; 2]>, Vec<[f64; 2]>, ilc::GainReport);

/// The TVLQR (eq. (79)-(80)) and the off-line gains (eq. (83), (85), (86)), as
/// `vsa_cli::experiments::ilc::JointPlan::new` computes them.
fn gains(a: &[Mat2], b: &[f64], dt: f64, q: [f64; 4], r: f64, eps: f64) -> PyResult<GainSet> {
    let n = a.len();
    let b_col: Vec<[f64; 2]> = b.iter().map(|&x| [0.0, x]).collect();
    let mut s3 = vec![[0.0; 3]; n];
    let mut k_on = vec![[0.0; 2]; n];
    tvlqr_joint(
        &JointSweep {
            dt_secs: dt,
            a: PerSample::Samples(a),
            b: PerSample::Samples(&b_col),
            q: PerSample::Constant([[q[0], q[1]], [q[2], q[3]]]),
            r: PerSample::Constant(r),
        },
        &mut s3,
        &mut k_on,
    )
    .map_err(|e| match e {
        vsa_core::control::lqr::LqrError::NotPositiveDefinite { field: "r", .. }
        | vsa_core::control::lqr::LqrError::NonFinite { field: "r", .. } => errors::config(
            "r_weight",
            format!("r_weight = {r} is out of range: must be a finite number > 0"),
        ),
        vsa_core::control::lqr::LqrError::NotSymmetric { .. }
        | vsa_core::control::lqr::LqrError::NotPositiveSemidefinite { .. } => {
            errors::config("q_weight", e.to_string().replace("q ", "q_weight "))
        }
        other => lqr_error(other),
    })?;
    let s: Vec<Mat2> = s3.iter().map(|x| [[x[0], x[1]], [x[1], x[2]]]).collect();
    let mut k_off = vec![[0.0; 2]; n];
    let report = ilc::offline_gains(&s, b, r, eps, &mut k_off).map_err(ilc_error)?;
    Ok((s, k_on, k_off, report))
}

// ---------------------------------------------------------------------------------------------
// iLQR

/// The linear plant `x_{k+1} = A_k x_k + B_k u_k` (constant or per step) as iLQR dynamics.
struct Linear<const NX: usize, const NU: usize> {
    a: Vec<SMatrix<f64, NX, NX>>,
    b: Vec<SMatrix<f64, NX, NU>>,
}

impl<const NX: usize, const NU: usize> Linear<NX, NU> {
    fn at(&self, k: usize) -> (SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>) {
        let a = self
            .a
            .get(k)
            .or(self.a.first())
            .copied()
            .unwrap_or_else(SMatrix::zeros);
        let b = self
            .b
            .get(k)
            .or(self.b.first())
            .copied()
            .unwrap_or_else(SMatrix::zeros);
        (a, b)
    }
}

impl<const NX: usize, const NU: usize> Dynamics<NX, NU> for Linear<NX, NU> {
    type Error = core::convert::Infallible;
    fn step(
        &self,
        k: usize,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Result<SVector<f64, NX>, Self::Error> {
        let (a, b) = self.at(k);
        Ok(a * x + b * u)
    }
    fn jacobians(
        &self,
        k: usize,
        _x: &SVector<f64, NX>,
        _u: &SVector<f64, NU>,
    ) -> Result<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>), Self::Error> {
        Ok(self.at(k))
    }
}

/// The problem from Python, row-major, sizes checked.
struct IlqrInput {
    n: usize,
    m: usize,
    horizon: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    q: Vec<f64>,
    r: Vec<f64>,
    qf: Vec<f64>,
    x_ref: Vec<f64>,
    u_ref: Vec<f64>,
    x0: Vec<f64>,
    u_lo: Vec<f64>,
    u_hi: Vec<f64>,
    u: Vec<f64>,
    options: Ilqr,
}

struct IlqrOutput {
    x: Vec<f64>,
    u: Vec<f64>,
    gains: Vec<f64>,
    feedforward: Vec<f64>,
    costs: Vec<f64>,
    steps: Vec<f64>,
    stop: &'static str,
    detail: String,
    converged: bool,
    iterations: usize,
    backward_passes: usize,
    initial_cost: f64,
    cost: f64,
    projected_gradient: f64,
    projected_gradient_relative: f64,
    active: usize,
    mu: f64,
}

fn solve_sized<const NX: usize, const NU: usize>(inp: IlqrInput) -> Result<IlqrOutput, IlqrError> {
    let IlqrInput {
        horizon,
        a,
        b,
        q,
        r,
        qf,
        x_ref,
        u_ref,
        x0,
        u_lo,
        u_hi,
        mut u,
        options,
        ..
    } = inp;
    let dynamics = Linear::<NX, NU> {
        a: a.chunks_exact(NX * NX)
            .map(SMatrix::<f64, NX, NX>::from_row_slice)
            .collect(),
        b: b.chunks_exact(NX * NU)
            .map(SMatrix::<f64, NX, NU>::from_row_slice)
            .collect(),
    };
    let cost = QuadraticCost::new(
        SMatrix::<f64, NX, NX>::from_row_slice(&q),
        SMatrix::<f64, NU, NU>::from_row_slice(&r),
        SMatrix::<f64, NX, NX>::from_row_slice(&qf),
    )
    .with_reference(
        SVector::<f64, NX>::from_row_slice(&x_ref),
        SVector::<f64, NU>::from_row_slice(&u_ref),
    );
    let problem = Problem {
        dynamics: &dynamics,
        cost: &cost,
        x0: SVector::<f64, NX>::from_row_slice(&x0),
        u_lo: &u_lo,
        u_hi: &u_hi,
        horizon,
    };
    let mut x = vec![0.0; (horizon + 1) * NX];
    let mut gains = vec![0.0; horizon * NU * NX];
    let mut feedforward = vec![0.0; horizon * NU];
    let mut x_trial = vec![0.0; (horizon + 1) * NX];
    let mut u_trial = vec![0.0; horizon * NU];
    let mut costs = Vec::new();
    let mut steps = Vec::new();
    let report = options.solve_observed(
        &problem,
        &mut vsa_core::control::ilqr::IlqrWorkspace {
            x: &mut x,
            u: &mut u,
            gains: &mut gains,
            feedforward: &mut feedforward,
            x_trial: &mut x_trial,
            u_trial: &mut u_trial,
        },
        &mut |p: &IlqrProgress| {
            costs.push(p.cost);
            steps.push(p.step);
        },
    )?;
    costs.insert(0, report.initial_cost);
    let stop = match report.stop {
        Stop::ConvergedGradient => "converged_gradient",
        Stop::ConvergedCost => "converged_cost",
        Stop::MaxIterations => "max_iterations",
        Stop::LineSearchFailed { .. } => "line_search_failed",
        Stop::RegularizationLimit { .. } => "regularization_limit",
        Stop::NonFinite { .. } => "non_finite",
        Stop::Diverged { .. } => "diverged",
        Stop::Model { .. } => "model",
    };
    Ok(IlqrOutput {
        x,
        u,
        gains,
        feedforward,
        costs,
        steps,
        stop,
        detail: format!("{:?}", report.stop),
        converged: report.stop.converged(),
        iterations: report.iterations,
        backward_passes: report.backward_passes,
        initial_cost: report.initial_cost,
        cost: report.cost,
        projected_gradient: report.projected_gradient,
        projected_gradient_relative: report.projected_gradient_relative,
        active: report.active,
        mu: report.mu,
    })
}

fn solve_nu<const NX: usize>(inp: IlqrInput) -> Result<IlqrOutput, IlqrError> {
    match inp.m {
        1 => solve_sized::<NX, 1>(inp),
        2 => solve_sized::<NX, 2>(inp),
        3 => solve_sized::<NX, 3>(inp),
        _ => solve_sized::<NX, 4>(inp),
    }
}

/// One monomorphization per size, `1 ≤ n ≤ 8`, `1 ≤ m ≤ 4` (checked before).
fn solve_any(inp: IlqrInput) -> Result<IlqrOutput, IlqrError> {
    match inp.n {
        1 => solve_nu::<1>(inp),
        2 => solve_nu::<2>(inp),
        3 => solve_nu::<3>(inp),
        4 => solve_nu::<4>(inp),
        5 => solve_nu::<5>(inp),
        6 => solve_nu::<6>(inp),
        7 => solve_nu::<7>(inp),
        _ => solve_nu::<8>(inp),
    }
}

/// A bound argument: `(m,)` for every step or `(N, m)` per step; ±inf allowed, NaN not.
fn bound(
    name: &str,
    x: Option<&PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
    m: usize,
    horizon: usize,
    default: f64,
) -> PyResult<Vec<f64>> {
    let Some(x) = x else {
        return Ok(vec![default; m]);
    };
    let view = x.as_array();
    let shape = view.shape().to_vec();
    let ok = match shape.as_slice() {
        [c] => *c == m,
        [h, c] => *h == horizon && *c == m,
        _ => false,
    };
    if !ok {
        return Err(errors::config(
            name,
            format!(
                "{name} has shape {shape:?}: expected ({m},) for every step or ({horizon}, {m}) \
                 per step"
            ),
        ));
    }
    let v: Vec<f64> = view.iter().copied().collect();
    if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| x.is_nan()) {
        return Err(errors::config(
            name,
            format!("{name}[{i}] = {x}: a bound must be a number (±inf for none)"),
        ));
    }
    Ok(v)
}

fn ilqr_error(e: IlqrError) -> PyErr {
    let message = e.to_string();
    match e {
        IlqrError::Config(c) => errors::from_config(c),
        IlqrError::EmptyHorizon => errors::config("horizon", message),
        IlqrError::BufferTooShort { field, .. } => errors::config(field, message),
        IlqrError::BoundLength { field, .. } => errors::config(field, message),
        IlqrError::InfeasibleBox { .. } => errors::config("u_lo", message),
        IlqrError::NonFiniteInitialState { .. } => errors::config("x0", message),
        IlqrError::NonFiniteGuess { .. } => errors::config("u_init", message),
    }
}

fn flat_vector(
    name: &str,
    x: Option<&PyArrayLike1<'_, f64, AllowTypeChange>>,
    len: usize,
    what: &str,
) -> PyResult<Vec<f64>> {
    match x {
        None => Ok(vec![0.0; len]),
        Some(x) => {
            let view = x.as_array();
            if view.len() != len {
                return Err(errors::config(
                    name,
                    format!(
                        "{name} has shape ({},): expected ({len},), {what}",
                        view.len()
                    ),
                ));
            }
            let v: Vec<f64> = view.iter().copied().collect();
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(errors::config(
                    name,
                    format!("{name}[{i}] = {x} is not finite: every entry must be a finite number"),
                ));
            }
            Ok(v)
        }
    }
}

/// Box-constrained iterative LQR (control-limited DDP) on a linear plant with a quadratic cost.
///
/// Minimizes Braun et al. (*Robots driven by compliant actuators: optimal control under
/// actuation constraints*) eq. (43)-(45), discretized:
/// ``J = ½(x_N − x_ref)ᵀQf(x_N − x_ref) + Σ_k ½[(x_k − x_ref)ᵀQ(x_k − x_ref)
/// + (u_k − u_ref)ᵀR(u_k − u_ref)]`` subject to ``x_{k+1} = A_k x_k + B_k u_k`` and
/// ``u_lo ≤ u_k ≤ u_hi``, by the core's iLQR: backward pass, the box-QP of Tassa, Erez &
/// Todorov (ICRA 2014, Alg. 2) per step, a forward line search with the Armijo test, and
/// Levenberg-Marquardt regularization. The feedback is ``u = ū + αk − K(x − x̄)``; on a
/// problem whose box is inactive ``K_k`` is the gain of :func:`discrete_tvlqr` (with
/// ``Q = Q_c·dt``, ``R = R_c·dt``) and one iteration reaches the optimum.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n) or (N, n, n)
///     The discrete plant's ``A_k``, ``1 ≤ n ≤ 8``.
/// B : array_like, shape (n, m) or (N, n, m)
///     ``B_k``, ``1 ≤ m ≤ 4``.
/// Q : array_like, shape (n, n)
///     Running state weight per step (used as given; pass it symmetric).
/// R : array_like, shape (m, m)
///     Running input weight per step.
/// x0 : array_like, shape (n,)
///     The initial state.
/// horizon : int
///     ``N ≥ 1``, the number of steps; must agree with per-step ``A``, ``B``.
/// Qf : array_like, shape (n, n), optional
///     Terminal weight; default 0.
/// u_lo, u_hi : array_like, shape (m,) or (N, m), optional
///     The box of eq. (45); ``±inf`` for none (the default).
/// u_init : array_like, shape (N, m), optional
///     The initial guess (projected on the box); default 0.
/// x_ref : array_like, shape (n,), optional
///     The state reference; default 0.
/// u_ref : array_like, shape (m,), optional
///     The input reference; default 0.
/// max_iterations : int, default 100
/// tol_gradient : float, default 1e-10
///     Stop when the relative projected gradient is at most this.
/// tol_cost : float, default 1e-14
///     Stop when a step's relative cost reduction is at most this.
///
/// Returns
/// -------
/// dict
///     ``x`` (N+1, n), ``u`` (N, m), ``gains`` (N, m, n), ``feedforward`` (N, m),
///     ``cost_per_iteration`` (the initial cost, then the cost after each iteration),
///     ``step_per_iteration`` (the accepted ``α``, 0 when none), ``converged`` (bool),
///     ``stop`` (``"converged_gradient"``, ``"converged_cost"``, ``"max_iterations"``,
///     ``"line_search_failed"``, ``"regularization_limit"``, ``"non_finite"``,
///     ``"diverged"``), ``stop_detail``, ``iterations`` (accepted steps),
///     ``backward_passes``, ``initial_cost``, ``cost``, ``projected_gradient``,
///     ``projected_gradient_relative``, ``active`` (controls at a bound), ``mu``.
///
/// Raises
/// ------
/// ConfigError
///     A wrong shape, a size beyond 8 × 4, a NaN, an empty box (``u_lo > u_hi``), an option
///     out of range.
#[pyfunction]
#[pyo3(signature = (
    A, B, Q, R, x0, *, horizon, Qf=None, u_lo=None, u_hi=None, u_init=None, x_ref=None,
    u_ref=None, max_iterations=100, tol_gradient=1e-10, tol_cost=1e-14
))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn ilqr<'py>(
    py: Python<'py>,
    A: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    B: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    Q: PyArrayLike2<'py, f64, AllowTypeChange>,
    R: PyArrayLike2<'py, f64, AllowTypeChange>,
    x0: PyArrayLike1<'py, f64, AllowTypeChange>,
    horizon: usize,
    Qf: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    u_lo: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    u_hi: Option<PyArrayLikeDyn<'py, f64, AllowTypeChange>>,
    u_init: Option<PyArrayLike2<'py, f64, AllowTypeChange>>,
    x_ref: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    u_ref: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    max_iterations: usize,
    tol_gradient: f64,
    tol_cost: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if horizon == 0 {
        return Err(errors::config(
            "horizon",
            "horizon = 0 is out of range: must be ≥ 1",
        ));
    }
    let (a, b) = dynamics(&A, &B)?;
    let (n, m) = (a.rows, b.cols);
    common_samples(Some(("horizon", horizon)), &[("A", &a), ("B", &b)], "steps")?;
    let square = |name: &str, x: &PyArrayLike2<'py, f64, AllowTypeChange>, k: usize| {
        let (r, c, v) = crate::lqr::matrix(name, x)?;
        if (r, c) != (k, k) {
            return Err(errors::config(
                name,
                format!("{name} has shape ({r}, {c}): expected ({k}, {k})"),
            ));
        }
        Ok(v)
    };
    let q = square("Q", &Q, n)?;
    let r = square("R", &R, m)?;
    let qf = match &Qf {
        Some(x) => square("Qf", x, n)?,
        None => vec![0.0; n * n],
    };
    let x0 = flat_vector("x0", Some(&x0), n, "one entry per state")?;
    let x_ref = flat_vector("x_ref", x_ref.as_ref(), n, "one entry per state")?;
    let u_ref = flat_vector("u_ref", u_ref.as_ref(), m, "one entry per input")?;
    let u_lo = bound("u_lo", u_lo.as_ref(), m, horizon, f64::NEG_INFINITY)?;
    let u_hi = bound("u_hi", u_hi.as_ref(), m, horizon, f64::INFINITY)?;
    let u = match &u_init {
        None => vec![0.0; horizon * m],
        Some(x) => {
            let (rows, cols, v) = crate::lqr::matrix("u_init", x)?;
            if (rows, cols) != (horizon, m) {
                return Err(errors::config(
                    "u_init",
                    format!("u_init has shape ({rows}, {cols}): expected ({horizon}, {m})"),
                ));
            }
            v
        }
    };
    let options = Ilqr {
        max_iterations,
        tol_gradient,
        tol_cost,
        ..Ilqr::default()
    };
    let inp = IlqrInput {
        n,
        m,
        horizon,
        a: a.data,
        b: b.data,
        q,
        r,
        qf,
        x_ref,
        u_ref,
        x0,
        u_lo,
        u_hi,
        u,
        options,
    };
    let out = py.detach(|| solve_any(inp)).map_err(ilqr_error)?;
    let d = PyDict::new(py);
    d.set_item("x", array2(horizon + 1, n, out.x)?.into_pyarray(py))?;
    d.set_item("u", array2(horizon, m, out.u)?.into_pyarray(py))?;
    d.set_item(
        "gains",
        Array3::from_shape_vec((horizon, m, n), out.gains)
            .map_err(other)?
            .into_pyarray(py),
    )?;
    d.set_item(
        "feedforward",
        array2(horizon, m, out.feedforward)?.into_pyarray(py),
    )?;
    d.set_item(
        "cost_per_iteration",
        Array1::from(out.costs).into_pyarray(py),
    )?;
    d.set_item(
        "step_per_iteration",
        Array1::from(out.steps).into_pyarray(py),
    )?;
    d.set_item("converged", out.converged)?;
    d.set_item("stop", out.stop)?;
    d.set_item("stop_detail", out.detail)?;
    d.set_item("iterations", out.iterations)?;
    d.set_item("backward_passes", out.backward_passes)?;
    d.set_item("initial_cost", out.initial_cost)?;
    d.set_item("cost", out.cost)?;
    d.set_item("projected_gradient", out.projected_gradient)?;
    d.set_item(
        "projected_gradient_relative",
        out.projected_gradient_relative,
    )?;
    d.set_item("active", out.active)?;
    d.set_item("mu", out.mu)?;
    Ok(d)
}

/// Adds this module's classes and functions to `vsa._vsa`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tvlqr, m)?)?;
    m.add_function(wrap_pyfunction!(discrete_tvlqr, m)?)?;
    m.add_function(wrap_pyfunction!(ilqr, m)?)?;
    m.add_class::<IlcLearner>()?;
    Ok(())
}
