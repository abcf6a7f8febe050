"""Orientation given per waypoint (orientation.mode waypoint_headings), proven in closed loop.

The headings become a C2 cubic spline theta_w(s) of the unwrapped angle (HeadingProfile);
the law's reference is theta_d = theta_w - theta_c, c_d = theta_w' - c_c, g_d = theta_w'' -
g_c. With alpha = 0 and no guard engaged, theta~ = theta_body - theta_w(s) obeys
theta~'' + k_v theta~' + k_p theta~ = 0 in eta, the path length M travels (k_p = 1, k_v = 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    Mode,
)
from epc_ros.core.control.path_following import FrenetState, wrap_angle
from epc_ros.core.control.scooter_control import (
    OrientationMode,
    OrientationProfile,
    ScooterControlParameters,
    orientation_reference,
)
from epc_ros.core.files.path_files import PathFileError, load_path_yaml
from epc_ros.core.geometry.heading_profile import HeadingProfile
from epc_ros.core.geometry.path_geometry import (
    PathSpecError,
    StraightLine,
    WaypointPath,
    path_from_spec,
)
from epc_ros.core.sim.simulation import constant_speed, second_order_response, simulate_scooter

from helpers.switching import assert_a_switch_while_moving_waits_for_neutral

POINTS = [[0.0, 0.0], [4.0, 0.6], [8.0, 0.0], [12.0, -0.6], [16.0, 0.0], [20.0, 0.0]]
HEADINGS = [0.0, 0.3, 0.6, 0.2, -0.3, 0.0]
WAYPOINTS_WITH_HEADINGS = WaypointPath(POINTS, headings_rad=HEADINGS)
WAYPOINT_MODE = OrientationProfile(mode="waypoint_headings")


def knots_and_profile(path: WaypointPath) -> tuple[np.ndarray, HeadingProfile]:
    profile = path.heading_profile
    assert profile is not None
    return path.waypoint_arc_lengths_m, profile


# The spline ----------------------------------------------------------------------------------


def test_the_spline_passes_through_every_heading_and_is_c2_at_the_waypoints():
    s, profile = knots_and_profile(WAYPOINTS_WITH_HEADINGS)
    theta, _, _ = profile.evaluate(s)
    np.testing.assert_allclose(theta, HEADINGS, atol=1e-12)
    for knot in s[1:-1]:
        left = np.array(profile.evaluate(float(knot) - 1e-9))
        right = np.array(profile.evaluate(float(knot) + 1e-9))
        np.testing.assert_allclose(left, right, atol=1e-7)
    # The derivatives are the spline's own: central differences agree.
    grid = np.linspace(0.1, s[-1] - 0.1, 200)
    h = 1e-5
    theta, rate, acceleration = profile.evaluate(grid)
    plus, minus = profile.evaluate(grid + h)[0], profile.evaluate(grid - h)[0]
    np.testing.assert_allclose(rate, (plus - minus) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(acceleration, (plus - 2 * theta + minus) / h**2, atol=1e-3)


def test_an_open_path_holds_its_end_headings_beyond_its_ends_with_natural_ends():
    s, profile = knots_and_profile(WAYPOINTS_WITH_HEADINGS)
    for beyond, end in ((-3.0, 0), (s[-1] + 3.0, -1)):
        theta, rate, acceleration = profile.evaluate(beyond)
        assert (theta, rate, acceleration) == (HEADINGS[end], 0.0, 0.0)
    assert profile.evaluate(0.0)[2] == pytest.approx(0.0, abs=1e-12)  # natural end
    assert profile.evaluate(float(s[-1]))[2] == pytest.approx(0.0, abs=1e-12)


def test_headings_unwrap_the_short_way_and_a_loop_is_periodic_with_its_whole_turn():
    square = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]]
    # Headings written on different branches: 3.0 -> -3.0 is a 0.28 rad step, not 6.
    loop = WaypointPath(square, closed=True, headings_rad=[0.0, 1.5, 3.0, -1.6])
    profile = loop.heading_profile
    length = loop.length_m
    # One whole turn CCW around the loop: theta(s + L) = theta(s) + 2 pi, and C2 there.
    for s in (0.0, 1.3, 7.7):
        here, after = np.array(profile.evaluate(s)), np.array(profile.evaluate(s + length))
        np.testing.assert_allclose(after - here, [2 * math.pi, 0.0, 0.0], atol=1e-9)
    closing_left = np.array(profile.evaluate(length - 1e-9))
    closing_right = np.array(profile.evaluate(length + 1e-9))
    np.testing.assert_allclose(closing_left, closing_right, atol=1e-7)
    theta = profile.evaluate(loop.waypoint_arc_lengths_m)[0]
    np.testing.assert_allclose(wrap_angle(theta - np.array([0.0, 1.5, 3.0, -1.6])), 0.0,
                               atol=1e-12)
    assert abs(theta[3] - theta[2]) < 2.0  # -1.6 was read as 4.68, the short way from 3.0


def test_float_and_array_evaluation_agree():
    _, profile = knots_and_profile(WAYPOINTS_WITH_HEADINGS)
    loop = WaypointPath([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]], closed=True,
                        headings_rad=[0.0, 1.5, 3.0, -1.6]).heading_profile
    for candidate in (profile, loop):
        grid = np.linspace(-5.0, 45.0, 301)
        vector = np.array(candidate.evaluate(grid))
        scalar = np.array([candidate.evaluate(float(s)) for s in grid]).T
        np.testing.assert_allclose(scalar, vector, rtol=1e-12, atol=1e-12)


# Path specs and files -------------------------------------------------------------------------


def test_headings_round_trip_through_spec_and_file_and_mirror():
    spec = WAYPOINTS_WITH_HEADINGS.spec()
    assert spec["headings_rad"] == HEADINGS
    assert path_from_spec(spec) == WAYPOINTS_WITH_HEADINGS
    text = "kind: waypoints\npoints: " + str(POINTS) + "\nheadings_rad: " + str(HEADINGS)
    loaded = load_path_yaml(text)
    assert loaded == WAYPOINTS_WITH_HEADINGS
    np.testing.assert_allclose(loaded.heading_profile.evaluate(5.0),
                               WAYPOINTS_WITH_HEADINGS.heading_profile.evaluate(5.0))
    mirrored = WAYPOINTS_WITH_HEADINGS.mirrored()
    assert mirrored.spec()["headings_rad"] == [-h for h in HEADINGS]
    # A path file without headings still loads, and gives none.
    plain = load_path_yaml("kind: waypoints\npoints: " + str(POINTS))
    assert plain.heading_profile is None and "headings_rad" not in plain.spec()


@pytest.mark.parametrize(("headings", "field", "words"), [
    ([0.0, 0.1], ("headings_rad",), "one heading per waypoint"),
    ([0.0, 0.1, 0.2, float("nan"), 0.0, 0.0], ("headings_rad", 3), "finite"),
    ([0.0, 0.1, 0.2, 3.2, 0.0, 0.0], ("headings_rad", 3), "add a waypoint between"),
    ([0.0, 0.1, "0.2", 0.0, 0.0, 0.0], ("headings_rad", 2), "must be a number"),
    (0.5, ("headings_rad",), "list of numbers"),
])
def test_bad_headings_are_refused_naming_the_field(headings, field, words):
    with pytest.raises(PathSpecError, match=words) as caught:
        path_from_spec({"kind": "waypoints", "points": POINTS, "headings_rad": headings})
    assert caught.value.field == field


def test_a_path_file_names_the_line_of_a_bad_heading():
    text = ("kind: waypoints\npoints: [[0, 0], [4, 0.6], [8, 0]]\n"
            "headings_rad:\n  - 0.0\n  - 3.1\n  - 0.0\n")
    with pytest.raises(PathFileError, match=r"^<string>:5: headings 0 and 1 differ"):
        load_path_yaml(text)


# The law --------------------------------------------------------------------------------------


def test_the_reference_is_the_world_heading_seen_from_the_path():
    """(Both spellings of the law agree in this mode too: test_orientation_modes.)"""
    reference = orientation_reference(WAYPOINT_MODE, WAYPOINTS_WITH_HEADINGS)
    assert reference.mode is OrientationMode.WAYPOINT_HEADINGS
    rng = np.random.default_rng(11)
    for _ in range(100):
        s = float(rng.uniform(-2.0, 25.0))
        state = FrenetState(s_m=s, lateral_m=float(rng.normal(0, 0.5)),
                            heading_error_rad=float(rng.uniform(-2, 2)),
                            curvature_per_m=float(rng.normal(0, 0.3)),
                            curvature_rate_per_m2=float(rng.normal(0, 0.2)),
                            tangent_rad=float(rng.uniform(-3, 3)))
        theta_w, rate, acceleration = WAYPOINTS_WITH_HEADINGS.heading_profile.evaluate(s)
        theta_d, c_d, g_d = reference.evaluate_on_path(state)
        assert theta_d == pytest.approx(wrap_angle(theta_w - state.tangent_rad), abs=1e-12)
        assert c_d == pytest.approx(rate - state.curvature_per_m, abs=1e-12)
        assert g_d == pytest.approx(acceleration - state.curvature_rate_per_m2, abs=1e-12)


def test_in_closed_loop_the_body_heading_error_obeys_the_linear_dynamics_and_follows_the_spline():
    """Starting 0.3 rad off the first heading, theta~ = yaw - theta_w(s) follows
    theta~'' + 2 theta~' + theta~ = 0 in eta while the wanted heading itself swings by 0.6
    rad along the path; at the end the body faces theta_w within 2 mrad."""
    reference = orientation_reference(WAYPOINT_MODE, WAYPOINTS_WITH_HEADINGS)
    params = ScooterControlParameters()
    # M rolls along the path's tangent (y' = 0, so y stays 0), the body 0.3 rad off theta_w.
    tangent = WAYPOINTS_WITH_HEADINGS.sample(0.0).tangent_rad
    run = simulate_scooter(WAYPOINTS_WITH_HEADINGS, initial_pose=(0.0, 0.0, 0.3),
                           initial_front_wheel_angle_rad=tangent - 0.3, duration_s=30.0,
                           speed=constant_speed(0.6), orientation=reference,
                           control=params, step_s=0.01)
    assert np.all(run.limits == 0)
    theta_w = WAYPOINTS_WITH_HEADINGS.heading_profile.evaluate(run.s_m[:, 0])[0]
    np.testing.assert_allclose(run.orientation_error_rad[:, 0],
                               wrap_angle(run.yaw_rad[:, 0] - theta_w), atol=1e-9)
    eta = run.eta_m[:, 0]
    # sigma_0 = 0: the body does not turn at first, so theta~'(0) = -theta_w'(0).
    slope0 = -float(WAYPOINTS_WITH_HEADINGS.heading_profile.evaluate(0.0)[1])
    expected = second_order_response(eta, 0.3, slope0, params.k_p_orientation,
                                     params.k_v_orientation)
    assert np.max(np.abs(run.orientation_error_rad[:, 0] - expected)) < 2e-3
    assert np.max(np.abs(run.lateral_m[:, 0])) < 1e-3
    assert abs(run.orientation_error_rad[-1, 0]) < 2e-3
    assert np.ptp(theta_w) > 0.8  # the wanted heading really moved along the way


# The controller -------------------------------------------------------------------------------


def scooter_controller(path, orientation) -> ElasticPathController:
    return ElasticPathController(ControllerParameters(vehicle="scooter"), path=path,
                                 orientation=orientation)


def test_a_path_without_headings_is_refused_in_the_waypoint_mode_and_nothing_changes():
    with pytest.raises(ValueError, match="needs a waypoints path with headings_rad.*line"):
        scooter_controller(StraightLine(length_m=10.0), WAYPOINT_MODE)
    controller = scooter_controller(WAYPOINTS_WITH_HEADINGS, WAYPOINT_MODE)
    plain = WaypointPath(POINTS)
    assert "waypoints path gives none" in controller.orientation_problem(path=plain)
    with pytest.raises(ValueError, match="headings_rad"):
        controller.set_path(plain)
    assert controller.path is WAYPOINTS_WITH_HEADINGS
    # The other way round: the mode on a path without headings.
    other = scooter_controller(plain, OrientationProfile())
    assert other.orientation_problem(profile=WAYPOINT_MODE)
    with pytest.raises(ValueError, match="headings_rad"):
        other.update_parameters(orientation=WAYPOINT_MODE)
    assert other.orientation.mode is OrientationMode.PATH_RELATIVE
    assert other.orientation_problem() == ""


def test_switching_to_the_waypoint_mode_while_moving_waits_for_neutral():
    controller, tick, pushing = assert_a_switch_while_moving_waits_for_neutral(
        lambda controller: controller.update_parameters(orientation=WAYPOINT_MODE),
        path=WAYPOINTS_WITH_HEADINGS)
    moving = tick(5, pushing)
    assert moving.mode is not Mode.STOPPED
    # The tick's orientation error is the body's (yaw 0) against the path's heading at s.
    theta_w = WAYPOINTS_WITH_HEADINGS.heading_profile.evaluate(moving.s_m)[0]
    assert moving.orientation_error_rad == pytest.approx(wrap_angle(0.0 - theta_w), abs=1e-9)
