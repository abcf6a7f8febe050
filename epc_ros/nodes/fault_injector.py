"""The fault_injector node (simulation only): relays device streams, faulting them on schedule.

Sits between a device and its consumer: the producer is remapped to publish on
``<input_prefix>/<topic>`` (``sim/raw/joy``...), this node republishes each sample on
``<topic>``, faulted when its stamp lies in a scheduled fault's window (see
:mod:`epc_ros.core.sim.fault_injection`): dropped, NaN/inf, absurd or saturated values, stamps
moved to the future or the past, a wrong frame_id, one encoder stuck or slipping, or the
person's hand (joystick centred, or held deflected). Both streams are recorded, and each
fault's start and end is published on ``sim/fault_events`` (String, JSON), so a bag shows
what was injected and when. Counts per kind go to /diagnostics.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import sys

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState, Joy
from std_msgs.msg import String

from epc_ros.core.sim.fault_injection import (
    Fault,
    FaultInjectorParameters,
    FaultKind,
    active_fault,
    faulted_axes,
    faulted_frame_id,
    faulted_positions,
    faulted_stamp_ns,
    faulted_values,
    load_fault_schedule,
    load_fault_schedule_yaml,
)
from epc_ros.core.units import NS_PER_S
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names
from epc_ros.graph.nodes import NODES
from epc_ros.ros_io.conversions import ns_from_stamp, ns_to_stamp
from epc_ros.ros_io.diagnostics import DiagnosticsPublisher, Level
from epc_ros.ros_io.endpoints import create_endpoints
from epc_ros.ros_io.node_log import NodeLog
from epc_ros.ros_io.node_main import run_node
from epc_ros.ros_io.parameters import declare_node_parameters

__all__ = ["FaultInjectorNode", "main"]

class FaultInjectorNode(Node):
    """Relays the configured device topics, applying the schedule's sample faults."""

    def __init__(self, **node_options) -> None:
        super().__init__("fault_injector", **node_options)
        self._log = NodeLog(self.get_logger())
        values = declare_node_parameters(self, NODES["fault_injector"])
        self._params: FaultInjectorParameters = values[""]
        self._faults: tuple[Fault, ...] = (
            load_fault_schedule(self._params.schedule_file) if self._params.schedule_file
            else ())
        self._counts: collections.Counter = collections.Counter()
        self._reported: set[tuple[Fault, str]] = set()
        self._onsets: dict[Fault, dict[str, float]] = {}
        # The relayed topics: those named, else the schedule's (the spec relays `topics`).
        relayed = self._params.topic_list(self._faults)
        values[""] = dataclasses.replace(self._params, topics=",".join(relayed))
        prefix = self._params.input_prefix.rstrip("/")
        callbacks = {f"{prefix}/{topic}": (lambda message, t=topic: self.on_sample(t, message))
                     for topic in relayed}
        # Faults asked for while running (a campaign runner reacting to the graph, e.g. the
        # neutral input once a restarted controller is back): one schedule entry, as YAML.
        callbacks[names.FAULT_REQUESTS] = self.on_fault_request
        publishers = create_endpoints(self, NODES["fault_injector"].endpoints_for(
            VehicleKind.WHEELCHAIR, values), callbacks).publishers
        self._events = publishers[names.FAULT_EVENTS]
        self._relays = {topic: publishers[topic] for topic in relayed}
        self.diagnostics = DiagnosticsPublisher(self)
        self.diagnostics.report(Level.OK, f"relaying {', '.join(self._relays) or 'nothing'}; "
                                f"{len(self._faults)} faults scheduled")

    def on_fault_request(self, message: String) -> None:
        """Add one fault (a schedule entry in YAML) to the schedule; a bad one is logged."""
        try:
            added = load_fault_schedule_yaml(f"faults:\n  - {message.data}\n",
                                             filename=names.FAULT_REQUESTS)
        except ValueError as err:
            self._log.error(f"rejected fault request: {err}")
            return
        self._faults = tuple(sorted(self._faults + added, key=lambda fault: fault.at_s))
        self._log.info(f"fault requested: {', '.join(f.name for f in added)} at "
                       f"{', '.join(f'{f.at_s:.2f}' for f in added)} s")

    def on_sample(self, topic: str, message) -> None:
        """One true sample in, zero (drop) or one faulted sample out."""
        stamp_ns = ns_from_stamp(message.header.stamp)
        fault = active_fault(self._faults, topic, stamp_ns)
        self._note(topic, fault, stamp_ns)
        self._counts["relayed"] += 1
        if fault is None:
            self._relays[topic].publish(message)
            return
        self._counts[f"faulted_{fault.kind.value}"] += 1
        if fault.kind is FaultKind.DROP:
            return
        message.header.stamp = ns_to_stamp(faulted_stamp_ns(fault, stamp_ns))
        message.header.frame_id = faulted_frame_id(fault, message.header.frame_id)
        getattr(self, f"_fault_{type(message).__name__.lower()}")(fault, message)
        self._relays[topic].publish(message)

    # -- per message type ----------------------------------------------------------------
    def _fault_joy(self, fault: Fault, message: Joy) -> None:
        axes = list(message.axes)
        if fault.kind is FaultKind.DEFLECT:
            axes = [0.0] * len(axes)
            if self._params.joystick_forward_axis < len(axes):
                axes[self._params.joystick_forward_axis] = fault.magnitude
        elif len(axes) >= 2:
            lateral, forward = faulted_axes(fault, axes[0], axes[1])
            axes[:2] = [lateral, forward]
            axes[2:] = faulted_values(fault, axes[2:])
        message.axes = [float(value) for value in axes]

    def _fault_wrenchstamped(self, fault: Fault, message: WrenchStamped) -> None:
        force, torque = message.wrench.force, message.wrench.torque
        if fault.kind is FaultKind.SATURATE:
            force.x = fault.value if math.isfinite(fault.value) else (
                self._params.sensor_force_range_n)
            return
        values = faulted_values(fault, (force.x, force.y, force.z, torque.x, torque.y,
                                        torque.z))
        force.x, force.y, force.z, torque.x, torque.y, torque.z = values

    def _fault_odometry(self, fault: Fault, message: Odometry) -> None:
        position, linear = message.pose.pose.position, message.twist.twist.linear
        position.x, position.y, linear.x = faulted_values(
            fault, (position.x, position.y, linear.x))

    def _fault_jointstate(self, fault: Fault, message: JointState) -> None:
        names = list(message.name)
        onset = self._onsets.setdefault(fault, dict(zip(names, message.position)))
        message.position = faulted_positions(fault, names, message.position, onset)

    # -- bookkeeping ---------------------------------------------------------------------
    def _note(self, topic: str, fault: Fault | None, stamp_ns: int) -> None:
        """Publish a fault's start (first faulted sample) and end (first sample after it)."""
        for scheduled in self._faults:
            if scheduled.topic != topic:
                continue
            if scheduled is fault and (scheduled, "start") not in self._reported:
                self._event(scheduled, "start", stamp_ns)
            elif (stamp_ns >= scheduled.end_ns and (scheduled, "start") in self._reported
                  and (scheduled, "end") not in self._reported):
                self._event(scheduled, "end", stamp_ns)

    def _event(self, fault: Fault, event: str, stamp_ns: int) -> None:
        self._reported.add((fault, event))
        self._events.publish(String(data=json.dumps({
            "event": event, "fault": fault.name, "kind": fault.kind.value,
            "topic": fault.topic, "joint": fault.joint, "at_s": fault.at_s,
            "duration_s": fault.duration_s, "sample_stamp_ns": stamp_ns})))
        self._log.info(f"fault {fault.name} {event}s at sample stamp "
                       f"{stamp_ns / NS_PER_S:.3f} s")
        active = sorted({f.name for f, e in self._reported
                         if e == "start" and (f, "end") not in self._reported})
        self.diagnostics.report(Level.WARN if active else Level.OK,
                                f"injecting {', '.join(active)}" if active else "relaying",
                                **dict(self._counts))


def main(args=None) -> int:
    """``ros2 run epc_ros fault_injector`` (simulation only)."""
    return run_node(FaultInjectorNode, args)


if __name__ == "__main__":
    sys.exit(main())
