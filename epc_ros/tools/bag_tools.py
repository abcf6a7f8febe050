"""`epc-ros bag info <bag>` and `epc-ros bag repair <bag>` (no rclpy)."""

from __future__ import annotations

import argparse
import sys

from epc_ros.bag.conversion import ConversionError
from epc_ros.bag.reader import BagReader, BagReadError, repair
from epc_ros.core.units import NS_PER_S

__all__ = ["definition_differences", "info", "main", "repair_command", "seconds"]



def seconds(time_ns: int) -> str:
    """Integer nanoseconds as exact decimal seconds ('1700000000.000000001'), no float."""
    whole, fraction = divmod(int(time_ns), NS_PER_S)
    return f"{whole}.{fraction:09d}"


def info(bag: str) -> int:
    """Print files, times (exact integer ns), message counts and types per topic; 1 if
    unreadable (one line on stderr)."""
    try:
        with BagReader(bag) as reader:
            print(f"bag:       {reader.path}")
            print(f'files:     {", ".join(p.name for p in reader.files)}')
            print(f"duration:  {reader.duration_ns} ns ({seconds(reader.duration_ns)} s)")
            if reader.message_count:
                print(f"start:     {reader.start_ns} ns ({seconds(reader.start_ns)} s)")
                print(f"end:       {reader.end_ns} ns ({seconds(reader.end_ns)} s)")
            print(f"messages:  {reader.message_count}")
            topics = sorted(reader.topics.values(), key=lambda t: t.name)
            width = max((len(t.name) for t in topics), default=5)
            print(f"topics:    {len(topics)}")
            for topic in topics:
                qos = topic.offered_qos_profiles[0] if topic.offered_qos_profiles else None
                offered = (f"{qos.reliability.name.lower()}, {qos.durability.name.lower()}"
                           if qos else "qos unknown")
                print(f"  {topic.name:<{width}}  {topic.message_count:>9}  {topic.msgtype}"
                      f"  ({offered})")
            for msgtype in sorted(reader.types_differing_from_installed):
                print(f"definition: {msgtype} differs from the installed one "
                      f"({definition_differences(reader, msgtype)}); decoded with the bag's")
            for damage in reader.damage:
                print(f"DAMAGED: {damage} (epc-ros bag repair {bag})", file=sys.stderr)
    except (BagReadError, OSError) as err:
        print(f"epc-ros bag info: {err}", file=sys.stderr)
        return 1
    return 0


def definition_differences(reader: BagReader, msgtype: str) -> str:
    """What differs between the bag's and the installed `msgtype`, e.g. 'variance: only
    installed'."""
    try:
        return "; ".join(reader.converter(msgtype).differences)
    except ConversionError:
        return "not installed"


def repair_command(bag: str, *, keep_original: bool = False) -> int:
    """Repair a bag and print what was recovered; 1 if nothing could be."""
    try:
        report = repair(bag, keep_original=keep_original)
    except (BagReadError, OSError) as err:
        print(f"epc-ros bag repair: {err}", file=sys.stderr)
        return 1
    for file in report.files:
        if file.rewritten:
            print(f"{file.path.name}: rewritten, {file.message_count} messages recovered "
                  f"({file.damage})")
        else:
            print(f"{file.path.name}: intact, {file.message_count} messages")
    print(f"{report.message_count} messages in the bag, {report.recovered_count} recovered"
          + (f"; wrote {report.metadata_path}" if report.metadata_path else ""))
    return 0


def main(argv: list[str] | None = None, prog: str = "epc-ros bag") -> int:
    """Entry point of the `bag` subcommand."""
    parser = argparse.ArgumentParser(prog=prog, description="Inspect and repair bags.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="<command>")
    info_parser = commands.add_parser("info", help="topics, counts, types and duration")
    info_parser.add_argument("bag", help="bag directory, .mcap or .db3 file")
    repair_parser = commands.add_parser(
        "repair", help="re-index a bag after a crash and regenerate metadata.yaml")
    repair_parser.add_argument("bag", help="bag directory or .mcap file")
    repair_parser.add_argument("--keep-original", action="store_true",
                               help="keep each rewritten file as <file>.orig")
    arguments = parser.parse_args(argv)
    if arguments.command == "info":
        return info(arguments.bag)
    return repair_command(arguments.bag, keep_original=arguments.keep_original)


if __name__ == "__main__":
    sys.exit(main())
