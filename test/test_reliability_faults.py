"""Faults: sources that stop, restart or jump in time; node restarts; subscriber churn.

All nodes run as console-script subprocesses; the test process publishes and listens
through DDS (test/reliability_ros.py). No assertion on how long anything takes: waits have
generous deadlines, and the recovery *times* are measured by scripts/reliability.py and
reported in docs/reliability.md. Staleness is a wall-clock notion: in ``make test`` the
sources here fall silent only when the test means them to (no free-running feeder whose
stall under load would be a real silence); the feeder-driven variant, whose exact counts
depend on the feeder keeping its rate, is marked ``stress``. The cooperation node's
staleness rules themselves are pinned without timing in
test_ros_cooperation_determinism.py.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from reliability_ros import (
    Feeder,
    NodeProcess,
    Probe,
    accel_vector,
    jacobian_matrix,
    pose_matrix,
    set_stamp_ns,
    stamp_ns_of,
    trajectory,
    twist_vector,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

import coop_kinematics

ROBOT_TOPICS = {"pose": PoseStamped, "twist": TwistStamped, "twist_local": TwistStamped,
                "accel": AccelStamped, "accel_local": AccelStamped,
                "jacobian": Float64MultiArray}
STEP_NS = 10_000_000


def _robot_node(namespace: str, robot: str = "3r") -> NodeProcess:
    return NodeProcess("robot_kinematics", [
        "-r", f"__ns:={namespace}", "-p", f"robot:={robot}",
        "-p", "joint_states_qos:=reliable", "-p", "joint_states_depth:=100",
        "-p", "acceleration_cutoff_hz:=0.0", "-p", "estimator_max_gap:=0.5",
        "-p", "diagnostics_period:=0.2",
    ])


def _finish(node: NodeProcess) -> None:
    code = node.stop()
    log = node.output()
    assert "Traceback" not in log, log[-3000:]
    assert code == 0, (code, log[-3000:])


class RobotLink:
    """Probe side of one robot_kinematics process: publish one sample, get its outputs."""

    def __init__(self, probe: Probe, namespace: str, robot) -> None:
        self.probe = probe
        self.ns = namespace
        self.robot = robot
        self.publisher = probe.add_joint_state_publisher(f"{namespace}/joint_states")
        for topic, msg_type in ROBOT_TOPICS.items():
            if f"{namespace}/{topic}" not in probe.received:
                probe.record(f"{namespace}/{topic}", msg_type)
        self.match()

    def match(self) -> None:
        assert self.probe.wait_matched(
            [self.publisher], [f"{self.ns}/{t}" for t in ROBOT_TOPICS], 30.0)
        self.probe.record_diagnostics()
        # the node's writers matched this probe's readers too, or a first output is lost
        assert self.probe.wait_heard(f"{self.ns}/robot_kinematics")

    def restart_publisher(self) -> None:
        """Destroy the JointState publisher and create a new one (a restarted source)."""
        self.probe.node.destroy_publisher(self.publisher)
        self.publisher = self.probe.add_joint_state_publisher(f"{self.ns}/joint_states")
        self.match()

    def send(self, stamp_ns: int) -> dict:
        """Publish the trajectory sample at ``stamp_ns``; return {topic: output message}."""
        q, qd = trajectory(self.robot.n_joints, stamp_ns * 1e-9)
        msg = JointState(name=list(self.robot.joint_names), position=q, velocity=qd)
        set_stamp_ns(msg, stamp_ns)
        before = {t: self.probe.count(f"{self.ns}/{t}") for t in ROBOT_TOPICS}
        self.publisher.publish(msg)
        assert self.probe.wait_for(
            lambda: all(self.probe.count(f"{self.ns}/{t}") > before[t] for t in ROBOT_TOPICS),
            20.0), f"no output for the sample at {stamp_ns}"
        return {t: self.probe.received[f"{self.ns}/{t}"][-1] for t in ROBOT_TOPICS}


def _assert_outputs(robot, out: dict, stamp_ns: int, q, qd, qdd) -> None:
    st = robot.kinematics(np.array(q), np.array(qd), np.array(qdd))
    assert stamp_ns_of(out["pose"]) == stamp_ns
    np.testing.assert_allclose(pose_matrix(out["pose"]), st.pose, atol=1e-9)
    np.testing.assert_allclose(twist_vector(out["twist"]), st.twist, atol=1e-9)
    np.testing.assert_allclose(twist_vector(out["twist_local"]), st.twist_local, atol=1e-9)
    np.testing.assert_allclose(accel_vector(out["accel"]), st.accel, atol=1e-7)
    np.testing.assert_allclose(accel_vector(out["accel_local"]), st.accel_local, atol=1e-7)
    np.testing.assert_allclose(jacobian_matrix(out["jacobian"]), st.jacobian, atol=1e-9)


def _sample(robot, stamp_ns):
    return trajectory(robot.n_joints, stamp_ns * 1e-9)


def _finite_difference_qdd(robot, stamp_ns, previous_ns):
    _, qd = _sample(robot, stamp_ns)
    _, qd0 = _sample(robot, previous_ns)
    return (np.array(qd) - np.array(qd0)) / ((stamp_ns - previous_ns) * 1e-9)


def test_source_gap_restart_and_backwards_jump_restart_the_estimator():
    """After a silent gap, a restarted publisher, or a backwards jump, qdd starts at 0."""
    robot = coop_kinematics.load_robot("3r")
    node = _robot_node("/fault_gap")
    probe = Probe("fault_gap_probe")
    probe.record_diagnostics()
    try:
        link = RobotLink(probe, "/fault_gap", robot)
        t = 50_000_000_000
        for k in range(5):
            out = link.send(t + k * STEP_NS)
        last = t + 4 * STEP_NS
        q, qd = _sample(robot, last)
        _assert_outputs(robot, out, last, q, qd, _finite_difference_qdd(robot, last,
                                                                        last - STEP_NS))
        # the source stops, and a new publisher resumes 2 s later (longer than max_gap)
        link.restart_publisher()
        resumed = last + 2_000_000_000
        out = link.send(resumed)
        q, qd = _sample(robot, resumed)
        _assert_outputs(robot, out, resumed, q, qd, [0.0] * robot.n_joints)
        out = link.send(resumed + STEP_NS)
        q, qd = _sample(robot, resumed + STEP_NS)
        fd = _finite_difference_qdd(robot, resumed + STEP_NS, resumed)
        assert np.max(np.abs(fd)) > 0.01  # the reset is visible, not a coincidence
        _assert_outputs(robot, out, resumed + STEP_NS, q, qd, fd)
        # its clock jumps back 5 s (e.g. a driver restarted with a reset clock)
        back = resumed + STEP_NS - 5_000_000_000
        out = link.send(back)
        q, qd = _sample(robot, back)
        _assert_outputs(robot, out, back, q, qd, [0.0] * robot.n_joints)
        out = link.send(back + STEP_NS)
        q, qd = _sample(robot, back + STEP_NS)
        _assert_outputs(robot, out, back + STEP_NS, q, qd,
                        _finite_difference_qdd(robot, back + STEP_NS, back))

        def resets_reported():
            values = probe.diagnostic_values("/fault_gap/robot_kinematics")
            return values is not None and int(values["estimator_resets"]) >= 2 and int(
                values["accepted"]) == 9
        assert probe.wait_for(resets_reported, 60.0), probe.diagnostic_values("/fault_gap")
        values = probe.diagnostic_values("/fault_gap/robot_kinematics")
        assert int(values["estimator_resets"]) == 2
        assert values["last_estimator_reset"] == "backwards stamp"
        assert int(values["rejected"]) == 0
        assert node.alive()
    finally:
        probe.close()
        _finish(node)


def test_restarted_robot_node_resumes_without_stale_estimator_state():
    """A new robot_kinematics process does not remember the old one's qd: qdd restarts."""
    robot = coop_kinematics.load_robot("3tr")
    first = _robot_node("/fault_restart", "3tr")
    probe = Probe("fault_restart_probe")
    second = None
    try:
        link = RobotLink(probe, "/fault_restart", robot)
        t = 70_000_000_000
        for k in range(5):
            link.send(t + k * STEP_NS)
        _finish(first)
        first = None
        second = _robot_node("/fault_restart", "3tr")
        link.match()
        nxt = t + 5 * STEP_NS  # the next sample, as if nothing had happened
        out = link.send(nxt)
        q, qd = _sample(robot, nxt)
        stale = _finite_difference_qdd(robot, nxt, nxt - STEP_NS)
        assert np.max(np.abs(stale)) > 0.01
        _assert_outputs(robot, out, nxt, q, qd, [0.0] * robot.n_joints)
        out = link.send(nxt + STEP_NS)
        q, qd = _sample(robot, nxt + STEP_NS)
        _assert_outputs(robot, out, nxt + STEP_NS, q, qd,
                        _finite_difference_qdd(robot, nxt + STEP_NS, nxt))
    finally:
        probe.close()
        if first is not None:
            _finish(first)
        if second is not None:
            _finish(second)


