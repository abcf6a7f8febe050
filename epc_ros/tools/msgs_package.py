"""`epc-ros msgs-package DIR`: write the epc_ros_msgs interface package made from msg_defs/."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from epc_ros.interfaces import (
    MsgDefsNotFoundError,
    epc_ros_msgs_package,
    tf2_msgs_package,
    write_interface_package,
)


def main(argv: list[str], prog: str = "epc-ros msgs-package") -> int:
    """Write `epc_ros_msgs` (with --tf2-msgs: the TFMessage-only `tf2_msgs`) into a directory."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Write the ROS interface package epc_ros_msgs (package.xml, CMakeLists.txt, "
        "msg/*.msg from msg_defs/) into DIR, e.g. ~/ws/src/epc_ros_msgs, for colcon to build.",
    )
    parser.add_argument("directory", type=Path, help="package directory to write (created)")
    parser.add_argument(
        "--msg-defs", type=Path, default=None,
        help="msg_defs directory to read (default: the source tree or the installed share/)",
    )
    parser.add_argument(
        "--tf2-msgs", action="store_true",
        help="write the TFMessage-only tf2_msgs package instead (for hosts without tf2_msgs)",
    )
    args = parser.parse_args(argv)
    try:
        package = tf2_msgs_package() if args.tf2_msgs else epc_ros_msgs_package(args.msg_defs)
    except MsgDefsNotFoundError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 1
    if not package.messages:
        print(f"{prog}: no .msg files found", file=sys.stderr)
        return 1
    root = write_interface_package(package, args.directory)
    names = ", ".join(name for name, _ in package.messages)
    print(f"wrote {package.name} ({names}) to {root}")
    return 0
