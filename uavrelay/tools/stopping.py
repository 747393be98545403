"""SIGTERM, SIGINT and SIGHUP to a supervising process (the launcher): stop, at a safe point.

`SignalStop` turns the first of these signals into `Stopped`, raised in the main thread, except inside
`held()` (starting a child and noting its PID, drawing figures), where it waits for the end of the
stretch. After `disarm()` (the supervisor is stopping anyway) signals are only counted: a second one
asks to kill what is left at once.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType
from typing import Any

SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


class Stopped(BaseException):
    """A stop signal arrived (signum); a BaseException so that no `except Exception` swallows it."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class SignalStop:
    """The stop signals of one supervising run, installed by `install()` and put back by `restore()`."""

    def __init__(self) -> None:
        self.signum: int | None = None  # the first stop signal
        self.count = 0  # how many arrived
        self.hold = 0  # > 0 inside held()
        self.armed = True  # raise Stopped (once)
        self._old: dict[int, Any] = {}

    def install(self) -> bool:
        """Handle the signals (only possible in the main thread); True when installed."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for sig in SIGNALS:
            self._old[sig] = signal.signal(sig, self._handler)
        return True

    def restore(self) -> None:
        """Put the previous handlers back."""
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def disarm(self) -> None:
        """From now on only count signals."""
        self.armed = False

    def urgent(self) -> bool:
        """True once a second stop signal has arrived."""
        return self.count > 1

    def name(self) -> str:
        """Name of the first signal ('SIGTERM'), or '' if none came."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    def _raise_if_due(self) -> None:
        if self.armed and self.signum is not None and self.hold == 0:
            self.armed = False
            raise Stopped(self.signum)

    def _handler(self, signum: int, _frame: FrameType | None) -> None:
        self.count += 1
        if self.signum is None:
            self.signum = signum
        self._raise_if_due()

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """A stretch that a stop signal does not interrupt; Stopped comes at its end instead."""
        self.hold += 1
        try:
            yield
        finally:
            self.hold -= 1
        self._raise_if_due()


def how(code: int) -> str:
    """An exit status in words: 'SIGKILL' for -9, 'exit 1' for 1."""
    if code < 0:
        try:
            return signal.Signals(-code).name
        except ValueError:
            return f"signal {-code}"
    return f"exit {code}"
