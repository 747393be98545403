"""The roadmap planner's layered bottleneck search (design.md §11): the widest chain of n relays.

Pure numpy on the hop graph's edge list and a target's relay distances D_target (1 on its hop set):
``towards`` keeps the hops one relay closer to the target, ``layered`` runs the widest-path recursion
layer by layer over them; ``layered_near`` finds, among the chains whose every hop keeps a floor
margin, the one of least summed node cost (a re-planned chain near the relays in place). Used by
``ground_station.roadmap_plan``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ground_station.roadmap import row_edges

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Edges = tuple[IntArray, IntArray, FloatArray]


def towards(
    indptr: NDArray[np.int32], cols: IntArray, margin_db: FloatArray, d_t: IntArray, n_max: int
) -> Edges:
    """The hops (u, v, margin dB) one relay closer to the target (D_target(u) = D_target(v) + 1 ≤ n_max).

    `indptr`: the hop graph's CSR row pointers; `cols`, `margin_db`: each stored hop's column and margin.
    Only the rows with 2 ≤ D_target ≤ n_max are read (then the column's D_target = D_row − 1 ≥ 1).
    """
    rows, offs = row_edges(indptr, np.flatnonzero((d_t >= 2) & (d_t <= n_max)))
    sel = d_t[cols[offs]] == d_t[rows] - 1
    offs = offs[sel]
    return rows[sel], cols[offs], margin_db[offs]


def layered(
    n_nodes: int,
    first: IntArray,
    first_val: FloatArray,
    d_t: IntArray,
    n: int,
    tgt_margin: FloatArray,
    edges: Edges,
) -> tuple[tuple[int, ...], float] | None:
    """Widest path of n relays from the first layer (nodes with D_target = n) to a target hop.

    Layer h holds nodes with D_target = n − h + 1; best[v] = max over u of min(best[u], m(u, v)).
    `first_val`: the margin (dB) of reaching each first-layer node; `tgt_margin`: per node, its hop's
    margin to the target (−inf off the hop set); `edges`: ``towards``'s hops, for D_target ≤ n at least.
    """
    best = np.full(n_nodes, -np.inf)
    pred = np.full(n_nodes, -1, dtype=np.int64)
    ok = d_t[first] == n
    if not ok.any():
        return None
    np.maximum.at(best, first[ok], first_val[ok])
    r, c, m = edges
    keep = d_t[r] <= n
    r, c, m = r[keep], c[keep], m[keep]
    for h in range(2, n + 1):
        e = d_t[r] == n - h + 2
        rows, cols = r[e], c[e]
        cand = np.minimum(best[rows], m[e])
        order = np.lexsort((-cand, cols))
        cols_o = cols[order]
        firsts = np.flatnonzero(np.r_[True, cols_o[1:] != cols_o[:-1]]) if cols_o.size else cols_o
        best[cols_o[firsts]] = cand[order][firsts]
        pred[cols_o[firsts]] = rows[order][firsts]
    score = np.where(d_t == 1, np.minimum(best, tgt_margin), -np.inf)
    v = int(np.argmax(score))
    if not np.isfinite(score[v]):
        return None
    path = [v]
    while len(path) < n:
        path.append(int(pred[path[-1]]))
    return tuple(reversed(path)), float(score[v])


def layered_near(
    n_nodes: int,
    first: IntArray,
    first_val: FloatArray,
    d_t: IntArray,
    n: int,
    tgt_margin: FloatArray,
    edges: Edges,
    cost: FloatArray,
    floor_db: float,
) -> tuple[tuple[int, ...], float] | None:
    """Chain of n relays of least summed `cost` (per node, e.g. m²) whose hops all keep ≥ floor_db.

    Same layers and arguments as ``layered``; a hop (the first one, each relay–relay one and the last
    one to the target) below `floor_db` is not taken. Returns (nodes, weakest margin dB) or None.
    """
    acc = np.full(n_nodes, np.inf)
    low = np.full(n_nodes, -np.inf)  # the chosen path's weakest margin up to the node
    pred = np.full(n_nodes, -1, dtype=np.int64)
    ok = (d_t[first] == n) & (first_val >= floor_db)
    if not ok.any():
        return None
    f, fv = first[ok], first_val[ok]
    order = np.lexsort((-fv, f))  # per node its best first margin
    f, fv = f[order], fv[order]
    head = np.r_[True, f[1:] != f[:-1]]
    acc[f[head]] = cost[f[head]]
    low[f[head]] = fv[head]
    r, c, m = edges
    keep = (d_t[r] <= n) & (m >= floor_db)
    r, c, m = r[keep], c[keep], m[keep]
    for h in range(2, n + 1):
        e = (d_t[r] == n - h + 2) & np.isfinite(acc[r])
        rows, cols, mm = r[e], c[e], m[e]
        cand = acc[rows] + cost[cols]
        order = np.lexsort((-np.minimum(low[rows], mm), cand, cols))  # least cost, then widest
        cols_o = cols[order]
        firsts = np.flatnonzero(np.r_[True, cols_o[1:] != cols_o[:-1]]) if cols_o.size else cols_o
        at = cols_o[firsts]
        acc[at] = cand[order][firsts]
        low[at] = np.minimum(low[rows[order][firsts]], mm[order][firsts])
        pred[at] = rows[order][firsts]
    end = (d_t == 1) & (tgt_margin >= floor_db) & np.isfinite(acc)
    if not end.any():
        return None
    score = np.where(end, acc, np.inf)
    v = int(np.argmin(score))
    path = [v]
    while len(path) < n:
        path.append(int(pred[path[-1]]))
    return tuple(reversed(path)), float(min(low[v], tgt_margin[v]))


def near_cost(points: FloatArray, old: FloatArray) -> FloatArray:
    """Per point (n, 3; ENU m), its squared distance (m²) to the nearest of the `old` points (k ≥ 1, 3)."""
    d2 = ((points[:, None, :] - old[None, :, :]) ** 2).sum(axis=2)
    out: FloatArray = d2.min(axis=1)
    return out
