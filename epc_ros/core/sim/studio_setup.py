"""A studio set-up (path, initial pose relative to the path, obstacles) as a scenario document.

What a person arranges on the studio page before Start, saved so that ``epc-ros sim`` runs it
unchanged, in lockstep: an interactive session's world becomes a reproducible test case.

* The path: a path spec (a bundled path file's, or any spec :func:`path_from_spec` takes), or
  waypoints clicked on the page, smoothed exactly as the controller smooths a planner's
  nav_msgs/Path (``geometry.path_from_poses``: within 2 cm of every click, curvature
  continuous). The scenario holds the resulting spec inline, so it needs no other file and
  loads the identical path.
* The initial pose, relative to the path at s = 0: ``lateral_m`` along the path's normal
  (+ = left of the direction of travel) and ``heading_error_rad`` from its tangent
  (+ = counter-clockwise), the controller's y and heading error; the scenario's
  ``start: {s_m: 0, lateral_m, heading_error_rad}``, which the plant turns into the same world
  pose as :func:`initial_world_pose`.
* Obstacles: round, in the path frame (m), as clicked.

Positions and lengths in m in the path (odom) frame, angles in rad, times in s.
"""

from __future__ import annotations

import dataclasses
import math
import types
from collections.abc import Mapping
from typing import Any

import yaml  # type: ignore[import-untyped]  # (no stubs in the pinned set)

from epc_ros.core.geometry.path_from_poses import PosesRefusedError, guiding_path_from_poses
from epc_ros.core.geometry.path_geometry import GuidePath, path_from_spec
from epc_ros.core.sim.obstacles import (
    MAX_OBSTACLE_COORDINATE_M,
    MAX_OBSTACLE_RADIUS_M,
    MAX_OBSTACLES,
)
from epc_ros.core.sim.operator_behaviour import WalkingPace
from epc_ros.core.sim.operator_model import OperatorScript
from epc_ros.core.sim.scenario import Obstacle, pose_from_path_coordinates
from epc_ros.core.vehicle import VehicleKind

__all__ = [
    "MAX_WAYPOINTS",
    "MAX_INITIAL_LATERAL_M",
    "MAX_DURATION_S",
    "HANDS_OFF",
    "SetupError",
    "PathFromSpec",
    "PathFromWaypoints",
    "PathSource",
    "InitialPose",
    "StudioSetup",
    "setup_path",
    "initial_world_pose",
    "scenario_document",
    "scenario_yaml",
]

MAX_WAYPOINTS = 500
"""Most clicked waypoints a drawn path may have."""
MAX_INITIAL_LATERAL_M = 50.0
"""Largest |lateral_m| of the initial pose (m): further out the path guides nothing."""
MAX_DURATION_S = 86_400.0
"""Longest simulated run a set-up saves (s)."""
HANDS_OFF = OperatorScript(forward_input=0.0)
"""The scripted person of a set-up saved without one: hands off (the vehicle stands)."""


class SetupError(ValueError):
    """A set-up that cannot become a scenario; the message says which field and why."""


def _finite(value: float, name: str, *, limit: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SetupError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and abs(value) <= limit):
        raise SetupError(f"{name} must be finite and within +-{limit:g}, got {value!r}")


@dataclasses.dataclass(frozen=True, slots=True)
class PathFromSpec:
    """A path given by its spec (``kind`` and its fields, as path files hold them).

    source: where it came from, for the scenario's description (a bundled name, a file).
    """

    spec: Mapping[str, Any]
    source: str = ""


@dataclasses.dataclass(frozen=True, slots=True)
class PathFromWaypoints:
    """Waypoints clicked on the page, in order: ``((x_m, y_m), ...)`` in the path frame."""

    points_m: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        if not 3 <= len(self.points_m) <= MAX_WAYPOINTS:
            raise SetupError(f"a drawn path needs 3 to {MAX_WAYPOINTS} waypoints, got "
                             f"{len(self.points_m)}")
        for index, point in enumerate(self.points_m):
            if len(point) != 2:
                raise SetupError(f"waypoint {index} must be (x_m, y_m), got {point!r}")
            for axis, value in zip(("x_m", "y_m"), point):
                _finite(value, f"waypoint {index} {axis}", limit=MAX_OBSTACLE_COORDINATE_M)


