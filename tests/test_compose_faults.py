"""Network faults under docker compose (issue 17): what the system does when links fail, from the host.

Run by `make test-compose` (marker ``compose``), image ``UAVRELAY_IMAGE`` (default uavrelay:latest). Two
short realtime runs of paper scenario 1, each its own compose project, always taken down:

- one run, with the max-flow planner (the ground station is up at once), three faults in turn: an
  agent's container cut off the network for 10 s and put back (lost within its lease, then a join with
  a role again, no restart); the ground station's container killed and started again (it carries on
  from the bus); the router's container killed and started again (every client comes back by itself,
  no UAV is declared lost, the outage is in the summary and the recording). The world is ended by a
  SIGTERM once the test has seen all three.
- one run with one agent on a lossy, slow link: 10 % of its packets dropped both ways (iptables in its
  network namespace, from the host) and 50 ms added each way (a delaying proxy between it and the
  router). It is not declared lost; its late and missed reports are counted; no hard limit is broken.

Every wait is on a log line or a container's end, with a deadline; the only fixed wait is the fault's
own duration (the 10 s the agent is cut off).
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest
from compose_util import (
    DelayProxy,
    Project,
    agent_command,
    docker,
    drop_packets,
    dropped_packets,
    events,
    launcher_login,
    maxflow_scenario,
    need_nsenter,
    service_command,
    tick_lag_s,
    world_command,
)
from test_recording import sim_times

from world.presence import GRACE_S

pytestmark = pytest.mark.compose

START_S = (
    600.0  # wall seconds for the first plan and ticks: images start, the planner warms up (2 loaded cores)
)
CUT_UAV = 3  # the agent cut off the network
CUT_S = 10.0  # wall seconds it stays cut off
LEASE_S = 1.0  # the default transport lease (uavrelay.bus)
TICK_WALL_S = 0.2  # one tick at ×5


def log_time(line: str) -> float:
    """Unix time of a process's log line ('2026-12-18 09:35:28,534 name LEVEL ...', UTC)."""
    stamp = " ".join(line.split()[:2]).replace(",", ".")
    return datetime.fromisoformat(stamp).replace(tzinfo=UTC).timestamp()


def rows_of(run_dir: Path, uav: int) -> list[dict[str, float]]:
    """trajectories.csv rows of one UAV."""
    with (run_dir / "trajectories.csv").open() as fh:
        return [
            {k: float(v) for k, v in r.items()} for r in csv.DictReader(fh) if int(float(r["uav"])) == uav
        ]


