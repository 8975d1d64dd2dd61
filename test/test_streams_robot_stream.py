"""streams.robot_stream: one robot's input side, and that it depends on its own stream only.

An accepted input leaves the joint state and the reference kinematics; every refusal is
counted and changes nothing; a non-finite result restarts that robot's estimator and no
other; a block gives what the inputs one by one give; without numba the numbers are the
same; and nothing in ``coop_kinematics.streams`` imports ROS.
"""

from __future__ import annotations

import ast
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coop_kinematics import load_robot
from coop_kinematics.jit import numba_enabled
from coop_kinematics.streams import (
    EstimatorConfig,
    Rejection,
    RejectReason,
    ResetCause,
    RobotStream,
)
from coop_kinematics.streams.robot_stream import NON_FINITE_ESTIMATE, NON_FINITE_RESULT

S = 1_000_000_000
MS = 1_000_000
REPO = Path(__file__).resolve().parents[1]
FIELDS = ("pose", "jacobian", "jacobian_local", "jacobian_dot", "twist", "twist_local",
          "accel", "accel_local")


@pytest.fixture(scope="module")
def tool():
    return load_robot("3tr")


@pytest.fixture(scope="module")
def part():
    return load_robot("2r")


@pytest.fixture(scope="module")
def arm():
    """All revolute: a huge finite velocity makes its accelerations overflow."""
    return load_robot("3r")


def _field(stream: RobotStream, row: np.ndarray, name: str) -> np.ndarray:
    offset, shape = stream.layout[name]
    return row[offset : offset + int(np.prod(shape))].reshape(shape)


def _assert_row_is_reference(stream, row, q, qd, qdd):
    state = stream.robot.kinematics(q, qd, qdd, method="reference")
    for name in FIELDS:
        np.testing.assert_allclose(_field(stream, row, name), getattr(state, name),
                                   rtol=1e-12, atol=1e-12, err_msg=name)


def test_an_accepted_input_leaves_its_state_and_kinematics(tool):
    stream = RobotStream(tool, EstimatorConfig(cutoff_hz=0.0))
    names = ["q4", "q2", "q3", "q1"]  # any order
    for k in range(3):
        velocities = [0.4 + 0.1 * k, -0.2, 0.3, 0.1]  # q4's velocity grows 10 per second
        assert stream.take(S + k * 10 * MS, names, [0.1, 0.2, 0.3, 0.4], velocities) is None
    assert stream.q.tolist() == [0.4, 0.2, 0.3, 0.1]
    assert stream.qd.tolist() == [0.1, -0.2, 0.3, 0.4 + 0.1 * 2]
    np.testing.assert_allclose(stream.qdd, [0.0, 0.0, 0.0, 10.0], atol=1e-12)
    assert (stream.stamp_ns, stream.velocity_source) == (S + 20 * MS, "message")
    assert stream.counter.accepted == 3 and stream.counter.rejected == 0
    assert set(stream.layout) == set(FIELDS) and stream.size == stream.row.shape[0]
    _assert_row_is_reference(stream, stream.row, stream.q, stream.qd, stream.qdd)


