"""Slot refinement (docs/planner.md): each new relay's slot moved off its lattice point to widen its hops.

Pure core: a batched loss function and a terrain height function come in, no I/O, no clock.

A chain's hops hold at the roadmap's margin (2σ) at the candidates, but the loss over terrain changes
within tens of metres, so a point near a candidate often holds its hops with more. With independent
shadowing of σ dB per hop, a hop of margin m (limit − loss, dB) fails a tick with probability
Q(m / σ); the expected number of faded hops per tick, Σ_h Q(m_h / σ), is what a long chain's service
loses to fading. ``refine`` lowers it by pattern search: each movable relay tries the 8 horizontal
neighbours of a square of half-width h around its point and the points h / 2 above and below (h
halved when none helps, from ``step_m`` / 2 down to ``step_m`` / 16), within ``reach_m`` of its
candidate (each horizontal axis), inside the flyable box (the lattice's heights: terrain + clearance
+ LIFT_M up to z̄ − LIFT_M, the airspace's x, y), on a straight line from the candidate clear of
terrain by ``clear_m`` (so that a UAV that reaches the candidate reaches the slot: the MPC does not
plan around a ridge), at least ``sep_m`` from every other slot, and keeping every one of its hops at
the margin or at what it had (both ways: the larger of the two directions' losses counts, the
smaller must stay at or above a UAV–UAV hop's floor (12)). Relays with no hop between them (a colour
class of the plan's hop graph) move in the same round, their trial points in one loss call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from ground_station.chains import Box

FloatArray = NDArray[np.float64]
LossFn = Callable[[FloatArray, FloatArray], FloatArray]  # (n, 3) tx, (n, 3) rx ENU m → (n,) dB
HeightFn = Callable[[FloatArray, FloatArray], FloatArray]  # x, y (n,) ENU m → terrain height (n,) m

LEVELS = (2.0, 4.0, 8.0, 16.0)  # the pattern's half-widths: step_m over these
Z_SCALE = 0.5  # vertical offsets are this share of the horizontal ones
LINE_SAMPLES = 12  # points along the straight line from the candidate to a trial point, ends included
MAX_PASSES = 4  # passes over the movable relays per level
# the pattern: the 8 horizontal neighbours of a square and straight up and down
PATTERN = np.array(
    [(x, y, 0) for x in (-1, 0, 1) for y in (-1, 0, 1) if x or y] + [(0, 0, 1), (0, 0, -1)], float
)


@dataclass(frozen=True)
class Hop:
    """A planned hop: from movable relay ``a`` to movable relay ``b``, or (``b`` None) to fixed ends.

    ``ends`` (k, 3) ENU m: the fixed end's positions (the base; a target now and at its look-ahead),
    the worst over them counts. ``floor_db``: least loss allowed (UAV–UAV (12)), −inf for none.
    """

    a: int
    b: int | None
    ends: FloatArray
    limit_db: float
    floor_db: float = -math.inf


def fade_probability(margin_db: FloatArray, sigma_db: float) -> FloatArray:
    """Q(m / σ): the chance that shadowing of σ dB breaks a hop of margin m dB in a tick (elementwise)."""
    m = np.asarray(margin_db, dtype=np.float64)
    if sigma_db <= 0.0:
        return (m < 0.0).astype(np.float64)
    return np.asarray(ndtr(-m / sigma_db), dtype=np.float64)  # as planner.service_probability's Φ


def refine(
    pos: FloatArray,
    movable: Sequence[int],
    hops: Sequence[Hop],
    others: FloatArray,
    loss_fn: LossFn,
    height: HeightFn,
    box: Box,
    step_m: float,
    sigma_db: float,
    margin_db: float,
    sep_m: float,
    reach_m: float | None = None,
    clear_m: float = 0.0,
) -> FloatArray:
    """Refined positions (n, 3) of the relays at `pos` (n, 3): the `movable` ones moved, the others kept.

    `box`: where a slot may be (x, y bounds; z between terrain + ``clearance_m`` and ``z_max_m``);
    `reach_m`: how far (each horizontal axis) a slot may move from its candidate, default a step;
    `clear_m`: the straight line from the candidate keeps this above terrain.

    `others` (k, 3): slots of UAVs outside these hops, kept `sep_m` away from. Relays with no hop between
    them move together (one loss call for a colour class of the hop graph); deterministic: the same
    inputs give the same slots.
    """
    out = np.array(pos, dtype=np.float64, copy=True)
    home = out.copy()
    reach = step_m if reach_m is None else reach_m
    incident = {i: [h for h in hops if h.a == i or h.b == i] for i in movable}
    movers = [i for i in movable if incident[i]]
    if not movers:
        return out
    start = _margins(out, {i: out[i][None, :] for i in movers}, incident, loss_fn)
    floor = {i: np.minimum(m[0], margin_db) for i, m in start.items()}  # the margin, or what it had
    groups = _colours(movers, hops)
    for level in LEVELS:
        h = step_m / level
        offsets = PATTERN * np.array([h, h, h * Z_SCALE])
        for _ in range(MAX_PASSES):
            moved = False
            for group in groups:
                trials = {  # row 0: where it is
                    i: np.vstack([out[i], _feasible(out[i] + offsets, home[i], out, i, others, height,
                                                    box, sep_m, reach, clear_m)])
                    for i in group
                }  # fmt: skip
                got = _margins(out, trials, incident, loss_fn)
                for i in group:
                    for j in _better(got[i], floor[i], sigma_db):
                        if _apart(trials[i][j], out, i, others, sep_m):
                            out[i] = trials[i][j]
                            moved = True
                            break
            if not moved:
                break
    return out


def _better(margins: FloatArray, floor: FloatArray, sigma_db: float) -> list[int]:
    """Rows of a (1 + t, hops) margin array (row 0: where the relay is) with fewer expected faded hops
    than row 0 and every hop at its floor, best first."""
    cost = fade_probability(margins, sigma_db).sum(axis=1)
    ok = np.all(margins >= floor[None, :] - 1e-9, axis=1)
    rows = [int(j) for j in np.argsort(cost[1:], kind="stable") + 1]
    return [j for j in rows if ok[j] and cost[j] < cost[0] - 1e-6]


def _colours(nodes: Sequence[int], hops: Sequence[Hop]) -> list[list[int]]:
    """Greedy colouring of the relays' hop graph: classes of relays with no hop between them."""
    nbr: dict[int, set[int]] = {i: set() for i in nodes}
    for h in hops:
        if h.b is not None and h.a in nbr and h.b in nbr:
            nbr[h.a].add(h.b)
            nbr[h.b].add(h.a)
    colour: dict[int, int] = {}
    for i in nodes:
        used = {colour[j] for j in nbr[i] if j in colour}
        colour[i] = next(c for c in range(len(nodes) + 1) if c not in used)
    return [[i for i in nodes if colour[i] == c] for c in sorted(set(colour.values()))]


