"""The studio node's set-up messages over its WebSocket, without a browser: obstacle clicks
become plant requests, an applied set-up sends its path and resets the vehicle to its pose,
a saved set-up is a scenario file with that path, pose and the world's obstacles.

The page is a plain aiohttp WebSocket client on a thread of its own; the probe plays the
plant (latched obstacles and path, ground truth at a reset pose), a node named ``odometry``
declares the initial-pose parameters the studio sets after a reset, and one named
``controller`` the page's settings, four of them changed (a saved set-up carries them).
"""

from __future__ import annotations

import asyncio
import json
import threading

import aiohttp
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from epc_ros.core.files.path_files import load_path_yaml, path_to_yaml
from epc_ros.core.geometry.path_geometry import path_from_spec
from epc_ros.core.parameters import parameter_specs
from epc_ros.core.sim.obstacles import AddObstacle, RemoveObstacle, parse_obstacle_request
from epc_ros.core.sim.scenario import Obstacle, load_scenario
from epc_ros.core.sim.studio_setup import (
    InitialPose,
    PathFromWaypoints,
    initial_world_pose,
    setup_path,
)
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io import plant_io
from epc_ros.ros_io.conversions import yaw_from_quaternion
from epc_ros.ros_io.qos import COMMAND, LATCHED, STREAM

from helpers.node_harness import NodeHarness

CLICKS = [[0.0, 0.0], [2.5, 0.1], [5.0, 0.6], [7.5, 1.4], [10.0, 1.8]]
WORLD = [Obstacle(8.0, 1.2, 0.3), Obstacle(3.0, -1.0, 0.25)]
WORLD_IDS = [0, 4]
CHANGED_SETTINGS = {"normal_input_method": 2, "elastic_translation.threshold": 0.3,
                    "wheelchair.k_p": 9.0, "max_speed_mps": 0.7}
"""Page settings the stand-in controller holds at other values than its defaults."""


def controller_settings() -> dict:
    """Every page setting of the wheelchair's controller: its default, or CHANGED_SETTINGS'."""
    from epc_ros.nodes.studio import SETTINGS

    wanted = {name for _node, name in SETTINGS[VehicleKind.WHEELCHAIR]}
    defaults = {slot.ros_name(spec.name): spec.ros_default
                for slot in NODES["controller"].slots(VehicleKind.WHEELCHAIR)
                for spec in parameter_specs(slot.schema) if slot.ros_name(spec.name) in wanted}
    assert set(defaults) == wanted and set(CHANGED_SETTINGS) <= wanted
    return {**defaults, **CHANGED_SETTINGS}


class Page:
    """The page without a browser: one WebSocket, its messages collected as they come."""

    def __init__(self, url: str) -> None:
        origin = url.split("/?")[0]
        self.received: list[dict] = []
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True)
        self._thread.start()
        socket_url = url.replace("http://", "ws://").replace("/?token=", "/ws?token=")
        self._socket = self._run(self._connect(socket_url, origin))

    def _run(self, coroutine):
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop).result(timeout=10.0)

    async def _connect(self, url: str, origin: str):
        self._session = aiohttp.ClientSession()
        socket = await self._session.ws_connect(url, origin=origin)
        self._loop.create_task(self._read(socket))
        return socket

    async def _read(self, socket) -> None:
        async for message in socket:
            if message.type is aiohttp.WSMsgType.TEXT:
                self.received.append(json.loads(message.data))

    def send(self, document: dict) -> None:
        self._run(self._socket.send_str(json.dumps(document)))

    def replies(self, kind: str) -> list[dict]:
        return [message for message in self.received if message.get("type") == kind]

    def close(self) -> None:
        async def close() -> None:
            await self._socket.close()
            await self._session.close()
        self._run(close())
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)


