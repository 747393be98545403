"""Path losses of one model on every core: a process pool the shells own for the roadmap's warm-up.

``LossPool(model).map(batches)`` evaluates ``model.loss_db(tx, rx)`` for each (tx, rx) batch of
(B, 3) ENU arrays in worker processes (one per core by default) and returns the losses in the
batches' order. Each batch is the same call as in-process, so the results are the same numbers.

The workers are forked (they start in milliseconds, the model already in their memory), at
``start()`` or at the first ``map`` that needs them. A process with threads of foreign libraries (a
Zenoh session) must not fork: it calls ``start()`` before it opens them and builds the pool with
``autostart=False``, so a pool it did not start runs every batch in-process. The workers ignore
SIGINT (the shell stops them with ``close``) and, on Linux, die with the shell whatever kills it. If
the pool breaks (a worker killed), the batches not done yet are computed in this process. The pure
core only sees ``map``.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
from collections.abc import Sequence
from concurrent.futures import CancelledError, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType

import numpy as np
from numpy.typing import NDArray

from splat.pathloss import PathLossModel

FloatArray = NDArray[np.float64]
Batch = tuple[FloatArray, FloatArray]
PR_SET_PDEATHSIG = 1  # prctl(2)
MIN_PARALLEL_LINKS = 60_000  # fewer links than this run in this process (the pool's overhead)

_MODEL: PathLossModel | None = None  # the worker's model, set by its initializer


class PoolClosedError(RuntimeError):
    """The pool was closed while a map was under way (a shell stopping): its batches were cancelled."""


def _init(model: PathLossModel, shell_pid: int | None = None) -> None:
    """Worker initializer: keep the model; die with the shell; its Ctrl-C is the shell's business.

    `shell_pid`: the process that forked the worker; a shell that died before the death signal was
    armed (killed while its workers start) has left the worker an orphan, which then exits at once.
    """
    global _MODEL
    _MODEL = model
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the shell's handler, inherited by the fork
    # Linux: SIGKILL when the shell dies, however it dies (else a worker waits on its queue for ever)
    with contextlib.suppress(OSError, AttributeError):  # not Linux: no prctl
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if shell_pid is not None and os.getppid() != shell_pid:
        os._exit(0)


def _losses(batch: Batch) -> FloatArray:
    """Worker task: the losses (B,) of one (tx, rx) batch."""
    assert _MODEL is not None, "loss pool worker without a model"
    return np.asarray(_MODEL.loss_db(batch[0], batch[1]), dtype=np.float64)


def _ready() -> bool:
    """Worker task: nothing (makes the pool fork its workers now)."""
    return True


def default_workers() -> int:
    """Worker processes: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


class LossPool:
    """Worker processes holding one path-loss model; ``map`` evaluates batches of links on them."""

    def __init__(
        self,
        model: PathLossModel,
        workers: int | None = None,
        autostart: bool = True,
        min_links: int = MIN_PARALLEL_LINKS,
    ) -> None:
        """`workers`: processes (default: the cores); `autostart`: fork them at the first map that needs
        them; `min_links`: a map of fewer links runs in this process."""
        self.model = model
        self.workers = default_workers() if workers is None else workers
        self.autostart = autostart
        self.min_links = min_links
        self._ex: ProcessPoolExecutor | None = None
        self.broken = False  # set when the pool broke and the work went on in this process

    @property
    def started(self) -> bool:
        """True while the workers run."""
        return self._ex is not None

    def start(self) -> None:
        """Fork the workers now (before the process starts threads of its own); no-op with one worker."""
        if self._ex is not None or self.workers <= 1:
            return
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        self._ex = ProcessPoolExecutor(
            self.workers,
            mp_context=multiprocessing.get_context(method),
            initializer=_init,
            initargs=(self.model, os.getpid()),
        )
        for fut in [self._ex.submit(_ready) for _ in range(self.workers)]:
            fut.result()

    def map(self, batches: Sequence[Batch]) -> list[FloatArray]:
        """The losses of each batch, in order (in this process with one worker, few links or no pool)."""
        links = sum(int(b[0].shape[0]) for b in batches)
        parallel = self.workers > 1 and len(batches) > 1 and links >= self.min_links
        if parallel and self._ex is None and self.autostart:
            self.start()
        ex = self._ex
        if not parallel or ex is None:
            return [np.asarray(self.model.loss_db(tx, rx), dtype=np.float64) for tx, rx in batches]
        futures = [ex.submit(_losses, b) for b in batches]
        out: list[FloatArray] = []
        for b, fut in zip(batches, futures, strict=True):
            try:
                out.append(fut.result())
            except CancelledError as exc:
                raise PoolClosedError("the loss pool was closed during a map") from exc
            except BrokenProcessPool:
                self.broken = True
                out.append(np.asarray(self.model.loss_db(b[0], b[1]), dtype=np.float64))
        return out

    def close(self) -> None:
        """End the workers: pending batches are cancelled (their map raises PoolClosedError)."""
        if self._ex is not None:
            self._ex.shutdown(wait=True, cancel_futures=True)
            self._ex = None

    def __enter__(self) -> LossPool:
        """The pool itself."""
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        """Close the pool."""
        self.close()
