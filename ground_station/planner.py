"""Chain planning for the fleet (our extension, design.md §5): relays per target, and which UAV flies where.

A layout (``ground_station.chains.Layout``) is one chain of k_l relays per target, or a shared trunk
of relays from the base that branches to the targets. A chain whose hops keep margins m_h holds
under log-normal shadowing of σ dB with probability P = Π_h Φ(m_h / σ) (independent per hop). The
layout, with at most M relays, maximises lexicographically: the number of targets with P ≥ the
service goal, then the smallest P, then the sum of P (so a spare UAV is still used where it adds
margin). Slots are then dealt to UAVs by a linear assignment minimising the sum of squared flight
times at full speed. Pure: loss and height are callables.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.special import ndtr  # the standard normal CDF (what scipy.stats.norm.cdf evaluates)

from ground_station.chains import (
    Box,
    ChainLimits,
    FloatArray,
    HeightFn,
    Layout,
    LossFn,
    TreePlan,
    plan_layout,
)
from uavrelay.limits import UavLimits

Slot = tuple[float, float, float]


@dataclass(frozen=True)
class FleetPlan:
    """The plan: its layout, the UAV on each slot, each UAV's slot (ENU m), per target P."""

    layout: Layout
    uav_of_slot: tuple[int, ...]  # slot index → UAV id
    slots: dict[int, Slot]  # UAV id → slot
    service_p: tuple[float, ...]  # per target: the planned chain's probability to hold

    @property
    def chains(self) -> tuple[tuple[int, ...], ...]:
        """Per target, the UAV ids of its chain base → target."""
        return tuple(
            tuple(self.uav_of_slot[i] for i in self.layout.chain(l)) for l in range(len(self.layout.branches))
        )


def service_probability(hop_margin_db: FloatArray, sigma_db: float) -> float:
    """P = Π Φ(m_h / σ): the chance that every hop holds under independent shadowing of σ dB (0: no hop)."""
    m = np.asarray(hop_margin_db, dtype=np.float64)
    if m.size == 0:
        return 0.0
    if sigma_db <= 0:
        return float(np.all(m >= 0))
    return float(np.prod(ndtr(m / sigma_db)))


def score(p: Sequence[float], goal: float) -> tuple[int, float, float]:
    """The lexicographic objective: (targets with P ≥ goal, min P, Σ P)."""
    return (sum(x >= goal for x in p), min(p) if p else 0.0, float(sum(p)))


def layouts(m: int, n_targets: int, k_max: int, trunk_max: int) -> list[Layout]:
    """Every layout of at most m relays and chains of at most k_max.

    A trunk needs two targets or more, and ends at one target at most (ξ is single-valued).
    """
    out = []
    for trunk in range(min(trunk_max, m) + 1 if n_targets >= 2 else 1):
        for br in itertools.product(range(k_max - trunk + 1), repeat=n_targets):
            if trunk + sum(br) > m or (trunk and sum(b == 0 for b in br) > 1) or trunk + sum(br) == 0:
                continue
            out.append(Layout(trunk, tuple(br)))
    return out


def flight_time_s(
    pos: FloatArray, slot: FloatArray, s_bar_mps: float, vz_bar_mps: float, octagon: bool = False
) -> float:
    """Time (s) to fly to slot at the speed limits (3)–(4) (square, or octagon): the slowest face."""
    d = np.abs(np.asarray(slot, dtype=np.float64) - np.asarray(pos, dtype=np.float64))
    horizontal = UavLimits(s_bar_mps, vz_bar_mps, octagon=octagon).horizontal_time_s(d[0], d[1])
    return float(max(horizontal, d[2] / vz_bar_mps))


def assign(
    uav_ids: Sequence[int],
    pos: dict[int, FloatArray],
    speeds: dict[int, tuple[float, float]],
    slots: FloatArray,
    octagon: bool = False,
    weights: Sequence[float] | None = None,
) -> tuple[int, ...]:
    """The UAV id of each slot (n, 3), minimising Σ w_slot · flight time² (n ≤ number of UAVs).

    weights: per slot (default 1): a slot weighted more is filled by a nearer UAV first.
    """
    if len(slots) == 0:
        return ()
    cost = np.array(
        [[flight_time_s(pos[u], s, *speeds[u], octagon) ** 2 for s in slots] for u in uav_ids],
        dtype=np.float64,
    )
    if weights is not None:
        cost = cost * np.asarray(weights, dtype=np.float64)[None, :]
    rows, cols = linear_sum_assignment(cost)
    out = [0] * len(slots)
    for r, c in zip(rows, cols, strict=True):
        out[c] = int(uav_ids[r])
    return tuple(out)


