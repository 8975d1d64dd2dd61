"""cooperative_servo benchmarks: CPU per servo period, and the 1 kHz loop through processes.

- ``bench_servo_cpu``: ``CooperativeServo.step`` (one period with a live twist command:
  relative kinematics, SVD, damped solve, limits, ramp) for the seed pair 3TR + 2R and for the
  redundant UR5 + Panda pair (13 joints, with the null-space task), against the bare minimum
  measured in the same run: ``Cooperation.evaluate`` plus ``numpy.linalg.lstsq`` of the same
  Jacobian and twist (an undamped, unlimited solve).
- ``bench_servo_collision_cpu``: the same step for UR5 + Panda with 60 damper rows from a
  source that returns them ready-made (the collision query itself is the collision model's
  benchmark: this is the servo's part of such a period), once with rows that the spare joints
  satisfy (s* = 1: the stage-2 QP) and once with rows that also slow the task (s* = 0.5: QP,
  LP, QP), against the step without a collision source in the same run; and the constrained
  solve alone (``ConstrainedSolver.solve`` on that period's inputs), against the step.
- ``compare_qp_solvers`` (``python bench/servo_bench.py --solvers``, not in ``make bench``):
  the candidates for the solve on its own problems (DAQP, ProxSuite, OSQP, and through
  qpsolvers), where installed; the figures and the choice are in docs/ros-interface-servo.md.
- ``bench_servo_e2e``: two robot stand-ins (bench/joint_publisher.py) at 1 kHz and the servo
  at ``publish_period`` 1 ms in separate processes, this process sending a twist command at
  50 Hz and receiving every command. The servo publishes ``command_out_type: trajectory``,
  whose point holds ``q + qd dt`` and ``qd``: that names the joint state each command was
  computed from, and that state's header stamp is its publish time, so the latency is
  command receipt minus that stamp (one clock: one machine). Inputs lost: the publishers'
  exact counts against the servo's accepted counts in its final /diagnostics.
"""

from __future__ import annotations

import gc
import json
import math
import sys
import time

import numpy as np
from kernels import Row, compare_cpu
from nodes import REPO, Driver, _console, _start, _start_with_stdout, _stop, process_cpu_seconds
from pinocchio_reference import example_robot_chain, example_robot_urdf

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.ros.cooperation_node import base_pose_matrix
from coop_kinematics.ros.qos import output_qos
from coop_kinematics.ros.servo_demo import DEMO_LIMITS, PART_BASE, START
from coop_kinematics.servo import CooperativeServo, JointLimitSet, ServoConfig, twist_command
from coop_kinematics.servo.law import mid_range_velocity, solve_relative_velocity
from coop_kinematics.servo.limits import acceleration_ramp, motion_bounds

SECOND = 1_000_000_000


def _seed_servo(collision=None) -> tuple[CooperativeServo, np.ndarray, np.ndarray]:
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       base_pose_matrix(PART_BASE))
    limits = JointLimitSet(*(DEMO_LIMITS[f"tool_{k}_limits"] + DEMO_LIMITS[f"part_{k}_limits"] * 2
                             for k in ("lower", "upper", "velocity", "acceleration")))
    return (CooperativeServo(coop, limits, ServoConfig(period_s=0.001), collision=collision),
            np.array(START["tool"]), np.array(START["part"]))


def _arm_servo(collision=None) -> tuple[CooperativeServo, np.ndarray, np.ndarray]:
    robots = [load_robot(str(example_robot_urdf(name)), base_link=example_robot_chain(name)[0],
                         tip_link=example_robot_chain(name)[1]) for name in ("ur5", "panda")]
    coop = Cooperation(*robots, np.eye(4), base_pose_matrix([0.9, 0.0, 0.0, 0.0, 0.0, math.pi]))
    n = coop.n_joints
    limits = JointLimitSet(np.full(n, -2.8), np.full(n, 2.8), np.full(n, 2.0), np.full(n, 10.0))
    return (CooperativeServo(coop, limits, ServoConfig(period_s=0.001), collision=collision),
            np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2]),
            np.array([0.1, 0.3, -0.2, -2.0, 0.1, 2.2, 0.5]))


