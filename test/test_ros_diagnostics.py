"""Pieces without DDS: the input counters the nodes report, manipulability, message converters."""

import math

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped

from coop_kinematics.ros.diagnostics import manipulability
from coop_kinematics.ros.message_conversions import (
    accel_to_array,
    fill_pose,
    matrix_from_multiarray,
    matrix_message,
    pose_to_matrix,
    twist_to_array,
)
from coop_kinematics.streams.counting import InputCounter, SequenceGapCounter, StampGapCounter
from coop_kinematics.streams.input_report import ERROR, OK


def test_counter_totals_and_periods():
    counter = InputCounter()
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
    o = msg.pose.orientation
    x, y, z, w = o.x, o.y, o.z, o.w
    assert x * x + y * y + z * z + w * w == pytest.approx(1.0, abs=1e-15)
    assert w >= 0.0
    np.testing.assert_allclose(pose_to_matrix(msg), pose, atol=1e-14)


def test_readers_and_matrix_message_round_trip():
    twist, accel = TwistStamped(), AccelStamped()
    lin, ang = twist.twist.linear, twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = np.arange(6.0).tolist()
    lin, ang = accel.accel.linear, accel.accel.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (-np.arange(6.0)).tolist()
    np.testing.assert_array_equal(twist_to_array(twist), np.arange(6.0))
    np.testing.assert_array_equal(accel_to_array(accel), -np.arange(6.0))
    m = np.arange(12.0).reshape(6, 2)
    msg = matrix_message(m)
    assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("rows", 6, 12),
                                                                      ("cols", 2, 2)]
    assert msg.layout.data_offset == 0
    np.testing.assert_array_equal(np.asarray(msg.data), m.ravel())
    np.testing.assert_array_equal(matrix_from_multiarray(msg), m)


S_NS = 1_000_000_000
T = 10_000_000  # 100 Hz


def _feed(counter, steps_ns, start_ns=1_000 * S_NS):
    """Observe the stamps start, start + steps[0], ...; return each call's result."""
    stamp = start_ns
    results = [counter.observe(stamp)]
    for step in steps_ns:
        stamp += step
        results.append(counter.observe(stamp))
    return results


def test_stamp_gaps_count_each_hole_of_a_regular_stream_one_message_late():
    counter = StampGapCounter(max_gap_s=0.5)
    results = _feed(counter, [T] * 20 + [4 * T] + [T] * 5 + [2 * T, T])
    assert sum(results) == 4
    # the 4T step (3 lost) is reported by the next message, the 2T step (1 lost) likewise
    assert results[22] == 3 and results[28] == 1 and results.count(0) == len(results) - 2
    assert counter.mean_step_s == pytest.approx(0.01, abs=1e-15)


def test_stamp_gaps_a_jittery_but_lossless_stream_counts_nothing():
    rng = np.random.default_rng(7)
    counter = StampGapCounter()
    steps = (T + rng.uniform(-0.3, 0.3, 5000) * T).astype(int)
    assert sum(_feed(counter, steps)) == 0
    # steps spread over 1-3 ms (the fuzz generator's) never look like a gap either
    counter.reset()
    assert sum(_feed(counter, rng.integers(1_000_000, 3_000_001, 20000))) == 0


def test_stamp_gaps_a_stall_followed_by_its_backlog_is_not_a_loss():
    counter = StampGapCounter()
    # 30 regular steps, a 5-period stall, then the 4 late messages 0.1 T apart, regular again
    steps = [T] * 30 + [5 * T] + [T // 10] * 4 + [int(0.6 * T)] + [T] * 10
    assert sum(_feed(counter, steps)) == 0
    # the same stall without the backlog: its 4 messages were lost
    counter.reset()
    assert sum(_feed(counter, [T] * 30 + [5 * T] + [T] * 10)) == 4


def test_stamp_gaps_restart_on_backwards_repeated_gapped_stamps_reset_and_publishers():
    counter = StampGapCounter(max_gap_s=0.5)
    _feed(counter, [T] * 20)
    stamp = 1_000 * S_NS + 20 * T
    assert counter.observe(stamp) == 0  # repeated: restart, nothing counted
    # the stream starts again: its first step seeds the mean; right after the seed a 2T
    # step may still be jitter (dev starts at avg / 4), after one more regular step not
    assert _feed(counter, [T, T, 2 * T, T], start_ns=stamp)[1:] == [0, 0, 0, 1]
    assert StampGapCounter().observe(stamp) == 0
    assert _feed(StampGapCounter(), [T, 2 * T, T]) == [0, 0, 0, 0]
    assert counter.observe(stamp - T) == 0  # backwards: restart
    assert counter.observe(stamp + S_NS) == 0  # a 1.01 s pause: not 100 lost messages
    assert _feed(counter, [T, T, 2 * T, T], start_ns=stamp + S_NS) == [0, 0, 0, 0, 1]
    counter.reset()  # e.g. a message without a stamp
    assert counter.observe(stamp + S_NS + 5 * T) == 0  # first stamp of the restarted stream
    assert counter.mean_step_s == 0.0
    assert _feed(counter, [T, T, 3 * T, T], start_ns=10**13) == [0, 0, 0, 0, 2]
    counter.single_publisher = False  # two publishers' stamps interleave: nothing counted
    assert _feed(counter, [T, T, 3 * T, T], start_ns=2 * 10**13) == [0] * 5
