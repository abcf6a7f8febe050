"""Two wheelchairs in one ROS domain (issue 18, item 5): `epc-ros sim --fleet 2`, judged on bags.

The fleet's members run under /chair1 and /chair2 at once, in lockstep, each on its own clock
and frames; each must give the solo run's series exactly (to 1e-6), and each bag must hold
only its own namespace: its topics, and of the global ones only its own nodes' messages
(while the other member's went over the same domain: its recorder counted them as foreign).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from epc_ros.bag.reader import BagReader
from epc_ros.bag.run_series import STATE_FIELDS, read_run
from epc_ros.graph import names
from epc_ros.tools.fleet import run_fleet
from epc_ros.tools.sim import resolve_scenario, run_scenario

pytestmark = pytest.mark.timeout(300)

SCENARIO = "wheelchair_short_elastic"
MEMBERS = ("chair1", "chair2")
GLOBAL_TOPICS = (names.ROSOUT, names.DIAGNOSTICS, names.PARAMETER_EVENTS, names.TF)
POSE_TOPICS = (names.GROUND_TRUTH, names.ODOM)


@pytest.fixture(scope="module")
def solo_and_fleet(tmp_path_factory):
    """The scenario run alone, then as a fleet of two: (solo run dir, fleet dir, summary)."""
    scenario_file = resolve_scenario(SCENARIO)
    solo_dir = tmp_path_factory.mktemp("solo") / "run"
    solo = run_scenario(scenario_file, solo_dir, plot=False, composed=True)
    assert solo["verdict"] == "pass", solo
    fleet_dir = tmp_path_factory.mktemp("fleet") / "fleet"
    summary = run_fleet(scenario_file, fleet_dir, members=len(MEMBERS),
                        member_options=["--composed", "--no-plot"])
    return solo_dir, fleet_dir, summary


def test_both_members_finish_their_scenario_in_one_domain(solo_and_fleet):
    _, fleet_dir, summary = solo_and_fleet
    assert summary["verdict"] == "pass", summary
    assert set(summary["members"]) == set(MEMBERS)
    domains = {json.loads((fleet_dir / member / "summary.json").read_text())["ros_domain_id"]
               for member in MEMBERS}
    assert domains == {summary["ros_domain_id"]}


@pytest.mark.parametrize("member", MEMBERS)
def test_each_member_gives_the_solo_runs_series(solo_and_fleet, member):
    solo_dir, fleet_dir, _ = solo_and_fleet
    solo = read_run(solo_dir / "bag", pose_topics=POSE_TOPICS)
    fleet = read_run(fleet_dir / member / "bag", pose_topics=POSE_TOPICS)
    assert len(solo.state_stamps_ns) == len(fleet.state_stamps_ns) > 700
    np.testing.assert_array_equal(fleet.state_stamps_ns, solo.state_stamps_ns)
    for key in STATE_FIELDS:
        np.testing.assert_allclose(fleet.state[key], solo.state[key], rtol=0, atol=1e-6,
                                   err_msg=key)
    for relative in POSE_TOPICS:
        ours, theirs = fleet.pose(relative), solo.pose(relative)
        assert ours.topic == f"/{member}/{relative}" and len(ours.stamps_ns) > 700
        np.testing.assert_array_equal(ours.stamps_ns, theirs.stamps_ns)
        for field in ("x_m", "y_m", "yaw_rad", "speed_mps"):
            np.testing.assert_allclose(getattr(ours, field), getattr(theirs, field), rtol=0,
                                       atol=1e-6, err_msg=f"{relative} {field}")


@pytest.mark.parametrize("member", MEMBERS)
def test_each_bag_holds_its_namespace_and_its_own_global_messages(solo_and_fleet, member):
    solo_dir, fleet_dir, _ = solo_and_fleet
    with BagReader(solo_dir / "bag") as reader:
        solo_transforms = reader.topics[names.TF].message_count
    with BagReader(fleet_dir / member / "bag") as reader:
        topics = reader.topics
        outside = sorted(topic for topic in topics
                         if not topic.startswith(f"/{member}/") and topic not in GLOBAL_TOPICS)
        assert not outside, outside
        # Its own clock: the plant published /chairN/clock, nobody the global /clock.
        assert topics[f"/{member}/clock"].message_count > 700
        assert all(topics[topic].message_count > 0 for topic in GLOBAL_TOPICS)
        # Every step's transform, none of the other member's.
        assert topics[names.TF].message_count == solo_transforms
        foreign = []
        recorder_foreign_counts = []
        for record in reader.messages(list(GLOBAL_TOPICS)):
            message = record.message
            if record.topic == names.ROSOUT:
                own = message.name.startswith(f"{member}.")
            elif record.topic == names.PARAMETER_EVENTS:
                own = message.node.startswith(f"/{member}/")
            elif record.topic == names.DIAGNOSTICS:
                own = all(status.hardware_id.startswith(f"/{member}/")
                          for status in message.status)
                recorder_foreign_counts += [
                    int(value.value) for status in message.status
                    if status.name == "epc_ros/recorder" for value in status.values
                    if value.key == "foreign_messages"]
            else:
                own = all(frame.startswith(f"{member}/") for transform in message.transforms
                          for frame in (transform.header.frame_id, transform.child_frame_id))
            if not own:
                foreign.append((record.topic, str(message)[:120]))
        assert not foreign, foreign[:5]
    # The other member's global messages did reach this recorder, which kept none of them.
    assert recorder_foreign_counts and max(recorder_foreign_counts) > 0
