"""`uavrelay creds SCENARIO --out DIR`: the credentials and the router's ACL of one run, made at setup.

Layout (folders 0700, files 0600, each written whole under a temporary name, then renamed)::

    DIR/router/users.txt      every role's user:password (the router's usrpwd dictionary)
    DIR/router/acl.json       Zenoh's access_control section (`uavrelay.acl.acl_config`)
    DIR/<role>/login.json     {"user": role, "password": ...} for world, ground_station, recorder,
                              launcher and uav<i>, one per UAV row of the scenario

Passwords are 32 random URL-safe characters from `secrets`, new each time. `uavrelay run` makes them
in the run folder (``DIR/creds/``) and deletes them when it ends; under compose a one-shot ``creds``
service writes each role's folder into that role's own named volume (`compose_volumes`), which only
that role's container mounts, read-only. Nothing here is ever committed (.gitignore: creds/).
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
from pathlib import Path

from uavrelay.acl import ROUTER_B, acl_config, mesh_acls, roles
from uavrelay.bus import ACL_FILE, USERS_FILE
from uavrelay.scenario import load_scenario

ROUTER = "router"
LOGIN_FILE = "login.json"
IN_CREDS = "/creds"  # where a container finds its own credential folder


def _write_private(path: Path, text: str) -> None:
    """Write a file 0600, whole: a temporary name in the same folder, then rename."""
    tmp = path.with_name(f".{path.name}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.chmod(tmp, 0o600)
    os.replace(tmp, path)


def _private_dir(path: Path) -> Path:
    """A folder only its owner can enter (it may exist already: a compose volume's mount point)."""
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


def make_creds(out: Path, run: str, uav_ids: list[int], hosts: int = 1) -> Path:
    """Write a run's credentials and router config into out; returns out. With hosts=2 (docs/mesh.md)
    also router B's folder ``router_b/``: its own users.txt and acl.json, and the login.json it gives
    router A, whose users and ACL then admit it (`uavrelay.acl.mesh_acls`)."""
    table = roles(uav_ids) + ([ROUTER_B] if hosts == 2 else [])
    # first: a bad run id fails before anything is written
    acls = mesh_acls(run, uav_ids) if hosts == 2 else (acl_config(run, uav_ids),)
    passwords = {role: secrets.token_urlsafe(24) for role in table}
    users = "".join(f"{r}:{p}\n" for r, p in passwords.items())
    _private_dir(out)
    for folder, acl in zip([ROUTER, ROUTER_B], acls, strict=False):
        router = _private_dir(out / folder)
        _write_private(router / ACL_FILE, json.dumps(acl, indent=1) + "\n")
        _write_private(router / USERS_FILE, users)
    for role, password in passwords.items():
        login = _private_dir(out / role) / LOGIN_FILE
        _write_private(login, json.dumps({"user": role, "password": password}) + "\n")
    return out


def login_file(creds: Path | None, role: str) -> str | None:
    """A role's credential file in a creds folder (None without one: access control off)."""
    return None if creds is None else str(creds / role / LOGIN_FILE)


def login_flags(creds: Path | None, role: str) -> list[str]:
    """``--creds FILE`` of a role's process, or nothing with access control off."""
    return [] if creds is None else ["--creds", str(creds / role / LOGIN_FILE)]


def router_flags(creds: Path | None) -> list[str]:
    """``--auth DIR`` of the router, or nothing with access control off."""
    return [] if creds is None else ["--auth", str(creds / ROUTER)]


def volume(role: str) -> str:
    """The named compose volume holding one role's credential folder."""
    return f"creds-{role.replace('_', '-')}"


def compose_flags(role: str) -> list[str]:
    """The command-line flags of a role's container that point it at its own credential."""
    if role == ROUTER:
        return ["--auth", f"{IN_CREDS}/{ROUTER}"]
    if role == ROUTER_B:  # router B of two hosts: its own users and ACL, and its login to router A
        return ["--auth", f"{IN_CREDS}/{ROUTER_B}", "--creds", f"{IN_CREDS}/{ROUTER_B}/{LOGIN_FILE}"]
    return ["--creds", f"{IN_CREDS}/{role}/{LOGIN_FILE}"]


def compose_volumes(role: str, base: list[str]) -> list[str]:
    """The ``volumes:`` lines of a role's service: base (quoted entries), then its own volume, read-only."""
    own = f"{volume(role)}:{IN_CREDS}/{role}:ro"
    return ["    volumes:", *(f"      - {v}" for v in base), f'      - "{own}"']


def compose_creds_service(head: list[str], command: str, base: list[str], roles: list[str]) -> list[str]:
    """The one-shot ``creds`` service: head (image lines), its command (YAML), the base volumes (quoted)
    and every role's volume, read-write (roles may hold ``router_b``: its folder is a volume too)."""
    mounts = [f'"{volume(r)}:{IN_CREDS}/{r}"' for r in [ROUTER, *roles]]
    return [
        "  # makes every role's credential at each `up` into that role's own volume, then exits",
        "  creds:",
        *head,
        "    command: " + command,
        "    volumes:",
        *(f"      - {v}" for v in [*base, *mounts]),
    ]


def compose_volume_section(roles: list[str]) -> list[str]:
    """The top-level ``volumes:`` of the compose file: one named volume per role and the router's."""
    return ["", "volumes:", *(f"  {volume(r)}: {{}}" for r in [ROUTER, *roles])]


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay creds`."""
    p.add_argument("scenario", type=Path)
    p.add_argument("--out", type=Path, required=True, help="folder to write (creds/, say; never commit it)")
    p.add_argument("--run", default=None, help="run id the ACL is for (default: the scenario's name)")
    p.add_argument("--hosts", type=int, choices=(1, 2), default=1, help="2: also router B's (docs/mesh.md)")


def main(args: argparse.Namespace) -> int:
    """Entry of `uavrelay creds` (also `python -m uavrelay.tools.creds`, the compose one-shot)."""
    try:
        scn = load_scenario(args.scenario)
        uavs = [u.id for u in scn.uavs]
        make_creds(args.out, args.run or scn.name, uavs, args.hosts)
    except (ValueError, OSError) as exc:
        print(f"uavrelay creds: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {len(roles(uavs))} credentials and the router's ACL to {args.out}")
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(prog="python -m uavrelay.tools.creds", description=__doc__)
    add_arguments(parser)
    raise SystemExit(main(parser.parse_args()))
