"""Two hosts on one machine: two network namespaces joined by a veth pair (root only).

Each side has only its loopback and its end of the link, so DDS between the two can only go
over the link, whose byte counters then say how much did.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import subprocess
from collections.abc import Iterator

import pytest

__all__ = ["VethLink", "link_missing", "require_link", "veth_link"]

SUBNET_PREFIX = "10.231.7."
"""The link's /30 (private; seen only inside the two namespaces)."""


@dataclasses.dataclass(frozen=True)
class VethLink:
    """The two sides: network namespace, veth end and address of each."""

    namespaces: tuple[str, str]
    devices: tuple[str, str]
    addresses: tuple[str, str]

    def prefix(self, side: int) -> list[str]:
        """The command that runs a program on ``side`` (0 or 1)."""
        return ["ip", "netns", "exec", self.namespaces[side]]

    def bytes_carried(self) -> int:
        """Bytes the link has carried in both directions (side 0's received + sent: every
        frame crosses its one end once)."""
        shown = subprocess.run(
            ["ip", "-j", "-s", "-n", self.namespaces[0], "link", "show", "dev",
             self.devices[0]], capture_output=True, text=True, check=True).stdout
        counters = json.loads(shown)[0]["stats64"]
        return int(counters["rx"]["bytes"]) + int(counters["tx"]["bytes"])


def _ip(*arguments: str) -> None:
    subprocess.run(["ip", *arguments], check=True, capture_output=True, text=True)


def link_missing() -> str | None:
    """Why two network namespaces cannot be made here (None: they can)."""
    if os.geteuid() != 0:
        return "two hosts need root (network namespaces and a veth pair)"
    if shutil.which("ip") is None:
        return "two hosts need iproute2's `ip`"
    return None


def require_link() -> None:
    """Skip (or, under CI=true, fail) where network namespaces cannot be made."""
    reason = link_missing()
    if reason is None:
        return
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


@contextlib.contextmanager
def veth_link(tag: str) -> Iterator[VethLink]:
    """Two network namespaces ``epc_<tag><pid>_{a,b}`` joined by a veth pair, each end up with
    an address of :data:`SUBNET_PREFIX`, loopback up; both deleted afterwards (the veth goes
    with them)."""
    pid = os.getpid()
    link = VethLink(namespaces=(f"epc_{tag}{pid}_a", f"epc_{tag}{pid}_b"),
                    # Interface names: at most 15 characters.
                    devices=(f"epv{pid % 1000000}a", f"epv{pid % 1000000}b"),
                    addresses=(SUBNET_PREFIX + "1", SUBNET_PREFIX + "2"))
    created: list[str] = []
    try:
        for namespace in link.namespaces:
            _ip("netns", "add", namespace)
            created.append(namespace)
        _ip("link", "add", link.devices[0], "type", "veth", "peer", "name", link.devices[1])
        for namespace, device, address in zip(link.namespaces, link.devices, link.addresses):
            _ip("link", "set", device, "netns", namespace)
            _ip("-n", namespace, "addr", "add", f"{address}/30", "dev", device)
            _ip("-n", namespace, "link", "set", "lo", "up")
            _ip("-n", namespace, "link", "set", device, "up")
        yield link
    finally:
        for namespace in created:
            subprocess.run(["ip", "netns", "del", namespace], check=False, capture_output=True)
        # A veth never moved into its namespace would outlive them.
        subprocess.run(["ip", "link", "del", link.devices[0]], check=False,
                       capture_output=True)
