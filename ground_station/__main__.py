"""`python -m ground_station --scenario F`: the ground station — when to reconfigure, and the bus around it.

Reconfigures at start, every period (60 s), when a UAV is lost or joins, and when a link in use fades
beyond its limit; publishes a versioned topology that agents adopt at their next step, then
acknowledges the tick (the lockstep world waits for that). On start it asks the agents for the
topology they hold, so a restarted ground station carries on from the bus: it republishes those chains
at its first tick, while the planner's warm-up (the cold layout search) runs in a thread of its own; the
planner plans from the first tick after it is warm. With nothing held (a first start) it warms up
before it declares its token (the world waits for that token before tick 0), except the "roadmap"
planner with its static losses not cached yet: it declares its token at once and, until its warm-up
thread is done, every UAV holds position at a safe height (ground_station.roadmap_mode, interim rule).
A signal stops the warm-up between two layouts.
"""

from __future__ import annotations

import argparse
import json
import queue
import threading

import numpy as np

from ground_station.service import GroundStation
from uavrelay import keys
from uavrelay.bus import add_bus_flags, bus_config
from uavrelay.loss_pool import LossPool
from uavrelay.messages import Event, GsAck, MessageError, Tick, TopologyMsg, decode
from uavrelay.runtime import (
    add_scenario_flag,
    build_world,
    iter_ticks,
    load_or_exit,
    open_bus,
    setup_logging,
    stop_on_signals,
)

IDLE_TIMEOUT_S = 600.0


def main(argv: list[str] | None = None) -> int:
    """Run the ground station until the world's final tick."""
    p = argparse.ArgumentParser(prog="python -m ground_station", description=__doc__)
    add_scenario_flag(p)
    add_bus_flags(p)
    args = p.parse_args(argv)
    log = setup_logging("ground_station")
    stop = stop_on_signals()  # SIGTERM (docker stop, the launcher's stop): leave the loop, exit 0
    scn = load_or_exit(args.scenario, "ground_station")
    with stop.at_once(log):  # the warm-up (the chain planner's layout search) ends on SIGTERM too
        world = build_world(scn)
        pool = LossPool(world.model, autostart=False)  # no fork once the bus's threads run
        gs = GroundStation(scn, world.model, pool.map)
        if gs.computes_losses:  # a cold roadmap warm-up: its static losses on every core
            pool.start()
    cfg = bus_config(args)
    bus = open_bus(cfg, "ground_station")
    ticks: queue.Queue[Tick] = queue.Queue()
    gone: set[int] = set()
    lock = threading.Lock()

    def on_alive(key: str, alive: bool) -> None:
        """A token gone is a loss seen before the world's tick names it, unless this station's own router
        went (every token goes at once: the world holds the UAVs, world/presence.py); one back is not."""
        uav = keys.uav_of(key)
        if uav is None:
            return
        with lock:
            if alive:
                gone.discard(uav)
            elif bus.connected():
                gone.add(uav)

    bus.subscribe(keys.tick(cfg.run), Tick, lambda t, _k: ticks.put(t))
    bus.watch_alive(keys.alive_all(cfg.run), on_alive)
    for reply in bus.session.get(keys.topology_store(cfg.run, "*"), timeout=5.0):  # rebuild from the bus
        if reply.ok is None:
            continue
        try:
            msg = decode(reply.ok.payload.to_bytes(), TopologyMsg)
        except MessageError:  # a malformed payload: nothing to resume from
            continue
        assert isinstance(msg, TopologyMsg)
        gs.resume(msg)
    warm = threading.Thread(target=gs.warm_up, args=(stop.is_set,), name="planner warm-up", daemon=True)
    warm.start()
    if gs.version == 0 and gs.warm_first:  # a first start: the first plan needs the planner
        log.info("planner warming up")
        while warm.is_alive() and not stop.is_set():
            warm.join(0.1)
        if stop.is_set():  # before its token: the world never counted on it
            log.info("stopped by a signal while warming up: bye")
            pool.close()
            bus.close()
            return 0
    if not stop.is_set():
        bus.token(keys.gs_alive(cfg.run))
        log.info("up (topology version %d, planner %s)", gs.version, "warm" if gs.planner_ready else "cold")
    ready = gs.planner_ready
    skipped: list[int] = []  # stale ticks dropped after falling behind (realtime under load)
    try:
        for tick in iter_ticks(ticks, IDLE_TIMEOUT_S, stop, skipped.append):
            if not ready and not warm.is_alive():
                if not gs.planner_ready:  # the thread raised (its traceback is in the log)
                    log.error("the planner's warm-up failed: giving up")
                    return 1
                ready = True
                log.info("t=%.0f s planner warm: it plans from this tick", tick.t_s)
            with lock:
                seen_gone = set(gone)
                gone.clear()
            decision = gs.on_tick(tick, seen_gone)
            for kind, uav in decision.detections:
                bus.publish(keys.gs_event(cfg.run), Event(kind=kind, t_s=tick.t_s, uav=uav))
            if decision.topology is not None:
                bus.publish(keys.topology(cfg.run), decision.topology)
                served = [int(np.round(x)) for x in decision.topology.unserved]
                log.info(
                    "t=%.0f s topology v%d (%s) unserved=%s",
                    tick.t_s,
                    decision.topology.version,
                    decision.topology.reason,
                    served,
                )
                if decision.topology.slots:
                    log.info("t=%.0f s slots %s", tick.t_s, json.dumps(decision.topology.slots))
            bus.publish(keys.gs_ack(cfg.run), GsAck(k=tick.k, version=gs.version, drops=bus.drops.total))
    except TimeoutError as exc:
        log.error("%s: giving up", exc)
        return 1
    finally:
        pool.close()
        bus.close()
    if skipped:
        log.warning("fell behind the clock: %d stale ticks skipped", sum(skipped))
    log.info("stopped by a signal: bye" if stop.is_set() else "final tick: bye")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
