"""The controller node in-process: odometry + intent of one stamp -> one command and state."""

import subprocess
from pathlib import Path

import pytest
from epc_ros_msgs.msg import ElasticState, UserIntent
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMessage
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from epc_ros.ros_io.conversions import ns_to_stamp
from epc_ros.ros_io.qos import LATCHED, LOCKSTEP_CHAIN, STREAM

from helpers.node_harness import NodeHarness

ROOT = Path(__file__).resolve().parents[2]
LINE = "kind: line\nstart_xy: [0.0, 0.0]\nheading_rad: 0.0\nlength_m: 50.0\n"


def build_harness(rclpy_context, tmp_path, extra_overrides=()):
    from visualization_msgs.msg import MarkerArray

    from epc_ros.nodes.controller import ControllerNode

    path_file = tmp_path / "line.yaml"
    path_file.write_text(LINE)
    overrides = [Parameter("node.lockstep", value=True),
                 Parameter("node.path_file", value=str(path_file)),
                 Parameter("elastic_translation.threshold", value=0.15),
                 Parameter("elastic_translation.max_input", value=1.0), *extra_overrides]

    harness = NodeHarness(rclpy_context, ControllerNode(context=rclpy_context,
                                                        parameter_overrides=overrides), "probe")
    harness.controller = harness.node
    harness.commands, harness.states, harness.paths = [], [], []
    harness.markers = []
    harness.probe.create_subscription(TwistStamped, "cmd_vel", harness.commands.append, STREAM)
    harness.probe.create_subscription(ElasticState, "epc/state", harness.states.append, STREAM)
    harness.probe.create_subscription(PathMessage, "epc/guide_path", harness.paths.append,
                                      LATCHED)
    harness.probe.create_subscription(MarkerArray, "epc/markers", harness.markers.append,
                                      STREAM)
    # The controller runs in lockstep: its step inputs are on the lockstep chain's QoS.
    harness.odom = harness.probe.create_publisher(Odometry, "odom", LOCKSTEP_CHAIN)
    harness.intent = harness.probe.create_publisher(UserIntent, "user_intent", LOCKSTEP_CHAIN)
    return harness


def close_harness(harness):
    harness.close()


@pytest.fixture
def controller_harness(rclpy_context, tmp_path):
    harness = build_harness(rclpy_context, tmp_path)
    yield harness
    close_harness(harness)


@pytest.fixture
def realtime_harness(rclpy_context, tmp_path):
    """The controller on a 200 Hz wall-clock timer (realtime mode)."""
    harness = build_harness(rclpy_context, tmp_path, [
        Parameter("node.lockstep", value=False), Parameter("control_rate_hz", value=200.0)])
    yield harness
    close_harness(harness)


def spin_until(harness, condition, timeout_s=10.0):
    return harness.spin_until(condition, timeout_s, period_s=0.05)


def publish_step(harness, stamp_ns, *, y=0.0, forward=0.0, lateral=0.0, frame="odom"):
    odometry = Odometry()
    odometry.header.stamp = ns_to_stamp(stamp_ns)
    odometry.header.frame_id = frame
    odometry.pose.pose.position.x = 1.0
    odometry.pose.pose.position.y = y
    odometry.pose.pose.orientation.w = 1.0
    intent = UserIntent()
    intent.header.stamp = ns_to_stamp(stamp_ns)
    intent.speed_demand = forward
    intent.force_x = forward
    intent.force_y = lateral
    intent.enabled = True
    harness.odom.publish(odometry)
    harness.intent.publish(intent)


