"""Scenario tables (frozen dataclasses with their defaults and limits) and the validating TOML reader."""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any, TypeVar

from agents.problem import Airspace, UavLimits

T = TypeVar("T")
Vec3 = tuple[float, float, float]
UAV_NODE = re.compile(r"uav\d+")  # node name of a UAV


class ScenarioError(ValueError):
    """A scenario that cannot be used: one line naming the file, the dotted key and what was expected."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        text = f"{source}: {key}: {message}" if key else f"{source}: {message}"
        super().__init__(" ".join(text.split()))


@dataclass(frozen=True)
class Check:
    """Range and choice limits of a field; for tuples they apply to every element."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None
    min_len: int = 0

    def describe(self, noun: str) -> str:
        """What a valid value looks like, e.g. 'a number > 0' or 'an integer in [1, 7]'."""
        if self.choices is not None:
            return "one of " + ", ".join(show(c) for c in self.choices)
        lo = (
            f"[{_num(self.ge)}"
            if self.ge is not None
            else f"({_num(self.gt)}"
            if self.gt is not None
            else None
        )
        hi = (
            f"{_num(self.le)}]"
            if self.le is not None
            else f"{_num(self.lt)})"
            if self.lt is not None
            else None
        )
        if lo and hi:
            return f"{noun} in {lo}, {hi}"
        if lo:
            return f"{noun} {'>=' if self.ge is not None else '>'} {lo[1:]}"
        if hi:
            return f"{noun} {'<=' if self.le is not None else '<'} {hi[:-1]}"
        return noun

    def accepts(self, value: Any) -> bool:
        """Whether a (type-checked) scalar value is within the limits."""
        if self.choices is not None:
            return value in self.choices
        return not (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )


NO_CHECK = Check()


def checked(
    default: Any = MISSING,
    *,
    factory: Any = MISSING,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[Any, ...] | None = None,
    min_len: int = 0,
) -> Any:
    """A dataclass field with its default (the one place defaults live) and its validation limits."""
    meta = {"check": Check(gt, ge, lt, le, choices, min_len)}
    if factory is not MISSING:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def internal(default: Any) -> Any:
    """A field set by the loader, not by the file (not an allowed key, not compared, not written back)."""
    return field(default=default, compare=False, metadata={"internal": True})


def _num(v: float | None) -> str:
    """A limit printed without a needless '.0'."""
    return str(int(v)) if v is not None and float(v).is_integer() else str(v)


def show(value: Any, limit: int = 60) -> str:
    """A short one-line rendering of a value found in a file."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = (
        f'"{value}"' if isinstance(value, str) else _num(value) if isinstance(value, float) else repr(value)
    )
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _noun(tp: Any) -> str:
    """A type as the user sees it in a TOML file."""
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    return "a value"


_PLURAL = {float: "numbers", int: "integers", str: "strings", bool: "booleans"}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _scalar(tp: Any, value: Any, key: str, source: str, check: Check) -> Any:
    """Type-check and range-check one scalar; ints are accepted where numbers are expected."""
    expected = check.describe(_noun(tp))
    if tp is float:
        ok = _is_number(value) and math.isfinite(value)
        result: Any = float(value) if ok else None
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        result = value
    else:
        ok = isinstance(value, tp)
        result = value
    if not ok or not check.accepts(result):
        raise ScenarioError(source, key, f"expected {expected}, got {show(value)}")
    return result


def _optional_inner(tp: Any) -> Any | None:
    """X for `X | None`, else None."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return None


def parse_value(tp: Any, value: Any, key: str, source: str, check: Check = NO_CHECK) -> Any:
    """Convert and validate one TOML value against a field type (scalar, tuple, table or array of tables)."""
    inner = _optional_inner(tp)
    if inner is not None:
        return parse_value(inner, value, key, source, check)
    if dataclasses.is_dataclass(tp):
        return parse_table(typing.cast(type, tp), value, key, source)
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        variadic = len(args) == 2 and args[1] is Ellipsis
        elem = args[0]
        if dataclasses.is_dataclass(elem):
            what = "an array of tables"
        else:
            what = f"a list of {'' if variadic else f'{len(args)} '}{_PLURAL.get(elem, 'values')}"
        if check.min_len and variadic:
            what += f" (at least {check.min_len})"
        if not isinstance(value, list) or (not variadic and len(value) != len(args)):
            raise ScenarioError(source, key, f"expected {what}, got {show(value)}")
        if len(value) < check.min_len:
            raise ScenarioError(source, key, f"expected {what}, got {len(value)}")
        return tuple(parse_value(elem, v, f"{key}[{i}]", source, check) for i, v in enumerate(value))
    return _scalar(tp, value, key, source, check)


