"""Where the roadmap planner's spare UAVs wait (docs/planner.md): near the middle of the relays in use.

A UAV that the plan gives no relay slot (no chain and no second chain needs it) is a spare: it
replaces a lost relay or joins a chain that grows. Without a slot it would stand by in the weakest
target's chain (``agents.standby``), which for a target the plan does not serve (unreachable, or
dropped when the fleet is short) is the hop from the base to that target: kilometres from every
relay it could replace. So when the plan leaves a target unserved, the ground station gives each
spare a lattice candidate near the medoid of the planned relays (the one with the least summed
distance to the others): the flight to a lost relay is then about half the relays' spread at most.
While every target is planned, spares stand by in the weakest chain as before. Pure: points in,
indices out.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def medoid(points: FloatArray) -> int:
    """Index of the point (n, 3; ENU m) with the least summed distance to all the others (n ≥ 1)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        raise ValueError("medoid of no points")
    d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
    return int(np.argmin(d.sum(axis=1)))


def spare_points(candidates: FloatArray, planned: IntArray, n: int, sep_m: float) -> IntArray:
    """`n` candidate indices for spares: the nearest to the planned relays' medoid that keep `sep_m`.

    candidates: the lattice (N, 3; ENU m); planned: indices of the candidates the plan's chains use
    (at least one). Each chosen point is at least `sep_m` from every planned point and every other
    chosen one (two UAVs never share a point); fewer than `n` come back when the lattice runs out.
    """
    pts = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    used = np.asarray(planned, dtype=np.int64)
    if n <= 0 or used.size == 0:
        return np.zeros(0, dtype=np.int64)
    centre = pts[used[medoid(pts[used])]]
    order = np.argsort(np.linalg.norm(pts - centre, axis=1), kind="stable")
    taken = [pts[i] for i in used]
    out: list[int] = []
    for i in order:
        if len(out) == n:
            break
        if np.min(np.linalg.norm(np.asarray(taken) - pts[i], axis=1)) >= sep_m:
            out.append(int(i))
            taken.append(pts[i])
    return np.asarray(out, dtype=np.int64)
