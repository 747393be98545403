"""The results-page section of `uavrelay bench scale`: one row per fleet size, one column per figure.

The bench's rows (``M=<m>/<mode>[/<kind>]``, see uavrelay.tools.bench.scale) are pivoted into three
tables — lockstep, realtime ×1, peak memory — of medians, so the trend over the fleet size reads
down a column; the spread of each figure is in the JSON file. A run's load average and the cores
other work took from the machine are shown, since the bench may have run on a busy machine.
"""

from __future__ import annotations

import re
from typing import Any

from uavrelay.tools.bench.common import provenance

KINDS = ("agent", "agent main threads", "agent (each)", "world", "ground_station", "recorder", "router")


def _fmt(x: float | None, digits: int = 3) -> str:
    """A figure to `digits` significant digits, or an em dash."""
    return "—" if x is None else f"{x:.{digits}g}"


def _index(rep: dict[str, Any]) -> dict[tuple[str, str, str], dict[str, Any]]:
    """(fleet case "M=32/lockstep", part "" or "agent", metric) → row."""
    out: dict[tuple[str, str, str], dict[str, Any]] = {}
    for r in rep.get("results", []):
        m = re.match(r"^(M=\d+/[^/]+)(?:/(.*))?$", str(r.get("case", "")))
        if m:
            out[(m.group(1), m.group(2) or "", str(r.get("metric")))] = r
    return out


def _cases(idx: dict[tuple[str, str, str], dict[str, Any]], mode: str) -> list[str]:
    """The fleet cases of one mode (lockstep or realtime), by fleet size."""
    found = {c for c, _, _ in idx if c.split("/", 1)[1].startswith(mode)}
    return sorted(found, key=lambda c: (int(c.split("/")[0][2:]), c))


def _med(idx: dict[tuple[str, str, str], dict[str, Any]], case: str, part: str, metric: str) -> float | None:
    row = idx.get((case, part, metric))
    return None if row is None else float(row["median"])


def _table(idx: dict[tuple[str, str, str], dict[str, Any]], mode: str) -> list[str]:
    """The table of one mode: time, CPU cores per kind, bus traffic, step timers, late counts."""
    cases = _cases(idx, mode)
    if not cases:
        return []
    head = ["fleet", "wall/sim s", "start-up s", *(f"{k} cores" for k in KINDS), "machine", "other work"]
    head += [
        "msgs/sim s",
        "kB/sim s",
        "step ms p50/p99",
        "step CPU ms p50/p99",
        "missed",
        "late",
        "late ticks",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c in cases:
        wall = idx.get((c, "", "wall_per_sim_s"))
        cells = [c, "—" if wall is None else f"{wall['median']:.3g} [{wall['min']:.3g}–{wall['max']:.3g}]"]
        cells.append(_fmt(_med(idx, c, "", "startup_s")))
        cells += [_fmt(_med(idx, c, k, "cpu_cores"), 2) for k in KINDS]
        cells += [
            _fmt(_med(idx, c, "machine", "cpu_cores"), 2),
            _fmt(_med(idx, c, "other work", "cpu_cores"), 2),
        ]
        cells.append(_fmt(_med(idx, c, "bus", "messages_per_sim_s")))
        size = _med(idx, c, "bus", "bytes_per_sim_s")
        cells.append(_fmt(None if size is None else size / 1e3))
        for timer in ("agent step", "agent step_cpu"):
            cells.append(f"{_fmt(_med(idx, c, timer, 'p50_ms'))} / {_fmt(_med(idx, c, timer, 'p99_ms'))}")
        cells += [_fmt(_med(idx, c, "", n)) for n in ("missed_reports", "late_reports", "late_ticks")]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _memory(idx: dict[tuple[str, str, str], dict[str, Any]]) -> list[str]:
    """Peak RSS (VmHWM, MiB) of one process of each kind, per fleet (lockstep runs)."""
    cases = _cases(idx, "lockstep")
    kinds = [k for k in KINDS if not k.startswith("agent ")]
    lines = ["| fleet | " + " | ".join(f"{k} MiB" for k in kinds) + " |", "|---|" + "---|" * len(kinds)]
    for c in cases:
        lines.append("| " + " | ".join([c, *(_fmt(_med(idx, c, k, "peak_rss_mb")) for k in kinds)]) + " |")
    return lines


def render_scale(rep: dict[str, Any], source: str) -> str:
    """The scale bench's section of the results page."""
    idx = _index(rep)
    loads = [r.get("at_start") for r in rep.get("results", []) if r.get("metric") == "load_1min"]
    load = max((a[0] for run in loads if run for a in run), default=None)
    title = rep["bench"] + (" (quick sizes: plumbing, not figures)" if rep.get("quick") else "")
    prov = (
        provenance(rep, source) + f"; highest 1-min load average at a run's start {_fmt(load)} "
        "(other work's cores are in the table)"
    )
    lines = [f"## {title}", "", prov, ""]
    lines += ["Medians (lockstep: wall/sim s median [min–max]); cores = CPU seconds per wall second.", ""]
    for mode in ("lockstep", "realtime"):
        table = _table(idx, mode)
        if table:
            lines += [f"**{mode}**", "", *table, ""]
    if _cases(idx, "lockstep"):
        lines += ["**peak RSS of one process**", "", *_memory(idx), ""]
    return "\n".join(lines)
