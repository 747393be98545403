"""A process-free closed loop of several UAVs' planners under a fixed relay topology (tests and benchmarks).

Each tick every UAV solves its own P_i with the others' and the targets' current positions, then
all UAVs fly their first velocity (1). The true path loss of every kept link is evaluated at the
new positions, so a run reports how the plane-based constraints translate into real losses.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from agents.mpc import MpcPlanner, MpcResult
from agents.problem import LinkGoal, MpcSettings, UavState
from splat.pathloss import PathLossModel
from splat.terrain import SiteTerrain
from uavrelay.limits import Airspace, UavLimits

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RelayPlan:
    """A fixed topology in the paper's terms: φ (UAVs at the base), Ψ edges i → j, ξ (UAV → target)."""

    base_uavs: tuple[int, ...]
    uav_edges: tuple[tuple[int, int], ...]
    target_of: dict[int, int]  # UAV id → target index l (0-based)


@dataclass(frozen=True)
class LinkLimits:
    """Loss limits (dB): to the base, UAV–UAV band, and per target."""

    base_max_db: float = 110.0
    uav_min_db: float = 85.0
    uav_max_db: float = 105.0
    target_max_db: tuple[float, ...] = (112.0, 108.0)


def goals_for(
    uav: int,
    plan: RelayPlan,
    limits: LinkLimits,
    base: FloatArray,
    uav_pos: dict[int, FloatArray],
    target_pos: list[FloatArray],
) -> list[LinkGoal]:
    """The links UAV `uav` keeps under the plan (Eqs. 9, 12, 14), peers at their current positions."""
    goals = []
    if uav in plan.base_uavs:
        goals.append(LinkGoal("base", 0, base, limits.base_max_db, uav_is_tx=False))
    for i, j in plan.uav_edges:
        if uav in (i, j):
            peer = j if uav == i else i
            goals.append(
                LinkGoal("uav", peer, uav_pos[peer], limits.uav_max_db, limits.uav_min_db, uav_is_tx=uav == i)
            )
    if uav in plan.target_of:
        tl = plan.target_of[uav]
        goals.append(LinkGoal("target", tl, target_pos[tl], limits.target_max_db[tl]))
    return goals


@dataclass
class LoopLog:
    """What a closed-loop run recorded per tick: positions, velocities, results and true losses."""

    positions: list[dict[int, FloatArray]] = field(default_factory=list)
    velocities: list[dict[int, FloatArray]] = field(default_factory=list)
    results: list[dict[int, MpcResult]] = field(default_factory=list)
    true_loss: list[dict[tuple[int, str], float]] = field(default_factory=list)


def run_closed_loop(
    site: SiteTerrain,
    model: PathLossModel,
    limits: dict[int, UavLimits],
    start: dict[int, FloatArray],
    plan: RelayPlan,
    link_limits: LinkLimits,
    base: FloatArray,
    targets: Callable[[float], list[FloatArray]],
    steps: int,
    airspace: Airspace | None = None,
    settings: MpcSettings | None = None,
    clock: Callable[[], float] | None = None,
) -> LoopLog:
    """Step every UAV's planner `steps` times from rest at `start`; returns the log."""
    airspace = airspace or Airspace()
    settings = settings or MpcSettings()
    planners = {u: MpcPlanner(limits[u], airspace, settings, site, model, clock) for u in limits}
    pos = {u: np.asarray(p, dtype=np.float64) for u, p in start.items()}
    vel = {u: np.zeros(3) for u in limits}
    prev: dict[int, MpcResult | None] = dict.fromkeys(limits)
    log = LoopLog()
    for k in range(steps):
        t = k * settings.ts_s
        tgt = targets(t)
        results = {}
        for u, planner in planners.items():
            goals = goals_for(u, plan, link_limits, base, pos, tgt)
            results[u] = planner.step(UavState(pos[u], vel[u]), goals, prev[u])
        for u, r in results.items():
            vel[u] = r.v_apply_mps.copy()
            pos[u] = pos[u] + settings.ts_s * vel[u]
            prev[u] = r
        log.results.append(results)
        log.positions.append({u: p.copy() for u, p in pos.items()})
        log.velocities.append({u: v.copy() for u, v in vel.items()})
        log.true_loss.append(true_losses(model, plan, base, pos, targets(t + settings.ts_s)))
    return log


def true_losses(
    model: PathLossModel,
    plan: RelayPlan,
    base: FloatArray,
    pos: dict[int, FloatArray],
    targets: list[FloatArray],
) -> dict[tuple[int, str], float]:
    """True (model) loss of every link of the plan, keyed (uav, 'base' | 'uav<j>' | 'target<l>')."""
    keys, tx, rx = [], [], []
    for u in plan.base_uavs:
        keys.append((u, "base"))
        tx.append(base)
        rx.append(pos[u])
    for i, j in plan.uav_edges:
        keys.append((i, f"uav{j}"))
        tx.append(pos[i])
        rx.append(pos[j])
    for u, tl in plan.target_of.items():
        keys.append((u, f"target{tl}"))
        tx.append(pos[u])
        rx.append(targets[tl])
    loss = model.loss_db(np.array(tx), np.array(rx))
    return dict(zip(keys, map(float, loss), strict=True))
