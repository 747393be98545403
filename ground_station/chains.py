"""Look-ahead relay chains (our extension, design.md §5): where relays in series give the targets most margin.

The paper's reconfiguration judges paths at the UAVs' current positions, so a chain of two relays in
series is only chosen once both relays already sit where it pays, and max-flow (34) keeps preferring
parallel one-relay paths that flicker under fading. This module plans instead. A layout is a tree:
``trunk`` relays in series from the base, then per target a branch of k_l relays in series; with no
trunk it is one independent chain per target. The search finds the relay positions ("slots") that
maximise the worst hop's margin (limit − model loss, dB) over every hop of the layout, under the
airspace box, ceiling and terrain clearance (6) and the UAV–UAV lower bound (12).

The search is a pattern search on a soft minimum of the hop margins (a smooth stand-in for the worst
hop) from three starts (straight lines, and lines bent 1 km to either side), or from the layout's
previous plan; it is deterministic, and its loss calls are batched.
Pure: the path loss and the terrain height are callables.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
LossFn = Callable[[FloatArray, FloatArray], FloatArray]  # (n, 3) tx, (n, 3) rx → (n,) dB
HeightFn = Callable[[FloatArray, FloatArray], FloatArray]  # x (n,), y (n,) → terrain height (n,) m

SOFTMIN_DB = 0.3  # temperature of the soft minimum over hop margins
STEPS_M = (800.0, 400.0, 200.0, 100.0, 50.0)  # pattern-search step sizes (horizontal; vertical is half)
WARM_STEPS_M = (200.0, 100.0, 50.0)  # from a previous plan: it is near, search only close by
MAX_MOVES = 12  # improving moves per step size
_MOVES = np.array(
    [
        [dx, dy, dz]
        for dx in (-1, 0, 1)
        for dy in (-1, 0, 1)
        for dz in (-1, 0, 1)
        if (dx, dy, dz) != (0, 0, 0)
    ],
    dtype=np.float64,
)


@dataclass(frozen=True)
class Box:
    """Where a slot may be (ENU m): the airspace shrunk by an inset, and Δh plus an inset above terrain."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    z_max_m: float
    clearance_m: float

    def clip(self, p: FloatArray, height: HeightFn) -> FloatArray:
        """Points (n, 3) moved into the box: x, y clamped, z between terrain + clearance and the ceiling."""
        q = np.array(p, dtype=np.float64, copy=True)
        q[:, 0] = np.clip(q[:, 0], self.x_min_m, self.x_max_m)
        q[:, 1] = np.clip(q[:, 1], self.y_min_m, self.y_max_m)
        floor = np.asarray(height(q[:, 0], q[:, 1]), dtype=np.float64) + self.clearance_m
        q[:, 2] = np.clip(q[:, 2], floor, np.maximum(floor, self.z_max_m))
        return q


@dataclass(frozen=True)
class ChainLimits:
    """Hop limits of a chain (dB): to the base (9), between UAVs (12, upper and lower), to the target (14)."""

    base_db: float
    uav_max_db: float
    uav_min_db: float
    target_db: float


@dataclass(frozen=True)
class Layout:
    """A relay tree: ``trunk`` relays from the base, then ``branches[l]`` relays to target l (series)."""

    trunk: int
    branches: tuple[int, ...]

    @staticmethod
    def own(target: int, k: int, n_targets: int) -> Layout:
        """Target l's own chain of k relays, the other targets without one."""
        return Layout(0, tuple(k if j == target else 0 for j in range(n_targets)))

    @property
    def n_slots(self) -> int:
        """Number of relays (slots) in the layout."""
        return self.trunk + sum(self.branches)

    def chain(self, target: int) -> list[int]:
        """Slot indices of target l's chain, base → target."""
        first = self.trunk + sum(self.branches[:target])
        return list(range(self.trunk)) + list(range(first, first + self.branches[target]))

    def nodes(self, target: int) -> list[int]:
        """Nodes of target l's chain: −1 (base), its slots, −2 − l (the target); [] without a chain."""
        ch = self.chain(target)
        return [-1, *ch, -2 - target] if ch else []

    def hops(self, limits: Sequence[ChainLimits]) -> list[tuple[int, int, float, float | None]]:
        """Distinct hops (a, b, upper dB, lower dB or None) of all chains; node −1 base, −2 − l target l.

        Node i ≥ 0 is slot i. A target whose chain is empty has no hop (the network does not serve it).
        """
        out: dict[tuple[int, int], tuple[int, int, float, float | None]] = {}
        for l, lim in enumerate(limits):
            nodes = self.nodes(l)
            for i, (a, b) in enumerate(itertools.pairwise(nodes)):
                if i == 0:
                    out[(a, b)] = (a, b, lim.base_db, None)
                elif i == len(nodes) - 2:
                    out[(a, b)] = (a, b, lim.target_db, None)
                else:
                    out[(a, b)] = (a, b, lim.uav_max_db, lim.uav_min_db)
        return list(out.values())


@dataclass(frozen=True)
class TreePlan:
    """The slots found for a layout: slots (n, 3) ENU m and each hop's margin (dB), in Layout.hops order."""

    layout: Layout
    slots_enu_m: FloatArray
    hops: tuple[tuple[int, int, float, float | None], ...]
    hop_margin_db: FloatArray

    @property
    def margin_db(self) -> float:
        """The worst hop's margin (dB); +inf without hops."""
        return float(self.hop_margin_db.min()) if self.hop_margin_db.size else float("inf")

    def chain_margins_db(self, target: int) -> FloatArray:
        """Margins (dB) of the hops of target l's chain (empty if it has none)."""
        want = set(itertools.pairwise(self.layout.nodes(target)))
        if not want:
            return np.zeros(0)
        return np.array(
            [m for (a, b, _, _), m in zip(self.hops, self.hop_margin_db, strict=True) if (a, b) in want]
        )


