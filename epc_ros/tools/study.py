"""`epc-ros study PROTOCOL.yaml [--out DIR] [--jobs N]`: a simulated group of subjects doing
the thesis's two experiments, analysed as the thesis analyses people.

Simulated subjects are a test instrument for the analyses and for designing the next
experiment (how many subjects, how many trials), not evidence about people.

Each subject gets seeded parameters (drawn from the protocol's ``population`` ranges with
the protocol's seed and the subject's number): the push's initial lead before the obstacle
and size, how fast both approach the learnt ones (learning rate), a 10 Hz tremor whose
amplitude falls with practice, a reaction time (the push starts later by the distance walked
meanwhile) and a drop-point strategy (how far past the obstacle the push is released).
Experiments:

- ``obstacle_learning``: trials on the base scenario (the Scooter passing an obstacle on a
  line), the push improving trial by trial; whether a trial hits the obstacle is simulated.
- ``hidden_paths``: every scenario of a directory (``<direction>_trial<k>.yaml``), pushed with
  the subject's learnt push and its drop-point strategy.

Every trial is a scenario file the subject's script was written into (so ``epc-ros sim``
runs it in the graph too), run on the in-process lockstep runner
(:mod:`epc_ros.tools.in_process`). Written in DIR: ``trials/<subject>/<trial>/`` (scenario,
params, summary, series CSVs), and through ``epc-ros report``'s analyses the per-subject
tables and figures, the across-subject tests, ``trials.csv``, ``report.json`` and the page
``report.md``, with the power table of the across-subject paired test. A protocol naming an
unknown experiment, a subject with too few trials for a test, trials lacking what a measure
needs: one line each, the rest is still written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import yaml

from epc_ros.core.analysis import study_power
from epc_ros.core.units import NS_PER_S

__all__ = ["EXPERIMENTS", "SubjectParameters", "load_protocol", "main", "plan_trials",
           "run_study"]

EXPERIMENTS = ("obstacle_learning", "hidden_paths")

DEFAULT_POPULATION: dict[str, tuple[float, float]] = {
    "initial_lead_m": (0.5, 1.5),        # m before the obstacle the push starts rising, trial 1
    "learnt_lead_m": (3.5, 4.5),         # ... once learnt
    "initial_push_n": (7.0, 12.0),       # N peak lateral push, trial 1
    "learnt_push_n": (17.0, 20.0),       # N ... once learnt
    "learning_rate": (0.2, 0.6),         # 1/trial: skill = 1 - exp(-rate (trial - 1))
    "initial_tremor_n": (1.0, 2.0),      # N amplitude of the 10 Hz tremor, trial 1
    "learnt_tremor_fraction": (0.3, 0.6),  # of the initial amplitude, once learnt
    "reaction_time_s": (0.2, 0.5),       # s between deciding and pushing
    "drop_after_obstacle_m": (1.0, 2.5),  # m past the obstacle the push is released
    "push_noise": (0.03, 0.08),          # relative trial-to-trial spread of the push size
}


@dataclasses.dataclass(frozen=True, slots=True)
class SubjectParameters:
    """One simulated subject (see the module docstring; keys of DEFAULT_POPULATION)."""

    name: str
    seed: int
    initial_lead_m: float
    learnt_lead_m: float
    initial_push_n: float
    learnt_push_n: float
    learning_rate: float
    initial_tremor_n: float
    learnt_tremor_fraction: float
    reaction_time_s: float
    drop_after_obstacle_m: float
    push_noise: float

    def skill(self, trial: int) -> float:
        """0 at the first trial, approaching 1 with practice (trial counted from 1)."""
        return 1.0 - math.exp(-self.learning_rate * (trial - 1))


def draw_subject(name: str, seed: int, population: dict[str, tuple[float, float]]
                 ) -> SubjectParameters:
    """A subject's parameters, uniform in the population's ranges, from its own seed."""
    rng = np.random.default_rng(seed)
    values = {key: float(rng.uniform(low, high)) for key, (low, high) in population.items()}
    return SubjectParameters(name=name, seed=seed, **values)


class ProtocolError(ValueError):
    """A protocol that cannot be run at all (one line)."""


def load_protocol(path: Path) -> tuple[dict[str, Any], list[str]]:
    """The protocol document, and one note per experiment left out (unknown kind).

    Raises:
        ProtocolError: not a mapping, no subjects, or no experiment that can run.
    """
    document = yaml.safe_load(Path(path).read_text())
    if not isinstance(document, dict):
        raise ProtocolError(f"{path}: expected a mapping (name, seed, subjects, experiments)")
    subjects = document.get("subjects")
    if not (isinstance(subjects, int) and subjects >= 1) and not isinstance(subjects, list):
        raise ProtocolError(f"{path}: subjects: a count >= 1 or a list of subjects")
    notes, experiments = [], []
    for index, experiment in enumerate(document.get("experiments") or [], start=1):
        kind = experiment.get("kind") if isinstance(experiment, dict) else None
        if kind not in EXPERIMENTS:
            notes.append(f"{path}: experiment {index}: unknown experiment {kind!r} (known: "
                         f"{', '.join(EXPERIMENTS)}): left out")
            continue
        experiments.append(experiment)
    if not experiments:
        raise ProtocolError(f"{path}: no experiment to run" + (f" ({notes[0]})" if notes else ""))
    population = dict(DEFAULT_POPULATION)
    for key, value in (document.get("population") or {}).items():
        if key not in DEFAULT_POPULATION:
            raise ProtocolError(f"{path}: population.{key}: not a subject parameter (known: "
                                f"{', '.join(DEFAULT_POPULATION)})")
        population[key] = (float(value[0]), float(value[1]))
    return {**document, "experiments": experiments, "population": population}, notes


def _subject_entries(protocol: dict[str, Any]) -> list[dict[str, Any]]:
    """[{name, overrides}]: S1..Sn for a count, or the listed subjects with their own
    trial counts (``{name: S3, learning_trials: 4}``)."""
    subjects = protocol["subjects"]
    if isinstance(subjects, int):
        return [{"name": f"S{i}"} for i in range(1, subjects + 1)]
    return [dict(entry) if isinstance(entry, dict) else {"name": str(entry)}
            for entry in subjects]


def _resolve(name: str, base: Path) -> Path:
    candidate = Path(name)
    if not candidate.is_absolute() and (base / candidate).exists():
        return (base / candidate).resolve()
    from epc_ros.tools.sim import share_directory

    scenarios = share_directory() / "config" / "scenarios"
    for found in (scenarios / name, scenarios / f"{name}.yaml", candidate):
        if found.exists():
            return found.resolve()
    raise ProtocolError(f"no scenario or directory {name!r} (looked in {base} and {scenarios})")


def _obstacle_s(document: dict[str, Any]) -> float:
    obstacles = document.get("obstacles") or []
    if not obstacles:
        raise ProtocolError(f"scenario {document.get('name')!r}: the experiment needs an "
                            f"obstacle to push past")
    return float(obstacles[0]["s_m"])


def _push(subject: SubjectParameters, rng: np.random.Generator, *, obstacle_s_m: float,
          skill: float, pace_mps: float, ramp_m: float) -> dict[str, float]:
    """The lateral push of one trial at a given skill."""
    lead = subject.initial_lead_m + (subject.learnt_lead_m - subject.initial_lead_m) * skill
    size = subject.initial_push_n + (subject.learnt_push_n - subject.initial_push_n) * skill
    size *= 1.0 + subject.push_noise * float(rng.standard_normal())
    start = obstacle_s_m - lead + subject.reaction_time_s * pace_mps
    end = max(obstacle_s_m + subject.drop_after_obstacle_m, start + 2.0 * ramp_m + 0.1)
    return {"start_s_m": round(start, 4), "end_s_m": round(end, 4),
            "magnitude": round(size, 4), "ramp_m": ramp_m, "torque": 0.0}


def _trial_document(base: dict[str, Any], name: str, subject: SubjectParameters,
                    rng: np.random.Generator, *, skill: float, trial_seed: int,
                    duration_s: float | None) -> dict[str, Any]:
    document = json.loads(json.dumps(base))  # a deep copy of plain YAML data
    operator = dict(document.get("operator") or {})
    pace = float((operator.get("pace") or {}).get("speed_mps", 0.65))
    ramp = float((operator.get("pushes") or [{}])[0].get("ramp_m", 1.0))
    operator["pushes"] = [_push(subject, rng, obstacle_s_m=_obstacle_s(document), skill=skill,
                                pace_mps=pace, ramp_m=ramp)]
    tremor = subject.initial_tremor_n * (1.0 - (1.0 - subject.learnt_tremor_fraction) * skill)
    operator.update(tremor_amplitude=round(tremor, 4), tremor_frequency_hz=10.0,
                    seed=trial_seed)
    document.update(name=f"{subject.name}_{name}", operator=operator,
                    description=f"simulated subject {subject.name}, {name} (epc-ros study)")
    if duration_s is not None:
        document["duration_s"] = float(duration_s)
    document.pop("expect", None)
    return document


def plan_trials(protocol: dict[str, Any], base_dir: Path) -> tuple[list[dict], list[str]]:
    """Every trial of every subject: {subject, trial, document, order}; notes."""
    seed = int(protocol.get("seed", 0))
    planned, notes = [], []
    for number, entry in enumerate(_subject_entries(protocol), start=1):
        subject = draw_subject(entry["name"], seed * 1000 + number, protocol["population"])
        rng = np.random.default_rng(subject.seed + 7)
        order = 0
        for experiment in protocol["experiments"]:
            duration = experiment.get("duration_s")
            if experiment["kind"] == "obstacle_learning":
                base = yaml.safe_load(_resolve(experiment["scenario"], base_dir).read_text())
                count = int(entry.get("learning_trials", experiment.get("trials", 10)))
                for trial in range(1, count + 1):
                    name = f"obstacle_{trial:02d}"
                    planned.append({"subject": subject.name, "trial": name, "order": order,
                                    "document": _trial_document(
                                        base, name, subject, rng, skill=subject.skill(trial),
                                        trial_seed=subject.seed * 100 + trial,
                                        duration_s=duration)})
                    order += 1
            else:
                directory = _resolve(experiment["scenarios"], base_dir)
                files = sorted(directory.glob("*.yaml"))
                practice = int(experiment.get("skill_after_trials", 10))
                for index, file in enumerate(files, start=1):
                    name = file.stem
                    planned.append({"subject": subject.name, "trial": name, "order": order,
                                    "document": _trial_document(
                                        yaml.safe_load(file.read_text()), name, subject, rng,
                                        skill=subject.skill(practice + 1),
                                        trial_seed=subject.seed * 100 + 50 + index,
                                        duration_s=duration)})
                    order += 1
    return planned, notes


def _run_trial(job: tuple[str, str]) -> dict[str, Any]:
    """Worker: run one trial's scenario in process; its arrays and summary."""
    from epc_ros.tools.in_process import run_in_process
    from epc_ros.tools.run_report import summarize_series

    scenario_file, run_dir = Path(job[0]), Path(job[1])
    run = run_in_process(scenario_file, run_dir=run_dir)
    summary = summarize_series(run.series, run.scenario)
    return {"series": run.series, "state_time_ns": run.state_time_ns,
            "truth_time_ns": run.truth_time_ns, "wrench_time_ns": run.wrench_time_ns,
            "wrench_force_n": run.wrench_force_n, "document": run.document,
            "summary": summary}


