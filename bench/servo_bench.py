"""cooperative_servo benchmarks: CPU per servo period, and the 1 kHz loop through processes.

- ``bench_servo_cpu``: ``CooperativeServo.step`` (one period with a live twist command:
  relative kinematics, SVD, damped solve, limits, ramp) for the seed pair 3TR + 2R and for the
  redundant UR5 + Panda pair (13 joints, with the null-space task), against the bare minimum
  measured in the same run: ``Cooperation.evaluate`` plus ``numpy.linalg.lstsq`` of the same
  Jacobian and twist (an undamped, unlimited solve).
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

SECOND = 1_000_000_000


def _seed_servo() -> tuple[CooperativeServo, np.ndarray, np.ndarray]:
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       base_pose_matrix(PART_BASE))
    limits = JointLimitSet(*(DEMO_LIMITS[f"tool_{k}_limits"] + DEMO_LIMITS[f"part_{k}_limits"] * 2
                             for k in ("lower", "upper", "velocity", "acceleration")))
    return (CooperativeServo(coop, limits, ServoConfig(period_s=0.001)),
            np.array(START["tool"]), np.array(START["part"]))


def _arm_servo() -> tuple[CooperativeServo, np.ndarray, np.ndarray]:
    robots = [load_robot(str(example_robot_urdf(name)), base_link=example_robot_chain(name)[0],
                         tip_link=example_robot_chain(name)[1]) for name in ("ur5", "panda")]
    coop = Cooperation(*robots, np.eye(4), base_pose_matrix([0.9, 0.0, 0.0, 0.0, 0.0, math.pi]))
    n = coop.n_joints
    limits = JointLimitSet(np.full(n, -2.8), np.full(n, 2.8), np.full(n, 2.0), np.full(n, 10.0))
    return (CooperativeServo(coop, limits, ServoConfig(period_s=0.001)),
            np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2]),
            np.array([0.1, 0.3, -0.2, -2.0, 0.1, 2.2, 0.5]))


def bench_servo_cpu(calls: int, repeats: int) -> list[Row]:
    """CPU per servo period against evaluate + lstsq, for the seed pair and a redundant pair."""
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
    return rows


def bench_servo_e2e(duration: float, rate_hz: float = 1000.0, warmup: float = 3.0) -> list[Row]:
    """The servo loop at ``rate_hz`` in separate processes (see the module docstring).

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
                  "-p", f"part_base_pose:=[{', '.join(str(v) for v in PART_BASE)}]"]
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

    label = f"[servo {rate_hz:.0f} Hz, inputs {rate_hz:.0f} Hz x 2]"
    rows = [
        Row("servo e2e", f"{label} latency JointState publish -> command receipt, p50", pct(50),
            None, "ms", "", f"{len(lat)} commands matched to their state; the other "
            f"{sum(unmatched.values())} came from a state already counted (no newer one had "
            "arrived) or one this process did not receive"),
        Row("servo e2e", f"{label} latency, p99", pct(99), period * 1e3, "ms",
            "", "reference: one servo period (the timer's phase adds up to one)"),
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
