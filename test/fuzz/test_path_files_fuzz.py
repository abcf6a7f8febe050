"""Fuzz of YAML documents: a malformed path or scenario raises its ValueError naming file:line.

The controller takes these documents from a topic (epc/path_request), so anything a
publisher can send must end as a path or as this one ValueError, never another exception.
"""

from __future__ import annotations

import math

import numpy as np
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from epc_ros.core.control.path_following import frenet_state
from epc_ros.core.files.path_files import MAX_PATH_DOCUMENT_CHARS, PathFileError, load_path_yaml
from epc_ros.core.geometry.path_geometry import GuidePath, PathKind
from epc_ros.core.sim.scenario import ScenarioError, load_scenario_yaml

FUZZ = settings.get_profile("epc_ros_fuzz")
FILENAME = "fuzz/path_request.yaml"

FIELDS = ("start_xy", "heading_rad", "length_m", "center_xy", "radius_m", "start_angle_rad",
          "sweep_rad", "clockwise", "amplitude_m", "wavelength_m", "length_x_m", "phase_rad",
          "half_length_m", "right_lobe_clockwise", "points", "closed")

# Magnitudes a publisher may send: tiny, ordinary, absurd (1e300), and the non-finite ones.
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-100.0, max_value=100.0),
    st.sampled_from([0.0, -0.0, 1e-300, 1e-9, 1e9, 1e12, 1e300, -1e300, math.inf, math.nan]),
    st.integers(min_value=-(2**70), max_value=2**70),
)
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=20))
values = st.recursive(
    scalars,
    lambda children: st.one_of(st.lists(children, max_size=6),
                               st.dictionaries(st.text(max_size=8), children, max_size=4)),
    max_leaves=20,
)
pairs = st.lists(numbers, min_size=0, max_size=3)
point_lists = st.lists(st.one_of(pairs, values), max_size=12)


@st.composite
def path_documents(draw) -> dict:
    """A spec near the real ones: a valid or invalid kind, real and unknown fields."""
    kind = draw(st.one_of(st.sampled_from([kind.value for kind in PathKind]), values))
    document = {} if draw(st.booleans()) and draw(st.booleans()) else {"kind": kind}
    for name in draw(st.lists(st.sampled_from(FIELDS), max_size=6, unique=True)):
        if name == "points":
            document[name] = draw(point_lists)
        elif name.endswith("_xy"):
            document[name] = draw(st.one_of(pairs, values))
        else:
            document[name] = draw(st.one_of(numbers, values))
    if draw(st.booleans()):
        document[draw(st.text(max_size=12))] = draw(values)
    return document


def assert_path_or_located_error(text: str) -> None:
    try:
        path = load_path_yaml(text, filename=FILENAME)
    except PathFileError as err:
        assert isinstance(err, ValueError)
        assert err.line is not None and err.line >= 1, str(err)
        assert str(err).startswith(f"{FILENAME}:{err.line}: "), str(err)
        assert err.problem
    else:
        # An accepted path is usable: finite samples, and a projection a controller can make.
        assert isinstance(path, GuidePath)
        assert math.isfinite(path.length_m) and path.length_m > 0.0
        sample = path.sample(np.linspace(0.0, path.length_m, 5))
        assert np.all(np.isfinite([sample.x_m, sample.y_m, sample.tangent_rad]))
        for x_m, y_m in ((0.0, 0.0), (float(sample.x_m[2]) + 1.0, float(sample.y_m[2]))):
            state = frenet_state(path, x_m, y_m, 0.3, s_hint_m=None)
            assert np.all(np.isfinite([state.s_m, state.lateral_m, state.heading_error_rad]))


@FUZZ
@given(path_documents(), st.sampled_from([None, True]))
def test_structured_documents_give_a_path_or_a_located_error(document, flow_style):
    text = yaml.safe_dump(document, default_flow_style=flow_style, allow_unicode=True)
    assert_path_or_located_error(text)


@FUZZ
@given(st.one_of(
    st.text(max_size=200),
    st.text(alphabet=st.sampled_from("kind: [ ] { } - , \n 0 1 . e & * ! | > ' \" # % @ ` \t"),
            max_size=120),
))
def test_arbitrary_text_gives_a_path_or_a_located_error(text):
    assert_path_or_located_error(text)


