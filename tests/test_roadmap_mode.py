"""The roadmap mode on a corpus scenario: slots and owners, moving targets' loss columns, the agents' rule."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from system_util import ROOT
from tick_util import tick_at

from agents.__main__ import goals_from_topology
from ground_station.roadmap_mode import RoadmapFleet, RoadmapMode
from ground_station.roadmap_plan import RoadmapPlan, TargetHopSet
from ground_station.roadmap_refine import fade_probability
from uavrelay.messages import TopologyMsg
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario

SCENARIO = ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml"


@pytest.fixture(scope="module")
def mode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Scenario, RoadmapMode, list[int]]:
    """A warm roadmap mode (its static losses computed into a fresh cache folder) and its loss calls."""
    scn = load_scenario(SCENARIO)
    rc = dataclasses.replace(scn.reconfiguration, planner="roadmap")
    scn = dataclasses.replace(scn, reconfiguration=rc)
    model = build_world(scn).model
    rm = RoadmapMode(scn, model, tmp_path_factory.mktemp("cache"))
    assert not rm.cached()
    assert rm.warm_up() and rm.ready and not rm.cache_hit
    assert RoadmapMode(scn, model, rm.cache_dir).cached()
    calls: list[int] = []

    class Counted:
        """The model, counting the links of each loss call."""

        def loss_db(self, tx: Any, rx: Any) -> Any:
            calls.append(len(tx))
            return model.loss_db(tx, rx)

    rm.model = Counted()  # type: ignore[assignment]
    return scn, rm, calls


def test_a_plan_gives_each_relay_one_uav_and_a_slot_near_its_candidate(
    mode: tuple[Scenario, RoadmapMode, list[int]],
) -> None:
    scn, rm, _ = mode
    assert rm.core is not None
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    fleet = rm.plan_for(sorted(pos), pos, tg, tg, None)
    relays = fleet.plan.relays
    assert sorted(fleet.owner) == sorted(relays)
    assert len(set(fleet.owner.values())) == len(relays)  # one UAV per relay
    step = scn.reconfiguration.roadmap_step_m
    for c, u in fleet.owner.items():  # on its candidate, or moved off it by at most a step (refined)
        assert np.abs(np.asarray(fleet.slots[u])[:2] - rm.core.points[c][:2]).max() <= step + 1e-6
    for cs, us in zip(fleet.plan.chains, fleet.chains_uav, strict=True):
        assert [tuple(fleet.owner[v] for v in c) for c in cs] == list(us)
    again = rm.plan_for(sorted(pos), pos, tg, tg, fleet)
    assert again.owner == fleet.owner  # nothing changed: every UAV keeps its slot


def test_only_a_moving_target_s_column_is_recomputed(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    scn, rm, calls = mode
    off = dataclasses.replace(scn.reconfiguration, roadmap_refine=False)  # the slots' own loss calls aside
    monkeypatch.setattr(rm, "scn", dataclasses.replace(scn, reconfiguration=off))
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    rm.plan_for(sorted(pos), pos, tg, tg, None)
    calls.clear()
    moved = [tg[0], tg[1] + np.array([240.0, 0.0, 0.0])]
    rm.plan_for(sorted(pos), pos, moved, moved, None)
    assert rm.core is not None
    # one batched call for the moved target's candidates, one the other way for those that hold
    assert len(calls) == 2
    assert 0 < calls[1] <= calls[0] < rm.core.points.shape[0]


def test_the_interim_rule_holds_each_uav_at_a_safe_height(
    mode: tuple[Scenario, RoadmapMode, list[int]],
) -> None:
    scn, rm, _ = mode
    low = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) - np.array([0.0, 0.0, 400.0]) for u in scn.uavs}
    rm.held_slots = {}
    slots = rm.interim(tick_at(scn, low), sorted(low))
    assert sorted(slots) == sorted(low)
    for u, s in slots.items():
        ground = float(rm.site.height_bilinear_enu(np.array([s[0]]), np.array([s[1]]))[0])
        assert s[2] >= ground + scn.airspace.clearance_m
        assert s[:2] == pytest.approx(tuple(low[u][:2]))


def test_an_agent_with_a_slot_and_no_path_flies_to_it_alone(tmp_path: Path) -> None:
    scn = load_scenario(SCENARIO)
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tick = tick_at(scn, pos)
    common: dict[str, Any] = dict(version=1, t_s=0.0, k=0, reason="interim", base_uavs=[], edges=[])
    common |= dict(target_of={}, paths=[], objective=0.0, unserved=[0, 1], uavs=sorted(pos), pending=[])
    held = TopologyMsg(**common, slots={"1": [0.0, 0.0, 700.0]})
    assert goals_from_topology(scn, 1, held, tick) == []  # no standby goal: the slot alone
    bare = TopologyMsg(**common, slots={})
    assert goals_from_topology(scn, 1, bare, tick)  # without a slot it stands by as before


def test_a_chain_that_lost_a_uav_is_repaired_in_place(mode: tuple[Scenario, RoadmapMode, list[int]]) -> None:
    """The lost UAV's candidate goes to a free UAV; the chain and the other UAVs' slots stay."""
    scn, rm, _ = mode
    assert rm.core is not None
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    ids = sorted(pos)
    widest = rm.plan_for(ids, pos, tg, tg, None)
    l = max(range(len(tg)), key=lambda j: len(widest.plan.chains[j][0]) if widest.plan.chains[j] else 0)
    assert len(widest.plan.chains[l][0]) >= 2
    orig = rm.hop_set
    full = orig(l, tg[l], tg[l])
    end = widest.plan.chains[l][0][-1]

    def without_end(j: int, now: np.ndarray, ahead: np.ndarray) -> TargetHopSet:
        got = orig(j, now, ahead)
        return TargetHopSet(got.idx[got.idx != end], got.margin_db[got.idx != end]) if j == l else got

    rm.hop_set = without_end  # type: ignore[method-assign]
    try:
        other = rm.plan_for(ids, pos, tg, tg, None)  # a valid chain that is not the widest
    finally:
        rm.hop_set = orig  # type: ignore[method-assign]
    chain = other.plan.chains[l][0]
    assert chain != widest.plan.chains[l][0] and chain[-1] in set(full.idx.tolist())
    at = {u: np.asarray(s, dtype=np.float64) for u, s in other.slots.items()}
    placed = {u: at.get(u, p) for u, p in pos.items()}
    lost = other.owner[chain[0]]
    live = [u for u in ids if u != lost]
    again = rm.plan_for(live, {u: placed[u] for u in live}, tg, tg, other)
    assert again.plan.chains[l][0] == chain  # repaired, not planned anew
    for c in chain[1:]:
        assert again.owner[c] == other.owner[c]  # the others hold their slots
    assert again.owner[chain[0]] in live


def test_an_agent_near_its_roadmap_slot_holds_it_without_link_goals() -> None:
    scn = load_scenario(SCENARIO)
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tick = tick_at(scn, pos)
    common: dict[str, Any] = dict(version=1, t_s=0.0, k=0, reason="plan", base_uavs=[1], edges=[])
    common |= dict(target_of={"1": 0}, paths=[[0, [1], 1.0]], objective=0.0, unserved=[1], uavs=sorted(pos))
    near = (pos[1] + np.array([scn.slot_hold_m() - 20.0, 0.0, 0.0])).tolist()
    far = (pos[1] + np.array([scn.slot_hold_m() + 20.0, 0.0, 0.0])).tolist()
    assert goals_from_topology(scn, 1, TopologyMsg(**common, slots={"1": near}, pending=[]), tick) == []
    kinds = {
        g.kind for g in goals_from_topology(scn, 1, TopologyMsg(**common, slots={"1": far}, pending=[]), tick)
    }
    assert kinds == {"base", "target"}  # on its way it keeps its links


def test_a_chain_grown_by_one_relay_shifts_its_uavs_one_slot_each(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Extended at the target's end, the chain takes the free UAV at the base's end, not at the far end."""
    scn, rm, _ = mode
    assert rm.core is not None and len(scn.uavs) >= 4
    line = np.array([[1000.0 * i, 0.0, 800.0] for i in range(5)])
    monkeypatch.setattr(rm.core, "points", line)
    monkeypatch.setattr(rm, "hop_set", lambda l, now, ahead: TargetHopSet(np.zeros(0, np.int64), np.zeros(0)))
    n_t = len(scn.targets)

    def plan_of(chain: tuple[int, ...]) -> RoadmapPlan:
        chains = tuple(((chain,) if l == 0 else ()) for l in range(n_t))
        return RoadmapPlan(
            chains, tuple(((1.0,) if l == 0 else ()) for l in range(n_t)), (3,) * n_t, tuple(range(n_t))
        )

    ids = [u.id for u in scn.uavs][:4]
    owner = {0: ids[0], 1: ids[1], 2: ids[2]}
    slots = {u: tuple(line[c]) for c, u in owner.items()}
    chains_uav = tuple((((ids[0], ids[1], ids[2]),) if l == 0 else ()) for l in range(n_t))
    before = RoadmapFleet(plan_of((0, 1, 2)), chains_uav, owner, slots)  # type: ignore[arg-type]
    pos = {u: line[c] for c, u in owner.items()} | {ids[3]: np.array([-1000.0, 0.0, 800.0])}
    monkeypatch.setattr(rm.core, "plan", lambda *a, **k: plan_of((0, 1, 2, 3)))
    tg = [np.zeros(3)] * n_t
    after = rm.plan_for(ids, pos, tg, tg, before)
    assert after.owner[0] == ids[3]  # the free UAV joins at the base's end, 1 km away
    assert [after.owner[c] for c in (1, 2, 3)] == ids[:3]  # the others move one slot on


