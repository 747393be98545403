"""Fewest relays for all targets together: a node-weighted Steiner tree on the hop graph (DESIGN.md §11).

Terminals are the base and the targets; relays are candidates (weight 1), a target is a leaf (it does
not relay). For up to ``dreyfus.MAX_GROUPS`` − 1 targets needing relays, ``exact_sets`` gives every
set of targets its exact tree (Dreyfus–Wagner, ``uavrelay.tools.bound.dreyfus``), and with it the
exact tree and the exact fleet-short figure. Beyond, three figures:

- a proven lower bound without a solver: the exact 3-terminal tree {base, l, l'} for every pair of
  targets (a star: min over a centre v of D_0(v) + D_l(v) + D_l'(v) − 2, or k_l + k_l' through the
  base), at least max_l k_l;
- a feasible tree (an upper bound): the shortest-path heuristic, attaching the nearest target first;
- the exact optimum by a flow MILP (scipy.optimize.milp, HiGHS): y_v ∈ {0, 1} per candidate, one unit
  of flow base → l per target l on the candidates of its corridor D_0(v) + D_l(v) ≤ U + 1 (every node
  of a tree with at most U relays lies in it), inflow into v ≤ y_v, minimise Σ y_v. It runs when its
  size is within a budget and stops at a node limit (deterministic); then HiGHS's dual bound is the
  proven lower bound. This module belongs to the bound only; the planner never imports it.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.optimize import Bounds, LinearConstraint, milp

from ground_station.roadmap import UNREACHED, HopGraph, hop_distances
from uavrelay.tools.bound.dreyfus import MAX_GROUPS, subset_trees

IntArray = NDArray[np.int64]

MILP_MAX_VARS = 250_000  # variables (flows + nodes) beyond which the MILP is not attempted
MILP_NODE_LIMIT = 5_000  # branch-and-bound nodes


@dataclass(frozen=True, eq=False)
class TargetHops:
    """One target as the tree sees it: its hop set (candidate indices) and whether the base reaches it."""

    idx: IntArray
    direct: bool


@dataclass(frozen=True)
class TreeBound:
    """All targets together: lower ≤ optimum ≤ upper relays; method says how the lower bound was proved."""

    lower: int | None  # None: some target is unreachable
    upper: int | None
    method: str  # "exact (MILP)", "exact (bounds meet)", "lower bound (3-terminal trees)", ...
    milp_vars: int = 0

    @property
    def exact(self) -> bool:
        """Whether lower == upper (the optimum is known)."""
        return self.lower is not None and self.lower == self.upper


def pair_lower_bound(d_base: IntArray, d_tgts: list[IntArray], ks: list[int]) -> int:
    """max over target pairs of the exact {base, l, l'} tree (max k_l for one target); all reachable."""
    best = max(ks)
    for a, b in itertools.combinations(range(len(ks)), 2):
        if ks[a] == 0 or ks[b] == 0:
            best = max(best, ks[a] + ks[b])
            continue
        ok = (d_base != UNREACHED) & (d_tgts[a] != UNREACHED) & (d_tgts[b] != UNREACHED)
        star = (d_base + d_tgts[a] + d_tgts[b] - 2)[ok]
        best = max(best, min(ks[a] + ks[b], int(star.min()) if star.size else ks[a] + ks[b]))
    return best


def exact_sets(
    graph: HopGraph, d_base: IntArray, targets: list[TargetHops], ks: list[int | None], d_tgts: list[IntArray]
) -> dict[frozenset[int], int] | None:
    """Exact fewest relays for every set of reachable targets together (``dreyfus.subset_trees``).

    Keys: sets of target indices with k_l not None (the empty set included, 0 relays); targets the
    base reaches directly add none. None when the targets needing relays exceed the programme's
    ``MAX_GROUPS``.
    """
    reach = [i for i, k in enumerate(ks) if k is not None]
    need = [i for i in reach if not targets[i].direct and ks[i]]
    if len(need) + 1 > MAX_GROUPS:
        return None
    cap = sum(int(ks[i] or 0) for i in need)  # the chains side by side: a feasible tree for any set
    trees = subset_trees(graph.adj, graph.base_idx, d_base, [d_tgts[i] for i in need], cap) if need else {}
    out: dict[frozenset[int], int] = {}
    for size in range(len(reach) + 1):
        for sub in itertools.combinations(reach, size):
            mask = sum(1 << b for b, i in enumerate(need) if i in sub)
            relays = trees[mask] if mask else 0
            if relays is None:  # cannot happen: cap is feasible for every set
                raise AssertionError(f"no tree within {cap} relays for targets {sub}")
            out[frozenset(sub)] = relays
    return out


def fleet_short(
    d_base: IntArray,
    d_tgts: list[IntArray],
    ks: list[int | None],
    fleet: int,
    sets: dict[frozenset[int], int] | None = None,
) -> int:
    """Fewest reachable targets a fleet of `fleet` relays must leave unserved at once (a proven figure).

    With `sets` (``exact_sets``: each set's exact tree) the figure is exact: the largest set whose
    tree fits the fleet. Without, a set needs at least the 3-terminal bound of ``pair_lower_bound``
    over its members (max k_l, and each pair's exact {base, l, l'} tree); the largest set whose
    bound is within the fleet leaves the rest out, so no plan serves more than that many of the
    reachable targets (k_l not None) together. 0 when some plan may serve them all.
    """
    kk = {i: int(k) for i, k in enumerate(ks) if k is not None}
    reach = list(kk)
    if sets is not None:
        fits = [len(sub) for sub, relays in sets.items() if relays <= fleet and sub <= set(reach)]
        return len(reach) - max(fits, default=0)
    pair: dict[tuple[int, int], int] = {}
    for a, b in itertools.combinations(reach, 2):
        pair[a, b] = pair_lower_bound(d_base, [d_tgts[a], d_tgts[b]], [kk[a], kk[b]])
    for size in range(len(reach), 0, -1):
        for sub in itertools.combinations(reach, size):
            need = max([kk[i] for i in sub] + [pair[p] for p in itertools.combinations(sub, 2)])
            if need <= fleet:
                return len(reach) - size
    return len(reach)


def _attach(
    coo: sp.coo_matrix, n: int, tree: NDArray[np.bool_], base_idx: IntArray
) -> tuple[IntArray, IntArray]:
    """New-relay distances from the tree (0 on its nodes, 1 on base hops) and BFS predecessors (-1: base)."""
    dist = np.full(n, UNREACHED, dtype=np.int64)
    pred = np.full(n, -1, dtype=np.int64)
    dist[base_idx] = 1
    dist[tree] = 0
    level = 0
    while (dist >= level).any():
        frontier = dist == level
        sel = frontier[coo.row] & (dist[coo.col] == UNREACHED)
        cols_u, first = np.unique(coo.col[sel], return_index=True)
        dist[cols_u] = level + 1
        pred[cols_u] = coo.row[sel][first]
        level += 1
    return dist, pred


def heuristic_tree(graph: HopGraph, targets: list[TargetHops]) -> list[int] | None:
    """Relays of a feasible tree (shortest-path heuristic, nearest target first); None: one unreachable."""
    coo = graph.adj.tocoo()
    tree = np.zeros(graph.n, dtype=bool)
    left = [t for t in targets if not t.direct]
    while left:
        dist, pred = _attach(coo, graph.n, tree, graph.base_idx)
        costs = []
        for t in left:
            d = dist[t.idx]
            d = np.where(d == UNREACHED, np.iinfo(np.int64).max, d)
            costs.append((int(d.min()) if d.size else np.iinfo(np.int64).max, t))
        cost, t = min(costs, key=lambda c: c[0])
        if cost == np.iinfo(np.int64).max:
            return None
        d = dist[t.idx]
        v = int(t.idx[np.argmin(np.where(d == UNREACHED, np.iinfo(np.int64).max, d))])
        while v != -1 and not tree[v]:
            tree[v] = True
            v = int(pred[v])
        left.remove(t)
    return [int(v) for v in np.flatnonzero(tree)]


def steiner_milp(
    graph: HopGraph,
    d_base: IntArray,
    targets: list[TargetHops],
    d_tgts: list[IntArray],
    upper: int,
    lower: int,
    *,
    max_vars: int = MILP_MAX_VARS,
    node_limit: int = MILP_NODE_LIMIT,
) -> tuple[int, int, int, bool] | None:
    """(lower, upper, n_vars, optimal) of the flow MILP, or None when it exceeds max_vars."""
    coo = graph.adj.tocoo()
    comms = []
    for t, d_t in zip(targets, d_tgts, strict=True):
        if t.direct:
            continue
        corr = (d_base != UNREACHED) & (d_t != UNREACHED) & (d_base + d_t <= upper + 1)
        arc = corr[coo.row] & corr[coo.col]
        comms.append((corr, coo.row[arc], coo.col[arc], t.idx[corr[t.idx]]))
    if not comms:  # every target is reached from the base directly
        return 0, 0, 0, True
    nodes = np.flatnonzero(np.logical_or.reduce([c[0] for c in comms]))
    pos = np.full(graph.n, -1, dtype=np.int64)
    pos[nodes] = np.arange(nodes.size)
    base_in = np.zeros(graph.n, dtype=bool)
    base_in[graph.base_idx] = True
    n_vars = nodes.size + sum(r.size + int(base_in[c].sum()) + s.size for c, r, _, s in comms)
    if n_vars > max_vars:
        return None
    rows: list[IntArray] = []
    cols: list[IntArray] = []
    vals: list[NDArray[np.float64]] = []
    lo: list[float] = []
    hi: list[float] = []
    n_rows = 0
    off = nodes.size
    for corr, r, c, sinks in comms:
        src = np.flatnonzero(corr & base_in)
        tail = np.concatenate([np.full(src.size, -1), r, sinks])  # -1: base, -2: the target
        head = np.concatenate([src, c, np.full(sinks.size, -2)])
        var = off + np.arange(tail.size)
        off += tail.size
        # conservation at every corridor node (in − out = 0) and inflow ≤ y_v: one row pair per node
        ci = np.flatnonzero(corr)
        row_of = np.full(graph.n, -1, dtype=np.int64)
        row_of[ci] = np.arange(ci.size)
        into, outof = head >= 0, tail >= 0
        rows += [n_rows + row_of[head[into]], n_rows + row_of[tail[outof]]]
        cols += [var[into], var[outof]]
        vals += [np.ones(int(into.sum())), -np.ones(int(outof.sum()))]
        lo += [0.0] * ci.size
        hi += [0.0] * ci.size
        n_rows += ci.size
        rows += [n_rows + row_of[head[into]], n_rows + np.arange(ci.size)]
        cols += [var[into], pos[ci]]
        vals += [np.ones(int(into.sum())), -np.ones(ci.size)]
        lo += [-np.inf] * ci.size
        hi += [0.0] * ci.size
        n_rows += ci.size
        rows.append(np.full(sinks.size, n_rows))  # one unit arrives at the target
        cols.append(var[head == -2])
        vals.append(np.ones(sinks.size))
        lo.append(1.0)
        hi.append(1.0)
        n_rows += 1
    rows.append(np.full(nodes.size, n_rows))  # Σ y ≥ the proven lower bound (a valid cut)
    cols.append(np.arange(nodes.size))
    vals.append(np.ones(nodes.size))
    lo.append(float(lower))
    hi.append(np.inf)
    n_rows += 1
    a = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (n_rows, off))
    cost = np.zeros(off)
    cost[: nodes.size] = 1.0
    integrality = np.zeros(off)
    integrality[: nodes.size] = 1
    res = milp(
        cost,
        constraints=LinearConstraint(a, np.array(lo), np.array(hi)),
        integrality=integrality,
        bounds=Bounds(0.0, 1.0),
        options={"node_limit": node_limit, "presolve": True},
    )
    if res.status == 0 and res.x is not None:
        best = round(float(res.fun))
        return best, best, off, True
    dual = getattr(res, "mip_dual_bound", None)
    lb = max(lower, math.ceil(float(dual) - 1e-6)) if dual is not None and np.isfinite(dual) else lower
    ub = min(upper, round(float(res.fun))) if res.x is not None else upper
    return lb, ub, off, False


