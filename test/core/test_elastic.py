"""The elastic factor surfaces (Figs. 3.3, 4.3), the three F_perp methods, the steady deviation."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from epc_ros.core.control.elastic import (
    ElasticParameters,
    NormalInputMethod,
    elastic_factor,
    normal_input,
    steady_deviation,
)

FORCE = ElasticParameters(threshold=5.0, ramp=1.0, max_input=20.0, max_distance_m=2.0)
TORQUE = ElasticParameters(threshold=5.0, ramp=1.0, max_input=10.0, max_distance_m=2.0)


@pytest.mark.parametrize(
    ("force", "distance", "expected"),
    [
        (0.0, 0.0, 0.0),          # hands off: rigid
        (4.9, 0.0, 0.0),          # below the threshold: rigid
        (-4.9, 0.0, 0.0),
        (5.5, 0.0, 0.5 * 0.5 * ((5.5 / 20) ** 2 + 1)),   # half-way up the ramp
        (10.0, 0.0, 0.625),       # 0.5 * (0.25 - 0 + 1)
        (-10.0, 0.0, 0.625),      # symmetric in the input's sign
        (10.0, 1.0, 0.5),         # 0.5 * (0.25 - 0.25 + 1)
        (10.0, 2.0, 0.125),       # 0.5 * (0.25 - 1 + 1)
        (6.0, 2.0, 0.1),          # 0.045 clamped up to alpha_min
        (20.0, 0.0, 0.9),         # 1.0 clamped down to alpha_max
        (40.0, 5.0, 0.1),          # 0.5 * (4 - 6.25 + 1) < 0: clamped up
        (7.0, 3.0, 0.1),          # far from the path: the lower clamp
    ],
)
def test_translation_surface_fig_3_3(force, distance, expected):
    assert_allclose(elastic_factor(force, distance, FORCE), expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    ("torque", "distance", "expected"),
    [
        (0.0, 0.0, 0.0),
        (4.0, 0.5, 0.0),
        (6.0, 0.0, 0.68),          # 0.5 * (0.36 + 1)
        (8.0, 1.0, 0.695),         # 0.5 * (0.64 - 0.25 + 1)
        (-8.0, 1.0, 0.695),
        (10.0, 0.0, 0.9),
        (6.0, 2.0, 0.18),          # 0.5 * (0.36 - 1 + 1)
        (6.0, 4.0, 0.1),
    ],
)
def test_rotation_surface_fig_4_3(torque, distance, expected):
    assert_allclose(elastic_factor(torque, distance, TORQUE), expected, rtol=1e-12)


def test_factor_is_vectorized_and_matches_scalar():
    forces = np.linspace(-30, 30, 61)
    distances = np.linspace(0, 3, 61)
    vector = elastic_factor(forces, distances, FORCE)
    scalar = [elastic_factor(float(f), float(d), FORCE) for f, d in zip(forces, distances)]
    assert_allclose(vector, scalar)


def test_tremor_at_the_threshold_does_not_chatter():
    """A 10 Hz tremor of +-0.3 N around the 5 N threshold moves alpha only a little.

    With the thesis's indicator, alpha would jump between 0 and 0.1 twenty times a second.
    """
    time_s = np.arange(0.0, 2.0, 0.001)
    force = 5.0 + 0.3 * np.sin(2 * math.pi * 10.0 * time_s)
    alpha = elastic_factor(force, 0.0, FORCE)
    assert alpha.max() <= 0.3 * 0.5 * ((5.3 / 20) ** 2 + 1) + 1e-12  # ramp * surface
    assert np.abs(np.diff(alpha)).max() < 0.02     # the indicator would jump by 0.1
    assert alpha.min() == 0.0


def test_factor_is_continuous_in_the_input():
    forces = np.linspace(0.0, 30.0, 300001)
    alpha = elastic_factor(forces, 0.3, FORCE)
    step = forces[1] - forces[0]
    # Lipschitz: slope at most ramp's 0.9/1 N or the surface's F/F_m^2.
    assert np.abs(np.diff(alpha)).max() <= 1.0 * step + 1e-12


def test_influence_falls_with_distance():
    distances = np.linspace(0.0, 5.0, 501)
    for force in (5.5, 8.0, 12.0, 19.0):
        alpha = elastic_factor(force, distances, FORCE)
        assert np.all(np.diff(alpha) <= 1e-15)
        assert alpha[0] > alpha[-1]


@pytest.mark.parametrize(
    ("method", "heading", "expected"),
    [
        (NormalInputMethod.PATH_NORMAL, 0.0, 0.6),
        (NormalInputMethod.VEHICLE_NORMAL, 0.0, 0.6),
        (NormalInputMethod.PROJECTED, 0.0, 0.6),
        # Heading 90 deg left of the path: the forward input points along the path normal.
        (NormalInputMethod.PATH_NORMAL, math.pi / 2, 1.0),
        (NormalInputMethod.VEHICLE_NORMAL, math.pi / 2, 0.6),
        (NormalInputMethod.PROJECTED, math.pi / 2, 0.0),
        (NormalInputMethod.PATH_NORMAL, math.pi / 6, 0.5 + 0.6 * math.sqrt(3) / 2),
        (NormalInputMethod.PROJECTED, math.pi / 6, 0.6 * math.sqrt(3) / 2),
        (NormalInputMethod.PROJECTED, -math.pi / 3, 0.3),
        (NormalInputMethod.PATH_NORMAL, -math.pi / 3, -math.sqrt(3) / 2 + 0.3),
    ],
)
def test_normal_input_methods(method, heading, expected):
    # input (1.0 forward, 0.6 left) in the base frame
    assert_allclose(normal_input(1.0, 0.6, heading, method), expected, atol=1e-12)


def test_normal_input_is_the_world_vector_dotted_with_the_path_normal():
    rng = np.random.default_rng(3)
    for _ in range(100):
        yaw, tangent = rng.uniform(-math.pi, math.pi, 2)
        forward, lateral = rng.normal(size=2)
        world = np.array([forward * math.cos(yaw) - lateral * math.sin(yaw),
                          forward * math.sin(yaw) + lateral * math.cos(yaw)])
        path_normal = np.array([-math.sin(tangent), math.cos(tangent)])
        theta = yaw - tangent
        assert_allclose(normal_input(forward, lateral, theta, NormalInputMethod.PATH_NORMAL),
                        world @ path_normal, atol=1e-12)


def test_steady_deviation_exists_is_unique_and_grows_with_the_input():
    params = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0, max_distance_m=10.0)
    previous = 0.0
    for force in np.linspace(0.21, 1.5, 30):
        root = steady_deviation(force, params, k_p=1.0, k_f=1.0)
        ys = np.linspace(0.0, 40.0, 40001)
        alpha = elastic_factor(force, ys, params)
        excess = (1 - alpha) * ys - alpha * force
        assert np.count_nonzero(np.diff(np.sign(excess)) != 0) == 1       # one crossing
        assert abs(ys[np.argmax(excess > 0)] - root) < 2e-3
        assert root > previous
        previous = root
    assert steady_deviation(-0.6, params, k_p=1.0, k_f=1.0) == pytest.approx(
        -steady_deviation(0.6, params, k_p=1.0, k_f=1.0))
    assert steady_deviation(0.1, params, k_p=1.0, k_f=1.0) == 0.0       # below threshold


@pytest.mark.parametrize(
    "changes",
    [
        {"threshold": -1.0},
        {"ramp": 0.0},
        {"max_input": float("nan")},
        {"max_distance_m": 0.0},
        {"alpha_min": 0.95},
        {"alpha_max": 1.5},
        {"threshold": "5"},
    ],
)
def test_bad_parameters_are_rejected_with_the_name(changes):
    name = next(iter(changes))
    with pytest.raises(ValueError, match=name.split("_")[0]):
        ElasticParameters(**changes)
