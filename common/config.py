"""Mission configuration: frozen dataclasses with their defaults, loaded from TOML once.

``load_config(path, overrides)`` reads an optional TOML file whose tables mirror the dataclasses
(``[sim]``, ``[drone]``, ``[control]``, ...), applies dotted overrides (``{"sim.lockstep": False}``)
and validates every value against its type and allowed range. A bad value raises ``ConfigError``
naming the field. Nothing below a process's ``__main__`` reads files or argv.
"""

from __future__ import annotations

import json
import math
import tomllib
import typing
from dataclasses import dataclass, field, is_dataclass
from pathlib import Path
from typing import Any

from common.checked import ConfigError as ConfigError  # re-exported: callers take these here
from common.checked import build as build
from common.checked import number as number
from common.keys import valid_name
from common.separation import RADIUS_Z_M


def _num(default: float, lo: float, hi: float) -> Any:
    return field(default=default, metadata={"range": (lo, hi)})


@dataclass(frozen=True)
class SimConfig:
    """The world's clock and lockstep protocol."""

    physics_hz: int = _num(240, 60, 2000)
    steps_per_frame: int = _num(5, 1, 50)  # physics steps per control frame (240/5 = 48 Hz)
    lockstep: bool = True
    realtime_factor: float = _num(1.0, 0.01, 1000.0)  # real-time mode only: sim s per wall s
    cmd_timeout_s: float = _num(0.5, 0.001, 60.0)  # wall-clock bound on waiting for a command
    stale_frames: int = _num(2, 0, 100)  # frames without a command before the failsafe
    paced_stale_s: float = _num(0.5, 0.0, 10.0)  # real-time mode: the same bound, in sim s
    startup_timeout_s: float = _num(30.0, 0.0, 600.0)  # wall s the world waits for its agents
    max_sim_time_s: float = _num(3600.0, 0.1, 1e6)
    failsafe_hold_s: float = _num(2.0, 0.0, 60.0)  # sim s of hover before the failsafe descends
    failsafe_descent_mps: float = _num(0.3, 0.05, 2.0)

    @property
    def frame_hz(self) -> float:
        return self.physics_hz / self.steps_per_frame

    @property
    def failsafe_after(self) -> int:
        """Frames a drone flies on its last command (``world.node``) before the failsafe: in
        real-time mode, where commands come late by the machine's load, at least
        ``paced_stale_s``."""
        if self.lockstep:
            return self.stale_frames
        return max(self.stale_frames, round(self.paced_stale_s * self.frame_hz))


@dataclass(frozen=True)
class DroneParams:
    """A Crazyflie 2.x-class quadrotor in X configuration (SI units, RPM for rotor speed)."""

    mass_kg: float = _num(0.027, 0.001, 100.0)
    arm_m: float = _num(0.0397, 0.001, 10.0)  # centre to rotor axis
    ixx: float = _num(1.4e-5, 1e-9, 100.0)  # kg m^2
    iyy: float = _num(1.4e-5, 1e-9, 100.0)
    izz: float = _num(2.17e-5, 1e-9, 100.0)
    kf: float = _num(3.16e-10, 1e-15, 1.0)  # N / RPM^2
    km: float = _num(7.94e-12, 1e-17, 1.0)  # N m / RPM^2
    thrust_to_weight: float = _num(2.25, 1.05, 10.0)
    radius_m: float = _num(0.06, 0.005, 5.0)  # collision radius of the body
    height_m: float = _num(0.025, 0.001, 5.0)  # collision height of the body
    gravity: float = _num(9.8, 0.1, 100.0)  # m/s^2

    @property
    def max_rpm(self) -> float:
        return math.sqrt(self.thrust_to_weight * self.mass_kg * self.gravity / (4 * self.kf))

    @property
    def hover_rpm(self) -> float:
        return math.sqrt(self.mass_kg * self.gravity / (4 * self.kf))


