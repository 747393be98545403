"""Spare UAVs' points (ground_station.roadmap_spares): spread over the relays (k-centre), apart from each."""

from __future__ import annotations

import itertools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.roadmap_spares import extension_point, repair_waits, spare_points

GRID = np.array([[x, y, 500.0] for x in range(0, 3001, 300) for y in (0.0, 300.0)])
CHAIN = np.array([i for i, p in enumerate(GRID) if p[1] == 0.0 and p[0] in (0.0, 1500.0, 3000.0)])


def _farthest(pts: np.ndarray, relays: np.ndarray, spares: np.ndarray) -> float:
    """The farthest relay's distance to its nearest spare (m)."""
    d = np.linalg.norm(pts[relays][:, None, :] - pts[spares][None, :, :], axis=2)
    return float(d.min(axis=1).max())


def test_one_spare_waits_at_the_middle_of_the_chain() -> None:
    got = spare_points(GRID, CHAIN, 1, 150.0)
    assert len(got) == 1 and got[0] not in CHAIN
    assert np.linalg.norm(GRID[got[0]] - GRID[CHAIN[1]]) <= 300.0 + 1e-9


def test_three_spares_split_a_long_chain_so_that_each_relay_has_one_near() -> None:
    """Nearest the middle, three spares would leave both ends 1.2 km or more from every spare."""
    got = spare_points(GRID, CHAIN, 3, 150.0)
    assert len(got) == 3 and not set(got.tolist()) & set(CHAIN.tolist())
    assert _farthest(GRID, CHAIN, got) <= 300.0 + 1e-9


def test_only_the_covered_relays_pull_the_spares() -> None:
    """A second chain's relay (not covered) is kept apart from but does not draw the spare."""
    got = spare_points(GRID, CHAIN, 1, 150.0, cover=CHAIN[:1])
    assert np.linalg.norm(GRID[got[0]] - GRID[CHAIN[0]]) <= 300.0 + 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=2**31 - 1), st.integers(min_value=1, max_value=6))
def test_one_spare_is_the_minimax_point_and_more_never_leave_a_relay_farther(seed: int, k: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 4000.0, size=(150, 3))
    planned = rng.choice(len(pts), size=k, replace=False).astype(np.int64)
    sep = 100.0
    free = [i for i in range(len(pts)) if np.min(np.linalg.norm(pts[planned] - pts[i], axis=1)) >= sep]
    brute = min(_farthest(pts, planned, np.array([i])) for i in free)
    one = spare_points(pts, planned, 1, sep)
    assert _farthest(pts, planned, one) == brute
    reach = [_farthest(pts, planned, spare_points(pts, planned, n, sep)) for n in range(1, 5)]
    assert all(b <= a + 1e-9 for a, b in itertools.pairwise(reach))


@settings(max_examples=60, deadline=None)
@given(
    st.integers(min_value=0, max_value=2**31 - 1),
    st.integers(min_value=1, max_value=6),
    st.integers(min_value=0, max_value=8),
    st.floats(min_value=50.0, max_value=700.0),
)
def test_spares_keep_the_separation_from_relays_and_each_other(seed: int, k: int, n: int, sep: float) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 4000.0, size=(120, 3))
    planned = rng.choice(len(pts), size=k, replace=False).astype(np.int64)
    got = spare_points(pts, planned, n, sep)
    assert len(got) <= n and len(set(got.tolist())) == len(got)
    chosen = np.concatenate([pts[planned], pts[got]])
    for i in range(k, len(chosen)):
        others = np.delete(chosen, i, axis=0)
        assert np.min(np.linalg.norm(others - chosen[i], axis=1)) >= sep


def test_a_spare_waits_where_the_chain_s_end_and_the_target_s_next_position_both_reach() -> None:
    pts = np.array([[0.0, 0, 0], [1000.0, 0, 0], [2000.0, 0, 0], [2000.0, 100.0, 0], [5000.0, 0, 0]])
    from_end = np.array([2, 3, 4], dtype=np.int64)  # hops from the chain's end (candidate 1)
    far_idx = np.array([0, 2, 3], dtype=np.int64)  # hops to the target where it will be
    far_margin = np.array([9.0, 1.0, 4.0])
    taken = pts[[0, 1]]
    assert extension_point(pts, from_end, far_idx, far_margin, taken, 150.0) == 3  # the widest of 2, 3
    assert extension_point(pts, from_end, far_idx, far_margin, np.vstack([taken, pts[3]]), 150.0) is None
    assert extension_point(pts, np.array([4], dtype=np.int64), far_idx, far_margin, taken, 150.0) is None


def test_with_every_target_planned_the_spare_waits_by_the_chain_no_second_chain_is_near() -> None:
    """T1's chain at the west end has a second chain 600 m off, T2's at the east end none: the spare
    waits by T2's relays. With a third target not planned (no second chain counts) it waits in the
    middle, over a kilometre from T2's relays."""
    pts = np.array([[x, y, 500.0] for x in range(0, 3001, 300) for y in (0.0, 300.0, 600.0)])
    at = {(round(p[0]), round(p[1])): i for i, p in enumerate(pts)}
    t1, t1_second = (at[0, 0], at[300, 0]), (at[0, 600], at[300, 600])
    t2 = (at[2700, 0], at[3000, 0])
    chains = ((t1, t1_second), (t2,))
    nodes = [*t1, *t1_second, *t2]
    got = repair_waits(pts, chains, nodes, [], 1, 150.0)
    assert len(got) == 1 and got[0] not in nodes
    assert max(np.linalg.norm(pts[got[0]] - pts[c]) for c in t2) <= 600.0 + 1e-9
    spread = repair_waits(pts, (*chains, ()), nodes, [], 1, 150.0)  # a third target not planned
    assert min(np.linalg.norm(pts[spread[0]] - pts[c]) for c in t2) > 1000.0
