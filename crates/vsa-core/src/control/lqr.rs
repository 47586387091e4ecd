//! Linear-quadratic regulators: the steady-state continuous LQR, the time-varying LQR of
//! D3.2.2 §4.5 (eq. (78)-(80) with the gain of eq. (79)) by a backward sweep of the matrix
//! Riccati ODE, and its discrete-time counterpart (the backward Riccati recursion).
//!
//! `no_std`, allocation-free (fixed storage for runtime sizes up to [`MAX_STATES`] ×
//! [`MAX_INPUTS`]; trajectories go into caller-owned slices) and it never panics: every
//! failure is an [`LqrError`] naming the argument, and where it matters the sample and entry.
//! Matrices are given as row-major slices (`a[i * n + j]` is `A_ij`).
//!
//! # Steady state: [`lqr`]
//! Returns `(K, S, E)` as python-control's `control.lqr(A, B, Q, R)` does: the control is
//! `u = −K x`, `S` is the stabilizing solution of the continuous algebraic Riccati equation
//! (CARE) `AᵀS + SA − SBR⁻¹BᵀS + Q = 0`, `K = R⁻¹BᵀS`, and `E` are the eigenvalues of
//! `A − BK` as `(re, im)` pairs, sorted by real part, then imaginary part, ascending (a complex
//! pair is `(re, −im)` then `(re, +im)`).
//!
//! Method:
//! 1. Checks: sizes `1 ≤ n ≤ 8`, `1 ≤ m ≤ 4`, slice lengths, finiteness, `Q` and `R` symmetric
//!    (entrywise to `10⁻¹⁰` of the largest entry; the symmetric part is used), `R` positive
//!    definite (Cholesky), `Q` positive semidefinite (its eigenvalues by cyclic Jacobi,
//!    `λ_min ≥ −10⁻¹²·‖Q‖_F`).
//! 2. The sign function of the Hamiltonian `H = [[A, −G], [−Q, −Aᵀ]]`, `G = BR⁻¹Bᵀ`, by the
//!    Newton iteration `Z ← (cZ + (cZ)⁻¹)/2` with determinant scaling `c = |det Z|^(−1/2n)`
//!    (LU with partial pivoting), until the relative change is `≤ 10⁻⁹` (at most 100
//!    iterations). A singular iterate, or no convergence, means `H` has eigenvalues on (or
//!    numerically at) the imaginary axis: [`LqrError::ImaginaryAxis`].
//! 3. With `W = sign(H)`, `S` solves `[W₁₂; W₂₂ + I] S = −[W₁₁ + I; W₂₁]` (2n × n, Householder
//!    least squares; Roberts 1971, Byers 1987). A rank-deficient system means there is no
//!    stabilizing solution: [`LqrError::NotStabilizable`].
//! 4. Newton–Kleinman refinement in correction form: with `A_c = A − GS` and the residual
//!    `Res(S)`, solve the Lyapunov equation `A_cᵀΔ + ΔA_c = −Res(S)` (the symmetric unknowns of
//!    `Δ`, `n(n+1)/2 ≤ 36`, as one linear system, LU) and set `S ← S + Δ`; the new residual is
//!    `−ΔGΔ`, so the refinement converges quadratically. Up to 4 steps, stopping when the
//!    relative residual stops decreasing or reaches `10⁻¹⁵`.
//! 5. `K = R⁻¹BᵀS` (Cholesky of `R`), and the eigenvalues of `A − BK` by balancing, Hessenberg
//!    reduction and the Francis double-shift QR iteration (EISPACK `balanc`, `elmhes`, `hqr`).
//!    An eigenvalue with real part `≥ 0` means the result does not stabilize:
//!    [`LqrError::NotStabilizable`].
//!
//! The relative residual reported by [`Lqr::relative_residual`] is the usual normwise measure
//! `‖AᵀS + SA − SGS + Q‖_F / (‖Q‖_F + 2‖A‖_F‖S‖_F + ‖G‖_F‖S‖_F²)`: the size of the residual
//! against the size of the rounding its terms carry (a residual relative to `‖SGS‖` alone can
//! be far above `ε` for a correctly rounded `S` when `S` is large along the null space of `G`,
//! i.e. for a nearly uncontrollable unstable mode).
//!
//! # Time-varying, continuous: [`tvlqr_joint`]
//! D3.2.2 eq. (80): `Ṡ = −SA − AᵀS + SBR⁻¹BᵀS − Q`, `S(t_fin) = 0`, and eq. (79):
//! `K_on = R⁻¹BᵀS`, for the decentralized joint model of eq. (76)-(77) (2 states `[q, q̇]`,
//! one input `r`). Samples `k = 0 … N−1` are at `t_k = k·dt`, `t_fin = (N−1)·dt`. The sweep is
//! RK4 backward in time from `S(t_fin) = 0`; `A`, `B`, `Q`, `R` are taken at the samples and
//! linearly interpolated at the half steps (`A(t_k + dt/2) = (A_k + A_{k+1})/2`). The scheme is
//! therefore fourth order in `dt` when the data are linear in `t` between samples (constant
//! data included) and second order for general smooth data (the interpolation error
//! `dt²A''/8` at the midpoint).
//!
//! # Time-varying, discrete: [`discrete_tvlqr`]
//! The backward Riccati recursion for `x_{k+1} = A_k x_k + B_k u_k`, `k = 0 … N−1`, with the
//! cost `Σ_k (x_kᵀQ_d x_k + u_kᵀR_d u_k) + x_NᵀQ_N x_N`:
//! `S_N = Q_N` (0 by default, matching `S(t_fin) = 0`),
//! `K_k = (R_d + B_kᵀS_{k+1}B_k)⁻¹B_kᵀS_{k+1}A_k`, `S_k = Q_d + A_kᵀS_{k+1}(A_k − B_kK_k)`.
//! The continuous cost of eq. (78) is discretized at the control period `dt` as `Q_d = Q·dt`,
//! `R_d = R·dt` (a rectangle rule; the common factor ½ of eq. (78) changes no gain). With the
//! exact discretization of a continuous model, `K_k` tends to the continuous `K_on(t_k)` as
//! `dt → 0` with an `O(dt)` difference, and `S_k` to `S(t_k)`.

// Index loops mirror the matrices' subscripts.
#![allow(clippy::needless_range_loop)]

use core::fmt;

use crate::error::{ConfigError, positive};

mod linalg;

use linalg::{
    EIG_CAP, cholesky, cholesky_solve, eigenvalues, least_squares, lu_factor, lu_inverse, lu_solve,
    symmetric_eigenvalues,
};

