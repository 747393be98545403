"""WGS84 geodesy: a local ENU tangent-plane frame (orthographic, exactly invertible) and distances."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
MEAN_EARTH_RADIUS_M = 6371008.8
SPLAT_EARTH_RADIUS_M = 3959.0 * 1609.344  # SPLAT!'s sphere: 3959 statute miles

_INV_A2 = 1.0 / (WGS84_A_M * WGS84_A_M)
_INV_B2 = 1.0 / (WGS84_B_M * WGS84_B_M)


def geodetic_to_ecef(
    lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, h_m: npt.ArrayLike = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """WGS84 geodetic (deg, deg, m above ellipsoid) to ECEF (x_m, y_m, z_m), broadcast shapes."""
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon_deg, dtype=np.float64))
    h = np.asarray(h_m, dtype=np.float64)
    sin_lat = np.sin(lat)
    cos_lat = np.cos(lat)
    n_m = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    x = (n_m + h) * cos_lat * np.cos(lon)
    y = (n_m + h) * cos_lat * np.sin(lon)
    z = (n_m * (1.0 - WGS84_E2) + h) * sin_lat
    return x, y, z


def ecef_to_geodetic(
    x_m: npt.ArrayLike, y_m: npt.ArrayLike, z_m: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF metres to WGS84 (lat_deg, lon_deg, h_m): Bowring start, fixed-point iterations (<1e-12 deg)."""
    x = np.asarray(x_m, dtype=np.float64)
    y = np.asarray(y_m, dtype=np.float64)
    z = np.asarray(z_m, dtype=np.float64)
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    ep2 = WGS84_E2 / (1.0 - WGS84_E2)
    theta = np.arctan2(z * WGS84_A_M, p * WGS84_B_M)
    lat = np.arctan2(
        z + ep2 * WGS84_B_M * np.sin(theta) ** 3,
        p - WGS84_E2 * WGS84_A_M * np.cos(theta) ** 3,
    )
    for _ in range(4):  # each step gains about two digits (factor e²); Bowring's start is already ~1e-10
        sin_lat = np.sin(lat)
        n_m = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
        lat = np.arctan2(z + WGS84_E2 * n_m * sin_lat, p)
    sin_lat = np.sin(lat)
    h = p * np.cos(lat) + z * sin_lat - WGS84_A_M * np.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat)
    return np.degrees(lat), np.degrees(lon), h


@dataclass(frozen=True)
class EnuFrame:
    """Local east/north tangent plane of WGS84 at (lat0_deg, lon0_deg, h = 0); orthographic horizontal map."""

    lat0_deg: float
    lon0_deg: float
    _origin_m: FloatArray = field(init=False, repr=False, compare=False)
    _east: FloatArray = field(init=False, repr=False, compare=False)
    _north: FloatArray = field(init=False, repr=False, compare=False)
    _up: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lat0 = float(self.lat0_deg)
        lon0 = float(self.lon0_deg)
        if not (np.isfinite(lat0) and -90.0 < lat0 < 90.0):
            raise ValueError(f"EnuFrame: lat0_deg must be in (-90, 90), got {self.lat0_deg!r}")
        if not (np.isfinite(lon0) and -360.0 <= lon0 <= 360.0):
            raise ValueError(f"EnuFrame: lon0_deg must be in [-360, 360], got {self.lon0_deg!r}")
        phi = np.radians(lat0)
        lam = np.radians(lon0)
        sp, cp, sl, cl = np.sin(phi), np.cos(phi), np.sin(lam), np.cos(lam)
        ox, oy, oz = geodetic_to_ecef(lat0, lon0, 0.0)
        object.__setattr__(self, "_origin_m", np.array([ox, oy, oz], dtype=np.float64))
        object.__setattr__(self, "_east", np.array([-sl, cl, 0.0]))
        object.__setattr__(self, "_north", np.array([-sp * cl, -sp * sl, cp]))
        object.__setattr__(self, "_up", np.array([cp * cl, cp * sl, sp]))

    def to_enu(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """ENU east/north metres of the ellipsoid point (h = 0) at lat/lon degrees; broadcast shapes."""
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, 0.0)
        dx = x - self._origin_m[0]
        dy = y - self._origin_m[1]
        dz = z - self._origin_m[2]
        e, n = self._east, self._north
        east_m = dx * e[0] + dy * e[1]
        north_m = dx * n[0] + dy * n[1] + dz * n[2]
        return east_m, north_m

    def to_geodetic(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(lat_deg, lon_deg) of the ellipsoid point with ENU east/north (x_m, y_m); inverse of to_enu."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        e, n, u, o = self._east, self._north, self._up, self._origin_m
        # offset d = x·east + y·north from the origin (which lies on the ellipsoid)
        d0 = x * e[0] + y * n[0]
        d1 = x * e[1] + y * n[1]
        d2 = y * n[2]
        w = np.array([_INV_A2, _INV_A2, _INV_B2])
        # ellipsoid: sum w (o + d + t·u)² = 1  ->  qa t² + 2 qb t + qc = 0, with sum w o² = 1
        qa = float(np.sum(w * u * u))
        qb = (w[0] * u[0] * (o[0] + d0) + w[1] * u[1] * (o[1] + d1)) + w[2] * u[2] * (o[2] + d2)
        qc = 2.0 * (w[0] * o[0] * d0 + w[1] * o[1] * d1 + w[2] * o[2] * d2) + (
            w[0] * d0 * d0 + w[1] * d1 * d1 + w[2] * d2 * d2
        )
        disc = qb * qb - qa * qc
        if np.any(disc < 0.0):
            raise ValueError("EnuFrame.to_geodetic: point too far from the origin to meet the ellipsoid")
        t = -qc / (qb + np.copysign(np.sqrt(disc), qb))  # stable form of the root nearest t = 0
        ex = o[0] + d0 + t * u[0]
        ey = o[1] + d1 + t * u[1]
        ez = o[2] + d2 + t * u[2]
        # on the ellipsoid the normal gives the latitude exactly: tan(lat) = z / ((1 - e²) p)
        lat = np.degrees(np.arctan2(ez, (1.0 - WGS84_E2) * np.hypot(ex, ey)))
        lon = np.degrees(np.arctan2(ey, ex))
        lon = (lon - self.lon0_deg + 180.0) % 360.0 - 180.0 + self.lon0_deg
        return lat, lon


def great_circle_distance_m(
    lat1_deg: npt.ArrayLike,
    lon1_deg: npt.ArrayLike,
    lat2_deg: npt.ArrayLike,
    lon2_deg: npt.ArrayLike,
    radius_m: float = MEAN_EARTH_RADIUS_M,
) -> FloatArray:
    """Great-circle (haversine) distance in metres on a sphere of radius_m; broadcast shapes."""
    p1 = np.radians(np.asarray(lat1_deg, dtype=np.float64))
    p2 = np.radians(np.asarray(lat2_deg, dtype=np.float64))
    dl = np.radians(np.asarray(lon2_deg, dtype=np.float64) - np.asarray(lon1_deg, dtype=np.float64))
    s = np.sin(0.5 * (p2 - p1)) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(0.5 * dl) ** 2
    return np.asarray(2.0 * radius_m * np.arcsin(np.sqrt(np.clip(s, 0.0, 1.0))), dtype=np.float64)
