"""A world tick for tests that call an agent's rules directly: UAVs at given positions, targets at start."""

from __future__ import annotations

import numpy as np

from uavrelay.messages import Tick
from uavrelay.scenario import Scenario


def tick_at(scn: Scenario, pos: dict[int, np.ndarray], k: int = 0) -> Tick:
    """Tick k with each UAV id of pos at its position (3,) ENU m, at rest, and the scenario's targets
    at their starts."""
    return Tick(
        k=k,
        t_s=k * scn.clock.tick_s,
        live=sorted(pos),
        states={str(u): {"pos": p.tolist(), "vel": [0.0, 0.0, 0.0]} for u, p in pos.items()},
        targets_enu_m=[list(t.start_enu_m) for t in scn.targets],
        measured_db={},
        final=False,
        topology_version=0,
    )
