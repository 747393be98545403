"""Recorded MPC steps: one UAV's inputs per tick from a short closed loop over a scenario, replayed alone.

A :class:`StepRecord` is everything ``MpcPlanner.step`` reads (own state, the links to keep with
their other ends' positions, the previous result) plus the plan it gave. ``record_scenario`` flies a
process-free closed loop (agents.closed_loop) of a scenario's UAVs under a chain topology (each
target served by a chain of UAVs from the base, as the ground station's chains do) on the
scenario's terrain, limits (its speed set) and MPC settings, with the agents' link margin.
``replay`` runs one UAV's records through a fresh planner in order, so warm starts and the QP
build are those of the recorded run: the same inputs give the same plans (deterministic).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

from agents.closed_loop import LinkLimits, RelayPlan, goals_for, run_closed_loop
from agents.mpc import MpcPlanner, MpcResult
from agents.problem import LinkGoal, MpcSettings, UavState, mpc_settings
from splat.pathloss import PathLossModel
from splat.terrain import SiteTerrain
from uavrelay.limits import Airspace, UavLimits
from uavrelay.scenario import Scenario

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class StepRecord:
    """One UAV's step inputs at one tick and the plan's first velocity (m/s) it gave."""

    uav: int
    tick: int
    state: UavState
    goals: tuple[LinkGoal, ...]
    prev: MpcResult | None
    v_apply_mps: FloatArray


@dataclass(frozen=True)
class Recording:
    """A scenario's recorded steps, the planners' setting and the terrain and model they ran on."""

    source: str
    site: SiteTerrain
    model: PathLossModel
    limits: dict[int, UavLimits]
    airspace: Airspace
    settings: MpcSettings
    steps: tuple[StepRecord, ...]

    def of_uav(self, uav: int) -> list[StepRecord]:
        """The records of one UAV in tick order."""
        return [s for s in self.steps if s.uav == uav]

    def planner(self, uav: int, clock: Callable[[], float] | None = None) -> MpcPlanner:
        """A fresh planner for the UAV, as in the recorded run."""
        return MpcPlanner(self.limits[uav], self.airspace, self.settings, self.site, self.model, clock)


def chain_plan(uav_ids: list[int], n_targets: int, per_chain: int) -> RelayPlan:
    """Chains base → u … u → target l of up to ``per_chain`` UAVs each, UAVs taken in id order.

    Consecutive chains' last UAVs are linked too (as in the paper's scenario 1 topology, where a
    UAV serving one target also relays for the other), so those UAVs keep three links.
    """
    ids = sorted(uav_ids)
    base: list[int] = []
    edges: list[tuple[int, int]] = []
    target_of: dict[int, int] = {}
    last: int | None = None
    for l in range(n_targets):
        chain = ids[l * per_chain : (l + 1) * per_chain]
        if not chain:
            break
        base.append(chain[0])
        edges.extend(pairwise(chain))
        if last is not None and last != chain[-1] and len(chain) > 1:
            edges.append((last, chain[-1]))
        target_of[chain[-1]] = l
        last = chain[-1]
    return RelayPlan(base_uavs=tuple(base), uav_edges=tuple(edges), target_of=target_of)


def record_scenario(
    scn: Scenario, site: SiteTerrain, model: PathLossModel, ticks: int, per_chain: int = 3
) -> Recording:
    """Fly the scenario's first UAVs ``ticks`` steps in chains to its targets and record every step.

    Chains hold up to ``per_chain`` UAVs each and as many as let every target have one.
    """
    uavs = [u.id for u in scn.initial_uavs()]
    per_chain = max(1, min(per_chain, len(uavs) // len(scn.targets)))  # every target gets a chain
    plan = chain_plan(uavs, len(scn.targets), per_chain)
    used = sorted({*plan.base_uavs, *(u for e in plan.uav_edges for u in e), *plan.target_of})
    margin = scn.mpc.link_margin_db
    link_limits = LinkLimits(
        base_max_db=scn.base.max_loss_db - margin,
        uav_min_db=scn.links.uav_min_loss_db,
        uav_max_db=scn.links.uav_max_loss_db - margin,
        target_max_db=tuple(t.max_loss_db - margin for t in scn.targets),
    )
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    starts = [np.asarray(t.start_enu_m, dtype=np.float64) for t in scn.targets]
    vels = [np.asarray(t.velocity_enu_mps, dtype=np.float64) for t in scn.targets]

    def targets(t_s: float) -> list[FloatArray]:
        return [p + t_s * v for p, v in zip(starts, vels, strict=True)]

    limits = {u: scn.to_uav_limits(u) for u in used}
    start = {u: np.asarray(scn.uav(u).start_enu_m, dtype=np.float64) for u in used}
    settings, airspace = mpc_settings(scn), scn.to_airspace()
    log = run_closed_loop(
        site, model, limits, start, plan, link_limits, base, targets, ticks, airspace, settings
    )
    records = []
    for k in range(ticks):
        pos = start if k == 0 else log.positions[k - 1]
        for u in used:
            vel = np.zeros(3) if k == 0 else log.velocities[k - 1][u]
            goals = goals_for(u, plan, link_limits, base, pos, targets(k * settings.ts_s))
            prev = None if k == 0 else log.results[k - 1][u]
            state = UavState(np.array(pos[u]), np.array(vel))
            records.append(StepRecord(u, k, state, tuple(goals), prev, log.results[k][u].v_apply_mps))
    return Recording(scn.name, site, model, limits, airspace, settings, tuple(records))


def replay(recording: Recording, uav: int, clock: Callable[[], float] | None = None) -> list[MpcResult]:
    """One UAV's recorded steps through a fresh planner, in tick order; the results."""
    planner = recording.planner(uav, clock)
    return [planner.step(s.state, list(s.goals), s.prev) for s in recording.of_uav(uav)]
