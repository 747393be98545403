"""The system as containers (issue 7): paper scenario 1 under docker compose, one agent's container killed.

`make test-compose` builds the image and runs this; `make test` deselects it (marker ``compose``). It
needs docker and docker-compose (or the compose plugin): skipped without them, failed under CI=true.
Every wait has a deadline and fails loudly; the compose project is unique and always taken down.
"""

from __future__ import annotations

import json
import os
import re
import selectors
import shutil
import subprocess
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
from test_recording import sim_times

pytestmark = pytest.mark.compose

ROOT = Path(__file__).resolve().parents[1]
IMAGE = os.environ.get("UAVRELAY_IMAGE", "uavrelay:latest")  # the compose file reads it too
SPEED = 10.0  # realtime ×10: the 300 s scenario takes 30 s of wall time
# The agent whose container is killed: UAV 4, at 90 s, before the scenario's own loss of it at 120 s.
# Killing another UAV would leave two after 120 s, and the chain planner then serves one target well
# rather than both badly (design.md §5): "every target served again" would not hold by design.
KILLED = 4
KILL_AFTER_S = 90  # simulated seconds: killed once the world has logged this tick
DETECT_S = 2.0  # wall seconds from the kill to the detection
SERVED_AGAIN_S = 60.0  # simulated seconds from the kill until every target is served again


def in_ci() -> bool:
    """True under CI (CI=true), where a missing docker is a failure."""
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def compose_command() -> list[str]:
    """`docker compose` (the plugin) or `docker-compose` (v1), whichever exists; else skip, or fail in CI."""
    problem = None
    if shutil.which("docker") is None:
        problem = "docker is not installed"
    elif subprocess.run(["docker", "info"], capture_output=True, timeout=60).returncode != 0:
        problem = "the docker engine does not answer (docker info)"
    elif subprocess.run(["docker", "compose", "version"], capture_output=True, timeout=60).returncode == 0:
        return ["docker", "compose"]
    elif shutil.which("docker-compose") is not None:
        return ["docker-compose"]
    else:
        problem = "neither the docker compose plugin nor docker-compose is installed"
    if in_ci():
        pytest.fail(f"the compose test must run under CI, but {problem}")
    pytest.skip(problem)


def unix_s(stamp: str) -> float:
    """Unix seconds of docker's RFC 3339 time with nanoseconds ('2026-01-02T03:04:05.123456789Z')."""
    m = re.fullmatch(r"(.*T\d\d:\d\d:\d\d)(?:\.(\d+))?Z", stamp)
    assert m, f"unexpected docker time {stamp!r}"
    frac = (m.group(2) or "0")[:6].ljust(6, "0")
    return datetime.fromisoformat(f"{m.group(1)}.{frac}+00:00").timestamp()


