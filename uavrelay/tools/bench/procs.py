"""CPU time and peak memory of a run's processes, sampled from /proc for the PIDs in DIR/run.json.

A :class:`ProcSampler` thread reads DIR/run.json (the launcher rewrites it as it starts processes)
every ``period_s`` and, for each PID, ``/proc/<pid>/stat`` (user + system CPU seconds, and the start
time that tells a reused PID apart; also ``/proc/<pid>/task/<pid>/stat``, the main thread alone, which
in an agent is the one that steps the MPC, the rest being Zenoh's threads and message decoding) and
``/proc/<pid>/status`` (VmHWM, the peak resident set). A
process's final values are those of its last sample before it ended (at most ``period_s`` old; a
process that has exited but is not reaped yet still shows its final CPU times). The launcher itself
runs in the calling process: it is sampled as ``launcher`` (its figures include the sampler's).
:func:`by_kind` turns the samples into CPU share (cores: CPU seconds per wall second) over a wall
window, and the peak RSS, per process kind.
"""

from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CLK_TCK = os.sysconf("SC_CLK_TCK")
KINDS = ("agent", "world", "ground_station", "recorder", "router", "launcher")


def kind_of(name: str) -> str:
    """The process kind of a run.json name: uav7 → agent; world, ground_station, recorder, router."""
    if name.startswith("uav") and name[3:].isdigit():
        return "agent"
    return name if name in KINDS else "other"


def read_stat(pid: int, tid: int | None = None) -> tuple[float, int] | None:
    """(user + system CPU seconds, start time in clock ticks) of a process (or one of its threads)."""
    try:
        text = Path(f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat").read_text()
    except OSError:
        return None
    rest = text[text.rindex(")") + 2 :].split()  # fields from the 3rd (state) on
    return (int(rest[11]) + int(rest[12])) / CLK_TCK, int(rest[19])


def read_hwm_kb(pid: int) -> int | None:
    """VmHWM (peak resident set, KiB) of a process, or None (gone, or a zombie without memory)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def machine_busy_s() -> float | None:
    """CPU seconds the whole machine has been busy (all cores; not idle, not waiting on I/O), /proc/stat."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (sum(fields[:8]) - fields[3] - fields[4]) / CLK_TCK  # user … steal, less idle and iowait


def cores_over(samples: list[tuple[float, float]], t0_unix: float, t1_unix: float) -> float:
    """Mean cores busy over [t0, t1] from (unix s, CPU s) samples (the last one not after each end)."""

    def at(t: float) -> float:
        best = samples[0][1] if samples else 0.0
        for ts, c in samples:
            if ts > t:
                break
            best = c
        return best

    return (at(t1_unix) - at(t0_unix)) / max(t1_unix - t0_unix, 1e-9)


@dataclass
class Track:
    """The samples of one process."""

    name: str
    pid: int
    start: int  # /proc start time (clock ticks since boot): a reused PID has another one
    samples: list[tuple[float, float]] = field(default_factory=list)  # (unix s, CPU s)
    main: list[tuple[float, float]] = field(default_factory=list)  # the same, of its main thread alone
    hwm_kb: int = 0


class ProcSampler:
    """Samples every process named in DIR/run.json (and this process as ``launcher``) in a thread."""

    def __init__(self, run_dir: Path, period_s: float = 0.25) -> None:
        self.run_file = run_dir / "run.json"
        self.period_s = period_s
        self.tracks: dict[str, Track] = {}
        self.machine: list[tuple[float, float]] = []  # (unix s, busy CPU s of the whole machine)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, name="proc sampler", daemon=True)

    def __enter__(self) -> ProcSampler:
        self.thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=5.0)

    def _pids(self) -> dict[str, int]:
        try:
            pids = json.loads(self.run_file.read_text()).get("pids", {})
        except (OSError, ValueError):
            pids = {}
        return {str(n): int(p) for n, p in pids.items()} | {"launcher": os.getpid()}

    def sample(self) -> None:
        """One sample of every known process."""
        now = time.time()
        busy = machine_busy_s()
        if busy is not None:
            self.machine.append((now, busy))
        for name, pid in self._pids().items():
            st = read_stat(pid)
            if st is None:
                continue
            tr = self.tracks.get(name)
            if tr is None or tr.pid != pid:
                tr = self.tracks[name] = Track(name, pid, st[1])
            if tr.start != st[1]:  # the PID now belongs to another process
                continue
            tr.samples.append((now, st[0]))
            main = read_stat(pid, pid)  # the main thread (its id is the PID): an agent's MPC steps
            if main is not None:
                tr.main.append((now, main[0]))
            tr.hwm_kb = max(tr.hwm_kb, read_hwm_kb(pid) or 0)

    def _loop(self) -> None:
        while not self.stop.is_set():
            self.sample()
            self.stop.wait(self.period_s)


def by_kind(tracks: dict[str, Track], t0_unix: float, t1_unix: float) -> dict[str, dict[str, Any]]:
    """Per kind: processes, CPU share (cores) over [t0, t1] (sum, main threads, per process), CPU s, RSS."""
    out: dict[str, dict[str, Any]] = {}
    for tr in tracks.values():
        if not tr.samples:
            continue
        k = out.setdefault(
            kind_of(tr.name), {"processes": 0, "cpu_cores": 0.0, "cpu_s_total": 0.0, "peak_rss_mb": 0.0}
        )
        k["processes"] += 1
        k["cpu_cores"] += cores_over([(0.0, 0.0), *tr.samples], t0_unix, t1_unix)
        k["main_thread_cores"] = k.get("main_thread_cores", 0.0) + cores_over(
            [(0.0, 0.0), *tr.main], t0_unix, t1_unix
        )
        k["cpu_s_total"] += tr.samples[-1][1]
        k["peak_rss_mb"] = max(k["peak_rss_mb"], tr.hwm_kb / 1024.0)
    for k in out.values():
        k["cpu_cores_per_process"] = k["cpu_cores"] / k["processes"]
    return out
