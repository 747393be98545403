"""Braids (design.md §11, docs/planner.md): extra routes through UAVs already at their slots.

A target is served at a tick when one routed chain has every hop within its limit under the true
(faded) losses (design.md §8). A plan's chain of h hops at margins m_i fails at a tick with
probability 1 − Π Φ(m_i / σ) under shadowing of σ dB, and a relay lost or re-assigned breaks it until
a UAV flies in. The paper's reconfiguration routes each target's flow over every path the max-flow
finds (34); the planner's chains are one or two of them. A **braid** is another path, base → … →
a UAV with a hop to the target, through UAVs that hold their slots (any chain's relays, spares at
their wait points): it costs no flight and carries the target while a hop of its chain fades.

The rule (``braids``), per target in order, at most ``per_target`` braids:

1. The hop graph at the current positions: base → UAV, UAV ↔ UAV (the larger of the two directions'
   losses, and not under the UAV–UAV lower bound) and UAV → target hops whose model loss is at least
   ``margin_db`` inside its limit, through eligible UAVs only (near their slots).
2. A braid's end is an eligible UAV whose hop to the target holds and that no other target's chain
   or braid ends at (ξ is single-valued).
3. The previous braids that still hold are kept first (a routed braid keeps its admission); then,
   while the target has fewer, the path of largest Π Φ(m_i / σ) with every hop the target's chains
   or braids already use costing ``REUSE_COST`` more (so a braid avoids them where it can), taken if
   it adds a hop not yet used and its probability is at least ``p_min`` (the admission's test).

Pure: numpy arrays of the loss table's shapes (UAV indices 0..M−1 in the table's order); no clock.
"""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.special import log_ndtr  # log Φ, as planner.service_probability's ndtr

from ground_station.model import LossTable
from ground_station.roadmap_types import BoolArray, FloatArray

REUSE_COST = 3.0  # −log probability added to a hop the target's routes already use (e^−3 ≈ 0.05)
Path = tuple[int, ...]  # UAV indices base → target (the base and the target implied)


@dataclass(frozen=True)
class BraidGraph:
    """Hops that hold at the margin among the eligible UAVs, as −log Φ(m/σ) costs (inf: no hop).

    base (M,), uav (M, M) symmetric, target (M, L).
    """

    base: FloatArray
    uav: FloatArray
    target: FloatArray

    @property
    def m(self) -> int:
        """Number of UAVs M."""
        return int(self.base.shape[0])


def _cost(margin_db: FloatArray, ok: BoolArray, sigma_db: float) -> FloatArray:
    """−log Φ(margin/σ) where ok, +inf elsewhere (σ = 0: 0 where ok)."""
    out = np.full(margin_db.shape, np.inf)
    out[ok] = 0.0 if sigma_db <= 0.0 else -log_ndtr(margin_db[ok] / sigma_db)
    return out


def braid_graph(
    base_db: FloatArray,
    uav_db: FloatArray,
    target_db: FloatArray,
    base_limit_db: FloatArray,
    uav_limit_db: FloatArray,
    uav_min_db: FloatArray,
    target_limit_db: FloatArray,
    eligible: BoolArray,
    margin_db: float,
    sigma_db: float,
) -> BraidGraph:
    """The braid hop graph from model losses (dB) and limits of a loss table's shapes (step 1)."""
    el = np.asarray(eligible, dtype=bool)
    uav = np.maximum(uav_db, uav_db.T)
    ulim = np.minimum(uav_limit_db, uav_limit_db.T)
    umin = np.maximum(uav_min_db, uav_min_db.T)
    both = el[:, None] & el[None, :] & ~np.eye(el.size, dtype=bool)
    u_ok = both & (uav <= ulim - margin_db) & (uav >= umin)
    b_ok = el & (base_db <= base_limit_db - margin_db)
    t_ok = el[:, None] & (target_db <= target_limit_db - margin_db)
    return BraidGraph(
        _cost(base_limit_db - base_db, b_ok, sigma_db),
        _cost(ulim - uav, u_ok, sigma_db),
        _cost(target_limit_db - target_db, t_ok, sigma_db),
    )


def hops_of(path: Path, target: int) -> list[tuple[object, ...]]:
    """A path's hops as keys: ("b", first), ("u", low, high) per UAV pair, ("t", last, target)."""
    if not path:
        return []
    out: list[tuple[object, ...]] = [("b", path[0])]
    out += [("u", min(a, b), max(a, b)) for a, b in itertools.pairwise(path)]
    out.append(("t", path[-1], target))
    return out


def path_cost(g: BraidGraph, path: Path, target: int) -> float:
    """−log of the path's probability to hold (inf if a hop is not in the graph)."""
    if not path:
        return math.inf
    c = float(g.base[path[0]]) + float(g.target[path[-1], target])
    c += sum(float(g.uav[a, b]) for a, b in itertools.pairwise(path))
    return c


