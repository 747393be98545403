"""`python -m uavrelay.tools.router --listen tcp/127.0.0.1:7447`: the Zenoh router, opened by our own code.

With ``--run RUN`` it also ends by itself once that run is over: after the world's final tick, as soon
as every liveliness token of the run (agents, ground station, recorder, world) is gone, or at the
latest ``--linger-s`` after the final tick. That is how a compose deployment ends when the run does.

With ``--auth DIR`` (``uavrelay creds``' ``router/`` folder) it admits only the users of DIR/users.txt
and enforces DIR/acl.json (docs/security.md).

With ``--connect tcp/HOST:PORT`` (repeatable) it also links to other routers, router to router: a mesh
of hosts, each with its own router and its processes as clients of it (``uavrelay compose --hosts 2``,
docs/mesh.md). The link is retried until it holds and again whenever it drops, so either router may
start, die or restart first; data, queries and liveliness tokens cross it both ways. Under access
control the connecting router logs in with ``--creds FILE`` (a login.json) and the other is known by
its fixed Zenoh id (``--zid``), as `uavrelay.acl.mesh_acls` expects.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path

import zenoh

from uavrelay import keys
from uavrelay.bus import DEFAULT_ENDPOINT, BusError, open_router, read_login
from uavrelay.messages import MessageError, Tick, decode
from uavrelay.runtime import setup_logging
from uavrelay.tools.bus_count import ENV, counter_for


class RunWatch:
    """The final tick of one run and the liveliness tokens still held in it, seen from the router."""

    def __init__(self, session: zenoh.Session, run: str, stop: threading.Event) -> None:
        self.tokens: set[str] = set()
        self.final_at: float | None = None  # monotonic time the final tick was seen
        self.lock = threading.Lock()
        self.stop = stop
        self._keep = [
            session.declare_subscriber(keys.tick(run), self._on_tick),
            session.liveliness().declare_subscriber(keys.alive_any(run), self._on_alive, history=True),
        ]

    def _on_tick(self, sample: zenoh.Sample) -> None:
        try:
            tick = decode(sample.payload.to_bytes(), Tick)
        except MessageError:
            return
        if isinstance(tick, Tick) and tick.final:
            with self.lock:
                self.final_at = self.final_at or time.monotonic()
            self._check()

    def _on_alive(self, sample: zenoh.Sample) -> None:
        with self.lock:
            key = str(sample.key_expr)
            (self.tokens.add if sample.kind == zenoh.SampleKind.PUT else self.tokens.discard)(key)
        self._check()

    def _check(self) -> None:
        with self.lock:
            if self.final_at is not None and not self.tokens:
                self.stop.set()

    def overdue(self, linger_s: float) -> bool:
        """True when the final tick is older than linger_s."""
        with self.lock:
            return self.final_at is not None and time.monotonic() - self.final_at > linger_s


def main(argv: list[str] | None = None) -> int:
    """Open a router and keep it until SIGTERM or SIGINT (or, with --run, the end of that run)."""
    p = argparse.ArgumentParser(prog="python -m uavrelay.tools.router", description=__doc__)
    p.add_argument("--listen", default=DEFAULT_ENDPOINT, help="endpoint to listen on")
    p.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another router to link to (repeatable): a mesh of routers",
    )
    p.add_argument("--lease-ms", type=int, default=1000)
    p.add_argument("--run", default=None, help="end when this run is over (compose)")
    p.add_argument("--auth", type=Path, default=None, help="users.txt + acl.json folder: access control on")
    p.add_argument("--creds", default=None, help="login.json this router gives the routers it connects to")
    p.add_argument("--zid", default=None, help="this router's Zenoh id (hex): another router's ACL names it")
    p.add_argument(
        "--linger-s", type=float, default=30.0, help="with --run: wall seconds after the final tick"
    )
    p.add_argument("--count-out", default=None, help=f"count messages and bytes into this JSON (or ${ENV})")
    args = p.parse_args(argv)
    log = setup_logging("router")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    try:
        login = read_login(args.creds) if args.creds else None
        session = open_router(args.listen, args.lease_ms, args.auth, args.connect or None, login, args.zid)
    except (BusError, zenoh.ZError) as exc:
        print(f"router: error: {str(exc).split(' at /')[0]}", file=sys.stderr)
        return 2
    watch = RunWatch(session, args.run, stop) if args.run else None
    counter = counter_for(session, args.count_out)  # uavrelay.tools.bus_count
    links = "".join(f", linked to {e}" for e in args.connect)
    log.info("listening on %s%s, access control %s", args.listen, links, "on" if args.auth else "off")
    print("ready", flush=True)
    while not stop.wait(0.5):
        if watch is not None and watch.overdue(args.linger_s):
            log.warning(
                "tokens still held %.0f s after the final tick: %s", args.linger_s, sorted(watch.tokens)
            )
            break
    if watch is not None and watch.final_at is not None:
        log.info("run %s is over: closing", args.run)
    if counter is not None:
        counter.close()
    session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
