"""`uavrelay diagnose DIR [--scenario F]`: why each target went unserved after first service (world.outage).

Reads DIR/trajectories.csv, DIR/losses.csv (faded losses) and DIR/summary.json (the topologies),
recomputes the model loss of each outage's chain at the true positions, and prints per target the
count of ticks served, without a chain, broken by fading and broken by placement, by relay count.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from world.dynamics import TargetTrack
from world.outage import outage_causes


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The diagnose command's flags."""
    p.add_argument("run_dir", type=Path, help="run directory (trajectories.csv, losses.csv, summary.json)")
    p.add_argument("--scenario", type=Path, default=None, help="its scenario (default DIR/scenario.toml)")
    p.add_argument(
        "--timeline",
        type=float,
        default=None,
        metavar="STEP_S",
        help="instead: every STEP_S, each target's planned chains, hop excess (dB), UAVs' distance to slot",
    )


def diagnose(run_dir: Path, scenario: Path | None = None) -> dict[str, Any]:
    """Per target: counts of each outage class from first service on, and the share with one relay."""
    from uavrelay.runtime import build_world
    from uavrelay.scenario import load_scenario

    scn = load_scenario(scenario or run_dir / "scenario.toml")
    model = build_world(scn).model
    summary = json.loads((run_dir / "summary.json").read_text())
    pos: dict[float, dict[str, np.ndarray]] = defaultdict(dict)
    with (run_dir / "trajectories.csv").open() as f:
        for r in csv.DictReader(f):
            xyz = np.array([float(r["x_m"]), float(r["y_m"]), float(r["z_m"])])
            pos[float(r["t_s"])][f"uav{int(float(r['uav']))}"] = xyz
    faded: dict[float, dict[str, float]] = defaultdict(dict)
    with (run_dir / "losses.csv").open() as f:
        for r in csv.DictReader(f):
            faded[float(r["t_s"])][r["link"]] = float(r["loss_db"])
    tracks = [TargetTrack(t.name, t.start_enu_m, t.velocity_enu_mps, t.report_period_s) for t in scn.targets]
    recs = sorted(summary["reconfigurations"], key=lambda r: r["t"])
    ticks = []
    for t in sorted(pos):
        now = [r for r in recs if r["t"] < t]  # made at tick t, in force from the next tick
        paths = now[-1]["paths"] if now else []
        nodes = dict(pos[t]) | {"base": np.asarray(scn.base.pos_enu_m, dtype=np.float64)}
        nodes |= {f"target{l}": tr.true_pos(t) for l, tr in enumerate(tracks)}
        ticks.append((t, paths, nodes, faded[t]))
    limits = scn.to_hop_limits()
    causes = outage_causes(ticks, len(tracks), limits, model.loss_db)
    out: dict[str, Any] = {"run": str(run_dir), "targets": {}}
    for tr, c in zip(tracks, causes, strict=True):
        down = {k: v for k, v in c.items() if k != "served"}
        one = sum(v for k, v in down.items() if k.endswith("/1relay"))
        n_down = sum(down.values())
        out["targets"][tr.name] = {"ticks": c, "one_relay_share_of_outages": one / n_down if n_down else 0.0}
    return out


def main(args: argparse.Namespace) -> int:
    """Print the diagnosis as JSON; returns 0, or 2 with a one-line error for a bad scenario or run."""
    try:
        if args.timeline is not None:
            from uavrelay.scenario import load_scenario
            from uavrelay.tools.chain_timeline import timeline

            scn = load_scenario(args.scenario or args.run_dir / "scenario.toml")
            print("\n".join(timeline(args.run_dir, scn, args.timeline)))
            return 0
        report = diagnose(args.run_dir, args.scenario)
    except (OSError, ValueError, KeyError) as exc:  # ScenarioError is a ValueError
        print(f"uavrelay diagnose: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=1))
    return 0