@FUZZ
@given(st.sampled_from([kind.value for kind in PathKind]), st.data())
def test_every_kind_with_extreme_magnitudes_gives_a_path_or_a_located_error(kind, data):
    """All of a kind's fields at once from tiny, absurd and non-finite values."""
    extreme = st.one_of(numbers, st.sampled_from([1e-12, 1e6, 1e15, 1e200, 5e-324]))
    document = {"kind": kind}
    for name in FIELDS:
        if name in ("clockwise", "right_lobe_clockwise", "closed"):
            document[name] = data.draw(st.booleans())
        elif name.endswith("_xy"):
            document[name] = data.draw(st.lists(extreme, min_size=2, max_size=2))
        elif name == "points":
            document[name] = data.draw(st.lists(st.lists(extreme, min_size=2, max_size=2),
                                                min_size=2, max_size=8))
        else:
            document[name] = data.draw(extreme)
    document = {name: value for name, value in document.items()
                if name == "kind" or data.draw(st.booleans())}
    assert_path_or_located_error(yaml.safe_dump(document))


@settings(FUZZ, max_examples=max(1, FUZZ.max_examples // 5))
@given(st.integers(min_value=1, max_value=4_000_000), st.sampled_from(["x", "é", "\n", " "]))
def test_huge_documents_are_rejected_before_parsing(extra, character):
    text = "kind: line\nlength_m: 1.0\n#" + character * (MAX_PATH_DOCUMENT_CHARS + extra)
    try:
        load_path_yaml(text, filename=FILENAME)
    except PathFileError as err:
        assert str(err).startswith(f"{FILENAME}:1: "), str(err)
        assert f"{MAX_PATH_DOCUMENT_CHARS}" in str(err)
    else:
        raise AssertionError("a document over the size limit was parsed")


# -- scenario files: the same YAML source, the same error shape ---------------------------

SCENARIO = {
    "name": "fuzz", "vehicle": "wheelchair",
    "path": {"kind": "line", "length_m": 20.0},
    "start": {"s_m": 0.0, "lateral_m": 0.0, "heading_error_rad": 0.0},
    "obstacles": [{"s_m": 11.0, "lateral_m": 0.0, "radius_m": 0.2}],
    "operator": {"forward_input": 1.0, "start_delay_s": 1.0,
                 "pushes": [{"start_s_m": 7.0, "end_s_m": 14.0, "magnitude": 0.8,
                             "ramp_m": 1.5}]},
    "duration_s": 30.0, "step_s": 0.01,
    "parameters": {"controller": {"wheelchair.k_p": 9.0}},
    "expect": {"min_footprint_clearance_m": 0.0},
}


@st.composite
def scenario_documents(draw) -> dict:
    """The valid scenario above with some fields (top level or one level down) replaced."""
    document = {key: (dict(value) if isinstance(value, dict) else value)
                for key, value in SCENARIO.items()}
    for _ in range(draw(st.integers(1, 4))):
        key = draw(st.sampled_from(sorted(document) + ["realtime", "path_file", "extra"]))
        if isinstance(document.get(key), dict) and draw(st.booleans()):
            inner = draw(st.sampled_from(sorted(document[key]) + ["extra"]))
            document[key][inner] = draw(st.one_of(numbers, values))
        elif draw(st.integers(0, 4)) == 0:
            document.pop(key, None)
        else:
            document[key] = draw(st.one_of(numbers, values))
    return document


@FUZZ
@given(scenario_documents())
def test_scenario_documents_give_a_scenario_or_a_located_error(document):
    try:
        scenario = load_scenario_yaml(yaml.safe_dump(document), filename=FILENAME,
                                      base_dir="/nonexistent")
    except ScenarioError as err:
        assert err.line is not None and err.line >= 1, str(err)
        assert str(err).startswith(f"{FILENAME}:{err.line}: ") or (
            # a path_file's own error names that file, still with a line
            err.filename != FILENAME), str(err)
    else:
        assert scenario.duration_s >= scenario.step_s > 0.0
        assert np.all(np.isfinite(scenario.start_pose))
