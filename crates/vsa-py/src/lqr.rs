//! `vsa.lqr`: the steady-state continuous LQR, the core's runtime-size solver
//! ([`vsa_core::control::lqr::lqr`]: fixed storage up to 8 states × 4 inputs, one code path).

use numpy::{AllowTypeChange, Complex64, IntoPyArray, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;
use vsa_core::control::lqr::{LqrError, MAX_INPUTS, MAX_STATES, lqr as core_lqr};

use crate::errors::{self, Kind};

/// A matrix argument as a row-major vector with its shape, checked finite.
pub fn matrix(
    name: &str,
    m: &PyArrayLike2<'_, f64, AllowTypeChange>,
) -> PyResult<(usize, usize, Vec<f64>)> {
    let view = m.as_array();
    let (rows, cols) = view.dim();
    let mut out = Vec::with_capacity(rows * cols);
    for ((i, j), &x) in view.indexed_iter() {
        if !x.is_finite() {
            return Err(errors::config(
                name,
                format!(
                    "{name}[{i}, {j}] = {x} is not finite: every entry must be a finite number"
                ),
            ));
        }
        out.push(x);
    }
    Ok((rows, cols, out))
}

fn shape_error(name: &str, got: (usize, usize), want: &str) -> PyErr {
    errors::config(
        name,
        format!("{name} has shape ({}, {}): expected {want}", got.0, got.1),
    )
}

/// Map the core's LQR error to its exception: bad data are `ConfigError`s naming the argument;
/// no stabilizing solution and a failed iteration are `ConvergenceError`s; overflow is
/// `DivergedError`.
pub fn lqr_error(e: LqrError) -> PyErr {
    let message = e.to_string();
    match e {
        LqrError::Size { field, .. }
        | LqrError::Length { field, .. }
        | LqrError::NonFinite { field, .. }
        | LqrError::NotSymmetric { field, .. }
        | LqrError::NotPositiveDefinite { field, .. }
        | LqrError::NotPositiveSemidefinite { field, .. } => errors::config(field, message),
        LqrError::Config(c) => errors::from_config(c),
        LqrError::ImaginaryAxis { .. } | LqrError::NotStabilizable { .. } => {
            errors::error(Kind::Convergence, None, message)
        }
        LqrError::Diverged { field, .. } => errors::error(Kind::Diverged, Some(field), message),
        LqrError::NoConvergence { .. } => errors::error(Kind::Convergence, None, message),
    }
}

/// The result of [`lqr`]: `K` (m × n), `S` (n × n), `E` (n,) complex.
type LqrResult<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<Complex64>>,
);

/// Steady-state continuous LQR, as ``control.lqr(A, B, Q, R)``.
///
/// Solves the continuous algebraic Riccati equation of ``ẋ = A x + B u`` with the cost
/// ``∫ xᵀQx + uᵀRu dt`` (the infinite-horizon limit of D3.2.2 eq. (78)-(80)): ``u = −K x``,
/// ``K = R⁻¹BᵀS``, ``E = eig(A − BK)``.
///
/// Parameters
/// ----------
/// A : array_like, shape (n, n)
///     State matrix, ``1 ≤ n ≤ 8``.
/// B : array_like, shape (n, m)
///     Input matrix, ``1 ≤ m ≤ 4``.
/// Q : array_like, shape (n, n)
///     State weight, symmetric positive semidefinite.
/// R : array_like, shape (m, m)
///     Input weight, symmetric positive definite.
///
/// Returns
/// -------
/// K : numpy.ndarray, shape (m, n)
///     The gain.
/// S : numpy.ndarray, shape (n, n)
///     The stabilizing solution of the Riccati equation.
/// E : numpy.ndarray of complex, shape (n,)
///     The closed-loop eigenvalues, sorted by real then imaginary part.
///
/// Raises
/// ------
/// ConfigError
///     A wrong shape, a size beyond 8 states or 4 inputs, a NaN, an asymmetric or indefinite
///     weight; the message names the argument.
/// ConvergenceError
///     No stabilizing solution (an unstabilizable pair, a mode on the imaginary axis).
#[pyfunction]
#[pyo3(name = "lqr", signature = (A, B, Q, R))]
#[allow(non_snake_case)]
pub fn lqr<'py>(
    py: Python<'py>,
    A: PyArrayLike2<'py, f64, AllowTypeChange>,
    B: PyArrayLike2<'py, f64, AllowTypeChange>,
    Q: PyArrayLike2<'py, f64, AllowTypeChange>,
    R: PyArrayLike2<'py, f64, AllowTypeChange>,
) -> PyResult<LqrResult<'py>> {
    let (n, na, a) = matrix("A", &A)?;
    if n != na {
        return Err(shape_error("A", (n, na), "a square (n, n) matrix"));
    }
    if !(1..=MAX_STATES).contains(&n) {
        return Err(errors::config(
            "A",
            format!("A has {n} states: vsa.lqr solves 1 to {MAX_STATES} states (fixed storage)"),
        ));
    }
    let (nb, m, b) = matrix("B", &B)?;
    if nb != n {
        return Err(shape_error(
            "B",
            (nb, m),
            &format!("({n}, m), as many rows as A"),
        ));
    }
    if !(1..=MAX_INPUTS).contains(&m) {
        return Err(errors::config(
            "B",
            format!("B has {m} inputs: vsa.lqr solves 1 to {MAX_INPUTS} inputs (fixed storage)"),
        ));
    }
    let (qr, qc, q) = matrix("Q", &Q)?;
    if (qr, qc) != (n, n) {
        return Err(shape_error(
            "Q",
            (qr, qc),
            &format!("({n}, {n}), the shape of A"),
        ));
    }
    let (rr, rc, r) = matrix("R", &R)?;
    if (rr, rc) != (m, m) {
        return Err(shape_error(
            "R",
            (rr, rc),
            &format!("({m}, {m}), one row per input"),
        ));
    }
    let solved = py
        .detach(|| core_lqr(n, m, &a, &b, &q, &r))
        .map_err(lqr_error)?;
    let k: Vec<f64> = (0..m).flat_map(|i| solved.k_row(i).to_vec()).collect();
    let s: Vec<f64> = (0..n).flat_map(|i| solved.s_row(i).to_vec()).collect();
    let e: Vec<Complex64> = solved
        .eigenvalues()
        .iter()
        .map(|&(re, im)| Complex64::new(re, im))
        .collect();
    let k = numpy::ndarray::Array2::from_shape_vec((m, n), k)
        .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
    let s = numpy::ndarray::Array2::from_shape_vec((n, n), s)
        .map_err(|e| errors::error(Kind::Other, None, e.to_string()))?;
    Ok((k.into_pyarray(py), s.into_pyarray(py), e.into_pyarray(py)))
}
