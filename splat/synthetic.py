"""Deterministic synthetic coastal terrain for the paper's scenarios (design.md §9), integer metres."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from splat.errors import TerrainError
from splat.geo import EnuFrame
from splat.terrain import Terrain

FloatArray = npt.NDArray[np.float64]

DEFAULT_ORIGIN = (63.40, 10.40)  # (lat_deg, lon_deg) of the scenarios' ENU origin (Trondheim region)

BASE_ENU_M = (6000.0, 1000.0)
UAV_START_CENTRE_ENU_M = (5625.0, 1625.0)
COAST_MEAN_Y_M = 5740.0  # coastline y = COAST_MEAN_Y_M ± 130 m; everything north of it is sea (height 0)
COAST_RAMP_M = 700.0  # land rises from 0 at the shore to full height this far inland
MAIN_HILL_BOX_M = (1000.0, 4800.0, 2400.0, 4500.0)  # x_min, x_max, y_min, y_max of main hill centres
PEAK_RANGE_M = (420.0, 445.0)  # the highest point (inside the UAV airspace) is drawn from this range


def _smoothstep(t: FloatArray) -> FloatArray:
    """Cubic smoothstep of t clipped to [0, 1]."""
    u = np.clip(t, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _gaussians(x: FloatArray, y: FloatArray, params: FloatArray) -> FloatArray:
    """Sum of isotropic Gaussian hills; params rows (cx_m, cy_m, sigma_m, amp_m)."""
    out = np.zeros_like(x)
    for cx, cy, sigma, amp in params:
        out += amp * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2.0 * sigma * sigma))
    return out


def lattice_box(
    frame: EnuFrame, ppd: int, extent_enu_m: tuple[float, float, float, float]
) -> tuple[int, int, int, int]:
    """Global lattice index box (row_lo, row_hi, col_lo, col_hi) whose lat/lon box covers the ENU box."""
    x_min, x_max, y_min, y_max = extent_enu_m
    s = np.linspace(0.0, 1.0, 257)
    ex = np.concatenate(
        [
            x_min + (x_max - x_min) * s,
            np.full_like(s, x_max),
            x_max - (x_max - x_min) * s,
            np.full_like(s, x_min),
        ]
    )
    ey = np.concatenate(
        [
            np.full_like(s, y_min),
            y_min + (y_max - y_min) * s,
            np.full_like(s, y_max),
            y_max - (y_max - y_min) * s,
        ]
    )
    lat, lon = frame.to_geodetic(ex, ey)
    return (
        math.floor(float(lat.min()) * ppd) - 1,
        math.ceil(float(lat.max()) * ppd) + 1,
        math.floor(float(lon.min()) * ppd) - 1,
        math.ceil(float(lon.max()) * ppd) + 1,
    )


def synthetic_terrain(
    frame: EnuFrame,
    seed: int = 1,
    *,
    ppd: int = 1200,
    extent_enu_m: tuple[float, float, float, float] = (-3000.0, 11000.0, -3000.0, 11000.0),
) -> Terrain:
    """Seeded coastal terrain (integer m MSL) on the lattice covering ENU box (x_min, x_max, y_min, y_max) m.

    Sea (exactly 0) north of a wavy coastline at y ≈ 5610–5870 m; Gaussian hills peaking at 420–445 m
    inside the UAV airspace; land of about 65–105 m around the base (6000, 1000) and the UAV start box.
    The same seed gives an identical array.
    """
    if isinstance(ppd, bool) or int(ppd) != ppd or ppd <= 0:
        raise TerrainError(f"synthetic:{seed}: ppd must be a positive integer, got {ppd!r}")
    x_min, x_max, y_min, y_max = (float(v) for v in extent_enu_m)
    if not (x_max > x_min and y_max > y_min) or max(map(abs, (x_min, x_max, y_min, y_max))) > 100_000.0:
        raise TerrainError(f"synthetic:{seed}: bad ENU extent {extent_enu_m} (need min < max, within 100 km)")
    rng = np.random.default_rng(seed)
    r_lo, r_hi, c_lo, c_hi = lattice_box(frame, ppd, (x_min, x_max, y_min, y_max))
    lat = np.arange(r_lo, r_hi + 1, dtype=np.float64) / ppd
    lon = np.arange(c_lo, c_hi + 1, dtype=np.float64) / ppd
    x, y = frame.to_enu(lat[:, None], lon[None, :])

    # coastline: two sinusoids, |deviation| <= 130 m
    a1, a2 = rng.uniform(60.0, 90.0), rng.uniform(20.0, 40.0)
    l1, l2 = rng.uniform(3000.0, 5000.0), rng.uniform(1200.0, 2000.0)
    p1, p2 = rng.uniform(0.0, 2.0 * np.pi, size=2)
    coast_y = COAST_MEAN_Y_M + a1 * np.sin(2 * np.pi * x / l1 + p1) + a2 * np.sin(2 * np.pi * x / l2 + p2)
    sea = y >= coast_y
    ramp = _smoothstep((coast_y - y) / COAST_RAMP_M)

    # background land level 85 m with mild low-frequency noise (|noise| <= 20 m)
    n_waves = 4
    amps = rng.uniform(0.5, 1.0, n_waves)
    amps *= 20.0 / amps.sum()
    wavelengths = rng.uniform(2500.0, 7000.0, n_waves)
    angles = rng.uniform(0.0, 2.0 * np.pi, n_waves)
    phases = rng.uniform(0.0, 2.0 * np.pi, n_waves)
    background = np.full_like(x, 85.0)
    for amp, lam, ang, ph in zip(amps, wavelengths, angles, phases, strict=True):
        k = 2.0 * np.pi / lam
        background += amp * np.sin(k * (np.cos(ang) * x + np.sin(ang) * y) + ph)

    # hills: main ones in the airspace (scaled below), low secondary ones in the east and south-east
    n_main = int(rng.integers(4, 7))
    bx0, bx1, by0, by1 = MAIN_HILL_BOX_M
    main = np.column_stack(
        [
            rng.uniform(bx0, bx1, n_main),
            rng.uniform(by0, by1, n_main),
            rng.uniform(400.0, 900.0, n_main),
            rng.uniform(150.0, 320.0, n_main),
        ]
    )
    main[0, 3] = 320.0  # one dominant hill
    n_sec = 2
    secondary = np.column_stack(
        [
            rng.uniform(7000.0, 10000.0, n_sec),
            rng.uniform(-2000.0, 4500.0, n_sec),
            rng.uniform(600.0, 1200.0, n_sec),
            rng.uniform(60.0, 140.0, n_sec),
        ]
    )
    # keep the base and the UAV start box low: hills fade out around them
    d_base2 = (x - BASE_ENU_M[0]) ** 2 + (y - BASE_ENU_M[1]) ** 2
    d_start2 = (x - UAV_START_CENTRE_ENU_M[0]) ** 2 + (y - UAV_START_CENTRE_ENU_M[1]) ** 2
    mask = (1.0 - np.exp(-d_base2 / (2.0 * 700.0**2))) * (1.0 - np.exp(-d_start2 / (2.0 * 500.0**2)))
    fixed = ramp * (background + mask * _gaussians(x, y, secondary))
    scaled = ramp * mask * _gaussians(x, y, main)

    # scale the main hills so the highest point is exactly the drawn peak (bisection on a convex max)
    peak_m = float(rng.uniform(*PEAK_RANGE_M))
    lo, hi = 0.0, peak_m / float(scaled.max())
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if float(np.max(fixed + mid * scaled)) < peak_m:
            lo = mid
        else:
            hi = mid
    heights = np.rint(np.maximum(fixed + hi * scaled, 0.0))
    heights[sea] = 0.0
    return Terrain(heights, r_lo / ppd, c_lo / ppd, ppd, f"synthetic:{seed}")


def relief_terrain(
    frame: EnuFrame,
    seed: int,
    *,
    ppd: int = 1200,
    extent_enu_m: tuple[float, float, float, float] = (-1000.0, 9000.0, -1000.0, 9000.0),
) -> Terrain:
    """Seeded mountain relief (integer m MSL, ≥ 0) on the lattice covering the ENU box, for validation.

    Three ridge systems (sinusoids of 1.5–4 km wavelength, 120–260 m amplitude each) run in directions
    a third of a turn apart, so the relief varies east–west as much as north–south, plus four to six
    Gaussian peaks and basins of ±150–400 m: ridges and valleys several hundred metres high over a
    base level of 500 m. Anywhere on Earth (the frame's origin); the same seed gives an identical array.
    """
    if isinstance(ppd, bool) or int(ppd) != ppd or ppd <= 0:
        raise TerrainError(f"relief:{seed}: ppd must be a positive integer, got {ppd!r}")
    rng = np.random.default_rng(seed)
    r_lo, r_hi, c_lo, c_hi = lattice_box(frame, ppd, extent_enu_m)
    lat = np.arange(r_lo, r_hi + 1, dtype=np.float64) / ppd
    lon = np.arange(c_lo, c_hi + 1, dtype=np.float64) / ppd
    x, y = frame.to_enu(lat[:, None], lon[None, :])
    heights = np.full_like(x, 500.0)
    first = rng.uniform(0.0, np.pi)
    for i in range(3):
        ang = first + i * np.pi / 3.0 + rng.uniform(-0.2, 0.2)
        k = 2.0 * np.pi / rng.uniform(1500.0, 4000.0)
        amp, phase = rng.uniform(120.0, 260.0), rng.uniform(0.0, 2.0 * np.pi)
        heights += amp * np.sin(k * (np.cos(ang) * x + np.sin(ang) * y) + phase)
    x0, x1, y0, y1 = extent_enu_m
    n_peaks = int(rng.integers(4, 7))
    peaks = np.column_stack(
        [
            rng.uniform(x0, x1, n_peaks),
            rng.uniform(y0, y1, n_peaks),
            rng.uniform(500.0, 1200.0, n_peaks),
            rng.uniform(150.0, 400.0, n_peaks) * rng.choice([-1.0, 1.0], n_peaks),
        ]
    )
    heights += _gaussians(x, y, peaks)
    return Terrain(np.rint(np.maximum(heights, 0.0)), r_lo / ppd, c_lo / ppd, ppd, f"relief:{seed}")


def synthetic_bounds(
    frame: EnuFrame,
    *,
    ppd: int = 1200,
    extent_enu_m: tuple[float, float, float, float] = (-3000.0, 11000.0, -3000.0, 11000.0),
) -> tuple[float, float, float, float]:
    """(lat_min, lat_max, lon_min, lon_max) of synthetic_terrain's lattice for these arguments."""
    r_lo, r_hi, c_lo, c_hi = lattice_box(frame, ppd, extent_enu_m)
    return (r_lo / ppd, r_hi / ppd, c_lo / ppd, c_hi / ppd)
