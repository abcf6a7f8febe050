"""The wheelchair on its lagging drive: the bundled guided scenarios close the designed loop.

The in-process chain (``identify.simulate_guided_run``) is the simulated graph's own: the same
plant (lag 0.15 s, 6 rad/s^2, 4096-count encoders), odometry (tracking the angle inside each
count, as config/wheelchair.yaml sets it), controller and driver objects, ticked as lockstep
does.
"""

from pathlib import Path

import numpy as np
import pytest

from epc_ros.core.sim.plant_models import WheelchairPlantParameters
from epc_ros.core.sim.scenario import load_scenario
from epc_ros.core.sim.simulation import second_order_response
from epc_ros.tools.identify import fit_lateral_response, simulate_guided_run

pytest.importorskip("mcap")  # rerun.controller_parameters reads params through the bag tools

from epc_ros.tools.rerun import controller_parameters  # noqa: E402

REPOSITORY = Path(__file__).resolve().parents[2]
SCENARIOS = ("wheelchair_line_guided", "wheelchair_sine_guided")
K = 4.0


def _run(name, *, tau_s=None, compensated=True):
    scenario = load_scenario(REPOSITORY / "config" / "scenarios" / f"{name}.yaml")
    sets = [] if compensated else ["drive.time_constant_s=0.0"]
    values = controller_parameters(REPOSITORY / "config" / "wheelchair.yaml", sets)
    assert values["wheelchair"].k_p == K and values["wheelchair"].k_v == K
    assert values[""].max_speed_mps == 0.8
    plant = (WheelchairPlantParameters() if tau_s is None
             else WheelchairPlantParameters(motor_time_constant_s=tau_s))
    return simulate_guided_run(scenario, values, plant=plant)


def test_the_fit_recovers_the_designed_loop():
    s = np.linspace(0.0, 8.0, 1200) ** 1.3 / 8.0 ** 0.3  # uneven spacing, as ticks are
    y = second_order_response(s, 0.0, 1.0, K, K)
    fit = fit_lateral_response(s, y, np.full(s.size, np.pi / 4), np.zeros(s.size),
                               stiffness=K, damping=K)
    assert fit.stiffness == pytest.approx(K, rel=0.01)
    assert fit.damping == pytest.approx(K, rel=0.01)
    assert fit.residual < 0.02
    assert fit.max_error_m < 1e-4


@pytest.fixture(scope="module")
def runs():
    return {(name, compensated): _run(name, compensated=compensated)
            for name in SCENARIOS for compensated in (True, False)}


@pytest.mark.parametrize("name", SCENARIOS)
def test_compensated_loop_is_the_designed_one_on_the_lagging_drive(runs, name):
    run = runs[(name, True)]
    fit = run.response(stiffness=K, damping=K)
    assert abs(fit.stiffness - K) <= 0.05 * K
    assert abs(fit.damping - K) <= 0.05 * K
    assert fit.max_error_m <= 5e-3
    assert fit.limits == 0  # no limit bit in the fitted window (DRIVE_ACCELERATION included)
    assert not run.is_driver_limited.any()  # the driver's rate limits never clip the command
    # The motion itself (ground truth) is the designed response to within the fit's floor.
    truth = fit_lateral_response(run.true_s_m, run.true_lateral_m, run.heading_error_rad,
                                 run.curvature_per_m, stiffness=K, damping=K, alpha=run.alpha)
    assert truth.residual <= 0.02
    # Read through 4096-count encoders and tracked inside the counts, /epc/state's y adds
    # ~1 % of y'' noise to the fit's own floor of 1.1-1.2 %.
    assert fit.residual <= 0.02
    plain = runs[(name, False)].response(stiffness=K, damping=K)
    assert plain.max_error_m > 5 * fit.max_error_m
    assert abs(plain.stiffness - K) > 0.2 * K


