"""`uavrelay routers --connect tcp/HOST:PORT`: every router of the mesh, from Zenoh's own admin space.

A client of any router queries ``@/*/router`` (each router's locators and sessions), its
``/metrics`` (Prometheus text, gzip-compressed) and its link-state graph; routers answer for
themselves across the mesh. Per router: its id, locators, clients, the routers it is linked to and
the counters its metrics hold. The PyPI build of eclipse-zenoh is compiled without Zenoh's ``stats``
feature: its metrics hold only ``zenoh_build_info``, no message or byte counters (``counters`` is then
empty and ``stats`` false); a router's traffic is then read from its network interfaces (docs/mesh.md).
"""

from __future__ import annotations

import argparse
import gzip
import json
import re
import sys
from typing import Any

import zenoh

from uavrelay.bus import DEFAULT_ENDPOINT, BusError, _config, read_login

_SAMPLE = re.compile(r"^([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})?\s+([-+0-9.eE]+|NaN|[+-]Inf)\s*$")


def metric_totals(text: str) -> dict[str, float]:
    """Each metric of a Prometheus text, summed over its labels (``zenoh_build_info`` left out)."""
    out: dict[str, float] = {}
    for line in text.splitlines():
        m = _SAMPLE.match(line.strip())
        if m is None or line.startswith("#") or m.group(1) == "zenoh_build_info":
            continue
        try:
            out[m.group(1)] = out.get(m.group(1), 0.0) + float(m.group(3))
        except ValueError:
            continue
    return out


def _payload_text(raw: bytes) -> str:
    """A reply's text (gunzipped when it is gzip, as the metrics are)."""
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    return raw.decode(errors="replace")


def query_routers(session: zenoh.Session, timeout_s: float = 5.0) -> list[dict[str, Any]]:
    """Every router reachable from session, as dicts: zid, version, locators, clients, routers, counters."""
    rows: dict[str, dict[str, Any]] = {}

    def row(zid: str) -> dict[str, Any]:
        return rows.setdefault(
            zid,
            {"zid": zid, "version": None, "locators": [], "clients": 0, "routers": [], "counters": {}},
        )

    for reply in session.get("@/*/router", timeout=timeout_s):
        if reply.ok is None:
            continue
        zid = str(reply.ok.key_expr).split("/")[1]
        info = json.loads(_payload_text(reply.ok.payload.to_bytes()))
        r = row(zid)
        r["locators"] = list(info.get("locators", []))
        sessions = info.get("sessions", [])
        r["clients"] = sum(1 for s in sessions if s.get("whatami") == "client")
        r["routers"] = sorted(str(s.get("peer")) for s in sessions if s.get("whatami") == "router")
    for reply in session.get("@/*/router/metrics", timeout=timeout_s):
        if reply.ok is None:
            continue
        zid = str(reply.ok.key_expr).split("/")[1]
        text = _payload_text(reply.ok.payload.to_bytes())
        m = re.search(r'version="([^" ]+)', text)
        row(zid)["version"] = m.group(1) if m else None
        row(zid)["counters"] = metric_totals(text)
    out = sorted(rows.values(), key=lambda r: (-r["clients"], r["zid"]))
    for r in out:
        r["stats"] = bool(r["counters"])
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay routers`."""
    p.add_argument("--connect", default=DEFAULT_ENDPOINT, help="any router of the mesh (tcp/HOST:PORT)")
    p.add_argument("--timeout-s", type=float, default=5.0, help="how long each query waits for replies")
    p.add_argument("--json", action="store_true", help="one JSON list instead of one line per router")
    p.add_argument(
        "--creds", default=None, help="the launcher's login.json, under access control (docs/security.md)"
    )


def main(args: argparse.Namespace) -> int:
    """Entry of `uavrelay routers`: 0 with at least one router, 2 when none answers."""
    try:
        login = read_login(args.creds) if args.creds else None
        session = zenoh.open(_config("client", 1000, connect=[args.connect], login=login))
    except BusError as exc:
        print(f"uavrelay routers: error: {exc}", file=sys.stderr)
        return 2
    except zenoh.ZError:
        print(f"uavrelay routers: error: no Zenoh router answers at {args.connect}", file=sys.stderr)
        return 2
    try:
        rows = query_routers(session, args.timeout_s)
    finally:
        session.close()
    if not rows:
        print(f"uavrelay routers: error: no router answered from {args.connect}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for r in rows:
        counters = ", ".join(f"{k} {v:g}" for k, v in sorted(r["counters"].items()))
        print(
            f"router {r['zid']} ({r['version']}) at {', '.join(r['locators'])}: {r['clients']} clients, "
            f"linked to {len(r['routers'])} router(s) {' '.join(r['routers'])}; "
            + (counters or "no message or byte counters in this build (no stats feature)")
        )
    return 0
