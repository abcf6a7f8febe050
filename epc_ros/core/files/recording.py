"""The recorder's parameters: pure, so the graph contract, the bag layer and tools share them."""

from __future__ import annotations

from epc_ros.core.parameters import parameter, parameter_schema

__all__ = ["RecorderParameters", "parse_topic_list"]


@parameter_schema
class RecorderParameters:
    """The recorder node's parameters (the bag layer's, so offline tools share them)."""

    output_dir: str = parameter(
        "", read_only=True,
        description="bag directory to create (must not exist); empty: "
        "bags/epc_ros_bag_<date-time> under the working directory",
    )
    topics: str = parameter(
        "", description="topics to record, comma-separated (empty: every topic)",
    )
    exclude_topics: str = parameter(
        "", description="topics never to record, comma-separated",
    )
    own_namespace_only: bool = parameter(
        False, read_only=True,
        description="record only this node's namespace: its topics and, of the global ones "
        "(/rosout, /diagnostics, /parameter_events, /tf, /tf_static), the messages whose "
        "origin is in it (the log's name, each status's hardware_id, the event's node, each "
        "transform's frames with the namespace's prefix): one member of a fleet sharing a "
        "ROS domain",
    )
    discovery_period_s: float = parameter(
        0.5, unit="s", minimum=0.0, exclusive_minimum=True, maximum=60.0, read_only=True,
        description="how often the graph is searched for new topics and publishers",
    )
    flush_period_s: float = parameter(
        1.0, unit="s", minimum=0.0, exclusive_minimum=True, maximum=1.0, read_only=True,
        description="longest time between fsyncs; a message is kept once fsynced",
    )
    max_bag_size_bytes: int = parameter(
        0, unit="B", minimum=0, read_only=True,
        description="start a new storage file after this size (0: never), like rosbag2",
    )
    max_bag_duration_s: float = parameter(
        0.0, unit="s", minimum=0.0, read_only=True,
        description="start a new storage file after this span of messages (0: never)",
    )
    queue_depth: int = parameter(
        4000, minimum=1, maximum=100000, read_only=True,
        description="subscription history per topic (200 ms of stall at 20 kHz)",
    )

    @property
    def topic_list(self) -> tuple[str, ...]:
        """`topics` as a tuple of names."""
        return parse_topic_list(self.topics)

    @property
    def exclude_topic_list(self) -> tuple[str, ...]:
        """`exclude_topics` as a tuple of names."""
        return parse_topic_list(self.exclude_topics)


def parse_topic_list(text: str) -> tuple[str, ...]:
    """'odom, /tf' -> ('odom', '/tf'): names split on commas or spaces (the node resolves
    relative names against its namespace)."""
    return tuple(name for name in text.replace(",", " ").split() if name)