PathSource = PathFromSpec | PathFromWaypoints


@dataclasses.dataclass(frozen=True, slots=True)
class InitialPose:
    """The vehicle's start relative to the path at s = 0.

    lateral_m: along the path's normal (m, + = left of the direction of travel).
    heading_error_rad: yaw minus the path's tangent (rad, + = counter-clockwise), in
        [-pi, pi].
    """

    lateral_m: float = 0.0
    heading_error_rad: float = 0.0

    def __post_init__(self) -> None:
        _finite(self.lateral_m, "InitialPose.lateral_m", limit=MAX_INITIAL_LATERAL_M)
        _finite(self.heading_error_rad, "InitialPose.heading_error_rad", limit=math.pi)


def _no_overrides() -> Mapping[str, Mapping[str, Any]]:
    return types.MappingProxyType({})


@dataclasses.dataclass(frozen=True, slots=True)
class StudioSetup:
    """Everything of a studio session that a scenario says, validated.

    Attributes:
        name: the scenario's name (non-empty, one line).
        vehicle: which vehicle.
        path: the guiding path's source.
        initial_pose: the start relative to the path at s = 0.
        obstacles: round obstacles in the path frame (at most ``MAX_OBSTACLES``).
        operator: the scripted person of the saved run (None: hands off, ``HANDS_OFF``);
            the page's own input is not a script (replay a session's bag for that).
        pace: the Scooter operator's walking pace (None: the scenario default).
        duration_s: simulated time of the saved run (s, > 0); step_s its plant step (s).
        parameters: {node: {ROS parameter: value}} overrides (the page's settings).
        description: free text.
    """

    name: str
    vehicle: VehicleKind
    path: PathSource
    initial_pose: InitialPose = InitialPose()
    obstacles: tuple[Obstacle, ...] = ()
    operator: OperatorScript | None = None
    pace: WalkingPace | None = None
    duration_s: float = 30.0
    step_s: float = 0.01
    parameters: Mapping[str, Mapping[str, Any]] = dataclasses.field(
        default_factory=_no_overrides)
    description: str = ""

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.strip() and len(self.name) <= 200
                and "\n" not in self.name):
            raise SetupError(f"StudioSetup.name must be one non-empty line of at most 200 "
                             f"characters, got {self.name!r}")
        if not isinstance(self.vehicle, VehicleKind):
            raise SetupError(f"StudioSetup.vehicle must be a VehicleKind, got "
                             f"{self.vehicle!r}")
        if len(self.obstacles) > MAX_OBSTACLES:
            raise SetupError(f"StudioSetup.obstacles: at most {MAX_OBSTACLES}, got "
                             f"{len(self.obstacles)}")
        for index, obstacle in enumerate(self.obstacles):
            where = f"StudioSetup.obstacles[{index}]"
            _finite(obstacle.x_m, f"{where}.x_m", limit=MAX_OBSTACLE_COORDINATE_M)
            _finite(obstacle.y_m, f"{where}.y_m", limit=MAX_OBSTACLE_COORDINATE_M)
            _finite(obstacle.radius_m, f"{where}.radius_m", limit=MAX_OBSTACLE_RADIUS_M)
            if obstacle.radius_m <= 0.0:
                raise SetupError(f"{where}.radius_m must be > 0, got {obstacle.radius_m!r}")
        if self.pace is not None and self.vehicle is not VehicleKind.SCOOTER:
            raise SetupError("StudioSetup.pace (the walking pace) is for the scooter only")
        _finite(self.step_s, "StudioSetup.step_s", limit=1.0)
        if self.step_s <= 0.0:
            raise SetupError(f"StudioSetup.step_s must be in (0, 1] s, got {self.step_s!r}")
        _finite(self.duration_s, "StudioSetup.duration_s", limit=MAX_DURATION_S)
        if self.duration_s < self.step_s:
            raise SetupError(f"StudioSetup.duration_s must be at least one step "
                             f"({self.step_s:g} s), got {self.duration_s!r}")


