"""`epc-ros studio [--vehicle wheelchair|scooter] [--port N]`: drive the simulated graph live
from a browser page.

Starts its own realtime simulated graph: the nodes of ``epc-ros sim --realtime`` (recorder
included) without the scripted ``operator``, the plant open-ended (no scenario duration;
resets accepted), plus the ``studio`` node, which serves the page on ``--host`` (127.0.0.1)
and bridges it to the graph over a WebSocket. Prints the page's URL with its session token,
then runs until Ctrl-C (or a node ends), and stops every node as ``epc-ros sim`` does. The
world is ``config/studio/<vehicle>.yaml`` (``--scenario`` for another file); rates and
timeouts are the fault campaign's (50 Hz, 0.5 s). It refuses to start in a ROS domain where
nodes already run: it only ever drives a graph it started.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

import yaml

from epc_ros.graph.nodes import STUDIO_NODES, flat_parameters, params_file_key
from epc_ros.tools.sim import (
    GraphProcesses,
    _nest,
    graph_environment,
    node_parameters,
    share_directory,
    wait_for_graph,
)

__all__ = ["main", "studio_parameters", "studio_scenario", "StudioGraph", "URL_TIMEOUT_S"]

URL_TIMEOUT_S = 60.0
DISCOVERY_WAIT_S = 1.5
"""How long the tool looks for other nodes in its domain before starting (DDS discovery on
localhost answers within a fraction of this)."""


def studio_scenario(vehicle: str) -> Path:
    """The studio's world for ``vehicle``: config/studio/<vehicle>.yaml."""
    path = share_directory() / "config" / "studio" / f"{vehicle}.yaml"
    if not path.is_file():
        raise SystemExit(f"no studio world for {vehicle!r}: {path} is missing")
    return path


def studio_parameters(scenario_file: Path, run_dir: Path, *, host: str, port: int) -> dict:
    """The params file of the studio's graph: the realtime sim's, the operator replaced by
    the studio node, the plant open-ended."""
    from epc_ros.core.sim.scenario import load_scenario

    scenario = load_scenario(scenario_file)
    document = node_parameters(scenario, scenario_file, run_dir, realtime=True)
    document.pop("operator", None)
    vehicle = getattr(scenario.vehicle, "value", scenario.vehicle)
    plant = document["plant"]["ros__parameters"]
    plant.update(open_ended=True, exit_when_done=False)
    document["studio"] = {"ros__parameters": {
        "use_sim_time": True, "vehicle": vehicle, "host": host, "port": port,
        "url_file": str(run_dir / "logs" / "studio_url.txt"),
        "setup_dir": str(run_dir / "setups"),
        "runs_dir": str(run_dir / "runs"),
        **flat_parameters(scenario.parameters.get("studio", {}))}}
    return document


