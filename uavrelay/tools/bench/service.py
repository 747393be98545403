"""`uavrelay bench service`: service of both paper scenarios over several fading seeds (lockstep, 300 s).

Issue 5's goal is stated for one seed; the fraction served after first service moves by tens of
percent from seed to seed (the shadowing decides which marginal chain holds), so this bench runs
seeds first_seed … first_seed + runs − 1 (`--first-seed`, default 1; use fresh seeds to check a
change tuned on others) of each scenario and reports, per target, the median and spread of
`served_fraction_since_first` and of first_served_t / straight_flight_s, and how many runs meet the
goals (≥ 0.9 and ≤ 1.5×).
"""

from __future__ import annotations

import json
import re
import tempfile
from pathlib import Path
from typing import Any

from uavrelay.tools.bench.common import summary
from uavrelay.tools.launcher import run as launch_run

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
NAMES = ("paper_scenario1", "paper_scenario2")
GOAL_SERVED = 0.9
GOAL_FIRST_RATIO = 1.5


def with_seed(text: str, seed: int) -> str:
    """A scenario's TOML text with its top-level seed set to `seed` (added before the first table)."""
    head, sep, rest = ("\n" + text).partition("\n[")
    head = re.sub(r"(?m)^seed\s*=.*\n?", "", head)
    return f"seed = {seed}" + head + sep + rest


def _one(name: str, seed: int, duration: float | None) -> dict[str, Any]:
    """Run scenario `name` once with `seed` as processes; its summary.json."""
    with tempfile.TemporaryDirectory(prefix="uavrelay-bench-") as d:
        scn = Path(d) / f"{name}.toml"
        scn.write_text(with_seed((SCENARIOS / f"{name}.toml").read_text(), seed))
        out = Path(d) / "run"
        if launch_run(scn, out, "lockstep", None, duration, quiet=True, recording=False) != 0:
            raise RuntimeError(f"{name} seed {seed} failed (logs were in {out / 'logs'})")
        return dict(json.loads((out / "summary.json").read_text()))


def run(runs: int = 5, quick: bool = False, first_seed: int = 1) -> list[dict[str, Any]]:
    """Per scenario and target: served fraction since first service and first-service ratio over seeds.

    Seeds first_seed … first_seed + runs − 1 (one seed with quick).
    """
    seeds = [first_seed] if quick else list(range(first_seed, first_seed + max(1, runs)))
    names = NAMES[:1] if quick else NAMES
    duration = 40.0 if quick else None
    out: list[dict[str, Any]] = []
    for name in names:
        sums = [_one(name, s, duration) for s in seeds]
        for target in sums[0]["targets"]:
            rows = [s["targets"][target] for s in sums]
            frac = [r["served_fraction_since_first"] or 0.0 for r in rows]
            ratio = [
                r["first_served_t"] / r["straight_flight_s"]
                if r["first_served_t"] is not None and r["straight_flight_s"]
                else None  # never served
                for r in rows
            ]
            timed = [x for x in ratio if x is not None]
            case = f"{name}/{target}"
            out.append(
                summary(
                    case,
                    "served_fraction_since_first",
                    "fraction",
                    frac,
                    seeds=seeds,
                    per_seed=frac,
                    runs_meeting_goal=sum(f >= GOAL_SERVED for f in frac),
                    goal=GOAL_SERVED,
                )
            )
            if timed:
                out.append(
                    summary(
                        case,
                        "first_served_over_straight_flight",
                        "ratio",
                        timed,
                        seeds=seeds,
                        per_seed=ratio,
                        never_served=len(ratio) - len(timed),
                        runs_meeting_goal=sum(x <= GOAL_FIRST_RATIO for x in timed),
                        goal=GOAL_FIRST_RATIO,
                    )
                )
    return out
