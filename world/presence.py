"""The world's own link to the bus, without I/O: when a missing liveliness token means a lost UAV.

A UAV's token goes when its link to the router goes (killed, frozen, cut off) — or when the *world's*
link to the router goes (the router died or restarted, the world's host is cut off): then every token
goes at once and the world cannot tell who is still there. Rule (docs/faults.md): while the world has
no router, and for ``grace_s`` wall seconds after it has one again (every client retries within
``uavrelay.bus.RETRY_MS``), no UAV that was flying is declared lost; the ticks keep naming it live and
its missing reports are counted. A UAV whose token is still missing after the grace is lost then. Each
outage is recorded (simulated and wall-clock times) for summary.json and the recording.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

GRACE_S = 3.0  # wall seconds after the world's router is back: 6 client retry periods and a lease


@dataclass
class BusLink:
    """Whether the world hears the bus, from its Zenoh session's router count, sampled at times it chooses."""

    grace_s: float = GRACE_S
    down_since: tuple[float, float] | None = None  # (sim t, wall s) the link went, while it is down
    up_wall: float | None = None  # wall s the link came back (the last time)
    outages: list[dict[str, Any]] = field(default_factory=list)

    def observe(self, connected: bool, t_s: float, wall_s: float) -> dict[str, Any] | None:
        """Note the link's state at sim time t_s, wall time wall_s; the finished outage when it ends."""
        if not connected:
            if self.down_since is None:
                self.down_since = (t_s, wall_s)
            return None
        if self.down_since is None:
            return None
        (t0, w0), self.down_since = self.down_since, None
        self.up_wall = wall_s
        out = {"t": t0, "end_t": t_s, "down_unix_s": w0, "up_unix_s": wall_s, "wall_s": wall_s - w0}
        self.outages.append(out)
        return out

    def holding(self, wall_s: float) -> bool:
        """True while losses are not declared: the link is down, or came back less than grace_s ago."""
        if self.down_since is not None:
            return True
        return self.up_wall is not None and wall_s - self.up_wall < self.grace_s
