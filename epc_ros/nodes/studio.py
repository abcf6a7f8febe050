"""The studio node: serves the browser page and bridges it to the simulated graph.

The page is the person at the vehicle. For the wheelchair it publishes ``joy`` as a joystick
driver would (axes[0] lateral, + = left; axes[1] forward; buttons[0] the deadman, held while
the on-screen stick or the pad's button is held); for the Scooter ``operator/handle_wrench``
(the hand's push, base frame; the plant's sensor model makes ``ft_sensor/wrench`` from it).
Start and Abort release and hold the controller (``epc/lock``); Reset holds it, puts the
simulated vehicle at rest at a pose (``sim/reset_pose``) and restarts odometry there (its
``initial_*`` parameters); settings go through the nodes' parameter services, so a refused
value comes back with ROS's reason.

The set-up (``epc_ros.core.input.setup_messages``): obstacles added and removed by click go to
the plant as requests on ``sim/obstacle_request`` (the page sees the result on the latched
``sim/obstacles``); an applied set-up sends its path (a bundled path file, or the clicked
waypoints smoothed as the controller smooths a nav_msgs/Path) on ``epc/path_request`` and
resets the vehicle to its initial pose relative to that path; a saved set-up is that path and
pose, the current obstacles and the page's settings as a scenario that ``epc-ros sim`` runs
(written to ``setup_dir``, and its text sent back to the page).

Plots, Record, Play, Compare: every ElasticState and ground truth goes to the page as a row of
numbers stamped with its header stamp (``epc_ros.core.input.plot_stream``, bounded, sent with
the live state). A run is a Start..end segment of the session (``epc_ros.core.sim.studio_runs``):
its record is a bag the studio writes from Start to the run's end (``runs_dir/<n>/bag``: the
state, true pose, path, obstacles, the page's input and lock), served on
``/runs/<n>.mcap?token=...``; Play resets to a recorded run's path, pose and
obstacles, presses Start and publishes that run's recorded input at the same offsets from
Start (as ``epc-ros replay --into-graph`` plays a device topic into live nodes); Compare runs
``epc-ros compare``'s analysis on recorded runs and sends its table and the overlaid series.

Safety (see ``epc_ros.core.input.browser_input``): one device message per browser message,
never a repeat; on release, WebSocket close or ``silence_timeout_s`` without a message one
centred, disabled sample, then nothing, so the graph's input timeout and start-up interlock
act as for an unplugged joystick. The server listens on ``host`` (loopback by default) and
accepts a WebSocket only from the page's own origin with the session token printed with the
URL; malformed, oversized (> 4 kB) and too frequent (> 200 Hz) messages are refused and
counted (/diagnostics and the page show the counts). With ``require_sim_plant`` the node ends
(exit 2) unless the graph's plant is an open-ended simulated one: it never drives a graph the
studio did not start.

Threads: rclpy spins in the main thread (``run_node``); the aiohttp server runs its asyncio
loop in a second thread. Subscription callbacks keep the newest values under a lock; the
loop reads them to send the page's state at ``state_rate_hz``.
"""

from __future__ import annotations

import asyncio
import collections
import enum
import hmac
import json
import math
import secrets
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aiohttp import WSMsgType, web
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Joy
from std_msgs.msg import Bool, String
from visualization_msgs.msg import Marker, MarkerArray

from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
from epc_ros.core.files.path_files import load_path_file, load_path_yaml, path_to_yaml
from epc_ros.core.input.browser_input import (
    MAX_MESSAGE_BYTES,
    NEUTRAL_JOY,
    NEUTRAL_WRENCH,
    ControlRequest,
    InputWatchdog,
    JoyInput,
    MessageKind,
    ParameterRequest,
    RateLimiter,
    Refusal,
    RefusalKind,
    ResetRequest,
    StudioParameters,
    WrenchInput,
    parse_message,
)
from epc_ros.core.input.plot_stream import (
    STATE_PLOT_FIELDS,
    TRUTH_PLOT_FIELDS,
    PlotBuffer,
    state_row,
    truth_row,
)
from epc_ros.core.input.setup_messages import (
    BundledPath,
    CompareRunsRequest,
    PlayRunRequest,
    SaveSetupRequest,
    SetupRequest,
)
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.parameters import parameter_specs
from epc_ros.core.sim.obstacles import (
    MAX_OBSTACLES,
    AddObstacle,
    ClearObstacles,
    RemoveObstacle,
    checked_obstacle,
    obstacle_request_text,
)
from epc_ros.core.sim.scenario import Obstacle
from epc_ros.core.sim.studio_runs import (
    RunSetup,
    RunStatus,
    StudioRun,
    StudioRuns,
    play_due_times,
)
from epc_ros.core.sim.studio_setup import (
    InitialPose,
    PathFromSpec,
    PathFromWaypoints,
    SetupError,
    StudioSetup,
    initial_world_pose,
    scenario_yaml,
    setup_path,
)
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io import plant_io
from epc_ros.ros_io.conversions import ns_to_stamp, yaw_from_quaternion
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import StopRequest, run_node
from epc_ros.ros_io.parameters import declare_node_parameters
from epc_ros.ros_io.qos import LATCHED, STREAM, bag_qos

if TYPE_CHECKING:
    # The bag layer (mcap, rosbags: ~65 ms) is imported only where runs are recorded
    # (runs_dir set): see _warm_bag_types, _record and _begin_run.
    from epc_ros.bag.writer import BagWriter

__all__ = ["StudioNode", "main", "SETTINGS", "web_directory"]

STAMP_STEP_NS = 1000  # a sample within the previous one's sim step: 1 us after it
TICK_S = 0.02  # wall s between checks of the silence timeout
SERVICE_TIMEOUT_S = 5.0
RESEND_S = 0.5  # wall s before a request whose effect is not seen is sent again (doubling)
PATH_TAKE_TIMEOUT_S = 15.0  # wall s for the controller's path set-up beside the realtime loop
# (a waypoint path's spline imports scipy.interpolate: seconds on a loaded machine)
PLANT_CHECK_TIMEOUT_S = 30.0
PATH_POINTS = 400
RUN_TOPIC_TYPES = {
    names.ELASTIC_STATE: ("epc_ros_msgs/msg/ElasticState", STREAM),
    names.GROUND_TRUTH: ("nav_msgs/msg/Odometry", STREAM),
    names.PATH_DEFINITION: ("std_msgs/msg/String", LATCHED),
    names.OBSTACLES: ("visualization_msgs/msg/MarkerArray", LATCHED),
    names.JOY: ("sensor_msgs/msg/Joy", STREAM),
    names.HANDLE_WRENCH: ("geometry_msgs/msg/WrenchStamped", STREAM),
    names.LOCK: ("std_msgs/msg/Bool", STREAM),
    names.STEERING_COMMAND: ("epc_ros_msgs/msg/SteeringCommand", STREAM),
}
"""What a run's bag holds (topic: type, the QoS its publisher offers): the controller's state,
the true pose, the path and obstacles (latched: their last message before Start is written at
Start), the page's input and lock, and the Scooter's steering command."""
LATCHED_RUN_TOPICS = (names.PATH_DEFINITION, names.OBSTACLES)
RUN_FLUSH_PERIOD_S = math.inf  # no periodic fsync while a run records (once at its end)
COMPARE_POINTS = 600  # points per overlaid series sent to the page
PLAY_TAIL_NS = 200_000_000  # sim ns a played run goes on after the recorded run's last input
TRAIL_SPACING_M = 0.02
# The page's own WebSocket messages are small; anything up to this is read and refused by
# size as "oversized" (counted); beyond it aiohttp closes the socket (also counted).
SOCKET_READ_LIMIT_BYTES = 64 * 1024

