"""Thesis section 3.1 in closed loop, on both deployed configs (README "Elastic feel").

Each requirement is a named test on the chain the graph runs, in process and in lockstep:
the person's input -> JoystickShaper / WrenchShaper -> ElasticPathController (gains from
config/wheelchair.yaml, config/scooter.yaml) -> driver -> plant, the pose from the plant's
ground truth (wheelchair) or the odometry node's fusion (Scooter). Steady points are the mean
ground-truth deviation over the last 2 s of a constant input on a long line (R2: of each
plateau of one input stepping up through five).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from epc_ros.core.analysis.run_metrics import Obstacle, footprint_clearance
from epc_ros.core.control.controller import (
    CONTROLLER_SCHEMAS,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
)
from epc_ros.core.control.driver_logic import (
    DriverParameters,
    WheelDriver,
)
from epc_ros.core.control.elastic import (
    DampingScaling,
    NoEquilibriumError,
    elastic_factor,
    hold_input,
    steady_deviation,
)
from epc_ros.core.control.scooter_control import steering_nearest
from epc_ros.core.geometry.path_geometry import StraightLine
from epc_ros.core.input.input_shaping import (
    JoystickShaper,
    WrenchShaper,
    WrenchShaperParameters,
)
from epc_ros.core.kinematics.scooter_geometry import ScooterGeometry
from epc_ros.core.sim.operator_behaviour import WalkingPace, forward_push_force_n
from epc_ros.core.sim.operator_model import operator_input
from epc_ros.core.sim.plant_models import (
    WheelchairPlant,
    WheelchairPlantParameters,
)
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph.nodes import flat_parameters, node_block
from epc_ros.tools.in_process import CHAIN_NODES, ScooterChain, node_values

from helpers.scooter_chain import SCENARIO as SCOOTER_OBSTACLE_SCENARIO
from helpers.scooter_chain import XDIST_GROUP as SCOOTER_OBSTACLE_RUNS_GROUP
from helpers.scooter_chain import line_obstacle_run

CONFIG = Path(__file__).resolve().parents[2] / "config"
NS_PER_S = 1_000_000_000
STEP_NS = 10_000_000
LINE = StraightLine(length_m=80.0)
PACE = WalkingPace(speed_mps=0.65, gain_n_per_mps=40.0, max_force_n=40.0)
SCOOTER_FORWARD_N = 9.0


def controller_values(vehicle: str, overrides: dict | None = None) -> dict:
    """{prefix: schema} from config/<vehicle>.yaml's controller block, with overrides."""
    block = node_block(yaml.safe_load((CONFIG / f"{vehicle}.yaml").read_text()), "controller")
    for name, value in (overrides or {}).items():
        prefix, _, field = name.rpartition(".")
        (block.setdefault(prefix, {}) if prefix else block)[field] = value
    values = {}
    for prefix, schema in CONTROLLER_SCHEMAS.items():
        fields = ({k: v for k, v in block.items() if not isinstance(v, dict)} if not prefix
                  else dict(block.get(prefix, {})))
        fields = {k: v for k, v in fields.items()
                  if k in schema.__dataclass_fields__}
        values[prefix] = schema(**fields)
    return values


def gains(vehicle: str, overrides: dict | None = None):
    """(elastic surface, k_p, k_f, saturation) of the translation channel."""
    values = controller_values(vehicle, overrides)
    law = values[vehicle]
    k_p = law.k_p if vehicle == "wheelchair" else law.k_p_lateral
    return values["elastic_translation"], k_p, law.k_f, law.max_restoring_deviation_m


