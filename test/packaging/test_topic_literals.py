"""No topic name is spelled outside epc_ros/graph/: everything else reads graph.names.

Every string literal (f-string pieces included) of every module under epc_ros/ except graph/
is compared with every topic name of epc_ros.graph.names, relative and resolved at the root.
core cannot import graph (graph imports core), so the names core still spells are listed
below, exactly: a new one fails, and so does one that has gone (shrink the list).
"""

from __future__ import annotations

import ast
import collections
from pathlib import Path

from epc_ros.graph import names

PACKAGE = Path(__file__).resolve().parents[2] / "epc_ros"
FRAMES = {"ODOM_FRAME", "BASE_FRAME", "FT_FRAME"}

CORE_SPELLINGS = {
    # the studio page's message kinds (a "joy" message from the browser), not a topic
    ("core/input/browser_input.py", "joy"): 1,
    # lockstep_chain_topics(): the plant's default graph_topics
    ("core/sim/scenario.py", "joy"): 1, ("core/sim/scenario.py", "user_intent"): 2,
    ("core/sim/scenario.py", "odom"): 3, ("core/sim/scenario.py", "cmd_vel"): 1,
    ("core/sim/scenario.py", "ft_sensor/wrench"): 1,
    ("core/sim/scenario.py", "steering_command"): 1,
    # TOPIC_KINDS and input_prefix's default
    ("core/sim/fault_injection.py", "joy"): 1,
    ("core/sim/fault_injection.py", "ft_sensor/wrench"): 1,
    ("core/sim/fault_injection.py", "odom"): 1,
    ("core/sim/fault_injection.py", "operator/handle_wrench"): 1,
    ("core/sim/fault_injection.py", "joint_states"): 1,
    ("core/sim/fault_injection.py", "sim/raw"): 1,
    # CLOCK_TOPIC and the recorded-only wrench
    ("core/playback/replay_schedule.py", "/clock"): 1,
    ("core/playback/replay_schedule.py", "operator/handle_wrench"): 1,
    # odom_frame_id defaults: the frame "odom", spelled as the topic is
    ("core/control/controller.py", "odom"): 1,
    ("core/control/driver_logic.py", "odom"): 1,
}
"""(module, literal): occurrences in core, which cannot read graph.names."""


def topic_spellings() -> dict[str, str]:
    """{literal: names constant} for every topic name, relative and resolved at the root."""
    spellings = {}
    for constant in names.__all__:
        value = getattr(names, constant)
        if isinstance(value, str) and constant not in FRAMES:
            spellings[value] = constant
            spellings[names.resolved(value)] = constant
    return spellings


def literals(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every string constant in a module, f-string pieces included."""
    tree = ast.parse(path.read_text(), filename=str(path))
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)]


def spelled_topics() -> collections.Counter:
    spellings = topic_spellings()
    found: collections.Counter = collections.Counter()
    for path in sorted(PACKAGE.rglob("*.py")):
        module = path.relative_to(PACKAGE).as_posix()
        if module.startswith("graph/"):
            continue
        for _line, text in literals(path):
            if text in spellings:
                found[(module, text)] += 1
    return found


def test_no_topic_name_is_spelled_outside_the_graph():
    found = spelled_topics()
    outside_core = {key: count for key, count in found.items()
                    if not key[0].startswith("core/")}
    assert not outside_core, (
        f"topic names spelled outside epc_ros/graph (use epc_ros.graph.names): {outside_core}")


def test_core_spells_exactly_the_listed_names():
    found = {key: count for key, count in spelled_topics().items()
             if key[0].startswith("core/")}
    assert found == CORE_SPELLINGS


def test_the_scan_sees_a_spelled_name(tmp_path):
    module = tmp_path / "m.py"
    module.write_text('TOPIC = "cmd_vel"\nOTHER = f"{NS}/epc/state"\n')
    spellings = topic_spellings()
    assert [text for _line, text in literals(module) if text in spellings] == [
        "cmd_vel", "/epc/state"]
