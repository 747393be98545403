"""Scenario schema (design.md §3, §6, §7, §9): frozen dataclasses loaded from TOML and validated at load."""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from splat.families import is_family_spec, parse_family_spec
from splat.pathloss import RadioParams
from uavrelay.limits import Airspace, HopLimits, UavLimits
from uavrelay.sampling import parse_sample_design
from uavrelay.scenario_schema import (
    UAV_NODE,
    AirspaceSpec,
    BaseSpec,
    ClockSpec,
    DeepFadeSpec,
    EventSpec,
    FadingSpec,
    LinksSpec,
    LivelinessSpec,
    MpcSpec,
    OriginSpec,
    PropagationSpec,
    ReconfigurationSpec,
    TargetSpec,
    TerrainSpec,
    UavSpec,
)
from uavrelay.schema_parse import ScenarioError, checked, internal, parse_table, to_data

__all__ = [
    "AirspaceSpec",
    "BaseSpec",
    "ClockSpec",
    "DeepFadeSpec",
    "EventSpec",
    "FadingSpec",
    "LinksSpec",
    "LivelinessSpec",
    "MpcSpec",
    "OriginSpec",
    "PropagationSpec",
    "ReconfigurationSpec",
    "Scenario",
    "ScenarioError",
    "TargetSpec",
    "TerrainSpec",
    "UavSpec",
    "load_scenario",
    "parse_scenario",
]


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; every UAV is a row of `uavs`, every event a row of `events` (sorted by time)."""

    name: str
    targets: tuple[TargetSpec, ...] = checked(min_len=1)
    uavs: tuple[UavSpec, ...] = checked(min_len=1)
    seed: int = checked(0, ge=0)
    duration_s: float = checked(300.0, gt=0.0)
    clock: ClockSpec = field(default_factory=ClockSpec)
    origin: OriginSpec = field(default_factory=OriginSpec)
    terrain: TerrainSpec = field(default_factory=TerrainSpec)
    propagation: PropagationSpec = field(default_factory=PropagationSpec)
    base: BaseSpec = field(default_factory=BaseSpec)
    airspace: AirspaceSpec = field(default_factory=AirspaceSpec)
    links: LinksSpec = field(default_factory=LinksSpec)
    mpc: MpcSpec = field(default_factory=MpcSpec)
    reconfiguration: ReconfigurationSpec = field(default_factory=ReconfigurationSpec)
    fading: FadingSpec = field(default_factory=FadingSpec)
    events: tuple[EventSpec, ...] = ()
    liveliness: LivelinessSpec = field(default_factory=LivelinessSpec)
    source: str = internal("")  # the file it was loaded from

    def node_names(self) -> list[str]:
        """Node names in the paper's order: 'base', 'uav<id>' per UAV row, then the target names."""
        return ["base", *(u.node for u in self.uavs), *(t.name for t in self.targets)]

    def target_index(self, name: str) -> int:
        """Index of a target in `targets` (0 for the first, i.e. node M+1 of the paper)."""
        for i, t in enumerate(self.targets):
            if t.name == name:
                return i
        raise KeyError(f"no target named {name!r}; targets are {[t.name for t in self.targets]}")

    def uav(self, uav_id: int) -> UavSpec:
        """The row of the UAV with this id."""
        for u in self.uavs:
            if u.id == uav_id:
                return u
        raise KeyError(f"no UAV with id {uav_id}; ids are {[u.id for u in self.uavs]}")

    def initial_uavs(self) -> tuple[UavSpec, ...]:
        """The UAVs flying from t = 0."""
        return tuple(u for u in self.uavs if u.start_t_s == 0.0)

    def radio_params(self) -> RadioParams:
        """Longley-Rice parameters for splat.pathloss."""
        p = self.propagation
        return RadioParams(
            eps=p.eps,
            sigma_s_per_m=p.sigma_s_per_m,
            n0=p.n0,
            f_mhz=p.f_mhz,
            climate=p.climate,
            pol=p.pol,
            situation_frac=p.situation_frac,
            time_frac=p.time_frac,
        )

    def to_uav_limits(self, uav_id: int) -> UavLimits:
        """A UAV's hard limits (3)–(5), with the scenario's horizontal speed set (mpc.speed_polygon)."""
        return self.uav(uav_id).to_limits(self.mpc.speed_polygon)

    def to_hop_limits(self) -> HopLimits:
        """The loss limits (dB) of a chain's hops: to the base, between UAVs, to each target."""
        return HopLimits(
            self.base.max_loss_db, self.links.uav_max_loss_db, tuple(t.max_loss_db for t in self.targets)
        )

    def slot_hold_m(self) -> float:
        """How near its "roadmap" slot a UAV holds it (m): mpc.slot_hold_m, else the lattice step; 0: never.

        Such a UAV flies to the slot without link goals (its hops hold there by construction).
        """
        if self.reconfiguration.planner != "roadmap":
            return 0.0
        hold = self.mpc.slot_hold_m
        return self.reconfiguration.roadmap_step_m if hold is None else hold

    def to_airspace(self) -> Airspace:
        """The airspace limits for the MPC."""
        return self.airspace.to_airspace()

    def to_dict(self) -> dict[str, Any]:
        """TOML-compatible data that parses back to an equal scenario."""
        data = to_data(self)
        assert isinstance(data, dict)
        return data


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file; any problem raises a one-line ScenarioError.

    Unlike parse_scenario it looks at the terrain: a .hgt/.sdf terrain must exist and, like a synthetic
    one, cover the airspace, the base, the UAVs' starts and the targets' tracks (uavrelay.coverage).
    """
    source = str(path)
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(source, "", "no such scenario file") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, "", f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(source, "", f"cannot read the scenario file: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"TOML syntax error: {exc}") from None
    return _check_coverage(parse_scenario(data, source))


def parse_scenario(data: dict[str, Any], source: str) -> Scenario:
    """Validate parsed TOML data; relative terrain paths resolve against the folder of `source`."""
    sc = parse_table(Scenario, data, "", source)
    sc = replace(sc, source=source, terrain=_resolve_terrain(sc.terrain, source))
    _check_basics(sc, source)
    uavs, events = _check_events(sc, data, source)
    sc = replace(sc, uavs=uavs, events=events)
    _check_fades(sc, source)
    return sc


def _check_coverage(sc: Scenario) -> Scenario:
    """The scenario, once its terrain is known to cover the airspace, base, UAVs and targets."""
    from uavrelay.coverage import check_terrain_covers

    check_terrain_covers(sc)
    return sc


def _resolve_terrain(terrain: TerrainSpec, source: str) -> TerrainSpec:
    """Check a synthetic or family spec, or make a terrain path absolute against the scenario's folder."""
    spec = terrain.spec
    if spec == "synthetic" or spec.startswith("synthetic:"):
        seed = spec.partition(":")[2] or "1"
        if not seed.isdigit():
            raise ScenarioError(
                source, "terrain.spec", f"expected synthetic:SEED with an integer SEED >= 0, got {spec!r}"
            )
        return terrain
    if is_family_spec(spec):
        try:
            parse_family_spec(spec)
        except ValueError as exc:
            raise ScenarioError(source, "terrain.spec", str(exc)) from None
        return terrain
    if not spec.strip():
        raise ScenarioError(
            source,
            "terrain.spec",
            'expected "synthetic[:SEED]", "family:NAME:SEED" or a .hgt/.sdf path or folder',
        )
    path = Path(spec).expanduser()
    if not path.is_absolute():
        path = Path(source).parent / path
    return replace(terrain, spec=os.path.abspath(path))  # normalised, symlinks kept, no file access


