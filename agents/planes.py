"""Linear approximations of the terrain (Eqs. 7–8) and of path losses (Eqs. 10–11, 13, 15) over a UAV's reach.

A plane f(p) = g·p + g0 is fitted to samples (p_s, y_s): the *upper* plane lies above every sample
and is lowest at the samples' centre (the paper's LPs), the *lower* plane lies below every sample
and is highest there (the conservative choice for a lower bound such as the UAV–UAV minimum loss).
Coordinates are centred before the LP for conditioning. Each plane carries its fit diagnostics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import ConvexHull, QhullError

from agents.lp_small import solve_lp_ge
from splat.terrain import SiteTerrain
from uavrelay.sampling import parse_sample_design

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Plane:
    """f(p) = coef[:-1]·p + coef[-1] (ENU m); an upper or lower bound of its samples, gaps ≥ 0."""

    coef: FloatArray
    upper: bool
    n_samples: int
    max_gap: float
    mean_gap: float
    method: str = "hull"  # how it was fitted: "hull", "lp" (active set), "highs" or "level" (terrain skip)

    @property
    def gradient(self) -> FloatArray:
        """∂f/∂p, (d,)."""
        return self.coef[:-1]

    @property
    def offset(self) -> float:
        """f(0)."""
        return float(self.coef[-1])

    def __call__(self, p: FloatArray) -> FloatArray:
        """Plane value at points p (..., d)."""
        return np.asarray(p, dtype=np.float64) @ self.coef[:-1] + self.coef[-1]


def _hull_equations(a_pts: FloatArray, y: FloatArray) -> FloatArray | None:
    """Facet equations n·(p, y) + off = 0 (outward n) of the hull of (p − centre, y); None if degenerate."""
    d = a_pts.shape[1]
    if a_pts.shape[0] < d + 2 or d > 3:  # hulls in more than 4 dimensions cost more than the LP
        return None
    try:
        return np.asarray(ConvexHull(np.column_stack([a_pts, y])).equations)
    except QhullError:
        return None


def _facet_above_centre(eq: FloatArray | None, d: int) -> FloatArray | None:
    """The LP's optimum by geometry: the upper hull facet lowest at the centre, as [gradient, value].

    The upper hull is the lower envelope of its facets' planes, so the LP's optimal plane is the
    upper facet lowest at the centre. None when there is no upper facet (or no hull).
    """
    if eq is None:
        return None
    up = eq[eq[:, d] > 1e-9]
    if up.shape[0] == 0:
        return None
    at_centre = -up[:, d + 1] / up[:, d]
    k = int(np.argmin(at_centre))
    return np.append(-up[k, :d] / up[k, d], at_centre[k])


def _mirrored(eq: FloatArray | None, d: int) -> FloatArray | None:
    """The hull equations of (p, −y) from those of (p, y): the same facets with the y normal negated."""
    if eq is None:
        return None
    out = eq.copy()
    out[:, d] = -out[:, d]
    return out


def _hull_plane(a_pts: FloatArray, y: FloatArray) -> FloatArray | None:
    """The upper plane of (p − centre, y) from the samples' convex hull (Qhull, in C); None if degenerate."""
    return _facet_above_centre(_hull_equations(a_pts, y), a_pts.shape[1])


