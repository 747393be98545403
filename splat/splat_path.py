"""Terrain profiles for ITM: SPLAT! 1.4.2's path (ReadPath + PathReport truncation) and a full profile.

Sites are given as SPLAT! sees them: latitude (deg N) and longitude in degrees **West** (0–360), as
written to and parsed from a ``.qth`` file (:func:`canonical_sites`). ``splat_profiles`` reproduces
what SPLAT! hands to ITM (docs/propagation.md): great circle on a 3959-mile sphere, one sample per
lattice pixel in lat/lon index space, nearest lattice heights, and the last pass of the report loop,
which drops the last regular sample and the receiver point. ``full_profiles`` samples the same great
circle uniformly to the exact receiver point. Both return a padded :class:`ProfileBatch`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from splat.errors import TerrainError
from splat.itm_profile import ProfileBatch
from splat.terrain import Terrain

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

DEG2RAD = 1.74532925199e-02  # SPLAT!'s literal, not pi / 180
EARTH_RADIUS_MI = 3959.0
METERS_PER_MILE = 1609.344
FEET_PER_METER = 3.28084
METERS_PER_FOOT = 0.3048
PI = 3.141592653589793
TWOPI = 6.283185307179586
COORD_DECIMALS = 10
MIN_SPLAT_INTERVALS = 2  # below this SPLAT!'s report loop gives no usable loss


@dataclass(frozen=True)
class PathGeometry:
    """Per-link great-circle geometry in SPLAT!'s terms: total distance (mi), samples, miles per sample."""

    total_mi: FloatArray
    path_length: FloatArray
    miles_per_sample: FloatArray
    n_loop: IntArray  # number of regular samples c = 0 … n_loop − 1 (distance ≤ total)
    azimuth_rad: FloatArray

    def take(self, idx: IntArray) -> PathGeometry:
        """The geometry of a subset of the links."""
        return PathGeometry(*(getattr(self, f)[idx] for f in self.__dataclass_fields__))


def canonical_coord(x: FloatArray) -> FloatArray:
    """Round degrees to the 1e-10 grid written to .qth files, so both backends use the same doubles."""
    return np.rint(np.asarray(x, dtype=np.float64) * 10.0**COORD_DECIMALS) / 10.0**COORD_DECIMALS


def guard_latitude(lat_deg: FloatArray) -> FloatArray:
    """Nudge latitudes by 1e-10° until sin²φ + cos²φ ≤ 1 (the Debian binary hangs otherwise)."""
    lat = np.array(lat_deg, dtype=np.float64, copy=True)
    for _ in range(50):
        phi = lat * DEG2RAD
        bad = np.sin(phi) ** 2 + np.cos(phi) ** 2 > 1.0
        if not np.any(bad):
            break
        lat = np.where(bad, canonical_coord(lat + 10.0**-COORD_DECIMALS), lat)
    return lat


