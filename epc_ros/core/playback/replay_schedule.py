"""Bag replay timing: which topics play, when each message is due, and the generated /clock.

Pure logic shared by ``epc-ros replay`` and ``ros2 run epc_ros replay`` (the ROS shell is
``epc_ros/nodes/replay.py``). Times are integer nanoseconds: *bag time* is a message's recorded
log time, *wall offset* is the time since playback began. A message logged at ``t`` in a
window starting at ``t0`` is due at wall offset ``(t - t0) / rate`` (plus the loop's start);
the generated clock follows bag time, one tick every ``rate / clock_rate_hz`` seconds of bag
time and, before each message, at that message's log time, so that a subscriber with
``use_sim_time`` never sees a message from its future.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Generic, NamedTuple, TypeVar

from epc_ros.core.parameters import parameter, parameter_schema
from epc_ros.core.units import NS_PER_S

__all__ = [
    "CLOCK_TOPIC",
    "DEVICE_TYPES",
    "device_topics",
    "RECORDED_OUTPUT_TOPICS",
    "ReplayEvent",
    "ReplayParameters",
    "SubscriberWaitParameters",
    "parse_wait_for",
    "ReplayWindow",
    "parse_name_list",
    "pass_length_ns",
    "parse_remaps",
    "remapped",
    "replay_timeline",
    "replay_window",
    "select_topics",
]

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"

DEVICE_TYPES = frozenset({
    "sensor_msgs/msg/Joy",
    "geometry_msgs/msg/WrenchStamped",
    "sensor_msgs/msg/JointState",
})
"""Types a robot's drivers publish: what `into_graph` replays to drive live nodes."""

RECORDED_OUTPUT_TOPICS = frozenset({
    "operator/handle_wrench",  # the simulated person's true wrench: an input of the plant only
})
"""Device-typed topics that are not device data (relative names); never played into the graph."""

T = TypeVar("T")


@parameter_schema
class ReplayParameters:
    """The replay node's parameters (``epc-ros replay`` options map one to one)."""

    bag: str = parameter(
        "", read_only=True,
        description="bag to play: a rosbag2 directory (MCAP or sqlite3) or a bare .mcap file",
    )
    rate: float = parameter(
        1.0, minimum=0.0, exclusive_minimum=True, maximum=1000.0, read_only=True,
        description="playback speed factor (2 = twice as fast as recorded)",
    )
    loop: bool = parameter(False, read_only=True, description="play again from the start "
                           "when the end is reached, until stopped")
    start_offset_s: float = parameter(
        0.0, unit="s", minimum=0.0, read_only=True,
        description="skip this much bag time from the bag's first message",
    )
    duration_s: float = parameter(
        0.0, unit="s", minimum=0.0, read_only=True,
        description="play only this much bag time after the start offset (0: to the end)",
    )
    topics: str = parameter(
        "", read_only=True,
        description="topics to play, comma-separated absolute names (empty: every topic)",
    )
    exclude_topics: str = parameter(
        "", read_only=True, description="topics never to play, comma-separated",
    )
    remap: str = parameter(
        "", read_only=True,
        description="renames, comma-separated `from:=to` (recorded name to published name)",
    )
    clock: bool = parameter(
        True, read_only=True,
        description="publish /clock from the bag time (the recorded /clock is then not "
        "played), so nodes with use_sim_time follow the bag",
    )
    clock_rate_hz: float = parameter(
        100.0, unit="Hz", minimum=0.0, exclusive_minimum=True, maximum=10000.0,
        read_only=True, description="wall rate of /clock between messages",
    )
    into_graph: bool = parameter(
        False, read_only=True,
        description="play only device topics (Joy, WrenchStamped, JointState) and a generated "
        "/clock, so live input, odometry and controller nodes recompute the rest",
    )
    delay_s: float = parameter(
        0.5, unit="s", minimum=0.0, maximum=60.0, read_only=True,
        description="wait this long after creating the publishers (discovery) before playing",
    )

    def __post_init__(self) -> None:
        parse_remaps(self.remap)  # raises ValueError on a malformed entry

    @property
    def plays_clock(self) -> bool:
        """Whether /clock is generated from bag time (always when playing into the graph)."""
        return self.clock or self.into_graph


