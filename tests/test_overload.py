"""Graceful overload in real time: agents starved of CPU are late, skip to the newest tick, and are not lost.

`uavrelay run` (a subprocess of its own, realtime ×SPEED) runs paper scenario 1; once it ticks, the
test lowers the priority of every agent from outside (nice 19 for its main thread, the one that steps
the MPC, and for its POSIX session's scheduling group; Zenoh's threads, which keep its liveliness token,
keep nice 0 inside it) and starts a CPU hog:
``HOG_PER_CORE`` busy-loop processes per core, each pinned to its core with sched_setaffinity. The agents then
cannot keep up with the clock. The world must count their late reports, each agent must skip to the
newest tick (its log says how many stale ticks it skipped) instead of working through a backlog,
and no UAV may be declared lost: a slow agent's token stays up. The hog processes are ended by PID.
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from system_util import CliRun

from uavrelay.messages import Event, Tick

pytestmark = [pytest.mark.slow, pytest.mark.serial]
START_S = 240.0  # wall seconds the processes may take to start (terrain, the ground station's warm-up)
SPEED = 10.0  # realtime ×10: a tick every 0.1 s of wall time
DURATION_S = 60.0
HOG_FROM_S, HOG_UNTIL_S = 10.0, 40.0  # simulated seconds between which the hog runs
GROUP_NICE = 10
AGENTS = ("uav1", "uav2", "uav3", "uav4")
# busy loops per core: by the kernel's weights (nice 10: 110, nice 0: 1024) the agents' group then has
# 110 / (110 + 4 × 1024) of a core, about 2.6 %, so that a step falls more than a tick behind on a
# fast core too (with 2, about 5 %, on an AMD EPYC with AVX-512 reports came late but no agent
# skipped a stale tick)
HOG_PER_CORE = 4
HOG = "import os, sys\nos.sched_setaffinity(0, {int(sys.argv[1])})\nwhile True:\n    pass\n"


def start_hog() -> list[subprocess.Popen[bytes]]:
    """HOG_PER_CORE busy loops per core this process may use, each pinned to its core."""
    cores = sorted(os.sched_getaffinity(0))
    return [
        subprocess.Popen(
            [sys.executable, "-c", HOG, str(c)], stdin=subprocess.DEVNULL, start_new_session=True
        )
        for c in cores
        for _ in range(HOG_PER_CORE)
    ]


def starve(pid: int, nice: int = 19) -> None:
    """Nice 19 (or `nice`) for an agent's main thread (its id is the PID) and, with autogroups, its session.

    With the kernel's autogroup scheduling (each session a group: the launcher starts every child in
    a session of its own) a thread's nice only weighs against its own process's other threads, so
    the session's group is lowered too (to GROUP_NICE); inside it Zenoh's threads keep nice 0 and
    win over the step.
    """
    os.setpriority(os.PRIO_PROCESS, pid, nice)
    group = Path(f"/proc/{pid}/autogroup")
    if group.is_file():  # nice 10 (a tenth of a nice-0 group's weight), not 19: Zenoh's threads must
        group.write_text(str(min(nice, GROUP_NICE)))  # still send a keep-alive within the lease (1 s)


def stop_hog(hog: list[subprocess.Popen[bytes]]) -> None:
    """End the hog processes this test started, by PID."""
    for p in hog:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=10.0)


def test_agents_starved_of_cpu_report_late_skip_ticks_and_are_not_lost(tmp_path: Path) -> None:
    out = tmp_path / "run"
    flags = ("--mode", "realtime", "--speed", str(SPEED), "--duration", str(DURATION_S), "--no-recording")
    hog: list[subprocess.Popen[bytes]] = []
    with CliRun(out, *flags) as cr:
        try:
            cr.run_file(60.0, lambda d: set(AGENTS) <= d["pids"].keys())
            cr.observe()
            cr.obs.wait_for(
                lambda m: isinstance(m, Tick) and m.t_s >= HOG_FROM_S, START_S, f"tick {HOG_FROM_S}"
            )
            for name in AGENTS:
                starve(cr.pids[name])
            hog = start_hog()
            cr.obs.wait_for(
                lambda m: isinstance(m, Tick) and m.t_s >= HOG_UNTIL_S, 120.0, f"tick {HOG_UNTIL_S}"
            )
        finally:
            stop_hog(hog)
            for name in AGENTS:
                with contextlib.suppress(OSError, KeyError):
                    starve(cr.pids[name], 0)  # back to normal (lowering nice needs CAP_SYS_NICE)
        assert cr.wait(DURATION_S / SPEED + 120.0) == 0, cr.stderr()
        with contextlib.suppress(queue.Empty):  # everything the bus brought, to the final tick
            while True:
                cr.obs.seen.append(cr.obs.items.get_nowait())
        assert any(isinstance(m, Tick) and m.final for _, m in cr.obs.seen)
        lost = [m for _, m in cr.obs.seen if isinstance(m, Event) and m.kind.startswith("uav_lost")]
        assert lost == [], lost
    s = json.loads((out / "summary.json").read_text())
    assert s["duration_s"] == DURATION_S
    assert s["late_reports"] > 0, s  # reports that came after their tick closed: counted, not applied
    assert s["missed_reports"] >= s["late_reports"]
    assert [e for e in s["events"] if e["kind"] == "uav_lost"] == [], s["events"]
    skipped = [n for n in AGENTS if "stale ticks skipped" in (out / "logs" / f"{n}.log").read_text()]
    assert skipped, "no agent skipped to the newest tick"
    assert "lost" not in cr.stdout()
