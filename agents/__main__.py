"""`python -m agents --scenario F --uav N`: one UAV — liveliness token, MPC step per tick, state report.

The token is declared once and kept by Zenoh's own threads, independent of the solver loop: a killed
agent disappears at once, a frozen one when its transport lease runs out.
"""

from __future__ import annotations

import argparse
import queue
import threading
import time

import numpy as np

from agents.homing import RELAY_HOPS, Homing, TargetRule, placed_hops
from agents.mpc import MpcPlanner, MpcResult
from agents.problem import LinkGoal, UavState, mpc_settings
from agents.route import Router
from agents.standby import Hop, standby_hop
from splat.pathloss import PathLossModel
from uavrelay import keys
from uavrelay.bus import add_bus_flags, bus_config
from uavrelay.messages import Tick, TopologyMsg, UavReport
from uavrelay.runtime import (
    add_scenario_flag,
    build_world,
    iter_ticks,
    load_or_exit,
    open_bus,
    setup_logging,
    stop_on_signals,
)
from uavrelay.scenario import Scenario

IDLE_TIMEOUT_S = 600.0
TOPOLOGY_WAIT_S = 2.0  # how long a tick waits for the topology version it names


def kept_links(topo: TopologyMsg, uav: int, paths: str) -> tuple[bool, list[tuple[int, bool]], int | None]:
    """(talks to the base, [(peer, this UAV transmits)], target index) of a UAV under the topology.

    paths="all": every path of Ψ (the paper); "best": only each target's path with the largest flow.
    A pending chain (flown and held before it is routed) counts as a path with no flow.
    """
    chosen: list[list] = []
    every = [*topo.paths, *([int(e[0]), list(e[1]), 0.0] for e in topo.pending)]
    if paths == "best":
        best: dict[int, list] = {}
        for entry in every:
            if int(entry[0]) not in best or float(entry[2]) > float(best[int(entry[0])][2]):
                best[int(entry[0])] = entry
        chosen = list(best.values())
    else:
        chosen = every
    base, peers, target = False, [], None
    for entry in chosen:
        l, chain = int(entry[0]), [int(u) for u in entry[1]]
        if uav not in chain:
            continue
        i = chain.index(uav)
        base |= i == 0
        if i > 0:
            peers.append((chain[i - 1], False))
        if i < len(chain) - 1:
            peers.append((chain[i + 1], True))
        else:
            target = l
    return base, peers, target


def holds_slot(scn: Scenario, uav: int, topo: TopologyMsg, tick: Tick) -> bool:
    """True if the UAV flies to its "roadmap" slot without link goals: it is within mpc.slot_hold_m.

    A roadmap slot's hops hold at the planner's margin by construction; near it, the MPC's link
    planes (upper planes over the reachable box, lifted by any shadowed sample in it) can only push
    the UAV off the slot where its links hold. Farther off, on its way, it keeps its links.
    """
    slot = topo.slot_of(uav)
    own = tick.state_of(uav)
    hold_m = scn.slot_hold_m()
    if hold_m <= 0 or slot is None or own is None:
        return False
    return float(np.linalg.norm(np.asarray(own.pos_enu_m) - slot)) <= hold_m


def goals_from_topology(
    scn: Scenario,
    uav: int,
    topo: TopologyMsg | None,
    tick: Tick,
    model: PathLossModel | None = None,
    homing: Homing | None = None,
) -> list[LinkGoal]:
    """The links this UAV keeps under the topology's paths, peers at their positions in the tick.

    A UAV in no path stands by (agents.standby), choosing its hop by model margin when model is given,
    unless the topology gives it a slot: then it has no link goal and flies to that slot (the roadmap
    planner's interim rule, holding at a safe height until its first plan). A UAV near its roadmap
    slot holds it without link goals (``holds_slot``); with a homing latch, model and mpc.slot_home,
    a routed UAV farther off whose hop to the base or a placed UAV is broken flies to it too
    (agents.homing).
    """
    if topo is None or uav not in topo.uavs:
        return []
    base, peers, target = kept_links(topo, uav, scn.mpc.paths)
    near = holds_slot(scn, uav, topo, tick)
    goals = [] if near else link_goals(scn, tick, base, peers, target)
    if homing is not None and scn.mpc.slot_home != "off" and scn.slot_hold_m() > 0:
        own = tick.state_of(uav)
        slot = topo.slot_of(uav) if goals and own is not None else None
        pos = np.asarray(own.pos_enu_m) if own is not None else np.zeros(3)
        kinds = ("base", "uav", "target") if scn.mpc.slot_home == "all" else RELAY_HOPS
        hops = placed_hops(goals, lambda peer: holds_slot(scn, peer, topo, tick), kinds)
        slack = scn.mpc.link_margin_db - scn.mpc.slot_home_db  # the goals' limits are margin under
        tgt = [g for g in goals if g.kind == "target"]
        timed = scn.mpc.slot_home == "timed"
        rule = TargetRule(tgt, tick.t_s, scn.mpc.slot_home_target_s) if timed else None
        if homing.update(slot, near, hops, pos, slack, model, rule):
            return []
    if not goals and not near and scn.mpc.standby and topo.slot_of(uav) is None:  # a slot, no path: fly to it
        goals = standby_goals(scn, uav, topo, tick, model)
    return goals


