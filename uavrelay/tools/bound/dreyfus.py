"""Exact fewest relays for every set of targets together: Dreyfus–Wagner on the hop graph (DESIGN.md §11).

The tree of ``steiner.py`` is a group Steiner tree with node weights: relays are candidates (weight
1), the base is a node of weight 0 joined to the candidates it reaches in one hop (``base_idx``; it
may join branches), a target the group of candidates that reach it (its hop set; a target is a leaf,
it never relays). Dreyfus–Wagner's dynamic programme over sets of terminals gives the optimum for
*every* set of targets at once:

- ``dp[{l}](v) = D_l(v)``, the relays on the shortest chain from v into target l's hop set, v
  included (``hop_distances``); ``dp[{base}](v) = D_0(v)``;
- ``dp[S](v) = min_u ( min_{A ⊂ S} dp[A](u) + dp[S∖A](u) − w(u) ) + relays on the walk u → v``:
  merge two subtrees at u (counted once), then walk to v (a breadth-first relaxation with a bucket
  per relay count, Dial's algorithm; through the base at most once, at no cost).

The tree for targets T together is ``dp[T ∪ {base}](base)``. Cost: 3^(g) merges of n-vectors and
2^g relaxations of O(hops) each, g = targets + 1, so it runs only for a few targets (``MAX_GROUPS``);
it belongs to the bound, never to the planner (no step of the planner is exponential in L).
Values above ``cap`` (a feasible tree's size: no optimum of any target set exceeds it) are dropped.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ground_station.roadmap import UNREACHED, neighbours

IntArray = NDArray[np.int64]

MAX_GROUPS = 9  # base + 8 targets: 3^9 ≈ 20 000 merges of n-vectors, 512 relaxations
INF = np.int64(1) << 40


def _relax(indptr: NDArray[np.int32], indices: NDArray[np.int32], m: IntArray, cap: int) -> IntArray:
    """out(v) = min_u m(u) + hops(u, v), for values ≤ cap (INF beyond): Dial's buckets, one per level."""
    d = np.where(m <= cap, m, INF)
    live = d < INF
    if not live.any():
        return d
    for level in range(int(d[live].min()), cap):
        front = np.flatnonzero(d == level)
        if front.size == 0:
            if not (d[d < INF] > level).any():
                break
            continue
        nb = neighbours(indptr, indices, front)
        nb = nb[d[nb] > level + 1]
        d[nb] = level + 1
    return d


def _as_inf(dist: IntArray, cap: int) -> IntArray:
    """A hop-distance array with UNREACHED (and values over cap) as INF."""
    out = dist.astype(np.int64)
    return np.where((out == UNREACHED) | (out > cap), INF, out)


def _relax_with_base(
    indptr: NDArray[np.int32],
    indices: NDArray[np.int32],
    base_idx: IntArray,
    d_base: IntArray,
    m: IntArray,
    cap: int,
) -> IntArray:
    """Relaxation over candidates and the base node (index n, weight 0: entering it adds no relay).

    A shortest walk passes the base at most once, so: relax over the candidates, the base takes the
    best of its hops, and leaving the base costs ``d_base`` (the relays from its hops on).
    """
    d = _relax(indptr, indices, m[:-1], cap)
    b = min(int(m[-1]), int(d[base_idx].min()) if base_idx.size else int(INF))
    d = np.minimum(d, b + d_base)
    d = np.where(d <= cap, d, INF)
    return np.append(d, b if b <= cap else INF)


def subset_trees(
    adj: sp.csr_matrix, base_idx: IntArray, d_base: IntArray, d_tgts: list[IntArray], cap: int
) -> dict[int, int | None]:
    """Fewest relays connecting the base and each set of targets (bit l of the key: target l).

    `adj`: the hop graph's (n, n) adjacency; `base_idx`: the candidates the base reaches in one hop;
    `d_base`, `d_tgts[l]`: ``hop_distances`` from the base's hops and from target l's hop set (the
    caller leaves out targets the base reaches directly: they need no relay). `cap`: a feasible
    tree's relays for all of them. The base is a node of the tree (index n, weight 0) that joins
    branches. Keys: every non-empty mask; value None where the optimum exceeds cap (or a target is
    unreachable). Raises ValueError beyond ``MAX_GROUPS`` groups.
    """
    n_t = len(d_tgts)
    if n_t + 1 > MAX_GROUPS:
        raise ValueError(f"{n_t} targets: Dreyfus–Wagner runs for at most {MAX_GROUPS - 1}")
    adj = sp.csr_matrix(adj)
    indptr, indices = adj.indptr, adj.indices
    base_idx = np.asarray(base_idx, dtype=np.int64)
    full = (1 << (n_t + 1)) - 1
    base_bit = 1 << n_t
    db = _as_inf(d_base, cap)
    weight = np.ones(adj.shape[0] + 1, dtype=np.int64)
    weight[-1] = 0
    dp: dict[int, IntArray] = {base_bit: np.append(db, 0)}
    for li, d in enumerate(d_tgts):
        dl = _as_inf(d, cap)
        dp[1 << li] = np.append(dl, dl[base_idx].min() if base_idx.size else INF)
    for mask in sorted(range(1, full + 1), key=lambda s: (bin(s).count("1"), s)):
        if mask in dp:
            continue
        low = mask & -mask  # the split {A, S∖A} once: A holds the lowest group
        best = np.full(adj.shape[0] + 1, INF)
        sub = (mask - 1) & mask
        while sub:
            if sub & low:
                best = np.minimum(best, dp[sub] + dp[mask ^ sub] - weight)
            sub = (sub - 1) & mask
        dp[mask] = _relax_with_base(indptr, indices, base_idx, db, np.minimum(best, INF), cap)
    out: dict[int, int | None] = {}
    for tmask in range(1, 1 << n_t):
        v = int(dp[tmask | base_bit][-1])
        out[tmask] = v if v <= cap else None
    return out


def most_served(trees: dict[int, int | None], n_t: int, fleet: int) -> int:
    """The most of the `n_t` targets one tree within `fleet` relays serves (0 when none fits)."""
    best = 0
    for mask, relays in trees.items():
        if relays is not None and relays <= fleet:
            best = max(best, bin(mask).count("1"))
    return min(best, n_t)
