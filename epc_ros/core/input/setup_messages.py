"""The studio page's set-up messages, checked (pure): obstacles, the set-up, saving it.

``epc_ros.core.input.browser_input.parse_message`` hands these kinds' JSON objects here; every
problem raises ValueError (the page sees it as a ``malformed`` refusal with the reason):

* ``add_obstacle`` ``{x_m, y_m, radius_m}``: a round obstacle where the person clicked (path
  frame, m); the plant gives it its id (``epc_ros.core.sim.obstacles``).
* ``remove_obstacle`` ``{id}``: the obstacle with that marker id.
* ``apply_setup`` ``{path, lateral_m, heading_error_rad}``: the path, either
  ``{"bundled": NAME}`` (a file of config/paths) or ``{"waypoints": [[x_m, y_m], ...]}``
  (clicked, smoothed as the controller smooths a nav_msgs/Path), and the initial pose
  relative to it at s = 0 (``epc_ros.core.sim.studio_setup.InitialPose``: m, + = left; rad,
  + = counter-clockwise). The page's 4 kB message limit holds about 250 clicks written to
  the centimetre.
* ``save_setup`` ``{name, duration_s?}``: save the applied set-up and the current obstacles
  as a scenario named ``name`` (letters, digits, ``_`` and ``-``; it names the file).
* ``play_run`` ``{run}``: play recorded run ``run``'s input into a new run from its set-up
  (``epc_ros.core.sim.studio_runs``).
* ``compare_runs`` ``{runs, variable}``: 2 to :data:`MAX_COMPARED_RUNS` distinct recorded
  runs, overlaid, with ``epc-ros compare``'s table; ``variable`` is one of
  :data:`COMPARE_VARIABLES` (the compared runs' series keys, units in the name).
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

from epc_ros.core.sim.obstacles import (
    AddObstacle,
    RemoveObstacle,
    checked_obstacle,
)
from epc_ros.core.sim.studio_setup import InitialPose, PathFromWaypoints, SetupError

__all__ = [
    "BundledPath",
    "SetupRequest",
    "SaveSetupRequest",
    "DEFAULT_SAVED_DURATION_S",
    "MAX_SAVED_DURATION_S",
    "message_number",
    "parse_add_obstacle",
    "parse_remove_obstacle",
    "parse_setup",
    "parse_save_setup",
    "PlayRunRequest",
    "CompareRunsRequest",
    "COMPARE_VARIABLES",
    "MAX_COMPARED_RUNS",
    "parse_play_run",
    "parse_compare_runs",
]

DEFAULT_SAVED_DURATION_S = 30.0
"""Simulated time of a saved set-up's run when the page gives none (s)."""
MAX_SAVED_DURATION_S = 3600.0
"""Longest saved run (s)."""
MAX_COMPARED_RUNS = 8
"""Most runs one comparison overlays."""
COMPARE_VARIABLES = (
    "lateral_m", "s_m", "heading_error_rad", "alpha_translation", "alpha_rotation",
    "normal_input", "speed_mps", "orientation_error_rad", "torque_input", "turn_rate_rad_s",
    "front_wheel_angle_rad", "mode",
)
"""Variables a comparison overlays against time (``epc_ros.bag.run_series.STATE_FIELDS``'s
series keys)."""
_BUNDLED_NAME = re.compile(r"[a-z0-9_]{1,64}")
_SETUP_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")


@dataclasses.dataclass(frozen=True, slots=True)
class BundledPath:
    """A path file of config/paths by name (no directory, no suffix)."""

    name: str


@dataclasses.dataclass(frozen=True, slots=True)
class SetupRequest:
    """Apply a set-up: this path, the vehicle at rest at this pose relative to it."""

    path: BundledPath | PathFromWaypoints
    initial_pose: InitialPose


@dataclasses.dataclass(frozen=True, slots=True)
class SaveSetupRequest:
    """Save the applied set-up as scenario ``name`` lasting ``duration_s`` (s)."""

    name: str
    duration_s: float = DEFAULT_SAVED_DURATION_S


@dataclasses.dataclass(frozen=True, slots=True)
class PlayRunRequest:
    """Play run ``run``'s recorded input into a new run from the same set-up."""

    run: int


@dataclasses.dataclass(frozen=True, slots=True)
class CompareRunsRequest:
    """Overlay ``runs`` (distinct run numbers) and their ``variable`` against time."""

    runs: tuple[int, ...]
    variable: str


def _keys(document: dict[str, Any], allowed: set[str], required: set[str]) -> None:
    unknown = sorted(set(document) - allowed - {"type", "seq"})
    missing = sorted(required - set(document))
    if unknown or missing:
        raise ValueError(f"unknown keys {unknown}, missing keys {missing}"
                         if unknown and missing else
                         f"unknown keys {unknown}" if unknown else f"missing keys {missing}")