@pytest.mark.parametrize("name", SCENARIOS)
def test_compensated_command_is_no_rougher(runs, name):
    change = {compensated: np.sqrt(np.mean(np.diff(runs[(name, compensated)].turn_rate_rad_s)**2))
              for compensated in (True, False)}
    assert change[True] <= 1.5 * change[False]


def test_ideal_encoders_leave_only_the_fits_floor():
    scenario = load_scenario(REPOSITORY / "config" / "scenarios" / "wheelchair_sine_guided.yaml")
    values = controller_parameters(REPOSITORY / "config" / "wheelchair.yaml", [])
    run = simulate_guided_run(scenario, values,
                              plant=WheelchairPlantParameters(encoder_counts_per_revolution=0))
    fit = run.response(stiffness=K, damping=K)
    assert fit.residual <= 0.02
    assert abs(fit.stiffness - K) <= 0.05 * K and abs(fit.damping - K) <= 0.05 * K


@pytest.mark.parametrize("ratio", [0.5, 0.75, 1.5, 2.0])
def test_compensation_is_robust_to_a_wrong_time_constant(ratio):
    # On the line the response is a pure transient, so it must die out; on the sine a wrong
    # model leaves a forced error of a few mm that follows the curvature (bench figures).
    name = "wheelchair_line_guided"
    tau = ratio * 0.15
    lead = _run(name, tau_s=tau)
    plain = _run(name, tau_s=tau, compensated=False)
    for result in (lead, plain):
        assert abs(result.lateral_m[-1]) < 1e-3
        # No limit cycle: the last 2 s stay within a millimetre.
        assert np.max(np.abs(result.lateral_m[-200:])) < 1e-3
    lead_error = lead.response(stiffness=K, damping=K).max_error_m
    plain_error = plain.response(stiffness=K, damping=K).max_error_m
    if ratio >= 0.75:
        assert lead_error < plain_error
    else:
        assert lead_error <= 1.5 * plain_error


@pytest.mark.parametrize("gain, tau, limit", [(1.0, 0.15, 6.0), (0.9, 0.25, 2.5)])
def test_drive_fit_recovers_the_simulated_drive(gain, tau, limit):
    from epc_ros.core.estimation.odometry_fusion import WheelchairGeometry
    from epc_ros.core.sim.plant_models import WheelchairPlant
    from epc_ros.tools.identify import acceleration_limit_text, fit_drive

    params = WheelchairPlantParameters(motor_time_constant_s=tau,
                                       max_wheel_acceleration_rad_per_s2=limit)
    base = WheelchairPlant(WheelchairGeometry(), params)
    step_ns = 10_000_000
    commands, stamps, angles = [], [], []
    for index in range(400):
        t = index * 0.01
        step = 2.0 if (t > 1.5 and limit < 6.0) else 0.0  # 2 rad/s / tau needs > 2.5 rad/s^2
        wanted = np.array([2.0 * np.sin(0.8 * t), 1.5 * (1.0 - np.cos(1.1 * t)) + step])
        stamps.append(base.time_ns)
        angles.append(base.encoder_positions)
        commands.append(wanted)
        base.set_command(base.time_ns, *(gain * wanted))
        base.step(step_ns / 1e9)
    fits = fit_drive(np.array(commands), np.array(stamps), np.array(angles))
    for fit in fits.values():
        assert fit.gain == pytest.approx(gain, rel=0.01)
        assert fit.time_constant_s == pytest.approx(tau, abs=0.005)
    right = fits["right_wheel_joint"]
    if limit < 6.0:  # the step asks 8 rad/s^2 of a 2.5 rad/s^2 drive: exciting
        assert right.max_acceleration_rad_per_s2 == pytest.approx(limit, rel=0.03)
        assert acceleration_limit_text(right) == f"{right.max_acceleration_rad_per_s2:.2f} rad/s^2"
    else:  # a gentle run: the limit is never reached, so it is not guessed
        assert right.max_acceleration_rad_per_s2 is None
        assert acceleration_limit_text(right).startswith("not identifiable from this bag")
