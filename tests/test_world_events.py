"""The world's event bookkeeping: a detection or a topology that comes before the world's own event."""

from __future__ import annotations

import threading
from types import SimpleNamespace
from typing import Any

from uavrelay.messages import Event, TopologyMsg
from world.__main__ import WorldShell


class FakeSim:
    """The part of WorldSim that the event bookkeeping uses."""

    def __init__(self) -> None:
        self.topology: TopologyMsg | None = None

    def adopt_topology(self, msg: TopologyMsg) -> None:
        if self.topology is None or msg.version > self.topology.version:
            self.topology = msg


def shell() -> Any:
    """A WorldShell without a bus or a scenario: only its event bookkeeping."""
    sh: Any = WorldShell.__new__(WorldShell)
    sh.cv = threading.Condition()
    sh.events, sh.events_wall, sh.early, sh.topology_wall = [], [], {}, 0.0
    sh.sim = FakeSim()
    sh.bus = SimpleNamespace(publish=lambda *_a: None)
    sh.cfg = SimpleNamespace(run="t")
    return sh


def topology(version: int, t_s: float, uavs: list[int]) -> TopologyMsg:
    return TopologyMsg(version, t_s, int(t_s), "uav lost 2", [1], [], {}, [[0, [1, 3], 5.0]], 0.0, [], uavs)


def test_a_loss_seen_first_by_the_ground_station_is_still_detected_and_reconfigured() -> None:
    sh = shell()
    sh._on_event(Event(kind="uav_lost_detected", t_s=97.0, uav=2), "k")  # the GS saw the token go first
    sh._on_topology(topology(4, 97.0, [1, 3, 4]), "k")
    sh._new_event("uav_lost", 2, 98.0)  # the world notices at its next tick
    (ev,) = sh.events
    assert ev["detected_t"] == 97.0 and ev["reconfigured_t"] == 97.0
    (wall,) = sh.events_wall
    assert wall["detected_unix_s"] is not None and wall["reconfigured_unix_s"] == sh.topology_wall > 0


def test_a_loss_seen_first_by_the_world_is_detected_and_reconfigured_as_before() -> None:
    sh = shell()
    sh._new_event("uav_lost", 2, 98.0)
    sh._on_event(Event(kind="uav_lost_detected", t_s=98.0, uav=2), "k")
    sh._on_topology(topology(4, 97.0, [1, 3, 4]), "k")  # older than the event: not its reconfiguration
    sh._on_topology(topology(5, 98.0, [1, 3, 4]), "k")
    (ev,) = sh.events
    assert ev["detected_t"] == 98.0 and ev["reconfigured_t"] == 98.0
    assert sh.events_wall[0]["detected_unix_s"] is not None and not sh.early
