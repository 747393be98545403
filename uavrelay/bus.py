"""Zenoh plumbing shared by every process: transport flags, sessions, the router, typed pub/sub, liveliness.

Every process is a client of one router by default (multicast scouting off). The transport lease
is short (1 s by default) so that a frozen or cut-off process is declared gone within 2 s; a killed
one is seen at once when its connection closes. Subscriptions decode with the message schema and
drop, and count, anything malformed: a callback never raises into Zenoh.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import zenoh

from uavrelay.messages import DropCounter, Message, MessageError, decode

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
log = logging.getLogger("uavrelay.bus")
M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class BusConfig:
    """How a process reaches the bus: router endpoint, Zenoh mode, lease (ms), run id."""

    endpoint: str = DEFAULT_ENDPOINT
    mode: str = "client"
    lease_ms: int = 1000
    run: str = "default"


def add_bus_flags(p: argparse.ArgumentParser) -> None:
    """The transport flags every process takes (the same for all)."""
    p.add_argument("--connect", default=DEFAULT_ENDPOINT, help="router endpoint (tcp/HOST:PORT)")
    p.add_argument(
        "--zenoh-mode", choices=("client", "peer"), default="client", help="this process's Zenoh mode"
    )
    p.add_argument(
        "--lease-ms", type=int, default=1000, help="transport lease: a silent peer is gone after it"
    )
    p.add_argument("--run", default="default", help="run id (the key-expression namespace)")


def bus_config(args: argparse.Namespace) -> BusConfig:
    """BusConfig from parsed flags."""
    return BusConfig(endpoint=args.connect, mode=args.zenoh_mode, lease_ms=args.lease_ms, run=args.run)


def _config(
    mode: str, lease_ms: int, *, listen: list[str] | None = None, connect: list[str] | None = None
) -> zenoh.Config:
    """A Zenoh config: mode, endpoints, lease, no multicast scouting."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(connect))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    c.insert_json5("transport/link/tx/keep_alive", "4")
    return c


def router_config(endpoint: str, lease_ms: int = 1000, connect: list[str] | None = None) -> zenoh.Config:
    """A router's config: listening on endpoint, its admin space readable (``@/<zid>/router/**``), and
    linked to the routers in connect (a mesh): it retries them for ever (every 0.25 s, backing off to
    1 s), so either side may start or restart first. Routers route among themselves by link state."""
    c = _config("router", lease_ms, listen=[endpoint], connect=connect)
    c.insert_json5("adminspace/enabled", "true")
    c.insert_json5("adminspace/permissions", json.dumps({"read": True, "write": False}))
    if connect:
        c.insert_json5("connect/timeout_ms", "-1")
        c.insert_json5("connect/exit_on_failure", "false")
        c.insert_json5(
            "connect/retry",
            json.dumps({"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}),
        )
    return c


def open_router(endpoint: str, lease_ms: int = 1000, connect: list[str] | None = None) -> zenoh.Session:
    """A Zenoh router listening on endpoint (and linked to the routers in connect), opened by our own
    code (no external binary)."""
    return zenoh.open(router_config(endpoint, lease_ms, connect))


class BusError(RuntimeError):
    """The bus could not be opened: the router is unreachable, or it refused this client."""


class Bus:
    """A process's session with typed publish/subscribe and liveliness helpers."""

    def __init__(self, cfg: BusConfig) -> None:
        self.cfg = cfg
        try:
            self.session = zenoh.open(_config(cfg.mode, cfg.lease_ms, connect=[cfg.endpoint]))
        except zenoh.ZError as exc:
            raise BusError(
                f"cannot open the bus at {cfg.endpoint}: the Zenoh router there is unreachable (not "
                f"started, wrong address or port) or it refused this client ({str(exc).split(' at ')[0]})"
            ) from None
        self.drops = DropCounter()
        self._keep: list[Any] = []
        self._lock = threading.Lock()

    def publish(self, key: str, msg: Message) -> None:
        """Put one message on key."""
        self.session.put(key, msg.encode())

    def subscribe(self, key: str, cls: type[M], callback: Callable[[M, str], None]) -> None:
        """Deliver every valid `cls` message on key to callback(msg, key); drop and count the rest."""

        def on_sample(sample: zenoh.Sample) -> None:
            k = str(sample.key_expr)
            try:
                msg = decode(sample.payload.to_bytes(), cls)
            except MessageError as exc:
                with self._lock:
                    self.drops.drop(k, str(exc))
                return
            try:
                callback(msg, k)  # type: ignore[arg-type]
            except Exception:  # a bug in a handler must not kill the Zenoh thread: log and count
                log.exception("handler for %s failed", k)
                with self._lock:
                    self.drops.drop(k, "handler error")

        self._keep.append(self.session.declare_subscriber(key, on_sample))

    def token(self, key: str) -> Any:
        """Declare a liveliness token (alive until undeclared or the session ends)."""
        tok = self.session.liveliness().declare_token(key)
        self._keep.append(tok)
        return tok

    def watch_alive(self, key: str, callback: Callable[[str, bool], None]) -> None:
        """callback(key, alive) for every liveliness token appearing or disappearing on key (with history)."""

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                callback(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)
            except Exception:
                log.exception("liveliness handler failed")

        self._keep.append(self.session.liveliness().declare_subscriber(key, on_sample, history=True))

    def serve(self, key: str, answer: Callable[[], bytes | None]) -> None:
        """Answer queries on key with answer() (no reply when it gives None)."""

        def on_query(query: zenoh.Query) -> None:
            try:
                data = answer()
                if data is not None:
                    query.reply(key, data)
            except Exception:
                log.exception("queryable %s failed", key)

        self._keep.append(self.session.declare_queryable(key, on_query))

    def close(self) -> None:
        """Undeclare everything and close the session."""
        self._keep.clear()
        try:
            self.session.close()
        except zenoh.ZError as exc:  # a router gone or a starved host: the process still ends cleanly
            log.warning("closing the Zenoh session failed: %s", str(exc).split(" at ")[0])