def test_refused_inputs_are_counted_and_change_nothing(tool):
    stream = RobotStream(tool, EstimatorConfig(cutoff_hz=0.0), max_abs_value=10.0)
    names = ["q1", "q2", "q3", "q4"]
    assert stream.take(S, names, [0.1, 0.2, 0.3, 0.4], [1.0, 1.0, 1.0, 1.0]) is None
    row = stream.row.copy()
    bad = [
        (["q1", "q2", "q3"], [0.0] * 3, [], "missing_joint"),
        (names, [0.0] * 3, [], "length_mismatch"),
        (names + ["q1"], [0.0] * 5, [], "duplicate_name"),
        (names, [0.0, float("nan"), 0.0, 0.0], [], "non_finite"),
        (names, [0.0, 11.0, 0.0, 0.0], [], "out_of_range"),
    ]
    for k, (n, positions, velocities, _) in enumerate(bad):
        assert stream.take(S + (k + 1) * MS, n, positions, velocities) is not None
    stream.reject(Rejection(RejectReason.MALFORMED, "not a JointState"))
    assert stream.counter.rejected_by_reason == {reason: 1 for *_, reason in bad} | {
        "malformed": 1}
    assert (stream.counter.last_reason, stream.counter.last_detail) == ("malformed",
                                                                       "not a JointState")
    assert stream.q.tolist() == [0.1, 0.2, 0.3, 0.4]
    assert stream.row.tobytes() == row.tobytes()
    assert stream.estimator.samples_since_reset == 1
    # the estimator did not see the refused inputs: the next valid one continues it
    assert stream.take(S + 100 * MS, names, [0.1, 0.2, 0.3, 0.4], [1.5, 1.0, 1.0, 0.5]) is None
    np.testing.assert_allclose(stream.qdd, [5.0, 0.0, 0.0, -5.0], rtol=1e-12)
    assert stream.estimator.reset_count == 0 and stream.counter.accepted == 2


def test_an_overflowing_estimate_is_non_finite_and_restarts(part):
    # without twists and accelerations in the row, only the estimate itself can overflow
    stream = RobotStream(part, max_abs_value=1e308, need_qd=False, need_qdd=False)
    assert stream.take(S, ["q5", "q6"], [0.0, 0.0], [-1e307, 0.0]) is None
    assert stream.take(S + 1, ["q5", "q6"], [0.0, 0.0], [1e307, 0.0]) is NON_FINITE_ESTIMATE
    expected = Rejection(RejectReason.NON_FINITE, "estimated qd/qdd not finite (values too large)")
    assert expected == NON_FINITE_ESTIMATE
    assert stream.estimator.reset_counts == {"non-finite estimate": 1}
    assert stream.counter.rejected_by_reason == {"non_finite": 1}
    assert stream.take(S + 2, ["q5", "q6"], [0.0, 0.0], [1.0, 0.0]) is None
    assert stream.qdd.tolist() == [0.0, 0.0]  # a first sample after the restart


def _arm_inputs(count=40, bad_at=(15,)):
    """The arm's inputs: a smooth motion, huge velocities (finite, but their kinematics is
    not) at ``bad_at``."""
    inputs = []
    for k in range(count):
        t = k * 0.01
        q = [0.1 + 0.5 * t, -0.2 + t * t, 0.3]
        qd = [0.5, 2 * t, 0.0]
        if k in bad_at:
            qd = [1e200, 0.0, 0.0]
        inputs.append((S + k * 10 * MS, ["q1", "q2", "q3"], q, qd))
    return inputs


def _part_inputs(count=40):
    return [(S + k * 10 * MS + 3 * MS, ["q5", "q6"], [0.3 * k * 0.01, -0.1], [])
            for k in range(count)]


def _run(streams_and_inputs):
    """Feed (stream, input) in the given order; each stream's trace of results."""
    traces = {}
    for stream, (stamp, names, q, qd) in streams_and_inputs:
        rejection = stream.take(stamp, names, q, qd)
        traces.setdefault(id(stream), []).append(
            (rejection, stream.qd.tobytes(), stream.qdd.tobytes(),
             stream.row.tobytes() if rejection is None else None))
    return traces


