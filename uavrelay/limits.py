"""Limits and link facts every process shares: a UAV's hard limits (3)–(5), the airspace (6), hop limits.

Part of the shared contract: the scenario builds these, the agents' MPC, the world's metrics and the
ground station's planners read them. Pure: numpy only, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class UavLimits:
    """Hard limits of one UAV: max horizontal speed S̄ (3), vertical v̄_z (4), acceleration Δ (5).

    The horizontal speed set is a polygon inside the circle |v_xy| ≤ S̄: the paper's square
    |v_x|, |v_y| ≤ S̄/√2 (3), or (``octagon``, our extension) the regular octagon with its vertices on
    the circle, |v_x|, |v_y| ≤ S̄ cos(π/8) and |v_x ± v_y| ≤ √2 S̄ cos(π/8). Along an axis the square
    allows 0.71 S̄, the octagon 0.92 S̄; both allow S̄ at most.
    """

    s_bar_mps: float
    vz_bar_mps: float
    accel_mps2: tuple[float, float, float] = (1.0, 1.0, 1.0)
    octagon: bool = False

    @property
    def v_xy_bar_mps(self) -> float:
        """Per-axis horizontal bound: √(S̄²/2) (3), or S̄ cos(π/8) for the octagon."""
        return self.s_bar_mps * math.cos(math.pi / 8) if self.octagon else math.sqrt(self.s_bar_mps**2 / 2.0)

    @property
    def v_diag_bar_mps(self) -> float:
        """Bound on |v_x ± v_y|: √2 S̄ cos(π/8) for the octagon; the square's 2 v̄ (implied by (3))."""
        return math.sqrt(2.0) * self.v_xy_bar_mps if self.octagon else 2.0 * self.v_xy_bar_mps

    def speed_excess_mps(self, vel: FloatArray) -> float:
        """Largest excess (m/s, ≤ 0 within) of velocities (..., 3) over the speed set (3)–(4), per face."""
        v = np.asarray(vel, dtype=np.float64).reshape(-1, 3)
        axes = np.abs(v) - self.v_bounds()
        diag = np.abs(np.stack([v[:, 0] + v[:, 1], v[:, 0] - v[:, 1]], axis=1)) - self.v_diag_bar_mps
        return float(max(axes.max(initial=-np.inf), (diag / math.sqrt(2.0)).max(initial=-np.inf)))

    def horizontal_time_s(self, dx_m: float, dy_m: float) -> float:
        """Shortest time (s) to fly (dx, dy) horizontally at the speed set's bounds (no acceleration)."""
        t = max(abs(dx_m), abs(dy_m)) / self.v_xy_bar_mps
        return max(t, (abs(dx_m) + abs(dy_m)) / self.v_diag_bar_mps)

    def flight_time_s(self, d_enu_m: Sequence[float] | FloatArray) -> float:
        """Least time (s) in which any flight from rest under (3)–(5) can cover the displacement d (3,) m,
        terrain ignored: the straight-flight bound of first service.

        The climb: from rest at Δ_z up to v̄_z. The horizontal leg, length d_h along the unit u: its average
        velocity lies in the speed set (convex), so it takes ≥ d_h / r(u), r the set's reach along u; and the
        velocity's component along u grows at most at the acceleration box's support along u and stays
        under the speed set's support h(u). A leg of length d at speed ≤ v and acceleration ≤ a from rest
        takes d/v + v/(2a), or √(2d/a) if it never reaches v (no braking at the end). The slower of the two
        legs decides. Along an axis this is the straight flight's time; elsewhere up to ~5 % below it.
        The world's integrator (x ← x + τ v, v updated first) may arrive up to half a tick τ sooner.
        """
        d = np.abs(np.asarray(d_enu_m, dtype=np.float64).reshape(3))
        a = [float(x) for x in self.accel_mps2]
        horizontal = 0.0
        dh = float(math.hypot(d[0], d[1]))
        if dh > 0.0:
            ux, uy = float(d[0]) / dh, float(d[1]) / dh
            c = self.v_xy_bar_mps
            e = min(self.v_diag_bar_mps - c, c)  # the set's vertices (c, e), (e, c) in this quadrant
            reach = min(c / max(ux, uy), self.v_diag_bar_mps / (ux + uy))
            support = max(c * ux + e * uy, e * ux + c * uy)
            horizontal = max(dh / reach, _leg_time_s(dh, support, a[0] * ux + a[1] * uy))
        return max(horizontal, _leg_time_s(float(d[2]), self.vz_bar_mps, a[2]))

    @property
    def v_max_mps(self) -> float:
        """Total maximum speed √(S̄² + v̄_z²)."""
        return math.sqrt(self.s_bar_mps**2 + self.vz_bar_mps**2)

    def v_bounds(self) -> FloatArray:
        """Per-axis velocity bound (3,) m/s."""
        return np.array([self.v_xy_bar_mps, self.v_xy_bar_mps, self.vz_bar_mps])