def test_every_planned_hop_holds_both_ways_on_the_terrain(
    mode: tuple[Scenario, RoadmapMode, list[int]],
) -> None:
    """A relay hop carries both ways: each hop of a plan holds at the margin in either direction."""
    scn, rm, _ = mode
    assert rm.core is not None
    model = build_world(scn).model
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    fleet = rm.plan_for(sorted(pos), pos, tg, tg, None)
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    m = rm.spec.margin_db
    checked = 0
    for l, cs in enumerate(fleet.plan.chains):
        for chain in cs:
            ends = [base, *(rm.core.points[c] for c in chain), tg[l]]
            limits = [scn.base.max_loss_db] + [scn.links.uav_max_loss_db] * (len(chain) - 1)
            limits.append(scn.targets[l].max_loss_db)
            a, b = np.array(ends[:-1]), np.array(ends[1:])
            worst = np.maximum(model.loss_db(a, b), model.loss_db(b, a))
            assert np.all(worst <= np.array(limits) - m + 1e-6), (l, chain, worst - np.array(limits))
            checked += len(limits)
    assert checked > 0


def test_refined_slots_hold_every_hop_and_lose_fewer_ticks_to_shadowing(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """On the real tile: at the slots the plan's hops hold at the margin both ways, and the expected
    faded hops per tick Σ Q(m / σ) are no more than at the lattice points (less somewhere)."""
    scn, rm, _ = mode
    model = build_world(scn).model
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    sigma = scn.fading.shadowing_sigma_db

    def chain_margins(fleet: RoadmapFleet) -> list[np.ndarray]:
        out = []
        for l, cs in enumerate(fleet.chains_uav):
            for chain in cs:
                ends = [base, *(np.asarray(fleet.slots[u]) for u in chain), tg[l]]
                limits = [scn.base.max_loss_db] + [scn.links.uav_max_loss_db] * (len(chain) - 1)
                limits.append(scn.targets[l].max_loss_db)
                a, b = np.array(ends[:-1]), np.array(ends[1:])
                out.append(np.array(limits) - np.maximum(model.loss_db(a, b), model.loss_db(b, a)))
        return out

    refined = rm.plan_for(sorted(pos), pos, tg, tg, None)
    off = dataclasses.replace(scn.reconfiguration, roadmap_refine=False)
    monkeypatch.setattr(rm, "scn", dataclasses.replace(scn, reconfiguration=off))
    lattice = rm.plan_for(sorted(pos), pos, tg, tg, None)
    assert lattice.plan.chains == refined.plan.chains
    got, ref = chain_margins(refined), chain_margins(lattice)
    assert got and all((m >= rm.spec.margin_db - 1e-6).all() for m in got)
    faded = [float(fade_probability(m, sigma).sum()) for m in got]
    before = [float(fade_probability(m, sigma).sum()) for m in ref]
    assert all(a <= b + 1e-12 for a, b in zip(faded, before, strict=True))
    assert sum(faded) < sum(before)


def _first_target_plan(n_t: int, *chains: tuple[int, ...]) -> RoadmapPlan:
    """A plan with these chains (candidate indices) for the first of n_t targets and none for the rest."""
    return RoadmapPlan(
        tuple((chains if l == 0 else ()) for l in range(n_t)),
        tuple(((1.0,) * len(chains) if l == 0 else ()) for l in range(n_t)),
        (2,) * n_t,
        tuple(range(n_t)),
    )


def _on_points(rm: RoadmapMode, monkeypatch: pytest.MonkeyPatch, points: np.ndarray) -> None:
    """The mode's candidates replaced by `points` (ENU m), no target hop sets."""
    assert rm.core is not None
    monkeypatch.setattr(rm.core, "points", points)
    monkeypatch.setattr(rm, "hop_set", lambda l, now, ahead: TargetHopSet(np.zeros(0, np.int64), np.zeros(0)))


def test_a_second_chain_added_by_a_join_leaves_the_first_chain_s_uavs_in_place(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Squared flight time alone would swap them (0 + 0 + 400² + 400² > 100² + 300² + 100² + 300², in
    metres over the speed); with the primary chain's slots weighted 10 times, they stay."""
    scn, rm, _ = mode
    assert rm.core is not None and len(scn.uavs) >= 4
    # candidates a, b (the chain in service) and c, d (the second chain a join makes room for)
    line = np.array([[0.0, 0.0, 800.0], [1000.0, 0.0, 800.0], [300.0, 0.0, 800.0], [1300.0, 0.0, 800.0]])
    _on_points(rm, monkeypatch, line)
    n_t = len(scn.targets)

    ids = [u.id for u in scn.uavs][:4]
    owner = {0: ids[0], 1: ids[1]}
    slots = {u: tuple(line[c]) for c, u in owner.items()}
    chains_uav = tuple((((ids[0], ids[1]),) if l == 0 else ()) for l in range(n_t))
    before = RoadmapFleet(_first_target_plan(n_t, (0, 1)), chains_uav, owner, slots)  # type: ignore[arg-type]
    pos = {ids[0]: line[0], ids[1]: line[1], ids[2]: np.array([-100.0, 0.0, 800.0])}
    pos[ids[3]] = np.array([900.0, 0.0, 800.0])
    monkeypatch.setattr(rm.core, "plan", lambda *a, **k: _first_target_plan(n_t, (0, 1), (2, 3)))
    tg = [np.zeros(3)] * n_t
    after = rm.plan_for(ids, pos, tg, tg, before)
    assert (after.owner[0], after.owner[1]) == (ids[0], ids[1])
    assert {after.owner[2], after.owner[3]} == {ids[2], ids[3]}
    assert after.chains_uav[0][0] == (ids[0], ids[1])


def test_a_lost_relay_is_replaced_from_a_nearer_second_chain_not_a_far_spare(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Squared flight time alone sends the spare 4 km to the gap (a 150 s outage); weighted, the second
    chain's UAV 500 m away fills it and the spare flies to the second chain."""
    scn, rm, _ = mode
    assert rm.core is not None and len(scn.uavs) >= 4
    # the primary chain on candidates 0, 1; its second chain on 2, 3, 500 m to the side
    line = np.array([[0.0, 0.0, 800.0], [1000.0, 0.0, 800.0], [0.0, 500.0, 800.0], [1000.0, 500.0, 800.0]])
    _on_points(rm, monkeypatch, line)
    n_t = len(scn.targets)
    plan = _first_target_plan(n_t, (0, 1), (2, 3))
    a, d, c, e = (u.id for u in scn.uavs[:4])
    lost = 1 + max(u.id for u in scn.uavs)
    owner = {0: a, 1: lost, 2: c, 3: d}
    slots = {u: tuple(line[k]) for k, u in owner.items()}
    chains_uav = tuple((((a, lost), (c, d)) if l == 0 else ()) for l in range(n_t))
    before = RoadmapFleet(plan, chains_uav, owner, slots)  # type: ignore[arg-type]
    pos = {a: line[0], c: line[2], d: line[3], e: np.array([1000.0, -4000.0, 800.0])}
    monkeypatch.setattr(rm.core, "plan", lambda *args, **kw: plan)
    tg = [np.zeros(3)] * n_t
    after = rm.plan_for([a, c, d, e], pos, tg, tg, before)
    assert (after.owner[0], after.owner[1]) == (a, d)  # the primary: its UAV kept, the gap from 500 m
    assert (after.owner[2], after.owner[3]) == (c, e)  # the spare takes the second chain's place


def test_a_lost_relay_is_replaced_from_another_target_s_second_chain_when_it_is_nearer(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Target 1's chains are unchanged, but only its primary chain's UAVs are kept: its second chain's
    UAV 500 m from target 0's gap fills it, and the spare 4 km away flies to that second chain."""
    scn, rm, _ = mode
    assert rm.core is not None and len(scn.uavs) >= 4 and len(scn.targets) == 2
    # target 0: candidates 0, 1 (the UAV at 1 is lost); target 1: candidate 3, its second chain at 2
    pts = np.array([[0.0, 0.0, 800.0], [1000.0, 0.0, 800.0], [1000.0, 500.0, 800.0], [3000.0, 3000.0, 800.0]])
    _on_points(rm, monkeypatch, pts)
    plan = RoadmapPlan((((0, 1),), ((3,), (2,))), ((1.0,), (1.0, 1.0)), (2, 1), (1, 0))
    a, b, c, d = (u.id for u in scn.uavs[:4])
    lost = 1 + max(u.id for u in scn.uavs)
    owner = {0: a, 1: lost, 3: b, 2: c}
    slots = {u: tuple(pts[k]) for k, u in owner.items()}
    before = RoadmapFleet(plan, (((a, lost),), ((b,), (c,))), owner, slots)  # type: ignore[arg-type]
    pos = {a: pts[0], b: pts[3], c: pts[2], d: np.array([1000.0, -4000.0, 800.0])}
    monkeypatch.setattr(rm.core, "plan", lambda *args, **kw: plan)
    tg = [np.zeros(3)] * 2
    after = rm.plan_for([a, b, c, d], pos, tg, tg, before)
    assert (after.owner[0], after.owner[1], after.owner[3]) == (a, c, b)  # the gap from 500 m
    assert after.owner[2] == d  # the spare takes the second chain's place


def test_a_shared_trunk_s_uav_stays_when_the_grown_branch_would_wait_for_a_far_one(
    mode: tuple[Scenario, RoadmapMode, list[int]], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Target 0's chain is A (a join gives it a second chain D); moving target 1's grows A, B → A, B, C.
    Squared flight time shifts (the UAV 5 km off to A: 5000² + 2 · 1000² < 7000²), so both targets
    would wait for it; by outage (``roadmap_ready_assign``) A and B keep their UAVs and C's comes from
    the far side."""
    scn, rm, _ = mode
    assert rm.core is not None and len(scn.uavs) >= 4 and len(scn.targets) >= 2
    a, b, c, d = 0, 1, 2, 3
    pts = np.array([[1000.0, 0.0, 800.0], [2000.0, 0.0, 800.0], [3000.0, 0.0, 800.0], [-4000.0, 0.0, 800.0]])
    _on_points(rm, monkeypatch, pts)
    n_t = len(scn.targets)

    def plan_of(t0: tuple[tuple[int, ...], ...], t1: tuple[int, ...]) -> RoadmapPlan:
        chains = tuple(t0 if l == 0 else (t1,) if l == 1 else () for l in range(n_t))
        margins = tuple(tuple(1.0 for _ in cs) for cs in chains)
        return RoadmapPlan(chains, margins, (1, 2) + (1,) * (n_t - 2), tuple(range(n_t)))

    u0, u1, far, u3 = (u.id for u in scn.uavs[:4])
    owner = {a: u0, b: u1}
    slots = {u: tuple(pts[k]) for k, u in owner.items()}
    chains_uav = tuple(((u0,),) if l == 0 else ((u0, u1),) if l == 1 else () for l in range(n_t))
    before = RoadmapFleet(plan_of(((a,),), (a, b)), chains_uav, owner, slots)  # type: ignore[arg-type]
    pos = {u0: pts[a], u1: pts[b], far: np.array([-4000.0, 0.0, 800.0]), u3: pts[d]}
    pos[1 + max(u.id for u in scn.uavs)] = pts[c]  # a position for a UAV not in the ids: ignored
    monkeypatch.setattr(rm.core, "plan", lambda *a_, **k: plan_of(((a,), (d,)), (a, b, c)))
    now = [np.zeros(3)] * n_t
    ahead = [np.zeros(3)] + [np.array([300.0, 0.0, 0.0])] * (n_t - 1)
    after = rm.plan_for([u0, u1, far, u3], pos, now, ahead, before, frozenset({0, 1}))
    assert (after.owner[a], after.owner[b]) == (u0, u1)
    assert after.owner[c] in (far, u3)  # the new end relay comes from the far side
    rc = dataclasses.replace(scn.reconfiguration, roadmap_ready_assign=False)
    monkeypatch.setattr(rm, "scn", dataclasses.replace(scn, reconfiguration=rc))
    shifted = rm.plan_for([u0, u1, far, u3], pos, now, ahead, before, frozenset({0, 1}))
    assert shifted.owner[a] in (far, u3)  # the squared assignment alone: one 5 km off to the shared trunk


def test_the_world_s_direction_set_reaches_the_planner_only_with_relays_within_bound(
    mode: tuple[Scenario, RoadmapMode, list[int]],
) -> None:
    """roadmap_relays_within_bound: the hop set carries the candidate → target set (what the bound
    counts, holding the both-ways set), and without the setting the planner gets none."""
    scn, rm, _ = mode
    assert scn.reconfiguration.roadmap_relays_within_bound  # the default
    p = np.asarray(scn.targets[0].start_enu_m, dtype=np.float64)
    got = rm.hop_set(0, p, p)
    assert got.one_way is not None and got.idx.size > 0
    assert np.isin(got.idx, got.one_way).all()
    off = dataclasses.replace(scn, reconfiguration=dataclasses.replace(
        scn.reconfiguration, roadmap_relays_within_bound=False))  # fmt: skip
    other = RoadmapMode(off, build_world(off).model, rm.cache_dir)  # the same static losses, cached
    assert other.cached() and other.warm_up()
    plain = other.hop_set(0, p, p)
    assert plain.one_way is None and plain.idx.tolist() == got.idx.tolist()
