"""analyze_bag gives the live cooperation node's outputs: same pairs, same stamps, 1e-12.

A probe feeds a ``cooperation`` node process (the installed console script) two robots'
JointStates with bad inputs mixed in (NaN, a missing joint, repeated and backwards stamps,
a time jump of both clocks, bytes that are not a JointState, a duplicate name, a length
mismatch, an out-of-range value, a message without velocities), and records, as
``ros2 bag record`` would, every message it sends and every output the node publishes
(serialized, as received) into one rosbag2 written with rosbags. Then ``analyze_bag`` runs
on that bag's joint states, and its ``relative.mcap`` must hold the node's outputs: the
same number per topic, the same stamps, every number within 1e-12.

Determinism: the node pairs at arrival, so the arrival order must be known. The probe
sends one message at a time and waits until the node's diagnostics count it (accepted or
rejected) before sending the next: the node's arrival order is the sending order, which is
the order recorded. (Zero stamps are left out: the node replaces them by its own clock at
arrival, the analysis by the recorder's, which differ by the transport delay.)
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, VelocityStamped
from reliability_ros import MATCH_TIMEOUT_S, NodeProcess, Probe, reliable_qos
from std_msgs.msg import Float64MultiArray

from coop_kinematics.cli.analyze_bag import main
from coop_kinematics.testing.recordings import joint_state_cdr, trajectory, write_recording

TOOL_NAMES = ("q1", "q2", "q3", "q4")  # 3tr
PART_NAMES = ("q5", "q6")  # 2r
TOOL_BASE = [0.3, -0.2, 0.1, 0.0, 0.0, 0.4]
PART_BASE = [1.1, 0.2, 0.0, 0.0, 0.0, -2.5]
OUTPUTS = ("relative_pose", "relative_twist", "relative_velocity", "relative_twist_part",
           "relative_accel", "relative_jacobian")
OUTPUT_TYPES = {
    "relative_pose": "geometry_msgs/msg/PoseStamped",
    "relative_twist": "geometry_msgs/msg/TwistStamped",
    "relative_velocity": "geometry_msgs/msg/VelocityStamped",
    "relative_twist_part": "geometry_msgs/msg/TwistStamped",
    "relative_accel": "geometry_msgs/msg/AccelStamped",
    "relative_jacobian": "std_msgs/msg/Float64MultiArray",
}
MESSAGE_CLASSES = {
    "relative_pose": PoseStamped,
    "relative_twist": TwistStamped,
    "relative_velocity": VelocityStamped,
    "relative_twist_part": TwistStamped,
    "relative_accel": AccelStamped,
    "relative_jacobian": Float64MultiArray,
}
STEPS = 120
STEP_NS = 10_000_000
T0 = 1_700_000_000_000_000_000


def input_plan(seed: int = 15) -> list[tuple[str, bytes]]:
    """(role, serialized JointState) in sending order: two robots, bad inputs mixed in."""
    rng = np.random.default_rng(seed)
    plan = []
    jump = 0
    last = {"tool": T0, "part": T0}
    for k in range(STEPS):
        if k == 90:
            jump += 3_000_000_000  # both clocks jump 3 s
        base = T0 + k * STEP_NS + jump
        for role, names, stamp in (("tool", TOOL_NAMES, base),
                                   ("part", PART_NAMES, base + int(rng.integers(0, 4_000_000)))):
            q, qd = trajectory(len(names), np.array([(stamp - T0) * 1e-9]))
            names_, q, qd = list(names), q[0].tolist(), qd[0].tolist()
            data = None
            if role == "tool" and k == 12:
                q[2] = math.nan
            elif role == "part" and k == 20:
                names_, q, qd = names_[1:], q[1:], qd[1:]
            elif role == "tool" and k in (30, 31):
                stamp = last["tool"]  # repeated stamp
            elif role == "part" and k == 40:
                stamp = last["part"] - 3_000_000  # backwards
            elif role == "part" and k == 50:
                data = b"\x00\x01\x00\x00" + bytes(range(40))  # not a JointState
            elif role == "tool" and k == 60:
                names_, q, qd = [*names_, names_[0]], [*q, q[0]], [*qd, qd[0]]
            elif role == "part" and k == 70:
                qd = qd[:1]
            elif role == "tool" and k == 80:
                q[0] = 2.0e7  # beyond max_abs_joint_value
            elif role == "part" and 100 <= k < 110:
                qd = []  # positions only: qd estimated, the estimator restarts at the switch
            if data is None:
                data = joint_state_cdr(stamp, names_, q, qd)
            last[role] = stamp
            plan.append((role, data))
    return plan


def _processed(probe: Probe, namespace: str, role: str) -> int:
    values = probe.diagnostic_values(f"{namespace}/cooperation: cooperation")
    if values is None:
        return 0
    return int(values[f"{role}.accepted"]) + int(values[f"{role}.rejected"])


def _numbers(msgtype: str, msg) -> np.ndarray:
    if msgtype.endswith("PoseStamped"):
        p, o = msg.pose.position, msg.pose.orientation
        return np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])
    if msgtype.endswith("Float64MultiArray"):
        return np.asarray(msg.data, dtype=float)
    body = next(getattr(msg, f) for f in ("twist", "velocity", "accel") if hasattr(msg, f))
    return np.array([body.linear.x, body.linear.y, body.linear.z, body.angular.x,
                     body.angular.y, body.angular.z])


def _stamp(msgtype: str, msg) -> int | None:
    if msgtype.endswith("Float64MultiArray"):
        return None
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _read(path: Path, prefix: str) -> dict[str, list[tuple[int | None, np.ndarray]]]:
    from rosbags.highlevel import AnyReader

    from coop_kinematics.testing.recordings import typestore

    topics: dict[str, list] = {name: [] for name in OUTPUTS}
    with AnyReader([path], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections
                       if c.topic.removeprefix(prefix).lstrip("/") in OUTPUTS]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            name = connection.topic.removeprefix(prefix).lstrip("/")
            topics[name].append((_stamp(connection.msgtype, msg),
                                 _numbers(connection.msgtype, msg)))
    return topics


def test_analyze_bag_outputs_what_the_live_node_published(tmp_path, capsys):
    namespace = "/live_analysis"
    node = NodeProcess("cooperation", [
        "-r", f"__ns:={namespace}",
        "-p", "joint_states_qos:=reliable",
        "-p", "joint_states_depth:=1000",
        "-p", "output_depth:=1000",
        "-p", "stale_timeout:=600.0",
        "-p", "diagnostics_period:=0.01",
        "-p", f"tool_base_pose:={TOOL_BASE}",
        "-p", f"part_base_pose:={PART_BASE}",
    ], log_dir=str(tmp_path))
    probe = Probe("live_analysis_probe")
    recorded: list[tuple[str, int, bytes]] = []
    try:
        publishers = {role: probe.add_joint_state_publisher(f"{namespace}/{role}/joint_states")
                      for role in ("tool", "part")}
        subscriptions = []
        for name in OUTPUTS:
            topic = f"{namespace}/{name}"

            def keep(data: bytes, topic=topic) -> None:
                with probe.lock:
                    recorded.append((topic, time.time_ns(), data))

            subscriptions.append(probe.node.create_subscription(
                MESSAGE_CLASSES[name], topic, keep, reliable_qos(), raw=True))
        probe.record_diagnostics()
        # matched both ways before the first input: the probe's writers and readers see the
        # node's (here), and the node's output writers see the probe's readers (its
        # diagnostics' output_subscribers, wait_heard): a volatile writer drops what it
        # publishes before it matches. The node process may still be importing and
        # compiling (a fresh clone, a loaded machine): the waits end as soon as it is done.
        assert probe.wait_for(lambda: all(p.get_subscription_count() for p in
                                          publishers.values())
                              and all(s.get_publisher_count() for s in subscriptions)
                              and _processed(probe, namespace, "tool") == 0
                              and probe.diagnostic_values(namespace) is not None,
                              MATCH_TIMEOUT_S), (
            "cooperation did not match the probe", node.output())
        assert probe.wait_heard(f"{namespace}/cooperation"), (
            "cooperation's outputs did not match the probe's readers",
            probe.diagnostic_values(namespace), node.output())
        sent = {"tool": 0, "part": 0}
        for role, data in input_plan():
            with probe.lock:
                recorded.append((f"{namespace}/{role}/joint_states", time.time_ns(), data))
            publishers[role].publish(data)
            sent[role] += 1
            assert probe.wait_for(lambda r=role: _processed(probe, namespace, r) >= sent[r],
                                  30.0), (role, sent, probe.diagnostic_values(namespace),
                                          node.output()[-2000:])
        assert node.alive(), node.output()
        values = probe.diagnostic_values(namespace)
        pairs_made = int(values["pairs_made"])
        assert pairs_made > 90, values
        assert probe.wait_for(lambda: all(
            sum(t == f"{namespace}/{name}" for t, _, _ in recorded) >= pairs_made
            for name in OUTPUTS), 30.0), values
    finally:
        probe.close()
        code = node.stop()
    assert code == 0, node.output()[-3000:]

    types = {f"{namespace}/{role}/joint_states": "sensor_msgs/msg/JointState"
             for role in ("tool", "part")}
    types.update({f"{namespace}/{name}": OUTPUT_TYPES[name] for name in OUTPUTS})
    recorded.sort(key=lambda item: item[1])  # log-time order; inputs keep their sending order
    bag = write_recording(tmp_path / "live", recorded, types=types)

    out = tmp_path / "analysis"
    code = main([str(bag), "--out", str(out),
                 "--tool-topic", f"{namespace}/tool/joint_states",
                 "--part-topic", f"{namespace}/part/joint_states",
                 "--stale-timeout", "600.0", "--no-plots",
                 "--tool-base-pose", *map(str, TOOL_BASE),
                 "--part-base-pose", *map(str, PART_BASE)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    node_outputs = _read(bag, namespace)
    ours = _read(out / "relative.mcap", "")
    failures = []
    for name in OUTPUTS:
        got, want = ours[name], node_outputs[name]
        if len(got) != len(want):
            failures.append(f"{name}: {len(got)} messages, the node published {len(want)}")
        for i, ((stamp, numbers), (node_stamp, node_numbers)) in enumerate(zip(got, want,
                                                                               strict=False)):
            if stamp != node_stamp:
                failures.append(f"{name} #{i}: stamp {stamp}, the node's {node_stamp}")
            scale = np.maximum(1.0, np.abs(node_numbers))
            if numbers.shape != node_numbers.shape or not np.all(
                    np.abs(numbers - node_numbers) <= 1e-12 * scale):
                failures.append(f"{name} #{i}: {numbers.tolist()} vs the node's "
                                f"{node_numbers.tolist()}")
    assert not failures, "\n".join(failures[:20]) + f"\n({len(failures)} failures)"
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert summary["pairs"]["made"] == pairs_made
    for role in ("tool", "part"):
        assert summary["robots"][role]["accepted"] == int(values[f"{role}.accepted"])
        for reason, count in summary["robots"][role]["rejected_by_reason"].items():
            assert count == int(values[f"{role}.rejected.{reason}"]), (role, reason)
        assert summary["unpaired"][role] == int(values[f"{role}.unpaired_dropped"]) + int(
            values[f"{role}.waiting"])
    assert summary["rejected"] == {
        "tool": {"total": 3, "non_finite": 1, "duplicate_name": 1, "out_of_range": 1},
        "part": {"total": 3, "missing_joint": 1, "malformed": 1, "length_mismatch": 1},
    }


