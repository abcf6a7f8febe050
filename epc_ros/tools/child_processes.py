"""Child processes that never outlive the process that started them.

Every node, recorder and helper process the tools, benchmarks and tests start goes through
:func:`popen_tied`: the child asks the kernel (Linux ``PR_SET_PDEATHSIG``) for a signal when
its parent dies, so a tool killed by SIGKILL (no handler runs) leaves no node behind. The
signal comes when the *thread* that started the child exits: start children from a thread
that lives as long as they should (every caller here starts them from its main thread).
Elsewhere than Linux the children are still started, in their own session, untied.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Sequence

__all__ = ["popen_tied"]

_PR_SET_PDEATHSIG = 1
# Loaded here, in the parent: a child between fork and exec should do as little as it can.
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def popen_tied(argv: Sequence[str], *, death_signal: signal.Signals = signal.SIGKILL,
               preexec: Callable[[], None] | None = None, **popen_kwargs) -> subprocess.Popen:
    """``subprocess.Popen(argv, start_new_session=True, ...)``, tied to this process.

    Args:
        argv: the command.
        death_signal: what the child gets when this process dies (SIGKILL: nothing can
            ignore it; a recorder asks for SIGTERM, on which it closes its bag).
        preexec: an extra function run in the child before exec (e.g. a resource limit).
        popen_kwargs: passed to ``subprocess.Popen`` (its own process group is always set,
            so a supervisor can signal the child and its children together).
    """
    parent_pid = os.getpid()

    def tie_to_parent() -> None:
        if _LIBC is not None:
            _LIBC.prctl(_PR_SET_PDEATHSIG, int(death_signal), 0, 0, 0)
            if os.getppid() != parent_pid:   # the parent died before the tie was made
                os._exit(1)
        if preexec is not None:
            preexec()

    return subprocess.Popen(list(argv), start_new_session=True, preexec_fn=tie_to_parent,
                            **popen_kwargs)
