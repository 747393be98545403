"""The roadmap planner's data (design.md §11): target hop sets, plans, a plan under construction.

Shared by ``ground_station.roadmap_plan`` (the core), ``roadmap_tiers`` and ``roadmap_mode``, with the
previous plan's chains (``old_chain``), the candidates near other targets' (``others_near``) and what every
priority order of a plan shares (``PlanInputs``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
Nodes = tuple[int, ...]


@dataclass(frozen=True)
class TargetHopSet:
    """Candidates (indices) whose hop to a target holds at the margin, and those hops' margins (dB).

    one_way: the candidates whose hop holds in the world's direction alone (candidate → target, a
    superset of idx when idx asks both ways; None: the same as idx). The placement bound's k_l is
    counted on these, and a primary chain is kept within k_l + 1 relays of it where idx allows.
    """

    idx: IntArray
    margin_db: FloatArray
    one_way: IntArray | None = None


@dataclass
class Counts:
    """Calls made by the planner (its cost, counted rather than timed)."""

    bfs: int = 0
    bottleneck: int = 0


@dataclass(frozen=True)
class RoadmapPlan:
    """Per target its chains (candidate indices base → target, primary first) and their margins (dB)."""

    chains: tuple[tuple[Nodes, ...], ...]
    margins_db: tuple[tuple[float, ...], ...]
    fewest: tuple[int | None, ...]  # k_l on the whole hop graph (None: no chain reaches the target)
    order: tuple[int, ...]  # the priority order the targets were planned in

    @property
    def relays(self) -> list[int]:
        """The distinct candidates used, in the order of first use."""
        out: dict[int, None] = {}
        for cs in self.chains:
            for c in cs:
                out.update(dict.fromkeys(c))
        return list(out)


@dataclass(frozen=True)
class PlanInputs:
    """What every priority order of one plan shares (``RoadmapCore.plan``)."""

    hops: Sequence[TargetHopSet]  # per target, its hop set
    fewest: list[int | None]  # per target, k_l (None: unreachable)
    budget: int  # UAVs
    previous: RoadmapPlan | None
    mine: list[BoolArray | None]  # per target, the candidates near its previous chain
    share: bool  # chains may branch off other targets' relays
    carried: frozenset[int] = frozenset()  # targets whose previous primary chain is in service


@dataclass
class _State:
    """A plan under construction."""

    blocked: BoolArray
    left: int
    used: dict[int, Nodes] = field(default_factory=dict)  # candidate → its chain prefix (base → it)
    ends: set[int] = field(default_factory=set)  # candidates that talk to a target


@dataclass(frozen=True)
class _Option:
    """A start for a chain: a prefix (base → u; () = from the base), its new relays, reuse, margin."""

    prefix: Nodes
    new: int
    reuse: int
    margin_db: float


def old_chain(previous: RoadmapPlan | None, l: int, i: int) -> Nodes:
    """Target l's i-th chain in the previous plan (() if none)."""
    if previous is None or l >= len(previous.chains) or len(previous.chains[l]) <= i:
        return ()
    return previous.chains[l][i]


def others_near(mine: list[BoolArray | None]) -> Callable[[int], BoolArray | None]:
    """Per target, the candidates near other targets' previous chains (and not near its own)."""

    def others(l: int) -> BoolArray | None:
        near = [m for j, m in enumerate(mine) if j != l and m is not None]
        if not near:
            return None
        out: BoolArray = np.logical_or.reduce(near)
        own = mine[l]
        return out & ~own if own is not None else out

    return others
