"""Step 6 for many UAVs: disjoint UAV sets per target by greedy + local search on exact max-flows.

(34) is maximised by raising the weakest target: for flows f (L,), Σf − Σ|f_a − f_b| ≤ L·min f, with
equality when the flows are throttled to the minimum, so the best family is the one whose sorted
per-target max-flows are lexicographically largest (the min first; the rest break its ties). Max-flow
of a node set is evaluated exactly on capacities scaled to integers (scipy's Dinic), so the search's
comparisons are exact and deterministic. The search is bounded by a count of max-flow evaluations,
not a clock; its result is certified optimal when the weakest flow reaches the bound min_l F_l(all).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import maximum_flow

from ground_station.capacity import reached_from
from ground_station.flows import cancel_opposite, decompose

INT_SPAN = 1 << 30  # the largest possible flow value maps below this integer


@dataclass(frozen=True)
class SearchResult:
    """UAV sets (L, M) bool, their exact max-flows (L,) in dB, the upper bound, evaluations used."""

    sets: np.ndarray
    flows_db: np.ndarray
    bound_db: float
    evaluations: int

    @property
    def proved(self) -> bool:
        """Whether the weakest target reaches the bound min_l F_l(all UAVs): then (34) is optimal."""
        return bool(self.flows_db.min(initial=np.inf) >= self.bound_db * (1.0 - 1e-9))


class SetFlow:
    """Max-flow of each target's graph restricted to a UAV set, on integer-scaled capacities."""

    def __init__(self, cap: np.ndarray) -> None:
        """cap: (L, K, K) capacities (dB) with node 0 the base, 1..M the UAVs, K−1 the target."""
        self.n_t, self.k, _ = cap.shape
        out_base = cap[:, 0, :].sum(axis=1).max(initial=0.0)
        span = max(float(out_base), float(cap.max(initial=0.0)))  # bounds every flow and capacity
        self.scale = INT_SPAN / span if span > 0 else 1.0
        self.edges = []
        for c in cap:
            src, dst = np.nonzero(c > 0)
            w = np.floor(c[src, dst] * self.scale).astype(np.int32)
            keep = w > 0
            self.edges.append((src[keep], dst[keep].astype(np.int32), w[keep]))
        # a UAV no base → target path of a graph passes through never changes its max-flow: members are
        # masked to the useful ones, so the memo answers every move of a useless UAV for free
        self.useful = _on_some_path(cap > 0)
        self.evaluations = 0  # max-flows computed (memo hits are free)
        self._memo: dict[tuple[int, bytes], int] = {}
        self._chains: dict[tuple[int, bytes], list[tuple[int, ...]]] = {}

    def value(self, l: int, members: np.ndarray) -> int:
        """Scaled max-flow of target l with UAVs members (bool (M,)) in play (memoised)."""
        members = members & self.useful[l]
        key = (l, np.packbits(members).tobytes())
        got = self._memo.get(key)
        if got is None:
            self.evaluations += 1
            g = self._graph(l, members)
            got = 0 if g is None else int(maximum_flow(g, 0, self.k - 1, method="dinic").flow_value)
            self._memo[key] = got
        return got

    def _graph(self, l: int, members: np.ndarray) -> sp.csr_array | None:
        """CSR graph of target l restricted to members (edges are kept in row order: no sorting)."""
        src, dst, w = self.edges[l]
        keep = np.ones(self.k, dtype=bool)
        keep[1 : self.k - 1] = members
        sel = keep[src] & keep[dst]
        if not sel.any():
            return None
        indptr = np.searchsorted(src[sel], np.arange(self.k + 1)).astype(np.int32)
        g = sp.csr_array((w[sel], dst[sel], indptr), shape=(self.k, self.k))
        g.has_sorted_indices = True
        return g

    def chains(self, l: int, members: np.ndarray) -> list[tuple[int, ...]]:
        """UAV chains (indices 0..M−1) of a path decomposition of target l's max-flow over members
        (memoised)."""
        members = members & self.useful[l]
        key = (l, np.packbits(members).tobytes())
        got = self._chains.get(key)
        if got is None:
            self.evaluations += 1
            g = self._graph(l, members)
            got = []
            if g is not None:
                flow = maximum_flow(g, 0, self.k - 1, method="dinic").flow.toarray().astype(np.float64)
                got = [
                    tuple(u - 1 for u in p) for p, _ in decompose(cancel_opposite(np.maximum(flow, 0.0)), 0.5)
                ]
            self._chains[key] = got
        return got


def _on_some_path(adj: np.ndarray) -> np.ndarray:
    """(L, K−2) bool: UAV nodes reachable from node 0 that reach node K−1, per boolean adjacency (L, K, K)."""
    k = adj.shape[1]
    both = reached_from(adj, 0) & reached_from(adj.transpose(0, 2, 1), k - 1)
    return both[:, 1 : k - 1]