SETTINGS: dict[VehicleKind, tuple[tuple[str, str], ...]] = {
    VehicleKind.WHEELCHAIR: (
        ("controller", "normal_input_method"),
        ("controller", "elastic_translation.threshold"),
        ("controller", "elastic_translation.ramp"),
        ("controller", "elastic_translation.alpha_min"),
        ("controller", "elastic_translation.alpha_max"),
        ("controller", "wheelchair.k_p"),
        ("controller", "wheelchair.k_v"),
        ("controller", "wheelchair.k_f"),
        ("controller", "max_speed_mps"),
    ),
    VehicleKind.SCOOTER: (
        ("controller", "normal_input_method"),
        ("controller", "elastic_translation.threshold"),
        ("controller", "elastic_translation.alpha_min"),
        ("controller", "elastic_translation.alpha_max"),
        ("controller", "elastic_rotation.threshold"),
        ("controller", "elastic_rotation.alpha_min"),
        ("controller", "elastic_rotation.alpha_max"),
        ("controller", "scooter.k_p_lateral"),
        ("controller", "scooter.k_v_lateral"),
        ("controller", "scooter.k_p_orientation"),
        ("controller", "scooter.k_f"),
        ("controller", "scooter.k_tau"),
    ),
}
"""The settings the page offers, (node, ROS parameter), per vehicle; only these may be set."""

MODE_NAMES = {0: "GUIDED", 1: "ELASTIC", 2: "STOPPED", 3: "FAULT", 4: "MANUAL"}


def web_directory() -> Path:
    """studio_web/ in the source tree or, installed, share/epc_ros/studio_web."""
    source = Path(__file__).resolve().parents[2] / "studio_web"
    if (source / "index.html").is_file():
        return source
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("epc_ros")) / "studio_web"


def _setting_descriptor(node_name: str, name: str, vehicle: VehicleKind) -> dict[str, Any]:
    """What the page shows of one setting: from the node's schema (bounds, choices)."""
    for slot in NODES[node_name].slots(vehicle):
        for spec in parameter_specs(slot.schema):
            if slot.ros_name(spec.name) == name:
                choices = None
                if spec.options is not None:
                    choices = [[member.value, member.name.lower()] for member in spec.options]
                elif spec.choices is not None:
                    choices = [[value, str(value)] for value in spec.choices]
                return {"node": node_name, "name": name, "unit": spec.unit,
                        "description": spec.description, "minimum": spec.minimum,
                        "maximum": spec.maximum, "choices": choices,
                        "type": spec.ros_type.__name__, "value": spec.ros_default}
    raise KeyError(f"{node_name} declares no parameter {name!r} for the {vehicle.value}")