def link_goals(
    scn: Scenario, tick: Tick, base: bool, peers: list[tuple[int, bool]], target: int | None
) -> list[LinkGoal]:
    """The goals of a UAV's kept links (kept_links), limits lowered by mpc.link_margin_db."""
    margin = scn.mpc.link_margin_db  # plan this far inside each limit, so that fading rarely breaks it
    goals: list[LinkGoal] = []
    if base:
        goals.append(
            LinkGoal(
                "base",
                0,
                np.asarray(scn.base.pos_enu_m, float),
                scn.base.max_loss_db - margin,
                uav_is_tx=False,
            )
        )
    seen: set[int] = set()
    for peer, tx in peers:
        st = tick.state_of(peer)
        if st is None or peer in seen:
            continue
        seen.add(peer)
        goals.append(
            LinkGoal(
                "uav",
                peer,
                np.asarray(st.pos_enu_m),
                scn.links.uav_max_loss_db - margin,
                scn.links.uav_min_loss_db,
                uav_is_tx=tx,
            )
        )
    if target is not None and 0 <= target < len(tick.targets_enu_m):
        goals.append(
            LinkGoal(
                "target",
                target,
                np.asarray(tick.targets_enu_m[target]),
                scn.targets[target].max_loss_db - margin,
            )
        )
    return goals


def standby_goals(
    scn: Scenario, uav: int, topo: TopologyMsg, tick: Tick, model: PathLossModel | None = None
) -> list[LinkGoal]:
    """Goals of a UAV outside every path: both ends of the weakest chain's weakest hop (agents.standby)."""
    live = {int(u): np.asarray(st.pos_enu_m) for u in topo.uavs if u != uav and (st := tick.state_of(u))}

    def margin_db(hops: list[tuple[Hop, Hop]]) -> np.ndarray:
        """Each hop's loss limit minus its model loss (dB)."""
        limits = [
            scn.targets[b.ident].max_loss_db
            if b.kind == "target"
            else (scn.base.max_loss_db if a.kind == "base" else scn.links.uav_max_loss_db)
            for a, b in hops
        ]
        assert model is not None
        tx = np.array([a.pos_enu_m for a, _ in hops])
        rx = np.array([b.pos_enu_m for _, b in hops])
        return np.asarray(limits) - model.loss_db(tx, rx)

    hop = standby_hop(
        topo.paths,
        np.asarray(scn.base.pos_enu_m, float),
        live,
        list(map(np.asarray, tick.targets_enu_m)),
        margin_db if model is not None else None,
    )
    if hop is None:
        return []
    margin = scn.mpc.link_margin_db
    goals = []
    for end, tx in zip(hop, (False, True), strict=True):
        if end.kind == "base":
            goals.append(LinkGoal("base", 0, end.pos_enu_m, scn.base.max_loss_db - margin, uav_is_tx=False))
        elif end.kind == "target":
            lim = scn.targets[end.ident].max_loss_db - margin
            goals.append(LinkGoal("target", end.ident, end.pos_enu_m, lim))
        else:
            lim = scn.links.uav_max_loss_db - margin
            goals.append(
                LinkGoal("uav", end.ident, end.pos_enu_m, lim, scn.links.uav_min_loss_db, uav_is_tx=tx)
            )
    return goals


