"""The vehicles epc_ros drives: one enum, the value of every node's ``vehicle`` parameter."""

from __future__ import annotations

import enum

__all__ = ["VehicleKind"]


class VehicleKind(str, enum.Enum):
    """Which vehicle a node serves: the unicycle wheelchair or the three-wheeled Scooter."""

    WHEELCHAIR = "wheelchair"
    SCOOTER = "scooter"
