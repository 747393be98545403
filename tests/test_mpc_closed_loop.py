"""Closed loop without processes: paper scenario 1's four UAVs, a fixed relay topology, 300 s, itm backend."""

from __future__ import annotations

import numpy as np
import pytest

from agents.centralized import PairLink, solve_centralized
from agents.closed_loop import LinkLimits, LoopLog, goals_for, run_closed_loop
from agents.mpc import MpcPlanner, hard_violation
from agents.problem import MpcSettings, UavState
from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.terrain import SiteTerrain, Terrain
from uavrelay.limits import Airspace
from uavrelay.tools.bench.mpc import BASE, LIMITS, PLAN, START, targets

STEPS = 300
# The MPC meets each limit on its planes (the loss's local linear fit, Eq. 15) while the peers move too,
# so the true loss may end a fraction of a dB beyond the planned limit (0.012 dB seen on one CPU). The
# system plans inside its limits (mpc.link_margin_db, 3 dB by default); this loop plans 0.5 dB inside
# and the true losses must end inside the limits themselves.
PLAN_MARGIN_DB = 0.5
LIM = LinkLimits()
PLANNED = LinkLimits(
    LIM.base_max_db - PLAN_MARGIN_DB,
    LIM.uav_min_db + PLAN_MARGIN_DB,
    LIM.uav_max_db - PLAN_MARGIN_DB,
    tuple(t - PLAN_MARGIN_DB for t in LIM.target_max_db),
)


@pytest.fixture(scope="module")
def loop(terrain: Terrain, frame: EnuFrame) -> LoopLog:
    site = SiteTerrain(terrain, frame)
    start = {u: np.array(p) for u, p in START.items()}
    return run_closed_loop(site, ItmModel(terrain, frame), LIMITS, start, PLAN, PLANNED, BASE, targets, STEPS)


def test_hard_limits_are_never_violated(loop: LoopLog) -> None:
    for u, lim in LIMITS.items():
        vel = np.array([v[u] for v in loop.velocities])
        assert hard_violation(vel, np.zeros(3), lim, 1.0) <= 1e-6
    assert all(r.solved for res in loop.results for r in res.values()), "a step fell back"


def _true_loss(loop: LoopLog, u: int, name: str) -> float:
    """UAV u's true loss (dB) at the end on the link its goal `name` keeps ("base", "uavN", "targetN")."""
    last = loop.true_loss[-1]
    if (u, name) in last:
        return last[(u, name)]
    return last[(int(name[len("uav") :]), f"uav{u}")]  # a UAV–UAV link is logged once, by the lower id


def _planned_limit(name: str) -> float:
    """The loop's planned limit (dB) of a goal's slack key: a maximum, or the UAV–UAV minimum (_lo)."""
    if name == "base":
        return PLANNED.base_max_db
    if name.startswith("uav"):
        return PLANNED.uav_min_db if name.endswith("_lo") else PLANNED.uav_max_db
    return PLANNED.target_max_db[int(name[len("target") :])]


def test_slacks_vanish_off_the_limits_and_true_losses_end_inside_them(loop: LoopLog) -> None:
    """At the end no box slack is left, and a link slack only where its UAV rides that link's planned
    limit (its true loss within PLAN_MARGIN_DB of it): the plane, an upper fit over the reachable box,
    reads a little above the loss at an active limit. The loop's last steps depend on the CPU's
    floating point: on one AMD EPYC (AVX-512) UAV 4 still moved at 1-8 m/s at step 300 along its
    target's planned limit (true loss 107.3-107.6 dB, planned 107.5, limit 108), its target slack
    0.09-1.7 dB over the last 30 steps; on others every slack had reached zero."""
    final = loop.results[-1]
    for u, r in final.items():
        for name, slack in r.slacks.items():
            if slack <= 1e-3:
                continue
            assert name not in ("x", "y", "z"), (u, r.slacks)  # the airspace box is met
            key = name.removesuffix("_lo")
            gap = abs(_true_loss(loop, u, key) - _planned_limit(name))
            assert gap <= PLAN_MARGIN_DB, (u, name, slack, gap)
    lim = LIM
    for (u, name), loss in loop.true_loss[-1].items():
        if name == "base":
            assert loss <= lim.base_max_db, (u, name, loss)
        elif name.startswith("uav"):
            assert lim.uav_min_db <= loss <= lim.uav_max_db, (u, name, loss)
        else:
            assert loss <= lim.target_max_db[int(name[len("target") :])], (u, name, loss)
    # and the UAVs did have to fly there: at the start the targets were out of reach
    first = loop.true_loss[0]
    assert first[(3, "target0")] > 150 and first[(4, "target1")] > 150


def test_centralized_p0_on_states_of_the_loop(loop: LoopLog, terrain: Terrain, frame: EnuFrame) -> None:
    site = SiteTerrain(terrain, frame)
    model = ItmModel(terrain, frame)
    planners = {u: MpcPlanner(LIMITS[u], Airspace(), MpcSettings(), site, model) for u in LIMITS}
    pairs = [PairLink(i, j, 85.0, 105.0) for i, j in PLAN.uav_edges]
    for k in (1, 100, 299):
        pos, vel = loop.positions[k - 1], loop.velocities[k - 1]
        states = {u: UavState(pos[u], vel[u]) for u in LIMITS}
        goals = {u: goals_for(u, PLAN, LinkLimits(), BASE, pos, targets(float(k))) for u in LIMITS}
        res = solve_centralized(planners, states, goals, pairs)
        assert res.solved, res.status
        for u in LIMITS:
            assert hard_violation(res.velocities_mps[u], vel[u], LIMITS[u], 1.0) <= 1e-6
        assert all(a >= -1e-6 and b >= -1e-6 for a, b in res.pair_slacks.values())
        # without UAV–UAV links P_0 separates into the P_i: the costs add up exactly
        own = {u: [g for g in goals[u] if g.kind != "uav"] for u in LIMITS}
        alone = solve_centralized(planners, states, own, [])
        total = sum(planners[u].step(states[u], own[u]).cost for u in LIMITS)
        assert alone.cost == pytest.approx(total, rel=1e-5, abs=1e-6)
