"""Benchmark 9: four wheelchairs in one ROS domain (`epc-ros sim --fleet 4`) against one alone.

Each repetition, in alternating order (the harness), runs the short elastic scenario (3 s
simulated, 300 lockstep steps, composed) once alone and once as a fleet of four
(``/chair1`` .. ``/chair4``, each its own graph, clock, frames and recorder). Figures:

- wall time per lockstep step of the fleet's members against the solo run's (the plant's
  log: step 0 to the last step). Bar: at most 4 x solo, i.e. no slower than running the four
  one after another (four graphs share the machine's cores);
- the fleet's wall time (start-up to every member's summary) against four solo runs';
- the largest difference of any member's state, ground truth and odometry series from the
  solo run's. Bar: <= 1e-6 (lockstep: each member is a solo run, whatever the others do);
- the global-topic messages of another member in a member's bag. Bar: 0.

Run: ``tools/with_env.sh .venv/bin/python bench/fleet.py``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
sys.path.insert(0, str(BENCH_DIR))

from _harness import Report, alternate, summarize  # noqa: E402

from epc_ros.bag.reader import BagReader  # noqa: E402
from epc_ros.bag.run_series import STATE_FIELDS, read_run  # noqa: E402
from epc_ros.graph import names  # noqa: E402
from epc_ros.graph.namespaces import GLOBAL_TOPIC_ORIGINS, is_own_message  # noqa: E402
from epc_ros.tools.fleet import run_fleet  # noqa: E402
from epc_ros.tools.sim import run_scenario  # noqa: E402

MEMBERS = 4
DURATION_S = 3.0
POSE_TOPICS = (names.GROUND_TRUTH, names.ODOM)
MEMBER_OPTIONS = ["--composed", "--no-plot"]


def bench_scenario(directory: Path) -> Path:
    """wheelchair_short_elastic cut to DURATION_S (its elastic push comes in the first 3 s)."""
    source = ROOT / "config" / "scenarios" / "wheelchair_short_elastic.yaml"
    document = yaml.safe_load(source.read_text())
    document.update(name="bench_fleet", duration_s=DURATION_S)
    file = directory / "bench_fleet.yaml"
    file.write_text(yaml.safe_dump(document, sort_keys=False))
    return file


def series_difference(bag: Path, reference: Path) -> float:
    """The largest |difference| of a bag's state, ground truth and odometry from another's
    (inf when their ticks or stamps differ)."""
    ours = read_run(bag, pose_topics=POSE_TOPICS)
    theirs = read_run(reference, pose_topics=POSE_TOPICS)
    if not np.array_equal(ours.state_stamps_ns, theirs.state_stamps_ns):
        return float("inf")
    worst = max(float(np.max(np.abs(ours.state[key] - theirs.state[key])))
                for key in STATE_FIELDS)
    for topic in POSE_TOPICS:
        mine, reference_pose = ours.pose(topic), theirs.pose(topic)
        if mine is None or not np.array_equal(mine.stamps_ns, reference_pose.stamps_ns):
            return float("inf")
        for field in ("x_m", "y_m", "yaw_rad"):
            worst = max(worst, float(np.max(np.abs(getattr(mine, field)
                                                   - getattr(reference_pose, field)))))
    return worst


def foreign_messages(bag: Path, namespace: str) -> int:
    """Messages on the global topics of a bag that are not ``namespace``'s own."""
    with BagReader(bag) as reader:
        topics = [topic for topic in GLOBAL_TOPIC_ORIGINS if topic in reader.topics]
        return sum(1 for record in reader.messages(topics)
                   if not is_own_message(record.topic, record.message, namespace))


def main() -> int:
    report = Report("fleet", f"{MEMBERS} wheelchairs in one ROS domain (lockstep, composed)")
    work = Path(tempfile.mkdtemp(prefix="bench_fleet_"))
    scenario_file = bench_scenario(work)
    runs = {"solo": 0, "fleet": 0}
    solo_bags: list[Path] = []
    solo_wall: list[float] = []
    fleet_wall: list[float] = []
    differences: list[float] = []
    foreign: list[int] = []
    failures: list[str] = []

    def solo() -> float:
        runs["solo"] += 1
        run_dir = work / f"solo{runs['solo']}"
        summary = run_scenario(scenario_file, run_dir, plot=False, composed=True)
        if summary["verdict"] != "pass":
            failures.append(f"solo {runs['solo']}: {summary['verdict']}")
        solo_bags.append(run_dir / "bag")
        solo_wall.append(summary["wall_time_s"])
        return 1e3 * summary["wall_time_stepping_s"] / summary["steps"]

    def fleet() -> list[float]:
        runs["fleet"] += 1
        fleet_dir = work / f"fleet{runs['fleet']}"
        summary = run_fleet(scenario_file, fleet_dir, members=MEMBERS,
                            member_options=MEMBER_OPTIONS)
        if summary["verdict"] != "pass":
            failures.append(f"fleet {runs['fleet']}: {summary['verdict']}")
            return []
        fleet_wall.append(summary["wall_time_s"])
        for name, member in summary["members"].items():
            bag = fleet_dir / name / "bag"
            # The first repetition's solo run is the reference (every solo run is the same).
            reference = solo_bags[0] if solo_bags else None
            if reference is not None:
                differences.append(series_difference(bag, reference))
            foreign.append(foreign_messages(bag, member["namespace"]))
        return [1e3 * member["wall_time_stepping_s"] / member["steps"]
                for member in summary["members"].values()]

    samples = alternate({"solo": solo, "fleet": fleet})
    solo_step = summarize(samples["solo"])
    report.add("wall time per step, solo", "ms", solo_step, note="reference")
    if samples["fleet"]:
        fleet_step = summarize(samples["fleet"])
        report.add(f"wall time per step, each of {MEMBERS} members", "ms", fleet_step,
                   reference=f"solo {solo_step.median:.2f} ms",
                   bar=f"<= {MEMBERS} x solo",
                   passed=fleet_step.median <= MEMBERS * solo_step.median)
        report.add(f"fleet wall time ({MEMBERS} members)", "s", summarize(fleet_wall),
                   reference=f"{MEMBERS} solo runs {MEMBERS * np.median(solo_wall):.1f} s")
    report.add("largest member - solo difference (state, ground truth, odometry)", "",
               max(differences) if differences else float("nan"), bar="<= 1e-6",
               passed=bool(differences) and max(differences) <= 1e-6,
               note=f"{len(differences)} member runs")
    report.add("other members' global messages in a bag", "messages",
               float(sum(foreign)) if foreign else float("nan"), bar="0",
               passed=bool(foreign) and sum(foreign) == 0,
               note="; ".join(failures) or "every run passed")
    report.write()
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
