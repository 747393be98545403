"""Where the roadmap planner's spare UAVs wait (docs/planner.md): ahead of a growing chain, or mid-relays.

A UAV that the plan gives no relay slot (no chain and no second chain needs it) is a spare: it
replaces a lost relay or joins a chain that grows. Without a slot it would stand by in the weakest
target's chain (``agents.standby``), which for a target the plan does not serve (unreachable, or
dropped when the fleet is short) is the hop from the base to that target: kilometres from every
relay it could replace. So when the plan leaves a target unserved, the ground station gives each
spare a lattice candidate near the medoid of the planned relays (the one with the least summed
distance to the others): the flight to a lost relay is then about half the relays' spread at most.
While every target is planned, spares stand by in the weakest chain as before.

A moving target's chain grows when the target leaves its end relay's reach; the new relay then comes
from wherever a spare is, and the chain's UAVs shift towards it. So first, for each moving target
whose chain's end will not reach it two look-aheads on, a spare waits at an extension point: a
candidate with a hop from the chain's end and a hop to the target there (``extension_point``). When
the chain grows, the chain through that point has one new relay, and the spare is at it.
Pure: points in, indices out.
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


def _apart(taken: FloatArray, p: FloatArray, sep_m: float) -> bool:
    """True if point p (3,) is at least sep_m from every taken point (k, 3; ENU m)."""
    return taken.size == 0 or float(np.min(np.linalg.norm(taken - p, axis=1))) >= sep_m


def extension_point(
    candidates: FloatArray,
    from_end: IntArray,
    far_idx: IntArray,
    far_margin_db: FloatArray,
    taken: FloatArray,
    sep_m: float,
) -> int | None:
    """Where a spare waits for a chain about to grow: the candidate index, or None if there is none.

    from_end: candidates with a hop from the chain's end relay (the hop graph's neighbours);
    far_idx, far_margin_db: the target's hop set where it will be (candidates, margins in dB); the
    widest of the candidates in both that is at least `sep_m` from every taken point (k, 3; ENU m).
    """
    pts = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    ok = np.isin(far_idx, from_end)
    idx, margin = np.asarray(far_idx)[ok], np.asarray(far_margin_db)[ok]
    tk = np.asarray(taken, dtype=np.float64).reshape(-1, 3)
    for j in np.argsort(-margin, kind="stable"):
        if _apart(tk, pts[idx[j]], sep_m):
            return int(idx[j])
    return None


def spare_points(
    candidates: FloatArray, planned: IntArray, n: int, sep_m: float, also: IntArray | None = None
) -> IntArray:
    """`n` candidate indices for spares: the nearest to the planned relays' medoid that keep `sep_m`.

    candidates: the lattice (N, 3; ENU m); planned: indices of the candidates the plan's chains use
    (at least one); also: other candidates taken (spares placed already), kept apart from but not
    in the medoid. Each chosen point is at least `sep_m` from every planned point, every point of
    `also` and every other chosen one (two UAVs never share a point); fewer than `n` come back when
    the lattice runs out.
    """
    pts = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    used = np.asarray(planned, dtype=np.int64)
    if n <= 0 or used.size == 0:
        return np.zeros(0, dtype=np.int64)
    centre = pts[used[medoid(pts[used])]]
    more = np.zeros(0, dtype=np.int64) if also is None else np.asarray(also, dtype=np.int64)
    fixed = pts[np.concatenate([used, more])]
    # the candidates apart from every planned and placed point, nearest the medoid first
    d_fixed = np.linalg.norm(pts[:, None, :] - fixed[None, :, :], axis=2).min(axis=1)
    free = np.flatnonzero(d_fixed >= sep_m)
    free = free[np.argsort(np.linalg.norm(pts[free] - centre, axis=1), kind="stable")]
    out: list[int] = []
    for i in free:
        if len(out) == n:
            break
        if _apart(pts[np.asarray(out, dtype=np.int64)], pts[i], sep_m):
            out.append(int(i))
    return np.asarray(out, dtype=np.int64)
