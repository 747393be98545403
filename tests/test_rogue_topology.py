"""A rogue topology publisher, in lockstep through `uavrelay run`: it steers the UAVs without access
control and changes nothing with it.

The rogue is a raw Zenoh session of the test (not our Bus). It forges, for every genuine topology
the ground station publishes, a copy of the same version with every relay chain reversed (the
agents hold the last copy of a version they receive, and the forgery comes after the genuine one). Access
control off (``--no-acl``), it connects without credentials, the world and the agents adopt the
forgery and the trajectories differ from a clean run's. Access control on, it holds UAV 3's own
credentials (a compromised agent), its forgeries are dropped at the router — a raw subscriber with the
recorder's identity sees the genuine topologies and none of them — and the trajectories are bit for
bit those of the clean run.
"""

from __future__ import annotations

import dataclasses
import json
import queue
import threading
from pathlib import Path
from typing import Any

import zenoh
from system_util import CliRun
from test_acl import raw_config

from uavrelay import keys
from uavrelay.messages import TopologyMsg, decode

DURATION_S = "30"
FORGED = "forged"  # the reason of a forgery


def login(creds: str | None, role: str) -> tuple[str, str] | None:
    """A role's (user, password) from the run's creds folder (None with access control off)."""
    if creds is None:
        return None
    data = json.loads((Path(creds) / role / "login.json").read_text())
    return data["user"], data["password"]


def run(out: Path, *flags: str, rogue: bool) -> dict[str, Any]:
    """One lockstep run of paper scenario 1 through the CLI; what the rogue and the observer saw."""
    seen: dict[str, Any] = {"forged": 0, "observed": queue.Queue()}
    with CliRun(
        out, "--mode", "lockstep", "--duration", DURATION_S, "--no-recording", "--quiet", *flags
    ) as cr:
        data = cr.run_file(60.0, lambda d: "router" in d["pids"])
        if data["creds"] is not None:  # the run's own credentials, private to the user
            assert Path(data["creds"]).stat().st_mode & 0o777 == 0o700
        sessions: list[zenoh.Session] = []
        keep: list[Any] = []
        try:
            if data["creds"] is not None:  # an observer with the recorder's identity
                obs = zenoh.open(raw_config(data["endpoint"], login(data["creds"], "recorder")))
                sessions.append(obs)
                keep.append(obs.declare_subscriber(keys.topology(data["run"]), seen["observed"].put))
            if rogue:
                s = zenoh.open(raw_config(data["endpoint"], login(data["creds"], "uav3")))
                sessions.append(s)
                lock = threading.Lock()

                def forge(sample: zenoh.Sample) -> None:
                    top = decode(sample.payload.to_bytes(), TopologyMsg)
                    if not isinstance(top, TopologyMsg) or top.reason == FORGED:
                        return
                    paths = [[p[0], list(p[1])[::-1], p[2]] for p in top.paths]
                    fake = dataclasses.replace(top, reason=FORGED, paths=paths, pending=[])
                    s.put(keys.topology(data["run"]), fake.encode())
                    with lock:
                        seen["forged"] += 1

                keep.append(s.declare_subscriber(keys.topology(data["run"]), forge))
            assert cr.wait(600.0) == 0, cr.stderr()
        finally:
            keep.clear()
            for s in sessions:
                s.close()
    assert not (out / "creds").exists()  # deleted at the end of the run
    seen["trajectories"] = (out / "trajectories.csv").read_bytes()
    return seen


def received(observed: queue.Queue[zenoh.Sample]) -> list[tuple[int, str]]:
    """(version, reason) of the topologies a raw subscriber received."""
    out = []
    while not observed.empty():
        top = decode(observed.get().payload.to_bytes(), TopologyMsg)
        assert isinstance(top, TopologyMsg)
        out.append((top.version, top.reason))
    return out


def test_a_rogue_topology_publisher_steers_the_uavs_only_without_access_control(tmp_path: Path) -> None:
    clean = run(tmp_path / "clean", rogue=False)
    guarded = run(tmp_path / "guarded", rogue=True)
    open_bus = run(tmp_path / "open", "--no-acl", rogue=True)
    assert guarded["forged"] >= 1 and open_bus["forged"] >= 1  # the rogue did forge, both times
    assert guarded["trajectories"] == clean["trajectories"]  # bit for bit
    assert open_bus["trajectories"] != clean["trajectories"]  # the control: a forgery does steer
    seen = received(guarded["observed"])
    assert seen and all(reason != FORGED for _, reason in seen), seen  # genuine ones, no forgery
    assert len({v for v, _ in seen}) == len(seen), seen  # each version once
