"""``coop_servo_demo``: the cooperative servo closing the loop on two simulated robots.

Starts, on one executor of one private ROS context (``make demo-servo`` runs it):

- ``joint_state_sim`` in velocity-command mode for the tool robot (3TR, namespace ``/tool``) and
  the part robot (2R, ``/part``), integrating ``/tool/commands`` and ``/part/commands``;
- ``robot_kinematics`` for each robot and the ``cooperation`` node (``/relative_pose``, ...);
- ``cooperative_servo`` (``/relative_pose_cmd`` in, ``/tool/commands`` + ``/part/commands``
  out), the part robot's base 1.2 m along x, turned to face the tool robot;
- a planner that publishes, every servo period, the target pose of the tool in the part frame:
  a circle of ``--radius`` (default 5 cm) in the part frame's x-y plane, one lap per ``--lap``
  seconds, while the relative orientation tilts +-``--tilt`` degrees about the part frame's x
  axis -- a tilt the tool robot (translations and a rotation about z) cannot make alone, so
  the part robot moves too;
- a monitor that compares each ``/relative_pose`` (what ``cooperation`` measures from the
  simulated joint states) with the target at its stamp, prints the error live, then a
  summary: the largest and RMS errors after the first second, the servo's periods by state,
  commands published, and its last diagnostics.

The servo runs on its own timer, the sims on theirs: unlike the lockstep tests
(test/test_ros_servo.py) the command reaches the robots up to a period late, so the error seen
here includes that delay. Joint limits are this demo's (the built-in robot files do not give
them yet). All nodes share one process: a pause of the process (the cyclic garbage
collector's full pass over the start-up heap: 0.4 to 2.0 s with empty caches on a loaded
machine) pauses the servo but not the simulated robots' motion, which catch up with the
command they hold. So the heap is frozen before the clock starts (as ``run_node_main`` does
for each node program), and the sims hold a command at most ``SIM_COMMAND_TIMEOUT`` (their
watchdog, well below the dampers' horizon ``(d_i - d_s) / xi`` = 80 ms): held through a
pause of 0.3 to 0.6 s, a command computed for one period drove the spindle 38 to 64 mm into
the table, where no velocity within the limits gets out. Exit code 0 after the run, 1 if no
relative pose arrived or the servo never tracked, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import gc
import math
import sys
import time
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from coop_kinematics import Cooperation, load_robot
from coop_kinematics.ros.cooperation_node import CooperationNode, base_pose_matrix
from coop_kinematics.ros.executors import (
    EXECUTOR_CHOICES,
    positive_number,
    run_demo,
    spin_and_print,
)
from coop_kinematics.ros.message_conversions import fill_pose, pose_to_matrix, stamp_to_ns
from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.ros.sim_node import JointStateSimNode
from coop_kinematics.rotation import rotation_from_rpy
from coop_kinematics.servo.law import pose_error

__all__ = ["DEMO_LIMITS", "OBSTACLE_OFFSET", "OBSTACLE_START", "PART_BASE",
           "SIM_COMMAND_TIMEOUT", "START", "circle_target", "demo_nodes", "main"]

PART_BASE = [1.2, 0.0, 0.0, 0.0, 0.0, math.pi]
START = {"tool": [0.0, 0.0, 0.0, 0.1], "part": [0.6, 0.2]}  # away from the q5 = 0 singularity
# --scenario obstacle: the tool robot's spindle 8 cm from the part robot's table; the target
# lies 20 cm beyond it, behind the table, along (0, 1, -1)/sqrt(2) in the part frame
OBSTACLE_START = {"tool": [0.0, 0.45, 0.30, 0.1], "part": [0.6, 0.2]}
OBSTACLE_OFFSET = 0.2 * np.array([0.0, 1.0, -1.0]) / math.sqrt(2.0)
DEMO_LIMITS = {
    "tool_lower_limits": [-0.5, -0.5, -0.5, -3.0],
    "tool_upper_limits": [0.5, 0.5, 0.5, 3.0],
    "tool_velocity_limits": [0.25, 0.25, 0.25, 1.0],
    "tool_acceleration_limits": [2.0, 2.0, 2.0, 5.0],
    "part_lower_limits": [-3.0],
    "part_upper_limits": [3.0],
    "part_velocity_limits": [1.0],
    "part_acceleration_limits": [5.0],
}
# the sims' watchdog (s): a stalled servo moves the robots by at most its last command held
# this long. A damper-safe command held T moves a pair by at most xi T / (d_i - d_s) of its
# gap to d_s: 0.375 for 0.03 s, so even two commands in a row computed from the same (stale)
# positions keep d_s. Three periods at the default 100 Hz; below 33 Hz the sims stop
# between periods.
SIM_COMMAND_TIMEOUT = 0.03


def circle_target(start: np.ndarray, t: float, radius: float = 0.05, lap_s: float = 10.0,
                  tilt_deg: float = 5.0) -> np.ndarray:
    """The target pose of {T} in {S} at ``t`` s: ``start`` moved along a circle of ``radius``
    in {S}'s x-y plane through the start point, tilted ``tilt_deg sin(phase)`` about {S}'s x."""
    phase = 2.0 * math.pi * t / lap_s
    target = start.copy()
    target[:3, 3] += radius * np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])
    tilt = rotation_from_rpy(math.radians(tilt_deg) * math.sin(phase), 0.0, 0.0)
    target[:3, :3] = tilt @ start[:3, :3]
    return target


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Command-line options (see ``coop_servo_demo --help``)."""
    parser = argparse.ArgumentParser(
        prog="coop_servo_demo",
        description="Two simulated robots driven by cooperative_servo: the tool traces a "
        "circle in the part frame; prints the relative pose error live and a summary.")
    parser.add_argument("--duration", type=positive_number, default=12.0,
                        help="seconds (default 12)")
    parser.add_argument("--scenario", choices=("circle", "obstacle"), default="circle",
                        help="circle (default): a circle in the part frame; obstacle: a pose "
                        "target behind the part robot's table (the servo stops at the "
                        "collision safety distance)")
    parser.add_argument("--rate", type=positive_number, default=100.0,
                        help="servo and simulation rate, Hz (default 100)")
    parser.add_argument("--radius", type=positive_number, default=0.05, help="m (default 0.05)")
    parser.add_argument("--lap", type=positive_number, default=10.0, help="s per lap (default 10)")
    parser.add_argument("--tilt", type=float, default=5.0, help="deg (default 5)")
    parser.add_argument("--pose-gain", type=positive_number, default=20.0, help="1/s (default 20)")
    parser.add_argument("--print-rate", type=positive_number, default=4.0,
                        help="lines/s (default 4)")
    parser.add_argument("--executor", choices=EXECUTOR_CHOICES, default="events",
                        help="executor (default events: six nodes at 100 Hz in one process)")
    return parser.parse_args(argv)


