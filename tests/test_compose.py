"""The system as containers (issue 7): paper scenario 1 under docker compose, one agent's container killed.

`make test-compose` builds the image and runs this; `make test` deselects it (marker ``compose``). It
needs docker and docker-compose (or the compose plugin): skipped without them, failed under CI=true.
Every wait has a deadline and fails loudly; the compose project is unique and always taken down.

The kill is a failover: it comes once every target is served. Paper scenario 1 serves its targets
only after its own loss of UAV 4 at 120 s (first service at 129–141 s, lockstep), so a kill before
that would time the first deployment of the UAVs left, not a failover (lockstep, UAV 4 lost at
90–105 s: the last target first served 40–77 s later). The test therefore runs scenario 1 without
its scheduled loss, in the compose file `uavrelay compose` writes for it, and kills UAV 4 instead.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import selectors
import shutil
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest
from test_recording import sim_times

from uavrelay.scenario import load_scenario

pytestmark = pytest.mark.compose

ROOT = Path(__file__).resolve().parents[1]
IMAGE = os.environ.get("UAVRELAY_IMAGE", "uavrelay:latest")  # the compose file reads it too
SPEED = 10.0  # realtime ×10: the 300 s scenario takes 30 s of wall time
# The agent whose container is killed: UAV 4, the one the scenario itself loses at 120 s (its loss is
# taken out of the scenario the test runs), once the ground station has admitted a chain for each target.
KILLED = 4
SCENARIO = ROOT / "scenarios" / "paper_scenario1.toml"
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
    wait_for_lines(cid, [text], timeout_s)


def wait_for_lines(cid: str, texts: list[str], timeout_s: float, within: str = "") -> None:
    """``wait_for_line`` until every text has been seen, each in a line that also holds ``within``."""
    p = subprocess.Popen(
        ["docker", "logs", "-f", cid], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert p.stdout is not None
    seen: list[str] = []
    left_texts = list(texts)
    deadline = time.monotonic() + timeout_s
    try:
        with selectors.DefaultSelector() as sel:
            sel.register(p.stdout, selectors.EVENT_READ)
            while left_texts:
                left = deadline - time.monotonic()
                if left <= 0 or not sel.select(timeout=left):
                    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {left_texts!r}")
                line = p.stdout.readline()
                if not line:
                    raise AssertionError(f"output ended before {left_texts!r}:\n{''.join(seen[-40:])}")
                seen.append(line)
                if within in line:
                    left_texts = [t for t in left_texts if t not in line]
    finally:
        p.kill()
        p.wait()


def without_events(scenario: Path, out_dir: Path) -> Path:
    """A copy of a scenario file in out_dir with its ``[[events]]`` tables left out (the same name);
    checked: it loads, has no events, and is otherwise the scenario."""
    lines = scenario.read_text().splitlines(keepends=True)
    kept, skipping = [], False
    for line in lines:
        header = line.lstrip().startswith("[")
        if header:
            skipping = line.split("#")[0].strip() == "[[events]]"
        if not skipping:
            kept.append(line)
    out = out_dir / scenario.name
    out.write_text("".join(kept))
    a, b = load_scenario(scenario), load_scenario(out)
    assert a.events and not b.events and dataclasses.replace(a, events=b.events) == b
    return out


class Compose:
    """One compose project (a unique name) of a compose file, by default the committed docker-compose.yml."""

    def __init__(
        self, cmd: list[str], project: str, env: dict[str, str], file: Path = ROOT / "docker-compose.yml"
    ) -> None:
        self.base = [*cmd, "-p", project, "-f", str(file)]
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
    (tmp_path / "scenarios").mkdir()
    scenario = without_events(SCENARIO, tmp_path / "scenarios")
    file = tmp_path / "docker-compose.yml"
    cli = [sys.executable, "-m", "uavrelay.tools.cli", "compose"]  # the user's command writes the file
    made = subprocess.run([*cli, str(scenario), "--out", str(file)], capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    run = f"compose-test-{os.getpid()}"
    env = {**os.environ, "UAVRELAY_RUNS": str(runs), "UAVRELAY_RUN": run, "UAVRELAY_SPEED": str(SPEED)}
    c = Compose(cmd, f"uavrelay-test-{os.getpid()}", env, file)
    out = runs / run
    t_start = time.monotonic()
    try:
        c.run("up", "-d", timeout_s=600.0)  # the creds one-shot, then the router, then the rest
        c.collect_ids()

        # once a chain of every target is routed (the ground station logs "topology vN (admitted T1 [...])")
        targets = [t.name for t in load_scenario(scenario).targets]
        wait_for_lines(c.ids["ground-station"], [f"{n} [" for n in targets], 240.0, within="admitted")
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
        for name, t in s["targets"].items():  # a failover: every target was served just before the loss
            assert "1" in t["served_timeline"][max(0, int(ev["t"]) - 10) : int(ev["t"])], (name, ev)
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
