"""`epc-ros replay <bag> [--rate R] [--loop] ...`: play a bag like `ros2 bag play`.

Runs the replay node (``epc_ros/nodes/replay.py``, the same code as ``ros2 run epc_ros
replay``); each option is one of its parameters, so the two cannot behave differently.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["main", "ros_arguments"]

EXIT_STATUS_HELP = """exit status: 0 messages played; 1 nothing played (no message selected, or the
--wait-for subscribers did not match in time); 2 bad option or unreadable bag; 3 stopped
by a read error after some messages played"""


def build_parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog, description=__doc__.split("\n\n")[0], epilog=EXIT_STATUS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter)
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
                        help="pause S seconds after creating the publishers, before the wait "
                        "for subscribers (default 0.5)")
    parser.add_argument("--wait-timeout", type=float, default=5.0, metavar="S",
                        help="wait up to S seconds until every topic with a subscription in "
                        "the graph is matched by its publisher (default 5)")
    parser.add_argument("--wait-for", nargs="+", default=[], metavar="TOPIC[:N]",
                        help="also wait for N (default 1) subscribers of TOPIC; if they do not "
                        "match within --wait-timeout, nothing plays")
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
        "delay_s": float(options.delay), "wait.timeout_s": float(options.wait_timeout),
        "wait.for_topics": ",".join(options.wait_for),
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
