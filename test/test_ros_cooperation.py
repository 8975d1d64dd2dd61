"""The cooperation node through real DDS (in-process harness, isolated domain).

- every output of a pair equals the core's ``Cooperation.evaluate`` for the same two joint
  states (1e-9), with non-identity base poses, stamped with the newer stamp, in the
  documented frames;
- a pair whose stamps differ by more than ``max_skew`` yields nothing;
- a robot going silent stops the output and turns diagnostics ERROR naming it; output comes
  back with the robot (``stress``: the test's own 100 Hz loop is the robots, so a stall of
  this process is a real silence; the rules are pinned without timing in
  test_ros_cooperation_determinism.py);
- invalid runtime parameter changes are refused with a reason; ``outputs`` limits topics.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, VelocityStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.cooperation_node import CooperationNode, base_pose_matrix
from coop_kinematics.ros.message_conversions import (
    accel_to_array,
    matrix_from_multiarray,
    pose_to_matrix,
    twist_to_array,
)
from coop_kinematics.ros.params import ConfigurationError
from coop_kinematics.streams import PART, TOOL, Liveness
from coop_kinematics.streams.input_report import ERROR, WARN
from coop_kinematics.testing import RosHarness, joint_state

TOOL_BASE = [0.8, -0.3, 0.15, 0.2, -0.4, 0.9]
PART_BASE = [-0.5, 0.6, 0.05, -0.3, 0.25, -1.7]
TOOL_JOINTS = ("q1", "q2", "q3", "q4")
PART_JOINTS = ("q5", "q6")
T0 = 1_700_000_000_000_000_000  # ns
MS = 1_000_000


def _collect_all(ros):
    return {
        "pose": ros.collect("/relative_pose", PoseStamped),
        "twist": ros.collect("/relative_twist", TwistStamped),
        "velocity": ros.collect("/relative_velocity", VelocityStamped),
        "twist_part": ros.collect("/relative_twist_part", TwistStamped),
        "accel": ros.collect("/relative_accel", AccelStamped),
        "jacobian": ros.collect("/relative_jacobian", Float64MultiArray),
    }


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _motion(t: float, q0, qd0, a):
    """Constant joint accelerations: the node's unfiltered qdd estimate is exact."""
    return q0 + qd0 * t + 0.5 * a * t * t, qd0 + a * t, a


@pytest.fixture
def ros():
    with RosHarness() as harness:
        yield harness


def _start(ros, **extra):
    params = {"tool_base_pose": TOOL_BASE, "part_base_pose": PART_BASE,
              "joint_states_qos": "reliable", "acceleration_cutoff_hz": 0.0,
              "diagnostics_period": 0.2}
    params.update(extra)
    node = ros.start_node(CooperationNode, parameters=params)
    tool_pub = ros.publisher("/tool/joint_states")
    part_pub = ros.publisher("/part/joint_states")
    return node, tool_pub, part_pub


