"""The world's UAV physics: p_{t+1} = p_t + T_S v_t (Eqs. 1–2), v_t held to the hard limits (3)–(5).

The world, not the agent, owns where a UAV is. An agent commands a velocity; the world applies the
nearest command its limits allow along the way from the previous velocity — first the acceleration
box |v − v_prev| ≤ T_S Δ (5), componentwise, then the speed set (3)–(4) (square or octagon, and
|v_z| ≤ v̄_z) by the longest step from v_prev towards that point that stays inside the faces it
is beyond by more than ``COMMAND_TOL_MPS``. A command beyond a limit by more than that is a breach,
counted by the metrics, and is held to those faces exactly; one within it is lawful and is flown as
commanded. v_prev is always inside both sets up to that tolerance (it is the last applied velocity,
or hover), so the result is too. (Were the faces a command is beyond by rounding alone counted, a
UAV cruising on a face of the speed set whose lawful command, on that face up to rounding, also
climbed or turned would be held at its previous velocity on all three axes whenever the rounding
put the command 1e-15 m/s beyond the face: the step towards it cut to zero.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavrelay.limits import UavLimits

FloatArray = NDArray[np.float64]
COMMAND_TOL_MPS = 1e-6  # a QP's own rounding (≈ 1e-9) is not a breach


@dataclass(frozen=True)
class AppliedCommand:
    """What the world flies for a command: the velocity (m/s), and the command's excess of each limit."""

    vel_mps: FloatArray
    speed_excess_mps: float  # > 0: the command left the speed set (3)–(4) by this much
    accel_excess_mps2: float  # > 0: the command broke (5) by this much (per-axis, m/s²)
    finite: bool  # False: the command held NaN or infinity (the previous velocity is kept)

    @property
    def breach(self) -> bool:
        """True if the command was beyond a hard limit (or not a number) and was held to it."""
        return not self.finite or max(self.speed_excess_mps, self.accel_excess_mps2) > COMMAND_TOL_MPS


def _faces(limits: UavLimits) -> tuple[FloatArray, FloatArray]:
    """The speed set as A v ≤ b: ± each axis, and ± (v_x ± v_y) for the octagon."""
    vxy, vz = limits.v_xy_bar_mps, limits.vz_bar_mps
    rows = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
    b = [vxy, vxy, vxy, vxy, vz, vz]
    if limits.octagon:
        rows += [[1, 1, 0], [-1, -1, 0], [1, -1, 0], [-1, 1, 0]]
        b += [limits.v_diag_bar_mps] * 4
    return np.asarray(rows, dtype=np.float64), np.asarray(b, dtype=np.float64)


def apply_command(
    vel_cmd_mps: FloatArray, vel_prev_mps: FloatArray, limits: UavLimits, ts_s: float
) -> AppliedCommand:
    """The velocity (3,) m/s the world flies for a commanded one, given the previous applied velocity."""
    cmd = np.asarray(vel_cmd_mps, dtype=np.float64).reshape(3)
    prev = np.asarray(vel_prev_mps, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(cmd)):
        return AppliedCommand(prev.copy(), 0.0, 0.0, finite=False)
    step = ts_s * np.asarray(limits.accel_mps2, dtype=np.float64)
    accel_excess = float(np.max(np.abs(cmd - prev) - step)) / ts_s
    speed_excess = limits.speed_excess_mps(cmd)
    boxed = np.clip(cmd, prev - step, prev + step)
    a, b = _faces(limits)
    d = boxed - prev
    ad = a @ d
    over = a @ boxed - b > COMMAND_TOL_MPS  # the faces the command is beyond, rounding aside
    room = np.maximum(b - a @ prev, 0.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        s_face = np.where(over & (ad > 0.0), room / ad, np.inf)
    s = float(s_face.min(initial=np.inf))
    vel = boxed if s >= 1.0 else prev + s * d  # a lawful command is flown exactly as commanded
    return AppliedCommand(vel, speed_excess, accel_excess, finite=True)