def _write_trial(run_dir: Path, result: dict[str, Any], scenario_file: Path) -> None:
    from epc_ros.graph.nodes import params_file_key
    from epc_ros.tools.sim import _nest

    params = {params_file_key(name): {"ros__parameters": _nest(
        section.get("ros__parameters", {}))} for name, section in result["document"].items()}
    (run_dir / "params.yaml").write_text(yaml.safe_dump(params, sort_keys=False))
    summary = {**result["summary"], "scenario_file": str(scenario_file), "mode": "in-process"}
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    series = result["series"]
    # 17 digits: a trial read back is the trial that ran (the analyses see the same floats).
    np.savetxt(run_dir / "state.csv", np.column_stack([series[k] for k in STATE_COLUMNS]),
               delimiter=",", header=",".join(STATE_COLUMNS), comments="", fmt="%.17g")
    np.savetxt(run_dir / "ground_truth.csv",
               np.column_stack([series[k] for k in TRUTH_COLUMNS]), delimiter=",",
               header=",".join(TRUTH_COLUMNS), comments="", fmt="%.17g")
    if len(result["wrench_time_ns"]):
        np.savetxt(run_dir / WRENCH_FILE, np.column_stack(
            [result["wrench_time_ns"] / NS_PER_S, result["wrench_force_n"]]), delimiter=",",
            header="time_s,force_x_n,force_y_n", comments="", fmt="%.17g")


