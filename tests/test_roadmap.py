"""Roadmap and Steiner bound on small graphs: BFS against brute force, the tree between max k and Σ k."""

from __future__ import annotations

import itertools
from pathlib import Path

import networkx as nx
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.roadmap import (
    UNREACHED,
    HopGraph,
    LatticeSpec,
    RoadmapLosses,
    candidates,
    fewest_relays,
    hop_distances,
    hop_graph,
    roadmap_losses,
    widest_chain,
)
from ground_station.roadmap_cache import cached_losses
from uavrelay.tools.bound.steiner import (
    TargetHops,
    fleet_short,
    heuristic_tree,
    pair_lower_bound,
    steiner_milp,
    tree_bound,
)


def random_graph(seed: int, n: int, p: float, n_targets: int) -> tuple[HopGraph, list[TargetHops]]:
    """A random hop graph: n candidates, edge probability p, random base hops and target hop sets."""
    rng = np.random.default_rng(seed)
    upper = np.triu(rng.random((n, n)) < p, 1)
    i, j = np.nonzero(upper)
    m = rng.uniform(0.0, 5.0, i.size) + 1.0
    adj = sp.csr_matrix((np.r_[m, m], (np.r_[i, j], np.r_[j, i])), shape=(n, n))
    base = np.flatnonzero(rng.random(n) < 0.2).astype(np.int64)
    targets = [
        TargetHops(np.flatnonzero(rng.random(n) < 0.15).astype(np.int64), bool(rng.random() < 0.1))
        for _ in range(n_targets)
    ]
    return HopGraph(n, 3.0, adj, base, rng.uniform(0.0, 4.0, base.size)), targets


def nx_graph(g: HopGraph, targets: list[TargetHops]) -> nx.Graph:
    """The same graph in networkx with a 'base' node and target nodes ('t', l)."""
    G = nx.Graph()
    G.add_nodes_from([*range(g.n), "base", *(("t", li) for li in range(len(targets)))])
    coo = g.adj.tocoo()
    G.add_edges_from(zip(coo.row.tolist(), coo.col.tolist(), strict=True))
    G.add_edges_from(("base", int(v)) for v in g.base_idx)
    for li, t in enumerate(targets):
        G.add_edges_from((("t", li), int(v)) for v in t.idx)
        if t.direct:
            G.add_edge("base", ("t", li))
    return G


def brute_k(g: HopGraph, t: TargetHops, li: int, targets: list[TargetHops]) -> int | None:
    """Fewest relays by networkx shortest path, targets not relaying (only their own target node)."""
    G = nx_graph(g, [t])
    try:
        return nx.shortest_path_length(G, "base", ("t", 0)) - 1
    except nx.NetworkXNoPath:
        return None


def brute_tree(g: HopGraph, targets: list[TargetHops]) -> int | None:
    """Fewest candidates connecting base and every target (targets as leaves), by subset enumeration."""
    G = nx_graph(g, targets)
    for size in range(g.n + 1):
        for sub in itertools.combinations(range(g.n), size):
            reach = nx.node_connected_component(G.subgraph(["base", *sub]), "base")  # targets do not relay
            if all(any(v in reach for v in G[("t", li)]) for li in range(len(targets))):
                return size
    return None


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 14), st.floats(0.1, 0.5))
def test_bfs_fewest_relays_equals_brute_force(seed: int, n: int, p: float) -> None:
    g, targets = random_graph(seed, n, p, 2)
    d_base = hop_distances(g.adj, g.base_idx)
    for li, t in enumerate(targets):
        assert fewest_relays(d_base, t.idx, t.direct) == brute_k(g, t, li, targets)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 9), st.floats(0.2, 0.6), st.integers(1, 3))
