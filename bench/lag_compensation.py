"""Benchmark 8: the wheelchair on its lagging drive, with and without lag compensation.

For ``wheelchair_line_guided`` and ``wheelchair_sine_guided`` (theta0 = 45 deg, k_p = k_v = 4,
v <= 0.8 m/s) the simulated graph's chain runs in-process (``epc_ros.tools.identify.
simulate_guided_run``: the same plant, encoders, odometry, controller and driver objects the
nodes wrap, ticked as lockstep does; a lockstep graph run gives the same figures). The drive's
true time constant is tau_true = ratio * 0.15 s, the controller's model stays at 0.15 s;
"uncompensated" is drive.time_constant_s = 0. Figures per run: the fitted a and b of
y'' = -a y - b y' (path length), its residual, the largest distance from the designed
response, |y| at the end, and the ratio of the command's RMS tick-to-tick change
(compensated / uncompensated). The encoders have 4096 counts per revolution and the odometry
tracks each wheel's angle inside its count (config/wheelchair.yaml); the compensated lead is
(tau + T/2) w_d-dot, T/2 the command hold's delay. The residual's floor from the fit itself
(the designed response sampled at the run's ticks) is reported.

Bars: at tau_true = tau_model a within 5 % of k_p, b within 5 % of k_v, residual <= 2 %,
max error <= 5 mm; every line run ends with |y| < 1 mm (on the sine a wrong model leaves a forced
error); compensated max error below the uncompensated one for ratios 0.75-2, at most 1.5x
at 0.5; RMS command change <= 1.5x; the driver's rate limits never shape the command.

Run: ``tools/with_env.sh .venv/bin/python bench/lag_compensation.py [--markdown]``
(``--markdown`` prints the README table).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Report  # noqa: E402

SCENARIOS = ("wheelchair_line_guided", "wheelchair_sine_guided")
RATIOS = (0.5, 0.75, 1.0, 1.5, 2.0)
MODEL_TAU_S = 0.15
GAIN = 4.0
REPOSITORY = Path(__file__).resolve().parents[1]


def run(scenario_name: str, *, true_tau_s: float, compensated: bool) -> dict:
    """One in-process run; its fit and command figures."""
    from epc_ros.core.sim.plant_models import WheelchairPlantParameters
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.core.sim.simulation import second_order_response
    from epc_ros.tools.identify import fit_lateral_response, simulate_guided_run
    from epc_ros.tools.rerun import controller_parameters

    scenario = load_scenario(REPOSITORY / "config" / "scenarios" / f"{scenario_name}.yaml")
    sets = [f"{name}={value}" for name, value in scenario.parameters_for("controller").items()]
    if not compensated:
        sets.append("drive.time_constant_s=0.0")
    values = controller_parameters(REPOSITORY / "config" / "wheelchair.yaml", sets)
    result = simulate_guided_run(
        scenario, values, plant=WheelchairPlantParameters(motor_time_constant_s=true_tau_s))
    gains = values["wheelchair"]
    fit = result.response(stiffness=gains.k_p, damping=gains.k_v)
    # The method's own floor: the designed response sampled at this run's ticks, fitted.
    first = int(np.argmax(result.alpha == 0.0))
    s = result.s_m - result.s_m[first]
    slope = np.tan(result.heading_error_rad[first])
    designed = second_order_response(np.maximum(s, 0.0), float(result.lateral_m[first]),
                                     slope, gains.k_p, gains.k_v)
    floor = fit_lateral_response(result.s_m, designed, result.heading_error_rad,
                                 np.zeros(s.size), stiffness=gains.k_p, damping=gains.k_v,
                                 alpha=result.alpha).residual
    return {"floor": floor, "a": fit.stiffness, "b": fit.damping, "residual": fit.residual,
            "max_error_m": fit.max_error_m, "limits": fit.limits,
            "end_lateral_m": float(abs(result.lateral_m[-1])),
            "tail_lateral_m": float(np.max(np.abs(result.lateral_m[-200:]))),
            "command_change": float(np.sqrt(np.mean(np.diff(result.turn_rate_rad_s)**2))),
            "driver_limited_ticks": int(np.count_nonzero(result.is_driver_limited))}


def main() -> int:
    report = Report("lag_compensation", "Wheelchair on its lagging drive: lag compensation")
    rows = []
    for name in SCENARIOS:
        for ratio in RATIOS:
            tau = ratio * MODEL_TAU_S
            plain = run(name, true_tau_s=tau, compensated=False)
            lead = run(name, true_tau_s=tau, compensated=True)
            rows.append((name, ratio, plain, lead))
            print(f"{name} tau_true/tau_model = {ratio:g}: uncompensated {plain}, "
                  f"compensated {lead}", flush=True)
    for name, ratio, plain, lead in rows:
        short = name.removeprefix("wheelchair_").removesuffix("_guided")
        label = f"{short}, tau_true/tau_model {ratio:g}"
        bound = 1.5 if ratio < 0.75 else 1.0
        report.add(f"{label}: max error, compensated", "mm", 1000 * lead["max_error_m"],
                   reference=f"uncompensated {1000 * plain['max_error_m']:.1f} mm",
                   bar=f"< {bound:g}x uncompensated" if bound == 1.0 else "<= 1.5x uncompensated",
                   passed=bool(lead["max_error_m"] < bound * plain["max_error_m"]
                               if bound == 1.0 else
                               lead["max_error_m"] <= bound * plain["max_error_m"]))
        if "line" in name:  # a pure transient: it must die out
            report.add(f"{label}: |y| at the end, compensated", "mm",
                       1000 * lead["end_lateral_m"],
                       reference=f"uncompensated {1000 * plain['end_lateral_m']:.2f} mm",
                       bar="< 1 mm", passed=bool(lead["end_lateral_m"] < 1e-3
                                                 and plain["end_lateral_m"] < 1e-3))
        else:  # a wrong model leaves a forced error that follows the curvature
            report.add(f"{label}: |y| at the end, compensated", "mm",
                       1000 * lead["end_lateral_m"],
                       reference=f"uncompensated {1000 * plain['end_lateral_m']:.2f} mm",
                       note="forced by the path's curvature")
        if ratio == 1.0:
            report.add(f"{short}: fitted a, compensated", "1/m^2", lead["a"],
                       reference=f"uncompensated {plain['a']:.2f}", bar="4 +- 5 %",
                       passed=bool(abs(lead["a"] - GAIN) <= 0.05 * GAIN))
            report.add(f"{short}: fitted b, compensated", "1/m", lead["b"],
                       reference=f"uncompensated {plain['b']:.2f}", bar="4 +- 5 %",
                       passed=bool(abs(lead["b"] - GAIN) <= 0.05 * GAIN))
            report.add(f"{short}: fit residual, compensated", "%", 100 * lead["residual"],
                       reference=f"uncompensated {100 * plain['residual']:.1f} %",
                       bar="<= 2 %", passed=bool(lead["residual"] <= 0.02))
            report.add(f"{short}: RMS command change, compensated / not", "x",
                       lead["command_change"] / plain["command_change"], bar="<= 1.5",
                       passed=bool(lead["command_change"] <= 1.5 * plain["command_change"]))
            report.add(f"{short}: ticks the driver's rate limit shaped, compensated", "ticks",
                       lead["driver_limited_ticks"], bar="0",
                       passed=lead["driver_limited_ticks"] == 0)
    for name, ratio, _, lead in rows:
        if ratio == 1.0:
            report.add(f"{name.removeprefix('wheelchair_').removesuffix('_guided')}: fit "
                       "residual of the designed response at the run's ticks", "%",
                       100 * lead["floor"], note="the fit method's own floor, no controller")
    report.write()
    if "--markdown" in sys.argv:
        print()
        print("| scenario | tau_true/tau_model | | a | b | residual | max error | |y| end |")
        print("|---|---|---|---|---|---|---|---|")
        for name, ratio, plain, lead in rows:
            for label, figures in (("uncompensated", plain), ("compensated", lead)):
                print(f"| {name} | {ratio:g} | {label} | {figures['a']:.2f} | "
                      f"{figures['b']:.2f} | {100 * figures['residual']:.1f} % | "
                      f"{1000 * figures['max_error_m']:.1f} mm | "
                      f"{1000 * figures['end_lateral_m']:.2f} mm |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
