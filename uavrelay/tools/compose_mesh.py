"""`uavrelay compose SCENARIO --hosts 2`: the compose file of a scenario over two "hosts" (docs/mesh.md).

Each host is a docker network of its own with its own Zenoh router, its processes clients of that
router only: host A (network ``host-a``) holds ``router-a``, the world, the ground station, the
recorder and every other agent (the first, third, … UAV row); host B (``host-b``) holds ``router-b``
and the rest of the agents. The two routers are linked router to router over a third network
(``backbone``): ``router-b`` connects to ``router-a`` (``router --connect``, retried until it holds and
whenever it drops), and Zenoh routes data, queries and liveliness between them. No container of one
host can reach the other host's network: what crosses goes through the routers' link. Killing
``router-b`` cuts host B off: once its link is seen gone (at once for a closed connection, after the
lease for a silent one) its agents' tokens go and the world declares them lost, the same rule as any
loss; when it is started again its agents' sessions reconnect and their tokens come back.

Access control is on, as on one host (docs/security.md): a one-shot ``creds`` service (on no network)
writes every role's credential into that role's own named volume, which only that role's service
mounts; named volumes belong to the compose project, so the services of both hosts mount them.
Router A enforces the run's ACL on its clients and admits router B as the user ``router_b``; router B
enforces the same ACL on its own clients, logs in to router A with ``router_b``'s login and allows its
link to router A (known by router A's fixed Zenoh id) everything of the run (`uavrelay.acl.mesh_acls`).

``UAVRELAY_DURATION`` (simulated seconds, default the scenario's) shortens a run. The text is a pure
function of the scenario, written by `uavrelay compose` (uavrelay/tools/compose.py) whole or not at all.
"""

from __future__ import annotations

from uavrelay.acl import GS, RECORDER, ROUTER_A_ZID, ROUTER_B, WORLD, uav_role
from uavrelay.scenario import Scenario
from uavrelay.tools import creds as cr
from uavrelay.tools.compose import IMAGE, IN_RUNS, IN_SCENARIOS, PORT, _flow, _q, router_healthcheck

HOSTS = ("a", "b")
# A router's CPU weight (docker's default is 1024): on a host short of CPU it is scheduled before the
# agents, so its links' keep-alives go out in time and no lease lapses for want of a time slice.
ROUTER_CPU_SHARES = 8192
WORLD_CPU_SHARES = 4096  # the world keeps the clock: its ticks and its session before the agents
LEASE = "${UAVRELAY_LEASE_MS:-1000}"  # every process's transport lease (bus.py), the same for all


def host_of(index: int) -> str:
    """The host of the UAV in row `index` (0-based) of the scenario: rows alternate A, B, A, B, …"""
    return HOSTS[index % 2]


def _mounts(scenario_dir: str) -> list[str]:
    """The run folder and the scenario folder (read-only), as quoted volume entries."""
    return [_q("${UAVRELAY_RUNS:-./runs}:" + IN_RUNS), _q(scenario_dir + ":" + IN_SCENARIOS + ":ro")]


def _anchor(host: str) -> list[str]:
    """The shared keys of host `host`'s processes: image, its network, the credentials and its router
    first (each service mounts its own volumes: YAML's merge does not join lists)."""
    return [
        f"x-host-{host}: &host-{host}",
        f"  image: ${{UAVRELAY_IMAGE:-{IMAGE}}}",
        "  pull_policy: never",
        "  init: true",
        f"  networks: [host-{host}]",
        "  depends_on:",
        "    creds:",
        "      condition: service_completed_successfully",
        f"    router-{host}:",
        "      condition: service_healthy",
        "",
    ]


def _router(host: str, run: str) -> list[str]:
    """A host's router: on its host's network and the backbone; router B links to router A."""
    cmd = ["python", "-m", "uavrelay.tools.router", "--listen", f"tcp/0.0.0.0:{PORT}", "--run", run]
    cmd += ["--lease-ms", LEASE]
    if host == "b":
        cmd += ["--connect", f"tcp/router-a:{PORT}", *cr.compose_flags(ROUTER_B)]
    else:
        cmd += [*cr.compose_flags(cr.ROUTER), "--zid", ROUTER_A_ZID]
    role = ROUTER_B if host == "b" else cr.ROUTER
    lines = [
        f"  router-{host}:",
        f"    image: ${{UAVRELAY_IMAGE:-{IMAGE}}}",
        "    pull_policy: never",
        "    init: true",
        f"    networks: [host-{host}, backbone]",
        f"    cpu_shares: {ROUTER_CPU_SHARES}",
        "    command: " + _flow(cmd),
        *router_healthcheck(),
        *cr.compose_volumes(role, []),
        "    depends_on:",
        "      creds:",
        "        condition: service_completed_successfully",
    ]
    if host == "b":
        lines += ["      router-a:", "        condition: service_healthy"]
    return [*lines, ""]


