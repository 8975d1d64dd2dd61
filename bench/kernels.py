"""Kernel, cooperation and batch benchmarks: ours against Pinocchio, same run.

Every figure is a median of process CPU time (``time.process_time``) over repeats; ours and
the reference alternate repeat by repeat, so a noisy neighbour slows both alike. Before
timing, each pair is checked to give the same numbers (to 1e-9), so the comparison is of
equal work. The rows are the calls users type (``robot.kinematics``,
``robot.kinematics_batch``, ``Cooperation.evaluate``) beside the evaluator-into-buffer calls
the nodes make. Rows that need another process (without numba; the first call of a fresh
process) run this file as a subprocess (``python bench/kernels.py first-batch|no-numba``),
which times Pinocchio in the same subprocess.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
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
from coop_kinematics.kinematics.state import KINEMATIC_FIELDS

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL
FIELDS = KINEMATIC_FIELDS
ROBOTS = ("3r", "3tr", "2r", "ur5", "panda")
ARMS = ("ur5", "panda")
REPO = Path(__file__).resolve().parents[1]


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
    headline: bool = False  # also printed first, in the headline table of bench/run.py

    @property
    def ratio(self) -> float | None:
        return None if self.reference in (None, 0.0) else self.ours / self.reference


def compare_cpu(functions: dict[str, Callable[[], object]], calls: int, repeats: int
                ) -> dict[str, float]:
    """Median CPU time per call (µs) of each function, repeats interleaved."""
    samples: dict[str, list[float]] = {name: [] for name in functions}
    for fn in functions.values():  # warm up (caches, the pools of reused memory)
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
    """The Pinocchio calls equivalent to one evaluation of a frame (every KinematicState field).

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


def bench_robot(name: str) -> Robot:
    """A seed robot, or a real arm from its URDF in example-robot-data ("ur5": 6 joints,
    "panda": 7)."""
    if name in ARMS:
        base, tip, _ = example_robot_chain(name)
        return load_robot(example_robot_urdf(name), base_link=base, tip_link=tip)
    return load_robot(name)


def _state(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n), rng.uniform(-5.0, 5.0, n))


def _states(n: int, count: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, (count, n)), rng.uniform(-2.0, 2.0, (count, n)),
            rng.uniform(-5.0, 5.0, (count, n)))


def _check_close(ours: object, theirs: tuple, what: str) -> None:
    for key, value in zip(FIELDS, theirs, strict=True):
        mine = getattr(ours, key)
        expected = np.asarray(value).reshape(np.shape(mine))
        err = float(np.max(np.abs(mine - expected)))
        if not err < 1e-9:
            raise AssertionError(f"{what}: {key} differs from Pinocchio by {err:.3g}")


# ----------------------------------------------------------------------------- kernel


def bench_kernels(calls: int, repeats: int) -> list[Row]:
    """One state: the front-door call, the node's call into a buffer, the reference."""
    rows = []
    for name in ROBOTS:
        rows += _bench_kernel(bench_robot(name), calls, repeats)
    rows += _subprocess_rows(["no-numba", str(calls), str(repeats)], no_numba=True)
    return rows


