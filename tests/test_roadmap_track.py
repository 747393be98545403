"""A moving target's hop set along its track (ground_station.roadmap_track), on synthetic losses."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_station.roadmap_track import MAX_TRACK_POINTS, TargetColumns, track_points

LIMIT_DB, MARGIN_DB = 110.0, 3.0


def _shadowed(calls: list[int]):  # type: ignore[no-untyped-def]
    """Loss (dB) 100 + d/1 km, and 130 from candidate 0 to a target with 390 < x < 450 m (a shadow)."""

    def loss_db(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        calls.append(len(tx))
        tx, rx = np.asarray(tx), np.asarray(rx)
        out = 100.0 + np.linalg.norm(tx - rx, axis=1) / 1000.0
        for k in range(len(tx)):
            for cand, tgt in ((tx[k], rx[k]), (rx[k], tx[k])):
                if np.allclose(cand, POINTS[0]) and 390.0 < tgt[0] < 450.0:
                    out[k] = 130.0
        return out

    return loss_db


POINTS = np.array([[0.0, 1000.0, 500.0], [300.0, 1000.0, 500.0], [600.0, 1000.0, 500.0], [50e3, 0.0, 500.0]])


def _columns(step_m: float, calls: list[int]) -> TargetColumns:
    return TargetColumns(POINTS, _shadowed(calls), [LIMIT_DB], [20e3], MARGIN_DB, step_m)


def test_track_points_keep_both_ends_and_their_step() -> None:
    a, b = np.array([0.0, 0.0, 10.0]), np.array([300.0, 400.0, 10.0])
    pts = track_points(a, b, 40.0)
    assert np.allclose(pts[0], a) and np.allclose(pts[-1], b)
    assert np.linalg.norm(np.diff(pts, axis=0), axis=1).max() <= 40.0 + 1e-9
    assert len(track_points(a, b, 0.0)) == 2  # off: the two ends, as before
    assert len(track_points(a, a + 0.5, 40.0)) == 1  # standing still: one point
    assert len(track_points(a, b + 1e6, 40.0)) == MAX_TRACK_POINTS  # a long track: the step widens


def test_a_relay_whose_hop_breaks_midway_is_not_in_the_hop_set() -> None:
    now, ahead = np.array([200.0, 0.0, 2.0]), np.array([600.0, 0.0, 2.0])
    ends = _columns(0.0, [])
    assert 0 in ends.hop_set(0, now, ahead).idx.tolist()  # at both ends its hop holds
    track = _columns(40.0, [])
    got = track.hop_set(0, now, ahead)
    assert got.idx.tolist() == [1, 2]  # candidate 0 breaks at x = 400 and 440 m; 3 is out of range
    assert np.all(got.margin_db > 0.0)


def test_a_standing_target_costs_one_column_and_is_cached() -> None:
    calls: list[int] = []
    cols = _columns(40.0, calls)
    p = np.array([420.0, 0.0, 2.0])
    first = cols.hop_set(0, p, p)
    n = len(calls)
    assert n == 2  # one batched call for the candidates in range, one the other way for those that hold
    again = cols.hop_set(0, p, p)
    assert len(calls) == n and again.idx.tolist() == first.idx.tolist()
    assert 0 not in first.idx.tolist()


def test_one_way_a_hop_is_taken_in_the_world_s_direction_only() -> None:
    """Loss 130 dB from the target at x = 420 m to candidate 1 only (the other way 100.4): one way
    candidate 1 holds, on one batched call; both ways (the default) it does not."""

    def loss_db(tx: np.ndarray, rx: np.ndarray) -> np.ndarray:
        calls.append(len(tx))
        out = 100.0 + np.linalg.norm(np.asarray(tx) - np.asarray(rx), axis=1) / 1000.0
        back = np.all(np.isclose(np.asarray(rx), POINTS[1]), axis=1)  # target → candidate 1
        out[back] = 130.0
        return out

    p = np.array([420.0, 0.0, 2.0])
    calls: list[int] = []
    one = TargetColumns(POINTS, loss_db, [LIMIT_DB], [20e3], MARGIN_DB, 40.0, two_way=False)
    assert one.hop_set(0, p, p).idx.tolist() == [0, 1, 2] and calls == [3]  # 3 is out of range
    both = TargetColumns(POINTS, loss_db, [LIMIT_DB], [20e3], MARGIN_DB, 40.0)
    got = both.hop_set(0, p, p)
    assert got.idx.tolist() == [0, 2]
    # the world's direction alone (what the bound counts) is carried beside it
    assert got.one_way is not None and got.one_way.tolist() == [0, 1, 2]


@settings(max_examples=40, deadline=None)
@given(
    x0=st.floats(-500.0, 1500.0),
    x1=st.floats(-500.0, 1500.0),
    step=st.floats(5.0, 200.0),
)
def test_the_track_set_is_within_the_ends_set_with_margins_no_wider(
    x0: float, x1: float, step: float
) -> None:
    now, ahead = np.array([x0, 0.0, 2.0]), np.array([x1, 0.0, 2.0])
    ends = _columns(0.0, []).hop_set(0, now, ahead)
    track = _columns(step, []).hop_set(0, now, ahead)
    sub = np.isin(track.idx, ends.idx)
    # the world's-direction set holds all along too, and holds the both-ways set
    assert track.one_way is not None and np.isin(track.idx, track.one_way).all()
    at_now = _columns(0.0, []).hops(0, now)[0]
    # within the ends' set, or (no candidate holds all along) the set where the target is now
    assert sub.all() or track.idx.tolist() == at_now.tolist()
    if sub.all():
        m_ends = dict(zip(ends.idx.tolist(), ends.margin_db.tolist(), strict=True))
        assert all(
            m <= m_ends[i] + 1e-9 for i, m in zip(track.idx.tolist(), track.margin_db.tolist(), strict=True)
        )
