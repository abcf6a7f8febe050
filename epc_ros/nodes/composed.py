"""Several epc_ros nodes in one process, as ROS composition runs them: one rclpy context, an
executor and a thread per node (``run_nodes``), every node still a separate node talking over
topics.

``python -m epc_ros.nodes.composed plant recorder controller ... --ros-args --params-file F``

Why: a lockstep graph run pays for seven interpreters importing rclpy (~1.2 s each on the
two-core project machine) and for a process wake-up per delivery of the chain; in one
process both go (``epc-ros sim --composed``). Separate processes stay what ``ros2 run``,
``ros2 launch`` and ``epc-ros sim`` use by default; composed runs give the same figures
(test/end_to_end/test_sim_scenarios.py). Remaps for one node take rcl's node prefix
(``-r controller:epc/path:=plan``); a params file's blocks are keyed by node name as usual.

The nodes are built in the order given and destroyed in the reverse order: give the plant
(the clock, whose end stops the process) and the recorder first, so the recorder closes its
bag after every node it records has gone, as ``epc-ros sim`` stops separate processes.
Exit status: the plant's (0 finished, 1 lockstep fault), 2 for a bad configuration or an
unknown node name.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

from rclpy.node import Node

from epc_ros.graph.nodes import SIM_NODES
from epc_ros.ros_io.node_main import DEFAULT_EXECUTOR, StopRequest, run_nodes

__all__ = ["COMPOSABLE_NODES", "main"]

COMPOSABLE_NODES = SIM_NODES
"""The nodes this process can hold: the simulated graph's."""


def _factories(names: list[str], stop: StopRequest,
               built: dict[str, Node]) -> tuple[list[Callable[[], Node]], list[str]]:
    """Each named node's factory, and its executor (the one its own process would spin)."""
    # Imported here: each node module imports its core (a second or so on this machine).
    from epc_ros.nodes.controller import ControllerNode
    from epc_ros.nodes.driver import DriverNode
    from epc_ros.nodes.input import InputNode
    from epc_ros.nodes.odometry import OdometryNode
    from epc_ros.nodes.operator import OperatorNode
    from epc_ros.nodes.plant import PlantNode
    from epc_ros.nodes.recorder import EXECUTOR as RECORDER_EXECUTOR
    from epc_ros.nodes.recorder import RecorderNode

    classes: dict[str, Callable[[], Node]] = {
        "plant": lambda: PlantNode(stop=stop), "recorder": RecorderNode,
        "controller": ControllerNode, "driver": DriverNode, "input": InputNode,
        "odometry": OdometryNode, "operator": OperatorNode}

    def factory(name: str) -> Callable[[], Node]:
        def build() -> Node:
            built[name] = classes[name]()
            return built[name]
        return build

    executors = [RECORDER_EXECUTOR if name == "recorder" else DEFAULT_EXECUTOR
                 for name in names]
    return [factory(name) for name in names], executors


def main(args: list[str] | None = None) -> int:
    """Run the named nodes until a stop is requested or the plant ends the run."""
    argv = list(sys.argv[1:] if args is None else args)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    names, ros_args = argv[:split], argv[split:]
    unknown = sorted(set(names) - set(COMPOSABLE_NODES))
    if not names or unknown or len(set(names)) != len(names):
        print(f"error: name each of {', '.join(COMPOSABLE_NODES)} at most once"
              + (f" (unknown: {', '.join(unknown)})" if unknown else ""), file=sys.stderr)
        return 2
    # The recorder's rule (nodes/recorder.py): a full file system must fail the write.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    stop = StopRequest()
    built: dict[str, Node] = {}
    try:
        factories, executors = _factories(names, stop, built)
        status = run_nodes(factories, ["composed", *ros_args], stop=stop, executor=executors)
    except OSError as err:  # an unreadable scenario (bad values: run_nodes reports them)
        print(f"error: {err}", file=sys.stderr, flush=True)
        return 2
    plant = built.get("plant")
    plant_code = getattr(plant, "exit_code", 0)
    return plant_code if plant_code else status


if __name__ == "__main__":
    sys.exit(main())
