"""A scenario whose terrain does not cover its airspace, base, UAVs and targets fails at load, once.

Through the user's path: `uavrelay run` on a scenario TOML whose [terrain] is a real .hgt tile.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from splat.geo import EnuFrame
from uavrelay.runtime import build_world
from uavrelay.scenario import ScenarioError, load_scenario

SCENARIO1 = Path(__file__).resolve().parent.parent / "scenarios" / "paper_scenario1.toml"


def _tile(folder: Path, name: str) -> Path:
    """A 3-arc-second .hgt tile with relief varying along both axes (file row 0 = north)."""
    r, c = np.mgrid[0:1201, 0:1201].astype(np.float64)
    data = 700 + 250 * np.sin(r / 41.0) + 200 * np.cos(c / 29.0)
    path = folder / f"{name}.hgt"
    path.write_bytes(np.rint(data).astype(">i2").tobytes())
    return path


def _scenario(folder: Path, lat: float, lon: float, terrain: str) -> Path:
    text = SCENARIO1.read_text()
    text = text.replace("lat_deg = 63.40", f"lat_deg = {lat}", 1).replace(
        "lon_deg = 10.40", f"lon_deg = {lon}", 1
    )
    text = text.replace('spec = "synthetic:1"', f'spec = "{terrain}"', 1)
    path = folder / "west.toml"
    path.write_text(text)
    return path


def test_a_covering_tile_west_of_greenwich_loads(tmp_path: Path) -> None:
    _tile(tmp_path, "N39W106")
    sc = load_scenario(_scenario(tmp_path, 39.40, -105.60, "N39W106.hgt"))
    world = build_world(sc)
    assert world.site.terrain.bounds == (39.0, 40.0, -106.0, -105.0)
    # the base stands on the tile's ground below it (nearest lattice point)
    lat, lon = EnuFrame(39.40, -105.60).to_geodetic(6000.0, 1000.0)
    row, col = round((40.0 - float(lat)) * 1200), round((float(lon) + 106.0) * 1200)
    expected = np.rint(700 + 250 * np.sin(row / 41.0) + 200 * np.cos(col / 29.0))
    assert float(world.site.height_nearest_enu(6000.0, 1000.0)) == expected


def test_a_tile_that_misses_the_north_is_one_error_naming_what_is_outside(tmp_path: Path) -> None:
    _tile(tmp_path, "N39W106")
    path = _scenario(tmp_path, 39.97, -105.60, "N39W106.hgt")  # y > 3.3 km lies in the next tile north
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(
        f"{path}: terrain.spec: terrain {tmp_path / 'N39W106.hgt'} covers lat [39.00000, 40.00000]"
    )
    assert "airspace (" in msg and "target T1 at t = 0 s (100, 6000) m" in msg
    assert "target T1 at t = 300 s (2500, 6000) m" in msg and "target T2 at t = 0 s" in msg
    assert "base" not in msg and "uav1" not in msg  # they stand on the tile
    assert "\n" not in msg


def test_uavrelay_run_stops_at_load_with_that_one_error(tmp_path: Path) -> None:
    _tile(tmp_path, "S34W071")
    path = _scenario(tmp_path, 39.40, -105.60, "S34W071.hgt")  # a tile on another continent
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "uavrelay.tools.cli", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"uavrelay run: error: {path}: terrain.spec: terrain ")
    assert (
        "covers lat [-34.00000, -33.00000], lon [-71.00000, -70.00000] only; outside it: airspace" in lines[0]
    )
    assert "base (6000, 1000) m" in lines[0] and "target T2" in lines[0]
    assert not out.exists()  # nothing started


def test_a_missing_terrain_file_is_a_load_error(tmp_path: Path) -> None:
    path = _scenario(tmp_path, 39.40, -105.60, "nowhere/N39W106.hgt")
    with pytest.raises(ScenarioError, match=r"terrain\.spec: .*N39W106\.hgt: no such terrain file"):
        load_scenario(path)


def test_synthetic_terrain_too_small_for_the_airspace_is_refused(tmp_path: Path) -> None:
    text = SCENARIO1.read_text().replace("x_max_m = 5800.0", "x_max_m = 15000.0", 1)
    path = tmp_path / "wide.toml"
    path.write_text(text)
    with pytest.raises(
        ScenarioError, match=r"terrain synthetic:1 covers .* outside it: airspace \(11375, 1250\) m at lat"
    ):
        load_scenario(path)