def bench_servo_cpu(calls: int, repeats: int) -> list[Row]:
    """CPU per servo period against evaluate + lstsq, for the seed pair and a redundant pair;
    then :func:`bench_servo_collision_cpu`."""
    rows = []
    v = [0.01, -0.005, 0.008, 0.02, -0.03, 0.05]
    for label, make in (("3tr + 2r (6 joints)", _seed_servo),
                        ("UR5 + Panda (13 joints, null-space task)", _arm_servo)):
        servo, q_tool, q_part = make()
        now = 10 * SECOND
        servo.accept(twist_command(now, "part", v, "part", "tool"), now)
        coop, twist = servo.cooperation, np.array(v)
        for _ in range(1000):  # past the acceleration ramp from rest
            step = servo.step(now, q_tool, q_part, True)
        jac = coop.evaluate(q_tool, None, None, q_part, None, None).jacobian
        if not np.allclose(jac @ step.qd, twist, rtol=0, atol=1e-9):
            raise AssertionError(f"servo {label}: the step does not produce the twist")
        times = compare_cpu({
            "reference": lambda coop=coop, q_tool=q_tool, q_part=q_part, twist=twist:
                np.linalg.lstsq(coop.evaluate(q_tool, None, None, q_part, None, None).jacobian,
                                twist, rcond=None),
            "servo": lambda servo=servo, now=now, q_tool=q_tool, q_part=q_part:
                servo.step(now, q_tool, q_part, True),
        }, calls, repeats)
        rows.append(Row("servo", f"{label}: CooperativeServo.step, one period", times["servo"],
                        times["reference"], "µs/period", "",
                        "reference: Cooperation.evaluate + numpy.linalg.lstsq of the same J, v "
                        "(undamped, no limits)"))
        rows.append(Row("servo", f"{label}: the same against a 1 kHz period", times["servo"],
                        1000.0, "µs/period", "< 1x (fits the period)"))
    return rows + bench_servo_collision_cpu(calls, repeats)


class FixedRows:
    """A collision source that returns the same damper rows every period (no query)."""

    influence_distance, safety_distance, gain = 0.05, 0.01, 0.1

    def __init__(self, a: np.ndarray, b: np.ndarray) -> None:
        self.A, self.b = a, b
        self.distance = np.full(b.size, 0.03)
        self.pairs = tuple((f"tool/{i}", f"part/{i}") for i in range(b.size))
        self.min_distance, self.closest_pair = 0.03, self.pairs[0]

    def damper_rows(self, q_tool: np.ndarray, q_part: np.ndarray) -> FixedRows:
        return self


