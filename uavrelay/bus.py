"""Zenoh plumbing shared by every process: transport flags, sessions, the router, typed pub/sub, liveliness.

Every process is a client of one router by default (multicast scouting off). With access control on
(the default of `uavrelay run` and compose) the router holds a user/password dictionary and the ACL of
`uavrelay.acl`, and each process logs in with its role's credential file (``--creds``, a JSON
``{"user": ..., "password": ...}`` made by `uavrelay creds`). The transport lease
is short (1 s by default) so that a frozen or cut-off process is declared gone within 2 s; a killed
one is seen at once when its connection closes. Subscriptions decode with the message schema and
drop, and count, anything malformed: a callback never raises into Zenoh.
"""

from __future__ import annotations

import argparse
import json
import logging
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import zenoh

from uavrelay.messages import DropCounter, Message, MessageError, decode

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
RETRY_MS = 500  # the longest wait between two attempts to reach the router again
RETRY = {"period_init_ms": 100, "period_max_ms": RETRY_MS, "period_increase_factor": 2.0}
log = logging.getLogger("uavrelay.bus")
M = TypeVar("M", bound=Message)


@dataclass(frozen=True)
class BusConfig:
    """How a process reaches the bus: router endpoint, Zenoh mode, lease (ms), run id, credential file."""

    endpoint: str = DEFAULT_ENDPOINT
    mode: str = "client"
    lease_ms: int = 1000
    run: str = "default"
    creds: str | None = None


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
    p.add_argument("--creds", default=None, help="this role's credential file (login.json of uavrelay creds)")


def bus_config(args: argparse.Namespace) -> BusConfig:
    """BusConfig from parsed flags."""
    return BusConfig(
        endpoint=args.connect, mode=args.zenoh_mode, lease_ms=args.lease_ms, run=args.run, creds=args.creds
    )


def _config(
    mode: str,
    lease_ms: int,
    *,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    login: tuple[str, str] | None = None,
) -> zenoh.Config:
    """A Zenoh config: mode, endpoints, lease, no multicast scouting, user/password if given."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(mode))
    if listen:
        c.insert_json5("listen/endpoints", json.dumps(listen))
    if connect:
        c.insert_json5("connect/endpoints", json.dumps(connect))
        # a client whose router went (restarted, or this host cut off) retries every RETRY_MS at most:
        # Zenoh's default backs off to 4 s, longer than the outages the system must ride out
        c.insert_json5("connect/retry", json.dumps(RETRY))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    c.insert_json5("transport/link/tx/keep_alive", "4")
    if login is not None:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(login[0]))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(login[1]))
    return c


USERS_FILE = "users.txt"  # the router's user:password dictionary, in its auth folder
ACL_FILE = "acl.json"  # the router's access_control section, in its auth folder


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


def open_router(
    endpoint: str,
    lease_ms: int = 1000,
    auth: Path | None = None,
    connect: list[str] | None = None,
    login: tuple[str, str] | None = None,
    zid: str | None = None,
) -> zenoh.Session:
    """A Zenoh router listening on endpoint (and linked to the routers in connect), opened by our own
    code (no external binary).

    With an auth folder (`uavrelay creds`' ``router/``) it admits only the users of its dictionary and
    enforces its ACL (``transport/auth/usrpwd/dictionary_file``, ``access_control``). With a login it
    gives that user and password to the routers it connects to; zid fixes its Zenoh id (hex).
    """
    c = router_config(endpoint, lease_ms, connect)
    if zid is not None:
        c.insert_json5("id", json.dumps(zid))
    if login is not None:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(login[0]))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(login[1]))
    if auth is not None:
        try:
            acl = json.loads((auth / ACL_FILE).read_text())
            users = auth / USERS_FILE
            users.read_bytes()
        except (OSError, ValueError) as exc:
            raise BusError(f"router auth folder {auth}: {exc}") from None
        c.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(users.resolve())))
        c.insert_json5("access_control", json.dumps(acl))
    return zenoh.open(c)


class BusError(RuntimeError):
    """The bus could not be opened: the router is unreachable, or it refused this client's credentials."""


def read_login(path: str) -> tuple[str, str]:
    """(user, password) of a credential file; BusError if it cannot be read or is malformed."""
    try:
        data = json.loads(Path(path).read_text())
        user, password = data["user"], data["password"]
        if not (isinstance(user, str) and isinstance(password, str) and user and password):
            raise ValueError("user and password must be non-empty strings")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BusError(f"credential file {path}: cannot use it ({exc})") from None
    return user, password


def _tcp_answers(endpoint: str) -> bool | None:
    """Whether something accepts a TCP connection at a tcp/HOST:PORT endpoint (None: not TCP)."""
    proto, _, addr = endpoint.partition("/")
    host, _, port = addr.rpartition(":")
    if proto != "tcp" or not port.isdigit():
        return None
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=1.0):
            return True
    except OSError:
        return False


def _open_error(cfg: BusConfig, user: str | None) -> BusError:
    """The one error of a client the router did not admit: both causes, the likelier one named."""
    who = f"user {user!r} ({cfg.creds})" if user else "no credentials (no --creds)"
    answers = _tcp_answers(cfg.endpoint)
    likely = {
        True: "; it accepts TCP connections, so most likely the credentials",
        False: "; nothing accepts TCP connections there, so most likely unreachable",
        None: "",
    }[answers]
    return BusError(
        f"cannot open the bus at {cfg.endpoint} with {who}: either the Zenoh router there is unreachable "
        f"(not started, wrong address or port) or it refused this client's credentials (missing, wrong, "
        f"or of another run){likely}"
    )


class Bus:
    """A process's Zenoh session with typed publish/subscribe and liveliness helpers."""

    def __init__(self, cfg: BusConfig) -> None:
        self.cfg = cfg
        login = read_login(cfg.creds) if cfg.creds else None
        try:
            self.session = zenoh.open(_config(cfg.mode, cfg.lease_ms, connect=[cfg.endpoint], login=login))
        except zenoh.ZError:
            raise _open_error(cfg, login[0] if login else None) from None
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

    def connected(self) -> bool:
        """True while this session has a link to a router or a peer (False while the router is gone)."""
        info = self.session.info
        return bool(info.routers_zid()) or bool(info.peers_zid())

    def close(self) -> None:
        """Undeclare everything and close the session."""
        self._keep.clear()
        try:
            self.session.close()
        except zenoh.ZError as exc:  # a router gone or a starved host: the process still ends cleanly
            log.warning("closing the Zenoh session failed: %s", str(exc).split(" at ")[0])
