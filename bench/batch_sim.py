"""Benchmark 2: batch simulation, vectorized over N vehicles, in vehicle-steps per second.

``simulate_wheelchair`` with the full law (warm-started projection, normal input, elastic
factor, the wheelchair's law with its guards) for N = 1 ... 100,000 wheelchairs on the default
scenario's sine path, SAMPLED at 100 Hz with one RK4 step per control period (a vehicle-step is
one vehicle advanced 10 ms). The vehicles start spread over the first 10 m of the path, off it
and turned, and a joystick push acts between s = 3 m and 8 m, so part of them are elastic.
N = 1 is the scalar simulator (the float fast path). Each run is timed whole, including the
global projection that starts it. All N alternate over the repetitions; the N = 10,000 rate is
also measured on a straight line, where the path geometry costs least, and in CONTINUOUS timing
(the law at every RK stage, the proofs' timing). The bar rows use SAMPLED: the controller runs
sampled at its control rate and holds its command, as SAMPLED simulates. Its RK stages skip the
law (the command is held) but need s (the speed profile v(t, s) and the path length travelled,
eta' = |s'|). On a path the table of ``core.geometry.path_table`` covers (the sine and the line
here), SAMPLED runs the tabulated loop: per step one projection (Newton on the table from the s
the step before integrated) and the full law, its stages only c(s) from the table and the
Frenet kinematics integrated with the pose; no transcendental per vehicle and stage. Its step
runs compiled by numba (``core.sim.compiled_batch``: one loop over the vehicles per RK stage,
the law being the float path's own function), which compiles once per process: compiled here
before anything is timed. The same law, guards, elastic factor, normal input and RK4 at 10 ms
per vehicle-step as the projecting loop, which CONTINUOUS timing still runs (a projection at
every stage, where the law is).

Bars: >= 5 million vehicle-steps/s at N = 10,000, and >= 20x the scalar simulator's rate.

Run: ``tools/with_env.sh .venv/bin/python bench/batch_sim.py``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Report, alternate, summarize  # noqa: E402

REPETITIONS = 5
COUNTS = (1, 10, 100, 1_000, 10_000, 100_000)
VEHICLE_STEPS_PER_RUN = 600_000
SCALAR_STEPS = 1_000
STEP_S = 0.01
RATE_BAR = 5e6
RATIO_BAR = 20.0


def steps_for(count: int) -> int:
    """Steps per run: 1,000 for the scalar simulator, else 100 and at most
    VEHICLE_STEPS_PER_RUN vehicle-steps (but at least 5 steps). A run starts with one
    global projection of every vehicle, which a few steps would not amortize."""
    if count == 1:
        return SCALAR_STEPS
    return int(min(max(VEHICLE_STEPS_PER_RUN // count, 5), 100))


def side(path, count: int, seed: int = 7, timing: str = "SAMPLED"):
    """One repetition at N = ``count``: vehicle-steps per second of a whole run."""
    from epc_ros.core.control.elastic import ElasticParameters
    from epc_ros.core.control.wheelchair_control import WheelchairControlParameters
    from epc_ros.core.sim.simulation import ControlTiming, constant_speed, simulate_wheelchair

    rng = np.random.default_rng(seed)
    s0 = rng.uniform(0.0, 10.0, count)
    sample = path.sample(s0)
    lateral = rng.uniform(-0.3, 0.3, count)
    normal = np.asarray(sample.tangent_rad) + 0.5 * math.pi
    x = np.asarray(sample.x_m) + lateral * np.cos(normal)
    y = np.asarray(sample.y_m) + lateral * np.sin(normal)
    yaw = np.asarray(sample.tangent_rad) + rng.uniform(-0.3, 0.3, count)
    pose = (float(x[0]), float(y[0]), float(yaw[0])) if count == 1 else (x, y, yaw)
    joystick = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0)
    control = WheelchairControlParameters(k_p=9.0, k_v=6.0)
    steps = steps_for(count)

    def push(t, s):
        if isinstance(s, float):
            return 1.0, (0.8 if 3.0 <= s <= 8.0 else 0.0)
        return 1.0, np.where((s >= 3.0) & (s <= 8.0), 0.8, 0.0)

    def run() -> float:
        started = time.perf_counter()
        simulate_wheelchair(path, initial_pose=pose, duration_s=steps * STEP_S,
                            speed=constant_speed(0.8), user_input=push, control=control,
                            elastic=joystick, step_s=STEP_S, control_period_s=STEP_S,
                            timing=ControlTiming[timing])
        return count * steps / (time.perf_counter() - started)

    return run


def main() -> int:
    from epc_ros.core.geometry.path_geometry import SineWave, StraightLine

    report = Report("batch_sim", "Batch simulation: wheelchairs, full law, vehicle-steps/s")
    sine = SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0)
    line = StraightLine(length_m=40.0)
    sides = {f"N={count}": side(sine, count) for count in COUNTS}
    sides["line N=10000"] = side(line, 10_000)
    sides["continuous N=10000"] = side(sine, 10_000, timing="CONTINUOUS")
    for path in (sine, line):  # scipy's import and each path's global-search tree
        path.project(0.0, 0.0)
    side(sine, 2)()  # compiles the batch kernels (numba, once per process), builds the table
    samples = alternate(sides, repetitions=REPETITIONS)
    stats = {name: summarize(values) for name, values in samples.items()}
    scalar = stats["N=1"]
    for count in COUNTS:
        name = f"N={count}"
        label = (f"N = {count:,}, scalar simulator" if count == 1 else f"N = {count:,}")
        note = f"{steps_for(count)} steps of 10 ms per run, sine path"
        if count == 10_000:
            ratio = stats[name].median / scalar.median
            report.add(label, "vehicle-steps/s", stats[name],
                       reference=f"scalar: {scalar.median:,.0f}/s",
                       bar=f">= {RATE_BAR:.0e}/s", passed=stats[name].median >= RATE_BAR,
                       note=note)
            report.add("N = 10,000 per vehicle, against the scalar simulator", "x scalar",
                       ratio, reference=f"scalar: {scalar.median:,.0f}/s",
                       bar=f">= {RATIO_BAR:.0f}x", passed=ratio >= RATIO_BAR,
                       note="ratio of the medians, measured alternately")
        else:
            report.add(label, "vehicle-steps/s", stats[name], note=note)
    line_stats = stats["line N=10000"]
    report.add("N = 10,000, straight line", "vehicle-steps/s", line_stats,
               reference=f"sine path: {stats['N=10000'].median:,.0f}/s",
               bar=f">= {RATE_BAR:.0e}/s", passed=line_stats.median >= RATE_BAR,
               note=f"{steps_for(10_000)} steps per run; the cheapest path geometry")
    continuous = stats["continuous N=10000"]
    report.add("N = 10,000, CONTINUOUS timing", "vehicle-steps/s", continuous,
               reference=f"SAMPLED: {stats['N=10000'].median:,.0f}/s",
               note=f"{steps_for(10_000)} steps per run, sine path; the law at all 4 RK stages")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