def parse_name_list(text: str) -> tuple[str, ...]:
    """'/odom, /tf' -> ('/odom', '/tf'); names split on commas or whitespace."""
    return tuple(name for name in text.replace(",", " ").split() if name)


def parse_remaps(text: str) -> dict[str, str]:
    """'/joy:=/chair/joy, /odom:=/odom_rec' -> {'/joy': '/chair/joy', '/odom': '/odom_rec'}.

    Raises:
        ValueError: an entry is not ``from:=to`` with both names non-empty.
    """
    remaps = {}
    for entry in parse_name_list(text):
        source, separator, target = entry.partition(":=")
        if not separator or not source or not target:
            raise ValueError(f"remap entry must be from:=to, got {entry!r}")
        remaps[source] = target
    return remaps


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def remapped(topic: str, remaps: dict[str, str]) -> str:
    """The published name of a recorded topic (names compared as absolute)."""
    absolute = {_absolute(k): _absolute(v) for k, v in remaps.items()}
    return absolute.get(_absolute(topic), topic)


def device_topics(available: dict[str, str]) -> dict[str, str]:
    """The {topic: type} of a bag's topics that hold device data (what `into_graph` plays):
    a DEVICE_TYPES type, and not one of the RECORDED_OUTPUT_TOPICS."""
    not_devices = {_absolute(t) for t in RECORDED_OUTPUT_TOPICS}
    return {topic: msgtype for topic, msgtype in available.items()
            if msgtype in DEVICE_TYPES and _absolute(topic) not in not_devices}


def select_topics(available: dict[str, str], params: ReplayParameters) -> dict[str, str]:
    """The {recorded topic: type} to play.

    Args:
        available: {absolute topic name: type name} recorded in the bag.
        params: the include / exclude lists, clock and into-graph options.

    Returns:
        The subset to play: included (all when the list is empty), not excluded, not the
        recorded /clock when a clock is generated, and, playing into the graph, only device
        types (recorded outputs such as odom, user_intent, epc/state and commands are left
        for the live nodes to recompute).
    """
    wanted = {_absolute(t) for t in parse_name_list(params.topics)}
    excluded = {_absolute(t) for t in parse_name_list(params.exclude_topics)}
    devices = device_topics(available)
    chosen = {}
    for topic, msgtype in available.items():
        name = _absolute(topic)
        if (wanted and name not in wanted) or name in excluded:
            continue
        if params.plays_clock and name == CLOCK_TOPIC:
            continue
        if params.into_graph and topic not in devices:
            continue
        chosen[topic] = msgtype
    return chosen


class ReplayWindow(NamedTuple):
    """The bag-time span played: [start_ns, stop_ns) (stop None: to the end)."""

    start_ns: int
    stop_ns: int | None


def replay_window(bag_start_ns: int, params: ReplayParameters) -> ReplayWindow:
    """The span selected by ``start_offset_s`` and ``duration_s`` of a bag starting at
    ``bag_start_ns``."""
    start = bag_start_ns + round(params.start_offset_s * NS_PER_S)
    stop = start + round(params.duration_s * NS_PER_S) if params.duration_s > 0 else None
    return ReplayWindow(start, stop)


class ReplayEvent(NamedTuple, Generic[T]):
    """Something to publish at ``wall_offset_ns`` after playback began: a message
    (``item``), or a clock tick (``item`` None) reading ``bag_time_ns``."""

    wall_offset_ns: int
    bag_time_ns: int
    item: T | None


