"""Run metrics without I/O: service of each target, events and outages, hard limits, clearances, solves.

A target is *served* at a tick when the current topology holds a chain base → … → target whose every
hop's true (faded) loss is within that hop's limit (design.md §8).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavrelay.limits import HopLimits, chain_holds


def served(
    paths: list[list[Any]], target: int, loss: dict[str, float], limits: HopLimits, live: set[int]
) -> bool:
    """True if one of the topology's paths to `target` has every hop within its limit (live UAVs only)."""
    for entry in paths:
        l, uavs = int(entry[0]), [int(u) for u in entry[1]]
        if l == target and uavs and set(uavs) <= live and chain_holds(uavs, l, loss, limits):
            return True
    return False


@dataclass
class RunMetrics:
    """Accumulates per-tick facts and produces the summary of design.md §8."""

    n_targets: int
    tick_s: float
    served_ticks: list[list[bool]] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    reconfigurations: list[dict[str, Any]] = field(default_factory=list)
    speed_excess: float = 0.0
    accel_excess: float = 0.0
    min_clearance_m: float = float("inf")
    min_separation_m: float = float("inf")
    solve_ms: list[float] = field(default_factory=list)
    step_ms: list[float] = field(default_factory=list)
    fallbacks: int = 0
    slack_max: dict[str, float] = field(default_factory=dict)
    slack_ticks_nonzero: int = 0
    missed_reports: int = 0  # reports not in by the time their tick closed (a late or silent UAV)
    late_reports: int = 0  # of those, reports that came after their tick had closed (not applied)
    reports_by_uav: dict[int, dict[str, int]] = field(default_factory=dict)  # uav → missed, late
    late_ticks: int = 0  # realtime: ticks the world itself published behind the wall clock
    missed_acks: int = 0  # lockstep: ticks closed at the deadline without the ground station's ack
    step_cpu_ms: list[float] = field(default_factory=list)  # the agents' own CPU per step
    solve_cpu_ms: list[float] = field(default_factory=list)
    command_breaches: dict[int, int] = field(default_factory=dict)  # uav → commands held to its limits
    report_offset_m: float = 0.0  # largest gap between a UAV's reported position and the world's

    def record_service(self, t_s: float, served_now: list[bool]) -> None:
        """Which targets were served at t_s."""
        self.times.append(t_s)
        self.served_ticks.append(list(served_now))

    def record_motion(self, positions: dict[int, np.ndarray], ground_m: dict[int, float]) -> None:
        """Ground clearance and separations of the live UAVs at a tick."""
        for u, p in positions.items():
            self.min_clearance_m = min(self.min_clearance_m, float(p[2] - ground_m[u]))
        ids = sorted(positions)
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                self.min_separation_m = min(
                    self.min_separation_m, float(np.linalg.norm(positions[a] - positions[b]))
                )

    def count_report(self, uav: int, what: str) -> None:
        """A report of a UAV missed (none by the next tick) or late (after it): counted per UAV and in all."""
        if what == "missed":
            self.missed_reports += 1
        else:
            self.late_reports += 1
        n = self.reports_by_uav.setdefault(uav, {"missed": 0, "late": 0})
        n[what] += 1

    def record_limits(self, speed_excess_mps: float, accel_excess_mps2: float) -> None:
        """Largest excess of the velocity and acceleration limits seen in a tick (0 if none)."""
        self.speed_excess = max(self.speed_excess, speed_excess_mps)
        self.accel_excess = max(self.accel_excess, accel_excess_mps2)

    def record_command(self, uav: int, breach: bool, report_offset_m: float) -> None:
        """One command: held to the hard limits or not; how far the UAV's reported position was off (m)."""
        if breach:
            self.command_breaches[uav] = self.command_breaches.get(uav, 0) + 1
        self.report_offset_m = max(self.report_offset_m, report_offset_m)

    def record_solve(
        self,
        solve_ms: float,
        step_ms: float,
        status: str,
        slacks: dict[str, float],
        cpu_ms: tuple[float, float] = (0.0, 0.0),
    ) -> None:
        """One UAV's solve at a tick (cpu_ms: the step's and the solve's CPU time, next to their wall)."""
        self.solve_ms.append(solve_ms)
        self.step_ms.append(step_ms)
        self.step_cpu_ms.append(cpu_ms[0])
        self.solve_cpu_ms.append(cpu_ms[1])
        if status != "solved":
            self.fallbacks += 1
        nonzero = False
        for name, v in slacks.items():
            kind = "".join(ch for ch in name if not ch.isdigit())
            self.slack_max[kind] = max(self.slack_max.get(kind, 0.0), float(v))
            nonzero |= v > 1e-3
        self.slack_ticks_nonzero += int(nonzero)

    def first_served(self, l: int) -> float | None:
        """First time target l was served, or None."""
        for t, s in zip(self.times, self.served_ticks, strict=True):
            if s[l]:
                return t
        return None

    def outage_after(self, l: int, t_event: float) -> float:
        """Seconds from t_event until target l is served again (0 if it never stopped being served)."""
        for t, s in zip(self.times, self.served_ticks, strict=True):
            if t >= t_event and s[l]:
                return t - t_event
        return (self.times[-1] - t_event + self.tick_s) if self.times else 0.0

    def summary(self) -> dict[str, Any]:
        """The metrics part of summary.json."""
        targets = []
        for l in range(self.n_targets):
            col = [s[l] for s in self.served_ticks]
            first = self.first_served(l)
            since = [s for t, s in zip(self.times, col, strict=True) if first is not None and t >= first]
            targets.append({
                "served_timeline": "".join("1" if x else "0" for x in col),
                "served_fraction": float(np.mean(col)) if col else 0.0,
                "first_served_t": first,
                "served_fraction_since_first": float(np.mean(since)) if since else 0.0,
            })  # fmt: skip
        for ev in self.events:
            if ev["kind"] in ("uav_lost", "uav_joins"):
                ev["outage_s"] = [self.outage_after(l, ev["t"]) for l in range(self.n_targets)]
        solve = np.array(self.solve_ms) if self.solve_ms else np.zeros(1)
        return {
            "targets": targets,
            "events": self.events,
            "reconfigurations": self.reconfigurations,
            "hard_violations": {"speed_mps": self.speed_excess, "accel_mps2": self.accel_excess},
            "command_breaches": {
                "total": sum(self.command_breaches.values()),
                "by_uav": {str(u): n for u, n in sorted(self.command_breaches.items())},
                "max_report_offset_m": self.report_offset_m,
            },
            "min_ground_clearance_m": self.min_clearance_m,
            "min_separation_m": self.min_separation_m,
            "solve_ms": {
                "p50": float(np.median(solve)),
                "p99": float(np.percentile(solve, 99)),
                "max": float(solve.max()),
            },
            "step_ms_p50": float(np.median(self.step_ms)) if self.step_ms else 0.0,
            "fallbacks": self.fallbacks,
            "slacks": {"max_by_kind": self.slack_max, "uav_ticks_with_slack": self.slack_ticks_nonzero},
            "missed_reports": self.missed_reports,
            "late_reports": self.late_reports,
            "reports_by_uav": {str(u): n for u, n in sorted(self.reports_by_uav.items())},
            "late_ticks": self.late_ticks,
            "missed_acks": self.missed_acks,
            "timers_ms": {
                name: _spread(v)
                for name, v in (
                    ("step", self.step_ms),
                    ("step_cpu", self.step_cpu_ms),
                    ("solve", self.solve_ms),
                    ("solve_cpu", self.solve_cpu_ms),
                )
            },
        }


def _spread(values: list[float]) -> dict[str, float]:
    """Median, p99 and maximum of a list of timings (zeros when it is empty)."""
    v = np.asarray(values, dtype=np.float64) if values else np.zeros(1)
    return {"p50": float(np.median(v)), "p99": float(np.percentile(v, 99)), "max": float(v.max())}
