"""The look-ahead chain planner (ground_station.chains, .planner): box, layouts, search, allocation."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from ground_station.chains import SOFTMIN_DB, Box, ChainLimits, Layout, _starts, hop_margins, plan_layout
from ground_station.planner import (
    ChainPlanner,
    assign,
    flight_time_s,
    layouts,
    score,
    service_probability,
)
from splat.itm import free_space_loss_db

BOX = Box(0.0, 8000.0, -2000.0, 2000.0, 600.0, 100.0)
LIM = ChainLimits(110.0, 105.0, 85.0, 108.0)
BASE = np.array([0.0, 0.0, 150.0])


def free_space(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
    """Free-space loss at 2.4 GHz (dB): 105 dB at 1.77 km."""
    return free_space_loss_db(np.maximum(np.linalg.norm(rx - tx, axis=1), 1.0), 2400.0)


def hills(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A terrain height (m): smooth hills up to 300 m."""
    return 150.0 + 150.0 * np.sin(np.asarray(x) / 900.0) * np.cos(np.asarray(y) / 700.0)


def flat(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A flat terrain at 0 m."""
    return np.zeros(np.shape(x))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*(st.floats(-1e4, 1e4),) * 3), min_size=1, max_size=20))
def test_clip_puts_every_point_in_the_box_and_above_the_terrain(
    pts: list[tuple[float, float, float]],
) -> None:
    q = BOX.clip(np.array(pts), hills)
    assert (q[:, 0] >= BOX.x_min_m).all() and (q[:, 0] <= BOX.x_max_m).all()
    assert (q[:, 1] >= BOX.y_min_m).all() and (q[:, 1] <= BOX.y_max_m).all()
    floor = hills(q[:, 0], q[:, 1]) + BOX.clearance_m
    assert (q[:, 2] >= floor - 1e-9).all() and (q[:, 2] <= np.maximum(floor, BOX.z_max_m) + 1e-9).all()


@given(st.integers(0, 3), st.lists(st.integers(0, 3), min_size=1, max_size=3))
def test_layout_hops_are_the_union_of_its_chains(trunk: int, branches: list[int]) -> None:
    lay = Layout(trunk, tuple(branches))
    lims = [ChainLimits(110.0, 105.0, 85.0, 100.0 + l) for l in range(len(branches))]
    hops = lay.hops(lims)
    want = set()
    for l in range(len(branches)):
        ch = lay.chain(l)
        assert ch == list(range(trunk)) + [i for i in ch if i >= trunk]
        assert len(ch) == trunk + branches[l]
        if ch:
            want |= set(itertools.pairwise([-1, *ch, -2 - l]))
    assert {(a, b) for a, b, _, _ in hops} == want and len(hops) == len(want)
    for a, b, up, low in hops:  # each hop's limits follow its kind
        if a == -1:
            assert up == 110.0 and low is None
        elif b <= -2:
            assert up == 100.0 + (-2 - b) and low is None
        else:
            assert (up, low) == (105.0, 85.0)
    assert sorted({i for l in range(len(branches)) for i in lay.chain(l)}) == list(range(lay.n_slots))


@pytest.mark.parametrize(("k", "target_x"), [(1, 3500.0), (2, 5500.0), (3, 7000.0)])
def test_search_finds_the_line_optimum_in_free_space(k: int, target_x: float) -> None:
    """Over flat ground in free space the best chain lies on the line; a 1-D search gives its worst hop."""
    target = np.array([[target_x, 0.0, 10.0]])
    lay = Layout(0, (k,))
    plan = plan_layout(free_space, flat, BASE, target, lay, [LIM], BOX)
    # reference: hops of length d_i on the line; the worst margin is maximised when every hop is at its
    # limit minus the same m: 20 log10 d_i = limit_i − m − c, and Σ d_i = the distance (solve for m)
    dist = float(np.linalg.norm(target[0, :2] - BASE[:2]))
    lims = np.array([110.0] + [105.0] * (k - 1) + [108.0])
    c = float(free_space_loss_db(np.array([1.0]), 2400.0)[0])
    ms = np.linspace(-30, 30, 60001)
    total = (10 ** ((lims[None, :] - ms[:, None] - c) / 20.0)).sum(axis=1)
    best = float(ms[np.argmin(np.abs(total - dist))])  # heights only lengthen hops a little
    assert plan.margin_db <= best + 0.05
    assert plan.margin_db >= best - 0.3
    assert (plan.slots_enu_m[:, 2] <= BOX.z_max_m + 1e-9).all()


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2), st.integers(0, 2), st.integers(0, 2), st.integers(0, 10_000))
def test_plan_bounds_its_margins_and_improves_on_every_start(trunk: int, b1: int, b2: int, seed: int) -> None:
    """Margins are those of the slots; the worst hop is no worse than any start's, up to the soft-min gap."""
    lay = Layout(trunk, (b1, b2))
    if lay.n_slots == 0 or (trunk and b1 == 0 and b2 == 0):
        return
    rng = np.random.default_rng(seed)
    targets = np.column_stack([rng.uniform(2000, 7000, 2), rng.uniform(-1500, 1500, 2), [10.0, 10.0]])
    lims = [LIM, ChainLimits(110.0, 105.0, 85.0, 112.0)]
    plan = plan_layout(free_space, hills, BASE, targets, lay, lims, BOX)
    again = hop_margins(free_space, BASE, targets, plan.slots_enu_m[None], plan.hops)[0]
    np.testing.assert_allclose(plan.hop_margin_db, again)
    np.testing.assert_allclose(BOX.clip(plan.slots_enu_m, hills), plan.slots_enu_m)
    gap = SOFTMIN_DB * np.log(len(plan.hops))
    for s in _starts(BASE, targets, lay, BOX, hills):
        start = hop_margins(free_space, BASE, targets, s[None], plan.hops)[0]
        assert plan.margin_db >= start.min() - gap - 1e-9


def test_a_warm_search_never_ends_below_its_start() -> None:
    target = np.array([[5500.0, 800.0, 10.0]])
    lay = Layout(0, (2,))
    init = np.array([[1000.0, -500.0, 300.0], [4000.0, 900.0, 400.0]])
    start = hop_margins(free_space, BASE, target, BOX.clip(init, hills)[None], lay.hops([LIM]))[0]
    plan = plan_layout(free_space, hills, BASE, target, lay, [LIM], BOX, init)
    assert plan.margin_db >= start.min() - SOFTMIN_DB * np.log(3)


@given(st.lists(st.floats(-10, 10), min_size=1, max_size=6), st.floats(0.1, 5.0), st.integers(0, 5))
def test_service_probability_is_the_product_of_hop_probabilities(
    m: list[float], sigma: float, i: int
) -> None:
    p = service_probability(np.array(m), sigma)
    assert p == pytest.approx(float(np.prod(norm.cdf(np.array(m) / sigma))))
    better = np.array(m)
    better[i % len(m)] += 1.0
    assert service_probability(better, sigma) >= p  # more margin on a hop never lowers P
    assert service_probability(np.array(m), 0.0) == float(min(m) >= 0)
    assert service_probability(np.zeros(0), sigma) == 0.0


@given(st.integers(1, 5), st.integers(1, 3), st.integers(1, 4), st.integers(0, 3))
def test_layouts_respect_the_fleet_size_and_chain_length(
    m: int, n_t: int, k_max: int, trunk_max: int
) -> None:
    out = layouts(m, n_t, k_max, trunk_max)
    assert len(set(out)) == len(out)
    for lay in out:
        assert 0 < lay.n_slots <= m and lay.trunk <= trunk_max
        assert all(len(lay.chain(l)) <= k_max for l in range(n_t))
        if lay.trunk:
            assert sum(b == 0 for b in lay.branches) <= 1 and n_t >= 2
    independent = {Layout(0, a) for a in itertools.product(range(k_max + 1), repeat=n_t) if 0 < sum(a) <= m}
    assert independent <= set(out)


def test_score_is_lexicographic() -> None:
    assert score([0.95, 0.95], 0.9) > score([0.99, 0.5], 0.9)  # both at the goal beats one
    assert score([0.99, 0.6], 0.9) > score([0.95, 0.55], 0.9)  # then the weaker target
    assert score([0.99, 0.6], 0.9) > score([0.91, 0.6], 0.9)  # then the total


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 5), st.integers(0, 5), st.integers(0, 10_000))
def test_assignment_is_optimal_against_brute_force(n_slots: int, spare: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    ids = list(range(10, 10 + n_slots + spare))
    pos = {u: rng.uniform([0, -2000, 100], [8000, 2000, 600]) for u in ids}
    speeds = {u: (float(rng.uniform(15, 30)), float(rng.uniform(10, 20))) for u in ids}
    slots = rng.uniform([0, -2000, 100], [8000, 2000, 600], (n_slots, 3))
    owners = assign(ids, pos, speeds, slots)
    assert len(set(owners)) == n_slots and set(owners) <= set(ids)

    def cost(own: tuple[int, ...]) -> float:
        return sum(flight_time_s(pos[u], s, *speeds[u]) ** 2 for u, s in zip(own, slots, strict=True))

    best = min(cost(p) for p in itertools.permutations(ids, n_slots))
    assert cost(owners) == pytest.approx(best)


def test_flight_time_uses_the_per_axis_speed_bounds() -> None:
    # (3): |v_x|, |v_y| ≤ S̄/√2 each, so 1 km east at S̄ = 20 m/s takes 1000 / 14.14 s
    assert flight_time_s(np.zeros(3), np.array([1000.0, 0, 0]), 20.0, 10.0) == pytest.approx(
        1000 / 14.1421, 1e-4
    )
    assert flight_time_s(np.zeros(3), np.array([0, 0, 300.0]), 20.0, 10.0) == pytest.approx(30.0)


def _planner(**kw: object) -> ChainPlanner:
    lims = [ChainLimits(110.0, 105.0, 85.0, 112.0), LIM]
    return ChainPlanner(free_space, hills, BASE, lims, BOX, 1.5, **kw)  # type: ignore[arg-type]


TARGETS = [np.array([7500.0, 1500.0, 10.0]), np.array([6500.0, -1800.0, 10.0])]


def _fleet(m: int) -> tuple[list[int], dict[int, np.ndarray], dict[int, tuple[float, float]]]:
    ids = list(range(1, m + 1))
    pos = {u: np.array([300.0 + 100 * u, 0.0, 300.0]) for u in ids}
    return ids, pos, {u: (20.4, 14.4) for u in ids}


def test_the_plan_is_a_consistent_topology_and_more_uavs_never_score_lower() -> None:
    pl = _planner()
    prev = None
    for m in range(1, 6):
        ids, pos, speeds = _fleet(m)
        plan = pl.plan(ids, pos, speeds, TARGETS)
        assert plan.layout.n_slots <= m and len(set(plan.uav_of_slot)) == len(plan.uav_of_slot)
        assert set(plan.slots) == set(plan.uav_of_slot)
        ends = [c[-1] for c in plan.chains if c]
        assert len(set(ends)) == len(ends)  # ξ is single-valued
        for l, c in enumerate(plan.chains):
            assert list(c) == [plan.uav_of_slot[i] for i in plan.layout.chain(l)]
        s = score(plan.service_p, 0.9)
        if prev is not None:
            assert s >= prev
        prev = s


def test_a_shared_trunk_serves_two_targets_that_separate_chains_cannot() -> None:
    """Two targets 5–6 km out, three UAVs: one chain each leaves one target with a single relay."""
    pl = _planner()
    ids, pos, speeds = _fleet(3)
    plan = pl.plan(ids, pos, speeds, TARGETS)
    no_trunk = _planner(trunk_max=0).plan(ids, pos, speeds, TARGETS)
    assert plan.layout.trunk > 0
    assert score(plan.service_p, 0.9) > score(no_trunk.service_p, 0.9)


def test_slots_are_the_searched_slots_of_their_index() -> None:
    pl = _planner()
    ids, pos, speeds = _fleet(4)
    plan = pl.plan(ids, pos, speeds, TARGETS)
    lay = plan.layout
    if lay.trunk:
        want = pl.layout_plan(lay, np.array(TARGETS)).slots_enu_m
    else:
        one = [Layout.own(l, k, 2) for l, k in enumerate(lay.branches) if k]
        want = np.concatenate([pl.layout_plan(o, np.array(TARGETS)).slots_enu_m for o in one])
    for i, u in enumerate(plan.uav_of_slot):
        np.testing.assert_allclose(plan.slots[u], want[i])


def test_hysteresis_keeps_a_plan_and_a_lost_or_joined_uav_forces_a_new_one() -> None:
    pl = _planner()
    ids, pos, speeds = _fleet(4)
    best = pl.plan(ids, pos, speeds, TARGETS)
    # another layout in force: kept unless the best meets the goal for more targets or lifts min P by
    # more than switch_p
    worse = dataclasses.replace(best, layout=Layout(0, (2, 2)), uav_of_slot=(1, 2, 3, 4))
    p_worse = [pl._probabilities(pl.layout_plan(Layout(0, (2, 0)), np.array(TARGETS)))[0]]
    p_worse.append(pl._probabilities(pl.layout_plan(Layout(0, (0, 2)), np.array(TARGETS)))[1])
    s_best, s_worse = score(best.service_p, 0.9), score(p_worse, 0.9)
    assert s_best >= s_worse
    for switch_p in (0.0, 0.05, 1.0):
        out = pl.plan(ids, pos, speeds, TARGETS, worse, switch_p=switch_p)
        switch = s_best[0] > s_worse[0] or s_best[1] > s_worse[1] + switch_p
        assert (out.layout, out.uav_of_slot) == (
            (best.layout, best.uav_of_slot) if switch else (worse.layout, (1, 2, 3, 4))
        )
    # UAV 4 is gone: the plan cannot be kept, and every slot goes to a live UAV
    lost = pl.plan([1, 2, 3], pos, speeds, TARGETS, worse, switch_p=1.0)
    assert 4 not in lost.uav_of_slot and lost.layout.n_slots <= 3
    # UAV 5 joins: it gets a role even though the kept plan would do
    ids5, pos5, speeds5 = _fleet(5)
    joined = pl.plan(ids5, pos5, speeds5, TARGETS, best, joined=[5], switch_p=1.0)
    assert 5 in joined.uav_of_slot
