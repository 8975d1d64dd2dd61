"""coop_kinematics/output_messages.py: the output tables and locating numbers in bytes."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from coop_kinematics.output_messages import (
    RELATIVE_OUTPUT_MESSAGES,
    ROBOT_OUTPUT_MESSAGES,
    STAMP_SENTINEL,
    locate_fields,
)

_LE = b"\x00\x01\x00\x00"


def test_the_tables_give_each_topic_its_type_field_and_frame_roles():
    assert {t: (m.type_name.rsplit("/", 1)[1], m.field, m.frame_ids.get("header"))
            for t, m in ROBOT_OUTPUT_MESSAGES.items()} == {
        "pose": ("PoseStamped", "pose", "base"), "twist": ("TwistStamped", "twist", "base"),
        "twist_local": ("TwistStamped", "twist_local", "tip"),
        "accel": ("AccelStamped", "accel", "base"),
        "accel_local": ("AccelStamped", "accel_local", "tip"),
        "jacobian": ("Float64MultiArray", "jacobian", None)}
    velocity = RELATIVE_OUTPUT_MESSAGES["relative_velocity"]
    assert velocity.frames({"part": "P", "tool": "T"}) == {
        "header": "P", "body_frame_id": "T", "reference_frame_id": "P"}
    assert RELATIVE_OUTPUT_MESSAGES["relative_twist_part"].frame_ids == {"header": "tool"}
    assert [m.value_count(4) for m in RELATIVE_OUTPUT_MESSAGES.values()] == [7, 6, 6, 6, 6, 24]
    assert not RELATIVE_OUTPUT_MESSAGES["relative_jacobian"].stamped


def _stamped_message(values, sec, nanosec, frame=b"frame\x00"):
    """A toy stamped CDR message: stamp, a frame string, padding, float64 values."""
    body = struct.pack("<iI", sec, nanosec) + struct.pack("<I", len(frame)) + frame
    body += bytes(-len(body) % 8)
    return _LE + body + np.asarray(values, "<f8").tobytes()


def test_locate_fields_finds_the_stamp_and_numbers_the_serializer_wrote():
    layout = locate_fields(_stamped_message, 3, 2, True, "toy")
    assert (layout.stamp_at, layout.values_at, layout.count) == (4, 28, 3)
    assert struct.unpack_from("<II", layout.data, layout.stamp_at) == STAMP_SENTINEL
    longer = locate_fields(lambda v, s, n: _stamped_message(v, s, n, b"a_longer_frame\x00"), 3,
                           2, True, "toy")
    assert (longer.stamp_at, longer.values_at) == (4, 36)


@pytest.mark.parametrize("serialize, message", [
    (lambda v, s, n: b"\x01\x01\x00\x00" + _stamped_message(v, s, n)[4:],
     "toy: serialized prototype is not little-endian CDR"),
    (lambda v, s, n: _stamped_message(np.zeros(3), s, n),
     "cannot locate the numbers of toy in the serialized prototype"),
    (lambda v, s, n: _stamped_message(v, s, n) + np.asarray(v, "<f8").tobytes(),
     "cannot locate the numbers of toy in the serialized prototype"),
    (lambda v, s, n: _stamped_message(v, 0, 0),
     "cannot locate the stamp of toy in the serialized prototype"),
])
def test_locate_fields_refuses_bytes_where_a_number_is_not_found_exactly_once(serialize,
                                                                            message):
    with pytest.raises(ValueError, match="^" + message):
        locate_fields(serialize, 3, 0, True, "toy")