/// The most states [`lqr`] and [`discrete_tvlqr`] take.
pub const MAX_STATES: usize = 8;
/// The most inputs [`lqr`] and [`discrete_tvlqr`] take.
pub const MAX_INPUTS: usize = 4;

const _: () = assert!(EIG_CAP == MAX_STATES + 1);

/// Entrywise symmetry tolerance relative to the largest entry.
const SYMMETRY_TOL: f64 = 1e-10;
/// The sign iteration stops at this relative change; the Newton–Kleinman refinement, which
/// converges quadratically from there, does the rest (one step from an `S` accurate to
/// `√SIGN_TOL` reaches rounding).
const SIGN_TOL: f64 = 1e-9;
/// Positive-semidefiniteness tolerance: `λ_min ≥ −PSD_TOL·‖Q‖_F`.
const PSD_TOL: f64 = 1e-12;

type Mat = [[f64; MAX_STATES]; MAX_STATES];
/// The Hamiltonian's storage (2n ≤ 16).
type Mat2 = [[f64; 2 * MAX_STATES]; 2 * MAX_STATES];
/// Unknowns of a symmetric `n × n` Lyapunov equation.
const SYM_CAP: usize = MAX_STATES * (MAX_STATES + 1) / 2;

/// Why an LQR could not be computed. Fields name the argument as the function spells it
/// (`"a"`, `"q"`, `"r"`, `"s_out"`, …), the sample (time index) where there is one, and the
/// entry `(row, col)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LqrError {
    /// A dimension outside `[min, max]` (the fixed storage's limit).
    Size {
        /// `"states"` or `"inputs"`.
        field: &'static str,
        /// The size given.
        value: usize,
        /// Smallest allowed.
        min: usize,
        /// Largest allowed.
        max: usize,
    },
    /// A slice of the wrong length.
    Length {
        /// Which argument.
        field: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// An entry is NaN or infinite.
    NonFinite {
        /// Which argument.
        field: &'static str,
        /// The sample (time index), `None` for a constant matrix.
        sample: Option<usize>,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The value.
        value: f64,
    },
    /// A weight is not symmetric: `field[row][col] ≠ field[col][row]`.
    NotSymmetric {
        /// `"q"`, `"r"` or `"q_final"`.
        field: &'static str,
        /// The sample, `None` for a constant matrix.
        sample: Option<usize>,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// `field[row][col]`.
        value: f64,
        /// `field[col][row]`.
        transposed: f64,
    },
    /// A weight that must be positive definite is not (`R`, or `R_d + BᵀSB` in the discrete
    /// recursion); `pivot` is the first non-positive Cholesky pivot.
    NotPositiveDefinite {
        /// Which matrix.
        field: &'static str,
        /// The sample, `None` for a constant matrix.
        sample: Option<usize>,
        /// The failing pivot's index.
        pivot: usize,
    },
    /// A weight that must be positive semidefinite (`Q`) has a negative eigenvalue.
    NotPositiveSemidefinite {
        /// Which matrix.
        field: &'static str,
        /// The sample, `None` for a constant matrix.
        sample: Option<usize>,
        /// Its smallest eigenvalue.
        min_eigenvalue: f64,
        /// The tolerance it failed (`λ_min ≥ −tolerance`).
        tolerance: f64,
    },
    /// A scalar parameter out of range (`dt_secs`).
    Config(ConfigError),
    /// The Hamiltonian has eigenvalues on (or numerically at) the imaginary axis: the pair
    /// `(A, B)` has an uncontrollable mode or `(Q, A)` an unobservable mode there, and no
    /// stabilizing solution exists. `iterations` of the sign iteration were done.
    ImaginaryAxis {
        /// Sign-function iterations done.
        iterations: u32,
    },
    /// No stabilizing solution: `(A, B)` is not stabilizable (an unstable mode the inputs
    /// cannot move). `max_real_part` is the largest real part of `A − BK` found (`NaN` when
    /// the stable subspace was already rank deficient).
    NotStabilizable {
        /// Largest closed-loop real part, or NaN.
        max_real_part: f64,
    },
    /// The result overflowed: `field` at `sample` is not finite (the data are finite; the
    /// Riccati solution escaped, e.g. a horizon too long for an unstable open loop in the
    /// discrete recursion).
    Diverged {
        /// Which output.
        field: &'static str,
        /// Where.
        sample: usize,
    },
    /// An iterative step did not converge (the eigenvalue QR iteration, the Lyapunov solve of
    /// the refinement).
    NoConvergence {
        /// Which step.
        what: &'static str,
    },
}

impl fmt::Display for LqrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        struct At(Option<usize>);
        impl fmt::Display for At {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                match self.0 {
                    Some(k) => write!(f, " at sample {k}"),
                    None => Ok(()),
                }
            }
        }
        match *self {
            LqrError::Size {
                field,
                value,
                min,
                max,
            } if max == usize::MAX => {
                write!(f, "{field} = {value} is out of range: must be ≥ {min}")
            }
            LqrError::Size {
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "{field} = {value} is out of range: must be in [{min}, {max}] (fixed storage)"
            ),
            LqrError::Length {
                field,
                expected,
                actual,
            } => write!(f, "{field} has length {actual}, expected {expected}"),
            LqrError::NonFinite {
                field,
                sample,
                row,
                col,
                value,
            } => write!(
                f,
                "{field}[{row}][{col}]{} = {value} is not finite",
                At(sample)
            ),
            LqrError::NotSymmetric {
                field,
                sample,
                row,
                col,
                value,
                transposed,
            } => write!(
                f,
                "{field} is not symmetric{}: {field}[{row}][{col}] = {value} but \
                 {field}[{col}][{row}] = {transposed}",
                At(sample)
            ),
            LqrError::NotPositiveDefinite {
                field,
                sample,
                pivot,
            } => write!(
                f,
                "{field} is not positive definite{} (Cholesky pivot {pivot} ≤ 0)",
                At(sample)
            ),
            LqrError::NotPositiveSemidefinite {
                field,
                sample,
                min_eigenvalue,
                tolerance,
            } => write!(
                f,
                "{field} is not positive semidefinite{}: smallest eigenvalue {min_eigenvalue} \
                 < −{tolerance}",
                At(sample)
            ),
            LqrError::Config(e) => write!(f, "{e}"),
            LqrError::ImaginaryAxis { iterations } => write!(
                f,
                "the Hamiltonian has eigenvalues on the imaginary axis (sign iteration failed \
                 after {iterations} iterations): (A, B) has an uncontrollable or (Q, A) an \
                 unobservable mode on the imaginary axis"
            ),
            LqrError::NotStabilizable { max_real_part } => write!(
                f,
                "no stabilizing solution: (A, B) is not stabilizable (largest closed-loop real \
                 part {max_real_part})"
            ),
            LqrError::Diverged { field, sample } => {
                write!(
                    f,
                    "{field} at sample {sample} is not finite (the solution diverged)"
                )
            }
            LqrError::NoConvergence { what } => write!(f, "{what} did not converge"),
        }
    }
}

