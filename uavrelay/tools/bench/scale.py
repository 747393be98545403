"""`uavrelay bench scale`: what 4, 8, 16 and 32 UAVs cost on one machine, run as local processes.

Fleets come from one corpus scenario (SOURCE, 32 UAVs and 6 targets): the fleet of M keeps its first M
``[[uavs]]`` rows and the events of those UAVs (M = 32 is the scenario itself). Each fleet runs
through the launcher (router, world, ground station, recorder, one process per agent) in lockstep
(``runs`` times, LOCK_S simulated seconds) and once in realtime ×1 (RT_S simulated seconds). Per run:

- wall seconds per simulated second (the world's ticking, start-up excluded) and the start-up (launch
  to tick 0);
- CPU share (cores = CPU seconds per wall second over the ticking) and peak RSS (VmHWM) per process
  kind (and of the agents' main threads, which step the MPC), sampled from /proc for the PIDs in
  run.json (uavrelay.tools.bench.procs), and how busy the whole machine was (the rest is other work
  on the machine: a run "under load");
- messages and payload bytes per second through the router, counted by a subscriber in the router's
  session (uavrelay.tools.bus_count: the PyPI Zenoh admin space has no counters);
- the agents' step time, wall and thread CPU, median and p99 (summary.json ``timers_ms``);
- realtime: reports missed and late, and ticks the world published late.

``--long`` runs instead the 32-UAV scenario for 300 simulated seconds, in lockstep and in realtime ×1.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from uavrelay.tools.bench.common import summary
from uavrelay.tools.bench.procs import ProcSampler, by_kind, cores_over
from uavrelay.tools.bus_count import ENV as COUNT_ENV
from uavrelay.tools.launcher import run as launch_run

SOURCE = Path(__file__).resolve().parents[3] / "scenarios" / "corpus" / "plateau_nw_m32.toml"
FLEETS = (4, 8, 16, 32)
LOCK_S = 120.0  # simulated seconds of a lockstep run
RT_S = 60.0  # simulated seconds of a realtime ×1 run
LONG_S = 300.0
KINDS = ("agent", "world", "ground_station", "recorder", "router", "launcher")


def fleet_text(text: str, m: int) -> str:
    """A scenario's TOML text with only its first m ``[[uavs]]`` rows and the events of those UAVs."""
    parts = re.split(r"(?m)^(?=\[)", text)  # the head, then one part per table or array-of-tables entry

    def header(part: str) -> str:
        return part.split("\n", 1)[0].split("#")[0].strip()

    def field_of(part: str, name: str) -> int | None:
        found = re.search(rf"(?m)^{name}\s*=\s*(\d+)", part)
        return None if found is None else int(found.group(1))

    rows = [p for p in parts if header(p) == "[[uavs]]"]
    if len(rows) < m:
        raise ValueError(f"the scenario has {len(rows)} UAVs, fewer than {m}")
    keep = set(rows[:m])
    ids = {field_of(p, "id") for p in keep}
    kept = [
        p
        for p in parts
        if (header(p) != "[[uavs]]" or p in keep) and (header(p) != "[[events]]" or field_of(p, "uav") in ids)
    ]
    return re.sub(
        r'(?m)^name\s*=\s*"([^"]*)"', lambda g: f'name = "{g.group(1)}_first{m}"', "".join(kept), count=1
    )


@contextlib.contextmanager
def counting(path: Path) -> Iterator[None]:
    """The router of a run started inside counts its traffic into path (through its environment)."""
    old = os.environ.get(COUNT_ENV)
    os.environ[COUNT_ENV] = str(path)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(COUNT_ENV, None)
        else:
            os.environ[COUNT_ENV] = old


def _rates(counts: dict[str, Any], t0: float, t1: float) -> tuple[float, float, float, float]:
    """(messages, bytes) counted from t0 to the router's final totals, and their rates per wall second.

    The totals the router writes as it closes (after the run's last tick) are the end, not the sample
    at t1: a loaded router's callbacks lag its clock, so a sample at t1 misses messages routed before
    t1. The few messages after the last tick (the processes' goodbyes) are counted with the run.
    """
    s = np.asarray(counts.get("samples") or [[t0, 0, 0]], dtype=np.float64)
    msgs = float(counts.get("messages", s[-1, 1])) - float(np.interp(t0, s[:, 0], s[:, 1]))
    size = float(counts.get("bytes", s[-1, 2])) - float(np.interp(t0, s[:, 0], s[:, 2]))
    span = max(t1 - t0, 1e-9)
    return msgs, size, msgs / span, size / span


