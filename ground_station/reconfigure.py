"""The reconfiguration entry point (Sec. 3.3, steps 2–7): capacities, best combination, ε switching, Ψ/φ/ξ.

Rules shared by both algorithms (documented choices where the paper is silent):

- Targets whose max-flow is 0 (no chain reaches them: +inf losses) are unserved and left out of (34).
- Priority rule when (35) cannot be met: if the optimum of (34)–(35) leaves a target in play without
  flow (no UAV-disjoint family serves them all), the lowest-priority target in play is dropped and the
  combination re-solved, until every remaining target gets flow. Each dropped target is then served, in
  priority order and if ``relax``, by the widest path of its own step-4 max-flow whose last UAV talks to
  no other target (ξ_i is single-valued), sharing relays with other targets (Path.shared = True).
- Step 7: with a current topology, each target's current paths are re-evaluated at the current
  capacities (max-flow on the edges they use); a target switches to the best paths when their flow
  beats that by more than ε, or when one of its UAVs is lost, or when the best paths use a UAV idle
  in the current topology and carry more flow at all (ε guards against role churn; an idle UAV's
  role takes nothing from another target). A kept target whose UAVs a switching
  target needs switches too (repeated until no conflict). Without a current topology every target
  takes the best paths (initialisation).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ground_station.capacity import MARGIN_OFFSET_DB, capacities
from ground_station.flows import (
    PathFlow,
    cancel_opposite,
    decompose,
    max_flow,
    objective,
    path_edges,
    tolerance,
)
from ground_station.model import LossTable, Path, Topology
from ground_station.production import production_combine, target_max_flow
from ground_station.reference import best_graph_flow, reference_combine

ALGORITHMS = ("production", "reference")


def _best(
    cap: np.ndarray, algorithm: str, order: list[int], absent: bool, max_nodes: int
) -> tuple[list[np.ndarray], list[list[PathFlow]], list[list[PathFlow]], float, list[int], bool]:
    """Steps 3–6 with the priority rule: step-4 flows, step-4 paths, chosen paths, (34), dropped, exact."""
    n_t = cap.shape[0]
    tol = tolerance(cap)
    steps = [best_graph_flow(c, absent) if algorithm == "reference" else target_max_flow(c) for c in cap]
    active = [l for l in order if steps[l].value > tol]
    dropped: list[int] = []
    chosen: list[list[PathFlow]] = [[] for _ in range(n_t)]
    exact = True
    while active:
        if algorithm == "reference":
            picked = reference_combine([steps[l] for l in active])
        else:
            picked, exact = production_combine(cap[active], max_nodes)
        totals = [sum(v for _, v in p) for p in picked]
        if len(active) == 1 or min(totals) > tol:
            for l, p in zip(active, picked, strict=True):
                chosen[l] = p
            break
        dropped.append(active.pop())
    j = objective([sum(v for _, v in chosen[l]) for l in active]) if active else 0.0
    return [s.edges for s in steps], [s.paths for s in steps], chosen, j, dropped, exact


def _reevaluate(
    cap_l: np.ndarray, paths: Sequence[Path], index: dict[int, int]
) -> tuple[float, list[PathFlow]]:
    """Max-flow (and its paths) of a current topology's edges at the current capacities of one target."""
    k = cap_l.shape[0]
    mask = np.zeros_like(cap_l, dtype=bool)
    for p in paths:
        for a, b in path_edges([index[u] + 1 for u in p.uavs], k):
            mask[a, b] = True
    if not mask.any():
        return 0.0, []
    v, f = max_flow(np.where(mask, cap_l, 0.0))
    return v, decompose(cancel_opposite(f), tolerance(cap_l))


