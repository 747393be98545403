"""`uavrelay bench acl`: what access control costs one message — round trips through the real router.

Two clients of a router process (``python -m uavrelay.tools.router``) play ping-pong on run keys, as
the world and UAV 1 (tick → state), with access control on (`uavrelay creds`, ``--auth``) and off;
the round-trip time of each message is timed, in alternating blocks so both see the same machine.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.tools.bench.common import summary
from uavrelay.tools.creds import login_file, make_creds, router_flags
from uavrelay.tools.launcher import free_port

RUN = "bench"
PAYLOAD = b"x" * 2048  # about a Tick of paper scenario 1


def _round_trips(creds: Path | None, n: int) -> list[float]:
    """n round trips (s) world → uav1 → world through a fresh router (access control if creds)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "uavrelay.tools.router", "--listen", endpoint, *router_flags(creds)]
    router = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        assert router.stdout is not None
        if router.stdout.readline().strip() != b"ready":
            raise RuntimeError("the router did not start")
        world = Bus(BusConfig(endpoint=endpoint, run=RUN, creds=login_file(creds, "world")))
        uav = Bus(BusConfig(endpoint=endpoint, run=RUN, creds=login_file(creds, "uav1")))
        back = threading.Event()
        keep = [
            uav.session.declare_subscriber(
                keys.tick(RUN), lambda s: uav.session.put(keys.state(RUN, 1), s.payload.to_bytes())
            ),
            world.session.declare_subscriber(keys.state(RUN, 1), lambda _s: back.set()),
        ]
        deadline = time.monotonic() + 60.0  # until both subscriptions have reached the router
        while not back.is_set():
            if time.monotonic() > deadline:
                raise RuntimeError("no round trip within 60 s")
            world.session.put(keys.tick(RUN), PAYLOAD)
            back.wait(0.2)
        out = []
        for i in range(n + 50):  # the first 50 warm the path up
            back.clear()
            t0 = time.perf_counter()
            world.session.put(keys.tick(RUN), PAYLOAD)
            if not back.wait(10.0):
                raise RuntimeError("a round trip was lost")
            if i >= 50:
                out.append(time.perf_counter() - t0)
        keep.clear()
        world.close()
        uav.close()
        return out
    finally:
        router.terminate()
        router.wait(timeout=30)


def run(runs: int = 5, quick: bool = False) -> list[dict[str, Any]]:
    """Round-trip times with and without access control over `runs` alternating blocks."""
    n = 100 if quick else 1000
    on: list[float] = []
    off: list[float] = []
    medians: list[float] = []
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-acl-") as d:
        creds = make_creds(Path(d) / "creds", RUN, [1])
        for _ in range(1 if quick else max(1, runs)):
            a, b = _round_trips(creds, n), _round_trips(None, n)
            on += a
            off += b
            medians.append(float(np.median(a) / np.median(b)))
    ms = 1e3
    return [
        summary("round trip/acl", "rtt_ms", "ms", np.asarray(on) * ms, percentiles=True, messages=len(on)),
        summary(
            "round trip/no-acl", "rtt_ms", "ms", np.asarray(off) * ms, percentiles=True, messages=len(off)
        ),
        summary("access control overhead (block medians)", "ratio", "x", medians),
    ]
