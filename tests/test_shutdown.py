"""SIGTERM (what `docker compose stop` and Ctrl-C under compose send): every process ends cleanly, exit 0."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest
from system_util import ROOT, Observed
from test_recording import sim_times

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.messages import Tick
from uavrelay.scenario import load_scenario
from uavrelay.tools.launcher import Launch, free_port, start_router, stop_all

pytestmark = [pytest.mark.slow, pytest.mark.serial]


def test_sigterm_stops_every_process_with_exit_0_and_complete_files(tmp_path: Path) -> None:
    path = ROOT / "scenarios" / "paper_scenario1.toml"
    la = Launch(
        load_scenario(path), path, tmp_path, f"tcp/127.0.0.1:{free_port()}", "term", "realtime", 4.0, 60.0
    )
    obs = Observed()
    bus = None
    try:
        start_router(la)
        bus = Bus(BusConfig(endpoint=la.endpoint, run=la.run_id))
        bus.subscribe(keys.tick(la.run_id), Tick, lambda m, _k: obs.items.put((0.0, m)))
        la.spawn("recorder", "uavrelay.tools.recorder", *la.common(), "--out", str(tmp_path))
        flags = ["--out", str(tmp_path), "--mode", "realtime", "--speed", "4", "--wait-recorder"]
        la.spawn("world", "world", *la.common(), *flags)
        la.spawn("ground_station", "ground_station", *la.common())
        for u in (1, 2, 3, 4):
            la.spawn(f"uav{u}", "agents", *la.common(), "--uav", str(u))
        obs.wait_for(lambda m: isinstance(m, Tick) and m.t_s >= 8.0, 120.0, "tick 8")
        # agents first: signalled after the world, an agent may end on the world's final tick instead
        names = sorted((n for n in la.procs if n != "router"), key=lambda n: (not n.startswith("uav"), n))
        for n in names:
            os.killpg(la.procs[n].popen.pid, signal.SIGTERM)
        codes = {}
        for n in names:
            try:
                codes[n] = la.procs[n].popen.wait(timeout=20.0)
            except Exception as exc:
                raise AssertionError(f"{n} still running 20 s after SIGTERM") from exc
        assert codes == dict.fromkeys(names, 0), codes
        os.killpg(la.procs["router"].popen.pid, signal.SIGTERM)
        assert la.procs["router"].popen.wait(timeout=20.0) == 0
    finally:
        if bus is not None:
            bus.close()
        stop_all(la)
    for n in ("world", "ground_station", "uav1"):
        assert "stopped by a signal" in (tmp_path / "logs" / f"{n}.log").read_text(), n
    s = json.loads((tmp_path / "summary.json").read_text())
    assert 8.0 <= s["duration_s"] < 60.0  # the world ended the run early, at the tick of the signal
    for name in ("trajectories.csv", "losses.csv", "costs.csv"):
        assert (tmp_path / name).stat().st_size > 0, name
    times, static = sim_times(tmp_path / "recording.rrd")  # readable to the end: the file was closed
    assert {"world/terrain", "world/base"} <= static
    assert max(times["world/targets"]) == s["duration_s"]  # the world's final tick is in the recording
