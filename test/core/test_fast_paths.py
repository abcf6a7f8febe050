"""The float fast paths for one vehicle agree with the vectorized code they shortcut.

A hinted projection of one point, a path sample at one s, both laws, the normal input, the
elastic factor and the N = 1 simulator run in plain float arithmetic; arrays of one element
still go through numpy. Both must give the same numbers (to 1e-9) on random poses and paths:
open and closed, the figure-eight's crossing, and beyond the ends of open paths.
"""

from __future__ import annotations

import dataclasses
import math
import zlib

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.control.elastic import (
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
    normal_input,
)
from epc_ros.core.control.lyapunov_control import lyapunov_law
from epc_ros.core.control.path_following import FrenetState
from epc_ros.core.control.scooter_control import (
    OrientationProfile,
    ScooterControlParameters,
    integrate_steering,
    scooter_law,
)
from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law
from epc_ros.core.geometry.path_geometry import (
    Circle,
    CircularArc,
    FigureEight,
    PathSpecError,
    SineWave,
    StraightLine,
    WaypointPath,
)
from epc_ros.core.sim.simulation import ControlTiming, constant_speed, simulate_wheelchair

TOLERANCE = 1e-9


def random_waypoint_path(seed: int, *, closed: bool) -> WaypointPath:
    """A random smooth waypoint path (redrawn until the spline passes its checks)."""
    rng = np.random.default_rng(seed)
    while True:
        if closed:
            count = int(rng.integers(5, 12))
            angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, count))
            radii = rng.uniform(2.0, 4.0, count)
            points = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
        else:
            count = int(rng.integers(3, 30))
            headings = np.cumsum(rng.uniform(-0.5, 0.5, count - 1))
            steps = rng.uniform(0.3, 2.0, count - 1)[:, None] * np.stack(
                [np.cos(headings), np.sin(headings)], axis=1)
            points = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
        try:
            return WaypointPath(points, closed=closed)
        except PathSpecError:
            continue


PATHS = {
    "line": StraightLine(start_xy=(1.0, 2.0), heading_rad=0.3, length_m=5.0),
    "arc": CircularArc(center_xy=(0.5, -1.0), radius_m=2.0, start_angle_rad=0.2,
                       sweep_rad=2.0),
    "circle": Circle(radius_m=1.5, clockwise=True),
    "sine": SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0, heading_rad=0.4),
    "figure_eight": FigureEight(half_length_m=3.0, heading_rad=0.2),
    "corridor": WaypointPath([[0, 0], [4, 0], [8, 0], [11, 0.5], [13, 2], [14, 4.5],
                              [14.5, 8], [14.5, 12]]),
    "random_open": random_waypoint_path(11, closed=False),
    "random_closed": random_waypoint_path(12, closed=True),
}
FIELDS = ("x_m", "y_m", "tangent_rad", "curvature_per_m", "curvature_rate_per_m2")


def vectorized_projection(path, x: float, y: float, hint: float):
    return path.project(np.array([x]), np.array([y]), s_hint_m=np.array([hint]))


def assert_projections_agree(scalar, vector) -> None:
    assert isinstance(scalar.s_m, float) and isinstance(scalar.lateral_m, float)
    assert_allclose(scalar.s_m, vector.s_m[0], rtol=0.0, atol=TOLERANCE)
    assert_allclose(scalar.lateral_m, vector.lateral_m[0], rtol=0.0, atol=TOLERANCE)
    for field in FIELDS:
        assert_allclose(getattr(scalar.sample, field), getattr(vector.sample, field)[0],
                        rtol=0.0, atol=TOLERANCE, err_msg=field)


