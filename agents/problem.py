"""Plain-data inputs of a UAV's MPC sub-problem P_i (Eqs. 2–6, 9, 12, 14, 22–27): limits, airspace, links."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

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

    @property
    def v_max_mps(self) -> float:
        """Total maximum speed √(S̄² + v̄_z²)."""
        return math.sqrt(self.s_bar_mps**2 + self.vz_bar_mps**2)

    def v_bounds(self) -> FloatArray:
        """Per-axis velocity bound (3,) m/s."""
        return np.array([self.v_xy_bar_mps, self.v_xy_bar_mps, self.vz_bar_mps])


@dataclass(frozen=True)
class Airspace:
    """Box and anti-grounding limits (6): x, y bounds, ceiling z̄ and safety height Δh above terrain (m)."""

    x_min_m: float = 500.0
    x_max_m: float = 5800.0
    y_min_m: float = 1250.0
    y_max_m: float = 5500.0
    z_max_m: float = 600.0
    clearance_m: float = 100.0


@dataclass(frozen=True)
class LinkGoal:
    """A link UAV i must keep: to the base (9), a UAV (12) or a target (14), with its loss limits in dB.

    ``peer_pos_enu_m`` is the other end, held at its current position over the horizon. ``uav_is_tx``
    says which end transmits (the propagation profile runs tx → rx).
    """

    kind: str  # "base" | "uav" | "target"
    peer: int
    peer_pos_enu_m: FloatArray
    max_loss_db: float
    min_loss_db: float | None = None
    uav_is_tx: bool = True

    def __post_init__(self) -> None:
        if self.kind not in ("base", "uav", "target"):
            raise ValueError(f"link kind must be base, uav or target, not {self.kind!r}")
        if (self.min_loss_db is not None) != (self.kind == "uav"):
            raise ValueError("min_loss_db is given for UAV–UAV links only (Eq. 12)")

    @property
    def name(self) -> str:
        """Slack name: base, uav<j>, target<l>."""
        return "base" if self.kind == "base" else f"{self.kind}{self.peer}"


@dataclass(frozen=True)
class SlackWeights:
    """Λ of (27) (quadratic, per unit²) and an exact-penalty linear term ρ (per unit); see agents/mpc.py."""

    airspace_quad: float = 100.0  # per m²
    airspace_lin: float = 100.0  # per m
    loss_quad: float = 10.0  # per dB²
    loss_lin: float = 10.0  # per dB


@dataclass(frozen=True)
class MpcSettings:
    """MPC tuning: horizon N, sample period T_S, α override, slack weights, plane samples and options."""

    horizon: int = 10
    ts_s: float = 1.0
    alpha: float | None = None  # default 0.1 / v_max² (paper)
    weights: SlackWeights = field(default_factory=SlackWeights)
    samples: str = "halton:12"  # Ñ = 20 samples over the reachable box (planes.unit_samples; bench mpc)
    min_loss_plane: str = (
        "lower"  # plane for the UAV–UAV lower bound: "lower" (conservative) or "upper" (paper)
    )
    lower_slack_max_db: float = 20.0  # bound on the UAV–UAV lower-bound slack (paper: 20 dB)
    slot_weight: float = 0.02  # cost per m of the plan's end outside its slot's box (agents/qp.py)
    slot_radius_m: float = 25.0  # half-side of the slot's box (m)

    def alpha_for(self, limits: UavLimits) -> float:
        """α_i = 0.1 / v_max,i² unless overridden."""
        return self.alpha if self.alpha is not None else 0.1 / limits.v_max_mps**2


@dataclass(frozen=True)
class UavState:
    """Own position (ENU m, z above MSL) and the previously applied velocity (m/s)."""

    pos_enu_m: FloatArray
    vel_prev_mps: FloatArray
