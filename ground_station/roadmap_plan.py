"""Roadmap planner core (design.md §11): per target the fewest-relay, widest chain on the hop graph.

Pure: works on a ``ground_station.roadmap.HopGraph`` (hops that hold at a margin) and each target's
hop set (candidates whose hop to it holds). Every step is polynomial: per target one breadth-first
search from its hop set and a few layered bottleneck searches; nothing enumerates layouts.

The rule (``RoadmapCore.plan``):

1. **Priority** when the fleet is short: targets in order of their fewest relays k_l (then index);
   a target whose chain needs more UAVs than are left is skipped, the next ones still tried. So the
   fleet serves as many targets as it can, each with a chain that holds at the margin, rather than
   all targets with chains that do not. 1b: a reachable target every order leaves unserved is planned
   with a served one nearby as one three-terminal tree (``ground_station.roadmap_pairs``).
2. **Chain of a target**: from the base, or from a relay already placed (a shared tree: the new chain
   runs through that relay's chain), or from a prefix of the target's previous chain; the option
   with the fewest new relays whose chain has at most k + 1 relays (k: the fewest on the hop set; k
   itself where the world's direction alone needs one fewer, ``within_bound``), ties to the one that
   keeps most of the previous chain, then the widest (largest weakest-hop margin). A previous chain in service
   (routed: ``carried``) that still holds and reaches the target whole is kept instead if it has no
   more relays than that option and that option saves fewer than ``flown_cost`` UAVs per relay it
   flies to: a chain in place is not traded for a branch off another target's relay that saves a
   UAV but must be flown (a shorter chain, or a chain grown at its end, goes by the rule). For a
   target that had a chain, the relays after a start are the chain nearest its previous relays among
   those whose hops keep min(widest, NEAR_FLOOR_DB) (``near``: when a moving target's chain is
   re-routed, the UAVs in place fly least). New relays keep ``sep_m`` from every placed one (two
   UAVs never share a point).
3. **Redundancy**: UAVs left over give targets a second chain disjoint from every other relay (of at
   most k_l + 1 relays): first the targets that had one, then the most primary relays protected
   per UAV of the second chain, then the cheapest, then the weakest (smallest margin) first.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ground_station.roadmap import UNREACHED, HopGraph, fewest_relays, neighbours, within_bound
from ground_station.roadmap_layers import layered, layered_near, near_cost, towards
from ground_station.roadmap_pairs import paired
from ground_station.roadmap_seconds import place_seconds
from ground_station.roadmap_types import (
    BoolArray,
    Counts,
    FloatArray,
    IntArray,
    Nodes,
    PlanInputs,
    RoadmapPlan,
    TargetHopSet,
    _Option,
    _State,
    old_chain,
    others_near,
)

TOP_OPTIONS = 3  # chain options searched in full per target (the best by new relays, reuse, prefix margin)
NEAR_FLOOR_DB = 0.5  # a re-planned chain near its old one keeps at least this margin (or the widest's)


class RoadmapCore:
    """The hop graph with what every plan reuses: its pattern, edge list and the base's hop distances."""

    def __init__(
        self, graph: HopGraph, points: FloatArray, sep_m: float, near: bool = True, flown_cost: float = 0.0
    ) -> None:
        """`near`: a target's re-planned chain runs near its previous one (``layered_near``).

        `flown_cost`: a target's routed previous chain, whole, is kept against an option of fewest new
        relays that saves fewer than this many UAVs per relay it flies to and is no shorter (rule 2;
        0: off).
        """
        self.near = near
        self.flown_cost = flown_cost
        self.graph = graph
        self.points = np.asarray(points, dtype=np.float64)
        self.sep_m = sep_m
        self.pattern = graph.adj.astype(bool).astype(np.int8).tocsr()
        coo = graph.adj.tocoo()
        self.rows, self.cols = coo.row.astype(np.int64), coo.col.astype(np.int64)
        self.edge_margin = coo.data - 1.0
        self.base_margin = np.full(graph.n, -np.inf)
        self.base_margin[graph.base_idx] = graph.base_margin_db
        self.tree = cKDTree(self.points)
        self.counts = Counts()
        self.d_base = self.bfs(graph.base_idx, np.ones(graph.n, dtype=bool))

    def bfs(self, sources: IntArray, allowed: BoolArray, max_depth: int | None = None) -> IntArray:
        """Relay counts D(v) from the sources (1 on them) through allowed candidates; UNREACHED elsewhere."""
        self.counts.bfs += 1
        dist = np.full(self.graph.n, UNREACHED, dtype=np.int64)
        src = np.asarray(sources, dtype=np.int64)
        src = src[allowed[src]]
        if src.size == 0:
            return dist
        free = allowed.copy()  # allowed and not reached yet
        frontier = np.unique(src)  # sorted, as every later frontier
        dist[frontier] = 1
        free[frontier] = False
        d = 1
        while frontier.size and (max_depth is None or d < max_depth):
            d += 1
            nbrs = neighbours(self.pattern.indptr, self.pattern.indices, frontier)
            reached = np.zeros(self.graph.n, dtype=bool)
            reached[nbrs[free[nbrs]]] = True  # the graph is symmetric: a row's neighbours
            frontier = np.flatnonzero(reached)
            dist[frontier] = d
            free[frontier] = False
        return dist

    def hop_margin(self, a: int, b: int) -> float:
        """Margin (dB) of the hop a–b, −inf if it does not hold."""
        row = slice(self.graph.adj.indptr[a], self.graph.adj.indptr[a + 1])
        hit = np.flatnonzero(self.graph.adj.indices[row] == b)
        return float(self.graph.adj.data[row][hit[0]] - 1.0) if hit.size else -np.inf

    def prefix_margin(self, chain: Nodes) -> float:
        """Weakest hop margin (dB) of base → relays (−inf if a hop does not hold; +inf for no relay)."""
        if not chain:
            return np.inf
        m = [float(self.base_margin[chain[0]])]
        m += [self.hop_margin(a, b) for a, b in itertools.pairwise(chain)]
        return min(m)

    def chain_margin(self, chain: Nodes, tgt: TargetHopSet) -> float:
        """Weakest hop margin (dB) of a chain base → relays → target (−inf if a hop does not hold)."""
        if not chain:
            return -np.inf
        hit = np.flatnonzero(tgt.idx == chain[-1])
        return min(self.prefix_margin(chain), float(tgt.margin_db[hit[0]]) if hit.size else -np.inf)

    def _options(
        self,
        st: _State,
        allowed: BoolArray,
        d_t: IntArray,
        tgt: TargetHopSet,
        k: int,
        old: Nodes,
        share: bool,
    ) -> list[tuple[_Option, int]]:
        """Starts for a chain and the relays each adds after its prefix (all within k + 1 relays)."""
        out: list[tuple[_Option, int]] = []
        fb = self.graph.base_idx[allowed[self.graph.base_idx] & (d_t[self.graph.base_idx] >= 1)]
        if fb.size:
            out.append((_Option((), 0, 0, np.inf), int(d_t[fb].min())))
        prefixes: dict[Nodes, _Option] = {}
        if share:
            for pre in st.used.values():
                prefixes[pre] = _Option(pre, 0, 0, self.prefix_margin(pre))
        margin = np.inf
        for i, v in enumerate(old):
            pre = old[: i + 1]
            if (v in st.used and st.used[v] != pre) or (v not in st.used and not allowed[v]):
                break
            if v in st.used and not share:
                break
            margin = min(margin, self.base_margin[v] if i == 0 else self.hop_margin(old[i - 1], v))
            if not np.isfinite(margin):
                break
            new = sum(1 for x in pre if x not in st.used)
            prefixes[pre] = _Option(pre, new, i + 1, margin)
        tgt_set = set(int(x) for x in tgt.idx)
        for pre, opt in prefixes.items():
            u = pre[-1]
            if u in tgt_set and u not in st.ends and len(pre) <= k + 1:
                out.append((opt, 0))
            row = self.pattern.indices[self.pattern.indptr[u] : self.pattern.indptr[u + 1]]
            row = row[allowed[row] & (d_t[row] >= 1)]
            if row.size and len(pre) + int(d_t[row].min()) <= k + 1:
                out.append((opt, int(d_t[row].min())))
        return [(o, n) for o, n in out if len(o.prefix) + n <= k + 1 and len(o.prefix) + n > 0]

    def _chain(
        self,
        st: _State,
        tgt: TargetHopSet,
        k: int,
        old: Nodes,
        share: bool,
        avoid: BoolArray | None = None,
        in_service: bool = False,
    ) -> tuple[Nodes, float, int] | None:
        """The best chain for a target now: (nodes, margin, new relays), or None if none fits.

        New relays stay off `avoid` (other targets' previous chains) if a chain can; else it is ignored.
        in_service: `old` is routed (``flown_cost`` applies).
        """
        if avoid is not None:
            kept = self._chain_in(st, ~(st.blocked | avoid), tgt, k, old, share, in_service)
            if kept is not None:
                return kept
        return self._chain_in(st, ~st.blocked, tgt, k, old, share, in_service)

    def _chain_in(
        self,
        st: _State,
        allowed: BoolArray,
        tgt: TargetHopSet,
        k: int,
        old: Nodes,
        share: bool,
        in_service: bool = False,
    ) -> tuple[Nodes, float, int] | None:
        """_chain with new relays among the allowed candidates."""
        d_t = self.bfs(tgt.idx, allowed, k + 1)
        opts = self._options(st, allowed, d_t, tgt, k, old, share)
        # within the UAVs left, and off a prefix whose hops this graph does not hold (a wider graph's)
        opts = [(o, n) for o, n in opts if o.new + n <= st.left and o.margin_db > -np.inf]
        if not opts:
            return None
        opts.sort(key=lambda on: (on[0].new + on[1], -on[0].reuse, -on[0].margin_db))
        # the previous chain whole, still reaching the target (kept unless ``flown_cost`` says otherwise)
        whole = [(o, n) for o, n in opts if in_service and n == 0 and o.prefix == old]
        search = opts[:TOP_OPTIONS] + [on for on in whole if on not in opts[:TOP_OPTIONS]]
        tgt_margin = np.full(self.graph.n, -np.inf)
        tgt_margin[tgt.idx] = tgt.margin_db
        found: list[tuple[tuple[int, int, float], int, Nodes, float, int]] = []
        edges: tuple[IntArray, IntArray, FloatArray] | None = None
        cost: FloatArray | None = None
        for opt, n in search:
            if n == 0:
                nodes, margin = opt.prefix, min(opt.margin_db, float(tgt_margin[opt.prefix[-1]]))
            else:
                if opt.prefix:
                    adj, u = self.graph.adj, opt.prefix[-1]
                    row = slice(adj.indptr[u], adj.indptr[u + 1])
                    keep = allowed[adj.indices[row]]
                    first = adj.indices[row][keep].astype(np.int64)
                    val = np.minimum(opt.margin_db, adj.data[row][keep] - 1.0)  # the hops' margins
                else:
                    first = self.graph.base_idx[allowed[self.graph.base_idx]]
                    val = self.base_margin[first]
                if edges is None:
                    edges = towards(self.graph.adj.indptr, self.cols, self.edge_margin, d_t, k + 1)
                self.counts.bottleneck += 1
                got = layered(self.graph.n, first, val, d_t, n, tgt_margin, edges)
                if got is None:
                    continue
                if self.near and old:
                    if cost is None:
                        cost = near_cost(self.points, self.points[list(old)])
                    floor = min(got[1], NEAR_FLOOR_DB)
                    self.counts.bottleneck += 1
                    got = (
                        layered_near(self.graph.n, first, val, d_t, n, tgt_margin, edges, cost, floor) or got
                    )
                nodes, margin = opt.prefix + got[0], min(opt.margin_db, got[1])
            new = opt.new + n
            found.append(((new, -opt.reuse, -margin), n, nodes, margin, new))
        if not found:
            return None
        best = min(found, key=lambda f: f[0])
        # the previous chain whole is kept if no longer than the option of fewest new relays and if
        # that option saves fewer than flown_cost UAVs per relay it would fly to
        kept = [f for f in found if in_service and f[2] == old and len(old) <= len(best[2])]
        if kept and self.flown_cost > 0.0 and kept[0][0][0] < best[0][0] + self.flown_cost * best[1]:
            best = kept[0]
        _, _, nodes, margin, new = best
        return nodes, margin, new

    def _near(self, chains: Sequence[Nodes]) -> BoolArray:
        """Candidates within sep_m of the chains' relays."""
        out = np.zeros(self.graph.n, dtype=bool)
        for c in chains:
            for v in c:
                out[self.tree.query_ball_point(self.points[v], self.sep_m)] = True
                out[v] = True
        return out

    def _place(self, st: _State, chain: Nodes) -> None:
        """Take a chain's relays: mark them used, block candidates within sep_m, its end talks to a target."""
        for i, v in enumerate(chain):
            if v not in st.used:
                st.used[v] = chain[: i + 1]
                st.left -= 1
                st.blocked[self.tree.query_ball_point(self.points[v], self.sep_m)] = True
                st.blocked[v] = True
        st.ends.add(chain[-1])

    def plan(
        self,
        hops: Sequence[TargetHopSet],
        budget: int,
        previous: RoadmapPlan | None = None,
        redundancy: bool = True,
        share: bool = True,
        carried: frozenset[int] = frozenset(),
    ) -> RoadmapPlan:
        """Chains for every target the budget (UAVs) allows; see the module's rule.

        carried: the targets whose previous primary chain is in service (routed; ``flown_cost``).

        The primary chains are placed in priority order: fewest relays first. When that order leaves
        a reachable target unserved, the reverse order (the costliest first, so the cheaper ones branch
        off its chain) and the previous plan's order are tried too; the plan serving most targets wins,
        ties to the one keeping most of the previous plan's targets (a target being served or flown to
        is not dropped for one not yet planned), then to the fewest relays (spares left for second
        chains and repairs), then to the previous order, then to the first tried.
        """
        n_t = len(hops)
        fewest = [self._fewest(h) for h in hops]
        first = sorted(range(n_t), key=lambda l: (fewest[l] is None, fewest[l] or 0, l))
        orders = [tuple(first)]
        reach = [l for l in first if fewest[l] is not None]
        prev_order = tuple(previous.order) if previous is not None and len(previous.order) == n_t else None
        mine = [
            self._near(previous.chains[l]) if previous and l < len(previous.chains) else None
            for l in range(n_t)
        ]
        inp = PlanInputs(hops, fewest, budget, previous, mine, share, carried)
        best = self._primaries(orders[0], inp)
        if any(not best[1][l] for l in reach):
            rest = [l for l in first if fewest[l] is None]
            more = [tuple(sorted(reach, key=lambda l: (-(fewest[l] or 0), l)) + rest)]
            if prev_order is not None:
                more.append(prev_order)
            tried = [best]
            for o in more:
                if o not in orders:
                    orders.append(o)
                    tried.append(self._primaries(o, inp))
            for p in paired(self, tried[0], inp)[:1]:
                orders.append(p[3])
                tried.append(p)

            had = {l for l in range(n_t) if old_chain(previous, l, 0)}

            def key(i: int) -> tuple[int, int, int, bool, int]:
                served = [l for l, cs in enumerate(tried[i][1]) if cs]
                kept = sum(1 for l in served if l in had)
                return (-len(served), -kept, len(tried[i][0].used), orders[i] != prev_order, i)

            best = tried[min(range(len(tried)), key=key)]
        st, chains, margins, order = best
        if redundancy:
            seconds = (st, hops, fewest, chains, margins, order, previous, others_near(mine))
            place_seconds(self._chain, self._place, *seconds)
        return RoadmapPlan(
            tuple(tuple(c) for c in chains),
            tuple(tuple(m) for m in margins),
            tuple(fewest),
            tuple(order),
        )

    def _primaries(
        self, order: tuple[int, ...], inp: PlanInputs
    ) -> tuple[_State, list[list[Nodes]], list[list[float]], tuple[int, ...]]:
        """The primary chains placed in one priority order: (state, chains, margins, order)."""
        st = _State(np.zeros(self.graph.n, dtype=bool), inp.budget)
        chains: list[list[Nodes]] = [[] for _ in inp.hops]
        margins: list[list[float]] = [[] for _ in inp.hops]
        others = others_near(inp.mine)
        for l in order:
            k = inp.fewest[l]
            if k is None:
                continue
            old = old_chain(inp.previous, l, 0)
            one = inp.hops[l].one_way  # within one relay of the bound's k_l first, else served anyway
            k_l = None if one is None else fewest_relays(self.d_base, one, False)
            for kk in dict.fromkeys((within_bound(k, k_l), k)):
                got = self._chain(st, inp.hops[l], kk, old, inp.share, others(l), l in inp.carried)
                if got is not None:
                    break
            if got is not None:
                self._place(st, got[0])
                chains[l].append(got[0])
                margins[l].append(got[1])
        return st, chains, margins, order

    def future_chain(self, plan: RoadmapPlan, l: int, tgt: TargetHopSet) -> Nodes | None:
        """Target l's chain for a hop set it will have (where it is going), beside the plan's chains.

        The chain the rule (2.) would pick for that hop set with the plan's relays in place (its own
        chain's prefix kept, shared relays allowed, new relays ``sep_m`` apart from placed ones), with no
        UAV budget: the moving target's next chain, whose new relays spares can wait at. None if
        the target has no chain in the plan or none reaches that hop set.
        """
        if l >= len(plan.chains) or not plan.chains[l]:
            return None
        k = self._fewest(tgt)
        if k is None:
            return None
        st = _State(np.zeros(self.graph.n, dtype=bool), self.graph.n)
        for cs in plan.chains:
            for ch in cs:
                self._place(st, ch)
        got = self._chain(st, tgt, k, plan.chains[l][0], True)
        return None if got is None else got[0]

    def _fewest(self, tgt: TargetHopSet) -> int | None:
        """k_l: the fewest relays of a chain to the target on the whole graph (None: none)."""
        return fewest_relays(self.d_base, tgt.idx, False)