STATE_COLUMNS = ("state_time_s", "s_m", "lateral_m", "heading_error_rad", "alpha_translation",
                 "alpha_rotation", "normal_input", "speed_mps", "mode", "limits")
TRUTH_COLUMNS = ("truth_time_s", "x_m", "y_m", "yaw_rad")
WRENCH_FILE = "ft_wrench.csv"
"""A trial's raw F/T samples (the ft_sensor/wrench topic of a graph run)."""


def _read_columns(path: Path, names: tuple[str, ...]) -> np.ndarray:
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return table.reshape(-1, len(names))


def load_study_trial(run_dir: Path):
    """A written trial (state.csv, ground_truth.csv, ft_wrench.csv, scenario.yaml,
    params.yaml) as ``report.TrialData``; without ft_wrench.csv it has no F/T samples.

    Raises:
        OSError: no state or ground truth, or no scenario.
    """
    from epc_ros.core.sim.scenario import load_scenario
    from epc_ros.tools import report

    scenario = load_scenario(run_dir / "scenario.yaml")
    state = _read_columns(run_dir / "state.csv", STATE_COLUMNS)
    truth = _read_columns(run_dir / "ground_truth.csv", TRUTH_COLUMNS)
    series = {name: state[:, i] for i, name in enumerate(STATE_COLUMNS)}
    series.update({name: truth[:, i] for i, name in enumerate(TRUTH_COLUMNS)})
    wrench = (_read_columns(run_dir / WRENCH_FILE, ("t", "fx", "fy"))
              if (run_dir / WRENCH_FILE).is_file() else np.zeros((0, 3)))
    view = SimpleNamespace(name=run_dir.name, vehicle=scenario.vehicle.value,
                           path=scenario.path, obstacles=list(scenario.obstacles))
    yaw = report._sensor_yaw_from_params(run_dir) or 0.0
    return report.TrialData(
        run_dir.name, run_dir, series,
        np.round(series["state_time_s"] * NS_PER_S).astype(np.int64),
        np.round(series["truth_time_s"] * NS_PER_S).astype(np.int64),
        np.round(wrench[:, 0] * NS_PER_S).astype(np.int64), wrench[:, 1:3], view, yaw,
        "ground_truth.csv", [])


