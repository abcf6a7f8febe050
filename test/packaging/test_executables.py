"""Every executable in setup.py resolves as `ros2 run` resolves it, starts, stops on a signal."""

from __future__ import annotations

import importlib.metadata
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from helpers.package_layout import PACKAGE_NAME, console_commands, node_executables
from helpers.processes import NodeProcess

ament_packages = pytest.importorskip("ament_index_python.packages")

# Each node must stop within STOP_WITHIN_S of wall time.
pytestmark = pytest.mark.realtime

STOP_WITHIN_S = 2.0
START_TIMEOUT_S = 30.0

# A parameter to set on the command line and read back, per node. Every rclpy node declares
# use_sim_time, so a node needs an entry here only to check one of its own parameters.
NODE_PARAMETER_CHECKS = {
    # 'controller': ('control_rate_hz', '25.0', 25.0),
    # Any free port: a studio someone runs on the default one must not stop this test.
    "studio": ("port", "0", 0),
}
DEFAULT_PARAMETER_CHECK = ("use_sim_time", "true", True)


def ros2run_executable(package: str, name: str) -> Path:
    """Resolve an executable exactly as ros2run does: ament index prefix + lib/<package>/<name>."""
    prefix = Path(ament_packages.get_package_prefix(package))
    path = prefix / "lib" / package / name
    assert path.is_file() and os.access(path, os.X_OK), (
        f"{path} is not an executable file; run `make setup` to reinstall {package}")
    return path


def test_setup_py_entry_points_are_installed():
    declared = sorted(f"{e.name} = {e.module}:{e.function}"
                      for e in console_commands() + node_executables())
    dist = importlib.metadata.distribution(PACKAGE_NAME)
    installed = sorted(f"{e.name} = {e.value}" for e in dist.entry_points
                       if e.group == "console_scripts")
    assert installed == declared, "installed entry points differ from setup.py: run make setup"


@pytest.mark.parametrize("entry", node_executables(), ids=lambda e: e.name)
def test_node_executable_is_named_after_its_module(entry):
    assert entry.module == f"{PACKAGE_NAME}.nodes.{entry.name}", (
        "STYLE: executable `name` is module epc_ros.nodes.name (one concept, one name)")
    assert entry.function == "main"


@pytest.mark.parametrize("entry", console_commands(), ids=lambda e: e.name)
def test_console_command_runs_help(entry):
    executable = ros2run_executable(PACKAGE_NAME, entry.name)
    started = time.monotonic()
    result = subprocess.run([str(executable), "--help"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert "msgs-package" in result.stdout
    assert time.monotonic() - started < 10.0


@pytest.mark.parametrize("entry", node_executables(), ids=lambda e: e.name)
def test_node_starts_with_parameter_and_stops_on_sigint_then_sigterm(
        entry, rclpy_context, tmp_path):
    from rclpy.node import Node

    from helpers.graph import get_parameter_values, parameter_value, wait_for_node

    executable = ros2run_executable(PACKAGE_NAME, entry.name)
    parameter, text, expected = NODE_PARAMETER_CHECKS.get(entry.name, DEFAULT_PARAMETER_CHECK)
    argv = [str(executable), "--ros-args", "-p", f"{parameter}:={text}"]
    probe = Node("executable_probe", context=rclpy_context)
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            log = tmp_path / f"{entry.name}-{signal.Signals(sig).name}.log"
            # SIGINT ignored on entry, as a background job of a non-interactive shell has it.
            with NodeProcess(argv, sigint_ignored=True, log_path=log) as node_process:
                assert wait_for_node(probe, entry.name, timeout_s=START_TIMEOUT_S), (
                    f"/{entry.name} never appeared on the graph:\n{node_process.output()}")
                values = get_parameter_values(probe, f"/{entry.name}", [parameter])
                assert parameter_value(values[0]) == expected
                result = node_process.stop(sig, timeout_s=STOP_WITHIN_S)
                assert not result.killed, (
                    f"{entry.name} ignored {signal.Signals(sig).name}:\n{node_process.output()}")
                assert result.elapsed_s < STOP_WITHIN_S
                assert result.returncode == 0, node_process.output()
    finally:
        probe.destroy_node()
