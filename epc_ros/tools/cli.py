"""The `epc-ros` command: one table of subcommands, each imported only when it runs."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Callable
from typing import NamedTuple


class Subcommand(NamedTuple):
    """Where a subcommand lives ("module:function", called with its argv) and its one-line help."""

    target: str
    help: str


# The one registry of subcommands. Each target is `main(argv: list[str], prog: str) -> int` in its
# own module, imported only when chosen: `epc-ros --help` stays fast and a missing optional
# dependency of one tool never breaks another.
SUBCOMMANDS: dict[str, Subcommand] = {
    "msgs-package": Subcommand(
        "epc_ros.tools.msgs_package:main",
        "write the epc_ros_msgs interface package (from msg_defs/) into a directory",
    ),
    "docs": Subcommand(
        "epc_ros.tools.docs:main",
        "regenerate README's node parameter tables from the parameter schemas",
    ),
    "sim": Subcommand(
        "epc_ros.tools.sim:main",
        "run a scenario as a graph of node processes, record it, summarize and plot it",
    ),
    "studio": Subcommand(
        "epc_ros.tools.studio:main",
        "drive the realtime simulated graph live from a browser page (localhost)",
    ),
    "bag": Subcommand("epc_ros.tools.bag_tools:main", "bag info / bag repair (after a crash)"),
    "replay": Subcommand("epc_ros.tools.replay:main",
                         "play a bag like `ros2 bag play` (or only its device topics, into a "
                         "live graph)"),
    "rerun": Subcommand("epc_ros.tools.rerun:main",
                        "re-run the controller offline on a bag's inputs (changed parameters: "
                        "--set), write a new bag"),
    "compare": Subcommand("epc_ros.tools.compare:main",
                          "side-by-side metrics of several runs (Markdown) and an overlay plot"),
    "report": Subcommand("epc_ros.tools.report:main",
                         "thesis ch. 6 analyses of a bag or a set of trials: tables and plots"),
    "study": Subcommand("epc_ros.tools.study:main",
                        "simulate a group of subjects doing the thesis ch. 6 experiments "
                        "(in process); their figures, tests and the power table"),
    "faults": Subcommand("epc_ros.tools.faults:main",
                         "inject faults into the running graph; stop times and recorder losses "
                         "(README Safety figures)"),
    "scenarios": Subcommand("epc_ros.tools.scenarios:main",
                            "run every bundled scenario once (lockstep): verdicts and peak "
                            "decelerations into scenarios/results.{md,json}"),
    "learn-path": Subcommand("epc_ros.tools.learn_path:main",
                             "turn the trajectory driven in a bag into a guiding path YAML"),
    "identify": Subcommand("epc_ros.tools.identify:main",
                           "fit a wheelchair run's closed loop y'' = -a y - b y' against "
                           "the design, its drive (gain, lag, acceleration limit) and, with "
                           "--pose-topic, its wheel radius ratio and track width"),
}


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser: a subcommand name and the arguments handed on to it."""
    parser = argparse.ArgumentParser(
        prog="epc-ros",
        description="The epc_ros project's tools. `epc-ros <command> --help` for a command.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="<command>", required=True)
    for name, subcommand in SUBCOMMANDS.items():
        subparsers.add_parser(name, help=subcommand.help, add_help=False)
    return parser


def load(target: str) -> Callable[..., int]:
    """Import "module:function" and return the function."""
    module_name, _, function_name = target.partition(":")
    return getattr(importlib.import_module(module_name), function_name)


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns its exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv or argv[0] not in SUBCOMMANDS:
        build_parser().parse_args(argv)  # prints help or the usage error, and exits
        return 2
    name, arguments = argv[0], argv[1:]
    target = SUBCOMMANDS[name].target
    try:
        function = load(target)
    except ImportError as err:
        print(f"epc-ros {name}: cannot load {target}: {err}", file=sys.stderr)
        return 2
    return int(function(arguments, prog=f"epc-ros {name}") or 0)


if __name__ == "__main__":
    sys.exit(main())
