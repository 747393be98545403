"""Every Zenoh key expression of the system, built in one place: ``uavrelay/v1/<run>/<what>``."""

from __future__ import annotations

import re

PREFIX = "uavrelay/v1"
_RUN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def _run(run: str) -> str:
    """Check a run id (key-safe: letters, digits, _ and -)."""
    if not _RUN.match(run):
        raise ValueError(f"run id {run!r}: use 1–64 letters, digits, '_' or '-'")
    return f"{PREFIX}/{run}"


def tick(run: str) -> str:
    """The world's clock ticks (Tick)."""
    return f"{_run(run)}/world/tick"


def event(run: str) -> str:
    """Scheduled and detected events (Event)."""
    return f"{_run(run)}/world/event"


def gs_event(run: str) -> str:
    """The ground station's detections of losses and joins (Event, kind ``*_detected``)."""
    return f"{_run(run)}/gs/event"


def launcher_event(run: str) -> str:
    """The launcher's reports of agent processes that ended (Event, kind ``uav_exited``)."""
    return f"{_run(run)}/launcher/event"


def events_any(run: str) -> str:
    """Every process's events: the world's, the ground station's and the launcher's (subscription)."""
    return f"{_run(run)}/*/event"


def truth(run: str) -> str:
    """The world's true losses and metrics per tick (Truth)."""
    return f"{_run(run)}/world/truth"


def state(run: str, uav: int) -> str:
    """A UAV's state, plan and solve diagnostics after its step (UavReport)."""
    return f"{_run(run)}/uav/{int(uav)}/state"


def states(run: str) -> str:
    """All UAVs' reports (subscription)."""
    return f"{_run(run)}/uav/*/state"


def alive(run: str, uav: int) -> str:
    """A UAV agent's liveliness token."""
    return f"{_run(run)}/alive/uav/{int(uav)}"


def alive_all(run: str) -> str:
    """All agents' liveliness tokens (subscription)."""
    return f"{_run(run)}/alive/uav/*"


def topology(run: str) -> str:
    """The ground station's versioned topology (TopologyMsg)."""
    return f"{_run(run)}/gs/topology"


def topology_store(run: str, uav: int | str) -> str:
    """Where an agent answers queries for the topology it holds ('*' for all agents)."""
    return f"{_run(run)}/uav/{uav}/topology"


def gs_ack(run: str) -> str:
    """The ground station's per-tick acknowledgement (GsAck), which the lockstep world waits for."""
    return f"{_run(run)}/gs/ack"


def gs_alive(run: str) -> str:
    """The ground station's liveliness token."""
    return f"{_run(run)}/alive/gs"


def recorder_alive(run: str) -> str:
    """The recorder's liveliness token (the world waits for it with --wait-recorder)."""
    return f"{_run(run)}/alive/recorder"


def world_alive(run: str) -> str:
    """The world's liveliness token (held until its files are written)."""
    return f"{_run(run)}/alive/world"


def alive_any(run: str) -> str:
    """Every liveliness token of a run: agents, ground station, recorder, world (subscription)."""
    return f"{_run(run)}/alive/**"


def everything(run: str) -> str:
    """Every key of a run (recorder, garbage tests)."""
    return f"{_run(run)}/**"


def uav_of(key: str) -> int | None:
    """The UAV id in a state or alive key, or None."""
    m = re.search(r"/(?:uav|alive/uav)/(\d+)(?:/state)?$", key)
    return int(m.group(1)) if m else None
