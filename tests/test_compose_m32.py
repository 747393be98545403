"""Thirty-two agent containers (docs/mesh.md): corpus scenario plateau_nw_m32 over two hosts, three
agents killed in one `docker kill`.

The scenario's file is generated (`uavrelay compose --hosts 2`), its run cut to ``M32_DURATION_S``
simulated seconds (``UAVRELAY_DURATION``) at ``M32_SPEED`` (default ×1, wall clock), with every
process's lease ``M32_LEASE_MS`` (default 1000, the deployment's); at
t = ``KILL_AT_S`` UAVs 10 (host B), 11 (host A) and 12 (host B) are killed at once. All three must
be declared lost, the topology re-planned without them, the run completed with a whole summary, and
real time held: no late tick, no late report, no missed report but the killed UAVs' own. It
prints what the machine sustained: wall time against simulated time, missed reports, the ground
station's skipped ticks, each router's load. `make test-m32` runs it (marker ``compose``, not part
of `make test-compose`: 37 containers on 2 cores, a few minutes).
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import pytest
from mesh_util import MeshCompose, load_line, require_image, write_mesh_file
from test_compose import unix_s, wait_for_line

pytestmark = pytest.mark.compose

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "corpus" / "plateau_nw_m32.toml"
SPEED = float(os.environ.get("M32_SPEED", "1"))
DURATION_S = float(os.environ.get("M32_DURATION_S", "60"))
KILL_AT_S = 30  # simulated seconds: once the world has logged this tick (the planner is warm by then)
KILLED = ("uav-10", "uav-11", "uav-12")  # none of them lost or joining by the scenario
START_S = 900.0  # wall seconds for 37 containers to start and the world's tick 0 (2 cores)


def test_three_of_thirty_two_agents_killed_at_once(tmp_path: Path) -> None:
    require_image()
    write_mesh_file(SCENARIO, tmp_path / "m32.yml")
    runs = tmp_path / "runs"
    runs.mkdir()
    run = f"m32-{os.getpid()}"
    env = {
        **os.environ,
        "UAVRELAY_RUNS": str(runs),
        "UAVRELAY_RUN": run,
        "UAVRELAY_SPEED": f"{SPEED:g}",
        "UAVRELAY_DURATION": f"{DURATION_S:g}",
        "UAVRELAY_LEASE_MS": os.environ.get("M32_LEASE_MS", "1000"),
    }
    c = MeshCompose(tmp_path / "m32.yml", f"uavrelay-m32-{os.getpid()}", env)
    out = runs / run
    t_up = time.monotonic()
    try:
        c.run("up", "-d", timeout_s=600.0)
        c.collect_ids()
        assert sum(n.startswith("uav-") for n in c.ids) == 32
        wait_for_line(c.ids["world"], "t=0 s ", START_S)
        t_tick0 = time.monotonic()
        wait_for_line(c.ids["world"], f"t={KILL_AT_S} s ", 120.0 + KILL_AT_S / SPEED)
        t0, t1 = c.kill(*KILLED)
        kills = {n: unix_s(c.state(n)["FinishedAt"]) for n in KILLED}
        assert all(t0 - 1.0 <= t <= t1 + 1.0 for t in kills.values()), (t0, kills, t1)
        loads = [load_line(n, c.traffic(n)) for n in ("router-a", "router-b")]
        codes = c.wait_all(DURATION_S / SPEED + 300.0)
        assert codes == {n: (137 if n in KILLED else 0) for n in c.ids}, codes

        s = json.loads((out / "summary.json").read_text())
        for key in ("targets", "events", "reconfigurations", "missed_reports", "solve_ms", "wall_s"):
            assert key in s, key
        assert s["mode"] == "realtime" and s["duration_s"] == DURATION_S and len(s["targets"]) == 6
        lost = {e["uav"]: e for e in s["events"] if e["kind"] == "uav_lost" and not e["scheduled"]}
        assert sorted(lost) == [10, 11, 12], s["events"]  # exactly the three killed, no false loss
        for ev in lost.values():
            assert ev["t"] >= KILL_AT_S and ev["detected_t"] is not None, ev
            assert ev["reconfigured_t"] is not None and ev["reconfigured_t"] - ev["t"] <= 1.0, ev
        # real time held: no late tick, no late report; the only missed reports are the killed UAVs'
        # before the lease ran out (a tick or two each)
        assert s["late_ticks"] == 0 and s["late_reports"] == 0, (s["late_ticks"], s["late_reports"])
        missed = {int(u): r["missed"] for u, r in s["reports_by_uav"].items() if r["missed"]}
        assert set(missed) <= {10, 11, 12} and all(n <= 2 for n in missed.values()), missed
        walls = [w for w in s["events_wall_clock"] if w["kind"] == "uav_lost" and w["uav"] in lost]
        detect = {w["uav"]: w["detected_unix_s"] - kills[f"uav-{w['uav']}"] for w in walls}
        last = max(ev["reconfigured_t"] for ev in lost.values())
        topo = [r for r in s["reconfigurations"] if r["t"] == last and "lost" in r["reason"]]
        assert topo, s["reconfigurations"]
        assert all(not {10, 11, 12} & {int(u) for u in p[1]} for p in topo[-1]["paths"]), topo[-1]
        logs = c.run("logs", "--no-color", "ground-station", check=False)
        skipped = sum(int(n) for n in re.findall(r"fell behind the clock: (\d+) stale ticks", logs))
        print(
            f"\n32 agents over 2 hosts at x{SPEED:g}: {t_tick0 - t_up:.0f} s from `up` to tick 0; "
            f"{DURATION_S:g} s simulated in {s['wall_s']:.1f} s wall (x{DURATION_S / s['wall_s']:.2f}); "
            f"missed reports {s['missed_reports']}; ground station skipped {skipped} ticks; "
            f"kill of 3 detected after {', '.join(f'{d:.3f}' for d in detect.values())} s, re-planned "
            f"at t={last:.0f} s; " + "; ".join(loads)
        )
    finally:
        logs = c.run("logs", "--no-color", check=False, timeout_s=300.0)
        if out.is_dir():
            (out / "compose.log").write_text(logs)
        c.run("down", "-v", "--remove-orphans", check=False, timeout_s=600.0)