def _check_basics(sc: Scenario, source: str) -> None:
    """Cross-checks of ranges between keys, unique names, start positions, sample design."""
    a = sc.airspace
    for lo, hi in (("x_min_m", "x_max_m"), ("y_min_m", "y_max_m")):
        if not getattr(a, hi) > getattr(a, lo):
            raise ScenarioError(
                source,
                f"airspace.{hi}",
                f"expected a number > airspace.{lo} = {getattr(a, lo):g}, got {getattr(a, hi):g}",
            )
    if not sc.links.uav_max_loss_db > sc.links.uav_min_loss_db:
        raise ScenarioError(
            source,
            "links.uav_max_loss_db",
            f"expected a number > links.uav_min_loss_db = {sc.links.uav_min_loss_db:g}, "
            f"got {sc.links.uav_max_loss_db:g}",
        )
    if sc.clock.tick_s > sc.duration_s:
        raise ScenarioError(
            source,
            "clock.tick_s",
            f"expected a number <= duration_s = {sc.duration_s:g}, got {sc.clock.tick_s:g}",
        )
    try:
        parse_sample_design(sc.mpc.samples)
    except ValueError:
        raise ScenarioError(
            source,
            "mpc.samples",
            f"expected grid:N, grid:NX,NY,NZ (each >= 2) or halton:N, got {sc.mpc.samples!r}",
        ) from None
    seen_names: dict[str, int] = {}
    for i, t in enumerate(sc.targets):
        key = f"targets[{i}].name"
        if not t.name.strip() or t.name == "base" or UAV_NODE.fullmatch(t.name):
            raise ScenarioError(
                source, key, f"expected a non-empty name other than 'base' and 'uav<N>', got {t.name!r}"
            )
        if t.name in seen_names:
            raise ScenarioError(
                source, key, f"duplicate target name {t.name!r} (also targets[{seen_names[t.name]}])"
            )
        seen_names[t.name] = i
    seen_ids: dict[int, int] = {}
    for i, u in enumerate(sc.uavs):
        if u.id in seen_ids:
            raise ScenarioError(
                source, f"uavs[{i}].id", f"duplicate UAV id {u.id} (also uavs[{seen_ids[u.id]}])"
            )
        seen_ids[u.id] = i
        if u.start_enu_m[2] > a.z_max_m:
            raise ScenarioError(
                source,
                f"uavs[{i}].start_enu_m",
                f"expected z <= airspace.z_max_m = {a.z_max_m:g}, got {u.start_enu_m[2]:g}",
            )
        if u.start_t_s > sc.duration_s:
            raise ScenarioError(
                source,
                f"uavs[{i}].start_t_s",
                f"expected a time in [0, duration_s = {sc.duration_s:g}], got {u.start_t_s:g}",
            )