@pytest.mark.parametrize("name", PATHS)
def test_hinted_projection_of_one_point_agrees_with_the_vectorized_search(name):
    path = PATHS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    length = path.length_m
    # Open paths: well beyond both ends too; closed paths: several laps either way.
    low, high = (-2.0 * length, 3.0 * length) if path.is_closed else (-0.3 * length,
                                                                     1.3 * length)
    accepted = 0
    trials = 60
    for _ in range(trials):
        s_true = float(rng.uniform(low, high))
        on_path = path.sample(np.array([s_true]))
        normal = float(on_path.tangent_rad[0]) + 0.5 * math.pi
        offset = float(rng.normal(0.0, 0.3))
        x = float(on_path.x_m[0]) + offset * math.cos(normal) + float(rng.normal(0.0, 0.02))
        y = float(on_path.y_m[0]) + offset * math.sin(normal) + float(rng.normal(0.0, 0.02))
        hint = s_true + float(rng.normal(0.0, 0.05))
        accepted += path._project_scalar(x, y, hint) is not None
        vector = vectorized_projection(path, x, y, hint)
        assert_projections_agree(path.project(x, y, s_hint_m=hint), vector)
        assert_allclose(path.frenet_point(x, y, hint),
                        [vector.s_m[0], vector.lateral_m[0], vector.sample.tangent_rad[0],
                         vector.sample.curvature_per_m[0]], rtol=0.0, atol=TOLERANCE)
    # The comparison must exercise the fast path, not only its vectorized fallback.
    assert accepted >= 0.9 * trials


def test_figure_eight_crossing_keeps_the_hinted_branch_in_both_paths():
    path = PATHS["figure_eight"]
    half_lap = 0.5 * path.length_m
    rng = np.random.default_rng(5)
    for branch_s in (0.0, half_lap, path.length_m, -half_lap):
        for _ in range(25):
            x, y = (float(v) for v in rng.normal(0.0, 0.05, 2))
            hint = branch_s + float(rng.normal(0.0, 0.03))
            scalar = path.project(x, y, s_hint_m=hint)
            assert abs(scalar.s_m - branch_s) < 0.2  # stayed on the hinted branch
            assert_projections_agree(scalar, vectorized_projection(path, x, y, hint))


@pytest.mark.parametrize("name", PATHS)
def test_sample_at_one_s_agrees_with_the_vectorized_sample(name):
    path = PATHS[name]
    rng = np.random.default_rng(3)
    for s in rng.uniform(-0.5 * path.length_m, 1.5 * path.length_m, 40):
        scalar = path.sample(float(s))
        vector = path.sample(np.array([s]))
        for field in FIELDS:
            assert isinstance(getattr(scalar, field), float)
            assert_allclose(getattr(scalar, field), getattr(vector, field)[0], rtol=0.0,
                            atol=TOLERANCE, err_msg=field)


def random_states(seed: int, count: int):
    """Frenet states and inputs that reach every guard: no authority (|cos| small), far
    from the path, near the centre of curvature, reversing, standing still."""
    rng = np.random.default_rng(seed)
    for index in range(count):
        theta = float(rng.uniform(-math.pi, math.pi))
        if index % 7 == 0:
            theta = math.copysign(0.5 * math.pi - float(rng.uniform(0.0, 0.3)), theta)
        lateral = float(rng.normal(0.0, 1.5))
        curvature = float(rng.normal(0.0, 0.8))
        if index % 11 == 0:
            curvature = 0.97 / lateral  # d = 1 - c y below the floor
        speed = float(rng.choice([0.0, -0.4, 0.3, 1.0, float(rng.normal(0.0, 1.0))]))
        state = FrenetState(s_m=float(rng.uniform(-5.0, 50.0)), lateral_m=lateral,
                            heading_error_rad=theta, curvature_per_m=curvature,
                            curvature_rate_per_m2=float(rng.normal(0.0, 0.5)),
                            tangent_rad=float(rng.uniform(-math.pi, math.pi)))
        yield state, speed, rng


def as_arrays(state: FrenetState) -> FrenetState:
    return FrenetState(*(np.array([getattr(state, field)]) for field in (
        "s_m", "lateral_m", "heading_error_rad", "curvature_per_m", "curvature_rate_per_m2",
        "tangent_rad")))


def assert_commands_agree(scalar, vector, fields) -> None:
    for field in fields:
        value = getattr(scalar, field)
        assert isinstance(value, float), field
        assert_allclose(value, np.asarray(getattr(vector, field)).reshape(-1)[0], rtol=1e-12,
                        atol=TOLERANCE, err_msg=field)
    assert isinstance(scalar.limits, int)
    assert scalar.limits == int(np.asarray(vector.limits).reshape(-1)[0])


