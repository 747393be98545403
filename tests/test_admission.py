"""Route admission: a new chain is routed after `ticks` good ticks in a row; until then it is pending."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.__main__ import kept_links
from ground_station.admission import Admission, Key
from ground_station.chains import Layout
from ground_station.planner import ChainPlanner, FleetPlan, service_probability
from ground_station.service import GroundStation
from splat.pathloss import PathLossModel
from uavrelay.limits import HopLimits, chain_holds, chain_hops, link_name
from uavrelay.messages import Tick, TopologyMsg, decode
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario
from world.metrics import served

LIMITS = HopLimits(110.0, 105.0, (112.0, 108.0))


def no_chance(key: Key) -> float:
    """A model that gives no chain any chance (only the measured test admits)."""
    return 0.0


def measured(chain: tuple[int, ...], target: int, ok: bool) -> dict[str, float]:
    """Losses of a chain's hops: 1 dB inside (ok) or 1 dB beyond (not ok) each limit."""
    return {
        link_name(a, b): LIMITS.of(kind, target) + (-1.0 if ok else 1.0)
        for a, b, kind in chain_hops(list(chain), target)
    }


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 5), st.lists(st.booleans(), max_size=12))
def test_a_chain_is_routed_after_ticks_good_ticks_in_a_row(ticks: int, good: list[bool]) -> None:
    """Routed exactly from the first run of `ticks` good ticks on; a bad tick restarts the count."""
    adm = Admission(ticks, 0.0, LIMITS)
    key = (1, (2, 1))
    adm.publish([[], [key[1]]])
    assert (key in adm.routed) == (ticks == 0) and (key in adm.pending()) == (ticks > 0)
    run, routed_at = 0, (-1 if ticks == 0 else None)
    for i, g in enumerate(good):
        ready = adm.sense(measured(key[1], 1, g), no_chance)
        run = run + 1 if g else 0
        if routed_at is None and run >= ticks:
            routed_at = i
            assert ready == [key]
        else:
            assert ready == []
        assert (key in adm.routed) == (routed_at is not None)
        assert (key in adm.routed) != (key in adm.pending())


def test_publish_keeps_routed_chains_and_forgets_dropped_ones() -> None:
    adm = Admission(2, 0.0, LIMITS)
    a, b = (0, (1, 2)), (1, (3,))
    adm.publish([[a[1]], [b[1]]])
    for _ in range(2):
        adm.sense(measured(a[1], 0, True) | measured(b[1], 1, False), no_chance)
    assert adm.routed == {a} and adm.pending() == [b]
    adm.sense(measured(b[1], 1, True), no_chance)  # one good tick of b counted ...
    adm.publish([[a[1]], [b[1]]])  # ... and kept by a re-publish of the same chains
    assert adm.sense(measured(b[1], 1, True), no_chance) == [b]
    adm.publish([[], [b[1], (4,)]])  # a is no longer in the topology: no longer routed
    assert adm.routed == {b} and adm.pending() == [(1, (4,))]
    adm.resume([[0, [1, 2], 5.0]])
    assert adm.routed == {a} and adm.pending() == []


@settings(max_examples=100, deadline=None)
@given(
    st.integers(0, 3), st.floats(0.05, 1.0), st.lists(st.tuples(st.booleans(), st.floats(0, 1)), max_size=10)
)
def test_the_model_must_also_give_the_chain_its_chance(ticks: int, p_min: float, seq: list) -> None:
    """Routed at the first tick that ends `ticks` good ticks in a row and where the model's P ≥ p_min."""
    adm = Admission(ticks, p_min, LIMITS)
    key = (0, (1, 2))
    adm.publish([[key[1]], []])
    assert adm.pending() == [key]  # a model test: nothing is routed at once
    run, routed = 0, False
    for good, p in seq:
        ready = adm.sense(measured(key[1], 0, good), lambda k, p=p: p)
        run = run + 1 if good else 0
        now = not routed and run >= ticks and p >= p_min
        assert ready == ([key] if now else [])
        routed |= now
        assert (key in adm.routed) == routed


def test_an_unmeasured_hop_does_not_hold() -> None:
    loss = measured((2, 1), 1, True)
    assert chain_holds((2, 1), 1, loss, LIMITS)
    del loss[link_name("uav1", "target1")]
    assert not chain_holds((2, 1), 1, loss, LIMITS)


def test_pending_chains_are_held_by_the_agents_and_serve_no_one() -> None:
    pending = [[1, [2, 1]]]
    msg = TopologyMsg(3, 10.0, 10, "periodic", [2], [[2, 1, 1]], {"1": 1}, [], 0.0, [], [1, 2], {}, pending)
    back = decode(msg.encode(), TopologyMsg)
    assert back == msg and back.pending == [[1, [2, 1]]]
    assert kept_links(msg, 1, "all") == (False, [(2, False)], 1)
    assert kept_links(msg, 2, "best") == (True, [(1, True)], None)
    assert not served(msg.paths, 1, measured((2, 1), 1, True), LIMITS, {1, 2})


@pytest.fixture(scope="module")
def world() -> tuple[Scenario, PathLossModel]:
    scn = load_scenario("scenarios/paper_scenario2.toml")
    return scn, build_world(scn).model


