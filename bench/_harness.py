"""What every bench script shares: alternating repetitions, robust statistics, one record.

This VM stalls for 10-170 ms several times a minute, so a figure is never one timing: each
comparison runs its sides in alternating order (A B, B A, A B, ...) for at least five
repetitions and compares medians, with p99 and max beside them, the reference measured in the
same run. Each script writes ``bench/results/<name>.json`` through :class:`Report`;
``bench/run_all.py`` (``make bench``) merges them into one Markdown table.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["RESULTS_DIR", "Figure", "Report", "Stats", "alternate", "summarize"]

RESULTS_DIR = Path(__file__).resolve().parent / "results"
MIN_REPETITIONS = 5


@dataclass(frozen=True, slots=True)
class Stats:
    """Median, 99th percentile and maximum of some samples (in the samples' unit)."""

    median: float
    p99: float
    max: float
    count: int


def summarize(samples: Sequence[float]) -> Stats:
    """Stats of finite samples; raises ValueError when there are none."""
    values = np.asarray([s for s in samples if math.isfinite(s)], dtype=float)
    if values.size == 0:
        raise ValueError("no finite samples to summarize")
    return Stats(median=float(np.median(values)), p99=float(np.percentile(values, 99)),
                 max=float(values.max()), count=int(values.size))


def alternate(sides: Mapping[str, Callable[[], float | Sequence[float]]], *,
              repetitions: int = MIN_REPETITIONS) -> dict[str, list[float]]:
    """Run each side once per repetition, alternating the order; every sample of every side.

    A side returns one sample or several (e.g. per-message latencies of one repetition).
    Alternating (A B, B A, ...) spreads the VM's stalls over both sides alike.
    """
    if repetitions < MIN_REPETITIONS:
        raise ValueError(f"repetitions must be >= {MIN_REPETITIONS}, got {repetitions}")
    names = list(sides)
    samples: dict[str, list[float]] = {name: [] for name in names}
    for repetition in range(repetitions):
        order = names if repetition % 2 == 0 else names[::-1]
        for name in order:
            result = sides[name]()
            if isinstance(result, (int, float)):
                samples[name].append(float(result))
            else:
                samples[name].extend(float(value) for value in result)
    return samples


@dataclass(slots=True)
class Figure:
    """One row of the table: a measured figure, its reference, and the bar it must clear."""

    benchmark: str
    name: str
    unit: str
    median: float
    p99: float | None = None
    max: float | None = None
    reference: str = ""
    bar: str = ""
    passed: bool | None = None
    note: str = ""


@dataclass
class Report:
    """The figures of one bench script; ``write()`` saves JSON and prints Markdown."""

    name: str
    title: str
    figures: list[Figure] = field(default_factory=list)
    started_s: float = field(default_factory=time.monotonic)

    def add(self, name: str, unit: str, value: float | Stats, *, reference: str = "",
            bar: str = "", passed: bool | None = None, note: str = "") -> Figure:
        if isinstance(value, Stats):
            figure = Figure(self.name, name, unit, value.median, value.p99, value.max,
                            reference, bar, passed, note)
        else:
            figure = Figure(self.name, name, unit, float(value), None, None, reference, bar,
                            passed, note)
        self.figures.append(figure)
        return figure

    def write(self, directory: Path = RESULTS_DIR) -> Path:
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"{self.name}.json"
        record = {"benchmark": self.name, "title": self.title,
                  "wall_time_s": time.monotonic() - self.started_s, "machine": machine(),
                  "figures": [asdict(f) for f in self.figures]}
        path.write_text(json.dumps(record, indent=2) + "\n")
        print(markdown_table([record]))
        return path


def machine() -> dict:
    return {"python": platform.python_version(), "numpy": np.__version__,
            "cpus": os.cpu_count(), "platform": platform.platform(), "argv": sys.argv}


def format_value(value: float | None) -> str:
    if value is None:
        return ""
    magnitude = abs(value)
    if magnitude != 0 and (magnitude >= 1e6 or magnitude < 1e-3):
        return f"{value:.3g}"
    if magnitude >= 100:
        return f"{value:,.0f}"
    return f"{value:.3g}"


def markdown_table(records: Sequence[dict]) -> str:
    """One table of every figure of the given result records."""
    lines = ["| benchmark | figure | median | p99 | max | unit | reference | bar | met |",
             "|---|---|---|---|---|---|---|---|---|"]
    for record in records:
        for f in record["figures"]:
            met = {True: "yes", False: "**no**", None: ""}[f["passed"]]
            lines.append(
                f"| {record['benchmark']} | {f['name']} | {format_value(f['median'])} | "
                f"{format_value(f['p99'])} | {format_value(f['max'])} | {f['unit']} | "
                f"{f['reference']} | {f['bar']} | {met} |")
    return "\n".join(lines) + "\n"
