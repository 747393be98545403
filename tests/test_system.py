"""Process tests: the real router, world, ground station and agents over Zenoh on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from system_util import START_S, SystemRun

from uavrelay import keys
from uavrelay.messages import Event, Tick, TopologyMsg
from uavrelay.tools.diagnose import diagnose
from uavrelay.tools.launcher import run as launch_run

pytestmark = pytest.mark.slow
TIMING_KEYS = ("wall_s", "solve_ms", "step_ms_p50", "timers_ms", "events_wall_clock")


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


# Lockstep is bit for bit while no tick closes at its deadline (a tick closed without a report or the
# ground station's acknowledgement goes on without it). The scenario's 5 s guards against a frozen
# process; on a loaded machine the station's reconfiguration (1.1 s of wall time at t = 60 s, quiet) can take
# longer, so this test runs the scenario with a deadline no healthy run reaches.
DEADLINE_S = 120.0


def test_lockstep_runs_are_identical(tmp_path: Path) -> None:
    text = Path("scenarios/paper_scenario1.toml").read_text()
    assert "lockstep_deadline_s = 5.0" in text
    scenario = tmp_path / "paper_scenario1.toml"
    scenario.write_text(text.replace("lockstep_deadline_s = 5.0", f"lockstep_deadline_s = {DEADLINE_S}"))
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert launch_run(scenario, out, "lockstep", None, 130.0, quiet=True) == 0
        s = _summary(out)
        assert (s["missed_reports"], s["missed_acks"]) == (0, 0), name
        runs.append(
            ({k: v for k, v in s.items() if k not in TIMING_KEYS}, (out / "trajectories.csv").read_text())
        )
    assert runs[0][1] == runs[1][1], "trajectories differ"
    assert runs[0][0] == runs[1][0], "summaries differ"
    s = runs[0][0]
    lost = [e for e in s["events"] if e["kind"] == "uav_lost"]
    assert lost and lost[0]["uav"] == 4 and lost[0]["t"] == 120.0
    assert lost[0]["detected_t"] == 120.0 and lost[0]["reconfigured_t"] == 120.0  # within one tick
    assert s["hard_violations"] == {
        "speed_mps": pytest.approx(0, abs=1e-6),
        "accel_mps2": pytest.approx(0, abs=1e-6),
    }
    # the outage diagnosis counts the same service as the world's metric
    why = diagnose(tmp_path / "a", scenario)["targets"]
    for name, t in s["targets"].items():
        if t["first_served_t"] is None:
            continue
        ticks = why[name]["ticks"]
        assert ticks["served"] / sum(ticks.values()) == pytest.approx(t["served_fraction_since_first"])


@pytest.mark.parametrize("name", ["paper_scenario1", "paper_scenario2"])
def test_the_paper_scenarios_meet_the_service_goals(tmp_path: Path, name: str) -> None:
    """Issue 5 at the scenario's seed, lockstep, 300 s: every target served, ≥ 90 % after first service,
    first service within 1.5× the straight flight, no hard violation, the loss / join handled."""
    out = tmp_path / name
    assert (
        launch_run(Path(f"scenarios/{name}.toml"), out, "lockstep", None, None, quiet=True, recording=False)
        == 0
    )
    s = _summary(out)
    for target, t in s["targets"].items():
        assert t["first_served_t"] is not None, target
        assert t["served_fraction_since_first"] >= 0.9, (target, t)
        assert t["first_served_t"] <= 1.5 * t["straight_flight_s"], (target, t)
    assert max(s["hard_violations"].values()) <= 1e-6
    (ev,) = s["events"]
    assert ev["uav"] == 4 and ev["t"] == 120.0
    assert ev["detected_t"] == 120.0 and ev["reconfigured_t"] == 120.0  # within one tick
    assert all(o is not None and o <= 60.0 for o in ev["outage_s"]), ev
    if ev["kind"] == "uav_joins":  # the joining UAV has a role in the topology made at its join
        (at_join,) = [r for r in s["reconfigurations"] if r["t"] == 120.0]
        roles = {int(u) for e in at_join["paths"] + at_join["pending"] for u in e[1]}
        assert 4 in roles, at_join
    else:
        assert ev["kind"] == "uav_lost"


@pytest.mark.serial
def test_sigstop_of_an_agent_is_declared_lost_by_the_lease(tmp_path: Path) -> None:
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=40.0) as sr:
        sr.obs.wait_for(
            lambda m: isinstance(m, Tick) and m.t_s >= 12.0 and 3 in m.live, START_S, "tick 12 with UAV 3"
        )
        pid = sr.launch.procs["uav3"].popen.pid
        t_stop = time.monotonic()
        os.killpg(pid, signal.SIGSTOP)
        try:
            t_det, _ = sr.obs.wait_for(
                lambda m: isinstance(m, Event) and m.kind == "uav_lost_detected" and m.uav == 3,
                10.0,
                "UAV 3 declared lost",
            )
            assert t_det - t_stop <= 3.0  # lease 1 s (+ one realtime tick to notice)
        finally:
            os.killpg(pid, signal.SIGKILL)
        assert sr.wait_exit("world", 60.0) == 0


@pytest.mark.serial
def test_garbage_on_every_key_crashes_nothing(tmp_path: Path) -> None:
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=30.0) as sr:
        sr.obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 4.0, START_S, "tick 4")
        run = sr.launch.run_id
        targets = [
            keys.tick(run),
            keys.event(run),
            keys.gs_event(run),
            keys.launcher_event(run),
            keys.topology(run),
            keys.gs_ack(run),
            *(keys.state(run, u) for u in range(1, 5)),
        ]
        assert sr.bus is not None
        for key in targets:
            for junk in (b"", b"\xff\x00garbage", b"\x93\x01\x02\x03", b'{"v": 1}', bytes(range(256))):
                sr.bus.session.put(key, junk)
        assert sr.wait_exit("world", 60.0) == 0
        for name in ("ground_station", "uav1", "uav2", "uav3", "uav4"):
            assert sr.wait_exit(name, 20.0) == 0, name
    assert _summary(tmp_path)["dropped_messages"] > 0


def _chains(m: TopologyMsg) -> tuple[set[tuple[int, tuple[int, ...]]], set[tuple[int, tuple[int, ...]]]]:
    """The routed and the pending chains of a topology, as (target, UAV ids) keys."""
    routed = {(int(e[0]), tuple(int(u) for u in e[1])) for e in m.paths}
    return routed, {(int(e[0]), tuple(int(u) for u in e[1])) for e in m.pending}


@pytest.mark.serial
def test_a_restarted_ground_station_carries_on_from_the_bus(tmp_path: Path) -> None:
    """kill -9 of the ground station, then a new one: within 5 s of its start it publishes the chains and
    slots the agents hold (next version, "resumed"), then plans again once its planner is warm. The run
    lasts until the test has seen both (it ends it with a SIGTERM to the world), whatever the CPU."""
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=7200.0) as sr:
        sr.obs.wait_for(lambda m: isinstance(m, TopologyMsg), START_S, "the first topology")
        _, at_kill = sr.obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 10.0, START_S, "tick 10")
        assert isinstance(at_kill, Tick)
        os.killpg(sr.launch.procs["ground_station"].popen.pid, signal.SIGKILL)
        sr.launch.procs["ground_station"].popen.wait(timeout=10)
        t_start = time.monotonic()
        sr.launch.spawn("ground_station", "ground_station", *sr.launch.common())
        t_first, first = sr.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and m.t_s > at_kill.t_s,
            START_S,
            "a topology from the restarted ground station",
        )
        assert isinstance(first, TopologyMsg)
        print(f"restarted ground station: first topology {t_first - t_start:.2f} s after its start")
        assert t_first - t_start <= 5.0, f"first topology {t_first - t_start:.1f} s after the start"
        assert first.reason.startswith("resumed"), first.reason
        # it goes on from the newest topology the agents hold: next version, same chains and slots
        _, held = sr.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and m.version == first.version - 1, 1.0, "the held topology"
        )
        assert isinstance(held, TopologyMsg) and held.t_s <= at_kill.t_s
        assert _chains(first) == _chains(held) and any(_chains(held)) and first.slots == held.slots
        _, plan = sr.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and "restart" in m.reason,
            START_S,
            "the restarted ground station's first plan (its planner warm)",
        )
        assert isinstance(plan, TopologyMsg) and plan.version > first.version
        sr.launch.kill("world", signal.SIGTERM)  # the world ends the run: a final tick at the current time
        assert sr.wait_exit("world", 60.0) == 0
        for name in ("ground_station", "uav1", "uav2", "uav3", "uav4"):
            assert sr.wait_exit(name, 20.0) == 0, name
    assert _summary(tmp_path)["duration_s"] < 7200.0
