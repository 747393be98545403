"""The world owns the physics: a command is held to the UAV's hard limits (3)–(5) before it is flown."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from uavrelay.limits import UavLimits
from world.physics import COMMAND_TOL_MPS, apply_command

LIMITS = (
    UavLimits(20.4, 14.4, (1.0, 1.0, 1.0), octagon=True),
    UavLimits(26.9, 19.1, (1.0, 2.0, 0.5), octagon=False),
)
vec = st.lists(st.floats(-200.0, 200.0), min_size=3, max_size=3)


def _inside(v: np.ndarray, prev: np.ndarray, lim: UavLimits, ts: float) -> bool:
    step = ts * np.asarray(lim.accel_mps2)
    return lim.speed_excess_mps(v) <= COMMAND_TOL_MPS and bool(np.all(np.abs(v - prev) <= step + 1e-9))


@given(cmd=vec, frac=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3), which=st.integers(0, 1))
def test_the_flown_velocity_is_always_within_both_limits(
    cmd: list[float], frac: list[float], which: int
) -> None:
    lim = LIMITS[which]
    prev = np.asarray(frac) * lim.v_bounds() * 0.6  # a feasible previous velocity (inside the octagon too)
    out = apply_command(np.asarray(cmd), prev, lim, 1.0)
    assert _inside(out.vel_mps, prev, lim, 1.0)
    feasible = _inside(np.asarray(cmd), prev, lim, 1.0)
    assert out.breach == (not feasible and max(out.speed_excess_mps, out.accel_excess_mps2) > COMMAND_TOL_MPS)
    if feasible:
        assert np.array_equal(out.vel_mps, np.asarray(cmd))  # a lawful command is flown exactly


@given(
    heading=st.floats(0.0, 2.0 * np.pi), turn=st.floats(-1e-9, 1e-9), climb=st.floats(-0.9, 0.9),
    which=st.integers(0, 1),
)  # fmt: skip
def test_a_uav_at_full_speed_flies_a_lawful_climb_or_turn(
    heading: float, turn: float, climb: float, which: int
) -> None:
    """Cruising on a face of the speed set, a lawful command (the same full speed along a heading
    a hair off, computed on another float path, and a climb within a tick's acceleration) is flown
    as commanded: rounding that puts it 1e-15 m/s beyond the face does not hold the UAV at its
    previous velocity."""
    lim = LIMITS[which]

    def full(h: float) -> np.ndarray:
        u = np.array([np.cos(h), np.sin(h)])
        ux, uy = abs(u)
        v = lim.v_xy_bar_mps / max(ux, uy)
        if lim.octagon:
            v = min(v, lim.v_diag_bar_mps / (ux + uy))
        return u * v

    prev = apply_command(np.array([*full(heading), 0.0]), np.zeros(3), lim, 1e6).vel_mps  # on the face
    cmd = np.array([*full(heading + turn), climb * lim.accel_mps2[2]])  # within the box (5)
    out = apply_command(cmd, prev, lim, 1.0)
    assert not out.breach
    assert np.allclose(out.vel_mps, cmd, atol=1e-9), (prev, cmd, out.vel_mps)


def test_a_runaway_command_moves_the_uav_only_as_its_limits_allow() -> None:
    lim = LIMITS[0]
    prev, pos = np.zeros(3), np.zeros(3)
    for _ in range(60):  # 100 m/s east, commanded every second for a minute
        out = apply_command(np.array([100.0, 0.0, 0.0]), prev, lim, 1.0)
        assert out.breach and out.speed_excess_mps > 70.0
        prev, pos = out.vel_mps, pos + out.vel_mps
    assert np.isclose(prev[0], lim.v_xy_bar_mps) and prev[1] == prev[2] == 0.0
    assert pos[0] < 60 * lim.v_xy_bar_mps


def test_a_command_that_is_not_a_number_keeps_the_previous_velocity() -> None:
    prev = np.array([1.0, 2.0, 0.0])
    out = apply_command(np.array([np.nan, 0.0, 0.0]), prev, LIMITS[0], 1.0)
    assert out.breach and np.array_equal(out.vel_mps, prev)
