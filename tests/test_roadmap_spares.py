"""Spare UAVs' points (ground_station.roadmap_spares): near the relays' medoid, apart from every relay."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.roadmap_spares import extension_point, medoid, spare_points


def test_the_medoid_of_a_line_is_its_middle_point() -> None:
    line = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [250.0, 0.0, 0.0], [900.0, 0.0, 0.0], [50.0, 0, 0]])
    assert medoid(line) == 1


def test_spares_take_the_free_points_nearest_the_middle_of_the_chain() -> None:
    grid = np.array([[x, y, 500.0] for x in range(0, 3001, 300) for y in (0.0, 300.0)])
    chain = np.array([i for i, p in enumerate(grid) if p[1] == 0.0 and p[0] in (0.0, 1500.0, 3000.0)])
    got = spare_points(grid, chain, 2, 150.0)
    assert len(got) == 2 and not set(got.tolist()) & set(chain.tolist())
    assert all(np.linalg.norm(grid[g] - grid[chain[1]]) <= 300.0 + 1e-9 for g in got)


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