def main(argv: list[str] | None = None) -> int:
    """Run one UAV agent until the world's final tick."""
    p = argparse.ArgumentParser(prog="python -m agents", description=__doc__)
    add_scenario_flag(p)
    add_bus_flags(p)
    p.add_argument("--uav", type=int, required=True, help="UAV id (a row of the scenario)")
    args = p.parse_args(argv)
    log = setup_logging(f"uav{args.uav}")
    stop = stop_on_signals()  # SIGTERM (docker stop, the launcher's stop): leave the loop, exit 0
    scn = load_or_exit(args.scenario, "agents")
    rows = {u.id: u for u in scn.uavs}
    if args.uav not in rows:
        p.error(f"UAV {args.uav} is not in {args.scenario} (ids: {sorted(rows)})")
    with stop.at_once(log):
        world = build_world(scn)
        planner = MpcPlanner(
            scn.to_uav_limits(args.uav),
            scn.to_airspace(),
            mpc_settings(scn),
            world.site,
            world.model,
            clock=time.perf_counter,
            cpu_clock=time.thread_time,  # the step's own CPU, next to its wall time (a loaded machine)
        )
        router = Router(world.site.height_bilinear_enu, scn.to_airspace())
        homing = Homing()  # this UAV's latch: flying to its slot with a hop of its own broken
    cfg = bus_config(args)
    bus = open_bus(cfg, "agents")
    ticks: queue.Queue[Tick] = queue.Queue()
    latest: dict[str, TopologyMsg] = {}  # "t": the newest topology received (what the store serves)
    pending: dict[int, TopologyMsg] = {}  # version → topology not yet superseded
    arrived = threading.Condition()

    def on_topology(msg: TopologyMsg, _key: str) -> None:
        with arrived:
            pending[msg.version] = msg
            if "t" not in latest or msg.version > latest["t"].version:
                latest["t"] = msg
            arrived.notify_all()

    def adopted(tick: Tick) -> TopologyMsg | None:
        """The topology the tick says is in force (tick.topology_version), waited for up to
        TOPOLOGY_WAIT_S: Zenoh runs each subscriber's callback in its own thread, so a topology published
        before this tick may still be on its way. Every agent then plans with the same version at the
        same tick (lockstep stays bit for bit). Without it in time, the newest one below it."""
        want = tick.topology_version
        with arrived:
            arrived.wait_for(lambda: any(v >= want for v in pending) or want == 0, timeout=TOPOLOGY_WAIT_S)
            ready = [v for v in pending if v <= want]
            if not ready:
                return None
            top = max(ready)
            for v in [v for v in pending if v < top]:
                del pending[v]
            return pending[top]

    bus.subscribe(keys.topology(cfg.run), TopologyMsg, on_topology)
    bus.serve(keys.topology_store(cfg.run, args.uav), lambda: latest["t"].encode() if "t" in latest else None)
    bus.subscribe(keys.tick(cfg.run), Tick, lambda t, _k: ticks.put(t))
    bus.token(keys.alive(cfg.run, args.uav))
    log.info("up")
    prev: MpcResult | None = None
    skipped: list[int] = []  # stale ticks dropped after falling behind (realtime under load)
    try:
        for tick in iter_ticks(ticks, IDLE_TIMEOUT_S, stop, skipped.append):
            if args.uav not in tick.live:
                continue
            own = tick.state_of(args.uav)
            assert own is not None
            topo = adopted(tick)
            was = homing.slot_enu_m is not None
            goals = goals_from_topology(scn, args.uav, topo, tick, world.model, homing)
            if (homing.slot_enu_m is not None) != was:
                log.info("t=%.0f %s", tick.t_s, "homing to its slot" if not was else "homing ends")
            slot = topo.slot_of(args.uav) if topo is not None and args.uav in topo.uavs else None
            aim = router.aim(np.asarray(own.pos_enu_m, dtype=np.float64), slot, tick.t_s)  # around ridges
            res = planner.step(UavState(np.asarray(own.pos_enu_m), np.asarray(own.vel_mps)), goals, prev, aim)
            prev = res
            v = res.v_apply_mps
            pos = np.asarray(own.pos_enu_m) + scn.clock.tick_s * v
            bus.publish(
                keys.state(cfg.run, args.uav),
                UavReport(
                    uav=args.uav,
                    k=tick.k,
                    t_s=tick.t_s + scn.clock.tick_s,
                    pos_enu_m=pos.tolist(),
                    vel_mps=v.tolist(),
                    plan_enu_m=res.positions_enu_m.tolist(),
                    status=res.status,
                    cost=float(res.cost) if np.isfinite(res.cost) else -1.0,
                    slacks=res.slacks,
                    solve_ms=res.solve_ms,
                    step_ms=res.timings_ms.get("total", 0.0),
                    step_cpu_ms=res.timings_ms.get("total_cpu", 0.0),
                    solve_cpu_ms=res.timings_ms.get("qp_cpu", 0.0),
                    topology_version=topo.version if topo else 0,
                    message=res.message,
                    drops=bus.drops.total,
                ),
            )
            if res.status != "solved":
                log.warning("t=%.0f %s: %s", tick.t_s, res.status, res.message)
    except TimeoutError as exc:
        log.error("%s: giving up", exc)
        return 1
    finally:
        bus.close()
    if skipped:
        log.warning("fell behind the clock: %d stale ticks skipped", sum(skipped))
    log.info("stopped by a signal: bye" if stop.is_set() else "final tick: bye")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