def _bench_kernel(robot: Robot, calls: int, repeats: int) -> list[Row]:
    evaluator = robot.evaluator()
    reference = PinocchioEvaluation(robot)
    q, qd, qdd = _state(robot.n_joints, 1)
    row = evaluator.new_row()
    evaluator.evaluate_into(q, qd, qdd, row)
    _check_close(evaluator.view(row), reference(q, qd, qdd), robot.name)
    _check_close(robot.kinematics(q, qd, qdd), reference(q, qd, qdd), robot.name)

    def call_and_read() -> tuple:  # what a user types: the call, then the eight fields
        st = robot.kinematics(q, qd, qdd)
        return (st.pose, st.jacobian, st.jacobian_local, st.jacobian_dot, st.twist,
                st.twist_local, st.accel, st.accel_local)

    times = compare_cpu(
        {
            "pinocchio": lambda: reference(q, qd, qdd),
            "kinematics": lambda: robot.kinematics(q, qd, qdd),
            "read": call_and_read,
            "into": lambda: evaluator.evaluate_into(q, qd, qdd, row),
        },
        calls, repeats)
    ref_times = compare_cpu({"reference": lambda: robot.kinematics(
        q, qd, qdd, method="reference")}, max(1, calls // 20), max(3, repeats // 3))
    label = f"{robot.name} ({robot.n_joints} joints)"
    p = times["pinocchio"]
    backend = evaluator.backend
    return [
        Row("kernel", f"{label}: st = robot.kinematics(q, qd, qdd), then read its eight fields "
            f"(st.pose, st.jacobian, ..., st.accel_local) [{backend}]", times["read"], p, "µs",
            "<= 0.5x", "reference: the Pinocchio calls that give the same eight arrays",
            headline=True),
        Row("kernel", f"{label}: robot.kinematics(q, qd, qdd) -> KinematicState, no field read",
            times["kinematics"], p, "µs", "<= 0.5x"),
        Row("kernel", f"{label}: evaluator.evaluate_into(q, qd, qdd, row) [{backend}]",
            times["into"], p, "µs", "<= 1x, aim 0.3x"),
        Row("kernel", f"{label}: method='reference' (the sweep in plain floats)",
            ref_times["reference"], p, "µs"),
    ]


def no_numba_rows(calls: int, repeats: int) -> list[Row]:
    """(In a process with COOP_KINEMATICS_NO_NUMBA=1.) The default call is then the
    generated plain-Python code; per robot, one state, then a 100,000-state batch."""
    rows = []
    for name in ROBOTS:
        robot = bench_robot(name)
        evaluator = robot.evaluator()
        assert evaluator.backend == "python", evaluator
        reference = PinocchioEvaluation(robot)
        q, qd, qdd = _state(robot.n_joints, 1)
        _check_close(robot.kinematics(q, qd, qdd), reference(q, qd, qdd), robot.name)
        times = compare_cpu({"pinocchio": lambda: reference(q, qd, qdd),  # noqa: B023
                             "kinematics": lambda: robot.kinematics(q, qd, qdd)},  # noqa: B023
                            max(1, calls // 2), repeats)
        target = "<= 3x" if name in ARMS else ""
        rows.append(Row("kernel", f"{robot.name}: COOP_KINEMATICS_NO_NUMBA=1: "
                        f"robot.kinematics(q, qd, qdd) [python]", times["kinematics"],
                        times["pinocchio"], "µs", target))
    return rows


# ----------------------------------------------------------------------------- start-up


_STARTUP = """
import time
start = time.perf_counter()
import numpy as np
from coop_kinematics import load_robot
robot = load_robot({loader})
zeros = np.zeros(robot.n_joints)
state = robot.kinematics(zeros, zeros, zeros)
print(time.perf_counter() - start, robot.evaluator().backend)
"""


def _loader(robot_name: str) -> str:
    """Arguments of load_robot in the start-up script (UR5 from its URDF)."""
    if robot_name in ARMS:
        base, tip, _ = example_robot_chain(robot_name)
        path = str(example_robot_urdf(robot_name))
        return f"{path!r}, base_link={base!r}, tip_link={tip!r}"
    return repr(robot_name)


def _environment(**extra: str) -> dict[str, str]:
    env = dict(os.environ, **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return env


def bench_startup(robot_names: tuple[str, ...] = ("3r", "3tr", "ur5"), repeats: int = 3
                  ) -> list[Row]:
    """Wall time of a new process to load a robot and make its first kinematics() call."""
    import tempfile

    def run(cache_dir: str, robot_name: str) -> tuple[float, str]:
        env = _environment(COOP_KINEMATICS_CACHE_DIR=cache_dir)
        out = subprocess.run([sys.executable, "-c", _STARTUP.format(loader=_loader(robot_name))],
                             env=env, capture_output=True, text=True, check=True).stdout.split()
        return float(out[0]), out[1]

    rows = []
    for robot_name in robot_names:
        with tempfile.TemporaryDirectory() as cache:
            cold, backend = run(cache, robot_name)
            warm = statistics.median(run(cache, robot_name)[0] for _ in range(repeats))
        rows += [
            Row("start-up", f"{robot_name}: new process to the first robot.kinematics(), empty "
                f"cache (generate + compile) [{backend}]", cold, None, "s", "a few seconds"),
            Row("start-up", f"{robot_name}: the same with the cache filled (median of "
                f"{repeats})", warm, None, "s", "a few seconds"),
        ]
    return rows


# ----------------------------------------------------------------------------- cooperation


def _relative_numpy(tool: tuple, part: tuple) -> tuple[np.ndarray, ...]:
    """Relative pose, twist, twist_part, accel, jacobian from two Pinocchio evaluations.

    Straight numpy on the LOCAL_WORLD_ALIGNED outputs (identity bases): eqs. 49-62 and the
    derived acceleration and Jacobian, as in coop_kinematics/cooperation/relative.py.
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
    """Cooperation (3tr tool, 2r part): evaluate, evaluate_into a row, combine_into."""
    tool, part = load_robot("3tr"), load_robot("2r")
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
    row = coop.new_relative_row()
    tool_row = tool.kinematics(qt, qdt, qddt).row
    part_row = part.kinematics(qs, qds, qdds).row
    times = compare_cpu(
        {
            "pinocchio": lambda: _relative_numpy(ref_t(qt, qdt, qddt), ref_s(qs, qds, qdds)),
            "ours": lambda: coop.evaluate(qt, qdt, qddt, qs, qds, qdds),
            "into": lambda: coop.evaluate_into(qt, qdt, qddt, qs, qds, qdds, row),
            "combine": lambda: coop.combine_into(tool_row, part_row, row),
        },
        calls, repeats)
    note = "reference: 2 Pinocchio evaluations + numpy relative algebra (5 fields)"
    p = times["pinocchio"]
    return [
        Row("cooperation", f"3tr + 2r: Cooperation.evaluate (all 7 relative fields) "
            f"[{coop.backend}]", times["ours"], p, "µs", "<= 1x", note),
        Row("cooperation", "3tr + 2r: Cooperation.evaluate_into(..., row) (the node's call)",
            times["into"], p, "µs", "", note),
        Row("cooperation", "3tr + 2r: combine_into(tool_row, part_row, row) (the generated "
            "relative kernel alone)", times["combine"], p, "µs", "", note),
    ]


# ----------------------------------------------------------------------------- batch


def _pinocchio_loop_per_state(reference: PinocchioEvaluation, q: np.ndarray, qd: np.ndarray,
                              qdd: np.ndarray, loop_states: int) -> float:
    start = time.process_time()
    for k in range(loop_states):
        reference(q[k], qd[k], qdd[k])
    return (time.process_time() - start) / loop_states * 1e6


def bench_new_memory(n_states: int, columns: int, repeats: int) -> list[Row]:
    """What new memory costs on this machine: N rows of ``columns`` doubles (a UR5 batch)
    from np.empty and written once, against writing an array already written."""
    written = np.empty((n_states, columns))
    written.fill(1.0)

    def fresh() -> None:
        np.empty((n_states, columns)).fill(1.0)

    times = compare_cpu({"fresh": fresh, "again": lambda: written.fill(2.0)}, 1, repeats)
    return [Row("batch", f"machine: {n_states:,} rows of {columns} doubles, new memory "
                "(np.empty, then fill)", times["fresh"] / n_states, times["again"] / n_states,
                "µs/state", "", "reference: filling the same array again")]


def bench_batch(n_states: int, loop_states: int, repeats: int, fresh_runs: int) -> list[Row]:
    """kinematics_batch over n_states vs a Python loop of the Pinocchio calls (per state)."""
    rows = bench_new_memory(n_states, 148, repeats)
    for name in ROBOTS:
        rows += _bench_batch(bench_robot(name), n_states, loop_states, repeats)
        rows += _first_batch_rows(name, n_states, loop_states, fresh_runs)
    rows.append(_bench_cooperation_batch(n_states, loop_states, repeats))
    return rows


def _bench_batch(robot: Robot, n_states: int, loop_states: int, repeats: int) -> list[Row]:
    q, qd, qdd = _states(robot.n_joints, n_states, 4)
    reference = PinocchioEvaluation(robot)
    batch = robot.kinematics_batch(q[:50], qd[:50], qdd[:50])
    for k in range(0, 50, 7):
        _check_close(batch[k], reference(q[k], qd[k], qdd[k]), f"{robot.name} batch row {k}")

    def pin_loop() -> None:
        for k in range(loop_states):
            reference(q[k], qd[k], qdd[k])

    memory = robot.evaluator().batch_memory

    def fresh_memory() -> None:  # as when every result is kept: nothing to reuse
        memory.clear()
        robot.kinematics_batch(q, qd, qdd)

    reused = robot.kinematics_batch(q, qd, qdd)  # written again in place by out=
    times = compare_cpu({"batch": lambda: robot.kinematics_batch(q, qd, qdd),
                         "loop": pin_loop,
                         "kept": fresh_memory,
                         "out": lambda: robot.kinematics_batch(q, qd, qdd, out=reused)},
                        1, repeats)
    loop = times["loop"] / loop_states
    backend = robot.evaluator().backend
    return [
        Row("batch", f"{robot.name}: robot.kinematics_batch, {n_states:,} states, later calls "
            f"[{backend}]", times["batch"] / n_states, loop, "µs/state", ">= 40x faster",
            "each result dropped before the next call: its memory is reused"),
        Row("batch", f"{robot.name}: the same in new memory each call (as when every result "
            "is kept)",
            times["kept"] / n_states, loop, "µs/state"),
        Row("batch", f"{robot.name}: the same into an earlier batch (out=)",
            times["out"] / n_states, loop, "µs/state"),
    ]


def first_batch(name: str, n_states: int, loop_states: int) -> dict[str, float]:
    """(In a fresh process, disk cache filled.) What a user types: ``load_robot`` (its wall
    time: it loads the tip's compiled evaluator), then the first ``kinematics_batch`` call
    (CPU time per state), and the Pinocchio loop."""
    start = time.perf_counter()
    robot = bench_robot(name)
    result = {"load_robot": time.perf_counter() - start}
    q, qd, qdd = _states(robot.n_joints, n_states, 4)
    start = time.process_time()
    robot.kinematics_batch(q, qd, qdd)
    result["first"] = (time.process_time() - start) / n_states * 1e6
    reference = PinocchioEvaluation(robot)
    _pinocchio_loop_per_state(reference, q, qd, qdd, 200)  # warm up
    result["loop"] = _pinocchio_loop_per_state(reference, q, qd, qdd, loop_states)
    return result


def _first_batch_rows(name: str, n_states: int, loop_states: int, runs: int) -> list[Row]:
    """Fresh processes, disk cache filled by this run: median of ``runs`` each."""
    firsts, loops, loads = [], [], []
    for _ in range(runs):
        out = subprocess.run([sys.executable, __file__, "first-batch", name, str(n_states),
                              str(loop_states)], env=_environment(), capture_output=True,
                             text=True, check=True).stdout
        values = json.loads(out.strip().splitlines()[-1])
        firsts.append(values["first"])
        loops.append(values["loop"])
        loads.append(values["load_robot"])
    return [
        Row("batch", f"{name}: the first robot.kinematics_batch of a fresh process, warm disk "
            f"cache (median of {runs})", statistics.median(firsts), statistics.median(loops),
            "µs/state", ">= 10x faster", "load_robot loaded the compiled code: next row; "
            "issue 13's 20x is withdrawn on this VM, docs/benchmarks.md says why",
            headline=True),
        Row("batch", f"{name}: load_robot before it, in that fresh process (wall; imports "
            f"numba, loads the tip's cached code)", statistics.median(loads), None, "s"),
    ]


def no_numba_batch_rows(n_states: int, loop_states: int, repeats: int) -> list[Row]:
    """(With COOP_KINEMATICS_NO_NUMBA=1.) kinematics_batch as numpy columns."""
    rows = []
    for name in ROBOTS:
        robot = bench_robot(name)
        q, qd, qdd = _states(robot.n_joints, n_states, 4)
        reference = PinocchioEvaluation(robot)
        times = compare_cpu({"batch": lambda: robot.kinematics_batch(q, qd, qdd)},  # noqa: B023
                            1, repeats)
        loop = statistics.median(_pinocchio_loop_per_state(reference, q, qd, qdd, loop_states)
                                 for _ in range(3))
        rows.append(Row("batch", f"{name}: COOP_KINEMATICS_NO_NUMBA=1: robot.kinematics_batch, "
                        f"{n_states:,} states [numpy columns]", times["batch"] / n_states,
                        loop, "µs/state"))
    return rows


def _bench_cooperation_batch(n_states: int, loop_states: int, repeats: int) -> Row:
    tool, part = load_robot("3tr"), load_robot("2r")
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
    return Row("batch", f"3tr + 2r: Cooperation.evaluate_batch, {n_states:,} pairs "
               f"[{coop.backend}]", ours, loop, "µs/state", ">= 20x faster",
               "reference: loop of 2 Pinocchio evaluations + numpy relative algebra")


# ----------------------------------------------------------------------------- subprocesses


def _subprocess_rows(arguments: list[str], no_numba: bool) -> list[Row]:
    env = _environment(**({"COOP_KINEMATICS_NO_NUMBA": "1"} if no_numba else {}))
    out = subprocess.run([sys.executable, __file__, *arguments], env=env, capture_output=True,
                         text=True, check=True).stdout
    return [Row(**row) for row in json.loads(out.strip().splitlines()[-1])]


def bench_no_numba_batch(n_states: int, loop_states: int, repeats: int) -> list[Row]:
    """The batch rows without numba (a subprocess with COOP_KINEMATICS_NO_NUMBA=1)."""
    return _subprocess_rows(["no-numba-batch", str(n_states), str(loop_states), str(repeats)],
                            no_numba=True)


def main(argv: list[str]) -> int:
    command, *args = argv
    if command == "first-batch":
        name, n_states, loop_states = args[0], int(args[1]), int(args[2])
        print(json.dumps(first_batch(name, n_states, loop_states)))
    elif command == "no-numba":
        rows = no_numba_rows(int(args[0]), int(args[1]))
        print(json.dumps([row.__dict__ for row in rows]))
    elif command == "no-numba-batch":
        rows = no_numba_batch_rows(int(args[0]), int(args[1]), int(args[2]))
        print(json.dumps([row.__dict__ for row in rows]))
    else:
        raise SystemExit(f"unknown command {command!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
