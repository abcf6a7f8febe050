"""Simulated faults: a schedule (YAML, file:line errors) and what each fault does to a sample.

A fault schedule lists, in simulated time, what goes wrong and for how long::

    faults:
      - {at_s: 7.0, kind: nan, topic: joy, duration_s: 0.5}
      - {at_s: 7.5, kind: neutral, topic: joy, duration_s: 1.0}   # the person lets go
      - {at_s: 11.0, kind: drop, topic: odom, duration_s: 0.6}
      - {at_s: 20.0, kind: encoder_stuck, topic: joint_states, joint: glide_wheel_1,
         duration_s: 3.0}
      - {at_s: 30.0, kind: kill, node: controller}
      - {at_s: 31.5, kind: restart, node: controller}

Sample faults (``topic`` given) are applied by the ``fault_injector`` node, which relays a
device topic to its consumer; a sample is faulted when its own header stamp (simulated time)
lies in ``[at_s, at_s + duration_s)``, so a run is reproducible whatever the machine load.
Process faults (``node`` given: ``kill``, ``restart``) are carried out by the campaign runner
(``epc-ros faults``). ``neutral`` and ``deflect`` are not faults but the person's hand: the
recovery rule asks for a neutral joystick after a fault, and ``deflect`` holds it pushed at
start-up.

The functions here are pure: (fault, sample values) -> faulted values.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from epc_ros.core.files.yaml_source import SourceError, line_of, parse_yaml
from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S

__all__ = [
    "FaultKind",
    "Fault",
    "FaultScheduleError",
    "FaultInjectorParameters",
    "SAMPLE_KINDS",
    "PROCESS_KINDS",
    "TOPIC_KINDS",
    "load_fault_schedule",
    "load_fault_schedule_yaml",
    "active_fault",
    "faulted_stamp_ns",
    "faulted_values",
    "faulted_frame_id",
    "faulted_axes",
    "faulted_positions",
]



class FaultKind(str, enum.Enum):
    """What goes wrong."""

    DROP = "drop"                    # the stream stops (device or node lost)
    NAN = "nan"                      # every value NaN
    INF = "inf"                      # every value +inf
    ABSURD = "absurd"                # values far outside any physical range (x value, 1e6)
    SATURATE = "saturate"            # F/T reading pinned at the sensor range (value, N)
    FUTURE_STAMP = "future_stamp"    # stamp moved ahead by value s (default 1 s)
    PAST_STAMP = "past_stamp"        # stamp moved back by value s (default 1 s)
    WRONG_FRAME = "wrong_frame"      # header.frame_id replaced
    ENCODER_STUCK = "encoder_stuck"  # one joint's position frozen at its onset value
    ENCODER_SLIP = "encoder_slip"    # one joint's position runs fast by a factor (value)
    NEUTRAL = "neutral"              # the person centres the joystick / lets go of the handle
    DEFLECT = "deflect"              # the joystick held pushed forward (value, axis units)
    KILL = "kill"                    # a node process is killed (SIGKILL)
    RESTART = "restart"              # a killed node process is started again


PROCESS_KINDS = frozenset({FaultKind.KILL, FaultKind.RESTART})
SAMPLE_KINDS = frozenset(FaultKind) - PROCESS_KINDS

TOPIC_KINDS: Mapping[str, frozenset[FaultKind]] = {
    "joy": frozenset({FaultKind.DROP, FaultKind.NAN, FaultKind.INF, FaultKind.ABSURD,
                      FaultKind.FUTURE_STAMP, FaultKind.PAST_STAMP, FaultKind.WRONG_FRAME,
                      FaultKind.NEUTRAL, FaultKind.DEFLECT}),
    "ft_sensor/wrench": frozenset({FaultKind.DROP, FaultKind.NAN, FaultKind.INF,
                                   FaultKind.ABSURD, FaultKind.SATURATE,
                                   FaultKind.FUTURE_STAMP, FaultKind.PAST_STAMP,
                                   FaultKind.WRONG_FRAME, FaultKind.NEUTRAL}),
    "odom": frozenset({FaultKind.DROP, FaultKind.NAN, FaultKind.INF,
                       FaultKind.FUTURE_STAMP, FaultKind.PAST_STAMP, FaultKind.WRONG_FRAME}),
    "operator/handle_wrench": frozenset({FaultKind.NEUTRAL}),
    "joint_states": frozenset({FaultKind.DROP, FaultKind.NAN, FaultKind.FUTURE_STAMP,
                               FaultKind.PAST_STAMP, FaultKind.ENCODER_STUCK,
                               FaultKind.ENCODER_SLIP}),
}
"""The device topics the injector can relay, and the faults that make sense on each."""

DEFAULT_VALUES: Mapping[FaultKind, float] = {
    FaultKind.ABSURD: 1.0e6,
    FaultKind.SATURATE: 1.0e3,
    FaultKind.FUTURE_STAMP: 1.0,
    FaultKind.PAST_STAMP: 1.0,
    FaultKind.ENCODER_SLIP: 3.0,
    FaultKind.DEFLECT: 1.0,
}

WRONG_FRAME_ID = "not_the_expected_frame"

_KEYS = {"at_s", "kind", "topic", "node", "joint", "duration_s", "value", "label", "signal"}
SIGNALS = ("SIGKILL", "SIGTERM", "SIGINT")


@parameter_schema
class FaultInjectorParameters:
    """The fault_injector node (simulation only): what it relays and which faults it applies."""

    schedule_file: str = parameter(
        "", read_only=True,
        description="fault schedule YAML (see epc_ros/core/sim/fault_injection.py); empty: relay "
        "unchanged",
    )
    topics: str = parameter(
        "", read_only=True,
        description="comma-separated device topics relayed from <input_prefix>/<topic> to "
        "<topic> (joy, ft_sensor/wrench, odom, joint_states); empty: those the schedule names",
    )
    input_prefix: str = parameter(
        "sim/raw", read_only=True,
        description="where the true streams are published (the producers are remapped there)",
    )
    joystick_forward_axis: int = parameter(
        1, minimum=0, maximum=16, read_only=True,
        description="Joy axis a 'deflect' fault pushes (the input node's joystick.forward_axis)",
    )
    sensor_force_range_n: float = parameter(
        150.0, unit="N", minimum=0.0, exclusive_minimum=True, read_only=True,
        description="F/T range a 'saturate' fault pins force.x at (the input node's "
        "wrench.sensor_force_range_n)",
    )

    def topic_list(self, faults: Sequence[Fault]) -> tuple[str, ...]:
        """The relayed topics (the schedule's when ``topics`` is empty); validated."""
        named = [t.strip() for t in self.topics.split(",") if t.strip()]
        topics = tuple(named) if named else tuple(sorted({f.topic for f in faults if f.topic}))
        for topic in topics:
            if topic not in TOPIC_KINDS:
                raise ValueError(f"FaultInjectorParameters.topics: {topic!r} is not one of "
                                 f"{sorted(TOPIC_KINDS)}")
        return topics


class FaultScheduleError(SourceError):
    """A fault schedule is invalid; the message starts ``<file>:<line>:``."""


@dataclasses.dataclass(frozen=True, slots=True)
class Fault:
    """One scheduled fault.

    at_s: onset in simulated time (s, the plant's clock). kind: what happens.
    topic: the relayed device topic (sample faults) or "" (process faults).
    node: the node process to kill or restart (process faults) or "".
    joint: the joint an encoder fault affects ("" otherwise).
    duration_s: how long a sample fault lasts (s); 0 for process faults.
    value: the kind's magnitude (see FaultKind; DEFAULT_VALUES when not given).
    label: a name for reports (default ``kind topic`` or ``kind node``).
    signal: how a ``kill`` stops the node: SIGKILL (default), SIGTERM or SIGINT.
    """

    at_s: float
    kind: FaultKind
    topic: str = ""
    node: str = ""
    joint: str = ""
    duration_s: float = 0.0
    value: float = math.nan
    label: str = ""
    signal: str = "SIGKILL"

    @property
    def start_ns(self) -> int:
        return round(self.at_s * NS_PER_S)

    @property
    def end_ns(self) -> int:
        return round((self.at_s + self.duration_s) * NS_PER_S)

    @property
    def magnitude(self) -> float:
        """``value``, or the kind's default."""
        return self.value if math.isfinite(self.value) else DEFAULT_VALUES.get(self.kind, 0.0)

    @property
    def name(self) -> str:
        """How reports name it."""
        return self.label or f"{self.kind.value} {self.topic or self.node}".strip()

    def is_active(self, stamp_ns: int) -> bool:
        """Whether a sample stamped ``stamp_ns`` (simulated ns) is faulted."""
        return self.start_ns <= stamp_ns < self.end_ns


def _fail(filename: str, lines, field: tuple[Any, ...], problem: str) -> FaultScheduleError:
    return FaultScheduleError(filename, line_of(field, lines), problem)


def _number(value: Any, filename: str, lines, field, *, minimum: float | None = None) -> float:
    name = ".".join(str(part) for part in field)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            float(value)):
        raise _fail(filename, lines, field, f"{name} must be a finite number, got {value!r}")
    if minimum is not None and float(value) < minimum:
        raise _fail(filename, lines, field, f"{name} must be >= {minimum:g}, got {value!r}")
    return float(value)