@dataclass(frozen=True)
class ControlConfig:
    """Gains [1/s, 1/s^2] and limits of the cascaded flight controller (``common.control``)."""

    pos_gain: float = _num(3.0, 0.0, 100.0)  # velocity setpoint per metre of position error
    vel_gain: float = _num(8.0, 0.0, 100.0)  # acceleration per m/s of velocity error
    vel_int_gain: float = _num(2.0, 0.0, 100.0)
    vel_int_limit: float = _num(2.0, 0.0, 100.0)  # m/s^2 the integrator may contribute
    att_natural_hz: float = _num(4.0, 0.1, 50.0)  # attitude loop natural frequency [Hz]
    att_damping: float = _num(0.8, 0.1, 5.0)
    yaw_natural_hz: float = _num(1.0, 0.05, 50.0)
    max_speed_mps: float = _num(3.0, 0.1, 50.0)  # horizontal
    max_climb_mps: float = _num(2.0, 0.05, 20.0)
    max_descent_mps: float = _num(0.6, 0.05, 20.0)
    max_accel_mps2: float = _num(8.0, 0.1, 50.0)  # horizontal, also bounded by max tilt
    max_tilt_deg: float = _num(40.0, 1.0, 80.0)


@dataclass(frozen=True)
class FlightConfig:
    """How an agent flies a simple mission: take off, go to a target, hold, land."""

    cruise_speed_mps: float = _num(1.0, 0.05, 20.0)
    cruise_accel_mps2: float = _num(1.0, 0.05, 20.0)
    arrive_radius_m: float = _num(0.1, 0.01, 10.0)
    hold_s: float = _num(2.0, 0.0, 1e6)
    time_limit_s: float = _num(60.0, 1.0, 1e6)  # sim s before the agent gives up
    landed_height_m: float = _num(0.005, 0.0, 1.0)  # above resting height: touched down
    world_timeout_s: float = _num(10.0, 0.1, 600.0)  # wall s without state before giving up


@dataclass(frozen=True)
class ForestConfig:
    """The scenario's area and forest (world frame: x east, y north, origin at a corner)."""

    width_m: float = _num(30.0, 2.0, 1000.0)
    height_m: float = _num(30.0, 2.0, 1000.0)
    trees: int = _num(200, 0, 100_000)
    radius_min_m: float = _num(0.15, 0.01, 5.0)
    radius_max_m: float = _num(0.35, 0.01, 5.0)
    tree_height_m: float = _num(8.0, 0.5, 100.0)
    min_spacing_m: float = _num(1.0, 0.0, 50.0)  # free gap between trunk surfaces
    launch_clearance_m: float = _num(3.0, 0.0, 100.0)  # no trunks this close to the base
    persons: int = _num(1, 0, 100)
    person_clearance_m: float = _num(0.8, 0.3, 1.3)  # from every trunk surface
    person_spacing_m: float = _num(3.0, 0.0, 100.0)  # between persons
    person_x_m: float = _num(-1.0, -1.0, 1000.0)  # the first person here (-1: at random) ...
    person_y_m: float = _num(-1.0, -1.0, 1000.0)  # ... with no trunk within the clearance
    enclose_first_person: bool = False  # a ring of trunks no drone fits through around it

    def __post_init__(self) -> None:
        if self.radius_min_m > self.radius_max_m:
            raise ConfigError(f"radius_min_m: {self.radius_min_m} is larger than "
                              f"radius_max_m {self.radius_max_m}")


@dataclass(frozen=True)
class SensorConfig:
    """The onboard sensors. The lidar is a stabilised horizontal scanner: beam i points at
    ``-fov/2 + i * fov/(beams-1)`` (or ``i * 360/beams`` for a full circle) from body x, in the
    horizontal plane. The person detector looks straight down in a cone."""

    lidar_beams: int = _num(180, 1, 4096)
    lidar_fov_deg: float = _num(360.0, 1.0, 360.0)
    lidar_range_m: float = _num(8.0, 0.1, 100.0)
    lidar_noise_m: float = _num(0.01, 0.0, 1.0)  # standard deviation of each range
    lidar_hz: float = _num(10.0, 0.1, 48.0)
    detector_half_angle_deg: float = _num(45.0, 1.0, 89.0)
    detector_range_m: float = _num(8.0, 0.1, 100.0)
    detector_noise_m: float = _num(0.05, 0.0, 5.0)  # standard deviation per axis
    detector_hz: float = _num(5.0, 0.1, 48.0)

    def footprint_m(self, altitude: float) -> float:
        """Radius [m] of the ground the person detector sees from ``altitude`` [m]: inside its
        cone and its range (0 from the ground or from the range's height up)."""
        if altitude <= 0 or altitude >= self.detector_range_m:
            return 0.0
        return min(altitude * math.tan(math.radians(self.detector_half_angle_deg)),
                   math.sqrt(self.detector_range_m ** 2 - altitude ** 2))


@dataclass(frozen=True)
class MapConfig:
    """The shared occupancy grid: log-odds from hit and miss counts, clamped."""

    resolution_m: float = _num(0.1, 0.01, 5.0)
    log_odds_hit: float = _num(0.85, 0.01, 10.0)
    log_odds_miss: float = _num(-0.4, -10.0, -0.01)
    log_odds_min: float = _num(-4.0, -100.0, 0.0)
    log_odds_max: float = _num(4.0, 0.0, 100.0)
    occupied_above: float = _num(0.6, 0.0, 100.0)  # log-odds above which a cell is occupied
    free_below: float = _num(-0.6, -100.0, 0.0)  # log-odds below which a cell is free
    update_hz: float = _num(5.0, 0.1, 100.0)  # at most this many map updates per second
    max_report_points: int = _num(4096, 1, 1_000_000)


@dataclass(frozen=True)
class PlanningConfig:
    """RRT* on the inflated map, and how the path is followed."""

    inflation_m: float = _num(0.25, 0.0, 10.0)  # drone radius (0.15 m with rotors) + margin
    slack_m: float = _num(0.1, 0.0, 10.0)  # paths are planned this much further out than checked
    step_m: float = _num(3.0, 0.05, 100.0)  # steering radius
    goal_bias: float = _num(0.05, 0.0, 1.0)
    goal_check_every: int = _num(10, 1, 1_000_000)  # iterations between goal connections
    max_iterations: int = _num(20_000, 1, 10_000_000)
    improve_s: float = _num(0.03, 0.0, 600.0)  # keep improving this long after a solution
    time_budget_s: float = _num(2.0, 0.001, 600.0)  # wall-clock cap of one planning call
    slice_padding_m: float = _num(3.0, 0.0, 1000.0)  # local map: start-goal box + this
    shortcut: bool = True  # straighten the path by line of sight afterwards
    lookahead_m: float = _num(0.6, 0.05, 50.0)
    waypoint_spacing_m: float = _num(0.25, 0.01, 10.0)
    goal_shift_m: float = _num(1.5, 0.0, 50.0)  # a blocked goal moves to free ground this near
    hidden_m: float = _num(0.15, 0.0, 10.0)  # goals keep this much more room: a trunk seen
    # from one side reaches further than its mapped skin (its widest radius, 0.35 m, pushed
    # goals of dense forests into pockets between trunks that later closed)
    shadow_m: float = _num(0.7, 0.0, 10.0)  # unknown ground this near a mapped obstacle may be
    # more of it (a trunk's widest diameter): goals stay out of it where they can (0: no such)
    max_attempts: int = _num(5, 1, 1000)  # failed replans before a goal is unreachable
    seed: int = _num(-1, -1, 2**32 - 1)  # of the planners' streams alone (-1: the mission's)


ALLOCATORS = ("balanced", "bfs")


