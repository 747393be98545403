"""A routed UAV far from its roadmap slot, a hop of its own broken, flies to the slot (agents/homing.py)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest
from system_util import ROOT
from tick_util import tick_at

from agents.__main__ import goals_from_topology
from agents.homing import Homing, TargetRule, hop_broken, placed_hops
from agents.problem import LinkGoal
from uavrelay.messages import TopologyMsg
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario

SCENARIO = ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml"
ONE_RELAY = ROOT / "scenarios" / "corpus" / "ridges_sw_m10.toml"  # T1: one relay from the base (k = 1)


class Distance:
    """A loss model of distance only: 100 dB at 1 km, +1 dB per 100 m."""

    def loss_db(self, tx: Any, rx: Any) -> np.ndarray:
        d = np.linalg.norm(np.asarray(tx, float) - np.asarray(rx, float), axis=-1)
        return np.asarray(90.0 + d / 100.0)


def _goals(peer_x_m: float, target_x_m: float) -> list[LinkGoal]:
    """A UAV hop (limit 105 dB, goal 102) to a peer and a target hop (limit 110, goal 107) on the x axis."""
    return [
        LinkGoal("uav", 2, np.array([peer_x_m, 0.0, 0.0]), 102.0, 60.0, uav_is_tx=False),
        LinkGoal("target", 0, np.array([target_x_m, 0.0, 0.0]), 107.0),
    ]


def test_a_hop_counts_as_broken_over_its_limit_and_to_a_uav_only_at_its_slot() -> None:
    here = np.zeros(3)
    model: Any = Distance()
    assert not hop_broken(_goals(1400.0, 0.0), here, 3.0, model)  # 104 dB: inside the limit
    assert hop_broken(_goals(1600.0, 0.0), here, 3.0, model)  # 106 dB > 105
    assert hop_broken(_goals(1400.0, 0.0), here, 1.5, model)  # over the limit less 1.5 dB
    assert not hop_broken(_goals(1000.0, 5000.0)[:1], here, 3.0, model)  # the UAV hop holds
    goals = _goals(1600.0, 5000.0)
    assert [g.kind for g in placed_hops(goals, lambda p: p == 2)] == ["uav"]  # the target's hop aside
    assert [g.kind for g in placed_hops(goals, lambda p: p == 2, ("uav", "target"))] == ["uav", "target"]
    assert placed_hops(goals, lambda p: False) == []  # the peer still flying to its slot: not placed


def test_the_latch_holds_until_the_uav_is_near_its_slot_or_the_slot_changes() -> None:
    model: Any = Distance()
    slot = np.array([800.0, 0.0, 0.0])
    h = Homing()
    assert not h.update(slot, False, _goals(1000.0, 0.0), np.zeros(3), 3.0, model)  # hops hold: links kept
    assert h.update(slot, False, _goals(1600.0, 0.0), np.zeros(3), 3.0, model)  # broken: homes
    assert h.update(slot, False, _goals(1000.0, 0.0), np.zeros(3), 3.0, model)  # latched while on its way
    assert not h.update(slot, True, _goals(1000.0, 0.0), np.zeros(3), 3.0, model)  # near: holds_slot's
    assert not h.update(slot, False, _goals(1000.0, 0.0), np.zeros(3), 3.0, model)  # the latch was let go
    assert h.update(slot, False, _goals(1600.0, 0.0), np.zeros(3), 3.0, model)
    other = slot + np.array([0.0, 500.0, 0.0])
    assert not h.update(other, False, _goals(1000.0, 0.0), np.zeros(3), 3.0, model)  # a new slot
    assert not h.update(None, False, _goals(1600.0, 0.0), np.zeros(3), 3.0, model)  # not routed
    assert not h.update(slot, False, _goals(1600.0, 0.0), np.zeros(3), 3.0, None)  # no model: never


@pytest.mark.parametrize("rule", ["relays", "timed", "all", "off"])
def test_a_relay_far_off_its_slot_whose_base_hop_is_broken_on_the_tile_flies_to_the_slot(rule: str) -> None:
    """On the real tile: UAV 1, the base's relay, at a point where its base hop's loss is above the limit."""
    scn = load_scenario(SCENARIO)
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    scn = dataclasses.replace(scn, reconfiguration=rc, mpc=dataclasses.replace(scn.mpc, slot_home=rule))
    world = build_world(scn)
    model, a = world.model, scn.airspace
    rng = np.random.default_rng(3)
    xy = rng.uniform([a.x_min_m, a.y_min_m], [a.x_max_m, a.y_max_m], size=(400, 2))
    ground = world.site.height_bilinear_enu(xy[:, 0], xy[:, 1])
    pts = np.column_stack([xy, ground + a.clearance_m + 20.0])
    base = np.broadcast_to(np.asarray(scn.base.pos_enu_m, float), pts.shape)
    loss = model.loss_db(base, pts)
    bad = pts[int(np.argmax(loss))]
    good = pts[int(np.argmin(loss))]
    assert loss.max() > scn.base.max_loss_db >= loss.min()
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    common: dict[str, Any] = dict(version=1, t_s=0.0, k=0, reason="plan", base_uavs=[1], edges=[])
    common |= dict(target_of={"1": 0}, paths=[[0, [1], 1.0]], objective=0.0, unserved=[1], uavs=sorted(pos))
    slot = good.tolist()
    topo = TopologyMsg(**common, slots={"1": slot}, pending=[])
    assert np.linalg.norm(bad - good) > scn.slot_hold_m()
    h = Homing()
    goals = goals_from_topology(scn, 1, topo, tick_at(scn, pos | {1: bad}), model, h)
    assert (goals == []) is (rule != "off")  # homing: no link goal, the router's aim takes it to its slot
    assert {g.kind for g in goals_from_topology(scn, 1, topo, tick_at(scn, pos | {1: bad}), model)} == {
        "base",
        "target",
    }  # without a latch (a caller that keeps none) the links stay
    kept = goals_from_topology(
        scn, 1, topo, tick_at(scn, pos | {1: bad + np.array([1.0, 0.0, 0.0])}), model, h
    )
    assert (kept == []) is (rule != "off")  # latched on the way


def test_a_base_hop_within_slot_home_db_of_its_limit_counts_as_broken_on_the_tile() -> None:
    """A point whose base hop reads within 1.5 dB under the limit: homes with slot_home_db = 1.5, not 0."""
    scn = load_scenario(SCENARIO)
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    scn = dataclasses.replace(scn, reconfiguration=rc)
    world = build_world(scn)
    a, lim = scn.airspace, scn.base.max_loss_db
    xy = np.random.default_rng(4).uniform([a.x_min_m, a.y_min_m], [a.x_max_m, a.y_max_m], size=(2000, 2))
    pts = np.column_stack([xy, world.site.height_bilinear_enu(xy[:, 0], xy[:, 1]) + a.clearance_m + 20.0])
    loss = world.model.loss_db(np.broadcast_to(np.asarray(scn.base.pos_enu_m, float), pts.shape), pts)
    edge = np.flatnonzero((loss > lim - 1.4) & (loss <= lim - 0.1))
    assert edge.size, "no point near the limit on this draw"
    at, slot = pts[edge[0]], pts[int(np.argmin(loss))]
    assert np.linalg.norm(at - slot) > scn.slot_hold_m()
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs} | {1: at}
    common: dict[str, Any] = dict(version=1, t_s=0.0, k=0, reason="plan", base_uavs=[1], edges=[])
    common |= dict(target_of={"1": 0}, paths=[[0, [1], 1.0]], objective=0.0, unserved=[1], uavs=sorted(pos))
    topo = TopologyMsg(**common, slots={"1": slot.tolist()}, pending=[])
    for db, homes in ((0.0, False), (1.5, True)):
        s = dataclasses.replace(scn, mpc=dataclasses.replace(scn.mpc, slot_home_db=db))
        assert (goals_from_topology(s, 1, topo, tick_at(s, pos), world.model, Homing()) == []) is homes


def test_a_broken_target_hop_counts_once_broken_for_slot_home_target_s_in_a_row() -> None:
    model: Any = Distance()
    slot, here = np.array([800.0, 0.0, 0.0]), np.zeros(3)
    relay = _goals(1000.0, 0.0)[:1]  # its UAV hop holds (100 dB)
    far, near = _goals(0.0, 2500.0)[1:], _goals(0.0, 1000.0)[1:]  # the target's hop: 115 dB, 100 dB

    def home(h: Homing, t_s: float, target: list[LinkGoal], after_s: float = 20.0, at: bool = False) -> bool:
        return h.update(slot, at, relay, here, 3.0, model, TargetRule(target, t_s, after_s))

    h = Homing()
    assert [home(h, t, far) for t in (0.0, 10.0, 19.0)] == [False, False, False]  # still chasing
    assert home(h, 20.0, far)  # broken 20 s in a row: flies to its slot
    h = Homing()
    assert not home(h, 0.0, far) and not home(h, 15.0, near)  # the chase found it: the count restarts
    assert not home(h, 16.0, far) and not home(h, 35.0, far) and home(h, 36.0, far)
    h = Homing()
    assert not home(h, 0.0, far) and not home(h, 15.0, far, at=True)  # at its slot: holds_slot's
    assert not home(h, 30.0, far)  # counted again from 30 s
    assert home(Homing(), 0.0, far, after_s=0.0)  # 0 s: at once, as "all"
    assert not Homing().update(slot, False, relay, here, 3.0, model)  # no rule: a target hop never counts


@pytest.mark.parametrize("rule", ["relays", "timed"])
def test_a_relay_whose_target_hop_alone_is_broken_on_the_tile_homes_only_when_timed(rule: str) -> None:
    """On the real tile: UAV 1, the base's relay to T1, at a point where its base hop holds and its hop
    to T1 does not: "timed" homes once that has lasted slot_home_target_s, "relays" never."""
    scn = load_scenario(ONE_RELAY)
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    mpc = dataclasses.replace(scn.mpc, slot_home=rule, slot_home_target_s=3.0)
    scn = dataclasses.replace(scn, reconfiguration=rc, mpc=mpc)
    world = build_world(scn)
    model, a, m = world.model, scn.airspace, scn.mpc.link_margin_db - scn.mpc.slot_home_db
    xy = np.random.default_rng(5).uniform([a.x_min_m, a.y_min_m], [a.x_max_m, a.y_max_m], size=(2000, 2))
    pts = np.column_stack([xy, world.site.height_bilinear_enu(xy[:, 0], xy[:, 1]) + a.clearance_m + 20.0])
    base = model.loss_db(np.broadcast_to(np.asarray(scn.base.pos_enu_m, float), pts.shape), pts)
    tgt = np.asarray(scn.targets[0].start_enu_m, float)
    at_t = np.broadcast_to(tgt, pts.shape)
    to_t = np.maximum(model.loss_db(pts, at_t), model.loss_db(at_t, pts))
    ok_base = base <= scn.base.max_loss_db - scn.mpc.link_margin_db + m - 1.0
    bad = np.flatnonzero(ok_base & (to_t > scn.targets[0].max_loss_db + 5.0))
    assert bad.size, "no such point on this draw"
    at, slot = pts[bad[0]], pts[int(np.argmin(to_t))]  # the slot: where T1's hop is best
    assert np.linalg.norm(at - slot) > scn.slot_hold_m()
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs} | {1: at}
    common: dict[str, Any] = dict(version=1, t_s=0.0, k=0, reason="plan", base_uavs=[1], edges=[])
    common |= dict(target_of={"1": 0}, paths=[[0, [1], 1.0]], objective=0.0, unserved=[1], uavs=sorted(pos))
    topo = TopologyMsg(**common, slots={"1": slot.tolist()}, pending=[])
    h = Homing()
    ticks = [0, 1, 2, 3, 4]  # tick_s = 1 s in this scenario
    assert scn.clock.tick_s == 1.0
    homes = [goals_from_topology(scn, 1, topo, tick_at(scn, pos, k), model, h) == [] for k in ticks]
    assert homes == ([False] * 5 if rule == "relays" else [False, False, False, True, True])
