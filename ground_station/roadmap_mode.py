"""The ground station's "roadmap" planner (design.md §11, docs/planner.md): chains on the hop graph.

Same topology life cycle as the "chains" mode (``ground_station.chain_mode``: route admission, make
before break, slots on the bus, resuming after a restart); the plan comes from
``ground_station.roadmap_plan`` on the scenario's roadmap instead of a layout search:

- **Warm-up** (``warm_up``): the candidates' static losses from the cache (seconds) or computed
  (tens of seconds, in the ground station's warm-up thread), then the hop graph at
  ``roadmap_margin_sigma`` × σ, and one at ``roadmap_wide_sigma`` × σ whose chains are taken first
  (``ground_station.roadmap_tiers``). Only candidate → target losses are computed per plan, for the
  candidates within a target's range, and kept while the target stands still.
- **Interim rule** before the first plan (``interim``): every UAV gets a slot where it is, at least
  ``HOLD_ABOVE_M`` above terrain + clearance and under the ceiling, and no link: it holds position.
- **Targets**: a moving target's hop set holds along its track from where it is now (extrapolated
  from its reports) to where it will be ``lookahead_s`` on (``ground_station.roadmap_track``); only
  its columns of losses are recomputed.
- **Slots → UAVs**: the UAVs of a target's primary chain keep their candidates while its chains
  are unchanged; the other slots, second chains' included, go to the UAVs not kept by a linear
  assignment on squared flight time at the speed limits (3)–(4), a primary chain's slot weighted
  ``PRIMARY_WEIGHT`` times a second chain's (a UAV already at a slot costs nothing there, so it
  keeps it unless a shift is faster); then improved on the targets' summed outage
  (``ground_station.roadmap_assign``, ``roadmap_ready_assign``).
- **Spares**: UAVs with no relay slot wait where they shorten a chain's growth or turn (a moving
  target's next chain) or a repair (``spare_waits``, ``ground_station.roadmap_spares``), or stand by.
- **Repair**: a chain that lost a UAV stays the previous plan's chain (candidates, not UAVs), so the
  planner keeps it when its hops still hold and the lost UAV's candidate goes to a free UAV: one UAV
  flies to fill the gap instead of a new chain being flown from scratch.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ground_station.chain_mode import ChainMode
from ground_station.chains import Box
from ground_station.model import LossTable
from ground_station.planner import Slot, assign
from ground_station.roadmap import LIFT_M, BatchMap, free_space_range_m, neighbours
from ground_station.roadmap_assign import PRIMARY_WEIGHT, outage_assign
from ground_station.roadmap_braids import table_braids
from ground_station.roadmap_plan import RoadmapCore
from ground_station.roadmap_refine import Hop, refine
from ground_station.roadmap_setup import (
    default_cache_dir,
    is_cached,
    roadmap_spec,
    scenario_graph,
    static_losses,
)
from ground_station.roadmap_spares import extension_point, future_waits, repair_waits
from ground_station.roadmap_tiers import TieredCore
from ground_station.roadmap_track import TargetColumns, track_points
from ground_station.roadmap_types import RoadmapPlan, TargetHopSet
from splat.pathloss import PathLossModel
from splat.terrain import SiteTerrain
from uavrelay.messages import Tick
from uavrelay.scenario import Scenario

HOLD_ABOVE_M = 30.0  # the interim hold height: at least this far above terrain + clearance
MIN_SEP_M = 150.0  # two relays' candidates at least this far apart (and beyond the UAV–UAV lower bound)


@dataclass(frozen=True)
class RoadmapFleet:
    """A roadmap plan with its UAVs: per target its chains of UAV ids, each UAV's slot (ENU m)."""

    plan: RoadmapPlan
    chains_uav: tuple[tuple[tuple[int, ...], ...], ...]
    owner: dict[int, int]  # candidate index → UAV id
    slots: dict[int, Slot]  # UAV id → slot


