"""The simulated world's obstacles at run time: the set, requests to change it, clearance.

The plant starts from its scenario's obstacles and takes run-time requests on
``sim/obstacle_request`` (simulation only: the studio's clicks, a test). A request is a
``std_msgs/String`` carrying one small YAML (or JSON, which is YAML) document, one operation::

    add: {x_m: 4.0, y_m: 0.5, radius_m: 0.3}      # id optional: {id: 7, x_m: ..., ...}
    remove: 7                                     # the obstacle's id (its marker id)
    clear: true                                   # every obstacle, the scenario's too

Why a String and not a project message: the path request (``epc/path_request``) and the fault
injector's schedules already travel so, ``ros2 topic pub`` writes one by hand, the bag keeps
the request as readable text, and a simulation-only topic adds no type to ``msg_defs`` (the
interface package that robots rebuild, and the pre-contract bags' decoding, stay as they are).
The price is a schema in prose instead of in the type; :func:`parse_obstacle_request` is
strict instead (unknown keys, wrong types, non-finite or out-of-range values are refused).

Ids: the scenario's obstacles are 0 .. n-1 (as their markers always were); an add without an
id takes the next id never used in the run, so a late ``remove`` of an old id can never take
away a newer obstacle. Positions are in the plant's odom frame (the path frame), metres.

:class:`FootprintClearance` is the plant's clearance logic: the signed distance between the
vehicle's footprint at a pose and the nearest obstacle of the current set (negative: they
overlap), tracked over the run.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from epc_ros.core.analysis import run_metrics
from epc_ros.core.files.yaml_source import SourceError, parse_yaml
from epc_ros.core.sim.scenario import Obstacle

__all__ = [
    "MAX_OBSTACLES",
    "MAX_OBSTACLE_RADIUS_M",
    "MAX_OBSTACLE_COORDINATE_M",
    "MAX_OBSTACLE_ID",
    "MAX_REQUEST_CHARS",
    "ObstacleRefusalKind",
    "ObstacleRequestError",
    "AddObstacle",
    "RemoveObstacle",
    "ClearObstacles",
    "ObstacleRequest",
    "checked_obstacle",
    "parse_obstacle_request",
    "obstacle_request_text",
    "ObstacleSet",
    "footprint_clearances",
    "FootprintClearance",
]

MAX_OBSTACLES = 64
"""Most obstacles the set holds: an add beyond it is refused (the clearance and the markers
are computed for every obstacle at every step)."""
MAX_OBSTACLE_RADIUS_M = 10.0
"""Largest obstacle radius a request may give (m)."""
MAX_OBSTACLE_COORDINATE_M = 1e4
"""Largest |x|, |y| of an obstacle's centre (m), as for a reset pose."""
MAX_OBSTACLE_ID = 2**31 - 1
"""Largest id: a visualization_msgs/Marker id is an int32."""
MAX_REQUEST_CHARS = 4096
"""Longest request document read (characters); a longer one is refused before parsing."""
MAX_REQUEST_NESTING = 8
"""Deepest bracket nesting read: a request needs 2. Refused before parsing, since the
parsers recurse (4 kB of brackets kept the plant busy for ~3 s before they gave up)."""


class ObstacleRefusalKind(enum.Enum):
    """Why an obstacle request was refused."""

    OVERSIZED = "oversized"
    MALFORMED = "malformed"
    NOT_FINITE = "not_finite"
    OUT_OF_RANGE = "out_of_range"
    UNKNOWN_ID = "unknown_id"
    ID_IN_USE = "id_in_use"
    TOO_MANY = "too_many"


class ObstacleRequestError(ValueError):
    """A request that cannot be applied: ``kind`` says why, the message says what."""

    def __init__(self, kind: ObstacleRefusalKind, problem: str) -> None:
        super().__init__(problem)
        self.kind = kind


@dataclasses.dataclass(frozen=True, slots=True)
class AddObstacle:
    """Add a round obstacle; ``obstacle_id`` None: the set's next free id."""

    obstacle: Obstacle
    obstacle_id: int | None = None


@dataclasses.dataclass(frozen=True, slots=True)
class RemoveObstacle:
    """Remove the obstacle with this id."""

    obstacle_id: int


@dataclasses.dataclass(frozen=True, slots=True)
class ClearObstacles:
    """Remove every obstacle."""


ObstacleRequest = AddObstacle | RemoveObstacle | ClearObstacles

_OPERATIONS = ("add", "remove", "clear")
_ADD_KEYS = {"id", "x_m", "y_m", "radius_m"}


class _DocumentError(SourceError):
    """The request is not YAML (only to reuse the project's one YAML parser)."""


