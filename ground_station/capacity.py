"""Edge capacities of the graphs (31)–(33): h = c̄ − ĉ (29) with c̄ from the LP (30), in dB of margin.

Three rules, all from the same (29):

- ``"paper"``: every link gets h = c̄ − ĉ > 0, exactly as the paper (the reference's default).
- ``"limits"`` (production's default): for target l, if some chain base → … → target exists whose every
  hop is within its limit (c̄_{i-0}, c̄_{i-j}, c̄_{i-(M+l)}), the hops over their limit get capacity 0 in
  that target's graph, so every path chosen for it is one a radio engineer accepts; when no such chain
  exists the target's graph keeps the paper's capacities (best effort: the MPC's slacks then pull the
  UAVs towards feasibility). The lower bound c_{i-j} is a separation constraint for the MPC, not a
  radio limit, and does not change capacities.
- ``"margin"`` (our rule, beyond the paper; `reconfiguration.capacity_rule`): as "limits", but (29)
  takes each hop's own limit plus a fixed B in place of the one c̄ of (30):
  h = max(0, c̄_hop − r + B − ĉ). Under (30) the worst link in the air sets c̄ for every hop (a
  terrain-blocked UAV–target link lifts it to ~200 dB), so a hop 0.3 dB inside its limit and one
  10 dB inside get nearly the same capacity and (34) cannot see that a target hangs on a marginal
  chain; with per-hop limits a chain's flow is B plus its margin.
  A hop more than B beyond its limit gets nothing (a link no UAV can bring within limit is not
  chased).

The reserve r (``reserve_db``, 0 by default) makes "within its limit" mean ĉ ≤ limit − r: room for
fading, so that a chain that shadowing breaks most of the time does not count as one within limits.

Links with +inf loss (no link) get capacity 0 under every rule and are left out of c̄.
Reference and production consume the same capacity arrays, so their equivalence holds rule by rule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ground_station.model import LossTable

RULES = ("paper", "limits", "margin")
MARGIN_OFFSET_DB = 40.0  # the "margin" rule's B (chosen on seeds 1–5 of the paper scenarios, README)


@dataclass(frozen=True, eq=False)
class Capacities:
    """Capacity matrices (L, M+2, M+2) (node 0 base, 1..M UAVs, M+1 target l), c̄ (dB), per-target flags."""

    cap: np.ndarray
    c_bar_db: float
    within: np.ndarray  # (L, M+2, M+2) bool: the hop is within its limit
    chain_within_limits: np.ndarray  # (L,) bool: some base → target chain has every hop within its limit
    rule: str


def c_bar_db(base: np.ndarray, uav: np.ndarray, target: np.ndarray, eps_c_db: float) -> float:
    """Solution of LP (30): the largest finite approximate loss over all UAV links plus ε_c (dB)."""
    m = base.shape[0]
    off = ~np.eye(m, dtype=bool)
    vals = np.concatenate([base, uav[off], target.ravel()])
    vals = vals[np.isfinite(vals)]
    return float(vals.max() + eps_c_db) if vals.size else float(eps_c_db)


def reached_from(adj: np.ndarray, start: int) -> np.ndarray:
    """(L, K) bool: the nodes reachable from node `start` in each boolean adjacency matrix adj (L, K, K)."""
    n_t, k, _ = adj.shape
    reach = np.zeros((n_t, k), dtype=bool)
    if k == 0:
        return reach
    reach[:, start] = True
    for _ in range(k):
        new = reach | np.einsum("lk,lkj->lj", reach, adj)
        if (new == reach).all():
            break
        reach = new
    return reach


def _reachable(adj: np.ndarray) -> np.ndarray:
    """(L,) bool: node K−1 is reachable from node 0 in each boolean adjacency matrix adj (L, K, K)."""
    n_t, k, _ = adj.shape
    return reached_from(adj, 0)[:, k - 1] if k else np.zeros(n_t, dtype=bool)


def capacities(
    table: LossTable,
    rule: str = "paper",
    eps_c_db: float = 1.0,
    offset_db: float = MARGIN_OFFSET_DB,
    reserve_db: float = 0.0,
) -> Capacities:
    """Capacities (29) of every target's graph (31)–(33) under `rule` ("paper", "limits", "margin"), dB.

    reserve_db r: a hop is within its limit when ĉ ≤ limit − r (room for fading); offset_db: the
    "margin" rule's B in h = max(0, limit − r + B − ĉ).
    """
    if rule not in RULES:
        raise ValueError(f"unknown capacity rule {rule!r}; expected one of {RULES}")
    if not np.isfinite(eps_c_db) or eps_c_db <= 0:
        raise ValueError("eps_c_db must be a positive finite number (the ε_c of (30))")
    base, uav, target = table.effective()
    m, n_t = table.m, table.n_targets
    k = m + 2
    cb = c_bar_db(base, uav, target, eps_c_db)
    h = np.zeros((k, k))
    ok = np.zeros((k, k), dtype=bool)
    off = ~np.eye(m, dtype=bool)

    def top(limit_db: np.ndarray) -> np.ndarray:
        """The c̄ of (29) for hops with these limits: (30)'s one value, or (margin) limit − r + B."""
        return limit_db + (offset_db - reserve_db) if rule == "margin" else np.full(limit_db.shape, cb)

    h[0, 1 : m + 1] = top(table.base_limit_db) - base
    # "within its limit" is judged on the approximate (model) loss: an instantaneous fade lowers a hop's
    # capacity through the measured loss, but does not take the hop out of the engineer's set
    ok[0, 1 : m + 1] = table.base_db <= table.base_limit_db - reserve_db
    h[1 : m + 1, 1 : m + 1] = np.where(off, top(table.uav_limit_db) - uav, 0.0)
    ok[1 : m + 1, 1 : m + 1] = off & (table.uav_db <= table.uav_limit_db - reserve_db)
    cap = np.repeat(h[None], n_t, axis=0)
    within = np.repeat(ok[None], n_t, axis=0)
    cap[:, 1 : m + 1, k - 1] = (top(table.target_limit_db) - target).T
    within[:, 1 : m + 1, k - 1] = (table.target_db <= table.target_limit_db - reserve_db).T
    cap[~np.isfinite(cap)] = 0.0  # +inf loss: no link
    cap = np.maximum(cap, 0.0)
    within &= cap > 0
    chain = _reachable(within)
    if rule in ("limits", "margin"):
        cap = np.where(chain[:, None, None] & ~within, 0.0, cap)
    return Capacities(cap=cap, c_bar_db=cb, within=within, chain_within_limits=chain, rule=rule)