impl core::error::Error for LqrError {}

impl From<ConfigError> for LqrError {
    fn from(e: ConfigError) -> Self {
        LqrError::Config(e)
    }
}

// ---------------------------------------------------------------------------------------------
// Checks

fn check_size(field: &'static str, value: usize, max: usize) -> Result<(), LqrError> {
    if (1..=max).contains(&value) {
        Ok(())
    } else {
        Err(LqrError::Size {
            field,
            value,
            min: 1,
            max,
        })
    }
}

fn check_len(field: &'static str, s: &[f64], expected: usize) -> Result<(), LqrError> {
    if s.len() == expected {
        Ok(())
    } else {
        Err(LqrError::Length {
            field,
            expected,
            actual: s.len(),
        })
    }
}

/// A row-major `rows × cols` slice (length already checked) into fixed storage, every entry
/// finite.
fn load<const R: usize, const C: usize>(
    field: &'static str,
    sample: Option<usize>,
    s: &[f64],
    rows: usize,
    cols: usize,
    out: &mut [[f64; C]; R],
) -> Result<(), LqrError> {
    for i in 0..rows {
        for j in 0..cols {
            let v = s.get(i * cols + j).copied().unwrap_or(f64::NAN);
            if !v.is_finite() {
                return Err(LqrError::NonFinite {
                    field,
                    sample,
                    row: i,
                    col: j,
                    value: v,
                });
            }
            out[i][j] = v;
        }
    }
    Ok(())
}

/// Check symmetry (to [`SYMMETRY_TOL`] of the largest entry) and replace by the symmetric part.
fn symmetrize_checked<const C: usize>(
    field: &'static str,
    sample: Option<usize>,
    x: &mut [[f64; C]; C],
    n: usize,
) -> Result<(), LqrError> {
    let mut big = 0.0_f64;
    for i in 0..n {
        for j in 0..n {
            big = big.max(libm::fabs(x[i][j]));
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let (v, t) = (x[i][j], x[j][i]);
            if libm::fabs(v - t) > SYMMETRY_TOL * big {
                return Err(LqrError::NotSymmetric {
                    field,
                    sample,
                    row: i,
                    col: j,
                    value: v,
                    transposed: t,
                });
            }
            let mean = 0.5 * (v + t);
            x[i][j] = mean;
            x[j][i] = mean;
        }
    }
    Ok(())
}

/// `Q ⪰ 0` by its Jacobi eigenvalues (see [`PSD_TOL`]).
fn check_psd<const C: usize>(
    field: &'static str,
    sample: Option<usize>,
    q: &[[f64; C]; C],
    n: usize,
) -> Result<(), LqrError> {
    let mut work = *q;
    let mut norm = 0.0;
    for i in 0..n {
        for j in 0..n {
            norm += q[i][j] * q[i][j];
        }
    }
    let tolerance = PSD_TOL * libm::sqrt(norm);
    let mut ev = [0.0; C];
    symmetric_eigenvalues(&mut work, n, &mut ev);
    let min_eigenvalue = ev[..n].iter().copied().fold(f64::INFINITY, f64::min);
    if min_eigenvalue < -tolerance {
        return Err(LqrError::NotPositiveSemidefinite {
            field,
            sample,
            min_eigenvalue,
            tolerance,
        });
    }
    Ok(())
}

fn frobenius(x: &Mat, n: usize) -> f64 {
    let mut s = 0.0;
    for i in 0..n {
        for j in 0..n {
            s += x[i][j] * x[i][j];
        }
    }
    libm::sqrt(s)
}

// ---------------------------------------------------------------------------------------------
// Steady state

/// The steady-state continuous LQR of [`lqr`]: `(K, S, E)` and the final relative residual.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lqr {
    n: usize,
    m: usize,
    k: [[f64; MAX_STATES]; MAX_INPUTS],
    s: Mat,
    e: [(f64, f64); MAX_STATES],
    residual: f64,
}

impl Lqr {
    /// The number of states `n`.
    pub fn states(&self) -> usize {
        self.n
    }
    /// The number of inputs `m`.
    pub fn inputs(&self) -> usize {
        self.m
    }
    /// Row `i` of the gain `K` (`m × n`, `u = −Kx`), `n` entries; empty for `i ≥ m`.
    pub fn k_row(&self, i: usize) -> &[f64] {
        match self.k.get(i) {
            Some(r) if i < self.m => &r[..self.n],
            _ => &[],
        }
    }
    /// Row `i` of the Riccati solution `S` (`n × n`, symmetric); empty for `i ≥ n`.
    pub fn s_row(&self, i: usize) -> &[f64] {
        match self.s.get(i) {
            Some(r) if i < self.n => &r[..self.n],
            _ => &[],
        }
    }
    /// The closed-loop eigenvalues of `A − BK` as `(re, im)`, `n` of them, sorted by real
    /// part, then imaginary part.
    pub fn eigenvalues(&self) -> &[(f64, f64)] {
        &self.e[..self.n]
    }
    /// The final relative CARE residual (see the [module docs](self)).
    pub fn relative_residual(&self) -> f64 {
        self.residual
    }
}

/// The CARE residual `AᵀS + SA − SGS + Q` and its relative size.
fn care_residual(a: &Mat, g: &Mat, q: &Mat, s: &Mat, n: usize, out: &mut Mat) -> f64 {
    let mut sa = [[0.0; MAX_STATES]; MAX_STATES];
    let mut gs = [[0.0; MAX_STATES]; MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            let mut x = 0.0;
            let mut y = 0.0;
            for k in 0..n {
                x += s[i][k] * a[k][j];
                y += g[i][k] * s[k][j];
            }
            sa[i][j] = x;
            gs[i][j] = y;
        }
    }
    let mut sgs = [[0.0; MAX_STATES]; MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            let mut x = 0.0;
            for k in 0..n {
                x += s[i][k] * gs[k][j];
            }
            sgs[i][j] = x;
        }
    }
    for i in 0..n {
        for j in 0..n {
            out[i][j] = sa[j][i] + sa[i][j] - sgs[i][j] + q[i][j];
        }
    }
    let ns = frobenius(s, n);
    let scale = frobenius(q, n) + 2.0 * frobenius(a, n) * ns + frobenius(g, n) * ns * ns;
    let r = frobenius(out, n);
    if scale > 0.0 { r / scale } else { r }
}