def test_outputs_equal_core_for_paired_states(ros):
    node, tool_pub, part_pub = _start(ros)
    out = _collect_all(ros)
    ros.wait_for_matching(tool_pub, part_pub, *out.values())
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), base_pose_matrix(TOOL_BASE),
                       base_pose_matrix(PART_BASE))
    rng = np.random.default_rng(11)
    tq0, tqd0, ta = rng.uniform(-0.8, 0.8, size=(3, 4))
    pq0, pqd0, pa = rng.uniform(-0.8, 0.8, size=(3, 2))
    expected = {}
    for k in range(5):
        t_tool = T0 + k * 10 * MS
        t_part = t_tool + 3 * MS  # within the default max_skew of 5 ms
        qt, qdt, _ = _motion((t_tool - T0) * 1e-9, tq0, tqd0, ta)
        qp, qdp, _ = _motion((t_part - T0) * 1e-9, pq0, pqd0, pa)
        # the first state after a reset has qdd = 0, later ones the exact finite difference
        qdd_t = ta if k else np.zeros(4)
        qdd_p = pa if k else np.zeros(2)
        expected[t_part] = coop.evaluate(qt, qdt, qdd_t, qp, qdp, qdd_p)
        # names in a different order than the model's, plus an extra joint: matched by name
        tool_pub.publish(joint_state(("extra",) + TOOL_JOINTS[::-1], [9.0, *qt[::-1]],
                                     [9.0, *qdt[::-1]], stamp_ns=t_tool))
        part_pub.publish(joint_state(PART_JOINTS, qp, qdp, stamp_ns=t_part))
        for collector in out.values():
            collector.wait_for(k + 1)
    for name, collector in out.items():
        assert len(collector.messages) == 5, name
    for i, stamp in enumerate(sorted(expected)):
        want = expected[stamp]
        pose, twist, vel = out["pose"].messages[i], out["twist"].messages[i], \
            out["velocity"].messages[i]
        twist_part, accel = out["twist_part"].messages[i], out["accel"].messages[i]
        for msg in (pose, twist, vel, twist_part, accel):
            assert _stamp_ns(msg) == stamp  # the newer stamp of the pair
        assert pose.header.frame_id == "part" and twist.header.frame_id == "part"
        assert accel.header.frame_id == "part" and twist_part.header.frame_id == "tool"
        assert (vel.header.frame_id, vel.body_frame_id, vel.reference_frame_id) == \
            ("part", "tool", "part")
        np.testing.assert_allclose(pose_to_matrix(pose), want.pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose(twist_to_array(twist), want.twist, rtol=0, atol=1e-9)
        v = vel.velocity
        np.testing.assert_allclose([v.linear.x, v.linear.y, v.linear.z, v.angular.x,
                                    v.angular.y, v.angular.z], want.twist, rtol=0, atol=1e-9)
        np.testing.assert_allclose(twist_to_array(twist_part), want.twist_part, rtol=0,
                                   atol=1e-9)
        np.testing.assert_allclose(accel_to_array(accel), want.accel, rtol=0, atol=1e-9)
        jac_msg = out["jacobian"].messages[i]
        assert [d.label for d in jac_msg.layout.dim] == ["rows", "cols"]
        np.testing.assert_allclose(matrix_from_multiarray(jac_msg), want.jacobian, rtol=0,
                                   atol=1e-9)
    assert node.pairs_made == 5
    assert node.pairing.largest_skew_ns == 3 * MS


def test_skew_beyond_max_skew_yields_nothing(ros):
    node, tool_pub, part_pub = _start(ros, max_skew=0.005)
    twists = ros.collect("/relative_twist", TwistStamped)
    ros.wait_for_matching(tool_pub, part_pub, twists)
    q_t, q_p = [0.1, 0.2, 0.3, 0.4], [0.5, 0.6]
    # 6 ms apart: beyond max_skew, in either order
    tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.0] * 4, stamp_ns=T0))
    part_pub.publish(joint_state(PART_JOINTS, q_p, [0.0] * 2, stamp_ns=T0 + 6 * MS))
    part_pub.publish(joint_state(PART_JOINTS, q_p, [0.0] * 2, stamp_ns=T0 + 100 * MS))
    tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.0] * 4, stamp_ns=T0 + 106 * MS))
    # then a pair exactly max_skew apart, which must come out (and be the only output)
    tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.0] * 4, stamp_ns=T0 + 200 * MS))
    part_pub.publish(joint_state(PART_JOINTS, q_p, [0.0] * 2, stamp_ns=T0 + 205 * MS))
    (only,) = twists.wait_for(1)
    assert _stamp_ns(only) == T0 + 205 * MS
    ros.wait_until(lambda: node.inputs["tool"].stream.counter.accepted == 3
                   and node.inputs["part"].stream.counter.accepted == 3, 10.0, "all inputs taken")
    assert node.pairs_made == 1
    assert len(twists.messages) == 1
    assert node.pairing.unpaired[TOOL] + node.pairing.unpaired[PART] == 4
    assert node.pairing.closest_miss_ns == 6 * MS


def _diag_status(msg: DiagnosticArray, node_name: str = "cooperation"):
    for status in msg.status:
        if status.name.endswith(f"{node_name}: cooperation"):
            return status
    return None


