"""The roadmap planner's core (ground_station.roadmap_plan) on random hop graphs, against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from ground_station.roadmap import HopGraph, widest_chain, within_bound
from ground_station.roadmap_pairs import PAIRS, TRIES, pair_chains
from ground_station.roadmap_plan import RoadmapCore, RoadmapPlan, TargetHopSet
from ground_station.roadmap_types import _State


def grid_graph(nx: int, ny: int, seed: int, keep: float = 0.9) -> tuple[HopGraph, np.ndarray]:
    """Candidates on an nx × ny grid (step 300 m) with hops between neighbours (8-neighbourhood).

    Random margins 0–5 dB; each hop kept with probability `keep`; the base hops to column 0.
    """
    rng = np.random.default_rng(seed)
    pts = np.array([[300.0 * i, 300.0 * j, 500.0] for i in range(nx) for j in range(ny)])
    n = len(pts)
    rows, cols, vals = [], [], []
    for a, b in itertools.combinations(range(n), 2):
        if np.max(np.abs(pts[a, :2] - pts[b, :2])) <= 300.0 + 1e-6 and rng.random() < keep:
            m = rng.uniform(0.0, 5.0)
            rows += [a, b]
            cols += [b, a]
            vals += [m + 1.0, m + 1.0]
    adj = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    base = np.array([j for j in range(ny)], dtype=np.int64)  # column i = 0
    return HopGraph(n, 3.0, adj, base, rng.uniform(0.0, 5.0, base.size)), pts


def column_target(pts: np.ndarray, i: int, j0: int, j1: int, seed: int) -> TargetHopSet:
    """A target reached from the grid column i, rows j0..j1."""
    rng = np.random.default_rng(seed)
    idx = np.flatnonzero(
        (np.isclose(pts[:, 0], 300.0 * i)) & (pts[:, 1] >= 300.0 * j0) & (pts[:, 1] <= 300.0 * j1)
    )
    return TargetHopSet(idx.astype(np.int64), rng.uniform(0.0, 5.0, idx.size))


def check_chain(core: RoadmapCore, chain: tuple[int, ...], tgt: TargetHopSet) -> None:
    """Every hop of the chain holds on the graph: base → first, relay → relay, last → target."""
    assert chain[0] in set(core.graph.base_idx.tolist())
    for a, b in itertools.pairwise(chain):
        assert core.graph.adj[a, b] > 0, f"hop {a}–{b} is not in the hop graph"
    assert chain[-1] in set(tgt.idx.tolist())
    assert len(set(chain)) == len(chain)


@pytest.mark.parametrize("seed", range(6))
def test_a_lone_target_gets_its_fewest_relays_and_the_widest_chain(seed: int) -> None:
    graph, pts = grid_graph(7, 5, seed)
    core = RoadmapCore(graph, pts, 100.0)
    tgt = column_target(pts, 6, 1, 3, seed)
    plan = core.plan([tgt], budget=20, redundancy=False)
    k = plan.fewest[0]
    assert k is not None and k >= 6  # the grid is 7 columns wide: at least one relay per column
    (chain,) = plan.chains[0]
    check_chain(core, chain, tgt)
    assert len(chain) == k
    ref = widest_chain(graph, core.d_base, tgt.idx, tgt.margin_db, k)
    assert ref is not None
    assert plan.margins_db[0][0] == pytest.approx(ref.margin_db)
    assert core.chain_margin(chain, tgt) == pytest.approx(plan.margins_db[0][0])


def brute_fewest(core: RoadmapCore, tgt: TargetHopSet, k_max: int) -> int | None:
    """Fewest relays by breadth-first expansion of explicit paths (small graphs only)."""
    adj = core.graph.adj
    ends = set(tgt.idx.tolist())
    layer: set[tuple[int, ...]] = {(int(v),) for v in core.graph.base_idx}
    for k in range(1, k_max + 1):
        if any(p[-1] in ends for p in layer):
            return k
        layer = {(*p, int(w)) for p in layer for w in adj[p[-1]].indices if int(w) not in p}
    return None


@pytest.mark.parametrize("seed", range(4))
def test_fewest_relays_match_brute_force(seed: int) -> None:
    graph, pts = grid_graph(5, 3, seed, keep=0.6)
    core = RoadmapCore(graph, pts, 100.0)
    tgt = column_target(pts, 4, 0, 2, seed)
    assert core.plan([tgt], 10).fewest[0] == brute_fewest(core, tgt, 8)


@pytest.mark.parametrize("seed", range(6))
def test_every_chain_holds_on_the_graph_and_keeps_within_one_of_its_fewest(seed: int) -> None:
    graph, pts = grid_graph(9, 9, seed)
    core = RoadmapCore(graph, pts, 100.0)
    targets = [column_target(pts, i, j, j + 1, seed + i) for i, j in ((4, 0), (8, 6), (6, 3), (8, 0))]
    plan = core.plan(targets, budget=40)
    used: dict[int, tuple[int, ...]] = {}
    for l, cs in enumerate(plan.chains):
        assert cs, f"target {l} unserved with 40 UAVs"
        k = plan.fewest[l]
        assert k is not None
        for c in cs:
            check_chain(core, c, targets[l])
            assert len(c) <= k + 1
            for i, v in enumerate(c):  # a shared relay has one prefix: the chains form a tree
                assert used.setdefault(v, c[: i + 1]) == c[: i + 1]
    ends = [c[-1] for cs in plan.chains for c in cs]
    assert len(ends) == len(set(ends))  # ξ is single-valued


@pytest.mark.parametrize("seed", range(6))
def test_spare_uavs_give_a_second_disjoint_chain(seed: int) -> None:
    graph, pts = grid_graph(6, 6, seed)
    core = RoadmapCore(graph, pts, 100.0)
    tgt = column_target(pts, 5, 0, 5, seed)
    plan = core.plan([tgt], budget=30)
    assert len(plan.chains[0]) == 2
    first, second = plan.chains[0]
    check_chain(core, second, tgt)
    assert not set(first) & set(second)
    k = plan.fewest[0]
    assert k is not None and len(second) <= k + 1
    alone = core.plan([tgt], budget=30, redundancy=False)
    assert len(alone.chains[0]) == 1


def test_a_short_fleet_serves_the_targets_with_fewest_relays_first() -> None:
    graph, pts = grid_graph(9, 3, 0, keep=1.0)
    core = RoadmapCore(graph, pts, 100.0)
    near, far = column_target(pts, 2, 0, 0, 1), column_target(pts, 8, 2, 2, 2)
    plan = core.plan([far, near], budget=5, redundancy=False, share=False)
    assert plan.order == (1, 0)
    assert plan.chains[1] and not plan.chains[0]  # the far one needs 9 relays: not served, not half-served
    assert len(plan.relays) == len(plan.chains[1][0]) <= 5


def test_a_shared_tree_saves_uavs() -> None:
    graph, pts = grid_graph(9, 3, 0, keep=1.0)
    core = RoadmapCore(graph, pts, 100.0)
    a, b = column_target(pts, 8, 0, 0, 1), column_target(pts, 8, 2, 2, 2)
    shared = core.plan([a, b], budget=30, redundancy=False)
    apart = core.plan([a, b], budget=30, redundancy=False, share=False)
    assert len(shared.relays) < len(apart.relays)
    for l, t in enumerate((a, b)):
        k = shared.fewest[l]
        assert k is not None and len(shared.chains[l][0]) <= k + 1
        check_chain(core, shared.chains[l][0], t)


def test_a_valid_previous_chain_is_kept() -> None:
    graph, pts = grid_graph(7, 5, 3)
    core = RoadmapCore(graph, pts, 100.0)
    tgt = column_target(pts, 6, 0, 4, 3)
    first = core.plan([tgt], budget=20, redundancy=False)
    again = core.plan([tgt], budget=20, previous=first, redundancy=False)
    assert again.chains == first.chains
    # a previous chain that no longer reaches the target keeps its longest valid prefix
    moved = TargetHopSet(
        tgt.idx[tgt.idx != first.chains[0][0][-1]], tgt.margin_db[tgt.idx != first.chains[0][0][-1]]
    )
    if moved.idx.size:
        third = core.plan([moved], budget=20, previous=first, redundancy=False)
        check_chain(core, third.chains[0][0], moved)


@pytest.mark.parametrize("n_targets", [1, 2, 4, 6])
def test_the_planner_calls_grow_linearly_with_targets_and_not_with_the_fleet(n_targets: int) -> None:
    graph, pts = grid_graph(10, 10, 5)
    rng = np.random.default_rng(n_targets)
    targets = [
        column_target(pts, int(rng.integers(3, 10)), j, j + 1, j) for j in rng.integers(0, 8, n_targets)
    ]
    calls = []
    for budget in (4, 8, 16, 32):
        core = RoadmapCore(graph, pts, 100.0)
        base_bfs = core.counts.bfs
        core.plan(targets, budget)
        calls.append((core.counts.bfs - base_bfs, core.counts.bottleneck))
    for bfs, bottleneck in calls:
        # per target: one search for its chain in each of at most 3 priority orders and one for its second
        # chain; a few bottleneck searches each. Rule 1b (a target left unserved) adds, per partner tried,
        # the other chains again and its own searches: 3 + 3 per branch point tried
        pair = PAIRS * (2 * n_targets + 3 + 3 * TRIES)
        assert bfs <= 4 * n_targets + pair
        assert bottleneck <= 4 * 3 * n_targets + PAIRS * (3 * n_targets + 2 * TRIES)


def test_an_empty_target_hop_set_is_unserved() -> None:
    graph, pts = grid_graph(4, 4, 0)
    core = RoadmapCore(graph, pts, 100.0)
    plan = core.plan([TargetHopSet(np.zeros(0, dtype=np.int64), np.zeros(0))], budget=8)
    assert plan.fewest == (None,) and plan.chains == ((),)
    assert isinstance(plan, RoadmapPlan) and plan.relays == []


def line_graph(hops: list[tuple[int, int, float]], n: int, base: list[int]) -> tuple[HopGraph, np.ndarray]:
    """A hand-made hop graph: hops (a, b, margin dB), base hops to `base` (margin 5 dB), points 1 km apart."""
    rows = [a for a, b, _ in hops] + [b for a, b, _ in hops]
    cols = [b for a, b, _ in hops] + [a for a, b, _ in hops]
    vals = [m + 1.0 for *_, m in hops] * 2
    adj = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    pts = np.array([[1000.0 * i, 0.0, 500.0] for i in range(n)])
    return HopGraph(n, 3.0, adj, np.array(base, dtype=np.int64), np.full(len(base), 5.0)), pts


def _hops(idx: list[int], margin_db: list[float]) -> TargetHopSet:
    return TargetHopSet(np.array(idx, dtype=np.int64), np.array(margin_db))


def test_a_short_fleet_tries_the_costliest_target_first_when_that_serves_more() -> None:
    # A is reached widest by base → 1 → 5 (2 relays), narrowly by base → 0 → 2; B only by 0 → 2 → 3 → 4.
    # Fewest-first places A on 1 → 5 and leaves B 4 relays short; B first lets A branch off at 2.
    graph, pts = line_graph([(0, 2, 1.0), (2, 3, 1.0), (3, 4, 1.0), (1, 5, 5.0)], 6, [0, 1])
    core = RoadmapCore(graph, pts, 100.0)
    a, b = _hops([5, 2], [5.0, 1.0]), _hops([4], [2.0])
    plan = core.plan([a, b], budget=4, redundancy=False)
    assert plan.chains[0] and plan.chains[1]
    assert plan.chains[1][0] == (0, 2, 3, 4) and plan.chains[0][0] == (0, 2)
    assert len(plan.relays) == 4


def test_two_targets_share_a_tree_where_their_own_fewest_chains_do_not_fit() -> None:
    # A's widest 2-relay chain is base → 1 → 2, B's base → 0 → 3; both narrowly by base → 4 → 5 / 4 → 6.
    # 3 UAVs: either priority order places one target's widest chain and leaves the other one short;
    # rule 1b plans them as one tree branching at 4 (3 relays, each chain its fewest).
    graph, pts = line_graph([(1, 2, 5.0), (0, 3, 5.0), (4, 5, 1.0), (4, 6, 1.0)], 7, [0, 1, 4])
    core = RoadmapCore(graph, pts, 100.0)
    a, b = _hops([2, 5], [5.0, 1.0]), _hops([3, 6], [5.0, 1.0])
    plan = core.plan([a, b], budget=3, redundancy=False)
    assert plan.chains == (((4, 5),), ((4, 6),))
    assert sorted(plan.relays) == [4, 5, 6]
    wide = core.plan([a, b], budget=4, redundancy=False)  # room for both widest chains: no tree
    assert wide.chains == (((1, 2),), ((0, 3),))


def test_pair_chains_keep_within_one_relay_of_each_fewest_and_the_uavs_left() -> None:
    # the only shared branch point, 4, reaches A in 3 relays (4 → 7 → 5) and B in 2 (4 → 6)
    graph, pts = line_graph([(4, 7, 1.0), (7, 5, 1.0), (4, 6, 1.0), (0, 3, 5.0)], 8, [0, 1, 4])
    core = RoadmapCore(graph, pts, 100.0)
    a, b = _hops([1, 5], [5.0, 1.0]), _hops([3, 6], [5.0, 1.0])
    st = _State(np.zeros(8, dtype=bool), 4)
    assert pair_chains(core, st, a, 1, b, 2) is None  # A's k = 1 (via 1): 3 relays > k + 1
    assert st.left == 4 and not st.used and not st.blocked.any()  # a failed pair leaves st as it was
    assert pair_chains(core, _State(np.zeros(8, dtype=bool), 3), a, 2, b, 2) is None  # 4 relays > 3 UAVs
    got = pair_chains(core, st, a, 2, b, 2)
    assert got is not None and got[0][0] == (4, 7, 5) and got[1][0] == (4, 6)
    assert st.left == 0 and set(st.used) == {4, 5, 6, 7} and st.ends == {5, 6}


def test_a_target_being_served_is_not_dropped_for_an_equal_count() -> None:
    # X needs 3 relays, Y 2, on disjoint branches; 3 UAVs serve one of them. The previous plan served X.
    graph, pts = line_graph([(0, 1, 2.0), (1, 2, 2.0), (3, 4, 2.0)], 5, [0, 3])
    core = RoadmapCore(graph, pts, 100.0)
    x, y = _hops([2], [2.0]), _hops([4], [2.0])
    fresh = core.plan([x, y], budget=3, redundancy=False)
    assert fresh.chains[1] and not fresh.chains[0]  # fewest first: Y
    previous = RoadmapPlan((((0, 1, 2),), ()), ((2.0,), ()), (3, 2), (0, 1))
    kept = core.plan([x, y], budget=3, previous=previous, redundancy=False)
    assert kept.chains[0] == ((0, 1, 2),) and not kept.chains[1]


def test_an_equal_count_keeps_the_previous_targets_then_the_fewest_relays() -> None:
    # A needs 1 relay, B 3, C 4, on disjoint branches; 5 UAVs serve A with B or A with C. The previous
    # plan served all three (a larger fleet) and placed C first. Both plans keep two of its targets;
    # A with B leaves a UAV more for a second chain or a repair, whatever the previous order.
    graph, pts = line_graph([(3, 4, 2.0), (4, 5, 2.0), (6, 7, 2.0), (7, 8, 2.0), (8, 9, 2.0)], 10, [0, 3, 6])
    core = RoadmapCore(graph, pts, 100.0)
    a, b, c = _hops([0], [3.0]), _hops([5], [2.0]), _hops([9], [2.0])
    previous = RoadmapPlan(
        (((0,),), ((3, 4, 5),), ((6, 7, 8, 9),)), ((3.0,), (2.0,), (2.0,)), (1, 3, 4), (2, 1, 0)
    )
    plan = core.plan([a, b, c], budget=5, previous=previous, redundancy=False)
    assert plan.chains == (((0,),), ((3, 4, 5),), ())
    # a target not planned before does not displace one that was, even where it is cheaper
    only_c = RoadmapPlan(((), (), ((6, 7, 8, 9),)), ((), (), (2.0,)), (1, 3, 4), (2, 1, 0))
    held = core.plan([a, b, c], budget=5, previous=only_c, redundancy=False)
    assert held.chains == (((0,),), (), ((6, 7, 8, 9),))


def test_second_chains_go_where_they_protect_most_primary_relays_per_uav() -> None:
    """Two UAVs left: target B's second chain (2 UAVs back up its 2 relays) is taken before target A's
    (2 UAVs for its 1 relay), though A's chain is the weaker; with four left both get one."""
    # A: primary a0; second a1 – a2.  B: primary b0 – b1; second b2 – b3.  Candidates 1 km apart.
    pts = np.array([[1000.0 * i, 0.0, 500.0] for i in range(7)])
    a0, a1, a2, b0, b1, b2, b3 = range(7)
    edges = [(a1, a2, 3.0), (b0, b1, 3.0), (b2, b3, 3.0)]
    rows = [u for u, v, _ in edges] + [v for u, v, _ in edges]
    cols = [v for u, v, _ in edges] + [u for u, v, _ in edges]
    vals = [m + 1.0 for *_, m in edges] * 2
    adj = sp.csr_matrix((vals, (rows, cols)), shape=(7, 7))
    base = np.array([a0, a1, b0, b2], dtype=np.int64)
    graph = HopGraph(7, 0.0, adj, base, np.array([0.2, 3.0, 3.0, 3.0]))
    core = RoadmapCore(graph, pts, 100.0)
    tgt_a = TargetHopSet(np.array([a0, a2], dtype=np.int64), np.array([0.2, 3.0]))
    tgt_b = TargetHopSet(np.array([b1, b3], dtype=np.int64), np.array([3.0, 3.0]))
    plan = core.plan([tgt_a, tgt_b], budget=5)
    assert plan.chains == (((a0,),), ((b0, b1), (b2, b3)))
    both = core.plan([tgt_a, tgt_b], budget=7)
    assert both.chains == (((a0,), (a1, a2)), ((b0, b1), (b2, b3)))