def test_wheelchair_law_on_floats_agrees_with_the_vectorized_law():
    params = WheelchairControlParameters(k_p=4.0, k_v=4.0, max_restoring_deviation_m=1.0)
    seen_limits = 0
    for state, speed, rng in random_states(1, 200):
        f_perp = float(rng.normal(0.0, 1.0))
        alpha = float(rng.uniform(0.0, 0.9)) if rng.random() < 0.5 else 0.0
        scalar = wheelchair_law(state, speed, f_perp, alpha, params)
        vector = wheelchair_law(as_arrays(state), np.array([speed]), np.array([f_perp]),
                                np.array([alpha]), params)
        assert_commands_agree(scalar, vector, ("turn_rate_rad_s", "u", "lateral_slope"))
        seen_limits |= scalar.limits
    assert seen_limits == 1 | 2 | 32 | 64 | 128  # every guard of this law was exercised


@pytest.mark.parametrize("damping", ["unscaled", "one_minus_alpha", "sqrt_one_minus_alpha"])
def test_lyapunov_law_on_floats_agrees_with_the_vectorized_law(damping):
    params = WheelchairControlParameters(k_p=4.0, k_v=4.0, max_restoring_deviation_m=1.0,
                                         elastic_damping=damping)
    seen_limits = 0
    for state, speed, rng in random_states(3, 200):
        f_perp = float(rng.normal(0.0, 1.0))
        alpha = float(rng.uniform(0.0, 0.9)) if rng.random() < 0.5 else 0.0
        if rng.random() < 0.1:  # sin(theta)/theta's series branch
            state = dataclasses.replace(state, heading_error_rad=float(rng.normal(0.0, 1e-5)))
        scalar = lyapunov_law(state, speed, f_perp, alpha, params)
        vector = lyapunov_law(as_arrays(state), np.array([speed]), np.array([f_perp]),
                              np.array([alpha]), params)
        assert_commands_agree(scalar, vector, ("turn_rate_rad_s", "u", "lateral_slope"))
        seen_limits |= scalar.limits
    assert seen_limits == 1 | 2 | 32 | 128  # every guard of this law (no reaching law)


def test_scooter_law_and_steering_on_floats_agree_with_the_vectorized_ones():
    params = ScooterControlParameters()
    orientation = OrientationProfile(offset_rad=0.1, amplitude_rad=0.2, wavelength_m=6.0)
    seen_limits = 0
    for state, speed, rng in random_states(2, 200):
        inputs = dict(front_wheel_angle_rad=float(rng.normal(0.0, 0.5)),
                      curvature_per_m=float(rng.normal(0.0, 0.5)), speed_mps=speed,
                      normal_input=float(rng.normal(0.0, 20.0)),
                      torque_input=float(rng.normal(0.0, 8.0)),
                      alpha_translation=float(rng.uniform(0.0, 0.9)),
                      alpha_rotation=float(rng.uniform(0.0, 0.9)))
        scalar = scooter_law(state, **inputs, orientation=orientation, params=params)
        vector = scooter_law(as_arrays(state), **{k: np.array([v]) for k, v in inputs.items()},
                             orientation=orientation, params=params)
        assert_commands_agree(scalar, vector, (
            "front_wheel_rate_rad_s", "curvature_rate_per_m_s", "u_y", "u_theta",
            "lateral_slope", "orientation_error_rad", "orientation_slope"))
        period = float(rng.uniform(0.002, 0.5))
        angle, curvature = inputs["front_wheel_angle_rad"], inputs["curvature_per_m"]
        steered = integrate_steering(angle, curvature, scalar, period, params)
        expected = integrate_steering(np.array([angle]), np.array([curvature]), vector,
                                      period, params)
        assert_allclose(steered[:2], [float(np.asarray(v).reshape(-1)[0])
                                      for v in expected[:2]], rtol=0.0, atol=TOLERANCE)
        assert steered[2] == int(np.asarray(expected[2]).reshape(-1)[0])
        seen_limits |= steered[2]
    assert seen_limits == 4 | 8 | 32 | 64 | 128


