"""Property tests of the Longley-Rice implementation and the itm backend (hypothesis)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from splat.geo import EnuFrame
from splat.itm import free_space_loss_db, point_to_point
from splat.pathloss import ItmModel
from splat.terrain import Terrain

heights = st.lists(st.integers(0, 500), min_size=3, max_size=200)
antenna = st.floats(1.0, 600.0)


@settings(max_examples=200, deadline=None)
@given(heights, st.floats(20.0, 120.0), antenna, antenna, st.floats(100.0, 10000.0), st.sampled_from([0, 1]))
def test_loss_is_finite_on_any_terrain(
    h: list[int], step: float, h_tx: float, h_rx: float, f: float, pol: int
) -> None:
    res = point_to_point([len(h) - 1, step, *map(float, h)], h_tx, h_rx, f_mhz=f, pol=pol)
    assert res.error[0] == 0
    assert np.isfinite(res.loss_db[0])
    assert res.loss_db[0] > 0.0


@settings(max_examples=200, deadline=None)
@given(st.integers(2, 300), st.floats(20.0, 120.0), st.floats(0.0, 400.0), antenna, antenna)
def test_symmetric_under_swapping_ends_on_flat_terrain(
    n: int, step: float, z: float, h_a: float, h_b: float
) -> None:
    pfl = [n, step] + [float(round(z))] * (n + 1)
    ab = point_to_point(pfl, h_a, h_b)
    ba = point_to_point(pfl, h_b, h_a)
    assert abs(ab.loss_db[0] - ba.loss_db[0]) <= 1e-9


@settings(max_examples=150, deadline=None)
@given(st.floats(100.0, 2000.0), st.floats(10.0, 600.0), st.floats(10.0, 600.0))
def test_free_space_on_flat_smooth_earth_at_short_range(d_m: float, h_a: float, h_b: float) -> None:
    n = max(int(d_m / 50.0), 2)
    res = point_to_point([n, d_m / n] + [0.0] * (n + 1), h_a, h_b, f_mhz=2400.0)
    assert abs(res.loss_db[0] - free_space_loss_db(d_m, 2400.0)) <= 0.05


def _flat(height_m: float) -> Terrain:
    shape = (200, 400)
    return Terrain(np.full(shape, height_m), 63.35, 10.35, 1200, "flat")


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.0, 8000.0),
    st.floats(0.0, 8000.0),
    st.floats(0.0, 8000.0),
    st.floats(0.0, 8000.0),
    antenna,
    antenna,
    st.sampled_from(["splat", "full"]),
)
def test_backend_symmetric_on_flat_terrain(
    x0: float, y0: float, x1: float, y1: float, h_a: float, h_b: float, profile: str
) -> None:
    frame = EnuFrame(63.40, 10.40)
    model = ItmModel(_flat(50.0), frame, profile=profile)
    a = np.array([[x0, y0, 50.0 + h_a]])
    b = np.array([[x1, y1, 50.0 + h_b]])
    ab, ba = model.loss_db(a, b)[0], model.loss_db(b, a)[0]
    assert np.isfinite(ab)
    assert abs(ab - ba) <= 1e-6


def test_batch_equals_one_by_one(terrain: Terrain, frame: EnuFrame) -> None:
    """Chunking by profile length must not change any link's loss."""
    from splat.linkgen import uav_links
    from splat.terrain import SiteTerrain

    tx, rx = uav_links(SiteTerrain(terrain, frame), 700, seed=3)
    model = ItmModel(terrain, frame)
    batch = model.loss_db(tx, rx)
    singles = np.array([model.loss_db(tx[i : i + 1], rx[i : i + 1])[0] for i in range(0, 700, 23)])
    assert np.array_equal(batch[::23], singles)