def setup_path(source: PathSource) -> GuidePath:
    """The guiding path a set-up's path source gives.

    Raises:
        SetupError: an invalid spec, or waypoints the controller's smoother refuses (a cusp,
            duplicates, no smooth path within 2 cm), with the reason.
    """
    if isinstance(source, PathFromWaypoints):
        xs = [point[0] for point in source.points_m]
        ys = [point[1] for point in source.points_m]
        try:
            return guiding_path_from_poses(xs, ys).path
        except PosesRefusedError as err:
            raise SetupError(f"the drawn path: {err}") from err
    try:
        return path_from_spec(source.spec)
    except ValueError as err:  # PathSpecError included
        raise SetupError(f"the path {source.source or 'spec'}: {err}") from err


def initial_world_pose(path: GuidePath, initial_pose: InitialPose) -> tuple[float, float, float]:
    """``(x_m, y_m, yaw_rad)`` of the initial pose in the path frame (what the plant starts
    from, and ground truth's first sample)."""
    return pose_from_path_coordinates(path, 0.0, initial_pose.lateral_m,
                                      initial_pose.heading_error_rad)


def _operator_document(operator: OperatorScript) -> dict[str, Any]:
    document: dict[str, Any] = {
        "forward_input": float(operator.forward_input),
        "start_delay_s": float(operator.start_delay_s),
        "stop_time_s": None if operator.stop_time_s is None else float(operator.stop_time_s),
        "pushes": [{"start_s_m": push.start_s_m, "end_s_m": push.end_s_m,
                    "magnitude": push.magnitude, "ramp_m": push.ramp_m, "torque": push.torque}
                   for push in operator.pushes],
        "tremor_amplitude": float(operator.tremor_amplitude),
        "tremor_frequency_hz": float(operator.tremor_frequency_hz),
        "seed": int(operator.seed),
    }
    if operator.stop_reaction is not None:
        document["release_after_stop"] = dataclasses.asdict(operator.stop_reaction)
    return document


def _plain(value: Any) -> Any:
    """Lists for tuples and dicts for mappings, as YAML's safe dumper writes them."""
    if isinstance(value, Mapping):
        return {str(key): _plain(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    return value


def scenario_document(setup: StudioSetup, *, path: GuidePath | None = None) -> dict[str, Any]:
    """The scenario (``core.sim.scenario``'s format) the set-up saves as, a plain mapping.

    Args:
        setup: the set-up.
        path: ``setup_path(setup.path)`` when the caller has it already (a drawn path's
            smoothing takes a while); None: built here.

    Returns:
        ``load_scenario_yaml`` of its YAML gives this path, :func:`initial_world_pose` as the
        start pose and these obstacles; ``realtime`` false (``epc-ros sim`` runs it in
        lockstep).

    Raises:
        SetupError: the path cannot be built (see :func:`setup_path`).
    """
    guide = setup_path(setup.path) if path is None else path
    source = (setup.path.source if isinstance(setup.path, PathFromSpec) and setup.path.source
              else f"{len(setup.path.points_m)} clicked waypoints, smoothed"
              if isinstance(setup.path, PathFromWaypoints) else "a path spec")
    operator = _operator_document(setup.operator or HANDS_OFF)
    if setup.pace is not None:
        operator["pace"] = dataclasses.asdict(setup.pace)
    return {
        "name": setup.name,
        "description": setup.description or f"Saved from the studio (path: {source}).",
        "vehicle": setup.vehicle.value,
        "path": _plain(guide.spec()),
        "start": {"s_m": 0.0, "lateral_m": float(setup.initial_pose.lateral_m),
                  "heading_error_rad": float(setup.initial_pose.heading_error_rad)},
        "obstacles": [{"x_m": float(o.x_m), "y_m": float(o.y_m), "radius_m": float(o.radius_m)}
                      for o in setup.obstacles],
        "operator": operator,
        "duration_s": float(setup.duration_s),
        "step_s": float(setup.step_s),
        "realtime": False,
        "parameters": _plain(setup.parameters),
    }


def scenario_yaml(setup: StudioSetup, *, path: GuidePath | None = None) -> str:
    """:func:`scenario_document` as the YAML text of a scenario file (floats written so that
    they read back bit for bit)."""
    header = ("# A studio set-up saved as a scenario: `epc-ros sim FILE` runs it in lockstep.\n"
              "# start is relative to the path at s = 0 (lateral_m + = left, heading_error_rad"
              " + = counter-clockwise).\n")
    body = yaml.safe_dump(scenario_document(setup, path=path), sort_keys=False,
                          default_flow_style=None, width=99)
    return header + str(body)
