"""The MPC step's shortcuts give what the plain computation gives; recorded steps replay to the same plans."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.mpc import MpcPlanner, unique_rows
from agents.planes import TerrainPlanes, fit_plane, fit_plane_pair, terrain_plane, terrain_samples
from agents.problem import LinkGoal, MpcSettings, UavState
from agents.qp import QpLayout, SubproblemQP
from agents.step_record import chain_plan, record_scenario, replay
from splat.families import terrain_from_family_spec
from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.terrain import SiteTerrain
from uavrelay.limits import Airspace, UavLimits
from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from uavrelay.tools.bench.mpc_replay import SCENARIOS

samples = st.integers(3, 40).flatmap(
    lambda n: st.tuples(
        st.lists(st.tuples(*[st.floats(-300, 300)] * 3), min_size=n, max_size=n, unique=True),
        st.lists(st.floats(60.0, 160.0), min_size=n, max_size=n),
    )
)


@settings(max_examples=150, deadline=None)
@given(samples)
def test_plane_pair_is_the_two_separate_fits(data: tuple[list, list]) -> None:
    """One hull for both planes: the same planes as two fits, each a bound of every sample."""
    pts, y = np.array(data[0]), np.array(data[1])
    up, low = fit_plane_pair(pts, y)
    ref_up, ref_low = fit_plane(pts, y, upper=True), fit_plane(pts, y, upper=False)
    tol = 1e-7 * (1 + np.abs(y).max())
    assert np.all(up(pts) >= y - tol) and np.all(low(pts) <= y + tol)
    centre = pts.mean(axis=0)
    assert up(centre) == pytest.approx(ref_up(centre), abs=1e-6)
    assert low(centre) == pytest.approx(ref_low(centre), abs=1e-6)
    if up.method == ref_up.method == "hull":
        np.testing.assert_allclose(up.coef, ref_up.coef, rtol=1e-9, atol=1e-9)
    if low.method == ref_low.method == "hull":
        np.testing.assert_allclose(low.coef, ref_low.coef, rtol=1e-9, atol=1e-9)


def test_unique_rows_is_numpy_unique() -> None:
    rng = np.random.default_rng(3)
    for k in range(300):
        pts = rng.uniform(-5, 5, (20, 3)).round(k % 3)
        pts[k % 20] = pts[(k * 7) % 20]  # a duplicate
        pts[:, 2] = np.where(rng.random(20) < 0.5, 1.0, pts[:, 2])  # samples lifted to one height
        assert np.array_equal(unique_rows(pts), np.unique(pts, axis=0))


@pytest.fixture(scope="module")
def relief() -> SiteTerrain:
    """A corpus terrain family (real relief of hundreds of metres) at 61.5° N."""
    frame = EnuFrame(61.5, 7.5)
    return SiteTerrain(terrain_from_family_spec("family:ridges:3", frame), frame)


def test_terrain_plane_reused_over_ticks_is_the_fresh_plane_and_above_every_lattice_point(
    relief: SiteTerrain,
) -> None:
    """A box drifting a few metres a tick: the reused plane equals a fresh fit and bounds the box's points."""
    planes = TerrainPlanes(relief)
    for k in range(80):
        centre = np.array([300.0 + 7.0 * k, 400.0 - 3.0 * k])
        half = 150.0 + 40.0 * (k % 3 == 0)
        lo, hi = centre - half, centre + half
        skip = 900.0 if k % 10 == 0 else None  # now and then the terrain cannot bind
        got = planes.plane(lo, hi, skip_below_m=skip)
        want = terrain_plane(relief, lo, hi, skip_below_m=skip)
        np.testing.assert_array_equal(got.coef, want.coef)
        assert got.method == want.method
        xy, h = terrain_samples(relief, lo, hi)
        assert got.n_samples == h.size and np.all(got(xy) >= h - 1e-6)
    assert 0 < planes.reused < 80


def _goals() -> list[LinkGoal]:
    return [
        LinkGoal("base", 0, np.array([0.0, 0.0, 523.0]), 107.0, uav_is_tx=False),
        LinkGoal("uav", 2, np.array([-40.0, 420.0, 760.0]), 102.0, 85.0, uav_is_tx=True),
        LinkGoal("target", 1, np.array([2681.2, 2249.8, 590.0]), 109.0),
    ]


def test_qp_rows_of_a_reused_qp_equal_a_fresh_build(relief: SiteTerrain) -> None:
    """The rows fixed by the layout are built once: later ticks' (G, h_l, h_u) equal a new QP's."""
    limits, air, s = UavLimits(20.4, 14.4, octagon=True), Airspace(), MpcSettings()
    model = ItmModel(relief.terrain, relief.frame)
    planner = MpcPlanner(limits, air, s, relief, model)
    goals = _goals()
    qp = SubproblemQP(QpLayout.of(goals, s.horizon, slot=True), limits, air, s)
    slot = np.array([500.0, 900.0, 780.0])
    for pos, vel in [((150.0, 380.0, 770.0), (0, 0, 0)), ((170.0, 390.0, 765.0), (5, 2, -1))]:
        state = UavState(np.array(pos), np.array(vel, dtype=float))
        terrain, planes, _ = planner.linearise(state, goals)
        got = qp.rows(state.pos_enu_m, state.vel_prev_mps, terrain, planes, goals, slot)
        fresh = SubproblemQP(qp.layout, limits, air, s)
        want = fresh.rows(state.pos_enu_m, state.vel_prev_mps, terrain, planes, goals, slot)
        for a, b in zip(got, want, strict=True):
            np.testing.assert_array_equal(a, b)
    # acceleration, octagon faces (2), airspace x, y (2 each) and ceiling, the slot box (2)
    assert len(qp._const_rows) == 10


def test_chain_plan_links_chains_to_the_base_and_their_targets() -> None:
    plan = chain_plan([4, 1, 3, 2, 5, 6, 7], 2, 3)
    assert plan.base_uavs == (1, 4)
    assert plan.uav_edges == ((1, 2), (2, 3), (4, 5), (5, 6), (3, 6))
    assert plan.target_of == {3: 0, 6: 1}


def test_recorded_corpus_steps_replay_to_the_same_plans() -> None:
    """A corpus scenario's short closed loop, recorded, replays on fresh planners to identical plans."""
    scn = load_scenario(SCENARIOS / "corpus" / "ridges_ne_m4.toml")
    world = build_world(scn)
    rec = record_scenario(scn, world.site, world.model, ticks=5)
    assert set(rec.limits) == {1, 2, 3, 4} and len(rec.steps) == 20
    assert rec.limits[1] == scn.to_uav_limits(1)  # the scenario's speed set
    assert {len(s.goals) for s in rec.steps} == {2, 3}
    for uav in rec.limits:
        mine = rec.of_uav(uav)
        assert [s.tick for s in mine] == list(range(5))
        assert mine[0].prev is None and all(s.prev is not None for s in mine[1:])
        for res, step in zip(replay(rec, uav), mine, strict=True):
            np.testing.assert_array_equal(res.v_apply_mps, step.v_apply_mps)
