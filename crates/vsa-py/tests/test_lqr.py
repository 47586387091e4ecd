"""vsa.lqr against the peers: python-control's control.lqr and scipy's CARE solver."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

import vsa


def random_system(rng: np.random.Generator, n: int, m: int):
    """A random stabilizable system (B of full column rank almost surely, Q ≻ 0, R ≻ 0)."""
    while True:
        a = rng.uniform(-1.0, 1.0, (n, n)) + (0.6 if rng.random() < 0.5 else 0.0) * np.eye(n)
        b = rng.uniform(-1.0, 1.0, (n, m))
        # Stabilizable: rank [A − λI, B] = n for every eigenvalue with Re λ ≥ 0 (PBH test).
        ok = all(
            np.linalg.matrix_rank(np.hstack([a - lam * np.eye(n), b])) == n
            for lam in np.linalg.eigvals(a)
            if lam.real >= 0
        )
        if ok:
            c = rng.uniform(-1.0, 1.0, (n, n))
            q = c.T @ c + 0.05 * np.eye(n)
            mm = rng.uniform(-1.0, 1.0, (m, m))
            r = mm @ mm.T + 0.5 * np.eye(m)
            return a, b, q, r


def rel(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.linalg.norm(x - y) / max(np.linalg.norm(y), 1e-300))


@pytest.mark.parametrize("n", range(1, 9))
@pytest.mark.parametrize("m", range(1, 5))
def test_lqr_equals_control_and_scipy(n: int, m: int) -> None:
    rng = np.random.default_rng(1000 * n + m)
    for _ in range(3):
        a, b, q, r = random_system(rng, n, m)
        k, s, e = vsa.lqr(a, b, q, r)
        assert k.shape == (m, n) and s.shape == (n, n) and e.shape == (n,)
        assert k.dtype == np.float64 and e.dtype == np.complex128
        kc, sc, ec = control.lqr(a, b, q, r)
        assert rel(k, np.asarray(kc)) <= 1e-9
        assert rel(s, np.asarray(sc)) <= 1e-9
        ss = scipy.linalg.solve_continuous_are(a, b, q, r)
        assert rel(s, ss) <= 1e-9
        assert rel(k, np.linalg.solve(r, b.T @ ss)) <= 1e-9
        # K and S agree to 1e-9. E is eig(A − BK) (sorted by real, then imaginary part); two
        # eigenvalue solvers on the same matrix differ by its eigenvalue conditioning (measured
        # up to 3e-9 relative between ours and numpy's on the same A − BK at n = 8), so E is
        # checked to 1e-7 against numpy's eig of our A − BK and against control's E.
        mine = np.linalg.eigvals(a - b @ k)
        order = lambda z: sorted(z, key=lambda w: (round(w.real, 6), round(w.imag, 6)))  # noqa: E731
        assert np.allclose(order(e), order(mine), rtol=1e-7, atol=1e-12)
        assert np.allclose(order(e), order(np.asarray(ec)), rtol=1e-7, atol=1e-12)
        assert np.all(e.real < 0)


def test_lists_are_accepted() -> None:
    k, s, e = vsa.lqr([[0, 1], [0, 0]], [[0], [1]], [[1, 0], [0, 1]], [[1]])
    assert np.allclose(k, [[1.0, np.sqrt(3.0)]], rtol=1e-12)
    assert np.allclose(s, [[np.sqrt(3.0), 1.0], [1.0, np.sqrt(3.0)]], rtol=1e-12)


@pytest.mark.parametrize(
    ("args", "field", "needle"),
    [
        (([[0, 1]], [[0], [1]], np.eye(2), [[1]]), "A", "expected a square (n, n) matrix"),
        ((np.eye(2), [[0], [1], [2]], np.eye(2), [[1]]), "B", "as many rows as A"),
        ((np.eye(2), [[0], [1]], np.eye(3), [[1]]), "Q", "(2, 2)"),
        ((np.eye(2), [[0], [1]], np.eye(2), [[1, 0]]), "R", "(1, 1)"),
        ((np.eye(9), np.ones((9, 1)), np.eye(9), [[1]]), "A", "1 to 8 states"),
        ((np.eye(2), np.ones((2, 5)), np.eye(2), np.eye(5)), "B", "1 to 4 inputs"),
        (([[0, 1], [0, np.nan]], [[0], [1]], np.eye(2), [[1]]), "A", "A[1, 1] = NaN"),
        ((np.zeros((2, 2)), [[0], [1]], [[1, 2], [0, 1]], [[1]]), "q", "symmetric"),
        ((np.zeros((2, 2)), [[0], [1]], np.eye(2), [[-1]]), "r", "positive definite"),
    ],
)
def test_bad_input_names_the_argument(args, field: str, needle: str) -> None:
    with pytest.raises(vsa.ConfigError) as info:
        vsa.lqr(*args)
    assert isinstance(info.value, ValueError)
    assert info.value.field == field
    assert needle in str(info.value), str(info.value)


def test_no_stabilizing_solution_is_a_convergence_error() -> None:
    with pytest.raises(vsa.ConvergenceError, match="not stabilizable"):
        vsa.lqr(np.eye(2), [[0], [1]], np.eye(2), [[1]])


def test_wrong_dtype_is_an_exception_not_a_crash() -> None:
    with pytest.raises(ValueError, match="could not convert string to float"):
        vsa.lqr([["a", "b"], ["c", "d"]], [[0], [1]], np.eye(2), [[1]])
    with pytest.raises(TypeError):
        vsa.lqr(None, [[0], [1]], np.eye(2), [[1]])
    with pytest.raises((TypeError, ValueError)):
        vsa.lqr(np.eye(2)[None], [[0], [1]], np.eye(2), [[1]])
