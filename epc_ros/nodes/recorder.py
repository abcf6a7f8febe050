"""The recorder node: every topic (or a list) into a rosbag2-layout MCAP bag, fsynced each second.

Topics are discovered periodically; each is subscribed raw (the CDR bytes go straight to the
bag) with QoS adapted to its publishers' offers as rosbag2 does: reliable only if every
publisher is, transient-local only if every publisher is (so the latched `epc/guide_path` and
`epc/path_definition` published before the recorder started are still recorded). Each message's
log and publish times are its receive time, as rosbag2 records them (with use_sim_time the node
clock when the message is taken, else when DDS received it); its MCAP sequence field is the
publisher's DDS sequence number, so that a gap shows a lost message. A topic's offered QoS list
(every publisher's offer, as rosbag2 stores it) is taken from the graph up to its first
message, then fixed: every storage file's channel and metadata.yaml carry that same list.
With ``own_namespace_only`` (a fleet member, README "Running a fleet") it records only its
namespace: the topics in it, and of the global topics (``GLOBAL_TOPIC_ORIGINS``: /rosout,
/diagnostics, /parameter_events, /tf, /tf_static) only the messages whose own origin field
names it (``epc_ros.graph.namespaces.is_own_message``); the others are counted
(``foreign_messages``), never written.
Teardown (SIGINT/SIGTERM through run_node, or destroy_node) closes the bag: summary and index
written, metadata.yaml in place. A write error (disk full) stops recording with an ERROR
diagnostic but leaves the node, and the rest of the graph, running.
"""

from __future__ import annotations

import importlib
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from epc_ros.bag.writer import BagWriteError, BagWriter, RecorderParameters, default_bag_path
from epc_ros.graph.namespaces import GLOBAL_TOPIC_ORIGINS, is_namespace_topic, is_own_message
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters
from epc_ros.ros_io.qos import adapted_qos, bag_qos

__all__ = ["RecorderNode", "main"]

DRAIN_LIMIT = 500  # messages taken per topic and callback beyond the dispatched one
COALESCE_S = 0.002  # wall s a callback waits for the rest of a burst before draining
EXECUTOR = "single"
"""The recorder's executor (every other node's is the EventsExecutor, node_main): its raw
callbacks take ``(data, message_info)`` for the receive time and the publisher's sequence
number, and this rclpy wheel's EventsExecutor fails on such a callback ("SystemError: null
argument to internal routine")."""