@dataclass(frozen=True)
class CoverageConfig:
    """The cooperative scan: the coverage grid, the scouts' altitudes and speed, the allocator.

    Scout i (from 0) flies at ``altitude_m + i * altitude_step_m``; over a cell's centre its
    person detector must see the whole cell (checked in ``MissionConfig``)."""

    cell_m: float = _num(3.0, 0.5, 100.0)  # side of a coverage cell
    altitude_m: float = _num(3.0, 0.3, 100.0)  # the lowest scout's altitude
    altitude_step_m: float = _num(0.5, 0.1, 10.0)  # between the scouts' altitudes
    speed_mps: float = _num(2.0, 0.05, 20.0)  # cruise speed while scanning
    accel_mps2: float = _num(3.0, 0.05, 20.0)
    allocator: str = field(default="balanced", metadata={"choices": ALLOCATORS})
    time_limit_s: float = _num(600.0, 1.0, 1e6)  # sim s until the mission ends incomplete


@dataclass(frozen=True)
class RescueConfig:
    """Finding persons and bringing them relief."""

    merge_radius_m: float = _num(1.0, 0.05, 10.0)  # reports this near are one person
    speed_mps: float = _num(2.0, 0.05, 20.0)  # the rescue drone's cruise speed
    accel_mps2: float = _num(2.0, 0.05, 20.0)
    arrive_radius_m: float = _num(0.5, 0.05, 5.0)  # horizontal, over the person
    delivery_height_m: float = _num(1.0, 0.3, 10.0)  # the package is released this high
    settle_s: float = _num(1.0, 0.0, 60.0)  # hover at the delivery height before the drop


