"""Test-run isolation: one ROS_DOMAIN_ID per pytest run, localhost-only discovery (stdlib only).

Imported by every test, including test/core under .venv-np126 where rclpy is absent, so nothing
here imports rclpy at module level.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from epc_ros.tools.fast_dds import (
    PROFILES_VARIABLES,
    fast_dds_profiles,
    profiles_are_ours_to_choose,
)
from epc_ros.tools.ros_domain import claim_domain_id


def _load_the_property_test_profile() -> None:
    """Every hypothesis test outside test/fuzz (which has its own profile) draws the same
    examples each run, so a suite run fails only on a change (issue 21: a random example
    once failed CI on an unrelated commit); ``EPC_ROS_HYPOTHESIS_RANDOM=1`` explores new ones,
    and a failure prints its reproduce blob."""
    try:
        from hypothesis import settings
    except ImportError:  # a venv without hypothesis runs no property test
        return
    settings.register_profile(
        "epc_ros", derandomize=os.environ.get("EPC_ROS_HYPOTHESIS_RANDOM", "") in ("", "0"),
        database=None, print_blob=True)
    settings.load_profile("epc_ros")


_load_the_property_test_profile()


def pytest_configure(config: pytest.Config) -> None:
    """Claim a domain before any test (or node subprocess) can create a DDS participant."""
    domain_id = claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    os.environ["PYTHONUNBUFFERED"] = "1"
    config.stash[_DOMAIN_KEY] = domain_id
    _give_every_participant_the_graphs_heartbeat(config)


def _give_every_participant_the_graphs_heartbeat(config: pytest.Config) -> None:
    """Every Fast DDS participant of the run (this process's, each node process's, each
    tool's) gets the writer heartbeat `epc-ros sim` gives its graph (tools/fast_dds.py: a
    node's name otherwise reached a probe that joined first up to 3 s late, in one start in
    three). A graph epc-ros starts replaces this file with its own; a profiles file or a
    middleware the developer chose is kept. xdist workers inherit the controller's."""
    if not profiles_are_ours_to_choose(os.environ) or any(
            os.environ.get(variable) for variable in PROFILES_VARIABLES):
        return  # another choice, or this run's file already (an xdist worker)
    directory = Path(tempfile.mkdtemp(prefix="epc_ros_fast_dds_"))
    profiles = directory / "fastdds_profiles.xml"
    profiles.write_text(fast_dds_profiles(udp_loopback=False))
    os.environ[PROFILES_VARIABLES[0]] = str(profiles)
    config.stash[_PROFILES_DIRECTORY_KEY] = directory


def pytest_unconfigure(config: pytest.Config) -> None:
    directory = config.stash.get(_PROFILES_DIRECTORY_KEY, None)
    if directory is not None:
        shutil.rmtree(directory, ignore_errors=True)


_DOMAIN_KEY = pytest.StashKey[int]()
_PROFILES_DIRECTORY_KEY = pytest.StashKey[Path]()

TEST_DIR = Path(__file__).resolve().parent
SPREAD_DIRECTORIES = ("core", "bag", "fuzz")
"""Directories of many short pure-CPU tests, handed to the xdist workers one test at a time."""
SHARED_RUN = "default_scenario_run"


# Before xdist's own hook: pytest-xdist 3.6 (the numpy 1.26 venv) reads the marks there.
@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Under `pytest -n N --dist loadgroup`, keep each expensive fixture on one worker.

    A module elsewhere than SPREAD_DIRECTORIES (graph runs, in-process chains, node tests with
    module fixtures) stays whole on one worker, so its module fixture runs once; every module
    using the session's shared graph run goes to one worker together, so that run is made
    once. Without --dist loadgroup the marks change nothing.
    """
    modules: dict[Path, list[pytest.Item]] = {}
    for item in items:
        modules.setdefault(Path(item.path), []).append(item)
    for path, module_items in modules.items():
        try:
            directory = path.relative_to(TEST_DIR).parts[0]
        except ValueError:
            continue
        if directory in SPREAD_DIRECTORIES and not _uses_a_module_fixture(module_items):
            continue
        uses_shared_run = any(SHARED_RUN in getattr(item, "fixturenames", ())
                              for item in module_items)
        group = SHARED_RUN if uses_shared_run else path.relative_to(TEST_DIR).as_posix()
        for item in module_items:
            if item.get_closest_marker("xdist_group") is None:
                item.add_marker(pytest.mark.xdist_group(group))


def _uses_a_module_fixture(module_items: list[pytest.Item]) -> bool:
    """Some test of the module uses a module- or class-scoped fixture of its own module
    (e.g. simulated runs shared by its tests): spread over two workers, each would make it."""
    for item in module_items:
        info = getattr(item, "_fixtureinfo", None)
        for definitions in (info.name2fixturedefs.values() if info is not None else ()):
            if any(definition.scope in ("module", "class")
                   and str(definition.baseid).split("::")[0] == item.nodeid.split("::")[0]
                   for definition in definitions):
                return True
    return False


def pytest_report_header(config: pytest.Config) -> str:
    """Show the run's domain in the header, for reading logs of concurrent runs."""
    domain_id = config.stash.get(_DOMAIN_KEY, "?")
    return f"ROS_DOMAIN_ID={domain_id} (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)"


@pytest.fixture(scope="session")
def ros_domain_id(pytestconfig: pytest.Config) -> int:
    """This run's ROS_DOMAIN_ID (0-101), also exported in os.environ for subprocesses."""
    return pytestconfig.stash[_DOMAIN_KEY]


@pytest.fixture
def rclpy_context(ros_domain_id: int):
    """An initialised rclpy Context of its own (not the global one), shut down afterwards."""
    rclpy = pytest.importorskip("rclpy")
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        context.try_shutdown()


@pytest.fixture(scope="session")
def default_scenario_run(tmp_path_factory):
    """The default scenario run once per test session as `epc-ros sim` runs it: (dir, summary).

    Shared by the end-to-end and bag-tool tests, so the suite pays for one graph run, not
    one per file.
    """
    from epc_ros.tools.sim import resolve_scenario, run_scenario

    run_dir = tmp_path_factory.mktemp("default_scenario")
    return run_dir, run_scenario(resolve_scenario("default"), run_dir)
