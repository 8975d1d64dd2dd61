"""streams.estimator: what is estimated, every restart cause, and one step for every call.

The estimator's documented rules with exact values (constant accelerations are recovered
exactly, the filter follows its formula step by step), each restart cause with its count
and text, per-sample and chunk calls giving the same numbers to the bit, and the compiled
kernels giving the bits of their own Python source.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from coop_kinematics.jit import numba_enabled
from coop_kinematics.streams import kernels
from coop_kinematics.streams.estimator import DerivativeEstimator, EstimatorConfig, ResetCause

S = 1_000_000_000
MS = 1_000_000
Q0 = np.array([0.1, -0.2, 0.3])
V0 = np.array([0.5, 0.0, -1.0])
A = np.array([2.0, -1.5, 0.25])


def _constant_acceleration(t: float) -> tuple[np.ndarray, np.ndarray]:
    return Q0 + V0 * t + 0.5 * A * t * t, V0 + A * t


@pytest.mark.parametrize("cutoff_hz", [0.0, 5.0, 50.0])
def test_constant_acceleration_is_exact_from_the_first_difference_on(cutoff_hz):
    estimator = DerivativeEstimator(3, EstimatorConfig(cutoff_hz=cutoff_hz))
    stamps = 10 * S + np.cumsum(np.r_[0, np.full(60, 10 * MS)])
    stamps[30:] += 3 * MS  # one uneven step: the difference quotient stays exact
    for k, stamp in enumerate(stamps):
        q, qd = _constant_acceleration((stamp - stamps[0]) * 1e-9)
        assert estimator.update(int(stamp), q, qd)
        np.testing.assert_array_equal(estimator.qd, qd)  # taken from the sample
        if k == 0:
            np.testing.assert_array_equal(estimator.qdd, np.zeros(3))
        else:  # the filter starts at the first difference, which is already exact
            np.testing.assert_allclose(estimator.qdd, A, rtol=1e-9, atol=1e-12)
    assert estimator.samples_since_reset == 61
    assert estimator.reset_count == 0


def test_velocities_from_positions_two_then_three_point_differences():
    estimator = DerivativeEstimator(3, EstimatorConfig(cutoff_hz=0.0))
    offsets_ms = [0, 10, 20, 35, 45, 55, 70]  # non-uniform steps
    previous = None
    for k, ms in enumerate(offsets_ms):
        t = ms * 1e-3
        q, qd = _constant_acceleration(t)
        assert estimator.update(S + ms * MS, q, None)
        if k == 0:
            np.testing.assert_array_equal(estimator.qd, np.zeros(3))
        elif k == 1:  # two-point difference: the velocity at the midpoint
            midpoint = _constant_acceleration(0.5 * t)[1]
            np.testing.assert_allclose(estimator.qd, midpoint, rtol=1e-9)
        else:  # the quadratic through three samples: exact
            np.testing.assert_allclose(estimator.qd, qd, rtol=1e-9, atol=1e-12)
        if k >= 3:  # the differences of exact velocities: exact, unfiltered
            np.testing.assert_allclose(estimator.qdd, A, rtol=1e-6)
        if k == 2:  # (exact qd_2 - midpoint qd_1) / dt
            dt = (offsets_ms[2] - offsets_ms[1]) * 1e-3
            np.testing.assert_allclose(estimator.qdd, (qd - previous) / dt, rtol=1e-9)
        previous = estimator.qd.copy()


def test_low_pass_filter_follows_its_formula_on_uneven_steps():
    cutoff = 10.0
    estimator = DerivativeEstimator(1, EstimatorConfig(cutoff_hz=cutoff))
    steps_s = [0.01, 0.01, 0.02, 0.005]
    slopes = [1.0, 3.0, -2.0, 4.0]  # the velocity's slope over each step
    stamp, velocity = S, 0.0
    estimator.update(stamp, np.zeros(1), np.array([velocity]))
    expected = 0.0
    for k, (dt, slope) in enumerate(zip(steps_s, slopes, strict=True)):
        stamp += round(dt * S)
        velocity += slope * dt
        estimator.update(stamp, np.zeros(1), np.array([velocity]))
        if k == 0:
            expected = slope  # the filter starts at the first difference
        else:
            alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
            expected = expected + alpha * (slope - expected)
        assert estimator.qdd[0] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_zero_mode_gives_zero_accelerations():
    estimator = DerivativeEstimator(1, EstimatorConfig(acceleration_mode="zero"))
    for k in range(5):
        estimator.update(S + k * 10 * MS, np.zeros(1), np.array([k * 1.0]))
        assert estimator.qdd[0] == 0.0
        assert estimator.qd[0] == k * 1.0


@pytest.mark.parametrize(
    ("third_stamp", "key", "text"),
    [
        (S, "repeated stamp", "repeated stamp"),
        (S - 1, "backwards stamp", "backwards stamp"),
        (3 * S, "gap", "gap of 2.000 s"),
        (S + 500 * MS + 1, "gap", "gap of 0.500 s"),  # 1 ns beyond max_gap_s
    ],
)
def test_stamp_restarts_count_their_cause_and_start_over(third_stamp, key, text):
    estimator = DerivativeEstimator(1, EstimatorConfig(max_gap_s=0.5, cutoff_hz=0.0))
    estimator.update(S - 10 * MS, np.zeros(1), np.array([0.0]))
    estimator.update(S, np.zeros(1), np.array([0.01]))  # qdd = 1
    assert estimator.qdd[0] == pytest.approx(1.0)
    estimator.update(third_stamp, np.zeros(1), np.array([5.0]))
    assert estimator.qdd[0] == 0.0  # a first sample
    assert estimator.samples_since_reset == 1
    assert (estimator.reset_count, estimator.reset_counts) == (1, {key: 1})
    assert estimator.last_reset_cause == text
    estimator.update(third_stamp + 10 * MS, np.zeros(1), np.array([5.02]))
    assert estimator.qdd[0] == pytest.approx(2.0, rel=1e-9)  # the first difference


def test_a_step_of_exactly_max_gap_does_not_restart():
    estimator = DerivativeEstimator(1, EstimatorConfig(max_gap_s=0.5))
    estimator.update(S, np.zeros(1), np.array([0.0]))
    estimator.update(S + 500 * MS, np.zeros(1), np.array([1.0]))
    assert estimator.reset_count == 0
    assert estimator.qdd[0] == pytest.approx(2.0)


def test_switching_velocity_source_restarts_both_ways():
    estimator = DerivativeEstimator(1)
    estimator.update(S, np.zeros(1), np.array([1.0]))
    estimator.update(S + 10 * MS, np.array([0.01]), None)
    assert estimator.last_reset_cause == "velocity source changed"
    assert (estimator.qd[0], estimator.qdd[0]) == (0.0, 0.0)
    estimator.update(S + 20 * MS, np.array([0.02]), None)
    assert estimator.qd[0] == pytest.approx(1.0)  # two-point difference after the restart
    estimator.update(S + 30 * MS, np.array([0.03]), np.array([1.0]))
    assert estimator.reset_counts == {"velocity source changed": 2}
    assert estimator.samples_since_reset == 1


def test_an_overflowing_estimate_returns_false_and_restarts_after_the_sample():
    estimator = DerivativeEstimator(2, EstimatorConfig(cutoff_hz=0.0))
    assert estimator.update(S, np.zeros(2), np.array([-1e308, 0.0]))
    assert not estimator.update(S + 1, np.zeros(2), np.array([1e308, 0.0]))  # qdd = inf
    assert estimator.reset_counts == {"non-finite estimate": 1}
    assert estimator.last_reset_cause == "non-finite estimate"
    assert estimator.samples_since_reset == 0  # the next sample is a first one
    assert estimator.update(S + 2, np.zeros(2), np.array([1.0, 0.0]))
    assert estimator.qdd.tolist() == [0.0, 0.0]
    assert estimator.reset_count == 1  # the restart after the overflow is not a stamp restart


def test_finite_estimates_whose_sum_overflows_are_finite():
    estimator = DerivativeEstimator(2)
    assert estimator.update(S, np.zeros(2), np.array([1e308, 1e308]))
    assert estimator.qd.tolist() == [1e308, 1e308]
    assert estimator.reset_count == 0


def test_reset_by_the_caller_is_counted_only_with_a_cause():
    estimator = DerivativeEstimator(1)
    estimator.update(S, np.zeros(1), np.array([0.0]))
    estimator.reset()
    assert (estimator.samples_since_reset, estimator.reset_count) == (0, 0)
    estimator.update(S + MS, np.zeros(1), np.array([0.0]))
    estimator.reset(ResetCause.NON_FINITE_RESULT)
    estimator.reset(ResetCause.PARAMETERS_CHANGED)
    assert estimator.reset_counts == {"non-finite result": 1, "parameters changed": 1}
    assert estimator.last_reset_cause == "parameters changed"
    assert estimator.reset_count == 2


@pytest.mark.parametrize(
    "kwargs",
    [{"acceleration_mode": "fast"}, {"cutoff_hz": -1.0}, {"cutoff_hz": math.nan},
     {"max_gap_s": 0.0}, {"max_gap_s": math.inf}],
)
def test_invalid_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        EstimatorConfig(**kwargs)


def _awkward_sequence(seed: int, count: int = 300, n: int = 4):
    """Stamps, positions and velocities (None rows: from positions) hitting every restart."""
    rng = np.random.default_rng(seed)
    steps = rng.integers(800_000, 1_200_000, size=count)
    steps[[40, 90]] = 0  # repeated stamps
    steps[130] = -5_000  # backwards
    steps[170] = 900 * MS  # a gap beyond max_gap
    stamps = S + np.cumsum(steps)
    positions = rng.normal(size=(count, n))
    positions[150, 2] = 1e306  # overflowing differences in a block without velocities
    velocities = [rng.normal(size=n) if (k // 25) % 2 else None for k in range(count)]
    velocities[220] = np.array([1e308, -1e308, 0.0, 0.0])  # overflow of qdd with velocities
    return stamps, positions, velocities


def _per_sample(config, stamps, positions, velocities):
    estimator = DerivativeEstimator(positions.shape[1], config)
    results = []
    for stamp, q, qd in zip(stamps, positions, velocities, strict=True):
        finite = estimator.update(int(stamp), q, qd)
        results.append((finite, estimator.qd.copy(), estimator.qdd.copy()))
    return estimator, results


def _as_chunk_inputs(positions, velocities):
    has = np.array([v is not None for v in velocities])
    qd = np.array([v if v is not None else np.zeros(positions.shape[1]) for v in velocities])
    return qd, has


@pytest.mark.parametrize("config", [EstimatorConfig(), EstimatorConfig(cutoff_hz=0.0),
                                    EstimatorConfig(acceleration_mode="zero")])
def test_chunk_calls_give_the_per_sample_numbers_to_the_bit(config):
    stamps, positions, velocities = _awkward_sequence(3)
    single, results = _per_sample(config, stamps, positions, velocities)
    assert set(single.reset_counts) == {"repeated stamp", "backwards stamp", "gap",
                                        "velocity source changed", "non-finite estimate"}
    qd_in, has = _as_chunk_inputs(positions, velocities)
    whole = DerivativeEstimator(positions.shape[1], config)
    chunk = whole.update_chunk(stamps, positions, qd_in, has)
    pieces = DerivativeEstimator(positions.shape[1], config)
    cuts = [0, 1, 41, 42, 151, 171, 172, 300]  # splits right at restarts and overflows
    parts = [pieces.update_chunk(stamps[a:b], positions[a:b], qd_in[a:b], has[a:b])
             for a, b in itertools.pairwise(cuts)]
    for estimator, qd, qdd, finite in (
        (whole, chunk.qd, chunk.qdd, chunk.finite),
        (pieces, np.vstack([p.qd for p in parts]), np.vstack([p.qdd for p in parts]),
         np.concatenate([p.finite for p in parts])),
    ):
        assert finite.tolist() == [r[0] for r in results]
        assert qd.tobytes() == np.array([r[1] for r in results]).tobytes()
        assert qdd.tobytes() == np.array([r[2] for r in results]).tobytes()
        assert estimator.reset_counts == single.reset_counts
        assert estimator.reset_count == single.reset_count
        assert estimator.last_reset_cause == single.last_reset_cause
        assert estimator.samples_since_reset == single.samples_since_reset
        assert estimator.qdd.tobytes() == single.qdd.tobytes()


def test_a_chunk_writes_into_the_arrays_it_is_given():
    estimator = DerivativeEstimator(1, EstimatorConfig(cutoff_hz=0.0))
    qd, qdd = np.full((3, 1), np.nan), np.full((3, 1), np.nan)
    chunk = estimator.update_chunk([0, 10 * MS, 20 * MS], np.zeros((3, 1)),
                                   [[0.0], [0.02], [0.04]], out=(qd, qdd))
    assert chunk.qd is qd and chunk.qdd is qdd
    np.testing.assert_allclose(qdd[:, 0], [0.0, 2.0, 2.0], rtol=1e-12)
    with pytest.raises(ValueError, match="out must be"):
        estimator.update_chunk([30 * MS], np.zeros((1, 1)), out=(np.zeros((2, 1)), qdd[:1]))


def test_chunk_gap_texts_are_those_of_single_updates():
    config = EstimatorConfig(max_gap_s=0.5)
    stamps = np.array([S, S + 700 * MS, S + 710 * MS, S + 2 * S])
    positions = np.zeros((4, 1))
    texts = []
    single = DerivativeEstimator(1, config)
    for stamp in stamps:
        single.update(int(stamp), np.zeros(1), None)
        texts.append(single.last_reset_cause)
    assert texts == ["", "gap of 0.700 s", "gap of 0.700 s", "gap of 1.290 s"]
    chunked = DerivativeEstimator(1, config)
    chunked.update_chunk(stamps[:1], positions[:1])
    chunked.update_chunk(stamps[1:2], positions[1:2])  # the gap spans two chunks
    assert chunked.last_reset_cause == "gap of 0.700 s"
    chunked.update_chunk(stamps[2:], positions[2:])
    assert chunked.last_reset_cause == "gap of 1.290 s"
    assert chunked.reset_counts == single.reset_counts == {"gap": 2}


def test_snapshot_and_restore_give_back_the_memory():
    stamps, positions, velocities = _awkward_sequence(5)
    qd_in, has = _as_chunk_inputs(positions, velocities)
    estimator = DerivativeEstimator(4)
    estimator.update_chunk(stamps[:100], positions[:100], qd_in[:100], has[:100])
    snapshot = estimator.snapshot()
    counts_at_100 = (dict(estimator.reset_counts), estimator.reset_count)
    first = estimator.update_chunk(stamps[100:], positions[100:], qd_in[100:], has[100:])
    counts_at_end = (dict(estimator.reset_counts), estimator.reset_count,
                     estimator.last_reset_cause)
    assert counts_at_end[1] > counts_at_100[1]
    estimator.restore(snapshot)
    assert (estimator.reset_counts, estimator.reset_count) == counts_at_100
    again = estimator.update_chunk(stamps[100:], positions[100:], qd_in[100:], has[100:])
    assert first.qdd.tobytes() == again.qdd.tobytes()
    assert (estimator.reset_counts, estimator.reset_count,
            estimator.last_reset_cause) == counts_at_end


def _kernel_run(step, stamps, positions, velocities, params):
    n = positions.shape[1]
    state = np.zeros(6, dtype=np.int64)
    state[kernels.STATE_HAD_VELOCITY] = -1
    work = np.zeros((6, n))
    trace = []
    for stamp, q, qd in zip(stamps, positions, velocities, strict=True):
        has = qd is not None
        code = step(int(stamp), q, qd if has else np.zeros(n), has, params, state, work)
        trace.append((int(code), work.tobytes(), state.tobytes()))
    return trace


@pytest.mark.skipif(not numba_enabled(), reason="numba not in use: one mode only")
@pytest.mark.parametrize("params", [[0.0, 20.0, 5e8], [0.0, 0.0, 5e8], [1.0, 20.0, 5e8]])
def test_compiled_kernels_give_the_bits_of_their_python_source(params):
    stamps, positions, velocities = _awkward_sequence(11)
    params = np.array(params)

    def plain(*args):
        with np.errstate(all="ignore"):
            return kernels.estimate_step.py_func(*args)

    compiled = _kernel_run(kernels.estimate_step, stamps, positions, velocities, params)
    python = _kernel_run(plain, stamps, positions, velocities, params)
    codes = {code for code, _, _ in compiled}
    assert {kernels.RESET_REPEATED_STAMP, kernels.RESET_BACKWARDS_STAMP, kernels.RESET_GAP,
            kernels.RESET_VELOCITY_SOURCE} <= {c & kernels.RESET_MASK for c in codes}
    assert any(c & kernels.NON_FINITE for c in codes)
    assert compiled == python
    # the compiled chunk loop equals the Python step row by row (what it runs without numba)
    qd_in, has = _as_chunk_inputs(positions, velocities)
    state = np.zeros(6, dtype=np.int64)
    state[kernels.STATE_HAD_VELOCITY] = -1
    work = np.zeros((6, positions.shape[1]))
    qd_out, qdd_out = np.zeros_like(positions), np.zeros_like(positions)
    codes_out = np.zeros(len(stamps), dtype=np.int64)
    kernels.estimate_chunk(stamps, positions, qd_in, has, params, state, work, qd_out, qdd_out,
                           codes_out)
    assert codes_out.tolist() == [code for code, _, _ in python]
    python_work = [np.frombuffer(w).reshape(6, -1) for _, w, _ in python]
    assert qd_out.tobytes() == np.array([w[kernels.WORK_QD] for w in python_work]).tobytes()
    assert qdd_out.tobytes() == np.array([w[kernels.WORK_QDD] for w in python_work]).tobytes()


@pytest.mark.skipif(not numba_enabled(), reason="numba not in use: one mode only")
def test_finite_kernels_compiled_equal_python():
    for values in (np.ones(5), np.array([1.0, np.nan]), np.array([np.inf]),
                   np.array([1e308, 1e308]), np.array([1e308, -np.inf])):
        with np.errstate(all="ignore"):
            expected = kernels.all_finite.py_func(values)
        assert kernels.all_finite(values) == expected == kernels._all_finite_numpy(values)
        assert expected == bool(np.isfinite(values).all())
    rows = np.ones((6, 3))
    assert kernels.first_non_finite_row(rows) == kernels._first_non_finite_row_numpy(rows) == -1
    rows[4, 1], rows[2, 0] = np.nan, np.inf
    assert kernels.first_non_finite_row(rows) == kernels._first_non_finite_row_numpy(rows) == 2
    assert kernels.first_non_finite_row(np.zeros((0, 3))) == -1