def _parameter_value(value: bool | int | float | str) -> ParameterValue:
    if isinstance(value, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    if isinstance(value, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    if isinstance(value, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)


def _python_value(value: ParameterValue) -> Any:
    return {ParameterType.PARAMETER_BOOL: value.bool_value,
            ParameterType.PARAMETER_INTEGER: value.integer_value,
            ParameterType.PARAMETER_DOUBLE: value.double_value,
            ParameterType.PARAMETER_STRING: value.string_value}.get(value.type)


def _bundled_path_names() -> list[str]:
    """The bundled path files (config/paths) the page offers: those that load."""
    names_found: set[str] = set()
    for directory in plant_io._config_dirs("paths"):
        for file in sorted(directory.glob("*.yaml")):
            try:
                load_path_file(file)
            except (ValueError, OSError):
                continue  # e.g. a deliberately invalid file kept for tests
            names_found.add(file.stem)
    return sorted(names_found)


def _warm_bag_types() -> None:
    """Build the run bags' message definitions and hashes once (cached by the bag layer)."""
    from epc_ros.bag.typestore import typestore
    from epc_ros.bag.writer import message_definition

    store = typestore()
    for msgtype, _qos in RUN_TOPIC_TYPES.values():
        try:
            message_definition(msgtype, store)
            store.hash_rihs01(msgtype)
        except Exception:  # noqa: BLE001 - only a warm-up; add_topic says what is wrong
            pass


def _downsampled(values, limit: int = COMPARE_POINTS) -> list:
    """At most ``limit`` evenly spaced values (the last kept), as JSON numbers (NaN: null)."""
    count = len(values)
    step = max(1, math.ceil(count / limit))
    picked = list(range(0, count, step))
    if count and picked[-1] != count - 1:
        picked.append(count - 1)
    return [float(values[i]) if math.isfinite(float(values[i])) else None for i in picked]


class Connection(enum.Enum):
    """A page's role: the first open page drives, later ones only watch."""

    DRIVER = "driver"
    VIEWER = "viewer"


class StudioNode(Node):
    """Serves the page on ``host:port`` and bridges it to the graph."""

    def __init__(self, *, stop: StopRequest | None = None, token: str | None = None,
                 **node_options) -> None:
        """Args: stop: requested when the node must end (a graph it did not start);
        token: the session token (default: a fresh random one); node_options: rclpy's."""
        super().__init__("studio", **node_options)
        self._log = NodeLog(self.get_logger())
        self._stop = stop
        self.exit_code = 0
        values = declare_node_parameters(self, NODES["studio"])
        self._params: StudioParameters = values[""]
        self._vehicle = VehicleKind(self._params.vehicle.value)
        self.token = token or secrets.token_urlsafe(24)
        self.url = ""
        self._lock = threading.Lock()
        self._counts: collections.Counter = collections.Counter()
        self._truth: Odometry | None = None
        self._state: Any = None
        self._distance_m = 0.0
        self._last_xy: tuple[float, float] | None = None
        self._path = None
        self._path_points: list[list[float]] = []
        self._obstacles: list[list[float]] = []  # [x_m, y_m, radius_m, id] each
        # The set-up applied last: its path source, built path and initial pose (to save).
        self._applied_setup: tuple[PathFromSpec | PathFromWaypoints, Any, InitialPose] | None \
            = None
        self._locked = True
        self._lock_sent = False
        self._path_yaml = ""
        self._path_definitions = 0  # path definitions received (a sent path took effect)
        self._plot_state, self._plot_truth = PlotBuffer(), PlotBuffer()
        self._runs = StudioRuns()
        self._run_lock = threading.Lock()
        self._play_task: asyncio.Task | None = None
        # The recording run's bag (None: no run records) and the latched topics' newest
        # messages (CDR), written at a run's Start; guarded by _record_lock (both threads).
        self._record_lock = threading.Lock()
        self._run_writer: BagWriter | None = None
        self._latched_data: dict[str, bytes] = {}
        self._bundled_paths = _bundled_path_names()
        # The bag layer's typestore takes seconds to build: built now, before the page is
        # served, not when the first run's bag opens on Start (that stalled the page's loop
        # and so the Start itself, for 15 s on a loaded machine).
        if self._params.runs_dir:
            _warm_bag_types()
        self._last_stamp_ns = 0
        self._reset_pose: tuple[float, float, float] | None = None
        self._reset_seen = False
        self._settings = [_setting_descriptor(node, name, self._vehicle)
                          for node, name in SETTINGS[self._vehicle]]
        neutral = NEUTRAL_WRENCH if self._vehicle is VehicleKind.SCOOTER else NEUTRAL_JOY
        self._watchdog = InputWatchdog(neutral, silence_timeout_s=self._params.silence_timeout_s)

        callbacks = {
            names.GROUND_TRUTH: self.on_ground_truth, names.ELASTIC_STATE: self.on_state,
            names.PATH_DEFINITION: self.on_path_definition, names.OBSTACLES: self.on_obstacles}
        if self._vehicle is VehicleKind.SCOOTER:
            callbacks[names.STEERING_COMMAND] = self.on_steering_command
        endpoints = create_endpoints(
            self, NODES["studio"].endpoints_for(self._vehicle, values), callbacks)
        publishers = endpoints.publishers
        self._hand_publisher = publishers[
            names.HANDLE_WRENCH if self._vehicle is VehicleKind.SCOOTER else names.JOY]
        self._lock_publisher = publishers[names.LOCK]
        self._reset_publisher = publishers[names.RESET_POSE]
        self._obstacle_request_publisher = publishers[names.OBSTACLE_REQUEST]
        self._path_request_publisher = publishers[names.PATH_REQUEST]
        self._set_clients = {node: self.create_client(SetParameters, f"{node}/set_parameters")
                             for node in ("controller",)}
        self._reset_client = self.create_client(SetParametersAtomically,
                                                "odometry/set_parameters_atomically")
        self._get_clients = {node: self.create_client(GetParameters, f"{node}/get_parameters")
                             for node in ("controller", "plant")}
        self.diagnostics = DiagnosticsPublisher(self, sample=self._health)
        self.create_timer(0.1, self.on_lock_tick)

        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._sockets: dict[web.WebSocketResponse, Connection] = {}
        self._server_error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, name="studio-web", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout=10.0) or self._server_error is not None:
            raise RuntimeError(f"the studio's web server did not start: {self._server_error}")
        self._log.info(f"serving {self.url}")

    # --- ROS callbacks (rclpy thread) ---------------------------------------------------------
    def on_ground_truth(self, message: Odometry) -> None:
        """Keep the newest true pose; add its step to the distance travelled."""
        self._record(names.GROUND_TRUTH, message)
        position = message.pose.pose.position
        twist = message.twist.twist
        stamp = message.header.stamp
        q = message.pose.pose.orientation
        with self._lock:
            self._truth = message
            self._plot_truth.add(truth_row(
                stamp.sec * NS_PER_S + stamp.nanosec, position.x, position.y,
                yaw_from_quaternion(q.x, q.y, q.z, q.w), twist.linear.x, twist.linear.y,
                twist.angular.z))
            if self._reset_pose is not None:
                q = message.pose.pose.orientation
                yaw = yaw_from_quaternion(q.x, q.y, q.z, q.w)
                twist = message.twist.twist
                if (max(abs(position.x - self._reset_pose[0]),
                        abs(position.y - self._reset_pose[1]),
                        abs(math.remainder(yaw - self._reset_pose[2], math.tau))) < 1e-9
                        and max(abs(twist.linear.x), abs(twist.linear.y),
                                abs(twist.angular.z)) < 1e-9):
                    self._reset_seen, self._reset_pose = True, None
            if self._last_xy is not None:
                step = math.hypot(position.x - self._last_xy[0], position.y - self._last_xy[1])
                if step < 1.0:  # a reset is no travel
                    self._distance_m += step
            self._last_xy = (position.x, position.y)

    def on_state(self, message) -> None:
        """Keep the controller's newest ElasticState (and its row for the plots)."""
        self._record(names.ELASTIC_STATE, message)
        stamp = message.header.stamp
        with self._lock:
            self._state = message
            self._plot_state.add(state_row(stamp.sec * NS_PER_S + stamp.nanosec, message))

    def on_path_definition(self, message: String) -> None:
        """The guiding path (latched YAML): kept for the projection point, sampled for the
        page's top view."""
        self._record(names.PATH_DEFINITION, message)
        try:
            path = load_path_yaml(message.data, filename=names.PATH_DEFINITION)
        except (ValueError, OSError) as err:
            self._log.warning(f"cannot read the path definition: {err}")
            return
        length = path.length_m
        points = []
        for index in range(PATH_POINTS + 1):
            sample = path.sample(length * index / PATH_POINTS)
            points.append([float(sample.x_m), float(sample.y_m)])
        with self._lock:
            self._path, self._path_points, self._path_yaml = path, points, message.data
            self._path_definitions += 1
        self._broadcast_threadsafe({"type": "scene", **self._scene()})

    def on_obstacles(self, message: MarkerArray) -> None:
        """The world's round obstacles (latched markers): centre and radius (m), and the id
        (the marker's) that a removal names."""
        self._record(names.OBSTACLES, message)
        obstacles = [[m.pose.position.x, m.pose.position.y, 0.5 * m.scale.x, m.id]
                     for m in message.markers if m.action == Marker.ADD]
        with self._lock:
            self._obstacles = obstacles
        self._broadcast_threadsafe({"type": "scene", **self._scene()})

    def on_steering_command(self, message) -> None:
        """The Scooter's steering command: recorded in a run's bag only (its command)."""
        self._record(names.STEERING_COMMAND, message)

    def _record(self, topic: str, message) -> None:
        """Write a message into the recording run's bag (logged at the studio's sim time, as
        the recorder logs); keep a latched topic's newest for the next run's Start."""
        if not self._params.runs_dir:
            return
        with self._record_lock:
            writer = self._run_writer
            if writer is None and topic not in LATCHED_RUN_TOPICS:
                return
            data = serialize_message(message)
            if topic in LATCHED_RUN_TOPICS:
                self._latched_data[topic] = data
            if writer is None:
                return
            from epc_ros.bag.writer import BagWriteError  # loaded with the writer

            try:
                writer.write("/" + topic, data, self._now_ns())
            except BagWriteError as err:
                self._run_writer = None
                self._log.throttled_error(f"run recording stopped: {err}")
                with self._run_lock:
                    run = self._runs.recording
                    if run is not None:
                        run.reason = f"recording stopped: {err}"

    def on_lock_tick(self) -> None:
        """Hold the controller (locked) from the start: sent once the controller listens."""
        if not self._lock_sent and self._lock_publisher.get_subscription_count() > 0:
            self._lock_sent = True
            self._publish_lock(self._locked)

    # --- publishing (either thread: rclpy publishers are thread-safe) ----------------------------
    def _publish_lock(self, locked: bool) -> None:
        self._locked = locked
        message = Bool(data=locked)
        self._lock_publisher.publish(message)
        self._record(names.LOCK, message)

    def _publish_input(self, sample: JoyInput | WrenchInput, *, released: bool = False) -> None:
        """Publish one device sample: a browser control message's (counted ``published``) or,
        ``released``, the studio's own neutral one on release, close or silence
        (``published_neutral``), so the counts say one sample per accepted message."""
        # Strictly increasing stamps, as a device driver's: the sim clock moves in plant steps
        # (20 ms), the page sends faster, and an input refuses a repeated stamp as out of order.
        now_ns = max(self.get_clock().now().nanoseconds, self._last_stamp_ns + STAMP_STEP_NS)
        self._last_stamp_ns = now_ns
        stamp = ns_to_stamp(now_ns)
        if isinstance(sample, WrenchInput):
            message = WrenchStamped()
            message.header.stamp = stamp
            message.header.frame_id = names.BASE_FRAME
            message.wrench.force.x = sample.force_x_n
            message.wrench.force.y = sample.force_y_n
            message.wrench.torque.z = sample.torque_z_nm
            self._hand_publisher.publish(message)
            self._record(names.HANDLE_WRENCH, message)
        else:
            joy = Joy(axes=[sample.lateral, sample.forward], buttons=[int(sample.enabled)])
            joy.header.stamp = stamp
            self._hand_publisher.publish(joy)
            self._record(names.JOY, joy)
        self._counts["published_neutral" if released else "published"] += 1

    # --- the page's state --------------------------------------------------------------------
    def _scene(self) -> dict[str, Any]:
        with self._lock:
            return {"vehicle": self._vehicle.value, "path": self._path_points,
                    "obstacles": self._obstacles, "footprint": self._footprint(),
                    "settings": self._settings, "bundled_paths": self._bundled_paths,
                    "plot_fields": {"state": [name for name, _ in STATE_PLOT_FIELDS],
                                    "truth": list(TRUTH_PLOT_FIELDS)},
                    "recording": bool(self._params.runs_dir)}

    def _footprint(self) -> list[list[float]]:
        """The vehicle's outline in its base frame (m)."""
        if self._vehicle is VehicleKind.SCOOTER:
            return ScooterGeometry().footprint_vertices().tolist()
        geometry = WheelchairGeometry()
        rear = -geometry.reference_point_from_rear_m
        front = rear + geometry.footprint_length_m
        half = 0.5 * geometry.footprint_width_m
        return [[rear, -half], [front, -half], [front, half], [rear, half]]

    def _live(self) -> dict[str, Any]:
        with self._lock:
            truth, state, path = self._truth, self._state, self._path
            live: dict[str, Any] = {"type": "state", "locked": self._locked,
                                    "held": self._watchdog.is_held,
                                    "distance_m": self._distance_m,
                                    "counts": dict(self._counts)}
        if truth is not None:
            pose = truth.pose.pose
            q = pose.orientation
            stamp = truth.header.stamp
            live.update(time_s=stamp.sec + stamp.nanosec / NS_PER_S,
                        pose=[pose.position.x, pose.position.y,
                              yaw_from_quaternion(q.x, q.y, q.z, q.w)],
                        speed_mps=math.hypot(truth.twist.twist.linear.x,
                                             truth.twist.twist.linear.y))
        if state is not None:
            live.update(s_m=state.s, y_m=state.y, heading_error_rad=state.heading_error,
                        alpha=state.alpha_translation, alpha_rotation=state.alpha_rotation,
                        normal_input=state.normal_input, mode=MODE_NAMES.get(state.mode, "?"),
                        reason=state.fault_reason, method=state.normal_input_method)
            if path is not None and math.isfinite(state.s):
                sample = path.sample(state.s)
                live["projection"] = [float(sample.x_m), float(sample.y_m)]
        return live

    def _health(self) -> Health:
        counts = dict(self._counts)
        refused = sum(counts.get(kind.value, 0) for kind in RefusalKind) + counts.get(
            "refused_sockets", 0)
        return Health(Level.WARN if refused else Level.OK, f"serving {self.url}", {
            "vehicle": self._vehicle.value, "pages": len(self._sockets),
            **{key: counts.get(key, 0) for key in (
                "received", "published", "published_neutral", "silences", "oversized",
                "malformed", "too_frequent", "refused_sockets", "viewer_controls")}})

    # --- the web server (its own thread and asyncio loop) --------------------------------------
    def _serve(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_until_complete(self._start_server())
        except BaseException as err:  # reported by __init__
            self._server_error = err
            self._ready.set()
            return
        self._ready.set()
        try:
            self._loop.run_forever()
        finally:
            self._loop.run_until_complete(self._runner.cleanup())
            # The periodic tasks (_tick, _send_state, a play) end here, not in the garbage
            # collector ("Task was destroyed but it is pending!" at every shutdown).
            leftover = asyncio.all_tasks(self._loop)
            for task in leftover:
                task.cancel()
            self._loop.run_until_complete(asyncio.gather(*leftover, return_exceptions=True))
            self._loop.close()

    async def _start_server(self) -> None:
        app = web.Application()
        app.router.add_get("/", self._on_index)
        app.router.add_get("/ws", self._on_socket)
        app.router.add_get(r"/runs/{number:\d+}.mcap", self._on_run_download)
        app.router.add_static("/static/", web_directory(), show_index=False)
        self._runner = web.AppRunner(app, access_log=None)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self._params.host, self._params.port)
        await site.start()
        port = self._runner.addresses[0][1]
        host = self._params.host
        self._origins = {f"http://{host}:{port}"}
        if host in ("127.0.0.1", "::1", "localhost"):
            self._origins |= {f"http://127.0.0.1:{port}", f"http://localhost:{port}"}
        self.url = f"http://{host}:{port}/?token={self.token}"
        if self._params.url_file:
            target = Path(self._params.url_file)
            partial = target.with_name(target.name + ".partial")
            partial.write_text(self.url + "\n")
            partial.replace(target)
        self._loop.create_task(self._tick())
        self._loop.create_task(self._send_state())
        if self._params.require_sim_plant:
            self._loop.create_task(self._check_plant())

    async def _on_index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(web_directory() / "index.html", headers={
            "Cache-Control": "no-store",
            "Content-Security-Policy": "default-src 'self'; connect-src 'self' ws: ; "
                                       "img-src 'self' data:"})

    async def _on_socket(self, request: web.Request) -> web.StreamResponse:
        origin = request.headers.get("Origin", "")
        token = request.query.get("token", "")
        if origin not in self._origins or not hmac.compare_digest(
                token.encode(), self.token.encode()):
            self._counts["refused_sockets"] += 1
            reason = "origin" if origin not in self._origins else "token"
            self._log.throttled_warning(f"refused a WebSocket: wrong {reason} ({origin!r})")
            raise web.HTTPForbidden(text=f"refused: wrong {reason}")
        socket = web.WebSocketResponse(max_msg_size=SOCKET_READ_LIMIT_BYTES, heartbeat=None)
        await socket.prepare(request)
        role = Connection.VIEWER if Connection.DRIVER in self._sockets.values() \
            else Connection.DRIVER
        self._sockets[socket] = role
        limiter = RateLimiter()
        await socket.send_json({"type": "hello", "role": role.value, **self._scene()})
        await self._send(socket, self._runs_document())
        await self._refresh_settings(socket)
        try:
            async for message in socket:
                if message.type in (WSMsgType.TEXT, WSMsgType.BINARY):
                    self._counts["received"] += 1
                if message.type is WSMsgType.TEXT:
                    await self._on_text(socket, role, limiter, message.data)
                elif message.type is WSMsgType.BINARY:
                    self._refuse(socket, Refusal(RefusalKind.MALFORMED, "binary message"))
                elif message.type is WSMsgType.ERROR:
                    self._counts[RefusalKind.OVERSIZED.value] += 1
        finally:
            if socket.exception() is not None:
                self._counts[RefusalKind.OVERSIZED.value] += 1
            del self._sockets[socket]
            if role is Connection.DRIVER:
                self._cancel_play()
                self._release()
                self._end_run()  # the person left: their run ends here
        return socket

    def _refuse(self, socket: web.WebSocketResponse, refusal: Refusal) -> None:
        self._counts[refusal.kind.value] += 1
        self._log.throttled_warning(f"refused a browser message ({refusal.kind.value}): "
                                    f"{refusal.reason}")
        self._loop.create_task(self._send(socket, {
            "type": "refused", "kind": refusal.kind.value, "reason": refusal.reason}))

    async def _on_text(self, socket, role: Connection, limiter: RateLimiter, text: str) -> None:
        now_ns = time.monotonic_ns()
        if len(text) > MAX_MESSAGE_BYTES:  # before the rate: never parse a flood's bulk
            self._refuse(socket, Refusal(RefusalKind.OVERSIZED,
                                         f"more than {MAX_MESSAGE_BYTES} bytes"))
            return
        if not limiter.allow(now_ns):
            self._refuse(socket, Refusal(RefusalKind.TOO_FREQUENT, "more than 200 Hz"))
            return
        parsed = parse_message(text, max_force_n=self._params.max_force_n,
                               max_torque_nm=self._params.max_torque_nm)
        if isinstance(parsed, Refusal):
            self._refuse(socket, parsed)
            return
        if role is Connection.VIEWER:
            self._counts["viewer_controls"] += 1
            await self._send(socket, {"type": "refused", "kind": "viewer",
                                      "reason": "another page holds the controls"})
            return
        if isinstance(parsed, (JoyInput, WrenchInput)):
            expected = WrenchInput if self._vehicle is VehicleKind.SCOOTER else JoyInput
            if not isinstance(parsed, expected):
                self._refuse(socket, Refusal(RefusalKind.MALFORMED,
                                             f"the {self._vehicle.value} takes no such input"))
                return
            self._cancel_play(neutral=False)  # a person's hand takes over a played run
            self._publish_input(self._watchdog.on_sample(parsed, now_ns))
            return
        self._watchdog.on_message(now_ns)
        if isinstance(parsed, ParameterRequest):
            await socket.send_json(await self._set_parameter(parsed))
            await self._refresh_settings(socket)
        elif isinstance(parsed, ResetRequest):
            await socket.send_json(await self._reset(parsed))
        elif isinstance(parsed, (AddObstacle, RemoveObstacle)):
            await socket.send_json(self._request_obstacle(parsed))
        elif isinstance(parsed, SetupRequest):
            await socket.send_json(await self._apply_setup(parsed))
        elif isinstance(parsed, SaveSetupRequest):
            await socket.send_json(await self._save_setup(parsed))
        elif isinstance(parsed, PlayRunRequest):
            await socket.send_json(await self._play(parsed))
        elif isinstance(parsed, CompareRunsRequest):
            await socket.send_json(await self._compare(parsed))
        elif isinstance(parsed, ControlRequest):
            if parsed.kind is MessageKind.RELEASE:
                self._release()
            elif parsed.kind is MessageKind.START:
                self._begin_run()
                self._publish_lock(False)
            elif parsed.kind is MessageKind.ABORT:
                self._cancel_play()
                self._release()
                self._publish_lock(True)
                self._end_run()

    def _release(self) -> None:
        neutral = self._watchdog.on_release()
        if neutral is not None:
            self._publish_input(neutral, released=True)

    async def _tick(self) -> None:
        while True:
            neutral = self._watchdog.on_tick(time.monotonic_ns())
            if neutral is not None:
                self._counts["silences"] += 1
                self._publish_input(neutral, released=True)
            await asyncio.sleep(TICK_S)

    async def _send_state(self) -> None:
        period = 1.0 / self._params.state_rate_hz
        while True:
            await asyncio.sleep(period)
            if self._sockets:
                live = self._live()
                with self._lock:
                    samples = {"type": "samples", "state": self._plot_state.take(),
                               "truth": self._plot_truth.take(),
                               "dropped": self._plot_state.dropped + self._plot_truth.dropped}
                for socket in list(self._sockets):
                    await self._send(socket, live)
                    if samples["state"] or samples["truth"]:
                        await self._send(socket, samples)

    async def _send(self, socket: web.WebSocketResponse, document: dict) -> None:
        if not socket.closed:
            try:
                await socket.send_str(json.dumps(document))
            except (ConnectionError, RuntimeError):
                pass

    def _broadcast_threadsafe(self, document: dict) -> None:
        if self._loop.is_running():
            for socket in list(self._sockets):
                asyncio.run_coroutine_threadsafe(self._send(socket, document), self._loop)

    async def _call(self, client, request) -> Any:
        """A service call from the loop; the rclpy thread completes it (None: no answer)."""
        if not client.service_is_ready():
            deadline = time.monotonic() + SERVICE_TIMEOUT_S
            while not client.service_is_ready() and time.monotonic() < deadline:
                await asyncio.sleep(0.05)
            if not client.service_is_ready():
                return None
        future = client.call_async(request)
        deadline = time.monotonic() + SERVICE_TIMEOUT_S
        while not future.done() and time.monotonic() < deadline:
            await asyncio.sleep(0.01)
        return future.result() if future.done() else None

    async def _set_parameter(self, request: ParameterRequest) -> dict[str, Any]:
        answer = {"type": "parameter_result", "node": request.node, "name": request.name,
                  "value": request.value}
        if (request.node, request.name) not in SETTINGS[self._vehicle]:
            return {**answer, "successful": False,
                    "reason": f"the studio does not set {request.node}.{request.name}"}
        value = request.value
        descriptor = next(s for s in self._settings if s["name"] == request.name)
        if descriptor["type"] == "float" and isinstance(value, int) and not isinstance(
                value, bool):
            value = float(value)  # JSON has one number type; the node is strict about it
        response = await self._call(self._set_clients[request.node], SetParameters.Request(
            parameters=[ParameterMsg(name=request.name, value=_parameter_value(value))]))
        if response is None:
            return {**answer, "successful": False,
                    "reason": f"{request.node} did not answer within {SERVICE_TIMEOUT_S:g} s"}
        result = response.results[0]
        return {**answer, "successful": bool(result.successful), "reason": result.reason}

    async def _refresh_settings(self, socket: web.WebSocketResponse) -> None:
        response = await self._call(self._get_clients["controller"], GetParameters.Request(
            names=[s["name"] for s in self._settings]))
        if response is None:
            return
        for setting, value in zip(self._settings, response.values):
            setting["value"] = _python_value(value)
        await self._send(socket, {"type": "settings", "settings": self._settings})

    async def _reset(self, request: ResetRequest) -> dict[str, Any]:
        """Hold the controller, put the vehicle at rest at the pose, restart odometry there."""
        self._cancel_play()
        self._release()
        self._publish_lock(True)
        self._end_run()
        pose = (request.x_m, request.y_m, request.yaw_rad)
        with self._lock:
            self._reset_seen = False
            self._reset_pose = pose
        # Odometry restarts only once the plant is at rest there: a vehicle still rolling
        # between the two would leave odometry off by that roll. (A second reset to the
        # same pose at rest is the same reset.)
        if not await self._send_until_seen(
                lambda: self._reset_publisher.publish(plant_io.pose_message(
                    self.get_clock().now().nanoseconds, pose, frame_id=names.ODOM_FRAME)),
                lambda: self._reset_seen):
            return {"type": "reset_result", "successful": False,
                    "reason": "the plant did not report the reset pose"}
        # One atomic set: odometry restarts once, at the whole pose.
        response = await self._call(self._reset_client, SetParametersAtomically.Request(
            parameters=[ParameterMsg(name=name, value=_parameter_value(float(value)))
                        for name, value in zip(("initial_x_m", "initial_y_m",
                                                "initial_yaw_rad"), pose)]))
        if response is None or not response.result.successful:
            reason = ("odometry did not answer" if response is None
                      else response.result.reason)
            return {"type": "reset_result", "successful": False, "reason": reason}
        with self._lock:
            self._last_xy = None
        return {"type": "reset_result", "successful": True, "reason": "", "pose": list(pose)}

    @staticmethod
    async def _send_until_seen(send, seen, timeout_s: float = SERVICE_TIMEOUT_S) -> bool:
        """``send()`` now and again until ``seen()``, the request's effect reported back by
        the node that acts on it; whether it was seen in ``timeout_s`` (wall s). The
        requests are volatile, and one sent while DDS is still matching its receiver is lost
        (a reset right after start-up was); waiting for any subscriber is not enough, since
        the recorder subscribes too. The wait between sends starts at RESEND_S and doubles,
        so a receiver that is merely slow (a path's set-up) gets few duplicates."""
        deadline = time.monotonic() + timeout_s
        next_send, wait_s = time.monotonic(), RESEND_S
        while not seen():
            now = time.monotonic()
            if now > deadline:
                return False
            if now >= next_send:
                send()
                next_send, wait_s = now + wait_s, 2.0 * wait_s
            await asyncio.sleep(0.01)
        return True

    def _send_path_until_taken(self, path_yaml: str):
        """A path request, sent until the controller's latched definition shows a path
        taken since (see _send_until_seen); the awaitable of whether it was."""
        with self._lock:
            definitions = self._path_definitions
        return self._send_until_seen(
            lambda: self._path_request_publisher.publish(String(data=path_yaml)),
            lambda: self._path_definitions > definitions, PATH_TAKE_TIMEOUT_S)

    def _request_obstacle(self, request: AddObstacle | RemoveObstacle) -> dict[str, Any]:
        """Send an obstacle request to the plant; refused here what the plant would refuse
        against the world it last published (the plant still has the last word)."""
        answer: dict[str, Any] = {"type": "obstacle_result", "successful": False}
        with self._lock:
            ids = [int(obstacle[3]) for obstacle in self._obstacles]
        if isinstance(request, RemoveObstacle) and request.obstacle_id not in ids:
            return {**answer, "reason": f"no obstacle {request.obstacle_id} (ids: {ids})"}
        if isinstance(request, AddObstacle) and len(ids) >= MAX_OBSTACLES:
            return {**answer, "reason": f"the world holds {MAX_OBSTACLES} obstacles already"}
        self._obstacle_request_publisher.publish(String(data=obstacle_request_text(request)))
        return {**answer, "successful": True, "reason": ""}

    @staticmethod
    def _setup_source(choice: BundledPath | PathFromWaypoints
                      ) -> tuple[PathFromSpec | PathFromWaypoints, Any]:
        """The path source and its built path (a drawn path's smoothing takes a while: this
        runs in a worker thread)."""
        source: PathFromSpec | PathFromWaypoints = choice if isinstance(
            choice, PathFromWaypoints) else PathFromSpec(
            load_path_file(plant_io.bundled_path_file(choice.name)).spec(),
            f"bundled {choice.name}")
        return source, setup_path(source)

    async def _apply_setup(self, request: SetupRequest) -> dict[str, Any]:
        """The set-up's path to the controller, the vehicle reset to its initial pose."""
        answer: dict[str, Any] = {"type": "setup_result", "successful": False}
        try:
            source, path = await self._loop.run_in_executor(
                None, self._setup_source, request.path)
        except (SetupError, OSError) as err:  # a path file's PathFileError is a ValueError
            return {**answer, "reason": str(err)}
        except ValueError as err:
            return {**answer, "reason": f"the bundled path: {err}"}
        pose = initial_world_pose(path, request.initial_pose)
        if not await self._send_path_until_taken(path_to_yaml(path)):
            return {**answer, "reason": "the controller did not take the path"}
        reset = await self._reset(ResetRequest(*pose))
        if not reset["successful"]:
            return {**answer, "reason": f"the path is sent, but the reset failed: "
                                        f"{reset['reason']}"}
        with self._lock:
            self._applied_setup = (source, path, request.initial_pose)
        points = [[float(sample.x_m), float(sample.y_m)] for sample in (
            path.sample(path.length_m * index / PATH_POINTS) for index in range(PATH_POINTS + 1))]
        return {**answer, "successful": True, "reason": "", "pose": list(pose), "path": points}

    async def _save_setup(self, request: SaveSetupRequest) -> dict[str, Any]:
        """The applied set-up (else the current path, the vehicle at its start), the current
        obstacles and the page's settings as a scenario file and text."""
        answer: dict[str, Any] = {"type": "setup_saved", "name": request.name,
                                  "successful": False}
        with self._lock:
            applied, current_path = self._applied_setup, self._path
            obstacles = tuple(Obstacle(o[0], o[1], o[2]) for o in self._obstacles)
        if applied is None:
            if current_path is None:
                return {**answer, "reason": "no guiding path yet"}
            applied = (PathFromSpec(current_path.spec(), "the studio's path"), current_path,
                       InitialPose())
        source, path, initial_pose = applied
        settings = {s["name"]: s["value"] for s in self._settings if s["value"] is not None}
        try:
            setup = StudioSetup(request.name, self._vehicle, source, initial_pose, obstacles,
                                duration_s=request.duration_s,
                                parameters={"controller": settings})
            text = scenario_yaml(setup, path=path)
        except SetupError as err:
            return {**answer, "reason": str(err)}
        file = ""
        if self._params.setup_dir:
            target = Path(self._params.setup_dir) / f"{request.name}.yaml"
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                partial = target.with_name(target.name + ".partial")
                partial.write_text(text)
                partial.replace(target)
            except OSError as err:
                return {**answer, "reason": f"cannot write {target}: {err}", "scenario": text}
            file = str(target)
        return {**answer, "successful": True, "reason": "", "file": file, "scenario": text}

    # --- runs: record, download, play, compare --------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _begin_run(self, *, played_from: int | None = None) -> StudioRun | None:
        """Start recording a run at this sim time (Start) into ``runs_dir/<n>/bag``; its
        set-up is the world now."""
        if not self._params.runs_dir:
            return None
        with self._lock:
            truth, path_yaml = self._truth, self._path_yaml
            obstacles = tuple((o[0], o[1], o[2]) for o in self._obstacles)
        pose = (0.0, 0.0, 0.0)
        if truth is not None:
            q = truth.pose.pose.orientation
            pose = (truth.pose.pose.position.x, truth.pose.pose.position.y,
                    yaw_from_quaternion(q.x, q.y, q.z, q.w))
        with self._run_lock:
            run = self._runs.begin(self._now_ns(), RunSetup(path_yaml, pose, obstacles),
                                   played_from=played_from)
        if run is None:
            return None
        from epc_ros.bag.writer import BagWriter  # see TYPE_CHECKING above

        bag = Path(self._params.runs_dir) / str(run.number) / "bag"
        # No fsync while the run records (it would stall the thread writing, the one that
        # also publishes the page's input): the bag is flushed once, when the run ends.
        writer = BagWriter(bag, flush_period_s=RUN_FLUSH_PERIOD_S)
        try:
            writer.open()
            for topic, (msgtype, qos) in RUN_TOPIC_TYPES.items():
                writer.add_topic("/" + topic, msgtype, offered_qos_profiles=[bag_qos(qos)])
            with self._record_lock:
                for topic, data in sorted(self._latched_data.items()):
                    writer.write("/" + topic, data, run.start_ns)
                self._run_writer = writer
        except (OSError, ValueError) as err:  # BagWriteError and FileExistsError are OSErrors
            with self._run_lock:
                run.status, run.reason = RunStatus.FAILED, f"cannot record: {err}"
        run.bag = str(bag)
        self._broadcast_runs()
        return run

    def _end_run(self) -> None:
        """End the recording run (if any) now: its bag closed (summary, index, metadata)."""
        with self._record_lock:
            writer, self._run_writer = self._run_writer, None
        with self._run_lock:
            run = self._runs.end(self._now_ns())
        if run is None:
            return
        try:
            if writer is not None:
                writer.close()
                run.file = str(writer.file_paths[0]) if writer.file_paths else ""
        except OSError as err:
            run.status, run.reason = RunStatus.FAILED, f"closing its bag: {err}"
        if writer is None or not run.file:
            run.status = RunStatus.FAILED
            run.reason = run.reason or "nothing recorded"
        self._broadcast_runs()

    def _runs_document(self) -> dict[str, Any]:
        with self._run_lock:
            return {"type": "runs", "runs": self._runs.summaries(),
                    "recording": bool(self._params.runs_dir)}

    def _broadcast_runs(self) -> None:
        self._broadcast_threadsafe(self._runs_document())

    async def _on_run_download(self, request: web.Request) -> web.StreamResponse:
        """A run's record (its MCAP file), to the holder of the session token only."""
        token = request.query.get("token", "")
        if not hmac.compare_digest(token.encode(), self.token.encode()):
            self._counts["refused_downloads"] += 1
            raise web.HTTPForbidden(text="refused: wrong token")
        number = int(request.match_info["number"])
        with self._run_lock:
            run = self._runs.get(number)
            file = run.file if run is not None else ""
        if not file:
            raise web.HTTPNotFound(text=f"no recorded run {number}")
        return web.FileResponse(file, headers={
            "Content-Disposition": f'attachment; filename="studio_run_{number}.mcap"',
            "Cache-Control": "no-store"})

    def _cancel_play(self, *, neutral: bool = True) -> None:
        """Stop a played run's input (Abort, Reset, the page gone: then one neutral input, as
        on release; a person's own input taking over: none, theirs follows)."""
        task, self._play_task = self._play_task, None
        if task is not None and not task.done():
            task.cancel()
            if neutral:
                self._publish_input(NEUTRAL_WRENCH if self._vehicle is VehicleKind.SCOOTER
                                    else NEUTRAL_JOY, released=True)

    def _recorded_inputs(self, run: StudioRun) -> list[tuple[int, JoyInput | WrenchInput]]:
        """The run's recorded input (the studio's joy or handle wrench), header stamps in ns,
        each checked as a browser message is (an out-of-range value is refused, not
        played)."""
        from epc_ros.bag.reader import BagReader

        topic = "/" + (names.HANDLE_WRENCH if self._vehicle is VehicleKind.SCOOTER
                       else names.JOY)
        inputs: list[tuple[int, JoyInput | WrenchInput]] = []
        with BagReader(run.bag) as reader:
            for message in reader.messages([topic]):
                value = message.message
                stamp = value.header.stamp
                # The bag's numbers are numpy scalars (axes float32): as plain floats, the
                # browser message's JSON.
                if self._vehicle is VehicleKind.SCOOTER:
                    document = {"type": MessageKind.WRENCH.value,
                                "force_x_n": float(value.wrench.force.x),
                                "force_y_n": float(value.wrench.force.y),
                                "torque_z_nm": float(value.wrench.torque.z)}
                else:
                    axes, buttons = [float(a) for a in value.axes], list(value.buttons)
                    document = {"type": MessageKind.JOY.value, "lateral": axes[0] if axes else 0.0,
                                "forward": axes[1] if len(axes) > 1 else 0.0,
                                "enabled": bool(len(buttons) and buttons[0])}
                parsed = parse_message(json.dumps(document), max_force_n=self._params.max_force_n,
                                       max_torque_nm=self._params.max_torque_nm)
                if isinstance(parsed, Refusal):
                    raise ValueError(f"a recorded input at {stamp.sec}.{stamp.nanosec:09d} s "
                                     f"is refused: {parsed.reason}")
                assert isinstance(parsed, (JoyInput, WrenchInput))
                inputs.append((stamp.sec * NS_PER_S + stamp.nanosec, parsed))
        inputs.sort(key=lambda item: item[0])
        return inputs

    async def _play(self, request: PlayRunRequest) -> dict[str, Any]:
        """A new run from run ``request.run``'s set-up, its recorded input played into it."""
        answer: dict[str, Any] = {"type": "play_result", "played": request.run,
                                  "successful": False}
        with self._run_lock:
            try:
                source = self._runs.ready(request.run)
            except ValueError as err:
                return {**answer, "reason": str(err)}
        try:
            inputs = await self._loop.run_in_executor(None, self._recorded_inputs, source)
        except Exception as err:  # noqa: BLE001 - an unreadable bag: refused, with why
            return {**answer, "reason": f"cannot read run {request.run}'s input: "
                                        f"{type(err).__name__}: {err}"}
        if not inputs:
            return {**answer, "reason": f"run {request.run} recorded no input"}
        setup = source.setup
        problem = await self._restore_world(setup)
        if problem:
            return {**answer, "reason": f"run {request.run}'s set-up: {problem}"}
        reset = await self._reset(ResetRequest(*setup.pose))
        if not reset["successful"]:
            return {**answer, "reason": f"the reset to run {request.run}'s pose failed: "
                                        f"{reset['reason']}"}
        new = self._begin_run(played_from=request.run)
        if new is None:
            return {**answer, "reason": "a run is recording already"}
        self._publish_lock(False)
        due = play_due_times([stamp for stamp, _ in inputs], source.start_ns, new.start_ns)
        assert source.stop_ns is not None
        end_ns = new.start_ns + (source.stop_ns - source.start_ns) + PLAY_TAIL_NS
        self._play_task = self._loop.create_task(self._play_inputs(
            list(zip(due, (sample for _, sample in inputs))), end_ns))
        return {**answer, "successful": True, "reason": "", "run": new.number,
                "inputs": len(inputs)}

    async def _restore_world(self, setup: RunSetup) -> str:
        """The run's path and obstacles again, each only if the world now differs, and each
        seen in effect (a new path definition; the obstacles on sim/obstacles) before the
        run starts: a path switching under the played input would make the controller wait
        for neutral mid-run. Returns what went wrong ("" when in place)."""
        with self._lock:
            path_yaml = self._path_yaml
        if setup.path_yaml and setup.path_yaml != path_yaml:
            if not await self._send_path_until_taken(setup.path_yaml):
                return "the controller did not take the path"
        wanted = sorted(setup.obstacles)

        def current() -> list[tuple[float, float, float]]:
            with self._lock:
                return sorted((o[0], o[1], o[2]) for o in self._obstacles)
        if current() != wanted:
            self._obstacle_request_publisher.publish(String(data=obstacle_request_text(
                ClearObstacles())))
            for x_m, y_m, radius_m in setup.obstacles:
                self._obstacle_request_publisher.publish(String(data=obstacle_request_text(
                    AddObstacle(checked_obstacle(x_m, y_m, radius_m)))))
            if not await self._until(lambda: current() == wanted):
                return "the plant did not take the obstacles"
        return ""

    @staticmethod
    async def _until(condition, timeout_s: float = SERVICE_TIMEOUT_S) -> bool:
        """Wait (wall time) until ``condition()``; whether it came true."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            await asyncio.sleep(0.02)
        return True

    async def _play_inputs(self, schedule: list[tuple[int, JoyInput | WrenchInput]],
                           end_ns: int) -> None:
        """Publish each input when the sim clock reaches its due time; at the end, a neutral
        input, the controller held and the run ended (as Abort)."""
        for due_ns, sample in schedule:
            while self._now_ns() < due_ns:
                await asyncio.sleep(0.002)
            self._publish_input(sample)
            self._counts["played"] += 1
        while self._now_ns() < end_ns:
            await asyncio.sleep(0.01)
        # Played to the end (a cancelled play is ended by whoever cancelled it).
        self._play_task = None
        self._publish_input(NEUTRAL_WRENCH if self._vehicle is VehicleKind.SCOOTER
                            else NEUTRAL_JOY, released=True)
        self._publish_lock(True)
        self._end_run()

    async def _compare(self, request: CompareRunsRequest) -> dict[str, Any]:
        """``epc-ros compare`` on recorded runs: its table and the overlaid series."""
        answer: dict[str, Any] = {"type": "compare_result", "runs": list(request.runs),
                                  "variable": request.variable, "successful": False}
        with self._run_lock:
            try:
                runs = [self._runs.ready(number) for number in request.runs]
            except ValueError as err:
                return {**answer, "reason": str(err)}
        try:
            result = await self._loop.run_in_executor(None, _comparison, runs,
                                                      request.variable)
        except (ValueError, OSError) as err:  # a BagReadError is neither: caught below
            return {**answer, "reason": str(err)}
        except Exception as err:  # noqa: BLE001 - a bag the compare tool cannot read
            return {**answer, "reason": f"{type(err).__name__}: {err}"}
        return {**answer, "successful": True, "reason": "", **result}

    async def _check_plant(self) -> None:
        """End the node unless the graph's plant is the studio's open-ended simulated one."""
        client = self._get_clients["plant"]
        deadline = time.monotonic() + PLANT_CHECK_TIMEOUT_S
        while not client.service_is_ready() and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        response = await self._call(client, GetParameters.Request(names=["open_ended"]))
        if response is not None and _python_value(response.values[0]) is True:
            return
        why = ("no plant answered" if response is None
               else "the plant is not an open-ended simulated one")
        self._log.error(f"refusing to run: {why} (the studio drives only the "
                        "graph `epc-ros studio` started)")
        self.exit_code = 2
        if self._stop is not None:
            self._stop.request()

    def destroy_node(self) -> None:
        """Stop the web server (closing pages: a released input) before the node goes."""
        if self._loop.is_running():
            async def close_all() -> None:
                for socket in list(self._sockets):
                    await socket.close()
            try:
                asyncio.run_coroutine_threadsafe(close_all(), self._loop).result(timeout=2.0)
            except Exception:  # noqa: BLE001 - shutting down regardless
                pass
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(timeout=5.0)
        super().destroy_node()


def _comparison(runs: list[StudioRun], variable: str) -> dict[str, Any]:
    """``epc-ros compare``'s table of the runs' bags (Markdown and as rows) and, per run, its
    trajectory (x, y in m) and ``variable`` against time from its first state (s)."""
    from epc_ros.tools.compare import compare_runs, markdown_table

    series, summaries = compare_runs([Path(run.bag) for run in runs])
    table = markdown_table(series, summaries)
    lines = [line for line in table.splitlines() if line.startswith("|")]
    split = [[cell.strip() for cell in line.strip("|").split(" | ")] for line in lines]
    header, rows = split[0], split[2:]
    overlays = []
    for run, one in zip(runs, series):
        overlays.append({"run": run.number,
                         "x_m": _downsampled(one.series["x_m"]),
                         "y_m": _downsampled(one.series["y_m"]),
                         "time_s": _downsampled(one.series["state_time_s"]),
                         "values": _downsampled(one.series[variable])})
    path = next((one.path for one in series if one.path is not None), None)
    path_points = []
    if path is not None:
        path_points = [[float(s.x_m), float(s.y_m)] for s in (
            path.sample(path.length_m * i / PATH_POINTS) for i in range(PATH_POINTS + 1))]
    return {"markdown": table, "header": header, "rows": rows, "overlays": overlays,
            "path": path_points}


def main(args=None) -> int:
    """Run the studio; exit 2 for a bad configuration or a graph it did not start."""
    stop = StopRequest()
    holder: list[StudioNode] = []

    def build() -> StudioNode:
        holder.append(StudioNode(stop=stop))
        return holder[0]

    status = run_node(build, args, stop=stop)
    return holder[0].exit_code if holder and holder[0].exit_code else status


if __name__ == "__main__":
    raise SystemExit(main())


