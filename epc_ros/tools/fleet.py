"""`epc-ros sim SCENARIO --fleet N`: N simulated vehicles in one ROS domain, one graph each.

Each member is an ``epc-ros sim SCENARIO --namespace /chairK`` of its own, started together
as child processes sharing one ROS domain (claimed here unless ``ROS_DOMAIN_ID`` is set): its
nodes under ``/chairK`` with ``/clock`` remapped to ``/chairK/clock``, its frames
``chairK/odom`` and ``chairK/base_link``, its recorder keeping only the namespace's topics
and its own messages of the global ones (``epc_ros.graph.namespaces``). Lockstep holds per
member: each plant waits for its own chain only, so every member's figures are a solo run's.
The fleet's directory holds ``<member>/`` (the member's run directory, as ``epc-ros sim``
writes one), ``<member>.log`` (its tool's output) and ``fleet_summary.json``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from epc_ros.graph.namespaces import fleet_namespaces
from epc_ros.tools.child_processes import popen_tied

__all__ = ["member_name", "run_fleet"]

MEMBER_FIGURES = ("verdict", "outcome", "steps", "ticks", "distance_travelled_m",
                  "min_footprint_clearance_m", "fault_ticks", "wall_time_stepping_s",
                  "wall_time_s")
"""What the fleet's summary repeats of each member's summary.json."""


def member_name(namespace: str) -> str:
    """A member's directory and log name: ``/chair1`` -> ``chair1``."""
    return namespace.strip("/").replace("/", "_")


def run_fleet(scenario_file: Path, out_dir: Path, *, members: int,
              member_options: Sequence[str] = ()) -> dict:
    """Run ``members`` vehicles of one scenario at once in one ROS domain; the fleet summary.

    Args:
        scenario_file: the scenario every member runs.
        out_dir: the fleet's directory (created).
        members: how many (namespaces ``/chair1`` .. for a wheelchair, ``/scooter1`` .. for
            a Scooter).
        member_options: further ``epc-ros sim`` options for every member (``--composed``,
            ``--no-plot``, ``--realtime`` ...).

    Returns:
        ``{"verdict", "ros_domain_id", "wall_time_s", "members": {name: figures}}``; the
        verdict is ``pass`` only when every member's is.

    Raises:
        ValueError: ``members`` below 1.
    """
    from epc_ros.core.sim.scenario import load_scenario

    scenario = load_scenario(scenario_file)
    namespaces = fleet_namespaces(scenario.vehicle, members)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not os.environ.get("ROS_DOMAIN_ID"):
        # One domain for the whole fleet, held by this process; the members inherit it.
        from epc_ros.tools.ros_domain import claim_domain_id
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    processes: dict[str, subprocess.Popen] = {}
    try:
        for namespace in namespaces:
            name = member_name(namespace)
            argv = [sys.executable, "-P", "-m", "epc_ros.tools.cli", "sim", str(scenario_file),
                    "--namespace", namespace, "--out", str(out_dir / name), *member_options]
            with open(out_dir / f"{name}.log", "wb") as log:
                # SIGTERM if this tool dies: the member's own nodes are tied to it in turn
                # (its recorder then closes the bag).
                processes[name] = popen_tied(argv, stdout=log, stderr=subprocess.STDOUT,
                                             stdin=subprocess.DEVNULL,
                                             death_signal=signal.SIGTERM)
        codes = {name: process.wait() for name, process in processes.items()}
    finally:
        for process in processes.values():
            if process.poll() is None:
                process.terminate()
                process.wait()
    summary = {"scenario": scenario.name, "ros_domain_id": int(os.environ["ROS_DOMAIN_ID"]),
               "wall_time_s": time.monotonic() - started, "members": {}}
    failed = []
    for namespace in namespaces:
        name = member_name(namespace)
        try:
            member = json.loads((out_dir / name / "summary.json").read_text())
        except (OSError, ValueError):
            member = {"verdict": f"fail: no summary (exit code {codes[name]}, see "
                                 f"{out_dir / f'{name}.log'})"}
        figures = {key: member[key] for key in MEMBER_FIGURES if key in member}
        summary["members"][name] = {"namespace": namespace, "exit_code": codes[name], **figures}
        if member.get("verdict") != "pass" or codes[name] != 0:
            failed.append(name)
    summary["verdict"] = "pass" if not failed else "fail: " + ", ".join(failed)
    (out_dir / "fleet_summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary
