"""The horizontal speed set (3): the paper's square and the octagon, both inside |v_xy| ≤ S̄."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agents.mpc import brake_plan, hard_violation
from ground_station.planner import flight_time_s
from uavrelay.limits import UavLimits

SQUARE = UavLimits(20.4, 14.4)
OCTAGON = UavLimits(20.4, 14.4, octagon=True)
angles = st.floats(0.0, 2 * math.pi)


@settings(max_examples=300, deadline=None)
@given(angles, st.floats(0.0, 1.2), st.booleans())
def test_the_set_lies_inside_the_circle_and_its_vertices_reach_it(
    theta: float, r: float, octagon: bool
) -> None:
    """A horizontal velocity inside the set has |v_xy| ≤ S̄; the set reaches S̄ at its vertices only."""
    lim = OCTAGON if octagon else SQUARE
    v = r * lim.s_bar_mps * np.array([math.cos(theta), math.sin(theta), 0.0])
    if lim.speed_excess_mps(v) <= 0:
        assert math.hypot(v[0], v[1]) <= lim.s_bar_mps * (1 + 1e-12)
    n = 8 if octagon else 4
    phase = math.pi / 8 if octagon else math.pi / 4
    for k in range(n):  # the vertices: on the boundary and on the circle
        a = phase + 2 * math.pi * k / n
        vert = lim.s_bar_mps * np.array([math.cos(a), math.sin(a), 0.0])
        assert lim.speed_excess_mps(vert) == pytest.approx(0.0, abs=1e-9)


def test_along_an_axis_the_octagon_is_faster() -> None:
    assert SQUARE.speed_excess_mps(np.array([14.5, 0.0, 0.0])) > 0  # S̄/√2 = 14.4 m/s
    assert OCTAGON.speed_excess_mps(np.array([18.8, 0.0, 0.0])) <= 0  # S̄ cos(π/8) = 18.85 m/s
    assert OCTAGON.speed_excess_mps(np.array([14.0, 14.0, 0.0])) > 0  # |v| = 19.8, but beyond a face
    assert hard_violation(np.array([[18.8, 0.0, 0.0]]), np.array([18.0, 0.0, 0.0]), SQUARE, 1.0) > 4
    assert hard_violation(np.array([[18.8, 0.0, 0.0]]), np.array([18.0, 0.0, 0.0]), OCTAGON, 1.0) == 0


@settings(max_examples=200, deadline=None)
@given(st.floats(-5000, 5000), st.floats(-5000, 5000), st.booleans())
def test_horizontal_time_is_the_shortest_flight_inside_the_set(dx: float, dy: float, octagon: bool) -> None:
    """Flying (dx, dy) at the constant velocity of the time found touches the set's boundary, never beyond."""
    lim = OCTAGON if octagon else SQUARE
    t = lim.horizontal_time_s(dx, dy)
    if math.hypot(dx, dy) < 1e-6:  # no flight (and no denormal velocities)
        assert t < 1e-6
        return
    v = np.array([dx / t, dy / t, 0.0])
    assert lim.speed_excess_mps(v) == pytest.approx(0.0, abs=1e-9)
    assert t >= math.hypot(dx, dy) / lim.s_bar_mps - 1e-9  # never faster than S̄
    assert flight_time_s(np.zeros(3), np.array([dx, dy, 0.0]), 20.4, 14.4, octagon) == pytest.approx(t)


@settings(max_examples=100, deadline=None)
@given(angles, st.floats(0.0, 1.0))
def test_braking_from_inside_the_octagon_stays_inside(theta: float, r: float) -> None:
    inner = OCTAGON.v_xy_bar_mps  # the octagon's inscribed circle
    v0 = r * inner * np.array([math.cos(theta), math.sin(theta), 0.0])
    assert OCTAGON.speed_excess_mps(v0) <= 1e-12
    plan = brake_plan(v0, OCTAGON, 10, 1.0)
    assert hard_violation(plan, v0, OCTAGON, 1.0) <= 1e-9