def best_path(g: BraidGraph, target: int, ends: Sequence[int], used: set[tuple[object, ...]]) -> Path | None:
    """Dijkstra from the base to any of `ends` (then the target hop), used hops costing REUSE_COST more."""
    m = g.m
    end_set = set(int(e) for e in ends)
    if not end_set:
        return None
    dist = np.full(m, np.inf)
    prev = np.full(m, -1, dtype=np.int64)
    heap: list[tuple[float, int]] = []
    for u in range(m):
        c = g.base[u]
        if np.isfinite(c):
            dist[u] = c + (REUSE_COST if ("b", u) in used else 0.0)
            heapq.heappush(heap, (float(dist[u]), u))
    best, best_end = math.inf, -1
    done = np.zeros(m, dtype=bool)
    while heap:
        d, u = heapq.heappop(heap)
        if done[u] or d > dist[u]:
            continue
        done[u] = True
        if u in end_set:
            tot = d + float(g.target[u, target]) + (REUSE_COST if ("t", u, target) in used else 0.0)
            if tot < best:
                best, best_end = tot, u
        for v in np.flatnonzero(np.isfinite(g.uav[u]) & ~done):
            w = float(g.uav[u, v]) + (REUSE_COST if ("u", min(u, v), max(u, v)) in used else 0.0)
            if d + w < dist[v]:
                dist[v], prev[v] = d + w, u
                heapq.heappush(heap, (d + w, int(v)))
    if best_end < 0:
        return None
    path = [best_end]
    while prev[path[-1]] >= 0:
        path.append(int(prev[path[-1]]))
    return tuple(reversed(path))


def braids(
    g: BraidGraph,
    chains: Sequence[Sequence[Path]],
    previous: Sequence[Sequence[Path]],
    per_target: int,
    p_min: float,
) -> list[list[Path]]:
    """Per target its braids (UAV indices base → target), the rule of the module docstring.

    chains: per target the chains routed or planned for it (planned, second and old chains: their
    ends are taken, their hops count as used); previous: per target the braids published before.
    """
    n_t = int(g.target.shape[1])
    taken: dict[int, int] = {}  # UAV index → the target its chains end at
    for l, cs in enumerate(chains):
        for c in cs:
            if c:
                taken.setdefault(int(c[-1]), l)
    out: list[list[Path]] = [[] for _ in range(n_t)]
    if per_target <= 0:
        return out
    max_cost = -math.log(p_min) if p_min > 0.0 else math.inf
    for l in range(n_t):
        used: set[tuple[object, ...]] = {h for c in chains[l] for h in hops_of(tuple(c), l)}
        own = {tuple(c) for c in chains[l]}

        def free_end(u: int, l: int = l) -> bool:
            return taken.get(u, l) == l and bool(np.isfinite(g.target[u, l]))

        def take(p: Path, l: int = l, used: set[tuple[object, ...]] = used) -> None:
            out[l].append(p)
            used.update(hops_of(p, l))
            taken.setdefault(p[-1], l)

        for q in previous[l] if l < len(previous) else ():
            p = tuple(int(u) for u in q)
            cost = path_cost(g, p, l)
            fits = math.isfinite(cost) and cost <= max_cost and len(out[l]) < per_target
            if fits and p not in own and free_end(p[-1]):
                take(p)
        while len(out[l]) < per_target:
            ends = [u for u in range(g.m) if free_end(u)]
            found = best_path(g, l, ends, used)
            if found is None or found in own or found in out[l] or not path_cost(g, found, l) <= max_cost:
                break
            if set(hops_of(found, l)) <= used:
                break  # nothing it adds
            take(found)
    return out


def table_braids(
    table: LossTable,
    eligible: set[int],
    chains: Sequence[Sequence[Sequence[int]]],
    previous: Sequence[Sequence[Sequence[int]]],
    per_target: int,
    margin_db: float,
    sigma_db: float,
    p_min: float,
) -> list[list[tuple[int, ...]]]:
    """``braids`` on a loss table's model losses, in UAV ids: per target its braids base → target.

    eligible: the UAV ids that hold their slots; chains / previous as in ``braids``, in UAV ids.
    """
    ids = list(table.uav_ids)
    at = {u: i for i, u in enumerate(ids)}
    el = np.array([u in eligible for u in ids], dtype=bool)
    g = braid_graph(
        table.base_db, table.uav_db, table.target_db, table.base_limit_db, table.uav_limit_db,
        table.uav_min_db, table.target_limit_db, el, margin_db, sigma_db,
    )  # fmt: skip

    def idx(cs: Sequence[Sequence[Sequence[int]]]) -> list[list[Path]]:
        return [[tuple(at[u] for u in c) for c in ch if all(u in at for u in c)] for ch in cs]

    got = braids(g, idx(chains), idx(previous), per_target, p_min)
    return [[tuple(ids[i] for i in p) for p in ps] for ps in got]
