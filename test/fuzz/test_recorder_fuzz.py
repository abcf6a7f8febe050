"""Fuzz of the recorder's raw subscription callback: any bytes are written, as they came.

The recorder never deserializes (rosbag2's rule: a bag keeps what was on the wire), so the
handler's only contract is that every payload, empty, huge or not CDR at all, is written once
and read back byte for byte, without an exception. (The replay node has no subscription: it
only reads bags, which test/bag fuzzes through damaged files.)
"""

from __future__ import annotations

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from epc_ros.bag.reader import BagReader  # noqa: E402
from epc_ros.nodes.recorder import RecorderNode  # noqa: E402
from epc_ros.ros_io.qos import STREAM  # noqa: E402

FUZZ = settings.get_profile("epc_ros_fuzz")
TOPIC = "/fuzz_bytes"


@pytest.fixture
def recorder(node_under_fuzz, rclpy_context, tmp_path):
    publisher_node = Node("fuzz_bytes_publisher", context=rclpy_context)
    publisher_node.create_publisher(String, TOPIC, STREAM)
    harness = node_under_fuzz(RecorderNode, output_dir=str(tmp_path / "bag"), topics=TOPIC)
    deadline = time.monotonic() + 10.0
    while TOPIC not in harness.node.recorded_subscriptions:
        assert time.monotonic() < deadline, "the recorder never subscribed"
        time.sleep(0.02)
        harness.node.on_discovery()
    harness.written = []
    yield harness
    publisher_node.destroy_node()


@FUZZ
@given(st.lists(st.one_of(st.binary(max_size=64), st.binary(min_size=1000, max_size=70_000),
                          st.just(b"")), min_size=1, max_size=5))
def test_every_payload_is_written_once_as_it_came(recorder, payloads):
    callback = recorder.node.recorded_subscriptions[TOPIC].callback
    for payload in payloads:
        recorder.advance(1_000_000)
        callback(payload, {"publication_sequence_number": len(recorder.written) + 1})
        recorder.written.append(payload)
    assert recorder.node.writer.message_counts()[TOPIC] == len(recorder.written)
    assert recorder.node.write_error is None


def test_the_fuzzed_bag_reads_back_byte_for_byte(recorder):
    callback = recorder.node.recorded_subscriptions[TOPIC].callback
    payloads = [b"", b"\x00" * 3, bytes(range(256)) * 300, b"not cdr at all"]
    for sequence, payload in enumerate(payloads, start=1):
        recorder.advance(1_000_000)
        callback(payload, {"publication_sequence_number": sequence})
    recorder.node.close_bag()
    with BagReader(recorder.node.bag_path) as reader:
        assert [m.data for m in reader.messages([TOPIC], deserialize=False)] == payloads
