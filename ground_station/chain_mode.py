"""The ground station's "chains" mode (our extension, design.md §5): plans, prediction, make-before-break.

Holds the ``ChainPlanner`` and its last plan, predicts each target's position ``lookahead_s`` ahead
from its last two reports, and turns a plan into a topology. A target whose planned chain does not
hold yet (no capacity at the current positions) keeps its previous chains that still do, next to the
new one (make before break), until the new chain holds: ``settle`` then drops them. A chain not
routed before waits for admission (ground_station.admission) before it carries traffic; a target's old
chains are kept until its planned chain is admitted. After a restart, the chains and slots of the topology
found on the bus are kept (``resume``, ``resumed``) until the planner is warm (``ready``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ground_station.admission import Admission, Key
from ground_station.chains import Box, ChainLimits
from ground_station.flows import tolerance
from ground_station.model import LossTable, Topology
from ground_station.planner import ChainPlanner, Slot, service_probability
from ground_station.reconfigure import from_chains
from splat.pathloss import PathLossModel
from splat.terrain import SiteTerrain
from uavrelay.limits import chain_margins_db
from uavrelay.messages import Tick, TopologyMsg
from uavrelay.scenario import Scenario

Chains = list[list[tuple[int, ...]]]  # per target, its chains (UAV ids base → target)


def chain_planner(scn: Scenario, model: PathLossModel) -> ChainPlanner:
    """The planner of a scenario: airspace inset 100 m (30 m from ceiling and Δh), σ ≥ 1 dB."""
    a, rc = scn.airspace, scn.reconfiguration
    box = Box(
        a.x_min_m + 100, a.x_max_m - 100, a.y_min_m + 100, a.y_max_m - 100, a.z_max_m - 30, a.clearance_m + 30
    )
    site = SiteTerrain(model.terrain, model.frame)  # type: ignore[arg-type]
    limits = [
        ChainLimits(scn.base.max_loss_db, scn.links.uav_max_loss_db, scn.links.uav_min_loss_db, t.max_loss_db)
        for t in scn.targets
    ]
    sigma = max(scn.fading.shadowing_sigma_db, 1.0)
    base = np.asarray(scn.base.pos_enu_m)
    return ChainPlanner(
        model.loss_db,
        site.height_bilinear_enu,
        base,
        limits,
        box,
        sigma,
        rc.service_goal,
        rc.max_relays,
        rc.trunk_max,
        scn.mpc.speed_polygon == "octagon",
    )


def _model_only(table: LossTable) -> LossTable:
    """The table without its measured (faded) losses: the model's losses at the current positions."""
    return dataclasses.replace(table, measured_base_db=None, measured_uav_db=None, measured_target_db=None)


