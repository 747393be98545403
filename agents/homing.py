"""When a routed UAV on its way to its "roadmap" slot stops keeping its links and flies straight to the slot.

On its way to a slot farther than ``mpc.slot_hold_m``, a relay keeps its link goals (make before
break: its hops hold while it flies), and the slot only pulls the plan's end weakly
(``mpc.slot_weight``, agents/qp.py). The link planes are fitted over the reachable box; behind a
ridge they can point away from every position where a hop holds, and a target's goal drags its end
relay after the target. The relay then settles short of its slot, or drifts off it, with a hop of its
own to the base or to a UAV broken while the slot, where every hop holds at the planner's margin, is
in reach.

The rule (``mpc.slot_home = "timed"``, the default): a routed UAV with a slot, farther than
slot_hold_m from it, whose hop to the base, or to a chain neighbour within slot_hold_m of its own
slot, reads in the model at the tick's positions more than its limit less ``mpc.slot_home_db``
homes: it drops its link goals and flies to the slot (the router's aim, around ridges). It keeps
homing until it is within slot_hold_m (where ``holds_slot`` holds it without goals anyway), its
slot changes, or it is no longer routed. A broken target hop alone makes it home only once it has
read broken for ``mpc.slot_home_target_s`` (20 s) in a row: chasing a moving target keeps service
through a short shadow while the upstream hops hold, and the ground station's re-plan moves the
slot; a chase that has not found the target in that time gives way to the slot, where the hop
holds along the target's track by construction. ``"relays"`` never counts the target's hop,
``"all"`` counts it at once; ``"off"`` never homes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agents.problem import FloatArray, LinkGoal
from splat.pathloss import PathLossModel

SAME_SLOT_M = 1.0  # a slot within this of the homed one is the same slot (m)
RELAY_HOPS = ("base", "uav")  # the hops that count at once under "relays" and "timed"


def placed_hops(
    goals: list[LinkGoal], placed: Callable[[int], bool], kinds: tuple[str, ...] = RELAY_HOPS
) -> list[LinkGoal]:
    """The goals of these kinds whose other end is where the plan puts it.

    The base and a target always are; a UAV peer is when placed(peer) (the agent's ``holds_slot``:
    within slot_hold_m of its slot). A hop to a UAV still flying to its slot breaks for the flight,
    not for this UAV's place, and the link goals keep what they can of it (make before break).
    """
    return [g for g in goals if g.kind in kinds and (g.kind != "uav" or placed(g.peer))]


def hop_broken(goals: list[LinkGoal], pos_enu_m: FloatArray, margin_db: float, model: PathLossModel) -> bool:
    """True if a goal's model loss from pos (3,) ENU m is over its limit (the goal's plus margin_db, dB)."""
    if not goals:
        return False
    pos = np.asarray(pos_enu_m, dtype=np.float64)
    peers = np.array([g.peer_pos_enu_m for g in goals], dtype=np.float64)
    own = np.broadcast_to(pos, peers.shape)
    tx_is_own = np.array([g.uav_is_tx for g in goals])[:, None]
    tx, rx = np.where(tx_is_own, own, peers), np.where(tx_is_own, peers, own)
    limits = np.array([g.max_loss_db + margin_db for g in goals])
    return bool(np.any(model.loss_db(tx, rx) > limits))


@dataclass
class Homing:
    """One UAV's homing latch: the slot (3,) ENU m it flies to without link goals, or None."""

    slot_enu_m: FloatArray | None = None
    target_broken_since_s: float | None = None  # since when its target hop reads broken (tick time)

    def update(
        self,
        slot_enu_m: FloatArray | None,
        near: bool,
        hops: list[LinkGoal],
        pos_enu_m: FloatArray,
        margin_db: float,
        model: PathLossModel | None,
        target: TargetRule | None = None,
    ) -> bool:
        """True if the UAV homes this tick (drops its goals and flies to slot_enu_m).

        slot_enu_m: its slot (None: none, or not routed); near: within slot_hold_m of it; hops: the
        link goals whose break counts (placed_hops); a hop is broken over its goal's limit plus
        margin_db (dB); model: the path-loss model (None: never); target: its target hop's goal and
        how long it must read broken in a row to count (``mpc.slot_home_target_s``).
        """
        if slot_enu_m is None or near or model is None:
            self.slot_enu_m = self.target_broken_since_s = None
            return False
        slot = np.asarray(slot_enu_m, dtype=np.float64)
        if self.slot_enu_m is not None and np.allclose(self.slot_enu_m, slot, atol=SAME_SLOT_M):
            return True
        broken = hop_broken(hops, pos_enu_m, margin_db, model) or self._target_broken(
            target, pos_enu_m, margin_db, model
        )
        self.slot_enu_m = slot if broken else None
        if broken:
            self.target_broken_since_s = None
        return self.slot_enu_m is not None

    def _target_broken(
        self, target: TargetRule | None, pos_enu_m: FloatArray, margin_db: float, model: PathLossModel
    ) -> bool:
        """True once the target hop has read broken for target.after_s in a row (tracked here)."""
        if target is None or not target.goals or not hop_broken(target.goals, pos_enu_m, margin_db, model):
            self.target_broken_since_s = None
            return False
        if self.target_broken_since_s is None:
            self.target_broken_since_s = target.t_s
        return target.t_s - self.target_broken_since_s >= target.after_s


@dataclass(frozen=True)
class TargetRule:
    """A relay's target hop for homing: its goal(s), the tick time (s), and how long it must read
    broken in a row before it counts (s; ``mpc.slot_home_target_s``)."""

    goals: list[LinkGoal]
    t_s: float
    after_s: float
