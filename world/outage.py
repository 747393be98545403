"""Why a target went unserved: each tick after first service classed by its best chain (design.md §8).

For each tick the chain of the topology in force with the most true (faded) margin on its worst hop
is taken; if that margin is < 0 the tick is an outage, classed by the same chain's **model** loss at
the true positions: ``fade`` (the model says every hop is within its limit: shadowing broke it) or
``placement`` (the relays are not where the chain could work), and by its number of relays. A tick
whose topology has no chain to the target is ``none``.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from uavrelay.limits import HopLimits, chain_hops, chain_margins_db, link_name

LossFn = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (n, 3) tx, (n, 3) rx ENU m → (n,) dB


def classify_tick(
    paths: Sequence[Sequence[Any]],
    target: int,
    node_pos: Mapping[str, np.ndarray],
    faded_db: Mapping[str, float],
    limits: HopLimits,
    loss_db: LossFn,
) -> str:
    """ "served", "none", or "fade/<n>relay" / "placement/<n>relay" for one target at one tick."""
    best: tuple[float, list[int]] | None = None
    for entry in paths:
        l, uavs = int(entry[0]), [int(u) for u in entry[1]]
        if l != target or not uavs or any(f"uav{u}" not in node_pos for u in uavs):
            continue
        worst = np.inf
        for a, b, kind in chain_hops(uavs, l):
            worst = min(worst, limits.of(kind, l) - faded_db.get(link_name(a, b), np.inf))
        if best is None or worst > best[0]:
            best = (worst, uavs)
    if best is None:
        return "none"
    if best[0] >= 0:
        return "served"
    model_ok = bool((chain_margins_db(best[1], target, node_pos, limits, loss_db) >= 0).all())
    return f"{'fade' if model_ok else 'placement'}/{len(best[1])}relay"


def outage_causes(
    ticks: Sequence[tuple[float, Sequence[Sequence[Any]], dict[str, np.ndarray], dict[str, float]]],
    n_targets: int,
    limits: HopLimits,
    loss_db: LossFn,
) -> list[dict[str, int]]:
    """Per target, counts of each class over the ticks from its first service on.

    ticks: (t_s, topology paths in force, node positions by name, faded loss by link name), in order.
    """
    out: list[Counter[str]] = [Counter() for _ in range(n_targets)]
    first = [False] * n_targets
    for _, paths, pos, faded in ticks:
        for l in range(n_targets):
            c = classify_tick(paths, l, pos, faded, limits, loss_db)
            first[l] |= c == "served"
            if first[l]:
                out[l][c] += 1
    return [dict(sorted(c.items())) for c in out]
