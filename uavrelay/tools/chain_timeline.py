"""`uavrelay diagnose DIR --timeline`: per target, its planned chains over time (roadmap planner).

Reads the ground station's log (each topology's reason ends with ``planned [...]``, the plan's chains
in UAV ids, and a ``slots {...}`` line follows), DIR/summary.json (the routed paths of each
version), DIR/trajectories.csv and DIR/losses.csv (measured, faded losses). Every `step_s` it prints,
per target, each planned chain with R (routed) or p (waiting), each hop's measured loss minus its
limit (dB, > 0: the hop fails), and each UAV's distance to its slot (m); routed chains outside the
plan (kept until the new one is admitted) follow as ``old``.
"""

from __future__ import annotations

import ast
import csv
import itertools
import json
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from uavrelay.scenario import Scenario

_TOPO = re.compile(r"t=(\d+) s topology v(\d+) \((.*)\) unserved")
_SLOTS = re.compile(r"t=(\d+) s slots (.*)$")
_PLANNED = re.compile(r"planned (\[.*\])$")

Plans = list[tuple[float, list[list[list[int]]]]]
Slots = list[tuple[float, dict[int, np.ndarray]]]


def read_log(path: Path) -> tuple[Plans, Slots]:
    """The planned chains (t, per target its chains) and slots (t, UAV → ENU m) in a ground station log."""
    plans: Plans = []
    slots: Slots = []
    for line in path.read_text().splitlines():
        m = _TOPO.search(line)
        if m and (pm := _PLANNED.search(m.group(3))):
            plans.append((float(m.group(1)), ast.literal_eval(pm.group(1))))
        s = _SLOTS.search(line)
        if s:
            slots.append(
                (float(s.group(1)), {int(k): np.asarray(v) for k, v in json.loads(s.group(2)).items()})
            )
    return plans, slots


def _latest(items: list[tuple[float, Any]], t_s: float) -> Any:
    """The last item made before tick t_s (in force from the next tick), or None."""
    got = [v for t, v in items if t < t_s]
    return got[-1] if got else None


def timeline(run_dir: Path, scn: Scenario, step_s: float = 10.0) -> list[str]:
    """The lines of the timeline (see the module)."""
    plans, slots = read_log(run_dir / "logs" / "ground_station.log")
    pos: dict[float, dict[int, np.ndarray]] = defaultdict(dict)
    with (run_dir / "trajectories.csv").open() as f:
        for r in csv.DictReader(f):
            pos[float(r["t_s"])][int(float(r["uav"]))] = np.array(
                [float(r[k]) for k in ("x_m", "y_m", "z_m")]
            )
    meas: dict[float, dict[str, float]] = defaultdict(dict)
    with (run_dir / "losses.csv").open() as f:
        for r in csv.DictReader(f):
            meas[float(r["t_s"])][r["link"]] = float(r["loss_db"])
    summ = json.loads((run_dir / "summary.json").read_text())
    recs = sorted(summ["reconfigurations"], key=lambda r: r["t"])
    lim = scn.to_hop_limits()
    out: list[str] = []
    for l, tgt in enumerate(scn.targets):
        row = summ["targets"][tgt.name]
        out.append(f"{tgt.name}: served after first {row['served_fraction_since_first']:.3f}")
        line = row["served_timeline"]
        for t in sorted(pos):
            if t % step_s:
                continue
            plan = _latest(plans, t) or []
            sl = _latest(slots, t) or {}
            rec = _latest([(r["t"], r) for r in recs], t)
            routed = {tuple(p[1]) for p in (rec["paths"] if rec else []) if p[0] == l}
            chains = [tuple(c) for c in plan[l]] if l < len(plan) else []
            cells = [_cell(c, l, routed, meas[t], pos[t], sl, lim) for c in chains]
            old = sorted(routed - set(chains))
            served = line[int(t)] if int(t) < len(line) else "?"
            out.append(f"{t:6.0f} {served} " + " | ".join(cells) + (f" old {old}" if old else ""))
    return out


def _cell(
    chain: tuple[int, ...],
    l: int,
    routed: set[tuple[int, ...]],
    meas: dict[str, float],
    pos: dict[int, np.ndarray],
    slots: dict[int, np.ndarray],
    lim: Any,
) -> str:
    """One chain: its UAVs, R/p, each hop's measured − limit (dB), each UAV's distance to its slot (m)."""
    hops = [("base", f"uav{chain[0]}", lim.of("base", l))]
    hops += [(f"uav{a}", f"uav{b}", lim.of("uav", l)) for a, b in itertools.pairwise(chain)]
    hops += [(f"uav{chain[-1]}", f"target{l}", lim.of("target", l))]

    def excess(a: str, b: str, m: float) -> str:
        v = meas.get(f"{a}|{b}", meas.get(f"{b}|{a}"))
        return "?" if v is None else f"{v - m:+.0f}"

    dist = [f"{np.linalg.norm(pos[u] - slots[u]):.0f}" if u in slots and u in pos else "?" for u in chain]
    mark = "R" if chain in routed else "p"
    return f"{list(chain)}{mark} hops[{' '.join(excess(*h) for h in hops)}] to-slot[{' '.join(dist)}]"
