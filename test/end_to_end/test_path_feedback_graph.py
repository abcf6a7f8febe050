"""Feeling the path in the graph: the default scenario's joy/set_feedback, from its bag.

The default scenario enables ``feedback``; the controller publishes one JoyFeedbackArray per
tick after its ElasticState. Replayed through the core's PathFeedback from the recorded
state, the intensities must be the published ones (float32), rise with the deviation while
the person pushes, and be 0 at the end, after the release.
"""

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from epc_ros.bag.typestore import typestore
from epc_ros.core.control.controller import Mode
from epc_ros.core.control.path_feedback import PathFeedback, PathFeedbackParameters
from epc_ros.graph import names
from epc_ros.tools.run_report import load_run_series

pytestmark = pytest.mark.timeout(600)

SATURATION_M = 2.5  # config/wheelchair.yaml: wheelchair.max_restoring_deviation_m


def _feedback(bag):
    topic = names.resolved(names.JOY_FEEDBACK)
    values = []
    with AnyReader([bag], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        assert connections, "no joy/set_feedback in the bag"
        for connection, _, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            assert len(message.array) == 1 and message.array[0].type == 1  # TYPE_RUMBLE
            values.append(message.array[0].intensity)
    return np.array(values)


def test_the_feedback_rises_with_the_deviation_and_falls_to_zero(default_scenario_run):
    run_dir, _ = default_scenario_run
    series = load_run_series(run_dir / "bag")
    published = _feedback(run_dir / "bag")
    assert len(published) == len(series["lateral_m"])
    core = PathFeedback(PathFeedbackParameters(enabled=True))
    expected = np.array([core.update_from_tick(
        int(round(t * 1e9)), is_moving=mode not in (Mode.FAULT, Mode.STOPPED), lateral_m=y,
        alpha=a, saturation_m=SATURATION_M) for t, mode, y, a in zip(
            series["state_time_s"], series["mode"], series["lateral_m"],
            series["alpha_translation"])])
    np.testing.assert_allclose(published, expected, atol=1e-6)
    lateral = np.abs(series["lateral_m"])
    peak = int(np.argmax(lateral))
    assert published[peak] > 0.05
    # Silent on the path before the push; rises with |y| on the way out...
    before = np.flatnonzero(series["alpha_translation"] > 0.0)[0]
    assert np.max(published[:before]) == 0.0
    rising = slice(before, peak)
    assert np.corrcoef(lateral[rising], published[rising])[0, 1] > 0.8
    # ... and is 0 at the end, back on the path after the release.
    assert published[-1] == 0.0 and lateral[-1] < 0.05