class _Planner(Node):
    """Publishes the circle target every period and checks /relative_pose against it."""

    def __init__(self, context: Context, start: np.ndarray, options: argparse.Namespace,
                 origin_ns: int) -> None:
        super().__init__("coop_servo_demo_planner", context=context)
        self.start, self.options, self.origin_ns = start, options, origin_ns
        self.publisher = self.create_publisher(PoseStamped, "/relative_pose_cmd", 10)
        self.msg = PoseStamped()
        self.msg.header.frame_id = "part"
        self.errors: list[tuple[float, float, float]] = []  # (t, position m, rotation rad)
        self.create_subscription(PoseStamped, "/relative_pose", self._on_pose,
                                 qos_profile_sensor_data)
        # the compiled pose error and quaternion now, not at the first message
        pose_error(start, self.target(origin_ns))
        fill_pose(self.msg, start)
        self.create_timer(1.0 / options.rate, self._publish)

    def target(self, stamp_ns: int) -> np.ndarray:
        o = self.options
        if o.scenario == "obstacle":
            target = self.start.copy()
            target[:3, 3] += OBSTACLE_OFFSET
            return target
        return circle_target(self.start, (stamp_ns - self.origin_ns) * 1e-9, o.radius, o.lap,
                             o.tilt)

    def _publish(self) -> None:
        now = self.get_clock().now().nanoseconds
        fill_pose(self.msg, self.target(now))
        self.msg.header.stamp.sec, self.msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        self.publisher.publish(self.msg)

    def _on_pose(self, msg: PoseStamped) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        err = pose_error(pose_to_matrix(msg), self.target(stamp))
        self.errors.append(((stamp - self.origin_ns) * 1e-9, float(np.linalg.norm(err[:3])),
                            float(np.linalg.norm(err[3:]))))


