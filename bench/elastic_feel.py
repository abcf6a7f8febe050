"""Print the elastic feel of both deployed configs and plot F_hold(y) to docs/elastic_feel.png.

Usage: tools/with_env.sh .venv/bin/python bench/elastic_feel.py [--no-plot] [--scenarios]
(the in-process chains are the ones test/core/test_elastic_feel.py runs).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test" / "core"))

import test_elastic_feel as feel  # noqa: E402

from epc_ros.core.control.elastic import hold_input, steady_deviation  # noqa: E402

THESIS_SIZED = {"wheelchair": {"elastic_translation.max_distance_m": 10.0, "wheelchair.k_f": 4.0,
                               "wheelchair.max_restoring_deviation_m": 2.0},
                "scooter": {"elastic_translation.max_distance_m": 3.0,
                            "scooter.max_restoring_deviation_m": 2.0}}


def curve(vehicle, overrides=None, count=200):
    surface, k_p, k_f, saturation = feel.gains(vehicle, overrides)
    kwargs = dict(k_p=k_p, k_f=k_f, saturation_m=saturation)
    full = steady_deviation(surface.max_input, surface, **kwargs)
    y = np.linspace(1e-4, full, count)
    return y, np.array([hold_input(v, surface, **kwargs) for v in y]), surface, full


def main(argv):
    for vehicle in ("wheelchair", "scooter"):
        y, force, surface, full = curve(vehicle)
        low = steady_deviation(surface.threshold + surface.ramp, surface,
                               **dict(zip(("k_p", "k_f", "saturation_m"),
                                          feel.gains(vehicle)[1:])))
        mask = y >= low
        compliance = np.diff(y[mask]) / np.diff(force[mask])
        print(f"{vehicle}: y_full {full:.2f} m; compliance dy/dF {compliance[0]:.4g} at "
              f"{low:.2f} m -> {compliance[-1]:.4g} at {full:.2f} m")
        points = [(f, steady_deviation(f, surface, **dict(zip(
            ("k_p", "k_f", "saturation_m"), feel.gains(vehicle)[1:]))))
            for f in feel.INPUTS[vehicle]]
        print("  steady deviation:", ", ".join(f"{f:g} -> {d:.2f} m" for f, d in points))
    if "--scenarios" in argv:
        for name in ("default", "wheelchair_short_elastic", "scooter_line_obstacle"):
            print(f"{name}: footprint clearance {feel.scenario_clearance(name):.3f} m")
    if "--no-plot" in argv:
        return 0
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    for axis, vehicle, unit in zip(axes, ("wheelchair", "scooter"), ("joystick units", "N")):
        y, force, _, full = curve(vehicle)
        axis.plot(y, force, label="deployed")
        y_old, force_old, _, _ = curve(vehicle, THESIS_SIZED[vehicle])
        axis.plot(y_old, force_old, "--", label="before (D_m 10 m / 3 m)")
        axis.axvline(full, color="grey", lw=0.5)
        axis.set_xlabel("steady deviation y (m)")
        axis.set_ylabel(f"F_hold ({unit})")
        axis.set_title(vehicle)
        axis.grid(alpha=0.3)
        axis.legend()
    figure.tight_layout()
    out = ROOT / "docs" / "elastic_feel.png"
    out.parent.mkdir(exist_ok=True)
    figure.savefig(out, dpi=90)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
