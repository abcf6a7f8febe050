"""Simulation scenarios: vehicle, path, start pose, obstacles, operator script, loaded from YAML.

A scenario file (``config/scenarios/*.yaml``) describes one simulated run::

    name: wheelchair_sine_obstacle
    description: free text
    vehicle: wheelchair            # or scooter
    path: {kind: sine, amplitude_m: 0.5, wavelength_m: 8.0, length_x_m: 24.0}
    # or  path_file: ../paths/sine_slalom.yaml   (relative to this file)
    start: {s_m: 0.0, lateral_m: 0.0, heading_error_rad: 0.0}   # or {x_m, y_m, yaw_rad}
    obstacles:
      - {s_m: 10.0, lateral_m: 0.0, radius_m: 0.25}              # or {x_m, y_m, radius_m}
    operator:
      forward_input: 1.0           # joystick axis, or N of push for the Scooter
      start_delay_s: 0.5
      stop_time_s: null
      pushes: [{start_s_m: 6.0, end_s_m: 12.0, magnitude: 0.8, ramp_m: 1.5, torque: 0.0}]
      tremor_amplitude: 0.0
      tremor_frequency_hz: 10.0
      seed: 0
      pace: {speed_mps: 0.65, gain_n_per_mps: 40.0, max_force_n: 40.0}   # Scooter only
    duration_s: 30.0
    step_s: 0.01                   # plant step (s)
    realtime: false
    parameters: {controller: {wheelchair.k_p: 9.0}}   # per-node ROS parameter overrides
    expect: {max_abs_lateral_after_release_m: 0.05}   # assertions for end-to-end tests

Unknown keys are rejected. Every problem is a ``ScenarioError("<file>:<line>: <problem>")``
with the line of the offending field, as :mod:`epc_ros.core.files.path_files` reports path files.
The plant and operator node parameter schemas live here too (the scenario is what they run).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import types
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from epc_ros.core.files.path_files import PathFileError, load_path_file
from epc_ros.core.files.yaml_source import LineMap, SourceError, line_of, parse_yaml
from epc_ros.core.geometry.path_geometry import GuidePath, PathSpecError, path_from_spec
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.sim.operator_behaviour import StopReaction, WalkingPace
from epc_ros.core.sim.operator_model import LateralPush, OperatorScript
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind

__all__ = [
    "ScenarioError",
    "Obstacle",
    "Scenario",
    "pose_from_path_coordinates",
    "EXPECTATION_KEYS",
    "load_scenario",
    "load_scenario_yaml",
    "resolve_scenario_file",
    "bundled_scenario_files",
    "PlantNodeParameters",
    "PlantOutcome",
    "RunOutcome",
    "OperatorNodeParameters",
    "lockstep_chain_topics",
]


EXPECTATION_KEYS = {
    "max_abs_lateral_after_release_m": "|y| bound once the vehicle is settle distance past "
    "the last push's release (m)",
    "release_settle_distance_m": "travel after the release within which |y| must settle (m)",
    "min_footprint_clearance_m": "smallest allowed distance from the footprint to any "
    "obstacle (m)",
    "converged_lateral_m": "guided runs: |y| bound after converged_after_s_m (m)",
    "converged_heading_rad": "guided runs: |heading error| bound after converged_after_s_m",
    "converged_after_s_m": "guided runs: the arc length (eta) after which the bounds hold (m)",
    "min_travel_m": "the run must get at least this far along the path (m)",
}
"""Keys allowed under ``expect``: name -> meaning (all finite numbers)."""

_TOP_KEYS = {"name", "description", "vehicle", "path", "path_file", "start", "obstacles",
             "operator", "duration_s", "step_s", "realtime", "parameters", "expect"}
_OPERATOR_KEYS = {"forward_input", "start_delay_s", "stop_time_s", "pushes", "tremor_amplitude",
                  "tremor_frequency_hz", "seed", "pace", "release_after_stop"}
_PUSH_KEYS = {"start_s_m", "end_s_m", "magnitude", "ramp_m", "torque"}
_PACE_KEYS = {"speed_mps", "gain_n_per_mps", "max_force_n"}
_STOP_REACTION_KEYS = {"notice_s", "hold_s", "stopped_speed_mps"}
_WORLD_POSE_KEYS = ("x_m", "y_m", "yaw_rad")
_PATH_POSE_KEYS = ("s_m", "lateral_m", "heading_error_rad")
_MAX_STEP_S = 1.0


class ScenarioError(SourceError):
    """A scenario file is invalid; the message starts ``<file>:<line>:``.

    Attributes: ``filename``, ``line`` (1-based, or None) and ``problem``, as SourceError.
    """


@dataclasses.dataclass(frozen=True, slots=True)
class Obstacle:
    """A round obstacle in the path frame: centre (m) and radius (m)."""

    x_m: float
    y_m: float
    radius_m: float


@dataclasses.dataclass(frozen=True, slots=True)
class Scenario:
    """One simulated run, validated, with path-relative positions resolved to the world frame.

    Attributes:
        name, description: as in the file.
        vehicle: which vehicle.
        path: the guiding path; ``path_spec`` its spec (what the controller is given).
        start_pose: ``(x_m, y_m, yaw_rad)`` of the base frame origin in the path frame.
        obstacles: round obstacles (world frame).
        operator: the person's script (joystick units, or N and N*m for the Scooter).
        pace: the Scooter operator's walking pace (None for the wheelchair).
        duration_s: simulated time to run (s); step_s the plant step (s).
        realtime: run paced to the wall clock instead of in lockstep.
        parameters: {node name: {ROS parameter: value}} overrides for the graph.
        expect: assertions for end-to-end tests (keys of :data:`EXPECTATION_KEYS`).
        source: the file it was loaded from ("" for text).
    """

    name: str
    description: str
    vehicle: VehicleKind
    path: GuidePath
    path_spec: Mapping[str, Any]
    start_pose: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    operator: OperatorScript
    pace: WalkingPace | None
    duration_s: float
    step_s: float
    realtime: bool
    parameters: Mapping[str, Mapping[str, Any]]
    expect: Mapping[str, float]
    source: str = ""

    @property
    def step_ns(self) -> int:
        """The plant step in integer nanoseconds."""
        return round(self.step_s * NS_PER_S)

    @property
    def step_count(self) -> int:
        """How many plant steps the run takes (the last published stamp is count * step)."""
        return max(1, math.ceil(round(self.duration_s * NS_PER_S) / self.step_ns))

    def parameters_for(self, node_name: str) -> dict[str, Any]:
        """The ROS parameter overrides for one node (empty when there are none)."""
        return dict(self.parameters.get(node_name, {}))


class _Reader:
    """Typed access to the parsed document, raising ScenarioError at the field's line."""

    def __init__(self, filename: str, lines: LineMap) -> None:
        self.filename = filename
        self.lines = lines

    def line(self, field: tuple[Any, ...]) -> int | None:
        return line_of(field, self.lines)

    def fail(self, field: tuple[Any, ...], problem: str) -> ScenarioError:
        return ScenarioError(self.filename, self.line(field), problem)

    @staticmethod
    def name(field: tuple[Any, ...]) -> str:
        text = ""
        for part in field:
            text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
        return text or "the document"

    def mapping(self, value: Any, field: tuple[Any, ...], allowed: set[str],
                required: Sequence[str] = ()) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            raise self.fail(field, f"{self.name(field)} must be a mapping, got "
                                   f"{type(value).__name__}")
        for key in value:
            if not isinstance(key, str) or key not in allowed:
                raise self.fail(field + (key, "<key>"),
                                f"unknown key {key!r} in {self.name(field)}, expected one of "
                                f"{sorted(allowed)}")
        for key in required:
            if key not in value:
                raise self.fail(field, f"{self.name(field)} needs {key!r}")
        return value

    def number(self, value: Any, field: tuple[Any, ...], *, minimum: float | None = None,
               exclusive: bool = False, maximum: float | None = None) -> float:
        where = self.name(field)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            hint = ""
            if isinstance(value, str):
                try:
                    float(value)
                    hint = " (a string: YAML 1.1 reads 1e3 as text; write 1.0e3)"
                except ValueError:
                    pass
            raise self.fail(field, f"{where} must be a number, got {value!r}{hint}")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(field, f"{where} must be finite, got {value!r}")
        if minimum is not None and (number <= minimum if exclusive else number < minimum):
            relation = ">" if exclusive else ">="
            raise self.fail(field, f"{where} must be {relation} {minimum:g}, got {value!r}")
        if maximum is not None and number > maximum:
            raise self.fail(field, f"{where} must be <= {maximum:g}, got {value!r}")
        return number

    def integer(self, value: Any, field: tuple[Any, ...], *, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(field, f"{self.name(field)} must be an integer >= {minimum}, "
                                   f"got {value!r}")
        return value

    def boolean(self, value: Any, field: tuple[Any, ...]) -> bool:
        if not isinstance(value, bool):
            raise self.fail(field, f"{self.name(field)} must be true or false, got {value!r}")
        return value

    def text(self, value: Any, field: tuple[Any, ...], *, empty: bool = True) -> str:
        if not isinstance(value, str) or (not empty and not value.strip()):
            raise self.fail(field, f"{self.name(field)} must be a "
                                   f"{'' if empty else 'non-empty '}string, got {value!r}")
        return value


def _parse(text: str, filename: str) -> tuple[Any, LineMap]:
    return parse_yaml(text, filename, ScenarioError, what="scenario file")


# --- the sections ----------------------------------------------------------------------------
def _load_path(reader: _Reader, doc: Mapping[str, Any], base_dir: Path | None
               ) -> tuple[GuidePath, dict[str, Any]]:
    if ("path" in doc) == ("path_file" in doc):
        raise reader.fail((), "give exactly one of 'path' (an inline spec) or 'path_file'")
    if "path" in doc:
        spec = doc["path"]
        if not isinstance(spec, Mapping):
            raise reader.fail(("path",), "path must be a mapping with a 'kind' (a path spec)")
        try:
            path = path_from_spec(spec)
        except PathSpecError as err:
            raise reader.fail(("path",) + tuple(err.field), f"path: {err}") from err
        except ValueError as err:
            raise reader.fail(("path",), f"path: {err}") from err
        return path, path.spec()
    name = reader.text(doc["path_file"], ("path_file",), empty=False)
    file = Path(name)
    if not file.is_absolute() and base_dir is not None:
        file = base_dir / file
    try:
        path = load_path_file(file)
    except PathFileError as err:
        raise ScenarioError(err.filename, err.line,
                            f"{err.problem} (the path_file of {reader.filename})") from err
    except OSError as err:
        raise reader.fail(("path_file",), f"cannot read path_file {str(file)!r}: "
                                          f"{err.strerror or err}") from err
    return path, path.spec()


def pose_from_path_coordinates(path: GuidePath, s_m: float, lateral_m: float,
                               heading_error_rad: float = 0.0) -> tuple[float, float, float]:
    """The world pose at path coordinates: how a scenario's path-relative start and
    obstacles (and a studio set-up's initial pose) become poses in the path frame.

    Args:
        path: the guiding path.
        s_m: arc length of the foot point (m).
        lateral_m: offset along the path's normal there (m, + = left of the direction of
            travel, the controller's y).
        heading_error_rad: yaw relative to the path's tangent there (rad, + = turned
            counter-clockwise, the controller's heading error).

    Returns:
        ``(x_m, y_m, yaw_rad)`` in the path's frame (yaw = tangent + heading error, unwrapped).
    """
    sample = path.sample(s_m)
    tangent = float(sample.tangent_rad)
    x_m = float(sample.x_m) - lateral_m * math.sin(tangent)
    y_m = float(sample.y_m) + lateral_m * math.cos(tangent)
    return x_m, y_m, tangent + heading_error_rad


def _path_relative_point(reader: _Reader, path: GuidePath, s_m: float, lateral_m: float,
                         field: tuple[Any, ...]) -> tuple[float, float, float]:
    """(x_m, y_m, tangent_rad) at path coordinates, the arc length checked to lie on it."""
    if not path.is_closed and not (0.0 <= s_m <= path.length_m):
        raise reader.fail(field + ("s_m",), f"{reader.name(field + ('s_m',))} must lie on the "
                                            f"path, in [0, {path.length_m:g}] m, got {s_m!r}")
    return pose_from_path_coordinates(path, s_m, lateral_m)


def _load_start(reader: _Reader, value: Any, path: GuidePath) -> tuple[float, float, float]:
    field = ("start",)
    start = reader.mapping(value, field, set(_WORLD_POSE_KEYS) | set(_PATH_POSE_KEYS))
    world = [key for key in start if key in _WORLD_POSE_KEYS]
    relative = [key for key in start if key in _PATH_POSE_KEYS]
    if world and relative:
        raise reader.fail(field, "start takes either {x_m, y_m, yaw_rad} (world) or "
                                 "{s_m, lateral_m, heading_error_rad} (relative to the path), "
                                 "not a mix")
    numbers = {key: reader.number(start[key], field + (key,)) for key in start}
    if world:
        for key in ("x_m", "y_m"):
            if key not in numbers:
                raise reader.fail(field, f"start needs {key!r} with x_m/y_m/yaw_rad")
        return numbers["x_m"], numbers["y_m"], numbers.get("yaw_rad", 0.0)
    x_m, y_m, tangent = _path_relative_point(
        reader, path, numbers.get("s_m", 0.0), numbers.get("lateral_m", 0.0), field)
    return x_m, y_m, tangent + numbers.get("heading_error_rad", 0.0)


def _load_obstacles(reader: _Reader, value: Any, path: GuidePath) -> tuple[Obstacle, ...]:
    if not isinstance(value, list):
        raise reader.fail(("obstacles",), "obstacles must be a list")
    obstacles = []
    for index, item in enumerate(value):
        field = ("obstacles", index)
        entry = reader.mapping(item, field, {"x_m", "y_m", "s_m", "lateral_m", "radius_m"},
                               required=("radius_m",))
        radius = reader.number(entry["radius_m"], field + ("radius_m",), minimum=0.0,
                               exclusive=True)
        if {"x_m", "y_m"} & set(entry) and {"s_m", "lateral_m"} & set(entry):
            raise reader.fail(field, "an obstacle takes either x_m, y_m or s_m, lateral_m")
        if "s_m" in entry:
            s_m = reader.number(entry["s_m"], field + ("s_m",))
            lateral = reader.number(entry.get("lateral_m", 0.0), field + ("lateral_m",))
            x_m, y_m, _ = _path_relative_point(reader, path, s_m, lateral, field)
        elif "x_m" in entry and "y_m" in entry:
            x_m = reader.number(entry["x_m"], field + ("x_m",))
            y_m = reader.number(entry["y_m"], field + ("y_m",))
        else:
            raise reader.fail(field, "an obstacle needs x_m and y_m, or s_m (and lateral_m)")
        obstacles.append(Obstacle(x_m=x_m, y_m=y_m, radius_m=radius))
    return tuple(obstacles)


def _load_operator(reader: _Reader, value: Any, vehicle: VehicleKind
                   ) -> tuple[OperatorScript, WalkingPace | None]:
    field = ("operator",)
    entry = reader.mapping(value, field, _OPERATOR_KEYS)
    pushes = []
    raw_pushes = entry.get("pushes", [])
    if not isinstance(raw_pushes, list):
        raise reader.fail(field + ("pushes",), "operator.pushes must be a list")
    for index, item in enumerate(raw_pushes):
        push_field = field + ("pushes", index)
        push = reader.mapping(item, push_field, _PUSH_KEYS,
                              required=("start_s_m", "end_s_m", "magnitude"))
        numbers = {key: reader.number(push[key], push_field + (key,)) for key in push}
        if "ramp_m" in numbers and numbers["ramp_m"] <= 0.0:
            raise reader.fail(push_field + ("ramp_m",),
                              f"{reader.name(push_field + ('ramp_m',))} must be > 0, "
                              f"got {push['ramp_m']!r}")
        try:
            pushes.append(LateralPush(**numbers))
        except ValueError as err:
            raise reader.fail(push_field, str(err)) from err
    stop = entry.get("stop_time_s")
    arguments: dict[str, Any] = {
        "pushes": tuple(pushes),
        "stop_time_s": None if stop is None else reader.number(
            stop, field + ("stop_time_s",), minimum=0.0),
        "seed": reader.integer(entry.get("seed", 0), field + ("seed",)),
    }
    if "forward_input" in entry:
        limit = None if vehicle is VehicleKind.SCOOTER else 1.0
        forward = reader.number(entry["forward_input"], field + ("forward_input",),
                                maximum=limit)
        if limit is not None and forward < -1.0:
            raise reader.fail(field + ("forward_input",),
                              f"operator.forward_input is a joystick axis in [-1, 1], "
                              f"got {forward!r}")
        arguments["forward_input"] = forward
    elif vehicle is VehicleKind.SCOOTER:
        arguments["forward_input"] = 9.0
    for key, minimum, exclusive in (("start_delay_s", 0.0, False),
                                    ("tremor_amplitude", 0.0, False),
                                    ("tremor_frequency_hz", 0.0, True)):
        if key in entry:
            arguments[key] = reader.number(entry[key], field + (key,), minimum=minimum,
                                           exclusive=exclusive)
    if vehicle is VehicleKind.WHEELCHAIR:
        for index, push in enumerate(pushes):
            if abs(push.magnitude) > 1.0:
                raise reader.fail(field + ("pushes", index, "magnitude"),
                                  f"operator.pushes[{index}].magnitude is a joystick axis in "
                                  f"[-1, 1], got {push.magnitude!r}")
    if "release_after_stop" in entry:  # {} or true: the defaults; false/absent: hold on
        reaction = entry["release_after_stop"]
        if reaction is True:
            reaction = {}
        if reaction is not False:
            reaction_entry = reader.mapping(reaction, field + ("release_after_stop",),
                                            _STOP_REACTION_KEYS)
            arguments["stop_reaction"] = StopReaction(**{
                key: reader.number(reaction_entry[key], field + ("release_after_stop", key),
                                   minimum=0.0, exclusive=True)
                for key in reaction_entry})
    pace = None
    if "pace" in entry:
        if vehicle is not VehicleKind.SCOOTER:
            raise reader.fail(field + ("pace", "<key>"),
                              "operator.pace (the walking pace) is for the scooter only")
        pace_entry = reader.mapping(entry["pace"], field + ("pace",), _PACE_KEYS)
        pace = WalkingPace(**{key: reader.number(pace_entry[key], field + ("pace", key),
                                                 minimum=0.0, exclusive=True)
                              for key in pace_entry})
    elif vehicle is VehicleKind.SCOOTER:
        pace = WalkingPace()
    try:
        return OperatorScript(**arguments), pace
    except ValueError as err:
        raise reader.fail(field, str(err)) from err


def _parameter_value(reader: _Reader, value: Any, field: tuple[Any, ...]) -> Any:
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        return reader.number(value, field) if isinstance(value, float) else value
    if isinstance(value, list) and value:
        kinds = {bool if isinstance(v, bool) else (float if isinstance(v, (int, float)) else
                                                   type(v)) for v in value}
        if len(kinds) == 1 and kinds <= {bool, float, str}:
            if kinds == {float}:
                return [reader.number(v, field + (i,)) for i, v in enumerate(value)]
            return list(value)
    raise reader.fail(field, f"{reader.name(field)} must be a number, bool, string or a "
                             f"non-empty list of one of those, got {value!r}")


def _load_parameters(reader: _Reader, value: Any) -> Mapping[str, Mapping[str, Any]]:
    field = ("parameters",)
    if not isinstance(value, Mapping):
        raise reader.fail(field, "parameters must be a mapping {node name: {parameter: value}}")
    nodes = {}
    for node_name, overrides in value.items():
        node_field = field + (node_name,)
        if not isinstance(node_name, str) or not node_name.isidentifier():
            raise reader.fail(node_field + ("<key>",),
                              f"parameters: {node_name!r} is not a node name")
        if not isinstance(overrides, Mapping):
            raise reader.fail(node_field, f"parameters.{node_name} must be a mapping "
                                          f"{{parameter: value}}")
        checked = {}
        for name, item in overrides.items():
            if not isinstance(name, str) or not name:
                raise reader.fail(node_field + (name, "<key>"),
                                  f"parameters.{node_name}: {name!r} is not a parameter name")
            checked[name] = _parameter_value(reader, item, node_field + (name,))
        nodes[node_name] = types.MappingProxyType(checked)
    return types.MappingProxyType(nodes)


def _load_expect(reader: _Reader, value: Any) -> Mapping[str, float]:
    field = ("expect",)
    entry = reader.mapping(value, field, set(EXPECTATION_KEYS))
    return types.MappingProxyType(
        {key: reader.number(entry[key], field + (key,)) for key in entry})


def _build(data: Any, reader: _Reader, base_dir: Path | None, source: str) -> Scenario:
    doc = reader.mapping(data, (), _TOP_KEYS, required=("name", "vehicle", "duration_s"))
    name = reader.text(doc["name"], ("name",), empty=False)
    description = reader.text(doc.get("description", ""), ("description",))
    vehicle_text = reader.text(doc["vehicle"], ("vehicle",))
    try:
        vehicle = VehicleKind(vehicle_text)
    except ValueError as err:
        raise reader.fail(("vehicle",), f"vehicle must be one of "
                                        f"{[kind.value for kind in VehicleKind]}, "
                                        f"got {vehicle_text!r}") from err
    path, spec = _load_path(reader, doc, base_dir)
    start = _load_start(reader, doc.get("start", {}), path)
    obstacles = _load_obstacles(reader, doc.get("obstacles", []), path)
    operator, pace = _load_operator(reader, doc.get("operator", {}), vehicle)
    step_s = reader.number(doc.get("step_s", 0.01), ("step_s",), minimum=0.0, exclusive=True,
                           maximum=_MAX_STEP_S)
    if round(step_s * NS_PER_S) == 0:
        raise reader.fail(("step_s",), f"step_s must be at least 1 ns, got {step_s!r}")
    duration_s = reader.number(doc["duration_s"], ("duration_s",), minimum=0.0, exclusive=True)
    if duration_s < step_s:
        raise reader.fail(("duration_s",), f"duration_s ({duration_s:g} s) is shorter than "
                                           f"one step ({step_s:g} s)")
    return Scenario(
        name=name,
        description=description,
        vehicle=vehicle,
        path=path,
        path_spec=types.MappingProxyType(spec),
        start_pose=start,
        obstacles=obstacles,
        operator=operator,
        pace=pace,
        duration_s=duration_s,
        step_s=step_s,
        realtime=reader.boolean(doc.get("realtime", False), ("realtime",)),
        parameters=_load_parameters(reader, doc.get("parameters", {})),
        expect=_load_expect(reader, doc.get("expect", {})),
        source=source,
    )


def load_scenario_yaml(text: str, *, filename: str = "<string>",
                       base_dir: str | os.PathLike[str] | None = None) -> Scenario:
    """Build a scenario from YAML text (see the module docstring for the format).

    Args:
        text: the YAML document.
        filename: how to name the source in error messages.
        base_dir: where a relative ``path_file`` is looked up (None: the working directory).

    Raises:
        ScenarioError (a ValueError): invalid YAML or content, ``"<file>:<line>: <problem>"``.
    """
    data, lines = _parse(text, filename)
    reader = _Reader(filename, lines)
    return _build(data, reader, None if base_dir is None else Path(base_dir), filename)


def load_scenario(path: str | os.PathLike[str]) -> Scenario:
    """Load a scenario file; a relative ``path_file`` is resolved against its directory.

    Raises:
        ScenarioError (a ValueError): invalid YAML or content, ``"<file>:<line>: <problem>"``.
        OSError: the file cannot be read.
    """
    filename = os.fspath(path)
    with open(filename, encoding="utf-8") as stream:
        text = stream.read()
    return load_scenario_yaml(text, filename=filename, base_dir=Path(filename).parent)


def bundled_scenario_files(directory: str | os.PathLike[str]) -> list[Path]:
    """Every ``*.yaml`` scenario under ``directory`` (recursively), sorted."""
    return sorted(Path(directory).rglob("*.yaml"))


def resolve_scenario_file(name: str, search_dirs: Sequence[str | os.PathLike[str]]) -> Path:
    """The scenario file ``name`` means: an existing path, or a bundled scenario's name.

    Args:
        name: a file path, or a name such as ``wheelchair_line_guided`` (with or without
            ``.yaml``, possibly with a subdirectory) looked up in ``search_dirs``; empty
            means ``default``.
        search_dirs: directories of bundled scenarios, searched in order.

    Raises:
        FileNotFoundError: nothing matches (the message lists where it looked).
    """
    wanted = name.strip() or "default"
    direct = Path(wanted).expanduser()
    if direct.is_file():
        return direct
    candidates = [wanted] if wanted.endswith((".yaml", ".yml")) else [wanted + ".yaml", wanted]
    for directory in search_dirs:
        for candidate in candidates:
            file = Path(directory) / candidate
            if file.is_file():
                return file
    looked = ", ".join(str(d) for d in search_dirs) or "no directories"
    raise FileNotFoundError(f"no scenario {name!r}: not a file, and not in {looked}")


# --- node parameter schemas ------------------------------------------------------------------
def lockstep_chain_topics(vehicle: VehicleKind) -> tuple[str, ...]:
    """The topics between plant outputs and inputs that the graph must have before step 0.

    The plant waits until each has a publisher and a subscriber (the default graph of the
    contract), so that no node misses step 0 and the chain never stalls at start-up.
    """
    if vehicle is VehicleKind.SCOOTER:
        return ("ft_sensor/wrench", "user_intent", "odom", "steering_command")
    return ("joy", "user_intent", "odom", "cmd_vel")


@parameter_schema
class PlantNodeParameters:
    """How the plant node runs its scenario."""

    scenario_file: str = parameter(
        "", read_only=True,
        description="scenario YAML file, or the name of a bundled one (config/scenarios); "
        "empty: the bundled default",
    )
    lockstep: bool = parameter(
        True, read_only=True,
        description="step when the driver's command for the last step arrives (else on a "
        "wall timer at 1/step_s)",
    )
    lockstep_watchdog_s: float = parameter(
        2.0, unit="s", minimum=0.0, maximum=600.0, exclusive_minimum=True,
        description="lockstep: wall time without the awaited message after which the run "
        "ends as a fault (diagnostic ERROR, non-zero exit)",
    )
    open_ended: bool = parameter(
        False, read_only=True,
        description="simulation only (the studio): run in real time until stopped, ignoring "
        "the scenario's duration, and accept resets to a pose on sim/reset_pose",
    )
    exit_when_done: bool = parameter(
        True, description="exit (status 0) once the scenario's duration has been simulated",
    )
    wait_for_graph: bool = parameter(
        True, read_only=True,
        description="before step 0 wait until every plant topic is connected and each of "
        "graph_topics has a publisher and a subscriber",
    )
    graph_topics: str = parameter(
        "auto", read_only=True,
        description="comma-separated topics the graph must have before step 0; 'auto': the "
        "vehicle's default chain (joy, user_intent, odom, cmd_vel or ft_sensor/wrench, "
        "user_intent, odom, steering_command); 'none' or empty: none",
    )
    required_subscriber_nodes: str = parameter(
        "", description="comma-separated node names (e.g. recorder) that must subscribe to "
        "every output of the plant before step 0, so that they miss no message",
    )
    graph_settle_s: float = parameter(
        0.5, unit="s", minimum=0.0, maximum=30.0,
        description="wall time to wait after the graph is complete, for discovery between "
        "the other nodes to finish",
    )
    startup_timeout_s: float = parameter(
        60.0, unit="s", minimum=0.0, maximum=3600.0, exclusive_minimum=True,
        description="a graph that is not complete after this long ends the run as a fault",
    )
    outcome_file: str = parameter(
        "", read_only=True,
        description="JSON file the plant writes when the run ends (PlantOutcome: finished or "
        "why not, steps, stalled step, timings), for tools that started it; empty: none",
    )
    odom_frame_id: str = parameter("odom", read_only=True,
                                   description="frame of the ground truth and obstacles")
    base_frame_id: str = parameter("base_link", read_only=True,
                                   description="the vehicle's base frame")
    ft_frame_id: str = parameter("ft_sensor", read_only=True,
                                 description="Scooter: frame of the simulated F/T sensor's "
                                 "wrench (the input node's expected_frame_id)")

    def __post_init__(self) -> None:
        if self.open_ended and self.lockstep:
            raise ValueError("PlantNodeParameters.open_ended needs lockstep false (an "
                             "open-ended run is paced by the wall clock), got lockstep True")

    def chain_topics(self, vehicle: VehicleKind) -> tuple[str, ...]:
        """The topics of ``graph_topics`` (the vehicle's default chain for 'auto')."""
        if self.graph_topics.strip() == "auto":
            return lockstep_chain_topics(vehicle)
        if self.graph_topics.strip() == "none":
            return ()
        return tuple(t.strip() for t in self.graph_topics.split(",") if t.strip())


@parameter_schema
class OperatorNodeParameters:
    """Which scenario the simulated person follows."""

    scenario_file: str = parameter(
        "", read_only=True,
        description="scenario YAML file, or the name of a bundled one (config/scenarios); "
        "empty: the bundled default",
    )
    base_frame_id: str = parameter("base_link", read_only=True,
                                   description="frame of the handle wrench (Scooter)")
    lockstep: bool = parameter(
        False, read_only=True,
        description="the plant steps in lockstep: subscribe to the ground truth and publish "
        "the input with the lockstep chain's QoS (reliable, transient local)",
    )
    recorded_input_bag: str = parameter(
        "", read_only=True,
        description="a run's bag whose operator input (joy, or operator/handle_wrench) is "
        "played instead of the script: each ground-truth sample is answered with the newest "
        "recorded sample stamped at or before it (hands off outside the recording); empty: "
        "follow the script",
    )


class RunOutcome(str, enum.Enum):
    """How a plant's run ended."""

    FINISHED = "finished"                  # the scenario's duration was simulated
    LOCKSTEP_STALL = "lockstep_stall"      # the awaited message of a step never came
    GRAPH_INCOMPLETE = "graph_incomplete"  # the graph never had every topic before step 0


@dataclasses.dataclass(frozen=True, slots=True)
class PlantOutcome:
    """What the plant reports when its run ends (``outcome_file``), as data for the tools.

    Attributes:
        outcome: how the run ended.
        steps: steps simulated.
        reason: one line for a person ("" when finished).
        stalled_step: the step whose awaited message never came (LOCKSTEP_STALL), else None.
        awaited: what that step awaited (a topic name or "driver command"), else "".
        wall_time_stepping_s: wall s from step 0 to the end (nan before step 0).
        wall_time_first_step_s: wall s of step 0's round through the chain (nan if none).
    """

    outcome: RunOutcome
    steps: int
    reason: str = ""
    stalled_step: int | None = None
    awaited: str = ""
    wall_time_stepping_s: float = math.nan
    wall_time_first_step_s: float = math.nan

    def to_json(self) -> str:
        fields = dataclasses.asdict(self)
        fields["outcome"] = self.outcome.value
        return json.dumps(fields, allow_nan=True)

    @classmethod
    def from_json(cls, text: str) -> PlantOutcome:
        """Parse ``to_json``'s output. Raises ValueError when it is not one."""
        try:
            fields = json.loads(text)
            fields["outcome"] = RunOutcome(fields["outcome"])
            return cls(**fields)
        except (TypeError, KeyError, ValueError) as err:
            raise ValueError(f"not a plant outcome: {err}") from err
