"""Benchmark 1: the controller's core step (projection + law + elastic factor), both vehicles.

Figures, in ns per call on one vehicle driving along a guiding path at 1 m/s and 100 Hz
(1 cm between calls, a lateral offset that varies, each call hinted with the last s):

* the warm-started projection on waypoint paths of 1,000, 100,000 and 1,000,000 vertices.
  Bar: its cost does not grow with the path's length (1,000,000 vertices at most 2x 1,000);
* brute force on the 100,000-vertex path: the nearest point over every segment of the
  waypoint polyline, vectorized numpy with the segments' geometry computed beforehand.
  Bar: the warm-started projection is >= 100x faster;
* the whole core step of each vehicle (projection, normal input, elastic factor(s), law; the
  Scooter also integrates its steering), against the same step through the vectorized code
  (arrays of one vehicle), which is what it cost before the scalar fast path.

Run: ``tools/with_env.sh .venv/bin/python bench/core_step.py``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Report, alternate, summarize  # noqa: E402

REPETITIONS = 7
CALLS_PER_REPETITION = 1500
VECTORIZED_CALLS = 300  # the reference costs ~0.4 ms a step: fewer calls suffice
BRUTE_FORCE_CALLS = 40
VERTEX_SPACING_M = 0.5
STEP_M = 0.01  # 1 m/s at 100 Hz


def meander_points(count: int) -> np.ndarray:
    """``count`` waypoints 0.5 m apart in x along a gentle meander (m, world frame)."""
    x = np.arange(count) * VERTEX_SPACING_M
    return np.stack([x, 2.0 * np.sin(0.3 * x) + 0.5 * np.sin(0.071 * x)], axis=1)


def drive_queries(path, start_s_m: float, count: int) -> tuple[list[float], list[float]]:
    """Positions (m) of a vehicle 1 cm further along the path each call, weaving around it."""
    s = start_s_m + STEP_M * np.arange(count)
    sample = path.sample(s)
    lateral = 0.15 * np.sin(0.7 * s) + 0.02 * np.sin(5.3 * s)
    normal = np.asarray(sample.tangent_rad) + 0.5 * math.pi
    return ((sample.x_m + lateral * np.cos(normal)).tolist(),
            (sample.y_m + lateral * np.sin(normal)).tolist())



def projection_side(path, xs: list[float], ys: list[float]) -> Callable[[], list[float]]:
    """One repetition: project every query hinted with the last s; ns per call."""
    clock = time.perf_counter_ns

    def run() -> list[float]:
        s = float(path.project(xs[0], ys[0]).s_m)  # a fresh start, not timed
        samples = []
        for x, y in zip(xs, ys):
            started = clock()
            s = path.project(x, y, s_hint_m=s).s_m
            samples.append(float(clock() - started))
        return samples

    return run


class BruteForceProjection:
    """Nearest point of a polyline over every segment (numpy, vectorized over segments)."""

    def __init__(self, vertices: np.ndarray) -> None:
        self.start = vertices[:-1].copy()
        self.along = np.diff(vertices, axis=0)
        self.length_sq = np.einsum("ij,ij->i", self.along, self.along)
        lengths = np.sqrt(self.length_sq)
        self.s_start = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
        self.lengths = lengths

    def project(self, x: float, y: float) -> tuple[float, float]:
        """(s along the polyline, distance) of the nearest point (m)."""
        dx = x - self.start[:, 0]
        dy = y - self.start[:, 1]
        t = (dx * self.along[:, 0] + dy * self.along[:, 1]) / self.length_sq
        np.clip(t, 0.0, 1.0, out=t)
        ex = dx - t * self.along[:, 0]
        ey = dy - t * self.along[:, 1]
        distance_sq = ex * ex + ey * ey
        best = int(np.argmin(distance_sq))
        return (float(self.s_start[best] + t[best] * self.lengths[best]),
                math.sqrt(float(distance_sq[best])))


def brute_force_side(projector: BruteForceProjection, xs: list[float],
                     ys: list[float]) -> Callable[[], list[float]]:
    clock = time.perf_counter_ns

    def run() -> list[float]:
        samples = []
        for x, y in zip(xs[:BRUTE_FORCE_CALLS], ys[:BRUTE_FORCE_CALLS]):
            started = clock()
            projector.project(x, y)
            samples.append(float(clock() - started))
        return samples

    return run


def core_step_sides(path, xs: list[float], ys: list[float]) -> dict[str, Callable]:
    """Each vehicle's core step, on floats (the controller's case) and on 1-vehicle arrays."""
    from epc_ros.core.control.elastic import (
        ElasticParameters,
        NormalInputMethod,
        elastic_factor,
        normal_input,
    )
    from epc_ros.core.control.path_following import frenet_state
    from epc_ros.core.control.scooter_control import (
        OrientationProfile,
        ScooterControlParameters,
        integrate_steering,
        scooter_law,
    )
    from epc_ros.core.control.wheelchair_control import WheelchairControlParameters, wheelchair_law

    wheelchair = WheelchairControlParameters()
    scooter = ScooterControlParameters()
    translation = ElasticParameters(threshold=0.15, max_input=1.0)
    rotation = ElasticParameters(threshold=5.0, max_input=20.0)
    orientation = OrientationProfile()
    method = NormalInputMethod.PROJECTED
    clock = time.perf_counter_ns
    yaws = [0.05 * math.sin(0.9 * i * STEP_M) for i in range(len(xs))]

    def wheelchair_step(x, y, yaw, s_hint, push):
        state = frenet_state(path, x, y, yaw, s_hint_m=s_hint)
        f_perp = normal_input(0.0, push, state.heading_error_rad, method)
        alpha = elastic_factor(f_perp, abs(state.lateral_m), translation)
        wheelchair_law(state, 0.8, f_perp, alpha, wheelchair)
        return state.s_m

    def scooter_step(x, y, yaw, s_hint, push):
        state = frenet_state(path, x, y, yaw, s_hint_m=s_hint)
        f_perp = normal_input(0.0, 20.0 * push, state.heading_error_rad, method)
        distance = abs(state.lateral_m)
        alpha_1 = elastic_factor(f_perp, distance, translation)
        alpha_2 = elastic_factor(8.0 * push, distance, rotation)
        command = scooter_law(state, front_wheel_angle_rad=0.02, curvature_per_m=0.01,
                              speed_mps=0.8, normal_input=f_perp, torque_input=8.0 * push,
                              alpha_translation=alpha_1, alpha_rotation=alpha_2,
                              orientation=orientation, params=scooter)
        integrate_steering(0.02, 0.01, command, 0.01, scooter)
        return state.s_m

    def side(step, as_arrays: bool) -> Callable[[], list[float]]:
        wrap = (lambda value: np.array([value])) if as_arrays else float

        def run() -> list[float]:
            s = path.project(wrap(xs[0]), wrap(ys[0])).s_m
            samples = []
            count = VECTORIZED_CALLS if as_arrays else len(xs)
            for index, (x, y, yaw) in enumerate(zip(xs[:count], ys[:count], yaws[:count])):
                push = 0.6 if (index // 50) % 2 else 0.0  # elastic half the time
                x, y, yaw, push = wrap(x), wrap(y), wrap(yaw), wrap(push)
                started = clock()
                s = step(x, y, yaw, s, push)
                samples.append(float(clock() - started))
            return samples

        return run

    return {"wheelchair": side(wheelchair_step, False),
            "wheelchair, vectorized": side(wheelchair_step, True),
            "scooter": side(scooter_step, False),
            "scooter, vectorized": side(scooter_step, True)}


def main() -> int:
    from epc_ros.core.geometry.path_geometry import WaypointPath

    report = Report("core_step", "Core step: projection, law and elastic factor (one vehicle)")
    paths = {}
    setup_notes = []
    for count in (1_000, 100_000, 1_000_000):
        started = time.perf_counter()
        paths[count] = WaypointPath(meander_points(count))
        setup_notes.append(f"{count:,}: {time.perf_counter() - started:.1f} s")
    queries = {count: drive_queries(path, 0.5 * path.length_m, CALLS_PER_REPETITION)
               for count, path in paths.items()}

    # Path length: 1,000 against 1,000,000 vertices, alternating.
    length_samples = alternate(
        {"1k": projection_side(paths[1_000], *queries[1_000]),
         "1M": projection_side(paths[1_000_000], *queries[1_000_000])},
        repetitions=REPETITIONS)
    short = summarize(length_samples["1k"])
    long = summarize(length_samples["1M"])
    report.add("warm-started projection, 1,000-vertex path", "ns/call", short,
               note=f"waypoint spline set-up: {'; '.join(setup_notes)}")
    report.add("warm-started projection, 1,000,000-vertex path", "ns/call", long,
               reference=f"1,000 vertices: {short.median:,.0f} ns",
               bar="<= 2x the 1,000-vertex path", passed=long.median <= 2.0 * short.median,
               note=f"ratio of medians {long.median / short.median:.2f}")

    # Brute force against the warm-started projection on 100,000 vertices, alternating.
    brute = BruteForceProjection(meander_points(100_000))
    versus = alternate(
        {"warm": projection_side(paths[100_000], *queries[100_000]),
         "brute": brute_force_side(brute, *queries[100_000])},
        repetitions=REPETITIONS)
    warm = summarize(versus["warm"])
    brute_stats = summarize(versus["brute"])
    speedup = brute_stats.median / warm.median
    report.add("brute-force projection, 100,000-vertex polyline", "ns/call", brute_stats,
               note="numpy: nearest point over all 99,999 segments, geometry precomputed")
    report.add("warm-started projection, 100,000-vertex path", "ns/call", warm,
               reference=f"brute force: {brute_stats.median:,.0f} ns",
               bar=">= 100x faster than brute force", passed=speedup >= 100.0,
               note=f"{speedup:,.0f}x faster")

    # The whole core step of each vehicle: the float fast path against 1-vehicle arrays.
    sides = core_step_sides(paths[1_000], *queries[1_000])
    for vehicle in ("wheelchair", "scooter"):
        samples = alternate({"fast": sides[vehicle], "vector": sides[f"{vehicle}, vectorized"]},
                            repetitions=REPETITIONS)
        fast = summarize(samples["fast"])
        vector = summarize(samples["vector"])
        report.add(f"core step, {vehicle}, vectorized code (1-vehicle arrays)", "ns/step",
                   vector, note="projection + normal input + elastic factor + law")
        report.add(f"core step, {vehicle}", "ns/step", fast,
                   reference=f"vectorized: {vector.median:,.0f} ns",
                   note=f"{vector.median / fast.median:.0f}x faster than the vectorized code; "
                   "1,000-vertex path, elastic half the time")
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