def wait_for_line(cid: str, text: str, timeout_s: float) -> None:
    """Follow a container's output (`docker logs -f`) until a line holds text; fail loudly if the
    deadline passes or the output ends (the container stopped) first."""
    p = subprocess.Popen(
        ["docker", "logs", "-f", cid], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert p.stdout is not None
    seen: list[str] = []
    deadline = time.monotonic() + timeout_s
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(p.stdout, selectors.EVENT_READ)
            while True:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(timeout=left):
                    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {text!r}")
                line = p.stdout.readline()
                if not line:
                    raise AssertionError(f"output ended before {text!r}:\n{''.join(seen[-40:])}")
                seen.append(line)
                if text in line:
                    return
    finally:
        p.kill()
        p.wait()


class Compose:
    """One compose project (a unique name) of the committed docker-compose.yml."""

    def __init__(self, cmd: list[str], project: str, env: dict[str, str]) -> None:
        self.base = [*cmd, "-p", project, "-f", str(ROOT / "docker-compose.yml")]
        self.env = env
        self.ids: dict[str, str] = {}

    def run(self, *args: str, timeout_s: float = 180.0, check: bool = True) -> str:
        """Run a compose command; its output, or a failure that shows it."""
        p = subprocess.run(
            [*self.base, *args],
            env=self.env,
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=timeout_s,
        )
        if check and p.returncode != 0:
            raise AssertionError(f"{' '.join(args)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
        return p.stdout + p.stderr

    def collect_ids(self) -> None:
        """The container id of every service (after `up`)."""
        for name in self.run("config", "--services").split():
            cid = self.run("ps", "-a", "-q", name).strip()
            assert cid, f"no container for service {name}"
            self.ids[name] = cid

    def state(self, name: str) -> dict[str, Any]:
        """docker's State of a service's container."""
        out = subprocess.run(
            ["docker", "inspect", "-f", "{{json .State}}", self.ids[name]],
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        ).stdout
        return dict(json.loads(out))


def test_killing_an_agent_container_fails_over(tmp_path: Path) -> None:
    cmd = compose_command()
    if subprocess.run(["docker", "image", "inspect", IMAGE], capture_output=True).returncode != 0:
        pytest.fail(f"no image {IMAGE}: build it with `make image` (make test-compose does)")
    runs = tmp_path / "runs"
    runs.mkdir()
    run = f"compose-test-{os.getpid()}"
    env = {**os.environ, "UAVRELAY_RUNS": str(runs), "UAVRELAY_RUN": run, "UAVRELAY_SPEED": str(SPEED)}
    c = Compose(cmd, f"uavrelay-test-{os.getpid()}", env)
    out = runs / run
    t_start = time.monotonic()
    try:
        c.run("up", "-d")
        c.collect_ids()

        wait_for_line(c.ids["world"], f"t={KILL_AFTER_S} s ", 240.0)
        t_before = time.time()
        c.run("kill", f"uav-{KILLED}")
        t_after = time.time()
        st = c.state(f"uav-{KILLED}")
        assert not st["Running"] and st["ExitCode"] == 137, st
        t_kill = unix_s(st["FinishedAt"])  # when the engine saw the container die (the host's clock)
        assert t_before - 1.0 <= t_kill <= t_after + 1.0, (t_before, t_kill, t_after)

        names = sorted(c.ids)
        try:  # `docker wait` returns when every container has stopped
            subprocess.run(
                ["docker", "wait", *(c.ids[n] for n in names)],
                capture_output=True,
                timeout=300.0 / SPEED + 120.0,
                check=True,
            )
        except subprocess.TimeoutExpired:
            running = [n for n in names if c.state(n)["Running"]]
            raise AssertionError(f"containers still running after the run: {running}") from None
        codes = {n: c.state(n)["ExitCode"] for n in names}
        assert codes == {n: (137 if n == f"uav-{KILLED}" else 0) for n in names}, codes
        wall = time.monotonic() - t_start

        s = json.loads((out / "summary.json").read_text())
        assert s["mode"] == "realtime" and s["duration_s"] == 300.0
        lost = [e for e in s["events"] if e["kind"] == "uav_lost" and e["uav"] == KILLED]
        assert len(lost) == 1, s["events"]
        ev = lost[0]
        assert KILL_AFTER_S <= ev["t"] < 120.0, ev
        assert ev["detected_t"] is not None and ev["reconfigured_t"] is not None, ev
        # within one tick (the ground station may see the token go one tick before the world does)
        assert abs(ev["detected_t"] - ev["t"]) <= 1.0 and abs(ev["reconfigured_t"] - ev["t"]) <= 1.0, ev
        walls = [w for w in s["events_wall_clock"] if w["kind"] == "uav_lost" and w["uav"] == KILLED]
        detected = walls[0]["detected_unix_s"]
        assert detected is not None and 0.0 <= detected - t_kill <= DETECT_S, (t_kill, walls[0])
        topo = [r for r in s["reconfigurations"] if r["t"] == ev["reconfigured_t"] and "lost" in r["reason"]]
        assert topo, s["reconfigurations"]
        assert all(KILLED not in [int(u) for u in p[1]] for p in topo[0]["paths"]), topo[0]
        assert all(o <= SERVED_AGAIN_S for o in ev["outage_s"]), ev
        # the scenario's own loss of UAV 4 at 120 s finds it gone already: no second event (len(lost) == 1)

        times, static = sim_times(out / "recording.rrd")
        assert {"world/terrain", "world/base"} <= static
        assert max(times["world/targets"]) == 300.0
        assert max(times[f"world/uav/{KILLED}/height"]) < ev["t"]  # its data ends with the kill
        assert max(times["world/uav/1/height"]) == 300.0
        print(
            f"\ncompose run: {wall:.1f} s wall; UAV {KILLED} killed at t={ev['t']:.0f} s, detected "
            f"{detected - t_kill:.3f} s after the kill, outage {ev['outage_s']} s; "
            f"missed reports {s['missed_reports']}"
        )
    finally:
        logs = c.run("logs", "--no-color", check=False, timeout_s=120.0)
        if out.is_dir():
            (out / "compose.log").write_text(logs)
        c.run("down", "-v", "--remove-orphans", check=False, timeout_s=180.0)
