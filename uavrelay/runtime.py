"""What every process builds from a scenario: the terrain, the ENU frame and the propagation model."""

from __future__ import annotations

import argparse
import atexit
import contextlib
import logging
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from splat.dem_io import load_terrain
from splat.families import is_family_spec, terrain_from_family_spec
from splat.geo import EnuFrame
from splat.pathloss import ItmModel
from splat.synthetic import synthetic_terrain
from splat.terrain import SiteTerrain
from uavrelay.bus import Bus, BusConfig, BusError
from uavrelay.messages import Tick
from uavrelay.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class World:
    """Terrain seen through the scenario's frame, and the in-process Longley-Rice model over it."""

    site: SiteTerrain
    model: ItmModel


def build_world(scn: Scenario) -> World:
    """Terrain, frame and itm model of a scenario."""
    frame = EnuFrame(scn.origin.lat_deg, scn.origin.lon_deg)
    spec = scn.terrain.spec
    if spec == "synthetic" or spec.startswith("synthetic:"):
        terrain = synthetic_terrain(frame, int(spec.partition(":")[2] or 1), ppd=scn.terrain.ppd)
    elif is_family_spec(spec):
        terrain = terrain_from_family_spec(spec, frame, scn.terrain.ppd)
    else:
        terrain = load_terrain(spec, frame)
    model = ItmModel(terrain, frame, scn.radio_params(), profile=scn.propagation.profile)
    return World(site=SiteTerrain(terrain, frame), model=model)


def add_scenario_flag(p: argparse.ArgumentParser) -> None:
    """--scenario FILE (required)."""
    p.add_argument("--scenario", required=True, type=Path, help="scenario TOML file")


def load_or_exit(path: Path, prog: str) -> Scenario:
    """Load a scenario; a bad one prints its one-line error and exits 2."""
    try:
        return load_scenario(path)
    except ValueError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def open_bus(cfg: BusConfig, prog: str) -> Bus:
    """The process's bus; on a router it cannot reach, one line on stderr and exit status 2."""
    try:
        return Bus(cfg)
    except BusError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def setup_logging(name: str, verbose: bool = False) -> logging.Logger:
    """Process logging to stderr, one line per record."""
    logging.basicConfig(
        level=logging.DEBUG if verbose else logging.INFO,
        format=f"%(asctime)s {name} %(levelname)s %(message)s",
    )
    return logging.getLogger(name)


class StopFlag(threading.Event):
    """Set by SIGTERM or SIGINT. Within `at_once()` the signal also ends the process there (exit 0)."""

    def __init__(self) -> None:
        super().__init__()
        self.urgent = 0  # > 0 inside at_once(): the handler raises instead of only setting the flag

    @contextlib.contextmanager
    def at_once(self, log: logging.Logger | None = None) -> Iterator[None]:
        """A stretch (a long warm-up, say) that a stop request ends at once with exit 0, not after it."""
        if self.is_set():
            raise SystemExit(0)
        self.urgent += 1
        try:
            yield
        except _StopNow:
            if log is not None:
                log.info("stopped by a signal while warming up: bye")
            raise SystemExit(0) from None
        finally:
            self.urgent -= 1


class _StopNow(BaseException):
    """Raised by the signal handler inside StopFlag.at_once()."""


def stop_on_signals(on_stop: Callable[[], None] | None = None) -> StopFlag:
    """A flag that SIGTERM or SIGINT sets (then calls on_stop), so a shell ends its loop and exits 0."""
    stop = StopFlag()

    def handler(_sig: int, _frame: object) -> None:
        stop.set()
        if on_stop is not None:
            on_stop()
        if stop.urgent:
            raise _StopNow

    sigs = (signal.SIGTERM, signal.SIGINT)
    for sig in sigs:
        signal.signal(sig, handler)
    # once the shell is exiting anyway, ignore them: Python restores the default action while it shuts
    # down, so a SIGTERM arriving after a clean end (say, just after the final tick) would kill it (-15)
    atexit.register(lambda: [signal.signal(sig, signal.SIG_IGN) for sig in sigs])
    return stop


def iter_ticks(
    ticks: queue.Queue[Tick],
    timeout_s: float,
    stop: threading.Event | None = None,
    on_skip: Callable[[int], None] | None = None,
) -> Iterator[Tick]:
    """The world's ticks from a queue until the final one or `stop`; TimeoutError after timeout_s idle.

    A process that fell behind (ticks queued while it worked) goes on from the newest tick: the
    older ones are dropped and counted through on_skip(n), so it never works through a backlog of
    stale ticks (realtime under load). In lockstep the world sends a tick only once every process
    answered the last, so nothing is ever skipped there.
    """
    last = time.monotonic()
    last_k = -1
    while stop is None or not stop.is_set():
        try:
            tick = ticks.get(timeout=timeout_s if stop is None else 0.1)
        except queue.Empty:
            if time.monotonic() - last >= timeout_s:
                raise TimeoutError(f"no tick for {timeout_s:.0f} s") from None
            continue
        if tick.k <= last_k and not tick.final:  # older than one already handled: late, dropped
            continue
        skipped = 0
        while not tick.final:
            try:
                newer = ticks.get_nowait()
            except queue.Empty:
                break
            if newer.k > tick.k or newer.final:
                skipped += 1
                tick = newer
        if skipped and on_skip is not None:
            on_skip(skipped)
        last, last_k = time.monotonic(), tick.k
        if tick.final:
            return
        yield tick
