"""Plain-data inputs of a UAV's MPC sub-problem P_i (Eqs. 2–6, 9, 12, 14, 22–27): limits, airspace, links."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from uavrelay.limits import UavLimits
from uavrelay.scenario import Scenario

FloatArray = NDArray[np.float64]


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


SLOT_RADIUS_M = 25.0  # the slot box's half-side by default
ROADMAP_SLOT_RADIUS_M = 0.25  # ... under the "roadmap" planner, whose slots hold at their lattice point


def slot_radius_m(scn: Scenario) -> float:
    """The slot box's half-side (m): mpc.slot_radius_m, else 25 m (0.25 m under the "roadmap" planner)."""
    if scn.mpc.slot_radius_m is not None:
        return scn.mpc.slot_radius_m
    return ROADMAP_SLOT_RADIUS_M if scn.reconfiguration.planner == "roadmap" else SLOT_RADIUS_M


def mpc_settings(scn: Scenario) -> MpcSettings:
    """A scenario's MPC settings ([mpc] table), with T_S = clock.tick_s."""
    m = scn.mpc
    return MpcSettings(
        horizon=m.horizon,
        ts_s=scn.clock.tick_s,
        alpha=m.alpha,
        samples=m.samples,
        min_loss_plane=m.min_loss_plane,
        lower_slack_max_db=m.lower_slack_max_db,
        slot_weight=m.slot_weight,
        slot_radius_m=slot_radius_m(scn),
    )