def _key(v: np.ndarray) -> tuple[int, ...]:
    """Lexicographic score of per-target flows: sorted ascending (the weakest first)."""
    return tuple(sorted(int(x) for x in v))


def _greedy(sf: SetFlow, m: int, full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give UAVs one at a time to the weakest target that gains from one, by largest gain."""
    n_t = sf.n_t
    assign = np.full(m, -1)
    val = np.zeros(n_t, dtype=np.int64)
    stuck = np.zeros(n_t, dtype=bool)
    while (assign < 0).any() and not stuck.all():
        l = min((l for l in range(n_t) if not stuck[l]), key=lambda t: (val[t], t))
        mine = assign == l
        free = np.nonzero(assign < 0)[0]
        if val[l] >= full[l]:
            stuck[l] = True
            continue
        gains = []
        for i in free:
            trial = mine.copy()
            trial[i] = True
            gains.append(sf.value(l, trial))
        best = int(np.argmax(gains))
        if gains[best] > val[l]:
            assign[free[best]] = l
            val[l] = gains[best]
            continue
        # no single UAV helps: add the pair (free i, free j) that helps most (a two-hop chain)
        pair, pair_val = None, val[l]
        for a in range(free.size):
            for b in range(a + 1, free.size):
                trial = mine.copy()
                trial[[free[a], free[b]]] = True
                v = sf.value(l, trial)
                if v > pair_val:
                    pair, pair_val = (free[a], free[b]), v
        if pair is None:
            stuck[l] = True
            continue
        assign[list(pair)] = l
        val[l] = pair_val
    return assign, val


def _improve(sf: SetFlow, assign: np.ndarray, val: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """First-improvement local search, lexicographic (min first): move a UAV or chain to a target, or swap."""
    n_t = sf.n_t
    m = assign.size
    while sf.evaluations < budget:
        better = False
        for l in sorted(range(n_t), key=lambda t: (val[t], t)):
            mine = assign == l
            # moves into l of one UAV, or of the part of a chain of l's unrestricted max-flow it lacks
            groups: set[tuple[int, ...]] = {(int(i),) for i in np.nonzero(~mine)[0]}
            for chain in sf.chains(l, np.ones(m, dtype=bool)):
                part = tuple(sorted(u for u in chain if not mine[u]))
                if len(part) > 1:
                    groups.add(part)
            if val[l] == 0:  # an unserved target: every two-UAV chain is a candidate too
                groups.update(itertools.combinations(np.nonzero(~mine)[0].tolist(), 2))
            cands = []
            for grp in sorted(groups):
                trial = mine.copy()
                trial[list(grp)] = True
                v = sf.value(l, trial)
                if v > val[l]:
                    cands.append((-v, grp, v))
            for _, grp, v in sorted(cands):
                moving = np.zeros(m, dtype=bool)
                moving[list(grp)] = True
                new = val.copy()
                new[l] = v
                for d in {int(assign[i]) for i in grp} - {-1}:
                    new[d] = sf.value(d, (assign == d) & ~moving)
                if _key(new) > _key(val):
                    assign[moving], val = l, new
                    better = True
                    break
            if better or sf.evaluations >= budget:
                break
        if better:
            continue
        l = min(range(n_t), key=lambda t: (val[t], t))  # swaps for the weakest target only
        mine = assign == l
        for i in np.nonzero(mine)[0]:
            for j in np.nonzero(~mine)[0]:
                d = int(assign[j])
                trial = mine.copy()
                trial[i], trial[j] = False, True
                vl = sf.value(l, trial)
                if vl <= val[l]:
                    continue
                new = val.copy()
                new[l] = vl
                if d >= 0:
                    other = assign == d
                    other[j], other[i] = False, True
                    new[d] = sf.value(d, other)
                if _key(new) > _key(val):
                    assign[i], assign[j], val = d, l, new
                    better = True
                    break
            if better or sf.evaluations >= budget:
                break
        if not better and val.min() == 0 and sf.evaluations < budget:
            better = _eject(sf, assign, val, budget)
        if not better:
            break
    return assign, val


def _eject(sf: SetFlow, assign: np.ndarray, val: np.ndarray, budget: int) -> bool:
    """An unserved target takes a UAV pair from a donor, which takes one UAV back from anyone else.

    The two-step move (an ejection chain) that single moves and swaps cannot make; edits assign and
    val in place and says whether the sorted flows improved.
    """
    n_t, m = sf.n_t, assign.size
    l = min(range(n_t), key=lambda t: (val[t], t))
    mine = assign == l
    pairs = itertools.combinations(np.nonzero(~mine & sf.useful[l])[0].tolist(), 2)
    for grp in pairs:
        trial = mine.copy()
        trial[list(grp)] = True
        vl = sf.value(l, trial)
        if vl == 0:
            continue
        donors = {int(assign[i]) for i in grp} - {-1}
        if len(donors) != 1:
            continue
        d = donors.pop()
        left = (assign == d) & ~trial
        for j in np.nonzero((assign != d) & ~trial & sf.useful[d])[0]:
            if sf.evaluations >= budget:
                return False
            back = left.copy()
            back[j] = True
            new = val.copy()
            new[l], new[d] = vl, sf.value(d, back)
            e = int(assign[j])
            if e >= 0:
                new[e] = sf.value(e, (assign == e) & (np.arange(m) != j))
            if _key(new) > _key(val):
                assign[list(grp)] = l
                assign[j] = d
                val[:] = new
                return True
    return False


def _threshold_sets(sf: SetFlow, t: int, order: list[int], want: np.ndarray) -> np.ndarray | None:
    """Targets in order each keep a minimal set reaching flow t (reverse delete), or None if one cannot.

    Each target starts from every UAV still available and drops, first, those the later targets want
    most (want (L, M): how much each target's flow loses without the UAV).
    """
    m = want.shape[1]
    avail = np.ones(m, dtype=bool)
    assign = np.full(m, -1)
    for pos, l in enumerate(order):
        if sf.value(l, avail) < t:
            return None
        mine = avail.copy()
        later = want[order[pos + 1 :]].sum(axis=0)
        for i in sorted(np.nonzero(mine)[0], key=lambda i: (-later[i], want[l, i], i)):
            mine[i] = False
            if sf.value(l, mine) < t:
                mine[i] = True
        assign[mine] = l
        avail &= ~mine
    return assign


def _wants(sf: SetFlow, m: int, full: np.ndarray) -> np.ndarray:
    """(L, M): how much each target's max-flow over every UAV loses without each UAV (scaled)."""
    everyone = np.ones(m, dtype=bool)
    want = np.zeros((sf.n_t, m))
    for l in range(sf.n_t):
        for i in range(m):
            x = everyone.copy()
            x[i] = False
            want[l, i] = full[l] - sf.value(l, x)
    return want


def _threshold(sf: SetFlow, full: np.ndarray, want: np.ndarray, rel_tol: float = 0.01) -> np.ndarray:
    """Bisection on the weakest flow t: the largest t (to rel_tol) that _threshold_sets can reach.

    Targets choose scarcest first; if no order-preserving attempt serves every target, other orders
    (rotations, then every permutation for L ≤ 4) are tried at the smallest positive flow.
    """
    n_t, m = want.shape
    order = sorted(range(n_t), key=lambda l: (full[l], l))  # the scarcest target chooses first
    lo, hi = 0, int(full.min(initial=0))
    best = None
    while hi - lo > max(1, int(rel_tol * hi)):
        mid = (lo + hi) // 2
        got = _threshold_sets(sf, mid, order, want)
        if got is None:
            hi = mid
        else:
            lo, best = mid, got
    if best is None and hi > 0:
        orders = itertools.permutations(order) if n_t <= 4 else (order[r:] + order[:r] for r in range(n_t))
        for o in orders:
            best = _threshold_sets(sf, 1, list(o), want)
            if best is not None:
                break
    return best if best is not None else np.full(m, -1)


def search_assign(cap: np.ndarray, budget: int = 3000) -> SearchResult:
    """Disjoint UAV sets for the L targets of cap (L, K, K), maximising the sorted max-flows (min first).

    Two starts — greedy (the weakest target takes the UAV it gains most from) and bisection on the
    weakest flow with reverse delete — each improved by local search; the lexicographically better wins.
    budget: the number of max-flow evaluations the search may spend (deterministic, no clock).
    """
    sf = SetFlow(cap)
    n_t, k, _ = cap.shape
    m = k - 2
    everyone = np.ones(m, dtype=bool)
    full = np.array([sf.value(l, everyone) for l in range(n_t)], dtype=np.int64)
    best: tuple[tuple[int, ...], np.ndarray, np.ndarray] | None = None
    for start in ("greedy", "bisection"):
        if start == "greedy":
            assign, val = _greedy(sf, m, full)
        else:
            assign = _threshold(sf, full, _wants(sf, m, full))
            val = np.array([sf.value(l, assign == l) for l in range(n_t)], dtype=np.int64)
        share = sf.evaluations + (budget - sf.evaluations) // (2 if start == "greedy" else 1)
        assign, val = _improve(sf, assign, val, share)
        if best is None or _key(val) > best[0]:
            best = (_key(val), assign.copy(), val.copy())
    assert best is not None
    _, assign, val = best
    sets = np.stack([assign == l for l in range(n_t)]) if n_t else np.zeros((0, m), dtype=bool)
    return SearchResult(
        sets=sets,
        flows_db=val / sf.scale,
        bound_db=float(full.min() / sf.scale) if n_t else 0.0,
        evaluations=sf.evaluations,
    )
