"""Benchmark 3: offline speed of the scalar simulator and of `epc-ros rerun`, against real time.

Both for one wheelchair at a 100 Hz control rate, in simulated seconds per wall second:

* the scalar simulator (``simulate_wheelchair`` with N = 1, SAMPLED timing, one RK4 step per
  10 ms control period) on the default scenario's sine path, with an elastic joystick push;
* ``epc-ros rerun`` on a recorded lockstep run of the whole node graph (the shortened default
  scenario the rerun tests use). The re-run's own speed is its tick loop (what the tool prints
  as ticks/s: ``ElasticPathController.step`` on every recorded tick); reading the bag is
  reported beside it as the whole call.

Bar: >= 200x real time. The two sides alternate over the repetitions. The recorded run is made
once with ``epc-ros sim`` (about 30 s) and kept in the system's temp directory for later runs.

Run: ``tools/with_env.sh .venv/bin/python bench/offline_speed.py``.
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Report, alternate, summarize  # noqa: E402

REPETITIONS = 7
SIMULATED_S = 20.0
CONTROL_PERIOD_S = 0.01
BAR = 200.0
RECORDED_SCENARIO = "wheelchair_short_elastic"
"""The bundled scenario recorded once for the re-run (config/scenarios/)."""


def recorded_run() -> Path:
    """A lockstep run of the graph (run directory with bag/ and params.yaml), made once."""
    from epc_ros.tools.sim import resolve_scenario

    scenario = resolve_scenario(RECORDED_SCENARIO)
    digest = hashlib.sha256(scenario.read_bytes()).hexdigest()[:12]
    directory = Path(tempfile.gettempdir()) / f"epc_ros_bench_rerun_{digest}"
    run = directory / "run"
    if (run / "bag").is_dir() and (run / "params.yaml").is_file():
        return run
    from epc_ros.tools.sim import run_scenario

    directory.mkdir(parents=True, exist_ok=True)
    partial = directory / f"partial-{time.time_ns()}"
    summary = run_scenario(scenario, partial, plot=False)
    if summary.get("plant_exit_code") != 0:
        raise RuntimeError(f"recording the re-run's source failed: {summary}")
    partial.rename(run)
    return run


def simulator_side():
    from epc_ros.core.control.elastic import ElasticParameters
    from epc_ros.core.control.wheelchair_control import WheelchairControlParameters
    from epc_ros.core.geometry.path_geometry import SineWave
    from epc_ros.core.sim.simulation import ControlTiming, constant_speed, simulate_wheelchair

    path = SineWave(amplitude_m=0.5, wavelength_m=8.0, length_x_m=24.0)
    joystick = ElasticParameters(threshold=0.15, ramp=0.05, max_input=1.0)
    control = WheelchairControlParameters(k_p=9.0, k_v=6.0)

    def push(t, s):  # the default scenario's push: left between s = 7 m and 14 m
        return 1.0, (0.82 if 7.0 <= s <= 14.0 else 0.0)

    def run() -> float:
        started = time.perf_counter()
        cpu_started = time.process_time()
        result = simulate_wheelchair(
            path, initial_pose=(0.0, 0.05, 0.1), duration_s=SIMULATED_S,
            speed=constant_speed(1.0), user_input=push, control=control, elastic=joystick,
            step_s=CONTROL_PERIOD_S, control_period_s=CONTROL_PERIOD_S,
            timing=ControlTiming.SAMPLED)
        elapsed = time.perf_counter() - started
        cpu_speeds.append(SIMULATED_S / (time.process_time() - cpu_started))
        assert float(np.max(result.alpha)) > 0.0, "the push must make the run elastic"
        return SIMULATED_S / elapsed

    cpu_speeds: list[float] = []
    run.cpu_speeds = cpu_speeds  # type: ignore[attr-defined]
    return run


def rerun_sides(run: Path):
    from epc_ros.tools.rerun import rerun

    bag = run / "bag"
    last: dict[str, float] = {}

    def loop() -> float:
        started = time.perf_counter()
        result = rerun(bag)
        last["whole"] = time.perf_counter() - started
        last["difference"] = max(result.max_state_difference, result.max_command_difference)
        last["ticks"] = result.ticks
        return result.ticks * CONTROL_PERIOD_S / result.wall_time_s

    def whole() -> float:  # the same call's wall time, bag reading included
        return last["ticks"] * CONTROL_PERIOD_S / last["whole"]

    return loop, whole, last


def main() -> int:
    report = Report("offline_speed", "Offline speed: simulated seconds per wall second")
    started = time.perf_counter()
    run = recorded_run()
    recording_s = time.perf_counter() - started
    loop, whole, last = rerun_sides(run)
    simulate = simulator_side()
    simulate()  # warm-up: imports, the path's global-search tree
    loop()

    whole_samples: list[float] = []

    def rerun_side() -> float:
        speed = loop()
        whole_samples.append(whole())
        return speed

    samples = alternate({"simulator": simulate, "rerun": rerun_side}, repetitions=REPETITIONS)
    simulator = summarize(samples["simulator"])
    rerun_loop = summarize(samples["rerun"])
    report.add("scalar simulator, wheelchair, 100 Hz", "x real time", simulator,
               reference="real time (1x)", bar=f">= {BAR:.0f}x real time",
               passed=simulator.median >= BAR,
               note=f"{SIMULATED_S:.0f} s simulated per repetition, sine path, elastic push; "
               "SAMPLED, one RK4 step per control period; on CPU time (this process's): "
               f"{float(np.median(simulate.cpu_speeds[1:])):.0f}x")
    report.add("epc-ros rerun, tick loop, wheelchair, 100 Hz", "x real time", rerun_loop,
               reference="real time (1x)", bar=f">= {BAR:.0f}x real time",
               passed=rerun_loop.median >= BAR,
               note=f"{last['ticks']:.0f} recorded ticks; max |re-run - recorded| = "
               f"{last['difference']:.2g}")
    report.add("epc-ros rerun, whole call (bag reading included)", "x real time",
               summarize(whole_samples), reference="real time (1x)",
               note="reading and decoding the bag dominates for a run this short"
               + (f"; recording the source run took {recording_s:.0f} s"
                  if recording_s > 1.0 else ""))
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
