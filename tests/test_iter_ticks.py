"""A process that fell behind goes on from the newest tick (uavrelay.runtime.iter_ticks), never a backlog."""

from __future__ import annotations

import queue
import threading

from uavrelay.messages import Tick
from uavrelay.runtime import iter_ticks


def _tick(k: int, final: bool = False) -> Tick:
    return Tick(k=k, t_s=float(k), live=[1], states={}, targets_enu_m=[], final=final)


def test_queued_ticks_are_skipped_to_the_newest_and_counted() -> None:
    q: queue.Queue[Tick] = queue.Queue()
    skipped: list[int] = []
    it = iter_ticks(q, 5.0, threading.Event(), skipped.append)
    q.put(_tick(0))
    assert next(it).k == 0 and skipped == []
    for k in (1, 2, 3):
        q.put(_tick(k))
    assert next(it).k == 3 and skipped == [2]
    q.put(_tick(2))  # an older one arriving late is dropped, not yielded
    q.put(_tick(4))
    assert next(it).k == 4 and skipped == [2]
    q.put(_tick(5))
    q.put(_tick(6, final=True))
    assert list(it) == []  # the final tick among the queued ones ends the loop


def test_one_tick_at_a_time_is_never_skipped() -> None:
    q: queue.Queue[Tick] = queue.Queue()
    skipped: list[int] = []
    stop = threading.Event()
    it = iter_ticks(q, 5.0, stop, skipped.append)
    seen = []
    for k in range(5):
        q.put(_tick(k))
        seen.append(next(it).k)
    assert seen == [0, 1, 2, 3, 4] and skipped == []
