"""bag.run_series: the one reader of a run's series, against the messages themselves.

Checked on the committed pre-change wheelchair bag, read independently here through rosbags'
AnyReader; the tools' own tests (compare, report, learn-path, faults, study) read damaged and
namespaced bags through it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from epc_ros.bag.run_series import STATE_FIELDS, find_topic, read_run, state_series
from epc_ros.bag.typestore import typestore
from epc_ros.core.units import NS_PER_S, ns_from_header, yaw_of
from epc_ros.graph import names

BAG = (Path(__file__).resolve().parents[1] / "fixtures" / "pre_contract_bags"
       / "wheelchair_short_elastic" / "bag")


def _independent(topic: str):
    with AnyReader([BAG], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [(log_ns, reader.deserialize(raw, c.msgtype))
                for c, log_ns, raw in reader.messages(connections=connections)]


def test_the_state_and_the_ground_truth_are_the_recorded_messages_in_stamp_order():
    recording = read_run(BAG, pose_topics=(names.GROUND_TRUTH, names.ODOM),
                         path_definition=True)
    states = sorted(_independent("/epc/state"), key=lambda item: ns_from_header(item[1].header))
    assert len(states) > 700
    assert recording.state_stamps_ns.tolist() == [ns_from_header(m.header) for _, m in states]
    for key, field in STATE_FIELDS.items():
        assert recording.state[key].tolist() == [float(getattr(m, field)) for _, m in states]
    assert recording.fault_reasons == [m.fault_reason for _, m in states]
    truth = recording.pose(names.GROUND_TRUTH)
    recorded = _independent("/sim/ground_truth")
    assert truth.topic == "/sim/ground_truth" and len(truth.stamps_ns) == len(recorded)
    first = min(recorded, key=lambda item: ns_from_header(item[1].header))[1]
    assert truth.x_m[0] == first.pose.pose.position.x
    assert truth.yaw_rad[0] == yaw_of(first.pose.pose.orientation)
    assert truth.speed_mps[0] == math.hypot(first.twist.twist.linear.x,
                                            first.twist.twist.linear.y)
    assert np.all(np.diff(truth.stamps_ns) >= 0)
    assert recording.pose(names.ODOM) is not None  # asked for and recorded
    assert recording.path_definition == _independent("/epc/path_definition")[0][1].data
    assert recording.damage == []


def test_series_times_are_sim_stamps_or_from_each_first_stamp():
    recording = read_run(BAG)
    truth = recording.pose(names.GROUND_TRUTH)
    plain = state_series(recording, truth)
    assert plain["state_time_s"].tolist() == (recording.state_stamps_ns / NS_PER_S).tolist()
    shifted = state_series(recording, truth, from_first_stamp=True)
    assert shifted["state_time_s"][0] == 0.0 and shifted["truth_time_s"][0] == 0.0
    assert shifted["x_m"] is truth.x_m
    bare = state_series(recording, None)
    assert len(bare["x_m"]) == 0 and len(bare["s_m"]) == len(recording.state_stamps_ns)


def test_handlers_windows_and_what_is_not_asked_for():
    seen = []
    window = read_run(BAG, state=False, window_s=(2.0, 3.0),
                      handlers={names.CMD_VEL: seen.append, "/no/such/topic": seen.append})
    assert window.state_stamps_ns.size == 0 and window.poses.keys() == {"/sim/ground_truth"}
    start = window.start_ns
    assert seen and all(start + 2 * NS_PER_S <= r.log_time_ns < start + 3 * NS_PER_S
                        for r in seen)
    assert {r.topic for r in seen} == {"/cmd_vel"}
    truth = window.pose(names.GROUND_TRUTH)
    assert np.all((truth.log_ns >= start + 2 * NS_PER_S) & (truth.log_ns < start + 3 * NS_PER_S))
    assert window.wrench_n.shape == (0, 3) and window.path_definition is None


@pytest.mark.parametrize(("recorded", "found"), [
    (["/epc/state"], "/epc/state"),
    (["/chair1/epc/state", "/chair2/x/epc/state"], "/chair1/epc/state"),
    (["/epc/state_other", "/xepc/state"], None),
])
def test_find_topic_takes_the_name_under_any_namespace(recorded, found):
    assert find_topic(recorded, names.ELASTIC_STATE) == found


def test_every_variable_the_studio_offers_to_compare_is_a_run_series_key():
    from epc_ros.bag.run_series import STATE_FIELDS
    from epc_ros.core.input.setup_messages import COMPARE_VARIABLES

    assert set(COMPARE_VARIABLES) <= set(STATE_FIELDS)
