"""The generated path (trace -> emit -> cache -> Evaluator) equals the reference sweep.

Every field of every frame, to 1e-12, on the seed robots, real URDF arms (UR5, Panda) and
random mixed R/T chains; with numba (when installed) and without it (plain Python / numpy).
Also: ``robot.kinematics`` takes the generated path by default for every frame, and the
reference only by name; the generated text holds nothing from the robot file.
No timing here: bench/run.py measures speed.
"""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest
from kinematics_cases import BUILTIN_ROBOTS, builtin, random_chain, random_states
from pinocchio_reference import example_robot_chain, example_robot_urdf

import coop_kinematics.robot as front_door
from coop_kinematics import Robot, jit, load_robot
from coop_kinematics.kinematics import cache, emit, trace
from coop_kinematics.kinematics.evaluator import Evaluator, evaluator_for
from coop_kinematics.kinematics.reference import frame_kinematics, frame_kinematics_batch
from coop_kinematics.kinematics.state import KINEMATIC_FIELDS

TOLERANCE = 1e-12
FIELDS = KINEMATIC_FIELDS
HAVE_NUMBA = jit.numba_installed()


def _urdf_robot(name: str) -> Robot:
    base, tip, _ = example_robot_chain(name)
    return load_robot(example_robot_urdf(name), base_link=base, tip_link=tip)


def _assert_same(state, reference, what: str) -> None:
    for key in FIELDS:
        np.testing.assert_allclose(getattr(state, key), getattr(reference, key), rtol=0,
                                   atol=TOLERANCE, err_msg=f"{what}: {key}")


def _check_frame(robot: Robot, frame: int, use_numba: bool, seed: int, count: int = 8) -> None:
    evaluator = evaluator_for(robot.model, frame, use_numba=use_numba)
    assert evaluator.backend == ("numba" if use_numba else "python")
    row = evaluator.new_row()
    q, qd, qdd = random_states(np.random.default_rng(seed), robot.n_joints, count)
    for k in range(count):
        reference = frame_kinematics(robot.model, q[k], qd[k], qdd[k], frame)
        evaluator.evaluate_into(q[k], qd[k], qdd[k], row)
        _assert_same(evaluator.view(row), reference,
                     f"{robot.name} frame {frame} state {k} (evaluate_into)")
        _assert_same(evaluator.state(q[k], qd[k], qdd[k]), reference,
                     f"{robot.name} frame {frame} state {k} (state)")
        _assert_same(evaluator.state(list(q[k]), list(qd[k]), list(qdd[k])), reference,
                     f"{robot.name} frame {frame} state {k} (state from lists)")


# Plain Python / numpy: every frame of every robot (generation takes milliseconds).

PYTHON_ROBOTS = [*BUILTIN_ROBOTS, "ur5", "panda"] + [f"random{n}" for n in range(1, 8)]


def _robot(name: str) -> Robot:
    if name in BUILTIN_ROBOTS:
        return builtin(name)
    if name.startswith("random"):
        n = int(name[len("random"):])
        return random_chain(np.random.default_rng(100 + n), n, name=name)
    return _urdf_robot(name)


@pytest.mark.parametrize("name", PYTHON_ROBOTS)
def test_python_backend_equals_reference_on_every_frame(name: str) -> None:
    robot = _robot(name)
    for frame in range(1, robot.n_joints + 2):
        _check_frame(robot, frame, use_numba=False, seed=frame)


@pytest.mark.parametrize("name", PYTHON_ROBOTS)
def test_numpy_batch_equals_reference_batch(name: str, monkeypatch) -> None:
    monkeypatch.setattr(cache, "COLUMN_CHUNK", 128)  # several chunks, the last one partial
    robot = _robot(name)
    q, qd, qdd = random_states(np.random.default_rng(7), robot.n_joints, 300)
    evaluator = evaluator_for(robot.model, use_numba=False)
    reference = frame_kinematics_batch(robot.model, q, qd, qdd)
    batch = evaluator.batch(q, qd, qdd)
    assert len(batch) == 300 and batch.frame == robot.n_joints + 1
    _assert_same(batch, reference, f"{robot.name} numpy batch")
    zero_rates = evaluator.batch(q)
    _assert_same(zero_rates, frame_kinematics_batch(robot.model, q), f"{robot.name} qd = qdd = 0")