def _check_events(
    sc: Scenario, data: dict[str, Any], source: str
) -> tuple[tuple[UavSpec, ...], tuple[EventSpec, ...]]:
    """Check events against the UAV rows; a join sets an absent start_t_s, a late start implies a join."""
    rows = {u.id: i for i, u in enumerate(sc.uavs)}
    raw_rows = data.get("uavs", [])
    uavs = list(sc.uavs)
    seen: dict[tuple[str, int], int] = {}
    for i, ev in enumerate(sc.events):
        key = f"events[{i}]"
        if ev.t_s > sc.duration_s:
            raise ScenarioError(
                source,
                f"{key}.t_s",
                f"expected a time in [0, duration_s = {sc.duration_s:g}], got {ev.t_s:g}",
            )
        if ev.uav not in rows:
            raise ScenarioError(
                source,
                f"{key}.uav",
                f"expected the id of a UAV in uavs ({', '.join(map(str, rows))}), got {ev.uav}",
            )
        if (ev.kind, ev.uav) in seen:
            raise ScenarioError(
                source,
                key,
                f"duplicate {ev.kind} event for UAV {ev.uav} (also events[{seen[ev.kind, ev.uav]}])",
            )
        seen[ev.kind, ev.uav] = i
        r = rows[ev.uav]
        if ev.kind == "uav_joins":
            if ev.t_s <= 0.0:
                raise ScenarioError(
                    source,
                    f"{key}.t_s",
                    "expected a time > 0 (a UAV flying from the start needs no join event)",
                )
            if "start_t_s" not in raw_rows[r]:
                uavs[r] = replace(uavs[r], start_t_s=ev.t_s)
            elif uavs[r].start_t_s != ev.t_s:
                raise ScenarioError(
                    source,
                    f"{key}.t_s",
                    f"expected uavs[{r}].start_t_s = {uavs[r].start_t_s:g} (UAV {ev.uav} joins then), "
                    f"got {ev.t_s:g}; make them equal or omit start_t_s",
                )
    events = list(sc.events)
    for u in uavs:
        if u.start_t_s > 0.0 and ("uav_joins", u.id) not in seen:
            events.append(EventSpec(kind="uav_joins", t_s=u.start_t_s, uav=u.id))
    for i, ev in enumerate(sc.events):
        start = uavs[rows[ev.uav]].start_t_s
        if ev.kind == "uav_lost" and not ev.t_s > start:
            raise ScenarioError(
                source,
                f"events[{i}].t_s",
                f"expected a time > {start:g} (UAV {ev.uav}'s start), got {ev.t_s:g}",
            )
    if not any(u.start_t_s == 0.0 for u in uavs):
        raise ScenarioError(source, "uavs", "expected at least one UAV with start_t_s = 0")
    return tuple(uavs), tuple(sorted(events, key=lambda e: e.t_s))


def _check_fades(sc: Scenario, source: str) -> None:
    """Deep fades start within the run, on a link between two different known nodes, one of them a UAV."""
    nodes = sc.node_names()
    for i, fade in enumerate(sc.fading.deep_fades):
        key = f"fading.deep_fades[{i}]"
        if fade.t_s >= sc.duration_s:
            raise ScenarioError(
                source,
                f"{key}.t_s",
                f"expected a time in [0, duration_s = {sc.duration_s:g}), got {fade.t_s:g}",
            )
        a, b = fade.link
        if a not in nodes or b not in nodes or a == b or not (UAV_NODE.fullmatch(a) or UAV_NODE.fullmatch(b)):
            raise ScenarioError(
                source,
                f"{key}.link",
                f"expected two different nodes of {', '.join(nodes)} (one a UAV), got [{a!r}, {b!r}]",
            )
