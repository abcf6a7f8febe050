"""Why a device sample was refused, as data: the kind beside the human text.

The input shapers and the odometry fusion say why they refuse a sample; the nodes count the
refusals by kind for /diagnostics. The kind travels as an enum, so no shell parses prose.
"""

from __future__ import annotations

import dataclasses
import enum

__all__ = ["Rejection", "RejectionKind"]


class RejectionKind(enum.Enum):
    """Why an input message was refused (the nodes' diagnostic counter names)."""

    NON_FINITE = "non_finite"
    STALE = "stale"
    FUTURE = "future"
    OUT_OF_ORDER = "out_of_order"
    WRONG_FRAME = "wrong_frame"
    MISSING_JOINT = "missing_joint"
    IMPLAUSIBLE = "implausible"
    MALFORMED = "malformed"


@dataclasses.dataclass(frozen=True, slots=True)
class Rejection:
    """One refusal: its kind and the sentence a person reads."""

    kind: RejectionKind
    text: str