/// Solve the Lyapunov equation `A_cᵀX + XA_c = C` for symmetric `X` (`C` symmetric), as one
/// linear system in the `n(n+1)/2` unknowns `X_ij`, `i ≤ j`.
fn lyapunov(ac: &Mat, c: &Mat, n: usize, x: &mut Mat) -> Result<(), LqrError> {
    let idx = |i: usize, j: usize| {
        let (i, j) = if i <= j { (i, j) } else { (j, i) };
        i * n - i * (i + 1) / 2 + j
    };
    let p = n * (n + 1) / 2;
    let mut l = [[0.0; SYM_CAP]; SYM_CAP];
    let mut rhs = [0.0; SYM_CAP];
    for i in 0..n {
        for j in i..n {
            let r = idx(i, j);
            // (A_cᵀX)_ij = Σ_k A_c[k][i] X[k][j];  (XA_c)_ij = Σ_k X[i][k] A_c[k][j].
            for k in 0..n {
                l[r][idx(k, j)] += ac[k][i];
                l[r][idx(i, k)] += ac[k][j];
            }
            rhs[r] = c[i][j];
        }
    }
    let mut piv = [0; SYM_CAP];
    lu_factor(&mut l, p, &mut piv).map_err(|_| LqrError::NoConvergence {
        what: "the Lyapunov solve of the Newton-Kleinman refinement (singular)",
    })?;
    lu_solve(&l, p, &piv, &mut rhs);
    for i in 0..n {
        for j in 0..n {
            x[i][j] = rhs[idx(i, j)];
        }
    }
    Ok(())
}

/// Sort `(re, im)` pairs by real part, then imaginary part (insertion sort, `n ≤ 8`).
fn sort_eigenvalues(e: &mut [(f64, f64)]) {
    for i in 1..e.len() {
        let mut j = i;
        while j > 0 {
            let (a, b) = (e[j - 1], e[j]);
            let greater = a.0 > b.0 || (a.0 == b.0 && a.1 > b.1);
            if !greater {
                break;
            }
            e.swap(j - 1, j);
            j -= 1;
        }
    }
}

/// The steady-state continuous LQR `(K, S, E)` of `ẋ = Ax + Bu` with the cost
/// `∫ xᵀQx + uᵀRu dt`: the constant-data, infinite-horizon limit of D3.2.2 eq. (78)-(80)
/// (`Ṡ = 0` in eq. (80), the gain of eq. (79)), and the CARE of Anderson & Moore, *Optimal
/// Control* (1990) §3.3. As python-control's `control.lqr(A, B, Q, R)`: `u = −Kx`, `S` the
/// stabilizing CARE solution, `K = R⁻¹BᵀS`, `E = eig(A − BK)`. See the
/// [module docs](self) for the method (Hamiltonian sign function, least squares,
/// Newton–Kleinman refinement, Francis QR).
///
/// `a` is `n × n`, `b` is `n × m`, `q` is `n × n`, `r` is `m × m`, all row-major, with
/// `1 ≤ n ≤ 8` and `1 ≤ m ≤ 4`.
pub fn lqr(
    n: usize,
    m: usize,
    a: &[f64],
    b: &[f64],
    q: &[f64],
    r: &[f64],
) -> Result<Lqr, LqrError> {
    check_size("states", n, MAX_STATES)?;
    check_size("inputs", m, MAX_INPUTS)?;
    check_len("a", a, n * n)?;
    check_len("b", b, n * m)?;
    check_len("q", q, n * n)?;
    check_len("r", r, m * m)?;
    let mut am: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    let mut bm = [[0.0; MAX_INPUTS]; MAX_STATES];
    let mut qm: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    let mut rm = [[0.0; MAX_INPUTS]; MAX_INPUTS];
    load("a", None, a, n, n, &mut am)?;
    load("b", None, b, n, m, &mut bm)?;
    load("q", None, q, n, n, &mut qm)?;
    load("r", None, r, m, m, &mut rm)?;
    symmetrize_checked("q", None, &mut qm, n)?;
    symmetrize_checked("r", None, &mut rm, m)?;
    let mut rl = rm;
    cholesky(&mut rl, m).map_err(|pivot| LqrError::NotPositiveDefinite {
        field: "r",
        sample: None,
        pivot,
    })?;
    check_psd("q", None, &qm, n)?;

    // Y = R⁻¹Bᵀ (m × n), G = B Y (n × n, symmetric).
    let mut y = [[0.0; MAX_STATES]; MAX_INPUTS];
    for j in 0..n {
        let mut col = [0.0; MAX_INPUTS];
        col[..m].copy_from_slice(&bm[j][..m]);
        cholesky_solve(&rl, m, &mut col);
        for i in 0..m {
            y[i][j] = col[i];
        }
    }
    let mut g: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..m {
                s += bm[i][k] * y[k][j];
            }
            g[i][j] = s;
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let mean = 0.5 * (g[i][j] + g[j][i]);
            g[i][j] = mean;
            g[j][i] = mean;
        }
    }

    let mut s = sign_function_solution(&am, &g, &qm, n)?;

    // Newton–Kleinman refinement in correction form.
    let mut res: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    let mut rel = care_residual(&am, &g, &qm, &s, n, &mut res);
    for _ in 0..4 {
        if rel <= 1e-15 || rel.is_nan() {
            break;
        }
        let mut ac: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        for i in 0..n {
            for j in 0..n {
                let mut x = am[i][j];
                for k in 0..n {
                    x -= g[i][k] * s[k][j];
                }
                ac[i][j] = x;
            }
        }
        let mut neg: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        for i in 0..n {
            for j in 0..n {
                neg[i][j] = -0.5 * (res[i][j] + res[j][i]);
            }
        }
        let mut delta: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        if lyapunov(&ac, &neg, n, &mut delta).is_err() {
            break;
        }
        let mut trial = s;
        for i in 0..n {
            for j in 0..n {
                trial[i][j] += delta[i][j];
            }
        }
        let mut trial_res: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        let trial_rel = care_residual(&am, &g, &qm, &trial, n, &mut trial_res);
        if trial_rel >= rel || trial_rel.is_nan() {
            break;
        }
        s = trial;
        res = trial_res;
        rel = trial_rel;
    }

    // K = R⁻¹BᵀS = Y S.
    let mut k = [[0.0; MAX_STATES]; MAX_INPUTS];
    for i in 0..m {
        for j in 0..n {
            let mut x = 0.0;
            for l in 0..n {
                x += y[i][l] * s[l][j];
            }
            k[i][j] = x;
        }
    }
    let mut acl: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            let mut x = am[i][j];
            for l in 0..m {
                x -= bm[i][l] * k[l][j];
            }
            acl[i][j] = x;
        }
    }
    let mut e = [(0.0, 0.0); MAX_STATES];
    eigenvalues(&acl, n, &mut e).map_err(|()| LqrError::NoConvergence {
        what: "the QR iteration for the closed-loop eigenvalues",
    })?;
    sort_eigenvalues(&mut e[..n]);
    let max_real_part = e[..n].iter().map(|z| z.0).fold(f64::NEG_INFINITY, f64::max);
    if max_real_part >= 0.0 || max_real_part.is_nan() {
        return Err(LqrError::NotStabilizable { max_real_part });
    }
    Ok(Lqr {
        n,
        m,
        k,
        s,
        e,
        residual: rel,
    })
}