@pytest.mark.stress
def test_silent_robot_raises_error_and_output_resumes(ros):
    """Stress: detection within stale_timeout + 0.1 s of wall time and exactly one stale event
    hold only while this process keeps publishing every 10 ms."""
    stale_timeout = 0.25
    node, tool_pub, part_pub = _start(ros, stale_timeout=stale_timeout,
                                      diagnostics_period=5.0)
    twists = ros.collect("/relative_twist", TwistStamped)
    diags = ros.collect("/diagnostics", DiagnosticArray)
    ros.wait_for_matching(tool_pub, part_pub, twists, diags)
    q_t, q_p = [0.1, 0.2, 0.3, 0.4], [0.5, 0.6]

    def publish(k: int, part: bool) -> int:
        stamp = time.time_ns()
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.01 * k] * 4, stamp_ns=stamp))
        if part:
            part_pub.publish(joint_state(PART_JOINTS, q_p, [0.02 * k] * 2, stamp_ns=stamp))
        return stamp

    k = 0
    last_part = 0
    while len(twists.messages) < 5:  # both robots talking: pairs come out
        k += 1
        last_part = publish(k, part=True)
        time.sleep(0.01)  # pacing of the simulated robots, not a synchronisation
        ros.raise_pending()
        assert k < 1000, "no relative_twist while both robots publish"
    ros.wait_until(lambda: node.inputs["part"].stream.counter.accepted >= k, 10.0, "part input")
    last_part_wall = time.monotonic()
    diags.clear()
    # the part robot falls silent, the tool robot keeps publishing
    error = None
    while error is None:
        k += 1
        publish(k, part=False)
        time.sleep(0.01)
        for msg in list(diags.messages):
            status = _diag_status(msg)
            if status is not None and status.level == ERROR:
                error = (status, time.monotonic())
        assert time.monotonic() - last_part_wall < 5.0, "no diagnostics ERROR for the silence"
    status, seen = error
    assert "part robot '2r' stale" in status.message
    assert "tool robot" not in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values["part.stale"] == "True" and values["tool.stale"] == "False"
    assert seen - last_part_wall <= stale_timeout + 0.1
    # nothing paired after the part robot's last state
    ros.wait_until(lambda: node.inputs["tool"].stream.counter.accepted >= k, 10.0, "tool input")
    assert all(_stamp_ns(m) <= last_part for m in twists.messages)
    count_silent = len(twists.messages)
    # the part robot comes back: output resumes by itself, diagnostics leave ERROR
    back = None
    while back is None:
        k += 1
        stamp = publish(k, part=True)
        time.sleep(0.01)
        newer = [m for m in twists.messages[count_silent:] if _stamp_ns(m) > last_part]
        if newer:
            back = newer[0]
        assert k < 2000, "output did not resume"
    assert _stamp_ns(back) <= stamp
    assert node.staleness.state(PART) is not Liveness.STALE
    assert node.staleness.stale_events[PART] == 1


def test_runtime_parameters_refused_with_reason_and_applied(ros):
    node, _, _ = _start(ros, outputs=["relative_twist", "relative_jacobian"])
    assert set(node.output_publishers) == {"relative_twist", "relative_jacobian"}
    (bad,) = node.set_parameters([Parameter("max_skew", value=-0.1)])
    assert not bad.successful and "max_skew" in bad.reason and "out of range" in bad.reason
    (bad_pose,) = node.set_parameters([Parameter("part_base_pose", value=[1.0, 2.0])])
    assert not bad_pose.successful and "expected 6 numbers" in bad_pose.reason
    (read_only,) = node.set_parameters([Parameter("tool_robot", value="3r")])
    assert not read_only.successful
    (ok,) = node.set_parameters([Parameter("max_skew", value=0.02)])
    assert ok.successful and node.pairing.max_skew_ns == 20 * MS
    (ok_pose,) = node.set_parameters([Parameter("tool_base_pose",
                                                value=[1.0, 0.0, 0.0, 0.0, 0.0, 0.5])])
    assert ok_pose.successful
    np.testing.assert_allclose(node.cooperation.tool_base,
                               base_pose_matrix([1.0, 0.0, 0.0, 0.0, 0.0, 0.5]), atol=0)