def _text(value: Any, filename: str, lines, field) -> str:
    if not isinstance(value, str) or not value.strip():
        name = ".".join(str(part) for part in field)
        raise _fail(filename, lines, field, f"{name} must be a non-empty string, got {value!r}")
    return value.strip()


def _fault(item: Any, index: int, filename: str, lines) -> Fault:
    field: tuple[Any, ...] = ("faults", index)
    if not isinstance(item, Mapping):
        raise _fail(filename, lines, field, f"faults[{index}] must be a mapping")
    for key in item:
        if key not in _KEYS:
            raise _fail(filename, lines, field + (key, "<key>"),
                        f"unknown key {key!r} in faults[{index}], expected one of "
                        f"{sorted(_KEYS)}")
    for key in ("at_s", "kind"):
        if key not in item:
            raise _fail(filename, lines, field, f"faults[{index}] needs {key!r}")
    at_s = _number(item["at_s"], filename, lines, field + ("at_s",), minimum=0.0)
    kind_text = _text(item["kind"], filename, lines, field + ("kind",))
    try:
        kind = FaultKind(kind_text)
    except ValueError as err:
        raise _fail(filename, lines, field + ("kind",),
                    f"faults[{index}].kind must be one of {[k.value for k in FaultKind]}, "
                    f"got {kind_text!r}") from err
    topic = node = joint = ""
    duration_s = 0.0
    if kind in PROCESS_KINDS:
        if "node" not in item or "topic" in item:
            raise _fail(filename, lines, field,
                        f"faults[{index}] ({kind.value}) names a node, not a topic")
        node = _text(item["node"], filename, lines, field + ("node",))
    else:
        if "topic" not in item or "node" in item:
            raise _fail(filename, lines, field,
                        f"faults[{index}] ({kind.value}) names a topic, not a node")
        topic = _text(item["topic"], filename, lines, field + ("topic",))
        if topic not in TOPIC_KINDS:
            raise _fail(filename, lines, field + ("topic",),
                        f"faults[{index}].topic must be one of {sorted(TOPIC_KINDS)}, "
                        f"got {topic!r}")
        if kind not in TOPIC_KINDS[topic]:
            raise _fail(filename, lines, field + ("kind",),
                        f"faults[{index}]: {kind.value} does not apply to {topic} (it takes "
                        f"{sorted(k.value for k in TOPIC_KINDS[topic])})")
        if "duration_s" not in item:
            raise _fail(filename, lines, field, f"faults[{index}] needs 'duration_s'")
        duration_s = _number(item["duration_s"], filename, lines, field + ("duration_s",),
                             minimum=0.0)
        if duration_s == 0.0:
            raise _fail(filename, lines, field + ("duration_s",),
                        f"faults[{index}].duration_s must be > 0")
    if kind in (FaultKind.ENCODER_STUCK, FaultKind.ENCODER_SLIP):
        if "joint" not in item:
            raise _fail(filename, lines, field, f"faults[{index}] ({kind.value}) needs 'joint'")
        joint = _text(item["joint"], filename, lines, field + ("joint",))
    elif "joint" in item:
        raise _fail(filename, lines, field + ("joint", "<key>"),
                    f"faults[{index}]: only encoder faults take a joint")
    value = math.nan
    if "value" in item:
        value = _number(item["value"], filename, lines, field + ("value",))
    signal_name = item.get("signal", "SIGKILL")
    if kind is not FaultKind.KILL and "signal" in item:
        raise _fail(filename, lines, field + ("signal", "<key>"),
                    f"faults[{index}]: only a kill takes a signal")
    if signal_name not in SIGNALS:
        raise _fail(filename, lines, field + ("signal",),
                    f"faults[{index}].signal must be one of {list(SIGNALS)}, "
                    f"got {signal_name!r}")
    label = item.get("label", "")
    if not isinstance(label, str):
        raise _fail(filename, lines, field + ("label",), f"faults[{index}].label must be text")
    return Fault(at_s=at_s, kind=kind, topic=topic, node=node, joint=joint,
                 duration_s=duration_s, value=value, label=label, signal=signal_name)