def _checked(pts: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Samples as float arrays, checked: points (n, d), values (n,), all finite."""
    pts = np.asarray(pts, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    if pts.ndim != 2 or y.shape != (pts.shape[0],) or pts.shape[0] < 1:
        raise ValueError(f"fit_plane: points {pts.shape} and values {y.shape} do not match")
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(y))):
        raise ValueError("fit_plane: samples must be finite")
    return pts, y


def _fit(
    a: FloatArray,
    centre: FloatArray,
    y: FloatArray,
    upper: bool,
    g: FloatArray | None,
    warm: FloatArray | None,
) -> Plane:
    """The plane from a hull candidate g (centred [gradient, value]), checked, else by the exact LP."""
    n, d = a.shape[0], a.shape[1] - 1
    sign = 1.0 if upper else -1.0
    ys = sign * y  # a lower plane of y is minus the upper plane of −y
    method = "hull"
    if g is None or (a @ g - ys).min() < -1e-7 * (1.0 + np.abs(ys).max()):
        c = np.zeros(d + 1)
        c[-1] = 1.0
        grad0 = np.zeros(d) if warm is None else sign * np.asarray(warm, dtype=np.float64)
        x0 = np.append(grad0, float(np.max(ys - a[:, :d] @ grad0)))  # feasible: lifted to the highest sample
        sol = solve_lp_ge(c, a, ys, x0)
        g, method = sol.x, "highs" if sol.iterations < 0 else "lp"
    gap = np.maximum(a @ g - ys, 0.0)
    g = sign * g
    coef = np.append(g[:-1], g[-1] - g[:-1] @ centre)
    return Plane(
        coef=coef,
        upper=upper,
        n_samples=n,
        max_gap=float(gap.max()),
        mean_gap=float(gap.mean()),
        method=method,
    )


def fit_plane(
    points: FloatArray, values: FloatArray, *, upper: bool = True, warm: FloatArray | None = None
) -> Plane:
    """The plane above (upper) or below (lower) all samples, extreme at their centre; points (n, d).

    Solved as the hull facet above the centre (fast path) and checked against every sample; when the
    samples are degenerate or the check fails, by the LP (active set from a level or warm start).
    """
    pts, y = _checked(points, values)
    centre = pts.mean(axis=0)
    a = np.column_stack([pts - centre, np.ones(pts.shape[0])])
    g = _hull_plane(a[:, :-1], y if upper else -y)
    return _fit(a, centre, y, upper, g, warm)


def fit_plane_pair(
    points: FloatArray,
    values: FloatArray,
    *,
    warm_upper: FloatArray | None = None,
    warm_lower: FloatArray | None = None,
) -> tuple[Plane, Plane]:
    """``fit_plane(upper=True)`` and ``fit_plane(upper=False)`` of the same samples from one hull.

    The convex hull of (p, y) holds both the upper facets (the upper plane's candidates) and the
    lower ones (the upper facets of (p, −y), its mirror image), so one Qhull call serves both fits;
    each candidate is checked against every sample and falls back to the LP exactly as fit_plane.
    """
    pts, y = _checked(points, values)
    d = pts.shape[1]
    centre = pts.mean(axis=0)
    a = np.column_stack([pts - centre, np.ones(pts.shape[0])])
    eq = _hull_equations(a[:, :d], y)
    up = _fit(a, centre, y, True, _facet_above_centre(eq, d), warm_upper)
    low = _fit(a, centre, y, False, _facet_above_centre(_mirrored(eq, d), d), warm_lower)
    return up, low


def halton(n: int, dims: int) -> FloatArray:
    """The first n points of the Halton sequence in [0, 1)^dims (bases 2, 3, 5, 7, 11, 13, 17)."""
    bases = (2, 3, 5, 7, 11, 13, 17)[:dims]
    out = np.empty((n, dims))
    for k, base in enumerate(bases):
        i = np.arange(1, n + 1)
        f = np.ones(n)
        r = np.zeros(n)
        while np.any(i > 0):
            f = f / base
            r = r + f * (i % base)
            i = i // base
        out[:, k] = r
    return out


def unit_samples(design: str) -> FloatArray:
    """Sample layout in the unit cube [0, 1]^3 for a design 'grid:N', 'grid:NX,NY,NZ' or 'halton:N'.

    Grids include the cube's corners; Halton designs add the 8 corners to N interior points. A bad
    design raises ValueError (uavrelay.sampling.parse_sample_design).
    """
    kind, counts = parse_sample_design(design)
    if kind == "grid":
        axes = [np.linspace(0.0, 1.0, c) for c in counts]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    corners = np.stack(np.meshgrid([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], indexing="ij"), -1).reshape(-1, 3)
    return np.concatenate([corners, halton(counts[0], 3)])


def box_samples(lo: FloatArray, hi: FloatArray, unit: FloatArray) -> FloatArray:
    """Map unit-cube samples (n, 3) into the box [lo, hi] (ENU metres)."""
    return lo + unit * (hi - lo)


Window = tuple[int, int, int, int]  # DEM rows r0 … r1 and columns c0 … c1, inclusive


def lattice_window(site: SiteTerrain, lo_xy: FloatArray, hi_xy: FloatArray) -> Window:
    """The DEM rows and columns (clipped to the data) of every cell that meets the ENU xy box."""
    frame, t = site.frame, site.terrain
    cx = np.array([lo_xy[0], hi_xy[0], lo_xy[0], hi_xy[0]])
    cy = np.array([lo_xy[1], lo_xy[1], hi_xy[1], hi_xy[1]])
    lat, lon = frame.to_geodetic(cx, cy)
    r_lo = int(np.floor((lat.min() - t.lat0_deg) * t.ppd))
    r_hi = int(np.ceil((lat.max() - t.lat0_deg) * t.ppd))
    c_lo = int(np.floor((lon.min() - t.lon0_deg) * t.ppd))
    c_hi = int(np.ceil((lon.max() - t.lon0_deg) * t.ppd))
    n_rows, n_cols = t.shape
    return max(r_lo, 0), min(r_hi, n_rows - 1), max(c_lo, 0), min(c_hi, n_cols - 1)


def window_points(site: SiteTerrain, window: Window) -> tuple[FloatArray, FloatArray]:
    """The lattice points of a window: ENU xy (n, 2) and heights (n,), rows outer, columns inner."""
    frame, t = site.frame, site.terrain
    r0, r1, c0, c1 = window
    rr, cc = np.meshgrid(np.arange(r0, r1 + 1), np.arange(c0, c1 + 1), indexing="ij")
    lat_pts = t.lat0_deg + rr.ravel() / t.ppd
    lon_pts = t.lon0_deg + cc.ravel() / t.ppd
    x, y = frame.to_enu(lat_pts, lon_pts)
    return np.column_stack([x, y]), np.asarray(t.heights_m[rr.ravel(), cc.ravel()], dtype=np.float64)


def terrain_samples(site: SiteTerrain, lo_xy: FloatArray, hi_xy: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The DEM lattice points (ENU xy (n, 2), heights (n,)) of every cell that meets the xy box.

    Bilinear terrain inside the box is bounded by these points' heights, so a plane above them is
    above the terrain everywhere in the box.
    """
    return window_points(site, lattice_window(site, lo_xy, hi_xy))


def _level_plane(h: FloatArray) -> Plane:
    """The level plane at the highest lattice point (above all of them)."""
    gap = h.max() - h
    return Plane(
        coef=np.array([0.0, 0.0, float(h.max())]),
        upper=True,
        n_samples=h.size,
        max_gap=float(gap.max()),
        mean_gap=float(gap.mean()),
        method="level",
    )


class TerrainPlanes:
    """terrain_plane for one UAV tick after tick, reusing the last window's points and hull plane.

    A UAV's reachable box often moves less than a DEM cell in a tick: the window of lattice points
    under it is then the same, and so are the points, their hull and the plane (the hull's answer
    depends on the points only; an LP answer, which may depend on the warm start, is not reused).
    """

    def __init__(self, site: SiteTerrain) -> None:
        self.site = site
        self._window: Window | None = None
        self._points: tuple[FloatArray, FloatArray] = (np.zeros((0, 2)), np.zeros(0))
        self._fit: Plane | None = None
        self.reused = 0  # ticks whose window was the previous one's

    def plane(
        self,
        lo_xy: FloatArray,
        hi_xy: FloatArray,
        warm: FloatArray | None = None,
        skip_below_m: float | None = None,
    ) -> Plane:
        """Eq. 8 over the xy box, as terrain_plane."""
        window = lattice_window(self.site, lo_xy, hi_xy)
        if window == self._window:
            self.reused += 1
        else:
            self._window, self._fit = window, None
            self._points = window_points(self.site, window)
        xy, h = self._points
        if skip_below_m is not None and h.max() < skip_below_m:
            return _level_plane(h)
        if self._fit is not None:
            return self._fit
        fit = fit_plane(xy, h, upper=True, warm=warm)
        self._fit = fit if fit.method == "hull" else None
        return fit


def terrain_plane(
    site: SiteTerrain,
    lo_xy: FloatArray,
    hi_xy: FloatArray,
    warm: FloatArray | None = None,
    skip_below_m: float | None = None,
) -> Plane:
    """Eq. 8: the plane above the terrain of the xy box, lowest at the samples' centre.

    With ``skip_below_m``: if every sample is below it (the terrain cannot bind over the horizon),
    the level plane at the highest sample is returned without an LP; it is an upper bound too.
    """
    return TerrainPlanes(site).plane(lo_xy, hi_xy, warm, skip_below_m)