def test_one_tick_per_step_and_the_latched_path(controller_harness):
    harness = controller_harness
    assert spin_until(harness, lambda: harness.paths)
    assert len(harness.paths[0].poses) > 100
    # Wait for the controller to be matched before publishing (volatile topics).
    assert spin_until(harness, lambda: harness.odom.get_subscription_count() > 0)
    for k in range(5):
        publish_step(harness, 10_000_000 * k)
        count = k + 1
        assert spin_until(harness, lambda count=count: len(harness.states) == count)
    assert len(harness.commands) == 5
    assert harness.states[-1].mode == ElasticState.GUIDED
    assert [c.header.stamp.nanosec for c in harness.commands] == [10_000_000 * k
                                                                  for k in range(5)]
    for k in range(5, 50):
        publish_step(harness, 10_000_000 * k, y=0.3, forward=1.0)
    assert spin_until(harness, lambda: len(harness.commands) == 50)
    assert harness.commands[-1].twist.linear.x > 0.0
    assert harness.commands[-1].twist.angular.z < 0.0        # left of the path: turn right
    # 50 ticks over 490 ms of stamps: RViz markers at 10 Hz (stamps 0, 100, ..., 400 ms).
    assert spin_until(harness, lambda: len(harness.markers) >= 5)
    spin_until(harness, lambda: False, timeout_s=0.2)
    assert len(harness.markers) == 5


@pytest.mark.realtime
def test_realtime_ticks_keep_the_rate_and_a_late_timer_call_catches_up(realtime_harness):
    import time

    harness = realtime_harness
    controller = harness.controller
    assert controller.schedule is not None                  # wall clock: deadline schedule
    assert spin_until(harness, lambda: len(harness.states) >= 20)
    stamps = [stamp_ns(state.header.stamp) for state in harness.states]
    assert stamps == sorted(set(stamps))                    # distinct and increasing
    # A timer call 4 periods (20 ms) after the previous one runs the 4 ticks it owes, each
    # stamped with its own time, instead of the one an rcl timer alone would give.
    ticks = []
    tick = controller.tick
    controller.tick = lambda now_ns: (ticks.append(now_ns), tick(now_ns))
    controller.on_control_tick()
    started = time.monotonic()
    time.sleep(0.020)
    ticks.clear()
    controller.on_control_tick()
    periods = (time.monotonic() - started) / 0.005
    if periods * 0.005 < controller.schedule.max_lag_ns / 1e9:
        assert len(ticks) >= 4 and abs(len(ticks) - periods) <= 1.5, (ticks, periods)
    else:  # the VM stalled past the lag limit in between: the schedule restarts instead
        assert len(ticks) == 1
    assert ticks == sorted(set(ticks))


@pytest.mark.realtime
def test_a_new_control_rate_applies_to_the_timer(realtime_harness):
    harness = realtime_harness
    controller = harness.controller
    result = controller.set_parameters([Parameter("control_rate_hz", value=50.0)])[0]
    assert result.successful, result.reason
    assert controller.control_timer.timer_period_ns == 20_000_000
    assert controller.schedule.period_ns == 20_000_000


def test_a_realtime_controller_waits_stopped_for_its_first_inputs(realtime_harness):
    """Ticks before the first pose, then before the first intent, are STOPPED with the reason
    code of what is awaited (a realtime graph coming up, a respawned controller): none is a
    FAULT, which a run's verdict counts, and every command is zero."""
    harness = realtime_harness
    assert spin_until(harness, lambda: len(harness.states) >= 3)
    assert {(s.mode, s.reason_code) for s in harness.states} == {
        (ElasticState.STOPPED, ElasticState.REASON_NO_POSE)}
    assert spin_until(harness, lambda: harness.odom.get_subscription_count() > 0)

    def odometry_came():
        odometry = Odometry()
        odometry.header.stamp = harness.controller.get_clock().now().to_msg()
        odometry.header.frame_id = "odom"
        odometry.pose.pose.position.x = 1.0
        odometry.pose.pose.orientation.w = 1.0
        harness.odom.publish(odometry)
        return any(s.reason_code == ElasticState.REASON_NO_INTENT for s in harness.states)

    assert spin_until(harness, odometry_came)
    assert ElasticState.FAULT not in {s.mode for s in harness.states}
    assert "waiting for the first user intent" in {s.fault_reason for s in harness.states}
    assert all(c.twist.linear.x == 0.0 and c.twist.angular.z == 0.0
               for c in harness.commands)


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_wrong_odometry_frame_is_a_fault(controller_harness):
    harness = controller_harness
    assert spin_until(harness, lambda: harness.odom.get_subscription_count() > 0)
    publish_step(harness, 0, frame="map")
    assert spin_until(harness, lambda: harness.states)
    assert harness.states[0].mode == ElasticState.FAULT
    assert "frame" in harness.states[0].fault_reason


