"""Tests of epc_ros.core.geometry.path_table: the tabulated geometry against the analytic path,
and the tabulated batch simulator against the projecting one (issue 21 item 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from epc_ros.core.control.elastic import ElasticParameters, NormalInputMethod, normal_input
from epc_ros.core.control.path_following import FrenetState
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law
from epc_ros.core.geometry import path_table as path_table_module
from epc_ros.core.geometry.path_geometry import (
    Circle,
    CircularArc,
    FigureEight,
    GuidePath,
    SineWave,
    StraightLine,
    WaypointPath,
)
from epc_ros.core.geometry.path_table import (
    CURVATURE_RATE_TOLERANCE_PER_M2,
    CURVATURE_TOLERANCE_PER_M,
    MARGIN_M,
    POSITION_TOLERANCE_M,
    TANGENT_ANGLE_TOLERANCE_RAD,
    TANGENT_TOLERANCE,
    path_table,
    tabulate,
)
from epc_ros.core.sim import simulation
from epc_ros.core.sim.simulation import ControlTiming, constant_speed, simulate_wheelchair

from helpers.xdist_groups import COMPILED_BATCH

PATHS: dict[str, GuidePath] = {
    "bench_sine": SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0),
    "sine": SineWave(amplitude_m=0.6, wavelength_m=7.0, length_x_m=20.0, start_xy=(1.0, 1.0),
                     heading_rad=0.4, phase_rad=0.3),
    "line": StraightLine(start_xy=(1.0, -2.0), heading_rad=0.7, length_m=12.0),
    "arc": CircularArc(center_xy=(2.0, 1.0), radius_m=5.0, start_angle_rad=-0.5,
                       sweep_rad=2.0),
    "circle_cw": Circle(radius_m=2.5, clockwise=True),
    "figure_eight": FigureEight(half_length_m=5.0, center_xy=(1.0, -1.0), heading_rad=0.2),
}
TOLERANCES = (POSITION_TOLERANCE_M, POSITION_TOLERANCE_M, TANGENT_TOLERANCE,
              TANGENT_TOLERANCE, CURVATURE_TOLERANCE_PER_M, CURVATURE_RATE_TOLERANCE_PER_M2,
              TANGENT_ANGLE_TOLERANCE_RAD)


def _analytic(path: GuidePath, s: np.ndarray) -> np.ndarray:
    sample = path.sample(s)
    tangent = np.asarray(sample.tangent_rad)
    return np.stack([np.asarray(sample.x_m), np.asarray(sample.y_m), np.cos(tangent),
                     np.sin(tangent), np.asarray(sample.curvature_per_m),
                     np.asarray(sample.curvature_rate_per_m2), tangent])


@pytest.mark.parametrize("name", PATHS)
def test_the_table_matches_the_analytic_path_within_its_tolerances(name):
    """At random arc lengths (not the set-up's check points), ends and extensions included."""
    path = PATHS[name]
    table = tabulate(path)
    assert table is not None
    rng = np.random.default_rng(3)
    low, high = (0.0, path.length_m) if path.is_closed else (-MARGIN_M, path.length_m
                                                             + MARGIN_M)
    # At an end node the curvature may jump; within rounding of it the table takes either
    # side (the path the curve's at 0 and length): 1 nm inside, both take the curve's.
    s = np.concatenate([rng.uniform(low, high, 20_000),
                        [1e-9, path.length_m - 1e-9, low, np.nextafter(high, low)]])
    if path.is_closed:  # looked up modulo the length: any lap
        s = np.concatenate([s, s[:2000] + 3.0 * path.length_m, s[:2000] - path.length_m])
    values, outside = table.lookup(s)
    assert outside is None
    difference = values - _analytic(path, np.mod(s, path.length_m) if path.is_closed else s)
    difference[6] = np.angle(np.exp(1j * difference[6]))  # the angle to a multiple of 2 pi
    error = np.max(np.abs(difference), axis=1)
    assert np.all(error <= TOLERANCES), dict(zip(path_table_module.QUANTITIES, error))
    assert np.all(np.asarray(table.max_error) <= TOLERANCES)


def test_an_open_paths_lookups_beyond_the_margins_are_flagged():
    table = tabulate(PATHS["bench_sine"])
    assert table is not None
    length = PATHS["bench_sine"].length_m
    s = np.array([-MARGIN_M - 0.1, 0.0, 1.0, length + MARGIN_M + 0.5])
    _, outside = table.lookup(s)
    assert_array_equal(outside, [True, False, False, True])


def test_a_path_the_table_cannot_meet_is_not_tabulated(monkeypatch):
    """A waypoint spline's curvature rate jumps at its knots: halving the cells reduces that
    error only linearly, so past MAX_CELLS there is no table (the caller projects)."""
    monkeypatch.setattr(path_table_module, "MAX_CELLS", 4096)
    path = WaypointPath([[0.0, 0.0], [4.0, 0.0], [8.0, 0.0], [11.0, 0.5], [13.0, 2.0],
                         [14.0, 4.5], [14.5, 8.0], [14.5, 12.0]])
    assert tabulate(path) is None


def test_tables_are_built_once_per_path():
    path = SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0)
    assert path_table(path) is path_table(path)
    assert path_table(path) is path_table(SineWave(amplitude_m=0.5, wavelength_m=8.0,
                                                   length_x_m=24.0))


