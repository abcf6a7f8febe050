"""Look at the ROS graph from a test: wait for a node, read its parameters over its services."""

from __future__ import annotations

import time
from typing import Any

from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

__all__ = ["get_parameter_values", "parameter_value", "wait_for_node"]


def wait_for_node(node: Node, name: str, *, namespace: str = "/", timeout_s: float = 20.0) -> bool:
    """Spin `node` until a node called `name` appears on the graph; False on timeout."""
    deadline = time.monotonic() + timeout_s
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while time.monotonic() < deadline:
            if (name, namespace) in node.get_node_names_and_namespaces():
                return True
            executor.spin_once(timeout_sec=0.1)
        return False
    finally:
        executor.remove_node(node)
        executor.shutdown()


def get_parameter_values(node: Node, target: str, names: list[str], *, timeout_s: float = 20.0):
    """Ask node `target` (full name, e.g. '/controller') for parameters; their ParameterValues."""
    client = node.create_client(GetParameters, f"{target}/get_parameters")
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"{target}/get_parameters did not appear within {timeout_s} s")
        future = client.call_async(GetParameters.Request(names=names))
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        try:
            executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        finally:
            executor.remove_node(node)
            executor.shutdown()
        if not future.done():
            raise TimeoutError(f"{target}/get_parameters did not answer within {timeout_s} s")
        return list(future.result().values)
    finally:
        node.destroy_client(client)


def parameter_value(value) -> Any:
    """The Python value of an rcl_interfaces/ParameterValue."""
    return {
        ParameterType.PARAMETER_NOT_SET: lambda v: None,
        ParameterType.PARAMETER_BOOL: lambda v: v.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda v: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda v: v.double_value,
        ParameterType.PARAMETER_STRING: lambda v: v.string_value,
        ParameterType.PARAMETER_BYTE_ARRAY: lambda v: list(v.byte_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda v: list(v.bool_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda v: list(v.integer_array_value),
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda v: list(v.double_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda v: list(v.string_array_value),
    }[value.type](value)