class StudioGraph:
    """The studio's node processes: started, watched, always stopped."""

    def __init__(self, scenario_file: Path, run_dir: Path, *, host: str = "127.0.0.1",
                 port: int = 8765) -> None:
        self.scenario_file = scenario_file
        self.run_dir = run_dir
        self.host, self.port = host, port
        self.url = ""
        self.graph: GraphProcesses | None = None

    def start(self) -> str:
        """Start every node; the page's URL once the studio serves it.

        Raises:
            RuntimeError: nodes already run in the domain, or the graph did not come up.
        """
        from epc_ros.core.files.path_files import path_to_yaml
        from epc_ros.core.sim.scenario import load_scenario

        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        if not os.environ.get("ROS_DOMAIN_ID"):
            from epc_ros.tools.ros_domain import claim_domain_id
            os.environ["ROS_DOMAIN_ID"] = str(claim_domain_id())
        present = other_nodes(DISCOVERY_WAIT_S)
        if present:
            raise RuntimeError(
                f"ROS domain {os.environ['ROS_DOMAIN_ID']} already has nodes "
                f"({', '.join(present)}): the studio drives only a graph it starts (unset "
                "ROS_DOMAIN_ID or pick a free one)")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "path.yaml").write_text(path_to_yaml(load_scenario(
            self.scenario_file).path))
        document = studio_parameters(self.scenario_file, self.run_dir, host=self.host,
                                     port=self.port)
        params_file = self.run_dir / "params.yaml"
        params_file.write_text(yaml.safe_dump(
            {params_file_key(name): {"ros__parameters": _nest(section["ros__parameters"])}
             for name, section in document.items()}, sort_keys=False))
        url_file = Path(document["studio"]["ros__parameters"]["url_file"])
        url_file.unlink(missing_ok=True)
        self.graph = GraphProcesses(self.run_dir, params_file,
                                    graph_environment(self.run_dir, realtime=True))
        for name in STUDIO_NODES:
            self.graph.start(name)
        missing = wait_for_graph(list(STUDIO_NODES), timeout_s=30.0)
        dead = self.graph.dead()
        if missing or dead:
            raise RuntimeError(f"nodes did not come up: {sorted(set(missing) | set(dead))} "
                               f"(see {self.run_dir / 'logs'})")
        deadline = time.monotonic() + URL_TIMEOUT_S
        while not url_file.is_file():
            if time.monotonic() > deadline or self.graph.dead():
                raise RuntimeError(f"the studio did not serve its page (see "
                                   f"{self.run_dir / 'logs' / 'studio.log'})")
            time.sleep(0.05)
        self.url = url_file.read_text().strip()
        return self.url

    def dead(self) -> list[str]:
        """The nodes that have ended."""
        return self.graph.dead() if self.graph else []

    def stop(self) -> dict[str, int | None]:
        """Stop every node (the recorder and the plant last, as `epc-ros sim` does)."""
        if self.graph is None:
            return {}
        others = [n for n in self.graph.processes if n not in ("recorder", "plant")]
        codes = self.graph.stop(others)
        for name in ("plant", "recorder"):
            if name in self.graph.processes:
                codes.update(self.graph.stop([name]))
        return codes


def other_nodes(wait_s: float) -> list[str]:
    """Nodes already on this ROS domain (looked for during ``wait_s``)."""
    import rclpy
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = Node("epc_ros_studio_probe", context=context)
        deadline = time.monotonic() + wait_s
        found: set[str] = set()
        while time.monotonic() < deadline and not found:
            found = {name for name, _ in probe.get_node_names_and_namespaces()
                     if name != "epc_ros_studio_probe"}
            time.sleep(0.1)
        probe.destroy_node()
        return sorted(found)
    finally:
        context.try_shutdown()


def main(argv: list[str], prog: str = "epc-ros studio") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--vehicle", choices=("wheelchair", "scooter"), default="wheelchair")
    parser.add_argument("--port", type=int, default=8765, help="TCP port (0: any free one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default: loopback only)")
    parser.add_argument("--scenario", type=Path, help="world YAML (default: "
                        "config/studio/<vehicle>.yaml)")
    parser.add_argument("--out", type=Path, help="run directory (default: runs/studio-<time>)")
    options = parser.parse_args(argv)
    if not 0 <= options.port <= 65535:
        parser.error(f"--port must be 0..65535, got {options.port}")
    scenario_file = (options.scenario.resolve() if options.scenario
                     else studio_scenario(options.vehicle))
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    run_dir = (options.out or Path("runs") / f"studio-{options.vehicle}-{stamp}").resolve()
    studio = StudioGraph(scenario_file, run_dir, host=options.host, port=options.port)

    def on_terminate(signal_number, _frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_terminate)
    signal.signal(signal.SIGTERM, on_terminate)
    status = 0
    try:
        url = studio.start()
        print(f"epc-ros studio: open {url}", flush=True)
        print(f"epc-ros studio: run directory {run_dir}; Ctrl-C stops", flush=True)
        while True:
            dead = studio.dead()
            if dead:
                print(f"{prog}: node(s) ended: {', '.join(dead)} (see {run_dir / 'logs'})",
                      file=sys.stderr)
                status = 1
                break
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    except RuntimeError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        status = 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        studio.stop()
    return status
