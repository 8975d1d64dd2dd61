"""Overload: every input a node did not process is counted in its diagnostics.

A short burst (as fast as this process can publish, best effort, to the nodes' default
keep-last-50 subscriptions) usually overruns the node; whether it does is not asserted (no
timing assertions). What must hold either way, once a final message has come out:
accepted + rejected + dropped/lost = sent, exactly, per input.

Nothing here waits for time to pass. Every count is read from the first diagnostics status
the node built after the output of the last message sent was received (``Probe.
diagnostic_values_after``): a node's callbacks run one at a time, so that status counts every
message before it. Counting starts once the node has shown that it receives (a node cannot
tell what a publisher sent before its first received message, and a best-effort writer may
match the node's reader before the reader has matched it): priming messages go, one at a
time, until the output of the one just sent appears; then the stamps jump by more than
``estimator_max_gap`` (loss estimates restart, nothing is counted across the jump) and the
counted stream begins: 20 messages each sent once the previous one's output is out, then the
burst. The counted stamps are those of a steady 5 kHz stream throughout, so the
EventsExecutor's stamp-gap estimate can be exact too. The node keeps the newest inputs, so
the final message is processed (if best effort loses it, the next one is sent, and counted).
The 5 kHz / 10 s figures are in docs/reliability.md (scripts/reliability.py load).
"""

from __future__ import annotations

import time

import pytest
from geometry_msgs.msg import PoseStamped
from reliability_ros import (
    NodeProcess,
    Probe,
    best_effort_qos,
    set_stamp_ns,
    stamp_ns_of,
    trajectory,
)
from sensor_msgs.msg import JointState

import coop_kinematics

BURST = 3000
WARMUP = 20  # paced messages first: a node cannot know what a publisher sent before its first


PAUSE_NS = 2_000_000_000  # a stamp jump longer than the nodes' estimator_max_gap (0.5 s)


def _out(probe, topic, stamp_ns, timeout):
    """True once the newest output on ``topic`` carries ``stamp_ns`` (within ``timeout``)."""
    outputs = probe.received[topic]
    return probe.wait_for(lambda: bool(outputs) and stamp_ns_of(outputs[-1]) == stamp_ns,
                          timeout)


def _prime(probe, topic, publishers, robots, start_ns):
    """Send one message at a time until an output appears; then send on until the output of
    the one just sent appears (however late a loaded node answers): from then on the node
    receives every input, and it has taken every earlier one it received. Returns (first
    stamp of the counted stream, a pause in stamp time later; the wall time after that
    output)."""
    outputs = probe.received[topic]
    deadline = time.monotonic() + 120.0  # a fresh clone's node may still be compiling
    k = 0
    while time.monotonic() < deadline:
        stamp = start_ns + k * 200_000
        _publish_burst(publishers, robots, 1, stamp)
        if probe.wait_for(lambda: bool(outputs), 0.05):  # the node receives
            tries, primed = _send_final(probe, topic, publishers, robots, stamp + 200_000)
            return stamp + tries * 200_000 + PAUSE_NS, primed
        k += 1
    raise AssertionError(f"no output on {topic} after {k} priming messages in 120 s")


def _warm_up(probe, topic, publishers, robots, start_ns):
    """20 messages stamped like the burst (a steady 5 kHz stream), each sent once the previous
    one's output is out: received, and taken before the burst."""
    for k in range(WARMUP):
        stamp = start_ns + k * 200_000
        _publish_burst(publishers, robots, 1, stamp)
        assert _out(probe, topic, stamp, 120.0), f"no output for warm-up message {k}"
    return start_ns + WARMUP * 200_000


def _first_int(text: str) -> int:
    return int(text.split()[0])