def one_run(scenario: Path, mode: str, duration: float, work: Path) -> dict[str, Any]:
    """Run a scenario once through the launcher; what it cost (see the module doc)."""
    out = work / f"run-{mode}-{time.monotonic_ns()}"
    load0 = os.getloadavg()
    t_launch = time.time()
    with counting(out / "bus_counts.json"), ProcSampler(out) as sampler:
        speed = 1.0 if mode == "realtime" else None
        status = launch_run(scenario, out, mode, speed, duration, quiet=True, figures=False)
        sampler.sample()
    if status != 0:
        raise RuntimeError(f"the {mode} run of {scenario.name} failed (logs in {out / 'logs'})")
    s = json.loads((out / "summary.json").read_text())
    t1 = (out / "summary.json").stat().st_mtime  # written as the ticking ends
    t0 = t1 - float(s["wall_s"])
    kinds = by_kind(sampler.tracks, t0, t1)
    ours = sum(k["cpu_cores"] for k in kinds.values())
    counts = json.loads((out / "bus_counts.json").read_text())
    shutil.rmtree(out, ignore_errors=True)  # the recording of a long run is large
    msgs, size, msgs_s, bytes_s = _rates(counts, t0, t1)
    return {
        "mode": mode,
        "duration_s": float(s["duration_s"]),
        "wall_s": float(s["wall_s"]),
        "startup_s": t0 - t_launch,
        "kinds": kinds,
        "machine_cores": cores_over(sampler.machine, t0, t1),
        "others_cores": cores_over(sampler.machine, t0, t1) - ours,
        "load_avg": [list(load0), list(os.getloadavg())],
        # per simulated second: the router's totals over the whole run (its start-up's few messages
        # too), which do not depend on locating the ticking in wall time; per wall second: the ticking's
        "bus": {
            "messages": float(counts.get("messages", msgs)),
            "bytes": float(counts.get("bytes", size)),
            "messages_per_s": msgs_s,
            "bytes_per_s": bytes_s,
        },
        "bus_method": counts.get("method"),
        "timers_ms": s.get("timers_ms", {}),
        "missed_reports": int(s["missed_reports"]),
        "late_reports": int(s.get("late_reports", 0)),
        "late_ticks": int(s.get("late_ticks", 0)),
        "dropped_messages": int(s.get("dropped_messages", 0)),
        "unscheduled_losses": sum(1 for e in s.get("events", []) if e.get("scheduled") is False),
    }


def rows_of(case: str, runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The result rows of one fleet and mode over its runs (median, min, max)."""
    m = runs[0]
    sim = m["duration_s"]
    rows = [
        summary(
            case, "wall_per_sim_s", "s/s", [r["wall_s"] / r["duration_s"] for r in runs], simulated_s=sim
        ),
        summary(case, "startup_s", "s", [r["startup_s"] for r in runs]),
    ]
    for kind in KINDS:
        got = [r["kinds"][kind] for r in runs if kind in r["kinds"]]
        if not got:
            continue
        n = got[0]["processes"]
        rows.append(
            summary(f"{case}/{kind}", "cpu_cores", "cores", [g["cpu_cores"] for g in got], processes=n)
        )
        if kind == "agent":
            per = [g["cpu_cores_per_process"] for g in got]
            rows.append(summary(f"{case}/agent (each)", "cpu_cores", "cores", per, processes=n))
            main = [g.get("main_thread_cores", 0.0) for g in got]
            rows.append(summary(f"{case}/agent main threads", "cpu_cores", "cores", main, processes=n))
        rows.append(
            summary(f"{case}/{kind}", "peak_rss_mb", "MiB", [g["peak_rss_mb"] for g in got], processes=n)
        )
    rows.append(summary(f"{case}/machine", "cpu_cores", "cores", [r["machine_cores"] for r in runs]))
    rows.append(summary(f"{case}/other work", "cpu_cores", "cores", [r["others_cores"] for r in runs]))
    rows.append(
        summary(
            f"{case}/load average",
            "load_1min",
            "",
            [r["load_avg"][1][0] for r in runs],
            at_start=[r["load_avg"][0] for r in runs],
            at_end=[r["load_avg"][1] for r in runs],
        )
    )
    rows.append(
        summary(
            f"{case}/bus",
            "messages_per_s",
            "1/s",
            [r["bus"]["messages_per_s"] for r in runs],
            method=m["bus_method"],
        )
    )
    rows.append(summary(f"{case}/bus", "bytes_per_s", "B/s", [r["bus"]["bytes_per_s"] for r in runs]))
    rows.append(
        summary(
            f"{case}/bus", "messages_per_sim_s", "1/s", [r["bus"]["messages"] / r["duration_s"] for r in runs]
        )
    )
    rows.append(
        summary(f"{case}/bus", "bytes_per_sim_s", "B/s", [r["bus"]["bytes"] / r["duration_s"] for r in runs])
    )
    for timer in ("step", "step_cpu", "solve", "solve_cpu"):
        for q in ("p50", "p99"):
            vals = [r["timers_ms"].get(timer, {}).get(q, 0.0) for r in runs]
            rows.append(summary(f"{case}/agent {timer}", f"{q}_ms", "ms", vals))
    for count in ("missed_reports", "late_reports", "late_ticks", "dropped_messages", "unscheduled_losses"):
        rows.append(summary(f"{case}", count, "", [r[count] for r in runs]))
    return rows


def fleet_file(m: int, work: Path) -> Path:
    """The scenario file of the fleet of m UAVs (in work)."""
    path = work / f"{SOURCE.stem}_first{m}.toml"
    path.write_text(fleet_text(SOURCE.read_text(), m))
    return path


def run(runs: int = 3, quick: bool = False, long: bool = False) -> list[dict[str, Any]]:
    """The scale rows: per fleet, lockstep over min(runs, 3) runs and one realtime ×1 run (see the doc)."""
    fleets = (4,) if quick else FLEETS
    # quick: 120 s of lockstep (a few wall seconds at M = 4: shorter ticking can fall between two of
    # the CPU sampler's 0.25 s samples and show a process with no CPU), 10 s of realtime
    lock_s, rt_s = (LOCK_S, 10.0) if quick else (LOCK_S, RT_S)
    n = 1 if quick else max(1, min(runs, 3))
    out: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-scale-") as d:
        work = Path(d)
        if long:
            scn = fleet_file(32, work)
            out += rows_of("M=32/lockstep 300 s", [one_run(scn, "lockstep", LONG_S, work)])
            out += rows_of("M=32/realtime x1 300 s", [one_run(scn, "realtime", LONG_S, work)])
            return out
        for m in fleets:
            scn = fleet_file(m, work)
            out += rows_of(f"M={m}/lockstep", [one_run(scn, "lockstep", lock_s, work) for _ in range(n)])
            out += rows_of(f"M={m}/realtime x1", [one_run(scn, "realtime", rt_s, work)])
    return out