def parse_table(cls: type[T], data: Any, key: str, source: str) -> T:
    """Build a frozen dataclass from a TOML table: unknown keys, missing keys and bad values are errors."""
    where = key or "(top level)"
    if not isinstance(data, dict):
        raise ScenarioError(source, where, f"expected a table, got {show(data)}")
    hints = typing.get_type_hints(cls)
    allowed = {f.name: f for f in dataclasses.fields(typing.cast(Any, cls)) if not f.metadata.get("internal")}
    for name in data:
        if name not in allowed:
            close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                source,
                f"{key}.{name}" if key else name,
                f"unknown key{hint}; expected one of: {', '.join(allowed)}",
            )
    kwargs: dict[str, Any] = {}
    for name, f in allowed.items():
        sub = f"{key}.{name}" if key else name
        check = f.metadata.get("check", NO_CHECK)
        if name not in data:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ScenarioError(source, sub, f"missing key; expected {_expected(hints[name], check)}")
            continue
        kwargs[name] = parse_value(hints[name], data[name], sub, source, check)
    return cls(**kwargs)


def _expected(tp: Any, check: Check) -> str:
    """Short description of what a missing key should hold."""
    if dataclasses.is_dataclass(tp):
        return "a table"
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if dataclasses.is_dataclass(args[0]):
            return "an array of tables"
        count = "" if args[-1] is Ellipsis else f"{len(args)} "
        return f"a list of {count}{_PLURAL.get(args[0], 'values')}"
    return check.describe(_noun(tp))


