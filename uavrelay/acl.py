"""Who may do what on the bus: every key of a run, its writers and readers, and the router's Zenoh ACL.

`grants` is the table (docs/security.md lists it); `acl_config` turns it into Zenoh's own
``access_control`` section (``default_permission: deny``, one subject per username, one policy per
role). Both are pure functions of the run id and the UAV ids, built from `uavrelay.keys`, so the
rules cannot drift from the keys the processes use. Roles are the Zenoh usernames: ``world``,
``ground_station``, ``recorder``, ``launcher`` (the operator: it reports dead agents and observes) and
``uav<i>``.

Zenoh's ACL matches a message when a rule's key expression *includes* the message's key expression.
So a reader of ``uav/*/state`` needs the rule ``uav/*/state``, and a UAV's store must accept the
ground station's query ``uav/*/topology`` (it still may reply only under its own key).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import zenoh

from uavrelay import keys

WORLD, GS, RECORDER, LAUNCHER = "world", "ground_station", "recorder", "launcher"
ROUTER_B = "router_b"  # the username router B logs in to router A with (two hosts, docs/mesh.md)
# Router A's fixed Zenoh id: the accepting side of a router link presents no username, so router B's
# ACL can name its link to router A only by router A's id.
ROUTER_A_ZID = "a1a1a1a1a1a1a1a1a1a1a1a1a1a1a1a1"
ADMIN_ROUTERS = "@/*/router/**"  # the routers' admin space, which the launcher may query
_EVERY_MESSAGE = [
    "put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
    "liveliness_token", "declare_liveliness_subscriber", "liveliness_query",
]  # fmt: skip


def uav_role(uav: int) -> str:
    """The role (Zenoh username) of UAV i's agent."""
    return f"uav{int(uav)}"


def roles(uav_ids: Iterable[int]) -> list[str]:
    """Every role of a run: the fixed ones, then one per UAV."""
    return [WORLD, GS, RECORDER, LAUNCHER, *(uav_role(u) for u in sorted(set(uav_ids)))]


@dataclass(frozen=True)
class Grant:
    """One key: its kind, who may write it and who may read it.

    kind ``data``: writers put, readers subscribe. ``token``: writers hold a liveliness token there,
    readers watch it. ``store``: writers declare a queryable and reply there, readers query it (through
    `query_key`, the wildcard they ask).
    """

    key: str
    kind: str
    writers: tuple[str, ...]
    readers: tuple[str, ...]
    query_key: str = ""


def grants(run: str, uav_ids: Iterable[int]) -> list[Grant]:
    """The access table of a run: every key the processes use, its writers and its readers."""
    uavs = sorted(set(uav_ids))
    agents = tuple(uav_role(u) for u in uavs)
    table = [
        Grant(keys.tick(run), "data", (WORLD,), (GS, RECORDER, LAUNCHER, *agents)),
        Grant(keys.event(run), "data", (WORLD,), ()),
        Grant(keys.gs_event(run), "data", (GS,), ()),
        Grant(keys.launcher_event(run), "data", (LAUNCHER,), ()),
        Grant(keys.events_any(run), "data", (), (WORLD, RECORDER, LAUNCHER)),
        Grant(keys.truth(run), "data", (WORLD,), (RECORDER, LAUNCHER)),
        Grant(keys.topology(run), "data", (GS,), (WORLD, RECORDER, LAUNCHER, *agents)),
        Grant(keys.gs_ack(run), "data", (GS,), (WORLD,)),
        Grant(keys.states(run), "data", (), (WORLD, RECORDER, LAUNCHER)),
    ]
    table += [Grant(keys.state(run, u), "data", (uav_role(u),), ()) for u in uavs]
    table += [
        Grant(keys.world_alive(run), "token", (WORLD,), ()),
        Grant(keys.gs_alive(run), "token", (GS,), (WORLD,)),
        Grant(keys.recorder_alive(run), "token", (RECORDER,), (WORLD,)),
        Grant(keys.alive_all(run), "token", (), (WORLD, GS)),
    ]
    table += [Grant(keys.alive(run, u), "token", (uav_role(u),), ()) for u in uavs]
    every_store = keys.topology_store(run, "*")
    table += [Grant(keys.topology_store(run, u), "store", (uav_role(u),), (GS,), every_store) for u in uavs]
    return table


# (kind, side) → the Zenoh messages and flow of that permission, seen from the router
_MESSAGES: dict[tuple[str, str], list[tuple[str, str]]] = {
    ("data", "write"): [("put", "ingress")],
    ("data", "read"): [("declare_subscriber", "ingress"), ("put", "egress")],
    ("token", "write"): [("liveliness_token", "ingress")],
    ("token", "read"): [("declare_liveliness_subscriber", "ingress"), ("liveliness_token", "egress")],
    ("store", "write"): [("declare_queryable", "ingress"), ("reply", "ingress")],
    ("store", "read"): [("query", "ingress"), ("reply", "egress")],
}