def load_fault_schedule_yaml(text: str, *, filename: str = "<string>") -> tuple[Fault, ...]:
    """The faults of a schedule document (``faults: [...]``), sorted by onset.

    Raises:
        FaultScheduleError (a ValueError): ``"<file>:<line>: <problem>"``.
    """
    data, lines = parse_yaml(text, filename, FaultScheduleError, what="fault schedule")
    if not isinstance(data, Mapping) or set(data) != {"faults"}:
        raise FaultScheduleError(filename, 1, "a fault schedule is a mapping with one key, "
                                              "'faults' (a list)")
    items = data["faults"]
    if not isinstance(items, list):
        raise _fail(filename, lines, ("faults",), "faults must be a list")
    faults = [_fault(item, index, filename, lines) for index, item in enumerate(items)]
    return tuple(sorted(faults, key=lambda fault: fault.at_s))


def load_fault_schedule(path: str | os.PathLike[str]) -> tuple[Fault, ...]:
    """Load a fault schedule file (see the module docstring).

    Raises:
        FaultScheduleError: invalid content. OSError: the file cannot be read.
    """
    filename = os.fspath(path)
    with open(filename, encoding="utf-8") as stream:
        return load_fault_schedule_yaml(stream.read(), filename=filename)


def active_fault(faults: Sequence[Fault], topic: str, stamp_ns: int) -> Fault | None:
    """The first fault of ``topic`` active at ``stamp_ns`` (simulated ns), or None."""
    for fault in faults:
        if fault.topic == topic and fault.is_active(stamp_ns):
            return fault
    return None


