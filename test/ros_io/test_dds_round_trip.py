"""Every msg_defs type (and TFMessage) goes over DDS with rclpy and arrives intact."""

from __future__ import annotations

import importlib
import time

import pytest

pytest.importorskip("rclpy")

from epc_ros.bag.typestore import TF_MESSAGE, epc_ros_type_names  # noqa: E402

from helpers.messages import fill_rclpy_message  # noqa: E402

TYPE_NAMES = epc_ros_type_names() + [TF_MESSAGE]


@pytest.mark.parametrize("typename", TYPE_NAMES)
def test_publish_and_receive(typename, rclpy_context):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    package, _, name = typename.split("/")
    message_type = getattr(importlib.import_module(f"{package}.msg"), name)
    qos = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    sender = Node("round_trip_sender", context=rclpy_context)
    receiver = Node("round_trip_receiver", context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    received = []
    try:
        topic = f"round_trip/{name.lower()}"
        publisher = sender.create_publisher(message_type, topic, qos)
        receiver.create_subscription(message_type, topic, received.append, qos)
        executor.add_node(sender)
        executor.add_node(receiver)
        message = fill_rclpy_message(message_type(), seed=5)
        deadline = time.monotonic() + 20.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert publisher.get_subscription_count() == 1, "subscriber never matched"
        publisher.publish(message)
        while not received and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        assert received, f"{typename} was published but never received"
        assert received[0] == message
    finally:
        executor.shutdown()
        sender.destroy_node()
        receiver.destroy_node()