def station(world: tuple[Scenario, PathLossModel], ticks: int, p_min: float) -> GroundStation:
    """Paper scenario 2's ground station with these admission settings, its planner's warm-up skipped."""
    scn, model = world
    rc = dataclasses.replace(scn.reconfiguration, admit_ticks=ticks, admit_p=p_min)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ChainPlanner, "search_all", lambda self, m, tg, stop=None: True)
        gs = GroundStation(dataclasses.replace(scn, reconfiguration=rc), model)
        assert gs.warm_up()
    return gs


def state_tick(k: int, pos: dict[int, list[float]], loss: dict[str, float]) -> Tick:
    """A tick of paper scenario 2's targets at their start, UAVs at pos, these measured losses."""
    return Tick(
        k=k,
        t_s=float(k),
        live=sorted(pos),
        states={str(u): {"pos": p, "vel": [0.0, 0.0, 0.0]} for u, p in pos.items()},
        targets_enu_m=[[100.0, 6000.0, 10.0], [5000.0, 6000.0, 10.0]],
        measured_db=loss,
    )


def test_the_model_test_waits_for_the_relays_to_be_in_place(world: tuple[Scenario, PathLossModel]) -> None:
    """A chain that measures within its limits is routed only once the model gives it P ≥ admit_p."""
    scn, model = world
    gs = station(world, 1, 0.5)
    assert gs.chains is not None
    plan = FleetPlan(Layout(0, (0, 2)), (2, 1), {u: (0.0, 0.0, 0.0) for u in (1, 2)}, (0.0, 0.95))
    gs.chains.planner.plan = lambda *a, **k: plan  # type: ignore[method-assign]
    far = {1: [5500.0, 1600.0, 300.0], 2: [5700.0, 1500.0, 300.0]}
    near = {2: [5500.0, 3000.0, 500.0], 1: [5000.0, 4800.0, 400.0]}
    good = measured((2, 1), 1, True)

    def p_model(pos: dict[int, list[float]]) -> float:
        nodes = {
            "base": scn.base.pos_enu_m,
            "uav1": pos[1],
            "uav2": pos[2],
            "target1": [5000.0, 6000.0, 10.0],
        }
        hops = chain_hops([2, 1], 1)
        loss = model.loss_db(
            np.array([nodes[a] for a, _, _ in hops]), np.array([nodes[b] for _, b, _ in hops])
        )
        margin = np.array([LIMITS.of(kind, 1) for _, _, kind in hops]) - loss
        return service_probability(margin, max(scn.fading.shadowing_sigma_db, 1.0))

    assert p_model(far) < 0.5 <= p_model(near)
    first = gs.on_tick(state_tick(0, far, good), set()).topology
    assert first is not None and first.paths == [] and first.pending == [[1, [2, 1]]]
    for k in range(1, 4):  # measured within the limits, but the relays are still at their start
        assert gs.on_tick(state_tick(k, far, good), set()).topology is None
    msg = gs.on_tick(state_tick(4, near, good), set()).topology
    assert msg is not None and msg.reason == "admitted T2 [2, 1]" and msg.pending == []
    assert [e[:2] for e in msg.paths] == [[1, [2, 1]]]


def test_the_ground_station_routes_a_chain_once_it_holds(world: tuple[Scenario, PathLossModel]) -> None:
    """Planned chains are pending at first; each is routed three good ticks later, with a new version."""
    gs = station(world, 3, 0.0)
    assert gs.chains is not None
    plan = FleetPlan(Layout(0, (1, 2)), (3, 2, 1), {u: (0.0, 0.0, 0.0) for u in (1, 2, 3)}, (0.95, 0.95))
    gs.chains.planner.plan = lambda *a, **k: plan  # type: ignore[method-assign]
    t1, t2 = (3,), (2, 1)
    pos = {u: [5000.0, 3000.0 + 100 * u, 400.0] for u in (1, 2, 3)}

    def tick(k: int, t1_ok: bool, t2_ok: bool) -> Tick:
        return Tick(
            k=k,
            t_s=float(k),
            live=[1, 2, 3],
            states={str(u): {"pos": p, "vel": [0.0, 0.0, 0.0]} for u, p in pos.items()},
            targets_enu_m=[[100.0, 6000.0, 10.0], [5000.0, 6000.0, 10.0]],
            measured_db=measured(t1, 0, t1_ok) | measured(t2, 1, t2_ok),
        )

    first = gs.on_tick(tick(0, False, False), set()).topology
    assert first is not None and first.paths == [] and first.pending == [[0, [3]], [1, [2, 1]]]
    oks = [(True, False), (True, True), (False, True), (True, True), (False, True)]
    published: dict[int, TopologyMsg] = {}
    for k, (ok1, ok2) in enumerate(oks, start=1):
        if (msg := gs.on_tick(tick(k, ok1, ok2), set()).topology) is not None:
            published[k] = msg
    # T1 holds at ticks 1-2, fails at 3, holds at 4: not yet 3 in a row; T2 holds from tick 2 on
    assert sorted(published) == [4]
    msg = published[4]
    assert msg.version == first.version + 1 and msg.reason == "admitted T2 [2, 1]"
    assert [p[:2] for p in msg.paths] == [[1, [2, 1]]] and msg.pending == [[0, [3]]]
    assert gs.on_tick(tick(6, True, True), set()).topology is None
    assert gs.on_tick(tick(7, True, True), set()).topology is None
    last = gs.on_tick(tick(8, True, True), set()).topology
    assert last is not None and last.reason == "admitted T1 [3]" and last.pending == []
    assert [e[:2] for e in last.paths] == [[0, [3]], [1, [2, 1]]]