def test_subscribers_coming_and_going_never_disturb_the_publishers():
    """A steady subscriber gets every output, in order, while others subscribe and leave."""
    robot = coop_kinematics.load_robot("2r")
    node = _robot_node("/fault_churn", "2r")
    probe = Probe("fault_churn_probe")
    churn = Probe("fault_churn_visitor")
    try:
        link = RobotLink(probe, "/fault_churn", robot)
        t = 90_000_000_000
        n_messages, cycles = 400, 20
        sent = []
        pose_topic = "/fault_churn/pose"
        for cycle in range(cycles):
            for topic, msg_type in ROBOT_TOPICS.items():
                churn.record(f"/fault_churn/{topic}", msg_type)
            for _ in range(n_messages // cycles // 2):
                stamp = t + len(sent) * STEP_NS
                q, qd = _sample(robot, stamp)
                msg = JointState(name=list(robot.joint_names), position=q, velocity=qd)
                set_stamp_ns(msg, stamp)
                link.publisher.publish(msg)
                sent.append(stamp)
            for topic in ROBOT_TOPICS:
                churn.unrecord(f"/fault_churn/{topic}")
            for _ in range(n_messages // cycles // 2):
                stamp = t + len(sent) * STEP_NS
                q, qd = _sample(robot, stamp)
                msg = JointState(name=list(robot.joint_names), position=q, velocity=qd)
                set_stamp_ns(msg, stamp)
                link.publisher.publish(msg)
                sent.append(stamp)
            n_sent = len(sent)
            assert probe.wait_for(lambda n=n_sent: probe.count(pose_topic) >= n, 120.0), (
                cycle, probe.count(pose_topic), n_sent)
        for topic in ROBOT_TOPICS:
            assert probe.wait_for(
                lambda topic=topic: probe.count(f"/fault_churn/{topic}") >= len(sent), 20.0)
            assert probe.count(f"/fault_churn/{topic}") == len(sent), topic
        assert [stamp_ns_of(m) for m in probe.received[pose_topic]] == sent
        last = probe.received[pose_topic][-1]
        q, qd = _sample(robot, sent[-1])
        np.testing.assert_allclose(pose_matrix(last), robot.kinematics(np.array(q)).pose,
                                   atol=1e-9)
        assert node.alive()
    finally:
        churn.close()
        probe.close()
        _finish(node)


def _coop_node(namespace: str, stale_timeout: float = 0.25) -> NodeProcess:
    return NodeProcess("cooperation", [
        "-r", f"__ns:={namespace}", "-p", f"stale_timeout:={stale_timeout}",
        "-p", "max_skew:=0.005",
        "-p", "diagnostics_period:=0.2", "-p", "joint_states_qos:=reliable",
        "-p", "joint_states_depth:=50",
    ])


@pytest.fixture
def coop_setup():
    """A cooperation process, a probe recording its pose and diagnostics, a 100 Hz feeder."""
    ns = "/fault_coop"
    node = _coop_node(ns)
    probe = Probe("fault_coop_probe")
    tool = coop_kinematics.load_robot("3tr")
    part = coop_kinematics.load_robot("2r")
    pubs = {"tool": probe.add_joint_state_publisher(f"{ns}/tool/joint_states"),
            "part": probe.add_joint_state_publisher(f"{ns}/part/joint_states")}
    probe.record(f"{ns}/relative_pose", PoseStamped)
    probe.record_diagnostics()
    assert probe.wait_matched(list(pubs.values()), [f"{ns}/relative_pose"], 30.0), node.output()
    feeder = Feeder({"tool": (pubs["tool"], tool.joint_names),
                     "part": (pubs["part"], part.joint_names)}, rate_hz=100.0).start()
    try:
        yield ns, node, probe, feeder, pubs
    finally:
        feeder.stop()
        probe.close()
        _finish(node)


def _status(probe: Probe, ns: str) -> DiagnosticStatus | None:
    return probe.diagnostic_status(f"{ns}/cooperation")


def _wait_level(probe, ns, predicate, what: str, timeout: float = 15.0):
    assert probe.wait_for(lambda: (s := _status(probe, ns)) is not None and predicate(s),
                          timeout), (what, _status(probe, ns))
    return _status(probe, ns)


def _wait_new_pose_after(probe, ns, stamp_ns, timeout=15.0):
    poses = probe.received[f"{ns}/relative_pose"]
    assert probe.wait_for(lambda: poses and stamp_ns_of(poses[-1]) > stamp_ns, timeout), (
        "no relative_pose after", stamp_ns)


def _publish_state(publisher, robot, stamp_ns: int) -> None:
    """The trajectory's state of ``robot`` at ``stamp_ns``."""
    q, qd = trajectory(robot.n_joints, stamp_ns * 1e-9)
    msg = JointState(name=list(robot.joint_names), position=q, velocity=qd)
    set_stamp_ns(msg, stamp_ns)
    publisher.publish(msg)


def _pair(pubs: dict, robots: dict, stamp_ns: int) -> None:
    """One state of each robot with the same stamp, published back to back."""
    for role in ("tool", "part"):
        _publish_state(pubs[role], robots[role], stamp_ns)


def _hand_driven_sources(probe: Probe, ns: str, node: NodeProcess) -> tuple[dict, dict]:
    """The two robots and a JointState publisher for each, matched with the node, which the
    test drives itself; the probe records relative_pose and the diagnostics."""
    robots = {"tool": coop_kinematics.load_robot("3tr"), "part": coop_kinematics.load_robot("2r")}
    pubs = {role: probe.add_joint_state_publisher(f"{ns}/{role}/joint_states")
            for role in robots}
    probe.record(f"{ns}/relative_pose", PoseStamped)
    probe.record_diagnostics()
    assert probe.wait_matched(list(pubs.values()), [f"{ns}/relative_pose"], 30.0), (
        node.output())
    return robots, pubs


def _first_status_after(probe: Probe, ns: str, t_ns: int, predicate, what: str):
    """The first cooperation status stamped after ``t_ns`` for which ``predicate`` holds."""

    def find():
        with probe.lock:
            for stamp, status in probe.diagnostics_history:
                if stamp > t_ns and status.name.endswith(f"{ns}/cooperation: cooperation") \
                        and predicate(status):
                    return status
        return None

    assert probe.wait_for(lambda: find() is not None, 120.0), (what, _status(probe, ns))
    return find()


def _values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def test_cooperation_error_when_the_sources_stop_and_recovery_when_they_restart():
    """Deterministic: each robot sends one state, then both fall silent (nothing is sent
    until the test says so), then the tool's source restarts as a new DDS writer. Each robot
    therefore has exactly one silence before its return: one stale event each, ERROR naming
    both, nothing published meanwhile, and the status each robot's return publishes says it
    is live with 1 stale event."""
    ns = "/fault_coop_stop"
    node = _coop_node(ns)
    probe = Probe("fault_coop_stop_probe")
    try:
        robots, pubs = _hand_driven_sources(probe, ns, node)
        t0 = time.time_ns()
        before = _first_status_after(probe, ns, t0, lambda s: True, "a first status")
        assert before.level == DiagnosticStatus.WARN  # nothing received yet: waiting
        assert "waiting for first joint_states" in before.message
        assert "stale" not in before.message
        first = 60_000_000_000
        _pair(pubs, robots, first)
        both_stale = _first_status_after(
            probe, ns, t0, lambda s: _values(s)["tool.stale"] == "True"
            and _values(s)["part.stale"] == "True", "ERROR naming both robots")
        assert both_stale.level == DiagnosticStatus.ERROR
        assert "tool robot '3tr' stale" in both_stale.message
        assert "part robot '2r' stale" in both_stale.message
        assert all(stamp_ns_of(m) <= first for m in list(probe.received[f"{ns}/relative_pose"]))
        # the tool's source restarts: a new publisher (new DDS writer); the part's goes on
        probe.node.destroy_publisher(pubs["tool"])
        pubs["tool"] = probe.add_joint_state_publisher(f"{ns}/tool/joint_states")
        assert probe.wait_matched([pubs["tool"]], (), 30.0)
        restart = time.time_ns()
        _pair(pubs, robots, first + 3_000_000_000)
        # each robot's return publishes a status at once, which shows it live again
        for role in ("tool", "part"):
            back = _first_status_after(probe, ns, restart,
                                       lambda s, r=role: _values(s)[f"{r}.input"] == "live",
                                       f"{role} live again")
            values = _values(back)
            assert values[f"{role}.stale_events"] == "1", (role, values)
            assert values[f"{role}.rejected"] == "0"
        assert node.alive()
    finally:
        probe.close()
        _finish(node)


@pytest.mark.stress
def test_cooperation_error_when_a_source_stops_and_recovery_when_it_restarts(coop_setup):
    """Stress: the feeder keeps the part at 100 Hz while the tool stops. The exact count
    (one stale event) holds only while the feeder keeps its rate: a stall of this process
    longer than stale_timeout is a real silence of the part (or the tool) for the node."""
    ns, node, probe, feeder, pubs = coop_setup
    _wait_new_pose_after(probe, ns, 0)
    _wait_level(probe, ns, lambda s: s.level == DiagnosticStatus.OK, "OK while both run")
    # the tool's source stops
    feeder.active.discard("tool")
    status = _wait_level(probe, ns, lambda s: s.level == DiagnosticStatus.ERROR,
                         "ERROR when the tool is silent")
    assert "tool robot '3tr' stale" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values["tool.stale"] == "True" and values["part.stale"] == "False"
    last_tool = feeder.last_stamp_ns["tool"]
    # nothing is published without the tool: every pose stamp is at most the tool's last
    poses = probe.received[f"{ns}/relative_pose"]
    assert all(stamp_ns_of(m) <= last_tool + 5_000_000 for m in list(poses))
    # the tool's source restarts: a new publisher (new DDS writer)
    probe.node.destroy_publisher(pubs["tool"])
    tool = coop_kinematics.load_robot("3tr")
    pubs["tool"] = probe.add_joint_state_publisher(f"{ns}/tool/joint_states")
    feeder.roles["tool"] = (pubs["tool"], tool.joint_names)
    assert probe.wait_matched([pubs["tool"]], (), 30.0)
    feeder.active.add("tool")
    _wait_new_pose_after(probe, ns, last_tool + 5_000_000)
    status = _wait_level(probe, ns, lambda s: s.level == DiagnosticStatus.OK, "OK again")
    values = {kv.key: kv.value for kv in status.values}
    assert values["tool.stale"] == "False" and int(values["tool.stale_events"]) == 1
    assert node.alive()


def test_cooperation_time_jumps_stop_pairs_then_resume():
    """Deterministic: the test publishes every state itself (no free-running feeder) and the
    node's stale_timeout is far longer than any wait, so no stall of this process is a
    silence. The tool's clock jumps 3 s ahead: no pair, and a WARN naming max_skew; the part's
    clock follows: pairs resume, OK; both jump back 10 s (a restarted simulation clock):
    pairs resume with the earlier stamps, nothing is rejected, every pose finite."""
    ns = "/fault_coop_jump"
    node = _coop_node(ns, stale_timeout=600.0)
    probe = Probe("fault_coop_jump_probe")
    try:
        robots, pubs = _hand_driven_sources(probe, ns, node)
        poses = probe.received[f"{ns}/relative_pose"]
        start = 60_000_000_000
        for k in range(3):
            _pair(pubs, robots, start + k * STEP_NS)
        _wait_new_pose_after(probe, ns, start + STEP_NS)
        # the tool's clock jumps 3 s ahead: its stamps no longer match the part's
        jump_stamp = start + 3 * STEP_NS + 3_000_000_000
        t_jump = time.time_ns()
        _publish_state(pubs["tool"], robots["tool"], jump_stamp)
        _publish_state(pubs["part"], robots["part"], start + 3 * STEP_NS)
        status = _first_status_after(probe, ns, t_jump,
                                     lambda s: "no pairs in the last period" in s.message,
                                     "WARN: no pairs while the clocks disagree")
        assert status.level == DiagnosticStatus.WARN, status
        assert "max_skew 0.005 s" in status.message
        assert stamp_ns_of(poses[-1]) <= start + 3 * STEP_NS
        # the part's clock follows: pairs resume, later than the jump
        t_follow = time.time_ns()
        for k in range(1, 3):
            _pair(pubs, robots, jump_stamp + k * STEP_NS)
        _wait_new_pose_after(probe, ns, jump_stamp)
        _first_status_after(probe, ns, t_follow, lambda s: s.level == DiagnosticStatus.OK,
                            "OK after both jumped")
        # both jump back 10 s (restarted simulation clock): pairs resume with earlier stamps
        count = len(poses)
        back = jump_stamp - 10_000_000_000
        for k in range(3):
            _pair(pubs, robots, back + k * STEP_NS)
        assert probe.wait_for(
            lambda: len(poses) > count and stamp_ns_of(poses[-1]) < jump_stamp - 5_000_000_000,
            15.0), [stamp_ns_of(m) for m in list(poses)[count:]]
        values = _values(_status(probe, ns))
        assert int(values["tool.rejected"]) == 0 and int(values["part.rejected"]) == 0
        assert int(values["tool.stale_events"]) == 0 and int(values["part.stale_events"]) == 0
        for m in list(poses):
            assert np.all(np.isfinite(pose_matrix(m)))
        assert node.alive()
    finally:
        probe.close()
        _finish(node)
