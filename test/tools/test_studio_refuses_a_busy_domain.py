"""`epc-ros studio` drives only a graph it starts (issue 19): in a ROS domain where another
node already runs it refuses before starting any process."""

from __future__ import annotations

import os

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.node import Node  # noqa: E402

from epc_ros.tools import studio  # noqa: E402


def test_a_domain_with_a_foreign_node_is_refused_before_anything_starts(tmp_path, monkeypatch):
    assert os.environ.get("ROS_DOMAIN_ID"), "the suite gives each run its own domain"
    started = []
    monkeypatch.setattr(studio.GraphProcesses, "start",
                        lambda self, name: started.append(name))
    context = rclpy.Context()
    rclpy.init(context=context)
    foreign = Node("somebody_elses_node", context=context)
    try:
        graph = studio.StudioGraph(studio.studio_scenario("wheelchair"), tmp_path / "run")
        with pytest.raises(RuntimeError, match="already has nodes .*somebody_elses_node"):
            graph.start()
        assert started == [] and graph.graph is None
    finally:
        foreign.destroy_node()
        context.try_shutdown()
