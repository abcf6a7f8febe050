"""The replay node: publish a recorded bag's topics with their recorded timing and QoS, and /clock.

Like ``ros2 bag play``: rate factor, loop, start offset, duration, topic include/exclude,
remapping, and a /clock generated from bag time so that nodes with ``use_sim_time`` follow the
bag (see epc_ros/core/playback/replay_schedule.py for the timing rules). Each message's CDR
bytes are published as they were recorded (``Publisher.publish(bytes)``; the Python class of each
type is needed only to create its publisher), so any type installed for Python replays, standard
or the project's. A topic whose bag definition differs from the installed one (another
distribution, an older msg_defs) is converted message by message (decoded with the bag's
definition, encoded with the installed one: fields by name, missing ones at their defaults; one
warning per topic), or skipped with the reason: bytes a subscriber cannot decode are never
published. Each topic's QoS is the one its publishers offered when it was recorded (rosbag2
metadata or the MCAP channel): reliable if any publisher was, transient-local if all were (keeping
the bag's count of its messages, at most 100, for late subscribers). ``into_graph`` plays only
device topics (Joy, WrenchStamped, JointState) plus the generated clock, so live input, odometry
and controller nodes recompute everything else; a bag without device topics then plays only the
clock, over its whole span, with a warning. ``epc-ros replay`` runs this same node. The node
exits when the bag has played (unless ``loop``), with a :class:`ReplayExit` status saying whether
anything played. No start is lost: after ``delay_s`` the player waits (up to ``wait.timeout_s``)
until every publisher is matched by as many subscribers as the graph shows on its topic, and by the
``wait.for_topics`` ones, which must match (else nothing plays). Subscribers not yet discovered
when the wait ends are not waited for: name them in ``wait.for_topics`` to be sure. A damaged bag
(truncated, a corrupt chunk) plays up to its damage, with a warning saying where.
"""

from __future__ import annotations

import enum
import sys
import threading
import time
from collections.abc import Callable

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from epc_ros.bag.conversion import ConversionError, MessageConverter
from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.core.playback.replay_schedule import (
    CLOCK_TOPIC,
    DEVICE_TYPES,
    ReplayParameters,
    ReplayWindow,
    SubscriberWaitParameters,
    device_topics,
    parse_remaps,
    pass_length_ns,
    remapped,
    replay_timeline,
    replay_window,
    select_topics,
)
from epc_ros.core.units import NS_PER_S
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.conversions import ns_to_stamp
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Level
from epc_ros.ros_io.endpoints import message_class
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import StopRequest, run_node
from epc_ros.ros_io.parameters import declare_node_parameters
from epc_ros.ros_io.qos import STREAM, replay_qos

__all__ = ["ReplayExit", "ReplayNode", "main", "message_class"]

LONGEST_WAIT_S = 0.1  # a stop request is noticed within this while waiting for a due time
MATCH_POLL_S = 0.05  # how often subscriber matching is checked while waiting for it
MATCH_SETTLE_S = 0.3  # s after the publishers matched, for the subscribers' side of the match

class ReplayExit(enum.IntEnum):
    """The replay process's exit status: whether anything played."""

    PLAYED = 0
    """Messages were published (the whole window, or until a requested stop)."""
    NOTHING_PLAYED = 1
    """No message of the bag was published (the generated /clock may have run): none selected
    or in the window (``into_graph`` on a bag without device topics), or the subscribers
    named by ``wait.for_topics`` did not match in time."""
    BAD_CONFIGURATION = 2
    """A bad parameter or a bag that cannot be opened (run_node's status)."""
    STOPPED_BY_ERROR = 3
    """Some messages were published, then a read error ended playback."""