/// Steps 2-3 of the [module docs](self): the Hamiltonian's sign and `S` from its stable
/// invariant subspace (symmetrized).
fn sign_function_solution(a: &Mat, g: &Mat, q: &Mat, n: usize) -> Result<Mat, LqrError> {
    let nn = 2 * n;
    let mut z: Mat2 = [[0.0; 2 * MAX_STATES]; 2 * MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            z[i][j] = a[i][j];
            z[i][n + j] = -g[i][j];
            z[n + i][j] = -q[i][j];
            z[n + i][n + j] = -a[j][i];
        }
    }
    let mut iterations = 0u32;
    let mut converged = false;
    let mut scaling = true;
    while iterations < 100 {
        iterations += 1;
        let mut lu = z;
        let mut piv = [0; 2 * MAX_STATES];
        let (log_det, _) =
            lu_factor(&mut lu, nn, &mut piv).map_err(|_| LqrError::ImaginaryAxis { iterations })?;
        let mut inv: Mat2 = [[0.0; 2 * MAX_STATES]; 2 * MAX_STATES];
        lu_inverse(&lu, nn, &piv, &mut inv);
        let c = if scaling {
            libm::exp(-log_det / nn as f64)
        } else {
            1.0
        };
        if !c.is_finite() || c == 0.0 {
            return Err(LqrError::ImaginaryAxis { iterations });
        }
        let mut change = 0.0_f64;
        let mut size = 0.0_f64;
        for j in 0..nn {
            let mut col_change = 0.0;
            let mut col_size = 0.0;
            for i in 0..nn {
                let next = 0.5 * (c * z[i][j] + inv[i][j] / c);
                col_change += libm::fabs(next - z[i][j]);
                col_size += libm::fabs(next);
                z[i][j] = next;
            }
            change = change.max(col_change);
            size = size.max(col_size);
        }
        if !(change.is_finite() && size.is_finite()) {
            return Err(LqrError::ImaginaryAxis { iterations });
        }
        let relative = change / size;
        if relative <= SIGN_TOL {
            converged = true;
            break;
        }
        // Near convergence the scaling factor is 1 to rounding; leave it out so the last
        // iterations are the pure (quadratically convergent) Newton iteration.
        if relative < 1e-2 {
            scaling = false;
        }
    }
    if !converged {
        return Err(LqrError::ImaginaryAxis { iterations });
    }
    // [W₁₂; W₂₂ + I] S = −[W₁₁ + I; W₂₁].
    let mut mm = [[0.0; MAX_STATES]; 2 * MAX_STATES];
    let mut rhs = [[0.0; MAX_STATES]; 2 * MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            let id = if i == j { 1.0 } else { 0.0 };
            mm[i][j] = z[i][n + j];
            mm[n + i][j] = z[n + i][n + j] + id;
            rhs[i][j] = -(z[i][j] + id);
            rhs[n + i][j] = -z[n + i][j];
        }
    }
    let rcond = least_squares(&mut mm, nn, n, &mut rhs, n);
    if rcond <= 1e-12 || rcond.is_nan() {
        return Err(LqrError::NotStabilizable {
            max_real_part: f64::NAN,
        });
    }
    let mut s: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    for i in 0..n {
        for j in 0..n {
            s[i][j] = 0.5 * (rhs[i][j] + rhs[j][i]);
        }
    }
    Ok(s)
}

// ---------------------------------------------------------------------------------------------
// Time-varying, continuous (the joint model)

/// A time-varying argument: one value for every sample, or one per sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PerSample<'a, T> {
    /// The same value at every sample.
    Constant(T),
    /// Sample `k`'s value at index `k` (the slice's length must be the number of samples).
    Samples(&'a [T]),
}

impl<T: Copy> PerSample<'_, T> {
    fn len_ok(&self, field: &'static str, n: usize) -> Result<(), LqrError> {
        match self {
            PerSample::Constant(_) => Ok(()),
            PerSample::Samples(s) if s.len() == n => Ok(()),
            PerSample::Samples(s) => Err(LqrError::Length {
                field,
                expected: n,
                actual: s.len(),
            }),
        }
    }
    /// Sample `k` (lengths are checked before; out-of-range falls back to the last sample).
    #[inline(always)]
    fn at(&self, k: usize) -> Option<T> {
        match self {
            PerSample::Constant(x) => Some(*x),
            PerSample::Samples(s) => s.get(k).copied(),
        }
    }
    /// Every value with its sample index (`None` for a constant).
    fn each(
        &self,
        mut f: impl FnMut(Option<usize>, T) -> Result<(), LqrError>,
    ) -> Result<(), LqrError> {
        match self {
            PerSample::Constant(x) => f(None, *x),
            PerSample::Samples(s) => {
                for (k, x) in s.iter().enumerate() {
                    f(Some(k), *x)?;
                }
                Ok(())
            }
        }
    }
}

/// The data of [`tvlqr_joint`]: the linearized joint of D3.2.2 eq. (76)-(77),
/// `ẋ = A(t)x + B(t)r` with `x = [q, q̇]`, and the weights of eq. (78).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSweep<'a> {
    /// The sample period `dt` (s), `> 0`.
    pub dt_secs: f64,
    /// `A(t_k)`, row-major `[[a00, a01], [a10, a11]]`.
    pub a: PerSample<'a, [[f64; 2]; 2]>,
    /// `B(t_k)` (a column).
    pub b: PerSample<'a, [f64; 2]>,
    /// `Q(t_k)`, symmetric positive semidefinite (the paper: `diag(1, 0)`).
    pub q: PerSample<'a, [[f64; 2]; 2]>,
    /// `R(t_k) > 0` (the paper: 1, 2 or 3).
    pub r: PerSample<'a, f64>,
}

