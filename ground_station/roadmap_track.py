"""Target hop sets of the roadmap planner (docs/planner.md): which candidates reach a target, now and on.

Only the candidate → target losses change while the roadmap's static losses stay: per plan, the
losses from the candidates within a target's range to its position, kept while the target stands
still. With ``two_way`` (``roadmap_target_two_way``, the default) a hop holds when both directions
are within the target's limit less the margin (Longley-Rice is not reciprocal near the ground);
without, when the candidate → target direction is, the one the world and the agents' link goals
take. The world's direction alone admits more end relays, but on the tuning seed of the corpus it
served worse (docs/planner.md item 28; why is not looked into).

A moving target's hop set holds along its track from where it is now (extrapolated from its reports)
to where it will be ``lookahead_s`` on, sampled every ``roadmap_track_step_m`` (``track_points``).
Over rugged ground a target near the ground moves in and out of terrain shadow within tens of
metres, and the model's loss to a fixed relay then jumps by tens of dB between points a few seconds
apart: a set taken at the two ends only lets through end relays whose hop breaks on the way.
Pure but for the loss function it is given.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ground_station.roadmap import target_hops
from ground_station.roadmap_types import TargetHopSet

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
LossFn = Callable[[FloatArray, FloatArray], FloatArray]  # (k, 3), (k, 3) ENU m → (k,) dB
MAX_TRACK_POINTS = 16  # at most this many points of a track are sampled, ends included


def track_points(
    now: FloatArray, ahead: FloatArray, step_m: float, most: int = MAX_TRACK_POINTS
) -> FloatArray:
    """Points (k, 3; ENU m) from `now` to `ahead`, ends included, at most `step_m` apart (and at most
    `most` of them: the step widens on a long track). One point if the two are within 1 m; the two
    ends only if step_m ≤ 0."""
    a, b = np.asarray(now, dtype=np.float64), np.asarray(ahead, dtype=np.float64)
    dist = float(np.linalg.norm(b - a))
    if dist <= 1.0:
        return a[None, :].copy()
    n = 2 if step_m <= 0 else min(max(2, most), 1 + math.ceil(dist / step_m))
    s = np.linspace(0.0, 1.0, n)[:, None]
    return (1.0 - s) * a[None, :] + s * b[None, :]


class TargetColumns:
    """Per target, the candidates whose hop to it holds at the margin (its loss columns, cached)."""

    def __init__(
        self,
        points: FloatArray,
        loss_db: LossFn,
        limits_db: Sequence[float],
        ranges_m: Sequence[float],
        margin_db: float,
        track_step_m: float,
        two_way: bool = True,
    ) -> None:
        """points: the candidates (N, 3; ENU m); limits_db, ranges_m: per target, its hop's loss limit
        and the range beyond which no candidate's hop can hold; margin_db: the hops' margin; two_way:
        a hop holds only if the target → candidate direction does too."""
        self.points = np.asarray(points, dtype=np.float64)
        self.loss_db = loss_db
        self.limits_db = [float(x) for x in limits_db]
        self.ranges_m = [float(x) for x in ranges_m]
        self.margin_db = float(margin_db)
        self.track_step_m = float(track_step_m)
        self.two_way = bool(two_way)
        self._hops: dict[tuple[int, tuple[float, ...]], tuple[IntArray, FloatArray, IntArray]] = {}

    def hops(self, l: int, pos: FloatArray) -> tuple[IntArray, FloatArray]:
        """Candidates whose hop to target l at pos holds at the margin (both ways with ``two_way``), and
        their margins (dB)."""
        idx, margin, _ = self._columns(l, pos)
        return idx, margin

    def _columns(self, l: int, pos: FloatArray) -> tuple[IntArray, FloatArray, IntArray]:
        """hops(l, pos) and the candidates whose candidate → target direction alone holds (cached)."""
        key = (l, tuple(np.round(pos, 0)))
        hit = self._hops.get(key)
        if hit is not None:
            return hit
        pts, lim = self.points, self.limits_db[l] - self.margin_db
        near = np.flatnonzero(np.linalg.norm(pts - pos, axis=1) <= self.ranges_m[l])
        loss = np.zeros(0)
        if near.size:
            loss = np.asarray(self.loss_db(pts[near], np.repeat(pos[None, :], near.size, axis=0)))
        back = np.flatnonzero(loss <= lim)  # the other way only for those that hold one way
        one_way = near[back].astype(np.int64)
        if self.two_way and back.size:
            rev = self.loss_db(np.repeat(pos[None, :], back.size, axis=0), pts[near[back]])
            loss[back] = np.maximum(loss[back], np.asarray(rev))
        ok, margin = target_hops(loss, self.limits_db[l], self.margin_db)
        out = (near[ok].astype(np.int64), margin, one_way)
        mine = [k for k in self._hops if k[0] == l]
        keep = 2 * MAX_TRACK_POINTS + 1  # a moving target keeps its last tracks' columns
        for k in mine[: max(0, len(mine) - keep + 1)]:
            del self._hops[k]
        self._hops[key] = out
        return out

    def hop_set(self, l: int, now: FloatArray, ahead: FloatArray) -> TargetHopSet:
        """Target l's hop set: candidates whose hop holds at every point of its track now → ahead
        (``track_points``), with their smallest margin (dB); the set now if no candidate holds on all.
        ``one_way``: the candidates whose candidate → target hop alone holds at those points (the
        bound's direction; the placement bound's k_l is counted on it)."""
        track = track_points(now, ahead, self.track_step_m)
        at_now = self._columns(l, track[0])
        idx, margin, one = at_now
        for p in track[1:]:
            i1, m1, o1 = self._columns(l, p)
            common, a, b = np.intersect1d(idx, i1, return_indices=True)
            if common.size == 0:
                return TargetHopSet(*at_now)
            idx, margin = common.astype(np.int64), np.minimum(margin[a], m1[b])
            one = np.intersect1d(one, o1).astype(np.int64)
        return TargetHopSet(idx, margin, one)
