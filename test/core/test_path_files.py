"""Tests of epc_ros.core.files.path_files: YAML path files, their round trip and their errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.files.path_files import (
    PathFileError,
    load_path_file,
    load_path_yaml,
    path_from_spec,
    path_to_yaml,
)
from epc_ros.core.geometry.path_geometry import (
    Circle,
    CircularArc,
    FigureEight,
    SineWave,
    StraightLine,
    WaypointPath,
)

PATHS_DIR = Path(__file__).resolve().parents[2] / "config" / "paths"
SHIPPED = sorted(p for p in PATHS_DIR.glob("*.yaml") if not p.name.startswith("invalid_"))


def test_paths_are_shipped() -> None:
    names = {p.name for p in PATHS_DIR.glob("*.yaml")}
    assert {"corridor_waypoints.yaml", "invalid_duplicate_points.yaml"} <= names


@pytest.mark.parametrize("path_file", SHIPPED, ids=[p.name for p in SHIPPED])
def test_shipped_path_files_load(path_file: Path) -> None:
    path = load_path_file(path_file)
    assert path.length_m > 0.0
    assert load_path_yaml(path_to_yaml(path)) == path


def test_corridor_file_passes_through_its_points() -> None:
    path = load_path_file(PATHS_DIR / "corridor_waypoints.yaml")
    assert isinstance(path, WaypointPath)
    assert not path.is_closed
    sample = path.sample(path.waypoint_arc_lengths_m)
    assert_allclose(np.column_stack([sample.x_m, sample.y_m]), path.points_xy, atol=1e-9)
    assert_allclose(path.points_xy[[0, -1]], [[0.0, 0.0], [14.5, 12.0]])


def test_shipped_invalid_example_is_rejected_naming_file_and_line() -> None:
    path_file = PATHS_DIR / "invalid_duplicate_points.yaml"
    with pytest.raises(PathFileError) as caught:
        load_path_file(path_file)
    line = next(number for number, text in
                enumerate(path_file.read_text().splitlines(), start=1)
                if text.strip() == "- [6.0, 1.0]") + 1  # the second, repeated point
    assert str(caught.value).startswith(f"{path_file}:{line}: ")
    assert "points 2 and 3 are duplicates" in str(caught.value)
    assert caught.value.line == line
    assert isinstance(caught.value, ValueError)


@pytest.mark.parametrize(
    "path",
    [
        StraightLine(start_xy=(0.1, 0.2), heading_rad=1.0 / 3.0, length_m=7.25),
        CircularArc(center_xy=(1.0, -1.0), radius_m=2.0 / 3.0, start_angle_rad=0.1,
                    sweep_rad=-1.7),
        Circle(radius_m=3.0, clockwise=True),
        SineWave(amplitude_m=0.1 + 0.2, wavelength_m=5.0, length_x_m=9.0, phase_rad=1e-17),
        FigureEight(half_length_m=2.5, right_lobe_clockwise=False),
        WaypointPath([[0.0, 0.0], [6.0, -0.5], [10.0, 2.0 + 1.0 / 3.0], [9.0, 7.0],
                      [4.0, 8.0], [-1.0, 5.0]], closed=True),
    ],
    ids=lambda p: type(p).__name__,
)
def test_yaml_round_trip_is_exact(path, tmp_path: Path) -> None:
    text = path_to_yaml(path)
    assert "!!" not in text  # plain YAML, no Python tags
    file = tmp_path / "path.yaml"
    file.write_text(text)
    loaded = load_path_file(file)
    assert loaded == path
    assert loaded.spec() == path.spec()
    assert path_from_spec(path.spec()) == path


def test_waypoints_are_written_one_pair_per_line() -> None:
    text = path_to_yaml(WaypointPath([[0.0, 0.0], [5.0, 0.5], [10.0, 0.0]]))
    assert "- [5.0, 0.5]\n" in text


BAD_FILES = [
    ("empty", "", 1, "empty path file"),
    ("comment only", "# nothing\n", 1, "empty path file"),
    ("not a mapping", "- 1\n- 2\n", 1, "expected a mapping with a 'kind', got list"),
    ("bad yaml", "kind: line\nlength_m: [1, 2\n", 3, "invalid YAML"),
    ("tab indent", "kind: line\n\tlength_m: 2\n", 2, "invalid YAML"),
    ("no kind", "length_m: 2.0\n", 1, "needs a 'kind'"),
    ("unknown kind", "# header\nkind: spiral\n", 2, "unknown path kind 'spiral'"),
    ("unknown field", "kind: line\nlength_m: 2.0\nlenght_m: 3.0\n", 3,
     "unknown field 'lenght_m'"),
    ("missing field", "kind: circle\ncenter_xy: [0, 0]\n", 1, "needs 'radius_m'"),
    ("negative radius", "kind: circle\ncenter_xy: [0, 0]\nradius_m: -1.0\n", 3,
     "radius_m must be > 0, got -1.0"),
    ("exponent as text", "kind: line\nlength_m: 1e3\n", 2, "write 1.0e3"),
    ("nan point", "kind: waypoints\npoints:\n  - [0, 0]\n  - [.nan, 1]\n  - [2, 0]\n", 4,
     "point 1 must be finite"),
    ("one point", "kind: waypoints\npoints:\n  - [0, 0]\n", 3, "at least 2 points, got 1"),
    ("closed two points", "kind: waypoints\nclosed: true\npoints: [[0, 0], [1, 0]]\n", 3,
     "closed waypoint path needs at least 3 points"),
    ("bad pair", "kind: waypoints\npoints:\n  - [0, 0]\n  - [1]\n", 4,
     "point 1 must be an [x, y] pair"),
    ("cusp", "kind: waypoints\npoints:\n  - [0, 0]\n  - [2, 0]\n  - [0, 0.01]\n", 4,
     "cusp between points 0 and 1"),
    ("loop", "kind: waypoints\npoints:\n- [0, 0]\n- [5, 0]\n- [5.3, 0.3]\n- [0, 0.6]\n", 6,
     "loop between points 2 and 3"),
    ("zero sweep", "kind: arc\ncenter_xy: [0, 0]\nradius_m: 1\nstart_angle_rad: 0\n"
     "sweep_rad: 0\n", 5, "sweep_rad must be nonzero"),
]


@pytest.mark.parametrize(("case", "text", "line", "message"), BAD_FILES,
                         ids=[c[0] for c in BAD_FILES])
def test_bad_files_are_rejected_with_file_and_line(case: str, text: str, line: int,
                                                   message: str, tmp_path: Path) -> None:
    file = tmp_path / "bad.yaml"
    file.write_text(text)
    with pytest.raises(PathFileError) as caught:
        load_path_file(file)
    assert str(caught.value).startswith(f"{file}:{line}: "), str(caught.value)
    assert message in str(caught.value)


def test_missing_file_raises_os_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nowhere.yaml"):
        load_path_file(tmp_path / "nowhere.yaml")
