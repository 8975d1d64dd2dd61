"""Fuzz: seeded valid and malformed JointState through DDS to live node processes.

Each test starts the console script as a subprocess (the installed program, not an
in-process object), publishes generated cases (test/reliability_generators.py) over
reliable QoS in paced chunks, and checks:

- every valid case yields exactly one message per output topic, in order, stamped with the
  input stamp (a zero stamp: with the node's clock), equal to the core's values for the same
  joint state (``Robot.kinematics``; accelerations from the test's own reference estimator);
- every malformed case yields nothing, and the node's diagnostics count it under the
  expected reason (per-reason totals equal the generator's);
- nothing non-finite is ever published; the node keeps running, logs no traceback, counts
  no ``internal_error`` and exits 0 on SIGINT.

Size: ``FUZZ_SHORT`` cases per robot in the default run (``make test``); ``FUZZ_FULL`` when
the run selects the ``fuzz`` marker (``make fuzz`` = ``pytest -m fuzz``).
``COOP_FUZZ_CASES`` overrides both, ``COOP_FUZZ_SEED`` the seed.
"""

from __future__ import annotations

import math
import os
from collections import Counter

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from reliability_generators import JointStateCase, ReferenceEstimator, generate_cases
from reliability_ros import (
    NodeProcess,
    Probe,
    accel_vector,
    jacobian_matrix,
    joint_state,
    pose_matrix,
    stamp_ns_of,
    twist_vector,
    values_of,
)
from std_msgs.msg import Float64MultiArray

import coop_kinematics

pytestmark = pytest.mark.fuzz

FUZZ_SHORT = 120
FUZZ_FULL = 10_000
CHUNK = 100
MAX_GAP_S = 0.5
ZERO_STAMP_ORACLE_NS = 2**62  # "far later than any synthetic stamp": what the node clock is
TOPICS = {
    "pose": (PoseStamped, "pose"),
    "twist": (TwistStamped, "twist"),
    "twist_local": (TwistStamped, "twist"),
    "accel": (AccelStamped, "accel"),
    "accel_local": (AccelStamped, "accel"),
    "jacobian": (Float64MultiArray, "jacobian"),
}


def fuzz_case_count(config: pytest.Config) -> int:
    """Cases per robot: env override, else full under ``-m fuzz``, else short."""
    if os.environ.get("COOP_FUZZ_CASES"):
        return int(os.environ["COOP_FUZZ_CASES"])
    return FUZZ_FULL if "fuzz" in (config.getoption("markexpr") or "") else FUZZ_SHORT


def fuzz_seed() -> int:
    """The generator seed (``COOP_FUZZ_SEED``, default 20260613)."""
    return int(os.environ.get("COOP_FUZZ_SEED", "20260613"))


def _finite_sum(*arrays: np.ndarray) -> bool:
    # The node refuses input when the sum of the values overflows (documented in
    # joint_input.py; same summation order here), so the oracle applies the same criterion.
    with np.errstate(over="ignore", invalid="ignore"):
        return math.isfinite(sum(float(np.sum(a)) for a in arrays))


def _result_verdict(*arrays: np.ndarray) -> str:
    """"finite", "non_finite" (a NaN/inf value) or "huge" (finite values whose sum may
    overflow in some summation order: the node's finite check sums its output buffer, so
    whether it refuses then depends on that order; either outcome is accepted)."""
    with np.errstate(over="ignore", invalid="ignore"):
        if not all(np.all(np.isfinite(a)) for a in arrays):
            return "non_finite"
        if not math.isfinite(sum(float(np.sum(np.abs(a))) for a in arrays)):
            return "huge"
    return "finite"


