"""The paper's reconfiguration, literally (Sec. 3.3 steps 3–6): every orientation graph, max-flow, (34)–(35).

Exponential by design (2^(M(M−1)/2) graphs per target, 3^(…) with absent pairs): use it for M ≤ 5 only.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ground_station.flows import PathFlow, decompose, max_flow, objective, tolerance

MAX_REFERENCE_UAVS = 6


@dataclass(frozen=True, eq=False)
class TargetFlow:
    """Step 4 for one target: the best graph's max-flow value, its edge flows (K, K) and its paths."""

    value: float
    edges: np.ndarray
    paths: list[PathFlow]


def orientation_graphs(cap: np.ndarray, absent: bool = False) -> list[np.ndarray]:
    """Every graph H_r^l (31)–(33): each UAV pair in one orientation (or, with absent=True, also no edge)."""
    k = cap.shape[0]
    m = k - 2
    pairs = [(i, j) for i in range(1, m + 1) for j in range(i + 1, m + 1)]
    out = []
    fixed = cap.copy()
    for i, j in pairs:
        fixed[i, j] = fixed[j, i] = 0.0
    for states in itertools.product(range(3 if absent else 2), repeat=len(pairs)):
        h = fixed.copy()
        for (i, j), s in zip(pairs, states, strict=True):
            if s == 0:
                h[i, j] = cap[i, j]
            elif s == 1:
                h[j, i] = cap[j, i]
        out.append(h)
    return out


def best_graph_flow(cap: np.ndarray, absent: bool = False) -> TargetFlow:
    """Steps 3–4: max-flow on every orientation graph, the first best one, its flow decomposed into paths."""
    tol = tolerance(cap)
    best_v, best_f = -1.0, np.zeros_like(cap)
    for h in orientation_graphs(cap, absent):
        v, f = max_flow(h)
        if v > best_v + tol:
            best_v, best_f = v, f
    best_v = max(best_v, 0.0)
    return TargetFlow(best_v, best_f, decompose(best_f, tol))


def _subset_options(paths: Sequence[PathFlow], tol: float) -> dict[int, list[tuple[float, tuple[int, ...]]]]:
    """For one target: UAV bitmask → list of (total flow, chosen path indices) over every subset of paths."""
    masks = [sum(1 << (u - 1) for u in p) for p, _ in paths]
    opts: dict[int, dict[float, tuple[int, ...]]] = {}
    for r in range(len(paths) + 1):
        for sub in itertools.combinations(range(len(paths)), r):
            mask = 0
            for s in sub:
                mask |= masks[s]
            val = float(sum(paths[s][1] for s in sub))
            key = round(val / tol) * tol if tol > 0 else val
            opts.setdefault(mask, {}).setdefault(key, sub)
    return {mk: [(v, s) for v, s in d.items()] for mk, d in opts.items()}


def combine_exhaustive(per_target: Sequence[Sequence[PathFlow]], tol: float) -> list[tuple[int, ...]]:
    """Step 6, (34)–(35) by exhaustive search over path subsets with UAV-disjoint sets across targets.

    Lexicographic: the largest (34), then the largest total flow; ties keep the first found.
    """
    n_t = len(per_target)
    options = [sorted(_subset_options(p, tol).items()) for p in per_target]
    best: tuple[float, float] = (-np.inf, -np.inf)
    best_pick: list[tuple[int, ...]] = [() for _ in range(n_t)]

    def rec(l: int, used: int, picks: list[tuple[float, tuple[int, ...]]]) -> None:
        nonlocal best, best_pick
        if l == n_t:
            f = [v for v, _ in picks]
            score = (objective(f), float(sum(f)))
            if score[0] > best[0] + tol or (score[0] > best[0] - tol and score[1] > best[1] + tol):
                best, best_pick = score, [s for _, s in picks]
            return
        for mask, vals in options[l]:
            if mask & used:
                continue
            for v, s in vals:
                rec(l + 1, used | mask, [*picks, (v, s)])

    rec(0, 0, [])
    return best_pick


def reference_combine(per_target: Sequence[TargetFlow]) -> list[list[PathFlow]]:
    """Step 6 on the step-4 results of the targets in play: the chosen paths per target."""
    if not per_target:
        return []
    tol = max(tolerance(tf.edges) for tf in per_target)
    picks = combine_exhaustive([tf.paths for tf in per_target], tol)
    return [[tf.paths[i] for i in pk] for tf, pk in zip(per_target, picks, strict=True)]