def canonical_sites(lat_deg: FloatArray, lon_east_deg: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(lat_deg, lon_west_deg) exactly as written to a .qth, with the latitude hang guard applied."""
    lon_w = np.mod(360.0 - np.asarray(lon_east_deg, dtype=np.float64), 360.0)
    return guard_latitude(canonical_coord(lat_deg)), canonical_coord(lon_w)


def path_geometry(
    lat1_deg: FloatArray, lonw1_deg: FloatArray, lat2_deg: FloatArray, lonw2_deg: FloatArray, ppd: int
) -> PathGeometry:
    """Distance, sample count and azimuth (rad) of each path, as SPLAT!'s Distance/Azimuth/ReadPath."""
    lat1, lon1 = lat1_deg * DEG2RAD, lonw1_deg * DEG2RAD
    lat2, lon2 = lat2_deg * DEG2RAD, lonw2_deg * DEG2RAD
    cos_beta = np.sin(lat1) * np.sin(lat2) + np.cos(lat1) * np.cos(lat2) * np.cos(lon1 - lon2)
    beta = np.arccos(np.clip(cos_beta, -1.0, 1.0))
    total = EARTH_RADIUS_MI * beta
    with np.errstate(divide="ignore", invalid="ignore"):
        fraction = (np.sin(lat2) - np.sin(lat1) * np.cos(beta)) / (np.cos(lat1) * np.sin(beta))
    fraction = np.clip(np.nan_to_num(fraction, nan=1.0), -1.0, 1.0)
    az = np.arccos(fraction)
    diff = lon2 - lon1
    diff = np.where(diff <= -PI, diff + TWOPI, np.where(diff >= PI, diff - TWOPI, diff))
    az = np.where(diff > 0.0, TWOPI - az, az)
    azimuth = (az / DEG2RAD) * DEG2RAD
    spr = 68755.0 if ppd == 1200 else 206265.0 if ppd == 3600 else ppd * 180.0 / PI
    dx = spr * np.arccos(np.cos(lon1 - lon2))
    dy = spr * np.arccos(np.cos(lat1 - lat2))
    path_length = np.sqrt(dx * dx + dy * dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        mps = np.where(path_length > 0, total / path_length, 0.0)
    # count of c ≥ 0 with mps·c ≤ total, computed with the same products as the C loop
    k = np.floor(path_length).astype(np.int64) + 1
    k = np.where(mps * k.astype(np.float64) <= total, k + 1, k)
    k = np.where(mps * (k - 1).astype(np.float64) > total, k - 1, k)
    k = np.where(total > 30.0 / ppd, k, 1)
    return PathGeometry(
        total_mi=total, path_length=path_length, miles_per_sample=mps, n_loop=k, azimuth_rad=azimuth
    )


def _cos_sin_small(beta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """cos β and sin β for |β| ≤ 3e-3 rad (20 km) by Taylor series, error below 1e-18: cheaper than libm."""
    b2 = beta * beta
    cos_b = 1.0 - b2 * (0.5 - b2 * (1.0 / 24.0))
    sin_b = beta * (1.0 - b2 * (1.0 / 6.0 - b2 * (1.0 / 120.0)))
    return cos_b, sin_b


def _sample_points(
    lat1: FloatArray, lon1: FloatArray, azimuth: FloatArray, dist_mi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Great-circle points at dist_mi (B, S) from (lat1, lon1) (rad, West) along azimuth: degrees.

    SPLAT!'s ReadPath formulas; sin(lat2) and cos(lat2) are taken from the arcsine's argument
    (equal to libm's to an ulp), which changes a lattice index only at exact half-pixel ties.
    An arccos argument above 1 (SPLAT!: lon2 = lon1) is clipped to 1, which gives the same.
    """
    beta = dist_mi / EARTH_RADIUS_MI
    if float(np.max(beta, initial=0.0)) <= 3e-3:
        cos_b, sin_b = _cos_sin_small(beta)
    else:
        cos_b, sin_b = np.cos(beta), np.sin(beta)
    sin_la1, cos_la1 = np.sin(lat1)[:, None], np.cos(lat1)[:, None]
    sin_lat2 = sin_la1 * cos_b
    sin_lat2 += (np.cos(azimuth)[:, None] * cos_la1) * sin_b
    np.clip(sin_lat2, -1.0, 1.0, out=sin_lat2)
    lat2 = np.arcsin(sin_lat2)
    num = cos_b
    num -= sin_la1 * sin_lat2
    sin_lat2 *= sin_lat2
    np.subtract(1.0, sin_lat2, out=sin_lat2)
    den = np.sqrt(sin_lat2, out=sin_lat2)
    den *= cos_la1
    num /= den
    np.clip(num, -1.0, 1.0, out=num)
    lon2 = np.arccos(num, out=num)
    lon2 *= np.where(PI - azimuth >= 0, -1.0, 1.0)[:, None]
    lon2 += lon1[:, None]
    if lon2.size and (lon2.min() < 0.0 or lon2.max() > TWOPI):
        lon2 = np.where(lon2 < 0.0, lon2 + TWOPI, np.where(lon2 > TWOPI, lon2 - TWOPI, lon2))
    lat2 /= DEG2RAD
    lon2 /= DEG2RAD
    return lat2, lon2


def lattice_heights_m(terrain: Terrain, lat_deg: FloatArray, lonw_deg: FloatArray) -> FloatArray:
    """Heights SPLAT!'s GetElevation returns at points (lat, lon West), in metres (feet × 0.3048).

    Per 1° tile: x = rint(ppd (lat − south)), y = ppd − 1 − rint(ppd LonDiff(max_west, lonW)), with
    south = floor(lat) and max_west = floor(lonW) + 1, in every quadrant (south < 0 south of the
    equator; lonW in [0, 360), so a tile west of Greenwich has max_west 1…180 and one east of it
    181…360, where max_west 360 is the tile SPLAT! names ``…:359:0``). A point that rounds onto a
    tile's north row or east column is read from the neighbour tile, which is the same global lattice
    point, so the global index needs no case. The tile's west edge, 360 − max_west degrees East, is
    taken modulo 360° to the turn nearest the terrain's middle column: tiles on both sides of the
    prime meridian or the equator are one continuous lattice, and so is a terrain whose lattice runs
    on past 180° E (its longitudes beyond 180 standing for the antimeridian's far side). Indices
    beyond the terrain's data repeat its edge, as the exported tiles do.
    """
    ppd = terrain.ppd
    r0 = float(np.rint(terrain.lat0_deg * ppd))
    c0 = float(np.rint(terrain.lon0_deg * ppd))
    if abs(terrain.lat0_deg * ppd - r0) > 1e-6 or abs(terrain.lon0_deg * ppd - c0) > 1e-6:
        raise TerrainError(f"{terrain.source}: lattice origin is not on the {ppd}-per-degree SPLAT! grid")
    n_rows, n_cols = terrain.shape
    south = np.floor(lat_deg)
    row = np.rint(ppd * (lat_deg - south))
    row += south * ppd - r0
    max_west = np.floor(lonw_deg) + 1.0
    col = np.rint(ppd * (max_west - lonw_deg))  # lattice steps east of the tile's west edge
    col += (360.0 - max_west) * ppd - c0
    turn, mid = 360.0 * ppd, 0.5 * (n_cols - 1)
    if col.size and (float(col.min()) < mid - 0.5 * turn or float(col.max()) >= mid + 0.5 * turn):
        col -= turn * np.floor((col - mid) / turn + 0.5)  # the turn nearest the middle column
    np.clip(row, 0, n_rows - 1, out=row)
    np.clip(col, 0, n_cols - 1, out=col)
    flat_index = row.astype(np.int64) * n_cols + col.astype(np.int64)
    return (FEET_PER_METER * terrain.heights_m.ravel()[flat_index]) * METERS_PER_FOOT


def splat_profiles(
    terrain: Terrain,
    lat1: FloatArray,
    lonw1: FloatArray,
    lat2: FloatArray,
    lonw2: FloatArray,
    geo: PathGeometry | None = None,
) -> ProfileBatch:
    """The profiles SPLAT! 1.4.2 hands ITM for its reported loss (geo: the links' path_geometry, if known)."""
    geo = geo or path_geometry(lat1, lonw1, lat2, lonw2, terrain.ppd)
    azimuth = geo.azimuth_rad
    k = geo.n_loop
    n_itm = np.maximum(k - 2, 1)  # points 0 … k − 2: the last loop sample and the receiver are dropped
    width = int(n_itm.max()) + 1
    c = np.arange(width, dtype=np.float64)[None, :]
    c = np.minimum(c, n_itm[:, None].astype(np.float64))
    dist = geo.miles_per_sample[:, None] * c
    lat, lonw = _sample_points(lat1 * DEG2RAD, lonw1 * DEG2RAD, azimuth, dist)
    heights = lattice_heights_m(terrain, lat, lonw)
    last = (k - 1).astype(np.float64)
    step_m = METERS_PER_MILE * (geo.miles_per_sample * last - geo.miles_per_sample * (last - 1.0))
    return ProfileBatch(n=n_itm.astype(np.int64), step_m=step_m, heights_m=heights)


def full_profiles(
    terrain: Terrain,
    lat1: FloatArray,
    lonw1: FloatArray,
    lat2: FloatArray,
    lonw2: FloatArray,
    geo: PathGeometry | None = None,
) -> ProfileBatch:
    """Profiles to the exact receiver point: ceil(pixel count) equal intervals along the great circle."""
    geo = geo or path_geometry(lat1, lonw1, lat2, lonw2, terrain.ppd)
    azimuth = geo.azimuth_rad
    n = np.maximum(np.ceil(geo.path_length).astype(np.int64), 1)
    width = int(n.max()) + 1
    c = np.minimum(np.arange(width, dtype=np.float64)[None, :], n[:, None].astype(np.float64))
    dist = geo.total_mi[:, None] * (c / n[:, None])
    lat, lonw = _sample_points(lat1 * DEG2RAD, lonw1 * DEG2RAD, azimuth, dist)
    lat[:, 0] = lat1
    lonw[:, 0] = lonw1
    rows = np.arange(n.shape[0])
    lat[rows, n] = lat2
    lonw[rows, n] = lonw2
    heights = lattice_heights_m(terrain, lat, lonw)
    return ProfileBatch(n=n, step_m=METERS_PER_MILE * geo.total_mi / n, heights_m=heights)
