"""A recorded operator input, played back step by step into a new run (lockstep replay).

The thesis compared its three F_perp methods (section 5.3, Fig. 5.8) by recording the
joystick stream of one run and feeding that same stream to the others. In a lockstep run the
simulated operator answers each ground-truth sample; with a recording it answers with the
newest recorded sample stamped at or before the sample's stamp (a zero-order hold: a
recording from a lockstep run of the same step size matches stamp for stamp; one from a
realtime run or another rate is held between its samples). Before the recording's first
sample and after its last (plus one recorded period, ``hold_ns``) the person is hands off.

Values are replayed as recorded, bad ones too (a NaN in the recording reaches the input node,
which refuses it, as it did when recorded).
"""

from __future__ import annotations

import bisect
import dataclasses
from collections.abc import Sequence

__all__ = ["RecordedInput", "RecordedInputError"]


class RecordedInputError(ValueError):
    """A recording that cannot be played (empty, or samples of different lengths)."""


@dataclasses.dataclass(frozen=True)
class RecordedInput:
    """Samples of one device stream by stamp (ns of the recorded run's clock).

    Attributes:
        stamps_ns: header stamps, non-decreasing (a repeated stamp: the later sample wins).
        samples: one tuple of values per stamp, all of one length (e.g. joystick axes and
            enable button, or force x, force y, torque z).
        hold_ns: how long after the last stamp its sample still holds (the recording's
            median period; 0 for a single sample).
    """

    stamps_ns: tuple[int, ...]
    samples: tuple[tuple[float, ...], ...]
    hold_ns: int

    @classmethod
    def from_samples(cls, stamps_ns: Sequence[int],
                     samples: Sequence[Sequence[float]]) -> RecordedInput:
        """Order by stamp (stable: equal stamps keep their recorded order).

        Raises:
            RecordedInputError: no sample, lengths differ, or the stamps and samples differ
                in number.
        """
        if len(stamps_ns) != len(samples):
            raise RecordedInputError(f"{len(stamps_ns)} stamps for {len(samples)} samples")
        if not samples:
            raise RecordedInputError("the recording holds no sample")
        widths = {len(sample) for sample in samples}
        if len(widths) != 1:
            raise RecordedInputError(f"samples of different lengths {sorted(widths)}")
        order = sorted(range(len(stamps_ns)), key=lambda i: int(stamps_ns[i]))
        stamps = tuple(int(stamps_ns[i]) for i in order)
        periods = sorted(b - a for a, b in zip(stamps, stamps[1:]) if b > a)
        hold = periods[len(periods) // 2] if periods else 0
        return cls(stamps, tuple(tuple(float(v) for v in samples[i]) for i in order), hold)

    @property
    def end_ns(self) -> int:
        """The stamp from which the recording no longer holds (hands off)."""
        return self.stamps_ns[-1] + self.hold_ns

    def at(self, stamp_ns: int) -> tuple[float, ...] | None:
        """The newest sample stamped at or before ``stamp_ns``; None (hands off) before the
        first sample and from :attr:`end_ns` on."""
        index = bisect.bisect_right(self.stamps_ns, stamp_ns) - 1
        if index < 0 or (stamp_ns >= self.end_ns and stamp_ns > self.stamps_ns[-1]):
            return None
        return self.samples[index]
