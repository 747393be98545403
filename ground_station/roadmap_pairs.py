"""Roadmap planner, rule 1b (design.md §11): two targets' chains as one three-terminal tree.

When every priority order leaves a reachable target l unserved (the chains of the others, each the
fewest for its own target, leave no branch for l within k_l + 1 relays), l and one served target m
are planned together: a shared prefix base → s and two legs s → l, s → m, at the node s of fewest
relays in all (D_base(s) + D_l(s) + D_m(s) − 2, the exact three-terminal tree in hop counts) among
those where both chains keep within one relay of their fewest (k + 1). The other targets' chains are
placed first, in the order that was best; each part is the widest (``layered``) of its length.
Polynomial: three breadth-first searches per pair and a few layered searches per tried s.

Pure: on a ``RoadmapCore`` and its state types; used by ``RoadmapCore.plan``.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np

from ground_station.roadmap import UNREACHED
from ground_station.roadmap_layers import layered, towards
from ground_station.roadmap_types import (
    BoolArray,
    FloatArray,
    IntArray,
    Nodes,
    PlanInputs,
    TargetHopSet,
    _State,
)

if TYPE_CHECKING:
    from ground_station.roadmap_plan import RoadmapCore

TRIES = 3  # branch points s tried per pair, fewest relays first
PAIRS = 2  # served targets tried as the partner of the unserved one, nearest first
Tried = tuple[_State, list[list[Nodes]], list[list[float]], tuple[int, ...]]


def _path(
    core: RoadmapCore,
    allowed: BoolArray,
    first: IntArray,
    val: FloatArray,
    ends: IntArray,
    end_margin: FloatArray,
) -> tuple[Nodes, float] | None:
    """The widest chain of fewest relays from `first` (reached at margins `val`) to a node of `ends`."""
    d_t = core.bfs(ends, allowed)
    ok = allowed[first] & (d_t[first] >= 1)
    if not ok.any():
        return None
    n = int(d_t[first[ok]].min())
    tgt = np.full(core.graph.n, -np.inf)
    tgt[ends] = end_margin
    edges = towards(core.graph.adj.indptr, core.cols, core.edge_margin, d_t, n)
    return layered(core.graph.n, first[ok], val[ok], d_t, n, tgt, edges)


def _leg(
    core: RoadmapCore, st: _State, prefix: Nodes, margin: float, tgt: TargetHopSet
) -> tuple[Nodes, float] | None:
    """Prefix (ending at s) extended to the target: the prefix itself if s talks to it, else a leg."""
    s = prefix[-1]
    hit = np.flatnonzero(tgt.idx == s)
    if hit.size and s not in st.ends:
        return prefix, min(margin, float(tgt.margin_db[hit[0]]))
    adj = core.graph.adj
    row = slice(adj.indptr[s], adj.indptr[s + 1])
    first = adj.indices[row].astype(np.int64)
    val = np.minimum(margin, adj.data[row] - 1.0)
    got = _path(core, ~st.blocked, first, val, tgt.idx, tgt.margin_db)
    return None if got is None else (prefix + got[0], min(margin, got[1]))


def pair_chains(
    core: RoadmapCore, st: _State, a: TargetHopSet, k_a: int, b: TargetHopSet, k_b: int
) -> tuple[tuple[Nodes, float], tuple[Nodes, float]] | None:
    """Chains (nodes, margin dB) for targets a and b sharing a prefix, each ≤ k + 1 relays, placed in st.

    Returns None (st untouched) if no branch point tried gives both within the UAVs left.
    """
    allowed = ~st.blocked
    base = core.graph.base_idx[np.isfinite(core.base_margin[core.graph.base_idx])]
    d0, da, db = core.bfs(base, allowed), core.bfs(a.idx, allowed, k_a + 2), core.bfs(b.idx, allowed, k_b + 2)
    reach = (d0 != UNREACHED) & (da != UNREACHED) & (db != UNREACHED) & allowed
    total = np.where(reach, d0 + da + db - 2, UNREACHED)
    fit = reach & (d0 + da - 1 <= k_a + 1) & (d0 + db - 1 <= k_b + 1) & (total <= st.left)
    cand = np.flatnonzero(fit)
    for s in cand[np.lexsort((cand, total[cand]))][:TRIES]:
        one = np.array([s], dtype=np.int64)
        pre = _path(core, allowed, base, core.base_margin[base], one, np.array([np.inf]))
        if pre is None or pre[0][-1] != s:
            continue
        trial = copy.deepcopy(st)
        core._place(trial, pre[0])
        trial.ends.discard(int(s))  # s talks to a target only if a leg ends there
        got_a = _leg(core, trial, pre[0], pre[1], a)
        if got_a is None or len(got_a[0]) > k_a + 1:
            continue
        core._place(trial, got_a[0])
        got_b = _leg(core, trial, pre[0], pre[1], b)
        if got_b is None or len(got_b[0]) > k_b + 1:
            continue
        core._place(trial, got_b[0])
        if trial.left < 0:
            continue
        st.blocked, st.left, st.used, st.ends = trial.blocked, trial.left, trial.used, trial.ends
        return got_a, got_b
    return None


def paired(core: RoadmapCore, best: Tried, inp: PlanInputs) -> list[Tried]:
    """Rule 1b's plans: the first reachable target `best` leaves unserved (priority order), paired
    with each of the PAIRS served targets whose hop sets are nearest its own (centroids, m).

    Only plans serving more targets than `best` are returned (most served first, then fewest relays).
    """
    _, chains, _, order = best
    hops, fewest = inp.hops, inp.fewest
    served = [l for l in order if chains[l]]
    todo = [l for l in order if not chains[l] and fewest[l] is not None and hops[l].idx.size]
    if not todo or not served:
        return []
    l, k_l = todo[0], fewest[todo[0]]
    assert k_l is not None
    at = core.points[hops[l].idx].mean(axis=0)
    near = sorted(
        served, key=lambda m: (float(np.linalg.norm(core.points[hops[m].idx].mean(axis=0) - at)), m)
    )
    out: list[Tried] = []
    for m in near[:PAIRS]:
        k_m = fewest[m]
        assert k_m is not None
        rest = tuple(x for x in order if x not in (l, m))
        st, cs, ms, _ = core._primaries(rest, inp)
        got = pair_chains(core, st, hops[l], k_l, hops[m], k_m)
        if got is None:
            continue
        for x, (nodes, margin) in ((l, got[0]), (m, got[1])):
            cs[x], ms[x] = [nodes], [margin]
        if sum(1 for c in cs if c) > len(served):
            out.append((st, cs, ms, (*rest, m, l)))
    return sorted(out, key=lambda t: (-sum(1 for c in t[1] if c), len(t[0].used)))
