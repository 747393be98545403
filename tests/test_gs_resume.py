"""A restarted ground station: it keeps the chains the agents hold until its planner is warm; a signal
stops the warm-up."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from system_util import ROOT, wait_for_line

from ground_station.service import GroundStation
from splat.pathloss import PathLossModel
from uavrelay.messages import Tick, TopologyMsg
from uavrelay.runtime import build_world
from uavrelay.scenario import Scenario, load_scenario
from uavrelay.tools.launcher import Launch, free_port, start_router, stop_all

SCENARIO = ROOT / "scenarios" / "paper_scenario1.toml"
POS = {
    1: [2000.0, 1500.0, 300.0],
    2: [2500.0, 3000.0, 300.0],
    3: [3000.0, 4500.0, 300.0],
    4: [3500.0, 5000.0, 300.0],
}
SLOTS = {str(u): [p[0] + 10.0, p[1], p[2]] for u, p in POS.items()}


@pytest.fixture(scope="module")
def world() -> tuple[Scenario, PathLossModel]:
    """Paper scenario 1, chains of one relay and no trunk (a warm-up of a few layouts, not minutes)."""
    scn = load_scenario(SCENARIO)
    rc = dataclasses.replace(scn.reconfiguration, max_relays=1, trunk_max=0)
    return dataclasses.replace(scn, reconfiguration=rc), build_world(scn).model


def held() -> TopologyMsg:
    """What the agents hold: T2 routed over [1, 2], T1's chain [3, 4] pending, every UAV's slot."""
    return TopologyMsg(
        version=5,
        t_s=10.0,
        k=10,
        reason="periodic",
        base_uavs=[1, 3],
        edges=[[1, 2, 1], [3, 4, 0]],
        target_of={"2": 1, "4": 0},
        paths=[[1, [1, 2], 2.0]],
        objective=2.0,
        unserved=[0],
        uavs=[1, 2, 3, 4],
        slots=SLOTS,
        pending=[[0, [3, 4]]],
    )


def tick(scn: Scenario, k: int, live: list[int]) -> Tick:
    """A tick at k s: the UAVs at POS, the targets at their start, no measured loss."""
    return Tick(
        k=k,
        t_s=float(k),
        live=live,
        states={str(u): {"pos": POS[u], "vel": [0.0, 0.0, 0.0]} for u in live},
        targets_enu_m=[list(t.start_enu_m) for t in scn.targets],
        measured_db={},
    )


def chains(m: TopologyMsg) -> tuple[list, list]:
    """The routed and the pending chains of a topology ([target, UAV ids])."""
    return [e[:2] for e in m.paths], m.pending


def test_a_restarted_station_keeps_the_held_chains_until_its_planner_is_warm(
    world: tuple[Scenario, PathLossModel],
) -> None:
    scn, model = world
    gs = GroundStation(scn, model)
    assert gs.chains is not None and not gs.planner_ready
    cold = gs.chains.planner

    def no_plan(*_a: object, **_k: object) -> None:
        raise AssertionError("the planner planned before its warm-up")

    cold.plan = no_plan  # type: ignore[assignment,method-assign]
    gs.resume(held())
    first = gs.on_tick(tick(scn, 11, [1, 2, 3, 4]), set()).topology
    assert first is not None and first.version == 6 and first.reason == "resumed; planner warming up"
    assert chains(first) == ([[1, [1, 2]]], [[0, [3, 4]]]) and first.slots == SLOTS
    # UAV 4 gone: detected once, its chain dropped, the others kept
    dec = gs.on_tick(tick(scn, 12, [1, 2, 3]), {4})
    assert dec.detections == [("uav_lost_detected", 4)]
    assert dec.topology is not None and dec.topology.reason == "uav lost 4; planner warming up"
    assert chains(dec.topology) == ([[1, [1, 2]]], []) and set(dec.topology.slots) == {"1", "2", "3"}
    later = gs.on_tick(tick(scn, 13, [1, 2, 3]), set())
    assert later.topology is None and later.detections == []
    # warm: the next tick plans, for every reason met while warming
    del cold.plan
    assert gs.warm_up() and gs.planner_ready
    plan = gs.on_tick(tick(scn, 14, [1, 2, 3]), set()).topology
    assert plan is not None and plan.version == 8 and plan.reason.startswith("restart; uav lost 4")
    assert all(4 not in e[1] for e in plan.paths + plan.pending)


def test_the_warm_up_stops_when_asked(world: tuple[Scenario, PathLossModel]) -> None:
    gs = GroundStation(*world)
    asked = []

    def stop() -> bool:
        asked.append(True)
        return len(asked) > 1

    assert not gs.warm_up(stop) and not gs.planner_ready
    assert gs.chains is not None and len(gs.chains.planner._cache) == 1  # one layout, then it stopped


@pytest.mark.slow
@pytest.mark.serial
def test_sigterm_during_the_first_warm_up_ends_the_ground_station(tmp_path: Path) -> None:
    """Started with nothing on the bus, it warms its planner up before its token; SIGTERM ends it, exit 0."""
    scn = load_scenario(SCENARIO)
    la = Launch(scn, SCENARIO, tmp_path, f"tcp/127.0.0.1:{free_port()}", "warm", "realtime", 4.0, 60.0)
    try:
        start_router(la)
        gs = la.spawn("ground_station", "ground_station", *la.common()).popen
        log = tmp_path / "logs" / "ground_station.log"
        wait_for_line(log, "planner warming up", 120.0, gs)
        t_term = time.monotonic()
        os.killpg(gs.pid, signal.SIGTERM)
        try:
            code = gs.wait(timeout=20.0)
        except subprocess.TimeoutExpired:
            raise AssertionError("the ground station still runs 20 s after SIGTERM") from None
        assert code == 0, log.read_text()
        print(f"ground station: exit {code} {time.monotonic() - t_term:.2f} s after SIGTERM", file=sys.stderr)
        text = log.read_text()
        assert "stopped by a signal while warming up" in text and "up (" not in text  # no token
    finally:
        stop_all(la)
