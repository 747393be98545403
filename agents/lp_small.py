"""Exact LPs in a few unknowns with many constraints: min cᵀx s.t. A x ≥ b (the paper's plane fits).

The plane LPs (8) and (11) have 3–4 unknowns (7 for a joint UAV–UAV plane) and tens to hundreds
of constraints; a general solver spends more time on setup than on the problem. This is a primal
active-set method started from a given feasible point: move along the projection of −c onto the
null space of the active rows, stop at the first blocking constraint (ratio test), and at a vertex
drop the constraint with the most negative multiplier. Ties are broken by the lowest index (Bland),
and after ``max_iter`` steps the problem is handed to HiGHS, so the answer is always exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog

FloatArray = NDArray[np.float64]
_TOL = 1e-9


class LpError(RuntimeError):
    """The LP is infeasible or unbounded."""


@dataclass(frozen=True)
class LpSolution:
    """Optimal x, the active (tight) constraint indices and the number of iterations (−1: HiGHS)."""

    x: FloatArray
    active: tuple[int, ...]
    iterations: int


def _orthonormal(rows: FloatArray) -> FloatArray:
    """Orthonormal rows spanning the given (independent) rows, by Gram–Schmidt; (0, d) for none."""
    out = np.zeros((0, rows.shape[1]))
    for r in rows:
        out = _extend(out, r)
    return out


def _extend(basis: FloatArray, row: FloatArray) -> FloatArray:
    """The orthonormal basis with one more row orthogonalised against it."""
    r = row - basis.T @ (basis @ row) if basis.shape[0] else row
    return np.concatenate([basis, (r / np.sqrt(r @ r))[None, :]])


def _highs(c: FloatArray, a: FloatArray, b: FloatArray) -> LpSolution:
    """The same LP by HiGHS (fallback)."""
    res = linprog(c, A_ub=-a, b_ub=-b, bounds=[(None, None)] * c.shape[0], method="highs")
    if res.status != 0:
        raise LpError(f"LP failed: {res.message}")
    x = np.asarray(res.x, dtype=np.float64)
    act = tuple(int(i) for i in np.flatnonzero(np.abs(a @ x - b) <= 1e-7 * (1 + np.abs(b))))
    return LpSolution(x=x, active=act, iterations=-1)


def solve_lp_ge(
    c: FloatArray, a: FloatArray, b: FloatArray, x0: FloatArray, max_iter: int = 100
) -> LpSolution:
    """Minimise cᵀx subject to a x ≥ b from a feasible x0 (a: (n, d), b: (n,), c and x0: (d,))."""
    c, a, b = (np.asarray(v, dtype=np.float64) for v in (c, a, b))
    try:
        sol = _active_set(c, a, b, x0, max_iter)
    except (np.linalg.LinAlgError, LpError):  # near-dependent active rows: let HiGHS decide
        return _highs(c, a, b)
    if (a @ sol.x - b).min(initial=0.0) < -1e-7 * (1.0 + np.abs(b).max(initial=0.0)):
        return _highs(c, a, b)
    return sol


def _active_set(c: FloatArray, a: FloatArray, b: FloatArray, x0: FloatArray, max_iter: int) -> LpSolution:
    """The active-set iterations of solve_lp_ge."""
    x = np.array(x0, dtype=np.float64)
    d = c.shape[0]
    scale = 1.0 + float(np.abs(b).max(initial=0.0))
    slack = a @ x - b
    if slack.min(initial=0.0) < -1e-7 * scale:
        raise LpError("the starting point is not feasible")
    c_tol = 1e-10 * (1.0 + float(np.abs(c).max()))
    p_tol = 1e-12 * (1.0 + float(np.linalg.norm(c)))
    row_norm = np.sqrt(np.einsum("ij,ij->i", a, a))
    j0 = int(np.argmin(slack))
    active = [j0] if slack[j0] <= _TOL * scale else []
    basis = _orthonormal(a[active])  # orthonormal rows spanning the active constraints
    for it in range(max_iter):
        p = basis.T @ (basis @ c) - c if active else -c
        norm_p = float(np.sqrt(p @ p))
        if norm_p <= p_tol or len(active) == d:  # a vertex, or c in the span of the active rows
            aw = a[active]
            lam: NDArray[np.floating]
            if not active:
                lam = np.empty(0)
            elif len(active) == d:
                lam = np.linalg.solve(aw.T, c)
            else:
                lam = np.linalg.lstsq(aw.T, c, rcond=None)[0]
            if lam.size == 0 or lam.min() >= -c_tol:
                return LpSolution(x=x, active=tuple(active), iterations=it)
            negative = np.flatnonzero(lam < -c_tol)
            del active[int(negative[np.argmin([active[k] for k in negative])])]
            basis = _orthonormal(a[active])
            continue
        ap = a @ p
        blocking = ap < -1e-9 * norm_p * row_norm  # relative: collinear samples must not enter
        blocking[active] = False
        cand = np.flatnonzero(blocking)
        if cand.size == 0:
            raise LpError("the LP is unbounded (the samples do not surround the centre)")
        ratios = np.maximum(slack[cand], 0.0) / -ap[cand]
        k = int(np.argmin(ratios))  # first minimum: the lowest index among ties (Bland)
        step = float(ratios[k])
        x += step * p
        slack += step * ap
        j = int(cand[k])
        active.append(j)
        basis = _extend(basis, a[j])
    return _highs(c, a, b)
