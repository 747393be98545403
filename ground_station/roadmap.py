"""Relay roadmap (DESIGN.md §11): candidate relay points on a lattice, the hop graph, fewest relays.

Pure core: no I/O, no clock. Losses come from a batched loss function ``loss_fn(tx (B, 3), rx (B, 3))
-> (B,) dB`` (ENU metres, z above MSL), the project's ITM model in practice. The terrain is static,
so candidate–candidate and base–candidate losses are computed once (``roadmap_losses``) and cached by
the caller (``ground_station.roadmap_cache``); candidate–target losses are per target position.

Hop distances count relays: D(v) = 1 for a candidate whose hop to the source holds, D(v) = d + 1 for a
neighbour of a candidate at d. A target's fewest relays k = min over its hop set of D_base(v), or 0
when the base reaches it directly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.spatial import cKDTree

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
LossFn = Callable[[FloatArray, FloatArray], FloatArray]
HeightFn = Callable[[FloatArray, FloatArray], FloatArray]
BatchMap = Callable[[list[tuple[FloatArray, FloatArray]]], list[FloatArray]]  # (tx, rx) batches → losses

UNREACHED = -1  # hop distance of a candidate no chain reaches
LOSS_BATCH = 40_000  # links per loss_fn call
LIFT_M = 10.0  # the lowest candidates fly this far above terrain + clearance, the highest this far below z̄
MIN_LAYER_GAP_M = 60.0  # heights closer than this collapse into one


@dataclass(frozen=True)
class LatticeSpec:
    """Candidate lattice over the airspace box: x, y step (m) and the box, ceiling and clearance (m)."""

    step_m: float
    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    z_max_m: float
    clearance_m: float


def free_space_range_m(loss_db: float, f_mhz: float) -> float:
    """Distance (m) at which the free-space loss reaches loss_db at f_mhz (32.45 + 20 log f + 20 log d_km)."""
    return float(1000.0 * 10.0 ** ((loss_db - 32.45 - 20.0 * np.log10(f_mhz)) / 20.0))


def candidates(spec: LatticeSpec, height: HeightFn) -> FloatArray:
    """Candidate points (N, 3): an x, y lattice of step_m centred in the box, at up to three heights each.

    Heights: terrain + clearance + LIFT_M (low), z̄ − LIFT_M (high) and their mean (mid); a column
    where low > high holds none (the UAVs cannot fly there), close heights collapse into one.
    """
    if not spec.step_m > 0.0:
        raise ValueError(f"lattice step must be > 0 m, got {spec.step_m}")

    def axis(lo: float, hi: float) -> FloatArray:
        n = int(np.floor((hi - lo) / spec.step_m + 1e-9))
        return np.asarray(lo + 0.5 * ((hi - lo) - n * spec.step_m) + spec.step_m * np.arange(n + 1), float)

    gx, gy = np.meshgrid(axis(spec.x_min_m, spec.x_max_m), axis(spec.y_min_m, spec.y_max_m), indexing="ij")
    x, y = gx.ravel(), gy.ravel()
    low = np.asarray(height(x, y), dtype=np.float64) + spec.clearance_m + LIFT_M
    high = np.full_like(low, spec.z_max_m - LIFT_M)
    mid = 0.5 * (low + high)
    ok = low <= high
    span = high - low
    layers = [
        (ok, low),
        (ok & (span >= 2.0 * MIN_LAYER_GAP_M), mid),
        (ok & (span >= MIN_LAYER_GAP_M), high),
    ]
    pts = [np.column_stack([x[m], y[m], z[m]]) for m, z in layers]
    return np.concatenate(pts, axis=0)


def candidate_pairs(points: FloatArray, max_range_m: float) -> tuple[IntArray, IntArray]:
    """Index pairs (i < j) of candidates within max_range_m (3-D distance), sorted."""
    pairs = cKDTree(points).query_pairs(max_range_m, output_type="ndarray").astype(np.int64)
    if pairs.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]
    return pairs[:, 0], pairs[:, 1]


def batched_losses(
    loss_fn: LossFn,
    tx: FloatArray,
    rx: FloatArray,
    batch: int = LOSS_BATCH,
    batch_map: BatchMap | None = None,
) -> FloatArray:
    """loss_fn over (B, 3) tx/rx arrays in batches of `batch` links; (B,) dB.

    `batch_map` (e.g. ``uavrelay.loss_pool.LossPool.map``: the same loss function on every core) takes
    the list of batches and returns their losses; the batches are the same either way, so are the
    losses.
    """
    out = np.empty(tx.shape[0], dtype=np.float64)
    starts = range(0, tx.shape[0], batch)
    if batch_map is None:
        for s in starts:
            out[s : s + batch] = loss_fn(tx[s : s + batch], rx[s : s + batch])
        return out
    got = batch_map([(tx[s : s + batch], rx[s : s + batch]) for s in starts])
    for s, loss in zip(starts, got, strict=True):
        out[s : s + batch] = loss
    return out


@dataclass(frozen=True)
class RoadmapLosses:
    """Losses among candidates (pair i < j) and from the base to candidates (in base range), dB.

    Computed with tx = i (the base); with ``two_way_below_db``, the larger of both ways for links within
    their limit one way.
    """

    points: FloatArray  # (N, 3) ENU m
    pair_i: IntArray
    pair_j: IntArray
    pair_loss_db: FloatArray
    base_idx: IntArray  # candidates within the base's range
    base_loss_db: FloatArray


def roadmap_losses(
    points: FloatArray,
    base_enu_m: FloatArray,
    loss_fn: LossFn,
    uav_range_m: float,
    base_range_m: float,
    batch_map: BatchMap | None = None,
    two_way_below_db: tuple[float, float] | None = None,
) -> RoadmapLosses:
    """Compute the static losses: every candidate pair within uav_range_m, base → candidates within range.

    `batch_map`: how the pairs' batches are evaluated (``batched_losses``; None: in this process).
    `two_way_below_db` = (UAV limit, base limit): a link whose loss one way is within its limit is
    evaluated the other way too and keeps the larger loss (a relay hop carries both ways, and on
    terrain profiles the two directions can differ by tens of dB: docs/planner.md).
    """
    i, j = candidate_pairs(points, uav_range_m)
    pair_loss = batched_losses(loss_fn, points[i], points[j], batch_map=batch_map)
    base = np.asarray(base_enu_m, dtype=np.float64)
    near = np.flatnonzero(np.linalg.norm(points - base, axis=1) <= base_range_m).astype(np.int64)
    base_loss = batched_losses(loss_fn, np.repeat(base[None, :], near.size, axis=0), points[near])
    if two_way_below_db is not None:
        back = np.flatnonzero(pair_loss <= two_way_below_db[0])
        rev = batched_losses(loss_fn, points[j[back]], points[i[back]], batch_map=batch_map)
        pair_loss[back] = np.maximum(pair_loss[back], rev)
        b = np.flatnonzero(base_loss <= two_way_below_db[1])
        rev_b = batched_losses(loss_fn, points[near[b]], np.repeat(base[None, :], b.size, axis=0))
        base_loss[b] = np.maximum(base_loss[b], rev_b)
    return RoadmapLosses(points, i, j, pair_loss, near, base_loss)


@dataclass(frozen=True)
class HopGraph:
    """Hops that hold at a margin: candidate adjacency (CSR, value = margin dB + 1) and base hops."""

    n: int
    margin_db: float
    adj: sp.csr_matrix  # symmetric; stored value = hop margin (dB) + 1 so that zero margins stay stored
    base_idx: IntArray  # candidates whose hop to the base holds
    base_margin_db: FloatArray

    @property
    def n_edges(self) -> int:
        """Number of candidate–candidate hops."""
        return int(self.adj.nnz // 2)


def hop_graph(
    losses: RoadmapLosses, base_max_db: float, uav_max_db: float, uav_min_db: float, margin_db: float
) -> HopGraph:
    """Hop graph at margin m: ĉ ≤ limit − m for every hop and ĉ ≥ c_{i-j} (12) between UAVs."""
    n = losses.points.shape[0]
    ok = (losses.pair_loss_db <= uav_max_db - margin_db) & (losses.pair_loss_db >= uav_min_db)
    i, j = losses.pair_i[ok], losses.pair_j[ok]
    val = uav_max_db - margin_db - losses.pair_loss_db[ok] + 1.0
    adj = sp.csr_matrix(
        (np.concatenate([val, val]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n)
    )
    b_ok = losses.base_loss_db <= base_max_db - margin_db
    return HopGraph(
        n, margin_db, adj, losses.base_idx[b_ok], base_max_db - margin_db - losses.base_loss_db[b_ok]
    )


def target_hops(loss_db: FloatArray, limit_db: float, margin_db: float) -> tuple[IntArray, FloatArray]:
    """Candidates (indices) whose hop to a target holds at margin m, and those hops' margins (dB)."""
    ok = np.flatnonzero(loss_db <= limit_db - margin_db).astype(np.int64)
    return ok, limit_db - margin_db - loss_db[ok]


