"""The scale bench's pieces and the 32-UAV corpus scenario through the launcher.

The fleets are cut from one corpus scenario (its first M UAVs and their events); `uavrelay bench
scale --quick` measures one small fleet through the launcher and `uavrelay report` pivots it by fleet
size; the router counts the bus traffic itself when asked; the 32-UAV, 6-target scenario runs its
first 20 simulated seconds in lockstep as processes with every UAV up and every report in.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from system_util import ROOT

from uavrelay.bus import Bus, BusConfig
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench.scale import SOURCE, fleet_text
from uavrelay.tools.bus_count import ENV, kind_of
from uavrelay.tools.cli import main
from uavrelay.tools.launcher import free_port
from uavrelay.tools.launcher import run as launch_run


@pytest.mark.parametrize("m", [4, 16, 32])
def test_a_fleet_keeps_the_first_uavs_and_only_their_events(tmp_path: Path, m: int) -> None:
    whole = load_scenario(SOURCE)
    path = tmp_path / "fleet.toml"
    path.write_text(fleet_text(SOURCE.read_text(), m))
    part = load_scenario(path)
    assert [u.id for u in part.uavs] == [u.id for u in whole.uavs][:m]
    assert [(e.kind, e.uav, e.t_s) for e in part.events] == [
        (e.kind, e.uav, e.t_s) for e in whole.events if e.uav in {u.id for u in part.uavs}
    ]
    assert part.targets == whole.targets and part.duration_s == whole.duration_s
    with pytest.raises(ValueError, match="fewer than 40"):
        fleet_text(SOURCE.read_text(), 40)


def test_the_router_counts_the_puts_it_routes(tmp_path: Path) -> None:
    out = tmp_path / "counts.json"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = dict(os.environ, **{ENV: str(out)})
    cmd = [sys.executable, "-m", "uavrelay.tools.router", "--listen", endpoint]
    router = subprocess.Popen(cmd, stdout=subprocess.PIPE, env=env, cwd=ROOT)
    try:
        assert router.stdout is not None and router.stdout.readline().strip() == b"ready"
        bus = Bus(BusConfig(endpoint=endpoint, run="count"))
        try:
            for _ in range(50):
                bus.session.put("uavrelay/v1/count/uav/3/state", b"x" * 100)
            deadline = time.monotonic() + 30.0
            while True:  # the counter writes its file every half second
                got = json.loads(out.read_text()) if out.is_file() else {}
                if got.get("messages", 0) >= 50 or time.monotonic() > deadline:
                    break
                time.sleep(0.1)
        finally:
            bus.close()
    finally:
        router.terminate()
        router.wait(timeout=30.0)
    assert got["messages"] == 50 and got["bytes"] == 5000, got
    assert got["by_kind"] == {"uav/state": {"messages": 50, "bytes": 5000}}
    assert "admin space has no counters" in got["method"]
    assert kind_of("uavrelay/v1/r/world/tick") == "world/tick"


@pytest.mark.slow
@pytest.mark.serial
def test_the_scale_bench_measures_a_fleet_and_the_report_pivots_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results"
    assert main(["bench", "scale", "--json", "--quick", "--out", str(results / "scale.json")]) == 0
    rep = json.loads(capsys.readouterr().out)
    rows = {(r["case"], r["metric"]): r for r in rep["results"]}
    for mode in ("lockstep", "realtime x1"):
        case = f"M=4/{mode}"
        assert rows[(case, "wall_per_sim_s")]["median"] > 0
        assert rows[(f"{case}/agent", "cpu_cores")]["processes"] == 4
        for kind in ("world", "ground_station", "recorder", "router"):
            assert rows[(f"{case}/{kind}", "cpu_cores")]["median"] > 0
            assert rows[(f"{case}/{kind}", "peak_rss_mb")]["median"] > 10
        assert rows[(f"{case}/bus", "messages_per_sim_s")]["median"] > 4  # a tick and 4 reports a second
        step, cpu = rows[(f"{case}/agent step", "p50_ms")], rows[(f"{case}/agent step_cpu", "p50_ms")]
        assert cpu["median"] > 0 and step["median"] > 0
        assert rows[(case, "unscheduled_losses")]["median"] == 0
    assert rows[("M=4/realtime x1", "wall_per_sim_s")]["median"] == pytest.approx(1.0, rel=0.05)
    page = tmp_path / "results.md"
    assert main(["report", "--results", str(results), "--out", str(page)]) == 0
    text = page.read_text()
    assert rep["cpu"] in text and "**lockstep**" in text and "**realtime**" in text
    line = next(x for x in text.splitlines() if x.startswith("| M=4/lockstep |"))
    assert f"{rows[('M=4/lockstep', 'wall_per_sim_s')]['median']:.3g}" in line


@pytest.mark.slow
def test_the_32_uav_corpus_scenario_runs_in_lockstep_as_processes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    scn = ROOT / "scenarios" / "corpus" / "plateau_nw_m32.toml"
    assert launch_run(scn, out, "lockstep", None, 20.0, quiet=True, recording=False) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == 20.0 and len(s["targets"]) == 6
    assert s["missed_reports"] == 0 and s["late_reports"] == 0 and s["dropped_messages"] == 0
    assert [e for e in s["events"] if e.get("scheduled") is False] == []
    rows = (out / "trajectories.csv").read_text().splitlines()[1:]
    assert {int(float(r.split(",")[1])) for r in rows} == set(range(1, 29))  # 28 start at t = 0
    assert s["timers_ms"]["step_cpu"]["p50"] > 0