def test_different_rates_one_output_per_slow_state_within_max_skew(ros):
    """Tool at 1 kHz, part at 100 Hz: one output per part state, stamped with the newer
    stamp, from a tool state within max_skew whose values the output carries. (Pairing is
    decided at arrival, so when the part's message overtakes the tool's the partner is the
    closest tool state received so far, not necessarily the closest overall.)"""
    node, tool_pub, part_pub = _start(ros, joint_states_depth=200)
    twists = ros.collect("/relative_twist", TwistStamped)
    poses = ros.collect("/relative_pose", PoseStamped)
    ros.wait_for_matching(tool_pub, part_pub, twists, poses)
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), base_pose_matrix(TOOL_BASE),
                       base_pose_matrix(PART_BASE))
    tool_states = {}
    part_states = []
    for cycle in range(3):
        for j in range(10):
            t_ms = cycle * 10 + j
            q_t = [0.01 * t_ms, 0.2, 0.3, 0.05 * t_ms]
            tool_states[T0 + t_ms * MS] = q_t
            tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.0] * 4, stamp_ns=T0 + t_ms * MS))
            if j == 0:
                part_stamp = T0 + t_ms * MS + 300_000
                q_p = [0.1 * cycle, -0.2]
                part_states.append((part_stamp, q_p))
                part_pub.publish(joint_state(PART_JOINTS, q_p, [0.0] * 2, stamp_ns=part_stamp))
        twists.wait_for(cycle + 1)
        poses.wait_for(cycle + 1)
    ros.wait_until(lambda: node.inputs["tool"].stream.counter.accepted == 30, 10.0, "tool input")
    assert node.pairs_made == 3
    assert [_stamp_ns(m) for m in twists.messages] == [stamp for stamp, _ in part_states]
    assert 300_000 <= node.pairing.largest_skew_ns <= 5 * MS
    for msg, (part_stamp, q_p) in zip(poses.messages, part_states, strict=True):
        candidates = [coop.evaluate(q_t, None, None, q_p, None, None).pose
                      for stamp, q_t in tool_states.items() if abs(stamp - part_stamp) <= 5 * MS]
        got = pose_to_matrix(msg)
        assert min(np.abs(got - c).max() for c in candidates) < 1e-9


def test_events_executor_estimates_each_robots_lost_input_from_stamp_gaps():
    with RosHarness(executor="events") as ros:
        node, tool_pub, part_pub = _start(ros)
        diags = ros.collect("/diagnostics", DiagnosticArray)
        pose = ros.collect("/relative_pose", PoseStamped)
        ros.wait_for_matching(tool_pub, part_pub, diags, pose)
        assert node.loss_counting == "estimated from header-stamp gaps"
        tool, part = node.inputs["tool"].stream, node.inputs["part"].stream
        for k in range(40):  # 100 Hz; the tool robot's states 25 and 26 never arrive
            stamp = T0 + k * 10 * MS
            before = (tool.counter.accepted, part.counter.accepted)
            if k not in (25, 26):
                tool_pub.publish(joint_state(TOOL_JOINTS, [0.1] * 4, [0.0] * 4, stamp_ns=stamp))
            part_pub.publish(joint_state(PART_JOINTS, [0.2] * 2, [0.0] * 2, stamp_ns=stamp))
            ros.wait_until(
                lambda b=before, k=k: part.counter.accepted > b[1]
                and (k in (25, 26) or tool.counter.accepted > b[0]),
                10.0,
                f"states {k} taken",
            )
        assert (tool.counter.dropped, part.counter.dropped) == (2, 0)
        assert node.pairs_made == 38

        def reported():
            return [
                s
                for m in diags.messages
                for s in m.status
                if s.name.endswith("cooperation: cooperation")
                and "tool robot '3tr': 2 joint_states lost (queue overflow or transport; "
                "estimated from stamp gaps)" in s.message
            ]

        ros.wait_until(reported, 5.0, "the tool robot's loss in diagnostics")
        status = reported()[0]
        assert status.level == WARN
        values = {kv.key: kv.value for kv in status.values}
        assert (values["tool.lost"], values["part.lost"]) == ("2", "0")
        assert values["tool.loss_counting"] == "estimated from header-stamp gaps"