def hop_distances(adj: sp.csr_matrix, sources: IntArray) -> IntArray:
    """Relay counts D(v) from a source set (D = 1 on the sources), UNREACHED where no chain reaches."""
    n = adj.shape[0]
    dist = np.full(n, UNREACHED, dtype=np.int64)
    if sources.size == 0:
        return dist
    pattern = adj.astype(bool).astype(np.int8)
    frontier = np.zeros(n, dtype=bool)
    frontier[sources] = True
    dist[frontier] = 1
    d = 1
    while frontier.any():
        d += 1
        reach = (pattern.T @ frontier.astype(np.int32)) > 0  # int32: an int8 sum wraps past 127
        frontier = reach & (dist == UNREACHED)
        dist[frontier] = d
    return dist


def row_edges(indptr: NDArray[np.int32], nodes: IntArray) -> tuple[IntArray, IntArray]:
    """The CSR rows `nodes`' stored entries: (row of each, its offset in indices/data), in row order."""
    starts = indptr[nodes].astype(np.int64)
    lens = indptr[nodes + 1].astype(np.int64) - starts
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    offs = np.repeat(starts - (np.cumsum(lens) - lens), lens) + np.arange(total)
    return np.repeat(np.asarray(nodes, dtype=np.int64), lens), offs


def neighbours(indptr: NDArray[np.int32], indices: NDArray[np.int32], nodes: IntArray) -> IntArray:
    """The column indices of the CSR rows `nodes`, concatenated (with repeats): their neighbours."""
    return indices[row_edges(indptr, nodes)[1]].astype(np.int64)