class PlantProbe(NodeHarness):
    """The graph around the studio: the plant's latched world and its answer to a reset."""

    def __init__(self, context, studio) -> None:
        super().__init__(context, studio, "studio_setup_probe")
        self.resets_received = 0
        self.resets_to_lose = 0  # how many reset requests it misses (as if lost to DDS)
        self.path_requests_to_lose = 0  # the same for path requests (as the controller)
        self.odometry = Node("odometry", context=context)  # the studio sets its initial pose
        for name in ("initial_x_m", "initial_y_m", "initial_yaw_rad"):
            self.odometry.declare_parameter(name, 0.0)
        self.executor.add_node(self.odometry)
        self.controller = Node("controller", context=context)
        for name, value in controller_settings().items():
            self.controller.declare_parameter(name, value)
        self.executor.add_node(self.controller)
        self.obstacle_requests = self.collect(String, names.OBSTACLE_REQUEST, COMMAND)
        self.path_requests: list[String] = []
        self.collect(String, names.PATH_REQUEST, COMMAND, into=self.on_path_request)
        self.collect(PoseStamped, names.RESET_POSE, COMMAND, into=self.on_reset)
        self.truth = self.probe.create_publisher(Odometry, names.GROUND_TRUTH, STREAM)
        obstacles = self.probe.create_publisher(MarkerArray, names.OBSTACLES, LATCHED)
        obstacles.publish(plant_io.obstacle_markers(WORLD, ids=WORLD_IDS, frame_id="odom"))
        self.path_definition = self.probe.create_publisher(String, names.PATH_DEFINITION,
                                                           LATCHED)
        self.path_definition.publish(String(data=path_to_yaml(path_from_spec(
            {"kind": "line", "length_m": 30.0}))))

    def on_path_request(self, message: String) -> None:
        """As the controller: the path it takes becomes its latched definition."""
        self.path_requests.append(message)
        if len(self.path_requests) > self.path_requests_to_lose:
            self.path_definition.publish(String(data=message.data))

    def on_reset(self, message: PoseStamped) -> None:
        """As the plant: at rest at the pose, on the next step."""
        self.resets_received += 1
        if self.resets_received <= self.resets_to_lose:
            return
        q = message.pose.orientation
        pose = (message.pose.position.x, message.pose.position.y,
                yaw_from_quaternion(q.x, q.y, q.z, q.w))
        self.truth.publish(plant_io.ground_truth_message(
            0, pose, (0.0, 0.0, 0.0), frame_id="odom", child_frame_id="base_link"))

    def close(self) -> None:
        super().close()
        self.odometry.destroy_node()
        self.controller.destroy_node()


@pytest.fixture
def studio(rclpy_context, tmp_path):
    from epc_ros.nodes.studio import StudioNode

    node = StudioNode(context=rclpy_context, parameter_overrides=[
        Parameter("vehicle", value="wheelchair"), Parameter("port", value=0),
        Parameter("require_sim_plant", value=False),
        Parameter("setup_dir", value=str(tmp_path / "setups"))])
    probe = PlantProbe(rclpy_context, node)
    page = Page(node.url)
    try:
        # The page knows the world, each obstacle with its id, before it clicks.
        assert probe.spin_until(lambda: any(
            sorted(o[3] for o in scene.get("obstacles", [])) == WORLD_IDS
            for scene in page.received if scene.get("type") in ("hello", "scene")),
            timeout_s=15.0), page.received
        yield probe, page, tmp_path
    finally:
        page.close()
        probe.close()


def test_obstacle_clicks_become_plant_requests_and_bad_ones_go_nowhere(studio):
    probe, page, _ = studio
    page.send({"type": "add_obstacle", "x_m": 6.0, "y_m": 0.5, "radius_m": 0.3})
    probe.wait_for(lambda: len(probe.obstacle_requests) == 1, timeout_s=15.0)
    assert parse_obstacle_request(probe.obstacle_requests[0].data) == AddObstacle(
        Obstacle(6.0, 0.5, 0.3))
    page.send({"type": "remove_obstacle", "id": 9})  # not in the world the plant published
    page.send({"type": "add_obstacle", "x_m": 6.0, "y_m": 0.5, "radius_m": 0.0})
    page.send({"type": "remove_obstacle", "id": 4})
    # The request goes out before its answer comes back to the page: wait for both.
    probe.wait_for(lambda: len(probe.obstacle_requests) == 2
                   and len(page.replies("obstacle_result")) == 3)
    assert parse_obstacle_request(probe.obstacle_requests[1].data) == RemoveObstacle(4)
    results = page.replies("obstacle_result")
    assert [r["successful"] for r in results] == [True, False, True]
    assert "no obstacle 9" in results[1]["reason"]
    refused = page.replies("refused")
    assert len(refused) == 1 and refused[0]["kind"] == "malformed"
    assert "radius_m" in refused[0]["reason"]


