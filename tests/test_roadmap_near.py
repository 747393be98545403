"""A re-planned chain near its previous relays (roadmap_layers.layered_near), against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_roadmap_plan import check_chain, column_target, grid_graph

from ground_station.roadmap_layers import layered, layered_near, towards
from ground_station.roadmap_plan import NEAR_FLOOR_DB, RoadmapCore, TargetHopSet


def _setup(seed: int) -> tuple[RoadmapCore, TargetHopSet, np.ndarray, int]:
    """A 6 × 4 grid graph, a target off its last column, its relay distances and fewest relays."""
    graph, pts = grid_graph(6, 4, seed, keep=0.8)
    core = RoadmapCore(graph, pts, 100.0)
    tgt = column_target(pts, 5, 0, 3, seed)
    d_t = core.bfs(tgt.idx, np.ones(graph.n, dtype=bool), 8)
    k = core._fewest(tgt)
    assert k is not None
    return core, tgt, d_t, k


def _brute(core: RoadmapCore, tgt: TargetHopSet, d_t: np.ndarray, n: int, cost: np.ndarray, floor: float):
    """Least summed cost over every chain of n relays (layer by layer) whose hops all keep ≥ floor."""
    tm = dict(zip(tgt.idx.tolist(), tgt.margin_db.tolist(), strict=True))
    layers = [np.flatnonzero(d_t == n - h) for h in range(n)]
    best: tuple[float, tuple[int, ...]] | None = None
    for path in itertools.product(*layers):
        ms = [float(core.base_margin[path[0]])]
        ms += [core.hop_margin(a, b) for a, b in itertools.pairwise(path)]
        ms.append(tm.get(path[-1], -np.inf))
        if min(ms) < floor:
            continue
        c = float(cost[list(path)].sum())
        if best is None or c < best[0]:
            best = (c, path)
    return best


@pytest.mark.parametrize("seed", range(8))
def test_the_near_chain_is_the_least_cost_one_above_the_floor(seed: int) -> None:
    core, tgt, d_t, k = _setup(seed)
    rng = np.random.default_rng(seed)
    cost = rng.uniform(0.0, 1.0e6, core.graph.n)
    first = core.graph.base_idx
    val = core.base_margin[first]
    tm = np.full(core.graph.n, -np.inf)
    tm[tgt.idx] = tgt.margin_db
    edges = towards(core.graph.adj.indptr, core.cols, core.edge_margin, d_t, k + 1)
    for floor in (0.0, 0.5, 1.5):
        got = layered_near(core.graph.n, first, val, d_t, k, tm, edges, cost, floor)
        ref = _brute(core, tgt, d_t, k, cost, floor)
        if ref is None:
            assert got is None
            continue
        assert got is not None
        nodes, margin = got
        check_chain(core, nodes, tgt)
        assert len(nodes) == k
        assert float(cost[list(nodes)].sum()) == pytest.approx(ref[0])
        assert margin >= floor
        assert margin == pytest.approx(core.chain_margin(nodes, tgt))
    widest = layered(core.graph.n, first, val, d_t, k, tm, edges)
    assert widest is not None
    # at the widest chain's own margin as the floor, the near search still finds a chain
    assert layered_near(core.graph.n, first, val, d_t, k, tm, edges, cost, widest[1]) is not None


def _spread(core: RoadmapCore, chain: tuple[int, ...], old: tuple[int, ...]) -> float:
    """Summed squared distance (m²) of a chain's relays to the nearest relay of the old chain."""
    q = core.points[list(old)]
    return float(sum(np.min(((q - core.points[v]) ** 2).sum(axis=1)) for v in chain))


@pytest.mark.parametrize("seed", range(8))
def test_a_target_that_moved_gets_a_chain_near_its_previous_one(seed: int) -> None:
    """The target's hop set moves by a row: the re-planned chain keeps the floor and lies no farther
    from the previous relays than the widest re-plan does (what the UAVs in place fly)."""
    graph, pts = grid_graph(7, 6, seed)
    cores = [RoadmapCore(graph, pts, 100.0, near=near) for near in (True, False)]
    before = column_target(pts, 6, 0, 1, seed)
    after = column_target(pts, 6, 4, 5, seed)
    first = cores[1].plan([before], budget=20, redundancy=False)
    assert first.chains[0], "the random graph leaves the target unreached"
    near, wide = (c.plan([after], budget=20, previous=first, redundancy=False) for c in cores)
    (old,) = first.chains[0]
    (a,), (b,) = near.chains[0], wide.chains[0]
    check_chain(cores[0], a, after)
    assert len(a) == len(b)
    assert near.margins_db[0][0] >= min(wide.margins_db[0][0], NEAR_FLOOR_DB) - 1e-9
    assert _spread(cores[0], a, old) <= _spread(cores[0], b, old) + 1e-6
