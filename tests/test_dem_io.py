"""Tests of splat.dem_io: SRTM .hgt and SPLAT! .sdf reading, .sdf export, edge fill and load_terrain."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from splat.dem_io import _lon_east_from_west, load_terrain, read_hgt, read_sdf, sdf_tile_name, write_sdf_tiles
from splat.errors import TerrainError
from splat.geo import EnuFrame
from splat.synthetic import DEFAULT_ORIGIN, synthetic_terrain
from splat.terrain import Terrain

IPPD = 1200


def _write_hgt(path: Path, data_north_first: np.ndarray) -> Path:
    path.write_bytes(data_north_first.astype(">i2").tobytes())
    return path


def _hgt_array(seed: int = 0, n: int = 1201) -> np.ndarray:
    data = np.random.default_rng(seed).integers(0, 2000, size=(n, n)).astype(np.int16)
    data[0, 0] = 1111  # file row 0 = north edge, column 0 = west edge: NW corner
    data[0, -1] = 2222  # NE
    data[-1, 0] = 3333  # SW
    data[-1, -1] = 4444  # SE
    return data


def _raw_sdf_value(path: Path, lat_deg: float, lon_east_deg: float) -> int:
    """The value SPLAT! would read, indexing the raw file as SPLAT! does (x = lat, y = mirrored lonW)."""
    lines = path.read_text().split("\n")
    max_west, min_north = int(lines[0]), int(lines[1])
    lon_west = (360.0 - lon_east_deg) % 360.0
    diff = (max_west - lon_west + 180.0) % 360.0 - 180.0
    x = int(np.rint(IPPD * (lat_deg - min_north)))
    y = IPPD - 1 - int(np.rint(IPPD * diff))
    assert 0 <= x < IPPD and 0 <= y < IPPD
    return int(lines[4 + x * IPPD + y])


# ---------------------------------------------------------------- hgt


def test_read_hgt_orientation_and_corners(tmp_path: Path) -> None:
    data = _hgt_array()
    t = read_hgt(_write_hgt(tmp_path / "N63E010.hgt", data))
    assert (t.lat0_deg, t.lon0_deg, t.ppd, t.shape) == (63.0, 10.0, 1200, (1201, 1201))
    assert t.source == "N63E010.hgt"
    assert float(t.height_nearest(63.0, 10.0)) == 3333  # south-west corner
    assert float(t.height_nearest(64.0, 10.0)) == 1111  # north-west
    assert float(t.height_nearest(64.0, 11.0)) == 2222  # north-east
    assert float(t.height_nearest(63.0, 11.0)) == 4444  # south-east
    # an interior sample: file row i (from north), column j
    i, j = 100, 700
    assert float(t.height_nearest(64.0 - i / 1200, 10.0 + j / 1200)) == data[i, j]


def test_read_hgt_southern_western_tile(tmp_path: Path) -> None:
    data = _hgt_array(1)
    t = read_hgt(_write_hgt(tmp_path / "S05W071.hgt", data))
    assert (t.lat0_deg, t.lon0_deg) == (-5.0, -71.0)
    assert float(t.height_nearest(-5.0, -71.0)) == 3333
    assert float(t.height_nearest(-4.0, -70.0)) == 2222


def test_read_hgt_wrong_size(tmp_path: Path) -> None:
    path = tmp_path / "N63E010.hgt"
    path.write_bytes(np.zeros((100, 100), dtype=">i2").tobytes())
    with pytest.raises(TerrainError, match=r"N63E010\.hgt.*20000 bytes.*2884802 bytes \(1201x1201"):
        read_hgt(path)


def test_read_hgt_bad_name(tmp_path: Path) -> None:
    path = _write_hgt(tmp_path / "terrain.hgt", _hgt_array())
    with pytest.raises(TerrainError, match=r"terrain\.hgt.*N63E010\.hgt"):
        read_hgt(path)


def test_read_hgt_voids(tmp_path: Path) -> None:
    data = _hgt_array()
    data[1200, 5] = -32768  # south edge, column 5
    path = _write_hgt(tmp_path / "N63E010.hgt", data)
    with pytest.raises(TerrainError, match=r"N63E010\.hgt: 1 void.*lat 63\.000000"):
        read_hgt(path)
    t = read_hgt(path, void_fill_m=7.0)
    assert float(t.height_nearest(63.0, 10.0 + 5 / 1200)) == 7.0


# ---------------------------------------------------------------- sdf


def test_tile_naming() -> None:
    assert sdf_tile_name(63, 10) == "63:64:349:350.sdf"
    assert sdf_tile_name(63, 10, hd=True) == "63:64:349:350-hd.sdf"
    assert sdf_tile_name(-5, -71) == "-5:-4:70:71.sdf"
    assert sdf_tile_name(51, 0) == "51:52:359:0.sdf"
    assert sdf_tile_name(51, -1) == "51:52:0:1.sdf"


@given(st.integers(-90, 89), st.integers(-180, 179), st.booleans())
def test_tile_name_covers_its_corner(lat: int, lon: int, hd: bool) -> None:
    name = sdf_tile_name(lat, lon, hd=hd)
    assert name.endswith("-hd.sdf" if hd else ":" + name.split(":")[-1])
    min_north, max_north, min_west, max_west = (
        int(v) for v in name.removesuffix(".sdf").removesuffix("-hd").split(":")
    )
    assert (min_north, max_north) == (lat, lat + 1)
    assert 0 <= min_west < 360 and 0 <= max_west < 360 and max_west == (min_west + 1) % 360
    assert _lon_east_from_west(max_west) == lon  # the tile's west edge (lonW = max_west) is lon east
    assert (360 - (lon + 0.5)) % 360 == pytest.approx((max_west - 0.5) % 360)  # tile middle


def _integer_terrain(seed: int, shape: tuple[int, int], lat0: float, lon0: float) -> Terrain:
    heights = np.random.default_rng(seed).integers(-20, 1500, size=shape).astype(np.float64)
    return Terrain(heights, lat0, lon0, IPPD, f"int:{seed}")


def test_sdf_write_read_round_trip_at_trondheim(tmp_path: Path) -> None:
    t = _integer_terrain(0, (1201, 1201), 63.0, 10.0)
    paths = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.35, 63.45), lon_range_deg=(10.35, 10.45))
    assert [p.name for p in paths] == ["63:64:349:350.sdf"]
    assert not list(tmp_path.glob(".*"))  # no temporary files left
    lines = paths[0].read_text().split("\n")
    assert lines[:4] == ["350", "63", "349", "64"]
    assert len([ln for ln in lines if ln]) == 4 + IPPD * IPPD
    back = read_sdf(paths[0])
    assert (back.lat0_deg, back.lon0_deg, back.ppd, back.shape) == (63.0, 10.0, IPPD, (IPPD, IPPD))
    np.testing.assert_array_equal(back.heights_m, t.heights_m[:IPPD, :IPPD])
    # SPLAT!'s own indexing of the raw file agrees with our reading, at the site and elsewhere
    for lat, lon in [(63.4, 10.4), (63.0, 10.0), (63.9991, 10.9991), (63.123, 10.876)]:
        assert _raw_sdf_value(paths[0], lat, lon) == float(back.height_nearest(lat, lon))
        assert _raw_sdf_value(paths[0], lat, lon) == float(t.height_nearest(lat, lon))


def test_sdf_export_includes_half_pixel_neighbours(tmp_path: Path) -> None:
    t = _integer_terrain(1, (20, 20), 63.99, 10.99)
    paths = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.995, 64.0), lon_range_deg=(10.995, 11.0))
    assert sorted(p.name for p in paths) == sorted(
        ["63:64:349:350.sdf", "64:65:349:350.sdf", "63:64:348:349.sdf", "64:65:348:349.sdf"]
    )


def test_sdf_edge_fill_repeats_edges_never_zero(tmp_path: Path) -> None:
    heights = 100.0 + np.arange(10 * 12, dtype=np.float64).reshape(10, 12)
    t = Terrain(heights, 63.5, 10.5, IPPD, "small")
    (path,) = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.5, 63.5), lon_range_deg=(10.5, 10.5))
    back = read_sdf(path)
    assert back.heights_m.min() >= 100.0  # never 0-filled
    r0, c0 = 600, 600  # the small terrain's corner in the tile lattice
    np.testing.assert_array_equal(back.heights_m[r0 : r0 + 10, c0 : c0 + 12], heights)
    assert back.heights_m[0, 0] == heights[0, 0]  # south-west of the data: SW corner value
    assert back.heights_m[-1, -1] == heights[-1, -1]  # north-east: NE corner value
    np.testing.assert_array_equal(back.heights_m[r0 + 3, :c0], heights[3, 0])  # west of row 3
    np.testing.assert_array_equal(back.heights_m[r0 + 3, c0 + 12 :], heights[3, -1])  # east of row 3
    np.testing.assert_array_equal(back.heights_m[:r0, c0 + 5], heights[0, 5])  # south of column 5
    np.testing.assert_array_equal(back.heights_m[r0 + 10 :, c0 + 5], heights[-1, 5])  # north of column 5


def test_sdf_export_matches_nearest_lookup(tmp_path: Path) -> None:
    t = _integer_terrain(8, (30, 40), 63.4, 10.37)
    (path,) = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.41, 63.41), lon_range_deg=(10.38, 10.38))
    back = read_sdf(path)
    rng = np.random.default_rng(1)
    lat = 63.4 + rng.uniform(0.0, 29.0, 5000) / IPPD
    lon = 10.37 + rng.uniform(0.0, 39.0, 5000) / IPPD
    np.testing.assert_array_equal(back.height_nearest(lat, lon), t.height_nearest(lat, lon))


def test_sdf_export_rejects_non_integer_heights(tmp_path: Path) -> None:
    t = Terrain(np.full((3, 3), 10.5), 63.0, 10.0, IPPD, "fractional-dem")
    with pytest.raises(TerrainError, match=r"fractional-dem.*integer"):
        write_sdf_tiles(t, tmp_path, lat_range_deg=(63.0, 63.0), lon_range_deg=(10.0, 10.0))


def test_read_sdf_truncated(tmp_path: Path) -> None:
    t = _integer_terrain(2, (5, 5), 63.2, 10.2)
    (path,) = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.2, 63.2), lon_range_deg=(10.2, 10.2))
    lines = path.read_text().split("\n")
    path.write_text("\n".join(lines[:1000]) + "\n")
    with pytest.raises(
        TerrainError, match=r"63:64:349:350\.sdf: truncated: found 1000 lines, expected 1440004"
    ):
        read_sdf(path)


def test_read_sdf_bad_name_and_header(tmp_path: Path) -> None:
    bad = tmp_path / "tile.sdf"
    bad.write_text("350\n63\n349\n64\n")
    with pytest.raises(TerrainError, match=r"tile\.sdf.*min_north"):
        read_sdf(bad)
    t = _integer_terrain(3, (5, 5), 63.2, 10.2)
    (path,) = write_sdf_tiles(t, tmp_path, lat_range_deg=(63.2, 63.2), lon_range_deg=(10.2, 10.2))
    lines = path.read_text().split("\n")
    lines[0] = "351"
    wrong = tmp_path / "63:64:349:350.sdf"
    wrong.write_text("\n".join(lines))
    with pytest.raises(TerrainError, match=r"63:64:349:350\.sdf: header"):
        read_sdf(wrong)


# ---------------------------------------------------------------- load_terrain


def test_load_terrain_synthetic() -> None:
    frame = EnuFrame(*DEFAULT_ORIGIN)
    a = load_terrain("synthetic:5", frame)
    np.testing.assert_array_equal(a.heights_m, synthetic_terrain(frame, 5).heights_m)
    assert load_terrain("synthetic", frame).source == "synthetic:1"
    with pytest.raises(TerrainError, match=r"synthetic:5.*frame"):
        load_terrain("synthetic:5", None)
    with pytest.raises(TerrainError, match="synthetic:abc"):
        load_terrain("synthetic:abc", frame)


def test_load_terrain_files_and_mosaic(tmp_path: Path) -> None:
    # a synthetic terrain exported to the tiles SPLAT! needs, then read back as one mosaic
    frame = EnuFrame(63.99, 10.98)
    t = synthetic_terrain(frame, 2, extent_enu_m=(-1500.0, 1500.0, -1500.0, 1500.0))
    lat_min, lat_max, lon_min, lon_max = t.bounds
    paths = write_sdf_tiles(
        t, tmp_path / "tiles", lat_range_deg=(lat_min, lat_max), lon_range_deg=(lon_min, lon_max)
    )
    assert len(paths) == 4
    m = load_terrain(str(tmp_path / "tiles"), None)
    assert m.shape == (2 * IPPD, 2 * IPPD) and (m.lat0_deg, m.lon0_deg) == (63.0, 10.0)
    rng = np.random.default_rng(0)  # random points: exact half-pixel ties may round either way
    la = rng.uniform(lat_min, lat_max, 2000)
    lo = rng.uniform(lon_min, lon_max, 2000)
    np.testing.assert_array_equal(m.height_nearest(la, lo), t.height_nearest(la, lo))
    single = load_terrain(str(paths[0]), None)
    assert single.shape == (IPPD, IPPD)
    # hgt mosaic: two neighbouring tiles share their edge column
    hgt_dir = tmp_path / "hgt"
    hgt_dir.mkdir()
    _write_hgt(hgt_dir / "N63E010.hgt", _hgt_array(4))
    _write_hgt(hgt_dir / "N63E011.hgt", _hgt_array(5))
    h = load_terrain(str(hgt_dir), None)
    assert h.shape == (1201, 2401)
    assert float(h.height_nearest(63.0, 10.0)) == 3333 and float(h.height_nearest(64.0, 12.0)) == 2222


def test_load_terrain_errors(tmp_path: Path) -> None:
    with pytest.raises(TerrainError, match=r"nowhere.hgt"):
        load_terrain(str(tmp_path / "nowhere.hgt"), None)
    (tmp_path / "empty").mkdir()
    with pytest.raises(TerrainError, match="empty"):
        load_terrain(str(tmp_path / "empty"), None)
    gap = tmp_path / "gap"
    gap.mkdir()
    _write_hgt(gap / "N63E010.hgt", _hgt_array(6))
    _write_hgt(gap / "N64E011.hgt", _hgt_array(7))
    with pytest.raises(TerrainError, match=r"gap.*full rectangle"):
        load_terrain(str(gap), None)


# ---------------------------------------------------------------- srtm2sdf (Debian's splat package)

# the four quadrants, the tile east of Greenwich (SPLAT!'s …:359:0) and the one south-west of (0, 0)
QUADRANT_TILES = ["N45E006", "N39W106", "S34E019", "S34W071", "N51E000", "S01W001"]


@pytest.mark.splat_binary
@pytest.mark.parametrize("name", QUADRANT_TILES)
def test_hgt_through_srtm2sdf_reads_back_and_our_writer_matches(tmp_path: Path, name: str) -> None:
    import shutil
    import subprocess

    from conftest import require_splat

    require_splat()
    assert shutil.which("srtm2sdf"), "srtm2sdf ships with the splat package"
    # relief varying along both axes, heights > 0 (srtm2sdf replaces values <= 0)
    r, c = np.mgrid[0:1201, 0:1201].astype(np.float64)
    seed = sum(map(ord, name))
    data = 600 + 300 * np.sin(r / 37.0 + seed) + 250 * np.cos(c / 23.0) + (r * 7 + c * 3) % 97
    data[0, 0], data[0, -1], data[-1, 0], data[-1, -1] = 1111, 2222, 3333, 4444
    hgt = _write_hgt(tmp_path / f"{name}.hgt", data.astype(np.int16))
    proc = subprocess.run(
        ["srtm2sdf", "-d", "/dev/null", hgt.name], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    t = read_hgt(hgt)
    lat0, lon0 = int(t.lat0_deg), int(t.lon0_deg)
    theirs = tmp_path / sdf_tile_name(lat0, lon0)
    assert theirs.is_file(), (proc.stdout, sorted(p.name for p in tmp_path.iterdir()))
    back = read_sdf(theirs)
    assert (back.lat0_deg, back.lon0_deg, back.shape) == (lat0, lon0, (IPPD, IPPD))
    # srtm2sdf drops the .hgt's north row and east column (the neighbours' first ones)
    np.testing.assert_array_equal(back.heights_m, t.heights_m[:IPPD, :IPPD])
    rng = np.random.default_rng(seed)
    lat = lat0 + rng.uniform(0.0, 1.0 - 1.0 / IPPD, 3000)
    lon = lon0 + rng.uniform(0.0, 1.0 - 1.0 / IPPD, 3000)
    np.testing.assert_array_equal(back.height_nearest(lat, lon), t.height_nearest(lat, lon))
    for la, lo in zip(lat[:3], lon[:3], strict=True):
        assert _raw_sdf_value(theirs, la, lo) == float(t.height_nearest(la, lo))
    # our writer, given the .hgt, writes the same file srtm2sdf does
    ours_dir = tmp_path / "ours"
    (ours,) = write_sdf_tiles(
        t, ours_dir, lat_range_deg=(lat0 + 0.5, lat0 + 0.5), lon_range_deg=(lon0 + 0.5, lon0 + 0.5)
    )
    assert ours.name == theirs.name
    assert ours.read_bytes() == theirs.read_bytes()


def test_terrain_bounds_from_names_equal_the_loaded_ones(tmp_path: Path) -> None:
    from splat.dem_io import terrain_bounds

    hgt = _write_hgt(tmp_path / "S34W071.hgt", _hgt_array(2))
    assert terrain_bounds(str(hgt)) == load_terrain(str(hgt), None).bounds == (-34.0, -33.0, -71.0, -70.0)
    t = _integer_terrain(9, (5, 5), -0.01, -0.01)
    paths = write_sdf_tiles(t, tmp_path / "seam", lat_range_deg=(-0.01, 0.0), lon_range_deg=(-0.01, 0.0))
    assert len(paths) == 4  # both sides of the equator and of the prime meridian
    assert terrain_bounds(str(paths[0])) == load_terrain(str(paths[0]), None).bounds
    seam = terrain_bounds(str(tmp_path / "seam"))
    assert seam == pytest.approx(load_terrain(str(tmp_path / "seam"), None).bounds, abs=1e-12)
    with pytest.raises(TerrainError, match="no such terrain file"):
        terrain_bounds(str(tmp_path / "N00E000.hgt"))


def test_tiles_on_both_sides_of_the_antimeridian_join_east_of_180(tmp_path: Path) -> None:
    from splat.dem_io import terrain_bounds
    from splat.splat_path import canonical_sites, lattice_heights_m

    west, east = _hgt_array(11), _hgt_array(12)
    _write_hgt(tmp_path / "S17E179.hgt", west)
    _write_hgt(tmp_path / "S17W180.hgt", east)
    m = load_terrain(str(tmp_path), None)
    assert m.bounds == pytest.approx(terrain_bounds(str(tmp_path)), abs=1e-12)
    assert m.bounds == pytest.approx((-17.0, -16.0, 179.0, 181.0), abs=1e-12)
    i, j = 300, 600  # file row from the north, column from the west of S17W180
    lat, lon = -16.0 - i / 1200, -180.0 + j / 1200
    assert float(m.height_nearest(lat, lon)) == east[i, j]  # given as negative degrees
    assert float(m.height_nearest(lat, lon + 360.0)) == east[i, j]
    assert float(m.height_nearest(lat, 179.5)) == west[i, 600]
    la, lw = canonical_sites(np.array([lat, lat]), np.array([lon, 179.5]))
    np.testing.assert_allclose(lattice_heights_m(m, la, lw), [east[i, j], west[i, 600]], atol=1e-9)
