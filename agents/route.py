"""Where a UAV aims on its way to its slot: the slot itself, or a waypoint around terrain it cannot cross.

The MPC pulls the plan's end straight towards the slot (agents/qp.py); where the straight line crosses
terrain higher than the ceiling z̄ minus the safety height Δh (6), the anti-grounding constraint holds
the UAV against the slope and it never arrives. Then the UAV aims at a waypoint instead: the farthest
point of a shortest route over flyable ground that it can reach in a straight line.

Pure: heights come from a function ``height(x_m, y_m) -> m`` (ENU, vectorised), no clock, no I/O.

- A point is *flyable* where ground + Δh + ``margin_m`` ≤ z̄.
- The route: Dijkstra on a grid of ``cell_m`` over the box spanned by the UAV and the slot (``pad_m``
  around it, inside the airspace; the whole airspace if none there), 8-connected, flyable cells
  only, the cells next to unflyable ones dropped too when that still joins the two ends (keeps the
  route off the ridge's edge).
- The aim: the last route node with a straight flyable line from the UAV (the line sampled every
  ``SAMPLE_M``), at least the route's second node, at the slot's height, or higher where the ground
  under it asks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from uavrelay.limits import Airspace

FloatArray = NDArray[np.float64]
HeightFn = Callable[[FloatArray, FloatArray], FloatArray]

CELL_M = 100.0  # the route grid's cell
PAD_M = 2500.0  # the grid reaches this far beyond the box of the UAV and its slot
MARGIN_M = 10.0  # flyable: ground + Δh + this ≤ z̄
SAMPLE_M = 10.0  # a straight line's terrain is read this often
REROUTE_S = 20.0  # a route is searched again after this long (the UAV may have drifted off it)


def lines_clear(
    a: FloatArray, ends: FloatArray, height: HeightFn, air: Airspace, margin_m: float = MARGIN_M
) -> NDArray[np.bool_]:
    """Per end (n, ≥2): True if the straight horizontal line a → end stays over flyable ground, or no
    higher than the ground under a (where the UAV already is). One call of `height` for all lines."""
    ends = np.atleast_2d(np.asarray(ends, dtype=np.float64))[:, :2]
    lengths = np.hypot(ends[:, 0] - a[0], ends[:, 1] - a[1])
    counts = np.maximum(2, np.ceil(lengths / SAMPLE_M).astype(np.int64) + 1)
    line = np.repeat(np.arange(len(ends)), counts)
    s = np.concatenate([np.linspace(0.0, 1.0, int(c)) for c in counts]) if len(ends) else np.zeros(0)
    x = a[0] + s * (ends[line, 0] - a[0])
    y = a[1] + s * (ends[line, 1] - a[1])
    ground = np.asarray(height(np.append(x, a[0]), np.append(y, a[1])), dtype=np.float64)
    floor = air.z_max_m - air.clearance_m
    top = max(floor - margin_m, min(float(ground[-1]), floor))
    bad = np.zeros(len(ends), dtype=bool)
    np.logical_or.at(bad, line, ground[:-1] > top)
    return ~bad


def line_clear(
    a: FloatArray, b: FloatArray, height: HeightFn, air: Airspace, margin_m: float = MARGIN_M
) -> bool:
    """``lines_clear`` for one line a → b."""
    return bool(lines_clear(a, np.asarray(b)[None, :], height, air, margin_m)[0])


def grid_route(
    start: FloatArray,
    goal: FloatArray,
    height: HeightFn,
    air: Airspace,
    cell_m: float = CELL_M,
    pad_m: float = PAD_M,
    margin_m: float = MARGIN_M,
) -> FloatArray | None:
    """A shortest flyable route start → goal as grid points (n, 2) ENU m, the goal last; None if none.

    Searched within pad_m of the two ends' box, then, if none there, over the whole airspace. The
    start's and goal's own cells count as flyable (the UAV is there; the slot was planned there).
    """
    near = _grid_route(start, goal, height, air, cell_m, pad_m, margin_m)
    if near is not None:
        return near
    return _grid_route(start, goal, height, air, cell_m, np.inf, margin_m)


def _grid_route(
    start: FloatArray,
    goal: FloatArray,
    height: HeightFn,
    air: Airspace,
    cell_m: float,
    pad_m: float,
    margin_m: float,
) -> FloatArray | None:
    """``grid_route`` within pad_m of the ends' box (inside the airspace)."""
    origin = np.array([air.x_min_m, air.y_min_m])
    lo = np.maximum(np.minimum(start[:2], goal[:2]) - pad_m, origin)
    lo = origin + np.floor((lo - origin) / cell_m) * cell_m  # cells on one lattice, wherever the UAV is
    hi = np.minimum(np.maximum(start[:2], goal[:2]) + pad_m, [air.x_max_m, air.y_max_m])
    if np.any(hi <= lo):
        return None
    xs = np.arange(lo[0], hi[0] + cell_m, cell_m)
    ys = np.arange(lo[1], hi[1] + cell_m, cell_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    ground = np.asarray(height(gx.ravel(), gy.ravel()), dtype=np.float64).reshape(gx.shape)
    ok = ground + air.clearance_m + margin_m <= air.z_max_m
    ends = np.rint((np.stack([start[:2], goal[:2]]) - lo) / cell_m)
    ends = np.clip(ends, 0, [len(xs) - 1, len(ys) - 1]).astype(np.int64)
    s, g = (int(ends[0, 0]), int(ends[0, 1])), (int(ends[1, 0]), int(ends[1, 1]))
    inner = ok & ~binary_dilation(~ok, structure=np.ones((3, 3), dtype=bool))
    for mask in (inner, ok):
        free = mask.copy()
        free[s], free[g] = True, True
        path = _shortest(free, s, g)
        if path is not None:
            pts = np.column_stack([xs[path[:, 0]], ys[path[:, 1]]])
            pts[-1] = goal[:2]
            return pts
    return None


def _shortest(free: NDArray[np.bool_], s: tuple[int, int], g: tuple[int, int]) -> NDArray[np.int64] | None:
    """Grid cells (n, 2) of a shortest 8-connected path s → g over free cells; None if unreachable."""
    nx, ny = free.shape
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        a, b = _pair(idx, dx, dy)
        both = free.ravel()[a] & free.ravel()[b]
        rows.append(a[both])
        cols.append(b[both])
        w.append(np.full(int(both.sum()), float(np.hypot(dx, dy))))
    r, c, d = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix(
        (np.concatenate([d, d]), (np.concatenate([r, c]), np.concatenate([c, r]))), (nx * ny,) * 2
    )
    src, dst = int(idx[s]), int(idx[g])
    dist, pred = dijkstra(graph.tocsr(), indices=src, return_predecessors=True)
    if not np.isfinite(dist[dst]):
        return None
    out = [dst]
    while out[-1] != src:
        out.append(int(pred[out[-1]]))
    flat = np.array(out[::-1], dtype=np.int64)
    return np.column_stack([flat // ny, flat % ny])


def _pair(idx: NDArray[np.int64], dx: int, dy: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Flat indices of every cell pair (i, j) – (i + dx, j + dy) inside the grid."""
    nx, ny = idx.shape
    i0, i1 = max(0, -dx), nx - max(0, dx)
    j0, j1 = max(0, -dy), ny - max(0, dy)
    a = idx[i0:i1, j0:j1]
    b = idx[i0 + dx : i1 + dx, j0 + dy : j1 + dy]
    return a.ravel(), b.ravel()


@dataclass
class Router:
    """A UAV's aim towards its slot, its route kept between ticks (searched again on a new slot or
    after ``REROUTE_S``). A clear line to the slot is checked again every ``REROUTE_S``, a blocked
    one every call."""

    height: HeightFn
    air: Airspace
    _slot: FloatArray | None = None
    _route: FloatArray | None = None
    _found_t_s: float = -np.inf
    _checked_t_s: float = -np.inf
    _blocked: bool = False
    routes: int = 0  # searches made

    def aim(self, pos: FloatArray, slot: FloatArray | None, t_s: float) -> FloatArray | None:
        """The point (3,) ENU m to pull the plan's end to: the slot, or a waypoint on the route to it."""
        if slot is None:
            self._slot = None
            return None
        slot = np.asarray(slot, dtype=np.float64)
        new = self._slot is None or not np.allclose(slot, self._slot, atol=1.0)
        if new:
            self._slot, self._route = slot, None
        if new or self._blocked or t_s - self._checked_t_s >= REROUTE_S:  # clear lines: now and then
            self._blocked = not line_clear(pos, slot, self.height, self.air)
            self._checked_t_s = t_s
        if not self._blocked:
            return slot
        if self._route is None or t_s - self._found_t_s >= REROUTE_S:
            self._route, self._found_t_s = grid_route(pos, slot, self.height, self.air), t_s
            self.routes += 1
        if self._route is None:
            return slot
        route = self._route
        seen = np.flatnonzero(lines_clear(pos, route, self.height, self.air))
        i = int(seen[-1]) if seen.size else 0
        # at the route's first cell and nothing beyond in sight: its next cell (the grid holds that step)
        return self._at_height(route[max(i, 1)] if len(route) > 1 else route[0], slot)

    def _at_height(self, p: FloatArray, slot: FloatArray) -> FloatArray:
        """A route point at the slot's height, raised to clear the ground under it (≤ z̄)."""
        floor = float(self.height(np.array([p[0]]), np.array([p[1]]))[0]) + self.air.clearance_m + MARGIN_M
        return np.array([p[0], p[1], min(max(float(slot[2]), floor), self.air.z_max_m - 1.0)])