/// The right-hand side of eq. (80) at one point in time, premultiplied by a weight `w`, for the
/// 2 × 1 case with `S = [[s0, s1], [s1, s2]]`: [`Coef::eval`] is `w·(SA + AᵀS − SbR⁻¹bᵀS + Q)`,
/// i.e. `w·dS/dτ` with `τ = t_fin − t`. The coefficients are formed once per point, off the
/// sweep's dependency chain, so each evaluation is four dependent operations deep.
#[derive(Clone, Copy)]
struct Coef {
    /// `2w·a00`, `2w·a10`, `2w·a01`, `2w·a11`.
    a00_2: f64,
    a10_2: f64,
    a01_2: f64,
    a11_2: f64,
    /// `w·a01`, `w·(a00 + a11)`, `w·a10`.
    a01: f64,
    tr: f64,
    a10: f64,
    /// `w·q`.
    q: [f64; 3],
    /// `b·√(w/R)`, so that `w·SbR⁻¹bᵀS = ppᵀ` with `p = S·c`.
    c: [f64; 2],
}

impl Coef {
    /// The coefficients at weight `w` from `A`, `b`, `q` and `cw = √(w/R)`.
    #[inline(always)]
    fn new(w: f64, a: &[[f64; 2]; 2], b: &[f64; 2], q: &[f64; 3], cw: f64) -> Self {
        let w2 = 2.0 * w;
        Self {
            a00_2: w2 * a[0][0],
            a10_2: w2 * a[1][0],
            a01_2: w2 * a[0][1],
            a11_2: w2 * a[1][1],
            a01: w * a[0][1],
            tr: w * (a[0][0] + a[1][1]),
            a10: w * a[1][0],
            q: [w * q[0], w * q[1], w * q[2]],
            c: [b[0] * cw, b[1] * cw],
        }
    }

    #[inline(always)]
    fn eval(&self, s: [f64; 3]) -> [f64; 3] {
        let p0 = s[0] * self.c[0] + s[1] * self.c[1];
        let p1 = s[1] * self.c[0] + s[2] * self.c[1];
        [
            (s[0] * self.a00_2 + s[1] * self.a10_2 + self.q[0]) - p0 * p0,
            (s[0] * self.a01 + s[1] * self.tr) + (s[2] * self.a10 + self.q[1]) - p0 * p1,
            (s[1] * self.a01_2 + s[2] * self.a11_2 + self.q[2]) - p1 * p1,
        ]
    }
}

