"""A run-time mode switch while moving: the Scooter stops until the input is neutral again."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from epc_ros.core.control.controller import (
    ControllerParameters,
    ElasticPathController,
    IntentSample,
    Mode,
    PoseSample,
    ReasonCode,
    SteeringSample,
)
from epc_ros.core.geometry.path_geometry import StraightLine


def assert_a_switch_while_moving_waits_for_neutral(
        switch: Callable[[ElasticPathController], None], *, path=None):
    """Guided and pushing on ``path`` (default: a line), ``switch(controller)`` changes a
    parameter: the next tick is STOPPED (waiting for neutral), and motion resumes only after
    a neutral tick.

    Returns (controller, tick(k, intent), the pushing intent), to go on from tick 5."""
    controller = ElasticPathController(ControllerParameters(vehicle="scooter"),
                                       path=path or StraightLine(length_m=50.0))
    neutral = IntentSample(0, 0.0, 0.0, 0.0, 0.0, True)
    pushing = IntentSample(0, 20.0, 20.0, 0.0, 0.0, True)

    def tick(k, intent):
        now = k * 10_000_000
        return controller.step(now, PoseSample(now, 0.01 * k, 0.0, 0.0, 0.5),
                               dataclasses.replace(intent, stamp_ns=now),
                               SteeringSample(now, 0.0, 0.0))

    tick(0, neutral)
    assert tick(1, pushing).mode is Mode.GUIDED
    switch(controller)
    stopped = tick(2, pushing)
    assert stopped.mode is Mode.STOPPED
    assert stopped.reason_code is ReasonCode.WAITING_FOR_NEUTRAL
    tick(3, neutral)
    assert tick(4, pushing).mode is Mode.GUIDED
    return controller, tick, pushing
