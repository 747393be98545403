"""Terrain: a DEM on a geographic lat/lon lattice with nearest (SPLAT!-like) and bilinear height queries."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from splat.errors import TerrainError
from splat.geo import EnuFrame

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

_SNAP_PX = 1e-9  # fractional pixel positions this close to an integer are treated as lattice points


@dataclass(frozen=True, eq=False)
class Terrain:
    """Heights (m MSL) at lat0_deg + r/ppd (row r, south→north), lon0_deg + c/ppd (column c, west→east)."""

    heights_m: FloatArray
    lat0_deg: float
    lon0_deg: float
    ppd: int
    source: str

    def __post_init__(self) -> None:
        try:
            arr = np.asarray(self.heights_m, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise TerrainError(f"{self.source}: heights are not numeric ({exc})") from exc
        if arr.ndim != 2 or arr.shape[0] < 2 or arr.shape[1] < 2:
            raise TerrainError(f"{self.source}: heights must be a 2-D array of at least 2x2, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise TerrainError(f"{self.source}: non-finite height at row {bad[0]}, column {bad[1]}")
        if isinstance(self.ppd, bool) or int(self.ppd) != self.ppd or self.ppd <= 0:
            raise TerrainError(f"{self.source}: ppd must be a positive integer, got {self.ppd!r}")
        if not (np.isfinite(self.lat0_deg) and np.isfinite(self.lon0_deg)):
            raise TerrainError(
                f"{self.source}: lattice origin must be finite, got {self.lat0_deg}, {self.lon0_deg}"
            )
        view = arr.view()
        view.flags.writeable = False
        object.__setattr__(self, "heights_m", view)
        object.__setattr__(self, "ppd", int(self.ppd))
        object.__setattr__(self, "lat0_deg", float(self.lat0_deg))
        object.__setattr__(self, "lon0_deg", float(self.lon0_deg))

    @property
    def shape(self) -> tuple[int, int]:
        """(n_rows, n_cols) of the lattice."""
        return (int(self.heights_m.shape[0]), int(self.heights_m.shape[1]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(lat_min, lat_max, lon_min, lon_max) in degrees of the outermost lattice points."""
        n_rows, n_cols = self.shape
        return (
            self.lat0_deg,
            self.lat0_deg + (n_rows - 1) / self.ppd,
            self.lon0_deg,
            self.lon0_deg + (n_cols - 1) / self.ppd,
        )

    @property
    def lat_deg(self) -> FloatArray:
        """Latitudes in degrees of the lattice rows, shape (n_rows,)."""
        return self.lat0_deg + np.arange(self.shape[0], dtype=np.float64) / self.ppd

    @property
    def lon_deg(self) -> FloatArray:
        """Longitudes in degrees (east-positive) of the lattice columns, shape (n_cols,)."""
        return self.lon0_deg + np.arange(self.shape[1], dtype=np.float64) / self.ppd

    def _pixels(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Fractional (row, col) lattice positions of the points, broadcast together.

        A longitude more than 180° from the lattice's middle is taken a turn nearer (so a terrain
        whose lattice runs past 180° E also answers for the same points given as negative degrees).
        """
        lat, lon = np.broadcast_arrays(
            np.asarray(lat_deg, dtype=np.float64), np.asarray(lon_deg, dtype=np.float64)
        )
        mid = self.lon0_deg + 0.5 * (self.shape[1] - 1) / self.ppd
        far = np.abs(lon - mid) > 180.0
        if np.any(far):
            lon = np.where(far, lon - 360.0 * np.floor((lon - mid) / 360.0 + 0.5), lon)
        return (lat - self.lat0_deg) * self.ppd, (lon - self.lon0_deg) * self.ppd

    def _raise_off_data(
        self, ok: npt.NDArray[np.bool_], lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike
    ) -> None:
        """Raise TerrainError naming the first point where ok is False."""
        lat, lon = np.broadcast_arrays(
            np.asarray(lat_deg, dtype=np.float64), np.asarray(lon_deg, dtype=np.float64)
        )
        flat_bad = np.flatnonzero(~ok.ravel())
        i = int(flat_bad[0])
        la, lo = float(lat.ravel()[i]), float(lon.ravel()[i])
        lat_min, lat_max, lon_min, lon_max = self.bounds
        raise TerrainError(
            f"{self.source}: query off the terrain data at point {i} (lat {la:.9f}, lon {lo:.9f}); "
            f"{flat_bad.size} of {ok.size} points off; data covers lat [{lat_min:.6f}, {lat_max:.6f}], "
            f"lon [{lon_min:.6f}, {lon_max:.6f}]"
        )

    def contains(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """True where the point lies within the lattice bounds (closed, 1e-9 px slack); broadcast shape."""
        fr, fc = self._pixels(lat_deg, lon_deg)
        n_rows, n_cols = self.shape
        ok: npt.NDArray[np.bool_] = (
            (fr >= -_SNAP_PX)
            & (fr <= n_rows - 1 + _SNAP_PX)
            & (fc >= -_SNAP_PX)
            & (fc <= n_cols - 1 + _SNAP_PX)
        )
        return ok

    def nearest_index(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[IntArray, IntArray]:
        """(row, col) of the nearest lattice point (np.rint, like SPLAT!); TerrainError if off the lattice."""
        fr, fc = self._pixels(lat_deg, lon_deg)
        n_rows, n_cols = self.shape
        with np.errstate(invalid="ignore"):
            r = np.rint(fr)
            c = np.rint(fc)
            ok = (r >= 0) & (r <= n_rows - 1) & (c >= 0) & (c <= n_cols - 1)
        if not np.all(ok):
            self._raise_off_data(ok, lat_deg, lon_deg)
        return r.astype(np.intp), c.astype(np.intp)

    def height_nearest(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> FloatArray:
        """Height (m) of the nearest lattice point, SPLAT!-style; up to half a pixel outside is allowed."""
        r, c = self.nearest_index(lat_deg, lon_deg)
        return np.asarray(self.heights_m[r, c], dtype=np.float64)

    def height_bilinear(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> FloatArray:
        """Bilinearly interpolated height (m) in lattice index space; exact at lattice points."""
        fr, fc = self._pixels(lat_deg, lon_deg)
        ok = self.contains(lat_deg, lon_deg)
        if not np.all(ok):
            self._raise_off_data(ok, lat_deg, lon_deg)
        n_rows, n_cols = self.shape
        fr = np.where(np.abs(fr - np.rint(fr)) < _SNAP_PX, np.rint(fr), fr)
        fc = np.where(np.abs(fc - np.rint(fc)) < _SNAP_PX, np.rint(fc), fc)
        fr = np.clip(fr, 0.0, n_rows - 1.0)
        fc = np.clip(fc, 0.0, n_cols - 1.0)
        r0 = np.minimum(np.floor(fr).astype(np.intp), n_rows - 2)
        c0 = np.minimum(np.floor(fc).astype(np.intp), n_cols - 2)
        tr = fr - r0
        tc = fc - c0
        h = self.heights_m
        h00 = h[r0, c0]
        h01 = h[r0, c0 + 1]
        h10 = h[r0 + 1, c0]
        h11 = h[r0 + 1, c0 + 1]
        # (1 - t)·a + t·b is exact at t = 0 and t = 1 (lattice points, including the last row/column)
        south = (1.0 - tc) * h00 + tc * h01
        north = (1.0 - tc) * h10 + tc * h11
        return np.asarray((1.0 - tr) * south + tr * north, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class SiteTerrain:
    """A Terrain seen through an ENU frame: height queries at ENU east/north metres."""

    terrain: Terrain
    frame: EnuFrame

    def height_nearest_enu(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> FloatArray:
        """Nearest-lattice height (m MSL) below ENU (x_m, y_m); broadcast shape."""
        lat, lon = self.frame.to_geodetic(x_m, y_m)
        return self.terrain.height_nearest(lat, lon)

    def height_bilinear_enu(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> FloatArray:
        """Bilinear height (m MSL) below ENU (x_m, y_m); broadcast shape."""
        lat, lon = self.frame.to_geodetic(x_m, y_m)
        return self.terrain.height_bilinear(lat, lon)

    def contains_enu(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """True where ENU (x_m, y_m) lies within the terrain's lattice bounds."""
        lat, lon = self.frame.to_geodetic(x_m, y_m)
        return self.terrain.contains(lat, lon)