@pytest.mark.parametrize("largest", [1e-9, 1e-4, 3e-3, 1e-2, 0.1, 0.25])
def test_the_small_angle_polynomials_are_cos_and_sin_to_an_ulp(largest):
    angle = np.linspace(-largest, largest, 20_001)
    cos, sin = simulation._small_angle_cos_sin(angle, largest)
    assert np.max(np.abs(cos - np.cos(angle))) <= 2.3e-16
    assert np.max(np.abs(sin - np.sin(angle))) <= 2.3e-16 * max(largest, 1e-3)


def test_the_law_given_the_headings_cos_and_sin_is_the_law():
    """The vectorized law and normal input with (cos, sin) passed in are the same numbers
    (bit for bit) as when they compute them."""
    rng = np.random.default_rng(5)
    count = 2000
    theta = rng.uniform(-math.pi, math.pi, count)
    state = FrenetState(s_m=rng.uniform(0, 10, count), lateral_m=rng.uniform(-2, 2, count),
                        heading_error_rad=theta, curvature_per_m=rng.uniform(-0.5, 0.5, count),
                        curvature_rate_per_m2=rng.uniform(-0.3, 0.3, count),
                        tangent_rad=np.zeros(count))
    trig = (np.cos(theta), np.sin(theta))
    forward, lateral = rng.uniform(-1, 1, count), rng.uniform(-1, 1, count)
    for method in NormalInputMethod:
        assert_array_equal(normal_input(forward, lateral, theta, method),
                           normal_input(forward, lateral, theta, method, heading_cos_sin=trig))
    params = WheelchairControlParameters()
    speed = rng.uniform(-1.0, 1.5, count)
    f_perp = rng.uniform(-1, 1, count)
    alpha = rng.uniform(0, 0.9, count)
    own = wheelchair_law(state, speed, f_perp, alpha, params)
    given = wheelchair_law(state, speed, f_perp, alpha, params, heading_cos_sin=trig)
    for field in ("turn_rate_rad_s", "u", "lateral_slope", "limits"):
        assert_array_equal(getattr(own, field), getattr(given, field), err_msg=field)


def _bench_scenario(path: GuidePath, count: int, seed: int = 7) -> dict:
    """bench/batch_sim.py's scenario: spread over the first 10 m, off the path and turned,
    pushed between s = 3 and 8 m."""
    rng = np.random.default_rng(seed)
    s0 = rng.uniform(0.0, 10.0, count)
    sample = path.sample(s0)
    lateral = rng.uniform(-0.3, 0.3, count)
    normal = np.asarray(sample.tangent_rad) + 0.5 * math.pi
    pose = (np.asarray(sample.x_m) + lateral * np.cos(normal),
            np.asarray(sample.y_m) + lateral * np.sin(normal),
            np.asarray(sample.tangent_rad) + rng.uniform(-0.3, 0.3, count))

    def push(t, s):
        return 1.0, np.where((s >= 3.0) & (s <= 8.0), 0.8, 0.0)

    return dict(initial_pose=pose, duration_s=1.0, speed=constant_speed(0.8), user_input=push,
                control=WheelchairControlParameters(k_p=9.0, k_v=6.0),
                elastic=ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0),
                step_s=0.01, control_period_s=0.01, timing=ControlTiming.SAMPLED)


