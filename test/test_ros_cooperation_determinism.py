"""The cooperation node fed in-process, message by message, in chosen orders and at chosen times.

No executor and no DDS delivery decide anything here: each serialized JointState is handed to
the node's subscription callback (``joint_states[role].on_message``) in the order the test
picks, published outputs are captured from the node's publishers, and the staleness check is
called with the times the test picks. So these tests pin, deterministically, what the DDS
tests can only sample (docs/reliability.md, "The three failures of issue 12"):

- each robot's qd/qdd, hence every published number, depend on that robot's own stream only,
  never on how the two streams interleave (failure 1: a refused pair used to restart both
  robots' estimators at whatever point the other stream had reached);
- a robot whose first state has not arrived is "waiting for first joint_states" (WARN), not
  stale, and is not counted in ``stale_events`` (failure 3);
- a stall of the node's own process (a late check) never declares a robot stale; a robot
  that stops is declared stale once, after ``stale_timeout`` of the node's running time;
- ``first_input_stamp`` says from which input the counts start (failure 2).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from fed_cooperation import FedNode
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.message_conversions import accel_to_array, pose_to_matrix, twist_to_array
from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.streams import PART, TOOL, Liveness
from coop_kinematics.streams.input_report import ERROR, OK, WAITING_FOR_FIRST, WARN
from coop_kinematics.testing import joint_state

TOOL_JOINTS = ("q1", "q2", "q3", "q4")
PART_JOINTS = ("q5", "q6")
T0 = 40_000_000_000
STEP = 10_000_000

def _streams():
    """Five steps per robot; the part's state 2 has 1e200 rad/s (accepted: max_abs 1e308),
    whose own acceleration (omega^2) overflows."""
    tool = [("tool", TOOL_JOINTS, [0.1, 0.2, 0.3, 0.4], [0.1 * k, 0.0, 0.0, 0.5], T0 + k * STEP)
            for k in range(5)]
    part = [("part", PART_JOINTS, [0.3, -0.2],
             [0.2, 1e200] if k == 2 else [0.2 + 0.05 * k, 0.1], T0 + k * STEP)
            for k in range(5)]
    return tool, part


def _interleavings(tool, part):
    """Orders DDS could deliver in: alternating, the tool stream ahead by two, the part
    stream ahead by two, all of one then all of the other (max_skew keeps the pairs)."""
    alternating = [m for pair in zip(tool, part, strict=True) for m in pair]
    tool_ahead = [tool[0], tool[1], tool[2], part[0], tool[3], part[1], tool[4], part[2],
                  part[3], part[4]]
    part_ahead = [part[0], part[1], part[2], tool[0], part[3], tool[1], part[4], tool[2],
                  tool[3], tool[4]]
    return {"alternating": alternating, "tool ahead": tool_ahead, "part ahead": part_ahead}


def _published_numbers(fed: FedNode) -> list:
    out = []
    for i, pose in enumerate(fed.published["relative_pose"]):
        stamp = pose.header.stamp.sec * 1_000_000_000 + pose.header.stamp.nanosec
        out.append((stamp, pose_to_matrix(pose).tolist(),
                    twist_to_array(fed.published["relative_twist"][i]).tolist(),
                    accel_to_array(fed.published["relative_accel"][i]).tolist()))
    return out


def test_outputs_do_not_depend_on_how_the_two_streams_interleave(rclpy_context):
    """Failure 1, pinned: the same two streams in three orders give the same outputs, equal
    to the core's for each robot's own estimate; the absurd state is the part robot's own
    ``non_finite_result`` and restarts the part's estimator only."""
    tool, part = _streams()
    results = {}
    for name, order in _interleavings(tool, part).items():
        fed = FedNode(rclpy_context, max_abs_joint_value=1e308)
        try:
            for role, names, q, qd, stamp in order:
                fed.feed(role, names, q, qd, stamp)
            results[name] = _published_numbers(fed)
            inputs = fed.node.inputs
            assert inputs["part"].stream.counter.rejected_by_reason == {
                "non_finite_result": 1}, name
            assert inputs["tool"].stream.counter.rejected == 0, name
            assert inputs["part"].stream.estimator.last_reset_cause == "non-finite result"
            assert inputs["tool"].stream.estimator.reset_count == 0, name
            assert fed.node.non_finite_results == 0 and fed.node.pairs_made == 4, name
        finally:
            fed.close()
    first = results["alternating"]
    for name, numbers in results.items():
        assert numbers == first, f"{name} differs from alternating"
    # and the numbers are the core's: the tool's qdd its own finite difference throughout,
    # the part's restarted at its state 3 (qdd = 0), its state 4 the difference 3 -> 4
    coop = Cooperation(load_robot("3tr"), load_robot("2r"))
    expected_stamps = [T0, T0 + STEP, T0 + 3 * STEP, T0 + 4 * STEP]
    assert [n[0] for n in first] == expected_stamps
    tool_qdd = np.array([0.1, 0.0, 0.0, 0.0]) / (STEP * 1e-9)
    part_qdd = {0: np.zeros(2), 1: np.array([0.05, 0.0]) / (STEP * 1e-9), 3: np.zeros(2),
                4: np.array([0.05, 0.0]) / (STEP * 1e-9)}
    for (_, pose, twist, accel), k in zip(first, (0, 1, 3, 4), strict=True):
        want = coop.evaluate(tool[k][2], tool[k][3], tool_qdd if k else np.zeros(4),
                             part[k][2], part[k][3], part_qdd[k])
        np.testing.assert_allclose(pose, want.pose, atol=1e-12)
        np.testing.assert_allclose(twist, want.twist, atol=1e-12)
        np.testing.assert_allclose(accel, want.accel, rtol=1e-12, atol=1e-9)


