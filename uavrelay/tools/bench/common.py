"""Benchmark plumbing: repeated timing, statistics and the JSON report of design.md §10."""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def cpu_name() -> str:
    """The processor's model name (Linux /proc/cpuinfo), else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def time_runs(fn: Callable[[], object], runs: int, warmup: int = 1) -> list[float]:
    """Wall seconds of `runs` calls of fn after `warmup` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def summary(
    case: str,
    metric: str,
    unit: str,
    values: list[float] | np.ndarray,
    *,
    percentiles: bool = False,
    **extra: Any,
) -> dict[str, Any]:
    """One result row: median, min, max, mean and run count (p95/p99 with percentiles=True)."""
    v = np.asarray(values, dtype=np.float64)
    row: dict[str, Any] = {
        "case": case,
        "metric": metric,
        "unit": unit,
        "median": float(np.median(v)),
        "min": float(v.min()),
        "max": float(v.max()),
        "mean": float(v.mean()),
        "runs": int(v.size),
    }
    if percentiles:
        row["p95"] = float(np.percentile(v, 95))
        row["p99"] = float(np.percentile(v, 99))
    row.update(extra)
    return row


def commit_id() -> str:
    """The project's git commit (with "-dirty" for uncommitted changes), or "unknown" outside git."""
    top = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(
            ["git", "-C", str(top), "rev-parse", "--short=12", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(top), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")


def _reference_work() -> int:
    """A fixed CPU workload like the planner's: breadth-first search over a 150 × 150 grid in pure
    Python from each of 4 corners, then a 300 × 300 float64 matrix product; returns a checksum."""
    n = 150
    total = 0
    for start in (0, n - 1, n * (n - 1), n * n - 1):
        dist = [-1] * (n * n)
        dist[start] = 0
        frontier = [start]
        while frontier:
            nxt = []
            for c in frontier:
                r, k = divmod(c, n)
                for rr, kk in ((r - 1, k), (r + 1, k), (r, k - 1), (r, k + 1)):
                    if 0 <= rr < n and 0 <= kk < n and dist[rr * n + kk] < 0:
                        dist[rr * n + kk] = dist[c] + 1
                        nxt.append(rr * n + kk)
            frontier = nxt
        total += sum(dist)
    a = np.arange(300 * 300, dtype=np.float64).reshape(300, 300) / 1e5
    return total + int((a @ a).sum()) % 7


def reference_s(runs: int = 5) -> float:
    """Median wall seconds of the fixed reference workload (`_reference_work`), measured now.

    Every report carries it so that figures from machines of other speeds can be compared: a
    figure divided by its report's reference_s is in units of the reference."""
    return float(np.median(time_runs(_reference_work, runs)))


def report(bench: str, results: list[dict[str, Any]], **extra: Any) -> dict[str, Any]:
    """The whole JSON object one `uavrelay bench NAME --json` prints (with CPU, date and commit, and
    reference_s: the seconds of a fixed workload on this machine, measured at the end of the run)."""
    return {
        "bench": bench,
        "python": platform.python_version(),
        "cpu": cpu_name(),
        "reference_s": round(reference_s(), 4),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d"),
        "commit": commit_id(),
        **extra,
        "results": results,
    }


def provenance(rep: dict[str, Any], source: str) -> str:
    """A report's provenance line for the results page: file, CPU, Python, date, commit, and the
    reference workload's seconds when the report has them (``reference_s``)."""
    ref = rep.get("reference_s")
    return (
        f"`{source}`: {rep.get('cpu', 'unknown CPU')}, Python {rep.get('python', '?')}, "
        f"{rep.get('date', 'undated')}, commit `{rep.get('commit', 'unknown')}`"
        + (f", reference workload {ref:.4g} s" if isinstance(ref, int | float) else "")
    )


def write_whole(path: Path, text: str) -> None:
    """Write text to path through a temporary file in the same folder: whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def format_table(rep: dict[str, Any]) -> str:
    """A human-readable table of a report."""
    lines = [f"{rep['bench']} — Python {rep['python']} on {rep['cpu']}"]
    for r in rep["results"]:
        spread = f"[{r['min']:.4g} … {r['max']:.4g}]"
        tail = f" p99 {r['p99']:.4g}" if "p99" in r else ""
        lines.append(
            f"  {r['case']:<32} {r['metric']:<14} {r['median']:>12.4g} {r['unit']:<4} {spread}{tail}"
            f"  (n={r['runs']})"
        )
    return "\n".join(lines)