class ChainPlanner:
    """Plans layouts for the fleet; keeps each layout's last plan to warm-start the next search."""

    def __init__(
        self,
        loss: LossFn,
        height: HeightFn,
        base_enu_m: FloatArray,
        limits: Sequence[ChainLimits],
        box: Box,
        sigma_db: float,
        goal: float = 0.9,
        k_max: int = 4,
        trunk_max: int = 2,
        octagon: bool = False,
    ) -> None:
        self.loss, self.height = loss, height
        self.base = np.asarray(base_enu_m, dtype=np.float64)
        self.limits = list(limits)
        self.box = box
        self.sigma_db = sigma_db
        self.goal = goal
        self.k_max = k_max
        self.trunk_max = trunk_max
        self.octagon = octagon  # the UAVs' horizontal speed set (agents.problem.UavLimits)
        self._cache: dict[Layout, tuple[FloatArray, TreePlan]] = {}

    def layout_plan(self, layout: Layout, targets: FloatArray) -> TreePlan:
        """The slots of a layout for these target positions (L, 3) (cached while no target has moved)."""
        hit = self._cache.get(layout)
        if hit is not None and np.allclose(hit[0], targets, atol=1.0):
            return hit[1]
        init = hit[1].slots_enu_m if hit is not None else None
        plan = plan_layout(self.loss, self.height, self.base, targets, layout, self.limits, self.box, init)
        self._cache[layout] = (np.array(targets, copy=True), plan)
        return plan

    def search_all(
        self, m: int, targets_enu_m: Sequence[FloatArray], stop: Callable[[], bool] = lambda: False
    ) -> bool:
        """Search every layout of at most m relays (and each target's own chains) now.

        Later searches of these layouts start from these plans (warm), so none is cold mid-run.
        `stop` is asked before each layout; True ends the search there. Returns True if it searched all.
        """
        tg = np.asarray(targets_enu_m, dtype=np.float64).reshape(-1, 3)
        n_t, k_top = tg.shape[0], min(self.k_max, m)
        own = [Layout.own(l, k, n_t) for l in range(n_t) for k in range(1, k_top + 1)]
        for lay in own + [lay for lay in layouts(m, n_t, k_top, self.trunk_max) if lay.trunk]:
            if stop():
                return False
            self.layout_plan(lay, tg)
        return True

    def _probabilities(self, plan: TreePlan) -> list[float]:
        """Per target, its chain's P under this plan."""
        return [service_probability(plan.chain_margins_db(l), self.sigma_db) for l in range(len(self.limits))]

    def plan(
        self,
        uav_ids: Sequence[int],
        pos: dict[int, FloatArray],
        speeds: dict[int, tuple[float, float]],
        targets_enu_m: Sequence[FloatArray],
        current: FleetPlan | None = None,
        joined: Sequence[int] = (),
        switch_p: float = 0.05,
    ) -> FleetPlan:
        """The layout with the best score for these UAVs, its slots dealt by flight time.

        With a current plan whose UAVs are all still here, its layout is kept unless the best one meets
        the goal for more targets or raises the smallest P by more than switch_p; a kept layout keeps
        each UAV on its slot index, and only the slots move. With joined UAVs the best layout is taken
        (they get a role now).
        """
        tg = np.asarray(targets_enu_m, dtype=np.float64).reshape(-1, 3)
        m, n_t = len(uav_ids), tg.shape[0]
        k_top = min(self.k_max, m)
        # independent chains first: each target's chain alone, and the bound they give a trunk layout
        single = {
            (l, k): self.layout_plan(Layout.own(l, k, n_t), tg)
            for l in range(n_t)
            for k in range(1, k_top + 1)
        }
        prob = [
            [0.0] + [self._probabilities(single[l, k])[l] for k in range(1, k_top + 1)] for l in range(n_t)
        ]
        results: dict[Layout, tuple[tuple[int, float, float], list[float]]] = {}
        best: Layout | None = None

        def consider(lay: Layout, p: list[float]) -> None:
            nonlocal best
            results[lay] = (score(p, self.goal), p)
            if best is None or (results[lay][0], -lay.n_slots) > (results[best][0], -best.n_slots):
                best = lay

        trunks = []
        for lay in layouts(m, n_t, k_top, self.trunk_max):
            if lay.trunk == 0:
                consider(lay, self._layout_probabilities(lay, prob, tg))
            else:  # each target's own chain of as many relays bounds a shared trunk (up to the search)
                trunks.append(
                    (score([prob[l][lay.trunk + k] for l, k in enumerate(lay.branches)], self.goal), lay)
                )
        for bound, lay in sorted(trunks, key=lambda bl: (bl[0], -bl[1].n_slots), reverse=True):
            if best is not None and bound < results[best][0]:
                continue
            consider(lay, self._probabilities(self.layout_plan(lay, tg)))
        if best is None:
            return FleetPlan(Layout(0, (0,) * n_t), (), {}, (0.0,) * n_t)
        if current is not None and set(current.uav_of_slot) <= set(uav_ids) and not joined:
            old = current.layout
            p_old = self._layout_probabilities(old, prob, tg)
            s_old, s_new = score(p_old, self.goal), results[best][0]
            if not (s_new[0] > s_old[0] or s_new[1] > s_old[1] + switch_p):
                return _fleet(old, current.uav_of_slot, self._slots(old, single, tg), p_old)
        slots = self._slots(best, single, tg)
        owners = assign(list(uav_ids), pos, speeds, slots, self.octagon)
        return _fleet(best, owners, slots, results[best][1])

    def _layout_probabilities(self, lay: Layout, prob: list[list[float]], tg: FloatArray) -> list[float]:
        """Per target P of a layout: its joint plan with a trunk, else prob[l][k] of each own chain."""
        if lay.trunk:
            return self._probabilities(self.layout_plan(lay, tg))
        return [prob[l][k] for l, k in enumerate(lay.branches)]

    def _slots(self, lay: Layout, single: dict[tuple[int, int], TreePlan], tg: FloatArray) -> FloatArray:
        """Slots (n, 3) of a layout, in Layout slot order (branch by branch without a trunk)."""
        if lay.trunk:
            return self.layout_plan(lay, tg).slots_enu_m
        parts = [single[l, k].slots_enu_m for l, k in enumerate(lay.branches) if k]
        return np.concatenate(parts) if parts else np.zeros((0, 3))


def _fleet(lay: Layout, owners: Sequence[int], slots: FloatArray, p: Sequence[float]) -> FleetPlan:
    """The FleetPlan record of a layout with its slot owners, slots (n, 3) and per-target P."""
    return FleetPlan(
        layout=lay,
        uav_of_slot=tuple(int(u) for u in owners),
        slots={int(u): (float(q[0]), float(q[1]), float(q[2])) for u, q in zip(owners, slots, strict=True)},
        service_p=tuple(float(x) for x in p),
    )