# numba: the tips of all the robots and a few joint frames (each compiles once per machine,
# then loads from the cache directory).

NUMBA_CASES = [("3r", 4), ("3r", 2), ("3tr", 5), ("3tr", 1), ("2r", 3), ("ur5", 7),
               ("panda", 8), ("random6", 7)]


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize(("name", "frame"), NUMBA_CASES)
def test_numba_backend_equals_reference(name: str, frame: int) -> None:
    robot = _robot(name)
    _check_frame(robot, frame, use_numba=True, seed=frame)


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
@pytest.mark.parametrize("name", ["3r", "2r", "ur5"])
def test_numba_batch_equals_reference(name: str) -> None:
    robot = _robot(name)
    q, qd, qdd = random_states(np.random.default_rng(11), robot.n_joints, 500)
    fast = evaluator_for(robot.model, use_numba=True).batch(q, qd, qdd)
    _assert_same(fast, frame_kinematics_batch(robot.model, q, qd, qdd), f"{name} numba batch")


# The front door: each path by name, the generated one by default


def test_kinematics_takes_the_generated_evaluator_by_default_for_every_frame(monkeypatch) -> None:
    robot = builtin("3r")
    q, qd, qdd = (a[0] for a in random_states(np.random.default_rng(6), 3, 1))
    asked = []

    def spy(model, frame=None, use_numba=None):
        asked.append(frame)
        return evaluator_for(model, frame, use_numba)

    monkeypatch.setattr(front_door, "evaluator_for", spy)
    for frame in (None, 1, 2, 3, 4, "q2", "tool"):
        state = robot.kinematics(q, qd, qdd, frame=frame)
        generated = evaluator_for(robot.model, frame).state(q, qd, qdd)
        np.testing.assert_array_equal(state.row, generated.row)  # bit for bit: the same code
        _assert_same(state, frame_kinematics(robot.model, q, qd, qdd, frame), f"frame {frame}")
    assert asked == [None, 1, 2, 3, 4, "q2", "tool"]
    batch = robot.kinematics_batch(np.stack([q, q + 0.1]), frame=2)
    assert asked[-1] == 2 and len(batch) == 2
    asked.clear()
    reference = robot.kinematics(q, qd, qdd, method="reference")
    reference_batch = robot.kinematics_batch(np.stack([q, q + 0.1]), method="reference")
    assert asked == []  # the reference never builds or asks for an evaluator
    _assert_same(reference, frame_kinematics(robot.model, q, qd, qdd), "reference")
    _assert_same(reference_batch, frame_kinematics_batch(robot.model, np.stack([q, q + 0.1])),
                 "reference batch")
    with pytest.raises(ValueError, match="method must be 'fast' or 'reference'"):
        robot.kinematics(q, method="auto")
    with pytest.raises(ValueError, match="method must be"):
        robot.kinematics_batch(np.zeros((2, 3)), method="quick")


def test_no_hidden_mode_earlier_calls_change_nothing() -> None:
    """The same call gives the same bits before and after other paths were prepared."""
    robot = random_chain(np.random.default_rng(5), 4, name="no_hidden_mode")
    q, qd, qdd = (a[0] for a in random_states(np.random.default_rng(6), 4, 1))
    first = robot.kinematics(q, qd, qdd, frame=2).row.copy()
    robot.kinematics(q, qd, qdd, method="reference")
    robot.evaluator(3)
    robot.kinematics_batch(np.stack([q, q]))
    np.testing.assert_array_equal(robot.kinematics(q, qd, qdd, frame=2).row, first)
    assert robot.evaluator(2) is robot.evaluator("j2") is evaluator_for(robot.model, 2)


