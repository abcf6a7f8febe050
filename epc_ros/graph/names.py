"""The graph's names: every topic, frame and joint name of epc_ros, spelled here once.

Topic names are relative (``odom``, not ``/odom``), so a namespace moves the whole graph; the few
global ones (``/diagnostics``, ``/clock``, ``/tf``, ``/rosout``, ``/parameter_events``) are
absolute because ROS tools expect them there. Bags record resolved names: ``resolved(name,
namespace)`` gives the name a topic has in a bag recorded under ``namespace``.
"""

from __future__ import annotations

from epc_ros.core.kinematics.joints import GLIDE_WHEEL_JOINTS, STEERING_JOINTS, WHEELCHAIR_JOINTS

__all__ = [
    "CLOCK",
    "CMD_VEL",
    "DEVICE_TOPICS",
    "DIAGNOSTICS",
    "ELASTIC_STATE",
    "FAULT_EVENTS",
    "FAULT_REQUESTS",
    "FT_FRAME",
    "FT_WRENCH",
    "GLIDE_WHEEL_JOINTS",
    "GROUND_TRUTH",
    "GUIDE_PATH",
    "HANDLE_WRENCH",
    "JOINT_STATES",
    "JOY",
    "LOCK",
    "MANUAL",
    "MARKERS",
    "OBSTACLES",
    "OBSTACLE_REQUEST",
    "ODOM",
    "ODOM_FRAME",
    "BASE_FRAME",
    "PARAMETER_EVENTS",
    "PATH_DEFINITION",
    "PATH_REQUEST",
    "PLANNED_PATH",
    "RAW_INPUT_PREFIX",
    "RESET_POSE",
    "ROSOUT",
    "STEERING_COMMAND",
    "STEERING_COMMANDS",
    "STEERING_JOINTS",
    "TF",
    "TF_STATIC",
    "USER_INTENT",
    "WHEELCHAIR_JOINTS",
    "WHEEL_COMMANDS",
    "resolved",
]

# --- devices (standard messages; remap these onto a robot's driver topics) -------------------
JOY = "joy"
"""sensor_msgs/Joy from the wheelchair's joystick driver."""
FT_WRENCH = "ft_sensor/wrench"
"""geometry_msgs/WrenchStamped from the Scooter's handle force/torque sensor."""
JOINT_STATES = "joint_states"
"""sensor_msgs/JointState: wheel, glide-wheel and steering encoders."""
WHEEL_COMMANDS = "wheel_controller/commands"
"""std_msgs/Float64MultiArray to a ros2_control forward command controller (wheel speeds)."""
STEERING_COMMANDS = "steering_controller/commands"
"""std_msgs/Float64MultiArray to a forward command controller (the Scooter's steering rates)."""

# --- between the project's nodes ------------------------------------------------------------
USER_INTENT = "user_intent"
"""epc_ros_msgs/UserIntent: the shaped operator input (input node -> controller)."""
ODOM = "odom"
"""nav_msgs/Odometry: the fused pose and twist (odometry node -> controller)."""
CMD_VEL = "cmd_vel"
"""geometry_msgs/Twist(Stamped): the wheelchair's command (controller -> driver)."""
STEERING_COMMAND = "steering_command"
"""epc_ros_msgs/SteeringCommand: the Scooter's command (controller -> driver)."""
ELASTIC_STATE = "epc/state"
"""epc_ros_msgs/ElasticState: the controller's state each tick."""
GUIDE_PATH = "epc/guide_path"
"""nav_msgs/Path: the guiding path, sampled, for RViz (latched)."""
PATH_DEFINITION = "epc/path_definition"
"""std_msgs/String: the guiding path's spec as YAML (latched, so bags are self-contained)."""
PATH_REQUEST = "epc/path_request"
"""std_msgs/String: a new guiding path's spec as YAML."""
PLANNED_PATH = "epc/path"
"""nav_msgs/Path: a new guiding path as poses (a planner's, a teach-and-repeat tool's),
smoothed into a waypoint path within 2 cm of them (then on epc/path_definition as a spec)."""
MARKERS = "epc/markers"
"""visualization_msgs/MarkerArray: the controller's RViz markers."""
LOCK = "epc/lock"
"""std_msgs/Bool: hold the vehicle (true) or release it."""
MANUAL = "epc/manual"
"""std_msgs/Bool: manual (free) mode on or off."""
JOY_FEEDBACK = "joy/set_feedback"
"""sensor_msgs/JoyFeedbackArray: how hard the path pulls, for a rumble or force-feedback
joystick (controller -> joy_linux_node; ``feedback.enabled``)."""

# --- simulation only ------------------------------------------------------------------------
HANDLE_WRENCH = "operator/handle_wrench"
"""The simulated person's true push on the Scooter's handle (operator -> plant)."""
GROUND_TRUTH = "sim/ground_truth"
"""nav_msgs/Odometry: the simulated vehicle's true pose."""
OBSTACLES = "sim/obstacles"
"""visualization_msgs/MarkerArray: the simulated world's obstacles, the scenario's and those
added at run time (latched; marker id = obstacle id)."""
OBSTACLE_REQUEST = "sim/obstacle_request"
"""std_msgs/String: add or remove an obstacle at run time, one YAML/JSON request a message
(``epc_ros.core.sim.obstacles``; the plant answers on sim/obstacles)."""
RESET_POSE = "sim/reset_pose"
"""geometry_msgs/PoseStamped: put the simulated vehicle at rest there (open-ended plant only)."""
FAULT_REQUESTS = "sim/fault_requests"
"""std_msgs/String: fault schedules for the fault injector, as YAML."""
FAULT_EVENTS = "sim/fault_events"
"""std_msgs/String: what the fault injector did, one event a message."""
RAW_INPUT_PREFIX = "sim/raw"
"""Where the true device streams are published when the fault injector relays them."""

# --- global (absolute) ----------------------------------------------------------------------
DIAGNOSTICS = "/diagnostics"
CLOCK = "/clock"
TF = "/tf"
TF_STATIC = "/tf_static"
ROSOUT = "/rosout"
PARAMETER_EVENTS = "/parameter_events"

DEVICE_TOPICS = (JOY, FT_WRENCH, JOINT_STATES)
"""Topics a robot's drivers publish: what a bag replays into a live graph."""

# --- frames ---------------------------------------------------------------------------------
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
FT_FRAME = "ft_sensor"


def resolved(name: str, namespace: str = "/") -> str:
    """The fully qualified name of topic ``name`` in ``namespace`` (``odom``, ``/chair1`` ->
    ``/chair1/odom``); absolute names are returned unchanged."""
    if name.startswith("/"):
        return name
    namespace = "/" + namespace.strip("/")
    return f"{namespace.rstrip('/')}/{name}"
