"""The plane LPs (Eqs. 8, 11): exact optima, bounds of their samples, warm starts, terrain cover."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from agents.lp_small import solve_lp_ge
from agents.planes import fit_plane, terrain_plane, terrain_samples, unit_samples
from splat.geo import EnuFrame
from splat.terrain import SiteTerrain, Terrain

samples = st.integers(4, 80).flatmap(
    lambda n: st.tuples(
        st.lists(st.tuples(*[st.floats(-300, 300)] * 3), min_size=n, max_size=n, unique=True),
        st.lists(st.floats(60.0, 160.0), min_size=n, max_size=n),
    )
)


@settings(max_examples=150, deadline=None)
@given(samples, st.booleans())
def test_planes_bound_their_samples_and_are_optimal(data: tuple[list, list], upper: bool) -> None:
    pts, y = np.array(data[0]), np.array(data[1])
    plane = fit_plane(pts, y, upper=upper)
    gap = plane(pts) - y if upper else y - plane(pts)
    assert gap.min() >= -1e-7 * (1 + np.abs(y).max())
    assert plane.max_gap == pytest.approx(float(np.maximum(gap, 0).max()), abs=1e-6)
    centre = pts.mean(axis=0)
    a = np.column_stack([pts, np.ones(len(y))])
    c = np.append(centre, 1.0)
    ref = linprog(
        c if upper else -c,
        A_ub=-a if upper else a,
        b_ub=-y if upper else y,
        bounds=[(None, None)] * 4,
        method="highs",
    )
    if ref.status == 0:  # HiGHS may call a degenerate sample set unbounded in z; ours must still bound it
        best = ref.fun if upper else -ref.fun
        assert plane(centre) == pytest.approx(best, abs=1e-6 * (1 + abs(best)))


@settings(max_examples=60, deadline=None)
@given(samples, st.tuples(*[st.floats(-0.1, 0.1)] * 3))
def test_warm_start_gives_the_same_plane_value(data: tuple[list, list], warm: tuple[float, ...]) -> None:
    pts, y = np.array(data[0]), np.array(data[1])
    cold = fit_plane(pts, y)
    hot = fit_plane(pts, y, warm=np.array(warm))
    centre = pts.mean(axis=0)
    assert hot(centre) == pytest.approx(cold(centre), abs=1e-6)


def test_lp_rejects_an_infeasible_start() -> None:
    from agents.lp_small import LpError, _active_set

    with pytest.raises(LpError):
        _active_set(np.array([0.0, 1.0]), np.array([[1.0, 1.0]]), np.array([5.0]), np.array([0.0, 0.0]), 10)
    sol = solve_lp_ge(
        np.array([0.0, 1.0]), np.array([[1.0, 1.0], [-1.0, 1.0]]), np.array([0.0, 0.0]), np.array([0.0, 10.0])
    )
    assert sol.x == pytest.approx([0.0, 0.0], abs=1e-9)


def test_terrain_plane_is_above_the_bilinear_terrain_in_its_box(terrain: Terrain, frame: EnuFrame) -> None:
    site = SiteTerrain(terrain, frame)
    for lo, hi in [((2000.0, 2500.0), (2300.0, 2800.0)), ((4500.0, 3000.0), (4900.0, 3350.0))]:
        lo_xy, hi_xy = np.array(lo), np.array(hi)
        plane = terrain_plane(site, lo_xy, hi_xy)
        gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 41), np.linspace(lo[1], hi[1], 41))
        h = site.height_bilinear_enu(gx.ravel(), gy.ravel())
        assert np.all(plane(np.column_stack([gx.ravel(), gy.ravel()])) >= h - 1e-6)
        _, hs = terrain_samples(site, lo_xy, hi_xy)
        assert plane.n_samples == hs.size > 4


def test_sample_designs() -> None:
    assert unit_samples("grid:3").shape == (27, 3)
    assert unit_samples("grid:2,3,4").shape == (24, 3)
    h = unit_samples("halton:20")
    assert h.shape == (28, 3) and h.min() >= 0 and h.max() <= 1
    for bad in ("grid:1", "cube:3", "halton:x"):
        with pytest.raises(ValueError, match="sample design"):
            unit_samples(bad)