def test_a_state_whose_own_kinematics_overflows_restarts_only_that_robots_estimator(ros):
    node, tool_pub, part_pub = _start(ros, max_abs_joint_value=1e308)
    accels = ros.collect("/relative_accel", AccelStamped)
    ros.wait_for_matching(tool_pub, part_pub, accels)
    q_t, qd_t = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.1, 0.0, 0.0, 0.5])
    q_p, qd_p = np.array([0.3, -0.2]), np.array([0.2, 0.1])

    def pair(k, qd_part):
        stamp = T0 + k * 10 * MS
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, qd_t, stamp_ns=stamp))
        part_pub.publish(joint_state(PART_JOINTS, q_p, qd_part, stamp_ns=stamp))

    pair(0, qd_p)
    pair(1, qd_p)
    accels.wait_for(2)
    # 1e200 rad/s: a finite input whose own acceleration (omega^2) overflows: the part
    # robot's non_finite_result; only its estimator restarts
    pair(2, np.array([0.2, 1e200]))
    part = node.inputs["part"].stream
    ros.wait_until(lambda: part.counter.rejected_by_reason == {"non_finite_result": 1}, 10.0,
                   "the refused part state")
    assert part.estimator.last_reset_cause == "non-finite result"
    assert node.inputs["tool"].stream.estimator.reset_count == 0
    assert node.non_finite_results == 0
    pair(3, qd_p)
    (accel,) = accels.wait_for(3)[2:]
    # restarted: qdd = 0 for the part robot, not (0.1 - 1e200) / 0.01; the tool's constant
    # velocity gives its finite difference 0
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), base_pose_matrix(TOOL_BASE),
                       base_pose_matrix(PART_BASE))
    want = coop.evaluate(q_t, qd_t, np.zeros(4), q_p, qd_p, np.zeros(2)).accel
    np.testing.assert_allclose(accel_to_array(accel), want, rtol=0, atol=1e-9)
    assert node.pairs_made == 3


def test_integer_base_poses_are_taken_as_doubles_at_start_and_at_runtime(ros):
    node, _, _ = _start(ros, tool_base_pose=[1, 0, 0, 0, 0, 0], part_base_pose=[0, 2, 0, 0, 0, 0])
    assert node._base_values == {
        "tool_base_pose": [1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "part_base_pose": [0.0, 2.0, 0.0, 0.0, 0.0, 0.0],
    }
    assert all(type(v) is float for v in node._base_values["tool_base_pose"])
    np.testing.assert_array_equal(node.cooperation.part_base, base_pose_matrix([0, 2, 0, 0, 0, 0]))
    (ok,) = node.set_parameters([Parameter("part_base_pose", value=[0, 0, 3, 0, 0, 0])])
    assert ok.successful
    np.testing.assert_array_equal(node.cooperation.part_base, base_pose_matrix([0, 0, 3, 0, 0, 0]))
    (bad,) = node.set_parameters([Parameter("part_base_pose", value=["0"] * 6)])
    assert not bad.successful
    assert bad.reason == "parameter 'part_base_pose': expected double array"
    (bad,) = node.set_parameters([Parameter("tool_base_pose", value=[0, 0, 0])])
    assert not bad.successful and "expected 6 numbers" in bad.reason


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (["0"] * 6, "parameter 'tool_base_pose': expected double array, got ['0', '0', '0', "
                    "'0', '0', '0'] (string array)"),
        ("0", "parameter 'tool_base_pose': expected double array, got '0' (string)"),
        ([0, 0, 0, 0, 0], "parameter 'tool_base_pose': expected 6 numbers"),
    ],
)
def test_base_poses_of_other_types_are_still_refused_at_start(ros, value, message):
    with pytest.raises(ConfigurationError) as error:
        _start(ros, tool_base_pose=value)
    assert str(error.value).startswith(message), str(error.value)