def hop_margins(
    loss: LossFn,
    base: FloatArray,
    targets: FloatArray,
    slots: FloatArray,
    hops: Sequence[tuple[int, int, float, float | None]],
) -> FloatArray:
    """Margins (B, E) dB of the hops for B slot sets (B, n, 3); UAV–UAV hops count their lower bound."""
    b = slots.shape[0]
    if not hops:
        return np.zeros((b, 0))

    def at(node: int) -> FloatArray:
        if node == -1:
            return np.broadcast_to(base, (b, 3))
        if node <= -2:
            return np.broadcast_to(targets[-2 - node], (b, 3))
        return slots[:, node]

    tx = np.stack([at(a) for a, _, _, _ in hops], axis=1).reshape(-1, 3)
    rx = np.stack([at(c) for _, c, _, _ in hops], axis=1).reshape(-1, 3)
    db = np.asarray(loss(tx, rx), dtype=np.float64).reshape(b, len(hops))
    upper = np.array([h[2] for h in hops])
    margin = upper - db
    for j, h in enumerate(hops):
        if h[3] is not None:  # too close is a violation too
            margin[:, j] = np.minimum(margin[:, j], db[:, j] - h[3])
    return margin


def _score(margin: FloatArray) -> FloatArray:
    """Soft minimum (B,) of hop margins (B, h): −τ log Σ exp(−m/τ), a smooth worst hop."""
    z = -margin / SOFTMIN_DB
    top = z.max(axis=1, keepdims=True)
    return -SOFTMIN_DB * (top[:, 0] + np.log(np.exp(z - top).sum(axis=1)))


def _along(a: FloatArray, b: FloatArray, f: FloatArray, off_m: float) -> FloatArray:
    """Points (len(f), 3) at fractions f of a → b, bent off_m sideways (horizontally) mid-way."""
    d = b[:2] - a[:2]
    side = np.array([-d[1], d[0], 0.0]) / max(float(np.linalg.norm(d)), 1e-9)
    return a + f[:, None] * (b - a) + off_m * np.sin(np.pi * f)[:, None] * side


def _starts(
    base: FloatArray, targets: FloatArray, layout: Layout, box: Box, height: HeightFn
) -> list[FloatArray]:
    """Initial slots (n, 3) at the ceiling: trunk towards the targets' centroid, then a branch to each target.

    Three starts: straight lines, and lines bent 1 km to either side.
    """
    served = [l for l in range(len(layout.branches)) if layout.chain(l)]
    centre = targets[served].mean(axis=0)
    longest = max(layout.branches[l] for l in served)
    span = layout.trunk + longest + 1
    out = []
    for off in (0.0, 1000.0, -1000.0):
        pts = [_along(base, centre, np.arange(1, layout.trunk + 1) / span, off)]
        end = pts[0][-1] if layout.trunk else base
        pts += [
            _along(end, targets[l], np.arange(1, k + 1) / (k + 1), off) for l, k in enumerate(layout.branches)
        ]
        s = np.concatenate(pts).reshape(-1, 3)
        s[:, 2] = box.z_max_m
        out.append(box.clip(s, height))
    return out


def plan_layout(
    loss: LossFn,
    height: HeightFn,
    base: FloatArray,
    targets: FloatArray,
    layout: Layout,
    limits: Sequence[ChainLimits],
    box: Box,
    init: FloatArray | None = None,
) -> TreePlan:
    """The slots of a layout whose worst hop (over every chain) keeps the most margin (dB).

    base (3,), targets (L, 3) ENU m; init (n, 3): a previous plan, the only start then (a warm
    search, with small steps).
    """
    base = np.asarray(base, dtype=np.float64)
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    hops = layout.hops(limits)
    n = layout.n_slots
    if n == 0:
        slots = np.zeros((0, 3))
        return TreePlan(layout, slots, tuple(hops), hop_margins(loss, base, targets, slots[None], hops)[0])
    steps: tuple[float, ...] = STEPS_M
    if init is not None and np.shape(init) == (n, 3):
        starts, steps = [box.clip(np.asarray(init, dtype=np.float64), height)], WARM_STEPS_M
    else:
        starts = _starts(base, targets, layout, box, height)
    nm = len(_MOVES)
    best: tuple[float, FloatArray, FloatArray] | None = None
    for s in starts:
        cur = s.copy()
        cur_score = float(_score(hop_margins(loss, base, targets, cur[None], hops))[0])
        for step in steps:
            scale = np.array([step, step, step / 2.0])
            for _ in range(MAX_MOVES):
                cand = np.repeat(cur[None], n * nm, axis=0)  # every single-slot move, one batch
                for i in range(n):
                    cand[i * nm : (i + 1) * nm, i] = box.clip(cur[i] + _MOVES * scale, height)
                sc = _score(hop_margins(loss, base, targets, cand, hops))
                j = int(np.argmax(sc))
                if sc[j] <= cur_score + 1e-6:
                    break
                cur, cur_score = cand[j], float(sc[j])
        m = hop_margins(loss, base, targets, cur[None], hops)[0]
        if best is None or float(m.min()) > best[0] + 1e-9:
            best = (float(m.min()), cur, m)
    assert best is not None
    return TreePlan(layout, best[1], tuple(hops), best[2])
