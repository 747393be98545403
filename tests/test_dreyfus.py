"""Dreyfus–Wagner's tree for every target set: brute force, the MILP, a base joining branches."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from test_roadmap import brute_tree, random_graph

from ground_station.roadmap import HopGraph, fewest_relays, hop_distances
from uavrelay.tools.bound.dreyfus import MAX_GROUPS, subset_trees
from uavrelay.tools.bound.steiner import TargetHops, exact_sets, fleet_short, steiner_milp, tree_bound


def _random(
    seed: int, n: int, p: float, n_t: int
) -> tuple[HopGraph, list[TargetHops], np.ndarray, list[int | None], list[np.ndarray]]:
    """``test_roadmap.random_graph`` with its base distances, k_l and the targets' distances."""
    g, targets = random_graph(seed, n, p, n_t)
    d_base = hop_distances(g.adj, g.base_idx)
    ks = [fewest_relays(d_base, t.idx, t.direct) for t in targets]
    return g, targets, d_base, ks, [hop_distances(g.adj, t.idx) for t in targets]


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 9), st.floats(0.1, 0.6), st.integers(1, 4))
def test_every_set_of_targets_gets_the_brute_force_tree(seed: int, n: int, p: float, n_t: int) -> None:
    g, targets, d_base, ks, d_t = _random(seed, n, p, n_t)
    sets = exact_sets(g, d_base, targets, ks, d_t)
    assert sets is not None
    reach = [i for i, k in enumerate(ks) if k is not None]
    every = {frozenset(s) for r in range(len(reach) + 1) for s in itertools.combinations(reach, r)}
    assert set(sets) == every
    for sub, relays in sets.items():
        assert relays == (brute_tree(g, [targets[i] for i in sub]) if sub else 0), sorted(sub)
        if len(sub) == 1:
            assert relays == ks[next(iter(sub))]  # one target: its fewest relays


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(5, 10), st.floats(0.2, 0.5), st.integers(2, 3))
def test_the_whole_set_equals_the_flow_milp(seed: int, n: int, p: float, n_t: int) -> None:
    """Two exact methods agree: the MILP on its corridors and the dynamic programme."""
    g, targets, d_base, ks, d_t = _random(seed, n, p, n_t)
    if any(k is None for k in ks):
        return
    kk = [int(k) for k in ks if k is not None]
    out = steiner_milp(g, d_base, targets, d_t, sum(kk), max(kk))
    tb = tree_bound(g, d_base, targets, ks, d_t)
    assert out is not None and out[3]
    assert tb.method == "exact (Dreyfus–Wagner)" and tb.lower == tb.upper == out[0]


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 8), st.floats(0.2, 0.6), st.integers(1, 3), st.integers(0, 6))
def test_exact_fleet_short_is_the_brute_force_drop(seed: int, n: int, p: float, n_t: int, fleet: int) -> None:
    """With every set's tree, the targets a fleet must leave out are exactly the brute force's; the
    3-terminal figure (no sets) never claims more drops than that."""
    g, targets, d_base, ks, d_t = _random(seed, n, p, n_t)
    reach = [i for i, k in enumerate(ks) if k is not None]
    fits = [
        len(sub)
        for size in range(len(reach) + 1)
        for sub in itertools.combinations(reach, size)
        if size == 0 or (brute_tree(g, [targets[i] for i in sub]) or 0) <= fleet
    ]
    sets = exact_sets(g, d_base, targets, ks, d_t)
    exact = fleet_short(d_base, d_t, ks, fleet, sets)
    assert exact == len(reach) - max(fits)
    assert 0 <= fleet_short(d_base, d_t, ks, fleet) <= exact


def test_the_base_joins_two_branches_at_no_relay() -> None:
    """a–b–base–c–d, targets past a and past d: 4 relays for both through the base, 2 for either."""
    adj = sp.csr_matrix((np.ones(4), ([0, 1, 2, 3], [1, 0, 3, 2])), shape=(4, 4))
    g = HopGraph(4, 3.0, adj, np.array([1, 2], dtype=np.int64), np.array([1.0, 1.0]))
    targets = [TargetHops(np.array([v], dtype=np.int64), False) for v in (0, 3)]
    d_base = hop_distances(g.adj, g.base_idx)
    d_t = [hop_distances(g.adj, t.idx) for t in targets]
    assert subset_trees(g.adj, g.base_idx, d_base, d_t, 4) == {0b01: 2, 0b10: 2, 0b11: 4}
    assert subset_trees(g.adj, g.base_idx, d_base, d_t, 3)[0b11] is None  # beyond the cap
    ks = [fewest_relays(d_base, t.idx, t.direct) for t in targets]
    sets = exact_sets(g, d_base, targets, ks, d_t)
    assert [fleet_short(d_base, d_t, ks, m, sets) for m in (1, 2, 3, 4)] == [2, 1, 1, 0]


def test_a_shared_trunk_is_counted_once() -> None:
    """base–0–1, then 1–2 and 1–3, targets past 2 and past 3: 4 relays together, not 3 + 3."""
    e = [(0, 1), (1, 2), (1, 3)]
    rows = [a for a, b in e] + [b for a, b in e]
    cols = [b for a, b in e] + [a for a, b in e]
    adj = sp.csr_matrix((np.ones(6), (rows, cols)), shape=(4, 4))
    g = HopGraph(4, 3.0, adj, np.array([0], dtype=np.int64), np.array([1.0]))
    targets = [TargetHops(np.array([v], dtype=np.int64), False) for v in (2, 3)]
    d_base = hop_distances(g.adj, g.base_idx)
    d_t = [hop_distances(g.adj, t.idx) for t in targets]
    assert subset_trees(g.adj, g.base_idx, d_base, d_t, 6) == {0b01: 3, 0b10: 3, 0b11: 4}


def test_too_many_targets_is_a_clear_error_and_exact_sets_steps_aside() -> None:
    """A star: base–0, 0–v for v = 1…M, target v past v (2 relays each): M = MAX_GROUPS is one too many."""
    m = MAX_GROUPS
    rows, cols = [0] * m + list(range(1, m + 1)), list(range(1, m + 1)) + [0] * m
    adj = sp.csr_matrix((np.ones(2 * m), (rows, cols)), shape=(m + 1, m + 1))
    g = HopGraph(m + 1, 3.0, adj, np.array([0], dtype=np.int64), np.array([1.0]))
    targets = [TargetHops(np.array([v], dtype=np.int64), False) for v in range(1, m + 1)]
    d_base = hop_distances(g.adj, g.base_idx)
    ks = [fewest_relays(d_base, t.idx, t.direct) for t in targets]
    d_t = [hop_distances(g.adj, t.idx) for t in targets]
    assert ks == [2] * m
    with pytest.raises(ValueError, match="at most"):
        subset_trees(g.adj, g.base_idx, d_base, d_t, 2 * m)
    assert exact_sets(g, d_base, targets, ks, d_t) is None
    tb = tree_bound(g, d_base, targets, ks, d_t)
    assert tb.method != "exact (Dreyfus–Wagner)" and tb.lower == tb.upper == m + 1  # the hub and the leaves
    assert subset_trees(g.adj, g.base_idx, d_base, d_t[:-1], 2 * m)[(1 << (m - 1)) - 1] == m  # one fewer