class RobotOracle:
    """What robot_kinematics must do with each case: a rejection reason or the outputs."""

    def __init__(self, robot, method: str) -> None:
        self.robot = robot
        self.method = method
        self.estimator = ReferenceEstimator(MAX_GAP_S)

    def expect(self, case: JointStateCase):
        """``("reject", reason, None)``, ``("publish", None, KinematicState)``, or
        ``("either", "non_finite_result", KinematicState)`` for ``case``.

        After a non-finite result the node restarts its estimator (so that the refused
        sample cannot seed the next qdd); the oracle does the same. An "either" case is
        always followed by a ``time_jump`` case, which restarts it in both outcomes.
        """
        if case.reason is not None:
            return "reject", case.reason, None
        q, qd_in = case.model_values(self.robot.joint_names)
        if not _finite_sum(q, qd_in if qd_in is not None else np.zeros(0)):
            return "reject", "non_finite", None
        stamp = case.stamp_ns or ZERO_STAMP_ORACLE_NS
        with np.errstate(over="ignore", invalid="ignore"):
            qd, qdd, history = self.estimator.estimate(stamp, q, qd_in)
        if not _finite_sum(qd, qdd):
            self.estimator.reset()
            return "reject", "non_finite", None
        self.estimator.commit(history, qd_in is not None)
        with np.errstate(over="ignore", invalid="ignore"):
            st = self.robot.kinematics(q, qd, qdd, method=self.method)
            verdict = _result_verdict(st.pose, st.twist, st.twist_local, st.accel,
                                      st.accel_local, st.jacobian)
        if verdict == "non_finite":
            self.estimator.reset()
            return "reject", "non_finite_result", None
        if verdict == "huge":
            assert case.kind == "huge", case
            self.estimator.reset()
            return "either", "non_finite_result", st
        return "publish", None, st


def _close(got: np.ndarray, expected: np.ndarray) -> bool:
    scale = max(1.0, float(np.max(np.abs(expected))))
    return bool(np.allclose(got, expected, rtol=1e-9, atol=1e-9 * scale))


def _check_output(topic: str, msg, st) -> str | None:
    if topic == "pose":
        got, exp = pose_matrix(msg), st.pose
    elif topic == "twist":
        got, exp = twist_vector(msg), st.twist
    elif topic == "twist_local":
        got, exp = twist_vector(msg), st.twist_local
    elif topic == "accel":
        got, exp = accel_vector(msg), st.accel
    elif topic == "accel_local":
        got, exp = accel_vector(msg), st.accel_local
    else:
        got, exp = jacobian_matrix(msg), st.jacobian
    if got.shape != exp.shape or not _close(got, exp):
        return f"{topic}: got {got.tolist()}, expected {exp.tolist()}"
    return None


def _sentinel(joint_names, stamp_ns: int, index: int) -> JointStateCase:
    n = len(joint_names)
    return JointStateCase(index, "plain", None, stamp_ns, list(joint_names), [0.1] * n,
                          [0.0] * n)


