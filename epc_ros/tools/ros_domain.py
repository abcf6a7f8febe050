"""Pick a ROS_DOMAIN_ID that no other concurrent run on this machine holds (stdlib only).

Used by the test suite (one domain per pytest run) and by `epc-ros sim` when no
ROS_DOMAIN_ID is set, so that two simulations on one machine never talk to each other.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

# 0-101: higher IDs collide with the ephemeral port range under Fast DDS (port = 7400 + 250 * id).
DOMAIN_ID_COUNT = 102
LOCK_DIR = Path(tempfile.gettempdir()) / "epc_ros_test_domains"  # shared by tests and sims

_held: list[int] = []  # lock file descriptors held for the life of the process


def claim_domain_id(preferred: int | None = None) -> int:
    """Lock and return a free domain id, starting from `preferred` (default: pid-derived).

    EPC_ROS_TEST_DOMAIN_ID forces one (no lock). The lock (flock on a file per id) is released
    by the kernel when this process ends, so a crashed run never leaks a domain.
    """
    forced = os.environ.get("EPC_ROS_TEST_DOMAIN_ID")
    if forced:
        return int(forced)
    start = (os.getpid() if preferred is None else preferred) % DOMAIN_ID_COUNT
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for offset in range(DOMAIN_ID_COUNT):
        domain_id = (start + offset) % DOMAIN_ID_COUNT
        fd = os.open(LOCK_DIR / f"{domain_id}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held.append(fd)
        return domain_id
    raise RuntimeError(f"all {DOMAIN_ID_COUNT} ROS domain ids are held by other runs")
