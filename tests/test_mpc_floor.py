"""The MPC's link planes over rugged terrain: samples stay above the clearance floor (agents.mpc.linearise).

A case diagnosed on the corpus (ridges_nw_m8, seed 1, roadmap planner): UAV 8 at its slot, first relay of
a routed chain, its base link 95.5 dB against a limit of 110 dB. Samples of the reachable box lifted only
to the ground lay behind a ridge (156 dB), so the upper plane read 115 dB where the UAV was: a phantom
violation of 8 dB that sent the UAV 800 m off its slot. No sample may lie below terrain + clearance, where
the UAV may not fly.
"""

from __future__ import annotations

import numpy as np
from system_util import ROOT

from agents.mpc import MpcPlanner, reach_box
from agents.planes import box_samples
from agents.problem import LinkGoal, UavState, mpc_settings
from splat.terrain import SiteTerrain
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario

SCENARIO = ROOT / "scenarios" / "corpus" / "ridges_nw_m8.toml"


def test_a_link_plane_over_a_ridge_reads_the_loss_where_the_uav_is() -> None:
    scn = load_scenario(SCENARIO)
    model = build_world(scn).model
    site = SiteTerrain(model.terrain, model.frame)  # type: ignore[arg-type]
    settings = mpc_settings(scn)
    planner = MpcPlanner(scn.to_uav_limits(8), scn.to_airspace(), settings, site, model)
    pos, vel = np.array([-412.0, 571.6, 805.1]), np.array([-2.0, -13.26, 0.95])
    base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)
    goal = LinkGoal("base", 0, base, scn.base.max_loss_db - scn.mpc.link_margin_db, uav_is_tx=False)
    lo, hi = reach_box(pos, vel, planner.limits, settings.horizon, settings.ts_s)
    low = box_samples(lo, hi, planner.unit)
    low[:, 2] = np.maximum(low[:, 2], site.height_nearest_enu(low[:, 0], low[:, 1]) + 1.0)
    near_ground = model.loss_db(np.repeat(base[None], len(low), axis=0), low)
    true_db = float(model.loss_db(base[None], pos[None])[0])
    assert near_ground.max() > true_db + 30.0  # the box does reach behind the ridge near the ground

    _, planes, _ = planner.linearise(UavState(pos, vel), [goal])
    up, _ = planes[0]
    at_db = float(up.coef[:-1] @ pos + up.coef[-1])
    assert abs(at_db - true_db) < 2.0  # no phantom violation: the plane reads the loss where the UAV is
    assert at_db < goal.max_loss_db