B = frozenset({1})  # target B's chain is in service


def test_a_chain_in_place_is_kept_unless_a_branch_saves_more_than_its_flight() -> None:
    """B's previous chain base → 1 → 2 → 3 still holds; A's relay 0 now offers B a branch 0 → 4 → 5
    (one UAV fewer, two relays to fly to). With flown_cost = 1 B keeps its chain (3 new < 2 + 1·2);
    with 0 (UAVs only) it is re-routed. A branch 0 → 5 (one relay flown) and a chain from the base
    6 → 7 are shorter than B's chain: they re-route it under either; so does a branch as long as a
    two-relay chain that saves one UAV for one relay flown (2 new, not < 1 + 1·1). A chain not in
    service (not carried: its UAVs may still be flying) goes by the fewest new relays."""
    hops = [(1, 2, 2.0), (2, 3, 2.0), (0, 4, 2.0), (4, 5, 2.0)]
    graph, pts = line_graph(hops, 6, [0, 1])
    a, b = _hops([0], [3.0]), _hops([3, 5], [2.0, 2.0])
    previous = RoadmapPlan((((0,),), ((1, 2, 3),)), ((3.0,), (2.0,)), (1, 3), (0, 1))
    kept = RoadmapCore(graph, pts, 100.0, flown_cost=1.0).plan([a, b], 10, previous, False, carried=B)
    assert kept.chains == (((0,),), ((1, 2, 3),))
    flying = RoadmapCore(graph, pts, 100.0, flown_cost=1.0).plan([a, b], 10, previous, redundancy=False)
    assert flying.chains == (((0,),), ((0, 4, 5),))
    moved = RoadmapCore(graph, pts, 100.0, flown_cost=0.0).plan([a, b], 10, previous, False, carried=B)
    assert moved.chains == (((0,),), ((0, 4, 5),))
    short, pts = line_graph([*hops, (0, 5, 2.0)], 6, [0, 1])
    again = RoadmapCore(short, pts, 100.0, flown_cost=1.0).plan([a, b], 10, previous, False, carried=B)
    assert again.chains == (((0,),), ((0, 5),))
    fresh, pts = line_graph([*hops, (6, 7, 2.0)], 8, [0, 1, 6])
    b2 = _hops([3, 5, 7], [2.0, 2.0, 2.0])
    shorter = RoadmapCore(fresh, pts, 100.0, flown_cost=1.0).plan([a, b2], 10, previous, False, carried=B)
    assert shorter.chains == (((0,),), ((6, 7),))
    pair, pts = line_graph([(1, 2, 2.0), (0, 5, 2.0)], 6, [0, 1])
    two = RoadmapPlan((((0,),), ((1, 2),)), ((3.0,), (2.0,)), (1, 2), (0, 1))
    even = RoadmapCore(pair, pts, 100.0, flown_cost=1.0).plan(
        [a, _hops([2, 5], [2.0, 2.0])], 10, two, False, carried=B
    )
    assert even.chains == (((0,),), ((0, 5),))