def run_wheelchair(person, *, path=LINE, start=(0.0, 0.0, 0.0), duration_s=20.0,
                   overrides=None) -> dict:
    """One run of the wheelchair chain; ``person(t, s) -> (forward, lateral)`` raw axes."""
    values = controller_values("wheelchair", overrides)
    geometry = values["wheelchair_geometry"]
    base = WheelchairPlant(geometry, WheelchairPlantParameters(), initial_pose=start)
    shaper = JoystickShaper()
    core = ElasticPathController(
        values[""], wheelchair=values["wheelchair"],
        elastic_translation=values["elastic_translation"], drive=values["drive"],
        wheelchair_geometry=geometry, path=path)
    wheels = WheelDriver(geometry, DriverParameters(), start_ns=0)
    rows = []
    s_now = 0.0
    for index in range(round(duration_s * NS_PER_S / STEP_NS) + 1):
        now = index * STEP_NS
        x, y, yaw = (float(v) for v in base.pose)
        pose = PoseSample(now, x, y, yaw, float(base.twist[0]))
        forward, lateral = person(now / NS_PER_S, s_now)
        shaped = shaper.update(float(forward), float(lateral), stamp_ns=now, now_ns=now)
        intent = IntentSample(now, shaped.forward, shaped.forward, shaped.lateral, 0.0,
                              shaped.ok)
        out = core.step(now, pose, intent)
        s_now = out.s_m
        command = wheels.command(out.speed_mps, out.turn_rate_rad_s, time_ns=now,
                                 received_ns=now)
        rows.append((now / NS_PER_S, x, y, yaw, out.s_m, out.lateral_m, out.alpha_translation,
                     int(out.mode), out.limits, out.speed_mps, shaped.forward, shaped.lateral))
        base.set_command(now, *command.as_tuple())
        base.step(STEP_NS / NS_PER_S)
    names = ("t", "x", "y", "yaw", "s", "lateral", "alpha", "mode", "limits", "speed",
             "forward", "shaped_lateral")
    return {name: np.array(column) for name, column in zip(names, zip(*rows))}


def scooter_chain_values(overrides: dict | None = None) -> dict:
    """{node: {slot: schema}} of the Scooter chain's nodes from config/scooter.yaml, the
    controller's with ``overrides`` ({dotted ROS name: value})."""
    document = yaml.safe_load((CONFIG / "scooter.yaml").read_text())
    values = {}
    for name in CHAIN_NODES:
        section = flat_parameters(node_block(document, name))
        if name == "controller":
            section.update(overrides or {})
        values[name] = node_values(name, VehicleKind.SCOOTER, section)
    return values


def run_scooter(person, *, path=LINE, start=(0.0, 0.0, 0.0), duration_s=20.0,
                overrides=None) -> dict:
    """One run of the Scooter chain (``in_process.ScooterChain``); ``person(t, s) ->
    (forward N, lateral N, torque N*m)``, the forward push regulated to walking pace as the
    operator node does."""
    chain = ScooterChain(scooter_chain_values(overrides), path, start)
    plant = chain.plant
    rows = []
    s_now = 0.0
    for _ in range(round(duration_s * NS_PER_S / STEP_NS) + 1):
        now = plant.time_ns
        x, y, yaw = plant.pose
        forward, lateral, torque = person(now / NS_PER_S, s_now)
        push = (forward_push_force_n(PACE, forward, math.hypot(*plant.twist[:2])) if forward
                else 0.0)
        step = chain.step((push, lateral, torque))
        out = step.output
        s_now = out.s_m
        true_lateral = float(path.project(x, y, s_hint_m=max(s_now, 0.0)).lateral_m)
        rows.append((now / NS_PER_S, x, y, yaw, out.s_m, true_lateral, out.alpha_translation,
                     int(out.mode), out.limits, out.speed_mps, step.intent.force_x,
                     step.intent.force_y))
        chain.advance(step, STEP_NS / NS_PER_S)
    names = ("t", "x", "y", "yaw", "s", "lateral", "alpha", "mode", "limits", "speed",
             "forward", "shaped_lateral")
    return {name: np.array(column) for name, column in zip(names, zip(*rows))}


def _held(value, onset_s=1.0, ramp_s=1.0):
    """A constant input from onset_s, reached over ramp_s (raised cosine)."""
    def profile(t):
        if t < onset_s:
            return 0.0
        phase = min((t - onset_s) / ramp_s, 1.0)
        return value * 0.5 * (1.0 - math.cos(math.pi * phase))
    return profile


