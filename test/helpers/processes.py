"""Start node processes as a user would, stop them with a signal, and always reap them by PID.

Each process gets its own session and process group (so a signal to the test runner never hits
it, and SIGKILL of the group takes its children too); output goes to a log file the failure
message quotes. `stop()` sends one signal, waits, and falls back to SIGKILL of the group, so no
test leaves a process behind even when a node ignores SIGTERM.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

from epc_ros.tools.child_processes import popen_tied

__all__ = ["NodeProcess", "StopResult", "kill_all"]

_live: dict[int, NodeProcess] = {}
_log_dir: Path | None = None
"""Where logs without a given path go: one directory per test process, removed at its exit."""


def _default_log_path() -> Path:
    global _log_dir
    if _log_dir is None:
        _log_dir = Path(tempfile.mkdtemp(prefix="epc_ros_node_logs_"))
        atexit.register(shutil.rmtree, _log_dir, ignore_errors=True)
    handle, name = tempfile.mkstemp(prefix="node_", suffix=".log", dir=_log_dir)
    os.close(handle)
    return Path(name)


class StopResult:
    """How a stop went: signal sent, seconds until exit, exit code, whether SIGKILL was needed."""

    def __init__(self, sent: int, elapsed_s: float, returncode: int | None, killed: bool):
        self.sent = sent
        self.elapsed_s = elapsed_s
        self.returncode = returncode
        self.killed = killed

    def __repr__(self) -> str:
        return (f"StopResult({signal.Signals(self.sent).name}, elapsed_s={self.elapsed_s:.3f}, "
                f"returncode={self.returncode}, killed={self.killed})")


class NodeProcess:
    """One subprocess (a node executable, a launch of tools) with reliable teardown.

    Use as a context manager: `with NodeProcess([exe, '--ros-args', ...]) as node: ...`.
    """

    def __init__(
        self,
        argv: Sequence[str],
        *,
        env: Mapping[str, str] | None = None,
        cwd: os.PathLike | None = None,
        sigint_ignored: bool = False,
        log_path: os.PathLike | None = None,
    ) -> None:
        """Describe the process; `sigint_ignored` starts it as a background shell job would."""
        self.argv: list[str] = [str(a) for a in argv]
        self.env = dict(os.environ if env is None else env)
        self.cwd = cwd
        self.sigint_ignored = sigint_ignored
        self.log_path = Path(log_path) if log_path is not None else _default_log_path()
        self.process: subprocess.Popen | None = None

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> NodeProcess:
        """Start the process in a new session (own process group)."""
        log = open(self.log_path, "wb")  # noqa: SIM115 - handed to the child, closed below
        try:
            # Tied to this test process: a killed pytest leaves no node running.
            self.process = popen_tied(
                self.argv, env=self.env, cwd=self.cwd, stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT,
                preexec=_ignore_sigint if self.sigint_ignored else None,
            )
        finally:
            log.close()
        _live[self.process.pid] = self
        return self

    @property
    def pid(self) -> int:
        """The child's PID (also its process group id)."""
        assert self.process is not None, "not started"
        return self.process.pid

    def is_running(self) -> bool:
        """Whether the child has not exited yet."""
        return self.process is not None and self.process.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout_s: float = 2.0) -> StopResult:
        """Send `sig` to the child, wait up to `timeout_s`, then SIGKILL the group; reap by PID."""
        assert self.process is not None, "not started"
        start = time.monotonic()
        if self.process.poll() is None:
            try:
                os.kill(self.process.pid, sig)
            except ProcessLookupError:
                pass
        killed = False
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            killed = True
        elapsed_s = time.monotonic() - start
        self._kill_group()
        return StopResult(sig, elapsed_s, self.process.returncode, killed)

    def _kill_group(self) -> None:
        assert self.process is not None
        for target in (lambda: os.killpg(self.process.pid, signal.SIGKILL),
                       lambda: self.process.kill()):
            try:
                target()
            except (ProcessLookupError, PermissionError):
                pass
        try:
            self.process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a zombie we cannot reap
            pass
        _live.pop(self.process.pid, None)

    def output(self) -> str:
        """Everything the child printed so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def __enter__(self) -> NodeProcess:
        return self.start() if self.process is None else self

    def __exit__(self, *_exc: object) -> None:
        if self.process is not None:
            if self.process.poll() is None:
                self.stop(signal.SIGTERM, timeout_s=2.0)
            else:
                self._kill_group()


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def kill_all() -> None:
    """SIGKILL and reap every process this helper started that is still alive."""
    for node in list(_live.values()):
        node._kill_group()


atexit.register(kill_all)
