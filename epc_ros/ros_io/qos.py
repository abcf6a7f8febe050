"""QoS profiles by role, named once (STYLE: sensors, commands, latched path, recorder), and
the recorder's and replay's adaptations to the offers they find or recorded.

Depths are sized for this machine's stalls of up to ~200 ms: at 1 kHz a 200 ms stall is 200
messages, so every recorded stream keeps 500. Sensor inputs are best-effort where a real
driver would publish them so (a late sample is worthless to the controller), but the
simulated graph publishes them reliable, keep-last 500 so that the recorder and lockstep
never lose one; a best-effort subscription matches either.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from epc_ros.core.units import NS_PER_S

if TYPE_CHECKING:  # the bag layer and rosbags cost every node ~0.8 s of import: only the
    # recorder and replay, which import them anyway, call the functions that need them
    from rosbags.interfaces import Qos

    from epc_ros.bag.reader import TopicInfo

__all__ = [
    "STREAM_DEPTH",
    "SENSOR_SUBSCRIPTION",
    "STREAM",
    "COMMAND",
    "LATCHED",
    "NEWEST_ONLY",
    "LOCKSTEP_CHAIN",
    "chain_qos",
    "bag_qos",
    "adapted_qos",
    "replay_qos",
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
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
"""Subscribing where only the newest sample is ever used (in realtime: the controller's
odometry, intent and steering, the odometry's joint_states, the simulated person's ground
truth): after a stall the tick sees the newest at once instead of working through a backlog
it would discard. Best effort, because a reliable reader delivers in order: one lost sample
held every later one back until the writer's next heartbeat repaired it (0.27-0.33 s in
`make churn`, as tools joined: stale-input FAULTs even with the chain under SCHED_FIFO),
where the next sample is 10-20 ms away and supersedes it. Matches the STREAM publishers;
never for a recorded consumer."""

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


# --- recorder and replay: QoS adapted to offers (rosbag2's rules) ----------------------------
LATCHED_DEPTH_LIMIT = 100
"""Most messages a transient-local topic keeps for late joiners (its depth: the bag's count)."""


def bag_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile (a publisher's offer) as the bag layer's rosbags Qos."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def enum(kind, value, fallback):
        try:
            return kind(int(value))
        except ValueError:
            return fallback

    def duration(value) -> QosTime:
        seconds, nanoseconds = divmod(int(value.nanoseconds), NS_PER_S)
        return QosTime(seconds, nanoseconds)

    return Qos(
        enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        int(profile.depth),
        enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        duration(profile.deadline),
        duration(profile.lifespan),
        enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        duration(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def adapted_qos(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """The subscription QoS that matches every offer (rosbag2's adapt_request_to_offers)."""
    all_reliable = bool(offers) and all(
        o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    all_latched = bool(offers) and all(
        o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if all_reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if all_latched else DurabilityPolicy.VOLATILE)


def replay_qos(info: TopicInfo) -> QoSProfile:
    """The publisher QoS for a recorded topic, from the offers recorded with it.

    A transient-local topic keeps the bag's count of its messages (at most
    LATCHED_DEPTH_LIMIT), so a late subscriber gets every one, as it would have live.
    """
    from rosbags.interfaces import QosDurability, QosReliability

    offers = info.offered_qos_profiles
    reliable = not offers or any(q.reliability == QosReliability.RELIABLE for q in offers) or all(
        q.reliability not in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT) for q in offers)
    latched = bool(offers) and all(q.durability == QosDurability.TRANSIENT_LOCAL for q in offers)
    recorded_depth = max((int(q.depth) for q in offers), default=0)
    depth = (min(max(info.message_count, 1), LATCHED_DEPTH_LIMIT) if latched
             else max(recorded_depth, STREAM_DEPTH))
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
