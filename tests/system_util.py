"""Helpers of the process tests: start the real processes, observe the bus, wait on events with deadlines."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.messages import Event, Message, Tick, TopologyMsg
from uavrelay.scenario import load_scenario
from uavrelay.tools.creds import login_file
from uavrelay.tools.launcher import Launch, free_port, start_router, stop_all

ROOT = Path(__file__).resolve().parents[1]
# the world's tick 0 waits for the ground station's planner warm-up (its cold layout search) and every
# agent's start: a deadline for an event of the run's first ticks allows for a slow CPU
START_S = 300.0


@dataclass
class Observed:
    """What the test saw on the bus, with wall-clock arrival times."""

    items: queue.Queue[tuple[float, Message]] = field(default_factory=queue.Queue)
    seen: list[tuple[float, Message]] = field(default_factory=list)

    def wait_for(self, pred: Callable[[Message], bool], timeout_s: float, what: str) -> tuple[float, Message]:
        """The first message seen or arriving that satisfies pred, with its arrival time; fails on timeout."""
        for t, m in self.seen:
            if pred(m):
                return t, m
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
            try:
                t, m = self.items.get(timeout=left)
            except queue.Empty:
                continue
            self.seen.append((t, m))
            if pred(m):
                return t, m


def wait_for_line(
    path: Path, text: str, timeout_s: float, proc: subprocess.Popen[bytes] | None = None
) -> None:
    """Wait until a process's log file holds text; fail after timeout_s, or at once if proc has ended."""
    deadline = time.monotonic() + timeout_s
    while not (path.is_file() and text in path.read_text()):
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{text!r} not in {path}: the process ended ({proc.returncode})")
        if time.monotonic() > deadline:
            raise AssertionError(f"{text!r} not in {path} after {timeout_s} s")
        time.sleep(0.05)  # polls the file: the log line is the event


class SystemRun:
    """Router, world, ground station and agents of a scenario as real processes, plus an observer."""

    def __init__(
        self,
        scenario: str,
        out: Path,
        *,
        mode: str,
        speed: float = 1.0,
        duration: float = 60.0,
        without: frozenset[int] = frozenset(),
    ) -> None:
        """`without`: UAVs whose agent is not started (a test may stand in for them on the bus)."""
        path = ROOT / "scenarios" / scenario
        self.launch = Launch(
            load_scenario(path), path, out, f"tcp/127.0.0.1:{free_port()}", "test", mode, speed, duration
        )
        self.obs = Observed()
        self.without = without
        self.bus: Bus | None = None

    def __enter__(self) -> SystemRun:
        la = self.launch
        start_router(la)
        self.bus = Bus(BusConfig(endpoint=la.endpoint, run=la.run_id))
        put = self.obs.items.put
        self.bus.subscribe(keys.tick(la.run_id), Tick, lambda m, _k: put((time.monotonic(), m)))
        self.bus.subscribe(keys.event(la.run_id), Event, lambda m, _k: put((time.monotonic(), m)))
        self.bus.subscribe(keys.topology(la.run_id), TopologyMsg, lambda m, _k: put((time.monotonic(), m)))
        flags = [
            "--out",
            str(la.out),
            "--mode",
            la.mode,
            "--speed",
            str(la.speed),
            "--duration",
            str(la.duration),
        ]
        la.spawn("world", "world", *la.common(), *flags)
        la.spawn("ground_station", "ground_station", *la.common())
        for u in la.scn.uavs:
            if u.start_t_s <= 0 and u.id not in self.without:
                la.spawn(f"uav{u.id}", "agents", *la.common(), "--uav", str(u.id))
        return self

    def wait_exit(self, name: str, timeout_s: float) -> int:
        """Exit status of a child; fail loudly if it is still running after timeout_s."""
        try:
            return int(self.launch.procs[name].popen.wait(timeout=timeout_s))
        except subprocess.TimeoutExpired:
            raise AssertionError(f"{name} still running after {timeout_s} s") from None

    def __exit__(self, *exc: Any) -> None:
        if self.bus is not None:
            self.bus.close()
        stop_all(self.launch)


class CliRun:
    """`uavrelay run` as a user starts it (a subprocess of its own), observed from outside.

    PIDs and the bus endpoint come from DIR/run.json, as a user finds them; the launcher's stdout and
    stderr go to DIR/../<name>.out / .err.
    """

    def __init__(self, out: Path, *flags: str, scenario: str = "paper_scenario1.toml") -> None:
        self.out = out
        self.out_log = out.with_suffix(".out")
        self.err_log = out.with_suffix(".err")
        cmd = [sys.executable, "-m", "uavrelay.tools.cli", "run", str(ROOT / "scenarios" / scenario)]
        with self.out_log.open("wb") as o, self.err_log.open("wb") as e:
            self.popen = subprocess.Popen(
                [*cmd, "--out", str(out), *flags], stdout=o, stderr=e, cwd=ROOT, start_new_session=True
            )
        self.pids: dict[str, int] = {}
        self.obs = Observed()
        self.bus: Bus | None = None

    def run_file(self, timeout_s: float, until: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
        """DIR/run.json once until(it) holds (it is rewritten at each start); every PID seen is kept."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                data = json.loads((self.out / "run.json").read_text())
            except (OSError, ValueError):
                data = None
            if data is not None:
                self.pids |= data["pids"]
                if until(data):
                    return data
            if self.popen.poll() is not None:
                raise AssertionError(f"the launcher ended ({self.popen.returncode}): {self.stderr()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"run.json: not there after {timeout_s} s ({data})")
            time.sleep(0.05)

    def observe(self, timeout_s: float = 60.0) -> None:
        """Join the run's bus (endpoint, run id, credentials from run.json) as the launcher's identity
        and record ticks, events, topologies."""
        data = self.run_file(timeout_s, lambda d: "router" in d["pids"])
        creds = login_file(Path(data["creds"]), "launcher") if data.get("creds") else None
        self.bus = Bus(BusConfig(endpoint=data["endpoint"], run=data["run"], creds=creds))
        put, run = self.obs.items.put, data["run"]
        self.bus.subscribe(keys.tick(run), Tick, lambda m, _k: put((time.monotonic(), m)))
        self.bus.subscribe(keys.event(run), Event, lambda m, _k: put((time.monotonic(), m)))
        self.bus.subscribe(keys.topology(run), TopologyMsg, lambda m, _k: put((time.monotonic(), m)))

    def wait(self, timeout_s: float) -> int:
        """The launcher's exit status; fail if it is still running after timeout_s."""
        try:
            return int(self.popen.wait(timeout=timeout_s))
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the launcher still running after {timeout_s} s") from None

    def stdout(self) -> str:
        """What the launcher printed on stdout so far."""
        return self.out_log.read_text()

    def stderr(self) -> str:
        """What the launcher printed on stderr so far."""
        return self.err_log.read_text()

    def survivors(self) -> list[str]:
        """Names of the launcher's children (as run.json listed them) still running."""
        return [n for n, pid in self.pids.items() if running(pid)]

    def __enter__(self) -> CliRun:
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.bus is not None:
            self.bus.close()
        if self.popen.poll() is None:
            os.kill(self.popen.pid, signal.SIGKILL)
            self.popen.wait()
        for pid in self.pids.values():  # what this test started, by PID
            if running(pid):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(pid, signal.SIGKILL)


def running(pid: int) -> bool:
    """True while process pid exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"
