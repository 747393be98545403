"""Route admission (our extension, design.md §5): a new chain carries traffic once it is expected to hold.

A chain of a new topology that was not routed before waits: the UAVs fly and hold it (it is in the
topology message's ``pending``), but no traffic is routed over it, so it does not serve its target,
until every hop has been measured within its limit at ``ticks`` ticks in a row **and** the model gives
the chain P ≥ ``p_min`` of holding at the positions the system knows. It is the link hysteresis of ad
hoc routing (OLSR's link sensing, RFC 3626 §14): a route that flickers while its relays are still on
their way is not offered. The model test matters because shadowing is correlated in time: a chain
short of its place can measure within its limits for several ticks in a row. ``ticks = 0`` and
``p_min = 0`` route every chain at once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from uavrelay.limits import HopLimits, chain_holds

Key = tuple[int, tuple[int, ...]]  # (target index, UAV ids base → target)


def keys_of(chains: Sequence[Sequence[Sequence[int]]]) -> set[Key]:
    """The (target, chain) keys of per-target chain lists."""
    return {(l, tuple(int(u) for u in c)) for l, cs in enumerate(chains) for c in cs if len(c)}


class Admission:
    """Which chains are routed, and how many good ticks in a row each waiting chain has had."""

    def __init__(self, ticks: int, p_min: float, limits: HopLimits) -> None:
        self.ticks = ticks
        self.p_min = p_min
        self.limits = limits
        self.routed: set[Key] = set()
        self.good: dict[Key, int] = {}  # waiting chain → ticks in a row with every hop within its limit

    def publish(self, chains: Sequence[Sequence[Sequence[int]]]) -> None:
        """The chains of a new topology: routed ones stay routed, new ones wait (unless there is no test)."""
        keys = keys_of(chains)
        if self.ticks == 0 and self.p_min <= 0:
            self.routed, self.good = keys, {}
            return
        self.routed &= keys
        self.good = {k: self.good.get(k, 0) for k in sorted(keys - self.routed)}

    def sense(self, measured_db: Mapping[str, float], p_of: Callable[[Key], float]) -> list[Key]:
        """Count one tick's measured losses (dB); the waiting chains admitted now (they are routed).

        p_of gives a chain's model probability to hold at the tick's positions; it is asked only of
        chains that have held for `ticks` ticks.
        """
        ready = []
        for k in self.good:
            self.good[k] = self.good[k] + 1 if chain_holds(k[1], k[0], measured_db, self.limits) else 0
            if self.good[k] >= self.ticks and (self.p_min <= 0 or p_of(k) >= self.p_min):
                ready.append(k)
        for k in ready:
            del self.good[k]
            self.routed.add(k)
        return ready

    def pending(self) -> list[Key]:
        """The chains that wait, in order."""
        return sorted(self.good)

    def resume(self, paths: Iterable[Sequence[Any]]) -> None:
        """Take a topology message's paths ([l, [uav ids], flow]) as routed (after a restart)."""
        self.routed = {(int(e[0]), tuple(int(u) for u in e[1])) for e in paths}
        self.good = {}
