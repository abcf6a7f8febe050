"""run_node: a node started like `ros2 run` appears with its parameter and stops within 2 s."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest

pytest.importorskip('rclpy')

from helpers.processes import NodeProcess  # noqa: E402

DEMO = Path(__file__).resolve().parents[1] / 'helpers' / 'demo_node.py'
STOP_WITHIN_S = 2.0


@pytest.mark.parametrize('sigint_ignored', [False, True], ids=['sigint-default', 'sigint-ignored'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=lambda s: s.name)
def test_demo_node_stops_promptly(sig, sigint_ignored, rclpy_context, tmp_path):
    from rclpy.node import Node

    from helpers.graph import get_parameter_values, parameter_value, wait_for_node

    probe = Node('node_main_probe', context=rclpy_context)
    argv = [sys.executable, str(DEMO), '--ros-args', '-p', 'rate_hz:=25.0']
    try:
        with NodeProcess(argv, sigint_ignored=sigint_ignored,
                         log_path=tmp_path / 'demo.log') as node:
            assert wait_for_node(probe, 'epc_ros_demo', timeout_s=30.0), node.output()
            values = get_parameter_values(probe, '/epc_ros_demo', ['rate_hz'])
            assert parameter_value(values[0]) == 25.0
            result = node.stop(sig, timeout_s=STOP_WITHIN_S)
            assert not result.killed, f'{result}\n{node.output()}'
            assert result.returncode == 0, node.output()
            assert 'Traceback' not in node.output()
    finally:
        probe.destroy_node()