def _leg_time_s(d_m: float, v_mps: float, a_mps2: float) -> float:
    """Least time (s) to cover d_m from rest at speed ≤ v_mps and acceleration ≤ a_mps2."""
    if d_m <= 0.0:
        return 0.0
    if d_m >= v_mps**2 / (2.0 * a_mps2):
        return d_m / v_mps + v_mps / (2.0 * a_mps2)
    return math.sqrt(2.0 * d_m / a_mps2)


@dataclass(frozen=True)
class Airspace:
    """Box and anti-grounding limits (6): x, y bounds, ceiling z̄ and safety height Δh above terrain (m)."""

    x_min_m: float = 500.0
    x_max_m: float = 5800.0
    y_min_m: float = 1250.0
    y_max_m: float = 5500.0
    z_max_m: float = 600.0
    clearance_m: float = 100.0


def link_name(a: str, b: str) -> str:
    """Order-free link name of two nodes ('base|uav3')."""
    return "|".join(sorted((a, b)))


@dataclass(frozen=True)
class HopLimits:
    """Loss limits (dB) of the hops of a chain: to the base, between UAVs, to each target."""

    base_max_db: float
    uav_max_db: float
    target_max_db: tuple[float, ...]

    def of(self, kind: str, target: int) -> float:
        """The limit (dB) of a hop of kind "base" | "uav" | "target" in a chain to target index `target`."""
        return {"base": self.base_max_db, "uav": self.uav_max_db}.get(kind, self.target_max_db[target])


def chain_hops(path: list[int], target: int) -> list[tuple[str, str, str]]:
    """Hops (a, b, kind) of the chain base → uav… → target (UAV ids, target index)."""
    nodes = ["base", *(f"uav{u}" for u in path), f"target{target}"]
    kinds = ["base"] + ["uav"] * (len(path) - 1) + ["target"]
    return [(nodes[i], nodes[i + 1], kinds[i]) for i in range(len(nodes) - 1)]


def chain_holds(path: Sequence[int], target: int, loss: Mapping[str, float], limits: HopLimits) -> bool:
    """True if every hop of the chain has a loss (dB, by link name) within its limit (a missing one fails)."""
    hops = chain_hops(list(path), target)
    return all(loss.get(link_name(a, b), np.inf) <= limits.of(kind, target) for a, b, kind in hops)


def chain_margins_db(
    path: Sequence[int],
    target: int,
    node_pos: Mapping[str, np.ndarray],
    limits: HopLimits,
    loss_db: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> np.ndarray:
    """Each hop's limit minus its loss_db((n, 3) tx, (n, 3) rx) at the nodes' positions (ENU m), in dB."""
    hops = chain_hops(list(path), target)
    tx = np.array([node_pos[a] for a, _, _ in hops])
    rx = np.array([node_pos[b] for _, b, _ in hops])
    return np.array([limits.of(kind, target) for _, _, kind in hops]) - loss_db(tx, rx)