def test_run_time_parameter_changes_are_validated(controller_harness):
    harness = controller_harness
    client = harness.probe.create_client(SetParameters, "/controller/set_parameters")
    assert client.wait_for_service(timeout_sec=10.0)
    bad = Parameter("wheelchair.k_p", value=-2.0).to_parameter_msg()
    future = client.call_async(SetParameters.Request(parameters=[bad]))
    assert spin_until(harness, future.done)
    result = future.result().results[0]
    assert not result.successful
    assert "wheelchair.k_p" in result.reason and "(0, inf)" in result.reason
    good = Parameter("wheelchair.k_p", value=3.0).to_parameter_msg()
    future = client.call_async(SetParameters.Request(parameters=[good]))
    assert spin_until(harness, future.done)
    assert future.result().results[0].successful
    assert harness.controller.core.wheelchair.k_p == 3.0


def test_the_shipped_invalid_config_is_rejected_naming_the_parameter():
    from ament_index_python.packages import get_package_prefix
    executable = Path(get_package_prefix("epc_ros")) / "lib" / "epc_ros" / "controller"
    result = subprocess.run(
        [str(executable), "--ros-args", "--params-file",
         str(ROOT / "config" / "invalid_wheelchair.yaml")],
        capture_output=True, text=True, timeout=30)
    assert result.returncode != 0
    output = result.stdout + result.stderr
    assert "wheelchair.k_p" in output or "max_deceleration_mps2" in output
    assert "Traceback" not in output