#[inline(always)]
fn lerp2(x: &[[f64; 2]; 2], y: &[[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [0.5 * (x[0][0] + y[0][0]), 0.5 * (x[0][1] + y[0][1])],
        [0.5 * (x[1][0] + y[1][0]), 0.5 * (x[1][1] + y[1][1])],
    ]
}

#[inline(always)]
fn sym3(q: &[[f64; 2]; 2]) -> [f64; 3] {
    [q[0][0], 0.5 * (q[0][1] + q[1][0]), q[1][1]]
}

/// Check one 2 × 2 `Q` sample: finite, symmetric, positive semidefinite.
fn check_q2(sample: Option<usize>, q: &[[f64; 2]; 2]) -> Result<(), LqrError> {
    let mut m = [[0.0; 2]; 2];
    load(
        "q",
        sample,
        &[q[0][0], q[0][1], q[1][0], q[1][1]],
        2,
        2,
        &mut m,
    )?;
    symmetrize_checked("q", sample, &mut m, 2)?;
    check_psd("q", sample, &m, 2)
}

fn check_finite<const R: usize, const C: usize>(
    field: &'static str,
    sample: Option<usize>,
    x: &[[f64; C]; R],
) -> Result<(), LqrError> {
    for (i, row) in x.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(LqrError::NonFinite {
                    field,
                    sample,
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// The time-varying LQR of D3.2.2 §4.5 for one joint: the backward sweep of the Riccati ODE
/// eq. (80), `Ṡ = −SA − AᵀS + SBR⁻¹BᵀS − Q`, `S(t_fin) = 0`, and the feedback gain of
/// eq. (79), `K_on(t) = R⁻¹BᵀS` (so `r = −K_on x` on the deviation from the trajectory).
///
/// The number of samples `N` is `s_out.len()` (`N ≥ 1`, `t_fin = (N−1)·dt`); `k_out` and
/// every [`PerSample::Samples`] argument must have length `N`. `s_out[k] = [S00, S01, S11]`
/// and `k_out[k] = [K_p, K_d]` at `t_k = k·dt`. RK4 backward from `t_fin`, data linearly
/// interpolated at the half steps (see the [module docs](self) for the order). Every input
/// is checked before anything is written (finite, `Q` symmetric PSD, `R > 0`); an overflow
/// of `S` is [`LqrError::Diverged`].
pub fn tvlqr_joint(
    p: &JointSweep<'_>,
    s_out: &mut [[f64; 3]],
    k_out: &mut [[f64; 2]],
) -> Result<(), LqrError> {
    positive("dt_secs", p.dt_secs)?;
    let n = s_out.len();
    if n == 0 {
        return Err(LqrError::Length {
            field: "s_out",
            expected: 1,
            actual: 0,
        });
    }
    if k_out.len() != n {
        return Err(LqrError::Length {
            field: "k_out",
            expected: n,
            actual: k_out.len(),
        });
    }
    p.a.len_ok("a", n)?;
    p.b.len_ok("b", n)?;
    p.q.len_ok("q", n)?;
    p.r.len_ok("r", n)?;
    p.a.each(|k, a| check_finite("a", k, &a))?;
    p.b.each(|k, b| check_finite("b", k, &[b]))?;
    p.q.each(|k, q| check_q2(k, &q))?;
    p.r.each(|k, r| {
        if r.is_finite() && r > 0.0 {
            Ok(())
        } else if r.is_finite() {
            Err(LqrError::NotPositiveDefinite {
                field: "r",
                sample: k,
                pivot: 0,
            })
        } else {
            Err(LqrError::NonFinite {
                field: "r",
                sample: k,
                row: 0,
                col: 0,
                value: r,
            })
        }
    })?;
    let missing = LqrError::Length {
        field: "a",
        expected: n,
        actual: 0,
    };
    let h = p.dt_secs;
    let (half, sixth) = (0.5 * h, h / 6.0);
    let mut s = [0.0; 3];
    let last = n - 1;
    s_out[last] = s;
    k_out[last] = [0.0; 2];
    // RK4 from t_{k+1} to t_k in τ = t_fin − t, with the stages as weighted slopes:
    // g1 = (h/2)F(t_{k+1}, S), g2 = (h/2)F(t_mid, S + g1), g3 = (h/2)F(t_mid, S + g2),
    // g4 = (h/6)F(t_k, S + 2g3), S_k = S + (g1 + 2g2 + 2g3)/3 + g4, which is
    // S + (h/6)(k1 + 2k2 + 2k3 + k4) regrouped. The sweep is bound by the latency of this
    // chain (about 20 dependent floating-point operations per step), not by throughput.
    // Data at the later end of the step (t_{k+1}), carried to the next step.
    // √w for the four weights, and 1/R, √(1/R) (once for a constant R).
    let (sq_half, sq_full, sq_sixth) = (libm::sqrt(half), libm::sqrt(h), libm::sqrt(sixth));
    let r_terms = |r: f64| {
        let ri = 1.0 / r;
        (ri, libm::sqrt(ri))
    };
    let constant_r = match p.r {
        PerSample::Constant(r) => Some(r_terms(r)),
        PerSample::Samples(_) => None,
    };
    let mut a1 = p.a.at(last).ok_or(missing)?;
    let mut b1 = p.b.at(last).ok_or(missing)?;
    let mut q1 = sym3(&p.q.at(last).ok_or(missing)?);
    let mut r1 = p.r.at(last).ok_or(missing)?;
    let (_, mut sr1) = constant_r.unwrap_or_else(|| r_terms(r1));
    for k in (0..last).rev() {
        let a0 = p.a.at(k).ok_or(missing)?;
        let b0 = p.b.at(k).ok_or(missing)?;
        let q0 = sym3(&p.q.at(k).ok_or(missing)?);
        let r0 = p.r.at(k).ok_or(missing)?;
        let (ri0, sr0) = constant_r.unwrap_or_else(|| r_terms(r0));
        let (_, srm) = constant_r.unwrap_or_else(|| r_terms(0.5 * (r0 + r1)));
        let am = lerp2(&a0, &a1);
        let bm = [0.5 * (b0[0] + b1[0]), 0.5 * (b0[1] + b1[1])];
        let qm = [
            0.5 * (q0[0] + q1[0]),
            0.5 * (q0[1] + q1[1]),
            0.5 * (q0[2] + q1[2]),
        ];
        let c1 = Coef::new(half, &a1, &b1, &q1, sq_half * sr1);
        let cm = Coef::new(half, &am, &bm, &qm, sq_half * srm);
        let cm_full = Coef::new(h, &am, &bm, &qm, sq_full * srm);
        let c0 = Coef::new(sixth, &a0, &b0, &q0, sq_sixth * sr0);
        let g1 = c1.eval(s);
        let g2 = cm.eval([s[0] + g1[0], s[1] + g1[1], s[2] + g1[2]]);
        // 2·g3 directly (weight h), one operation less on the dependency chain.
        let g3x2 = cm_full.eval([s[0] + g2[0], s[1] + g2[1], s[2] + g2[2]]);
        let g4 = c0.eval([s[0] + g3x2[0], s[1] + g3x2[1], s[2] + g3x2[2]]);
        for i in 0..3 {
            s[i] = (s[i] + (g1[i] + 2.0 * g2[i] + g3x2[i]) * (1.0 / 3.0)) + g4[i];
        }
        s_out[k] = s;
        // eq. (79): K_on = R⁻¹ bᵀ S.
        k_out[k] = [
            ri0 * (b0[0] * s[0] + b0[1] * s[1]),
            ri0 * (b0[0] * s[1] + b0[1] * s[2]),
        ];
        (a1, b1, q1, r1, sr1) = (a0, b0, q0, r0, sr0);
    }
    for (k, x) in s_out.iter().enumerate() {
        if !(x[0].is_finite() && x[1].is_finite() && x[2].is_finite()) {
            return Err(LqrError::Diverged {
                field: "s_out",
                sample: k,
            });
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Time-varying, discrete

/// A time-varying matrix argument of [`discrete_tvlqr`], row-major.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stacked<'a> {
    /// One matrix for every step.
    Constant(&'a [f64]),
    /// Step `k`'s matrix at `[k·len .. (k+1)·len]` (`len` its number of entries), for every
    /// step `k = 0 … N−1`.
    PerStep(&'a [f64]),
}

impl<'a> Stacked<'a> {
    fn check(&self, field: &'static str, len: usize, steps: usize) -> Result<(), LqrError> {
        match self {
            Stacked::Constant(s) => check_len(field, s, len),
            Stacked::PerStep(s) => check_len(field, s, len * steps),
        }
    }
    /// Step `k`'s matrix (lengths checked before) and its sample index for errors.
    fn at(&self, k: usize, len: usize) -> (&'a [f64], Option<usize>) {
        match *self {
            Stacked::Constant(s) => (s, None),
            Stacked::PerStep(s) => (s.get(k * len..(k + 1) * len).unwrap_or(&[]), Some(k)),
        }
    }
}

/// The data of [`discrete_tvlqr`]: `x_{k+1} = A_k x_k + B_k u_k` for `k = 0 … steps−1`, the
/// continuous weights `Q`, `R` of eq. (78), the control period and the terminal weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscreteSweep<'a> {
    /// `n`, `1 ≤ n ≤ 8`.
    pub states: usize,
    /// `m`, `1 ≤ m ≤ 4`.
    pub inputs: usize,
    /// `N ≥ 1`, the number of steps (gains).
    pub steps: usize,
    /// The control period `dt` (s), `> 0`: the weights used are `Q·dt`, `R·dt`.
    pub dt_secs: f64,
    /// `A_k` (`n × n`).
    pub a: Stacked<'a>,
    /// `B_k` (`n × m`).
    pub b: Stacked<'a>,
    /// `Q_k` (`n × n`, symmetric PSD), continuous-time weight.
    pub q: Stacked<'a>,
    /// `R_k` (`m × m`, symmetric positive definite), continuous-time weight.
    pub r: Stacked<'a>,
    /// `Q_N` (`n × n`, symmetric PSD), used as is (not scaled by `dt`); `None` for 0.
    pub q_final: Option<&'a [f64]>,
}

/// The backward discrete Riccati recursion, the discrete-time counterpart of D3.2.2
/// eq. (79)-(80) (Anderson & Moore, *Optimal Control* (1990) §2.4; see the
/// [module docs](self)):
/// `S_N = Q_N`, `K_k = (R_d + BᵀS_{k+1}B)⁻¹BᵀS_{k+1}A`, `S_k = Q_d + AᵀS_{k+1}(A − BK_k)`,
/// with `Q_d = Q·dt`, `R_d = R·dt`; the control is `u_k = −K_k x_k`.
///
/// Writes `S_k` for `k = 0 … N` into `s_out` (length `(N+1)·n²`, `S_k` row-major at
/// `[k·n² ..]`) and `K_k` for `k = 0 … N−1` into `k_out` (length `N·m·n`, `K_k` row-major
/// `m × n` at `[k·m·n ..]`). Inputs are checked as they are used (finite, `Q` symmetric PSD,
/// `R` symmetric positive definite), from the last step back; on an error the outputs hold a
/// partial result.
pub fn discrete_tvlqr(
    p: &DiscreteSweep<'_>,
    s_out: &mut [f64],
    k_out: &mut [f64],
) -> Result<(), LqrError> {
    let (n, m, steps) = (p.states, p.inputs, p.steps);
    check_size("states", n, MAX_STATES)?;
    check_size("inputs", m, MAX_INPUTS)?;
    if steps == 0 {
        return Err(LqrError::Size {
            field: "steps",
            value: 0,
            min: 1,
            max: usize::MAX,
        });
    }
    let dt = positive("dt_secs", p.dt_secs)?;
    p.a.check("a", n * n, steps)?;
    p.b.check("b", n * m, steps)?;
    p.q.check("q", n * n, steps)?;
    p.r.check("r", m * m, steps)?;
    check_len("s_out", s_out, (steps + 1) * n * n)?;
    check_len("k_out", k_out, steps * m * n)?;

    let mut s: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    if let Some(qf) = p.q_final {
        check_len("q_final", qf, n * n)?;
        load("q_final", None, qf, n, n, &mut s)?;
        symmetrize_checked("q_final", None, &mut s, n)?;
        check_psd("q_final", None, &s, n)?;
    }
    store(&s, n, n, s_out, steps * n * n);

    let mut am: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    let mut bm = [[0.0; MAX_INPUTS]; MAX_STATES];
    let mut qm: Mat = [[0.0; MAX_STATES]; MAX_STATES];
    let mut rm = [[0.0; MAX_INPUTS]; MAX_INPUTS];
    // Constant weights are checked once.
    let mut q_checked = false;
    let mut r_checked = false;
    for k in (0..steps).rev() {
        let (a, ka) = p.a.at(k, n * n);
        let (b, kb) = p.b.at(k, n * m);
        load("a", ka, a, n, n, &mut am)?;
        load("b", kb, b, n, m, &mut bm)?;
        if !q_checked {
            let (q, kq) = p.q.at(k, n * n);
            load("q", kq, q, n, n, &mut qm)?;
            symmetrize_checked("q", kq, &mut qm, n)?;
            check_psd("q", kq, &qm, n)?;
            q_checked = kq.is_none();
        }
        if !r_checked {
            let (r, kr) = p.r.at(k, m * m);
            load("r", kr, r, m, m, &mut rm)?;
            symmetrize_checked("r", kr, &mut rm, m)?;
            let mut rl = rm;
            cholesky(&mut rl, m).map_err(|pivot| LqrError::NotPositiveDefinite {
                field: "r",
                sample: kr,
                pivot,
            })?;
            r_checked = kr.is_none();
        }
        // P = S_{k+1}; PA (n × n), PB (n × m).
        let mut pa: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        let mut pb = [[0.0; MAX_INPUTS]; MAX_STATES];
        for i in 0..n {
            for j in 0..n {
                let mut x = 0.0;
                for l in 0..n {
                    x += s[i][l] * am[l][j];
                }
                pa[i][j] = x;
            }
            for j in 0..m {
                let mut x = 0.0;
                for l in 0..n {
                    x += s[i][l] * bm[l][j];
                }
                pb[i][j] = x;
            }
        }
        // M = R_d + BᵀPB (m × m), symmetric.
        let mut mm = [[0.0; MAX_INPUTS]; MAX_INPUTS];
        for i in 0..m {
            for j in 0..m {
                let mut x = rm[i][j] * dt;
                for l in 0..n {
                    x += bm[l][i] * pb[l][j];
                }
                mm[i][j] = x;
            }
        }
        for i in 0..m {
            for j in i + 1..m {
                let mean = 0.5 * (mm[i][j] + mm[j][i]);
                mm[i][j] = mean;
                mm[j][i] = mean;
            }
        }
        cholesky(&mut mm, m).map_err(|pivot| LqrError::NotPositiveDefinite {
            field: "r_d + bᵀsb",
            sample: Some(k),
            pivot,
        })?;
        // K = M⁻¹ BᵀPA, column by column.
        let mut gain = [[0.0; MAX_STATES]; MAX_INPUTS];
        for j in 0..n {
            let mut col = [0.0; MAX_INPUTS];
            for i in 0..m {
                let mut x = 0.0;
                for l in 0..n {
                    x += bm[l][i] * pa[l][j];
                }
                col[i] = x;
            }
            cholesky_solve(&mm, m, &mut col);
            for i in 0..m {
                gain[i][j] = col[i];
            }
        }
        // S_k = Q_d + Aᵀ(PA − PB K).
        let mut inner: Mat = [[0.0; MAX_STATES]; MAX_STATES];
        for i in 0..n {
            for j in 0..n {
                let mut x = pa[i][j];
                for l in 0..m {
                    x -= pb[i][l] * gain[l][j];
                }
                inner[i][j] = x;
            }
        }
        for i in 0..n {
            for j in 0..n {
                let mut x = qm[i][j] * dt;
                for l in 0..n {
                    x += am[l][i] * inner[l][j];
                }
                s[i][j] = x;
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                let mean = 0.5 * (s[i][j] + s[j][i]);
                s[i][j] = mean;
                s[j][i] = mean;
            }
        }
        for i in 0..n {
            for j in 0..n {
                if !s[i][j].is_finite() {
                    return Err(LqrError::Diverged {
                        field: "s_out",
                        sample: k,
                    });
                }
            }
        }
        store(&s, n, n, s_out, k * n * n);
        store(&gain, m, n, k_out, k * m * n);
    }
    Ok(())
}

/// The `rows × cols` block of `x`, row-major, into `out[offset..]` (length checked before).
fn store<const R: usize, const C: usize>(
    x: &[[f64; C]; R],
    rows: usize,
    cols: usize,
    out: &mut [f64],
    offset: usize,
) {
    for i in 0..rows {
        for j in 0..cols {
            if let Some(o) = out.get_mut(offset + i * cols + j) {
                *o = x[i][j];
            }
        }
    }
}

#[cfg(test)]
mod tests;
