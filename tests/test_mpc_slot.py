"""Beyond the paper in the agents: the pull towards a planned slot (agents/qp.py, "chains" planner)."""

from __future__ import annotations

import numpy as np

from agents.mpc import MpcPlanner
from agents.problem import ROADMAP_SLOT_RADIUS_M, LinkGoal, MpcSettings, UavState
from splat.geo import EnuFrame
from splat.itm import free_space_loss_db
from splat.terrain import SiteTerrain, Terrain
from uavrelay.limits import Airspace, UavLimits


class FreeSpace:
    """Free-space loss at 2.4 GHz."""

    def loss_db(self, tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        d = np.maximum(np.linalg.norm(np.asarray(rx) - np.asarray(tx), axis=1), 1.0)
        return free_space_loss_db(d, 2400.0)


def _planner(weight: float) -> MpcPlanner:
    site = SiteTerrain(Terrain(np.full((300, 500), 50.0), 63.35, 10.30, 1200, "flat"), EnuFrame(63.40, 10.40))
    return MpcPlanner(UavLimits(26.9, 19.1), Airspace(), MpcSettings(slot_weight=weight), site, FreeSpace())


def test_a_slot_pulls_the_plan_and_no_pull_inside_its_box() -> None:
    state = UavState(np.array([3000.0, 3000.0, 300.0]), np.zeros(3))
    slot = np.array([4000.0, 3500.0, 400.0])
    goal = [LinkGoal("base", 0, np.array([6000.0, 1000.0, 150.0]), 140.0, uav_is_tx=False)]  # slack-free
    free = _planner(0.02).step(state, goal)
    pulled = _planner(0.02).step(state, goal, slot=slot)
    assert free.solved and pulled.solved
    # from hover at 1 m/s² the plan's end is at most 55 m further along an axis: it takes nearly all of it
    gap0 = np.abs(state.pos_enu_m - slot).max()
    assert np.abs(pulled.positions_enu_m[-1] - slot).max() < gap0 - 50.0
    assert np.linalg.norm(free.positions_enu_m[-1] - state.pos_enu_m) < 1.0  # without it, it hovers
    near = UavState(slot + np.array([10.0, -10.0, 5.0]), np.zeros(3))  # already inside the box
    stay = _planner(0.02).step(near, goal, slot=slot)
    assert np.abs(stay.velocities_mps).max() < 0.1
    off = _planner(0.0).step(state, goal, slot=slot)  # weight 0: the slot is ignored
    assert np.linalg.norm(off.positions_enu_m[-1] - state.pos_enu_m) < 1.0


def test_a_link_constraint_outweighs_the_slot() -> None:
    """A slot the base link cannot reach: the plan keeps the link within its limit rather than reach it."""
    state = UavState(np.array([5000.0, 2000.0, 300.0]), np.zeros(3))
    base = np.array([6000.0, 1000.0, 150.0])
    d = float(np.linalg.norm(state.pos_enu_m - base))
    lim = float(free_space_loss_db(np.array([d + 30.0]), 2400.0)[0])  # only 30 m of slack away from the base
    goal = [LinkGoal("base", 0, base, lim, uav_is_tx=False)]
    res = _planner(0.02).step(state, goal, slot=np.array([500.0, 5000.0, 300.0]))
    assert res.solved
    end = float(np.linalg.norm(res.positions_enu_m[-1] - base))
    assert end <= d + 30.0 + 5.0


def test_a_roadmap_slot_holder_rests_at_the_lattice_point_not_a_box_corner() -> None:
    """Under the roadmap planner a UAV comes to rest within ROADMAP_SLOT_RADIUS_M per axis of its slot.

    The planner's losses hold at the lattice point; 2 m off it (a 2 m box's corner, where the MPC
    stops) 0.75 % of the terrain links moved by more than 3 dB in a scan of islands_ne_m6 (one by
    18.6 dB: a profile that then crossed other terrain samples), none at 0.5 m.
    """
    site = SiteTerrain(Terrain(np.full((300, 500), 50.0), 63.35, 10.30, 1200, "flat"), EnuFrame(63.40, 10.40))
    settings = MpcSettings(slot_radius_m=ROADMAP_SLOT_RADIUS_M)
    planner = MpcPlanner(UavLimits(26.9, 19.1), Airspace(), settings, site, FreeSpace())
    slot = np.array([4000.0, 3500.0, 400.0])
    state = UavState(slot + np.array([-180.0, 120.0, -40.0]), np.zeros(3))  # within slot_hold_m: no links
    for _ in range(120):
        res = planner.step(state, [], slot=slot)
        state = UavState(res.positions_enu_m[0], res.velocities_mps[0])
    assert np.abs(state.pos_enu_m - slot).max() <= ROADMAP_SLOT_RADIUS_M + 1e-6
    assert np.linalg.norm(state.pos_enu_m - slot) <= 0.5 and np.abs(state.vel_prev_mps).max() < 0.05