def to_data(obj: Any) -> Any:
    """A dataclass tree as TOML-compatible data (tuples as lists, None omitted, loader fields skipped)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_data(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not f.metadata.get("internal") and getattr(obj, f.name) is not None
        }
    if isinstance(obj, tuple):
        return [to_data(v) for v in obj]
    return obj


# --- the tables of a scenario file (DESIGN.md §9 values as defaults) ---


@dataclass(frozen=True)
class ClockSpec:
    """Simulation clock: lockstep (waits for every live agent, with a deadline) or realtime (scaled)."""

    mode: str = checked("lockstep", choices=("lockstep", "realtime"))
    speed: float = checked(1.0, ge=0.0)  # realtime factor (wall seconds per simulated second = 1/speed)
    tick_s: float = checked(1.0, gt=0.0)  # sample period T_S
    lockstep_deadline_s: float = checked(5.0, gt=0.0)  # wall time the world waits for late agents


@dataclass(frozen=True)
class OriginSpec:
    """Geodetic origin of the ENU frame (degrees north, degrees east)."""

    lat_deg: float = checked(63.40, gt=-90.0, lt=90.0)
    lon_deg: float = checked(10.40, ge=-180.0, le=180.0)


@dataclass(frozen=True)
class TerrainSpec:
    """Terrain: 'synthetic[:SEED]', 'family:NAME:SEED' (splat.families) or a .hgt/.sdf file or tile folder."""

    spec: str = "synthetic:1"
    ppd: int = checked(1200, choices=(1200, 3600))  # posts per degree of a synthetic or family terrain


@dataclass(frozen=True)
class PropagationSpec:
    """Propagation backend and Longley-Rice parameters (DESIGN.md §6, SPLAT!'s defaults)."""

    backend: str = checked("itm", choices=("itm", "splat"))
    profile: str = checked("splat", choices=("splat", "full"))
    f_mhz: float = checked(2400.0, ge=20.0, le=20000.0)
    eps: float = checked(15.0, ge=1.0)
    sigma_s_per_m: float = checked(0.005, gt=0.0)
    n0: float = checked(301.0, ge=250.0, le=400.0)
    climate: int = checked(5, ge=1, le=7)
    pol: int = checked(1, choices=(0, 1))  # 0 horizontal, 1 vertical
    situation_frac: float = checked(0.5, gt=0.0, lt=1.0)
    time_frac: float = checked(0.5, gt=0.0, lt=1.0)


@dataclass(frozen=True)
class BaseSpec:
    """The base station (node 0) and the path-loss limit of UAV–base links."""

    pos_enu_m: Vec3 = (6000.0, 1000.0, 150.0)
    max_loss_db: float = checked(110.0, gt=0.0)


@dataclass(frozen=True)
class TargetSpec:
    """A target: start, constant velocity, position report period (0 = continuous), loss limit."""

    name: str
    start_enu_m: Vec3
    max_loss_db: float = checked(gt=0.0)
    velocity_enu_mps: Vec3 = (0.0, 0.0, 0.0)
    report_period_s: float = checked(0.0, ge=0.0)


@dataclass(frozen=True)
class UavSpec:
    """One UAV: id, hard limits (3)–(5), start position and start time (0 = from the beginning)."""

    id: int = checked(ge=1)
    s_bar_mps: float = checked(gt=0.0)
    vz_bar_mps: float = checked(gt=0.0)
    start_enu_m: tuple[float, float, float] = checked()
    accel_mps2: tuple[float, float, float] = checked((1.0, 1.0, 1.0), gt=0.0)
    start_t_s: float = checked(0.0, ge=0.0)

    @property
    def node(self) -> str:
        """Node name of this UAV ('uav<id>')."""
        return f"uav{self.id}"

    def to_limits(self, speed_polygon: str) -> UavLimits:
        """The UAV's hard limits for the MPC, with this horizontal speed set ("square" | "octagon")."""
        return UavLimits(
            self.s_bar_mps, self.vz_bar_mps, accel_mps2=self.accel_mps2, octagon=speed_polygon == "octagon"
        )


@dataclass(frozen=True)
class AirspaceSpec:
    """Airspace box (x, y), ceiling z̄ and safety height Δh above terrain (6), metres."""

    x_min_m: float = 500.0
    x_max_m: float = 5800.0
    y_min_m: float = 1250.0
    y_max_m: float = 5500.0
    z_max_m: float = 600.0
    clearance_m: float = checked(100.0, ge=0.0)

    def to_airspace(self) -> Airspace:
        """The airspace limits for the MPC."""
        return Airspace(
            self.x_min_m, self.x_max_m, self.y_min_m, self.y_max_m, self.z_max_m, self.clearance_m
        )


@dataclass(frozen=True)
class LinksSpec:
    """UAV–UAV path-loss band: the lower bound keeps UAVs apart, the upper keeps them connected (dB)."""

    uav_min_loss_db: float = checked(85.0, ge=0.0)
    uav_max_loss_db: float = checked(105.0, gt=0.0)


@dataclass(frozen=True)
class MpcSpec:
    """MPC settings: horizon N, plane sample design, UAV–UAV lower-bound plane and slack bound, α override."""

    horizon: int = checked(10, ge=1)
    speed_polygon: str = checked("octagon", choices=("square", "octagon"))  # horizontal speed set (3)
    samples: str = "halton:12"
    min_loss_plane: str = checked("lower", choices=("lower", "upper"))
    lower_slack_max_db: float = checked(20.0, ge=0.0)
    alpha: float | None = checked(None, gt=0.0)  # absent: 0.1 / v_max² per UAV (paper)
    paths: str = checked("all", choices=("all", "best"))  # links kept: all paths of Ψ, or each target's best
    link_margin_db: float = checked(3.0, ge=0.0)  # plan this far below each loss limit (a fading margin)
    standby: bool = True  # a UAV outside every path waits inside the weakest chain (agents/standby.py)
    slot_weight: float = checked(0.02, ge=0.0)  # pull (cost per m) to the planned slot ("chains" planner)
    slot_radius_m: float = checked(25.0, ge=0.0)  # no pull within this of the slot (each axis)


@dataclass(frozen=True)
class ReconfigurationSpec:
    """Topology reconfiguration: period, switch threshold ε, capacity margin ε_c, re-plan on fades."""

    period_s: float = checked(60.0, gt=0.0)
    epsilon: float = checked(1.0, ge=0.0)
    epsilon_c: float = checked(1.0, ge=0.0)
    fade_trigger: bool = True
    fade_margin_db: float = checked(6.0, ge=0.0)  # a fade: measured − predicted above this (4σ of shadowing)
    idle_check_s: float = checked(5.0, gt=0.0)  # how often to test whether an idle UAV now adds flow
    capacity_rule: str = checked("limits", choices=("paper", "limits", "margin"))  # ground_station.capacity
    margin_offset_db: float = checked(40.0, gt=0.0)  # the "margin" rule's B: h = limit − r + B − loss
    reserve_db: float = checked(0.0, ge=0.0)  # r: within its limit when loss ≤ limit − r (2 with "margin")
    planner: str = checked("chains", choices=("maxflow", "chains"))  # ground_station.planner; or the paper
    lookahead_s: float = checked(60.0, ge=0.0)  # "chains": plan for a moving target's position this far on
    service_goal: float = checked(0.9, gt=0.0, le=1.0)  # "chains": a chain's P(hold) counted as a goal met
    max_relays: int = checked(4, ge=1)  # "chains": most relays in one target's chain
    trunk_max: int = checked(2, ge=0)  # "chains": most relays of a trunk the targets' chains share (0: none)
    admit_ticks: int = checked(1, ge=0)  # "chains": a new chain is routed after so many good ticks in a row
    admit_p: float = checked(0.6, ge=0.0, le=1.0)  # "chains": ... and once the model gives it P ≥ this


@dataclass(frozen=True)
class DeepFadeSpec:
    """A scheduled deep fade: extra loss depth_db on one link from t_s for duration_s."""

    t_s: float = checked(ge=0.0)
    duration_s: float = checked(gt=0.0)
    link: tuple[str, str] = checked()
    depth_db: float = checked(gt=0.0)


@dataclass(frozen=True)
class FadingSpec:
    """Link fading: seeded log-normal shadowing per link (time-correlated) and scheduled deep fades."""

    shadowing_sigma_db: float = checked(2.0, ge=0.0)
    correlation_time_s: float = checked(20.0, gt=0.0)
    deep_fades: tuple[DeepFadeSpec, ...] = ()


@dataclass(frozen=True)
class EventSpec:
    """A scheduled event: a UAV is lost, or a UAV joins, at t_s."""

    kind: str = checked(choices=("uav_lost", "uav_joins"))
    t_s: float = checked(ge=0.0)
    uav: int = checked(ge=1)


@dataclass(frozen=True)
class LivelinessSpec:
    """Liveliness of agents: the lease after which a silent agent is declared lost."""

    lease_s: float = checked(1.0, gt=0.0)