def faulted_stamp_ns(fault: Fault | None, stamp_ns: int) -> int:
    """The stamp a faulted sample carries (moved for FUTURE_STAMP / PAST_STAMP)."""
    if fault is None:
        return stamp_ns
    shift = round(fault.magnitude * NS_PER_S)
    if fault.kind is FaultKind.FUTURE_STAMP:
        return stamp_ns + shift
    if fault.kind is FaultKind.PAST_STAMP:
        return max(stamp_ns - shift, 0)
    return stamp_ns


def faulted_frame_id(fault: Fault | None, frame_id: str) -> str:
    """The frame_id a faulted sample carries."""
    if fault is not None and fault.kind is FaultKind.WRONG_FRAME:
        return WRONG_FRAME_ID
    return frame_id


def faulted_values(fault: Fault | None, values: Sequence[float], *, limit: float = 1.0
                   ) -> list[float]:
    """A sample's numbers (axes, wrench, pose...) as the fault makes them.

    Args:
        fault: the active fault (None: unchanged).
        values: the true values.
        limit: the sensor's range, for SATURATE (each value pinned at +-limit by its sign;
            the fault's value replaces it when given).

    Returns:
        The faulted values (DEFLECT and NEUTRAL: see :func:`faulted_axes`).
    """
    values = [float(value) for value in values]
    if fault is None:
        return values
    kind = fault.kind
    if kind is FaultKind.NAN:
        return [math.nan] * len(values)
    if kind is FaultKind.INF:
        return [math.inf] * len(values)
    if kind is FaultKind.ABSURD:
        return [fault.magnitude * (1.0 if value >= 0.0 else -1.0) for value in values]
    if kind is FaultKind.SATURATE:
        range_ = fault.value if math.isfinite(fault.value) else limit
        return [math.copysign(range_, value) for value in values]
    if kind is FaultKind.NEUTRAL:
        return [0.0] * len(values)
    return values


def faulted_axes(fault: Fault | None, lateral: float, forward: float) -> tuple[float, float]:
    """A joystick's (lateral, forward) axes as the fault (or the person's hand) makes them."""
    if fault is not None and fault.kind is FaultKind.DEFLECT:
        return 0.0, fault.magnitude
    lateral_out, forward_out = faulted_values(fault, (lateral, forward))
    return lateral_out, forward_out


def faulted_positions(fault: Fault | None, names: Sequence[str], positions: Sequence[float],
                      onset: Mapping[str, float]) -> list[float]:
    """Encoder positions (rad) as an encoder fault makes them.

    Args:
        fault: the active fault (None: unchanged).
        names, positions: the joint names and true cumulative positions.
        onset: each joint's true position at the fault's onset (the stuck value, and the
            start of the slip).
    """
    positions = [float(value) for value in positions]
    if fault is None:
        return positions
    if fault.kind is FaultKind.NAN:
        return [math.nan] * len(positions)
    if fault.joint not in names:
        return positions
    index = list(names).index(fault.joint)
    start = onset.get(fault.joint, positions[index])
    if fault.kind is FaultKind.ENCODER_STUCK:
        positions[index] = start
    elif fault.kind is FaultKind.ENCODER_SLIP:
        positions[index] = start + fault.magnitude * (positions[index] - start)
    return positions
