"""Seeded random UAV-like links over a terrain, for validation, golden data and benchmarks."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from splat.terrain import SiteTerrain

FloatArray = NDArray[np.float64]


def uav_links(
    site: SiteTerrain,
    n: int,
    seed: int,
    *,
    agl_m: tuple[float, float] = (20.0, 600.0),
    distance_m: tuple[float, float] = (300.0, 8000.0),
    box_enu_m: tuple[float, float, float, float] = (0.0, 8000.0, 0.0, 8000.0),
) -> tuple[FloatArray, FloatArray]:
    """n links (tx, rx), each (n, 3) ENU m, z above MSL; ends in the box, AGL and distance uniform."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = box_enu_m
    tx = np.empty((0, 2))
    rx = np.empty((0, 2))
    while tx.shape[0] < n:
        m = 2 * n
        a = np.column_stack([rng.uniform(x0, x1, m), rng.uniform(y0, y1, m)])
        ang = rng.uniform(0.0, 2.0 * np.pi, m)
        d = rng.uniform(distance_m[0], distance_m[1], m)
        b = a + d[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        ok = (b[:, 0] >= x0) & (b[:, 0] <= x1) & (b[:, 1] >= y0) & (b[:, 1] <= y1)
        tx = np.concatenate([tx, a[ok]])
        rx = np.concatenate([rx, b[ok]])
    tx, rx = tx[:n], rx[:n]
    z_tx = site.height_nearest_enu(tx[:, 0], tx[:, 1]) + rng.uniform(agl_m[0], agl_m[1], n)
    z_rx = site.height_nearest_enu(rx[:, 0], rx[:, 1]) + rng.uniform(agl_m[0], agl_m[1], n)
    return np.column_stack([tx, z_tx]), np.column_stack([rx, z_rx])
