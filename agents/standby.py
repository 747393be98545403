"""Where a UAV with no role in the topology waits: inside the weakest target's chain (our rule, design.md §5).

The paper gives an unused UAV no constraint, so it hovers wherever it was dropped; when that place is
out of every link's limit, no later reconfiguration can give it a role (its hops have no capacity
under the "limits" rule) and the fleet loses a relay for good. Instead a UAV outside every path plans
as a relay inserted in the weakest hop (least margin to its limit; the longest without a loss
model) of the weakest target's widest chain — an unserved target
first, else the smallest flow — so the next reconfiguration finds it where it can add flow. Only the
standby UAV takes these links as goals; the UAVs of the chain keep their own.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Hop:
    """One end of the standby UAV's hop: kind "base" | "uav" | "target", its id, its position (ENU m)."""

    kind: str
    ident: int
    pos_enu_m: np.ndarray


def weakest_target(paths: list[list], n_targets: int) -> int | None:
    """Index of the target to strengthen: one without paths first, else the smallest total flow."""
    if n_targets == 0:
        return None
    flow = np.zeros(n_targets)
    has = np.zeros(n_targets, dtype=bool)
    for entry in paths:
        l = int(entry[0])
        if 0 <= l < n_targets:
            flow[l] += float(entry[2])
            has[l] = True
    if not has.all():
        return int(np.nonzero(~has)[0][0])
    return int(np.argmin(flow))


def standby_hop(
    paths: list[list],
    base_enu_m: np.ndarray,
    uav_pos: dict[int, np.ndarray],
    targets_enu_m: list[np.ndarray],
    margin_db: Callable[[list[tuple[Hop, Hop]]], np.ndarray] | None = None,
) -> tuple[Hop, Hop] | None:
    """The two ends (from, to) of the weakest hop of the weakest target's widest chain, or None.

    paths: the topology's [target, [UAV ids base → target], flow]; uav_pos: positions of live UAVs;
    margin_db: each hop's limit minus its loss (dB), the weakest is the smallest; without it, the
    longest hop is taken.
    """
    l = weakest_target(paths, len(targets_enu_m))
    if l is None:
        return None
    chains = [e for e in paths if int(e[0]) == l and all(int(u) in uav_pos for u in e[1])]
    chain = [int(u) for u in max(chains, key=lambda e: float(e[2]))[1]] if chains else []
    nodes = [
        Hop("base", 0, np.asarray(base_enu_m, float)),
        *(Hop("uav", u, np.asarray(uav_pos[u], float)) for u in chain),
        Hop("target", l, np.asarray(targets_enu_m[l], float)),
    ]
    hops = list(itertools.pairwise(nodes))
    if margin_db is not None:
        i = int(np.argmin(margin_db(hops)))
    else:
        i = int(np.argmax([float(np.linalg.norm(a.pos_enu_m - b.pos_enu_m)) for a, b in hops]))
    return hops[i]