def _number(value: Any, key: str, *, limit: float, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"{key} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ObstacleRequestError(ObstacleRefusalKind.NOT_FINITE,
                                   f"{key} must be finite, got {value!r}")
    if abs(number) > limit or (positive and number <= 0.0):
        bounds = f"in (0, {limit:g}]" if positive else f"within +-{limit:g}"
        raise ObstacleRequestError(ObstacleRefusalKind.OUT_OF_RANGE,
                                   f"{key} must be {bounds} m, got {value!r}")
    return number


def checked_obstacle(x_m: Any, y_m: Any, radius_m: Any) -> Obstacle:
    """An obstacle from untrusted values (a request's, the studio page's), checked.

    Raises:
        ObstacleRequestError: a value not a number (``malformed``), not finite
            (``not_finite``), a centre beyond :data:`MAX_OBSTACLE_COORDINATE_M` or a radius
            outside (0, :data:`MAX_OBSTACLE_RADIUS_M`] (``out_of_range``).
    """
    return Obstacle(x_m=_number(x_m, "x_m", limit=MAX_OBSTACLE_COORDINATE_M),
                    y_m=_number(y_m, "y_m", limit=MAX_OBSTACLE_COORDINATE_M),
                    radius_m=_number(radius_m, "radius_m", limit=MAX_OBSTACLE_RADIUS_M,
                                     positive=True))


def _identifier(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"{where} must be an integer id, got {value!r}")
    if not 0 <= value <= MAX_OBSTACLE_ID:
        raise ObstacleRequestError(ObstacleRefusalKind.OUT_OF_RANGE,
                                   f"{where} must be in [0, {MAX_OBSTACLE_ID}], got {value!r}")
    return int(value)


def _nesting(text: str) -> int:
    """The deepest nesting of flow brackets in ``text`` (quotes not parsed: an upper bound)."""
    depth = deepest = 0
    for character in text:
        if character in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif character in "]}":
            depth = max(0, depth - 1)
    return deepest


def _document(text: str) -> Any:
    """JSON first (what the page and :func:`obstacle_request_text` write: YAML 1.1 would read
    a JSON number such as 1e-07 as text), else YAML (what a person types)."""
    if _nesting(text) > MAX_REQUEST_NESTING:
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"nested deeper than {MAX_REQUEST_NESTING} brackets")
    if text.lstrip().startswith("{"):
        try:
            return json.loads(text)
        except (ValueError, RecursionError):
            pass  # a YAML flow mapping such as {remove: 3}
    try:
        document, _lines = parse_yaml(text, "request", _DocumentError, what="obstacle request")
    except _DocumentError as err:
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED, err.problem) from err
    except RecursionError as err:  # nesting beyond the parser's depth
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED, "nested too deeply") from err
    return document


def parse_obstacle_request(text: str) -> ObstacleRequest:
    """One request document (see the module docstring), checked.

    Args:
        text: the String's data: YAML or JSON, one of ``add``, ``remove`` or ``clear``.

    Returns:
        The request (ids and positions not yet checked against the set).

    Raises:
        ObstacleRequestError: oversized, not YAML, not one operation, unknown keys, a value
            of the wrong type, not finite or out of range.
    """
    if len(text) > MAX_REQUEST_CHARS:
        raise ObstacleRequestError(ObstacleRefusalKind.OVERSIZED,
                                   f"{len(text)} characters, more than {MAX_REQUEST_CHARS}")
    document = _document(text)
    if not isinstance(document, Mapping):
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"expected a mapping with one of {list(_OPERATIONS)}, got "
                                   f"{type(document).__name__}")
    keys = list(document)
    if len(keys) != 1 or keys[0] not in _OPERATIONS:
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"expected exactly one of {list(_OPERATIONS)}, got "
                                   f"{[str(key) for key in keys]}")
    operation, value = keys[0], document[keys[0]]
    if operation == "clear":
        if value is not True:
            raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                       f"clear must be true, got {value!r}")
        return ClearObstacles()
    if operation == "remove":
        return RemoveObstacle(_identifier(value, "remove"))
    if not isinstance(value, Mapping):
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"add must be a mapping {{x_m, y_m, radius_m}}, got "
                                   f"{value!r}")
    unknown = sorted(str(key) for key in value if key not in _ADD_KEYS)
    missing = [key for key in ("x_m", "y_m", "radius_m") if key not in value]
    if unknown or missing:
        raise ObstacleRequestError(ObstacleRefusalKind.MALFORMED,
                                   f"add takes {sorted(_ADD_KEYS)}: unknown {unknown}, "
                                   f"missing {missing}")
    obstacle = checked_obstacle(value["x_m"], value["y_m"], value["radius_m"])
    obstacle_id = _identifier(value["id"], "add.id") if "id" in value else None
    return AddObstacle(obstacle, obstacle_id)


