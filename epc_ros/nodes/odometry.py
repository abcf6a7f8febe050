"""The odometry node: wheel encoders (joint_states) to nav_msgs/Odometry on ``odom`` and /tf.

Wheelchair: ``left_wheel_joint``/``right_wheel_joint`` cumulative angles -> WheelchairOdometry
(two rolling rows + the axle's no-lateral-slip row). Scooter: ``glide_wheel_0..2`` cumulative
angles and, unless ``use_steering_constraints`` is false, the measured ``steering_0..2``
angles -> ScooterOdometry (six rows, chi-square fault test naming a stuck or slipping glide
wheel). Joints are matched by name; a message missing one is rejected.

Every joint_states message is answered with one ``odom`` message stamped with its stamp (the
lockstep graph waits for it); one stamped over FUTURE_TOLERANCE_NS ahead of the node clock is
rejected like a missing joint. The first sample only sets the baseline and publishes the
initial pose (``initial_x_m``, ``initial_y_m``, ``initial_yaw_rad``: the sim starts the
vehicle there, so odom is the path frame), a rejected sample republishes the last good pose.
/tf gets odom -> base_link for every sample whose stamp is newer than the last one sent
(tf buffers refuse repeated or older stamps). In lockstep joint_states is subscribed
reliable because lockstep stalls on a lost sample; in realtime it keeps only the newest
sample, best effort (NEWEST_ONLY, so a best-effort encoder driver matches too): the angles
are absolute, so after a stall or a lost sample the next one spans the skipped intervals and
the pose loses nothing, where a queue kept a starved node working through a backlog seconds
behind the vehicle, and a reliable reader held every sample back until a lost one was
repaired (the controller then stopped on stale poses).

Twist convention (what the controller reads as signed speed): ``twist.twist.linear.x`` and
``.y`` are the velocity of base_link's origin M (wheelchair: the axle midpoint; Scooter: the
front steering wheel) in the *base* frame, ``angular.z`` the yaw rate, over the last fused
interval. Covariances are the fusion's 3x3 (x, y, yaw) placed in ROS's 6x6; z, roll and
pitch carry a large variance (not estimated).

Health goes to /diagnostics once a wall second, and at once when a wheel fault is declared:
that message, stamped with the node's clock, is when the fault was flagged.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from epc_ros.core.control.driver_logic import OdometryNodeParameters
from epc_ros.core.estimation.odometry_fusion import (
    OdometryParameters,
    ScooterOdometry,
    WheelchairOdometry,
)
from epc_ros.core.kinematics.joints import GLIDE_WHEEL_JOINTS, STEERING_JOINTS, WHEELCHAIR_JOINTS
from epc_ros.core.rejection import RejectionKind
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.conversions import ns_from_stamp
from epc_ros.ros_io.device_io import (
    joint_positions,
    odometry_message,
    transform_message,
)
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Health, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters

RESET_PARAMETERS = frozenset({"initial_x_m", "initial_y_m", "initial_yaw_rad"})

__all__ = ["OdometryNode", "main"]

INPUT_LOST_AFTER_S = 1.0
FUTURE_TOLERANCE_NS = 500_000_000
"""joint_states stamped further ahead of the node clock are refused (a clock at 0, sim time
before the first /clock, judges nothing): one such sample would otherwise be fused and make
every later, true sample look out of order."""


class OdometryNode(Node):
    """Fuses wheel encoders into odometry (see the module docstring)."""

    def __init__(self, **node_options) -> None:
        super().__init__("odometry", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["odometry"],
                                         on_change=self.on_parameters_changed)
        self._settings: OdometryNodeParameters = values[""]
        self._vehicle = self._settings.vehicle
        self._geometry_prefix = f"{self._vehicle.value}_geometry"
        self._geometry = values[self._geometry_prefix]
        self._fusion_params: OdometryParameters = values["odometry"]
        self._fusion = self._make_fusion()
        self._fusion.reset((self._settings.initial_x_m, self._settings.initial_y_m,
                            self._settings.initial_yaw_rad))
        self._rejections = {kind: 0 for kind in RejectionKind}
        self._samples = 0
        self._errors = 0
        self._inconsistent = 0
        self._faults = 0
        self._last_update = None
        self._estimate = (self._fusion.pose, np.zeros(3), self._fusion.pose_covariance,
                          np.zeros((3, 3)))
        self._last_note = "no joint_states yet"
        self._last_tf_ns: int | None = None
        self._last_sample_monotonic: float | None = None

        endpoints = create_endpoints(self, NODES["odometry"].endpoints_for(
            VehicleKind(self._vehicle.value), values), {names.JOINT_STATES: self.on_joint_states})
        self._odom_publisher = endpoints.publishers[names.ODOM]
        self._tf_publisher = endpoints.publishers[names.TF]
        self._subscription = endpoints.subscriptions[names.JOINT_STATES]

        self.diagnostics = DiagnosticsPublisher(
            self, sample=self._health, hardware_id=self._subscription.topic_name)
        # After the schema's own post-set callback (registered first): settings are current.
        self.add_post_set_parameters_callback(self.on_parameters_set)

    # -- parameters -----------------------------------------------------------------------

    def _make_fusion(self):
        if self._vehicle is VehicleKind.WHEELCHAIR:
            return WheelchairOdometry(self._geometry, self._fusion_params)
        return ScooterOdometry(self._geometry, self._fusion_params)

    def on_parameters_changed(self, values: dict) -> None:
        """Frame ids, tf and steering use may change at run time; a new geometry or noise
        model makes a new fusion; a new initial pose restarts the pose there."""
        if "" in values:
            self._settings = values[""]
        if self._geometry_prefix in values or "odometry" in values:
            self.on_fusion_changed(values)

    def on_parameters_set(self, parameters) -> None:
        """Setting any of ``initial_*`` (even to the values it has) is a reset: the pose
        restarts there and the next sample re-baselines the encoders (the studio's Reset)."""
        given = {p.name: float(p.value) for p in parameters if p.name in RESET_PARAMETERS}
        if given:
            # From the set itself: this callback may run before the schema's has applied it.
            current = {"initial_x_m": self._settings.initial_x_m,
                       "initial_y_m": self._settings.initial_y_m,
                       "initial_yaw_rad": self._settings.initial_yaw_rad, **given}
            pose = (current["initial_x_m"], current["initial_y_m"], current["initial_yaw_rad"])
            self._fusion.reset(pose)
            self._log.info(f"pose reset to {pose}")

    def on_fusion_changed(self, values: dict) -> None:
        """New geometry or noise model: a new fusion continuing from the present pose."""
        pose, covariance = self._fusion.pose, self._fusion.pose_covariance
        self._geometry = values.get(self._geometry_prefix, self._geometry)
        self._fusion_params = values.get("odometry", self._fusion_params)
        self._fusion = self._make_fusion()
        self._fusion.reset(pose, covariance)

    # -- callbacks ------------------------------------------------------------------------

    def on_joint_states(self, message: JointState) -> None:
        """One encoder sample -> one odom (and, when newer, one /tf)."""
        stamp_ns = ns_from_stamp(message.header.stamp)
        try:
            self._samples += 1
            self._last_sample_monotonic = time.monotonic()
            update = self._fuse(message, stamp_ns)
            self._publish(update, stamp_ns)
        except Exception as err:  # noqa: BLE001 - no exception may escape a callback
            self._errors += 1
            self._last_note = f"internal error: {err}"
            self._log.throttled_error(f"odometry callback failed: {err!r}")

    def _fuse(self, message: JointState, stamp_ns: int):
        is_scooter = self._vehicle is VehicleKind.SCOOTER
        names = GLIDE_WHEEL_JOINTS if is_scooter else WHEELCHAIR_JOINTS
        positions, missing = joint_positions(message, names)
        steering = None
        if is_scooter and self._settings.use_steering_constraints:
            steering, missing_steering = joint_positions(message, STEERING_JOINTS)
            missing += missing_steering
        if missing:
            self._reject(RejectionKind.MISSING_JOINT,
                         f"joint_states lacks {', '.join(missing)}")
            return None
        now_ns = self.get_clock().now().nanoseconds
        if now_ns != 0 and stamp_ns - now_ns > FUTURE_TOLERANCE_NS:
            self._reject(RejectionKind.FUTURE, f"from the future: stamp is "
                         f"{(stamp_ns - now_ns) / NS_PER_S:.6g} s ahead of now")
            return None
        if is_scooter:
            update = self._fusion.update(stamp_ns, positions, steering)
        else:
            update = self._fusion.update(stamp_ns, positions)
        if update.rejection is not None:
            self._reject(update.rejection, update.reason)
        else:
            self._last_note = update.reason
        self._inconsistent += update.is_inconsistent
        was_faulted = self._last_update is not None and self._last_update.is_fault_detected
        self._last_update = update
        if update.is_fault_detected:
            self._faults += 1
            persistence = self._fusion_params.fault_persistence_samples
            self._log.throttled_warning(
                f"wheel fault: residual test failed {persistence} samples running; suspect "
                f"wheel {update.suspect_wheel}")
            if not was_faulted:
                # Reported with the sample that raised it, stamped now: waiting for the
                # once-a-second health message would hide a stuck wheel for up to a second.
                self.diagnostics.publish()
        return update

    def _publish(self, update, stamp_ns: int) -> None:
        settings = self._settings
        if update is not None:
            self._estimate = (update.pose, update.twist, update.pose_covariance,
                              update.twist_covariance)
        # else rejected before the fusion: the last good estimate, with this stamp
        self._odom_publisher.publish(odometry_message(
            *self._estimate, stamp_ns=stamp_ns, frame_id=settings.odom_frame_id,
            child_frame_id=settings.base_frame_id))
        if settings.publish_tf and (self._last_tf_ns is None or stamp_ns > self._last_tf_ns):
            self._last_tf_ns = stamp_ns
            self._tf_publisher.publish(transform_message(
                self._estimate[0], stamp_ns=stamp_ns, frame_id=settings.odom_frame_id,
                child_frame_id=settings.base_frame_id))

    def _reject(self, kind: RejectionKind, reason: str) -> None:
        self._rejections[kind] += 1
        self._last_note = reason
        self._log.throttled_warning(f"rejected joint_states ({kind.value}): {reason}")

    def _health(self) -> Health:
        """This node's health for /diagnostics (sampled once a wall second)."""
        update = self._last_update
        x, y, yaw = (float(value) for value in self._fusion.pose)
        values: dict[str, object] = {
            "vehicle": self._vehicle.value,
            "samples": self._samples,
            "rejected": sum(self._rejections.values()),
            **{f"rejected_{kind.value}": count for kind, count in self._rejections.items()},
            "internal_errors": self._errors,
            "inconsistent_samples": self._inconsistent,
            "fault_samples": self._faults,
            "pose": f"{x:.4f} {y:.4f} {yaw:.4f}",
        }
        is_fault = update is not None and update.is_fault_detected
        if update is not None:
            values["chi_square"] = update.chi_square
            values["chi_square_threshold"] = update.chi_square_threshold
            values["wheel_fault"] = is_fault
            values["suspect_wheel"] = "" if update.suspect_wheel is None else update.suspect_wheel
            values["suspect_excluded"] = update.is_suspect_excluded
        if self._last_sample_monotonic is None:
            level, text = Level.WARN, "no joint_states yet"
        elif time.monotonic() - self._last_sample_monotonic > INPUT_LOST_AFTER_S:
            age = time.monotonic() - self._last_sample_monotonic
            level, text = Level.STALE, f"no joint_states for {age:.1f} s"
        elif is_fault:
            wheel = update.suspect_wheel
            level = Level.ERROR
            text = ("wheel fault: stuck or slipping "
                    + (f"glide wheel {wheel}" if wheel is not None else "wheel (not named)"))
        elif self._errors or (update is not None and update.rejection is not None):
            level, text = Level.WARN, self._last_note
        else:
            level, text = Level.OK, "fusing"
        return Health(level, text, values)


def main(args: list[str] | None = None) -> int:
    """``ros2 run epc_ros odometry``."""
    return run_node(OdometryNode, args)


if __name__ == "__main__":
    sys.exit(main())
