"""`uavrelay bench mpc`: one UAV's MPC step (N = 10, three links) in a closed loop of paper scenario 1.

Split into sampling, path loss, LPs and QP; and P_0 against the sum of the P_i (design.md §10). The
limits are paper scenario 1's, with its speed set (``Scenario.to_uav_limits``). Then recorded link
states (agents.step_record) of the paper's scenarios and of the corpus, replayed on one agent alone:
``replay/<source>/…`` rows (source ``paper``, ``corpus`` and each scenario), see mpc_replay.
"""

from __future__ import annotations

import time
from functools import cache
from typing import Any

import numpy as np

from agents.centralized import PairLink, solve_centralized
from agents.closed_loop import LinkLimits, RelayPlan, goals_for, run_closed_loop
from agents.mpc import MpcPlanner, reach_box
from agents.planes import unit_samples
from agents.problem import MpcSettings, UavState
from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain
from uavrelay.limits import Airspace, UavLimits
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench import mpc_replay
from uavrelay.tools.bench.common import summary

# Paper scenario 1 (design.md §9), with a topology in which UAVs 3 and 4 keep three links each.
# The paper's own speed set (square), kept for the closed-loop tests; the bench flies paper_limits().
LIMITS = {
    1: UavLimits(20.4, 14.4),
    2: UavLimits(20.4, 14.4),
    3: UavLimits(26.9, 19.1),
    4: UavLimits(26.9, 19.1),
}


@cache
def paper_limits() -> dict[int, UavLimits]:
    """UAVs 1–4's limits in paper scenario 1, with the scenario's speed set."""
    scn = load_scenario(mpc_replay.SCENARIOS / "paper_scenario1.toml")
    return {u: scn.to_uav_limits(u) for u in (1, 2, 3, 4)}


START = {
    1: (5500.0, 1500.0, 300.0),
    2: (5750.0, 1500.0, 300.0),
    3: (5500.0, 1750.0, 300.0),
    4: (5750.0, 1750.0, 300.0),
}
BASE = np.array([6000.0, 1000.0, 150.0])
PLAN = RelayPlan(base_uavs=(1, 2), uav_edges=((1, 3), (2, 4), (3, 4)), target_of={3: 0, 4: 1})
THREE_LINK_UAVS = (3, 4)


def targets(t_s: float) -> list[np.ndarray]:
    """T1 moving east at 8 m/s from (100, 6000, 10); T2 fixed at (5000, 6000, 10)."""
    return [np.array([100.0 + 8.0 * t_s, 6000.0, 10.0]), np.array([5000.0, 6000.0, 10.0])]


