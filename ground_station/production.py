"""Exact, scalable reconfiguration: one max-flow per target, then (34)–(35) over UAV-disjoint sets (Remark 2).

Step 4: the best over every orientation graph H_r^l equals the max-flow of the graph with both directed
edges per UAV pair (opposite flows on a pair cancel, leaving a flow that one orientation carries; every
orientation graph is a subgraph), so one max-flow per target gives the reference's value exactly, at
any M.
Step 6: the reference picks, per target, a subset of the paths of one decomposition; the flow of such a
subset is a feasible flow of the target's graph restricted to the UAVs it uses, and the UAV sets are
disjoint across targets (35). Production maximises (34) over *every* such family — disjoint UAV sets
S_l and any feasible flow of graph l on S_l. Up to EXACT_MAX_UAVS UAVs a MILP (scipy/HiGHS) does it,
certified to a relative gap of MIP_REL_GAP (a node budget keeps the time bounded without a clock; a
run that hits it says so), so its (34) is never below the reference's. Beyond, the MILP's root alone
takes seconds (measured: 2–4 s at M = 32, L = 4) and its bound does not move from the LP relaxation,
so the local search of ground_station.search decides (exact max-flows, a deterministic evaluation
budget); its topologies say "not proved", and `lp_bound` gives the LP relaxation's bound to measure
the gap. Ties: after the combination each target's flow is raised to the max-flow of its UAV set
wherever (34) stays the same.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from ground_station.flows import PathFlow, cancel_opposite, decompose, max_flow, objective, tolerance
from ground_station.reference import TargetFlow
from ground_station.search import search_assign

MIP_REL_GAP = 1e-9
EXACT_MAX_UAVS = 10  # the MILP decides up to this many UAVs; the local search beyond
TIE_FLOW = 1e-6  # weight of the total flow next to (34): breaks its ties only


def target_max_flow(cap: np.ndarray) -> TargetFlow:
    """Step 4 for one target: max-flow of the graph with both orientations, opposite flows cancelled."""
    tol = tolerance(cap)
    v, f = max_flow(cap)
    f = cancel_opposite(f)
    return TargetFlow(max(v, 0.0), f, decompose(f, tol))


def _milp_assign(
    cap: np.ndarray, max_nodes: int, relax: bool = False
) -> tuple[list[np.ndarray], np.ndarray, bool]:
    """(34)–(35) as a MILP: per-target UAV sets (bool (M,) each) and target flow values (L,)."""
    n_t, k, _ = cap.shape
    m = k - 2
    edges = [np.nonzero(c > 0) for c in cap]
    n_e = [e[0].size for e in edges]
    off = np.concatenate([[0], np.cumsum(n_e)]).astype(int)
    n_g = int(off[-1])
    ix = n_g  # x_{l,i} at ix + l*m + i
    i_f = ix + n_t * m
    pairs = [(a, b) for a in range(n_t) for b in range(a + 1, n_t)]
    i_d = i_f + n_t
    n_var = i_d + len(pairs)
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    lo: list[np.ndarray] = []
    hi: list[np.ndarray] = []
    r0 = 0

    def add(r: np.ndarray, c: np.ndarray, v: np.ndarray, n_rows: int, lb: float, ub: float) -> None:
        nonlocal r0
        rows.append(r + r0)
        cols.append(c)
        vals.append(v)
        lo.append(np.full(n_rows, lb))
        hi.append(np.full(n_rows, ub))
        r0 += n_rows

    for l, (src, dst) in enumerate(edges):
        g = np.arange(off[l], off[l + 1])
        uav_in, uav_out = (dst >= 1) & (dst <= m), (src >= 1) & (src <= m)
        # conservation at UAV nodes: in − out = 0
        add(
            np.concatenate([dst[uav_in] - 1, src[uav_out] - 1]),
            np.concatenate([g[uav_in], g[uav_out]]),
            np.concatenate([np.ones(uav_in.sum()), -np.ones(uav_out.sum())]),
            m,
            0.0,
            0.0,
        )
        # f_l − out(base) = 0
        b_out = src == 0
        add(
            np.zeros(b_out.sum() + 1, dtype=int),
            np.concatenate([g[b_out], [i_f + l]]),
            np.concatenate([-np.ones(b_out.sum()), [1.0]]),
            1,
            0.0,
            0.0,
        )
        # throughput: in(i) − B_{l,i} x_{l,i} ≤ 0, B = min(in-capacity, out-capacity) of node i
        c = cap[l]
        big = np.minimum(c[:, 1 : m + 1].sum(axis=0), c[1 : m + 1, :].sum(axis=1))
        add(
            np.concatenate([dst[uav_in] - 1, np.arange(m)]),
            np.concatenate([g[uav_in], ix + l * m + np.arange(m)]),
            np.concatenate([np.ones(uav_in.sum()), -big]),
            m,
            -np.inf,
            0.0,
        )
        # edge coupling: g_e ≤ h_e x_{l,i} for each UAV end i of edge e (a tighter relaxation)
        for ends, sel in ((src, uav_out), (dst, uav_in)):
            n_sel = int(sel.sum())
            rr = np.arange(n_sel)
            add(
                np.concatenate([rr, rr]),
                np.concatenate([g[sel], ix + l * m + ends[sel] - 1]),
                np.concatenate([np.ones(n_sel), -c[src[sel], dst[sel]]]),
                n_sel,
                -np.inf,
                0.0,
            )
    # each UAV serves at most one target (35)
    add(np.tile(np.arange(m), n_t), ix + np.arange(n_t * m), np.ones(n_t * m), m, -np.inf, 1.0)
    # d_ab ≥ |f_a − f_b|
    for p, (a, b) in enumerate(pairs):
        for s in (1.0, -1.0):
            add(
                np.zeros(3, dtype=int),
                np.array([i_d + p, i_f + a, i_f + b]),
                np.array([1.0, -s, s]),
                1,
                0.0,
                np.inf,
            )
    a_mat = sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(r0, n_var)
    )
    base_c = LinearConstraint(a_mat, np.concatenate(lo), np.concatenate(hi))
    ub = np.full(n_var, np.inf)
    ub[:n_g] = np.concatenate([cap[l][edges[l]] for l in range(n_t)]) if n_g else []
    ub[ix:i_f] = 1.0
    bounds = Bounds(np.zeros(n_var), ub)
    integrality = np.zeros(n_var)
    integrality[ix:i_f] = 1
    j_vec = np.zeros(n_var)
    j_vec[i_f:i_d] = 1.0 + TIE_FLOW  # ties of (34): the larger total flow (a joining UAV then gets a role)
    j_vec[i_d:] = -1.0
    if relax:  # the LP relaxation: its optimum bounds (34) from above
        integrality[:] = 0
    opts = {"mip_rel_gap": MIP_REL_GAP, "presolve": True, "node_limit": max_nodes}
    res = milp(-j_vec, constraints=[base_c], bounds=bounds, integrality=integrality, options=opts)
    if res.x is None:  # pragma: no cover - the problem is always feasible (all zero)
        raise RuntimeError(f"topology MILP failed: {res.message}")
    x = res.x
    exact = res.status == 0
    sets = [x[ix + l * m : ix + (l + 1) * m] > 0.5 for l in range(n_t)]
    return sets, np.maximum(x[i_f:i_d], 0.0), exact


def lp_bound(cap: np.ndarray) -> float:
    """Upper bound on (34) over UAV-disjoint families: the LP relaxation of the MILP (dB of flow)."""
    n_t = cap.shape[0]
    if n_t < 2 or cap.shape[1] <= 2:
        return objective([target_max_flow(c).value for c in cap])
    _, fvals, _ = _milp_assign(cap, 1, relax=True)
    return objective(fvals)


def production_combine(
    cap: np.ndarray, max_nodes: int = 200, exact_max_uavs: int = EXACT_MAX_UAVS
) -> tuple[list[list[PathFlow]], bool]:
    """Step 6 on capacities cap (L, K, K): chosen paths per target, and whether (34) is proved optimal.

    Up to exact_max_uavs UAVs the MILP decides (HiGHS proves the optimum); beyond, the local search of
    ground_station.search (greedy and bisection starts, exact max-flows). Then each target's flow is
    raised to the max-flow of its UAV set where that keeps (34).
    """
    n_t, k, _ = cap.shape
    m = k - 2
    if n_t == 0 or m == 0:
        return [[] for _ in range(n_t)], True
    if n_t == 1:
        return [list(target_max_flow(cap[0]).paths)], True
    if m <= exact_max_uavs:
        sets, fvals, exact = _milp_assign(cap, max_nodes)
    else:
        found = search_assign(cap)
        sets, exact = list(found.sets), found.proved
        fvals = np.full(n_t, found.flows_db.min())  # (34) = L·min: throttled to the weakest
    full = np.zeros(n_t)
    raw: list[np.ndarray] = []
    for l in range(n_t):
        nodes = (np.nonzero(sets[l])[0] + 1).tolist()
        v, f = max_flow(cap[l], nodes) if nodes else (0.0, np.zeros((k, k)))
        full[l] = v
        raw.append(cancel_opposite(f))
    want = np.minimum(fvals, full)
    for l in range(n_t):  # un-throttle where (34) allows it
        trial = want.copy()
        trial[l] = full[l]
        if objective(trial) >= objective(want) - tolerance(cap):
            want = trial
    chosen: list[list[PathFlow]] = []
    for l in range(n_t):
        tol = tolerance(cap[l])
        if want[l] <= tol:
            chosen.append([])
            continue
        chosen.append(decompose(raw[l] * min(1.0, want[l] / full[l]), tol))
    return chosen, exact