def _staircase(values, onset_s, first_end_s, hold_s, ramp_s=1.0):
    """``values`` one after the other: the first as ``_held`` gives it until first_end_s,
    each next reached from the one before over ramp_s (raised cosine) and held hold_s.
    Returns (profile, the end of each plateau in s)."""
    first = _held(values[0], onset_s, ramp_s)
    ends = [first_end_s + k * (ramp_s + hold_s) for k in range(len(values))]

    def profile(t):
        if t <= ends[0]:
            return first(t)
        k = min(int((t - ends[0]) // (ramp_s + hold_s)) + 1, len(values) - 1)
        phase = min((t - ends[k - 1]) / ramp_s, 1.0)
        return values[k - 1] + (values[k] - values[k - 1]) * 0.5 * (1.0 - math.cos(
            math.pi * phase))
    return profile, ends


def wheelchair_input(profile, **kwargs):
    """The wheelchair chain, full forward from 0.5 s, ``profile(t)`` the lateral axis."""
    return run_wheelchair(lambda t, s: (1.0 if t >= 0.5 else 0.0, profile(t)), **kwargs)


def scooter_input(profile, **kwargs):
    """The Scooter chain, the walking push from 1 s, ``profile(t)`` the lateral force (N)."""
    return run_scooter(lambda t, s: (SCOOTER_FORWARD_N if t >= 1.0 else 0.0, profile(t), 0.0),
                       **kwargs)


def wheelchair_constant(lateral, **kwargs):
    return wheelchair_input(_held(lateral, onset_s=ONSET["wheelchair"]), **kwargs)


def scooter_constant(lateral_n, **kwargs):
    return scooter_input(_held(lateral_n, onset_s=ONSET["scooter"]), **kwargs)


def steady(run, window_s=2.0, end_s=None) -> float:
    """Mean deviation over the window_s up to end_s (default: the run's end)."""
    end_s = run["t"][-1] if end_s is None else end_s
    return float(np.mean(run["lateral"][(run["t"] >= end_s - window_s)
                                        & (run["t"] <= end_s)]))


RUNNERS = {"wheelchair": wheelchair_constant, "scooter": scooter_constant}
STAIRCASE_RUNNERS = {"wheelchair": wheelchair_input, "scooter": scooter_input}
ONSET = {"wheelchair": 1.0, "scooter": 2.0}
"""When the lateral input starts (s)."""
# Five constant inputs per vehicle, up to full input F_m (joystick units; N).
INPUTS = {"wheelchair": (0.25, 0.4, 0.55, 0.75, 1.0), "scooter": (10.0, 16.0, 22.0, 30.0, 40.0)}
DURATION = {"wheelchair": 22.0, "scooter": 24.0}
"""The first plateau's end (s): from zero, the slowest to settle (near the threshold)."""
STEP_HOLD_S = {"wheelchair": 8.0, "scooter": 10.0}
"""How long each later input is held after its 1 s ramp from the one before (s). Measured:
each plateau's mean over its last 2 s is the from-zero run's (one run per input, DURATION
long) within 2e-4 on the wheelchair and 6e-4 on the Scooter (relative), against R2's 2 %;
the first plateau is the from-zero run itself."""


# The tests reading steady_points share one xdist worker, so that its run per vehicle
# (68 s of Scooter time) is made once, not once per worker that runs one of them.
STEADY_POINTS_GROUP = pytest.mark.xdist_group("test_elastic_feel.steady_points")
# Likewise the tests reading the default scenario's run (wheelchair_scenario_run).
DEFAULT_RUN_GROUP = pytest.mark.xdist_group("test_elastic_feel.default_scenario")


@functools.cache
def steady_points(vehicle: str) -> tuple[float, ...]:
    """The steady deviation of each of INPUTS[vehicle] (m): one run stepping through them."""
    profile, ends = _staircase(INPUTS[vehicle], ONSET[vehicle], DURATION[vehicle],
                               STEP_HOLD_S[vehicle])
    run = STAIRCASE_RUNNERS[vehicle](profile, duration_s=ends[-1])
    return tuple(steady(run, end_s=end) for end in ends)


VEHICLES = ("wheelchair", "scooter")


# R1 -----------------------------------------------------------------------------------------


R1_CASES = [(vehicle, offset, theta0) for vehicle in VEHICLES
            for offset, theta0 in ((0.5, math.pi / 4), (0.5, -math.pi / 4),
                                   (-0.5, math.pi / 4), (-0.5, -math.pi / 4))]
R1_CASES += [("scooter", 0.5, 0.0), ("scooter", -0.5, 0.0)]
# (From the splay pose with the body at -45 deg the steering motors take the axle the law
# commands by its other representative, phi - pi: the controller reads the motion nearest
# its own command, ``scooter_control.steering_nearest``, so M keeps rolling forward.)


@pytest.mark.long_closed_loop
@pytest.mark.parametrize(("vehicle", "offset", "theta0"), R1_CASES)
def test_r1_guided_mode_tracks_the_path(vehicle, offset, theta0):
    if vehicle == "wheelchair":
        run = run_wheelchair(lambda t, s: (1.0 if t >= 0.5 else 0.0, 0.0),
                             start=(0.0, offset, theta0), duration_s=16.0)
    else:
        run = run_scooter(lambda t, s: (SCOOTER_FORWARD_N if t >= 1.0 else 0.0, 0.0, 0.0),
                          start=(0.0, offset, theta0), duration_s=20.0)
    assert np.all(run["alpha"] == 0.0)
    settled = run["s"] > 6.0
    assert np.any(settled)
    assert np.abs(run["lateral"][settled]).max() < 0.02
    assert abs(run["lateral"][-1]) < 0.005
    assert abs(math.remainder(run["yaw"][-1], 2 * math.pi)) < math.radians(1.0)


def test_a_steering_reading_is_one_motion_in_either_representative():
    # (phi, sigma, v) and (phi - pi, -sigma, -v): the same velocity of M and body turn rate.
    phi, sigma, v = -2.27, -0.05, -0.24
    angle, curvature, speed = steering_nearest(phi, sigma, v, reference_angle_rad=0.79)
    assert angle == pytest.approx(phi + math.pi)
    assert speed * math.cos(angle) == pytest.approx(v * math.cos(phi))
    assert speed * math.sin(angle) == pytest.approx(v * math.sin(phi))
    assert speed * curvature == pytest.approx(v * sigma)
    assert steering_nearest(phi, sigma, v, reference_angle_rad=-2.0) == (phi, sigma, v)
    assert steering_nearest(0.1, sigma, v, reference_angle_rad=0.1 + 2 * math.pi)[1:] == (
        sigma, v)


# R2 and steady_deviation --------------------------------------------------------------------


@STEADY_POINTS_GROUP
@pytest.mark.long_closed_loop
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_r2_steady_deviation_strictly_increases_with_the_input(vehicle):
    points = steady_points(vehicle)
    assert np.all(np.diff(points) > 0.0), points
    assert points[0] > 0.1


@STEADY_POINTS_GROUP
@pytest.mark.long_closed_loop
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_steady_deviation_matches_the_closed_loop_within_2_percent(vehicle):
    surface, k_p, k_f, saturation = gains(vehicle)
    for value, simulated in zip(INPUTS[vehicle], steady_points(vehicle)):
        predicted = steady_deviation(value, surface, k_p=k_p, k_f=k_f, saturation_m=saturation)
        assert simulated == pytest.approx(predicted, rel=0.02), (value, simulated, predicted)
        # F_hold inverts it: the input that holds the simulated deviation is the input.
        assert hold_input(simulated, surface, k_p=k_p, k_f=k_f,
                          saturation_m=saturation) == pytest.approx(value, rel=0.02)


def test_steady_deviation_respects_the_saturation_and_says_when_there_is_none():
    # The deployed wheelchair before this change: D_m = 10 m against k_f F_m / k_p = 1 m.
    surface, _, _, _ = gains("wheelchair", {"elastic_translation.max_distance_m": 10.0})
    free = steady_deviation(0.8, surface, k_p=4.0, k_f=4.0)
    saturated = steady_deviation(0.8, surface, k_p=4.0, k_f=4.0, saturation_m=2.0)
    assert free == pytest.approx(2.83, abs=0.01)
    assert saturated == pytest.approx(4.60, abs=0.01)
    # Far from the path alpha = alpha_min = 0.1: 0.1 * k_f * F >= 0.9 * k_p * y_sat has no
    # equilibrium (the spring cannot hold the input, the deviation grows for ever).
    with pytest.raises(NoEquilibriumError, match="no equilibrium"):
        steady_deviation(1.0, surface, k_p=4.0, k_f=4.0 * 9 * 2.0, saturation_m=2.0)
    assert steady_deviation(-0.8, surface, k_p=4.0, k_f=4.0, saturation_m=2.0) == -saturated


# R3 -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_r3_no_deformation_below_the_threshold_under_10hz_tremor(vehicle):
    surface, _, _, _ = gains(vehicle)
    peak = 0.9 * surface.threshold

    def lateral(t):
        # A held input at 75 % of the threshold plus 10 Hz tremor up to 90 % of it.
        if t < 1.0:
            return 0.0
        return 0.75 * surface.threshold + 0.15 * surface.threshold * math.sin(20 * math.pi * t)

    if vehicle == "wheelchair":
        run = run_wheelchair(lambda t, s: (1.0 if t >= 0.5 else 0.0, lateral(t)),
                             duration_s=12.0)
    else:
        run = run_scooter(lambda t, s: (SCOOTER_FORWARD_N if t >= 1.0 else 0.0,
                                        lateral(t), 0.0), duration_s=12.0)
    assert np.max(np.abs(run["shaped_lateral"])) <= peak + 1e-9
    assert np.max(np.abs(run["shaped_lateral"])) > 0.5 * surface.threshold  # it got through
    assert np.all(run["alpha"] == 0.0)
    # (the Scooter's tyres slip sideways by about a millimetre under the held push)
    assert np.max(np.abs(run["lateral"])) < (1e-3 if vehicle == "wheelchair" else 3e-3)


# R4 -------------------------------------------------------------------------------------------


# D_m and the spring saturation at 50 m, full input; k_f lowered so that the deviation,
# 9 k_f F_m / k_p at alpha = 0.9, is reached within the run (6.75 m and 7.2 m), and the
# damping scaled by sqrt(1 - alpha) (the steady state does not depend on it; unscaled, the
# loop at alpha = 0.9 has a damping ratio of 3.2 and creeps toward it for a minute).
R4 = {"wheelchair": {"elastic_translation.max_distance_m": 50.0,
                     "wheelchair.max_restoring_deviation_m": 50.0, "wheelchair.k_f": 3.0,
                     "wheelchair.elastic_damping": "sqrt_one_minus_alpha"},
      "scooter": {"elastic_translation.max_distance_m": 50.0,
                  "scooter.max_restoring_deviation_m": 50.0, "scooter.k_f": 0.08,
                  "scooter.elastic_damping": "sqrt_one_minus_alpha"}}


@pytest.mark.long_closed_loop
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_r4_no_clamp_on_the_deviation(vehicle):
    overrides = R4[vehicle]
    surface, k_p, k_f, saturation = gains(vehicle, overrides)
    predicted = steady_deviation(surface.max_input, surface, k_p=k_p, k_f=k_f,
                                 saturation_m=saturation)
    assert predicted >= 5.0
    run = RUNNERS[vehicle](surface.max_input, duration_s=45.0, overrides=overrides)
    assert steady(run) == pytest.approx(predicted, rel=0.02)


# R5 -------------------------------------------------------------------------------------------


def compliance_curve(vehicle: str, overrides: dict | None = None, count: int = 60):
    """(y, F_hold(y), dy/dF_hold) from the deviation at threshold + ramp to y_full."""
    surface, k_p, k_f, saturation = gains(vehicle, overrides)
    kwargs = dict(k_p=k_p, k_f=k_f, saturation_m=saturation)
    low = steady_deviation(surface.threshold + surface.ramp, surface, **kwargs)
    full = steady_deviation(surface.max_input, surface, **kwargs)
    y = np.linspace(low, full, count)
    force = np.array([hold_input(value, surface, **kwargs) for value in y])
    return y, force, np.diff(y) / np.diff(force), full, saturation


@pytest.mark.parametrize("vehicle", VEHICLES)
def test_r5_the_compliance_falls_with_the_deviation_so_the_path_is_felt(vehicle):
    y, _, compliance, full, saturation = compliance_curve(vehicle)
    assert full >= 1.5
    assert saturation > full
    # Non-increasing, with 5 % tolerance between any two points of the curve.
    assert np.all(compliance[1:] <= 1.05 * np.minimum.accumulate(compliance)[:-1])
    assert compliance[-1] < 0.95 * compliance[0]  # and it does fall


def test_r5_fails_with_the_thesis_sized_d_m():
    # D_m = 10 m against k_f F_m / k_p = 1 m: the compliance grows with the deviation.
    _, _, compliance, _, _ = compliance_curve(
        "wheelchair", {"elastic_translation.max_distance_m": 10.0, "wheelchair.k_f": 4.0,
                       "wheelchair.max_restoring_deviation_m": 20.0})
    assert compliance[-1] > 2.0 * compliance[0]


def test_f_hold_is_linear_when_d_m_is_k_f_f_m_over_k_p():
    surface, k_p, k_f, _ = gains("wheelchair", {"elastic_translation.max_distance_m": 2.0})
    for y in (0.5, 1.0, 1.5, 1.9):
        assert hold_input(y, surface, k_p=k_p, k_f=k_f) == pytest.approx(k_p / k_f * y,
                                                                            rel=1e-9)


# Damping ------------------------------------------------------------------------------------


def test_damping_keeps_the_method2_peak_within_5_percent_of_its_steady_deviation():
    scenario = load_scenario(CONFIG / "scenarios" / "wheelchair_methods_method2.yaml")
    overrides = {"normal_input_method": 2}
    run = run_scenario_wheelchair(scenario, overrides)
    y = run["lateral"]
    final = steady(run)
    assert final > 0.5
    assert y.max() <= 1.05 * final
    thesis = run_scenario_wheelchair(
        scenario, {**overrides, "wheelchair.elastic_damping": DampingScaling.ONE_MINUS_ALPHA})
    assert thesis["lateral"].max() > 1.05 * steady(thesis)  # the thesis's scaling overshoots


@DEFAULT_RUN_GROUP
def test_the_return_after_release_crosses_the_path_by_at_most_5_percent():
    _, run = wheelchair_scenario_run("default")
    released = np.flatnonzero(run["alpha"] > 0.0)[-1] + 1
    at_release = run["lateral"][released]
    after = run["lateral"][released:] * math.copysign(1.0, at_release)
    assert abs(at_release) > 0.3
    assert -after.min() <= 0.05 * abs(at_release)


# Scenarios ------------------------------------------------------------------------------------


def scenario_overrides(scenario) -> dict:
    return dict(scenario.parameters.get("controller", {}))


def run_scenario_wheelchair(scenario, overrides=None) -> dict:
    def person(t, s):
        sample = operator_input(scenario.operator, t, s)
        return sample.forward, sample.lateral
    return run_wheelchair(person, path=scenario.path, start=scenario.start_pose,
                          duration_s=scenario.duration_s, overrides=overrides)


def run_scenario_scooter(scenario, overrides=None) -> dict:
    def person(t, s):
        sample = operator_input(scenario.operator, t, s)
        return sample.forward, sample.lateral, sample.torque
    return run_scooter(person, path=scenario.path, start=scenario.start_pose,
                       duration_s=scenario.duration_s, overrides=overrides)


@functools.cache
def wheelchair_scenario_run(name: str) -> tuple:
    """(scenario, run) of a bundled wheelchair scenario, made once per process (the default
    scenario's is read by two tests: :data:`DEFAULT_RUN_GROUP`); the columns are read-only."""
    scenario = load_scenario(CONFIG / "scenarios" / f"{name}.yaml")
    run = run_scenario_wheelchair(scenario, scenario_overrides(scenario))
    for column in run.values():
        column.setflags(write=False)
    return scenario, run


def scenario_clearance(name: str) -> float:
    scenario = load_scenario(CONFIG / "scenarios" / f"{name}.yaml")
    vehicle = getattr(scenario.vehicle, "value", scenario.vehicle)
    if vehicle == "wheelchair":
        from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
        _, run = wheelchair_scenario_run(name)
        footprint = WheelchairGeometry().footprint_vertices()
    else:
        if name == SCOOTER_OBSTACLE_SCENARIO.stem:
            # The graph's chain on it, test_scooter_closed_loop.py's obstacle_run (made once).
            _, run = line_obstacle_run("designed")
        else:
            run = run_scenario_scooter(scenario, scenario_overrides(scenario))
        footprint = ScooterGeometry().footprint_vertices()
    obstacles = [Obstacle(o.x_m, o.y_m, o.radius_m) for o in scenario.obstacles]
    return float(footprint_clearance(run["x"], run["y"], run["yaw"], footprint, obstacles))


@pytest.mark.long_closed_loop
@pytest.mark.parametrize("name", [pytest.param("default", marks=DEFAULT_RUN_GROUP),
                                  "wheelchair_short_elastic",
                                  pytest.param("scooter_line_obstacle",
                                               marks=SCOOTER_OBSTACLE_RUNS_GROUP)])
def test_the_elastic_scenarios_pass_their_obstacles_with_10_cm_clearance(name):
    assert scenario_clearance(name) >= 0.1


# One threshold, independent axes ------------------------------------------------------------

# Thesis Table 5.1, rows a-i: raw lateral X, raw forward Y, movement, elastic.
TABLE_5_1 = [
    ("a", +0.5, +0.5, 1, True), ("b", -0.5, +0.5, 1, True), ("c", -0.5, -0.5, -1, True),
    ("d", +0.5, -0.5, -1, True), ("e", +0.5, 0.0, 0, True), ("f", -0.5, 0.0, 0, True),
    ("g", 0.0, +0.5, 1, False), ("h", 0.0, -0.5, -1, False), ("i", 0.0, 0.0, 0, False),
]


def standing_chair(forward, lateral, *, seconds=3.0):
    """Shaper -> controller with the chair held on the path (x = 5 m): the last tick's
    shaped axes and controller output, the axes held from 0.1 s on."""
    values = controller_values("wheelchair")
    shaper = JoystickShaper()
    core = ElasticPathController(
        values[""], wheelchair=values["wheelchair"],
        elastic_translation=values["elastic_translation"], drive=values["drive"],
        wheelchair_geometry=values["wheelchair_geometry"], path=LINE)
    for index in range(round(seconds * NS_PER_S / STEP_NS) + 1):
        now = index * STEP_NS
        axes = (forward, lateral) if now >= 100_000_000 else (0.0, 0.0)
        shaped = shaper.update(*axes, stamp_ns=now, now_ns=now)
        out = core.step(now, PoseSample(now, 5.0, 0.0, 0.0, 0.0),
                        IntentSample(now, shaped.forward, shaped.forward, shaped.lateral, 0.0,
                                     shaped.ok))
    return shaped, out


@pytest.mark.parametrize(("row", "lateral", "forward", "direction", "elastic"), TABLE_5_1)
def test_table_5_1_through_the_shaper_and_the_controller(row, lateral, forward, direction,
                                                         elastic):
    shaped, out = standing_chair(forward, lateral)
    assert np.sign(out.speed_mps) == direction, row
    assert (out.mode is Mode.ELASTIC) is elastic, row
    assert (out.alpha_translation > 0.0) is elastic, row
    assert shaped.motion.is_elastic is elastic, row   # elastic_requested: X outside the deadzone


def test_full_forward_with_lateral_06_keeps_both_axes():
    shaped, out = standing_chair(1.0, 0.6, seconds=6.0)
    assert shaped.forward == pytest.approx(1.0, abs=1e-6)
    assert shaped.lateral == pytest.approx(0.6, abs=1e-6)
    assert out.normal_input == pytest.approx(0.6, abs=1e-6)
    assert out.speed_mps == pytest.approx(controller_values("wheelchair")[""].max_speed_mps)


@pytest.mark.parametrize("lateral", [0.0, 0.3, -0.6, 1.0])
def test_each_shaped_joystick_axis_is_independent_of_the_other(lateral):
    reference = standing_chair(0.0, lateral, seconds=2.0)[0].lateral
    for forward in (-1.0, -0.4, 0.5, 1.0):
        shaped = standing_chair(forward, lateral, seconds=2.0)[0]
        assert shaped.lateral == pytest.approx(reference, abs=1e-9)
        alone = standing_chair(forward, 0.0, seconds=2.0)[0].forward
        assert shaped.forward == pytest.approx(alone, abs=1e-9)


def shaped_wrenches(forces):
    """WrenchShaper (deployed defaults) over sensor samples at 100 Hz after a 1 s tare."""
    shaper = WrenchShaper(WrenchShaperParameters(sensor_position_m=(0.0, 0.0),
                                                 handle_position_m=(0.0, 0.0)))
    samples = [(0.0, 0.0, 0.0)] * 100 + list(forces)
    return np.array([shaper.update(sample, stamp_ns=k * STEP_NS, now_ns=k * STEP_NS)
                     .wrench_in_base for k, sample in enumerate(samples)])[100:]


def crossing(applied, shaped, level):
    """The applied force where the shaped one first exceeds ``level`` (linear between
    samples: the 100 Hz samples of a 10 N/s ramp are 0.1 N apart)."""
    above = int(np.flatnonzero(shaped > level)[0])
    fraction = (level - shaped[above - 1]) / (shaped[above] - shaped[above - 1])
    return float(applied[above - 1] + fraction * (applied[above] - applied[above - 1]))


@pytest.mark.parametrize("rate_n_per_s", [2.0, 10.0])
def test_a_slow_push_from_hands_off_is_not_tared_away(rate_n_per_s):
    # Hands off, then a lateral ramp: below 4 N it still counts as hands off, and a tare
    # that took the window mean followed it for ever (any ramp under 16 N/s).
    surface = controller_values("scooter")["elastic_translation"]
    applied = np.arange(0.0, 10.0, rate_n_per_s * STEP_NS / NS_PER_S)
    shaped = shaped_wrenches([(0.0, f, 0.0) for f in applied])[:, 1]
    onset = crossing(applied, shaped, surface.threshold)
    assert onset == pytest.approx(5.0, abs=0.5)
    assert elastic_factor(float(shaped[-1]), 0.0, surface) > 0.0


def test_sensor_drift_with_the_hands_off_is_still_tared_away():
    shaper = WrenchShaper(WrenchShaperParameters(sensor_position_m=(0.0, 0.0),
                                                 handle_position_m=(0.0, 0.0)))
    rng = np.random.default_rng(14)
    drift = np.array([0.5, -0.5, 0.05])                 # N, N, N*m over 10 s
    samples = ([np.zeros(3)] * 100 + [drift * k / 1000 for k in range(1000)]
               + [drift] * 100)
    for k, sample in enumerate(samples):
        noisy = sample + rng.normal(0.0, [0.05, 0.05, 0.005])
        shaped = shaper.update(noisy, stamp_ns=k * STEP_NS, now_ns=k * STEP_NS)
        assert shaped.is_hands_off and np.all(shaped.wrench_in_base == 0.0)
    assert shaped.bias_in_sensor == pytest.approx(drift, abs=0.02)


def test_the_force_threshold_acts_on_the_applied_force():
    surface = controller_values("scooter")["elastic_translation"]
    applied = np.linspace(0.0, 10.0, 2001)            # 0.5 N/s: a slow ramp
    # The hands are on the handle (the 9 N walking push); from hands off, see
    # test_a_slow_push_from_hands_off_is_not_tared_away.
    shaped = shaped_wrenches([(SCOOTER_FORWARD_N, f, 0.0) for f in applied])
    alpha = np.array([elastic_factor(f, 0.0, surface) for f in shaped[:, 1]])
    onset = applied[np.flatnonzero(alpha > 0.0)[0]]
    assert onset == pytest.approx(5.0, abs=0.5)


@pytest.mark.parametrize("forward_n", [0.0, 9.0, 30.0])
def test_the_shaped_lateral_force_does_not_depend_on_the_forward_push(forward_n):
    shaped = shaped_wrenches([(forward_n, 18.0, 0.0)] * 200)
    assert shaped[-1, 1] == pytest.approx(18.0, abs=1e-6)
    assert shaped[-1, 0] == pytest.approx(forward_n, abs=1e-6)