def _apart(p: FloatArray, pos: FloatArray, i: int, others: FloatArray, sep_m: float) -> bool:
    """True if point p is at least sep_m from every slot but relay i's own."""
    rest = np.concatenate([np.delete(pos, i, axis=0), others.reshape(-1, 3)], axis=0)
    return rest.shape[0] == 0 or float(np.linalg.norm(rest - p, axis=1).min()) >= sep_m


def _feasible(
    trial: FloatArray,
    home: FloatArray,
    pos: FloatArray,
    i: int,
    others: FloatArray,
    height: HeightFn,
    box: Box,
    sep_m: float,
    reach_m: float,
    clear_m: float,
) -> FloatArray:
    """The trial points (t, 3) inside the box, within reach_m of home, on a line from home clear_m above
    terrain, and sep_m from every other slot."""
    x, y, z = trial[:, 0], trial[:, 1], trial[:, 2]
    frac = np.linspace(0.0, 1.0, LINE_SAMPLES)[1:-1]
    line = home[None, None, :] + frac[None, :, None] * (trial - home)[:, None, :]  # (t, s, 3)
    # one terrain read for the trial points and their lines (pointwise: the same heights)
    h = np.asarray(
        height(np.concatenate([x, line[..., 0].ravel()]), np.concatenate([y, line[..., 1].ravel()])),
        dtype=np.float64,
    )
    ground, under = h[: len(x)], h[len(x) :]
    ok = (x >= box.x_min_m) & (x <= box.x_max_m) & (y >= box.y_min_m) & (y <= box.y_max_m)
    ok &= (np.abs(x - home[0]) <= reach_m) & (np.abs(y - home[1]) <= reach_m)
    ok &= (z >= ground + box.clearance_m) & (z <= box.z_max_m)
    ok &= (line[..., 2] >= under.reshape(line.shape[:2]) + clear_m).all(axis=1)
    rest = np.concatenate([np.delete(pos, i, axis=0), others.reshape(-1, 3)], axis=0)
    if rest.shape[0]:
        d = np.linalg.norm(trial[:, None, :] - rest[None, :, :], axis=2)
        ok &= d.min(axis=1) >= sep_m
    return trial[ok]


def _margins(
    pos: FloatArray, trials: dict[int, FloatArray], incident: dict[int, list[Hop]], loss_fn: LossFn
) -> dict[int, FloatArray]:
    """Per relay i, margins (t_i, hops_i) dB of its hops with i at each of its trial points (one loss
    call for all): limit − the worse way, worst end; −inf where the better way is under the hop's floor.
    No two relays of `trials` may share a hop."""
    txs: list[FloatArray] = []
    rxs: list[FloatArray] = []
    parts: list[tuple[int, int, Hop, int]] = []  # relay, column, hop, links one way
    for i, trial in trials.items():
        t = trial.shape[0]
        for c, h in enumerate(incident[i]):
            ends = (
                np.asarray(h.ends, dtype=np.float64).reshape(-1, 3)
                if h.b is None
                else pos[h.b if h.a == i else h.a][None, :]
            )
            a, b = np.repeat(trial, ends.shape[0], axis=0), np.tile(ends, (t, 1))
            txs += [a, b]
            rxs += [b, a]
            parts.append((i, c, h, a.shape[0]))
    out = {i: np.empty((trial.shape[0], len(incident[i]))) for i, trial in trials.items()}
    if not parts:
        return out
    loss = np.asarray(loss_fn(np.concatenate(txs), np.concatenate(rxs)), dtype=np.float64)
    at = 0
    for i, c, h, n in parts:
        t = trials[i].shape[0]
        fwd, back = loss[at : at + n], loss[at + n : at + 2 * n]
        at += 2 * n
        worst = np.maximum(fwd, back).reshape(t, -1).max(axis=1)
        low = np.minimum(fwd, back).reshape(t, -1).min(axis=1)
        out[i][:, c] = np.where(low >= h.floor_db, h.limit_db - worst, -np.inf)
    return out
