"""Check vsa-core's steady-state LQR against python-control's ``control.lqr``.

    cargo run -q -p vsa-core --example lqr_cases > lqr_cases.json
    python tests/python/check_lqr.py lqr_cases.json

For every system in the JSON list (``n``, ``m``, row-major ``a``, ``b``, ``q``, ``r`` and the
Rust results ``k``, ``s``, ``e`` as ``[re, im]`` pairs), recompute ``K, S, E = control.lqr(A, B,
Q, R)`` and require ``‖K_rust − K‖_F ≤ 1e-8‖K‖_F``, the same for ``S``, and the eigenvalues to
agree as sets: a one-to-one matching with ``|λ_rust − λ| ≤ max(1e-8·max(1, |λ|), 64·κ(λ)·ε·‖A −
BK‖_F)``, where ``κ(λ) = 1/|y*x|`` is the eigenvalue's condition number (unit left and right
eigenvectors). The second term is the accuracy any backward-stable eigensolver has: single-input
closed loops of 7-8 states have ``κ`` near 1e5, and there numpy's own ``eig`` of the same
``A − BK`` differs from LAPACK-free results by ~1e-7. Before the real check it makes sure the
comparison fails on a perturbed copy (so it cannot pass vacuously). Exits 1 with one line per
disagreement.
"""

from __future__ import annotations

import argparse
import json
import sys

import control
import numpy as np
import scipy.linalg

RTOL = 1e-8


def matrix(case: dict, key: str, rows: int, cols: int) -> np.ndarray:
    values = case[key]
    if len(values) != rows * cols:
        raise ValueError(f"{key}: {len(values)} entries, expected {rows}×{cols}")
    return np.array(values, dtype=float).reshape(rows, cols)


def eig_mismatch(rust: np.ndarray, ref: np.ndarray, tol: np.ndarray) -> float:
    """Worst distance of a greedy one-to-one matching (nearest first) relative to each
    reference eigenvalue's tolerance (≤ 1 passes)."""
    left = list(zip(ref, tol))
    worst = 0.0
    for z in rust:
        d = [abs(z - w) for w, _ in left]
        i = int(np.argmin(d))
        worst = max(worst, d[i] / left[i][1])
        left.pop(i)
    return worst


def eig_tolerances(acl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of ``acl`` and their tolerances (see the module docstring)."""
    w, vl, vr = scipy.linalg.eig(acl, left=True, right=True)
    kappa = np.array(
        [
            1.0 / max(abs(np.vdot(vl[:, i], vr[:, i])), 1e-300)
            for i in range(len(w))
        ]
    )
    eps = np.finfo(float).eps
    tol = np.maximum(RTOL * np.maximum(1.0, np.abs(w)), 64 * kappa * eps * np.linalg.norm(acl))
    return w, tol


def compare(case: dict) -> tuple[float, float, float, float]:
    """Relative errors of K, S, the eigenvalue mismatch (RTOL times its fraction of the
    tolerance) and the plain one (``|Δλ|/max(1, |λ|)``) against control.lqr."""
    n, m = case["n"], case["m"]
    a = matrix(case, "a", n, n)
    b = matrix(case, "b", n, m)
    q = matrix(case, "q", n, n)
    r = matrix(case, "r", m, m)
    k_ref, s_ref, e_ref = control.lqr(a, b, q, r)
    k = matrix(case, "k", m, n)
    s = matrix(case, "s", n, n)
    e = np.array([complex(re, im) for re, im in case["e"]])
    if len(e) != n:
        raise ValueError(f"e: {len(e)} eigenvalues, expected {n}")
    dk = np.linalg.norm(k - k_ref) / np.linalg.norm(k_ref)
    ds = np.linalg.norm(s - s_ref) / np.linalg.norm(s_ref)
    w, tol = eig_tolerances(a - b @ k_ref)
    # control.lqr's E must be eig(A − BK) itself (to the same tolerance).
    if eig_mismatch(np.asarray(e_ref, dtype=complex), w, tol) > 1.0:
        raise ValueError("control.lqr's E is not eig(A - BK)")
    de = eig_mismatch(e, w, tol) * RTOL
    plain = eig_mismatch(e, w, np.maximum(1.0, np.abs(w)))
    return dk, ds, de, plain


def fails(case: dict) -> bool:
    dk, ds, de, _ = compare(case)
    return not (dk <= RTOL and ds <= RTOL and de <= RTOL)


def self_test(case: dict) -> None:
    """The comparison must reject results perturbed just above the tolerance."""
    for key in ("k", "s"):
        bad = dict(case)
        bad[key] = [v * (1 + 1e-6) for v in case[key]]
        if not fails(bad):
            raise SystemExit(f"check_lqr.py self-test: a perturbed {key} was accepted")
    bad = dict(case)
    bad["e"] = [[re - 1e-6, im] for re, im in case["e"]]
    if not fails(bad):
        raise SystemExit("check_lqr.py self-test: perturbed eigenvalues were accepted")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", help="JSON list written by the lqr_cases example")
    args = parser.parse_args()
    with open(args.cases, encoding="utf-8") as f:
        cases = json.load(f)
    if not cases:
        print("no systems in the file", file=sys.stderr)
        return 1
    self_test(cases[0])
    worst = [0.0, 0.0, 0.0, 0.0]
    bad = 0
    sizes = set()
    for i, case in enumerate(cases):
        dk, ds, de, plain = compare(case)
        sizes.add((case["n"], case["m"]))
        worst = [max(w, x) for w, x in zip(worst, (dk, ds, de, plain))]
        if not (dk <= RTOL and ds <= RTOL and de <= RTOL):
            bad += 1
            print(
                f"system {i} (n={case['n']}, m={case['m']}): K off by {dk:.2e}, "
                f"S by {ds:.2e}, eigenvalues by {de / RTOL:.2f} of their tolerance",
                file=sys.stderr,
            )
    print(
        f"{len(cases)} systems ({len(sizes)} sizes) against control.lqr "
        f"{control.__version__}: worst relative K {worst[0]:.2e}, S {worst[1]:.2e}, "
        f"eigenvalues {worst[2] / RTOL:.3f} of their tolerance (1e-8 relative, or the "
        f"conditioning bound where larger; plain |Δλ|/max(1, |λ|) {worst[3]:.2e})"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
