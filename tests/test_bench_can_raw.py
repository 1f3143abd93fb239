"""The ECUs read CAN-topic messages raw (`ebus_msgs_py.ecu_node.can_cycle_data`, issue 12's
graph speed): the same bytes rclpy's deserialisation gives, for every message a sender can put
on a CAN topic."""

from __future__ import annotations

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import MultiArrayDimension, UInt8MultiArray

from ebus_msgs_py.ecu_node import can_cycle_data
from ebus_msgs_py.io import can_cycle_message


def _typed(raw: bytes) -> bytes:
    return bytes(deserialize_message(raw, UInt8MultiArray).data)


@pytest.mark.parametrize("frames", [0, 1, 2, 3, 7])
def test_can_cycle_data_is_what_deserialisation_gives(frames: int) -> None:
    data = bytes((7 * i + 3) % 256 for i in range(16 * frames))
    raw = bytes(serialize_message(can_cycle_message(data)))
    assert can_cycle_data(raw) == _typed(raw) == data
    assert isinstance(can_cycle_data(raw), bytes)


def test_can_cycle_data_with_a_layout_falls_back_to_rclpy() -> None:
    """A foreign sender's layout with dimensions (labels of any length) moves the data."""
    msg = can_cycle_message(bytes(range(32)))
    msg.layout.dim = [MultiArrayDimension(label="frames", size=2, stride=32)]
    msg.layout.data_offset = 1
    raw = bytes(serialize_message(msg))
    assert can_cycle_data(raw) == _typed(raw) == bytes(range(32))


def test_can_cycle_data_of_a_cut_message_is_refused_like_rclpy() -> None:
    raw = bytes(serialize_message(can_cycle_message(bytes(32))))[:-5]
    with pytest.raises(Exception) as ours:  # noqa: PT011 (whatever rclpy raises)
        can_cycle_data(raw)
    with pytest.raises(type(ours.value)):
        _typed(raw)
