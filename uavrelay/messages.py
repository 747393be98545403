"""The one message schema of the bus: typed, versioned records encoded with msgpack.

Each message is a msgpack map ``{"v": SCHEMA_VERSION, "type": <name>, ...fields}``. ``decode`` checks
the version, the type and every field's kind and raises MessageError otherwise; a receiver drops
such a message and counts it (``DropCounter``), it never crashes.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, ClassVar

import msgpack
import numpy as np

SCHEMA_VERSION = 1


class MessageError(ValueError):
    """A payload that is not a valid message of the expected type and version."""


def _num(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _vec3(x: Any) -> bool:
    return isinstance(x, list) and len(x) == 3 and all(_num(v) for v in x)


_CHECKS: dict[str, Any] = {
    "int": lambda x: isinstance(x, int) and not isinstance(x, bool),
    "float": _num,
    "str": lambda x: isinstance(x, str),
    "bool": lambda x: isinstance(x, bool),
    "vec3": _vec3,
    "vec3s": lambda x: isinstance(x, list) and all(_vec3(v) for v in x),
    "ints": lambda x: isinstance(x, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in x),
    "floats": lambda x: isinstance(x, list) and all(_num(v) for v in x),
    "map": lambda x: isinstance(x, dict) and set(map(type, x)) <= {str},  # C speed: a tick holds ~700 links
    "vec3map": lambda x: isinstance(x, dict) and all(isinstance(k, str) and _vec3(v) for k, v in x.items()),
    "list": lambda x: isinstance(x, list),
}


@dataclass(frozen=True)
class Message:
    """Base of every record: subclasses declare KIND and a field → check-name map SCHEMA."""

    KIND: ClassVar[str] = ""
    SCHEMA: ClassVar[dict[str, str]] = {}

    def to_dict(self) -> dict[str, Any]:
        """Plain msgpack-able fields (numpy converted)."""
        out = {}
        for f in dataclasses.fields(self):
            out[f.name] = _plain(getattr(self, f.name))
        return out

    def encode(self) -> bytes:
        """msgpack bytes with version and type."""
        return msgpack.packb({"v": SCHEMA_VERSION, "type": self.KIND, **self.to_dict()}, use_bin_type=True)


def _plain(v: Any) -> Any:
    """numpy → Python, recursively."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


@dataclass(frozen=True)
class UavState:
    """A UAV's position (ENU m) and velocity (m/s) as carried in a tick."""

    pos_enu_m: list[float]
    vel_mps: list[float]


@dataclass(frozen=True)
class Tick(Message):
    """The world's clock: tick k at t_s, the live UAVs with their states, the targets' reported positions."""

    KIND: ClassVar[str] = "tick"
    SCHEMA: ClassVar[dict[str, str]] = {
        "k": "int",
        "t_s": "float",
        "live": "ints",
        "states": "map",
        "targets_enu_m": "vec3s",
        "measured_db": "map",
        "final": "bool",
        "topology_version": "int",
    }
    k: int
    t_s: float
    live: list[int]
    states: dict[str, dict[str, list[float]]]  # "uav id" → {"pos": [3], "vel": [3]}
    targets_enu_m: list[list[float]]  # reported positions (what the system knows)
    measured_db: dict[str, float] = field(default_factory=dict)  # "a|b" → faded loss of every link now
    final: bool = False
    topology_version: int = 0  # the topology in force at this tick (the GS's last acknowledged version)

    def state_of(self, uav: int) -> UavState | None:
        """The state of a UAV in this tick, or None."""
        s = self.states.get(str(uav))
        return None if s is None else UavState(list(s["pos"]), list(s["vel"]))


@dataclass(frozen=True)
class UavReport(Message):
    """A UAV's answer to tick k: its new state (at t_{k+1}), plan, cost, slacks and solve diagnostics."""

    KIND: ClassVar[str] = "uav_report"
    SCHEMA: ClassVar[dict[str, str]] = {
        "uav": "int",
        "k": "int",
        "t_s": "float",
        "pos_enu_m": "vec3",
        "vel_mps": "vec3",
        "plan_enu_m": "vec3s",
        "status": "str",
        "cost": "float",
        "slacks": "map",
        "solve_ms": "float",
        "step_ms": "float",
        "topology_version": "int",
        "message": "str",
        "drops": "int",
        "step_cpu_ms": "float",
        "solve_cpu_ms": "float",
    }
    uav: int
    k: int
    t_s: float
    pos_enu_m: list[float]
    vel_mps: list[float]
    plan_enu_m: list[list[float]]
    status: str
    cost: float
    slacks: dict[str, float]
    solve_ms: float
    step_ms: float
    topology_version: int
    message: str = ""
    drops: int = 0
    step_cpu_ms: float = 0.0  # CPU time (the agent thread's) of the step that step_ms times on the wall
    solve_cpu_ms: float = 0.0  # CPU time of the QP solve call (solve_ms is PIQP's own wall time)