def message_number(value: Any, key: str, *, limit: float = math.inf) -> float:
    """A browser message's number, checked: a finite int or float (bool is an int in Python:
    a true/false is not a number here), within +-``limit`` when one is given.

    Raises:
        ValueError: the rule broken, naming ``key``.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{key!r} must be a number, got {value!r}")
    number = float(value)
    if math.isinf(limit) and not math.isfinite(number):
        raise ValueError(f"{key!r} must be finite, got {value!r}")
    if not (math.isfinite(number) and abs(number) <= limit):
        raise ValueError(f"{key!r} must be finite and within +-{limit:g}, got {value!r}")
    return number


def parse_add_obstacle(document: dict[str, Any]) -> AddObstacle:
    """``add_obstacle``: a checked obstacle (the plant's limits), no id (the plant's next).

    Raises:
        ValueError: keys, types or values (``ObstacleRequestError`` is one).
    """
    _keys(document, {"x_m", "y_m", "radius_m"}, {"x_m", "y_m", "radius_m"})
    return AddObstacle(checked_obstacle(document["x_m"], document["y_m"],
                                        document["radius_m"]))


def parse_remove_obstacle(document: dict[str, Any]) -> RemoveObstacle:
    """``remove_obstacle``: the id (an integer; whether it exists is the plant's to say).

    Raises:
        ValueError: keys, or an id that is not a non-negative integer.
    """
    _keys(document, {"id"}, {"id"})
    obstacle_id = document["id"]
    if isinstance(obstacle_id, bool) or not isinstance(obstacle_id, int) or obstacle_id < 0:
        raise ValueError(f"'id' must be a non-negative integer, got {obstacle_id!r}")
    return RemoveObstacle(obstacle_id)


def parse_setup(document: dict[str, Any]) -> SetupRequest:
    """``apply_setup``: the path choice and the initial pose, checked.

    Raises:
        ValueError: keys, a path that is neither one bundled name nor a list of waypoints, or
            values out of range (``SetupError`` is one).
    """
    _keys(document, {"path", "lateral_m", "heading_error_rad"}, {"path"})
    choice = document["path"]
    if not isinstance(choice, dict) or len(choice) != 1 or not (
            set(choice) <= {"bundled", "waypoints"}):
        raise ValueError(f"'path' must be {{\"bundled\": name}} or {{\"waypoints\": "
                         f"[[x_m, y_m], ...]}}, got {str(choice)[:80]}")
    path: BundledPath | PathFromWaypoints
    if "bundled" in choice:
        name = choice["bundled"]
        if not (isinstance(name, str) and _BUNDLED_NAME.fullmatch(name)):
            raise ValueError(f"a bundled path is named by [a-z0-9_], got {name!r}")
        path = BundledPath(name)
    else:
        points = choice["waypoints"]
        if not isinstance(points, list) or not all(
                isinstance(point, list) and len(point) == 2 for point in points):
            raise ValueError("'waypoints' must be a list of [x_m, y_m] pairs")
        path = PathFromWaypoints(tuple(
            (message_number(x, f"waypoint {index} x_m"),
             message_number(y, f"waypoint {index} y_m"))
            for index, (x, y) in enumerate(points)))
    try:
        pose = InitialPose(message_number(document.get("lateral_m", 0.0), "lateral_m"),
                           message_number(document.get("heading_error_rad", 0.0),
                                          "heading_error_rad"))
    except SetupError as err:
        raise ValueError(str(err)) from err
    return SetupRequest(path, pose)


def parse_save_setup(document: dict[str, Any]) -> SaveSetupRequest:
    """``save_setup``: the scenario's name (it names the file) and its duration.

    Raises:
        ValueError: keys, a name outside ``[A-Za-z0-9_-]{1,64}``, a duration outside
            (0, :data:`MAX_SAVED_DURATION_S`] s.
    """
    _keys(document, {"name", "duration_s"}, {"name"})
    name = document["name"]
    if not (isinstance(name, str) and _SETUP_NAME.fullmatch(name)):
        raise ValueError(f"'name' must be 1-64 of [A-Za-z0-9_-] (it names the file), got "
                         f"{str(name)[:80]!r}")
    duration = message_number(document.get("duration_s", DEFAULT_SAVED_DURATION_S),
                              "duration_s")
    if not 0.0 < duration <= MAX_SAVED_DURATION_S:
        raise ValueError(f"'duration_s' must be in (0, {MAX_SAVED_DURATION_S:g}] s, got "
                         f"{duration!r}")
    return SaveSetupRequest(name, duration)


def _run_number(value: Any, key: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 1_000_000:
        raise ValueError(f"{key!r} must be a run number (an integer >= 1), got {value!r}")
    return int(value)


def parse_play_run(document: dict[str, Any]) -> PlayRunRequest:
    """``play_run``: the run number (whether it exists and is recorded is the studio's to
    say).

    Raises:
        ValueError: keys, or a run that is not an integer >= 1.
    """
    _keys(document, {"run"}, {"run"})
    return PlayRunRequest(_run_number(document["run"], "run"))


def parse_compare_runs(document: dict[str, Any]) -> CompareRunsRequest:
    """``compare_runs``: 2 to :data:`MAX_COMPARED_RUNS` distinct run numbers and a variable
    of :data:`COMPARE_VARIABLES` (default ``lateral_m``).

    Raises:
        ValueError: keys, a runs list of the wrong length or with repeats or non-numbers, an
            unknown variable.
    """
    _keys(document, {"runs", "variable"}, {"runs"})
    runs = document["runs"]
    if not isinstance(runs, list) or not 2 <= len(runs) <= MAX_COMPARED_RUNS:
        raise ValueError(f"'runs' must be a list of 2 to {MAX_COMPARED_RUNS} run numbers, "
                         f"got {str(runs)[:80]}")
    numbers = tuple(_run_number(run, "runs") for run in runs)
    if len(set(numbers)) != len(numbers):
        raise ValueError(f"'runs' names a run twice: {list(numbers)}")
    variable = document.get("variable", "lateral_m")
    if variable not in COMPARE_VARIABLES:
        raise ValueError(f"'variable' must be one of {', '.join(COMPARE_VARIABLES)}, got "
                         f"{str(variable)[:40]!r}")
    return CompareRunsRequest(numbers, variable)
