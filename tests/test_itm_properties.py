"""Property tests of the Longley-Rice implementation and the itm backend (hypothesis)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from splat.geo import EnuFrame
from splat.itm import free_space_loss_db, point_to_point
from splat.pathloss import ItmModel, chunk_bounds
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
    """Chunking by profile length must not change any link's loss (beyond the last bits of a BLAS row sum)."""
    from splat.linkgen import uav_links
    from splat.terrain import SiteTerrain

    n = 6000  # several chunks (splat.pathloss.chunk_bounds), and a 700-link batch of one or two
    tx, rx = uav_links(SiteTerrain(terrain, frame), n, seed=3)
    model = ItmModel(terrain, frame)
    batch = model.loss_db(tx, rx)
    assert len(chunk_bounds(np.sort(path_n_loop(model, tx, rx)))) > 3
    part = model.loss_db(tx[:700], rx[:700])
    singles = np.array([model.loss_db(tx[i : i + 1], rx[i : i + 1])[0] for i in range(0, n, 97)])
    np.testing.assert_allclose(batch[:700], part, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(batch[::97], singles, rtol=0.0, atol=1e-9)


def path_n_loop(model: ItmModel, tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
    """The links' profile lengths (SPLAT!'s loop samples), as the backend sorts them."""
    from splat.pathloss import links_from_enu
    from splat.splat_path import path_geometry

    assert model.frame is not None
    links = links_from_enu(model.terrain, model.frame, tx, rx)
    ends = (links.tx_lat_deg, links.tx_lonw_deg, links.rx_lat_deg, links.rx_lonw_deg)
    geo = path_geometry(*ends, model.terrain.ppd)
    return np.asarray(geo.n_loop)


def _cost(n: np.ndarray, bounds: list[int], fixed: float) -> float:
    """A partition's modelled cost: per chunk, the fixed cost plus its links × its longest profile."""
    return sum(fixed + (hi - lo) * float(n[hi - 1]) for lo, hi in itertools.pairwise(bounds))


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.integers(0, 3000), min_size=0, max_size=20000),
    st.floats(0.0, 1e5),
    st.integers(1, 5000),
)
@example(list(range(20000)), 0.0, 100)  # a grid step (313 links) longer than max_links
def test_chunks_partition_the_sorted_links(n: list[int], fixed: float, max_links: int) -> None:
    """Chunks cover every link once, in order, none longer than max_links."""
    lengths = np.sort(np.asarray(n, dtype=np.int64))
    b = chunk_bounds(lengths, fixed, max_links)
    assert b[0] == 0 and b[-1] == len(n)
    sizes = np.diff(b)
    assert np.all(sizes >= 1) and np.all(sizes <= max_links)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(1, 300), min_size=1, max_size=10), st.floats(0.0, 2000.0), st.integers(1, 10))
def test_chunks_are_the_cheapest_partition(n: list[int], fixed: float, max_links: int) -> None:
    """Brute force over every partition of a small batch (the grid then holds every link)."""
    lengths = np.sort(np.asarray(n, dtype=np.int64))
    got = _cost(lengths, chunk_bounds(lengths, fixed, max_links), fixed)
    best = np.inf
    for cuts in itertools.product([False, True], repeat=len(n) - 1):
        bounds = [0, *[i + 1 for i, c in enumerate(cuts) if c], len(n)]
        if max(np.diff(bounds)) <= max_links:
            best = min(best, _cost(lengths, bounds, fixed))
    assert got == pytest.approx(best)