def test_a_malformed_params_file_stops_with_one_line_naming_file_and_line(tmp_path):
    from ament_index_python.packages import get_package_prefix
    executable = Path(get_package_prefix("epc_ros")) / "lib" / "epc_ros" / "controller"
    params = tmp_path / "broken.yaml"
    params.write_text("controller:\n  ros__parameters:\n    wheelchair:\n      k_p: [1, 2\n")
    result = subprocess.run([str(executable), "--ros-args", "--params-file", str(params)],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    (line,) = [text for text in result.stderr.splitlines() if text.startswith("error:")]
    assert str(params) in line and "line 4" in line


def _planned_path(frame="odom", stamp_ns=1, poses=((0.0, 0.0), (1.0, 0.0), (2.0, 0.1),
                                                     (3.0, 0.3))):
    from geometry_msgs.msg import PoseStamped

    message = PathMessage()
    message.header.frame_id = frame
    message.header.stamp = ns_to_stamp(stamp_ns)
    for x, y in poses:
        pose = PoseStamped()
        pose.header = message.header
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.pose.orientation.w = 1.0
        message.poses.append(pose)
    return message


def test_a_planned_path_reaches_the_controller_from_latched_and_volatile_publishers(
        controller_harness):
    import yaml
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    harness = controller_harness
    definitions = []
    harness.probe.create_subscription(String, "epc/path_definition", definitions.append,
                                      LATCHED)
    assert spin_until(harness, lambda: definitions)  # the path file's
    latched = harness.probe.create_publisher(PathMessage, "epc/path", LATCHED)
    volatile = harness.probe.create_publisher(PathMessage, "epc/path", QoSProfile(depth=10))
    # A latched writer matches both of the controller's readers; a volatile one (ros2 topic
    # pub's default) only the volatile reader.
    assert spin_until(harness, lambda: latched.get_subscription_count() == 2
                      and volatile.get_subscription_count() == 1)
    latched.publish(_planned_path(stamp_ns=1))
    assert spin_until(harness, lambda: len(definitions) == 2)
    spin_until(harness, lambda: False, timeout_s=0.5)
    assert len(definitions) == 2  # one switch: the second reader's copy was dropped
    spec = yaml.safe_load(definitions[-1].data)
    assert spec["kind"] == "waypoints"
    volatile.publish(_planned_path(stamp_ns=2, poses=((0.0, 0.0), (2.0, 0.0), (4.0, 0.0))))
    assert spin_until(harness, lambda: len(definitions) == 3)
    assert yaml.safe_load(definitions[-1].data)["points"][-1][0] == pytest.approx(4.0, abs=0.02)
    # Refused, with the reason counted: another frame, a cusp.
    before = harness.controller.rejected
    volatile.publish(_planned_path(frame="map", stamp_ns=3))
    volatile.publish(_planned_path(stamp_ns=4, poses=((0.0, 0.0), (1.0, 0.0), (0.0, 0.1))))
    assert spin_until(harness, lambda: harness.controller.rejected == before + 2)
    spin_until(harness, lambda: False, timeout_s=0.3)
    assert len(definitions) == 3


def test_a_path_request_from_ros2_topic_pub_defaults_arrives(controller_harness):
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    harness = controller_harness
    definitions = []
    harness.probe.create_subscription(String, "epc/path_definition", definitions.append,
                                      LATCHED)
    assert spin_until(harness, lambda: definitions)
    request = harness.probe.create_publisher(String, "epc/path_request", QoSProfile(depth=10))
    assert spin_until(harness, lambda: request.get_subscription_count() == 1)
    request.publish(String(data="kind: circle\nradius_m: 3.0\n"))
    assert spin_until(harness, lambda: len(definitions) == 2)
    assert "circle" in definitions[-1].data


def test_the_waypoint_headings_mode_and_the_path_must_agree_over_the_service(rclpy_context,
                                                                              tmp_path):
    """orientation.mode waypoint_headings is refused while the path gives no headings (as
    `ros2 param set` sees it); once it is on, a path request without headings is refused."""
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    harness = build_harness(rclpy_context, tmp_path, [Parameter("vehicle", value="scooter")])
    try:
        client = harness.probe.create_client(SetParameters, "/controller/set_parameters")
        assert client.wait_for_service(timeout_sec=10.0)

        def set_mode(mode):
            future = client.call_async(SetParameters.Request(parameters=[
                Parameter("orientation.mode", value=mode).to_parameter_msg()]))
            assert spin_until(harness, future.done)
            return future.result().results[0]

        refused = set_mode("waypoint_headings")
        assert not refused.successful
        assert "headings_rad" in refused.reason and "line path gives none" in refused.reason
        assert harness.controller.core.orientation.mode.value == "path_relative"

        definitions = []
        harness.probe.create_subscription(String, "epc/path_definition", definitions.append,
                                          LATCHED)
        assert spin_until(harness, lambda: definitions)
        request = harness.probe.create_publisher(String, "epc/path_request",
                                                 QoSProfile(depth=10))
        assert spin_until(harness, lambda: request.get_subscription_count() == 1)
        request.publish(String(data="kind: waypoints\npoints: [[0, 0], [4, 0.5], [8, 0]]\n"
                                    "headings_rad: [0.0, 0.4, 0.0]\n"))
        assert spin_until(harness, lambda: len(definitions) == 2)
        assert "headings_rad" in definitions[-1].data
        assert set_mode("waypoint_headings").successful
        rejected = harness.controller.rejected
        request.publish(String(data="kind: circle\nradius_m: 3.0\n"))
        assert spin_until(harness, lambda: harness.controller.rejected == rejected + 1)
        assert len(definitions) == 2 and "headings_rad" in definitions[-1].data
    finally:
        close_harness(harness)


def test_the_waypoint_headings_mode_on_a_path_file_without_headings_is_refused_at_start_up(
        rclpy_context, tmp_path):
    with pytest.raises(ValueError, match=r"node.path_file .*line.yaml: .*headings_rad"):
        build_harness(rclpy_context, tmp_path, [
            Parameter("vehicle", value="scooter"),
            Parameter("orientation.mode", value="waypoint_headings")])