def _start(options: argparse.Namespace) -> dict[str, list[float]]:
    return OBSTACLE_START if options.scenario == "obstacle" else START


def demo_nodes(context: Context, options: argparse.Namespace,
               clock_ns: Callable[[], int] | None = None) -> list[Node]:
    """The demo's nodes: tool sim, tool kinematics, part sim, part kinematics, cooperation,
    servo. With ``clock_ns`` none has a timer and the servo reads that clock (a harness steps
    the sims' ``tick`` and the servo itself)."""
    executor = Parameter("executor", value=options.executor)
    timers = clock_ns is None
    nodes: list[Node] = []
    for role, robot in (("tool", "3tr"), ("part", "2r")):
        nodes.append(JointStateSimNode(
            namespace=role, context=context, start_timer=timers, parameter_overrides=[
                Parameter("robot", value=robot), Parameter("rate_hz", value=options.rate),
                Parameter("command_topic", value="commands"),
                Parameter("command_timeout", value=SIM_COMMAND_TIMEOUT),
                Parameter("offsets", value=_start(options)[role]),
                executor]))
        nodes.append(RobotKinematicsNode(namespace=role, context=context, parameter_overrides=[
            Parameter("robot", value=robot), executor]))
    nodes.append(CooperationNode(context=context, parameter_overrides=[
        Parameter("part_base_pose", value=PART_BASE), Parameter("outputs", value=[
            "relative_pose", "relative_twist"]), executor]))
    nodes.append(CooperativeServoNode(
        context=context, start_timer=timers, clock_ns=clock_ns, parameter_overrides=[
            Parameter("part_base_pose", value=PART_BASE),
            Parameter("publish_period", value=1.0 / options.rate),
            Parameter("pose_gain", value=options.pose_gain), executor,
            *(Parameter(name, value=value) for name, value in DEMO_LIMITS.items())]))
    return nodes


def _run(options: argparse.Namespace, context: Context, executor, nodes: list[Node]) -> int:
    nodes += demo_nodes(context, options)
    servo = nodes[-1]
    # same timer phase for both simulated robots (one controller clock): their stamps then
    # pair within cooperation's max_skew
    for sim in nodes[0], nodes[2]:
        sim.timer.reset()
    servo.get_logger().set_level(LoggingSeverity.WARN)  # the live table, not state logs
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), np.eye(4),
                       base_pose_matrix(PART_BASE))
    first = _start(options)
    start = coop.evaluate(first["tool"], None, None, first["part"], None, None).pose
    planner = _Planner(context, start, options, servo.get_clock().now().nanoseconds)
    nodes.append(planner)
    for node in nodes:
        executor.add_node(node)
    # what exists now lives for the whole run: frozen, the collector's full passes no
    # longer walk it (one took 0.4 to 1.6 s with empty caches) while the robots move
    gc.collect()
    gc.freeze()
    task = (f"circle of {options.radius * 100:g} cm radius, {options.lap:g} s per lap, "
            f"tilt +-{options.tilt:g} deg" if options.scenario == "circle" else
            "a pose target 20 cm away, behind the part robot's table")
    print(f"coop_servo_demo: 3TR tool robot (/tool) and 2R part robot (/part) in "
          f"velocity-command mode at {options.rate:g} Hz; {task}; {options.duration:g} s")
    print(f"{'t [s]':>7} {'err [mm]':>9} {'err [deg]':>9} {'state':>17} {'sigma_min':>9} "
          f"{'scale':>6} {'d_min [mm]':>10} {'q tool':>30} {'q part':>15}")
    closest: list = [math.inf, None]  # the servo's smallest distance and its pair

    def note_closest() -> None:
        step = servo.last_step
        if step is not None and step.min_distance < closest[0]:
            closest[:] = [step.min_distance, step.closest_pair]

    end = time.monotonic() + options.duration
    elapsed = spin_and_print(executor, options.print_rate, lambda _: _row(planner, servo),
                             lambda _: end, after_spin=note_closest)
    return _summary(elapsed, planner, servo, closest)


