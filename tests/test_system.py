"""Process tests: the real router, world, ground station and agents over Zenoh on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from system_util import SystemRun

from uavrelay import keys
from uavrelay.diagnose import diagnose
from uavrelay.launcher import run as launch_run
from uavrelay.messages import Event, Tick, TopologyMsg

pytestmark = pytest.mark.slow
TIMING_KEYS = ("wall_s", "solve_ms", "step_ms_p50", "events_wall_clock")


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_lockstep_runs_are_identical(tmp_path: Path) -> None:
    runs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert (
            launch_run(Path("scenarios/paper_scenario1.toml"), out, "lockstep", None, 130.0, quiet=True) == 0
        )
        s = _summary(out)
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
    why = diagnose(tmp_path / "a", Path("scenarios/paper_scenario1.toml"))["targets"]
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


def test_sigstop_of_an_agent_is_declared_lost_by_the_lease(tmp_path: Path) -> None:
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=40.0) as sr:
        sr.obs.wait_for(
            lambda m: isinstance(m, Tick) and m.t_s >= 12.0 and 3 in m.live, 60.0, "tick 12 with UAV 3"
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


def test_garbage_on_every_key_crashes_nothing(tmp_path: Path) -> None:
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=30.0) as sr:
        sr.obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 4.0, 60.0, "tick 4")
        run = sr.launch.run_id
        targets = [
            keys.tick(run),
            keys.event(run),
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


def test_a_restarted_ground_station_carries_on_from_the_bus(tmp_path: Path) -> None:
    with SystemRun("paper_scenario1.toml", tmp_path, mode="realtime", speed=4.0, duration=60.0) as sr:
        _, first = sr.obs.wait_for(lambda m: isinstance(m, TopologyMsg), 60.0, "the first topology")
        sr.obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 10.0, 60.0, "tick 10")
        os.killpg(sr.launch.procs["ground_station"].popen.pid, signal.SIGKILL)
        sr.launch.procs["ground_station"].popen.wait(timeout=10)
        sr.launch.spawn("ground_station", "ground_station", *sr.launch.common())
        # the new one asks the agents for the topology they hold and goes on from its version
        _, nxt = sr.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and m.t_s > 10.0,
            60.0,
            "a topology from the restarted ground station",
        )
        assert isinstance(first, TopologyMsg) and isinstance(nxt, TopologyMsg)
        assert nxt.version > first.version
        assert sr.wait_exit("world", 60.0) == 0