def test_a_non_finite_result_restarts_only_that_robots_estimator(arm, part):
    tool = arm
    tool_inputs, part_inputs = _arm_inputs(), _part_inputs()
    tool_stream = RobotStream(tool, max_abs_value=1e308)
    part_stream = RobotStream(part)
    interleaved = [x for pair in zip(((tool_stream, i) for i in tool_inputs),
                                     ((part_stream, i) for i in part_inputs), strict=True)
                   for x in pair]
    traces = _run(interleaved)
    tool_trace, part_trace = traces[id(tool_stream)], traces[id(part_stream)]
    assert tool_trace[15][0] is NON_FINITE_RESULT
    assert tool_stream.estimator.reset_counts == {"non-finite result": 1}
    assert part_stream.estimator.reset_count == 0
    assert all(entry[0] is None for entry in part_trace)
    # the tool restarted after the bad input: its next is a first sample, then differences
    assert np.frombuffer(tool_trace[16][2]).tolist() == [0.0] * 3
    assert np.frombuffer(tool_trace[17][2])[1] == pytest.approx(2.0, rel=1e-9)
    # each robot's numbers are those of its own stream alone, in any interleaving
    lone_part = RobotStream(part)
    assert _run([(lone_part, i) for i in part_inputs])[id(lone_part)] == part_trace
    lone_tool = RobotStream(tool, max_abs_value=1e308)
    assert _run([(lone_tool, i) for i in tool_inputs])[id(lone_tool)] == tool_trace
    tool_b, part_b = RobotStream(tool, max_abs_value=1e308), RobotStream(part)
    other_order = [(part_b, i) for i in part_inputs[:20]] + [(tool_b, i) for i in tool_inputs] \
        + [(part_b, i) for i in part_inputs[20:]]
    traces_b = _run(other_order)
    assert traces_b[id(tool_b)] == tool_trace and traces_b[id(part_b)] == part_trace


def test_need_flags_choose_what_the_row_uses_while_the_estimator_always_runs(tool):
    names = ["q1", "q2", "q3", "q4"]
    pose_only = RobotStream(tool, max_abs_value=1e308, need_qd=False, need_qdd=False)
    assert pose_only.take(S, names, [0.1, 0.2, 0.3, 0.4], [1e200, 0.0, 0.0, 0.0]) is None
    _assert_row_is_reference(pose_only, pose_only.row, pose_only.q, None, None)
    assert pose_only.qd[0] == 1e200  # estimated all the same
    no_accel = RobotStream(tool, EstimatorConfig(cutoff_hz=0.0), need_qdd=False)
    no_accel.take(S, names, [0.1, 0.2, 0.3, 0.4], [1.0, 0.0, 0.0, 0.0])
    no_accel.take(S + 10 * MS, names, [0.1, 0.2, 0.3, 0.4], [1.1, 0.0, 0.0, 0.0])
    assert no_accel.qdd[0] == pytest.approx(10.0)
    _assert_row_is_reference(no_accel, no_accel.row, no_accel.q, no_accel.qd, None)


def test_take_gathered_is_take_after_a_gather(tool):
    a, b = RobotStream(tool), RobotStream(tool)
    names = ["q4", "q3", "q2", "q1"]
    for k in range(5):
        positions, velocities = [0.1 * k, 0.2, 0.3, 0.4], ([0.5, 0.1, 0.0, 0.2] if k < 3 else [])
        assert a.take(S + k * MS, names, positions, velocities) is None
        assert b.validator.validate(names, positions, velocities) is None
        assert b.take_gathered(S + k * MS, b.validator.has_velocity) is None
        assert a.row.tobytes() == b.row.tobytes()
    assert a.velocity_source == b.velocity_source == "positions"
    assert a.counter == b.counter


BLOCK_NAMES = ["q2", "q1", "extra", "q3"]