def test_an_applied_set_up_sends_its_path_resets_to_its_pose_and_saves_as_a_scenario(studio):
    probe, page, tmp_path = studio
    drawn = setup_path(PathFromWaypoints(tuple(tuple(p) for p in CLICKS)))
    initial = InitialPose(lateral_m=0.3, heading_error_rad=0.1)
    page.send({"type": "apply_setup", "path": {"waypoints": CLICKS}, "lateral_m": 0.3,
               "heading_error_rad": 0.1})
    probe.wait_for(lambda: bool(page.replies("setup_result")), timeout_s=15.0)
    result = page.replies("setup_result")[0]
    assert result["successful"], result
    assert result["pose"] == pytest.approx(list(initial_world_pose(drawn, initial)), abs=1e-12)
    assert result["path"][0] == pytest.approx([0.0, 0.0], abs=0.02)  # the points to draw
    # What the controller gets (sent again only while its definition is late: a loaded
    # machine).
    assert probe.path_requests
    assert all(load_path_yaml(r.data) == drawn for r in probe.path_requests)
    assert probe.odometry.get_parameter("initial_x_m").value == pytest.approx(
        result["pose"][0], abs=1e-12)

    page.send({"type": "save_setup", "name": "kerb_test", "duration_s": 12.0})
    probe.wait_for(lambda: bool(page.replies("setup_saved")), timeout_s=15.0)
    saved = page.replies("setup_saved")[0]
    assert saved["successful"], saved
    assert saved["file"] == str(tmp_path / "setups" / "kerb_test.yaml")
    scenario = load_scenario(saved["file"])
    assert scenario.path == drawn
    assert scenario.start_pose == initial_world_pose(drawn, initial)
    assert scenario.obstacles == tuple(WORLD)  # the world the plant last published
    assert scenario.duration_s == 12.0 and not scenario.realtime
    assert scenario.parameters_for("controller") == controller_settings()  # the page's
    assert (tmp_path / "setups" / "kerb_test.yaml").read_text() == saved["scenario"]


def _apply_bundled_sine(probe, page, *, lateral_m: float) -> dict:
    """Apply the bundled sine_slalom set-up from the page; its (successful) result."""
    page.send({"type": "apply_setup", "path": {"bundled": "sine_slalom"},
               "lateral_m": lateral_m, "heading_error_rad": 0.0})
    probe.wait_for(lambda: bool(page.replies("setup_result")), timeout_s=15.0)
    result = page.replies("setup_result")[0]
    assert result["successful"], result
    return result


def test_a_reset_the_plant_did_not_get_is_sent_again_until_it_reports_the_pose(studio):
    """The reset request is volatile: one lost (sent while DDS was still matching the plant,
    as right after start-up) is sent again, and the set-up still applies."""
    probe, page, _ = studio
    probe.resets_to_lose = 1
    result = _apply_bundled_sine(probe, page, lateral_m=0.2)
    assert probe.resets_received == 2
    assert probe.odometry.get_parameter("initial_y_m").value == pytest.approx(
        result["pose"][1], abs=1e-12)


def test_a_path_request_the_controller_did_not_get_is_sent_again_until_it_takes_it(studio):
    """The path request is volatile too, and the recorder also subscribes it, so a
    subscriber being matched says nothing of the controller: the set-up waits for the
    controller's definition of the new path, sending again meanwhile."""
    probe, page, _ = studio
    probe.path_requests_to_lose = 2
    _apply_bundled_sine(probe, page, lateral_m=0.0)
    assert len(probe.path_requests) == 3
    assert len({request.data for request in probe.path_requests}) == 1  # the same path
    assert probe.resets_received >= 1  # the reset came after the path was taken


def test_a_set_up_whose_path_cannot_be_built_is_refused_with_the_reason(studio):
    probe, page, _ = studio
    page.send({"type": "apply_setup", "path": {"waypoints": [[0, 0], [1, 0], [0.2, 0.1]]}})
    page.send({"type": "apply_setup", "path": {"bundled": "no_such_path"}})
    page.send({"type": "apply_setup", "path": {"bundled": "invalid_duplicate_points"}})
    probe.wait_for(lambda: len(page.replies("setup_result")) == 3, timeout_s=15.0)
    reasons = [r["reason"] for r in page.replies("setup_result")]
    assert not any(r["successful"] for r in page.replies("setup_result"))
    assert "a cusp" in reasons[0]
    assert "no bundled path 'no_such_path'" in reasons[1]
    assert "invalid_duplicate_points.yaml" in reasons[2]
    assert probe.path_requests == [] and probe.obstacle_requests == []


def test_the_studio_shuts_down_without_leaving_asyncio_tasks_pending(rclpy_context, caplog):
    """The web loop's periodic tasks end with it: none is left for the garbage collector to
    report ("Task was destroyed but it is pending!", in every studio.log before)."""
    import gc
    import logging

    from epc_ros.nodes.studio import StudioNode

    node = StudioNode(context=rclpy_context, parameter_overrides=[
        Parameter("vehicle", value="wheelchair"), Parameter("port", value=0),
        Parameter("require_sim_plant", value=False)])
    with caplog.at_level(logging.ERROR, logger="asyncio"):
        node.destroy_node()
        del node
        gc.collect()
    assert not [r for r in caplog.records if "pending" in r.getMessage()], caplog.text