def test_cut_off_agent_restarted_ground_station_and_router(tmp_path: Path) -> None:
    speed = 5.0
    run = f"faults-{os.getpid()}"
    mount = maxflow_scenario(tmp_path / "faults")  # the ground station plans at once (no warm-up)
    scn = "/faults/paper_scenario1.toml"
    # the generated file's commands (credentials included: access control is on), the scenario moved
    services: dict[str, Any] = {
        "world": {"command": world_command(run, speed, 3600.0, scn), **mount},  # ended by the test (SIGTERM)
        "ground-station": {"command": service_command("ground-station", run, scn), **mount},
        "recorder": {"command": service_command("recorder", run, scn, out=f"/runs/{run}"), **mount},
        **{f"uav-{u}": {"command": agent_command(run, u, scenario=scn), **mount} for u in range(1, 5)},
    }
    p = Project(f"uavrelay-faults-{os.getpid()}", tmp_path, run, speed, services)
    try:
        p.up()
        p.wait_log("ground-station", "topology v1 ", START_S)  # the station is up and has planned
        t_planned = time.time()
        p.wait_log("world", "t=30 s ", START_S)
        p.wait_log("ground-station", "t=", 60.0, since=t_planned)  # and keeps up with the ticks
        # 1. cut off: lost within its lease, back as a join with a role, the same process
        net = p.network()
        pid = p.state(f"uav-{CUT_UAV}")["Pid"]
        t_cut = time.time()
        docker("network", "disconnect", net, p.ids[f"uav-{CUT_UAV}"])
        p.wait_log("ground-station", f"uav lost {CUT_UAV}", 60.0, since=t_cut)
        time.sleep(max(0.0, t_cut + CUT_S - time.time()))  # the fault's duration, not a wait for an event
        t_back = time.time()
        docker("network", "connect", net, p.ids[f"uav-{CUT_UAV}"])
        p.wait_log("world", f"UAV {CUT_UAV} is back", 30.0, since=t_back)
        p.wait_log("ground-station", f"uav joined {CUT_UAV}", 30.0, since=t_back)
        t_rejoined = time.time()
        assert p.state(f"uav-{CUT_UAV}")["Pid"] == pid  # the same agent process, never restarted
        # 2. the ground station killed and started again: it resumes from the topology the agents hold
        docker("kill", p.ids["ground-station"])
        t_gs = time.time()
        docker("start", p.ids["ground-station"])
        up = p.wait_log("ground-station", "up (topology version", START_S, since=t_gs)
        resumed = p.wait_log("ground-station", "(restart", 30.0, since=t_gs)
        # 3. the router killed and started again
        docker("kill", p.ids["router"])
        t_router = time.time()
        docker("start", p.ids["router"])
        outage = p.wait_log("world", "no router from", 60.0, since=t_router)
        p.wait_log("ground-station", "t=", 60.0, since=time.time())  # the station ticks again
        docker("kill", "-s", "TERM", p.ids["world"])
        codes = p.wait_all(120.0)
        assert codes == dict.fromkeys(codes, 0), codes

        s = json.loads((p.out / "summary.json").read_text())
        lost = events(s, "uav_lost", CUT_UAV)
        joins = events(s, "uav_joins", CUT_UAV)
        assert lost and joins and lost[0]["t"] < joins[0]["t"], s["events"]
        assert not lost[0]["scheduled"] and not joins[0]["scheduled"], s["events"]
        walls: dict[tuple[str, int], dict[str, Any]] = {}
        for w in s["events_wall_clock"]:  # the first of each (a loaded machine may lose a UAV again)
            walls.setdefault((w["kind"], w["uav"]), w)
        noticed = walls[("uav_lost", CUT_UAV)]["noticed_unix_s"] - t_cut
        # within the lease (plus a tick and docker's own delay), unless the world's own link to the router
        # went meanwhile (a loaded machine): then losses wait for the grace after it came back (presence.py)
        held = [
            o["up_unix_s"] + GRACE_S - t_cut for o in s["bus_outages"] if o["down_unix_s"] <= t_cut + LEASE_S
        ]
        allowed = max([LEASE_S, *(h for h in held if h > 0)]) + TICK_WALL_S + 0.8
        assert 0.0 < noticed <= allowed, (noticed, s["bus_outages"])
        returned = walls[("uav_joins", CUT_UAV)]["noticed_unix_s"] - t_back
        assert 0.0 < returned <= 10.0, returned
        assert lost[0]["reconfigured_t"] is not None and joins[0]["reconfigured_t"] is not None, s["events"]
        at_lost = [r for r in s["reconfigurations"] if f"uav lost {CUT_UAV}" in r["reason"]]
        assert at_lost and CUT_UAV not in {u for e in at_lost[0]["paths"] for u in e[1]}, at_lost
        at_join = [r for r in s["reconfigurations"] if f"uav joined {CUT_UAV}" in r["reason"]]
        roles = {int(u) for e in at_join[0]["paths"] + at_join[0]["pending"] for u in e[1]}
        assert CUT_UAV in roles, at_join[0]
        # its physics goes on from where the world had it: held there while unheard, back at a hover
        rows = rows_of(p.out, CUT_UAV)
        before = [r for r in rows if r["t_s"] < lost[0]["t"]][-1]
        first = next(r for r in rows if r["t_s"] >= joins[0]["t"])
        assert first["t_s"] == joins[0]["t"] and (first["vx_mps"], first["vy_mps"], first["vz_mps"]) == (
            0,
            0,
            0,
        )
        moved = math.dist(
            [before[k] for k in ("x_m", "y_m", "z_m")], [first[k] for k in ("x_m", "y_m", "z_m")]
        )
        assert moved <= 1.0 * 26.9 + 1e-6, (before, first)  # at most the one step applied before the loss
        # the ground station: the next version, at once, from the held chains; it plans again once warm
        gs_versions = [r["version"] for r in s["reconfigurations"]]
        assert gs_versions == sorted(gs_versions) and len(set(gs_versions)) == len(gs_versions), gs_versions
        i = next(i for i, r in enumerate(s["reconfigurations"]) if r["reason"].startswith("restart"))
        assert gs_versions[i] == gs_versions[i - 1] + 1, s["reconfigurations"]
        assert 0.0 <= log_time(resumed) - log_time(up) <= 5.0, (up, resumed)  # from the held chains, at once
        # the router: one outage, no UAV declared lost because of it, every process back
        out = next(o for o in s["bus_outages"] if o["down_unix_s"] >= t_router - 1.0)
        assert out["wall_s"] < 30.0, out
        held_until = out["end_t"] + GRACE_S * speed + 1.0  # the grace after the world's router is back
        # (the scenario's own loss of UAV 4 at t = 120 s may fall in the window: it is not the outage's)
        scheduled = {e["uav"] for e in s["events"] if e["kind"] == "uav_lost" and e["scheduled"]}
        at_outage = [
            e
            for e in s["events"]
            if e["kind"] == "uav_lost" and not e["scheduled"] and out["t"] <= e["t"] <= held_until
        ]
        assert not at_outage, s["events"]
        # after the station's restart plan, which the test saw before it killed the router (same tick maybe)
        acted = [
            r
            for r in s["reconfigurations"]
            if out["t"] <= r["t"] <= held_until
            and r["version"] > gs_versions[i]
            and {int(u) for m in re.findall(r"uav lost ([\d,]+)", r["reason"]) for u in m.split(",")}
            - scheduled
        ]
        assert not acted, acted
        times, static = sim_times(p.out / "recording.rrd")
        assert {"world/terrain", "world/base"} <= static
        assert out["end_t"] in times["world/event"]  # the world's bus_outage event, logged by the recorder
        assert max(times["world/targets"]) >= out["end_t"]
        print(
            f"\ncut off UAV {CUT_UAV}: lost {noticed:.2f} s after the cut, back {returned:.2f} s after the "
            f"reconnect (join at t={joins[0]['t']:.0f} s, re-planned {t_rejoined - t_back:.1f} s wall); "
            f"ground station restarted: up {log_time(up) - t_gs:.1f} s after its start, resumed "
            f"{log_time(resumed) - log_time(up):.2f} s after; router outage {out['wall_s']:.2f} s wall "
            f"(t={out['t']:.0f}..{out['end_t']:.0f} s): {outage.strip()!r}; missed reports "
            f"{s['missed_reports']}, late {s['late_reports']}"
        )
    finally:
        p.down()


