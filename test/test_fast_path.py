"""The generated fast path (coop_kinematics.kinematics.codegen) equals the reference chain.

Every field of every frame, to 1e-12, on the seed robots, real URDF arms (UR5, Panda) and
random mixed R/T chains; with numba (when installed) and without it (plain Python / numpy).
No timing here: bench/run.py measures speed.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from kinematics_cases import BUILTIN_ROBOTS, builtin, random_chain, random_states
from pinocchio_reference import example_robot_chain, example_robot_urdf

from coop_kinematics import Robot
from coop_kinematics.kinematics import codegen
from coop_kinematics.kinematics.chain import frame_kinematics, frame_kinematics_batch
from coop_kinematics.model.urdf import robot_from_urdf_file

TOLERANCE = 1e-12
FIELDS = codegen.FIELDS
HAVE_NUMBA = importlib.util.find_spec("numba") is not None
BACKENDS = [
    pytest.param(False, id="python"),
    pytest.param(True, id="numba",
                 marks=pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")),
]


def _urdf_robot(name: str) -> Robot:
    base, tip, _ = example_robot_chain(name)
    return robot_from_urdf_file(example_robot_urdf(name), base, tip)


def _assert_same(state, reference, what: str) -> None:
    for key in FIELDS:
        np.testing.assert_allclose(getattr(state, key), getattr(reference, key), rtol=0,
                                   atol=TOLERANCE, err_msg=f"{what}: {key}")


def _check_frame(robot: Robot, frame: int, use_numba: bool, seed: int, count: int = 8) -> None:
    evaluator = codegen.fast_evaluator(robot, frame, use_numba=use_numba)
    assert evaluator.backend == ("numba" if use_numba else "python")
    out = evaluator.new_buffers()
    q, qd, qdd = random_states(np.random.default_rng(seed), robot.n_joints, count)
    for k in range(count):
        reference = frame_kinematics(robot, q[k], qd[k], qdd[k], frame)
        evaluator(q[k], qd[k], qdd[k], out)
        _assert_same(out, reference, f"{robot.name} frame {frame} state {k} (buffers)")
        _assert_same(evaluator.state(q[k], qd[k], qdd[k]), reference,
                     f"{robot.name} frame {frame} state {k} (state)")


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
def test_numpy_batch_equals_reference_batch(name: str) -> None:
    robot = _robot(name)
    q, qd, qdd = random_states(np.random.default_rng(7), robot.n_joints, 300)
    evaluator = codegen.fast_evaluator(robot, use_numba=False)
    reference = frame_kinematics_batch(robot, q, qd, qdd)
    batch = evaluator.batch(q, qd, qdd, chunk=128)  # several chunks, the last one partial
    assert len(batch) == 300 and batch.frame == robot.n_joints + 1
    _assert_same(batch, reference, f"{robot.name} numpy batch")
    zero_rates = evaluator.batch(q)
    _assert_same(zero_rates, frame_kinematics_batch(robot, q), f"{robot.name} qd = qdd = 0")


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
def test_numba_batch_equals_python_backend_and_reference(name: str) -> None:
    robot = _robot(name)
    q, qd, qdd = random_states(np.random.default_rng(11), robot.n_joints, 500)
    fast = codegen.fast_evaluator(robot, use_numba=True).batch(q, qd, qdd)
    plain = codegen.fast_evaluator(robot, use_numba=False).batch(q, qd, qdd)
    _assert_same(fast, frame_kinematics_batch(robot, q, qd, qdd), f"{name} numba batch")
    _assert_same(fast, plain, f"{name} numba vs numpy batch")


# Dispatch through Robot


def test_robot_methods_dispatch_and_reference_stays_available() -> None:
    robot = random_chain(np.random.default_rng(5), 4, name="dispatch")
    q, qd, qdd = (a[0] for a in random_states(np.random.default_rng(6), 4, 1))
    reference = robot.kinematics(q, qd, qdd, method="reference")
    assert robot._evaluator_for(None, "auto") is None  # nothing prepared: auto = reference
    _assert_same(robot.kinematics(q, qd, qdd), reference, "auto before preparing")
    evaluator = robot.fast_evaluator(use_numba=False)
    assert robot._evaluator_for(None, "auto") is evaluator
    assert robot._evaluator_for(2, "auto") is None  # prepared per frame
    _assert_same(robot.kinematics(q, qd, qdd), reference, "auto after preparing")
    _assert_same(robot.kinematics(q, qd, qdd, method="fast"), reference, "fast")
    batch_q = np.stack([q, q + 0.1])
    _assert_same(robot.kinematics_batch(batch_q, method="fast"),
                 robot.kinematics_batch(batch_q, method="reference"), "batch")
    assert robot.fast_evaluator(use_numba=False) is evaluator  # built once
    with pytest.raises(ValueError, match="method must be"):
        robot.kinematics(q, method="quick")


def test_state_refuses_wrong_shapes_with_the_reference_message() -> None:
    robot = builtin("3r")
    evaluator = robot.fast_evaluator(use_numba=False)
    with pytest.raises(ValueError, match=r"q for robot '3r' must have shape \(3,\)"):
        evaluator.state([0.0, 0.0])
    with pytest.raises(ValueError, match=r"qd for robot '3r' must have shape \(3,\)"):
        evaluator.state([0.0, 0.0, 0.0], qd=[1.0])
    with pytest.raises(ValueError, match=r"qdd for robot '3r' must have shape \(N, 3\)"):
        evaluator.batch(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((5, 3)))


def test_no_numba_environment_variable_forces_the_plain_path(monkeypatch) -> None:
    monkeypatch.setenv(codegen.NO_NUMBA_ENV, "1")
    assert codegen.numba_enabled() is False
    robot = builtin("2r")
    assert codegen.fast_evaluator(robot).backend == "python"
    monkeypatch.setenv(codegen.NO_NUMBA_ENV, "0")
    assert codegen.numba_enabled() is HAVE_NUMBA


def test_without_numba_installed_the_plain_path_is_chosen(monkeypatch) -> None:
    real_find_spec = importlib.util.find_spec

    def find_spec(name, *args):
        return None if name == "numba" else real_find_spec(name, *args)

    monkeypatch.delenv(codegen.NO_NUMBA_ENV, raising=False)
    monkeypatch.setattr(codegen.importlib.util, "find_spec", find_spec)
    assert codegen.numba_enabled() is False
    robot = random_chain(np.random.default_rng(9), 3, name="no_numba")
    evaluator = robot.fast_evaluator()
    assert evaluator.backend == "python"
    assert "numba" not in evaluator.module.__dict__ and "njit" not in evaluator.module.__dict__
    _check_frame(robot, 4, use_numba=False, seed=2)


# Generated text: own identifiers and numbers only, cached by content hash


def test_generated_source_holds_no_text_from_the_robot(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(codegen.CACHE_DIR_ENV, str(tmp_path))
    hostile = "__import__('os').system('echo pwned')"
    robot = Robot.from_arrays(
        name="x'); import os #", joint_names=[hostile, "l1\nimport sys"],
        joint_types=["R", "T"], axes=[[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]],
        points=[[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]], tip_position=[0.5, 0.0, 0.25],
        base_frame="base'\"", tip_frame="tip; rm -rf /")
    evaluator = codegen.FastEvaluator(robot, use_numba=False)
    files = list(tmp_path.rglob("coop_kinematics_generated_*.py"))
    assert len(files) == 1
    text = files[0].read_text()
    for fragment in ("__import__", "system", "pwned", "import sys", "rm -rf", "base'", "l1"):
        assert fragment not in text.replace("import numpy as np", "").replace(
            "from math import cos, sin", "").replace("from struct import Struct", "")
    q, qd, qdd = np.array([0.3, 0.2]), np.array([1.0, -0.5]), np.array([0.2, 0.4])
    _assert_same(evaluator.state(q, qd, qdd), frame_kinematics(robot, q, qd, qdd), "hostile")
    # the same model gives the same file (content-addressed), a new process would reuse it
    codegen._MODULES.clear()
    codegen.FastEvaluator(robot, use_numba=False)
    assert list(tmp_path.rglob("coop_kinematics_generated_*.py")) == files


def test_unexpected_generated_lines_are_refused() -> None:
    codegen._check_generated(["t1 = q0 * 0.5", "t2 = -t1", "t3 = (-1e-20) + t2", "t4 = sin(q0)"])
    for bad in ("t1 = __import__('os')", "t1 = q0; import os", "t1 = open(q0)", "x = 1"):
        with pytest.raises(RuntimeError, match="unexpected"):
            codegen._check_generated([bad])


def test_near_unit_constants_are_snapped_within_tolerance() -> None:
    # cos(pi/2) = 6.1e-17 in the 3r tool rotation is folded to 0; results stay within 1e-12
    traced = codegen.trace_frame_kinematics(builtin("3r"))
    assert not any("e-17" in line for line in traced.lines)
    _check_frame(builtin("3r"), 4, use_numba=False, seed=3)


def test_buffers_are_views_of_one_flat_array() -> None:
    buffers = codegen.KinematicBuffers(6)
    assert buffers.buffer.shape == (codegen.output_size(6),) == (148,)
    buffers.buffer[:] = np.arange(148.0)
    assert buffers.pose[3, 3] == 15.0
    assert buffers.jacobian.shape == (6, 6) and buffers.jacobian[0, 0] == 16.0
    assert buffers.accel_local[-1] == 147.0
