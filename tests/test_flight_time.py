"""The least flight time from rest under (3)–(5) (`UavLimits.flight_time_s`), the straight-flight bound
of first service: flown through the world's own integrator, an ideal straight flight meets it, and no
lawful flight beats it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavrelay.limits import UavLimits
from world.physics import apply_command

TICK_S = 1.0
LIMITS = [
    UavLimits(20.4, 14.4),
    UavLimits(20.4, 14.4, octagon=True),
    UavLimits(26.9, 19.1, (1.5, 0.8, 1.0), True),
]


def _leg(d: float, v: float, a: float) -> float:
    """Straight leg from rest: d/v + v/(2a), or √(2d/a) short of v."""
    return d / v + v / (2 * a) if d >= v * v / (2 * a) else math.sqrt(2 * d / a)


def _fly(lim: UavLimits, target: np.ndarray, max_ticks: int = 2000) -> float:
    """Time (s) an ideal flight from rest takes to pass target, tick by tick through world.physics:
    the fastest lawful velocity along the horizontal leg and along the climb, each until it is done."""
    dh = math.hypot(target[0], target[1])
    u = np.array([target[0] / dh, target[1] / dh]) if dh > 0 else np.zeros(2)
    ux, uy = abs(u[0]), abs(u[1])
    v_h = min(lim.v_xy_bar_mps / max(ux, uy), lim.v_diag_bar_mps / (ux + uy)) if dh > 0 else 0.0
    a_u = 1.0 / max(ux / lim.accel_mps2[0], uy / lim.accel_mps2[1]) if dh > 0 else 0.0
    pos, vel = np.zeros(3), np.zeros(3)
    done_h, done_z = dh == 0, target[2] == 0
    for k in range(1, max_ticks):
        cmd = np.zeros(3)
        if not done_h:  # along u, at most the acceleration along u: the box never turns it
            cmd[:2] = u * min(v_h, float(vel[:2] @ u) + a_u * TICK_S)
        if not done_z:
            cmd[2] = math.copysign(lim.vz_bar_mps, target[2])
        vel = apply_command(cmd, vel, lim, TICK_S).vel_mps
        pos = pos + TICK_S * vel
        done_h = done_h or float(pos[:2] @ u) >= dh - 1e-9
        done_z = done_z or abs(pos[2]) >= abs(target[2]) - 1e-9
        if done_h and done_z:
            return k * TICK_S
    raise AssertionError("never arrived")


displacements = st.tuples(st.floats(-6000, 6000), st.floats(-6000, 6000), st.floats(-600, 600))


@settings(max_examples=150, deadline=None)
@given(displacements, st.sampled_from(range(len(LIMITS))))
def test_an_ideal_straight_flight_meets_the_bound(d: tuple[float, float, float], which: int) -> None:
    """Flown tick by tick through the world, the straight flight arrives within a tick of the bound,
    at most half a tick before it (the integrator moves at the velocity of the tick's end)."""
    lim, target = LIMITS[which], np.array(d)
    if np.linalg.norm(target) < 1.0:
        return
    bound, flown = lim.flight_time_s(target), _fly(lim, target)
    dh = math.hypot(target[0], target[1])
    ux, uy = (abs(target[0]) / dh, abs(target[1]) / dh) if dh > 0 else (1.0, 0.0)
    v = min(lim.v_xy_bar_mps / max(ux, uy), lim.v_diag_bar_mps / (ux + uy))
    a = 1.0 / max(ux / lim.accel_mps2[0], uy / lim.accel_mps2[1])
    straight = max(_leg(dh, v, a), _leg(abs(target[2]), lim.vz_bar_mps, lim.accel_mps2[2]))
    assert bound - TICK_S / 2 - 1e-9 <= flown <= straight + TICK_S, (bound, straight, flown)
    assert straight <= 1.3 * bound + 1e-9  # the bound is never far below the straight flight


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(-30, 30)), min_size=1, max_size=120),
    st.sampled_from(range(len(LIMITS))),
)
def test_no_lawful_flight_beats_the_bound(cmds: list[tuple[float, float, float]], which: int) -> None:
    """Any command sequence, held to the hard limits by the world, is never where the bound says it
    cannot yet be (but for the integrator's half tick)."""
    lim = LIMITS[which]
    pos, vel = np.zeros(3), np.zeros(3)
    for k, c in enumerate(cmds, start=1):
        vel = apply_command(np.array(c), vel, lim, TICK_S).vel_mps
        pos = pos + TICK_S * vel
        assert lim.flight_time_s(pos) <= k * TICK_S + TICK_S / 2 + 1e-9


def test_the_bound_is_slower_than_the_total_speed_and_counts_the_acceleration() -> None:
    """Along an axis the octagon allows S̄ cos(π/8), and reaching it from rest costs v/(2a): the bound is
    the straight flight's time there, well above the distance over the total speed √(S̄² + v̄_z²)."""
    lim = UavLimits(20.4, 14.4, octagon=True)
    v = 20.4 * math.cos(math.pi / 8)
    assert lim.flight_time_s([3000.0, 0.0, 0.0]) == pytest.approx(3000.0 / v + v / 2.0)
    assert lim.flight_time_s([3000.0, 0.0, 0.0]) > 3000.0 / lim.v_max_mps
    assert lim.flight_time_s([0.0, 0.0, -50.0]) == pytest.approx(10.0)  # √(2·50/1): never reaches v̄_z
    assert lim.flight_time_s([0.0, 0.0, 0.0]) == 0.0
