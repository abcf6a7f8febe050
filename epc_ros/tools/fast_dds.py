"""Fast DDS profiles of the graphs epc_ros starts itself (stdlib only: test/conftest.py
imports it in every venv).

`epc-ros sim`, the studio and the fault campaign give their nodes a profiles file in the run
directory (:func:`fast_dds_profiles`, by ``sim.graph_environment``); the tests give every
participant of a test run the same writer heartbeat (test/conftest.py). A profiles file a user
names is theirs and kept; one this module wrote (:func:`written_here`) is replaced by the
graph's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

__all__ = ["HEARTBEAT_PROFILE", "PROFILES_VARIABLES", "UDP_LOOPBACK_PROFILE", "fast_dds_profiles",
           "profiles_are_ours_to_choose", "written_here"]

PROFILES_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""Where Fast DDS 2.x (Jazzy's) and 3.x look for the default profiles file."""

PROFILES_HEADER = "<!-- Written by epc_ros (epc_ros/tools/fast_dds.py says why). -->"
"""The comment line that marks a profiles file as this module's (:func:`written_here`)."""

HEARTBEAT_PROFILE = """\
  <data_writer profile_name="epc_ros_sim" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>200000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
"""
"""Fast DDS writer profile of every graph epc_ros starts, and of the tests' participants. A
reliable writer resends a sample that its reader missed only when the reader answers a
heartbeat, every 3 s by default, and the first message on a connection often is missed (the
subscription's side of the match completes a moment after the publisher's). In lockstep
nothing else moves meanwhile: step 0 took ~3 s in nearly every run on the loaded 2-core
machine, ~0.8 s with this 0.2 s period. The same wait held a node's name (its transient-local
ros_discovery_info sample) from a probe that joined first: one start in three of a node took
2.5-3 s longer to appear (0.5 s with this profile, 20 starts)."""

UDP_LOOPBACK_PROFILE = """\
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>epc_ros_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="epc_ros_realtime" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports><transport_id>epc_ros_udp_loopback</transport_id></userTransports>
      <builtin>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
"""
"""Participant profile of a realtime graph: UDP on 127.0.0.1 only, no shared memory. Fast
DDS 2.14's shared-memory transport, opening the port of a participant that has just joined,
may sleep a third of its 1 s health-check timeout (333 ms) while it holds the participant's
send mutex, so every publisher of that process stands still (eProsima/Fast-DDS#6535; strace
of a `make churn` run: one 333 ms clock_nanosleep in the input node). With 0.25 s input
timeouts that is a stale-input FAULT in the controller whenever a `ros2` tool joins at the
wrong moment. rmw_fastrtps's LOCALHOST mode adds its own shared-memory transport to any
profile, so a run with this profile takes the SUBNET range instead; the white list and the
initial peers keep discovery and traffic on the loopback interface, as LOCALHOST does, and
LOCALHOST participants (tests, `ros2` tools) still discover the graph."""



def fast_dds_profiles(*, udp_loopback: bool) -> str:
    """A profiles file's text: :data:`HEARTBEAT_PROFILE`, and :data:`UDP_LOOPBACK_PROFILE` for
    a realtime graph on this machine's loopback."""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + PROFILES_HEADER + "\n"
            '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            + (UDP_LOOPBACK_PROFILE if udp_loopback else "") + HEARTBEAT_PROFILE
            + "</profiles>\n")


def written_here(path: str | Path) -> bool:
    """Whether the profiles file at ``path`` is one :func:`fast_dds_profiles` wrote (its
    second line is :data:`PROFILES_HEADER`); a missing or unreadable file is not."""
    try:
        with open(path, encoding="utf-8") as profiles:
            return [profiles.readline().strip() for _ in range(2)][1] == PROFILES_HEADER
    except (OSError, UnicodeDecodeError):
        return False


def profiles_are_ours_to_choose(environment: Mapping[str, str]) -> bool:
    """Whether processes started with ``environment`` may get epc_ros's profiles: Fast DDS is
    their middleware (rmw_fastrtps, the default), and every profiles file it names is one this
    module wrote (none named counts)."""
    if not environment.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp").startswith("rmw_fastrtps"):
        return False
    return all(not path or written_here(path)
               for path in (environment.get(variable) for variable in PROFILES_VARIABLES))
