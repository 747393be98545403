"""The world's state between ticks, without I/O: UAV states, targets, fading, truth and metrics.

The shell (``world/__main__.py``) owns the bus and the clock; this core decides who is live, builds
each Tick, applies the UAVs' reports, evaluates the true (faded) loss of every link and records the
metrics of design.md §8.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavrelay.limits import link_name
from uavrelay.messages import Tick, TopologyMsg, UavReport
from uavrelay.runtime import World
from uavrelay.scenario import Scenario
from world.dynamics import DeepFade, Fading, TargetTrack
from world.metrics import RunMetrics, served
from world.physics import apply_command


@dataclass
class UavTruth:
    """Where a UAV is and how it flies (ENU m, m/s)."""

    pos: np.ndarray
    vel: np.ndarray


@dataclass
class WorldSim:
    """State of the simulated world of one scenario."""

    scn: Scenario
    world: World
    uavs: dict[int, UavTruth] = field(default_factory=dict)
    lost: dict[int, float] = field(default_factory=dict)  # uav → sim time it was lost
    joined: set[int] = field(default_factory=set)
    topology: TopologyMsg | None = None

    def __post_init__(self) -> None:
        s = self.scn
        self.tracks = [
            TargetTrack(t.name, t.start_enu_m, t.velocity_enu_mps, t.report_period_s) for t in s.targets
        ]
        names = {t.name: f"target{l}" for l, t in enumerate(s.targets)}
        fades = tuple(
            DeepFade(
                names.get(f.link[0], f.link[0]),
                names.get(f.link[1], f.link[1]),
                f.t_s,
                f.duration_s,
                f.depth_db,
            )
            for f in s.fading.deep_fades
        )
        self.fading = Fading(
            s.seed, s.fading.shadowing_sigma_db, s.fading.correlation_time_s, s.clock.tick_s, fades
        )
        self.metrics = RunMetrics(n_targets=len(s.targets), tick_s=s.clock.tick_s)
        self.limits = s.to_hop_limits()
        self.uav_rows = {u.id: u for u in s.uavs}
        self.scheduled_lost = {e.uav: e.t_s for e in s.events if e.kind == "uav_lost"}
        self.drops_by_process: dict[str, int] = {}
        self.first_chain: dict[
            int, dict[int, np.ndarray]
        ] = {}  # target → its first serving chain's UAVs there
        for u in s.uavs:
            self.uavs[u.id] = UavTruth(np.asarray(u.start_enu_m, dtype=np.float64), np.zeros(3))

    def started(self, uav: int, t_s: float) -> bool:
        """True once the UAV's start time has come."""
        return self.uav_rows[uav].start_t_s <= t_s + 1e-9

    def candidates(self, t_s: float) -> list[int]:
        """UAVs that should be flying at t_s (started, not lost, not scheduled lost by then)."""
        out = []
        for u in sorted(self.uavs):
            if not self.started(u, t_s) or u in self.lost:
                continue
            if u in self.scheduled_lost and self.scheduled_lost[u] <= t_s + 1e-9:
                continue
            out.append(u)
        return out

    def mark_lost(self, uav: int, t_s: float) -> None:
        """The UAV is gone from t_s on."""
        self.lost.setdefault(uav, t_s)

    def may_return(self, uav: int, t_s: float) -> bool:
        """True if a lost UAV may re-enter at t_s: it was lost without a schedule, and no scheduled loss
        of it has come by t_s (the scenario's loss of communication is final)."""
        sched = self.scheduled_lost.get(uav)
        return uav in self.lost and self.started(uav, t_s) and (sched is None or sched > t_s + 1e-9)

    def rejoin(self, uav: int) -> None:
        """A lost UAV is back: it re-enters where the world last had it, hovering. The world integrates
        only the commands it receives, so a UAV it could not hear has not moved; its velocity is zeroed
        so that its first command is judged from a hover (a rotary-wing UAV out of contact holds)."""
        self.lost.pop(uav, None)
        self.joined.add(uav)
        self.uavs[uav].vel = np.zeros(3)

    def targets_reported(self, t_s: float) -> list[list[float]]:
        """Targets' positions as the system knows them at t_s."""
        return [tr.reported_pos(t_s).tolist() for tr in self.tracks]

    def measured_losses(self, k: int, live: list[int]) -> dict[str, float]:
        """True faded loss of every link among base, live UAVs and targets at tick k, keyed 'a|b'."""
        t_s = k * self.scn.clock.tick_s
        base = np.asarray(self.scn.base.pos_enu_m, dtype=np.float64)
        names, tx, rx = [], [], []
        for u in live:
            names.append(("base", f"uav{u}"))
            tx.append(base)
            rx.append(self.uavs[u].pos)
            for v in live:
                if v > u:
                    names.append((f"uav{u}", f"uav{v}"))
                    tx.append(self.uavs[u].pos)
                    rx.append(self.uavs[v].pos)
            for l, tr in enumerate(self.tracks):
                names.append((f"uav{u}", f"target{l}"))
                tx.append(self.uavs[u].pos)
                rx.append(tr.true_pos(t_s))
        if not names:
            return {}
        loss = self.world.model.loss_db(np.array(tx), np.array(rx))
        return {
            link_name(a, b): float(x + self.fading.fade_db(a, b, k))
            for (a, b), x in zip(names, loss, strict=True)
        }

    def tick(
        self,
        k: int,
        live: list[int],
        measured: dict[str, float],
        final: bool = False,
        topology_version: int = 0,
    ) -> Tick:
        """The Tick message of tick k, naming the topology version in force."""
        t_s = k * self.scn.clock.tick_s
        states = {str(u): {"pos": self.uavs[u].pos.tolist(), "vel": self.uavs[u].vel.tolist()} for u in live}
        return Tick(
            k=k,
            t_s=t_s,
            live=live,
            states=states,
            targets_enu_m=self.targets_reported(t_s),
            measured_db=measured,
            final=final,
            topology_version=topology_version,
        )

    def trajectory_rows(self, k: int, live: list[int]) -> list[list[float]]:
        """Rows (t, uav, x, y, z, vx, vy, vz) of the live UAVs at tick k."""
        t_s = k * self.scn.clock.tick_s
        return [[t_s, float(u), *self.uavs[u].pos.tolist(), *self.uavs[u].vel.tolist()] for u in live]

    def record(self, k: int, live: list[int], measured: dict[str, float]) -> None:
        """Metrics at tick k: service of each target under the topology in force, clearances, separations."""
        t_s = k * self.scn.clock.tick_s
        paths = self.topology.paths if self.topology is not None else []
        now = [served(paths, l, measured, self.limits, set(live)) for l in range(len(self.tracks))]
        for l in [l for l, ok in enumerate(now) if ok and l not in self.first_chain]:
            uavs = next(
                [int(u) for u in e[1]]
                for e in paths
                if int(e[0]) == l and served([e], l, measured, self.limits, set(live))
            )
            self.first_chain[l] = {u: self.uavs[u].pos.copy() for u in uavs}
        self.metrics.record_service(t_s, now)
        pos = {u: self.uavs[u].pos for u in live}
        if pos:
            xy = np.array([p[:2] for p in pos.values()])
            ground = self.world.site.height_bilinear_enu(xy[:, 0], xy[:, 1])
            self.metrics.record_motion(pos, dict(zip(pos, map(float, ground), strict=True)))

    def apply(self, rep: UavReport) -> None:
        """A UAV's report: its commanded velocity held to its hard limits and integrated (world/physics.py);
        the command's excess, breaches, how far the reported position was off; solve statistics."""
        u = self.uavs.get(rep.uav)
        if u is None or rep.uav in self.lost:
            return
        ts = self.scn.clock.tick_s
        cmd = apply_command(
            np.asarray(rep.vel_mps, dtype=np.float64), u.vel, self.scn.to_uav_limits(rep.uav), ts
        )
        self.metrics.record_limits(max(cmd.speed_excess_mps, 0.0), max(cmd.accel_excess_mps2, 0.0))
        self.metrics.record_solve(
            rep.solve_ms, rep.step_ms, rep.status, rep.slacks, (rep.step_cpu_ms, rep.solve_cpu_ms)
        )
        pos = u.pos + ts * cmd.vel_mps  # (1)–(2): the world integrates; the report's position is not taken
        reported = np.asarray(rep.pos_enu_m, dtype=np.float64)
        offset = float(np.linalg.norm(reported - pos)) if np.all(np.isfinite(reported)) else float("inf")
        self.metrics.record_command(rep.uav, cmd.breach, offset)
        u.pos = pos
        u.vel = cmd.vel_mps
        self.drops_by_process[f"uav{rep.uav}"] = rep.drops

    def adopt_topology(self, msg: TopologyMsg) -> None:
        """A newer topology from the ground station: logged as a reconfiguration."""
        if self.topology is not None and msg.version <= self.topology.version:
            return
        self.topology = msg
        self.metrics.reconfigurations.append(
            {
                "t": msg.t_s,
                "version": msg.version,
                "reason": msg.reason,
                "paths": msg.paths,
                "pending": msg.pending,
                "unserved": msg.unserved,
            }
        )

    def straight_flight_s(self, target: int) -> float | None:
        """Time (s) at which the relays that first served a target can first be where they served it: each
        UAV's start time plus its least flight time from rest at its start to that position under its hard
        limits (``UavLimits.flight_time_s``: straight, at the speed set's and the acceleration's bounds,
        terrain ignored); the latest, plus the service latency (``service_latency_s``).

        A target never served: the same for the relays of the final topology's paths to it, at their final
        positions (the chain a first service would have waited for).
        """
        where = self.first_chain.get(target)
        if where is None:
            if self.topology is None:
                return None
            uavs = {int(u) for entry in self.topology.paths if int(entry[0]) == target for u in entry[1]}
            where = {u: self.uavs[u].pos for u in uavs if u in self.uavs}
        times = [
            self.uav_rows[u].start_t_s
            + self.scn.to_uav_limits(u).flight_time_s(p - np.asarray(self.uav_rows[u].start_enu_m))
            for u, p in where.items()
        ]
        return max(times) + self.service_latency_s() if times else None

    def service_latency_s(self) -> float:
        """The least time from a chain in place to its service: a tick for the topology to be in force,
        and the route admission's good ticks ("chains", "roadmap" planners)."""
        rc, tick_s = self.scn.reconfiguration, self.scn.clock.tick_s
        return tick_s * (1 + (rc.admit_ticks if rc.planner in ("chains", "roadmap") else 0))

    def summary(self, mode: str, wall_s: float, dropped: int, duration_s: float) -> dict[str, Any]:
        """summary.json content."""
        m = self.metrics.summary()
        names = [t.name for t in self.scn.targets]
        for l, tgt in enumerate(m["targets"]):
            tgt["straight_flight_s"] = self.straight_flight_s(l)  # first_served_t should stay within 1.5× it
        return {
            "scenario": self.scn.name,
            "mode": mode,
            "duration_s": duration_s,
            "wall_s": wall_s,
            "targets": dict(zip(names, m.pop("targets"), strict=True)),
            **m,
            "dropped_messages": dropped + sum(self.drops_by_process.values()),
        }
