"""Scenario tables: frozen dataclasses with their defaults and limits (design.md §9 values as defaults)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from uavrelay.limits import Airspace, UavLimits
from uavrelay.schema_parse import checked

Vec3 = tuple[float, float, float]
UAV_NODE = re.compile(r"uav\d+")  # node name of a UAV


# --- the tables of a scenario file (design.md §9 values as defaults) ---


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
    """Propagation backend and Longley-Rice parameters (design.md §6, SPLAT!'s defaults)."""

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
    # no pull within this of the slot (each axis); absent: 25 m, and 2 m under the "roadmap" planner (its
    # hops hold at the lattice point: over rugged terrain a loss varies by tens of dB within 25 m)
    slot_radius_m: float | None = checked(None, ge=0.0)
    # "roadmap": within this of its slot a UAV flies to it without link goals (the slot's hops hold by
    # construction); absent: the roadmap's lattice step; 0: never
    slot_hold_m: float | None = checked(None, ge=0.0)
    # "roadmap": a routed UAV beyond slot_hold_m with a broken hop drops its link goals and flies to its
    # slot until within slot_hold_m (agents/homing.py): "relays" counts its hops to the base and to UAVs
    # at their slots, "timed" those and its target's hop once broken slot_home_target_s in a row, "all"
    # all three at once, "off" none
    slot_home: str = checked("timed", choices=("off", "relays", "timed", "all"))
    slot_home_db: float = checked(1.5, ge=0.0)  # ... a hop read (model) over its limit less this (dB)
    slot_home_target_s: float = checked(20.0, ge=0.0)  # "timed": the target's hop broken this long (s)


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
    planner: str = checked("chains", choices=("maxflow", "chains", "roadmap"))  # docs/planner.md
    lookahead_s: float = checked(60.0, ge=0.0)  # "chains": plan for a moving target's position this far on
    service_goal: float = checked(0.9, gt=0.0, le=1.0)  # "chains": a chain's P(hold) counted as a goal met
    max_relays: int = checked(4, ge=1)  # "chains": most relays in one target's chain
    trunk_max: int = checked(2, ge=0)  # "chains": most relays of a trunk the targets' chains share (0: none)
    admit_ticks: int = checked(1, ge=0)  # "chains": a new chain is routed after so many good ticks in a row
    admit_p: float = checked(0.6, ge=0.0, le=1.0)  # "chains": ... and once the model gives it P ≥ this
    roadmap_step_m: float = checked(300.0, gt=0.0, le=400.0)  # "roadmap": the candidate lattice's x, y step
    roadmap_margin_sigma: float = checked(2.0, ge=0.0)  # "roadmap": every hop holds at this many σ
    roadmap_wide_sigma: float = checked(0.0, ge=0.0)  # "roadmap": chains holding this many σ first (0: off)
    roadmap_redundancy: bool = True  # "roadmap": UAVs left over fly second, disjoint chains
    roadmap_refine: bool = True  # "roadmap": new slots moved off the lattice to widen their hops' margins
    roadmap_spare_slots: bool = True  # "roadmap": with a target unplanned, spares wait near the relays
    roadmap_future_waits: bool = True  # "roadmap": no extension point: spares wait on the next chain
    # "roadmap": every target planned: spares wait by the relays no second chain is near (else stand by)
    roadmap_spare_cover: bool = True
    roadmap_near_chains: bool = True  # "roadmap": a re-planned chain runs near its previous relays
    # "roadmap": a routed chain that still holds is kept against one saving at most this many UAVs per
    # relay it flies to (0: off; ground_station.roadmap_plan rule 2)
    roadmap_flown_cost: float = checked(1.0, ge=0.0)
    roadmap_braids: int = checked(2, ge=0)  # "roadmap": most braids (routes via UAVs at slots) a target
    roadmap_braid_sigma: float = checked(1.0, ge=0.0)  # "roadmap": a braid's hops hold this many σ
    # "roadmap": a moving target's hops hold at points this far apart on its track (0: its two ends)
    roadmap_track_step_m: float = checked(40.0, ge=0.0)
    roadmap_ready_assign: bool = True  # "roadmap": slots → UAVs by when each chain is complete
    # "roadmap": a target hop holds both ways (false: UAV → target only, the world's and the MPC's
    # direction; docs/planner.md item 28 measures it worse)
    roadmap_target_two_way: bool = True
    # "roadmap": a primary chain takes at most k_l + 1 relays, k_l counted as the bound counts it (the
    # world's direction), where the both-ways hop set allows (docs/planner.md item 29)
    roadmap_relays_within_bound: bool = True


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
