"""`epc-ros msgs-package DIR` writes a complete rosidl interface package from msg_defs/."""

from __future__ import annotations

import shutil
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

from epc_ros.interfaces import find_msg_defs_dir, tf2_msgs_package, write_interface_package
from epc_ros.tools.cli import main as cli_main


def test_writes_package(tmp_path: Path):
    target = tmp_path / "ws" / "src" / "epc_ros_msgs"
    assert cli_main(["msgs-package", str(target)]) == 0
    root = ElementTree.parse(target / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == "epc_ros_msgs"
    assert {e.text for e in root.findall("buildtool_depend")} == {
        "ament_cmake", "rosidl_default_generators"}
    assert {e.text for e in root.findall("depend")} == {"std_msgs", "builtin_interfaces"}
    assert [e.text for e in root.findall("exec_depend")] == ["rosidl_default_runtime"]
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    assert root.find("export").findtext("build_type") == "ament_cmake"
    cmake = (target / "CMakeLists.txt").read_text()
    assert "rosidl_generate_interfaces(${PROJECT_NAME}" in cmake
    assert "DEPENDENCIES builtin_interfaces std_msgs" in cmake
    sources = sorted(find_msg_defs_dir().glob("*.msg"))
    assert sources
    for source in sources:
        assert f'"msg/{source.name}"' in cmake
        assert (target / "msg" / source.name).read_bytes() == source.read_bytes()


def test_rewrite_drops_removed_messages(tmp_path: Path):
    (tmp_path / "msg").mkdir()
    (tmp_path / "msg" / "Gone.msg").write_text("int32 x\n")
    write_interface_package(tf2_msgs_package(), tmp_path)
    assert sorted(p.name for p in (tmp_path / "msg").iterdir()) == ["TFMessage.msg"]


def test_runs_with_a_bare_python_from_the_source_tree(tmp_path: Path):
    """On a fresh ROS machine: `python3 -m epc_ros.tools.cli msgs-package` needs only stdlib."""
    repo = Path(__file__).resolve().parents[2]
    code = ("import sys; sys.modules['rclpy'] = None; sys.modules['numpy'] = None; "
            "from epc_ros.tools.cli import main; sys.exit(main(sys.argv[1:]))")
    python = shutil.which("python3", path="/usr/bin:/bin") or sys.executable
    result = subprocess.run([python, "-c", code, "msgs-package", str(tmp_path / "p")],
                            cwd=repo, capture_output=True, text=True, timeout=60,
                            env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(repo)})
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "p" / "CMakeLists.txt").is_file()


def test_unknown_subcommand_is_a_usage_error(capsys):
    try:
        cli_main(["no-such-command"])
    except SystemExit as exit_:
        assert exit_.code == 2
    assert "invalid choice" in capsys.readouterr().err