def test_evaluators_are_kept_per_model_not_on_the_robot() -> None:
    import gc
    import weakref

    from coop_kinematics.kinematics import evaluator as evaluator_module

    model = random_chain(np.random.default_rng(8), 2, name="kept").model
    a, b = Robot(model), load_robot(model)
    assert a.evaluator() is b.evaluator()  # two front doors of one model share it
    assert not hasattr(a, "__dict__")  # the front door holds nothing but the model
    alive = weakref.ref(model)
    key = id(model)
    assert key in evaluator_module._EVALUATORS
    del a, b, model
    gc.collect()
    assert alive() is None and key not in evaluator_module._EVALUATORS  # gone with the model
    model = random_chain(np.random.default_rng(8), 2, name="kept").model
    other = Robot.from_arrays("kept", ["j1", "j2"], model.joint_types, model.axes,
                              model.points, model.tip_pose_zero[:3, 3],
                              model.tip_pose_zero[:3, :3], frame_rotations=np.asarray(
                                  model.frame_poses_zero)[:, :3, :3])
    assert other.evaluator() is not Robot(model).evaluator()  # another model, its own


@pytest.mark.skipif(not HAVE_NUMBA, reason="what load_robot loads is numba's compiled code")
def test_load_robot_loads_the_tip_evaluator_compiled_before_and_batch_compiles_lazily(
        tmp_path, monkeypatch) -> None:
    from coop_kinematics.kinematics import evaluator as evaluator_module

    monkeypatch.setenv(cache.CACHE_DIR_ENV, str(tmp_path))  # an empty cache: a new machine
    monkeypatch.setattr(cache, "_MODULES", {})  # and a new process

    def built(robot: Robot) -> bool:
        return (None, True) in evaluator_module._EVALUATORS.get(id(robot.model), {})

    first = load_robot(random_chain(np.random.default_rng(31), 2, name="loaded").model)
    assert not built(first)  # nothing compiled yet: generated and compiled at its first use
    first.kinematics(np.zeros(2))
    assert built(first) and len(list(tmp_path.rglob("coop_kinematics_generated_*.py"))) == 1
    # the batch function is compiled at the first batch call, not with the single one
    batch_function = first.evaluator().module.evaluate_batch_into
    assert not cache.machine_code_on_disk(batch_function)
    first.kinematics_batch(np.zeros((3, 2)))
    assert cache.machine_code_on_disk(batch_function)
    monkeypatch.setattr(cache, "_MODULES", {})  # another process, same disk
    second = load_robot(random_chain(np.random.default_rng(31), 2, name="loaded").model)
    assert built(second)  # on disk: loaded by load_robot, the first call pays nothing more
    assert second.evaluator().module is not first.evaluator().module
    q = np.array([0.3, -0.2])
    np.testing.assert_array_equal(second.kinematics(q).row, first.kinematics(q).row)
    other = load_robot(random_chain(np.random.default_rng(32), 2, name="other").model)
    assert not built(other)  # another model: not on disk


def test_state_refuses_wrong_shapes_with_the_reference_message() -> None:
    robot = builtin("3r")
    for use_numba in ([False, True] if HAVE_NUMBA else [False]):
        evaluator = evaluator_for(robot.model, use_numba=use_numba)
        with pytest.raises(ValueError, match=r"q for robot '3r' must have shape \(3,\)"):
            evaluator.state([0.0, 0.0])
        with pytest.raises(ValueError, match=r"qd for robot '3r' must have shape \(3,\)"):
            evaluator.state([0.0, 0.0, 0.0], qd=[1.0])
        with pytest.raises(ValueError, match=r"qdd for robot '3r' must have shape \(N, 3\)"):
            evaluator.batch(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"q for robot '3r' must have shape \(3,\)"):
        robot.kinematics([0.0, 0.0], method="reference")


@pytest.fixture
def fresh_default_backend():
    """The process default backend is read once; read it again in this test, and after."""
    jit.default_use_numba.cache_clear()
    yield
    jit.default_use_numba.cache_clear()


def test_no_numba_environment_variable_forces_the_plain_path(monkeypatch,
                                                             fresh_default_backend) -> None:
    monkeypatch.setenv(jit.NO_NUMBA_ENV, "1")
    assert jit.numba_enabled() is False
    robot = builtin("2r")
    assert evaluator_for(robot.model).backend == "python"
    assert robot.evaluator().backend == "python"
    monkeypatch.setenv(jit.NO_NUMBA_ENV, "0")
    assert jit.numba_enabled() is HAVE_NUMBA
    assert robot.evaluator().backend == "python"  # read once: the process keeps its choice
    jit.default_use_numba.cache_clear()
    assert robot.evaluator().backend == ("numba" if HAVE_NUMBA else "python")


