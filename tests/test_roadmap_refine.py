"""Slot refinement (ground_station.roadmap_refine): fewer expected faded hops, every constraint kept."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.chains import Box
from ground_station.roadmap_refine import Hop, LossFn, fade_probability, refine

STEP_M = 300.0
SIGMA_DB = 1.5
MARGIN_DB = 3.0
BOX = Box(-5000.0, 5000.0, -5000.0, 5000.0, 890.0, 110.0)  # slots 110 m above terrain, under 890 m


def flat(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Terrain at 100 m everywhere."""
    return np.full(np.shape(x), 100.0)


def bumpy_loss(seed: int) -> LossFn:
    """Free space at 2.4 GHz plus a smooth position-dependent term at both ends (not reciprocal)."""
    rng = np.random.default_rng(seed)
    k = rng.normal(0.0, 1.0 / 400.0, size=(4, 3))
    ph = rng.uniform(0.0, 2 * np.pi, size=4)
    amp = rng.uniform(1.0, 4.0, size=4)

    def bump(p: np.ndarray) -> np.ndarray:
        return sum(amp[i] * np.sin(p @ k[i] + ph[i]) for i in range(4))

    def loss(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        d_km = np.maximum(np.linalg.norm(tx - rx, axis=1), 1.0) / 1000.0
        return 32.45 + 20 * np.log10(2400.0) + 20 * np.log10(d_km) + bump(tx) + 0.5 * bump(rx)

    return loss


def chain(n: int, spacing_m: float = 1000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Base, n relays and a target on a line at 500 m height, spacing_m apart."""
    pts = np.array([[spacing_m * i, 0.0, 500.0] for i in range(n + 2)])
    return pts[0], pts[1:-1], pts[-1]


def hops_of(base: np.ndarray, n: int, target: np.ndarray, limit_db: float) -> list[Hop]:
    """The hops of a chain base → 0 … n−1 → target, all with the same limit."""
    out = [Hop(0, None, base[None, :], limit_db)]
    out += [Hop(i, i + 1, np.zeros((0, 3)), limit_db, 60.0) for i in range(n - 1)]
    return [*out, Hop(n - 1, None, target[None, :], limit_db)]


def margins(pos: np.ndarray, hops: list[Hop], loss: LossFn) -> np.ndarray:
    """Each hop's margin (limit − the worse way; worst end), dB."""
    out = []
    for h in hops:
        ends = h.ends if h.b is None else pos[h.b][None, :]
        a = np.repeat(pos[h.a][None, :], ends.shape[0], axis=0)
        worst = np.maximum(loss(a, ends), loss(ends, a)).max()
        out.append(h.limit_db - worst)
    return np.array(out)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5))
def test_refined_slots_fade_less_and_keep_every_constraint(seed: int, n: int) -> None:
    loss = bumpy_loss(seed)
    base, relays, target = chain(n)
    limit = float(margins(relays, hops_of(base, n, target, 0.0), loss).min() * -1.0) + MARGIN_DB + 0.5
    hops = hops_of(base, n, target, limit)
    before = margins(relays, hops, loss)
    assert (before >= MARGIN_DB).all()  # every hop holds at the margin on the lattice
    sep = 400.0
    got = refine(relays, range(n), hops, np.zeros((0, 3)), loss, flat, BOX, STEP_M, SIGMA_DB, MARGIN_DB, sep)
    after = margins(got, hops, loss)
    assert fade_probability(after, SIGMA_DB).sum() <= fade_probability(before, SIGMA_DB).sum() + 1e-12
    assert (after >= np.minimum(before, MARGIN_DB) - 1e-9).all()
    assert (np.abs(got[:, :2] - relays[:, :2]) <= STEP_M + 1e-9).all()
    assert (got[:, 2] >= 100.0 + BOX.clearance_m - 1e-9).all() and (got[:, 2] <= BOX.z_max_m + 1e-9).all()
    d = np.linalg.norm(got[:, None, :] - got[None, :, :], axis=2) + np.eye(n) * 1e9
    assert d.min() >= sep - 1e-9
    again = refine(
        relays, range(n), hops, np.zeros((0, 3)), loss, flat, BOX, STEP_M, SIGMA_DB, MARGIN_DB, sep
    )
    assert np.array_equal(got, again)  # same inputs, same slots


def test_a_relay_that_is_not_movable_stays_and_its_neighbours_still_move() -> None:
    loss = bumpy_loss(7)
    base, relays, target = chain(3)
    limit = float(-margins(relays, hops_of(base, 3, target, 0.0), loss).min()) + MARGIN_DB + 0.5
    hops = hops_of(base, 3, target, limit)
    got = refine(relays, [0, 2], hops, np.zeros((0, 3)), loss, flat, BOX, STEP_M, SIGMA_DB, MARGIN_DB, 400.0)
    assert np.array_equal(got[1], relays[1])
    assert not np.array_equal(got[[0, 2]], relays[[0, 2]])


def test_slots_keep_their_distance_from_other_uavs_slots() -> None:
    loss = bumpy_loss(3)
    base, relays, target = chain(2)
    limit = float(-margins(relays, hops_of(base, 2, target, 0.0), loss).min()) + MARGIN_DB + 0.5
    hops = hops_of(base, 2, target, limit)
    others = relays + np.array([0.0, 450.0, 0.0])  # another chain's UAVs 450 m to the side
    got = refine(relays, [0, 1], hops, others, loss, flat, BOX, STEP_M, SIGMA_DB, MARGIN_DB, 400.0)
    assert np.linalg.norm(got[:, None, :] - others[None, :, :], axis=2).min() >= 400.0


def test_the_fade_probability_is_the_normal_tail() -> None:
    got = fade_probability(np.array([0.0, 3.0, -3.0]), 1.5)
    want = [0.5, 0.5 * math.erfc(2.0 / math.sqrt(2.0)), 0.5 * math.erfc(-2.0 / math.sqrt(2.0))]
    assert got.tolist() == pytest.approx(want, rel=1e-12)
    assert (fade_probability(np.array([-1.0, 1.0]), 0.0) == np.array([1.0, 0.0])).all()


def test_a_slot_is_not_moved_across_a_ridge_the_uav_would_have_to_fly_around() -> None:
    """Loss falls to +x, but a thin ridge stands just +x of the candidate: the slot stays this side."""
    base, relays, target = chain(1)
    home_x = float(relays[0, 0])

    def ridge(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.where((x > home_x + 20.0) & (x < home_x + 40.0), 950.0, 100.0)

    def loss(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        def off(p: np.ndarray) -> np.ndarray:  # the relay's end: its offset in x from the candidate
            return np.where(np.abs(p[:, 0] - home_x) < 500.0, p[:, 0] - home_x, 0.0)

        return 106.5 - 0.03 * (off(tx) + off(rx))  # 3.5 dB margin at the candidate, more +x

    hops = hops_of(base, 1, target, 110.0)
    free = refine(relays, [0], hops, np.zeros((0, 3)), loss, flat, BOX, STEP_M, SIGMA_DB, MARGIN_DB, 400.0)
    walled = refine(relays, [0], hops, np.zeros((0, 3)), loss, ridge, BOX, STEP_M, SIGMA_DB, MARGIN_DB, 400.0)
    assert free[0, 0] > home_x + 40.0  # without the ridge it moves +x
    assert walled[0, 0] <= home_x + 20.0  # with it, never past the ridge
