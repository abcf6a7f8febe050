"""QoS profiles by role, named once (STYLE: sensors, commands, latched path, recorder).

Depths are sized for this machine's stalls of up to ~200 ms: at 1 kHz a 200 ms stall is 200
messages, so every recorded stream keeps 500. Sensor inputs are best-effort where a real
driver would publish them so (a late sample is worthless to the controller), but the
simulated graph publishes them reliable, keep-last 500 so that the recorder and lockstep
never lose one; a best-effort subscription matches either.
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = [
    "STREAM_DEPTH",
    "SENSOR_SUBSCRIPTION",
    "STREAM",
    "COMMAND",
    "LATCHED",
    "NEWEST_ONLY",
    "LOCKSTEP_CHAIN",
    "chain_qos",
]

STREAM_DEPTH = 500
"""History kept by every recorded stream: 200 ms of stall at up to 2.5 kHz."""

SENSOR_SUBSCRIPTION = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
"""For subscribing to device data: matches reliable and best-effort publishers alike."""

STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Publishing sensor data, state and commands inside the graph: nothing lost to stalls."""

COMMAND = STREAM
"""Motion commands: reliable, deep (a lost command would stall lockstep)."""

LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""The guiding path and its definition: late joiners (RViz, the recorder) still get it."""

NEWEST_ONLY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Subscribing where only the newest sample is ever used (the realtime controller's odometry
and intent): after a stall the tick sees the newest at once instead of working through a
backlog it would discard. Matches the STREAM publishers; never for a recorded consumer."""

LOCKSTEP_CHAIN = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Simulated lockstep only, on both ends of every topic of the step chain (plant -> operator,
input, odometry -> controller -> driver -> plant): a message is published once per step and
the next waits for it, so one published before DDS finished matching its writer with a reader
would stall the run. Transient local delivers it when the match completes. Never on a robot:
a transient-local reader does not match a volatile driver's publisher."""


REQUEST_VOLATILE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""The volatile twin of a LATCHED request subscription (QosRole.ANY_DURABILITY): a
transient-local reader does not match a volatile writer such as ``ros2 topic pub``'s."""


def chain_qos(lockstep: bool, otherwise: QoSProfile) -> QoSProfile:
    """The QoS of a step-chain endpoint: LOCKSTEP_CHAIN in lockstep, else ``otherwise``."""
    return LOCKSTEP_CHAIN if lockstep else otherwise
