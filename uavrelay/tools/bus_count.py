"""Messages and payload bytes through the router, counted by a subscriber in the router's own session.

The PyPI build of Zenoh (eclipse-zenoh 1.10.2) has no traffic counters in its admin space: with
``adminspace/enabled`` a router answers ``@/<zid>/router`` (locators, sessions and their links),
``@/<zid>/router/subscriber/**``, ``@/<zid>/router/linkstate/**`` and ``@/<zid>/router/metrics``,
whose OpenMetrics text holds only ``zenoh_build_info`` (the transport statistics need Zenoh built
with its ``stats`` feature; ``?_stats=true`` adds nothing). Without it, clients see only their own
``@/<zid>/session/**``. So the router counts for itself: a subscriber on ``uavrelay/**`` declared in
the router's session sees every put routed through it once (not once per receiver), with its
payload size. A run's router counts when its environment names a file
(``UAVRELAY_BUS_COUNT_OUT``, or ``--count-out``): the running totals by message kind, with one
``[unix_s, messages, bytes]`` sample every SAMPLE_S, are written there whole every SAMPLE_S and at
the end. Liveliness tokens and queries are not puts and are not counted.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

ENV = "UAVRELAY_BUS_COUNT_OUT"
KEY = "uavrelay/**"
SAMPLE_S = 0.5
METHOD = "subscriber on uavrelay/** in the router's own session (Zenoh admin space has no counters)"


def kind_of(key: str) -> str:
    """The message kind of a key ``uavrelay/v1/<run>/<what…>``: uav/3/state → uav/state, world/tick …"""
    parts = key.split("/")[3:]
    if len(parts) >= 3 and parts[0] == "uav":
        return f"uav/{parts[2]}"
    return "/".join(parts) or key


class BusCounter:
    """Counts every put on KEY in a session and writes the totals to a file every SAMPLE_S (whole)."""

    def __init__(self, session: zenoh.Session, out: Path) -> None:
        self.out = out
        self.lock = threading.Lock()
        self.msgs = 0
        self.bytes = 0
        self.by_kind: dict[str, list[int]] = {}  # kind → [messages, bytes]
        self.samples: list[list[float]] = []
        self.stop = threading.Event()
        self._sub = session.declare_subscriber(KEY, self._on_sample)
        self._thread = threading.Thread(target=self._loop, name="bus counter", daemon=True)
        self._thread.start()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        size = len(sample.payload)
        kind = kind_of(str(sample.key_expr))
        with self.lock:
            self.msgs += 1
            self.bytes += size
            row = self.by_kind.setdefault(kind, [0, 0])
            row[0] += 1
            row[1] += size

    def snapshot(self) -> dict[str, Any]:
        """The totals so far and the samples."""
        with self.lock:
            self.samples.append([time.time(), self.msgs, self.bytes])
            return {
                "method": METHOD,
                "messages": self.msgs,
                "bytes": self.bytes,
                "by_kind": {k: {"messages": v[0], "bytes": v[1]} for k, v in sorted(self.by_kind.items())},
                "samples": list(self.samples),
            }

    def write(self) -> None:
        """Write the snapshot to the file through a temporary name (whole or not at all)."""
        tmp = self.out.with_name(f".{self.out.name}.tmp")
        tmp.write_text(json.dumps(self.snapshot()))
        os.replace(tmp, self.out)

    def _loop(self) -> None:
        while not self.stop.wait(SAMPLE_S):
            self.write()

    def close(self) -> None:
        """Stop counting and write the final totals."""
        self.stop.set()
        self._thread.join(timeout=2.0)
        self._sub.undeclare()
        self.write()


def counter_for(session: zenoh.Session, out: str | None) -> BusCounter | None:
    """A counter writing to out (else to $UAVRELAY_BUS_COUNT_OUT), or None when neither names a file."""
    path = out or os.environ.get(ENV)
    return BusCounter(session, Path(path)) if path else None