@dataclass(frozen=True)
class TopologyMsg(Message):
    """The ground station's topology: φ, Ψ edges (i, j, target l), ξ, paths with flows, unserved targets."""

    KIND: ClassVar[str] = "topology"
    SCHEMA: ClassVar[dict[str, str]] = {
        "version": "int",
        "t_s": "float",
        "k": "int",
        "reason": "str",
        "base_uavs": "ints",
        "edges": "list",
        "target_of": "map",
        "paths": "list",
        "objective": "float",
        "unserved": "ints",
        "uavs": "ints",
        "slots": "vec3map",
        "pending": "list",
    }
    version: int
    t_s: float
    k: int
    reason: str
    base_uavs: list[int]
    edges: list[list[int]]  # [i, j, l]: UAV i relays to UAV j for target l
    target_of: dict[str, int]  # "uav id" → target index l
    paths: list[list[Any]]  # [l, [uav ids base → target], flow]
    objective: float
    unserved: list[int]
    uavs: list[int] = field(default_factory=list)
    slots: dict[str, list[float]] = field(default_factory=dict)  # "uav id" → planned slot (ENU m)
    pending: list[list[Any]] = field(default_factory=list)  # [l, [uav ids]]: flown and held, not yet routed

    def slot_of(self, uav: int) -> np.ndarray | None:
        """The planned slot (3,) ENU m of a UAV, or None."""
        s = self.slots.get(str(uav))
        return None if s is None else np.asarray(s, dtype=np.float64)


@dataclass(frozen=True)
class GsAck(Message):
    """The ground station has handled tick k; its topology version (the lockstep world waits for it)."""

    KIND: ClassVar[str] = "gs_ack"
    SCHEMA: ClassVar[dict[str, str]] = {"k": "int", "version": "int", "drops": "int"}
    k: int
    version: int
    drops: int = 0


@dataclass(frozen=True)
class Event(Message):
    """An event: uav_lost, uav_joins, link_fade, reconfiguration, detection, with its time."""

    KIND: ClassVar[str] = "event"
    SCHEMA: ClassVar[dict[str, str]] = {"kind": "str", "t_s": "float", "uav": "int", "detail": "str"}
    kind: str
    t_s: float
    uav: int = 0
    detail: str = ""


MESSAGES: dict[str, type[Message]] = {m.KIND: m for m in (Tick, UavReport, TopologyMsg, GsAck, Event)}


def decode(payload: bytes, expected: type[Message] | None = None) -> Message:
    """Decode and validate a payload; MessageError names what is wrong."""
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception as exc:  # msgpack raises several types for garbage
        raise MessageError(f"not msgpack: {exc.__class__.__name__}") from None
    if not isinstance(data, dict):
        raise MessageError("not a map")
    if data.get("v") != SCHEMA_VERSION:
        raise MessageError(f"schema version {data.get('v')!r}, expected {SCHEMA_VERSION}")
    cls = MESSAGES.get(data.get("type"))  # type: ignore[arg-type]
    if cls is None or (expected is not None and cls is not expected):
        raise MessageError(f"unexpected type {data.get('type')!r}")
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise MessageError(f"{cls.KIND}: missing field {f.name}")
            continue
        if not _CHECKS[cls.SCHEMA[f.name]](data[f.name]):
            raise MessageError(f"{cls.KIND}: field {f.name} is not {cls.SCHEMA[f.name]}")
        kwargs[f.name] = data[f.name]
    return cls(**kwargs)


class DropCounter:
    """Counts dropped messages by reason; thread-safe enough for Zenoh callbacks (Counter updates)."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()

    def drop(self, key: str, reason: str) -> None:
        """Record a dropped message on key."""
        self.counts[f"{key}: {reason.split(':')[0]}"] += 1

    @property
    def total(self) -> int:
        """Messages dropped so far."""
        return sum(self.counts.values())