@dataclass(frozen=True)
class MissionConfig:
    """Everything one mission is configured with."""

    name: str = "default"
    drones: int = _num(3, 1, 64)  # scouts
    rescuers: int = _num(1, 0, 16)  # rescue drones, waiting at the base
    seed: int = _num(0, 0, 2**32 - 1)
    sim: SimConfig = field(default_factory=SimConfig)
    drone: DroneParams = field(default_factory=DroneParams)
    control: ControlConfig = field(default_factory=ControlConfig)
    flight: FlightConfig = field(default_factory=FlightConfig)
    forest: ForestConfig = field(default_factory=ForestConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    map: MapConfig = field(default_factory=MapConfig)
    planning: PlanningConfig = field(default_factory=PlanningConfig)
    coverage: CoverageConfig = field(default_factory=CoverageConfig)
    rescue: RescueConfig = field(default_factory=RescueConfig)

    def __post_init__(self) -> None:
        if not valid_name(self.name):
            raise ConfigError(f"name: {self.name!r} must be 1-64 letters, digits, '_' or '-'")
        c = self.coverage
        # the footprint grows with the altitude up to the range, then shrinks: the scouts'
        # least is the lowest's or the highest's
        for field_name, altitude in (("coverage.altitude_m", self.altitude(0)),
                                     ("coverage.altitude_step_m", self.altitude(self.drones - 1))):
            footprint = self.sensors.footprint_m(altitude)
            if footprint < c.cell_m / math.sqrt(2):
                raise ConfigError(
                    f"{field_name}: at {altitude} m the detector sees {footprint:.2f} m "
                    f"around the scout, less than half a {c.cell_m} m cell's diagonal; change "
                    "the scouts' altitudes, widen sensors.detector_half_angle_deg, lengthen "
                    "sensors.detector_range_m or make coverage.cell_m smaller")
        if len(self.all_drone_ids) > 1 and c.altitude_step_m <= RADIUS_Z_M:
            raise ConfigError(
                f"coverage.altitude_step_m: {c.altitude_step_m} m between the drones' altitudes "
                f"is not more than the {RADIUS_Z_M} m they keep clear of each other vertically: "
                "cruising drones keep apart by their altitudes (agents/airspace.py)")
        top = self.altitude(len(self.all_drone_ids) - 1)
        if top >= self.forest.tree_height_m:
            raise ConfigError(
                f"coverage.altitude_step_m: the highest of the {len(self.all_drone_ids)} drones "
                f"would fly at {top:g} m, not below the {self.forest.tree_height_m:g} m trunks "
                "(forest.tree_height_m): its horizontal lidar would see no trunk and clear them "
                "from the shared map; make the steps or coverage.altitude_m smaller, fly fewer "
                "drones or raise forest.tree_height_m")

    def altitude(self, index: int) -> float:
        """Flight altitude [m] of drone ``index`` (0-based, in ``all_drone_ids`` order): unique
        per drone."""
        return self.coverage.altitude_m + index * self.coverage.altitude_step_m

    def pass_radius(self, altitude: float) -> float:
        """How near [m] a scout at ``altitude`` must pass a cell's centre for its detector to
        see the whole cell: footprint radius minus half the cell's diagonal, at most 1 m."""
        footprint = self.sensors.footprint_m(altitude)
        return max(0.0, min(1.0, footprint - self.coverage.cell_m / math.sqrt(2)))

    @property
    def drone_ids(self) -> tuple[str, ...]:
        """The scouts."""
        return tuple(f"d{i + 1}" for i in range(self.drones))

    @property
    def rescuer_ids(self) -> tuple[str, ...]:
        return tuple(f"r{i + 1}" for i in range(self.rescuers))

    @property
    def all_drone_ids(self) -> tuple[str, ...]:
        """Every drone the world flies: the scouts, then the rescue drones."""
        return self.drone_ids + self.rescuer_ids


def _nest(overrides: typing.Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for dotted, value in overrides.items():
        *parents, leaf = dotted.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    for k, v in top.items():
        merged[k] = _merge(merged[k], v) if isinstance(v, dict) and isinstance(
            merged.get(k), dict) else v
    return merged


def is_field(dotted: str) -> bool:
    """Whether ``dotted`` (``forest.trees``) names a field of ``MissionConfig``."""
    cls: Any = MissionConfig
    hints: dict[str, Any] = {}
    for part in dotted.split("."):
        if not (isinstance(cls, type) and is_dataclass(cls)):
            return False
        hints = typing.get_type_hints(cls)
        if part not in hints:
            return False
        cls = hints[part]
    return True


def in_file(exc: ConfigError, path: Path | None,
            overrides: typing.Mapping[str, Any] | None = None, *,
            fields_only: bool = True) -> ConfigError:
    """``exc`` naming the configuration file first (``scenario.toml: forest.trees: ...``) when
    no dotted override set the field it names, and that field is one of the configuration's
    (any name with ``fields_only`` false, as for what loading the file found): then the bad
    value, or one it was checked against, came from ``path``. Otherwise ``exc`` itself."""
    name = exc.field
    if path is None or (fields_only and not is_field(name)) or any(
            name == key or name.startswith(f"{key}.") for key in overrides or {}):
        return exc
    return ConfigError(f"{path}: {exc}")


def load_config(path: Path | None = None,
                overrides: typing.Mapping[str, Any] | None = None) -> MissionConfig:
    """Read ``path`` (TOML, or JSON when it ends in ``.json``, as a run directory's
    ``mission.json``; optional), apply dotted ``overrides`` and validate. A bad value raises
    ``ConfigError`` naming the field, and the file first when the value came from it
    (``in_file``); a file that cannot be read or parsed is named with what is wrong."""
    table: dict[str, Any] = {}
    if path is not None:
        try:
            text = Path(path).read_text()
            table = json.loads(text) if Path(path).suffix == ".json" else tomllib.loads(text)
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read it: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(f"{path}: not a text file") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML: {exc}") from None
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{path}: not valid JSON: {exc}") from None
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: not a table of fields")
    table = _merge(table, _nest(overrides or {}))
    try:
        return build(MissionConfig, table)
    except ConfigError as exc:
        raise in_file(exc, path, overrides, fields_only=False) from None
