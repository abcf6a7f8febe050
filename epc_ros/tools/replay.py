"""`epc-ros replay <bag> [--rate R] [--loop] ...`: play a bag like `ros2 bag play`.

Runs the replay node (``epc_ros/nodes/replay.py``, the same code as ``ros2 run epc_ros
replay``); each option is one of its parameters, so the two cannot behave differently.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "ros_arguments"]


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="bag directory (MCAP or sqlite3) or a bare .mcap file")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (default 1)")
    parser.add_argument("--loop", action="store_true", help="play again and again")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of bag time")
    parser.add_argument("--duration", type=float, default=0.0, metavar="D",
                        help="play only D seconds of bag time (0: to the end)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC",
                        help="play only these topics (absolute names as recorded)")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="TOPIC",
                        help="never play these topics")
    parser.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO",
                        help="publish recorded topic FROM as TO")
    parser.add_argument("--clock", action=argparse.BooleanOptionalAction, default=True,
                        help="publish /clock from the bag time (default: on)")
    parser.add_argument("--clock-rate", type=float, default=100.0, metavar="HZ",
                        help="/clock rate between messages (default 100 Hz)")
    parser.add_argument("--into-graph", action="store_true",
                        help="play only device topics (Joy, WrenchStamped, JointState) and "
                        "/clock, for live input/odometry/controller nodes")
    parser.add_argument("--delay", type=float, default=0.5, metavar="S",
                        help="wait S seconds for subscribers to connect before playing")
    return parser


def _text(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def ros_arguments(options: argparse.Namespace) -> list[str]:
    """The options as the replay node's ``--ros-args -p name:=value`` list."""
    values = {
        "bag": options.bag, "rate": float(options.rate), "loop": options.loop,
        "start_offset_s": float(options.start_offset), "duration_s": float(options.duration),
        "topics": ",".join(options.topics), "exclude_topics": ",".join(options.exclude),
        "remap": ",".join(options.remap), "clock": options.clock,
        "clock_rate_hz": float(options.clock_rate), "into_graph": options.into_graph,
        "delay_s": float(options.delay),
    }
    arguments = ["--ros-args"]
    for name, value in values.items():
        if isinstance(value, str) and value == "":
            continue  # an empty string parameter is its default; rcl rejects `name:=`
        arguments += ["-p", f"{name}:={_text(value)}"]
    return arguments


def main(argv: list[str], prog: str = "epc-ros replay") -> int:
    options = build_parser(prog).parse_args(argv)
    from epc_ros.nodes.replay import main as replay_main

    return replay_main(["epc-ros-replay", *ros_arguments(options)])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