def test_without_numba_installed_the_plain_path_is_chosen(monkeypatch,
                                                          fresh_default_backend) -> None:
    monkeypatch.delenv(jit.NO_NUMBA_ENV, raising=False)
    monkeypatch.setattr(jit, "numba_installed", lambda: False)
    assert jit.numba_enabled() is False
    robot = random_chain(np.random.default_rng(9), 3, name="no_numba")
    evaluator = robot.evaluator()
    assert evaluator.backend == "python"
    assert "numba" not in evaluator.module.__dict__ and "njit" not in evaluator.module.__dict__
    _check_frame(robot, 4, use_numba=False, seed=2)


# Generated text: own identifiers and numbers only, cached by content hash


def test_generated_source_holds_no_text_from_the_robot(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(cache.CACHE_DIR_ENV, str(tmp_path))
    hostile = "__import__('os').system('echo pwned')"
    robot = Robot.from_arrays(
        name="x'); import os #", joint_names=[hostile, "l1\nimport sys"],
        joint_types=["R", "T"], axes=[[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]],
        points=[[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]], tip_position=[0.5, 0.0, 0.25],
        base_frame="base'\"", tip_frame="tip; rm -rf /")
    evaluator = Evaluator(robot.model, use_numba=False)
    files = list(tmp_path.rglob("coop_kinematics_generated_*.py"))
    assert len(files) == 1
    text = files[0].read_text()
    for fragment in ("__import__", "system", "pwned", "import sys", "rm -rf", "base'", "l1"):
        assert fragment not in text.replace("import numpy as np", "").replace(
            "from math import cos, sin", "").replace("from struct import Struct", "")
    q, qd, qdd = np.array([0.3, 0.2]), np.array([1.0, -0.5]), np.array([0.2, 0.4])
    _assert_same(evaluator.state(q, qd, qdd), frame_kinematics(robot.model, q, qd, qdd),
                 "hostile")
    # the same model gives the same file (content-addressed), a new process would reuse it
    cache._MODULES.clear()
    Evaluator(robot.model, use_numba=False)
    assert list(tmp_path.rglob("coop_kinematics_generated_*.py")) == files


def test_unexpected_generated_lines_are_refused() -> None:
    program = trace.trace_frame_kinematics(builtin("2r").model)
    good = dataclasses.replace(program, lines=(
        "t1 = q0 * 0.5", "t2 = -t1", "t3 = (-1e-20) + t2", "t4 = s1 * c0"))
    emit.check_generated(good)
    for bad in ("t1 = __import__('os')", "t1 = q0; import os", "t1 = open(q0)", "x = 1",
                "t1 = a0 * q0", "t1 = sin(q0)"):
        with pytest.raises(RuntimeError, match="unexpected"):
            emit.check_generated(dataclasses.replace(program, lines=(bad,)))
    with pytest.raises(RuntimeError, match="unexpected output"):
        emit.check_generated(dataclasses.replace(program, outputs=("os.system",)))
    with pytest.raises(RuntimeError, match="unexpected program title"):
        emit.check_generated(dataclasses.replace(program, title='x"""; import os'))


def test_near_unit_constants_are_snapped_within_tolerance() -> None:
    # cos(pi/2) = 6.1e-17 in the 3r tool rotation is folded to 0; results stay within 1e-12
    program = trace.trace_frame_kinematics(builtin("3r").model)
    assert not any("e-17" in line for line in program.lines)
    _check_frame(builtin("3r"), 4, use_numba=False, seed=3)


def test_row_layout_comes_from_the_traced_program() -> None:
    """One flat row per state: pose, jacobian, jacobian_local, jacobian_dot (6 x n each),
    twist, twist_local, accel, accel_local; the state's fields are views of it."""
    evaluator = evaluator_for(_urdf_robot("ur5").model, use_numba=False)
    layout = evaluator.layout
    assert evaluator.size == layout.size == 148 and tuple(layout) == FIELDS
    assert [layout[f][0] for f in FIELDS] == [0, 16, 52, 88, 124, 130, 136, 142]
    assert layout["jacobian"][1] == (6, 6) and layout["accel_local"][1] == (6,)
    row = np.arange(148.0)
    state = evaluator.view(row)
    assert state.pose[3, 3] == 15.0 and state.jacobian[0, 0] == 16.0
    assert state.accel_local[-1] == 147.0 and np.shares_memory(state.jacobian_dot, row)
    np.testing.assert_array_equal(row[layout.indices("twist")], state.twist)


def test_state_fields_are_views_of_any_row_as_the_slices_say() -> None:
    """A state's fields are made once, at construction: over a plain float64 row, a strided
    one and a read-only one, each field equals the row's slice in its shape (positions from
    layout.indices, not from the views), follows later writes to the row, and is writable
    exactly when the row is."""
    evaluator = evaluator_for(_urdf_robot("ur5").model, use_numba=False)
    layout = evaluator.layout
    plain = np.arange(148.0)
    strided = np.zeros(296)[::2]
    strided[:] = np.arange(148.0) * 3.0
    frozen = np.arange(148.0) - 7.0
    frozen.flags.writeable = False
    for row in (plain, strided, frozen):
        state = evaluator.view(row)
        for name in FIELDS:
            field = getattr(state, name)
            np.testing.assert_array_equal(field, row[layout.indices(name)], err_msg=name)
            assert field.shape == layout[name][1] and np.shares_memory(field, row)
            assert field.flags.writeable is row.flags.writeable
    plain[130] = -1.0  # twist_local[0]
    assert evaluator.view(plain).twist_local[0] == -1.0
    state = evaluator.view(plain)
    plain[142:148] = 5.0
    np.testing.assert_array_equal(state.accel_local, np.full(6, 5.0))


def test_state_fields_cannot_be_rebound() -> None:
    """A state's eight fields are read-only attributes: rebinding one raises (a user's
    ``st.pose = other`` must not detach it from the row silently), and the views stay."""
    robot = load_robot("3r")
    state = robot.kinematics(np.full(3, 0.3), np.ones(3), np.ones(3))
    for name in FIELDS:
        before = getattr(state, name)
        with pytest.raises(AttributeError):
            setattr(state, name, np.zeros_like(before))
        assert getattr(state, name) is before and np.shares_memory(before, state.row)
    for copied in (copy.copy(state), copy.deepcopy(state), pickle.loads(pickle.dumps(state))):
        assert (copied.frame, copied.frame_name) == (state.frame, state.frame_name)
        for name in FIELDS:  # the copy's fields are views of the copy's row, same values
            field = getattr(copied, name)
            assert np.shares_memory(field, copied.row)
            np.testing.assert_array_equal(field, getattr(state, name))


@pytest.mark.parametrize("name", ["3r", "ur5", "random5"])
def test_plain_python_nesting_changes_no_bit(name: str) -> None:
    """The plain-Python evaluator writes single-use variables into their use (emit.nested_body);
    the same operations in the same order: bit for bit the flat assignment list."""
    robot = _robot(name)
    program = trace.trace_frame_kinematics(robot.model)
    evaluator = evaluator_for(robot.model, use_numba=False)
    lines, _ = emit.nested_body(program)
    assert len(lines) < len(program.lines)  # something was nested
    flat = ["def flat(q, qd, qdd, out):",
            *(f"    {line}" for line in emit._read_inputs(program, "", None)),
            *(f"    {line}" for line in program.lines),
            *(f"    out[{j}] = {emit.atom(v)}" for j, v in enumerate(program.outputs))]
    namespace: dict = {}
    exec("from math import sin, cos\n" + "\n".join(flat), namespace)
    q, qd, qdd = random_states(np.random.default_rng(12), robot.n_joints, 20)
    expected, got = evaluator.new_row(), evaluator.new_row()
    for k in range(20):
        namespace["flat"](q[k].tolist(), qd[k].tolist(), qdd[k].tolist(), expected)
        evaluator.evaluate_into(q[k], qd[k], qdd[k], got)
        np.testing.assert_array_equal(got, expected)
