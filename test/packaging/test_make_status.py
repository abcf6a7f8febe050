"""`make test` fails when any of its parts fails, whichever part it is and whatever ran first."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

# Two stand-in parts, added beside the real Makefile with a second -f: the recipe under test
# (`test-parts`) is the real one, only TEST_PARTS names these instead of test-realtime/test-np126.
STAND_IN_PARTS = """
part-green:
\t@echo green part ran
part-red:
\t@echo red part ran; exit 3
"""


@pytest.fixture()
def stand_in_makefile(tmp_path):
    path = tmp_path / "parts.mk"
    path.write_text(STAND_IN_PARTS)
    return path


def make_test_parts(stand_in_makefile, parts: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "--no-print-directory", "-f", str(REPO / "Makefile"),
         "-f", str(stand_in_makefile), "test-parts", f"TEST_PARTS={parts}"],
        cwd=REPO, capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
@pytest.mark.parametrize("parts", [
    "part-green part-red",   # the bug this guards: a red part after a green one passed
    "part-red part-green",
    "part-red part-red",
])
def test_any_red_part_fails_make_test(stand_in_makefile, parts):
    result = make_test_parts(stand_in_makefile, parts)
    assert result.returncode != 0, result.stdout + result.stderr
    # Every part ran, the failing one named.
    assert result.stdout.count("part ran") == len(parts.split()), result.stdout
    assert "FAILED part" in result.stderr and "part-red" in result.stderr, result.stderr


@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_all_green_parts_pass(stand_in_makefile):
    result = make_test_parts(stand_in_makefile, "part-green part-green")
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count("green part ran") == 2


def test_make_test_runs_every_real_part_through_test_parts():
    makefile = (REPO / "Makefile").read_text()
    assert "TEST_PARTS := test-realtime test-np126" in makefile
    recipe = makefile.split("\ntest: setup\n", 1)[1].split("\n\n", 1)[0]
    # The main part beside the other parts, which run one after the other.
    assert "run_beside.sh" in recipe and "test-main" in recipe and "test-parts" in recipe


@pytest.mark.parametrize(("background", "foreground", "failed"), [
    ("echo bg ran", "echo fg ran", None),
    ("echo bg ran; exit 4", "echo fg ran", "bg"),   # the background's failure is not lost
    ("echo bg ran", "echo fg ran; exit 3", "fg"),
])
def test_a_part_run_beside_another_fails_make_test_and_shows_its_output(
        background, foreground, failed):
    result = subprocess.run(["bash", str(REPO / "tools" / "run_beside.sh"), background,
                             foreground], capture_output=True, text=True, timeout=60)
    assert "bg ran" in result.stdout and "fg ran" in result.stdout, result.stdout
    # The foreground's output comes as it runs, the background's after it.
    assert result.stdout.index("fg ran") < result.stdout.index("bg ran")
    if failed is None:
        assert result.returncode == 0, result.stderr
    else:
        assert result.returncode == 1
        assert "FAILED part" in result.stderr and f"echo {failed} ran" in result.stderr


def test_every_epc_ros_command_a_make_target_runs_exists():
    # `make scenarios` once called a subcommand a merge had dropped from the CLI.
    import re

    from epc_ros.tools.cli import SUBCOMMANDS

    makefile = (Path(__file__).resolve().parents[2] / "Makefile").read_text()
    called = set(re.findall(r"/bin/epc-ros ([a-z][a-z-]*)", makefile))
    assert {"sim", "study", "faults", "scenarios"} <= called
    assert called <= set(SUBCOMMANDS), called - set(SUBCOMMANDS)


def test_a_stopped_run_beside_stops_the_background_part_with_its_children(tmp_path):
    """SIGTERM to run_beside.sh (a CI timeout) reaches both parts' whole process groups: no
    pytest worker is left running."""
    import os
    import signal
    import time

    pid_files = [tmp_path / "background.pid", tmp_path / "foreground.pid"]
    parts = [f"sleep 600 & echo $! > {pid_file}; wait" for pid_file in pid_files]
    from epc_ros.tools.child_processes import popen_tied

    script = popen_tied(["bash", str(REPO / "tools" / "run_beside.sh"), *parts],
                        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for _ in range(1500):
            if all(p.is_file() and p.read_text().strip() for p in pid_files):
                break
            time.sleep(0.02)
        children = [int(p.read_text()) for p in pid_files]
        script.send_signal(signal.SIGTERM)
        assert script.wait(timeout=30) == 130
        for child in children:
            for _ in range(500):  # gone once killed and reaped by its shell
                try:
                    os.kill(child, 0)
                except ProcessLookupError:
                    break
                time.sleep(0.02)
            else:
                pytest.fail(f"a part's child {child} survived the stop")
    finally:
        if script.poll() is None:
            script.kill()


def test_the_numpy_126_rerun_leaves_out_only_the_long_closed_loop_runs():
    """test-np126 deselects the `long_closed_loop` tests (issue 21: they would double the
    suite's CPU); the wheelchair's proof of the designed linear dynamics and most of test/core
    still run under numpy 1.26."""
    import re
    import sys

    makefile = (REPO / "Makefile").read_text()
    selection = makefile.split("\nNP126_SELECTION := ", 1)[1].split("\n", 1)[0]
    assert selection == '-m "not long_closed_loop"'
    # One collection (the suite's CPU: issue 21): the selected tests' ids, then a line like
    # "1340/1418 tests collected (78 deselected) in 9.1s".
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
         "-m", "not long_closed_loop", "test/core"],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    counts = re.search(r"(\d+)/(\d+) tests collected \((\d+) deselected\)", result.stdout)
    assert counts, result.stdout[-500:]
    selected, total, left_out = (int(value) for value in counts.groups())
    assert selected + left_out == total
    assert 0 < left_out < 0.1 * total, (left_out, total)
    assert any("::test_wheelchair_guided_is_the_designed_linear_system[" in line
               for line in result.stdout.splitlines())
