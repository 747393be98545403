"""On a real 1° tile the trajectory figure and the Rerun scene show the scenario's area, not the tile.

A short lockstep run of paper scenario 1 moved onto an SRTM tile west of Greenwich; the terrain mesh
in its recording.rrd and the axes of its trajectory figure (`uavrelay figures`) must span the
airspace, base and targets plus the margin (uavrelay.tools.scene.scene_extent), some 9 km, not the
tile's ~85 km.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rerun.chunk as rrc
from matplotlib.figure import Figure

from uavrelay.scenario import load_scenario
from uavrelay.tools import cli, launcher
from uavrelay.tools.scene import TERRAIN_STEP_M, scene_extent

SCENARIO1 = Path(__file__).resolve().parent.parent / "scenarios" / "paper_scenario1.toml"


@pytest.fixture(scope="module")
def tile_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(run dir, scenario) of a 4 s run of scenario 1 on a low-relief tile N39W106.hgt (60–140 m)."""
    folder = tmp_path_factory.mktemp("tile")
    r, c = np.mgrid[0:1201, 0:1201].astype(np.float64)
    heights = 100 + 25 * np.sin(r / 53.0) + 15 * np.cos(c / 31.0)
    (folder / "N39W106.hgt").write_bytes(np.rint(heights).astype(">i2").tobytes())
    text = SCENARIO1.read_text().replace("lat_deg = 63.40", "lat_deg = 39.40", 1)
    text = text.replace("lon_deg = 10.40", "lon_deg = -105.60", 1)
    scenario = folder / "tile.toml"
    scenario.write_text(text.replace('spec = "synthetic:1"', 'spec = "N39W106.hgt"', 1))
    out = folder / "run"
    assert launcher.run(scenario, out, "lockstep", None, 4.0, quiet=True) == 0
    return out, scenario


def _within_scene(lo: float, hi: float, scene_lo: float, scene_hi: float) -> None:
    assert scene_lo - 1e-6 <= lo < scene_lo + TERRAIN_STEP_M
    assert scene_hi - TERRAIN_STEP_M < hi <= scene_hi + 1e-6


def test_the_rerun_terrain_mesh_spans_the_scene_not_the_tile(tile_run: tuple[Path, Path]) -> None:
    out, scenario = tile_run
    x0, x1, y0, y1 = scene_extent(load_scenario(scenario))
    assert x1 - x0 < 12_000.0 and y1 - y0 < 12_000.0
    verts = None
    for ch in rrc.RrdReader(out / "recording.rrd").stream():
        if ch.entity_path.lstrip("/") != "world/terrain":
            continue
        batch = ch.to_record_batch()
        for name in batch.schema.names:
            if name.endswith("vertex_positions"):
                verts = np.asarray(batch.column(name).to_pylist()[0], dtype=np.float64)
    assert verts is not None, "no terrain mesh in the recording"
    _within_scene(verts[:, 0].min(), verts[:, 0].max(), x0, x1)
    _within_scene(verts[:, 1].min(), verts[:, 1].max(), y0, y1)
    assert verts[:, 2].min() >= 60.0 and verts[:, 2].max() <= 140.0  # the tile's heights


def test_the_trajectory_figure_spans_the_scene_not_the_tile(
    tile_run: tuple[Path, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    out, scenario = tile_run
    limits: dict[str, tuple[Any, Any]] = {}
    save = Figure.savefig

    def spy(fig: Figure, fname: Any, *args: Any, **kwargs: Any) -> None:
        limits[Path(str(fname)).stem] = (fig.axes[0].get_xlim(), fig.axes[0].get_ylim())
        save(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    assert cli.main(["figures", str(out), "--scenario", str(scenario)]) == 0
    (fx0, fx1), (fy0, fy1) = limits["trajectories"]
    x0, x1, y0, y1 = scene_extent(load_scenario(scenario))
    _within_scene(fx0, fx1, x0, x1)
    _within_scene(fy0, fy1, y0, y1)
    assert (out / "figures" / "trajectories.png").is_file()
