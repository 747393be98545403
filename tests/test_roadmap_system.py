"""The roadmap planner through the processes (lockstep, a small corpus scenario): interim rule, service.

The scenario is scenarios/corpus/ridges_ne_m4.toml (4 UAVs, 2 targets needing 2 relays each, UAV 1 lost
at 200 s) with ``reconfiguration.planner = "roadmap"``; the cache of static losses is a fresh folder
($UAVRELAY_ROADMAP_CACHE), so the first start is cold and the ground station warms up beside the ticks.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from system_util import ROOT, START_S, SystemRun

from uavrelay.messages import Tick, TopologyMsg
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench.service_corpus import planner_figures, with_roadmap

CORPUS = ROOT / "scenarios" / "corpus" / "ridges_ne_m4.toml"


@pytest.fixture
def roadmap_toml(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The corpus scenario with the roadmap planner, and an empty cache folder for its processes."""
    monkeypatch.setenv("UAVRELAY_ROADMAP_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "ridges_ne_m4_roadmap.toml"
    path.write_text(with_roadmap(CORPUS.read_text()))
    return path


@pytest.mark.serial
def test_a_cold_roadmap_station_holds_the_fleet_then_plans(roadmap_toml: Path, tmp_path: Path) -> None:
    scn = load_scenario(roadmap_toml)
    site = build_world(scn).site
    # real time at 5× (150 s of scenario in 30 s): the cold warm-up (seconds) ends well inside the run
    with SystemRun(str(roadmap_toml), tmp_path / "run", mode="realtime", speed=5.0, duration=150.0) as run:
        _, first = run.obs.wait_for(lambda m: isinstance(m, TopologyMsg), START_S, "the first topology")
        assert isinstance(first, TopologyMsg)
        _, planned = run.obs.wait_for(
            lambda m: isinstance(m, TopologyMsg) and "roadmap: relays" in m.reason, START_S, "the first plan"
        )
        assert isinstance(planned, TopologyMsg)
        assert run.wait_exit("world", START_S) == 0
        ticks = [m for _, m in run.obs.seen if isinstance(m, Tick)]
    if "interim" in first.reason:  # the static losses took longer than the first tick: the interim rule
        assert first.k == 0 and not first.paths
        assert sorted(int(u) for u in first.slots) == sorted(first.uavs)
        for s in first.slots.values():  # each UAV holds at a safe height
            ground = float(site.height_bilinear_enu(np.array([s[0]]), np.array([s[1]]))[0])
            assert s[2] >= ground + scn.airspace.clearance_m
    else:
        assert "roadmap: relays" in first.reason
    # no agent goes more than 2 ticks without instructions: a topology is in force from tick 0 on
    assert ticks and all(t.topology_version >= 1 for t in ticks if t.k >= 1)
    relays, fewest = planner_figures({"reconfigurations": [{"reason": planned.reason}]})
    assert relays is not None and fewest is not None
    assert all(f is not None and r <= f + 1 for r, f in zip(relays, fewest, strict=True))
    assert set(planned.slots) >= {str(u) for c in [*planned.paths] for u in c[1]}


def test_a_short_corpus_case_serves_its_targets_and_re_serves_after_the_loss(
    roadmap_toml: Path, tmp_path: Path
) -> None:
    # the user's way to fill the cache: the placement bound; the station then plans before tick 0
    bound = [
        sys.executable,
        "-m",
        "uavrelay.tools.cli",
        "bound",
        str(roadmap_toml),
        "--cache",
        str(tmp_path / "cache"),
    ]
    subprocess.run(bound, check=True, timeout=600, capture_output=True)
    assert list((tmp_path / "cache").glob("roadmap-*.npz"))
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "uavrelay.tools.cli", "run", str(roadmap_toml), "--out", str(out)]
    cmd += ["--mode", "lockstep", "--duration", "400", "--no-recording", "--quiet"]
    subprocess.run(cmd, check=True, timeout=900)
    summ = json.loads((out / "summary.json").read_text())
    assert "roadmap: relays" in summ["reconfigurations"][0]["reason"]  # planned at tick 0: warm cache
    targets = summ["targets"]
    for name, t in targets.items():
        assert t["first_served_t"] is not None, f"{name} never served"
        assert t["first_served_t"] <= 2.0 * t["straight_flight_s"], name
    assert targets["T2"]["served_fraction_since_first"] >= 0.8
    (loss,) = [e for e in summ["events"] if e["kind"] == "uav_lost"]
    assert max(loss["outage_s"]) <= 200.0  # the remaining 3 UAVs serve both targets again
    relays, fewest = planner_figures(summ)
    assert relays is not None and fewest is not None
    assert all(f is not None and r <= f + 1 for r, f in zip(relays, fewest, strict=True))