def _block_inputs(count=240, seed=2):
    """240 inputs for the arm (``BLOCK_NAMES``) with every kind of trouble."""
    rng = np.random.default_rng(seed)
    steps = rng.integers(8 * MS, 12 * MS, size=count)
    steps[50] = 0  # repeated stamp
    steps[120] = 900 * MS  # a gap
    stamps = S + np.cumsum(steps)
    positions = rng.normal(size=(count, 4)) * 0.5
    velocities = rng.normal(size=(count, 4))
    has = (np.arange(count) // 30) % 3 != 1  # blocks without velocities: estimated
    positions[[7, 8], 1] = np.nan
    positions[60, 0] = 1.5e308  # out of range
    positions[70, 2] = np.nan  # an ignored joint's value
    velocities[[20, 21, 140], 3] = 1e200  # finite, their kinematics is not (140: unused)
    velocities[[150, 151], 1] = [-1e307, 1e307]  # an overflowing qdd estimate
    return stamps, positions, velocities, has


@pytest.mark.parametrize(("need_qd", "need_qdd"), [(True, True), (False, False)])
def test_a_block_gives_what_the_inputs_one_by_one_give(arm, need_qd, need_qdd):
    names = BLOCK_NAMES
    stamps, positions, velocities, has = _block_inputs()
    kwargs = {"max_abs_value": 1e308, "need_qd": need_qd, "need_qdd": need_qdd}
    single = RobotStream(arm, **kwargs)
    expected = []
    for k in range(len(stamps)):
        rejection = single.take(int(stamps[k]), names, positions[k],
                                velocities[k] if has[k] else [])
        expected.append((rejection, single.q.copy(), single.qd.copy(), single.qdd.copy(),
                         single.row.copy()))
    reasons = {r.detail.split(" ")[0] for r, *_ in expected if r is not None}
    if need_qd:  # the huge velocities' rows overflow: restarts, and no estimate overflows
        assert reasons == {"non-finite", "joint", "kinematics"}
        assert single.estimator.reset_counts["non-finite result"] == 4  # 20, 21, 150, 151
    else:  # only the estimates can overflow
        assert reasons == {"non-finite", "joint", "estimated"}
        assert single.estimator.reset_counts["non-finite estimate"] == 1
    assert {"repeated stamp", "gap", "velocity source changed"} <= set(
        single.estimator.reset_counts)
    for cuts in ([0, 240], [0, 21, 140, 151, 240]):  # one block, and blocks cut at refusals
        stream = RobotStream(arm, **kwargs)
        for a, b in itertools.pairwise(cuts):
            block = stream.take_block(stamps[a:b], names, positions[a:b], velocities[a:b],
                                      has[a:b])
            for k in range(b - a):
                rejection, q, qd, qdd, row = expected[a + k]
                assert block.accepted[k] == (rejection is None)
                if rejection is None:
                    assert block.q[k].tobytes() == q.tobytes()
                    assert block.qd[k].tobytes() == qd.tobytes()
                    assert block.qdd[k].tobytes() == qdd.tobytes()
                    np.testing.assert_allclose(block.rows[k], row, rtol=1e-12,
                                               atol=1e-13 * np.abs(row).max())
            assert block.rejections == [(k - a, r) for k, (r, *_) in enumerate(expected)
                                        if r is not None and a <= k < b]
        assert stream.counter == single.counter
        assert stream.estimator.reset_counts == single.estimator.reset_counts
        assert stream.estimator.last_reset_cause == single.estimator.last_reset_cause
        assert stream.q.tobytes() == single.q.tobytes()
        assert stream.qdd.tobytes() == single.qdd.tobytes()
        assert (stream.stamp_ns, stream.velocity_source) == (single.stamp_ns,
                                                             single.velocity_source)
        np.testing.assert_allclose(stream.row, single.row, rtol=1e-12,
                                   atol=1e-13 * np.abs(single.row).max())


def test_the_reference_method_fills_the_same_rows(tool):
    fast, reference = RobotStream(tool), RobotStream(tool, method="reference")
    assert reference.layout == fast.layout
    for k in range(4):
        args = (S + k * 10 * MS, ["q1", "q2", "q3", "q4"], [0.3 * k, -0.2, 0.1, 0.05 * k], [])
        assert fast.take(*args) is None and reference.take(*args) is None
        np.testing.assert_allclose(reference.row, fast.row, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="method"):
        RobotStream(tool, method="auto")


def test_new_settings_restart_the_estimator_once(tool):
    stream = RobotStream(tool, losses_from_stamps=True)
    stream.take(S, ["q1", "q2", "q3", "q4"], [0.0] * 4, [])
    stream.config = EstimatorConfig()  # the same settings: nothing happens
    assert stream.estimator.reset_count == 0
    stream.config = EstimatorConfig(max_gap_s=2.0)
    assert stream.estimator.reset_counts == {ResetCause.PARAMETERS_CHANGED.value: 1}
    assert stream.estimator.samples_since_reset == 0
    assert stream.stamps.stamp_gaps.max_gap_ns == 2e9
    stream.max_abs_value = 3.0
    assert stream.validator.max_abs_value == 3.0
    assert stream.take(S + MS, ["q1", "q2", "q3", "q4"], [4.0, 0, 0, 0], []).reason == \
        RejectReason.OUT_OF_RANGE


_NO_NUMBA_SCRIPT = """
import json, sys
import numpy as np
from coop_kinematics import load_robot
from coop_kinematics.streams import RobotStream
from coop_kinematics.jit import numba_enabled
inputs = json.loads(sys.stdin.read())
stream = RobotStream(load_robot("3r"), max_abs_value=1e308)
out = []
for stamp, names, positions, velocities in inputs:
    rejection = stream.take(stamp, names, positions, velocities)
    out.append([None if rejection is None else rejection.detail, stream.qd.tobytes().hex(),
                stream.qdd.tobytes().hex(), stream.row.tolist()])
print(json.dumps({"numba": numba_enabled(), "out": out}))
"""


@pytest.mark.skipif(not numba_enabled(), reason="numba not in use: one mode only")
def test_without_numba_the_numbers_are_the_same(arm):
    stamps, positions, velocities, has = _block_inputs()
    positions[np.isnan(positions)] = 1e300  # JSON has no NaN: out of range instead
    inputs = [[int(stamps[k]), BLOCK_NAMES, positions[k].tolist(),
               velocities[k].tolist() if has[k] else []] for k in range(len(stamps))]
    env = dict(os.environ, COOP_KINEMATICS_NO_NUMBA="1")
    result = subprocess.run([sys.executable, "-c", _NO_NUMBA_SCRIPT], input=json.dumps(inputs),
                            capture_output=True, text=True, env=env, cwd=REPO, check=True)
    plain = json.loads(result.stdout)
    assert plain["numba"] is False
    stream = RobotStream(arm, max_abs_value=1e308)
    for (stamp, names, q, qd), (detail, qd_hex, qdd_hex, row) in zip(inputs, plain["out"],
                                                                     strict=True):
        rejection = stream.take(stamp, names, q, qd)
        assert (None if rejection is None else rejection.detail) == detail
        assert stream.qd.tobytes().hex() == qd_hex  # the estimator: the same bits
        assert stream.qdd.tobytes().hex() == qdd_hex
        if detail is None:  # the generated kinematics: the same to rounding
            scale = np.abs(stream.row).max()
            np.testing.assert_allclose(stream.row, row, rtol=1e-12, atol=1e-13 * scale)


def _is_ros(module: str) -> bool:
    top = module.split(".")[0]
    return top in ("rclpy", "rosidl_runtime_py", "rosidl_parser", "rosbag2_py") \
        or top.endswith("_msgs") or top.endswith("_interfaces")


def test_streams_import_nothing_of_ros():
    for path in sorted((REPO / "coop_kinematics" / "streams").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            assert not any(_is_ros(name) for name in names), f"{path.name} imports {names}"
    script = ("import sys, coop_kinematics.streams; "
              "print('\\n'.join(sorted(m for m in sys.modules)))")
    loaded = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            cwd=REPO, check=True).stdout.split()
    assert "coop_kinematics.streams.robot_stream" in loaded
    assert [m for m in loaded if _is_ros(m)] == []