def _message_class(msgtype: str) -> type:
    package, _, name = msgtype.partition("/msg/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _sequence(info: dict) -> int:
    """The publisher's sequence number of a message (1, 2, ... per publisher; 0 unknown)."""
    return info.get("publication_sequence_number") or 0


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class RecorderNode(Node):
    """Records the graph's topics into one bag (see the module docstring)."""

    def __init__(self, **node_options) -> None:
        """Args: node_options: passed to rclpy's Node (context, parameter_overrides)."""
        super().__init__("recorder", **node_options)
        self._log = NodeLog(self.get_logger())
        self.parameters: RecorderParameters = declare_node_parameters(
            self, NODES["recorder"], on_change=self.on_parameters)[""]
        self.bag_path = Path(self.parameters.output_dir) if self.parameters.output_dir else (
            default_bag_path())
        self.writer = BagWriter(
            self.bag_path, flush_period_s=self.parameters.flush_period_s,
            max_bag_size_bytes=self.parameters.max_bag_size_bytes,
            max_bag_duration_s=self.parameters.max_bag_duration_s)
        try:
            self.writer.open()
        except FileExistsError as err:
            raise ValueError(f"recorder: invalid parameter: output_dir {str(self.bag_path)!r} "
                             "exists already (a bag is never overwritten)") from err
        self.is_recording = True
        self.write_error: BagWriteError | None = None
        self.recorded_subscriptions = {}
        # Global topics of a fleet member's recorder: topic -> whether a message is its own.
        self._origin_filters: dict[str, Callable[[bytes], bool]] = {}
        self.foreign_messages = 0
        self._offers_open: set[str] = set()  # topics whose QoS list the bag has not fixed
        self.skipped_topics: dict[str, str] = {}
        self._now_ns = self._receive_clock()
        self.diagnostics = DiagnosticsPublisher(self, sample=self._health)
        # Wall-clock (steady) timers: discovery and fsync must go on while sim time is paused.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.parameters.discovery_period_s, self.on_discovery, clock=steady)
        self.create_timer(min(0.25, self.parameters.flush_period_s / 2), self.on_flush_tick,
                          clock=steady)
        self._log.info(f"recording to {self.bag_path}")
        self.on_discovery()

    # -- callbacks -----------------------------------------------------------------------------
    def on_parameters(self, changes: dict) -> None:
        """topics / exclude_topics changed: the next discovery applies them to new topics."""
        self.parameters = changes[""]

    def on_discovery(self) -> None:
        """Subscribe new topics that have publishers; refresh offered QoS of known ones."""
        if not self.is_recording:
            return
        wanted = {self._absolute(t) for t in self.parameters.topic_list}
        excluded = {self._absolute(t) for t in self.parameters.exclude_topic_list}
        for topic, types in self.get_topic_names_and_types():
            if topic in excluded or (wanted and topic not in wanted) or not types:
                continue
            if not wanted and _is_hidden(topic):
                continue
            if (self.parameters.own_namespace_only
                    and not is_namespace_topic(topic, self.get_namespace())):
                continue
            offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            if topic in self.recorded_subscriptions:
                if offers:  # publishers found late: taken until the topic's first message
                    self.writer.set_offered_qos(topic, [bag_qos(o) for o in offers])
                continue
            if offers and topic not in self.skipped_topics:
                self._subscribe(topic, types[0], offers)

    def on_flush_tick(self) -> None:
        """fsync when the flush period has passed without a write doing it (idle topics)."""
        if not self.is_recording:
            return
        try:
            self.writer.sync_if_due()
        except BagWriteError as err:
            self.on_write_error(err)

    def _health(self) -> Health:
        """Counts per topic, kept (fsynced) count, the error if recording stopped."""
        counts = self.writer.message_counts()
        values: dict[str, object] = {f"count {topic}": count for topic, count in counts.items()}
        values.update(bag=str(self.bag_path), recorded=sum(counts.values()),
                      kept=self.writer.kept_message_count, topics=len(counts),
                      files=len(self.writer.file_paths),
                      foreign_messages=self.foreign_messages)
        if self.write_error is not None:
            return Health(Level.ERROR, f"recording stopped: {self.write_error}", values)
        if self.skipped_topics:
            return Health(Level.WARN, f"{len(self.skipped_topics)} topics cannot be recorded: "
                          + ", ".join(sorted(self.skipped_topics)), values)
        return Health(Level.OK, f"recording to {self.bag_path}", values)

    def on_write_error(self, err: BagWriteError) -> None:
        """Stop recording (the rest of the graph goes on) and say why, loudly."""
        if self.write_error is not None:
            return
        self.write_error = err
        self.is_recording = False
        self._log.error(f"recording stopped: {err}")
        for subscription in self.recorded_subscriptions.values():
            self.destroy_subscription(subscription)
        self.recorded_subscriptions.clear()
        self.diagnostics.publish()

    # -- teardown ------------------------------------------------------------------------------
    def close_bag(self) -> None:
        """Finish the bag (summary, index, metadata.yaml); safe to call twice."""
        self.is_recording = False
        try:
            self.writer.close()
        except BagWriteError as err:
            self._log.error(f"closing the bag failed: {err}")
        else:
            self._log.info(
                f"bag closed: {self.bag_path} ({self.writer.kept_message_count} messages)")

    def destroy_node(self) -> None:
        """Close the bag before the node goes (run_node calls this on SIGINT/SIGTERM)."""
        self.close_bag()
        super().destroy_node()

    # -- internals -----------------------------------------------------------------------------
    def _subscribe(self, topic: str, msgtype: str, offers: list[QoSProfile]) -> None:
        try:
            message_class = _message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as err:
            self.skipped_topics[topic] = msgtype
            self._log.warning(f"not recording {topic}: type {msgtype} is not "
                              f"installed for Python ({err})")
            return
        try:
            self.writer.add_topic(topic, msgtype,
                                  offered_qos_profiles=[bag_qos(o) for o in offers])
        except ValueError as err:
            self.skipped_topics[topic] = msgtype
            self._log.warning(f"not recording {topic}: {err}")
            return
        self._offers_open.add(topic)
        is_own = self._origin_filter(topic, message_class)
        if is_own is not None:
            self._origin_filters[topic] = is_own
        qos = adapted_qos(offers, self.parameters.queue_depth)
        self.recorded_subscriptions[topic] = self.create_subscription(
            message_class, topic, self._writer_callback(topic), qos, raw=True)
        self._log.info(
            f"recording {topic} ({msgtype}, {qos.reliability.name.lower()}, "
            f"{qos.durability.name.lower()})")

    def _writer_callback(self, topic: str):
        """The raw callback of one topic: write the message, then everything else queued.

        The executor dispatches one message per wait-set round, and each round costs far more
        than writing a message (rebuilding the wait set in Python, a wake-up of the process):
        a plain callback tops out near 5-8 kHz, and in the lockstep graph, where a step's
        dozen messages arrive one by one, each would wake the recorder (which then competes
        for the two cores with the chain it records). So after the message that woke it, the
        recorder waits ``COALESCE_S`` for the rest of the burst and takes what is queued on
        every topic straight from the subscriptions (as the executor itself does), at most
        ``DRAIN_LIMIT`` per topic so that timers still get their turn.
        """
        write = self.writer.write
        log_time_ns = self._log_time_ns
        is_own = self._origin_filters.get(topic)

        def on_message(data: bytes, info: dict) -> None:
            if not self.is_recording:
                return
            try:
                if topic in self._offers_open:
                    self._take_offers(topic)
                if is_own is None or is_own(data):
                    write(topic, data, log_time_ns(info), sequence=_sequence(info))
                else:
                    self.foreign_messages += 1
                time.sleep(COALESCE_S)
                self._drain_queues()
            except BagWriteError as err:
                self.on_write_error(err)

        return on_message

    def _drain_queues(self) -> None:
        """Write what is queued on every recorded topic (per topic in arrival order)."""
        write = self.writer.write
        log_time_ns = self._log_time_ns
        for topic, subscription in list(self.recorded_subscriptions.items()):
            handle, message_class = subscription.handle, subscription.msg_type
            is_own = self._origin_filters.get(topic)
            for _ in range(DRAIN_LIMIT):
                with handle:
                    taken = handle.take_message(message_class, True)
                if taken is None:
                    break
                if topic in self._offers_open:
                    self._take_offers(topic)
                if is_own is not None and not is_own(taken[0]):
                    self.foreign_messages += 1
                    continue
                write(topic, taken[0], log_time_ns(taken[1]), sequence=_sequence(taken[1]))
            if not self.is_recording:
                return

    def _origin_filter(self, topic: str, message_class: type) -> Callable[[bytes], bool] | None:
        """Whether a serialized message on a global topic is this namespace's own (None: every
        message is: not a fleet member, not a global topic, or the root namespace)."""
        namespace = self.get_namespace()
        if (not self.parameters.own_namespace_only or namespace == "/"
                or topic not in GLOBAL_TOPIC_ORIGINS):
            return None

        def is_own(data: bytes) -> bool:
            # Deserialized only here: four low-rate topics (the step chain stays raw).
            return is_own_message(topic, deserialize_message(data, message_class), namespace)

        return is_own

    def _take_offers(self, topic: str) -> None:
        """Give the writer every publisher's offer just before the topic's first message
        fixes its QoS list in the bag (publishers discovered after the subscription count)."""
        self._offers_open.discard(topic)
        offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        if offers:
            self.writer.set_offered_qos(topic, [bag_qos(o) for o in offers])

    def _receive_clock(self):
        """The receive-time source: the node clock with use_sim_time, else None (wall time)."""
        if self.get_parameter("use_sim_time").value:
            clock = self.get_clock()
            return lambda: clock.now().nanoseconds
        return None

    def _log_time_ns(self, info: dict) -> int:
        """A message's log time: its receive time, on sim time the node clock when taken.

        On wall time that is when DDS received it (message info), not when the callback ran,
        so neither executor latency nor COALESCE_S shifts it.
        """
        if self._now_ns is not None:
            return self._now_ns()
        return info.get("received_timestamp") or time.time_ns()

    def _absolute(self, topic: str) -> str:
        if topic.startswith("/"):
            return topic
        try:
            return self.resolve_topic_name(topic.lstrip("/"))
        except Exception:  # noqa: BLE001 - older rclpy: resolve against the namespace
            namespace = self.get_namespace().rstrip("/")
            return f"{namespace}/{topic}"


def main(args=None) -> int:
    """`ros2 run epc_ros recorder`: record until SIGINT/SIGTERM."""
    # A full file system under RLIMIT_FSIZE must fail the write (EFBIG), not kill the process.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return run_node(RecorderNode, args, executor=EXECUTOR)


if __name__ == "__main__":
    sys.exit(main())