def fewest_relays(d_base: IntArray, tgt_idx: IntArray, direct: bool) -> int | None:
    """Fewest relays of a chain base → target: 0 if direct, else min D_base over its hop set (None: none)."""
    if direct:
        return 0
    if tgt_idx.size == 0:
        return None
    d = d_base[tgt_idx]
    d = d[d != UNREACHED]
    return int(d.min()) if d.size else None


@dataclass(frozen=True)
class Chain:
    """A k-relay chain: candidate indices from the base side, its weakest hop margin (dB)."""

    relays: tuple[int, ...]
    margin_db: float


def within_bound(k: int, k_l: int | None) -> int:
    """The k to plan a target's primary chain with (at most k + 1 relays), k + 1 within one relay of
    the placement bound's k_l where it can be.

    k: the fewest relays on the planner's hop set (both ways); k_l: the fewest on the world's
    direction alone (candidate → target, what the bound counts; k_l ≤ k). Where k = k_l + 1 this is
    k − 1 (the chain takes k relays, k_l + 1); where k_l ≤ k − 2 it is k − 1 too (k relays, the
    fewest any chain both ways has); otherwise k.
    """
    return k if k_l is None or k_l >= k else max(k - 1, k_l)


def widest_chain(
    graph: HopGraph, d_base: IntArray, tgt_idx: IntArray, tgt_margin_db: FloatArray, k: int
) -> Chain | None:
    """Among the k-relay chains (k = fewest relays, k >= 1), one whose weakest hop margin is largest.

    A layered bottleneck search: layer h holds candidates with D_base = h that can still reach the
    target in k − h more relays; best[v] = max over predecessors of min(best[u], margin(u, v)).
    """
    if k < 1:
        return None
    d_tgt = hop_distances(graph.adj, tgt_idx)
    on = (d_base != UNREACHED) & (d_tgt != UNREACHED) & (d_base + d_tgt - 1 == k)
    best = np.full(graph.n, -np.inf)
    pred = np.full(graph.n, -1, dtype=np.int64)
    first = on[graph.base_idx]
    best[graph.base_idx[first]] = graph.base_margin_db[first]
    coo = graph.adj.tocoo()
    for h in range(2, k + 1):
        sel = on[coo.row] & on[coo.col] & (d_base[coo.row] == h - 1) & (d_base[coo.col] == h)
        rows, cols, margin = coo.row[sel], coo.col[sel], coo.data[sel] - 1.0
        cand = np.minimum(best[rows], margin)
        order = np.lexsort((-cand, cols))  # per column, the best candidate first
        cols_o = cols[order]
        firsts = np.flatnonzero(np.r_[True, cols_o[1:] != cols_o[:-1]])
        best[cols_o[firsts]] = cand[order][firsts]
        pred[cols_o[firsts]] = rows[order][firsts]
    last_margin = np.full(graph.n, -np.inf)
    last_margin[tgt_idx] = tgt_margin_db
    end_ok = on & (d_base == k) & np.isfinite(last_margin)
    if not end_ok.any():
        return None
    score = np.where(end_ok, np.minimum(best, last_margin), -np.inf)
    v = int(np.argmax(score))
    chain = [v]
    while len(chain) < k:
        chain.append(int(pred[chain[-1]]))
    return Chain(tuple(reversed(chain)), float(score[v]))
