"""Replay timing: rate, window, loop offsets, the generated clock, topic selection (pure)."""

from __future__ import annotations

import pytest

from epc_ros.core.playback.replay_schedule import (
    ReplayParameters,
    ReplayWindow,
    device_topics,
    parse_remaps,
    pass_length_ns,
    remapped,
    replay_timeline,
    replay_window,
    select_topics,
)

MS = 1_000_000
BAG_TOPICS = {
    "/joy": "sensor_msgs/msg/Joy", "/joint_states": "sensor_msgs/msg/JointState",
    "/ft_sensor/wrench": "geometry_msgs/msg/WrenchStamped",
    "/operator/handle_wrench": "geometry_msgs/msg/WrenchStamped",
    "/odom": "nav_msgs/msg/Odometry", "/user_intent": "epc_ros_msgs/msg/UserIntent",
    "/epc/state": "epc_ros_msgs/msg/ElasticState", "/cmd_vel": "geometry_msgs/msg/TwistStamped",
    "/clock": "rosgraph_msgs/msg/Clock", "/tf": "tf2_msgs/msg/TFMessage",
}


def messages(*times_ms):
    return [(t * MS, f"m{t}") for t in times_ms]


@pytest.mark.parametrize("rate", [0.5, 1.0, 2.0, 10.0])
def test_messages_are_due_at_their_log_time_over_the_rate(rate):
    window = ReplayWindow(100 * MS, None)
    events = list(replay_timeline(messages(100, 110, 150), window, rate=rate,
                                  clock_rate_hz=None))
    assert [e.item for e in events] == ["m100", "m110", "m150"]
    assert [e.wall_offset_ns for e in events] == [round(d * MS / rate) for d in (0, 10, 50)]


def test_clock_ticks_between_and_before_every_message():
    window = ReplayWindow(0, None)
    events = list(replay_timeline(messages(0, 25, 25, 60), window, rate=1.0,
                                  clock_rate_hz=100.0))
    clock = [e.bag_time_ns // MS for e in events if e.item is None]
    assert clock == [0, 10, 20, 25, 35, 45, 55, 60]
    # Never a message ahead of the clock, and wall offsets never go back.
    latest_clock = -1
    for previous, event in zip(events, events[1:]):
        assert event.wall_offset_ns >= previous.wall_offset_ns
    for event in events:
        if event.item is None:
            latest_clock = event.bag_time_ns
        else:
            assert event.bag_time_ns <= latest_clock


def test_clock_runs_to_the_end_of_a_longer_window():
    events = list(replay_timeline(messages(0), ReplayWindow(0, 50 * MS), rate=1.0,
                                  clock_rate_hz=100.0))
    assert [e.bag_time_ns // MS for e in events if e.item is None] == [0, 10, 20, 30, 40]


def test_clock_period_is_in_wall_time():
    events = list(replay_timeline(messages(0, 100), ReplayWindow(0, None), rate=2.0,
                                  clock_rate_hz=10.0))
    assert [e.bag_time_ns // MS for e in events if e.item is None] == [0, 100]


def test_window_and_loop_offset():
    params = ReplayParameters(start_offset_s=1.5, duration_s=2.0)
    window = replay_window(10 * 1000 * MS, params)
    assert window == ReplayWindow(11_500 * MS, 13_500 * MS)
    assert replay_window(0, ReplayParameters()).stop_ns is None
    length = pass_length_ns(window, 13_000 * MS, 2.0)
    assert length == 1000 * MS + 1
    second = list(replay_timeline([(11_500 * MS, "a")], window, rate=2.0, clock_rate_hz=None,
                                  loop_offset_ns=length))
    assert second[0].wall_offset_ns == length


def test_every_topic_plays_by_default_but_the_recorded_clock_when_generated():
    assert set(select_topics(BAG_TOPICS, ReplayParameters())) == set(BAG_TOPICS) - {"/clock"}
    assert set(select_topics(BAG_TOPICS, ReplayParameters(clock=False))) == set(BAG_TOPICS)


def test_into_graph_plays_only_device_topics():
    chosen = select_topics(BAG_TOPICS, ReplayParameters(into_graph=True, clock=False))
    assert set(chosen) == {"/joy", "/joint_states", "/ft_sensor/wrench"}
    assert ReplayParameters(into_graph=True, clock=False).plays_clock
    assert device_topics(BAG_TOPICS) == chosen
    outputs_only = {name: t for name, t in BAG_TOPICS.items() if name not in chosen}
    assert device_topics(outputs_only) == {}  # /operator/handle_wrench is an output


def test_include_and_exclude_lists():
    params = ReplayParameters(topics="/joy, odom,/epc/state", exclude_topics="/epc/state")
    assert set(select_topics(BAG_TOPICS, params)) == {"/joy", "/odom"}


def test_remaps():
    remaps = parse_remaps("/joy:=/chair/joy, odom:=/odom_recorded")
    assert remapped("/joy", remaps) == "/chair/joy"
    assert remapped("/odom", remaps) == "/odom_recorded"
    assert remapped("/tf", remaps) == "/tf"


@pytest.mark.parametrize("bad", ["/joy", ":=/x", "/joy:="])
def test_malformed_remap_is_rejected(bad):
    with pytest.raises(ValueError, match="from:=to"):
        ReplayParameters(remap=bad)


@pytest.mark.parametrize("field, value", [("rate", 0.0), ("rate", -1.0),
                                          ("start_offset_s", -1.0), ("clock_rate_hz", 0.0)])
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        ReplayParameters(**{field: value})