def _permissions(table: list[Grant]) -> dict[str, dict[tuple[str, str], list[str]]]:
    """role → (message, flow) → the key expressions it is allowed on."""
    out: dict[str, dict[tuple[str, str], list[str]]] = {}

    def allow(role: str, message: str, flow: str, key: str) -> None:
        ks = out.setdefault(role, {}).setdefault((message, flow), [])
        if key not in ks:
            ks.append(key)

    for g in table:
        for role in g.writers:
            for message, flow in _MESSAGES[(g.kind, "write")]:
                allow(role, message, flow, g.key)
            if g.kind == "store":  # the readers' wildcard query reaches the store
                allow(role, "query", "egress", g.query_key)
        for role in g.readers:
            for message, flow in _MESSAGES[(g.kind, "read")]:
                allow(role, message, flow, g.query_key or g.key)
    return out


def acl_config(run: str, uav_ids: Iterable[int]) -> dict[str, Any]:
    """The router's Zenoh ``access_control`` section for a run: deny unless a role's rule allows."""
    uav_list = sorted(set(uav_ids))
    perms = _permissions(grants(run, uav_list))
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    # the operator may also read the routers' admin space (`uavrelay routers`: the mesh, docs/mesh.md)
    admin = [("admin-ingress-query", "query", "ingress"), ("admin-egress-reply", "reply", "egress")]
    for role in roles(uav_list):
        own = [(f"{flow}-{m}", m, flow, ks) for (m, flow), ks in perms.get(role, {}).items()]
        own += [(rid, m, flow, [ADMIN_ROUTERS]) for rid, m, flow in admin] if role == LAUNCHER else []
        ids = []
        for name, message, flow, key_exprs in own:
            rid = f"{role}-{name}"
            rules.append(
                {
                    "id": rid,
                    "messages": [message],
                    "flows": [flow],
                    "permission": "allow",
                    "key_exprs": key_exprs,
                }
            )
            ids.append(rid)
        if ids:
            policies.append({"id": f"{role}-policy", "rules": ids, "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": role, "usernames": [role]} for role in roles(uav_list)],
        "policies": policies,
    }


def _with_link(acl: dict[str, Any], run: str, sid: str, subject: dict[str, list[str]]) -> dict[str, Any]:
    """acl plus one subject allowed every message both ways on every key of the run and the routers'
    admin space (a router link)."""
    rule = {
        "id": f"{sid}-link",
        "messages": _EVERY_MESSAGE,
        "flows": ["ingress", "egress"],
        "permission": "allow",
        "key_exprs": [keys.everything(run), ADMIN_ROUTERS],
    }
    return {
        **acl,
        "rules": [*acl["rules"], rule],
        "subjects": [*acl["subjects"], {"id": sid, **subject}],
        "policies": [*acl["policies"], {"id": f"{sid}-policy", "rules": [rule["id"]], "subjects": [sid]}],
    }


def mesh_acls(run: str, uav_ids: Iterable[int]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ACLs of router A and router B of a two-host run: each that of one router, plus the link to the
    other router allowed everything of the run (router A knows router B by its username ``router_b``,
    router B knows router A by its Zenoh id): a client's rules are enforced by its own host's router."""
    acl = acl_config(run, uav_ids)
    a = _with_link(acl, run, ROUTER_B, {"usernames": [ROUTER_B]})
    return a, _with_link(acl, run, "router_a", {"zids": [ROUTER_A_ZID]})


def _via(g: Grant, table: list[Grant], short: Callable[[str], str]) -> str:
    """Who reads a key with no readers of its own: those of a wildcard row including it, or nobody."""
    for w in table:
        if w is not g and w.readers and w.kind == g.kind and zenoh.KeyExpr(w.key).includes(g.key):
            return f"through `{short(w.key)}`"
    return "nobody (the router's own watch is local, not under the ACL)"


def markdown_table(run: str, uav_ids: Iterable[int]) -> str:
    """The access table as Markdown: key, kind, who may publish or declare, who may subscribe or query."""
    table = grants(run, uav_ids)
    prefix = keys.everything(run).removesuffix("**")

    def short(key: str) -> str:
        return key.removeprefix(prefix)

    lines = [
        f"| key (under `{prefix}`) | kind | publish / declare | subscribe / query |",
        "|---|---|---|---|",
    ]
    for g in table:
        w = ", ".join(g.writers) or "nobody"
        r = ", ".join(g.readers) if g.readers else _via(g, table, short)
        if g.query_key and g.readers:
            r += f" (querying `{short(g.query_key)}`)"
        lines.append(f"| `{short(g.key)}` | {g.kind} | {w} | {r} |")
    return "\n".join(lines) + "\n"


def markdown_messages() -> str:
    """Which Zenoh ACL messages and flows each permission of the table allows, as Markdown."""
    lines = ["| kind | side | Zenoh messages (flow, seen from the router) |", "|---|---|---|"]
    for (kind, side), msgs in _MESSAGES.items():
        extra = ", query (egress) on the readers' wildcard" if (kind, side) == ("store", "write") else ""
        lines.append(f"| {kind} | {side} | " + ", ".join(f"{m} ({f})" for m, f in msgs) + extra + " |")
    return "\n".join(lines) + "\n"
