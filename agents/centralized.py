"""The centralized MPC P_0 (Eqs. 16–21): all UAVs in one QP, the reference for the distributed P_i.

Every UAV keeps its own constraints of P_i (velocity, acceleration, airspace, base and target links),
built by the same SubproblemQP. What P_0 adds is the coupling the distributed sub-problems cannot
see: a UAV–UAV link's loss is approximated by one *joint* plane in both UAVs' predicted positions,
ĉ_ij(p_i, p_j) = b_i·p_i + b_j·p_j + b_0 (an LP with 7 unknowns over samples of both reachable
boxes), with one slack pair per link instead of one per UAV. Cost (21) is the sum of the J_i.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import piqp
from numpy.typing import NDArray
from scipy.linalg import block_diag

from agents.mpc import MpcPlanner, reach_box
from agents.planes import Plane, box_samples, fit_plane, unit_samples
from agents.problem import LinkGoal, UavState
from agents.qp import INF, QpLayout, SubproblemQP

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PairLink:
    """A UAV–UAV link of the topology: tx UAV i, rx UAV j, loss band [min, max] dB."""

    i: int
    j: int
    min_loss_db: float
    max_loss_db: float


@dataclass(frozen=True)
class CentralResult:
    """P_0's outcome: per-UAV velocity plans (N, 3), total cost (21), status and solve time (ms)."""

    velocities_mps: dict[int, FloatArray]
    cost: float
    solved: bool
    status: str
    solve_ms: float
    iterations: int
    pair_slacks: dict[tuple[int, int], tuple[float, float]]


def joint_plane(
    planner_i: MpcPlanner, planner_j: MpcPlanner, si: UavState, sj: UavState, *, upper: bool
) -> Plane:
    """Joint loss plane of link i → j over both reach boxes (6 coordinates + offset)."""
    s = planner_i.settings
    boxes = []
    for pl, st in ((planner_i, si), (planner_j, sj)):
        lo, hi = reach_box(
            np.asarray(st.pos_enu_m), np.asarray(st.vel_prev_mps), pl.limits, s.horizon, s.ts_s
        )
        boxes.append((lo, hi))
    corners = unit_samples("grid:2")
    design = unit_samples(s.samples)
    ci, cj = (box_samples(lo, hi, corners) for lo, hi in boxes)
    di, dj = (box_samples(lo, hi, design) for lo, hi in boxes)
    pi, pj = np.asarray(si.pos_enu_m, float), np.asarray(sj.pos_enu_m, float)
    a = np.concatenate([np.repeat(ci, len(cj), axis=0), di, np.broadcast_to(pi, dj.shape)])
    b = np.concatenate([np.tile(cj, (len(ci), 1)), np.broadcast_to(pj, di.shape), dj])
    loss = planner_i.model.loss_db(a, b)
    return fit_plane(np.column_stack([a, b]), loss, upper=upper)


def solve_centralized(
    planners: dict[int, MpcPlanner],
    states: dict[int, UavState],
    goals: dict[int, list[LinkGoal]],
    pairs: list[PairLink],
) -> CentralResult:
    """Solve P_0 for the UAVs' states: `goals` give base/target links; UAV links come from `pairs`."""
    ids = sorted(planners)
    blocks, rows = [], []
    for u in ids:
        own = [g for g in goals[u] if g.kind != "uav"]
        pl = planners[u]
        terrain, planes, _ = pl.linearise(states[u], own)
        qp = SubproblemQP(QpLayout.of(own, pl.settings.horizon), pl.limits, pl.airspace, pl.settings)
        G, lo, hi = qp.rows(
            np.asarray(states[u].pos_enu_m, float),
            np.asarray(states[u].vel_prev_mps, float),
            terrain,
            planes,
            own,
        )
        blocks.append(qp)
        rows.append((G, lo, hi))
    offsets = np.cumsum([0] + [q.n_x for q in blocks])
    n_ind = int(offsets[-1])
    n_pair = 2 * len(pairs)
    n_x = n_ind + n_pair
    w = planners[ids[0]].settings.weights
    P = block_diag(*[np.diag(q.p_diag) for q in blocks], np.diag(np.full(n_pair, 2.0 * w.loss_quad)))
    c = np.concatenate([*[q.c for q in blocks], np.full(n_pair, w.loss_lin)])
    x_l = np.concatenate([*[q.x_l for q in blocks], np.zeros(n_pair)])
    lower_max = planners[ids[0]].settings.lower_slack_max_db
    x_u = np.concatenate([*[q.x_u for q in blocks], np.tile([INF, lower_max], len(pairs))])
    G_all = [
        np.hstack([np.zeros((g.shape[0], offsets[k])), g, np.zeros((g.shape[0], n_x - offsets[k + 1]))])
        for k, (g, _, _) in enumerate(rows)
    ]
    lo_all = [r[1] for r in rows]
    hi_all = [r[2] for r in rows]
    col = {u: int(offsets[k]) for k, u in enumerate(ids)}
    for m, pr in enumerate(pairs):
        up = joint_plane(planners[pr.i], planners[pr.j], states[pr.i], states[pr.j], upper=True)
        low = joint_plane(planners[pr.i], planners[pr.j], states[pr.i], states[pr.j], upper=False)
        for plane, sign, slack in ((up, -1.0, n_ind + 2 * m), (low, 1.0, n_ind + 2 * m + 1)):
            g = np.zeros((blocks[0].layout.horizon, n_x))
            value0 = plane(np.concatenate([states[pr.i].pos_enu_m, states[pr.j].pos_enu_m]))
            for u, grad in ((pr.i, plane.gradient[:3]), (pr.j, plane.gradient[3:])):
                q = blocks[ids.index(u)]
                g[:, col[u] : col[u] + q.n_v] = grad[0] * q.lx + grad[1] * q.ly + grad[2] * q.lz
            g[:, slack] = sign
            G_all.append(g)
            n = g.shape[0]
            if sign < 0:
                lo_all.append(np.full(n, -INF))
                hi_all.append(np.full(n, pr.max_loss_db - value0))
            else:
                lo_all.append(np.full(n, pr.min_loss_db - value0))
                hi_all.append(np.full(n, INF))
    solver = piqp.DenseSolver()
    solver.settings.compute_timings = True
    solver.setup(
        np.asfortranarray(P),
        c,
        None,
        None,
        np.asfortranarray(np.vstack(G_all)),
        np.concatenate(lo_all),
        np.concatenate(hi_all),
        x_l,
        x_u,
    )
    status = solver.solve()
    x = np.array(solver.result.x)
    vel = {u: x[col[u] : col[u] + blocks[k].n_v].reshape(-1, 3) for k, u in enumerate(ids)}
    cost = float(0.5 * x @ (P.diagonal() * x))
    slacks = {(p.i, p.j): (float(x[n_ind + 2 * m]), float(x[n_ind + 2 * m + 1])) for m, p in enumerate(pairs)}
    return CentralResult(
        velocities_mps=vel,
        cost=cost,
        solved=status == piqp.PIQP_SOLVED,
        status=str(status).split(".")[-1],
        solve_ms=float(solver.result.info.run_time) * 1e3,
        iterations=int(solver.result.info.iter),
        pair_slacks=slacks,
    )
