"""Tests of splat.geo, splat.terrain and splat.synthetic."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from splat.errors import TerrainError
from splat.geo import EnuFrame, ecef_to_geodetic, geodetic_to_ecef, great_circle_distance_m
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import SiteTerrain, Terrain

FRAME = EnuFrame(*DEFAULT_ORIGIN)


# ---------------------------------------------------------------- geo


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-50_000, 50_000),
    st.floats(-50_000, 50_000),
    st.floats(-80, 80),
    st.floats(-179, 179),
)
def test_enu_round_trip_within_50km(x_m: float, y_m: float, lat0: float, lon0: float) -> None:
    frame = EnuFrame(lat0, lon0)
    lat, lon = frame.to_geodetic(x_m, y_m)
    x2, y2 = frame.to_enu(lat, lon)
    assert abs(float(x2) - x_m) < 1e-6
    assert abs(float(y2) - y_m) < 1e-6


def test_enu_round_trip_vectorised_and_geodetic_first() -> None:
    rng = np.random.default_rng(5)
    xy = rng.uniform(-50_000, 50_000, size=(2, 3, 1000))
    lat, lon = FRAME.to_geodetic(xy[0], xy[1])
    assert lat.shape == (3, 1000)
    x2, y2 = FRAME.to_enu(lat, lon)
    assert np.max(np.abs(x2 - xy[0])) < 1e-6
    assert np.max(np.abs(y2 - xy[1])) < 1e-6
    lat3, lon3 = FRAME.to_geodetic(*FRAME.to_enu(lat, lon))
    assert np.max(np.abs(lat3 - lat)) < 1e-11
    assert np.max(np.abs(lon3 - lon)) < 1e-11


def test_ecef_geodetic_round_trip() -> None:
    rng = np.random.default_rng(9)
    lat = rng.uniform(-89.0, 89.0, 5000)
    lon = rng.uniform(-180.0, 180.0, 5000)
    h = rng.uniform(-500.0, 20_000.0, 5000)
    lat2, lon2, h2 = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, h))
    assert np.max(np.abs(lat2 - lat)) < 1e-12
    assert np.max(np.abs((lon2 - lon + 180.0) % 360.0 - 180.0)) < 1e-12
    assert np.max(np.abs(h2 - h)) < 1e-6


def test_enu_axes() -> None:
    x, y = FRAME.to_enu(*DEFAULT_ORIGIN)
    assert abs(float(x)) < 1e-9 and abs(float(y)) < 1e-9
    xn, yn = FRAME.to_enu(DEFAULT_ORIGIN[0] + 0.01, DEFAULT_ORIGIN[1])
    assert abs(float(xn)) < 1e-6 and 1100 < float(yn) < 1130  # 0.01° of latitude, north
    xe, ye = FRAME.to_enu(DEFAULT_ORIGIN[0], DEFAULT_ORIGIN[1] + 0.01)
    assert 490 < float(xe) < 510 and abs(float(ye)) < 1.0  # 0.01° of longitude at 63.4° N, east


def test_great_circle_distance_sanity() -> None:
    assert float(great_circle_distance_m(10, 20, 10, 20)) == 0.0
    one_deg = float(great_circle_distance_m(0, 0, 1, 0))
    assert one_deg == pytest.approx(111_195, rel=1e-4)
    d12 = great_circle_distance_m(63.4, 10.4, 63.45, 10.5)
    d21 = great_circle_distance_m(63.45, 10.5, 63.4, 10.4)
    assert float(d12) == pytest.approx(float(d21), rel=1e-12)
    lat, lon = FRAME.to_geodetic(np.array([3000.0, -6000.0]), np.array([4000.0, 8000.0]))
    d = great_circle_distance_m(DEFAULT_ORIGIN[0], DEFAULT_ORIGIN[1], lat, lon)
    np.testing.assert_allclose(d, [5000.0, 10_000.0], rtol=5e-3)


def test_frame_rejects_bad_origin() -> None:
    with pytest.raises(ValueError, match="lat0_deg"):
        EnuFrame(95.0, 10.0)


# ---------------------------------------------------------------- terrain


def _ramp_terrain(source: str = "test-ramp") -> Terrain:
    rows, cols = np.mgrid[0:6, 0:8]
    return Terrain((10.0 * rows + cols).astype(np.float64), 63.0, 10.0, 1200, source)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_nearest_equals_bilinear_at_lattice_points(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_rows, n_cols = int(rng.integers(2, 30)), int(rng.integers(2, 30))
    ppd = int(rng.choice([1200, 3600]))
    lat0 = float(rng.integers(-60, 60)) + int(rng.integers(0, ppd)) / ppd
    lon0 = float(rng.integers(-180, 170)) + int(rng.integers(0, ppd)) / ppd
    t = Terrain(rng.normal(100, 50, (n_rows, n_cols)), lat0, lon0, ppd, "random")
    r = rng.integers(0, n_rows, 50)
    c = rng.integers(0, n_cols, 50)
    lat = lat0 + r / ppd
    lon = lon0 + c / ppd
    np.testing.assert_array_equal(t.height_nearest(lat, lon), t.heights_m[r, c])
    np.testing.assert_array_equal(t.height_bilinear(lat, lon), t.heights_m[r, c])


def test_bilinear_is_exact_on_planes_and_nearest_rounds() -> None:
    t = _ramp_terrain()
    fr = np.array([0.25, 2.5, 4.9, 5.0])
    fc = np.array([0.5, 6.75, 0.1, 7.0])
    lat = 63.0 + fr / 1200
    lon = 10.0 + fc / 1200
    np.testing.assert_allclose(t.height_bilinear(lat, lon), 10 * fr + fc, atol=1e-7)
    np.testing.assert_array_equal(t.height_nearest(lat, lon), 10 * np.rint(fr) + np.rint(fc))
    # half a pixel outside still has a nearest lattice point, like SPLAT!
    assert float(t.height_nearest(63.0 - 0.4 / 1200, 10.0)) == 0.0


def test_bounds_and_contains() -> None:
    t = _ramp_terrain()
    lat_min, lat_max, lon_min, lon_max = t.bounds
    assert (lat_min, lon_min) == (63.0, 10.0)
    assert lat_max == pytest.approx(63.0 + 5 / 1200) and lon_max == pytest.approx(10.0 + 7 / 1200)
    inside = t.contains(np.array([63.001, 63.0, 63.01]), np.array([10.001, 10.0, 10.001]))
    np.testing.assert_array_equal(inside, [True, True, False])


def test_off_data_query_names_source_and_point() -> None:
    t = _ramp_terrain("my-dem.hgt")
    lat = np.array([63.001, 63.002, 62.5])
    lon = np.array([10.001, 10.002, 10.001])
    with pytest.raises(TerrainError, match=r"my-dem\.hgt.*point 2 \(lat 62\.5"):
        t.height_bilinear(lat, lon)
    with pytest.raises(TerrainError, match=r"my-dem\.hgt.*point 2"):
        t.height_nearest(lat, lon)
    with pytest.raises(TerrainError, match=r"my-dem.hgt"):
        t.height_nearest(np.nan, 10.0)


def test_terrain_rejects_bad_arrays() -> None:
    with pytest.raises(TerrainError, match=r"bad-src.*2-D"):
        Terrain(np.zeros(5), 63.0, 10.0, 1200, "bad-src")
    with pytest.raises(TerrainError, match=r"bad-src.*non-finite"):
        Terrain(np.array([[1.0, np.nan], [1.0, 2.0]]), 63.0, 10.0, 1200, "bad-src")
    with pytest.raises(TerrainError, match="ppd"):
        Terrain(np.zeros((2, 2)), 63.0, 10.0, 0, "bad-src")


def test_site_terrain_matches_geodetic_queries() -> None:
    t = synthetic_terrain(FRAME, 1)
    site = SiteTerrain(t, FRAME)
    x = np.array([0.0, 6000.0, 2500.0])
    y = np.array([0.0, 1000.0, 3000.0])
    lat, lon = FRAME.to_geodetic(x, y)
    np.testing.assert_array_equal(site.height_nearest_enu(x, y), t.height_nearest(lat, lon))
    np.testing.assert_array_equal(site.height_bilinear_enu(x, y), t.height_bilinear(lat, lon))
    with pytest.raises(TerrainError, match="synthetic:1"):
        site.height_bilinear_enu(40_000.0, 0.0)


# ---------------------------------------------------------------- synthetic

SEEDS = [1, 2, 3, 7, 42]


def test_synthetic_deterministic_per_seed_and_different_across_seeds() -> None:
    a = synthetic_terrain(FRAME, 3)
    b = synthetic_terrain(FRAME, 3)
    c = synthetic_terrain(FRAME, 4)
    np.testing.assert_array_equal(a.heights_m, b.heights_m)
    assert (a.lat0_deg, a.lon0_deg, a.ppd) == (b.lat0_deg, b.lon0_deg, b.ppd)
    assert a.source == "synthetic:3"
    assert a.shape == c.shape and not np.array_equal(a.heights_m, c.heights_m)


@pytest.mark.parametrize("seed", SEEDS)
def test_synthetic_scenario_properties(seed: int) -> None:
    t = synthetic_terrain(FRAME, seed)
    h = t.heights_m
    assert np.array_equal(h, np.rint(h)) and h.min() >= 0.0
    assert 400.0 <= h.max() <= 460.0
    site = SiteTerrain(t, FRAME)
    g = np.linspace(0.0, 8000.0, 201)
    gx, gy = np.meshgrid(g, g)
    assert np.all(site.contains_enu(gx, gy))
    sea_fraction = float(np.mean(site.height_nearest_enu(gx, gy) == 0.0))
    assert 0.15 <= sea_fraction <= 0.35
    # every target position along y = 6000 is at sea (both lookups)
    tx = np.linspace(0.0, 8000.0, 801)
    assert np.all(site.height_nearest_enu(tx, 6000.0) == 0.0)
    assert np.all(site.height_bilinear_enu(tx, 6000.0) == 0.0)
    # hills inside the UAV airspace
    ax, ay = np.meshgrid(np.linspace(500.0, 5800.0, 266), np.linspace(1250.0, 5500.0, 214))
    assert 400.0 <= float(site.height_nearest_enu(ax, ay).max()) <= 460.0
    # base ground: the 150 m MSL antenna stands at least 20 m above it
    base_ground = float(site.height_bilinear_enu(6000.0, 1000.0))
    assert 60.0 <= base_ground <= 120.0
    assert 150.0 - float(site.height_nearest_enu(6000.0, 1000.0)) >= 20.0
    sx, sy = np.meshgrid(np.linspace(5500.0, 5750.0, 26), np.linspace(1500.0, 1750.0, 26))
    assert float(site.height_bilinear_enu(sx, sy).max()) < 180.0


def test_synthetic_hd_lattice_and_extent() -> None:
    t = synthetic_terrain(FRAME, 2, ppd=3600, extent_enu_m=(0.0, 8000.0, 0.0, 8000.0))
    assert t.ppd == 3600
    site = SiteTerrain(t, FRAME)
    corners_x = np.array([0.0, 8000.0, 0.0, 8000.0])
    corners_y = np.array([0.0, 0.0, 8000.0, 8000.0])
    assert np.all(site.contains_enu(corners_x, corners_y))
    assert 400.0 <= t.heights_m.max() <= 460.0


def test_synthetic_rejects_bad_arguments() -> None:
    with pytest.raises(TerrainError, match=r"synthetic:1.*extent"):
        synthetic_terrain(FRAME, 1, extent_enu_m=(10.0, 0.0, 0.0, 10.0))
    with pytest.raises(TerrainError, match="ppd"):
        synthetic_terrain(FRAME, 1, ppd=0)
