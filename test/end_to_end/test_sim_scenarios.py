"""The whole graph as `epc-ros sim` starts it (separate processes; composed into one process
where only the outcome matters: the same figures, faster); outcomes read from bags."""

import numpy as np
import pytest

from epc_ros.core.sim.scenario import load_scenario
from epc_ros.tools.identify import fit_lateral_response, state_series_from_bag
from epc_ros.tools.sim import resolve_scenario, run_scenario

from helpers.stops import assert_stops_within_deceleration

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="session")
def default_runs(default_scenario_run, tmp_path_factory):
    """The default scenario (wheelchair, sine path, obstacle, elastic) twice in lockstep: as
    separate processes (the session's run) and composed into one process. Session-scoped:
    xdist's loadgroup may run another module of the shared run's group between this module's
    tests, and a module fixture was then made twice (the composed run: 53 s more on CI)."""
    run_dir = tmp_path_factory.mktemp("default_composed")
    return [default_scenario_run,
            (run_dir, run_scenario(resolve_scenario("default"), run_dir, plot=False,
                                   composed=True))]  # the session's run draws the plot


def test_default_scenario_passes_the_obstacle_and_returns(default_runs):
    run_dir, summary = default_runs[0]
    assert summary["plant_exit_code"] == 0, summary
    assert summary["elastic_ticks"] > 0
    assert not summary["hit_obstacle"]
    assert summary["min_footprint_clearance_m"] > 0.0
    assert summary["max_abs_lateral_2m_after_release_m"] < 0.05
    assert_stops_within_deceleration(summary, load_scenario(resolve_scenario("default")))
    assert (run_dir / "run.png").stat().st_size > 10_000
    assert (run_dir / "bag" / "metadata.yaml").is_file()


def test_separate_and_composed_runs_give_the_same_figures_and_ticks(default_runs):
    """Lockstep is deterministic, and composition changes nothing but the speed: every figure
    of the summary and every recorded controller tick agree to 1e-9."""
    (first_dir, first), (second_dir, second) = default_runs
    assert second["plant_exit_code"] == 0 and set(second["exit_codes"]) == {"composed"}
    figures = [k for k, v in first.items() if isinstance(v, float)
               and not k.startswith("wall_time")]  # wall clock
    assert len(figures) >= 10
    for key in figures:
        assert second[key] == pytest.approx(first[key], abs=1e-9), key
    ticks = [state_series_from_bag(d / "bag") for d in (first_dir, second_dir)]
    for name in ("s", "y", "heading_error", "alpha_translation"):
        assert len(ticks[0][name]) == len(ticks[1][name]) > 1000, name
        np.testing.assert_allclose(ticks[1][name], ticks[0][name], rtol=0, atol=1e-9,
                                   err_msg=name)


@pytest.mark.parametrize("name", ["wheelchair_line_guided", "wheelchair_sine_guided"])
def test_guided_runs_converge(tmp_path, name):
    summary = run_scenario(resolve_scenario(name), tmp_path, plot=False, composed=True)
    assert summary["plant_exit_code"] == 0, summary
    assert_stops_within_deceleration(summary, load_scenario(resolve_scenario(name)))
    # |y| < 1 cm and |theta| < 1 deg from a stated path length on: 8 m of travel.
    assert summary["settling_distance_m"] < 8.0, summary
    # The configured dynamics on the lagging simulated drive, fitted on the recorded ticks
    # (issue 13's fit): y'' + k_v y' + k_p y = 0 in path length, k_p = k_v = 4.
    series = state_series_from_bag(tmp_path / "bag")
    fit = fit_lateral_response(series["s"], series["y"], series["heading_error"],
                               series["curvature"], stiffness=4.0, damping=4.0,
                               alpha=series["alpha_translation"],
                               limits=series["limits_engaged"])
    assert abs(fit.stiffness - 4.0) <= 0.2 and abs(fit.damping - 4.0) <= 0.2, fit
    assert fit.residual <= 0.02 and fit.max_error_m <= 0.005 and fit.limits == 0, fit


def test_the_lyapunov_law_converges_with_its_lyapunov_function_falling(tmp_path):
    """controller.law: lyapunov in the graph, from 45 deg off the sine: converged within 8 m,
    and V = k_2 y^2 / 2 + theta^2 / 2 (k_2 = k_p = 4) falls on the recorded ticks while the
    wheelchair moves (the lagging drive lets it rise by a few 1e-6 of V0 between two ticks;
    the core proves the law's V-dot = -k_3 |v| theta^2 to 1e-9 on the ideal plant)."""
    name = "wheelchair_sine_guided_lyapunov"
    summary = run_scenario(resolve_scenario(name), tmp_path, plot=False, composed=True)
    assert summary["verdict"] == "pass", summary
    assert summary["settling_distance_m"] < 8.0, summary
    ticks = state_series_from_bag(tmp_path / "bag")
    moving = ticks["speed"] > 0.05
    lyapunov = 0.5 * 4.0 * ticks["y"][moving] ** 2 + 0.5 * ticks["heading_error"][moving] ** 2
    assert lyapunov[0] > 0.3  # theta0 = 45 deg: V0 = 0.31
    assert np.max(np.diff(lyapunov)) <= 1e-5 * lyapunov[0]
    assert lyapunov[-1] < 1e-6
    assert max(abs(ticks["y"])) < 0.16  # the linearizing law's peak here: 0.18 m (README)


# A lost joystick stream in realtime (the operator gone) is the fault campaign's "joystick
# lost" (test_faults.py): there at the campaign's 50 Hz, which a loaded two-core machine
# keeps up with; a 100 Hz realtime graph here fell 5 s behind the clock under load.