class RoadmapMode(ChainMode):
    """Plans of the "roadmap" ground station (its state beyond ChainMode's: the roadmap, hop sets)."""

    def __init__(
        self,
        scn: Scenario,
        model: PathLossModel,
        cache_dir: Path | str | None = "default",
        batch_map: BatchMap | None = None,
    ) -> None:
        """`batch_map`: how a cold warm-up evaluates its loss batches (a shell's ``LossPool.map``)."""
        super().__init__(scn, model)
        self.batch_map = batch_map
        self.model = model
        self.site = SiteTerrain(model.terrain, model.frame)  # type: ignore[arg-type]
        rc = scn.reconfiguration
        self.spec = roadmap_spec(scn, rc.roadmap_step_m, rc.roadmap_margin_sigma)
        self.cache_dir = (
            default_cache_dir()
            if cache_dir == "default"
            else (None if cache_dir is None else Path(cache_dir))
        )
        self.core: RoadmapCore | None = None
        self.cache_hit = False
        self.columns: TargetColumns | None = None  # the targets' loss columns (after the warm-up)
        self._pos: dict[int, np.ndarray] = {}  # the last tick's UAV positions (ENU m)
        self.braids: list[list[tuple[int, ...]]] = [[] for _ in scn.targets]

    def cached(self) -> bool:
        """True if the roadmap's static losses are in the cache (the warm-up is then a read)."""
        return is_cached(self.scn, self.spec, self.cache_dir)

    def warm_up(self, stop: Callable[[], bool] = lambda: False) -> bool:
        """Load (or compute) the static losses and build the hop graph; sets and returns ``ready``."""
        if stop():
            return False
        try:
            site = self.site.height_bilinear_enu
            losses, self.cache_hit = static_losses(
                self.scn, self.spec, self.model.loss_db, site, self.cache_dir, self.batch_map
            )
        except RuntimeError:  # the shell closed its loss pool because it is stopping
            if stop():
                return False
            raise
        rc = self.scn.reconfiguration
        graph = scenario_graph(self.scn, losses, self.spec.margin_db)
        sep = max(MIN_SEP_M, free_space_range_m(self.scn.links.uav_min_loss_db, self.scn.propagation.f_mhz))
        wide_db = rc.roadmap_wide_sigma * max(self.scn.fading.shadowing_sigma_db, 0.0)
        if wide_db > self.spec.margin_db:  # wide chains first (ground_station.roadmap_tiers)
            wide = scenario_graph(self.scn, losses, wide_db)
            self.core = TieredCore(
                graph, losses.points, sep, wide, rc.roadmap_near_chains, rc.roadmap_flown_cost
            )
        else:
            self.core = RoadmapCore(graph, losses.points, sep, rc.roadmap_near_chains, rc.roadmap_flown_cost)
        f_mhz, tg = self.scn.propagation.f_mhz, self.scn.targets
        # the loss through self.model at each call: a shell (or a test) may wrap the model after this
        self.columns = TargetColumns(
            losses.points, lambda tx, rx: self.model.loss_db(tx, rx), [t.max_loss_db for t in tg],
            [self.spec.target_range_m(t.max_loss_db, f_mhz) for t in tg], self.spec.margin_db,
            rc.roadmap_track_step_m, rc.roadmap_target_two_way,
        )  # fmt: skip
        self.ready = True
        return True

    def interim(self, tick: Tick, live: list[int]) -> dict[int, Slot]:
        """The interim rule's slots: each live UAV where it is, at a safe height (kept once given)."""
        a = self.scn.airspace
        for u in live:
            if u in self.held_slots:
                continue
            p = np.asarray(tick.states[str(u)]["pos"], dtype=np.float64)
            floor = float(self.site.height_bilinear_enu(p[:1], p[1:2])[0]) + a.clearance_m + HOLD_ABOVE_M
            z = min(max(float(p[2]), floor), max(floor, a.z_max_m - 10.0))
            self.held_slots[u] = (float(p[0]), float(p[1]), z)
        self.held_slots = {u: s for u, s in self.held_slots.items() if u in live}
        return self.held_slots

    def target_hops(self, l: int, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidates whose hop to target l at pos holds at the margin both ways, and their margins (dB)."""
        assert self.columns is not None
        return self.columns.hops(l, pos)

    def hop_set(self, l: int, now: np.ndarray, ahead: np.ndarray) -> TargetHopSet:
        """Target l's hop set: candidates that hold along its track now → ahead (``roadmap_track``),
        with the world's-direction set only under ``roadmap_relays_within_bound``."""
        assert self.columns is not None
        got = self.columns.hop_set(l, now, ahead)
        keep = self.scn.reconfiguration.roadmap_relays_within_bound
        return got if keep else TargetHopSet(got.idx, got.margin_db)

    def plan_for(
        self,
        ids: list[int],
        pos: dict[int, np.ndarray],
        now: list[np.ndarray],
        ahead: list[np.ndarray],
        previous: RoadmapFleet | None,
        carried: frozenset[int] = frozenset(),
    ) -> RoadmapFleet:
        """The plan for the UAVs `ids` at `pos`, targets now and `lookahead_s` on (ENU m).

        carried: the targets whose previous primary chain is routed (it carries them while the new
        one is flown; ``roadmap_ready_assign``).
        """
        core = self.core
        assert core is not None
        hops = [self.hop_set(l, now[l], ahead[l]) for l in range(len(self.scn.targets))]
        live = set(ids)
        prev_plan, prev_owner = None, {}
        if previous is not None:
            prev_owner = {c: u for c, u in previous.owner.items() if u in live}
            # a chain with a lost UAV is kept whole: repaired, the lost UAV's candidate goes to a free
            # UAV while the others hold theirs (the planner still replaces the chain if a hop broke)
            prev_plan = previous.plan
        rc = self.scn.reconfiguration
        plan = core.plan(hops, len(ids), prev_plan, redundancy=rc.roadmap_redundancy, carried=carried)
        nodes = plan.relays
        # a target whose chains are unchanged (and all held) keeps its primary chain's UAVs (a second
        # chain's UAV may fill another target's gap). The other slots go by assignment to every UAV
        # not kept, the primary chains' weighted PRIMARY_WEIGHT times the second chains': a lost relay
        # is replaced by the nearest UAV, a second chain's if that is nearer than a spare (the spare
        # then takes its place), a primary chain's UAVs stay when a join adds a second chain, and a
        # chain grown by one relay shifts its UAVs one slot each rather than one UAV flying its length
        old = previous.plan.chains if previous is not None else ()
        primary = {c for cs in plan.chains if cs for c in cs[0]}
        same = [
            c
            for l, cs in enumerate(plan.chains)
            if l < len(old) and cs == old[l] and all(v in prev_owner for ch in cs for v in ch)
            for ch in cs[:1]
            for c in ch
        ]
        owner = {c: prev_owner[c] for c in same}
        free = [u for u in ids if u not in owner.values()]
        todo = [c for c in nodes if c not in owner]
        speeds = {u: (self.scn.uav(u).s_bar_mps, self.scn.uav(u).vz_bar_mps) for u in ids}
        octagon = self.scn.mpc.speed_polygon == "octagon"
        if todo:
            w = [PRIMARY_WEIGHT if c in primary else 1.0 for c in todo]
            got = assign(free, pos, speeds, core.points[todo], octagon, w)
            owner.update(zip(todo, got, strict=True))
            if rc.roadmap_ready_assign:
                hold = [
                    float("inf") if standing(n, a) else rc.lookahead_s
                    for n, a in zip(now, ahead, strict=True)
                ]
                owner = outage_assign(
                    plan.chains, previous, owner, todo, pos, speeds, core.points, octagon, w, hold, carried,
                    self.spec.lattice.step_m,
                )  # fmt: skip
        # a second chain the previous plan had, with the same UAVs on it, holds its slots too
        same += [
            c
            for l, cs in enumerate(plan.chains)
            for ch in cs[1:]
            if l < len(old) and ch in old[l] and all(prev_owner.get(v) == owner[v] for v in ch)
            for c in ch
        ]
        where = self.slot_points(plan, nodes, same, previous, now, ahead)
        slots = {owner[c]: _slot(where[c]) for c in nodes}
        spares = [u for u in ids if u not in slots]
        if spares and nodes and rc.roadmap_spare_slots:
            at = self.spare_waits(plan, nodes, len(spares), now, ahead)
            got = assign(spares, pos, speeds, core.points[at], octagon) if len(at) else ()
            slots.update({u: _slot(core.points[c]) for c, u in zip(at, got, strict=True)})
        chains_uav = tuple(tuple(tuple(owner[v] for v in c) for c in cs) for cs in plan.chains)
        return RoadmapFleet(plan, chains_uav, owner, slots)

    def spare_waits(
        self, plan: RoadmapPlan, nodes: list[int], n: int, now: list[np.ndarray], ahead: list[np.ndarray]
    ) -> np.ndarray:
        """Candidates where up to n spares wait (``ground_station.roadmap_spares``), most useful first.

        First, per moving target whose chain's end will not reach it two look-aheads on, an
        extension point, or where there is none the new relays of its next chain there
        (``roadmap_future_waits``); then points spread over the primary chains' relays
        (``repair_waits``, k-centre): if the plan leaves a target unserved (standing by, a spare would
        fly towards it), or with ``roadmap_spare_cover`` where no second chain's relay is near. Other
        spares get no slot: they stand by.
        """
        core = self.core
        assert core is not None
        adj = core.graph.adj
        waits: list[int] = []
        for l, cs in enumerate(plan.chains):
            if len(waits) >= n or not cs or standing(now[l], ahead[l]):
                continue
            far_idx, far_margin = self.target_hops(l, 2.0 * ahead[l] - now[l])
            end = cs[0][-1]
            if np.any(far_idx == end):
                continue  # the chain's end still reaches the target there
            taken = core.points[np.asarray(nodes + waits, dtype=np.int64)]
            x = extension_point(
                core.points, neighbours(adj.indptr, adj.indices, np.array([end])), far_idx, far_margin,
                taken, core.sep_m,
            )  # fmt: skip
            if x is not None:
                waits.append(x)
            elif self.scn.reconfiguration.roadmap_future_waits:
                nxt = core.future_chain(plan, l, TargetHopSet(far_idx, far_margin))
                if nxt is not None:
                    waits += future_waits(core.points, nxt, cs[0], taken, core.sep_m, n - len(waits))
        if len(waits) < n and (self.scn.reconfiguration.roadmap_spare_cover or not all(plan.chains)):
            waits += repair_waits(core.points, plan.chains, nodes, waits, n - len(waits), core.sep_m)
        return np.asarray(waits, dtype=np.int64)

    def slot_points(
        self,
        plan: RoadmapPlan,
        nodes: list[int],
        kept: list[int],
        previous: RoadmapFleet | None,
        now: list[np.ndarray],
        ahead: list[np.ndarray],
    ) -> dict[int, np.ndarray]:
        """Each planned candidate's slot (ENU m): a kept one where it was; a new one at its lattice point,
        moved to widen its hops (``ground_station.roadmap_refine``) unless ``roadmap_refine`` is off."""
        core = self.core
        assert core is not None
        held = {}  # kept candidates whose UAV had a slot: there
        if previous is not None:
            slot_of = {c: previous.slots.get(u) for c, u in previous.owner.items()}
            held = {c: slot_of[c] for c in kept if slot_of.get(c) is not None}
        pos = np.array([held.get(c, core.points[c]) for c in nodes], dtype=np.float64).reshape(-1, 3)
        movable = [k for k, c in enumerate(nodes) if c not in held]
        if not self.scn.reconfiguration.roadmap_refine or not movable:
            return dict(zip(nodes, pos, strict=True))
        at = {c: k for k, c in enumerate(nodes)}
        scn, a = self.scn, self.scn.airspace
        base = np.asarray(scn.base.pos_enu_m, dtype=np.float64)[None, :]
        hops: dict[tuple[object, ...], Hop] = {}
        for l, cs in enumerate(plan.chains):
            ends = track_points(now[l], ahead[l], scn.reconfiguration.roadmap_track_step_m)
            for ch in cs:
                hops.setdefault(("base", ch[0]), Hop(at[ch[0]], None, base, scn.base.max_loss_db))
                for u, v in itertools.pairwise(ch):
                    key = ("uav", min(u, v), max(u, v))
                    hops.setdefault(key, Hop(at[u], at[v], np.zeros((0, 3)), scn.links.uav_max_loss_db,
                                             scn.links.uav_min_loss_db))  # fmt: skip
                hops.setdefault(
                    ("target", l, ch[-1]), Hop(at[ch[-1]], None, ends, scn.targets[l].max_loss_db)
                )
        step = self.spec.lattice.step_m
        # the candidates' height band (ground_station.roadmap.candidates)
        box = Box(a.x_min_m, a.x_max_m, a.y_min_m, a.y_max_m, a.z_max_m - LIFT_M, a.clearance_m + LIFT_M)
        out = refine(
            pos, movable, list(hops.values()), np.zeros((0, 3)), self.model.loss_db,
            self.site.height_bilinear_enu, box, step, max(scn.fading.shadowing_sigma_db, 0.0),
            self.spec.margin_db, core.sep_m, reach_m=step, clear_m=a.clearance_m,
        )  # fmt: skip
        return dict(zip(nodes, out, strict=True))

    def _replan(self, tick: Tick, ids: list[int]) -> None:
        """A new plan for the UAVs `ids` at the tick's positions (``plan``, ``note``)."""
        pos = {u: np.asarray(tick.states[str(u)]["pos"], dtype=np.float64) for u in ids}
        now = self.predicted_targets(tick.t_s, 0.0)
        ahead = self.predicted_targets(tick.t_s)
        prev = self.plan
        carried = frozenset(
            l
            for l, cs in enumerate(prev.chains_uav if prev is not None else ())
            if cs and (l, tuple(cs[0])) in self.admission.routed
        )
        self.plan = self.plan_for(ids, pos, now, ahead, prev, carried)
        p = self.plan.plan
        relays = [len(cs[0]) if cs else 0 for cs in p.chains]
        margins = [round(float(ms[0]), 2) if ms else None for ms in p.margins_db]
        spare = [len(cs) - 1 for cs in p.chains]
        planned = [[list(c) for c in cs] for cs in self.plan.chains_uav]
        self.note = (
            f"roadmap: relays {relays}, fewest {list(p.fewest)}, margins {margins} dB, second chains {spare}"
            f", planned {planned}"
        )

    def observe(self, tick: Tick) -> None:
        """ChainMode's target reports, and the UAVs' positions (for the braids' eligible UAVs)."""
        super().observe(tick)
        self._pos = {int(u): np.asarray(st["pos"], dtype=np.float64) for u, st in tick.states.items()}

    def _beside(self, table: LossTable, chains: list[list[tuple[int, ...]]]) -> list[list[tuple[int, ...]]]:
        """Each target's braids (``ground_station.roadmap_braids``), beside its planned and old chains.

        Braids run through the UAVs within ``slot_hold_m`` of their slots (they fly without link
        goals there, so a braid never holds a UAV back), at ``roadmap_braid_sigma`` × σ a hop.
        """
        rc, hold_m = self.scn.reconfiguration, self.scn.slot_hold_m()
        prev, self.braids = self.braids, [[] for _ in chains]
        if rc.roadmap_braids > 0 and hold_m > 0 and self.plan is not None:
            near = {
                u for u, s in self.plan.slots.items()
                if u in self._pos and float(np.linalg.norm(self._pos[u] - np.asarray(s))) <= hold_m
            }  # fmt: skip
            sigma = max(self.scn.fading.shadowing_sigma_db, 0.0)
            margin = rc.roadmap_braid_sigma * sigma
            n = rc.roadmap_braids
            self.braids = table_braids(table, near, chains, prev, n, margin, sigma, rc.admit_p)
        return self.braids

    def extra(self) -> set[tuple[int, tuple[int, ...]]]:
        """The braids published last, as (target, chain) keys."""
        return {(l, b) for l, bs in enumerate(self.braids) for b in bs}

    def _planned(self) -> list[list[tuple[int, ...]]]:
        """The plan's chains per target (primary first; none for an unserved target)."""
        assert self.plan is not None
        return [list(cs) for cs in self.plan.chains_uav]


def standing(now: np.ndarray, ahead: np.ndarray) -> bool:
    """True for a target that stands still: where it is now and `lookahead_s` on within 1 m (ENU m)."""
    return bool(np.allclose(now, ahead, atol=1.0))


def _slot(p: np.ndarray) -> Slot:
    """A candidate point as a slot tuple (ENU m)."""
    return (float(p[0]), float(p[1]), float(p[2]))
