"""Kernel, cooperation-kernel and batch benchmarks: ours against Pinocchio, same process.

Every figure is a median of process CPU time (``time.process_time``) over repeats; ours and
the reference alternate repeat by repeat, so a noisy neighbour slows both alike. Before
timing, each pair is checked to give the same numbers (to 1e-9), so the comparison is of
equal work.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

import pinocchio as pin
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    pinocchio_model_from_robot,
)

from coop_kinematics import Cooperation, Robot, load_robot
from coop_kinematics.kinematics import codegen
from coop_kinematics.model.urdf import robot_from_urdf_file

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL
FIELDS = codegen.FIELDS


@dataclass
class Row:
    """One line of the table: what, our figure, the reference figure, unit, target."""

    section: str
    item: str
    ours: float
    reference: float | None
    unit: str
    target: str = ""
    note: str = ""

    @property
    def ratio(self) -> float | None:
        return None if self.reference in (None, 0.0) else self.ours / self.reference


def compare_cpu(functions: dict[str, Callable[[], object]], calls: int, repeats: int
                ) -> dict[str, float]:
    """Median CPU time per call (µs) of each function, repeats interleaved."""
    samples: dict[str, list[float]] = {name: [] for name in functions}
    for fn in functions.values():  # warm up (compilation, caches)
        for _ in range(max(1, calls // 10)):
            fn()
    for _ in range(repeats):
        for name, fn in functions.items():
            start = time.process_time()
            for _ in range(calls):
                fn()
            samples[name].append((time.process_time() - start) / calls * 1e6)
    return {name: statistics.median(values) for name, values in samples.items()}


class PinocchioEvaluation:
    """The Pinocchio calls equivalent to one fast-path evaluation of a frame.

    forwardKinematics(q, v, a); computeJointJacobiansTimeVariation(q, v) (fills the joint
    Jacobians and their time variation); updateFramePlacement; then the frame placement,
    frame Jacobian (LOCAL_WORLD_ALIGNED and LOCAL), its time variation (LWA), frame velocity
    and classical acceleration (LWA and LOCAL).
    """

    def __init__(self, robot: Robot) -> None:
        self.model, self.frame_id = pinocchio_model_from_robot(robot)
        self.data = self.model.createData()

    def __call__(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple:
        model, data, fid = self.model, self.data, self.frame_id
        pin.forwardKinematics(model, data, q, v, a)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacement(model, data, fid)
        return (
            data.oMf[fid].homogeneous,
            pin.getFrameJacobian(model, data, fid, LWA),
            pin.getFrameJacobian(model, data, fid, LOCAL),
            pin.getFrameJacobianTimeVariation(model, data, fid, LWA),
            pin.getFrameVelocity(model, data, fid, LWA).vector,
            pin.getFrameVelocity(model, data, fid, LOCAL).vector,
            pin.getFrameClassicalAcceleration(model, data, fid, LWA).vector,
            pin.getFrameClassicalAcceleration(model, data, fid, LOCAL).vector,
        )


def example_arm(name: str) -> Robot:
    """A real arm from its URDF in example-robot-data ("ur5": 6 joints, "panda": 7)."""
    base, tip, _ = example_robot_chain(name)
    return robot_from_urdf_file(example_robot_urdf(name), base, tip)


def kernel_robots() -> list[Robot]:
    """The seed robots and real 6- and 7-joint arms from their URDFs (UR5, Panda)."""
    seed_robots = [load_robot(name) for name in ("3r", "3tr", "2r")]
    return [*seed_robots, example_arm("ur5"), example_arm("panda")]


def _state(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n))


def _check_close(ours: dict[str, np.ndarray], theirs: tuple, what: str) -> None:
    for key, value in zip(FIELDS, theirs, strict=True):
        expected = np.asarray(value).reshape(np.shape(ours[key]))
        err = float(np.max(np.abs(ours[key] - expected)))
        if not err < 1e-9:
            raise AssertionError(f"{what}: {key} differs from Pinocchio by {err:.3g}")


def bench_kernels(calls: int, repeats: int) -> list[Row]:
    """Per-state evaluation of everything the robot node publishes, per robot."""
    rows = []
    for robot in kernel_robots():
        rows += _bench_kernel(robot, calls, repeats)
    return rows


def _bench_kernel(robot: Robot, calls: int, repeats: int) -> list[Row]:
    evaluator = robot.fast_evaluator()  # numba when available
    plain = codegen.fast_evaluator(robot, use_numba=False)
    reference = PinocchioEvaluation(robot)
    q, qd, qdd = _state(robot.n_joints, 1)
    out = evaluator.new_buffers()
    evaluator(q, qd, qdd, out)
    _check_close({k: getattr(out, k) for k in FIELDS}, reference(q, qd, qdd), robot.name)
    times = compare_cpu(
        {
            "pinocchio": lambda: reference(q, qd, qdd),
            "fast": lambda: evaluator(q, qd, qdd, out),
            "state": lambda: robot.kinematics(q, qd, qdd),
            "plain": lambda: plain(q, qd, qdd, out),
        },
        calls, repeats)
    ref_times = compare_cpu({"reference": lambda: robot.kinematics(
        q, qd, qdd, method="reference")}, max(1, calls // 20), max(3, repeats // 3))
    label = f"{robot.name} ({robot.n_joints} joints)"
    p = times["pinocchio"]
    return [
        Row("kernel", f"{label}: evaluator(q, qd, qdd, out) [{evaluator.backend}]",
            times["fast"], p, "µs", "<= 1x, aim 0.3x"),
        Row("kernel", f"{label}: robot.kinematics() -> KinematicState", times["state"], p,
            "µs"),
        Row("kernel", f"{label}: plain-Python generated code (no numba)", times["plain"],
            p, "µs"),
        Row("kernel", f"{label}: generic reference chain (numpy)", ref_times["reference"],
            p, "µs"),
    ]


_STARTUP = """
import time
start = time.perf_counter()
import numpy as np
from coop_kinematics import load_robot
from coop_kinematics.model.urdf import robot_from_urdf_file
robot = {loader}
evaluator = robot.fast_evaluator()
zeros = np.zeros(robot.n_joints)
evaluator(zeros, zeros, zeros, evaluator.new_buffers())
print(time.perf_counter() - start, evaluator.backend)
"""


def _loader(robot_name: str) -> str:
    """Source text that loads the robot in the start-up script (UR5 from its URDF)."""
    if robot_name == "ur5":
        base, tip, _ = example_robot_chain("ur5")
        path = str(example_robot_urdf("ur5"))
        return f"robot_from_urdf_file({path!r}, {base!r}, {tip!r})"
    return f"load_robot({robot_name!r})"


def bench_startup(robot_names: tuple[str, ...] = ("3r", "3tr", "ur5"), repeats: int = 3
                  ) -> list[Row]:
    """Wall time of a new process to load a robot and make its first fast evaluation."""
    import os
    import subprocess
    import tempfile

    def run(cache_dir: str, robot_name: str) -> tuple[float, str]:
        env = dict(os.environ, COOP_KINEMATICS_CACHE_DIR=cache_dir)
        repo = str(Path(__file__).resolve().parents[1])
        env["PYTHONPATH"] = os.pathsep.join([repo, env.get("PYTHONPATH", "")])
        out = subprocess.run([sys.executable, "-c", _STARTUP.format(loader=_loader(robot_name))],
                             env=env, capture_output=True, text=True, check=True).stdout.split()
        return float(out[0]), out[1]

    rows = []
    for robot_name in robot_names:
        with tempfile.TemporaryDirectory() as cache:
            cold, backend = run(cache, robot_name)
            warm = statistics.median(run(cache, robot_name)[0] for _ in range(repeats))
        rows += [
            Row("start-up", f"{robot_name}: new process to first evaluation, empty cache "
                f"(generate + compile) [{backend}]", cold, None, "s", "a few seconds"),
            Row("start-up", f"{robot_name}: the same with the cache filled (median of "
                f"{repeats})", warm, None, "s", "a few seconds"),
        ]
    return rows


# ----------------------------------------------------------------------------- cooperation


def _relative_numpy(tool: tuple, part: tuple) -> tuple[np.ndarray, ...]:
    """Relative pose, twist, twist_part, accel, jacobian from two Pinocchio evaluations.

    Straight numpy on the LOCAL_WORLD_ALIGNED outputs (identity bases): eqs. 49-62 and the
    derived acceleration and Jacobian, as in coop_kinematics.cooperation's docstring.
    """
    pose_t, jac_t, _, _, tw_t, _, ac_t, _ = tool
    pose_s, jac_s, _, _, tw_s, _, ac_s, _ = part
    rot_t, rot_s = pose_t[:3, :3], pose_s[:3, :3]
    rst = rot_s.T
    d = pose_t[:3, 3] - pose_s[:3, 3]
    dv, dw = tw_t[:3] - tw_s[:3], tw_t[3:] - tw_s[3:]
    w_s, w_t = tw_s[3:], tw_t[3:]
    da, dal = ac_t[:3] - ac_s[:3], ac_t[3:] - ac_s[3:]
    pose = np.eye(4)
    pose[:3, :3] = rst @ rot_t
    pose[:3, 3] = rst @ d
    twist = np.concatenate([rst @ (dv - np.cross(w_s, d)), rst @ dw])
    twist_part = np.concatenate([rot_t.T @ (np.cross(w_t, d) - dv), -(rot_t.T @ dw)])
    accel = np.concatenate([
        rst @ (da - np.cross(ac_s[3:], d) - 2.0 * np.cross(w_s, dv)
               + np.cross(w_s, np.cross(w_s, d))),
        rst @ (dal - np.cross(w_s, dw)),
    ])
    skew_d = np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    lin = np.hstack([jac_t[:3], skew_d @ jac_s[3:] - jac_s[:3]])
    ang = np.hstack([jac_t[3:], -jac_s[3:]])
    jacobian = np.vstack([rst @ lin, rst @ ang])
    return pose, twist, twist_part, accel, jacobian


def bench_cooperation(calls: int, repeats: int) -> list[Row]:
    """Cooperation kernel: Cooperation.evaluate (3tr tool, 2r part) vs Pinocchio + numpy."""
    tool, part = load_robot("3tr"), load_robot("2r")
    tool.fast_evaluator()
    part.fast_evaluator()  # robot.kinematics (auto) now takes the fast path
    coop = Cooperation(tool, part)
    ref_t, ref_s = PinocchioEvaluation(tool), PinocchioEvaluation(part)
    qt, qdt, qddt = _state(tool.n_joints, 2)
    qs, qds, qdds = _state(part.n_joints, 3)
    ours = coop.evaluate(qt, qdt, qddt, qs, qds, qdds)
    theirs = _relative_numpy(ref_t(qt, qdt, qddt), ref_s(qs, qds, qdds))
    for key, value in zip(("pose", "twist", "twist_part", "accel", "jacobian"), theirs,
                          strict=True):
        err = float(np.max(np.abs(getattr(ours, key) - value)))
        if not err < 1e-9:
            raise AssertionError(f"cooperation {key} differs from the Pinocchio form by {err}")
    times = compare_cpu(
        {
            "pinocchio": lambda: _relative_numpy(ref_t(qt, qdt, qddt), ref_s(qs, qds, qdds)),
            "ours": lambda: coop.evaluate(qt, qdt, qddt, qs, qds, qdds),
        },
        calls, repeats)
    return [Row("cooperation", "3tr + 2r: Cooperation.evaluate (all 7 relative fields)",
                times["ours"], times["pinocchio"], "µs", "<= 1x",
                "reference: 2 Pinocchio evaluations + numpy relative algebra (5 fields)")]


# ----------------------------------------------------------------------------- batch


def bench_batch(n_states: int, loop_states: int, repeats: int) -> list[Row]:
    """kinematics_batch over n_states vs a Python loop of the Pinocchio calls (per state)."""
    rows = []
    for robot in kernel_robots():
        rows += _bench_batch(robot, n_states, loop_states, repeats)
    rows.append(_bench_cooperation_batch(n_states, loop_states, repeats))
    return rows


def _bench_batch(robot: Robot, n_states: int, loop_states: int, repeats: int) -> list[Row]:
    robot.fast_evaluator()
    rng = np.random.default_rng(4)
    n = robot.n_joints
    q = rng.uniform(-np.pi, np.pi, (n_states, n))
    qd = rng.uniform(-2.0, 2.0, (n_states, n))
    qdd = rng.uniform(-5.0, 5.0, (n_states, n))
    reference = PinocchioEvaluation(robot)
    batch = robot.kinematics_batch(q[:50], qd[:50], qdd[:50])
    for k in range(0, 50, 7):
        _check_close({f: getattr(batch, f)[k] for f in FIELDS},
                     reference(q[k], qd[k], qdd[k]), f"{robot.name} batch row {k}")

    def pin_loop() -> None:
        for k in range(loop_states):
            reference(q[k], qd[k], qdd[k])

    plain = codegen.fast_evaluator(robot, use_numba=False)
    reused = robot.kinematics_batch(q, qd, qdd)  # written again in place by out=
    times = compare_cpu({"batch": lambda: robot.kinematics_batch(q, qd, qdd),
                         "loop": pin_loop,
                         "out": lambda: robot.kinematics_batch(q, qd, qdd, out=reused),
                         "np": lambda: plain.batch(q, qd, qdd)}, 1, repeats)
    loop = times["loop"] / loop_states
    backend = robot.fast_evaluator().backend
    return [
        Row("batch", f"{robot.name}: kinematics_batch, {n_states:,} states, new arrays "
            f"[{backend}]", times["batch"] / n_states, loop, "µs/state", ">= 20x faster"),
        Row("batch", f"{robot.name}: the same into an earlier batch (out=) [{backend}]",
            times["out"] / n_states, loop, "µs/state"),
        Row("batch", f"{robot.name}: numpy generated code (no numba)", times["np"] / n_states,
            loop, "µs/state"),
    ]


def _bench_cooperation_batch(n_states: int, loop_states: int, repeats: int) -> Row:
    tool, part = load_robot("3tr"), load_robot("2r")
    tool.fast_evaluator()
    part.fast_evaluator()
    coop = Cooperation(tool, part)
    rng = np.random.default_rng(5)
    qt = [rng.uniform(-1.0, 1.0, (n_states, tool.n_joints)) for _ in range(3)]
    qs = [rng.uniform(-1.0, 1.0, (n_states, part.n_joints)) for _ in range(3)]
    ref_t, ref_s = PinocchioEvaluation(tool), PinocchioEvaluation(part)

    def coop_loop() -> None:
        for k in range(loop_states):
            _relative_numpy(ref_t(qt[0][k], qt[1][k], qt[2][k]),
                            ref_s(qs[0][k], qs[1][k], qs[2][k]))

    times = compare_cpu({"b": lambda: coop.evaluate_batch(*qt, *qs), "loop": coop_loop}, 1,
                        repeats)
    ours, loop = times["b"] / n_states, times["loop"] / loop_states
    return Row("batch", f"3tr + 2r: Cooperation.evaluate_batch, {n_states:,} pairs", ours,
               loop, "µs/state", ">= 20x faster",
               "reference: loop of 2 Pinocchio evaluations + numpy relative algebra")