def test_a_pair_whose_combination_overflows_restarts_no_estimator(rclpy_context):
    """Both robots' own kinematics finite, their relative kinematics not: nothing published,
    ``non_finite_results`` 1, and neither estimator restarts (a restart there would depend on
    the interleaving), whatever the order of the two states."""
    q_t = [0.8, -0.95, -0.98, -0.35]
    qd_t = [-4e143, 1.3e144, -6.8e143, -5.4e143]
    q_p, qd_p = [0.86, 0.58], [-1.2e154, 1.7e154]
    tool, part = load_robot("3tr"), load_robot("2r")
    with np.errstate(all="ignore"):  # the premise, checked on the core
        own_t = tool.kinematics(q_t, qd_t, np.zeros(4), method="fast")
        own_p = part.kinematics(q_p, qd_p, np.zeros(2), method="fast")
        relative = Cooperation(tool, part).evaluate(q_t, qd_t, np.zeros(4), q_p, qd_p,
                                                    np.zeros(2))
    assert all(np.isfinite(getattr(s, f)).all() for s in (own_t, own_p)
               for f in ("pose", "jacobian", "jacobian_dot", "twist", "accel"))
    assert not np.isfinite(relative.accel).all()
    for order in (("tool", "part"), ("part", "tool")):
        fed = FedNode(rclpy_context, max_abs_joint_value=1e308)
        try:
            states = {"tool": (TOOL_JOINTS, q_t, qd_t), "part": (PART_JOINTS, q_p, qd_p)}
            for role in order:
                fed.feed(role, *states[role], T0)
            assert fed.node.non_finite_results == 1 and fed.node.pairs_made == 0
            assert all(not v for v in fed.published.values())
            for entry in fed.node.inputs.values():
                assert entry.stream.counter.accepted == 1 and entry.stream.counter.rejected == 0
                assert entry.stream.estimator.reset_count == 0
                assert entry.stream.estimator.samples_since_reset == 1
        finally:
            fed.close()


def _both(fed: FedNode, k: int) -> None:
    fed.feed("tool", TOOL_JOINTS, [0.1, 0.2, 0.3, 0.4], [0.0] * 4, T0 + k * STEP)
    fed.feed("part", PART_JOINTS, [0.3, -0.2], [0.0] * 2, T0 + k * STEP)


def test_before_its_first_state_a_robot_is_waiting_not_stale(rclpy_context):
    """Failure 3, pinned: however long the node runs before a robot's first state (here 10 s
    of punctual checks), that robot is not stale and not counted in stale_events."""
    fed = FedNode(rclpy_context)
    try:
        node = fed.node
        start = fed.now
        for i in range(1, 201):  # 10 s of checks every 50 ms
            fed.check_at(start + 0.05 * i)
        level, message, values = fed.status()
        assert level == WARN
        assert f"tool robot '3tr': {WAITING_FOR_FIRST}" in message
        assert f"part robot '2r': {WAITING_FOR_FIRST}" in message
        assert "stale" not in message
        for role in ("tool", "part"):
            assert values[f"{role}.input"] == WAITING_FOR_FIRST
            assert values[f"{role}.stale"] == "False" and values[f"{role}.stale_events"] == "0"
            assert values[f"{role}.seconds_since_last"] == ""
            assert values[f"{role}.first_input_stamp"] == ""
        # the first states arrive: live, OK, still no stale event
        _both(fed, 0)
        level, message, values = fed.status()
        assert level == OK, message
        assert values["tool.input"] == values["part.input"] == "live"
        assert values["output_subscribers"] == "0"  # nobody listens to this fed node
        assert values["tool.first_input_stamp"] == "40.000000000"
        assert values["part.first_input_stamp"] == "40.000000000"
        assert node.staleness.stale_events[TOOL] == node.staleness.stale_events[PART] == 0
    finally:
        fed.close()