def _row(planner: _Planner, servo: CooperativeServoNode) -> str:
    if not planner.errors or servo.last_step is None:
        return f"{'':>7} (waiting for the first relative pose and servo period)"
    t, position, rotation = planner.errors[-1]
    step = servo.last_step
    q_tool = " ".join(f"{v:+.3f}" for v in step.q[:4])
    q_part = " ".join(f"{v:+.3f}" for v in step.q[4:])
    return (f"{t:7.2f} {position * 1e3:9.3f} {math.degrees(rotation):9.4f} "
            f"{step.state.value:>17} {step.sigma_min:9.4f} {step.task_scale:6.3f} "
            f"{step.min_distance * 1e3:10.3f} {q_tool:>30} {q_part:>15}")


def _summary(elapsed: float, planner: _Planner, servo: CooperativeServoNode,
             closest: list) -> int:
    print(f"summary after {elapsed:.2f} s:")
    after = [(p, r) for t, p, r in planner.errors if t >= 1.0]
    scene = servo.servo.collision
    if planner.options.scenario == "obstacle" and planner.errors and scene is not None:
        d_s = scene.safety_distance
        pair = " and ".join(closest[1]) if closest[1] else "none"
        kept = closest[0] >= d_s - 1e-3  # the guarantee, for commands held one period
        print(f"  obstacle: closest distance {closest[0] * 1e3:.3f} mm ({pair}; safety "
              f"distance {d_s * 1e3:g} mm); the target still {planner.errors[-1][1] * 1e3:.1f}"
              f" mm away; final state {servo.last_step.state.value}: "
              + ("the servo stopped at d_s" if kept else
                 f"closer than d_s by {(d_s - closest[0]) * 1e3:.1f} mm (commands reached the "
                 "sims late: the servo assumes each is applied for one period)"))
    elif after:
        position = np.array([p for p, _ in after])
        rotation = np.degrees([r for _, r in after])
        print(f"  relative pose error after the first second ({len(after)} relative_pose "
              f"messages): position max {position.max() * 1e3:.3f} mm, RMS "
              f"{math.sqrt(float(np.mean(position**2))) * 1e3:.3f} mm; rotation max "
              f"{rotation.max():.4f} deg")
    print(f"  servo periods {servo.cycles}, by state: "
          + ", ".join(f"{k} {v}" for k, v in servo.periods_by_state.items() if v)
          + f"; commands published {servo.outputs.published}; pose commands accepted "
          f"{servo.commands_accepted}; refused {sum(servo.refused.values())}")
    if not planner.errors:
        print("coop_servo_demo: error: no relative pose received", file=sys.stderr)
        return 1
    if planner.options.scenario == "circle" and servo.periods_by_state["tracking"] == 0:
        print("coop_servo_demo: error: the servo never tracked", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console script ``coop_servo_demo``: 0 after the run, 1 without tracking, 2 bad args."""
    return run_demo("coop_servo_demo", argv, parse_args, _run)


if __name__ == "__main__":
    sys.exit(main())
