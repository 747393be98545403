"""Spares at a moving target's next chain (RoadmapCore.future_chain, roadmap_spares.future_waits)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from system_util import ROOT
from test_roadmap_plan import check_chain, column_target, grid_graph

from ground_station.roadmap_mode import RoadmapMode
from ground_station.roadmap_plan import RoadmapCore, TargetHopSet
from ground_station.roadmap_spares import future_waits
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario

SEP_M = 100.0


def test_the_farthest_new_relays_get_the_spares_first() -> None:
    pts = np.array([[1000.0 * i, 0.0, 500.0] for i in range(6)])
    chain, future = (0, 1, 2), (0, 1, 3, 5)  # 3 is 1 km from the chain's end, 5 is 3 km
    assert future_waits(pts, future, chain, pts[list(chain)], 150.0, 1) == [5]
    assert future_waits(pts, future, chain, pts[list(chain)], 150.0, 5) == [5, 3]
    taken = np.vstack([pts[list(chain)], pts[5] + [100.0, 0.0, 0.0]])  # a UAV already waits by 5
    assert future_waits(pts, future, chain, taken, 150.0, 2) == [3]
    assert future_waits(pts, chain, chain, pts[list(chain)], 150.0, 2) == []  # nothing new: no wait


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), row=st.integers(0, 3))
def test_the_next_chain_reaches_where_the_target_goes_and_keeps_apart_from_placed_relays(
    seed: int, row: int
) -> None:
    graph, pts = grid_graph(7, 5, seed)
    core = RoadmapCore(graph, pts, SEP_M)
    now, other = column_target(pts, 4, row, row + 1, seed), column_target(pts, 3, 4, 4, seed + 1)
    plan = core.plan([now, other], budget=30, redundancy=False)
    far = column_target(pts, 6, 3 - row, 4 - row, seed + 2)  # where the first target will be
    nxt = core.future_chain(plan, 0, far)
    if not plan.chains[0]:
        assert nxt is None
        return
    k = core._fewest(far)
    assert (nxt is None) == (k is None)
    if nxt is None or k is None:
        return
    check_chain(core, nxt, far)
    assert len(nxt) <= k + 1
    placed = {c for cs in plan.chains for ch in cs for c in ch}
    ends = {cs[0][-1] for l, cs in enumerate(plan.chains) if cs and l != 0}
    assert nxt[-1] not in ends  # no UAV talks to two targets
    for c in set(nxt) - placed:
        others = [v for v in placed if v not in nxt]
        assert all(np.linalg.norm(pts[c] - pts[v]) >= SEP_M for v in others)
    assert core.future_chain(plan, 1, far) is not None or core._fewest(far) is None


@pytest.fixture(scope="module")
def mode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Scenario, RoadmapMode]:
    """A warm roadmap mode on a corpus tile (its static losses in a fresh cache folder)."""
    scn = load_scenario(ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml")
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    scn = dataclasses.replace(scn, reconfiguration=rc)
    rm = RoadmapMode(scn, build_world(scn).model, tmp_path_factory.mktemp("cache"))
    assert rm.warm_up()
    return scn, rm


def test_spares_wait_on_the_chain_a_moving_target_will_need(mode: tuple[Scenario, RoadmapMode]) -> None:
    """T1 heads 4 km north, beyond any extension of its chain's end: spares wait on its next chain."""
    scn, rm = mode
    core = rm.core
    assert core is not None
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    plan = core.plan([rm.hop_set(l, p, p) for l, p in enumerate(tg)], len(scn.uavs), redundancy=False)
    assert plan.chains[0]
    goes = tg[0] + np.array([0.0, 4000.0, 0.0])  # the chain's end does not reach it there
    far = TargetHopSet(*rm.target_hops(0, goes))
    assert plan.chains[0][0][-1] not in set(far.idx.tolist())
    nxt = core.future_chain(plan, 0, far)
    assert nxt is not None and nxt[-1] in set(far.idx.tolist())
    nodes = [c for cs in plan.chains for ch in cs for c in ch]
    new = [c for c in nxt if c not in nodes]
    assert len(new) >= 2  # more than the one extension point the end alone would give
    now = [tg[0], tg[1]]
    ahead = [(tg[0] + goes) / 2.0, tg[1]]  # two look-aheads on, T1 is at `goes`
    waits = rm.spare_waits(plan, nodes, len(new) + 2, now, ahead).tolist()
    assert sorted(waits[: len(new)]) == sorted(new)  # every new relay has a spare waiting, first
    assert len(waits) == len(new) + 2 and not set(waits[len(new) :]) & set(nodes + new)  # then cover
    one = rm.spare_waits(plan, nodes, 1, now, ahead).tolist()
    far_from = [min(np.linalg.norm(core.points[c] - core.points[v]) for v in plan.chains[0][0]) for c in new]
    assert one == [new[int(np.argmax(far_from))]]
    off = dataclasses.replace(scn.reconfiguration, roadmap_future_waits=False, roadmap_spare_cover=False)
    rm.scn = dataclasses.replace(scn, reconfiguration=off)
    try:
        assert len(rm.spare_waits(plan, nodes, len(new) + 2, now, ahead)) == 0  # no extension point
    finally:
        rm.scn = scn


def test_with_every_target_planned_a_spare_waits_where_no_second_chain_is_near(
    mode: tuple[Scenario, RoadmapMode],
) -> None:
    """Six UAVs: T1 gets a second chain, T2 none. One spare waits at the free candidate where the primary
    relay farthest from every second chain's relay and the spare is nearest (brute force); the second
    chain's relays count as covering. With ``roadmap_spare_cover`` off it gets no point (stands by)."""
    scn, rm = mode
    core = rm.core
    assert core is not None
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    plan = core.plan([rm.hop_set(l, p, p) for l, p in enumerate(tg)], 6, redundancy=True)
    assert all(plan.chains) and len(plan.chains[0]) == 2 and len(plan.chains[1]) == 1
    nodes = plan.relays
    got = rm.spare_waits(plan, nodes, 1, tg, tg).tolist()
    pts = core.points
    primary = pts[[c for cs in plan.chains for c in cs[0]]]
    second = pts[[c for cs in plan.chains for ch in cs[1:] for c in ch]]
    from_second = np.linalg.norm(primary[:, None, :] - second[None, :, :], axis=2).min(axis=1)

    def worst(c: int) -> float:
        return float(np.minimum(np.linalg.norm(primary - pts[c], axis=1), from_second).max())

    free = [c for c in range(len(pts)) if np.linalg.norm(pts[nodes] - pts[c], axis=1).min() >= core.sep_m]
    assert len(got) == 1 and got[0] in free
    assert worst(got[0]) == pytest.approx(min(worst(c) for c in free))
    assert worst(got[0]) < float(from_second.max())  # the spare is the nearest cover of some relay
    off = dataclasses.replace(scn.reconfiguration, roadmap_spare_cover=False)
    rm.scn = dataclasses.replace(scn, reconfiguration=off)
    try:
        assert len(rm.spare_waits(plan, nodes, 1, tg, tg)) == 0
    finally:
        rm.scn = scn
