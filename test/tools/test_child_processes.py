"""No process a tool, benchmark or test starts outlives it (issue: orphaned nodes after a kill).

A parent starts children through ``popen_tied`` and is then killed by SIGTERM, SIGINT or
SIGKILL; every child is gone afterwards (waited for by PID through /proc, no sleeps). And no
code starts a process any other way.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from epc_ros.tools.child_processes import popen_tied

# Parents killed while their children sleep; each death is awaited in wall time.
pytestmark = pytest.mark.realtime

REPO = Path(__file__).resolve().parents[2]

PARENT = textwrap.dedent("""
    import signal, sys, time
    sys.path.insert(0, sys.argv[1])
    from epc_ros.tools.child_processes import popen_tied
    signal.signal(signal.SIGINT, signal.default_int_handler)  # as a tool run from a terminal
    children = [popen_tied([sys.executable, "-c", "import time; time.sleep(600)"],
                           death_signal=sig)
                for sig in (signal.SIGKILL, signal.SIGTERM)]
    print(" ".join(str(child.pid) for child in children), flush=True)
    time.sleep(600)
""")


def _gone(pid: int) -> bool:
    """True once ``pid`` no longer runs (a zombie waiting for init's reap counts as gone)."""
    try:
        status = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return True
    return status.rsplit(")", 1)[1].split()[0] == "Z"


def _wait_gone(pid: int, timeout_s: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while not _gone(pid):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("parent_signal", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_children_die_with_their_killed_parent(parent_signal):
    parent = popen_tied([sys.executable, "-c", PARENT, str(REPO)], stdout=subprocess.PIPE,
                        text=True)
    children: list[int] = []
    try:
        children = [int(pid) for pid in parent.stdout.readline().split()]
        assert len(children) == 2 and not any(_gone(pid) for pid in children)
        parent.send_signal(parent_signal)
        parent.wait(timeout=30)
        assert all(_wait_gone(pid) for pid in children), children
    finally:
        for pid in children:
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)
        if parent.poll() is None:
            parent.kill()
        parent.wait()


def test_a_child_started_after_its_parent_died_exits_at_once(monkeypatch):
    """The race between fork and the tie: a child whose parent is already gone must not run
    on (simulated by a parent pid that is not the child's parent)."""
    monkeypatch.setattr(os, "getpid", lambda: 1)   # read in the parent, compared in the child
    child = popen_tied([sys.executable, "-c", "import time; time.sleep(600)"])
    assert child.wait(timeout=30) == 1


def test_every_process_start_goes_through_popen_tied():
    started_elsewhere = []
    for root in ("epc_ros", "bench", "test", "tools"):
        for path in (REPO / root).rglob("*.py"):
            if path.name == "child_processes.py":
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"subprocess\.Popen\(|os\.fork\(|multiprocessing\.Process\(", line):
                    started_elsewhere.append(f"{path.relative_to(REPO)}:{number}")
    assert not started_elsewhere, started_elsewhere