def test_tree_between_max_and_sum_and_exact(seed: int, n: int, p: float, n_t: int) -> None:
    g, targets = random_graph(seed, n, p, n_t)
    d_base = hop_distances(g.adj, g.base_idx)
    ks = [fewest_relays(d_base, t.idx, t.direct) for t in targets]
    tb = tree_bound(g, d_base, targets, ks)
    best = brute_tree(g, targets)
    if any(k is None for k in ks):
        assert tb.lower is None and best is None
        return
    kk = [int(k) for k in ks if k is not None]
    assert tb.lower is not None and tb.upper is not None
    assert max(kk) <= tb.lower <= tb.upper <= sum(kk)
    assert tb.exact and tb.lower == best  # small graphs: the MILP (or meeting bounds) is exact
    # the MILP alone, forced on: never below max k, never above Σ k, equal to the brute force
    d_t = [hop_distances(g.adj, t.idx) for t in targets]
    out = steiner_milp(g, d_base, targets, d_t, sum(kk), max(kk))
    assert out is not None and out[3]
    assert max(kk) <= out[0] == best <= sum(kk)
    assert pair_lower_bound(d_base, d_t, kk) <= best
    relays = heuristic_tree(g, targets)
    assert relays is not None and len(relays) >= best


def test_fleet_short_two_targets_on_opposite_sides() -> None:
    """Base in the middle of a line a–b–base–c–d (targets past a and d): 4 relays for both, 2 for one."""
    adj = sp.csr_matrix((np.ones(4), ([0, 1, 2, 3], [1, 0, 3, 2])), shape=(4, 4))  # a–b (0–1), c–d (2–3)
    g = HopGraph(4, 3.0, adj, np.array([1, 2], dtype=np.int64), np.array([1.0, 1.0]))
    targets = [TargetHops(np.array([v], dtype=np.int64), False) for v in (0, 3)]
    d_base = hop_distances(g.adj, g.base_idx)
    ks = [fewest_relays(d_base, t.idx, t.direct) for t in targets]
    d_t = [hop_distances(g.adj, t.idx) for t in targets]
    assert ks == [2, 2]
    assert [fleet_short(d_base, d_t, ks, m) for m in (1, 2, 3, 4)] == [2, 1, 1, 0]


def test_widest_chain_is_a_k_relay_chain_with_its_weakest_margin() -> None:
    # base – 0 – 1 – target and base – 2 – 3 – target; the second has the wider weakest hop
    rows, cols, vals = [0, 2], [1, 3], [1.0 + 1.0, 1.0 + 4.0]
    adj = sp.csr_matrix((vals + vals, (rows + cols, cols + rows)), shape=(4, 4))
    g = HopGraph(4, 3.0, adj, np.array([0, 2]), np.array([5.0, 6.0]))
    d_base = hop_distances(g.adj, g.base_idx)
    chain = widest_chain(g, d_base, np.array([1, 3]), np.array([5.0, 5.0]), 2)
    assert chain is not None and chain.relays == (2, 3) and chain.margin_db == pytest.approx(4.0)
    assert fewest_relays(d_base, np.array([1, 3]), False) == 2
    assert hop_distances(g.adj, np.array([], dtype=np.int64)).tolist() == [UNREACHED] * 4


def test_hop_graph_applies_margin_and_lower_bound() -> None:
    pts = np.zeros((3, 3))
    losses = RoadmapLosses(
        pts,
        np.array([0, 0, 1]),
        np.array([1, 2, 2]),
        np.array([101.0, 103.0, 80.0]),
        np.array([0, 1]),
        np.array([106.0, 108.0]),
    )
    g = hop_graph(losses, base_max_db=110.0, uav_max_db=105.0, uav_min_db=85.0, margin_db=3.0)
    assert g.n_edges == 1 and g.adj[0, 1] == pytest.approx(105.0 - 3.0 - 101.0 + 1.0)
    assert g.base_idx.tolist() == [0]  # 108 > 110 − 3


