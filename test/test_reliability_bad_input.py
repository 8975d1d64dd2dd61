"""Bad input's after-effects: a refused sample must not shape the next published numbers.

Both nodes estimate qdd from successive velocities. When a state passes validation but its
*result* is refused as not finite (absurd velocities, 1e306 rad/s), nothing is published
from it; the next valid state's accelerations must then not be computed from the refused
state's velocity either (issue 7: "never publishes a number from bad data"). Acceptable:
the estimator restarts (qdd = 0 for the next state) or behaves as if the refused state had
never arrived (qdd from the last published state).
"""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped
from reliability_ros import NodeProcess, Probe, accel_vector, set_stamp_ns, stamp_ns_of
from sensor_msgs.msg import JointState

import coop_kinematics

STEP_NS = 10_000_000


def _msg(names, q, qd, stamp_ns):
    msg = JointState(name=list(names), position=[float(v) for v in q],
                     velocity=[float(v) for v in qd])
    set_stamp_ns(msg, stamp_ns)
    return msg


def test_cooperation_refused_state_does_not_seed_the_next_acceleration():
    tool = coop_kinematics.load_robot("3tr")
    part = coop_kinematics.load_robot("2r")
    ns = "/bad_coop_seed"
    node = NodeProcess("cooperation", [
        "-r", f"__ns:={ns}", "-p", "joint_states_qos:=reliable", "-p", "stale_timeout:=60.0",
        "-p", "acceleration_cutoff_hz:=0.0", "-p", "diagnostics_period:=0.2",
        # let the absurd velocity pass the input check, so that its kinematics is refused
        "-p", "max_abs_joint_value:=1e308",
    ])
    probe = Probe("bad_coop_seed_probe")
    try:
        pub_t = probe.add_joint_state_publisher(f"{ns}/tool/joint_states")
        pub_p = probe.add_joint_state_publisher(f"{ns}/part/joint_states")
        probe.record(f"{ns}/relative_pose", PoseStamped)
        probe.record(f"{ns}/relative_accel", AccelStamped)
        probe.record_diagnostics()
        assert probe.wait_matched([pub_t, pub_p], [f"{ns}/relative_accel"], 30.0)
        q_t, q_p = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.3, -0.2])
        qd_p = np.array([0.2, 0.1])
        t0 = 40_000_000_000
        accels = probe.received[f"{ns}/relative_accel"]

        qd_t = np.array([0.1, 0.0, 0.0, 0.5])

        def pair(k, qd_p):
            stamp = t0 + k * STEP_NS
            pub_t.publish(_msg(tool.joint_names, q_t, qd_t, stamp))
            pub_p.publish(_msg(part.joint_names, q_p, qd_p, stamp))
            return stamp

        pair(0, qd_p)
        s1 = pair(1, qd_p)
        assert probe.wait_for(lambda: accels and stamp_ns_of(accels[-1]) == s1, 20.0)
        # part state 2: 1e200 rad/s. Its own estimate is finite (qdd ~ 1e202), so the
        # adapter takes it, but omega^2 overflows in the part robot's own kinematics: the
        # part's state is refused (non_finite_result) and only its estimator restarts
        pair(2, np.array([0.2, 1e200]))

        def refused():
            values = probe.diagnostic_values(f"{ns}/cooperation")
            return values is not None and int(values["part.rejected.non_finite_result"]) == 1
        assert probe.wait_for(refused, 20.0), probe.diagnostic_values(ns)
        s3 = pair(3, qd_p)
        assert probe.wait_for(lambda: accels and stamp_ns_of(accels[-1]) == s3, 20.0), (
            "no output for the valid pair after the refused state",
            probe.diagnostic_values(ns))
        got = accel_vector(accels[-1])
        # restart (qdd = 0) and "as if state 2 never came" (qd constant: qdd = 0) agree
        coop = coop_kinematics.Cooperation(tool, part)
        expected = coop.evaluate(q_t, qd_t, np.zeros(4), q_p, qd_p, np.zeros(2)).accel
        assert np.all(np.isfinite(got))
        # measured: bit-equal (max |got - expected| = 0.0, |expected| up to 0.12); 1e-14 allows
        # another backend's summation order (numba or plain), while any qdd estimated from the
        # refused 1e200 rad/s state, or from a zero-length step, is orders of magnitude off
        assert np.allclose(got, expected, rtol=0, atol=1e-14), (
            f"relative_accel after a refused state is {got.tolist()}: computed from the refused "
            f"state's 1e200 rad/s (expected {expected.tolist()})")
    finally:
        probe.close()
        code = node.stop()
    assert "Traceback" not in node.output()
    assert code == 0