def obstacle_request_text(request: ObstacleRequest) -> str:
    """The document :func:`parse_obstacle_request` reads back as ``request`` (JSON)."""
    if isinstance(request, ClearObstacles):
        return json.dumps({"clear": True})
    if isinstance(request, RemoveObstacle):
        return json.dumps({"remove": request.obstacle_id})
    add: dict[str, Any] = {} if request.obstacle_id is None else {"id": request.obstacle_id}
    add.update(x_m=request.obstacle.x_m, y_m=request.obstacle.y_m,
               radius_m=request.obstacle.radius_m)
    return json.dumps({"add": add})


@dataclasses.dataclass(frozen=True, slots=True)
class ObstacleSet:
    """The obstacles of the simulated world now, each with its id (value object).

    Attributes:
        entries: ``(id, obstacle)`` in the order they were added (world frame, m).
        next_id: the id an add without one takes: above every id used in the run so far.
    """

    entries: tuple[tuple[int, Obstacle], ...] = ()
    next_id: int = 0

    @classmethod
    def from_obstacles(cls, obstacles: Iterable[Obstacle]) -> ObstacleSet:
        """The scenario's obstacles with ids 0 .. n-1."""
        entries = tuple(enumerate(obstacles))
        return cls(entries, len(entries))

    @property
    def ids(self) -> tuple[int, ...]:
        """The ids, in order."""
        return tuple(obstacle_id for obstacle_id, _ in self.entries)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """The obstacles, in the order of :attr:`ids`."""
        return tuple(obstacle for _, obstacle in self.entries)

    def apply(self, request: ObstacleRequest, *, max_obstacles: int = MAX_OBSTACLES
              ) -> ObstacleSet:
        """The set after ``request``; this one is unchanged.

        Raises:
            ObstacleRequestError: remove of an id not in the set (``unknown_id``), add of an
                id in use (``id_in_use``) or to a set of ``max_obstacles`` (``too_many``).
        """
        if isinstance(request, ClearObstacles):
            return ObstacleSet((), self.next_id)
        if isinstance(request, RemoveObstacle):
            if request.obstacle_id not in self.ids:
                raise ObstacleRequestError(
                    ObstacleRefusalKind.UNKNOWN_ID,
                    f"no obstacle {request.obstacle_id} to remove (ids: {list(self.ids)})")
            return ObstacleSet(tuple(entry for entry in self.entries
                                     if entry[0] != request.obstacle_id), self.next_id)
        if len(self.entries) >= max_obstacles:
            raise ObstacleRequestError(ObstacleRefusalKind.TOO_MANY,
                                       f"the world already holds {len(self.entries)} "
                                       f"obstacles, the most it takes")
        obstacle_id = self.next_id if request.obstacle_id is None else request.obstacle_id
        if obstacle_id in self.ids:
            raise ObstacleRequestError(ObstacleRefusalKind.ID_IN_USE,
                                       f"obstacle id {obstacle_id} is in use")
        if obstacle_id > MAX_OBSTACLE_ID:
            raise ObstacleRequestError(ObstacleRefusalKind.OUT_OF_RANGE,
                                       f"no id left below {MAX_OBSTACLE_ID}")
        return ObstacleSet((*self.entries, (obstacle_id, request.obstacle)),
                           max(self.next_id, obstacle_id + 1))


def footprint_clearances(pose: Sequence[float], footprint_m: npt.ArrayLike,
                         obstacles: Sequence[Obstacle]) -> npt.NDArray[np.float64]:
    """Signed clearance (m) between the footprint at ``pose`` and each obstacle: the run
    metrics' rule (``analysis.run_metrics.footprint_clearances``) at one pose.

    Args:
        pose: ``(x_m, y_m, yaw_rad)`` of the base frame in the obstacles' frame.
        footprint_m: polygon vertices in the base frame, ``(k, 2)`` (m).
        obstacles: round obstacles in the same frame as the pose.

    Returns:
        ``(len(obstacles),)`` clearances, in the obstacles' order.
    """
    x, y, yaw = (float(value) for value in pose)
    clearances: npt.NDArray[np.float64] = run_metrics.footprint_clearances(
        [x], [y], [yaw], np.asarray(footprint_m, dtype=float), obstacles)[0]
    return clearances