def replay_timeline(
    messages: Iterable[tuple[int, T]],
    window: ReplayWindow,
    *,
    rate: float,
    clock_rate_hz: float | None,
    loop_offset_ns: int = 0,
) -> Iterator[ReplayEvent[T]]:
    """Messages and clock ticks in the order they are due.

    Args:
        messages: (log time ns, item) in log-time order (already limited to the window).
        window: the bag-time span played; wall offset 0 is its start.
        rate: playback speed factor (> 0).
        clock_rate_hz: wall rate of clock ticks between messages; None: no clock.
        loop_offset_ns: wall offset at which this pass begins (loops follow each other).

    Yields:
        ReplayEvent, wall offsets non-decreasing; a clock tick at the window start, ticks at
        the clock period, and one at each message's log time that is ahead of the last tick
        (published just before the message).
    """
    if rate <= 0.0:
        raise ValueError(f"rate must be > 0, got {rate!r}")
    start_ns = window.start_ns

    def wall(bag_time_ns: int) -> int:
        return loop_offset_ns + round((bag_time_ns - start_ns) / rate)

    clock_period_ns = (max(1, round(rate * NS_PER_S / clock_rate_hz))
                       if clock_rate_hz else None)
    last_clock_ns: int | None = None
    next_tick_ns = start_ns
    for log_time_ns, item in messages:
        if clock_period_ns is not None:
            while next_tick_ns < log_time_ns:
                yield ReplayEvent(wall(next_tick_ns), next_tick_ns, None)
                last_clock_ns = next_tick_ns
                next_tick_ns += clock_period_ns
            if last_clock_ns is None or log_time_ns > last_clock_ns:
                yield ReplayEvent(wall(log_time_ns), log_time_ns, None)
                last_clock_ns = log_time_ns
                next_tick_ns = log_time_ns + clock_period_ns
        yield ReplayEvent(wall(log_time_ns), log_time_ns, item)
    if clock_period_ns is not None and window.stop_ns is not None:
        # A window longer than its messages still runs its clock to the end.
        while next_tick_ns < window.stop_ns:
            yield ReplayEvent(wall(next_tick_ns), next_tick_ns, None)
            next_tick_ns += clock_period_ns


def pass_length_ns(window: ReplayWindow, last_log_ns: int, rate: float) -> int:
    """Wall length (ns) of one pass, the next loop's offset: to the window's stop (or the last
    message), plus 1 ns so that two passes never share an instant."""
    end = window.stop_ns if window.stop_ns is not None else last_log_ns
    return round(max(end - window.start_ns, 0) / rate) + 1


def parse_wait_for(text: str) -> dict[str, int]:
    """'/joy:2, /odom' -> {'/joy': 2, '/odom': 1}: topics and how many subscribers to await.

    Raises:
        ValueError: a count that is not an integer >= 1 (names the entry).
    """
    wanted = {}
    for entry in parse_name_list(text):
        topic, separator, count = entry.rpartition(":") if ":" in entry else (entry, "", "1")
        try:
            number = int(count)
        except ValueError:
            number = 0
        if not topic or number < 1:
            raise ValueError(f"wait.for_topics entry {entry!r} is not TOPIC or TOPIC:N "
                             "with N >= 1")
        wanted[topic] = number
    return wanted


@parameter_schema
class SubscriberWaitParameters:
    """How long the replay node waits for subscribers before playing (so no start is lost).

    """

    timeout_s: float = parameter(
        5.0, unit="s", minimum=0.0, maximum=600.0, read_only=True,
        description="longest wait, after delay_s, until every topic with a subscription in "
        "the graph is matched by its publisher and the for_topics subscribers are there",
    )
    for_topics: str = parameter(
        "", read_only=True,
        description="subscribers to wait for, comma-separated `topic` or `topic:N` (recorded "
        "or published names; N subscribers, default 1); not matched in time: nothing plays",
    )

    def __post_init__(self) -> None:
        parse_wait_for(self.for_topics)  # raises ValueError on a malformed entry

    @property
    def subscriber_counts(self) -> dict[str, int]:
        """`for_topics` as {topic: subscribers to wait for}."""
        return parse_wait_for(self.for_topics)