def tree_bound(
    graph: HopGraph,
    d_base: IntArray,
    targets: list[TargetHops],
    ks: list[int | None],
    d_tgts: list[IntArray] | None = None,
    sets: dict[frozenset[int], int] | None = None,
) -> TreeBound:
    """Bounds on the relays a tree serving every target needs: exact by Dreyfus–Wagner for a few
    targets, else the 3-terminal bound, the heuristic tree and the MILP where within its budget.

    `d_tgts`: the targets' relay counts (``hop_distances`` from each hop set), if already computed;
    `sets`: ``exact_sets``' figures, if already computed.
    """
    if any(k is None for k in ks):
        return TreeBound(None, None, "some target unreachable")
    kk = [int(k) for k in ks if k is not None]
    if d_tgts is None:
        d_tgts = [hop_distances(graph.adj, t.idx) for t in targets]
    if sets is None:
        sets = exact_sets(graph, d_base, targets, ks, d_tgts)
    if sets is not None:
        best = sets[frozenset(range(len(targets)))]
        return TreeBound(best, best, "exact (Dreyfus–Wagner)")
    lower = pair_lower_bound(d_base, d_tgts, kk)
    relays = heuristic_tree(graph, targets)
    upper = sum(kk) if relays is None else min(len(relays), sum(kk))
    if lower == upper:
        return TreeBound(lower, upper, "exact (bounds meet)")
    out = steiner_milp(graph, d_base, targets, d_tgts, upper, lower)
    if out is None:
        return TreeBound(lower, upper, "lower bound (3-terminal trees; MILP over budget)")
    lb, ub, n_vars, optimal = out
    method = "exact (MILP)" if optimal or lb == ub else "lower bound (MILP dual bound at node limit)"
    return TreeBound(lb, ub, method, n_vars)