@pytest.mark.parametrize(
    ("robot_name", "method"),
    [("3r", "fast"), ("3tr", "fast"), ("2r", "fast"), ("3tr", "reference")],
)
def test_fuzz_robot_kinematics(robot_name, method, request):
    """Generated cases through DDS to robot_kinematics: outputs exact, bad input counted.

    The oracle evaluates the core with the node's ``kinematics_method`` (the generated
    closed forms by default): for absurd inputs (1e306 rad/s) one evaluator may overflow
    where the other does not (e.g. 0 * inf in the generic sweep), and the node must then
    refuse exactly when its own evaluator's result is not finite.
    """
    robot = coop_kinematics.load_robot(robot_name)
    count = fuzz_case_count(request.config)
    cases = list(generate_cases(robot.joint_names, count, seed=fuzz_seed()))
    last_stamp = max(c.stamp_ns for c in cases)
    cases.append(_sentinel(robot.joint_names, last_stamp + 1_000_000, len(cases)))
    namespace = f"/fuzz_{robot_name}_{method}"
    node = NodeProcess("robot_kinematics", [
        "-r", f"__ns:={namespace}",
        "-p", f"robot:={robot_name}",
        "-p", "joint_states_qos:=reliable",
        "-p", "joint_states_depth:=1000",
        "-p", "output_depth:=1000",
        "-p", "acceleration_cutoff_hz:=0.0",
        "-p", f"estimator_max_gap:={MAX_GAP_S}",
        "-p", "diagnostics_period:=0.2",
        "-p", "singularity_threshold:=0.0",
        "-p", f"kinematics_method:={method}",
    ])
    probe = Probe("fuzz_probe")
    try:
        publisher = probe.add_joint_state_publisher(f"{namespace}/joint_states")
        for topic, (msg_type, _) in TOPICS.items():
            probe.record(f"{namespace}/{topic}", msg_type)
        probe.record_diagnostics()
        assert probe.wait_matched([publisher], [f"{namespace}/{t}" for t in TOPICS], 30.0), (
            "robot_kinematics did not match the probe", node.output())

        oracle = RobotOracle(robot, method)
        plan: list[tuple[str, str | None, JointStateCase, object]] = []
        pose_topic = f"{namespace}/pose"
        n_sure = 0
        for start in range(0, len(cases), CHUNK):
            for case in cases[start : start + CHUNK]:
                action, reason, st = oracle.expect(case)
                plan.append((action, reason, case, st))
                n_sure += action == "publish"
                publisher.publish(joint_state(case))
            # pace: the node's outputs for this chunk before the next chunk
            if not probe.wait_for(lambda n=n_sure: probe.count(pose_topic) >= n, 30.0):
                break
        assert node.alive(), node.output()
        # the sentinel is the last case and valid: once it is out on every topic, every
        # earlier output has been received too (one reliable writer keeps order)
        sentinel_stamp = cases[-1].stamp_ns
        poses = probe.received[pose_topic]
        assert probe.wait_for(
            lambda: probe.count(pose_topic) > 0 and stamp_ns_of(poses[-1]) == sentinel_stamp,
            30.0,
        ), (probe.count(pose_topic), n_sure, node.output()[-2000:])

        # resolve the "either" cases from the pose stream (their stamps are unique), then
        # every topic must carry exactly the expected outputs in order
        expected: list[tuple[JointStateCase, object]] = []
        reasons: Counter[str] = Counter()
        j = 0
        for action, reason, case, st in plan:
            if action == "either":
                published = (j < len(poses) and stamp_ns_of(poses[j]) == case.stamp_ns
                             and _check_output("pose", poses[j], st) is None)
                action = "publish" if published else "reject"
            if action == "publish":
                expected.append((case, st))
                j += 1
            else:
                reasons[reason] += 1
        for topic in TOPICS:
            full = f"{namespace}/{topic}"
            assert probe.wait_for(lambda full=full: probe.count(full) >= len(expected), 30.0), (
                topic, probe.count(full), len(expected), node.output()[-2000:])

        failures = []
        for topic, (_, kind) in TOPICS.items():
            got = probe.received[f"{namespace}/{topic}"]
            if len(got) != len(expected):
                failures.append(f"{topic}: {len(got)} messages for {len(expected)} valid cases")
            for msg in got:
                if not np.all(np.isfinite(values_of(kind, msg))):
                    failures.append(f"{topic}: non-finite values published: {msg}")
            for msg, (case, st) in zip(got, expected, strict=False):
                stamp = stamp_ns_of(msg) if topic != "jacobian" else None
                if stamp is not None and (
                    (case.stamp_ns == 0 and stamp == 0)
                    or (case.stamp_ns != 0 and stamp != case.stamp_ns)
                ):
                    failures.append(f"{topic}: case {case.index} ({case.kind}) stamped {stamp}")
                problem = _check_output(topic, msg, st)
                if problem:
                    failures.append(f"case {case.index} ({case.kind}): {problem}")
        assert not failures, "\n".join(failures[:20]) + f"\n({len(failures)} failures)"

        total = len(cases)

        def diagnostics_complete() -> bool:
            values = probe.diagnostic_values(f"{namespace}/robot_kinematics")
            return values is not None and (
                int(values["accepted"]) + int(values["rejected"]) == total
            )

        assert probe.wait_for(diagnostics_complete, 10.0), probe.diagnostic_values(namespace)
        values = probe.diagnostic_values(f"{namespace}/robot_kinematics")
        assert int(values["accepted"]) == len(expected)
        assert int(values["rejected"]) == sum(reasons.values())
        for reason in ("missing_joint", "length_mismatch", "duplicate_name", "non_finite",
                       "non_finite_result", "internal_error"):
            assert int(values[f"rejected.{reason}"]) == reasons.get(reason, 0), (
                reason, values, dict(reasons))
        assert int(values["zero_stamps"]) == sum(c.kind == "zero_stamp" for c in cases)
        assert int(values["dropped"]) == 0
        kinds = Counter(c.kind for c in cases)
        assert len(kinds) == 28 or count < 56, kinds  # every kind tried (short runs: most)
    finally:
        probe.close()
        code = node.stop()
    log = node.output()
    assert "Traceback" not in log, log[-3000:]
    assert code == 0, (code, log[-3000:])
