"""Reusable ROS-layer pieces without DDS: counters, gap counting, manipulability, converters."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped

from coop_kinematics.ros.convert import (
    MatrixMessage,
    accel_to_array,
    fill_accel,
    fill_pose,
    fill_twist,
    matrix_from_multiarray,
    pose_to_matrix,
    rotation_to_quaternion,
    twist_to_array,
)
from coop_kinematics.ros.diagnostics import (
    ERROR,
    OK,
    DiagnosticsCounter,
    SequenceGapCounter,
    manipulability,
)


def test_counter_totals_and_periods():
    counter = DiagnosticsCounter()
    assert counter.period_snapshot(0).received == 0
    for _ in range(3):
        counter.accept()
    counter.reject("missing_joint", "joint(s) 'q3' missing")
    counter.drop(5)
    period = counter.period_snapshot(2_000_000_000)
    assert (period.accepted, period.rejected, period.dropped) == (3, 1, 5)
    assert period.input_rate_hz == pytest.approx(2.0)
    assert counter.rejected_by_reason == {"missing_joint": 1}
    assert counter.last_detail == "joint(s) 'q3' missing"
    assert counter.period_snapshot(3_000_000_000).received == 0
    assert isinstance(OK, bytes) and ERROR == b"\x02"


def test_sequence_gaps_count_lost_messages_for_one_publisher_only():
    gaps = SequenceGapCounter()
    assert gaps.lost({"publication_sequence_number": 40}) == 0  # base, not a loss
    assert gaps.lost({"publication_sequence_number": 41}) == 0
    assert gaps.lost({"publication_sequence_number": 45}) == 3
    gaps.single_publisher = False
    assert gaps.lost({"publication_sequence_number": 50}) == 0
    assert gaps.lost({"publication_sequence_number": None}) == 0
    assert (gaps.first, gaps.last) == (40, 50)


def test_manipulability_of_known_matrices():
    w, inv_cond = manipulability(np.diag([2.0, 0.5, 1.0]))
    assert w == pytest.approx(1.0) and inv_cond == pytest.approx(0.25)
    w, inv_cond = manipulability(np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]))
    assert w == 0.0 and inv_cond == 0.0


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


@pytest.mark.parametrize(
    ("axis", "angle"),
    [
        ([1, 0, 0], 0.0),
        ([0, 0, 1], math.pi),
        ([1, 1, 0], math.pi),
        ([1, 2, 3], 2.9),
        ([0, 1, 0], -1.2),
        ([1, -1, 1], 3.14159),
    ],
)
def test_quaternion_round_trip_including_half_turns(axis, angle):
    pose = np.eye(4)
    pose[:3, :3] = rotation(axis, angle)
    pose[:3, 3] = [0.1, -0.2, 0.3]
    msg = PoseStamped()
    fill_pose(msg, pose)
    x, y, z, w = rotation_to_quaternion(pose)
    assert x * x + y * y + z * z + w * w == pytest.approx(1.0, abs=1e-15)
    assert w >= 0.0
    np.testing.assert_allclose(pose_to_matrix(msg), pose, atol=1e-14)


def test_fillers_write_in_place_and_matrix_message_shares_memory():
    twist, accel = TwistStamped(), AccelStamped()
    fill_twist(twist, np.arange(6.0))
    fill_accel(accel, -np.arange(6.0))
    np.testing.assert_array_equal(twist_to_array(twist), np.arange(6.0))
    np.testing.assert_array_equal(accel_to_array(accel), -np.arange(6.0))
    holder = MatrixMessage(6, 2)
    first = holder.msg
    m = np.arange(12.0).reshape(6, 2)
    assert holder.write(m) is first
    np.testing.assert_array_equal(matrix_from_multiarray(first), m)
    holder.write(2 * m)
    np.testing.assert_array_equal(np.asarray(first.data), 2 * m.ravel())
