"""The scenario's terrain must cover the airspace, the base, the UAVs' starts and the targets' tracks.

Checked when a scenario is loaded (every process and `uavrelay run` load it before anything else),
from the terrain's bounds alone: file and tile names for a .hgt/.sdf terrain, the generated lattice
box for a synthetic one. Everything that lies outside is named in one ScenarioError.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from splat.dem_io import terrain_bounds
from splat.errors import TerrainError
from splat.families import EXTENT_ENU_M as FAMILY_EXTENT_ENU_M
from splat.families import is_family_spec
from splat.geo import EnuFrame
from splat.synthetic import synthetic_bounds
from uavrelay.schema_parse import ScenarioError

if TYPE_CHECKING:
    from uavrelay.scenario import Scenario

EDGE_SAMPLES = 9  # points per airspace edge (its lat/lon outline is curved)
_SLACK_DEG = 1e-9


def coverage_points(sc: Scenario) -> list[tuple[str, float, float]]:
    """(what, x_m, y_m) of every ENU point the terrain must cover: the airspace outline, the base, the
    UAVs' starts, and each target at its start and at the scenario's end (constant velocity)."""
    a = sc.airspace
    s = np.linspace(0.0, 1.0, EDGE_SAMPLES)
    dx, dy = a.x_max_m - a.x_min_m, a.y_max_m - a.y_min_m
    xs = np.concatenate(
        [a.x_min_m + dx * s, np.full_like(s, a.x_max_m), a.x_max_m - dx * s, np.full_like(s, a.x_min_m)]
    )
    ys = np.concatenate(
        [np.full_like(s, a.y_min_m), a.y_min_m + dy * s, np.full_like(s, a.y_max_m), a.y_max_m - dy * s]
    )
    pts = [("airspace", float(x), float(y)) for x, y in zip(xs, ys, strict=True)]
    pts.append(("base", sc.base.pos_enu_m[0], sc.base.pos_enu_m[1]))
    pts += [(f"uav{u.id} start", u.start_enu_m[0], u.start_enu_m[1]) for u in sc.uavs]
    for t in sc.targets:
        x0, y0 = t.start_enu_m[0], t.start_enu_m[1]
        pts.append((f"target {t.name} at t = 0 s", x0, y0))
        x1, y1 = x0 + sc.duration_s * t.velocity_enu_mps[0], y0 + sc.duration_s * t.velocity_enu_mps[1]
        pts.append((f"target {t.name} at t = {sc.duration_s:g} s", x1, y1))
    return pts


def scenario_terrain_bounds(sc: Scenario) -> tuple[float, float, float, float]:
    """(lat_min, lat_max, lon_min, lon_max) of the terrain the scenario's processes will load."""
    spec = sc.terrain.spec
    frame = EnuFrame(sc.origin.lat_deg, sc.origin.lon_deg)
    if spec == "synthetic" or spec.startswith("synthetic:"):
        return synthetic_bounds(frame, ppd=sc.terrain.ppd)
    if is_family_spec(spec):
        return synthetic_bounds(frame, ppd=sc.terrain.ppd, extent_enu_m=FAMILY_EXTENT_ENU_M)
    return terrain_bounds(spec)


def check_terrain_covers(sc: Scenario) -> None:
    """Raise one ScenarioError (key terrain.spec) naming every point of coverage_points off the terrain."""
    try:
        lat_min, lat_max, lon_min, lon_max = scenario_terrain_bounds(sc)
    except TerrainError as exc:
        raise ScenarioError(sc.source, "terrain.spec", str(exc)) from None
    pts = coverage_points(sc)
    frame = EnuFrame(sc.origin.lat_deg, sc.origin.lon_deg)
    lat, lon = frame.to_geodetic(np.array([p[1] for p in pts]), np.array([p[2] for p in pts]))
    mid = 0.5 * (lon_min + lon_max)
    lon = mid + np.mod(lon - mid + 180.0, 360.0) - 180.0
    off = (
        (lat < lat_min - _SLACK_DEG)
        | (lat > lat_max + _SLACK_DEG)
        | (lon < lon_min - _SLACK_DEG)
        | (lon > lon_max + _SLACK_DEG)
    )
    if not off.any():
        return
    named: dict[str, str] = {}
    for i in np.flatnonzero(off):
        what, x, y = pts[i]
        named.setdefault(what, f"{what} ({x:g}, {y:g}) m at lat {lat[i]:.5f}, lon {lon[i]:.5f}")
    raise ScenarioError(
        sc.source,
        "terrain.spec",
        f"{spec_name(sc)} covers lat [{lat_min:.5f}, {lat_max:.5f}], lon [{lon_min:.5f}, {lon_max:.5f}] "
        f"only; outside it: {'; '.join(named.values())}",
    )


def spec_name(sc: Scenario) -> str:
    """The terrain as the user gave it (path or synthetic spec)."""
    return f"terrain {sc.terrain.spec}"