def analyse_study(out: Path, *, notes: list[str] | None = None, title: str = "Study",
                  prog: str = "epc-ros study") -> dict[str, Any]:
    """The analyses of the trials written under ``out/trials/<subject>/<trial>/`` (in the
    order ``trials/order.json`` lists), the power table and the page; the report document."""
    from epc_ros.tools import report

    order = json.loads((out / "trials" / "order.json").read_text())
    notes = list(notes or [])
    trials_by_subject: dict[str, list] = {}
    for subject, names in order.items():
        trials_by_subject[subject] = []
        for name in names:
            try:
                trials_by_subject[subject].append(
                    load_study_trial(out / "trials" / subject / name))
            except (OSError, ValueError) as err:
                notes.append(f"{subject}/{name}: not read: {err}")
    options = report.build_parser("epc-ros report").parse_args([str(out), "--out", str(out)])
    document, _plots = report.report_subjects(trials_by_subject, notes, "across", options,
                                              title=title)
    table = study_power.power_table()
    power_md = table.markdown()
    (out / "power.md").write_text(POWER_HEADER + "\n\n" + power_md + "\n")
    document["power_table"] = {"alpha": table.alpha, "subject_counts": list(table.subject_counts),
                               "effect_sizes": list(table.effect_sizes),
                               "power": [list(row) for row in table.power]}
    document["note"] = SIMULATED_NOTE
    (out / "report.json").write_text(json.dumps(document, indent=2))
    page = out / report.PAGE_NAME
    page.write_text(page.read_text() + "\n## Power of the across-subject paired test\n\n"
                    + POWER_HEADER + "\n\n" + power_md + "\n\n" + SIMULATED_NOTE + "\n")
    for note in document["across_subjects"]["notes"]:
        print(f"{prog}: {note}", file=sys.stderr)
    return document