def mesh_yaml(scn: Scenario, scenario_file: str, scenario_dir: str, command: str) -> str:
    """The two-host compose file of a scenario; scenario_dir is its folder relative to the compose file."""
    run = f"${{UAVRELAY_RUN:-{scn.name}}}"
    in_scn = f"{IN_SCENARIOS}/{scenario_file}"
    out = f"{IN_RUNS}/{run}"
    lost = {e.uav: e.t_s for e in scn.events if e.kind == "uav_lost"}
    on = {h: [u.id for i, u in enumerate(scn.uavs) if host_of(i) == h] for h in HOSTS}

    def bus(host: str) -> list[str]:
        return ["--connect", f"tcp/router-{host}:{PORT}", "--run", run, "--lease-ms", LEASE]

    world = ["python", "-m", "world", "--scenario", in_scn, *bus("a"), "--out", out, "--mode", "realtime"]
    world += ["--speed", "${UAVRELAY_SPEED:-1}", "--duration", f"${{UAVRELAY_DURATION:-{scn.duration_s:g}}}"]
    world += ["--wait-recorder", *cr.compose_flags(WORLD)]
    base, rec = _mounts(scenario_dir), ["--out", out, *cr.compose_flags(RECORDER)]
    roles = [WORLD, GS, RECORDER, *(uav_role(u.id) for u in scn.uavs)]
    creds_cmd = ["python", "-m", "uavrelay.tools.creds", in_scn, "--run", run, "--out", cr.IN_CREDS]
    head = [f"    image: ${{UAVRELAY_IMAGE:-{IMAGE}}}", "    pull_policy: never", "    init: true"]
    creds = cr.compose_creds_service(head, _flow([*creds_cmd, "--hosts", "2"]), base[1:], [*roles, ROUTER_B])
    lines = [
        f"# Generated by `{command}`",
        "# (uavrelay/tools/compose_mesh.py): do not edit, regenerate.",
        f"# Scenario {scn.name} over two hosts, each a docker network with its own Zenoh router; the",
        "# routers are linked router to router over a third network, `backbone` (docs/mesh.md).",
        f"#   host A (network host-a): router-a, world, ground-station, recorder, UAVs {_ids(on['a'])}",
        f"#   host B (network host-b): router-b (connects to router-a), UAVs {_ids(on['b'])}",
        "# Every process is a Zenoh client of its own host's router only. `docker-compose kill uav-2` loses",
        "# an agent on host B; `docker-compose kill router-b` cuts host B off (its agents are lost), and",
        "# `docker-compose start router-b` brings it back (its agents reconnect). One image, never pulled.",
        "# Environment: UAVRELAY_RUN (run id and folder under UAVRELAY_RUNS, default the scenario's name),",
        "# UAVRELAY_SPEED (realtime speed-up, default 1 = wall clock), UAVRELAY_DURATION (simulated",
        f"# seconds, default {scn.duration_s:g}), UAVRELAY_LEASE_MS (every process's transport lease,",
        "# default 1000), UAVRELAY_RUNS (host folder, default ./runs; files in it are written by root),",
        "# UAVRELAY_IMAGE (default uavrelay:latest). Routers and the world have a larger CPU weight.",
        "",
        "networks:",
        "  host-a: {}",
        "  host-b: {}",
        "  backbone: {}",
        "",
        *_anchor("a"),
        *_anchor("b"),
        "services:",
        *creds,
        "    network_mode: none",
        "",
        *_router("a", run),
        *_router("b", run),
        "  world:",
        "    <<: *host-a",
        f"    cpu_shares: {WORLD_CPU_SHARES}",
        "    command: " + _flow(world),
        *cr.compose_volumes(WORLD, base),
        "",
        "  ground-station:",
        "    <<: *host-a",
        "    command: "
        + _flow(["python", "-m", "ground_station", "--scenario", in_scn, *bus("a"), *cr.compose_flags(GS)]),
        *cr.compose_volumes(GS, base),
        "",
        "  recorder:",
        "    <<: *host-a",
        "    command: "
        + _flow(
            ["python", "-m", "uavrelay.tools.recorder", "--scenario", in_scn, *bus("a"), "--out", out, *rec]
        ),
        *cr.compose_volumes(RECORDER, base),
    ]
    for i, u in enumerate(scn.uavs):
        host = host_of(i)
        lines.append("")
        note = f"  # UAV {u.id} on host {host.upper()}"
        if u.start_t_s > 0:
            note += f"; joins at t = {u.start_t_s:g} s (its agent waits, the world lets it fly then)"
        if u.id in lost:
            note += f"; lost at t = {lost[u.id]:g} s (the world cuts it off, the agent idles)"
        lines.append(note)
        cmd = ["python", "-m", "agents", "--scenario", in_scn, *bus(host), "--uav", str(u.id)]
        cmd += cr.compose_flags(uav_role(u.id))
        lines += [f"  uav-{u.id}:", f"    <<: *host-{host}", "    command: " + _flow(cmd)]
        lines += cr.compose_volumes(uav_role(u.id), base)
    lines += cr.compose_volume_section([*roles, ROUTER_B])
    return "\n".join(lines) + "\n"


def _ids(ids: list[int]) -> str:
    """UAV ids as a short list for the header ("1, 3, 5" or "none")."""
    return ", ".join(str(i) for i in ids) if ids else "none"
