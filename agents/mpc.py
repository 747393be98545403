"""One UAV's MPC step (P_i, Eqs. 22–27): linearise terrain and path losses, solve the QP, fall back.

``MpcPlanner.step`` is a pure function of its inputs (own state, the links to keep with their other
ends' current positions, the previous result) plus the terrain and the propagation model it was
built with. Per step: the reachable box over the horizon, Ñ samples in it, **one** batched path-loss
call for all kept links, the planes (LPs), then the QP, built once per link layout and updated.

Cost weights (Λ and the exact-penalty ρ): the energy term Σ α‖v_k‖² with α = 0.1/v_max² is at most
0.1 N = 1 over the horizon. Slack weights of λ = 10 per dB² (100 per m² for airspace) and a linear
ρ = 10 per dB (100 per m) make a violation of 0.1 dB cost as much as the whole energy budget, and
the linear term makes the penalty exact: a slack is exactly zero whenever the constraint can be met
with less than ρ of extra cost (with only the paper's quadratic term a small violation always
remains, since its marginal cost 2λq vanishes at q = 0).

If the QP is not solved, or its plan breaks a hard limit by more than 1e-6, the UAV flies the
previous plan shifted one step if that meets the hard limits, else brakes towards hover at the
acceleration limit; the result says which. A solve failure never raises out of ``step``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from agents.planes import Plane, TerrainPlanes, box_samples, fit_plane, fit_plane_pair, unit_samples
from agents.problem import LinkGoal, MpcSettings, UavState
from agents.qp import QpLayout, SubproblemQP
from splat.pathloss import PathLossModel
from splat.terrain import SiteTerrain
from uavrelay.limits import Airspace, UavLimits

FloatArray = NDArray[np.float64]
HARD_TOL = 1e-6


@dataclass(frozen=True)
class MpcResult:
    """A step's outcome: the plan (N steps), the velocity to apply, slacks by name, cost (27), diagnostics."""

    status: str  # "solved" | "fallback_shift" | "fallback_brake"
    positions_enu_m: FloatArray  # (N, 3): p_{t+1} … p_{t+N}
    velocities_mps: FloatArray  # (N, 3): v_t … v_{t+N−1}
    slacks: dict[str, float]
    cost: float  # J_i of (27); nan for a fallback
    qp_status: str
    iterations: int
    solve_ms: float
    timings_ms: dict[str, float] = field(default_factory=dict)
    planes: dict[str, Plane] = field(default_factory=dict)
    message: str = ""

    @property
    def v_apply_mps(self) -> FloatArray:
        """The first velocity of the plan, the one to fly now."""
        return self.velocities_mps[0]

    @property
    def solved(self) -> bool:
        """True if the QP's plan is flown (no fallback)."""
        return self.status == "solved"


def reach_box(
    pos: FloatArray, vel_prev: FloatArray, limits: UavLimits, horizon: int, ts_s: float
) -> tuple[FloatArray, FloatArray]:
    """Per-axis bounds (lo, hi) of every position reachable at steps 1 … N under (3)–(5), ENU m."""
    vb = limits.v_bounds()
    dv = ts_s * np.asarray(limits.accel_mps2, dtype=np.float64)
    k = np.arange(1, horizon + 1)[:, None]
    v_up = np.minimum(vb, vel_prev + k * dv)
    v_dn = np.maximum(-vb, vel_prev - k * dv)
    hi = pos + ts_s * np.cumsum(v_up, axis=0)
    lo = pos + ts_s * np.cumsum(v_dn, axis=0)
    return lo.min(axis=0), hi.max(axis=0)


def unique_rows(pts: FloatArray) -> FloatArray:
    """The distinct rows of pts (n, d), sorted lexicographically: ``np.unique(pts, axis=0)``, faster."""
    order = np.lexsort(pts.T[::-1])
    rows = pts[order]
    keep = np.ones(rows.shape[0], dtype=bool)
    keep[1:] = np.any(rows[1:] != rows[:-1], axis=1)
    return rows[keep]


def hard_violation(vel: FloatArray, vel_prev: FloatArray, limits: UavLimits, ts_s: float) -> float:
    """Largest excess (m/s) of the velocity (3)–(4) and acceleration (5) limits by a plan (N, 3)."""
    over_v = limits.speed_excess_mps(vel)
    steps = np.diff(np.vstack([vel_prev, vel]), axis=0)
    over_a = np.abs(steps) - ts_s * np.asarray(limits.accel_mps2)
    return float(max(over_v, over_a.max(), 0.0))


