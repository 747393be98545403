"""Capacity rules of ground_station.capacity: the "margin" rule's (29) per hop and the reserve r."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.capacity import capacities
from ground_station.model import LossTable, loss_table
from uavrelay.tools.bench.topology import random_loss_table


def _with_target_loss(t: LossTable, i: int, l: int, db: float) -> LossTable:
    """A copy of t where the loss UAV i – target l is db."""
    tgt = t.target_db.copy()
    tgt[i, l] = db
    return dataclasses.replace(t, target_db=tgt)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 5),
    n_t=st.integers(1, 3),
    b=st.floats(1.0, 80.0),
    r=st.floats(0.0, 5.0),
)
def test_margin_rule_is_each_hops_limit_plus_offset(seed: int, m: int, n_t: int, b: float, r: float) -> None:
    """h = max(0, limit − r + B − ĉ) on every hop, over-limit hops zeroed where a chain within exists."""
    t = random_loss_table(np.random.default_rng(seed), m, n_t)
    c = capacities(t, "margin", offset_db=b, reserve_db=r)
    base, uav, target = t.effective()
    k = m + 2
    for l in range(n_t):
        h = np.zeros((k, k))
        h[0, 1 : m + 1] = t.base_limit_db - r + b - base
        h[1 : m + 1, 1 : m + 1] = t.uav_limit_db - r + b - uav
        np.fill_diagonal(h[1 : m + 1, 1 : m + 1], 0.0)
        h[1 : m + 1, k - 1] = t.target_limit_db[:, l] - r + b - target[:, l]
        h = np.maximum(h, 0.0)
        within = np.zeros((k, k), dtype=bool)
        within[0, 1 : m + 1] = t.base_db <= t.base_limit_db - r
        within[1 : m + 1, 1 : m + 1] = (t.uav_db <= t.uav_limit_db - r) & ~np.eye(m, dtype=bool)
        within[1 : m + 1, k - 1] = t.target_db[:, l] <= t.target_limit_db[:, l] - r
        np.testing.assert_array_equal(c.within[l], within & (h > 0))
        if c.chain_within_limits[l]:
            h = np.where(within, h, 0.0)
        np.testing.assert_allclose(c.cap[l], h, atol=1e-9)
        assert (c.cap[l][c.within[l]] >= b - 1e-9).all()  # a hop within its limit carries at least B


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(2, 5), blocked_db=st.floats(150.0, 250.0))
def test_a_blocked_link_changes_no_other_hop_under_the_margin_rule(
    seed: int, m: int, blocked_db: float
) -> None:
    """One terrain-blocked link (≥ 150 dB) lifts the paper's c̄ for every hop; the margin rule's stay put."""
    t = random_loss_table(np.random.default_rng(seed), m, 2)
    blocked = _with_target_loss(t, 0, 1, blocked_db)
    other = np.ones_like(capacities(t, "margin").cap, dtype=bool)
    other[1, 1, m + 1] = False  # the blocked hop itself
    a, b = capacities(t, "margin"), capacities(blocked, "margin")
    # the blocked hop can only take away target 1's chain within limits: compare where both agree on that
    same_chain = a.chain_within_limits == b.chain_within_limits
    np.testing.assert_allclose(a.cap[same_chain][other[same_chain]], b.cap[same_chain][other[same_chain]])
    assert b.cap[1, 1, m + 1] == 0.0  # more than B beyond its limit: no capacity
    pa, pb = capacities(t, "paper"), capacities(blocked, "paper")
    assert pb.c_bar_db >= blocked_db and pb.c_bar_db > pa.c_bar_db
    grown = pb.cap[0, 0, 1 : m + 1] - pa.cap[0, 0, 1 : m + 1]
    assert (grown > 0).all()  # under (30) every base hop gains the same meaningless capacity


def test_reserve_takes_a_marginal_hop_out_of_the_set_within_limits() -> None:
    """A one-relay chain 1 dB inside every limit is within them at r = 0 and not at r = 2 dB."""
    t = loss_table(
        [109.0],
        [[0.0]],
        [[107.0]],
        base_limit_db=110.0,
        uav_limit_db=105.0,
        uav_min_db=85.0,
        target_limit_db=[108.0],
    )
    assert capacities(t, "margin", reserve_db=0.0).chain_within_limits[0]
    loose = capacities(t, "margin", reserve_db=2.0)
    assert not loose.chain_within_limits[0]
    np.testing.assert_allclose(loose.cap[0, 0, 1], 110.0 - 2.0 + 40.0 - 109.0)  # best effort keeps (29)
    np.testing.assert_allclose(loose.cap[0, 1, 2], 108.0 - 2.0 + 40.0 - 107.0)