class ChainMode:
    """Plans and make-before-break state of the "chains" ground station."""

    def __init__(self, scn: Scenario, model: PathLossModel) -> None:
        self.scn = scn
        self.planner = chain_planner(scn, model)
        self.plan: Any = None  # a FleetPlan (a RoadmapFleet in ground_station.roadmap_mode)
        self.fleet: set[int] = set()  # the UAVs the plan was made for
        self.reports: list[list[tuple[float, np.ndarray]]] = [[] for _ in scn.targets]
        self.old: dict[int, list[tuple[int, ...]]] = {}  # per target, chains kept until its new one holds
        self.note = ""
        rc = scn.reconfiguration
        self.admission = Admission(rc.admit_ticks, rc.admit_p, scn.to_hop_limits())
        self.ready = False  # set by warm_up once every layout is searched: the planner may plan
        self.held: Chains = [[] for _ in scn.targets]  # the chains resumed from the bus (no plan yet)
        self.held_slots: dict[int, Slot] = {}

    def warm_up(self, stop: Callable[[], bool] = lambda: False) -> bool:
        """Search every layout for the targets' start positions and the fleet sizes of the scenario.

        The first search of a layout is cold (several starts, large steps); later ones start from its
        last plan. Done before the first plan, the lockstep deadline never waits for a cold search.
        `stop` is asked before each layout (True ends it early). Sets and returns ``ready``.
        """
        tg = [np.asarray(t.start_enu_m, dtype=np.float64) for t in self.scn.targets]
        for m in sorted({sum(u.start_t_s <= 0 for u in self.scn.uavs), len(self.scn.uavs)}):
            if not self.planner.search_all(m, tg, stop):
                return False
        self.ready = True
        return True

    def resume(self, msg: TopologyMsg) -> None:
        """Hold the chains (routed and pending) and slots of a topology found on the bus (after a restart)."""
        self.admission.resume(msg.paths)
        held: Chains = [[] for _ in self.scn.targets]
        for entry in [*msg.paths, *msg.pending]:
            l, chain = int(entry[0]), tuple(int(u) for u in entry[1])
            if 0 <= l < len(held) and chain and chain not in held[l]:
                held[l].append(chain)
        self.held = held
        self.held_slots = {int(u): (float(p[0]), float(p[1]), float(p[2])) for u, p in msg.slots.items()}
        self.fleet = set(msg.uavs)
        self.note = "resumed from the bus"

    def resumed(self, table: LossTable, current: Topology | None) -> Topology:
        """The held chains whose UAVs are all in the table, with their slots: no planner needed.

        A chain with a UAV that is gone is dropped for good. Held chains that no longer fit together
        (they end at the same UAV) are all dropped rather than guessed at.
        """
        live = set(table.uav_ids)
        self.held = [[c for c in cs if set(c) <= live] for cs in self.held]
        self.held_slots = {u: s for u, s in self.held_slots.items() if u in live}
        try:
            topo = self._topology(table, self.held, current)
        except ValueError:
            self.held, self.held_slots = [[] for _ in self.held], {}
            topo = self._topology(table, self.held, current)
        self.admission.publish(self.held)
        return topo

    def slots(self) -> dict[int, Slot] | None:
        """Each UAV's slot (ENU m): the plan's, or the held ones before the first plan."""
        return self.plan.slots if self.plan is not None else (self.held_slots or None)

    def observe(self, tick: Tick) -> None:
        """Keep each target's last two distinct reported positions (for its velocity)."""
        for l, p in enumerate(tick.targets_enu_m):
            h, q = self.reports[l], np.asarray(p, dtype=np.float64)
            if not h or not np.allclose(h[-1][1], q):
                h.append((tick.t_s, q))
                del h[:-2]

    def predicted_targets(self, t_s: float, ahead_s: float | None = None) -> list[np.ndarray]:
        """Each target's position ahead_s (default lookahead_s) after t_s, from its last two reports (ENU m).

        A target whose position has not changed for 1.5 of its last report intervals is taken to have
        stopped (a report repeating the same position is not seen as new).
        """
        ahead = self.scn.reconfiguration.lookahead_s if ahead_s is None else ahead_s
        out = []
        for h in self.reports:
            t1, p1 = h[-1]
            if len(h) < 2 or t_s - t1 > 1.5 * (t1 - h[-2][0]):
                out.append(p1)
                continue
            t0, p0 = h[-2]
            out.append(p1 + (p1 - p0) / (t1 - t0) * (t_s - t1 + ahead))
        return out

    def _topology(self, table: LossTable, chains: Chains, current: Topology | None) -> Topology:
        """from_chains with the scenario's capacity rule and the plan's note."""
        rc = self.scn.reconfiguration
        return from_chains(
            table,
            chains,
            current,
            rule=rc.capacity_rule,
            eps_c_db=rc.epsilon_c,
            offset_db=rc.margin_offset_db,
            reserve_db=rc.reserve_db,
            notes=(self.note,),
        )

    def _replan(self, tick: Tick, ids: list[int]) -> None:
        """A new plan (``plan``, ``note``) for the UAVs `ids` at the tick's positions."""
        pos = {u: np.asarray(tick.states[str(u)]["pos"], dtype=np.float64) for u in ids}
        speeds = {u: (self.scn.uav(u).s_bar_mps, self.scn.uav(u).vz_bar_mps) for u in ids}
        joined = sorted(set(ids) - self.fleet) if self.plan is not None else []  # they get a role now
        self.plan = self.planner.plan(ids, pos, speeds, self.predicted_targets(tick.t_s), self.plan, joined)
        lay = self.plan.layout
        p = [round(x, 3) for x in self.plan.service_p]
        self.note = f"planned trunk {lay.trunk}, branches {list(lay.branches)}, P {p}"

    def _planned(self) -> Chains:
        """The plan's chain per target (none for an unserved target)."""
        assert self.plan is not None
        return [[c] if c else [] for c in self.plan.chains]

    def topology(self, tick: Tick, table: LossTable, current: Topology | None) -> Topology:
        """Re-plan for the live UAVs of the table and return the topology, old chains kept where needed."""
        ids = list(table.uav_ids)
        self._replan(tick, ids)
        self.fleet = set(ids)
        planned = self._planned()
        model = _model_only(table)  # whether a chain is in place: shadowing must not decide a switch
        new = self._topology(model, planned, current)
        tol = tolerance(new.capacity)
        self.old = {}
        if current is not None:
            live = set(ids)
            for l in range(len(planned)):
                if new.flow[l] > tol or not planned[l]:  # in place, or the plan leaves it unserved
                    continue
                mine = [tuple(c) for c in planned[l]]
                olds = [
                    p.uavs
                    for p in current.paths[l]
                    if set(p.uavs) <= live and p.uavs not in mine and (l, p.uavs) not in self.extra()
                ]
                for ch in olds:
                    trial = [list(c) for c in planned]
                    trial[l] = [*trial[l], ch]
                    try:
                        topo = self._topology(model, trial, current)
                    except ValueError:  # it ends at a UAV that now talks to another target
                        continue
                    if topo.paths[l][-1].flow > tol:
                        self.old.setdefault(l, []).append(ch)
        return self._publish(table, planned, current)

    def _publish(self, table: LossTable, planned: Chains, current: Topology | None) -> Topology:
        """The topology of the planned and old chains (flows with the measured losses); admission told."""
        chains = self._with_old(planned)
        every = [[*c, *b] for c, b in zip(chains, self._beside(table, chains), strict=True)]
        self.admission.publish(every)
        return self._topology(table, every, current)

    def _beside(self, table: LossTable, chains: Chains) -> Chains:
        """Per target the routes published beside its planned and old chains (none here)."""
        return [[] for _ in chains]

    def extra(self) -> set[Key]:
        """The (target, chain) keys published by ``_beside``: never kept as old chains, no fade trigger."""
        return set()

    def _admitted(self, l: int, planned: Chains) -> bool:
        """True if target l's planned chain carries traffic."""
        return bool(planned[l]) and (l, tuple(planned[l][0])) in self.admission.routed

    def sense(self, tick: Tick) -> list[Key]:
        """Count the tick's measured losses for the waiting chains; those admitted now.

        A chain's model P is taken at the UAVs' positions in the tick and the targets' positions now,
        extrapolated from their reports.
        """
        if not self.admission.good or not all(self.reports):
            return self.admission.sense(tick.measured_db, lambda k: 0.0)
        where = {f"uav{u}": np.asarray(st["pos"], dtype=np.float64) for u, st in tick.states.items()}
        where["base"] = np.asarray(self.scn.base.pos_enu_m, dtype=np.float64)
        for l, p in enumerate(self.predicted_targets(tick.t_s, 0.0)):
            where[f"target{l}"] = p
        lim = self.admission.limits

        def p_of(key: Key) -> float:
            l, uavs = key
            if any(f"uav{u}" not in where for u in uavs):
                return 0.0
            margin = chain_margins_db(uavs, l, where, lim, self.planner.loss)
            return service_probability(margin, self.planner.sigma_db)

        return self.admission.sense(tick.measured_db, p_of)

    def admitted(self, table: LossTable, current: Topology | None) -> Topology:
        """The topology after an admission: a target whose planned chain is routed drops its old ones."""
        assert self.plan is not None
        planned = self._planned()
        for l in [l for l in self.old if self._admitted(l, planned)]:
            del self.old[l]
        return self._publish(table, planned, current)

    def settle(self, table: LossTable, current: Topology | None) -> Topology | None:
        """Drop the old chains of targets whose planned chain now holds: the new topology, or None."""
        if not self.old or self.plan is None:
            return None
        planned = self._planned()
        new = self._topology(_model_only(table), planned, current)
        tol = tolerance(new.capacity)
        done = [l for l in self.old if new.flow[l] > tol and self._admitted(l, planned)]
        if not done:
            return None
        for l in done:
            del self.old[l]
        return self._publish(table, planned, current)

    def _with_old(self, planned: Chains) -> Chains:
        """The planned chains with each target's old chains kept next to them."""
        return [[*c, *self.old.get(l, [])] for l, c in enumerate(planned)]
