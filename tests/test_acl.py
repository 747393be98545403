"""Access control at the router, seen through RAW Zenoh sessions (not our Bus): identities and the ACL.

The router is the real one (``python -m uavrelay.tools.router --auth``) with credentials made by the
CLI (``uavrelay creds``), as a user starts them. Each refusal has its positive control: the right
identity on the same key gets through. A refusal is observed without a fixed sleep: the rogue message
goes first and an allowed one after it on the same session, so once the allowed one has arrived the
rogue one would have arrived before it (one transport, in order).
"""

from __future__ import annotations

import json
import queue
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import zenoh

from uavrelay import acl, keys
from uavrelay.tools.launcher import free_port

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "paper_scenario1.toml"  # UAVs 1 to 4
RUN = "acl"
WAIT_S = 10.0
RESEND_S = 0.5  # sent_until sends again after this long without the payload


def raw_config(endpoint: str, login: tuple[str, str] | None) -> zenoh.Config:
    """A client config of our own (not uavrelay.bus): the endpoint, user/password if given."""
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    if login is not None:
        c.insert_json5("transport/auth/usrpwd/user", json.dumps(login[0]))
        c.insert_json5("transport/auth/usrpwd/password", json.dumps(login[1]))
    return c


class Router:
    """The real router with the credentials of `uavrelay creds`; raw sessions with any identity."""

    def __init__(self, creds: Path, endpoint: str) -> None:
        self.creds, self.endpoint = creds, endpoint
        self.sessions: list[zenoh.Session] = []
        self.keep: list[Any] = []

    def login(self, role: str) -> tuple[str, str]:
        data = json.loads((self.creds / role / "login.json").read_text())
        return data["user"], data["password"]

    def session(self, role: str) -> zenoh.Session:
        s = zenoh.open(raw_config(self.endpoint, self.login(role)))
        self.sessions.append(s)
        return s

    def inbox(self, role: str, key: str) -> queue.Queue[tuple[str, bytes]]:
        """A raw subscriber of a role on key: (key, payload) of every sample."""
        q: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.keep.append(
            self.session(role).declare_subscriber(
                key, lambda s: q.put((str(s.key_expr), s.payload.to_bytes()))
            )
        )
        return q


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Router]:
    creds = tmp_path_factory.mktemp("acl") / "creds"
    cli = [sys.executable, "-m", "uavrelay.tools.cli", "creds", str(SCENARIO), "--out", str(creds)]
    made = subprocess.run([*cli, "--run", RUN], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert made.returncode == 0, made.stderr
    assert oct((creds / "uav3" / "login.json").stat().st_mode & 0o777) == "0o600"
    assert oct((creds / "router").stat().st_mode & 0o777) == "0o700"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cmd = [sys.executable, "-m", "uavrelay.tools.router", "--listen", endpoint]
    p = subprocess.Popen([*cmd, "--auth", str(creds / "router")], stdout=subprocess.PIPE, cwd=ROOT)
    try:
        assert p.stdout is not None and p.stdout.readline().strip() == b"ready"
        r = Router(creds, endpoint)
        yield r
        r.keep.clear()
        for s in r.sessions:
            s.close()
    finally:
        p.terminate()
        p.wait(timeout=30)


def until(q: queue.Queue[tuple[str, bytes]], payload: bytes) -> list[tuple[str, bytes]]:
    """Everything q received up to and including payload (fails after WAIT_S without it)."""
    seen = []
    while True:
        try:
            item = q.get(timeout=WAIT_S)
        except queue.Empty:
            raise AssertionError(f"{payload!r} did not arrive within {WAIT_S} s; saw {seen}") from None
        seen.append(item)
        if item[1] == payload:
            return seen


def sent_until(q: queue.Queue[tuple[str, bytes]], payload: bytes, send: Any) -> list[tuple[str, bytes]]:
    """Everything q received until payload arrived, `send()` repeated until then (fails after WAIT_S).

    A subscription declared in one session reaches the router asynchronously, so a sample sent from
    another session right after it can be routed before the router knows of it; sending again
    until it arrives waits for that event, not for a fixed time.
    """
    seen: list[tuple[str, bytes]] = []
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        send()
        try:
            while True:
                item = q.get(timeout=RESEND_S)
                seen.append(item)
                if item[1] == payload:
                    return seen
        except queue.Empty:
            continue
    raise AssertionError(f"{payload!r} did not arrive within {WAIT_S} s; saw {seen}")


READY = b"ready"  # a warm-up payload, sent on an allowed key until its subscriber has it


def subscribed(q: queue.Queue[tuple[str, bytes]], put: Any) -> None:
    """Return once q's subscription is in place at the router: `put(READY)` again until q has it."""
    sent_until(q, READY, lambda: put(READY))


def fresh(seen: list[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    """seen without the warm-up copies (a resent READY may arrive after subscribed returned)."""
    return [item for item in seen if item[1] != READY]


def test_a_client_without_or_with_wrong_credentials_is_refused(router: Router) -> None:
    with pytest.raises(zenoh.ZError):
        zenoh.open(raw_config(router.endpoint, None))
    user, password = router.login("uav3")
    with pytest.raises(zenoh.ZError):
        zenoh.open(raw_config(router.endpoint, (user, password + "x")))
    with pytest.raises(zenoh.ZError):
        zenoh.open(raw_config(router.endpoint, ("uav2", password)))  # another role's user
    zenoh.open(raw_config(router.endpoint, (user, password))).close()  # the control: it opens


def test_uav3_cannot_publish_uav2s_state_nor_a_topology(router: Router) -> None:
    states = router.inbox("recorder", keys.states(RUN))
    topologies = router.inbox("recorder", keys.topology(RUN))
    rogue = router.session("uav3")
    gs = router.session("ground_station")
    subscribed(states, lambda b: rogue.put(keys.state(RUN, 3), b))  # both subscriptions are in place
    subscribed(topologies, lambda b: gs.put(keys.topology(RUN), b))
    rogue.put(keys.state(RUN, 2), b"rogue state")
    rogue.put(keys.topology(RUN), b"rogue topology")
    rogue.put(keys.state(RUN, 3), b"own state")  # allowed, after the rogue ones on one transport
    assert fresh(until(states, b"own state")) == [(keys.state(RUN, 3), b"own state")]
    router.session("uav2").put(keys.state(RUN, 2), b"uav2 state")  # controls: the right identities
    gs.put(keys.topology(RUN), b"gs topology")
    assert fresh(until(states, b"uav2 state")) == [(keys.state(RUN, 2), b"uav2 state")]
    assert fresh(until(topologies, b"gs topology")) == [(keys.topology(RUN), b"gs topology")]


def test_only_the_world_publishes_ticks(router: Router) -> None:
    ticks = router.inbox("uav1", keys.tick(RUN))
    world = router.session("world")
    subscribed(ticks, lambda b: world.put(keys.tick(RUN), b))  # uav1 hears ticks from here on
    controls = {  # a key each rogue may put on, which the world reads
        "ground_station": keys.gs_ack(RUN),
        "uav2": keys.state(RUN, 2),
        "launcher": keys.launcher_event(RUN),
    }
    for role, key in controls.items():
        seen_by_world = router.inbox("world", key)
        rogue = router.session(role)

        def rogue_then_control(rogue: zenoh.Session = rogue, role: str = role, key: str = key) -> None:
            rogue.put(keys.tick(RUN), f"{role} tick".encode())
            rogue.put(key, f"{role} control".encode())  # once it is through, the rogue tick was routed

        sent_until(seen_by_world, f"{role} control".encode(), rogue_then_control)
    world.put(keys.tick(RUN), b"world tick")  # the control: after them to uav1
    assert fresh(until(ticks, b"world tick")) == [(keys.tick(RUN), b"world tick")]


def test_each_process_publishes_events_only_under_its_own_key(router: Router) -> None:
    events = router.inbox("recorder", keys.events_any(RUN))
    world = router.session("world")
    subscribed(events, lambda b: world.put(keys.event(RUN), b))
    for role, own in (("ground_station", keys.gs_event(RUN)), ("launcher", keys.launcher_event(RUN))):
        rogue = router.session(role)
        rogue.put(keys.event(RUN), f"{role} world event".encode())  # the world's key: refused
        rogue.put(own, f"{role} event".encode())  # its own key, after it on one transport: through
        assert fresh(until(events, f"{role} event".encode())) == [(own, f"{role} event".encode())]
    world.put(keys.event(RUN), b"world event")  # the control: the world's own
    assert fresh(until(events, b"world event")) == [(keys.event(RUN), b"world event")]


def test_a_subscription_outside_the_role_receives_nothing(router: Router) -> None:
    spy = router.session("uav3")
    q: queue.Queue[tuple[str, bytes]] = queue.Queue()
    put = lambda s: q.put((str(s.key_expr), s.payload.to_bytes()))  # noqa: E731
    router.keep += [
        spy.declare_subscriber(keys.states(RUN), put),
        spy.declare_subscriber(keys.tick(RUN), put),
    ]
    world_view = router.inbox("world", keys.states(RUN))  # the control: the world may read states
    secret = lambda: router.session("uav2").put(keys.state(RUN, 2), b"secret state")  # noqa: E731
    assert sent_until(world_view, b"secret state", secret)  # routed to every allowed subscriber
    tick = lambda: router.session("world").put(keys.tick(RUN), b"tick after")  # noqa: E731
    got = sent_until(q, b"tick after", tick)  # uav3 may read ticks: its subscriptions are in place
    # now that they are, a state once more, seen by the world, then a tick after it
    router.session("uav2").put(keys.state(RUN, 2), b"secret again")
    assert sent_until(world_view, b"secret again", lambda: None)
    router.session("world").put(keys.tick(RUN), b"last tick")
    got += sent_until(q, b"last tick", lambda: None)
    assert {k for k, _ in got} == {keys.tick(RUN)}  # ticks only: no state ever reached uav3


def test_liveliness_tokens_are_under_the_acl(router: Router) -> None:
    seen: queue.Queue[tuple[str, bytes]] = queue.Queue()
    watch = router.session("world").liveliness()
    router.keep.append(
        watch.declare_subscriber(
            keys.alive_all(RUN), lambda s: seen.put((str(s.key_expr), b"")), history=True
        )
    )
    rogue = router.session("uav3").liveliness()
    router.keep.append(rogue.declare_token(keys.alive(RUN, 2)))  # uav2's token, held by uav3
    router.keep.append(rogue.declare_token(keys.alive(RUN, 3)))  # its own
    assert seen.get(timeout=WAIT_S) == (keys.alive(RUN, 3), b"")
    router.keep.append(router.session("uav2").liveliness().declare_token(keys.alive(RUN, 2)))  # control
    assert seen.get(timeout=WAIT_S) == (keys.alive(RUN, 2), b"")
    # a watcher that comes later gets the tokens already held (history) without liveliness_query
    late: queue.Queue[str] = queue.Queue()
    gs = router.session("ground_station").liveliness()
    router.keep.append(
        gs.declare_subscriber(keys.alive_all(RUN), lambda s: late.put(str(s.key_expr)), history=True)
    )
    assert {late.get(timeout=WAIT_S), late.get(timeout=WAIT_S)} == {keys.alive(RUN, 2), keys.alive(RUN, 3)}


def test_a_topology_store_answers_only_under_its_own_key(router: Router) -> None:
    store = keys.topology_store
    rogue = router.session("uav3")

    def answer_as(key: str) -> Any:
        return lambda q: q.reply(key, b"from uav3 as " + key.encode())

    router.keep.append(rogue.declare_queryable(store(RUN, 2), answer_as(store(RUN, 2))))  # not its key
    router.keep.append(rogue.declare_queryable(store(RUN, 3), answer_as(store(RUN, 2))))  # lying reply
    router.keep.append(rogue.declare_queryable(store(RUN, 3) + "", answer_as(store(RUN, 3))))  # control
    gs = router.session("ground_station")
    control = (store(RUN, 3), b"from uav3 as " + store(RUN, 3).encode())
    deadline = time.monotonic() + WAIT_S
    while True:  # ask until the control answers: declared last on one session, the others are in place
        oks = [r.ok for r in gs.get(store(RUN, "*"), timeout=2.0) if r.ok is not None]
        got = [(str(s.key_expr), s.payload.to_bytes()) for s in oks]
        if control in got or time.monotonic() > deadline:
            break
    assert got == [control]


def test_every_key_of_keys_py_has_a_rule() -> None:
    """Every key function of uavrelay.keys appears in the access table (none is left to the default)."""
    table = {g.key for g in acl.grants(RUN, [1, 2])}
    built = {
        keys.tick(RUN), keys.event(RUN), keys.gs_event(RUN), keys.launcher_event(RUN),
        keys.events_any(RUN), keys.truth(RUN), keys.state(RUN, 1), keys.states(RUN),
        keys.alive(RUN, 2), keys.alive_all(RUN), keys.topology(RUN), keys.topology_store(RUN, 1),
        keys.gs_ack(RUN), keys.gs_alive(RUN), keys.recorder_alive(RUN), keys.world_alive(RUN),
    }  # fmt: skip
    public = {n for n in dir(keys) if callable(getattr(keys, n)) and not n.startswith("_")}
    assert public - {"uav_of", "alive_any", "everything", "annotations"} == {
        "tick", "event", "gs_event", "launcher_event", "events_any", "truth", "state", "states", "alive",
        "alive_all", "topology", "topology_store",
        "gs_ack", "gs_alive", "recorder_alive", "world_alive",
    }  # fmt: skip
    assert built <= table, built - table