BATCH_TOLERANCE = 1e-9
"""Largest difference of any series (m, rad, 1/m, m/s, rad/s, input units) between the
tabulated batch loop and the projecting one on the bench's scenario over 100 steps: the
table's 1e-10 and the two RK4s' different stage values of s (both 4th order) give ~3e-10 in
u and the turn rate, ~2e-11 in the states, measured."""


LOOPS = (pytest.param("compiled", marks=COMPILED_BATCH), "numpy")
"""The tabulated loop's two forms: its step compiled by numba (compiled_batch, the default
where numba is installed, as requirements/ installs it) and in numpy."""


def _use_loop(monkeypatch, loop: str) -> None:
    if loop == "numpy":
        monkeypatch.setattr(simulation, "_compiled_kernels", lambda: None)
    else:
        assert simulation._compiled_kernels() is not None, "numba is not installed"


COMPILED_TOLERANCE = 1e-12
"""Largest difference of any series between the compiled and the numpy tabulated loop: the
same operations in the same order, but the law's float path (math, x**3) against its numpy
path (x*x*x): ~1e-14 measured over 100 steps."""


@COMPILED_BATCH
@pytest.mark.parametrize("name", ["bench_sine", "line", "figure_eight", "circle_cw"])
def test_the_compiled_batch_is_the_numpy_batch(name, monkeypatch):
    """300 vehicles of the bench's scenario, 100 steps: every series, and the same limits."""
    path = PATHS[name]
    scenario = _bench_scenario(path, 300)
    compiled = simulate_wheelchair(path, **scenario)
    _use_loop(monkeypatch, "numpy")
    numpy_loop = simulate_wheelchair(path, **scenario)
    for field in compiled.__dataclass_fields__:
        assert_allclose(getattr(compiled, field), getattr(numpy_loop, field), rtol=0.0,
                        atol=COMPILED_TOLERANCE, err_msg=field)
    assert_array_equal(compiled.limits, numpy_loop.limits)


@pytest.mark.parametrize("loop", LOOPS)
@pytest.mark.parametrize("name", ["bench_sine", "line", "figure_eight"])
def test_the_tabulated_batch_matches_the_projecting_batch(name, loop, monkeypatch):
    """Final states and whole series of 300 vehicles, 100 steps, before/after."""
    path = PATHS[name]
    scenario = _bench_scenario(path, 300)
    _use_loop(monkeypatch, loop)
    tabulated = simulate_wheelchair(path, **scenario)
    monkeypatch.setattr(simulation, "path_table", lambda path: None)
    projecting = simulate_wheelchair(path, **scenario)
    assert np.max(tabulated.alpha) > 0.0  # the push made some elastic
    for field in tabulated.__dataclass_fields__:
        assert_allclose(getattr(tabulated, field), getattr(projecting, field), rtol=0.0,
                        atol=BATCH_TOLERANCE, err_msg=field)
    assert_array_equal(tabulated.limits, projecting.limits)


@pytest.mark.parametrize("loop", LOOPS)
def test_the_tabulated_batch_hands_vehicles_off_the_table_to_the_path(loop, monkeypatch):
    """Vehicles that leave the table's margins are projected (and their stages sampled) by
    the path itself, as the projecting loop does."""
    _use_loop(monkeypatch, loop)
    path = StraightLine(length_m=12.0)
    pose = (np.array([-MARGIN_M - 0.5, 1.0, path.length_m + MARGIN_M - 0.004]),
            np.array([0.3, -0.2, 0.1]), np.array([0.0, 0.2, 0.0]))
    common = dict(initial_pose=pose, duration_s=0.5, speed=constant_speed(1.0), step_s=0.01,
                  control_period_s=0.01, timing=ControlTiming.SAMPLED)
    tabulated = simulate_wheelchair(path, **common)
    original = simulation.path_table
    try:
        simulation.path_table = lambda path: None
        projecting = simulate_wheelchair(path, **common)
    finally:
        simulation.path_table = original
    for field in ("x_m", "y_m", "yaw_rad", "s_m", "lateral_m", "eta_m", "turn_rate_rad_s"):
        assert_allclose(getattr(tabulated, field), getattr(projecting, field), rtol=0.0,
                        atol=BATCH_TOLERANCE, err_msg=field)
