"""The world's loss and re-join rules without I/O (world/presence.py, world/sim.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavrelay.runtime import build_world
from uavrelay.scenario import load_scenario
from world.presence import BusLink
from world.sim import WorldSim

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_losses_are_held_while_the_link_is_down_and_for_the_grace_after() -> None:
    link = BusLink(grace_s=3.0)
    assert link.observe(True, 0.0, 100.0) is None and not link.holding(100.0)
    assert link.observe(False, 10.0, 101.0) is None and link.holding(101.0)
    assert link.observe(False, 20.0, 102.0) is None  # still the same outage
    out = link.observe(True, 30.0, 104.5)
    assert out == {"t": 10.0, "end_t": 30.0, "down_unix_s": 101.0, "up_unix_s": 104.5, "wall_s": 3.5}
    assert link.holding(107.4) and not link.holding(107.5)
    assert link.outages == [out]


def test_a_uav_lost_without_a_schedule_returns_hovering_where_it_was() -> None:
    scn = load_scenario(SCENARIOS / "paper_scenario1.toml")  # UAV 4 is lost at 120 s by the schedule
    sim = WorldSim(scn, build_world(scn))
    sim.joined |= {1, 2, 3, 4}
    sim.uavs[2].pos = np.array([5000.0, 2000.0, 320.0])
    sim.uavs[2].vel = np.array([3.0, 4.0, 0.5])
    sim.mark_lost(2, 50.0)
    assert 2 not in sim.candidates(60.0)
    assert sim.may_return(2, 60.0)
    sim.rejoin(2)
    assert 2 in sim.candidates(60.0)
    assert sim.uavs[2].pos.tolist() == [5000.0, 2000.0, 320.0] and sim.uavs[2].vel.tolist() == [0, 0, 0]
    sim.mark_lost(4, 100.0)  # lost before its scheduled loss: may return until 120 s, not after
    assert sim.may_return(4, 110.0) and not sim.may_return(4, 120.0)
    assert not sim.may_return(1, 60.0)  # not lost
