"""Start-up refusal, once per kind of rule: a bad value from ``-p`` or ``--params-file``
stops the node with exit code 2 and one line naming the parameter and the rule."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

pytest.importorskip("rclpy")


def _executable(name: str) -> Path:
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix("epc_ros")) / "lib" / "epc_ros" / name


def _refusal(name: str, *ros_args: str) -> str:
    result = subprocess.run([str(_executable(name)), "--ros-args", *ros_args],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr
    (line,) = [text for text in result.stderr.splitlines() if text.startswith("error:")]
    return line


def test_a_bound_given_with_p_is_refused():
    line = _refusal("controller", "-p", "max_deceleration_mps2:=0.0")
    assert "max_deceleration_mps2" in line and "(0, 5]" in line and "0.0" in line


def test_a_choice_given_in_a_params_file_is_refused(tmp_path):
    params = tmp_path / "method.yaml"
    params.write_text("/**/controller:\n  ros__parameters:\n    normal_input_method: 4\n")
    line = _refusal("controller", "--params-file", str(params))
    assert "normal_input_method" in line and "one of (1, 2, 3)" in line and "4" in line


def test_a_cross_field_rule_is_refused():
    line = _refusal("input", "-p", "joystick.require_enable_button:=true",
                    "-p", "joystick.enable_button:=-1")
    assert "joystick.enable_button" in line and "joystick.require_enable_button" in line


def test_an_unknown_name_in_a_params_file_is_refused_with_the_closest_name(tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("/**:\n  ros__parameters:\n    use_sim_time: false\n"
                      "/**/driver:\n  ros__parameters:\n    command_timeout: 0.3\n")
    line = _refusal("driver", "--params-file", str(params))
    assert str(params) in line and "/driver" in line
    assert "'command_timeout'" in line and "'command_timeout_s'" in line
