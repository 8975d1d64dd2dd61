"""JointStateAdapter / DerivativeEstimator without DDS: validation, matching, estimation."""

import math

import numpy as np
import pytest

from coop_kinematics.ros.joint_input import (
    DerivativeEstimator,
    EstimatorConfig,
    JointStateAdapter,
    RejectReason,
)
from coop_kinematics.testing import joint_state

NAMES = ("q1", "q2", "q3")
S = 1_000_000_000


def test_matches_by_name_in_any_order_and_ignores_extras():
    adapter = JointStateAdapter(NAMES)
    msg = joint_state(
        ["extra", "q3", "q1", "q2"], [9.0, 0.3, 0.1, 0.2], [8.0, -3.0, -1.0, -2.0], stamp_ns=S
    )
    assert adapter.update(msg, S) is None
    np.testing.assert_array_equal(adapter.q, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(adapter.qd, [-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(adapter.qdd, [0.0, 0.0, 0.0])  # first sample after reset
    assert adapter.velocity_source == "message"


@pytest.mark.parametrize(
    ("names", "positions", "velocities", "reason", "detail"),
    [
        (["q1", "q2"], [0.0, 0.0], [], RejectReason.MISSING_JOINT, "joint(s) 'q3' missing"),
        (["q1", "q2", "q3"], [0.0, 0.0], [], RejectReason.LENGTH_MISMATCH, "3 names, 2 positions"),
        (
            ["q1", "q2", "q3"],
            [0.0, 0.0, 0.0],
            [1.0],
            RejectReason.LENGTH_MISMATCH,
            "3 names, 3 positions, 1 velocities",
        ),
        (["q1", "q2", "q3"], [], [], RejectReason.LENGTH_MISMATCH, "3 names, 0 positions"),
        (
            ["q1", "q2", "q3", "q2"],
            [0.0] * 4,
            [],
            RejectReason.DUPLICATE_NAME,
            "joint name 'q2' repeated",
        ),
        (
            ["q1", "q2", "q3"],
            [0.0, math.nan, 0.0],
            [],
            RejectReason.NON_FINITE,
            "non-finite value for joint(s) 'q2'",
        ),
        (
            ["q1", "q2", "q3"],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -math.inf],
            RejectReason.NON_FINITE,
            "non-finite value for joint(s) 'q3'",
        ),
        ([], [], [], RejectReason.MISSING_JOINT, "joint(s) 'q1', 'q2', 'q3' missing"),
        (
            ["q1", "q2", "q3"],
            [0.0, -1.5e6, 0.0],
            [],
            RejectReason.OUT_OF_RANGE,
            "joint 'q2' position -1.5e+06 beyond max_abs_joint_value 1e+06",
        ),
        (
            ["q1", "q2", "q3"],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1e300],
            RejectReason.OUT_OF_RANGE,
            "joint 'q3' velocity 1e+300 beyond max_abs_joint_value 1e+06",
        ),
        (  # NaN is named as such even next to an out-of-range value
            ["q1", "q2", "q3"],
            [2e6, 0.0, 0.0],
            [0.0, math.nan, 0.0],
            RejectReason.NON_FINITE,
            "non-finite value for joint(s) 'q2'",
        ),
    ],
)
def test_each_bad_input_class_is_rejected_with_reason_and_changes_nothing(
    names, positions, velocities, reason, detail
):
    adapter = JointStateAdapter(NAMES)
    good = joint_state(NAMES, [0.1, 0.2, 0.3], [1.0, 1.0, 1.0], stamp_ns=S)
    assert adapter.update(good, S) is None
    rejection = adapter.update(joint_state(names, positions, velocities), 2 * S)
    assert rejection is not None
    assert rejection.reason is reason
    assert rejection.detail == detail
    np.testing.assert_array_equal(adapter.q, [0.1, 0.2, 0.3])
    # the estimator did not see the rejected message: the next valid one continues it
    later = joint_state(NAMES, [0.1, 0.2, 0.3], [1.5, 1.0, 0.5], stamp_ns=S + S // 10)
    assert adapter.update(later, S + S // 10) is None
    np.testing.assert_allclose(adapter.qdd, [5.0, 0.0, -5.0], rtol=1e-12)
    assert adapter.estimator.reset_count == 0


def test_non_finite_values_of_ignored_joints_are_not_looked_at():
    adapter = JointStateAdapter(NAMES)
    msg = joint_state(["q1", "q2", "q3", "other"], [0.1, 0.2, 0.3, math.nan], stamp_ns=S)
    assert adapter.update(msg, S) is None


def _constant_acceleration(t, q0, v0, a):
    return q0 + v0 * t + 0.5 * a * t * t, v0 + a * t


@pytest.mark.parametrize("cutoff_hz", [0.0, 5.0, 50.0])
def test_constant_acceleration_is_recovered_from_velocities(cutoff_hz):
    config = EstimatorConfig(cutoff_hz=cutoff_hz)
    estimator = DerivativeEstimator(3, config)
    q0, v0, a = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.0, -1.0]), np.array([2.0, -1.5, 0.25])
    stamps = 10 * S + np.cumsum(np.r_[0, np.full(200, 10_000_000)])  # 100 Hz
    stamps[50:] += 3_000_000  # one uneven step: the difference quotient stays exact
    for k, stamp in enumerate(stamps):
        t = (stamp - stamps[0]) * 1e-9
        q, qd = _constant_acceleration(t, q0, v0, a)
        estimator.update(int(stamp), q, qd)
        if k == 0:
            np.testing.assert_array_equal(estimator.qdd, np.zeros(3))
        elif k == 1:
            np.testing.assert_allclose(estimator.qdd, a, rtol=1e-9)  # starts at the difference
    np.testing.assert_allclose(estimator.qdd, a, rtol=1e-9)


def test_low_pass_filter_step_response_follows_the_documented_formula():
    cutoff = 10.0
    estimator = DerivativeEstimator(1, EstimatorConfig(cutoff_hz=cutoff))
    dt = 0.01
    alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
    # velocity ramps with slope 1 for two samples (qdd estimate 1), then slope 3
    velocities = [0.0, 1.0 * dt, 1.0 * dt + 3.0 * dt, 1.0 * dt + 6.0 * dt]
    expected = [0.0, 1.0, 1.0 + alpha * (3.0 - 1.0)]
    expected.append(expected[-1] + alpha * (3.0 - expected[-1]))
    for k, v in enumerate(velocities):
        estimator.update(S + round(k * dt * S), np.zeros(1), np.array([v]))
        assert estimator.qdd[0] == pytest.approx(expected[k], rel=1e-9, abs=1e-12)


def test_velocity_and_acceleration_from_positions_are_exact_for_constant_acceleration():
    adapter = JointStateAdapter(NAMES)
    q0, v0, a = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.0, -1.0]), np.array([2.0, -1.5, 0.25])
    steps = [0, 10, 20, 35, 45, 55, 65, 75, 85, 95, 105, 115, 125, 135, 145, 155, 165, 175]
    for k, ms in enumerate(steps):
        t = ms * 1e-3
        q, qd = _constant_acceleration(t, q0, v0, a)
        assert adapter.update(joint_state(NAMES, q), S + ms * 1_000_000) is None
        assert adapter.velocity_source == "positions"
        if k == 0:
            np.testing.assert_array_equal(adapter.qd, np.zeros(3))
        if k >= 2:  # three-point difference on non-uniform steps: exact
            np.testing.assert_allclose(adapter.qd, qd, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(adapter.qdd, a, rtol=1e-6)


@pytest.mark.parametrize(
    ("second_stamp", "cause"),
    [(S, "repeated stamp"), (S - 1, "backwards stamp"), (S + 2 * S, "gap of 2.000 s")],
)
def test_repeated_backwards_and_gapped_stamps_reset_instead_of_spiking(second_stamp, cause):
    estimator = DerivativeEstimator(1, EstimatorConfig(max_gap_s=0.5))
    estimator.update(S - 10_000_000, np.zeros(1), np.array([0.0]))
    estimator.update(S, np.zeros(1), np.array([0.01]))  # qdd = 1
    assert estimator.qdd[0] == pytest.approx(1.0)
    estimator.update(second_stamp, np.zeros(1), np.array([5.0]))
    assert estimator.qdd[0] == 0.0
    assert estimator.samples_since_reset == 1
    assert estimator.reset_count == 1
    assert estimator.last_reset_cause == cause
    estimator.update(second_stamp + 10_000_000, np.zeros(1), np.array([5.02]))
    assert estimator.qdd[0] == pytest.approx(2.0, rel=1e-9)


def test_switching_velocity_source_resets_the_estimator():
    adapter = JointStateAdapter(("a",))
    assert adapter.update(joint_state(["a"], [0.0], [1.0]), S) is None
    assert adapter.update(joint_state(["a"], [0.01]), S + 10_000_000) is None
    assert adapter.estimator.last_reset_cause == "velocity source changed"
    assert adapter.qd[0] == 0.0 and adapter.qdd[0] == 0.0


def test_zero_mode_gives_zero_acceleration():
    estimator = DerivativeEstimator(1, EstimatorConfig(acceleration_mode="zero"))
    for k in range(5):
        estimator.update(S + k * 10_000_000, np.zeros(1), np.array([k * 1.0]))
        assert estimator.qdd[0] == 0.0


def test_max_abs_value_bounds_positions_and_velocities_inclusively():
    adapter = JointStateAdapter(("a", "b"), max_abs_value=2.0)
    assert adapter.update(joint_state(["a", "b"], [2.0, -2.0], [-2.0, 2.0]), S) is None
    rejection = adapter.update(joint_state(["a", "b"], [2.0, 0.0], [0.0, -2.0000001]), S + 1)
    assert rejection.reason is RejectReason.OUT_OF_RANGE
    assert rejection.detail == "joint 'b' velocity -2 beyond max_abs_joint_value 2"
    assert adapter.estimator.samples_since_reset == 1  # the refused message changed nothing
    # three values of 1.9: the sum of squares (10.83) exceeds 2^2, each value does not
    adapter = JointStateAdapter(("a", "b", "c"), max_abs_value=2.0)
    assert adapter.update(joint_state(["a", "b", "c"], [1.9, -1.9, 1.9]), S) is None
    adapter = JointStateAdapter(("a", "b", "c"))
    adapter.max_abs_value = 1e308  # up to the float range: squares overflow, values do not
    assert adapter.update(joint_state(["a", "b", "c"], [1e300, 0.0, 0.0], [0.0] * 3), S) is None
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            adapter.max_abs_value = bad


def test_finite_estimates_whose_sum_overflows_are_not_non_finite():
    adapter = JointStateAdapter(("a", "b"), max_abs_value=1e308)
    assert adapter.update(joint_state(["a", "b"], [0.0, 0.0], [1e308, 1e308]), S) is None
    assert adapter.qd.tolist() == [1e308, 1e308]


def test_overflowing_estimates_are_rejected_and_reset():
    adapter = JointStateAdapter(("a",), max_abs_value=1e308)
    assert adapter.update(joint_state(["a"], [0.0], [-1e308]), S) is None
    rejection = adapter.update(joint_state(["a"], [0.0], [1e308]), S + 1)
    assert rejection.reason is RejectReason.NON_FINITE
    assert adapter.estimator.last_reset_cause == "non-finite estimate"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"acceleration_mode": "fast"},
        {"cutoff_hz": -1.0},
        {"max_gap_s": 0.0},
        {"cutoff_hz": math.nan},
    ],
)
def test_invalid_estimator_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        EstimatorConfig(**kwargs)