@pytest.mark.parametrize("method", list(NormalInputMethod))
def test_normal_input_and_elastic_factor_on_floats_agree(method):
    params = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0, max_distance_m=3.0)
    rng = np.random.default_rng(int(method))
    for _ in range(200):
        forward, lateral, theta = (float(v) for v in rng.normal(0.0, 1.0, 3))
        distance = float(abs(rng.normal(0.0, 2.0)))
        f_perp = normal_input(forward, lateral, theta, method)
        assert isinstance(f_perp, float)
        assert_allclose(f_perp, normal_input(np.array([forward]), np.array([lateral]),
                                             np.array([theta]), method)[0], atol=TOLERANCE)
        alpha = elastic_factor(f_perp, distance, params)
        assert isinstance(alpha, float)
        assert_allclose(alpha, elastic_factor(np.array([f_perp]), np.array([distance]),
                                              params)[0], rtol=0.0, atol=TOLERANCE)


@pytest.mark.parametrize("timing", list(ControlTiming))
def test_scalar_simulator_matches_a_batch_of_the_same_vehicle(timing):
    """N = 1 runs the float simulator; a batch of two identical vehicles runs numpy."""
    path = PATHS["sine"]
    joystick = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0)

    def push(t, s):
        return 1.0, np.where((np.asarray(s) > 1.0) & (np.asarray(s) < 3.0), 0.8, 0.0)

    start = path.sample(0.5)
    pose = (start.x_m, start.y_m + 0.2, start.tangent_rad + 0.2)
    common = dict(duration_s=2.0, speed=constant_speed(0.8), user_input=push,
                  elastic=joystick, step_s=0.01, control_period_s=0.02, timing=timing)
    single = simulate_wheelchair(path, initial_pose=pose, **common)
    batch = simulate_wheelchair(path, initial_pose=tuple(np.full(2, value) for value in pose),
                                **common)
    assert np.max(single.alpha) > 0.0  # the push made it elastic
    for field in single.__dataclass_fields__:
        if field == "time_s":
            continue
        assert_allclose(getattr(single, field)[:, 0], getattr(batch, field)[:, 0],
                        rtol=0.0, atol=TOLERANCE, err_msg=field)


def test_a_batch_split_into_chunks_gives_the_same_run(monkeypatch):
    """Large batches are simulated in chunks (cache-sized arrays); the joined run matches the
    one-pass run to rounding (the quadrature's dot products sum in another order)."""
    import epc_ros.core.sim.simulation as simulation

    path = PATHS["corridor"]
    rng = np.random.default_rng(9)
    pose = (rng.uniform(0.0, 3.0, 7), rng.uniform(-0.3, 0.3, 7), rng.uniform(-0.3, 0.3, 7))
    common = dict(initial_pose=pose, duration_s=0.5, speed=constant_speed(1.0),
                  user_input=lambda t, s: (1.0, np.where(np.asarray(s) > 1.0, 0.6, 0.0)),
                  elastic=ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0),
                  step_s=0.01, control_period_s=0.01, timing=ControlTiming.SAMPLED)
    whole = simulate_wheelchair(path, **common)
    monkeypatch.setattr(simulation, "_BATCH_CHUNK", 3)
    chunked = simulate_wheelchair(path, **common)
    assert chunked.s_m.shape == whole.s_m.shape == (51, 7)
    for field in whole.__dataclass_fields__:
        assert_allclose(getattr(chunked, field), getattr(whole, field), rtol=0.0,
                        atol=1e-12, err_msg=field)


@pytest.mark.parametrize("name", [name for name, path in PATHS.items() if not path._unit_speed])
def test_tabulated_arc_length_agrees_with_the_quadrature(name):
    """Many-point projections take s(u) from a cubic Hermite table checked against the
    quadrature at set-up; at random u (and the domain's ends) both agree within that check's
    tolerance, or the path keeps the quadrature."""
    from epc_ros.core.geometry.path_geometry import _ARC_TABLE_TOLERANCE_M

    path = PATHS[name]
    table = path._build_arc_table()
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    u = np.concatenate([[path._u0, path._u1], path._u_breaks,
                        rng.uniform(path._u0, path._u1, 20_000)])
    if table is False:  # the check is not met (random_closed's 9.4 m spline piece)
        assert_allclose(path._arc_length_in_domain(u), path._quadrature_arc_length(u),
                        rtol=0.0, atol=0.0)
        return
    assert_allclose(path._tabulated_arc_length(u, table), path._quadrature_arc_length(u),
                    rtol=0.0, atol=_ARC_TABLE_TOLERANCE_M)
    assert_allclose(path._arc_length_in_domain(u), path._tabulated_arc_length(u, table),
                    rtol=0.0, atol=0.0)
