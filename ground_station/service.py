"""The ground station's decisions without I/O: when to reconfigure, the loss table, the published topology.

Triggers (design.md §7): the first tick, every ``period_s``, a UAV lost or joined, and a link in use
whose measured (faded) loss goes beyond its limit (once per fade, not every tick it lasts).
Capacities use the approximate losses at the current positions (the planes' value at t|t is the
model's loss there) and the world's measured losses, so a faded link loses capacity.

The "chains" planner plans only once warm (``warm_up``, which the shell may run beside the ticks).
Until then a restarted station keeps the chains of the topology found on the bus: it republishes them
at its first tick ("resumed"), drops the chains of a lost UAV, routes admitted chains, and keeps every
other reason for its first plan.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass, field

import numpy as np

from ground_station.admission import Key
from ground_station.chain_mode import ChainMode
from ground_station.model import LossTable, Topology, loss_table
from ground_station.reconfigure import reconfigure
from ground_station.roadmap import BatchMap
from ground_station.roadmap_mode import RoadmapMode
from splat.pathloss import PathLossModel
from uavrelay.limits import chain_hops, link_name
from uavrelay.messages import Tick, TopologyMsg
from uavrelay.scenario import Scenario


@dataclass
class Decision:
    """What a tick led to: a new topology (or None) and detection events (kind, uav)."""

    topology: TopologyMsg | None
    detections: list[tuple[str, int]] = field(default_factory=list)


def to_message(
    topo: Topology,
    version: int,
    tick: Tick,
    reason: str,
    slots: dict[int, tuple[float, float, float]] | None = None,
    pending: Collection[tuple[int, tuple[int, ...]]] = (),
    fly_pending: bool = True,
) -> TopologyMsg:
    """The bus record of a Topology (UAV ids, not indices), with the planned slots (ENU m) if any.

    Chains in `pending` (target, UAV ids) go to the message's ``pending`` (the agents fly and hold
    them), not its routed ``paths``; with fly_pending False they are left out, and their UAVs fly to
    their slots alone (the "roadmap" planner: a slot's hops hold by construction).
    """
    ids = list(topo.uav_ids)
    edges = [[ids[i], ids[j], l] for l, i, j in zip(*np.nonzero(topo.psi), strict=True)]
    target_of = {str(ids[i]): int(x) - len(ids) - 1 for i, x in enumerate(topo.xi) if x > 0}
    waiting = set(pending)
    routed = [(l, p) for l, ps in enumerate(topo.paths) for p in ps if (l, p.uavs) not in waiting]
    paths = [[l, list(p.uavs), float(p.flow)] for l, p in routed]
    return TopologyMsg(
        version=version,
        t_s=tick.t_s,
        k=tick.k,
        reason=reason,
        base_uavs=[ids[i] for i in np.flatnonzero(topo.phi)],
        edges=[[int(a) for a in e] for e in edges],
        target_of=target_of,
        paths=paths,
        objective=float(topo.objective),
        unserved=[int(u) for u in topo.unserved],
        uavs=ids,
        slots={str(u): [float(c) for c in p] for u, p in (slots or {}).items()},
        pending=[[l, list(u)] for l, u in sorted(waiting)] if fly_pending else [],
    )


class GroundStation:
    """Reconfiguration policy and state of the ground station."""

    def __init__(self, scn: Scenario, model: PathLossModel, batch_map: BatchMap | None = None) -> None:
        self.scn = scn
        self.model = model
        self.version = 0
        self.current: Topology | None = None
        self.msg: TopologyMsg | None = None
        self.members: set[int] = set()
        self.last_t = -np.inf
        self.beyond: set[str] = set()  # links of the paths beyond their limit at the previous tick
        self.resumed = False  # restarted from a topology found on the bus: re-plan at the first tick
        self.idle_t = -np.inf  # last check whether a UAV outside every path could now add flow
        self.limits = scn.to_hop_limits()
        self.deferred: list[str] = []  # reasons met while the planner was warming up: for its first plan
        kind = scn.reconfiguration.planner
        self.chains: ChainMode | None = None
        if kind == "chains":
            self.chains = ChainMode(scn, model)
        elif kind == "roadmap":
            self.chains = RoadmapMode(scn, model, batch_map=batch_map)

    @property
    def planner_ready(self) -> bool:
        """True once the planner may plan (the "chains" planner after its warm-up; the others at once)."""
        return self.chains is None or self.chains.ready

    @property
    def computes_losses(self) -> bool:
        """True if the warm-up will compute static losses (the "roadmap" planner, not cached)."""
        return isinstance(self.chains, RoadmapMode) and not self.chains.cached()

    @property
    def _roadmap(self) -> bool:
        """True with the "roadmap" planner."""
        return isinstance(self.chains, RoadmapMode)

    @property
    def warm_first(self) -> bool:
        """True if a first start should warm the planner up before tick 0.

        The "chains" planner always; the "roadmap" planner when its static losses are cached (a read
        of seconds), else it warms up beside the ticks under its interim rule.
        """
        if isinstance(self.chains, RoadmapMode):
            return self.chains.cached()
        return self.chains is not None

    def warm_up(self, stop: Callable[[], bool] = lambda: False) -> bool:
        """Warm the planner up (seconds to minutes; `stop` asked between layouts); True when ready."""
        return self.chains is None or self.chains.warm_up(stop)

    def resume(self, msg: TopologyMsg) -> None:
        """Carry on from a topology found on the bus (after a restart)."""
        if msg.version > self.version:
            self.version, self.msg, self.members, self.last_t = msg.version, msg, set(msg.uavs), msg.t_s
            self.resumed = True
            if self.chains is not None:
                self.chains.resume(msg)

    def _node_pos(self, tick: Tick, node: str) -> np.ndarray | None:
        """Position of a node ('base', 'uav<i>', 'target<l>') as the system knows it at the tick."""
        if node == "base":
            return np.asarray(self.scn.base.pos_enu_m, dtype=np.float64)
        if node.startswith("target"):
            return np.asarray(tick.targets_enu_m[int(node[6:])], dtype=np.float64)
        st = tick.states.get(node[3:])
        return None if st is None else np.asarray(st["pos"], dtype=np.float64)

    def faded_links(self, tick: Tick) -> set[str]:
        """Links of the current paths that fade: beyond their limit, and worse than predicted by the margin.

        The prediction is the model's loss at the positions the system knows; the measured loss is the
        world's (with fading). Geometry alone (a moving target, a drifting relay) is not a fade.
        """
        if self.msg is None:
            return set()
        hops: dict[str, tuple[str, str, float]] = {}
        extra = self.chains.extra() if self.chains is not None else set()
        for entry in self.msg.paths:
            l, uavs = int(entry[0]), [int(u) for u in entry[1]]
            if (l, tuple(uavs)) in extra:
                continue  # a braid (ground_station.roadmap_braids): its fade is no reason to re-plan
            for a, b, kind in chain_hops(uavs, l):
                lim = self.limits.of(kind, l)
                name = link_name(a, b)
                if tick.measured_db.get(name, -np.inf) > lim:
                    hops[name] = (a, b, lim)
        if not hops:
            return set()
        ends = [(self._node_pos(tick, a), self._node_pos(tick, b)) for a, b, _ in hops.values()]
        keep = [i for i, (p, q) in enumerate(ends) if p is not None and q is not None]
        if not keep:
            return set()
        names = list(hops)
        tx = np.array([ends[i][0] for i in keep])
        rx = np.array([ends[i][1] for i in keep])
        predicted = self.model.loss_db(tx, rx)
        margin = self.scn.reconfiguration.fade_margin_db
        return {
            names[i]
            for i, pred in zip(keep, predicted, strict=True)
            if tick.measured_db[names[i]] - pred > margin
        }

    def busy(self) -> set[int]:
        """UAV ids in a path of the current topology."""
        return set() if self.current is None else {u for ps in self.current.paths for p in ps for u in p.uavs}

    def on_tick(self, tick: Tick, gone: set[int]) -> Decision:
        """Decide on this tick; returns the new topology to publish, if any."""
        live = set(tick.live) - gone
        reasons: list[str] = []
        dec = Decision(None)
        if self.version == 0:
            reasons.append("initial")
        if self.resumed:
            reasons.append("restart")
            self.resumed = False
        lost = sorted(self.members - live)
        joined = sorted(live - self.members) if self.version > 0 else []
        if lost:
            reasons.append("uav lost " + ",".join(map(str, lost)))
            dec.detections += [("uav_lost_detected", u) for u in lost]
        if joined:
            reasons.append("uav joined " + ",".join(map(str, joined)))
            dec.detections += [("uav_joins_detected", u) for u in joined]
        if tick.t_s - self.last_t >= self.scn.reconfiguration.period_s - 1e-9:
            reasons.append("periodic")
        # a fade: a link in use beyond its limit and worse than predicted; reported once per fade
        beyond = self.faded_links(tick) if self.scn.reconfiguration.fade_trigger else set()
        faded = beyond - self.beyond
        if faded:
            reasons.append("link fade " + ",".join(sorted(faded)))
        self.beyond = beyond
        rc = self.scn.reconfiguration
        cm = self.chains
        admitted = []
        if cm is not None:
            cm.observe(tick)
            admitted = cm.sense(tick)
            if not cm.ready:
                return self._warming(dec, tick, sorted(live), reasons, admitted)
        if self.deferred:
            reasons = [*self.deferred, *(r for r in reasons if r not in self.deferred)]
            self.deferred = []
        idle = sorted(live - self.busy()) if self.current is not None and cm is None else []
        due = tick.t_s - self.idle_t >= rc.idle_check_s - 1e-9
        check_idle = bool(idle) and due
        settle = cm is not None and bool(cm.old) and due
        if not live or not (reasons or check_idle or settle or admitted):
            if not live and self.members:
                self.members = set()
            return dec
        table = self.loss_table(tick, sorted(live))
        if cm is not None:
            if reasons:
                return self._publish(dec, cm.topology(tick, table, self.current), tick, reasons, table)
            if admitted:
                topo = cm.admitted(table, self.current)
                return self._publish(dec, topo, tick, [self._why(admitted)], table)
            self.idle_t = tick.t_s
            settled = cm.settle(table, self.current)
            if settled is None:
                return dec
            return self._publish(dec, settled, tick, ["new chains hold: old ones dropped"], table)
        topo = reconfigure(
            table,
            self.current,
            epsilon=rc.epsilon,
            eps_c_db=rc.epsilon_c,
            lost=tuple(lost),
            rule=rc.capacity_rule,
            offset_db=rc.margin_offset_db,
            reserve_db=rc.reserve_db,
        )
        if not reasons:  # only the idle check: publish if an idle UAV now adds flow somewhere
            self.idle_t = tick.t_s
            if not any(topo.switched):
                return dec
            reasons.append("idle uav " + ",".join(map(str, idle)) + " adds flow")
        return self._publish(dec, topo, tick, reasons, table)

    def _why(self, admitted: list[Key]) -> str:
        """The reason of a topology after admissions: "admitted <target> [uav ids], …"."""
        return "admitted " + ", ".join(f"{self.scn.targets[l].name} {list(c)}" for l, c in admitted)

    def _warming(
        self, dec: Decision, tick: Tick, live: list[int], reasons: list[str], admitted: list[Key]
    ) -> Decision:
        """A tick before the planner is warm: the held chains, republished on a restart, loss or admission.

        Every reason is kept for the first plan; a loss or a join is detected once.
        """
        assert self.chains is not None
        self.deferred += [r for r in reasons if r not in self.deferred]
        if self._roadmap and live and (self.msg is None or "joined" in " ".join(reasons)):
            assert isinstance(self.chains, RoadmapMode)
            self.chains.interim(tick, live)  # nothing held, or a new UAV: hold position at a safe height
            if self.msg is None:
                reasons = ["interim: hold position", *reasons]
        elif self.msg is None or not live:  # nothing held: the first plan needs the planner
            return dec
        self.members = set(live)
        now = [
            "resumed" if r == "restart" else r
            for r in reasons
            if r == "restart" or "lost" in r or "interim" in r or ("joined" in r and self._roadmap)
        ]
        if admitted:
            now.append(self._why(admitted))
        if not now:
            return dec
        table = self.loss_table(tick, live)
        topo = self.chains.resumed(table, self.current)
        return self._publish(dec, topo, tick, [*now, "planner warming up"], table)

    def _publish(
        self, dec: Decision, topo: Topology, tick: Tick, reasons: list[str], table: LossTable
    ) -> Decision:
        """Make topo the current topology and its message the decision's."""
        self.current = topo
        self.version += 1
        cm = self.chains
        slots = cm.slots() if cm is not None else None
        pending = cm.admission.pending() if cm is not None else ()
        why = "; ".join([*reasons, cm.note] if self._roadmap and cm is not None and cm.note else reasons)
        self.msg = to_message(topo, self.version, tick, why, slots, pending, fly_pending=not self._roadmap)
        self.members = set(table.uav_ids)
        if "periodic" in reasons or "initial" in reasons:
            self.last_t = tick.t_s
        dec.topology = self.msg
        return dec

    def loss_table(self, tick: Tick, live: list[int]) -> LossTable:
        """Approximate losses at the tick's positions (one batched call) with the tick's measured losses."""
        s = self.scn
        pos = {u: np.asarray(tick.states[str(u)]["pos"], dtype=np.float64) for u in live}
        base = np.asarray(s.base.pos_enu_m, dtype=np.float64)
        tg = [np.asarray(t, dtype=np.float64) for t in tick.targets_enu_m]
        m, n_t = len(live), len(tg)
        tx, rx = [], []
        for u in live:
            tx.append(base)
            rx.append(pos[u])
        for u in live:
            for v in live:
                tx.append(pos[u])
                rx.append(pos[v] if v != u else pos[u] + 1.0)
        for u in live:
            for t in tg:
                tx.append(pos[u])
                rx.append(t)
        loss = self.model.loss_db(np.array(tx), np.array(rx))
        base_db = loss[:m]
        uav_db = loss[m : m + m * m].reshape(m, m)
        target_db = loss[m + m * m :].reshape(m, n_t)
        meas = tick.measured_db

        def measured(a: str, b: str, approx: float) -> float:  # a link the world did not report: approximate
            return float(meas.get(link_name(a, b), approx))

        return loss_table(
            base_db,
            uav_db,
            target_db,
            base_limit_db=s.base.max_loss_db,
            uav_limit_db=s.links.uav_max_loss_db,
            uav_min_db=s.links.uav_min_loss_db,
            target_limit_db=np.array([t.max_loss_db for t in s.targets]),
            uav_ids=live,
            measured_base_db=[measured("base", f"uav{u}", base_db[i]) for i, u in enumerate(live)],
            measured_uav_db=[
                [measured(f"uav{u}", f"uav{v}", uav_db[i, j]) if u != v else 0.0 for j, v in enumerate(live)]
                for i, u in enumerate(live)
            ],
            measured_target_db=[
                [measured(f"uav{u}", f"target{l}", target_db[i, l]) for l in range(n_t)]
                for i, u in enumerate(live)
            ],
        )
