"""The studio's runs (pure): what a run is, its record, and when a played run's inputs are due.

A *run* is one Start..end segment of a studio session: it begins when the page presses Start
(the controller released) and ends at the first Abort, Reset, applied set-up, Play, close of
the driving page, or (a played run) the end of the played input. Its record is a bag of its
own that the studio writes over that span, ``<run dir>/runs/<n>/bag`` (the session's bag, the
recorder's, holds everything of the whole session beside it); with it the studio keeps what
Play needs to start the same run again: the guiding path (its YAML), the vehicle's true pose
at Start and the obstacles of that moment. Times are integer ns of sim time.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Sequence
from typing import Any

from epc_ros.core.units import NS_PER_S

__all__ = ["RunStatus", "RunSetup", "StudioRun", "StudioRuns", "play_due_times"]


class RunStatus(enum.Enum):
    """Where a run's record is."""

    RECORDING = "recording"
    READY = "ready"
    FAILED = "failed"


@dataclasses.dataclass(frozen=True, slots=True)
class RunSetup:
    """What a run started from: the path (path-file YAML), the true pose (x m, y m, yaw rad,
    odom frame) and the obstacles ((x m, y m, radius m) each)."""

    path_yaml: str
    pose: tuple[float, float, float]
    obstacles: tuple[tuple[float, float, float], ...]


@dataclasses.dataclass(slots=True)
class StudioRun:
    """One run: number (1, 2, ...), span, set-up, where its record is and how it went."""

    number: int
    start_ns: int
    setup: RunSetup
    played_from: int | None = None
    stop_ns: int | None = None
    status: RunStatus = RunStatus.RECORDING
    reason: str = ""
    bag: str = ""
    file: str = ""

    def summary(self) -> dict[str, Any]:
        """The page's view of the run (no paths on disk: the page downloads by number)."""
        duration = (None if self.stop_ns is None
                    else (self.stop_ns - self.start_ns) / NS_PER_S)
        return {"run": self.number, "start_s": self.start_ns / NS_PER_S, "duration_s": duration,
                "played_from": self.played_from, "status": self.status.value,
                "reason": self.reason, "downloadable": bool(self.file)}


class StudioRuns:
    """The session's runs, at most one recording at a time."""

    def __init__(self) -> None:
        self.runs: list[StudioRun] = []

    @property
    def recording(self) -> StudioRun | None:
        """The run being recorded, if any."""
        return self.runs[-1] if self.runs and self.runs[-1].status is RunStatus.RECORDING \
            else None

    def begin(self, start_ns: int, setup: RunSetup, *, played_from: int | None = None
              ) -> StudioRun | None:
        """Start run n+1 at ``start_ns``; None while one is recording (Start pressed twice)."""
        if self.recording is not None:
            return None
        run = StudioRun(len(self.runs) + 1, int(start_ns), setup, played_from)
        self.runs.append(run)
        return run

    def end(self, stop_ns: int) -> StudioRun | None:
        """End the recording run at ``stop_ns`` (its bag then closed: ready); None when none
        records. A run that lasted no time at all failed (nothing recorded)."""
        run = self.recording
        if run is None:
            return None
        if stop_ns <= run.start_ns:
            run.status, run.reason, run.stop_ns = RunStatus.FAILED, "no time passed", stop_ns
            return None
        run.stop_ns, run.status = int(stop_ns), RunStatus.READY
        return run

    def get(self, number: int) -> StudioRun | None:
        """Run ``number`` (1-based), if the session has it."""
        return self.runs[number - 1] if 1 <= number <= len(self.runs) else None

    def ready(self, number: int) -> StudioRun:
        """Run ``number`` with its record cut.

        Raises:
            ValueError: no such run, or its record is not (yet) there; the reason says which.
        """
        run = self.get(number)
        if run is None:
            raise ValueError(f"no run {number} (the session has {len(self.runs)})")
        if run.status is not RunStatus.READY:
            raise ValueError(f"run {number} is {run.status.value}"
                             + (f": {run.reason}" if run.reason else ""))
        return run

    def summaries(self) -> list[dict[str, Any]]:
        """Every run as the page lists it."""
        return [run.summary() for run in self.runs]


def play_due_times(input_stamps_ns: Sequence[int], recorded_start_ns: int,
                   new_start_ns: int) -> list[int]:
    """When each recorded input is due in the new run (sim ns): at the same offset from Start
    as it was recorded, so the person's timing relative to Start is played as it was.

    Raises:
        ValueError: the stamps are not in non-decreasing order.
    """
    due = []
    previous = None
    for stamp in input_stamps_ns:
        if previous is not None and stamp < previous:
            raise ValueError(f"recorded inputs out of order: {stamp} ns after {previous} ns")
        previous = stamp
        due.append(int(new_start_ns + (stamp - recorded_start_ns)))
    return due
