"""`uavrelay run` under a user's faults and signals, all sent from outside to PIDs found in DIR/run.json.

An agent killed before or after the first tick is a lost UAV, the run goes on and exits 0; the
world's death ends the run and only the world is named; SIGTERM, SIGINT and SIGHUP to the launcher
stop every child and leave whole files; the ground station ends on SIGTERM while it warms up.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest
from system_util import CliRun, wait_for_line
from test_recording import sim_times

from uavrelay.messages import Event, Tick, TopologyMsg
from uavrelay.tools.launcher import STOP_WAIT_S

pytestmark = [pytest.mark.slow, pytest.mark.serial]
START_S = 240.0  # wall seconds the processes may take to start (terrain, the ground station's warm-up)
EVERY = ("router", "recorder", "world", "ground_station", "uav1", "uav2", "uav3", "uav4")


@pytest.mark.parametrize(
    ("speed", "duration", "t_kill"), [(1.0, 20.0, 6.0), (5.0, 60.0, 30.0)], ids=["x1", "x5"]
)
def test_agents_killed_before_and_after_the_first_tick_are_lost_uavs_and_the_run_goes_on(
    tmp_path: Path, speed: float, duration: float, t_kill: float
) -> None:
    out = tmp_path / "run"
    flags = ("--mode", "realtime", "--speed", str(speed), "--duration", str(duration))
    with CliRun(out, *flags) as cr:
        pids = cr.run_file(60.0, lambda d: "uav3" in d["pids"])["pids"]
        os.kill(pids["uav3"], signal.SIGKILL)  # just started: long before the first tick
        cr.observe()
        _, first = cr.obs.wait_for(lambda m: isinstance(m, Tick), START_S, "the first tick")
        assert isinstance(first, Tick) and 3 not in first.live
        cr.obs.wait_for(
            lambda m: isinstance(m, Tick) and m.t_s >= t_kill and 2 in m.live,
            120.0,
            f"tick {t_kill} with UAV 2",
        )
        t_kill_wall = time.monotonic()
        os.kill(cr.pids["uav2"], signal.SIGKILL)
        t_det, _ = cr.obs.wait_for(
            lambda m: isinstance(m, Event) and m.kind == "uav_lost_detected" and m.uav == 2,
            10.0,
            "the detection of UAV 2's loss",
        )
        assert t_det - t_kill_wall <= 2.0
        cr.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and 2 not in m.uavs and "lost" in m.reason,
            10.0,
            "a topology without UAV 2",
        )
        assert cr.wait(duration / speed + 60.0) == 0, cr.stderr()
        assert cr.survivors() == []
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == duration  # to its end
    lost = {e["uav"]: e for e in s["events"] if e["kind"] == "uav_lost"}
    assert lost.keys() == {2, 3}, s["events"]
    assert lost[3]["t"] == 0.0 and lost[3]["scheduled"] is False
    assert lost[2]["t"] >= t_kill and lost[2]["scheduled"] is False
    assert lost[2]["detected_t"] is not None and lost[2]["reconfigured_t"] is not None
    said = cr.stdout()
    assert "uav3 (SIGKILL" in said and "UAV 3 is lost" in said and "UAV 2 is lost" in said
    assert "died" not in cr.stderr(), cr.stderr()


def test_the_world_s_death_ends_the_run_and_only_the_world_is_named(tmp_path: Path) -> None:
    out = tmp_path / "run"
    with CliRun(out, "--mode", "realtime") as cr:
        cr.run_file(60.0, lambda d: set(EVERY) <= d["pids"].keys())
        wait_for_line(out / "logs" / "ground_station.log", "warming up", START_S)
        os.kill(cr.pids["world"], signal.SIGKILL)
        assert cr.wait(STOP_WAIT_S + 30.0) == 1
        assert cr.survivors() == []
    err = cr.stderr()
    assert "world (SIGKILL" in err, err
    for name in EVERY:
        if name != "world":
            assert name not in err, err  # the ones it stopped are not named


@pytest.mark.parametrize(
    ("sig", "stage"),
    [(signal.SIGTERM, "running"), (signal.SIGINT, "warm-up"), (signal.SIGHUP, "warm-up")],
    ids=["SIGTERM-running", "SIGINT-warm-up", "SIGHUP-warm-up"],
)
def test_a_stop_signal_to_the_launcher_stops_every_child_and_leaves_whole_files(
    tmp_path: Path, sig: signal.Signals, stage: str
) -> None:
    out = tmp_path / "run"
    with CliRun(out, "--mode", "realtime") as cr:
        if stage == "running":
            cr.observe()
            cr.obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 3.0, START_S, "tick 3")
        else:  # every process started, the ground station in its layout search
            cr.run_file(60.0, lambda d: set(EVERY) <= d["pids"].keys())
            wait_for_line(out / "logs" / "ground_station.log", "warming up", START_S)
        cr.run_file(10.0, lambda d: set(EVERY) <= d["pids"].keys())
        assert sorted(cr.survivors()) == sorted(EVERY)  # all of them, as the signal comes
        t0 = time.monotonic()
        os.kill(cr.popen.pid, sig)
        assert cr.wait(STOP_WAIT_S + 30.0) == 128 + sig
        # every child honoured SIGTERM: none waited for the launcher's SIGKILL after STOP_WAIT_S
        assert time.monotonic() - t0 < STOP_WAIT_S
        assert cr.survivors() == []
    assert f"{sig.name}: stopping every process" in cr.stderr()
    assert not (out / "run.json").exists()
    assert not list(out.glob(".*.tmp"))  # no file left half-written
    if stage == "running":
        s = json.loads((out / "summary.json").read_text())
        assert 3.0 <= s["duration_s"] < 300.0
        times, _ = sim_times(out / "recording.rrd")  # readable to the end: closed with its footer
        assert max(times["world/targets"]) == s["duration_s"]