class ReplayNode(Node):
    """Plays one bag (see the module docstring); calls ``on_finished`` when it has played."""

    def __init__(self, *, on_finished: Callable[[], None] | None = None,
                 **node_options) -> None:
        """Args: on_finished: called once the bag has played; node_options: passed to
        rclpy's Node (context, parameter_overrides)."""
        super().__init__("replay", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["replay"])
        self.parameters: ReplayParameters = values[""]
        self.wait_parameters: SubscriberWaitParameters = values["wait"]
        self.on_finished = on_finished
        self._stop = threading.Event()
        self.published_count = 0
        self.clock_count = 0
        self.exit_status = ReplayExit.NOTHING_PLAYED
        if not self.parameters.bag:
            # Idle rather than exit, like the controller without a path: the node stays
            # inspectable (parameters, diagnostics) and says what is missing.
            self._log.error("no bag to play: set -p bag:=<directory or .mcap>")
            self.diagnostics = DiagnosticsPublisher(self)
            self.diagnostics.report(Level.ERROR, "no bag to play (parameter bag is empty)")
            self.reader = None
            self._thread = None
            return
        self.reader = BagReader(self.parameters.bag)
        try:
            self.reader.open()
        except BagReadError as err:
            raise ValueError(f"replay: cannot play bag: {err}") from err
        for damage in self.reader.damage:
            self._log.warning(f"bag damaged, playing what precedes it: {damage}")
        self.skipped_topics: dict[str, str] = {}
        self.converters: dict[str, MessageConverter] = {}
        self.unconverted_counts: dict[str, int] = {}
        self.publishers_by_topic = {}
        remaps = parse_remaps(self.parameters.remap)
        available = {name: info.msgtype for name, info in self.reader.topics.items()}
        if self.parameters.into_graph and not device_topics(available):
            self._log.warning(
                f"into_graph: the bag holds no device topic ({', '.join(sorted(DEVICE_TYPES))}"
                f"): only /clock is published, from bag time "
                f"{self.reader.start_ns / NS_PER_S:.3f} s to {self.reader.end_ns / NS_PER_S:.3f}"
                " s; the live nodes get no input from it")
        for topic, msgtype in select_topics(available, self.parameters).items():
            self.create_replay_publisher(topic, msgtype, remapped(topic, remaps))
        self.clock_publisher = (self.create_publisher(
            Clock, remapped(CLOCK_TOPIC, remaps), STREAM) if self.parameters.plays_clock
            else None)
        self.diagnostics = DiagnosticsPublisher(self)
        self.diagnostics.report(Level.OK, f"playing {self.parameters.bag}",
                                topics=len(self.publishers_by_topic),
                                damaged=bool(self.reader.damage))
        self._thread = threading.Thread(target=self.play, name="replay", daemon=True)
        self._thread.start()

    def create_replay_publisher(self, topic: str, msgtype: str, published_name: str) -> None:
        """A publisher with the recorded QoS, or a warning when the type is not installed."""
        try:
            cls = message_class(msgtype)
        except ImportError as err:
            self.skipped_topics[topic] = msgtype
            self._log.warning(f"not playing {topic}: {err}")
            return
        if msgtype in self.reader.types_differing_from_installed:
            reason = self.prepare_conversion(topic, msgtype, cls)
            if reason:
                self.skipped_topics[topic] = msgtype
                self._log.warning(f"not playing {topic}: {reason}")
                return
        qos = replay_qos(self.reader.topics[topic])
        self.publishers_by_topic[topic] = self.create_publisher(cls, published_name, qos)
        self._log.info(
            f"playing {topic} -> {published_name} ({msgtype}, "
            f"{qos.reliability.name.lower()}, {qos.durability.name.lower()})")

    def prepare_conversion(self, topic: str, msgtype: str, cls: type) -> str:
        """Convert a topic whose bag definition differs from the installed one (one warning);
        returns why it cannot be played instead ('' when it can)."""
        try:
            converter = self.reader.converter(msgtype)
        except ConversionError as err:
            return f"the bag's {msgtype} differs from the installed one and {err}"
        installed_fields = set(cls.get_fields_and_field_types())
        known_fields = {name for name, _desc in converter.target.fielddefs[msgtype][1]}
        if installed_fields != known_fields:
            return (f"the bag's {msgtype} differs from the installed one, and the installed "
                    f"Python type's fields {sorted(installed_fields)} are not the typestore's "
                    f"{sorted(known_fields)}: no conversion is safe")
        self.converters[topic] = converter
        self._log.warning(
            f"converting {topic}: the bag's {msgtype} differs from the installed one "
            f"({'; '.join(converter.differences)}): fields matched by name, missing ones at "
            "their defaults")
        return ""

    # ------------------------------------------------------------------- the player thread
    def play(self) -> None:
        """Publish every due event, pass after pass when looping; then report and finish."""
        params = self.parameters
        try:
            if self._stop.wait(params.delay_s):
                return
            if not self.published_publishers():
                # No selected topic and no /clock: waiting for subscribers would only delay it.
                self._log.error("nothing played: no topic of the bag is selected and "
                                "/clock is off")
                self.diagnostics.report(Level.ERROR, "nothing played: nothing selected")
                return
            window = replay_window(self.reader.start_ns, params)
            if window.start_ns > self.reader.end_ns:
                # Nothing of the bag (not even a /clock tick) lies in it: said at once.
                self._log.error("nothing played: the window starts after the bag's "
                                "last message (start_offset_s)")
                self.diagnostics.report(Level.ERROR, "nothing played: window outside the bag")
                return
            if not self.wait_for_subscribers():
                return
            if not self.publishers_by_topic and window.stop_ns is None:
                # No message to carry the clock along: it runs over the bag's span by itself.
                window = ReplayWindow(window.start_ns, self.reader.end_ns + 1)
            loop_offset_ns = 0
            started_ns = time.monotonic_ns()
            while not self._stop.is_set():
                last_log_ns = self.play_pass(window, started_ns, loop_offset_ns)
                if not params.loop or last_log_ns is None:
                    break
                loop_offset_ns += pass_length_ns(window, last_log_ns, params.rate)
            self.wait_for_delivery()
            self._log.info(f"bag played: {self.published_count} messages")
            self.diagnostics.report(Level.OK, "bag played", published=self.published_count)
            if self.published_count:
                self.exit_status = ReplayExit.PLAYED
            else:
                clock = (f" (only the generated /clock: {self.clock_count} ticks)"
                         if self.clock_count else "")
                self._log.error("nothing played: no message of the selected topics "
                                f"in the window{clock}")
        except Exception as err:  # noqa: BLE001 - a read error ends playback, loudly
            self._log.error(f"replay stopped: {err}")
            self.diagnostics.report(Level.ERROR, f"replay stopped: {err}")
            if self.published_count:
                self.exit_status = ReplayExit.STOPPED_BY_ERROR
        finally:
            if self.on_finished is not None and not self._stop.is_set():
                self.on_finished()

    def wait_for_subscribers(self) -> bool:
        """Wait (up to wait.timeout_s) until every publisher is matched by as many subscribers
        as the graph holds on its topic, and the wait.for_topics ones are there.

        Returns False (nothing is to play) when stopped, or when a wait.for_topics topic is
        not matched in time; graph subscribers still unmatched then only warn (a QoS that
        cannot match, a node still starting).
        """
        required = self.required_subscribers()
        if required is None:
            return False
        deadline_ns = time.monotonic_ns() + int(self.wait_parameters.timeout_s * NS_PER_S)
        nodes_seen_ns = None
        while True:
            unmatched = self.unmatched_publishers(required)
            # A graph showing no other node at all has most likely not been discovered yet
            # (Fast DDS can take a few seconds to announce a new participant): nothing to
            # match is not yet a reason to play. A node's endpoints come a moment after it.
            if nodes_seen_ns is None and self.sees_other_nodes():
                nodes_seen_ns = time.monotonic_ns()
            if not unmatched and (nodes_seen_ns is None or time.monotonic_ns() - nodes_seen_ns
                                  < MATCH_SETTLE_S * NS_PER_S):
                if time.monotonic_ns() >= deadline_ns:
                    if nodes_seen_ns is None:
                        self._log.warning(
                            f"no other node discovered within {self.wait_parameters.timeout_s} "
                            "s (wait.timeout_s): playing to an empty graph")
                    return True
                if self._stop.wait(MATCH_POLL_S):
                    return False
                continue
            if not unmatched:
                # DDS matches each side on its own discovery: the subscriber may not have
                # matched this publisher yet, and a volatile one would miss what comes first.
                has_subscribers = any(p.get_subscription_count()
                                      for p in self.published_publishers().values())
                return not (has_subscribers and self._stop.wait(MATCH_SETTLE_S))
            if time.monotonic_ns() >= deadline_ns:
                break
            if self._stop.wait(MATCH_POLL_S):
                return False
        missing = "; ".join(f"{name}: {matched} of {wanted} subscribers matched"
                            for name, (matched, wanted) in sorted(unmatched.items()))
        if any(name in required for name in unmatched):
            self._log.error(
                f"nothing played: subscribers not matched after {self.wait_parameters.timeout_s}"
                f" s (wait.timeout_s): {missing}")
            self.diagnostics.report("error", f"subscribers not matched: {missing}")
            return False
        self._log.warning(f"playing although not every subscriber matched after "
                          f"{self.wait_parameters.timeout_s} s: {missing}")
        return True

    def wait_for_delivery(self) -> None:
        """Wait (up to wait.timeout_s) until the reliable subscribers acknowledged every
        message: the node exits next, and a writer deleted with messages in flight loses
        the bag's last ones."""
        timeout = Duration(nanoseconds=int(self.wait_parameters.timeout_s * NS_PER_S))
        for publisher in self.publishers_by_topic.values():
            if publisher.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                publisher.wait_for_all_acked(timeout)

    def sees_other_nodes(self) -> bool:
        """Whether discovery has shown this node any node but itself."""
        own = (self.get_namespace(), self.get_name())
        return any((namespace, name) != own
                   for name, namespace in self.get_node_names_and_namespaces())

    def required_subscribers(self) -> dict[str, int] | None:
        """wait.for_topics as {published name: subscribers}; None (and an error) when one
        names no topic that plays."""
        published = self.published_publishers()
        aliases = {topic: publisher.topic_name
                   for topic, publisher in self.publishers_by_topic.items()}
        required = {}
        for topic, count in self.wait_parameters.subscriber_counts.items():
            name = aliases.get(topic, topic)
            if name not in published:
                self._log.error(f"nothing played: wait.for_topics names {topic}, "
                                "which this replay does not publish")
                return None
            required[name] = count
        return required

    def published_publishers(self) -> dict:
        """{published topic name: publisher} of every message topic and /clock."""
        publishers = {p.topic_name: p for p in self.publishers_by_topic.values()}
        if self.clock_publisher is not None:
            publishers[self.clock_publisher.topic_name] = self.clock_publisher
        return publishers

    def unmatched_publishers(self, required: dict[str, int]) -> dict[str, tuple[int, int]]:
        """{published name: (matched, wanted)} of publishers with fewer matched subscribers
        than the graph holds on the topic (or than `required` asks)."""
        unmatched = {}
        for name, publisher in self.published_publishers().items():
            wanted = max(self.count_subscribers(name), required.get(name, 0))
            matched = publisher.get_subscription_count()
            if matched < wanted:
                unmatched[name] = (matched, wanted)
        return unmatched

    def play_pass(self, window, started_ns: int, loop_offset_ns: int) -> int | None:
        """One pass over the window; returns the last message's log time (None: no message)."""
        params = self.parameters
        topics = list(self.publishers_by_topic)
        messages = ((m.log_time_ns, (m.topic, m.data)) for m in self.reader.messages(
            topics, start_ns=window.start_ns, stop_ns=window.stop_ns, deserialize=False)
        ) if topics else iter(())
        last_log_ns = None
        for event in replay_timeline(messages, window, rate=params.rate,
                                     clock_rate_hz=params.clock_rate_hz
                                     if self.clock_publisher is not None else None,
                                     loop_offset_ns=loop_offset_ns):
            if not self.wait_until(started_ns + event.wall_offset_ns):
                return None
            if event.item is None:
                self.clock_publisher.publish(Clock(clock=ns_to_stamp(event.bag_time_ns)))
                self.clock_count += 1
                continue
            topic, data = event.item
            converter = self.converters.get(topic)
            if converter is not None:
                try:
                    data = converter.convert_bytes(data)
                except ConversionError as err:
                    self.on_unconvertible(topic, err)
                    continue
            self.publishers_by_topic[topic].publish(data)
            self.published_count += 1
            last_log_ns = event.bag_time_ns
        return last_log_ns if last_log_ns is not None else (
            window.stop_ns if window.stop_ns is not None else None)

    def on_unconvertible(self, topic: str, err: ConversionError) -> None:
        """A message that does not convert is not published (a warning once per topic)."""
        self.unconverted_counts[topic] = self.unconverted_counts.get(topic, 0) + 1
        if self.unconverted_counts[topic] == 1:
            self._log.warning(f"not publishing {topic} messages that do not convert: "
                              f"{err}")

    def wait_until(self, due_ns: int) -> bool:
        """Sleep until the monotonic time ``due_ns``; False when a stop was requested."""
        while True:
            remaining_s = (due_ns - time.monotonic_ns()) / NS_PER_S
            if remaining_s <= 0.0:
                return not self._stop.is_set()
            if self._stop.wait(min(remaining_s, LONGEST_WAIT_S)):
                return False

    @property
    def is_playing(self) -> bool:
        """Whether the player thread is still publishing."""
        return self._thread is not None and self._thread.is_alive()

    def destroy_node(self) -> None:
        """Stop the player thread, close the bag, then the node."""
        self._stop.set()
        if self.is_playing and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        if self.reader is not None:
            self.reader.close()
        super().destroy_node()


def main(args=None) -> int:
    """``ros2 run epc_ros replay --ros-args -p bag:=<bag>``: play the bag, then exit with a
    :class:`ReplayExit` status (0 played, 1 nothing played, 2 bad configuration, 3 stopped by
    a read error)."""
    stop = StopRequest()
    nodes: list[ReplayNode] = []

    def build() -> ReplayNode:
        nodes.append(ReplayNode(on_finished=stop.request))
        return nodes[-1]

    status = run_node(build, args, stop=stop)
    if status != 0 or not nodes:
        return status
    if not nodes[0].parameters.bag:
        return 0  # started without a bag, idled (inspectable) until stopped: a clean stop
    return int(nodes[0].exit_status)


if __name__ == "__main__":
    sys.exit(main())