def _branching_case() -> tuple[RoadmapCore, TargetHopSet, TargetHopSet]:
    """X at 3 (base → 1 → 3); T both ways at 2 (base → 0 → 2) and at 4 (X's trunk → 4), and in the
    world's direction alone also at 0: T's fewest both ways is 2, the bound's k_l (one way) 1."""
    graph, pts = line_graph([(1, 3, 5.0), (3, 4, 5.0), (0, 2, 1.0)], 5, [0, 1])
    core = RoadmapCore(graph, pts, 100.0)
    x = _hops([3], [5.0])
    one_way = np.array([0, 2, 4], dtype=np.int64)
    t = TargetHopSet(np.array([2, 4], dtype=np.int64), np.array([1.0, 5.0]), one_way)
    return core, x, t


def test_a_primary_chain_keeps_within_one_relay_of_the_bounds_fewest() -> None:
    core, x, t = _branching_case()
    # without the world's-direction set, T branches off X's trunk: 3 relays, one new
    free = core.plan([x, TargetHopSet(t.idx, t.margin_db)], budget=5, redundancy=False)
    assert free.chains[1][0] == (1, 3, 4)
    # with it, k_l = 1 and T's chain takes 2 relays (k_l + 1), though both are new
    plan = core.plan([x, t], budget=5, redundancy=False)
    assert plan.chains[0][0] == (1, 3)
    assert plan.chains[1][0] == (0, 2)
    assert plan.fewest == (2, 2)  # the plan's fewest stay those of its (both-ways) hop sets


def test_a_target_is_served_past_the_bound_when_no_chain_within_it_fits() -> None:
    core, x, t = _branching_case()
    plan = core.plan([x, t], budget=3, redundancy=False)  # one UAV left after X: (0, 2) needs two
    assert plan.chains[1][0] == (1, 3, 4)
    assert len(plan.relays) == 3


@pytest.mark.parametrize("k", range(1, 8))
def test_the_relay_limit_is_the_bounds_plus_one_or_the_fewest_both_ways(k: int) -> None:
    assert within_bound(k, None) + 1 == k + 1  # no world's-direction set: k + 1 as before
    for k_l in range(0, k + 1):
        limit = within_bound(k, k_l) + 1  # most relays a primary chain may take
        assert limit >= k  # never fewer than any chain both ways needs
        assert limit == max(k, k_l + 1)  # and within one of k_l wherever that allows