def damper_rows_for(servo: CooperativeServo, q_tool: np.ndarray, q_part: np.ndarray,
                    twist: np.ndarray, pairs: int, slowed: bool) -> FixedRows:
    """``pairs`` rows ``A qd >= b`` of point-Jacobian shape (a unit normal times the tool
    tip's or the part tip's linear Jacobian), three of them broken by the plain solution (the
    spare joints must satisfy them); with ``slowed``, one more that caps the task at s = 0.5."""
    rng = np.random.default_rng(1)
    coop = servo.cooperation
    tool = coop.tool_robot.kinematics(q_tool).jacobian[:3]
    part = coop.part_robot.kinematics(q_part).jacobian[:3]
    jac = coop.evaluate(q_tool, None, None, q_part, None, None).jacobian
    qd_plain = np.linalg.lstsq(jac, twist, rcond=None)[0]
    normals = rng.normal(size=(pairs, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    a = np.zeros((pairs, servo.n_joints))
    a[: pairs // 2, : servo.n_tool] = normals[: pairs // 2] @ tool
    a[pairs // 2:, servo.n_tool:] = normals[pairs // 2:] @ part
    margin = np.where(np.arange(pairs) < 3, 0.002, -rng.uniform(0.01, 0.1, pairs))
    b = a @ qd_plain + margin
    if slowed:
        w = twist / np.linalg.norm(twist)
        a[-1] = -(jac.T @ w)  # a . qd = -s |v| >= -|v| / 2: s <= 0.5
        b[-1] = -0.5 * np.linalg.norm(twist)
    return FixedRows(np.ascontiguousarray(a), b)


def bench_servo_collision_cpu(calls: int, repeats: int, pairs: int = 60) -> list[Row]:
    """The servo's part of a period with ``pairs`` damper rows (see the module docstring)."""
    v = np.array([0.01, -0.005, 0.008, 0.02, -0.03, 0.05])
    now = 10 * SECOND
    plain, q_tool, q_part = _arm_servo()
    functions = {"no collision source": plain}
    for slowed in (False, True):
        rows = damper_rows_for(plain, q_tool, q_part, v, pairs, slowed)
        functions[f"{pairs} rows, s* {'0.5' if slowed else '1'}"] = _arm_servo(rows)[0]
    steps = {}
    for name, servo in functions.items():
        servo.accept(twist_command(now, "part", v, "part", "tool"), now)
        for _ in range(1000):  # past the acceleration ramp from rest
            steps[name] = servo.step(now, q_tool, q_part, True)
    for name, step in steps.items():
        expected = 0.5 if name.endswith("0.5") else 1.0
        if abs(step.task_scale - expected) > 1e-9 or (name != "no collision source"
                                                       and step.active_constraints < 3):
            raise AssertionError(f"{name}: s* {step.task_scale}, "
                                 f"{step.active_constraints} constraints active")
    servo = functions[f"{pairs} rows, s* 0.5"]
    solve_inputs = _solve_inputs(servo, q_tool, q_part, v)
    times = compare_cpu({
        **{name: lambda servo=servo: servo.step(now, q_tool, q_part, True)
           for name, servo in functions.items()},
        "solve alone": lambda: servo.solver.solve(*solve_inputs),
    }, calls, repeats)
    label = f"UR5 + Panda, {pairs} damper rows"
    rows = [Row("servo", f"{label}, spare joints keep s* = 1: CooperativeServo.step",
                times[f"{pairs} rows, s* 1"], times["no collision source"], "µs/period", "",
                "reference: the same step without a collision source; rows ready-made "
                "(the collision query is the collision model's benchmark)"),
            Row("servo", f"{label}, the task slowed to s* = 0.5 (QP, LP, QP): "
                "CooperativeServo.step", times[f"{pairs} rows, s* 0.5"],
                times["no collision source"], "µs/period", "",
                "reference: the same step without a collision source"),
            Row("servo", f"{label}, s* = 0.5: the constrained solve alone "
                "(ConstrainedSolver.solve)", times["solve alone"],
                times[f"{pairs} rows, s* 0.5"], "µs/period", "",
                "reference: the whole step (ratio = the solve's share)"),
            Row("servo", f"{label}, s* = 0.5: the step against the 300 µs aim",
                times[f"{pairs} rows, s* 0.5"], 300.0, "µs/period",
                "< 1x without the query")]
    return rows


def _solve_inputs(servo: CooperativeServo, q_tool: np.ndarray, q_part: np.ndarray,
                  v: np.ndarray) -> tuple:
    """The arguments of ``ConstrainedSolver.solve`` in the servo's current period."""
    q = np.concatenate((q_tool, q_part))
    cfg = servo.config
    _, jac = servo.relative_state(q_tool, q_part)
    pull = mid_range_velocity(q, servo.limits.lower, servo.limits.upper, cfg.nullspace_gain,
                               servo.pull_bound)
    solution = solve_relative_velocity(jac, v, servo.scale, cfg.singularity_threshold,
                                       cfg.max_damping, pull)
    bounds = motion_bounds(q, servo.previous, servo.limits, cfg.period_s)
    stop, _ = acceleration_ramp(servo.previous, np.zeros(q.size), servo.limits.acceleration,
                                cfg.period_s)
    rows = servo.collision.damper_rows(q_tool, q_part)
    return (solution.qd, solution.qd + solution.qd_null, solution.null_basis, pull, bounds,
            rows.A, rows.b, stop)


def compare_qp_solvers(periods: int = 300, pairs: int = 40) -> list[str]:
    """The candidate solvers on the stage-2 QP and the stage-1 LP of UR5 + Panda with
    ``pairs`` damper rows, ``periods`` slowly changing problems, warm-started where the
    interface allows; candidates not installed are skipped. Median and p99 µs per solve, and
    the largest difference from DAQP's solution."""
    import importlib.util

    servo, q_tool, q_part = _arm_servo()
    coop, n = servo.cooperation, servo.n_joints
    v = np.array([0.2, -0.1, 0.15, 0.3, -0.2, 0.4])
    rng = np.random.default_rng(0)
    normals = rng.normal(size=(pairs, n))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    problems = []
    for k in range(periods):  # feasible at s = 1, some rows active at the optimum
        q = np.concatenate((q_tool, q_part)) + 0.001 * k
        jac = coop.evaluate(q[:6], None, None, q[6:], None, None).jacobian
        u, sigma, vt = np.linalg.svd(jac, full_matrices=True)
        qd_t, basis = vt[:6].T @ ((u.T @ v) / sigma), vt[6:].T
        best = qd_t + basis @ (0.3 * np.sin(np.arange(n - 6) + 0.01 * k))
        lo = best - np.abs(np.cos(np.arange(n))) * 0.5
        hi = best + np.abs(np.sin(np.arange(n) * 1.3)) * 0.5
        hi[2] = best[2] + 1e-3
        a = normals * (1 + 0.01 * k)
        b = a @ best - np.maximum(np.linspace(-0.02, 0.3, pairs), 0.0)
        rows = np.vstack((basis, a @ basis))
        problems.append((rows, np.concatenate((lo - qd_t, b - a @ qd_t)),
                         np.concatenate((hi - qd_t, np.full(pairs, 1e30)))))
    k = n - 6
    hessian, cost = np.eye(k), np.zeros(k)
    results: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def timed(name: str, solve) -> None:
        times, xs = [], []
        for rows, lo, hi in problems:
            start = time.perf_counter_ns()
            x = solve(rows, lo, hi)
            times.append((time.perf_counter_ns() - start) / 1e3)
            xs.append(np.full(k, np.nan) if x is None else np.asarray(x))
        results[name] = (np.array(times[20:]), np.array(xs))

    import daqp

    timed("daqp.solve (cold)", lambda rows, lo, hi: daqp.solve(hessian, cost, rows, hi, lo)[0])
    model = daqp.Model()
    model.setup(hessian, cost, *problems[0][:1], problems[0][2], problems[0][1])

    def daqp_warm(rows, lo, hi):
        model.update(A=rows, bupper=hi, blower=lo)
        return model.solve()[0]

    timed("daqp.Model update + solve (warm)", daqp_warm)
    if importlib.util.find_spec("proxsuite"):
        from proxsuite import proxqp

        qp = proxqp.dense.QP(k, 0, problems[0][0].shape[0])
        qp.settings.eps_abs = 1e-9
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        qp.init(hessian, cost, None, None, *problems[0])

        def prox_warm(rows, lo, hi):
            qp.update(hessian, cost, None, None, rows, lo, hi)
            qp.solve()
            return qp.results.x.copy()

        timed("proxsuite dense (warm, eps_abs 1e-9)", prox_warm)
    if importlib.util.find_spec("osqp"):
        import osqp
        import scipy.sparse as sparse

        solver = osqp.OSQP()
        solver.setup(sparse.csc_matrix(hessian), cost, sparse.csc_matrix(problems[0][0]),
                     problems[0][1], problems[0][2], verbose=False, eps_abs=1e-9,
                     eps_rel=1e-9, polishing=True, max_iter=20000)

        def osqp_warm(rows, lo, hi):
            solver.update(Ax=sparse.csc_matrix(rows).data, l=lo, u=hi)
            return solver.solve().x

        timed("osqp (warm, eps 1e-9, polished)", osqp_warm)
    if importlib.util.find_spec("qpsolvers"):
        import qpsolvers

        for name in ("daqp", "proxqp"):
            if name not in qpsolvers.available_solvers:
                continue

            def through(rows, lo, hi, name=name):
                finite = hi < 1e20
                g = np.vstack((rows[finite], -rows))
                h = np.concatenate((hi[finite], -lo))
                return qpsolvers.solve_qp(hessian, cost, g, h, solver=name)

            timed(f"qpsolvers.solve_qp(solver={name!r})", through)
    reference = results["daqp.solve (cold)"][1]
    lines = [f"stage-2 QP of UR5 + Panda: {k} unknowns, {n + pairs} rows, {periods} periods"]
    for name, (times, xs) in results.items():
        lines.append(f"  {name:42s} median {np.median(times):8.1f} µs  p99 "
                     f"{np.percentile(times, 99):8.1f} µs  max |x - daqp| "
                     f"{np.nanmax(np.abs(xs - reference)):.1e}  failed "
                     f"{int(np.isnan(xs).any(axis=1).sum())}")
    return lines


def bench_servo_e2e(duration: float, rate_hz: float = 1000.0, warmup: float = 3.0,
                    collision: bool = True, reference_p99: float | None = None) -> list[Row]:
    """The servo loop at ``rate_hz`` in separate processes (see the module docstring), with
    the built-in robots' collision shapes checked (``collision``) or not; ``reference_p99``:
    the p99 of the run without collision checking, as the collision run's reference.

    Latency is measured on the tool robot's loop (its joint states serialized, its
    trajectories as messages): receiving both robots' 2 x 2 kHz in Python would make this
    process the bottleneck. Inputs accepted are counted for both robots.
    """
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import JointTrajectory

    from coop_kinematics.ros.joint_state_input import deserialize_joint_state
    from coop_kinematics.streams.joint_state_cdr import JointStateReader

    rclpy.init()
    driver = Driver()
    period = 1.0 / rate_hz
    window = {"on": False}
    in_window = {"tool": 0}
    stamps: dict[str, dict[tuple, int]] = {"tool": {}, "part": {}}
    latencies: list[float] = []
    unmatched = {"tool": 0}
    received = {"tool": 0}
    diagnostics: dict[str, dict] = {}

    def key(values) -> tuple:
        return tuple(round(v, 9) for v in values)

    reader = JointStateReader(deserialize_joint_state)

    def on_state(role: str, data: bytes) -> None:  # serialized: this process must keep up
        view = reader.read(data)
        stamps[role][key(view.position.tolist())] = view.stamp_sec * SECOND + view.stamp_nanosec

    def on_command(role: str, msg: JointTrajectory) -> None:
        arrival = time.time_ns()
        received[role] += 1
        if not window["on"]:
            return
        in_window[role] += 1
        point = msg.points[0]
        q = [p - v * period for p, v in zip(point.positions, point.velocities, strict=True)]
        stamp = stamps[role].pop(key(q), None)
        if stamp is None:
            unmatched[role] += 1
            return
        latencies.append((arrival - stamp) * 1e-6)

    for role in ("tool",):  # one robot's loop: the other's is the same code and rate
        driver.create_subscription(JointState, f"/{role}_robot/joint_states",
                                   lambda m, r=role: on_state(r, m), output_qos(1000), raw=True)
        driver.create_subscription(JointTrajectory, f"/{role}/joint_trajectory",
                                   lambda m, r=role: on_command(r, m), output_qos(1000))
    driver.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diagnostics.update(
        {s.name: {kv.key: kv.value for kv in s.values} for s in m.status}), output_qos(100))
    command = driver.create_publisher(TwistStamped, "/relative_twist_cmd", output_qos(10))
    twist = TwistStamped()
    twist.header.frame_id = "part"  # zero stamp: "now" at the servo's arrival
    twist.twist.linear.x, twist.twist.angular.z = 0.01, 0.02

    def command_for(seconds: float) -> None:  # every 20 ms, well within command_timeout
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            command.publish(twist)
            time.sleep(0.02)
    limits = [f"{name}:=[{', '.join(str(v) for v in values)}]"
              for name, values in DEMO_LIMITS.items()]
    servo_args = ["-r", "tool/joint_states:=/tool_robot/joint_states",
                  "-r", "part/joint_states:=/part_robot/joint_states",
                  "-p", f"publish_period:={period}", "-p", "executor:=events",
                  "-p", "command_out_type:=trajectory", "-p", "halt_message_count:=0",
                  "-p", f"part_base_pose:=[{', '.join(str(v) for v in PART_BASE)}]",
                  "-p", f"collision_check:={'true' if collision else 'false'}"]
    for item in limits:
        servo_args += ["-p", item]
    gc.collect()
    gc.freeze()
    total = warmup + duration + 2.0
    publisher = str(REPO / "bench" / "joint_publisher.py")
    processes = {"cooperative_servo": _start(_console("coop_kinematics.ros.servo_node",
                                                      servo_args))}
    sims = {f"JointState publisher {role} ({robot})": [
        sys.executable, publisher, "--robot", robot, "--rate", str(rate_hz),
        "--duration", str(total), "--subscribers", str(subscribers), "--ros-args", "-r",
        f"__ns:=/{role}_robot"]
        for role, robot, subscribers in (("tool", "3tr", 2), ("part", "2r", 1))}
    reports: dict[str, dict] = {}
    try:
        driver.wait_for(lambda: driver.count_subscribers("/tool_robot/joint_states") >= 2
                        and driver.count_publishers("/tool/joint_trajectory") >= 1, 30.0,
                        "cooperative_servo to start")
        processes.update({name: _start_with_stdout(cmd) for name, cmd in sims.items()})
        driver.wait_for(lambda: received["tool"] > 0, 30.0, "the first command")
        command_for(warmup)
        cpu0 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
        t0 = time.monotonic()
        window["on"] = True
        command_for(duration)
        window["on"] = False
        elapsed = time.monotonic() - t0
        cpu1 = {name: process_cpu_seconds(p.pid) for name, p in processes.items()}
        for name in sims:
            out, _ = processes[name].communicate(timeout=total + 30.0)
            reports[name] = json.loads(out.strip().splitlines()[-1])
        time.sleep(2.5)  # the servo's final diagnostics (1 Hz)
    finally:
        _stop(list(processes.values()))
        driver.close()
        driver.destroy_node()
        rclpy.try_shutdown()
    lat = sorted(latencies)

    def pct(p: float) -> float:
        return lat[min(len(lat) - 1, round(p / 100.0 * (len(lat) - 1)))] if lat else math.nan

    label = (f"[servo {rate_hz:.0f} Hz, inputs {rate_hz:.0f} Hz x 2, collision "
             f"{'on' if collision else 'off'}]")
    rows = [
        Row("servo e2e", f"{label} latency JointState publish -> command receipt, p50", pct(50),
            None, "ms", "", f"{len(lat)} commands matched to their state; the other "
            f"{sum(unmatched.values())} came from a state already counted (no newer one had "
            "arrived) or one this process did not receive"),
        Row("servo e2e", f"{label} latency, p99", pct(99),
            period * 1e3 if reference_p99 is None else reference_p99, "ms", "< 2 ms",
            "reference: one servo period (the timer's phase adds up to one)"
            if reference_p99 is None else "reference: the p99 without collision checking, "
            "same run"),
        Row("servo e2e", f"{label} latency, max", lat[-1] if lat else math.nan, None, "ms"),
    ]
    values = next((v for k, v in diagnostics.items() if k.endswith(": cooperative_servo")), {})
    refused = {k[8:]: v for k, v in values.items() if k.startswith("refused.") and v != "0"}
    rows.append(Row("servo e2e", f"{label} twist commands accepted (refused: {refused or 0})",
                    int(values.get("commands_accepted", 0)), None, "msgs"))
    rows.append(Row("servo e2e", f"{label} tool commands received per second "
                    f"({duration:.0f} s window)", min(in_window.values()) / elapsed, rate_hz, "Hz",
                    "= servo rate", "servo periods by state over the run: " + ", ".join(
                        f"{k[8:]} {v}" for k, v in values.items()
                        if k.startswith("periods.") and v != "0")))
    for role, robot in (("tool", "3tr"), ("part", "2r")):
        published = reports[f"JointState publisher {role} ({robot})"]["published"]
        accepted = int(values.get(f"{role}.accepted", 0))
        rows.append(Row("servo e2e", f"{label} {role} JointStates accepted, {accepted} of "
                        f"{published} published (rejected {values.get(f'{role}.rejected', '?')}"
                        f"; the servo's stamp-gap estimate of lost input: "
                        f"{values.get(f'{role}.lost', '?')})", accepted, published, "msgs",
                        "0 inputs lost"))
    for name in processes:
        share = (cpu1[name] - cpu0[name]) / elapsed * 100.0
        rows.append(Row("servo e2e", f"{label} CPU share: {name}", share, None, "%", "",
                        "of one core over the window"))
    return rows


def bench_servo_first_periods() -> list[Row]:
    """No lazy compile (bench/servo_first_periods.py): the longest period of a servo built as
    the node builds it, in a fresh process with empty numba and generated-code caches, every
    branch taken for the first time, against twice the publish period; the same scenario on
    a second servo in that process (every branch taken before) gives the figure under the
    same load."""
    import os
    import subprocess
    import tempfile

    with tempfile.TemporaryDirectory() as numba, tempfile.TemporaryDirectory() as generated:
        env = {**os.environ, "NUMBA_CACHE_DIR": numba, "COOP_KINEMATICS_CACHE_DIR": generated}
        result = subprocess.run([sys.executable, str(REPO / "bench" / "servo_first_periods.py")],
                                capture_output=True, text=True, env=env, timeout=900,
                                check=True)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    label = "[3TR + 2R with collision, fresh process, empty caches]"
    return [
        Row("servo e2e", f"{label} longest period, every branch first taken (in phase "
            f"{report['phase']!r}; states seen: {', '.join(report['states'])})",
            report["first_s"] * 1e3, 2e3 * report["period_s"], "ms", "< 2 x publish_period",
            "reference: twice publish_period"),
        Row("servo e2e", f"{label} the same phase once every branch was taken before",
            report["first_s"] * 1e3, report["again_same_phase_s"] * 1e3, "ms", "",
            "reference: the second pass in the same process (same load): a lazy compile "
            "would show as seconds here"),
        Row("servo e2e", f"{label} largest CPU time of a period (this thread), every branch "
            "first taken", report["first_cpu_s"] * 1e3, report["again_cpu_s"] * 1e3, "ms", "",
            "reference: the second pass; CPU time does not grow with other processes' load, "
            "a compile's would be seconds"),
    ]


if __name__ == "__main__":
    if "--solvers" in sys.argv[1:]:
        print("\n".join(compare_qp_solvers()))
    else:
        for row in bench_servo_collision_cpu(calls=200, repeats=5):
            print(f"{row.item}: {row.ours:.1f} {row.unit} (reference {row.reference:.1f}, "
                  f"ratio {row.ratio:.2f})")