def test_a_stall_of_the_node_is_not_a_robot_going_silent(rclpy_context):
    """A check that runs 5 s late (the node's process stalled) counts at most two check
    periods of silence: no robot is declared stale before the input queued meanwhile is
    taken. Then the tool stops for real: exactly one stale event, declared by the first
    check after stale_timeout (0.25 s) of running time, and one return."""
    fed = FedNode(rclpy_context)
    try:
        node = fed.node
        fed.check_at(fed.now + 0.05)
        _both(fed, 0)
        fed.check_at(fed.now + 5.0)  # late: the process did not run for 5 s
        assert Liveness.STALE not in (node.staleness.state(TOOL), node.staleness.state(PART))
        assert node.staleness.silence_s(TOOL) == pytest.approx(0.1)  # 2 x 50 ms at most
        fed.now += 0.001
        _both(fed, 1)  # the queued input, taken after the stall
        t = fed.now
        fed.check_at(t + 0.05)
        assert node.staleness.silence_s(TOOL) == pytest.approx(0.05)
        # the tool stops, the part goes on; checks every 50 ms
        checks = []
        for i in range(2, 12):
            fed.now += 0.001
            fed.feed("part", PART_JOINTS, [0.3, -0.2], [0.0] * 2, T0 + i * STEP)
            fed.check_at(t + 0.05 * i)
            checks.append(node.staleness.state(TOOL) is Liveness.STALE)
        # silence 0.05 after check 1, +0.05 per check: > 0.25 at the 6th check after it
        assert checks == [False] * 4 + [True] * 6
        assert node.staleness.stale_events[TOOL] == 1
        assert node.staleness.stale_events[PART] == 0
        assert node.staleness.state(PART) is Liveness.LIVE
        level, message, values = fed.status()
        assert level == ERROR and "tool robot '3tr' stale" in message
        assert "part robot" not in message
        assert values["tool.input"] == "stale"
        # it comes back: live again, still one event
        _both(fed, 12)
        assert node.staleness.state(TOOL) is not Liveness.STALE
        fed.check_at(fed.now + 0.05)
        level, message, values = fed.status()
        assert level == OK, message
        assert values["tool.stale_events"] == "1" and values["tool.input"] == "live"
    finally:
        fed.close()


@pytest.mark.parametrize("gap", [0.1, 2.0])
def test_late_checks_in_a_row_still_find_a_robot_that_stopped(rclpy_context, gap):
    """A starved process (every check late) still declares a silent robot stale: each late
    check counts two periods, so after stale_timeout / (2 x 50 ms) checks, not never."""
    fed = FedNode(rclpy_context)
    try:
        node = fed.node
        _both(fed, 0)
        t = fed.now
        stale_at = None
        for i in range(1, 10):
            fed.now = t + gap * i - 0.001
            fed.feed("part", PART_JOINTS, [0.3, -0.2], [0.0] * 2, T0 + i * STEP)
            fed.check_at(t + gap * i)
            if stale_at is None and node.staleness.state(TOOL) is Liveness.STALE:
                stale_at = i
        assert stale_at == 3  # 0.1 + 0.1 + 0.1 > 0.25
        assert node.staleness.stale_events[TOOL] == 1
        assert node.staleness.state(PART) is Liveness.LIVE
    finally:
        fed.close()


