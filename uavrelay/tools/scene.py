"""What the recording and the figures show of the terrain: the scene's extent, a height grid, its colours.

The scene is the airspace, base, UAV starts and target tracks plus a margin, not the whole terrain
(a real 1° tile would make the UAVs specks).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from uavrelay.runtime import World

if TYPE_CHECKING:
    from uavrelay.scenario import Scenario

TERRAIN_STEP_M = 100.0
SCENE_MARGIN = 0.1  # the terrain shown reaches this fraction of the scene's larger side beyond it
SCENE_MARGIN_MIN_M = 1000.0


def scene_extent(scn: Scenario) -> tuple[float, float, float, float]:
    """ENU box (x_min, x_max, y_min, y_max) m of the airspace, base, UAV starts and target tracks, plus a
    margin of SCENE_MARGIN of its larger side, at least SCENE_MARGIN_MIN_M: what the scene shows."""
    from uavrelay.coverage import coverage_points

    pts = np.array([(x, y) for _, x, y in coverage_points(scn)])
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    margin = max(SCENE_MARGIN * max(x1 - x0, y1 - y0), SCENE_MARGIN_MIN_M)
    return (float(x0 - margin), float(x1 + margin), float(y0 - margin), float(y1 + margin))


def terrain_grid(
    world: World,
    extent_m: tuple[float, float, float, float] | None = None,
    step_m: float = TERRAIN_STEP_M,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """An ENU grid (x east, y north, heights [ny, nx] m) over extent_m (x_min, x_max, y_min, y_max),
    cut to the terrain's lattice; without extent_m the whole lattice (a real tile: about 1°)."""
    t, f = world.site.terrain, world.site.frame
    rows, cols = t.heights_m.shape
    lat = np.array([t.lat0_deg, t.lat0_deg + (rows - 1) / t.ppd])
    lon = np.array([t.lon0_deg, t.lon0_deg + (cols - 1) / t.ppd])
    lat_g, lon_g = np.meshgrid(lat, lon)
    x, y = f.to_enu(lat_g.ravel(), lon_g.ravel())
    x0, x1 = float(np.max(np.sort(x)[:2])) + step_m, float(np.min(np.sort(x)[-2:])) - step_m
    y0, y1 = float(np.max(np.sort(y)[:2])) + step_m, float(np.min(np.sort(y)[-2:])) - step_m
    if extent_m is not None:
        x0, x1 = max(x0, extent_m[0]), min(x1, extent_m[1])
        y0, y1 = max(y0, extent_m[2]), min(y1, extent_m[3])
    xs = np.arange(x0, x1 + 1e-6 * step_m, step_m)
    ys = np.arange(y0, y1 + 1e-6 * step_m, step_m)
    gx, gy = np.meshgrid(xs, ys)
    h = np.asarray(world.site.height_bilinear_enu(gx, gy), dtype=np.float64)
    return xs, ys, h


def height_colours(h: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
    """RGBA colours (matplotlib 'terrain' map) of heights, sea level blue."""
    from matplotlib import colormaps

    lo, hi = float(np.min(h)), float(np.max(h))
    norm = (h - lo) / max(hi - lo, 1e-9)
    return np.asarray(np.round(colormaps["terrain"](0.25 + 0.75 * norm) * 255), dtype=np.uint8)