def _send_final(probe, topic, publishers, robots, stamp_ns) -> tuple[int, int]:
    """Send the stream's next message(s) until the output of the one just sent comes out on
    ``topic``; return how many were sent (best effort may lose one; each is counted as sent)
    and the wall time after that output."""
    for tries in range(1, 11):
        stamp = stamp_ns + (tries - 1) * 200_000
        _publish_burst(publishers, robots, 1, stamp)
        if _out(probe, topic, stamp, 10.0):
            return tries, time.time_ns()
    raise AssertionError(f"no output on {topic} for 10 messages after the burst")


def _publish_burst(publishers, robots, count, start_ns):
    msgs = [JointState(name=list(r.joint_names)) for r in robots]
    for k in range(count):
        stamp = start_ns + k * 200_000  # 5 kHz in stamp time
        for pub, robot, msg in zip(publishers, robots, msgs, strict=True):
            q, qd = trajectory(robot.n_joints, stamp * 1e-9)
            set_stamp_ns(msg, stamp)
            msg.position, msg.velocity = q, qd
            pub.publish(msg)
    return start_ns + count * 200_000


@pytest.mark.parametrize("executor", ["events", "single_threaded"])
def test_robot_kinematics_counts_every_unprocessed_input(executor):
    ns = f"/overload_robot_{executor}"
    robot = coop_kinematics.load_robot("3tr")
    node = NodeProcess("robot_kinematics", ["-r", f"__ns:={ns}", "-p", "robot:=3tr",
                                            "-p", f"executor:={executor}",
                                            "-p", "diagnostics_period:=0.2"])
    probe = Probe(f"overload_robot_probe_{executor}")
    try:
        pub = probe.node.create_publisher(JointState, f"{ns}/joint_states", best_effort_qos(10))
        probe.record(f"{ns}/pose", PoseStamped)
        probe.record_diagnostics()
        assert probe.wait_matched([pub], [f"{ns}/pose"], 30.0), node.output()
        status = f"{ns}/robot_kinematics"
        start, primed = _prime(probe, f"{ns}/pose", [pub], [robot], 50_000_000_000)
        base = probe.diagnostic_values_after(status, primed)
        start = _warm_up(probe, f"{ns}/pose", [pub], [robot], start)
        end = _publish_burst([pub], [robot], BURST, start)
        # the stream's next stamp, at once: the node keeps the newest input
        finals, done = _send_final(probe, f"{ns}/pose", [pub], [robot], end)
        sent = WARMUP + BURST + finals
        values = probe.diagnostic_values_after(status, done)
        accepted = int(values["accepted"]) - int(base["accepted"])
        rejected = int(values["rejected"])
        dropped = _first_int(values["dropped"]) - _first_int(base["dropped"])
        assert rejected == 0
        assert accepted + dropped == sent, (
            f"sent {sent}, accepted {accepted}, diagnostics 'dropped' = {values['dropped']!r}: "
            f"{sent - accepted - dropped} inputs lost without a trace (docs/reliability.md G1)")
    finally:
        probe.close()
        code = node.stop()
    assert code == 0 and "Traceback" not in node.output()


