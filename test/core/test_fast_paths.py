"""The float fast paths for one vehicle agree with the vectorized code they shortcut.

A hinted projection of one point, a path sample at one s, both laws, the normal input, the
elastic factor and the N = 1 simulator run in plain float arithmetic; arrays of one element
still go through numpy. Both must give the same numbers on random poses and paths: open and
closed, the figure-eight's crossing, and beyond the ends of open paths. The closed-form laws
and samples agree to 1e-12 relative (each law on 10,000 random states reaching every guard),
the iterative projections to their Newton tolerance (1e-10), the simulators to 1e-9.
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

from helpers.xdist_groups import COMPILED_BATCH

TOLERANCE = 1e-9
LAW_RTOL = LAW_ATOL = 1e-12
"""Float and vectorized paths of one equation: the same to rounding (relative 1e-12)."""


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


POINT_COUNT = 2_000
"""Random arc lengths per curve: one vectorized call against one float call each (fewer than
the laws' 10,000: a waypoint path's float sample inverts its arc length, ~0.3-1 ms each)."""
PROJECTION_COUNT = 400
"""Random points per curve for the projection (a point the float search refuses costs a
one-point vectorized search, ~1 ms)."""
PROJECTION_ATOL = 1e-10
"""The projections are iterative: both stop within the Newton step's tolerance, not at the
same rounding, so they agree to that (measured 6e-12 at worst on the sine), not to 1e-12."""


@pytest.mark.parametrize("name", PATHS)
def test_hinted_projection_of_one_point_agrees_with_the_vectorized_search(name):
    path = PATHS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    length = path.length_m
    # Open paths: well beyond both ends too; closed paths: several laps either way.
    low, high = (-2.0 * length, 3.0 * length) if path.is_closed else (-0.3 * length,
                                                                     1.3 * length)
    s_true = rng.uniform(low, high, PROJECTION_COUNT)
    on_path = path.sample(s_true)
    normal = on_path.tangent_rad + 0.5 * math.pi
    offset = rng.normal(0.0, 0.3, PROJECTION_COUNT)
    xs = on_path.x_m + offset * np.cos(normal) + rng.normal(0.0, 0.02, PROJECTION_COUNT)
    ys = on_path.y_m + offset * np.sin(normal) + rng.normal(0.0, 0.02, PROJECTION_COUNT)
    hints = s_true + rng.normal(0.0, 0.05, PROJECTION_COUNT)
    vector = path.project(xs, ys, s_hint_m=hints)
    scalars = [path.project(float(x), float(y), s_hint_m=float(hint))
               for x, y, hint in zip(xs, ys, hints)]
    assert all(isinstance(p.s_m, float) and isinstance(p.lateral_m, float) for p in scalars)
    for field in ("s_m", "lateral_m"):
        assert_allclose([getattr(p, field) for p in scalars], getattr(vector, field),
                        rtol=0.0, atol=PROJECTION_ATOL, err_msg=field)
    for field in FIELDS:
        assert_allclose([getattr(p.sample, field) for p in scalars],
                        getattr(vector.sample, field), rtol=0.0, atol=PROJECTION_ATOL,
                        err_msg=field)
    frenet = np.array([path.frenet_point(float(x), float(y), float(hint))
                       for x, y, hint in zip(xs, ys, hints)])
    assert_allclose(frenet, np.stack([vector.s_m, vector.lateral_m, vector.sample.tangent_rad,
                                      vector.sample.curvature_per_m], axis=1),
                    rtol=0.0, atol=PROJECTION_ATOL)
    # The comparison must exercise the fast path, not only its vectorized fallback.
    accepted = sum(path._project_scalar(float(x), float(y), float(hint)) is not None
                   for x, y, hint in zip(xs, ys, hints))
    assert accepted >= 0.9 * PROJECTION_COUNT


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
    arc_lengths = rng.uniform(-0.5 * path.length_m, 1.5 * path.length_m, POINT_COUNT)
    vector = path.sample(arc_lengths)
    scalars = [path.sample(float(s)) for s in arc_lengths]
    for field in FIELDS:
        values = [getattr(scalar, field) for scalar in scalars]
        assert all(isinstance(value, float) for value in values)
        assert_allclose(values, getattr(vector, field), rtol=LAW_RTOL, atol=LAW_ATOL,
                        err_msg=field)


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


FRENET_FIELDS = ("s_m", "lateral_m", "heading_error_rad", "curvature_per_m",
                 "curvature_rate_per_m2", "tangent_rad")
STATE_COUNT = 10_000
"""Random states per law: one vectorized call on all of them against one float call each."""


def stacked(states: list[FrenetState]) -> FrenetState:
    return FrenetState(*(np.array([getattr(state, field) for state in states])
                         for field in FRENET_FIELDS))


def assert_commands_agree(scalars, vector, fields) -> None:
    """Every float command equals its element of the one vectorized call (1e-12)."""
    for field in fields:
        values = [getattr(scalar, field) for scalar in scalars]
        assert all(isinstance(value, float) for value in values), field
        assert_allclose(values, np.broadcast_to(getattr(vector, field), len(values)),
                        rtol=LAW_RTOL, atol=LAW_ATOL, err_msg=field)
    limits = [scalar.limits for scalar in scalars]
    assert all(isinstance(value, int) for value in limits)
    assert limits == np.broadcast_to(vector.limits, len(limits)).astype(int).tolist()


def _law_inputs(seed: int, *, series_branch: bool = False):
    states, speeds, f_perps, alphas = [], [], [], []
    for state, speed, rng in random_states(seed, STATE_COUNT):
        f_perps.append(float(rng.normal(0.0, 1.0)))
        alphas.append(float(rng.uniform(0.0, 0.9)) if rng.random() < 0.5 else 0.0)
        if series_branch and rng.random() < 0.1:  # sin(theta)/theta's series branch
            state = dataclasses.replace(state, heading_error_rad=float(rng.normal(0.0, 1e-5)))
        states.append(state)
        speeds.append(speed)
    return states, speeds, f_perps, alphas


def test_wheelchair_law_on_floats_agrees_with_the_vectorized_law():
    params = WheelchairControlParameters(k_p=4.0, k_v=4.0, max_restoring_deviation_m=1.0)
    states, speeds, f_perps, alphas = _law_inputs(1)
    scalars = [wheelchair_law(*inputs, params) for inputs in zip(states, speeds, f_perps,
                                                                  alphas)]
    vector = wheelchair_law(stacked(states), np.array(speeds), np.array(f_perps),
                            np.array(alphas), params)
    assert_commands_agree(scalars, vector, ("turn_rate_rad_s", "u", "lateral_slope"))
    seen_limits = np.bitwise_or.reduce([scalar.limits for scalar in scalars])
    assert seen_limits == 1 | 2 | 32 | 64 | 128  # every guard of this law was exercised


@pytest.mark.parametrize("damping", ["unscaled", "one_minus_alpha", "sqrt_one_minus_alpha"])
def test_lyapunov_law_on_floats_agrees_with_the_vectorized_law(damping):
    params = WheelchairControlParameters(k_p=4.0, k_v=4.0, max_restoring_deviation_m=1.0,
                                         elastic_damping=damping)
    states, speeds, f_perps, alphas = _law_inputs(3, series_branch=True)
    scalars = [lyapunov_law(*inputs, params) for inputs in zip(states, speeds, f_perps,
                                                                alphas)]
    vector = lyapunov_law(stacked(states), np.array(speeds), np.array(f_perps),
                          np.array(alphas), params)
    assert_commands_agree(scalars, vector, ("turn_rate_rad_s", "u", "lateral_slope"))
    seen_limits = np.bitwise_or.reduce([scalar.limits for scalar in scalars])
    assert seen_limits == 1 | 2 | 32 | 128  # every guard of this law (no reaching law)


def test_scooter_law_and_steering_on_floats_agree_with_the_vectorized_ones():
    params = ScooterControlParameters()
    orientation = OrientationProfile(offset_rad=0.1, amplitude_rad=0.2, wavelength_m=6.0)
    states, rows = [], []
    for state, speed, rng in random_states(2, STATE_COUNT):
        states.append(state)
        rows.append(dict(front_wheel_angle_rad=float(rng.normal(0.0, 0.5)),
                         curvature_per_m=float(rng.normal(0.0, 0.5)), speed_mps=speed,
                         normal_input=float(rng.normal(0.0, 20.0)),
                         torque_input=float(rng.normal(0.0, 8.0)),
                         alpha_translation=float(rng.uniform(0.0, 0.9)),
                         alpha_rotation=float(rng.uniform(0.0, 0.9)),
                         period=float(rng.uniform(0.002, 0.5))))
    columns = {key: np.array([row[key] for row in rows]) for key in rows[0]}
    periods = columns.pop("period")
    scalars = [scooter_law(state, **{k: v for k, v in row.items() if k != "period"},
                           orientation=orientation, params=params)
               for state, row in zip(states, rows)]
    vector = scooter_law(stacked(states), **columns, orientation=orientation, params=params)
    assert_commands_agree(scalars, vector, (
        "front_wheel_rate_rad_s", "curvature_rate_per_m_s", "u_y", "u_theta",
        "lateral_slope", "orientation_error_rad", "orientation_slope"))
    # Steering integration: one period per state, so one vectorized call per period value.
    steered = [integrate_steering(row["front_wheel_angle_rad"], row["curvature_per_m"],
                                  scalar, row["period"], params)
               for scalar, row in zip(scalars, rows)]
    seen_limits = 0
    for index in range(0, STATE_COUNT, 97):  # every 97th state through the array path
        one = stacked([states[index]])
        law = scooter_law(one, **{k: np.array([v]) for k, v in rows[index].items()
                                  if k != "period"}, orientation=orientation, params=params)
        expected = integrate_steering(np.array([rows[index]["front_wheel_angle_rad"]]),
                                      np.array([rows[index]["curvature_per_m"]]), law,
                                      float(periods[index]), params)
        assert_allclose(steered[index][:2], [float(np.asarray(v).reshape(-1)[0])
                                             for v in expected[:2]],
                        rtol=LAW_RTOL, atol=LAW_ATOL)
        assert steered[index][2] == int(np.asarray(expected[2]).reshape(-1)[0])
    seen_limits = np.bitwise_or.reduce([row[2] for row in steered])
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


@COMPILED_BATCH  # a SAMPLED batch: the compiled loop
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


@COMPILED_BATCH  # a SAMPLED batch: the compiled loop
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


# --- the input shaping's float channels -------------------------------------------------------


def _array_filter_step(kind, omega, output, rate, sample, dt_s):
    """One LowPassFilter interval in the array form the channel loop replaced."""
    from epc_ros.core.input.input_shaping import FilterKind

    error = output - sample
    if kind is FilterKind.FIRST_ORDER:
        return sample + error * math.exp(-omega * dt_s), rate
    sigma = omega / math.sqrt(2.0)
    damped = sigma
    decay = math.exp(-sigma * dt_s)
    cos_d, sin_d = math.cos(damped * dt_s), math.sin(damped * dt_s)
    new_output = sample + decay * (
        error * (cos_d + sigma / damped * sin_d) + rate * sin_d / damped)
    new_rate = decay * (
        -error * omega**2 / damped * sin_d + rate * (cos_d - sigma / damped * sin_d))
    return new_output, new_rate


@pytest.mark.parametrize("kind", ["first_order", "butterworth_2"])
def test_low_pass_channels_in_floats_are_the_array_form(kind):
    """LowPassFilter runs each channel in plain floats: the array expressions' very bits, on
    random samples and irregular stamps (repeated and older stamps hold the state)."""
    from epc_ros.core.input.input_shaping import FilterKind, LowPassFilter

    kind = FilterKind(kind)
    rng = np.random.default_rng(4)
    lowpass = LowPassFilter(kind, 5.0, size=3)
    stamp = 0
    output = lowpass.update(stamp, [1.0, -2.0, 0.5])
    rate = np.zeros(3)
    for _ in range(500):
        step = int(rng.choice([0, -3_000_000, 1_000_000, 10_000_000, 37_000_000]))
        sample = rng.normal(0.0, 20.0, 3)
        if step > 0:  # a new stamp: one interval; a repeated or older one holds the state
            output, rate = _array_filter_step(kind, lowpass._omega, output, rate, sample,
                                              step / 1e9)
            stamp += step
            got = lowpass.update(stamp, sample)
        else:
            got = lowpass.update(stamp + step, sample)
        np.testing.assert_array_equal(got, output)
        np.testing.assert_array_equal(lowpass._rate, rate)


def test_wrench_window_mean_and_transform_in_floats_are_numpys():
    """The tare window's mean summed in floats is np.mean's, bit for bit (numpy adds the
    rows in order down axis 0); wrench_to_base's float helper is its array form."""
    from epc_ros.core.input import input_shaping

    rng = np.random.default_rng(9)
    for count in (1, 2, 7, 50, 51):
        samples = [tuple(rng.normal(0.0, 3.0, 3).tolist()) for _ in range(count)]
        np.testing.assert_array_equal(input_shaping._window_mean(samples),
                                      np.mean([np.array(s) for s in samples], axis=0))
    for _ in range(200):
        wrench, yaw, position = rng.normal(0.0, 30.0, 3), rng.uniform(-4, 4), rng.normal(0, 1, 2)
        cos_y, sin_y = math.cos(yaw), math.sin(yaw)
        force = np.array([cos_y * wrench[0] - sin_y * wrench[1],
                          sin_y * wrench[0] + cos_y * wrench[1]])
        torque = wrench[2] + position[0] * force[1] - position[1] * force[0]
        expected = [force[0], force[1], torque]
        np.testing.assert_array_equal(
            input_shaping.wrench_to_base(wrench, sensor_yaw_rad=yaw, sensor_position_m=position),
            expected)