def test_lossy_slow_link_of_one_agent(tmp_path: Path) -> None:
    need_nsenter()
    speed, uav, lease_ms, delay_s, loss = 10.0, 2, 10000, 0.05, 0.1
    run = f"lossy-{os.getpid()}"
    name = f"uavrelay-lossy-{os.getpid()}"
    holder: dict[str, Project] = {}
    proxy = DelayProxy(lambda: (holder["p"].ip("router"), 7447), delay_s)
    endpoint = f"tcp/proxyhost:{proxy.port}"
    services = {  # the generated file's commands, credentials and access control included
        "router": {"command": service_command("router", run, lease_ms=str(lease_ms))},  # the agent's wait
        "world": {"command": world_command(run, speed, 120.0)},
        f"uav-{uav}": {
            "command": agent_command(run, uav, "--lease-ms", str(lease_ms), endpoint=endpoint),
            "extra_hosts": ["proxyhost:host-gateway"],
        },
    }
    p = holder["p"] = Project(name, tmp_path, run, speed, services)
    try:
        p.up()
        drop_packets(p.pid(f"uav-{uav}"), loss)
        p.wait_log("world", "t=0 s ", START_S)
        direct, proxied = f"tcp/{p.ip('router')}:7447", f"tcp/127.0.0.1:{proxy.port}"
        lag = tick_lag_s(direct, proxied, run, launcher_login(p, tmp_path))
        p.wait_log("world", "t=90 s ", 60.0)
        dropped = dropped_packets(p.pid(f"uav-{uav}"))  # while its network namespace exists
        codes = p.wait_all(120.0)
        assert codes == dict.fromkeys(codes, 0), codes
        s = json.loads((p.out / "summary.json").read_text())
        assert not events(s, "uav_lost", uav), s["events"]
        # the world's ticks through the proxy come the proxy's delay after the same ticks straight from the
        # router (one way out of it; the median of ten, less 10 % for the two sessions' scheduling jitter)
        assert lag >= 0.9 * delay_s, lag
        assert proxy.connections >= 2, proxy.connections  # the agent's and the probe's
        assert dropped["INPUT"] > 0 and dropped["OUTPUT"] > 0, dropped
        assert max(s["hard_violations"].values()) <= 1e-6, s["hard_violations"]
        own = s["reports_by_uav"].get(str(uav), {})
        assert own.get("missed", 0) + own.get("late", 0) > 0, s["reports_by_uav"]  # the link shows, counted
        print(
            f"\nlossy link of UAV {uav}: ticks {lag * 1e3:.0f} ms later through the proxy, drops {dropped}, "
            f"longest silence {proxy.max_gap_s:.2f} s, reports missed / late by UAV "
            f"{s['reports_by_uav']}, breaches {s['command_breaches']['by_uav']}"
        )
    finally:
        p.down()
        proxy.close()
