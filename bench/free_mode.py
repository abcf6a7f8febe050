"""Print the Scooter's free-mode figures (README "Free mode") from the in-process runs.

Usage: tools/with_env.sh .venv/bin/python bench/free_mode.py
(the runs and measures test/core/test_scooter_free_mode.py asserts on). Per scenario: the
time from the first input beyond a threshold to the wheels on the wrench's direction
(against pi / steering rate limit), the ICR figures, and what the person feels meanwhile:
the share of the wrench that drives the motion the wheels allow, c = cos of the angle
between that motion and the free body's in D's metric at the handle (the rest the tyres
take), with the Scooter's turn and the handle's travel by then.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))

from epc_ros.core.control.free_mode import FreeModeParameters  # noqa: E402
from epc_ros.core.kinematics.scooter_geometry import (  # noqa: E402
    ScooterGeometry,
    motion_from_steering,
    point_velocity,
)
from epc_ros.tools.in_process import run_in_process  # noqa: E402
from epc_ros.tools.sim import resolve_scenario  # noqa: E402

from helpers import free_mode as measure  # noqa: E402

FREE = FreeModeParameters()
HANDLE = np.asarray(FREE.handle_position_m)
DAMPING = np.array([FREE.translational_damping_n_s_per_m] * 2
                   + [FREE.rotational_damping_n_m_s_per_rad])
BOUND_S = math.pi / ScooterGeometry().steering_rate_limit_rad_per_s


def at_handle(twist_at_m) -> np.ndarray:
    velocity = point_velocity(twist_at_m, HANDLE)
    return np.array([velocity[0], velocity[1], twist_at_m[2]])


def share(run, index: int) -> float:
    """c: how much of the intent's free-body motion the wheels at ``index + 1`` allow."""
    free = at_handle(measure.expected_twist(run.intent[index], FREE))
    allowed = at_handle(motion_from_steering(run.steering_rad[index + 1],
                                             measure.POSITIONS).unit_twist)
    norm = math.sqrt(free @ (DAMPING * free)) * math.sqrt(allowed @ (DAMPING * allowed))
    return abs(float(free @ (DAMPING * allowed))) / norm


def handle_position(run, index: int) -> np.ndarray:
    yaw = run.yaw_rad[index]
    rotation = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
    return np.array([run.x_m[index], run.y_m[index]]) + rotation @ HANDLE


def main() -> int:
    for name in ("torque", "force", "combined"):
        run = measure.from_in_process(run_in_process(resolve_scenario(f"scooter_free/{name}")))
        onset = measure.onset_index(run, FREE)
        reach = measure.reach_index(run, FREE, math.radians(0.5))
        print(f"scooter_free/{name}: onset {run.time_s[onset]:.2f} s, wheels on the wrench's "
              f"direction (0.5 deg) after {run.time_s[reach] - run.time_s[onset]:.2f} s "
              f"(pi / rate = {BOUND_S:.3f} s); max inconsistency from onset "
              f"{np.max(measure.inconsistency(run)[onset:]):.1e}")
        for delay_s in (0.05, 0.1, 0.2, 0.3, 0.5, 0.8):
            index = onset + round(delay_s / 0.01)
            turn = math.degrees(run.yaw_rad[index] - run.yaw_rad[onset])
            travel = np.linalg.norm(handle_position(run, index) - handle_position(run, onset))
            print(f"  +{delay_s:.2f} s: share c = {share(run, index):.3f}, turned {turn:6.2f} "
                  f"deg, handle moved {1000 * travel:6.1f} mm")
        speed = np.hypot(run.truth_twist[:, 0], run.truth_twist[:, 1])
        after = range(reach + 1, len(run.time_s))
        if name == "torque":
            turning = [k for k in after if abs(run.truth_twist[k, 2]) > 0.02]
            print(f"  true ICR from the handle: max "
                  f"{max(np.linalg.norm(measure.true_icr(run, k) - HANDLE) for k in turning):.4f}"
                  f" m over {len(turning)} steps; turned "
                  f"{math.degrees(run.yaw_rad[-1] - run.yaw_rad[onset]):.1f} deg")
        elif name == "force":
            walking = [k for k in after if speed[k] > 0.5]
            wheels = max(abs(measure.wheel_curvature_per_m(run, k)) for k in after)
            print(f"  |sigma| commanded max {np.max(np.abs(run.command[onset:, 1])):.1e}, "
                  f"wheels max {wheels:.1e}"
                  f", true (|v| > 0.5 m/s) max "
                  f"{max(abs(run.truth_twist[k, 2] / speed[k]) for k in walking):.4f} /m; "
                  f"true yaw rate {np.mean(run.truth_twist[walking, 2]):.4f} rad/s")
        else:
            settled = range(reach + 10, len(run.time_s))
            wheel = max(np.linalg.norm(measure.wheel_icr(run.steering_rad[k])
                                       - measure.expected_icr(run.intent[k - 1], FREE))
                        for k in after)
            true = max(np.linalg.norm(measure.true_icr(run, k)
                                      - measure.expected_icr(run.intent[k - 1], FREE))
                       for k in settled)
            distance = [np.linalg.norm(measure.expected_icr(run.intent[k - 1], FREE) - HANDLE)
                        for k in after]
            print(f"  ICR off the closed form: wheels max {wheel:.4f} m, true motion (from "
                  f"0.1 s after) max {true:.4f} m; ICR {min(distance):.2f}-{max(distance):.2f} m"
                  f" from the handle; turned "
                  f"{math.degrees(run.yaw_rad[-1] - run.yaw_rad[onset]):.1f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