def test_robot_kinematics_reports_the_stamp_its_counts_start_from(rclpy_context):
    """Failure 2, pinned: accepted and dropped count from the first message the node took,
    and its diagnostics say which one (a test cannot learn it from the first output it
    receives: outputs published before the node's writer matched its reader never reach
    it)."""
    node = RobotKinematicsNode(context=rclpy_context, parameter_overrides=[
        Parameter("robot", value="3r"), Parameter("outputs", value=["pose"])])
    try:
        def values() -> dict[str, str]:
            status = DiagnosticStatus()
            node._fill_status(status)
            return {kv.key: kv.value for kv in status.values}

        assert values()["first_input_stamp"] == ""
        names = ["q1", "q2", "q3"]
        for seq, stamp in zip(itertools.count(7), (T0 + 5, T0 + 6, T0 + 9), strict=False):
            data = serialize_message(joint_state(names, [0.0, 0.1, 0.2], stamp_ns=stamp))
            # publisher sequence numbers 7, 8, then 10: one message lost before the third
            node.joint_states.on_message_with_info(
                data, {"publication_sequence_number": seq + (stamp == T0 + 9)})
        got = values()
        assert got["first_input_stamp"] == "40.000000005"
        assert (got["accepted"], got["dropped"]) == ("3", "1")
    finally:
        node.destroy_node()


def _stamps_of(messages) -> list[int]:
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in messages]


def test_states_older_than_stale_timeout_are_not_paired_when_the_robot_returns(rclpy_context):
    """The order of arrival seen when a host's link comes back (docs/deployment.md): first
    the burst of the returning robot's states queued during the outage, then live data. The
    other robot's states kept waiting meanwhile have the same stamps; only those within
    stale_timeout of its latest stamp may pair, so nothing is published from old data."""
    fed = FedNode(rclpy_context, stale_timeout=0.3, pair_buffer=1000)
    try:
        node = fed.node
        pairing, staleness = node.pairing, node.staleness

        def send(role: str, stamp: int) -> None:
            k = (stamp - T0) // STEP
            if role == "tool":
                fed.feed("tool", TOOL_JOINTS, [0.01 * k] * 4, [0.1] * 4, stamp)
            else:
                fed.feed("part", PART_JOINTS, [0.02 * k] * 2, [0.2] * 2, stamp)

        stamps = [T0 + STEP * k for k in range(3)]
        for stamp in stamps:  # both robots live: one pair per stamp
            send("tool", stamp)
            send("part", stamp)
        assert node.pairs_made == 3
        # the part robot's link goes down; the tool robot goes on, 10 ms per state, until
        # its stamps are 0.6 s past the part's last one; the part turns stale after 0.3 s
        silent = [stamps[-1] + STEP * k for k in range(1, 61)]
        for stamp in silent:
            fed.now += 0.01
            send("tool", stamp)
            fed.check_at(fed.now)
        assert staleness.state(PART) is Liveness.STALE and staleness.stale_events[PART] == 1
        assert staleness.state(TOOL) is Liveness.LIVE
        assert node.pairs_made == 3
        # the link comes back: the part states queued during the outage, then live data
        for stamp in silent:
            send("part", stamp)
        fresh_enough = [s for s in silent if silent[-1] - s <= 300_000_000]
        assert len(fresh_enough) == 31
        assert node.pairs_made == 3 + len(fresh_enough), "pairs from stale part states"
        live = [silent[-1] + STEP * k for k in range(1, 4)]
        for stamp in live:
            send("tool", stamp)
            send("part", stamp)
        assert _stamps_of(fed.published["relative_twist"]) == stamps + fresh_enough + live
        late = len(silent) - len(fresh_enough)
        # refused: older than stale_timeout next to the tool
        assert pairing.unpaired[PART] == late
        # their partners, pruned once the part's stamps moved on
        assert pairing.unpaired[TOOL] == late
    finally:
        fed.close()


def test_a_zero_stamped_state_does_not_make_the_other_robots_states_late(rclpy_context):
    """The late rule compares header stamps of one clock. A zero stamp is paired by the node
    clock at arrival; it must not make the part's states "older than stale_timeout", or the
    pairs would depend on which topic the executor takes first (make fuzz found it)."""
    fed = FedNode(rclpy_context, stale_timeout=0.3)
    try:
        node = fed.node
        fed.feed("tool", TOOL_JOINTS, [0.1] * 4, [0.1] * 4, T0)
        fed.feed("tool", TOOL_JOINTS, [0.2] * 4, [0.1] * 4, 0)  # node clock: ~1.8e18 ns
        assert node.inputs["tool"].joint_input.zero_stamps == 1
        fed.feed("part", PART_JOINTS, [0.3] * 2, [0.2] * 2, T0 + 1_000_000)
        assert _stamps_of(fed.published["relative_twist"]) == [T0 + 1_000_000]
        assert node.pairs_made == 1 and node.pairing.unpaired[PART] == 0
    finally:
        fed.close()