def _assemble(
    final: Sequence[Sequence[PathFlow]],
    shared: Sequence[Sequence[bool]],
    order: Sequence[int],
    ids: tuple[int, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[tuple[Path, ...], ...]]:
    """Ψ (L, M, M), φ (M,), ξ (M,) and the Path records (UAV ids) of chosen paths (node indices 1..M)."""
    m, n_t = len(ids), len(final)
    psi = np.zeros((n_t, m, m), dtype=np.int8)
    phi = np.zeros(m, dtype=np.int8)
    xi = np.zeros(m, dtype=np.int64)
    for l in order:
        for p, _ in final[l]:
            phi[p[0] - 1] = 1
            for a, b in itertools.pairwise(p):
                psi[l, a - 1, b - 1] = 1
            if xi[p[-1] - 1] == 0:
                xi[p[-1] - 1] = m + l + 1
    paths = tuple(
        tuple(Path(tuple(ids[u - 1] for u in p), float(v), sh) for (p, v), sh in zip(fl, sl, strict=True))
        for fl, sl in zip(final, shared, strict=True)
    )
    return psi, phi, xi, paths


def _version_reason(current: Topology | None, switched: Sequence[bool]) -> tuple[int, str]:
    """A new topology's version (the current one's + 1 if a target switched) and its reason."""
    if current is None:
        return 1, "initial"
    sw = [l for l, s in enumerate(switched) if s]
    return current.version + int(bool(sw)), (f"switched targets {sw}" if sw else "no change")


def _uavs(paths: Sequence[PathFlow]) -> set[int]:
    """Node indices (1..M) of the UAVs in a set of paths."""
    return {u for p, _ in paths for u in p}


def reconfigure(
    table: LossTable,
    current: Topology | None = None,
    *,
    algorithm: str = "production",
    rule: str | None = None,
    epsilon: float = 1.0,
    eps_c_db: float = 1.0,
    priority: Sequence[int] | None = None,
    relax: bool = True,
    absent_pairs: bool = False,
    max_nodes: int = 200,
    lost: Sequence[int] = (),
    offset_db: float = MARGIN_OFFSET_DB,
    reserve_db: float = 0.0,
) -> Topology:
    """One run of steps 2–7 on a loss table (dB): the new topology (Ψ^l, φ, ξ, paths, flows, (34)).

    rule: capacity rule ("paper" (29), the reference's default; "limits", production's default;
    "margin"; see ground_station.capacity, with its offset_db B and reserve_db r);
    epsilon: step 7's switching threshold ε (dB of flow); eps_c_db: ε_c of (30); priority: target
    indices, highest first (default 0, 1, …); absent_pairs: the reference also enumerates graphs
    without an edge on a pair (3^(M(M−1)/2)); max_nodes: production's MILP node budget; lost: UAV
    ids known lost (as are ids of the current topology missing from the table): their targets switch.
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; expected one of {ALGORITHMS}")
    if not np.isfinite(epsilon) or epsilon < 0:
        raise ValueError("epsilon must be a finite number ≥ 0")
    m, n_t = table.m, table.n_targets
    rule = rule or ("paper" if algorithm == "reference" else "limits")
    caps = capacities(table, rule, eps_c_db, offset_db, reserve_db)
    cap = caps.cap
    order = list(range(n_t)) if priority is None else [int(p) for p in priority]
    if sorted(order) != list(range(n_t)):
        raise ValueError(f"priority must be a permutation of the target indices 0..{n_t - 1}")
    if current is not None and current.n_targets != n_t:
        raise ValueError(f"current topology has {current.n_targets} targets, the loss table {n_t}")
    tol = tolerance(cap)
    edges, step_paths, best, j, dropped, exact = _best(cap, algorithm, order, absent_pairs, max_nodes)
    index = {uid: i for i, uid in enumerate(table.uav_ids)}
    final: list[list[PathFlow]] = [list(b) for b in best]
    switched = [True] * n_t
    notes: list[str] = []
    if current is not None:
        kept: dict[int, list[PathFlow]] = {}
        busy = {index[u] + 1 for ps in current.paths for p in ps for u in p.uavs if u in index}
        idle = set(range(1, m + 1)) - busy
        for l in range(n_t):
            cur = current.paths[l]
            cur_ids = {u for p in cur for u in p.uavs}
            gone = sorted((cur_ids - set(index)) | (cur_ids & {int(u) for u in lost}))
            if gone:
                notes.append(f"target {l}: UAV(s) {gone} lost, switch forced")
                continue
            f_cur, cur_paths = _reevaluate(cap[l], cur, index)
            f_best = sum(v for _, v in best[l])
            takes_idle = bool(_uavs(best[l]) & idle) and f_best > f_cur + tol  # no other target pays for it
            if not (f_best > f_cur + epsilon or takes_idle):
                kept[l] = cur_paths
        changed = True
        while changed:
            changed = False
            need = set().union(*(_uavs(best[l]) for l in range(n_t) if l not in kept))
            for l in list(kept):
                if _uavs(kept[l]) & need:
                    del kept[l]
                    changed = True
        for l, kp in kept.items():
            final[l] = kp
            switched[l] = False
    relaxed: list[int] = []
    shared = [[False] * len(p) for p in final]
    if relax:
        for l in order:
            if final[l] or sum(v for _, v in step_paths[l]) <= tol:
                continue
            last = {q[-1] for ll in range(n_t) for q, _ in final[ll] if ll != l}
            for q, v in sorted(step_paths[l], key=lambda pv: -pv[1]):
                if q[-1] not in last:
                    final[l], shared[l] = [(q, v)], [True]
                    relaxed.append(l)
                    break
    psi, phi, xi, paths = _assemble(final, shared, order, table.uav_ids)
    flow = np.array([sum(p.flow for p in ps) for ps in paths], dtype=np.float64)
    unserved = tuple(l for l in range(n_t) if flow[l] <= tol)
    if dropped:
        notes.append(f"(35) cannot serve every target: dropped {dropped} by priority")
    if not exact:
        notes.append("(34) optimality not proved: MILP node budget reached, or local search (many UAVs)")
    version, reason = _version_reason(current, switched)
    if m == 0:
        reason = "no UAVs"
    return Topology(
        uav_ids=table.uav_ids,
        psi=psi,
        phi=phi,
        xi=xi,
        paths=paths,
        flow=flow,
        max_flow=np.array([cancel_flow_value(e) for e in edges], dtype=np.float64),
        objective=float(j),
        unserved=unserved,
        c_bar_db=caps.c_bar_db,
        capacity=cap,
        max_flow_edges=np.array(edges).reshape(cap.shape),
        switched=tuple(switched),
        relaxed=tuple(relaxed),
        algorithm=algorithm,
        rule=rule,
        version=version,
        reason=reason,
        notes=tuple(notes),
    )


def cancel_flow_value(edges: np.ndarray) -> float:
    """Value of a flow (K, K) from node 0: its net outflow at the base (dB of margin)."""
    return float(edges[0].sum() - edges[:, 0].sum()) if edges.size else 0.0


def from_chains(
    table: LossTable,
    chains: Sequence[Sequence[Sequence[int]]],
    current: Topology | None = None,
    *,
    rule: str = "limits",
    eps_c_db: float = 1.0,
    offset_db: float = MARGIN_OFFSET_DB,
    reserve_db: float = 0.0,
    notes: Sequence[str] = (),
) -> Topology:
    """The topology of planned chains: per target a list of chains (UAV ids base → target; none = unserved).

    Chains of different targets may share UAVs (a trunk: Path.shared is True); they may not end at
    the same UAV (ξ is single-valued). Each chain's flow is its bottleneck capacity at the table's
    (current) positions, 0 while its UAVs still fly to their slots; a target's flow is the max-flow
    of its chains' edges (a target's old and new chains may share hops).
    """
    m, n_t = table.m, table.n_targets
    if len(chains) != n_t:
        raise ValueError(f"chains for {len(chains)} targets, the loss table has {n_t}")
    caps = capacities(table, rule, eps_c_db, offset_db, reserve_db)
    index = {uid: i + 1 for i, uid in enumerate(table.uav_ids)}
    final: list[list[PathFlow]] = []
    for l, chs in enumerate(chains):
        final.append([])
        for ch in chs:
            nodes = [index[int(u)] for u in ch]
            if len(set(nodes)) != len(nodes):
                raise ValueError(f"chain {list(ch)} of target {l} repeats a UAV")
            if nodes:
                hops = path_edges(nodes, m + 2)
                final[l].append((tuple(nodes), float(min(caps.cap[l][a, b] for a, b in hops))))
    targets_of: dict[int, set[int]] = {}
    for l, pf in enumerate(final):
        for q, _ in pf:
            for u in q:
                targets_of.setdefault(u, set()).add(l)
    shared = [[any(len(targets_of[u]) > 1 for u in q) for q, _ in pf] for pf in final]  # a trunk
    ends = [{q[-1] for q, _ in pf} for pf in final]
    if any(ends[a] & ends[b] for a in range(n_t) for b in range(a + 1, n_t)):
        raise ValueError("two targets' chains end at the same UAV (ξ is single-valued)")
    order = list(range(n_t))
    psi, phi, xi, paths = _assemble(final, shared, order, table.uav_ids)
    # a target's flow: the max-flow of its chains' edges (chains of one target may share hops)
    at = {uid: i - 1 for uid, i in index.items()}  # _reevaluate's 0-based indices
    flow = np.array([_reevaluate(caps.cap[l], paths[l], at)[0] for l in range(n_t)])
    prev = current.paths if current is not None else None
    switched = tuple(
        prev is None or [p.uavs for p in prev[l]] != [p.uavs for p in paths[l]] for l in range(n_t)
    )
    version, reason = _version_reason(current, switched)
    return Topology(
        uav_ids=table.uav_ids,
        psi=psi,
        phi=phi,
        xi=xi,
        paths=paths,
        flow=flow,
        max_flow=flow.copy(),
        objective=float(objective(list(flow))),
        unserved=tuple(l for l in range(n_t) if not final[l]),
        c_bar_db=caps.c_bar_db,
        capacity=caps.cap,
        max_flow_edges=np.zeros(caps.cap.shape),
        switched=switched,
        algorithm="chains",
        rule=rule,
        version=version,
        reason=reason,
        notes=tuple(notes),
    )
