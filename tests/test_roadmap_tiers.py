"""Wide chains first (ground_station.roadmap_tiers) on random hop graphs, against the base planner."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from ground_station.roadmap import HopGraph
from ground_station.roadmap_plan import RoadmapCore, TargetHopSet
from ground_station.roadmap_tiers import TieredCore, narrowed
from tests.test_roadmap_plan import check_chain, column_target, grid_graph

EXTRA_DB = 1.5  # the wide graph's margin beyond the base graph's


def wider(graph: HopGraph, extra_db: float) -> HopGraph:
    """The hops of graph that hold extra_db more (what scenario_graph gives at the wider margin)."""
    adj = graph.adj.tocoo()
    keep = adj.data - 1.0 >= extra_db
    wide = sp.csr_matrix((adj.data[keep] - extra_db, (adj.row[keep], adj.col[keep])), shape=graph.adj.shape)
    b = graph.base_margin_db >= extra_db
    return HopGraph(
        graph.n, graph.margin_db + extra_db, wide, graph.base_idx[b], graph.base_margin_db[b] - extra_db
    )


def hop_margins(core: RoadmapCore, chain: tuple[int, ...], tgt: TargetHopSet) -> list[float]:
    """Every hop's margin (dB, relative to the base graph) along base → chain → target."""
    m = [float(core.base_margin[chain[0]])] + [core.hop_margin(a, b) for a, b in itertools.pairwise(chain)]
    return [*m, float(tgt.margin_db[np.flatnonzero(tgt.idx == chain[-1])[0]])]


@pytest.mark.parametrize("seed", range(10))
def test_a_lone_target_gets_a_wide_chain_within_one_relay_when_there_is_one(seed: int) -> None:
    graph, pts = grid_graph(6, 4, seed, keep=0.95)
    tgt = column_target(pts, 5, 0, 3, seed)
    base = RoadmapCore(graph, pts, 100.0).plan([tgt], budget=20, redundancy=False)
    tiered = TieredCore(graph, pts, 100.0, wider(graph, EXTRA_DB))
    plan = tiered.plan([tgt], budget=20, redundancy=False)
    k = base.fewest[0]
    assert k is not None and plan.fewest == base.fewest  # k_l stays the base margin's
    (chain,) = plan.chains[0]
    check_chain(tiered, chain, tgt)
    assert len(chain) <= k + 1
    wide_core = RoadmapCore(wider(graph, EXTRA_DB), pts, 100.0)
    wide_k = wide_core.plan([narrowed(tgt, EXTRA_DB)], budget=20, redundancy=False).fewest[0]
    margins = hop_margins(tiered, chain, tgt)
    assert plan.margins_db[0][0] == pytest.approx(min(margins))  # reported against the base margin
    if wide_k is not None and wide_k <= k + 1:
        assert min(margins) >= EXTRA_DB - 1e-9  # every hop holds at the wider margin
    else:
        assert plan.chains == base.chains  # no wide chain within one relay: the base planner's


@pytest.mark.parametrize("seed", range(8))
def test_wide_chains_never_serve_fewer_targets_than_the_base_margin(seed: int) -> None:
    graph, pts = grid_graph(7, 6, seed, keep=0.9)
    targets = [column_target(pts, 6, 0, 1, seed), column_target(pts, 6, 4, 5, seed + 50)]
    tiered = TieredCore(graph, pts, 100.0, wider(graph, EXTRA_DB))
    for budget in range(4, 16):
        base = RoadmapCore(graph, pts, 100.0).plan(targets, budget, redundancy=False)
        plan = tiered.plan(targets, budget, redundancy=False)
        assert sum(1 for cs in plan.chains if cs) >= sum(1 for cs in base.chains if cs), budget
        assert len(plan.relays) <= budget
        for l, cs in enumerate(plan.chains):
            for c in cs:
                check_chain(tiered, c, targets[l])


def test_a_wide_graph_must_be_wider() -> None:
    graph, pts = grid_graph(3, 3, 0)
    with pytest.raises(ValueError, match="not above"):
        TieredCore(graph, pts, 100.0, graph)


@pytest.mark.parametrize("n_targets", [1, 2, 4, 6])
def test_wide_chains_first_cost_at_most_four_times_the_base_calls(n_targets: int) -> None:
    graph, pts = grid_graph(10, 10, 5)
    rng = np.random.default_rng(n_targets)
    targets = [
        column_target(pts, int(rng.integers(3, 10)), j, j + 1, j) for j in rng.integers(0, 8, n_targets)
    ]
    for budget in (4, 8, 16, 32):
        core = TieredCore(graph, pts, 100.0, wider(graph, EXTRA_DB))
        before = core.counts.bfs
        core.plan(targets, budget)
        # each chain is sought on both graphs, and the whole plan may be made again at the base margin:
        # four times the base planner's bounds (tests/test_roadmap_plan.py), still linear in targets
        assert core.counts.bfs - before <= 4 * 4 * n_targets
        assert core.counts.bottleneck <= 4 * 4 * 3 * n_targets