def _flat(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.full(np.shape(x), 50.0)


def test_cache_returns_identical_losses_and_is_keyed(tmp_path: Path) -> None:
    spec = LatticeSpec(400.0, 0.0, 1200.0, 0.0, 800.0, 600.0, 100.0)
    pts = candidates(spec, _flat)
    calls = []

    def loss(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        calls.append(tx.shape[0])
        return 60.0 + np.linalg.norm(tx - rx, axis=1) / 20.0

    desc = {"radio": {"f_mhz": 2400.0}, "lattice": 400.0}
    first, hit1 = cached_losses(tmp_path, desc, lambda: roadmap_losses(pts, np.zeros(3), loss, 900.0, 1500.0))
    n_calls = len(calls)
    again, hit2 = cached_losses(tmp_path, desc, lambda: roadmap_losses(pts, np.zeros(3), loss, 900.0, 1500.0))
    assert (hit1, hit2) == (False, True) and len(calls) == n_calls
    for f in ("points", "pair_i", "pair_j", "pair_loss_db", "base_idx", "base_loss_db"):
        assert np.array_equal(getattr(first, f), getattr(again, f))
    other = {"radio": {"f_mhz": 2450.0}, "lattice": 400.0}
    _, hit3 = cached_losses(tmp_path, other, lambda: roadmap_losses(pts, np.zeros(3), loss, 900.0, 1500.0))
    assert not hit3 and len(calls) > n_calls
    for npz in tmp_path.glob("*.npz"):  # a damaged file is recomputed, not used
        npz.write_bytes(b"not a zip")
    _, hit4 = cached_losses(tmp_path, desc, lambda: roadmap_losses(pts, np.zeros(3), loss, 900.0, 1500.0))
    assert not hit4
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_candidates_keep_clearance_and_ceiling() -> None:
    spec = LatticeSpec(300.0, 0.0, 3000.0, 0.0, 3000.0, 600.0, 100.0)

    def hill(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return 550.0 * np.exp(-((x - 1500.0) ** 2 + (y - 1500.0) ** 2) / 500.0**2)

    pts = candidates(spec, hill)
    assert np.all(pts[:, 2] >= hill(pts[:, 0], pts[:, 1]) + 100.0) and np.all(pts[:, 2] <= 600.0)
    assert not np.any(np.hypot(pts[:, 0] - 1500.0, pts[:, 1] - 1500.0) < 100.0)  # the hill top is too high


def test_two_way_losses_keep_the_worse_direction_of_a_link_within_its_limit() -> None:
    spec = LatticeSpec(400.0, 0.0, 1600.0, 0.0, 800.0, 600.0, 100.0)
    pts = candidates(spec, _flat)
    base = np.array([10.0, 10.0, 150.0])

    def loss(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        """Distance-based, and 25 dB worse eastwards (tx west of rx): a direction artefact."""
        east = tx[:, 0] < rx[:, 0] - 1.0
        return 60.0 + np.linalg.norm(tx - rx, axis=1) / 20.0 + 25.0 * east

    one = roadmap_losses(pts, base, loss, 900.0, 1500.0)
    two = roadmap_losses(pts, base, loss, 900.0, 1500.0, two_way_below_db=(100.0, 100.0))
    assert np.array_equal(one.pair_i, two.pair_i) and np.array_equal(one.base_idx, two.base_idx)
    i, j = two.pair_i, two.pair_j
    fwd = loss(pts[i], pts[j])
    both = np.maximum(fwd, loss(pts[j], pts[i]))
    within = fwd <= 100.0
    assert within.any() and (~within).any()
    assert np.allclose(two.pair_loss_db[within], both[within])  # worse of both ways
    assert np.allclose(two.pair_loss_db[~within], fwd[~within])  # beyond the limit one way: as it was
    assert np.all(two.pair_loss_db >= one.pair_loss_db) and np.any(two.pair_loss_db > one.pair_loss_db)
    b = pts[two.base_idx]
    fwd_b = loss(np.repeat(base[None, :], len(b), axis=0), b)
    back_b = loss(b, np.repeat(base[None, :], len(b), axis=0))
    expect = np.where(fwd_b <= 100.0, np.maximum(fwd_b, back_b), fwd_b)
    assert np.allclose(two.base_loss_db, expect) and np.any(back_b > fwd_b)
