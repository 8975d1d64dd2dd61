"""The compiled batch loop and batch outputs written in place (``out=``).

- numba batch == reference sweep to 1e-12 on the real arms and mixed R/T chains, for batch
  sizes around the loop's block, and for angles of any size;
- its vectorised sin/cos (coop_kinematics.kinematics.numba_support) agrees with the C
  library to a few units in the last place, and its constants are what they say;
- ``out=`` gives the same numbers as a fresh call, returns the buffer it was given, and
  refuses a buffer of the wrong shape, type, layout, frame or one overlapping the inputs.

No timing here: bench/run.py measures speed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from kinematics_cases import builtin, random_chain, random_states
from pinocchio_reference import example_robot_chain, example_robot_urdf

from coop_kinematics import KinematicStateBatch, Robot, jit, load_robot
from coop_kinematics.kinematics import cache, emit, trace
from coop_kinematics.kinematics.evaluator import evaluator_for
from coop_kinematics.kinematics.reference import frame_kinematics_batch
from coop_kinematics.kinematics.state import KINEMATIC_FIELDS

TOLERANCE = 1e-12
HAVE_NUMBA = jit.numba_installed()
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
BACKENDS = [
    pytest.param(False, id="python"),
    pytest.param(True, id="numba", marks=needs_numba),
]


def _robot(name: str) -> Robot:
    if name.startswith("random"):
        n = int(name[len("random"):])
        return random_chain(np.random.default_rng(300 + n), n, name=name)
    if name in ("ur5", "panda"):
        base, tip, _ = example_robot_chain(name)
        return load_robot(example_robot_urdf(name), base_link=base, tip_link=tip)
    return builtin(name)


def _assert_same(batch, reference, what: str) -> None:
    for key in KINEMATIC_FIELDS:
        np.testing.assert_allclose(getattr(batch, key), getattr(reference, key), rtol=0,
                                   atol=TOLERANCE, err_msg=f"{what}: {key}")


# ----------------------------------------------------------------------------- numba loop


@needs_numba
@pytest.mark.parametrize("name", ["panda", "ur5", "3tr", "random5", "random7"])
def test_numba_batch_equals_reference_for_sizes_around_block(name: str) -> None:
    robot = _robot(name)
    evaluator = evaluator_for(robot.model, use_numba=True)
    block = emit.BATCH_BLOCK
    q, qd, qdd = random_states(np.random.default_rng(21), robot.n_joints, 3 * block + 5)
    for count in (1, 2, block - 1, block, block + 1, 3 * block + 5):
        batch = evaluator.batch(q[:count], qd[:count], qdd[:count])
        assert len(batch) == count
        _assert_same(batch, frame_kinematics_batch(robot.model, q[:count], qd[:count],
                                                   qdd[:count]),
                     f"{name}, {count} states")
    empty = evaluator.batch(np.zeros((0, robot.n_joints)))
    assert empty.pose.shape == (0, 4, 4) and empty.jacobian.shape == (0, 6, robot.n_joints)


@needs_numba
def test_numba_batch_handles_angles_of_any_size() -> None:
    robot = _robot("panda")
    rng = np.random.default_rng(22)
    q, qd, qdd = random_states(rng, 7, 90)
    q[:30] *= 1e4  # reduced by the three-part pi/2
    q[30:60] = rng.uniform(2.0**19, 2.0**22, size=(30, 7)) * rng.choice([-1.0, 1.0], (30, 7))
    q[60, :] = [0.0, -0.0, 5e-324, -1e-300, np.pi / 2, -np.pi, 2.0**19]  # edges
    fast = evaluator_for(robot.model, use_numba=True).batch(q, qd, qdd)
    _assert_same(fast, frame_kinematics_batch(robot.model, q, qd, qdd), "large angles")


@needs_numba
def test_vectorised_sincos_agrees_with_the_c_library() -> None:
    from coop_kinematics.kinematics import numba_support

    rng = np.random.default_rng(23)
    angles = np.concatenate([
        rng.uniform(-np.pi, np.pi, 20000),
        rng.uniform(-1e5, 1e5, 20000),
        rng.uniform(-2.0**19, 2.0**19, 5000),
        np.arange(-400, 401) * (np.pi / 4),  # quadrant edges
        np.arange(-50, 51) * np.pi + 1e-9,
        [0.0, -0.0, 5e-324, -2.2e-308, 1e-9, 2.0**19, 3e6, -7e15, 1e300],
    ])
    sines, cosines = np.empty(angles.size + 3), np.empty(angles.size + 3)
    sines[-3:] = cosines[-3:] = 7.0  # entries past the angles are left alone
    numba_support.sincos_into(angles, sines, cosines)
    assert np.all(sines[-3:] == 7.0) and np.all(cosines[-3:] == 7.0)
    expected_sin = np.array([math.sin(x) for x in angles])
    expected_cos = np.array([math.cos(x) for x in angles])
    # within 3 units in the last place of 1 (results are at most 1 in size), and of the
    # value itself for tiny sines (sin x = x there)
    np.testing.assert_allclose(sines[:-3], expected_sin, rtol=4e-16, atol=7e-16)
    np.testing.assert_allclose(cosines[:-3], expected_cos, rtol=4e-16, atol=7e-16)
    assert math.copysign(1.0, sines[angles.size - 8]) == -1.0  # sin(-0.0) = -0.0
    special = np.array([np.inf, -np.inf, np.nan])
    s, c = np.empty(3), np.empty(3)
    numba_support.sincos_into(special, s, c)
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))


@needs_numba
def test_sincos_constants_are_what_the_reduction_needs() -> None:
    import sympy as sp

    from coop_kinematics.kinematics import numba_support as ns

    half_pi = sp.pi.evalf(80) / 2
    parts = [sp.Float(x, 80) for x in (ns.HALF_PI_1, ns.HALF_PI_2, ns.HALF_PI_3)]
    # P3 is pi/2 - P1 - P2 rounded to a double: within half its last place (2e-37); with
    # |n| < 2**19 the reduction's error from it stays below 1e-31
    assert abs(sum(parts) - half_pi) <= math.ulp(ns.HALF_PI_3) / 2
    for part in (ns.HALF_PI_1, ns.HALF_PI_2):  # 33 significant bits: n * part exact
        mantissa, _ = math.frexp(part)
        assert (mantissa * 2**33).is_integer()
    assert float(2 / sp.pi.evalf(80)) == ns.TWO_OVER_PI
    sin_taylor = [float(sp.Rational((-1) ** k, sp.factorial(2 * k + 1))) for k in range(9)]
    cos_taylor = [float(sp.Rational((-1) ** k, sp.factorial(2 * k))) for k in range(10)]
    assert list(ns.SIN_TAYLOR) == sin_taylor
    assert list(ns.COS_TAYLOR) == cos_taylor
    # the first truncated Taylor terms at |r| = pi/4, relative to the smallest value there
    r = math.pi / 4
    assert r**19 / math.factorial(19) / math.sin(r) < 2e-19
    assert r**20 / math.factorial(20) / math.cos(r) < 2e-19


@needs_numba
def test_generated_numba_source_names_the_helpers_it_was_compiled_with() -> None:
    program = trace.trace_frame_kinematics(builtin("2r").model)
    text = emit.generate_source(program, True, cache.support_fingerprint())
    assert f"# numba_support {cache.support_fingerprint()}" in text
    assert "sincos_into(angles[" in text
    assert "numba_support" not in emit.generate_source(program, False)
    # the text names what it was generated from, and a change of helpers changes the name
    assert text != emit.generate_source(program, True, "another fingerprint")


# ----------------------------------------------------------------------------- out=


@pytest.mark.parametrize("use_numba", BACKENDS)
@pytest.mark.parametrize("name", ["ur5", "3tr"])
def test_out_gives_the_same_numbers_as_a_fresh_call_and_returns_it(name, use_numba) -> None:
    robot = _robot(name)
    evaluator = evaluator_for(robot.model, use_numba=use_numba)
    rng = np.random.default_rng(24)
    first = random_states(rng, robot.n_joints, 150)
    second = random_states(rng, robot.n_joints, 150)
    batch = evaluator.batch(*first)
    kept = {key: getattr(batch, key).copy() for key in KINEMATIC_FIELDS}
    again = evaluator.batch(*second, out=batch)
    assert again is batch
    fresh = evaluator.batch(*second)
    for key in KINEMATIC_FIELDS:
        np.testing.assert_array_equal(getattr(batch, key), getattr(fresh, key), err_msg=key)
    assert not np.array_equal(kept["pose"], batch.pose)  # really overwritten
    rows = np.full((150, evaluator.size), np.nan)
    from_rows = evaluator.batch(*first, out=rows)
    assert from_rows.rows is rows and np.shares_memory(from_rows.pose, rows)
    assert not np.isnan(rows).any()
    for key in KINEMATIC_FIELDS:
        np.testing.assert_array_equal(getattr(from_rows, key), kept[key], err_msg=key)
    # the batch made on a caller's array can be passed back in turn
    assert evaluator.batch(*second, out=from_rows) is from_rows
    np.testing.assert_array_equal(from_rows.accel, fresh.accel)


@pytest.mark.parametrize("use_numba", BACKENDS)
def test_out_of_the_wrong_kind_is_refused(use_numba) -> None:
    robot = _robot("3tr")
    evaluator = evaluator_for(robot.model, use_numba=use_numba)
    size = evaluator.size
    q, qd, qdd = random_states(np.random.default_rng(25), robot.n_joints, 10)
    batch = evaluator.batch(q, qd, qdd)
    shape = rf"\(10, {size}\)"
    cases = [
        (np.empty((9, size)), rf"shape {shape}; got a float64 array of shape \(9, {size}\)"),
        (np.empty((10, size + 1)), "got a float64 array"),
        (np.empty((10, size), dtype=np.float32), "got a float32 array"),
        (np.empty((size, 10)).T, "not C-contiguous"),
        (np.empty(10 * size), r"got a float64 array of shape \(" + str(10 * size)),
        ([[0.0] * size] * 10, "got list"),
        (evaluator.batch(q[:9], qd[:9], qdd[:9]), "out holds 9 states; q has 10"),
        (evaluator_for(robot.model, 2, use_numba=use_numba).batch(q, qd, qdd),
         "out holds frame 2"),
    ]
    read_only_batch = evaluator.batch(q, qd, qdd)
    read_only_batch.rows.flags.writeable = False
    cases.append((read_only_batch, "not a batch returned by batch()"))
    other_layout = frame_kinematics_batch(robot.model, q, qd, qdd)
    cases.append((KinematicStateBatch(other_layout.frame, other_layout.frame_name,
                                      np.empty((10, size - 1)), trace.trace_frame_kinematics(
                                          builtin("2r").model).layout),
                  "not a batch returned by batch()"))
    read_only = np.empty((10, size))
    read_only.flags.writeable = False
    cases.append((read_only, "read-only"))
    for out, message in cases:
        with pytest.raises(ValueError, match=message):
            evaluator.batch(q, qd, qdd, out=out)
    joint = np.zeros((10, size))
    q_inside = joint.reshape(-1)[: 10 * robot.n_joints].reshape(10, robot.n_joints)
    with pytest.raises(ValueError, match="shares memory"):
        evaluator.batch(q_inside, qd, qdd, out=joint)
    np.testing.assert_array_equal(evaluator.batch(q, qd, qdd).pose, batch.pose)  # untouched


@pytest.mark.parametrize("use_numba", BACKENDS)
def test_a_reference_batch_of_the_same_layout_can_be_written_into(use_numba) -> None:
    """The reference batch is rows of the same layout: the generated path may fill it."""
    robot = _robot("3tr")
    q, qd, qdd = random_states(np.random.default_rng(28), robot.n_joints, 10)
    reference = frame_kinematics_batch(robot.model, q, qd, qdd)
    evaluator = evaluator_for(robot.model, use_numba=use_numba)
    assert evaluator.batch(q + 1.0, qd, qdd, out=reference) is reference
    _assert_same(reference, frame_kinematics_batch(robot.model, q + 1.0, qd, qdd), "into")


def test_robot_kinematics_batch_out_takes_the_generated_path() -> None:
    robot = random_chain(np.random.default_rng(26), 4, name="batch_out")
    q, qd, qdd = random_states(np.random.default_rng(27), 4, 20)
    reference = robot.kinematics_batch(q, qd, qdd, method="reference")
    with pytest.raises(ValueError, match=r"out= needs method .fast. \(the generated evaluator\)"):
        robot.kinematics_batch(q, qd, qdd, method="reference", out=reference)
    rows = np.empty((20, robot.evaluator().size))
    batch = robot.kinematics_batch(q, qd, qdd, out=rows)  # the default: fast
    _assert_same(batch, reference, "kinematics_batch(out=rows)")
    assert robot.kinematics_batch(q + 0.5, qd, qdd, out=batch) is batch
    _assert_same(batch, robot.kinematics_batch(q + 0.5, qd, qdd, method="reference"),
                 "kinematics_batch(out=batch)")


def test_batch_memory_is_reused_only_when_nothing_refers_to_it() -> None:
    """Rows of a returned batch are written again only once the caller holds nothing of it
    (not the batch, not a view of a field); the numbers are always those of a fresh call."""
    robot = _robot("3tr")
    evaluator = evaluator_for(robot.model, use_numba=False)
    q, qd, qdd = random_states(np.random.default_rng(29), robot.n_joints, 20_000)
    assert q.shape[0] * evaluator.size * 8 >= evaluator.batch_memory.MIN_BYTES

    def address(batch) -> int:
        return batch.rows.__array_interface__["data"][0]

    first = evaluator.batch(q, qd, qdd)
    first_address, pose = address(first), first.pose
    kept_pose = pose.copy()
    del first  # the view `pose` still refers to its rows
    second = evaluator.batch(q + 1.0, qd, qdd)
    assert address(second) != first_address
    np.testing.assert_array_equal(pose, kept_pose)  # untouched
    del pose
    third = evaluator.batch(q + 2.0, qd, qdd)  # now nothing refers to the first rows
    assert address(third) == first_address
    _assert_same(third, frame_kinematics_batch(robot.model, q + 2.0, qd, qdd), "reused rows")
    _assert_same(second, frame_kinematics_batch(robot.model, q + 1.0, qd, qdd), "second")
    evaluator.batch_memory.clear()
    fourth = evaluator.batch(q, qd, qdd)
    assert address(fourth) not in (address(second), address(third))
    small = evaluator.batch(q[:10], qd[:10], qdd[:10])  # small batches: the allocator's job
    assert all(rows is not small.rows for rows in evaluator.batch_memory._kept)
