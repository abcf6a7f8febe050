"""Fleets (issue 18, item 5), judged on bags against the scenario run alone.

Two wheelchairs in one ROS domain (`epc-ros sim --fleet 2`): the members run under /chair1
and /chair2 at once, in lockstep, each on its own clock and frames; each must give the solo
run's series exactly (to 1e-6), and each bag must hold only its own namespace: its topics,
and of the global ones only its own nodes' messages (while the other member's went over the
same domain: its recorder counted them as foreign).

Two hosts (`epc-ros sim --prefix`): the controller and the recorder in one network
namespace, the plant and the devices (operator, input, odometry, driver) in another, joined
by a veth pair, Fast DDS on UDP only and discovery limited to the link; again the solo run's
series, and the link carried at least the bytes recorded.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from epc_ros.bag.reader import BagReader
from epc_ros.bag.run_series import STATE_FIELDS, read_run
from epc_ros.graph import names
from epc_ros.tools.fleet import run_fleet
from epc_ros.tools.sim import resolve_scenario, run_scenario

from helpers.network_link import require_link, veth_link

pytestmark = pytest.mark.timeout(300)

SCENARIO = "wheelchair_short_elastic"
MEMBERS = ("chair1", "chair2")
GLOBAL_TOPICS = (names.ROSOUT, names.DIAGNOSTICS, names.PARAMETER_EVENTS, names.TF)
POSE_TOPICS = (names.GROUND_TRUTH, names.ODOM)
VEHICLE_SIDE = ("plant", "operator", "input", "odometry", "driver")
"""The nodes on the far side of the link; the controller and the recorder stay on the near
side, with the tool: every recorded message of the vehicle crossed the link."""


@pytest.fixture(scope="module")
def solo_dir(tmp_path_factory):
    """The scenario run alone (composed, lockstep): the reference."""
    run_dir = tmp_path_factory.mktemp("solo") / "run"
    solo = run_scenario(resolve_scenario(SCENARIO), run_dir, plot=False, composed=True)
    assert solo["verdict"] == "pass", solo
    return run_dir


@pytest.fixture(scope="module")
def solo_and_fleet(solo_dir, tmp_path_factory):
    """The scenario as a fleet of two: (solo run dir, fleet dir, fleet summary)."""
    fleet_dir = tmp_path_factory.mktemp("fleet") / "fleet"
    summary = run_fleet(resolve_scenario(SCENARIO), fleet_dir, members=len(MEMBERS),
                        member_options=["--composed", "--no-plot"])
    return solo_dir, fleet_dir, summary


def assert_same_series(bag, solo_bag, namespace="/"):
    """Every state, ground-truth and odometry series of ``bag`` equal to the solo run's
    (stamps exactly, values to 1e-6), its pose topics under ``namespace``."""
    solo = read_run(solo_bag, pose_topics=POSE_TOPICS)
    run = read_run(bag, pose_topics=POSE_TOPICS)
    assert len(solo.state_stamps_ns) == len(run.state_stamps_ns) > 700
    np.testing.assert_array_equal(run.state_stamps_ns, solo.state_stamps_ns)
    for key in STATE_FIELDS:
        np.testing.assert_allclose(run.state[key], solo.state[key], rtol=0, atol=1e-6,
                                   err_msg=key)
    for relative in POSE_TOPICS:
        ours, theirs = run.pose(relative), solo.pose(relative)
        assert ours.topic == names.resolved(relative, namespace)
        assert len(ours.stamps_ns) > 700
        np.testing.assert_array_equal(ours.stamps_ns, theirs.stamps_ns)
        for field in ("x_m", "y_m", "yaw_rad", "speed_mps"):
            np.testing.assert_allclose(getattr(ours, field), getattr(theirs, field), rtol=0,
                                       atol=1e-6, err_msg=f"{relative} {field}")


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
    assert_same_series(fleet_dir / member / "bag", solo_dir / "bag", namespace=f"/{member}")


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
                          and status.name.startswith(f"epc_ros/{member}/")
                          for status in message.status)
                recorder_foreign_counts += [
                    int(value.value) for status in message.status
                    if status.name == f"epc_ros/{member}/recorder" for value in status.values
                    if value.key == "foreign_messages"]
            else:
                own = all(frame.startswith(f"{member}/") for transform in message.transforms
                          for frame in (transform.header.frame_id, transform.child_frame_id))
            if not own:
                foreign.append((record.topic, str(message)[:120]))
        assert not foreign, foreign[:5]
    # The other member's global messages did reach this recorder, which kept none of them.
    assert recorder_foreign_counts and max(recorder_foreign_counts) > 0


@pytest.fixture(scope="module")
def two_hosts(solo_dir, tmp_path_factory):
    """The scenario with the link between controller and vehicle: (run dir, summary, bytes
    the link carried during the run)."""
    require_link()
    run_dir = tmp_path_factory.mktemp("two_hosts") / "run"
    with veth_link("fl") as link:
        environment = dict(
            os.environ,
            # Discovery: this side's loopback and the static peers, i.e. the link only
            # (each side's own address among the peers is harmless, and one list serves both).
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_STATIC_PEERS=";".join(link.addresses),
            # UDP only: the two sides share this machine's /dev/shm, and Fast DDS's shared
            # memory transport must not carry what the link should.
            FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        before = link.bytes_carried()
        far_side = " ".join(link.prefix(1))
        completed = subprocess.run(
            [*link.prefix(0), sys.executable, "-P", "-m", "epc_ros.tools.cli", "sim",
             str(resolve_scenario(SCENARIO)), "--composed", "--no-plot", "--out",
             str(run_dir), "--prefix", f"{','.join(VEHICLE_SIDE)}={far_side}"],
            env=environment, capture_output=True, text=True, timeout=240, check=False)
        carried = link.bytes_carried() - before
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    return run_dir, json.loads((run_dir / "summary.json").read_text()), carried


def test_two_hosts_run_in_lockstep_across_the_link(two_hosts):
    run_dir, summary, _ = two_hosts
    assert summary["verdict"] == "pass", summary
    # One process per side: the near one (controller, recorder), the far one (the plant's).
    assert sorted(summary["exit_codes"]) == ["composed", "composed-2"]


def test_two_hosts_give_the_solo_runs_series(two_hosts, solo_dir):
    run_dir, _, _ = two_hosts
    assert_same_series(run_dir / "bag", solo_dir / "bag")


def test_the_link_carried_at_least_every_recorded_byte(two_hosts):
    """The recorder sits beside the controller: what it recorded of the vehicle came over the
    link, and the chain's messages went both ways; had DDS found another way (loopback,
    shared memory), the link would have carried a few discovery packets."""
    run_dir, _, carried = two_hosts
    with BagReader(run_dir / "bag") as reader:
        recorded = sum(len(record.data) for record in reader.messages(deserialize=False))
    assert recorded > 1_000_000
    assert carried >= recorded, (carried, recorded)
