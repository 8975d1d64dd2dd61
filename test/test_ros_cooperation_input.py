"""The cooperation node's input side through DDS: bad input, QoS, remapping, zero stamps,
and the console script's configuration errors and shutdown."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from console_mains import run_mains
from geometry_msgs.msg import TwistStamped
from rclpy.qos import qos_profile_sensor_data

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.cooperation_node import CooperationNode, base_pose_matrix
from coop_kinematics.ros.message_conversions import twist_to_array
from coop_kinematics.streams import PART
from coop_kinematics.testing import RosHarness, joint_state

TOOL_JOINTS = ("q1", "q2", "q3", "q4")
PART_JOINTS = ("q5", "q6")
T0 = 1_700_000_000_000_000_000
MS = 1_000_000


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture
def ros():
    with RosHarness() as harness:
        yield harness


def test_bad_input_rejected_by_reason_and_valid_pairs_around_it_still_right(ros):
    node = ros.start_node(CooperationNode, parameters={
        "acceleration_mode": "zero", "joint_states_qos": "reliable", "joint_states_depth": 50})
    tool_pub = ros.publisher("/tool/joint_states")
    part_pub = ros.publisher("/part/joint_states")
    twists = ros.collect("/relative_twist", TwistStamped)
    ros.wait_for_matching(tool_pub, part_pub, twists)
    coop = Cooperation(load_robot("3tr"), load_robot("2r"))
    q_t, qd_t = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.3, -0.2, 0.1, 0.5])
    q_p, qd_p = np.array([0.5, -0.6]), np.array([0.4, 0.7])
    bad_part = [
        joint_state(("q5",), [0.5], [0.1], stamp_ns=T0 + 10 * MS),                # missing q6
        joint_state(PART_JOINTS, [0.5, float("nan")], [0.1, 0.2], stamp_ns=T0 + 20 * MS),
        joint_state(PART_JOINTS, [0.5], [0.1, 0.2], stamp_ns=T0 + 30 * MS),        # lengths
        joint_state(("q5", "q6", "q5"), [0.5, 0.6, 0.7], stamp_ns=T0 + 40 * MS),  # repeated
        joint_state(PART_JOINTS, [0.5, 3e6], [0.1, 0.2], stamp_ns=T0 + 50 * MS),  # 3e6 rad
    ]
    stamps = []
    for i, bad in enumerate(bad_part):
        stamp = T0 + (10 * i + 10) * MS
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, qd_t, stamp_ns=stamp))
        part_pub.publish(bad)  # the tool state finds no valid partner
        good = stamp + 100 * MS
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, qd_t, stamp_ns=good))
        part_pub.publish(joint_state(PART_JOINTS, q_p, qd_p, stamp_ns=good))
        stamps.append(good)
        twists.wait_for(i + 1)
    got = twists.wait_for(5)
    ros.wait_until(lambda: node.inputs["part"].stream.counter.rejected == 5, 10.0, "5 rejections")
    assert [_stamp_ns(m) for m in got] == stamps
    want = coop.evaluate(q_t, qd_t, None, q_p, qd_p, None).twist
    for msg in got:
        np.testing.assert_allclose(twist_to_array(msg), want, rtol=0, atol=1e-9)
    assert node.inputs["part"].stream.counter.rejected_by_reason == {
        "missing_joint": 1, "non_finite": 1, "length_mismatch": 1, "duplicate_name": 1,
        "out_of_range": 1}
    assert node.inputs["tool"].stream.counter.rejected == 0
    assert node.pairs_made == 5


def test_default_best_effort_qos_remapping_and_namespace(ros):
    node = ros.start_node(CooperationNode, namespace="/cell",
                          remappings={"tool/joint_states": "/arm_a/joint_states",
                                      "part/joint_states": "/arm_b/joint_states"},
                          parameters={"outputs": ["relative_twist"]})
    tool_pub = ros.publisher("/arm_a/joint_states", qos=qos_profile_sensor_data)
    part_pub = ros.publisher("/arm_b/joint_states", qos=qos_profile_sensor_data)
    twists = ros.collect("/cell/relative_twist", TwistStamped)
    ros.wait_for_matching(tool_pub, part_pub, twists)
    topics = {name for name, _ in node.get_topic_names_and_types()}
    assert "/cell/relative_pose" not in topics
    q_t, q_p = [0.0, 0.1, 0.2, 0.3], [0.2, 0.1]
    k = 0
    while not twists.messages:  # best effort: repeat until one pair arrives
        stamp = T0 + k * 10 * MS
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, [0.1] * 4, stamp_ns=stamp))
        part_pub.publish(joint_state(PART_JOINTS, q_p, [0.2] * 2, stamp_ns=stamp))
        k += 1
        try:
            twists.wait_for(1, timeout=0.2)
        except TimeoutError:
            assert k < 50, "no output with best-effort publishers"
    assert twists.messages[0].header.frame_id == "part"


def test_zero_stamps_are_paired_by_arrival(ros):
    node = ros.start_node(CooperationNode, parameters={"max_skew": 0.5})
    tool_pub = ros.publisher("/tool/joint_states")
    part_pub = ros.publisher("/part/joint_states")
    twists = ros.collect("/relative_twist", TwistStamped)
    ros.wait_for_matching(tool_pub, part_pub, twists)
    tool_pub.publish(joint_state(TOOL_JOINTS, [0.0] * 4, [0.0] * 4))
    part_pub.publish(joint_state(PART_JOINTS, [0.0] * 2, [0.0] * 2))
    (msg,) = twists.wait_for(1)
    assert _stamp_ns(msg) > 0
    assert node.inputs["tool"].joint_input.zero_stamps == 1
    assert node.inputs["part"].joint_input.zero_stamps == 1


def _console_script(name: str) -> list[str]:
    script = Path(sys.executable).with_name(name)
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "coop_kinematics.ros.cooperation_node"]


BAD_CONFIGURATIONS = [
    (["-p", "max_skew:=-1.0"], "parameter 'max_skew'"),
    (["-p", "part_base_pose:=[1.0, 2.0]"], "parameter 'part_base_pose': expected 6 numbers"),
    (["-p", "tool_robot:=no_such_robot"], "parameter 'tool_robot'"),
    (["-p", "outputs:=[relative_twist, nonsense]"], "parameter 'outputs'"),
    (["-p", "stale_timeout:='fast'"], "parameter 'stale_timeout'"),
]


@pytest.fixture(scope="module")
def bad_starts():
    """(exit code, stderr) of the console script's main(argv) for each bad configuration,
    in one child process (test/console_mains.py)."""
    return run_mains([("cooperation", ["--ros-args", *args]) for args, _ in BAD_CONFIGURATIONS])


@pytest.mark.parametrize("index", range(len(BAD_CONFIGURATIONS)),
                         ids=[expected for _, expected in BAD_CONFIGURATIONS])
def test_console_script_bad_configuration_exits_2_with_one_line(index, bad_starts):
    code, stderr = bad_starts[index]
    expected = BAD_CONFIGURATIONS[index][1]
    assert code == 2, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("cooperation: error: "), stderr
    assert expected in lines[0]


def test_console_script_sigint_exits_0():
    proc = subprocess.Popen([*_console_script("cooperation")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        # wait for the start-up log line, then interrupt
        line = proc.stderr.readline()
        while line and "publishing" not in line:
            line = proc.stderr.readline()
        assert "publishing" in line
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert "Traceback" not in err


def test_console_script_in_its_own_process_matches_core(ros):
    """``cooperation`` as a separate process (as ``ros2 run`` starts it), remapped input."""
    part_base = [0.4, -0.2, 0.1, 0.0, 0.3, 1.2]
    proc = subprocess.Popen(
        [*_console_script("cooperation"), "--ros-args", "-p", f"part_base_pose:={part_base}",
         "-p", "joint_states_qos:=reliable", "-r", "part/joint_states:=/workpiece/joints"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "ROS_DOMAIN_ID": str(ros.domain_id)})
    try:
        tool_pub = ros.publisher("/tool/joint_states")
        part_pub = ros.publisher("/workpiece/joints")
        twists = ros.collect("/relative_twist", TwistStamped)
        ros.wait_for_matching(tool_pub, part_pub, twists, timeout=60.0)
        coop = Cooperation(load_robot("3tr"), load_robot("2r"),
                           part_base=base_pose_matrix(part_base))
        q_t, qd_t = np.array([0.2, 0.1, -0.1, 0.7]), np.array([0.1, 0.2, 0.3, -0.4])
        q_p, qd_p = np.array([-0.3, 0.8]), np.array([0.5, -0.2])
        # the first state of each robot: qdd = 0 (estimator start), as in the core call
        tool_pub.publish(joint_state(TOOL_JOINTS, q_t, qd_t, stamp_ns=T0))
        part_pub.publish(joint_state(PART_JOINTS, q_p, qd_p, stamp_ns=T0 + MS))
        (msg,) = twists.wait_for(1, timeout=30.0)
        assert _stamp_ns(msg) == T0 + MS
        np.testing.assert_allclose(twist_to_array(msg),
                                   coop.evaluate(q_t, qd_t, None, q_p, qd_p, None).twist,
                                   rtol=0, atol=1e-9)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0, err


def test_robot_never_heard_from_is_waiting_not_stale(ros):
    """A robot whose first joint_states has not come is "waiting for first joint_states"
    (WARN), never stale, however long the node runs (here: 5 diagnostics periods, 8 times
    its stale_timeout); the other robot is judged as usual."""
    from diagnostic_msgs.msg import DiagnosticArray

    from coop_kinematics.streams.input_report import ERROR, WARN

    node = ros.start_node(CooperationNode, parameters={"stale_timeout": 0.1,
                                                       "diagnostics_period": 0.2})
    tool_pub = ros.publisher("/tool/joint_states")
    diags = ros.collect("/diagnostics", DiagnosticArray)
    ros.wait_for_matching(tool_pub, diags)
    tool_pub.publish(joint_state(TOOL_JOINTS, [0.0] * 4, [0.0] * 4, stamp_ns=T0))
    ros.wait_until(lambda: node.inputs["tool"].stream.counter.accepted == 1, 10.0, "tool input")
    seen = len(diags.messages)
    diags.wait_for(seen + 5, 30.0)
    statuses = [s for m in diags.messages for s in m.status
                if s.name.endswith("cooperation: cooperation")]
    assert statuses
    for status in statuses:
        values = {kv.key: kv.value for kv in status.values}
        assert "part robot '2r': waiting for first joint_states" in status.message
        assert "part robot '2r' stale" not in status.message
        assert values["part.input"] == "waiting for first joint_states"
        assert values["part.stale"] == "False" and values["part.stale_events"] == "0"
        # the tool is live or (it sent one state) stale: ERROR only for it
        assert status.level == (ERROR if "tool robot '3tr' stale" in status.message else WARN)
    assert node.staleness.stale_events[PART] == 0
    assert node.pairs_made == 0