def brake_plan(vel_prev: FloatArray, limits: UavLimits, horizon: int, ts_s: float) -> FloatArray:
    """Velocities (N, 3) slowing towards hover at the acceleration limit, within the velocity bounds."""
    dv = ts_s * np.asarray(limits.accel_mps2, dtype=np.float64)
    k = np.arange(1, horizon + 1)[:, None]
    mag = np.maximum(np.abs(vel_prev) - k * dv, 0.0)
    return np.clip(np.sign(vel_prev) * mag, -limits.v_bounds(), limits.v_bounds())


class MpcPlanner:
    """Sub-problem P_i of one UAV over a terrain and a propagation model (both pure)."""

    def __init__(
        self,
        limits: UavLimits,
        airspace: Airspace,
        settings: MpcSettings,
        site: SiteTerrain,
        model: PathLossModel,
        clock: Callable[[], float] | None = None,
        cpu_clock: Callable[[], float] | None = None,
    ) -> None:
        self.limits = limits
        self.airspace = airspace
        self.settings = settings
        self.site = site
        self.model = model
        self.clock = clock  # for diagnostics only; None → no timings
        self.cpu_clock = cpu_clock  # CPU seconds of the stepping thread (diagnostics): total_cpu, qp_cpu
        self.unit = unit_samples(settings.samples)
        self.terrain = TerrainPlanes(site)  # reuses the lattice points while the box's window holds
        self._qp: SubproblemQP | None = None
        self._warm: dict[str, FloatArray] = {}
        self.builds = 0

    def _tick(self) -> float:
        """Clock reading in seconds, or 0 without a clock."""
        return self.clock() if self.clock is not None else 0.0

    def _cpu(self) -> float:
        """CPU clock reading in seconds, or 0 without one."""
        return self.cpu_clock() if self.cpu_clock is not None else 0.0

    def qp_for(self, goals: list[LinkGoal], slot: bool = False) -> SubproblemQP:
        """The QP for this link layout: reused while the layout (topology) is unchanged, else rebuilt."""
        layout = QpLayout.of(goals, self.settings.horizon, slot)
        if self._qp is None or self._qp.layout != layout:
            self._qp = SubproblemQP(layout, self.limits, self.airspace, self.settings)
            self.builds += 1
        return self._qp

    def linearise(
        self, state: UavState, goals: list[LinkGoal]
    ) -> tuple[Plane, list[tuple[Plane, Plane | None]], dict[str, float]]:
        """Terrain plane (8) and each link's (upper, lower) loss planes (11) over the reachable box."""
        t0 = self._tick()
        s = self.settings
        pos = np.asarray(state.pos_enu_m, dtype=np.float64)
        lo, hi = reach_box(pos, state.vel_prev_mps, self.limits, s.horizon, s.ts_s)
        pts = box_samples(lo, hi, self.unit)
        ground = self.site.height_nearest_enu(pts[:, 0], pts[:, 1])
        # no samples below the clearance floor (6): the UAV may not fly there, and a sample near the
        # ground behind a ridge (tens of dB more) would lift the upper plane far above the loss where
        # the UAV is, a phantom violation that sends it off its slot
        pts[:, 2] = np.maximum(pts[:, 2], ground + max(self.airspace.clearance_m, 1.0))
        pts = unique_rows(pts)  # lifting to the floor can make samples coincide
        t1 = self._tick()
        losses = self._losses(pts, goals)
        t2 = self._tick()
        # The terrain cannot bind if it stays below the lowest reachable z minus Δh: skip its LP then.
        skip = lo[2] - self.airspace.clearance_m - 1.0
        terrain = self.terrain.plane(lo[:2], hi[:2], warm=self._warm.get("terrain"), skip_below_m=skip)
        planes: list[tuple[Plane, Plane | None]] = []
        warm: dict[str, FloatArray] = {"terrain": terrain.gradient}
        for g, loss in zip(goals, losses, strict=True):
            low: Plane | None = None
            if g.kind == "uav" and s.min_loss_plane == "lower":  # both planes from one hull
                up, low = fit_plane_pair(
                    pts, loss, warm_upper=self._warm.get(g.name), warm_lower=self._warm.get(g.name + "_lo")
                )
                warm[g.name + "_lo"] = low.gradient
            else:
                up = fit_plane(pts, loss, upper=True, warm=self._warm.get(g.name))
                low = up if g.kind == "uav" else None
            warm[g.name] = up.gradient
            planes.append((up, low))
        self._warm = warm  # the next tick's LPs start from these gradients
        t3 = self._tick()
        return (
            terrain,
            planes,
            {"sampling": (t1 - t0) * 1e3, "pathloss": (t2 - t1) * 1e3, "lp": (t3 - t2) * 1e3},
        )

    def _losses(self, pts: FloatArray, goals: list[LinkGoal]) -> list[FloatArray]:
        """Path loss from every sample to each goal's other end, in one batched call."""
        if not goals:
            return []
        n = pts.shape[0]
        tx, rx = [], []
        for g in goals:
            peer = np.broadcast_to(np.asarray(g.peer_pos_enu_m, dtype=np.float64), (n, 3))
            tx.append(pts if g.uav_is_tx else peer)
            rx.append(peer if g.uav_is_tx else pts)
        loss = self.model.loss_db(np.concatenate(tx), np.concatenate(rx))
        return [loss[i * n : (i + 1) * n] for i in range(len(goals))]

    def step(
        self,
        state: UavState,
        goals: list[LinkGoal],
        prev: MpcResult | None = None,
        slot: FloatArray | None = None,
    ) -> MpcResult:
        """Plan from the state for the links to keep (and a slot (3,), ENU m); never raises on failure."""
        t0, c0 = self._tick(), self._cpu()
        terrain, planes, timings = self.linearise(state, goals)
        use_slot = slot is not None and self.settings.slot_weight > 0
        qp = self.qp_for(goals, use_slot)
        pos = np.asarray(state.pos_enu_m, dtype=np.float64)
        v_prev = np.asarray(state.vel_prev_mps, dtype=np.float64)
        G, h_l, h_u = qp.rows(pos, v_prev, terrain, planes, goals, slot if use_slot else None)
        t1, c1 = self._tick(), self._cpu()
        try:
            sol = qp.solve(G, h_l, h_u)
        except (RuntimeError, ValueError) as exc:  # PIQP refusing the data
            sol = None
            error = f"QP error: {exc}"
        t2 = self._tick()
        timings["qp"] = (t2 - t1) * 1e3
        if self.cpu_clock is not None:
            timings["qp_cpu"] = (self._cpu() - c1) * 1e3
        named = {"terrain": terrain} | {g.name: p[0] for g, p in zip(goals, planes, strict=True)}
        n, ts = self.settings.horizon, self.settings.ts_s
        if sol is not None:
            vel = sol.x[: qp.n_v].reshape(n, 3)
            excess = hard_violation(vel, v_prev, self.limits, ts)
            if sol.solved and excess <= HARD_TOL:
                q = sol.x[qp.n_v :]
                cost = float(
                    self.settings.alpha_for(self.limits) * np.sum(vel**2)
                    + 0.5 * q @ (qp.p_diag[qp.n_v :] * q)
                )
                timings |= self._totals(t0, c0)
                return MpcResult(
                    status="solved",
                    positions_enu_m=pos + (qp.lift @ vel.ravel()).reshape(n, 3),
                    velocities_mps=vel,
                    # the slot's "slack" is a pull (metres from the slot), not a violated constraint
                    slacks={s: float(v) for s, v in zip(qp.slacks, q, strict=True) if s != "slot"},
                    cost=cost,
                    qp_status=sol.status,
                    iterations=sol.iterations,
                    solve_ms=sol.solve_s * 1e3,
                    timings_ms=timings,
                    planes=named,
                )
            error = f"QP {sol.status}" + (
                f", hard limits exceeded by {excess:.2e}" if excess > HARD_TOL else ""
            )
        return self._fallback(pos, v_prev, prev, qp, sol, error, timings | self._totals(t0, c0), named)

    def _totals(self, t0: float, c0: float) -> dict[str, float]:
        """The step's wall ("total") and, with a CPU clock, CPU ("total_cpu") milliseconds since t0, c0."""
        out = {"total": (self._tick() - t0) * 1e3}
        if self.cpu_clock is not None:
            out["total_cpu"] = (self._cpu() - c0) * 1e3
        return out

    def _fallback(
        self,
        pos: FloatArray,
        v_prev: FloatArray,
        prev: MpcResult | None,
        qp: SubproblemQP,
        sol: object,
        error: str,
        timings: dict[str, float],
        planes: dict[str, Plane],
    ) -> MpcResult:
        """The previous plan shifted one step if it meets the hard limits, else braking to hover."""
        n, ts = self.settings.horizon, self.settings.ts_s
        status = "fallback_brake"
        vel = brake_plan(v_prev, self.limits, n, ts)
        if prev is not None and prev.velocities_mps.shape == (n, 3):
            shifted = np.vstack([prev.velocities_mps[1:], prev.velocities_mps[-1:]])
            if hard_violation(shifted, v_prev, self.limits, ts) <= HARD_TOL:
                status, vel = "fallback_shift", shifted
        qp_status = getattr(sol, "status", "error")
        return MpcResult(
            status=status,
            positions_enu_m=pos + (qp.lift @ vel.ravel()).reshape(n, 3),
            velocities_mps=vel,
            slacks={},
            cost=float("nan"),
            qp_status=qp_status,
            iterations=int(getattr(sol, "iterations", 0)),
            solve_ms=float(getattr(sol, "solve_s", 0.0)) * 1e3,
            timings_ms=timings,
            planes=planes,
            message=error,
        )
