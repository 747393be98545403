"""`uavrelay bench planner`: seconds of the chain planner on the paper geometry, cold warm-up and re-plans.

Per paper scenario and run, a fresh ground-station ``ChainMode`` searches every layout of its fleet
sizes (the warm-up, cold), then re-plans at 60, 120, 180 and 240 s with T1 where it will be 60 s on
and the scenario's fleet at each time (scenario 1 loses UAV 4 at 120 s; in scenario 2 it joins).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from ground_station.chain_mode import ChainMode
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench.common import summary
from world.sim import WorldSim

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
REPLAN_T_S = (60.0, 120.0, 180.0, 240.0)


def _one(name: str, times: tuple[float, ...]) -> tuple[float, list[float]]:
    """Warm-up seconds and the seconds of each re-plan, from a fresh planner."""
    scn = load_scenario(SCENARIOS / f"{name}.toml")
    sim = WorldSim(scn, build_world(scn))  # who flies when, and where the targets are
    cm = ChainMode(scn, sim.world.model)
    t0 = time.perf_counter()
    cm.warm_up()
    warm = time.perf_counter() - t0
    pos = {u.id: np.asarray(u.start_enu_m, dtype=np.float64) for u in scn.uavs}
    speeds = {u.id: (u.s_bar_mps, u.vz_bar_mps) for u in scn.uavs}
    plan, out, fleet = None, [], set(sim.candidates(0.0))
    for t in times:
        ids = sim.candidates(t)
        tg = [track.true_pos(t + scn.reconfiguration.lookahead_s) for track in sim.tracks]
        t0 = time.perf_counter()
        plan = cm.planner.plan(ids, pos, speeds, tg, plan, sorted(set(ids) - fleet))
        out.append(time.perf_counter() - t0)
        fleet = set(ids)
    return warm, out


def run(runs: int = 3, quick: bool = False) -> list[dict[str, Any]]:
    """Time the planner's warm-up and re-plans in both paper scenarios (quick: one re-plan, one run)."""
    times = REPLAN_T_S[:1] if quick else REPLAN_T_S
    results = []
    for name in ("paper_scenario1", "paper_scenario2"):
        warm, replans = [], []
        for _ in range(1 if quick else runs):
            w, r = _one(name, times)
            warm.append(w)
            replans += r
        results.append(summary(f"{name}/warm-up", "wall_s", "s", warm))
        results.append(summary(f"{name}/re-plan", "wall_s", "s", replans, replan_t_s=list(times)))
    return results
