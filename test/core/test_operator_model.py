"""The scripted operator's float path (one instant: what the simulated person does every
step) gives the array path's numbers: the push envelope, the tremor and the whole input, on
random scripts, times and arc lengths, before the start delay, after the stop time, on the
ramps and beyond the ends."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from epc_ros.core.sim.operator_model import LateralPush, OperatorScript, operator_input

ARC_LENGTHS = st.floats(-5.0, 25.0)
TIMES = st.floats(0.0, 40.0)


@st.composite
def pushes(draw):
    start = draw(st.floats(-2.0, 15.0))
    ramp = draw(st.floats(0.05, 2.0))
    length = draw(st.floats(2.0 * ramp, 10.0)) * (1.0 + 1e-9)  # (start + length) - start rounds
    return LateralPush(start_s_m=start, end_s_m=start + length,
                       magnitude=draw(st.floats(-30.0, 30.0)), ramp_m=ramp,
                       torque=draw(st.floats(-8.0, 8.0)))


@st.composite
def scripts(draw):
    stop = draw(st.one_of(st.none(), st.floats(0.0, 40.0)))
    return OperatorScript(
        forward_input=draw(st.floats(-10.0, 40.0)),
        pushes=tuple(draw(st.lists(pushes(), max_size=3))),
        start_delay_s=draw(st.floats(0.0, 5.0)), stop_time_s=stop,
        tremor_amplitude=draw(st.sampled_from([0.0, 0.3, 2.0])),
        tremor_frequency_hz=draw(st.floats(1.0, 15.0)), seed=draw(st.integers(0, 1000)))


@settings(max_examples=300, deadline=None)
@given(pushes(), ARC_LENGTHS)
def test_the_float_envelope_is_the_array_envelope(push, s_m):
    fast = push.envelope(s_m)
    assert isinstance(fast, float)
    assert fast == pytest.approx(float(push.envelope(np.array([s_m]))[0]), rel=1e-15,
                                 abs=1e-15)


@settings(max_examples=300, deadline=None)
@given(scripts(), TIMES, ARC_LENGTHS)
def test_the_float_operator_input_is_the_array_input(script, time_s, s_m):
    fast = operator_input(script, time_s, s_m)
    array = operator_input(script, np.array([time_s]), np.array([s_m]))
    for name in ("forward", "lateral", "torque"):
        value = getattr(fast, name)
        assert isinstance(value, float), name
        # np.sin and math.sin may differ in the last bit; the sums carry it at most.
        assert value == pytest.approx(float(getattr(array, name)[0]), rel=1e-13,
                                      abs=1e-13 * max(1.0, script.tremor_amplitude)), name


def test_hands_off_before_the_start_delay_and_after_the_stop_time():
    script = OperatorScript(forward_input=5.0, start_delay_s=1.0, stop_time_s=3.0,
                            pushes=(LateralPush(start_s_m=0.0, end_s_m=4.0, magnitude=2.0),))
    for time_s in (0.5, 3.0, math.nan):
        sample = operator_input(script, time_s, 2.0)
        assert (sample.forward, sample.lateral, sample.torque) == (0.0, 0.0, 0.0)
    assert operator_input(script, 2.0, 2.0).lateral == 2.0
