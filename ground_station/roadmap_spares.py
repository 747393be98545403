"""Where the roadmap planner's spare UAVs wait (docs/planner.md): ahead of a growing chain, or mid-relays.

A UAV that the plan gives no relay slot (no chain and no second chain needs it) is a spare: it
replaces a lost relay or joins a chain that grows. Without a slot it would stand by in the weakest
target's chain (``agents.standby``), which for a target the plan does not serve (unreachable, or
dropped when the fleet is short) is the hop from the base to that target: kilometres from every
relay it could replace. So when the plan leaves a target unserved, the ground station gives the
spares lattice candidates spread over the primary chains' relays (``spare_points``: greedy
k-centre, the farthest relay's nearest spare as near as can be): one spare waits at the relays'
centre, more split them. While every target is planned, the second chains' relays count as covering
too (their UAVs are the nearest repair of the relays near them), so spares wait by the relays no
second chain is near (``repair_waits``; ``roadmap_spare_cover`` off: they stand by in the weakest chain).

A moving target's chain grows or turns when the target leaves its end relay's reach; its new relays
then come from wherever spares are, and the chain's UAVs shift towards them. So first, for each
moving target whose chain's end will not reach it two look-aheads on, a spare waits at an extension
point: a candidate with a hop from the chain's end and a hop to the target there
(``extension_point``); where there is none, spares wait at the new relays of the chain the target
will need there (``future_waits``, on ``RoadmapCore.future_chain``), the farthest from its chain
now first.
Pure: points in, indices out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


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


def future_waits(
    candidates: FloatArray,
    future: Sequence[int],
    chain: Sequence[int],
    taken: FloatArray,
    sep_m: float,
    n: int,
) -> list[int]:
    """Up to n of a moving target's next chain's new relays for spares to wait at (candidate indices).

    future: the chain it will need (``RoadmapCore.future_chain``); chain: its chain now. The relays
    of `future` not in `chain`, at least `sep_m` from every taken point (k, 3; ENU m) and from each
    other, farthest from the chain's relays first: the UAVs of the chain now fill the nearer ones by a
    short shift when the chain changes, a spare already at a far one spares the longest flight.
    """
    pts = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    mine = set(chain)  # a chain in the plan: at least one relay
    new = [int(c) for c in future if c not in mine]
    here = pts[np.asarray(list(chain), dtype=np.int64)]
    far = [float(np.min(np.linalg.norm(here - pts[c], axis=1))) for c in new]
    tk = np.asarray(taken, dtype=np.float64).reshape(-1, 3)
    out: list[int] = []
    for j in sorted(range(len(new)), key=lambda j: -far[j]):
        if len(out) >= n:
            break
        if _apart(tk, pts[new[j]], sep_m):
            out.append(new[j])
            tk = np.vstack([tk, pts[new[j]][None, :]])
    return out


def spare_points(
    candidates: FloatArray,
    planned: IntArray,
    n: int,
    sep_m: float,
    also: IntArray | None = None,
    cover: IntArray | None = None,
) -> IntArray:
    """`n` candidate indices for spares, spread so that every covered relay has a spare near it.

    candidates: the lattice (N, 3; ENU m); planned: indices of the candidates the plan's chains use
    (at least one); cover: those whose loss a spare must repair (default: all planned, e.g. only the
    primary chains' when second chains back the others up); also: other candidates taken (spares
    placed already), kept apart from and counted as covering. Greedy k-centre: each spare in turn
    takes the free point that makes the farthest covered relay's nearest spare nearest (ties: the
    least summed distance), so one spare waits at the relays' centre (minimax, the flight to the
    farthest relay halved at best) and more split the relays among them. Each chosen point is at least
    `sep_m` from every planned point, every point of `also` and every other chosen one (two UAVs never
    share a point); fewer than `n` come back when the lattice runs out.
    """
    pts = np.asarray(candidates, dtype=np.float64).reshape(-1, 3)
    used = np.asarray(planned, dtype=np.int64)
    if n <= 0 or used.size == 0:
        return np.zeros(0, dtype=np.int64)
    more = np.zeros(0, dtype=np.int64) if also is None else np.asarray(also, dtype=np.int64)
    targets = pts[used if cover is None or len(cover) == 0 else np.asarray(cover, dtype=np.int64)]
    fixed = pts[np.concatenate([used, more])]
    d_fixed = cKDTree(fixed).query(pts)[0]  # no (N, K, 3) array of candidates × fixed points
    free = np.flatnonzero(d_fixed >= sep_m)
    d = cdist(pts[free], targets)  # (F, R)
    near = cdist(targets, pts[more]).min(axis=1) if more.size else np.full(len(targets), np.inf)
    ok = np.ones(len(free), dtype=bool)
    out: list[int] = []
    while len(out) < n and ok.any():
        reach = np.minimum(d, near[None, :])
        worst, total = reach.max(axis=1), reach.sum(axis=1)
        worst[~ok] = np.inf
        best = np.flatnonzero(worst == worst.min())
        j = int(best[np.argmin(total[best])])
        out.append(int(free[j]))
        near = reach[j]
        ok &= np.linalg.norm(pts[free] - pts[free[j]], axis=1) >= sep_m
    return np.asarray(out, dtype=np.int64)


def repair_waits(
    candidates: FloatArray,
    chains: Sequence[Sequence[Sequence[int]]],
    nodes: Sequence[int],
    waits: Sequence[int],
    n: int,
    sep_m: float,
) -> list[int]:
    """Up to n candidates where spares wait to repair a primary chain's loss (``spare_points``).

    chains: per target, its chains (primary first; none: not planned); nodes: every relay of the plan;
    waits: points spares wait at already (counted as covering). With a target not planned, spread
    over the primary relays. With every target planned, a second chain's UAVs are the nearest
    repair of the relays near them (the assignment gives a primary gap the nearest UAV, a second
    chain's too), so they count as covering like the waits: the spares go where a primary relay is
    farthest from both (islands_se_m20: by the one target whose chain no second chain is near).
    """
    primary = np.asarray([c for cs in chains if cs for c in cs[0]], dtype=np.int64)
    unplanned = any(not cs for cs in chains)
    second = [] if unplanned else [c for cs in chains for ch in cs[1:] for c in ch]
    more = spare_points(
        candidates, np.asarray(list(nodes), dtype=np.int64), n, sep_m,
        np.asarray(list(waits) + second, dtype=np.int64), primary,
    )  # fmt: skip
    return [int(c) for c in more]
