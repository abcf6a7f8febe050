"""The installed epc_ros has the colcon layout and is the current sources, not a stale copy."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import pytest

from helpers.package_layout import PACKAGE_NAME, REPO_ROOT

ament_packages = pytest.importorskip("ament_index_python.packages")


def installed_prefix() -> Path:
    return Path(ament_packages.get_package_prefix(PACKAGE_NAME))


def test_ament_index_marker_and_share():
    prefix = installed_prefix()
    assert (prefix / "share/ament_index/resource_index/packages" / PACKAGE_NAME).is_file()
    share = Path(ament_packages.get_package_share_directory(PACKAGE_NAME))
    assert (share / "package.xml").read_bytes() == (REPO_ROOT / "package.xml").read_bytes()
    for source in sorted((REPO_ROOT / "msg_defs").glob("*.msg")):
        assert (share / "msg_defs" / source.name).read_bytes() == source.read_bytes()
    for source in sorted(p for p in (REPO_ROOT / "config").rglob("*") if p.is_file()):
        relative = source.relative_to(REPO_ROOT)
        assert (share / relative).read_bytes() == source.read_bytes(), relative


def _digest(paths, root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def test_installed_modules_match_sources():
    import importlib.util

    spec = importlib.util.find_spec(PACKAGE_NAME)
    # Under pytest the sources shadow the install; locate the installed copy in site-packages.
    site = [Path(p) for p in sys.path if p.endswith("site-packages")]
    installed_roots = [s / PACKAGE_NAME for s in site if (s / PACKAGE_NAME).is_dir()]
    assert installed_roots, f"epc_ros is not installed in {site} (spec: {spec}); run make setup"
    installed_root = installed_roots[0]
    source_root = REPO_ROOT / PACKAGE_NAME
    sources = _digest(sorted(source_root.rglob("*.py")), source_root)
    installed = _digest(sorted(installed_root.rglob("*.py")), installed_root)
    assert installed == sources, "the installed epc_ros is stale: run make setup"


def test_find_msg_defs_dir_from_the_install(tmp_path):
    import subprocess

    code = "from epc_ros.interfaces import find_msg_defs_dir; print(find_msg_defs_dir())"
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    found = Path(result.stdout.strip())
    assert found == Path(ament_packages.get_package_share_directory(PACKAGE_NAME)) / "msg_defs"
