"""P_i's QP and the MPC step: hard limits, slacked soft constraints, update = rebuild, fallbacks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.mpc import MpcPlanner, MpcResult, hard_violation
from agents.planes import Plane
from agents.problem import LinkGoal, MpcSettings, UavState
from agents.qp import QpLayout, QpSolution, SubproblemQP
from splat.geo import EnuFrame
from splat.itm import free_space_loss_db
from splat.terrain import SiteTerrain, Terrain
from uavrelay.limits import Airspace, UavLimits

LIMITS = UavLimits(26.9, 19.1)
AIR = Airspace()
SET = MpcSettings()
TOL = 1e-6


class FreeSpace:
    """Free-space loss at 2.4 GHz: a smooth stand-in propagation model for the planner tests."""

    def loss_db(self, tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        return free_space_loss_db(
            np.maximum(np.linalg.norm(np.asarray(rx) - np.asarray(tx), axis=1), 1.0), 2400.0
        )


def _site() -> SiteTerrain:
    return SiteTerrain(Terrain(np.full((300, 500), 50.0), 63.35, 10.30, 1200, "flat"), EnuFrame(63.40, 10.40))


def _plane(rng: np.random.Generator, base: float, at: np.ndarray) -> Plane:
    """A random plane (≤ 0.05 dB/m) worth `base` dB at the point `at`."""
    g = rng.uniform(-0.05, 0.05, 3)
    return Plane(coef=np.append(g, base - g @ at), upper=True, n_samples=1, max_gap=0, mean_gap=0)


def _goals(rng: np.random.Generator, kinds: list[str]) -> list[LinkGoal]:
    out = []
    for i, kind in enumerate(kinds):
        peer = rng.uniform([500, 1250, 0], [5800, 5500, 600])
        if kind == "uav":
            out.append(LinkGoal("uav", i + 2, peer, 105.0, 85.0, uav_is_tx=bool(i % 2)))
        else:
            out.append(LinkGoal(kind, i, peer, float(rng.uniform(95, 115))))
    return out


def check_soft_constraints(
    qp: SubproblemQP,
    x: np.ndarray,
    pos: np.ndarray,
    terrain: Plane,
    planes: list[tuple[Plane, Plane | None]],
    goals: list[LinkGoal],
) -> None:
    """Every soft constraint of (6), (9), (12), (14) holds once its slack is added."""
    n = qp.layout.horizon
    v = x[: qp.n_v]
    q = dict(zip(qp.slacks, x[qp.n_v :], strict=True))
    p = pos + (qp.lift @ v).reshape(n, 3)
    assert min(q.values()) >= -TOL
    assert np.all(p[:, 0] <= AIR.x_max_m + q["x"] + TOL) and np.all(p[:, 0] >= AIR.x_min_m - q["x"] - TOL)
    assert np.all(p[:, 1] <= AIR.y_max_m + q["y"] + TOL) and np.all(p[:, 1] >= AIR.y_min_m - q["y"] - TOL)
    assert np.all(p[:, 2] <= AIR.z_max_m + q["z"] + TOL)
    assert np.all(p[:, 2] >= terrain(p[:, :2]) + AIR.clearance_m - q["z"] - TOL)
    for g, (up, low) in zip(goals, planes, strict=True):
        assert np.all(up(p) <= g.max_loss_db + q[g.name] + TOL)
        if g.kind == "uav":
            assert low is not None and g.min_loss_db is not None
            assert np.all(low(p) >= g.min_loss_db - q[g.name + "_lo"] - TOL)
            assert q[g.name + "_lo"] <= SET.lower_slack_max_db + TOL


kinds = st.tuples(st.booleans(), st.integers(0, 2), st.booleans()).map(
    lambda t: ["base"] * t[0] + ["uav"] * t[1] + ["target"] * t[2]
)


@settings(max_examples=120, deadline=None)
@given(st.integers(0, 2**31), kinds, st.booleans())
def test_qp_meets_hard_limits_and_slacked_constraints(
    seed: int, link_kinds: list[str], octagon: bool
) -> None:
    rng = np.random.default_rng(seed)
    goals = _goals(rng, link_kinds)
    limits = dataclasses.replace(LIMITS, octagon=octagon)
    qp = SubproblemQP(QpLayout.of(goals, SET.horizon), limits, AIR, SET)
    pos = rng.uniform([0, 800, 20], [6500, 6000, 800])
    v_prev = rng.uniform(-0.7, 0.7, 3) * limits.v_bounds()  # inside the square and the octagon
    terrain = Plane(np.append(rng.uniform(-0.2, 0.2, 2), rng.uniform(0, 500)), True, 1, 0.0, 0.0)
    planes = [
        (  # the lower planes start at ≥ 115 dB so the 85 dB bound (slack ≤ 20) stays reachable
            _plane(rng, rng.uniform(60, 140), pos),
            _plane(rng, rng.uniform(115, 140), pos) if g.kind == "uav" else None,
        )
        for g in goals
    ]
    G, lo, hi = qp.rows(pos, v_prev, terrain, planes, goals)
    sol = qp.solve(G, lo, hi)
    assert sol.solved, sol.status
    vel = sol.x[: qp.n_v].reshape(-1, 3)
    assert hard_violation(vel, v_prev, limits, SET.ts_s) <= TOL
    assert np.hypot(vel[:, 0], vel[:, 1]).max() <= LIMITS.s_bar_mps + TOL  # |v_xy| ≤ S̄ either way
    check_soft_constraints(qp, sol.x, pos, terrain, planes, goals)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31))
def test_update_gives_the_same_solution_as_a_fresh_build(seed: int) -> None:
    rng = np.random.default_rng(seed)
    goals = _goals(rng, ["base", "uav", "target"])
    qp = SubproblemQP(QpLayout.of(goals, SET.horizon), LIMITS, AIR, SET)
    for _ in range(4):
        pos = rng.uniform([600, 1300, 200], [5700, 5400, 550])
        v_prev = rng.uniform(-1, 1, 3) * LIMITS.v_bounds()
        terrain = Plane(np.array([0.01, -0.02, 80.0]), True, 1, 0.0, 0.0)
        planes = [
            (_plane(rng, 100.0, pos), _plane(rng, 95.0, pos) if g.kind == "uav" else None) for g in goals
        ]
        rows = qp.rows(pos, v_prev, terrain, planes, goals)
        updated = qp.solve(*rows)
        fresh = SubproblemQP(qp.layout, LIMITS, AIR, SET).solve(*rows)
        assert updated.solved and fresh.solved
        # the energy term is tiny (α ≈ 1e-4), so the optimum is flat in V: compare the objective tightly
        obj = [0.5 * s.x @ (qp.p_diag * s.x) + qp.c @ s.x for s in (updated, fresh)]
        assert obj[0] == pytest.approx(obj[1], rel=1e-6, abs=1e-7)
        # and x within the band that objective tolerance leaves along each coordinate, √(2·1e-7 / p_i):
        # at p_i = 1.8e-4 (a velocity) 0.033 m/s; seed 15963 differs by 0.016 m/s there (both optimal)
        band = np.sqrt(2e-7 / np.maximum(qp.p_diag, 1e-12))
        assert np.all(np.abs(updated.x - fresh.x) <= np.maximum(1e-2, band))


def _planner() -> MpcPlanner:
    return MpcPlanner(LIMITS, AIR, SET, _site(), FreeSpace())  # type: ignore[arg-type]


def test_duplicate_links_are_refused() -> None:
    g = LinkGoal("base", 0, np.zeros(3), 110.0)
    with pytest.raises(ValueError, match="twice"):
        QpLayout.of([g, g], 10)


def test_step_solves_and_rebuilds_only_when_the_layout_changes() -> None:
    pl = _planner()
    base = LinkGoal("base", 0, np.array([6000.0, 1000.0, 150.0]), 110.0, uav_is_tx=False)
    uav = LinkGoal("uav", 2, np.array([4000.0, 3000.0, 400.0]), 105.0, 85.0)
    state = UavState(np.array([3000.0, 3000.0, 400.0]), np.zeros(3))
    r1 = pl.step(state, [base, uav])
    r2 = pl.step(UavState(r1.positions_enu_m[0], r1.v_apply_mps), [base, uav], r1)
    assert r1.solved and r2.solved and pl.builds == 1
    pl.step(state, [base])
    assert pl.builds == 2
    assert set(r1.slacks) == {"x", "y", "z", "base", "uav2", "uav2_lo"}
    assert {"sampling", "pathloss", "lp", "qp", "total"} <= set(r1.timings_ms)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31), st.booleans(), st.booleans())
def test_fallbacks_meet_the_hard_limits_and_never_raise(
    seed: int, with_prev: bool, raise_error: bool
) -> None:
    rng = np.random.default_rng(seed)
    pl = _planner()
    goals = _goals(rng, ["base", "target"])
    state = UavState(
        rng.uniform([600, 1300, 200], [5700, 5400, 550]), rng.uniform(-1, 1, 3) * LIMITS.v_bounds()
    )
    prev = pl.step(UavState(state.pos_enu_m, state.vel_prev_mps), goals) if with_prev else None

    def broken(
        self: SubproblemQP, G: np.ndarray, h_l: np.ndarray, h_u: np.ndarray, **_: object
    ) -> QpSolution:
        if raise_error:
            raise RuntimeError("PIQP refused the data")
        return QpSolution(
            x=np.full(self.n_x, np.nan),
            solved=False,
            status="PIQP_MAX_ITER_REACHED",
            iterations=250,
            solve_s=0.0,
        )

    if prev is not None:  # the previous plan starts from this state's velocity: shift it
        state = UavState(state.pos_enu_m, prev.v_apply_mps)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(SubproblemQP, "solve", broken)
        res: MpcResult = pl.step(state, goals, prev)
    assert res.status == ("fallback_shift" if with_prev else "fallback_brake")
    assert hard_violation(res.velocities_mps, state.vel_prev_mps, LIMITS, SET.ts_s) <= TOL
    assert np.isnan(res.cost) and res.message
