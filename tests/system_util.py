"""Helpers of the process tests: start the real processes, observe the bus, wait on events with deadlines."""

from __future__ import annotations

import queue
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavrelay import keys
from uavrelay.bus import Bus, BusConfig
from uavrelay.messages import Event, Message, Tick, TopologyMsg
from uavrelay.scenario import load_scenario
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