@pytest.mark.parametrize("executor", ["events", "single_threaded"])
def test_cooperation_counts_every_unprocessed_input(executor):
    ns = f"/overload_coop_{executor}"
    tool = coop_kinematics.load_robot("3tr")
    part = coop_kinematics.load_robot("2r")
    node = NodeProcess("cooperation", ["-r", f"__ns:={ns}", "-p", f"executor:={executor}",
                                       "-p", "diagnostics_period:=0.2",
                                       "-p", "stale_timeout:=60.0"])
    probe = Probe(f"overload_coop_probe_{executor}")
    try:
        pubs = [probe.node.create_publisher(JointState, f"{ns}/{role}/joint_states",
                                            best_effort_qos(10)) for role in ("tool", "part")]
        probe.record(f"{ns}/relative_pose", PoseStamped)
        probe.record_diagnostics()
        assert probe.wait_matched(pubs, [f"{ns}/relative_pose"], 30.0), node.output()
        status, topic = f"{ns}/cooperation", f"{ns}/relative_pose"
        # a pair out: both subscriptions receive
        start, primed = _prime(probe, topic, pubs, [tool, part], 50_000_000_000)
        base = probe.diagnostic_values_after(status, primed)
        start = _warm_up(probe, topic, pubs, [tool, part], start)
        end = _publish_burst(pubs, [tool, part], BURST, start)
        finals, done = _send_final(probe, topic, pubs, [tool, part], end)
        sent = WARMUP + BURST + finals
        values = probe.diagnostic_values_after(status, done)
        for role in ("tool", "part"):
            accepted = int(values[f"{role}.accepted"]) - int(base[f"{role}.accepted"])
            lost = _first_int(values[f"{role}.lost"]) - _first_int(base[f"{role}.lost"])
            assert int(values[f"{role}.rejected"]) == 0
            assert accepted + lost == sent, (
                f"{role}: sent {sent}, accepted {accepted}, diagnostics '{role}.lost' = "
                f"{values[f'{role}.lost']!r}: {sent - accepted - lost} inputs lost without a "
                "trace (docs/reliability.md G1)")
    finally:
        probe.close()
        code = node.stop()
    assert code == 0 and "Traceback" not in node.output()


@pytest.mark.parametrize("executor", ["single_threaded"])
def test_robot_kinematics_counts_losses_of_a_stream_that_starts_in_overload(executor):
    """No paced start: the burst is the stream (a node (re)started while its driver already
    publishes at 5 kHz). Counted from the first message the node processed (its diagnostics
    ``first_input_stamp`` says which one), accepted + dropped must still equal the messages
    sent from there on.

    Not from the first output the probe receives: outputs the node publishes before its
    writer has matched the probe's reader never reach the probe (the probe waits for its own
    side of the match only), so that output may come from a later input than the node's
    first -- failure 2 of issue 12 ("-3 lost without a trace", docs/reliability.md).

    Only the default executor (single_threaded, publisher sequence numbers) can do this:
    with ``executor:=events`` a stream that is overloaded from its first message shows
    steady stamp steps of several periods, which no stamp-gap estimate can tell from a
    slower publisher (documented in docs/ros-interface-robot.md; docs/reliability.md G1b)."""
    ns = f"/overload_start_{executor}"
    robot = coop_kinematics.load_robot("3tr")
    node = NodeProcess("robot_kinematics", ["-r", f"__ns:={ns}", "-p", "robot:=3tr",
                                            "-p", f"executor:={executor}",
                                            "-p", "diagnostics_period:=0.2",
                                            "-p", "output_depth:=10000"])
    probe = Probe(f"overload_start_probe_{executor}")
    try:
        pub = probe.node.create_publisher(JointState, f"{ns}/joint_states", best_effort_qos(10))
        probe.record(f"{ns}/pose", PoseStamped)
        probe.record_diagnostics()
        assert probe.wait_matched([pub], [f"{ns}/pose"], 30.0), node.output()
        start = 50_000_000_000
        end = _publish_burst([pub], [robot], BURST, start)
        finals, done = _send_final(probe, f"{ns}/pose", [pub], [robot], end)
        values = probe.diagnostic_values_after(f"{ns}/robot_kinematics", done)
        sec, nanosec = values["first_input_stamp"].split(".")
        first_index = (int(sec) * 1_000_000_000 + int(nanosec) - start) // 200_000
        sent = BURST + finals - first_index
        accepted, dropped = int(values["accepted"]), int(values["dropped"])
        assert int(values["rejected"]) == 0
        assert accepted + dropped == sent, (
            f"from the first processed message (#{first_index}) {sent} were sent, accepted "
            f"{accepted}, dropped {dropped} ({values['dropped_counting']}): "
            f"{sent - accepted - dropped} lost without a trace (docs/reliability.md G1b)")
    finally:
        probe.close()
        code = node.stop()
    assert code == 0 and "Traceback" not in node.output()
