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


def _null_direction(aw: FloatArray, c: FloatArray) -> FloatArray:
    """−c projected onto the null space of the (independent) rows of aw."""
    if aw.shape[0] == 0:
        return -c
    lam = np.linalg.solve(aw @ aw.T, aw @ c)
    return aw.T @ lam - c


def _highs(c: FloatArray, a: FloatArray, b: FloatArray) -> LpSolution:
    """The same LP by HiGHS (fallback)."""
    res = linprog(c, A_ub=-a, b_ub=-b, bounds=[(None, None)] * c.shape[0], method="highs")
    if res.status != 0:
        raise LpError(f"LP failed: {res.message}")
    x = np.asarray(res.x, dtype=np.float64)
    act = tuple(int(i) for i in np.flatnonzero(np.abs(a @ x - b) <= 1e-7 * (1 + np.abs(b))))
    return LpSolution(x=x, active=act, iterations=-1)


def solve_lp_ge(
    c: FloatArray, a: FloatArray, b: FloatArray, x0: FloatArray, max_iter: int = 60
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
    c = np.asarray(c, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    x = np.array(x0, dtype=np.float64)
    d = c.shape[0]
    scale = 1.0 + np.abs(b).max(initial=0.0)
    slack = a @ x - b
    if slack.min(initial=0.0) < -1e-7 * scale:
        raise LpError("the starting point is not feasible")
    active = [int(np.argmin(slack))] if slack.min(initial=1.0) <= _TOL * scale else []
    for it in range(max_iter):
        aw = a[active]
        p = _null_direction(aw, c)
        if np.linalg.norm(p) <= 1e-12 * (1.0 + np.linalg.norm(c)):
            lam = np.linalg.solve(aw @ aw.T, aw @ c)
            if lam.size == 0 or lam.min() >= -1e-10 * (1.0 + np.abs(c).max()):
                return LpSolution(x=x, active=tuple(active), iterations=it)
            negative = np.flatnonzero(lam < -1e-10 * (1.0 + np.abs(c).max()))
            del active[int(negative[np.argmin([active[k] for k in negative])])]
            continue
        ap = a @ p
        blocking = ap < -1e-12 * np.linalg.norm(p) * (1.0 + np.abs(a).max())
        if active:
            blocking[active] = False
        if not np.any(blocking):
            raise LpError("the LP is unbounded (the samples do not surround the centre)")
        slack = a @ x - b
        ratios = np.full(a.shape[0], np.inf)
        ratios[blocking] = np.maximum(slack[blocking], 0.0) / -ap[blocking]
        step = ratios.min()
        j = int(np.flatnonzero(ratios <= step + 1e-15 * (1 + step))[0])
        x = x + step * p
        active.append(j)
        if len(active) > d:
            active = active[-d:]
    return _highs(c, a, b)