class FootprintClearance:
    """The plant's clearance logic: the footprint against the current obstacles, over a run.

    ``set_obstacles`` when the set changes (it re-checks the last pose), ``observe`` at each
    published step. Clearances in m, signed (negative: the footprint overlaps an obstacle);
    +inf without obstacles.

    The exact clearance (:func:`footprint_clearances`, ~0.1 ms of numpy per pose) runs only
    where it can matter. Every vertex lies within ``reach`` of the base origin, so the
    clearance to a disc is at least ``|centre - origin| - reach - radius``: while that bound
    is above zero a step is not in contact, and while it is also at or above the minimum so
    far the minimum keeps. Poses that pass neither test are evaluated together, exactly, when
    the minimum is read (or every :data:`PENDING_POSES`), and the last pose's clearance when
    it is read: every figure is the exact one, as if each step were evaluated.
    """

    PENDING_POSES = 256
    _BOUND_MARGIN_M = 1e-9  # the bound's rounding, kept on the safe side

    def __init__(self, footprint_m: npt.ArrayLike) -> None:
        self._footprint = np.asarray(footprint_m, dtype=float).reshape(-1, 2)
        if len(self._footprint) < 3 or not np.all(np.isfinite(self._footprint)):
            raise ValueError(f"footprint_m must be 3 or more finite vertices, got "
                             f"{self._footprint.tolist()!r}")
        self._reach_m = float(np.max(np.hypot(self._footprint[:, 0], self._footprint[:, 1])))
        self._obstacles = ObstacleSet()
        self._discs: tuple[tuple[float, float, float], ...] = ()
        self._pose: tuple[float, float, float] | None = None
        # (clearance, nearest id) at the last pose; None: not evaluated yet.
        self._last: tuple[float, int | None] | None = (math.inf, None)
        self._pending: list[tuple[float, float, float]] = []
        self._in_contact = False
        self._min_clearance_m = math.inf
        self.contact_steps = 0

    @property
    def clearance_m(self) -> float:
        """The clearance at the last pose (m)."""
        return self._last_evaluated()[0]

    @property
    def nearest_id(self) -> int | None:
        """The id of the obstacle nearest the footprint at the last pose (None: no obstacle)."""
        return self._last_evaluated()[1]

    @property
    def min_clearance_m(self) -> float:
        """The least clearance of the run so far (m)."""
        self._evaluate_pending()
        return self._min_clearance_m

    @property
    def is_in_contact(self) -> bool:
        """The footprint touches or overlaps an obstacle at the last pose."""
        return self._in_contact

    def set_obstacles(self, obstacles: ObstacleSet) -> None:
        """The set changed: the clearance at the last pose against the new set (an obstacle
        placed onto the vehicle counts in the minimum at once, not as a step in contact)."""
        self._evaluate_pending()  # against the set they were observed with
        self._obstacles = obstacles
        self._discs = tuple((o.x_m, o.y_m, o.radius_m) for o in obstacles.obstacles)
        if self._pose is not None:
            self._evaluate()

    def observe(self, pose: Sequence[float]) -> None:
        """One published step at ``pose`` (x_m, y_m, yaw_rad)."""
        self._pose = x, y, _ = (float(pose[0]), float(pose[1]), float(pose[2]))
        self._last, self._in_contact = None, False
        bound = min((math.hypot(cx - x, cy - y) - radius for cx, cy, radius in self._discs),
                    default=math.inf) - self._reach_m - self._BOUND_MARGIN_M
        if bound <= 0.0:  # possibly in contact: decided now, to count the step
            if self._evaluate() <= 0.0:
                self.contact_steps += 1
        elif bound < self._min_clearance_m:
            self._pending.append(self._pose)
            if len(self._pending) >= self.PENDING_POSES:
                self._evaluate_pending()

    def _last_evaluated(self) -> tuple[float, int | None]:
        if self._last is None:
            self._evaluate()
        assert self._last is not None
        return self._last

    def _evaluate_pending(self) -> None:
        if not self._pending:
            return
        x, y, yaw = zip(*self._pending)
        self._pending.clear()
        clearances = run_metrics.footprint_clearances(x, y, yaw, self._footprint,
                                                      self._obstacles.obstacles)
        self._min_clearance_m = min(self._min_clearance_m, float(np.min(clearances)))

    def _evaluate(self) -> float:
        """The exact clearance at the last pose (which there is)."""
        assert self._pose is not None
        clearances = footprint_clearances(self._pose, self._footprint,
                                          self._obstacles.obstacles)
        if len(clearances) == 0:
            self._last = (math.inf, None)
        else:
            nearest = int(np.argmin(clearances))
            self._last = (float(clearances[nearest]), self._obstacles.ids[nearest])
        self._in_contact = self._last[0] <= 0.0
        self._min_clearance_m = min(self._min_clearance_m, self._last[0])
        return self._last[0]
