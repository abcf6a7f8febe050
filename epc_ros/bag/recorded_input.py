"""Read a run's operator input from its bag, for lockstep replay (core/playback/recorded_input)."""

from __future__ import annotations

import os

from epc_ros.bag.reader import BagReader, BagReadError
from epc_ros.core.playback.recorded_input import RecordedInput
from epc_ros.core.units import ns_from_header
from epc_ros.core.vehicle import VehicleKind
from epc_ros.graph import names

__all__ = ["read_recorded_input", "recorded_input_topic"]


def recorded_input_topic(vehicle: VehicleKind) -> str:
    """The operator's device topic: the joystick (wheelchair) or the handle wrench (Scooter)."""
    return "/" + (names.HANDLE_WRENCH if vehicle is VehicleKind.SCOOTER else names.JOY)


def read_recorded_input(bag: os.PathLike | str, vehicle: VehicleKind) -> RecordedInput:
    """The operator input a bag recorded, by header stamp.

    Wheelchair: sensor_msgs/Joy as (axes[0] lateral, axes[1] forward, buttons[0] enable);
    Scooter: the handle's geometry_msgs/WrenchStamped as (force x, force y, torque z).

    Raises:
        BagReadError: the bag cannot be read, or holds no such topic or message (the message
            names the topic and the bag).
    """
    topic = recorded_input_topic(vehicle)
    stamps: list[int] = []
    samples: list[tuple[float, ...]] = []
    with BagReader(bag) as reader:
        if topic not in reader.topics:
            raise BagReadError(f"{bag}: no {topic} to replay (the bag has "
                               f"{', '.join(sorted(reader.topics)) or 'no topic'})")
        for record in reader.messages([topic]):
            message = record.message
            stamps.append(ns_from_header(message.header))
            if vehicle is VehicleKind.SCOOTER:
                force, torque = message.wrench.force, message.wrench.torque
                samples.append((force.x, force.y, torque.z))
            else:
                axes = list(message.axes) + [0.0, 0.0]
                buttons = list(message.buttons) + [0]
                samples.append((axes[0], axes[1], float(buttons[0])))
    if not samples:
        raise BagReadError(f"{bag}: {topic} holds no message to replay")
    return RecordedInput.from_samples(stamps, samples)
