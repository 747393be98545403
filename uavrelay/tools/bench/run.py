"""`uavrelay bench run`: paper scenario 1 as processes, lockstep wall time and realtime ×5 missed ticks.

The lockstep cases run with access control on (the default of `uavrelay run`; off with ``--no-acl``);
"access control overhead" compares lockstep runs without recording with and without it, interleaved.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

from uavrelay.tools.bench.common import summary
from uavrelay.tools.launcher import run as launch_run

SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "paper_scenario1.toml"


def _one(
    mode: str, speed: float | None, duration: float | None, recording: bool = True, acl: bool = True
) -> dict[str, Any]:
    """Run the scenario once as processes; its summary.json."""
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-") as d:
        out = Path(d) / "run"
        if launch_run(SCENARIO, out, mode, speed, duration, quiet=True, recording=recording, acl=acl) != 0:
            raise RuntimeError(f"the {mode} run failed (logs were in {out / 'logs'})")
        return dict(json.loads((out / "summary.json").read_text()))


def run(runs: int = 3, quick: bool = False, acl: bool = True) -> list[dict[str, Any]]:
    """Lockstep wall seconds over `runs` runs (access control on unless acl=False) and the access
    control overhead; realtime ×5 missed reports (one run)."""
    duration = 30.0 if quick else None
    n = 1 if quick else max(1, min(runs, 3))
    lock: list[dict[str, Any]] = []
    bare: list[dict[str, Any]] = []
    open_bus: list[dict[str, Any]] = []
    for _ in range(n):  # interleaved, so all see the same machine
        lock.append(_one("lockstep", None, duration, acl=acl))
        bare.append(_one("lockstep", None, duration, recording=False, acl=acl))
        open_bus.append(_one("lockstep", None, duration, recording=False, acl=not acl))
    with_acl, without = (bare, open_bus) if acl else (open_bus, bare)
    out = [
        summary(
            "paper_scenario1/lockstep",
            "wall_s",
            "s",
            [s["wall_s"] for s in lock],
            simulated_s=lock[0]["duration_s"],
            process_startup_excluded=True,
            acl=acl,
        ),
        summary("paper_scenario1/lockstep/no-recording", "wall_s", "s", [s["wall_s"] for s in bare], acl=acl),
        summary(
            "paper_scenario1/lockstep/no-recording/" + ("no-acl" if acl else "acl"),
            "wall_s",
            "s",
            [s["wall_s"] for s in open_bus],
            acl=not acl,
        ),
        summary(
            "access control overhead",
            "ratio",
            "x",
            [a["wall_s"] / b["wall_s"] for a, b in zip(with_acl, without, strict=True)],
        ),
        summary(
            "recording overhead",
            "ratio",
            "x",
            [a["wall_s"] / b["wall_s"] for a, b in zip(lock, bare, strict=True)],
        ),
    ]
    rt = _one("realtime", 5.0, duration, acl=acl)
    out.append(
        summary(
            "paper_scenario1/realtime x5",
            "missed_ticks",
            "ticks",
            [rt["missed_reports"]],
            simulated_s=rt["duration_s"],
            wall_s=rt["wall_s"],
        )
    )
    return out