def run_study(protocol_file: Path, out: Path, *, jobs: int = 2, prog: str = "epc-ros study"
              ) -> dict[str, Any]:
    """Plan, run and analyse a protocol; returns the report document (also report.json).

    Raises:
        ProtocolError: a protocol that cannot run at all.
    """
    started = time.monotonic()
    protocol, notes = load_protocol(protocol_file)
    planned, plan_notes = plan_trials(protocol, Path(protocol_file).resolve().parent)
    notes += plan_notes
    out.mkdir(parents=True, exist_ok=True)
    jobs_list = []
    order: dict[str, list[str]] = {}
    for trial in planned:
        run_dir = out / "trials" / trial["subject"] / trial["trial"]
        run_dir.mkdir(parents=True, exist_ok=True)
        scenario_file = run_dir / "scenario.yaml"
        scenario_file.write_text(yaml.safe_dump(trial["document"], sort_keys=False))
        jobs_list.append((str(scenario_file), str(run_dir)))
        order.setdefault(trial["subject"], []).append(trial["trial"])
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = pool.map(_run_trial, jobs_list)
            for job, result in zip(jobs_list, results):
                _write_trial(Path(job[1]), result, Path(job[0]))
    else:
        for job in jobs_list:
            _write_trial(Path(job[1]), _run_trial(job), Path(job[0]))
    (out / "trials" / "order.json").write_text(json.dumps(order, indent=2))
    title = f"Study {protocol.get('name', Path(protocol_file).stem)}: simulated subjects"
    document = analyse_study(out, notes=notes, title=title, prog=prog)
    document["study"] = {"protocol": str(protocol_file), "trials": len(planned),
                         "wall_time_s": time.monotonic() - started}
    (out / "report.json").write_text(json.dumps(document, indent=2))
    return document


POWER_HEADER = ("Two-sided paired t-test across subjects, alpha = 0.05; d = mean / SD of the "
                "per-subject first-five minus last-five difference (noncentral t).")
SIMULATED_NOTE = ("These subjects are simulated: a test instrument for the analyses and for "
                  "planning an experiment, not evidence about people.")


def main(argv: list[str], prog: str = "epc-ros study") -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("protocol", type=Path, help="a study protocol YAML")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: studies/<protocol name>)")
    parser.add_argument("--jobs", type=int, default=2, help="trials run in parallel")
    options = parser.parse_args(argv)
    out = options.out or Path("studies") / options.protocol.stem
    try:
        document = run_study(options.protocol, out.resolve(), jobs=max(1, options.jobs),
                             prog=prog)
    except (ProtocolError, OSError, yaml.YAMLError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return 2
    study = document["study"]
    print(f"{study['trials']} trials in {study['wall_time_s']:.0f} s; written in {out}: "
          f"report.md, trials.csv, report.json, power.md, trials/<subject>/<trial>/")
    return 0
