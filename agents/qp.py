"""The convex QP of sub-problem P_i (Eqs. 2–6, 9, 12, 14, 22–27) on PIQP's dense solver: built once, updated.

Decision vector x = [V (3N), q]: the velocity sequence v_0 … v_{N−1} (component-major per step) and
the slacks. Positions are p_k = p_0 + T_S Σ_{j<k} v_j (2), k = 1 … N. Rows (h_l ≤ G x ≤ h_u):

- acceleration (5): v_0 − v(t−1) and v_{k+1} − v_k within ±T_S Δ (hard);
- airspace (6): x_min − q_x ≤ x_k ≤ x_max + q_x, the same for y, and
  ĥ_terr(p_k) + Δh − q_z ≤ z_k ≤ z̄ + q_z with the terrain plane (7);
- path loss: ĉ(p_k) ≤ c̄ + q for the base (9), targets (14) and UAVs (12), and for UAVs also
  c − q_lo ≤ ĉ_lo(p_k) with 0 ≤ q_lo ≤ 20 dB;
- with a planned slot s (our extension, "chains" planner): |p_N − s| ≤ r + q_slot per axis, a weak
  linear pull of the plan's end towards the slot that the loss constraints outweigh.

Velocity bounds (3)–(4) are variable bounds. The matrix structure depends only on the list of links
(the topology); a tick changes G's plane rows and the bounds, passed to ``DenseSolver.update``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import piqp
from numpy.typing import NDArray

from agents.planes import Plane
from agents.problem import LinkGoal, MpcSettings
from uavrelay.limits import Airspace, UavLimits

FloatArray = NDArray[np.float64]
INF = np.inf


@dataclass(frozen=True)
class QpLayout:
    """Which links the QP holds (their kinds and names), in order; the structure key of a build."""

    horizon: int
    links: tuple[tuple[str, str], ...]  # (kind, name)
    slot: bool = False  # a planned slot pulls the plan's end

    @staticmethod
    def of(links: list[LinkGoal], horizon: int, slot: bool = False) -> QpLayout:
        """Layout for a list of link goals (and a slot); a link named twice is a ValueError."""
        names = [g.name for g in links]
        if len(set(names)) != len(names):
            raise ValueError(f"a link is given twice: {names}")
        return QpLayout(horizon=horizon, links=tuple((g.kind, g.name) for g in links), slot=slot)

    @property
    def slack_names(self) -> list[str]:
        """Slack order: x, y, z, per link its upper slack (and `<name>_lo` for UAV links), then `slot`."""
        names = ["x", "y", "z"]
        for kind, name in self.links:
            names.append(name)
            if kind == "uav":
                names.append(f"{name}_lo")
        if self.slot:
            names.append("slot")
        return names


@dataclass(frozen=True)
class QpSolution:
    """Raw QP outcome: x, PIQP status, iterations and solve seconds (PIQP's own timer)."""

    x: FloatArray
    solved: bool
    status: str
    iterations: int
    solve_s: float


class SubproblemQP:
    """P_i's QP for one layout: constant cost and structure, plane rows refreshed per tick."""

    def __init__(
        self, layout: QpLayout, limits: UavLimits, airspace: Airspace, settings: MpcSettings
    ) -> None:
        self.layout = layout
        self.limits = limits
        self.airspace = airspace
        self.settings = settings
        n = layout.horizon
        self.n_v = 3 * n
        self.slacks = layout.slack_names
        self.n_q = len(self.slacks)
        self.n_x = self.n_v + self.n_q
        t = settings.ts_s
        self.lift = t * np.kron(np.tril(np.ones((n, n))), np.eye(3))  # (3N, 3N): p_k − p_0 rows
        self.lx, self.ly, self.lz = self.lift[0::3], self.lift[1::3], self.lift[2::3]
        step = np.eye(3 * n)
        self.v_sum, self.v_diff = step[0::3] + step[1::3], step[0::3] - step[1::3]  # (N, 3N): v_x ± v_y
        self.v_step = np.eye(self.n_v) - np.eye(self.n_v, k=-3)  # v_k − v_{k−1} rows
        self._const_rows: dict[str, FloatArray] = {}  # G's blocks that depend on the layout only
        self._setup_cost()
        self._setup_bounds()
        self._solver: piqp.DenseSolver | None = None

    def slack_index(self, name: str) -> int:
        """Column of a slack in x."""
        return self.n_v + self.slacks.index(name)

    def _setup_cost(self) -> None:
        """P and c of (27) plus the linear exact-penalty term."""
        w = self.settings.weights
        alpha = self.settings.alpha_for(self.limits)
        st = self.settings

        def weight(s: str, airspace: float, loss: float, slot: float) -> float:
            return airspace if s in ("x", "y", "z") else (slot if s == "slot" else loss)

        quad = np.array([weight(s, w.airspace_quad, w.loss_quad, 0.0) for s in self.slacks])
        lin = np.array([weight(s, w.airspace_lin, w.loss_lin, st.slot_weight) for s in self.slacks])
        self.p_diag = np.concatenate([np.full(self.n_v, 2.0 * alpha), 2.0 * quad])
        self.P = np.asfortranarray(np.diag(self.p_diag))
        self.c = np.concatenate([np.zeros(self.n_v), lin])

    def _setup_bounds(self) -> None:
        """Variable bounds: velocity (3)–(4), q ≥ 0, UAV lower-bound slacks ≤ 20 dB."""
        vb = np.tile(self.limits.v_bounds(), self.layout.horizon)
        q_hi = np.array([self.settings.lower_slack_max_db if s.endswith("_lo") else INF for s in self.slacks])
        self.x_l = np.concatenate([-vb, np.zeros(self.n_q)])
        self.x_u = np.concatenate([vb, q_hi])

    def rows(
        self,
        pos: FloatArray,
        vel_prev: FloatArray,
        terrain: Plane,
        planes: list[tuple[Plane, Plane | None]],
        goals: list[LinkGoal],
        slot: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(G, h_l, h_u) for the current state, terrain plane, (upper, lower) link planes and slot (3,)."""
        n, nv = self.layout.horizon, self.n_v
        a = self.airspace
        dv = self.settings.ts_s * np.asarray(self.limits.accel_mps2, dtype=np.float64)
        blocks: list[FloatArray] = []
        lo: list[FloatArray] = []
        hi: list[FloatArray] = []

        def add(
            coef_v: NDArray[np.floating],
            slack: str | None,
            sign: float,
            l: FloatArray,
            u: FloatArray,
            const: str | None = None,
        ) -> None:
            g = self._const_rows.get(const) if const is not None else None
            if g is None:
                g = np.zeros((coef_v.shape[0], self.n_x))
                g[:, :nv] = coef_v
                if slack is not None:
                    g[:, self.slack_index(slack)] = sign
                if const is not None:  # rows fixed by the layout: built once
                    self._const_rows[const] = g
            blocks.append(g)
            lo.append(l)
            hi.append(u)

        first = np.tile(dv, n)
        add(
            self.v_step,
            None,
            0.0,
            -first + np.concatenate([vel_prev, np.zeros(nv - 3)]),
            first + np.concatenate([vel_prev, np.zeros(nv - 3)]),
            "accel",
        )
        full = np.full(n, INF)
        if self.limits.octagon:  # the octagon's diagonal faces |v_x ± v_y| ≤ √2 S̄ cos(π/8)
            d = np.full(n, self.limits.v_diag_bar_mps)
            add(self.v_sum, None, 0.0, -d, d, "v_sum")
            add(self.v_diff, None, 0.0, -d, d, "v_diff")
        add(self.lx, "x", -1.0, -full, np.full(n, a.x_max_m - pos[0]), "x_max")
        add(self.lx, "x", 1.0, np.full(n, a.x_min_m - pos[0]), full, "x_min")
        add(self.ly, "y", -1.0, -full, np.full(n, a.y_max_m - pos[1]), "y_max")
        add(self.ly, "y", 1.0, np.full(n, a.y_min_m - pos[1]), full, "y_min")
        add(self.lz, "z", -1.0, -full, np.full(n, a.z_max_m - pos[2]), "z_max")
        ga = terrain.gradient
        ground = terrain(pos[:2]) + a.clearance_m - pos[2]
        add(self.lz - ga[0] * self.lx - ga[1] * self.ly, "z", 1.0, np.full(n, ground), full)
        for goal, (up, low) in zip(goals, planes, strict=True):
            g = up.gradient
            add(
                g[0] * self.lx + g[1] * self.ly + g[2] * self.lz,
                goal.name,
                -1.0,
                -full,
                np.full(n, goal.max_loss_db - up(pos)),
            )
            if goal.kind == "uav":
                assert low is not None and goal.min_loss_db is not None
                g = low.gradient
                add(
                    g[0] * self.lx + g[1] * self.ly + g[2] * self.lz,
                    f"{goal.name}_lo",
                    1.0,
                    np.full(n, goal.min_loss_db - low(pos)),
                    full,
                )
        if self.layout.slot:
            if slot is None:
                raise ValueError("this layout holds a slot: give its position")
            r = self.settings.slot_radius_m
            end = self.lift[-3:]  # p_N − p_0, per axis
            off = np.asarray(slot, dtype=np.float64) - pos
            add(end, "slot", -1.0, np.full(3, -INF), off + r, "slot_hi")
            add(end, "slot", 1.0, off - r, np.full(3, INF), "slot_lo")
        return np.asfortranarray(np.vstack(blocks)), np.concatenate(lo), np.concatenate(hi)

    def solve(self, G: FloatArray, h_l: FloatArray, h_u: FloatArray, *, fresh: bool = False) -> QpSolution:
        """Solve with these rows: the first call (or fresh=True) sets PIQP up, later calls update it."""
        if self._solver is None or fresh:
            self._solver = piqp.DenseSolver()
            self._solver.settings.compute_timings = True
            self._solver.setup(self.P, self.c, None, None, G, h_l, h_u, self.x_l, self.x_u)
        else:
            self._solver.update(G=G, h_l=h_l, h_u=h_u)
        status = self._solver.solve()
        res = self._solver.result
        return QpSolution(
            x=np.array(res.x),
            solved=status == piqp.PIQP_SOLVED,
            status=str(status).split(".")[-1],
            iterations=int(res.info.iter),
            solve_s=float(res.info.run_time),
        )