def run(runs: int = 5, quick: bool = False) -> list[dict[str, Any]]:
    """Closed-loop step timings of the three-link UAVs, and P_0 vs Σ P_i on states of that loop."""
    limits = paper_limits()
    frame = EnuFrame(*DEFAULT_ORIGIN)
    terrain = synthetic_terrain(frame, 1)
    site = SiteTerrain(terrain, frame)
    model = ItmModel(terrain, frame)
    steps = 20 if quick else 200
    start = {u: np.array(p) for u, p in START.items()}
    log = run_closed_loop(
        site, model, limits, start, PLAN, LinkLimits(), BASE, targets, steps, clock=time.perf_counter
    )
    tm: dict[str, list[float]] = {k: [] for k in ("total", "sampling", "pathloss", "lp", "qp")}
    for res in log.results[2:]:  # the first steps build the QPs
        for u in THREE_LINK_UAVS:
            for k in tm:
                tm[k].append(res[u].timings_ms[k])
    n_links = len(goals_for(3, PLAN, LinkLimits(), BASE, start, targets(0.0)))
    out = [
        summary(
            "step",
            "ms",
            "ms",
            tm["total"],
            percentiles=True,
            horizon=10,
            kept_links=n_links,
            steps=len(tm["total"]),
        )
    ]
    for k in ("sampling", "pathloss", "lp", "qp"):
        out.append(summary(f"step/{k}", "ms", "ms", tm[k], percentiles=True))
    # P_0 against the sum of the P_i on the same states (every tenth tick of the loop)
    settings, air = MpcSettings(), Airspace()
    planners = {u: MpcPlanner(limits[u], air, settings, site, model) for u in limits}
    pairs = [PairLink(i, j, 85.0, 105.0) for i, j in PLAN.uav_edges]
    p0_ms, dist_ms, gaps = [], [], []
    ticks = range(1, steps, max(1, steps // (4 if quick else 20)))
    for tick in ticks:
        pos, vel = log.positions[tick - 1], log.velocities[tick - 1]
        states = {u: UavState(pos[u], vel[u]) for u in limits}
        goals = {u: goals_for(u, PLAN, LinkLimits(), BASE, pos, targets(float(tick))) for u in limits}
        t0 = time.perf_counter()
        dist = sum(planners[u].step(states[u], goals[u]).cost for u in limits)
        t1 = time.perf_counter()
        central = solve_centralized(planners, states, goals, pairs)
        t2 = time.perf_counter()
        dist_ms.append((t1 - t0) * 1e3)
        p0_ms.append((t2 - t1) * 1e3)
        gaps.append(100.0 * (dist - central.cost) / max(central.cost, 1e-9))
    out.append(summary("P0", "ms", "ms", p0_ms, percentiles=True, uavs=len(limits), qp_only=False))
    out.append(summary("sum Pi", "ms", "ms", dist_ms, percentiles=True, uavs=len(limits)))
    out.append(summary("P0 vs sum Pi", "cost_gap_pct", "%", gaps, states=len(gaps)))
    out.extend(sample_designs(log, site, model, quick))
    out.extend(mpc_replay.run(quick))
    del runs
    return out


DESIGNS = ("grid:2", "halton:12", "grid:3", "halton:40", "grid:4")


def sample_designs(log: Any, site: SiteTerrain, model: ItmModel, quick: bool) -> list[dict[str, Any]]:
    """Plane error against the true loss, and cost, of each sample design on states of the closed loop.

    For each state: the upper plane's excess over the true loss at the point the UAV reached next
    (dB; ≥ 0 is conservative), the share of random reachable points where the true loss exceeds the
    upper plane by more than 0.1 dB (the plane is not an upper bound there), and the linearisation time.
    """
    limits = paper_limits()
    rng = np.random.default_rng(5)
    ticks = range(2, len(log.positions) - 1, 40 if quick else 6)
    out = []
    for design in DESIGNS[:2] if quick else DESIGNS:
        planner = {
            u: MpcPlanner(limits[u], Airspace(), MpcSettings(samples=design), site, model) for u in limits
        }
        excess, unsafe, secs = [], [], []
        for tick in ticks:
            pos, vel = log.positions[tick - 1], log.velocities[tick - 1]
            for u in THREE_LINK_UAVS:
                goals = goals_for(u, PLAN, LinkLimits(), BASE, pos, targets(float(tick)))
                t0 = time.perf_counter()
                _, planes, _ = planner[u].linearise(UavState(pos[u], vel[u]), goals)
                secs.append((time.perf_counter() - t0) * 1e3)
                lo, hi = reach_box(pos[u], vel[u], limits[u], 10, 1.0)
                probe = np.vstack([log.positions[tick][u], rng.uniform(lo, hi, (30, 3))])
                for g, (up, _) in zip(goals, planes, strict=True):
                    peer = np.broadcast_to(g.peer_pos_enu_m, probe.shape)
                    true = model.loss_db(probe, peer) if g.uav_is_tx else model.loss_db(peer, probe)
                    gap = up(probe) - true
                    excess.append(float(gap[0]))
                    unsafe.append(100.0 * float(np.mean(gap[1:] < -0.1)))
        out.append(
            summary(
                f"planes/{design}",
                "excess_at_reached_db",
                "dB",
                excess,
                percentiles=True,
                samples=int(unit_samples(design).shape[0]),
            )
        )
        out.append(summary(f"planes/{design}", "unsafe_pct", "%", unsafe))
        out.append(summary(f"planes/{design}", "linearise_ms", "ms", secs, percentiles=True))
    return out
