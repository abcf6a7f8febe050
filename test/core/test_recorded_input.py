"""Lockstep replay of a recorded operator input (core/playback/recorded_input.py)."""

import pytest

from epc_ros.core.playback.recorded_input import RecordedInput, RecordedInputError

MS = 1_000_000


def test_each_stamp_gets_the_newest_sample_at_or_before_it_and_hands_off_outside():
    recording = RecordedInput.from_samples([30 * MS, 10 * MS, 20 * MS],
                                           [(0.3, 1.0, 1.0), (0.1, 1.0, 1.0), (0.2, 1.0, 1.0)])
    assert recording.stamps_ns == (10 * MS, 20 * MS, 30 * MS)  # ordered by stamp
    assert recording.hold_ns == 10 * MS
    assert recording.at(9 * MS) is None  # before the first sample
    assert recording.at(10 * MS) == (0.1, 1.0, 1.0)  # stamp for stamp
    assert recording.at(25 * MS) == (0.2, 1.0, 1.0)  # held between samples
    assert recording.at(39 * MS) == (0.3, 1.0, 1.0)  # the last, for one period
    assert recording.at(40 * MS) is None  # then hands off


def test_a_repeated_stamp_plays_the_later_sample_and_a_single_sample_holds_only_its_stamp():
    recording = RecordedInput.from_samples([10, 10], [(1.0,), (2.0,)])
    assert recording.at(10) == (2.0,)
    single = RecordedInput.from_samples([10], [(1.0,)])
    assert single.hold_ns == 0
    assert single.at(10) == (1.0,) and single.at(11) is None


def test_values_are_replayed_as_recorded_even_bad_ones():
    recording = RecordedInput.from_samples([0, 10], [(float("nan"), 0.0), (0.5, 0.0)])
    sample = recording.at(0)
    assert sample is not None and sample[0] != sample[0]  # NaN: the input node refuses it


@pytest.mark.parametrize(("stamps", "samples", "words"), [
    ([], [], "no sample"),
    ([0, 1], [(1.0,)], "2 stamps for 1 samples"),
    ([0, 1], [(1.0,), (1.0, 2.0)], "different lengths"),
])
def test_an_unplayable_recording_is_refused(stamps, samples, words):
    with pytest.raises(RecordedInputError, match=words):
        RecordedInput.from_samples(stamps, samples)
