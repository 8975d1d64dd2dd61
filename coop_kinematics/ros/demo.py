"""``coop_demo``: the whole cooperation pipeline in one process, without launch files.

Starts, on one executor of one private ROS context (the domain of ``ROS_DOMAIN_ID``):

- ``joint_state_sim`` for the tool robot in namespace ``/tool`` and for the part robot in
  ``/part`` (smooth sums of sines with exact velocities, ``--rate`` Hz);
- ``robot_kinematics`` for each robot in the same namespaces (``/tool/twist``, ...);
- the ``cooperation`` node in the root namespace (``/tool/joint_states`` +
  ``/part/joint_states`` -> ``/relative_twist``, ...), the part robot's base placed
  ``--part-base`` in the world (default: 1.2 m along x, turned to face the tool robot);
- a monitor (:mod:`coop_kinematics.ros.demo_monitor`) that prints the latest relative twist
  (tool relative to the workpiece, part frame) a few times a second, then a summary:
  messages and rates per topic (each counted from the first message the topic received, over
  the span of the stamps, so start-up -- imports, compilation, discovery -- does not count
  against it), pairs made, the largest stamp skew of a pair, the cooperation node's last
  diagnostics.

``--record DIR`` also records ``/tool/joint_states`` and ``/part/joint_states`` into a new
rosbag2 directory ``DIR`` (MCAP; :class:`~coop_kinematics.ros.bag_recorder.BagRecorder`),
for ``analyze_bag DIR`` (docs/analysis.md).

``coop_demo --duration 5`` (the default) runs 5 s from the first relative twist (start-up,
which takes a few seconds on a loaded machine, is not part of it; the table's last line is
printed at the end) and exits 0; it exits 1 if no relative twist arrived within
``FIRST_TWIST_TIMEOUT_S`` or one was not finite, 2 on bad arguments. Ctrl-C ends it early
(summary, 0).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from coop_kinematics.ros.cooperation_node import CooperationNode
from coop_kinematics.ros.demo_monitor import Monitor, print_summary, twist_row
from coop_kinematics.ros.executors import (
    DEFAULT_EXECUTOR,
    EXECUTOR_CHOICES,
    positive_number,
    run_demo,
    spin_and_print,
)
from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.ros.sim_node import JointStateSimNode

__all__ = ["main", "parse_args"]

FIRST_TWIST_TIMEOUT_S = 60.0  # no relative twist by then: something is broken


def _pose6(text: str) -> list[float]:
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        values = [float(p) for p in parts]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"not numbers: {text!r}") from exc
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"expected 6 finite numbers 'x,y,z,roll,pitch,yaw', got {text!r}"
        )
    return values


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Command-line options (see ``coop_demo --help``)."""
    parser = argparse.ArgumentParser(
        prog="coop_demo",
        description="Two simulated robots, their kinematics nodes and the cooperation node in "
        "one process; prints the tool's twist relative to the workpiece.")
    parser.add_argument("--duration", type=positive_number, default=5.0,
                        help="seconds to run, from the first relative twist (default 5)")
    parser.add_argument("--rate", type=positive_number, default=100.0,
                        help="joint state rate of each simulated robot, Hz (default 100)")
    parser.add_argument("--print-rate", type=positive_number, default=4.0,
                        help="table lines per second (default 4)")
    parser.add_argument("--tool-robot", default="3tr", help="tool robot (default 3tr)")
    parser.add_argument("--part-robot", default="2r", help="part robot (default 2r)")
    parser.add_argument("--tool-base", type=_pose6, default=[0.0] * 6,
                        help="tool robot base pose 'x,y,z,roll,pitch,yaw' (default 0s)")
    parser.add_argument("--part-base", type=_pose6, default=[1.2, 0.0, 0.0, 0.0, 0.0, math.pi],
                        help="part robot base pose (default '1.2,0,0,0,0,pi')")
    parser.add_argument("--max-skew", type=positive_number, default=0.005,
                        help="cooperation max_skew, s (default 0.005)")
    parser.add_argument("--executor", choices=EXECUTOR_CHOICES, default=DEFAULT_EXECUTOR,
                        help=f"executor (default {DEFAULT_EXECUTOR})")
    parser.add_argument("--record", type=Path, default=None, metavar="DIR",
                        help="also record /tool/joint_states and /part/joint_states into a "
                        "new rosbag2 directory DIR (for analyze_bag)")
    return parser.parse_args(argv)


def _run(options: argparse.Namespace, context: Context, executor, nodes: list[Node]) -> int:
    if options.record is not None and options.record.exists():
        print(f"coop_demo: error: --record: {options.record} exists already", file=sys.stderr)
        return 2
    for role, robot in (("tool", options.tool_robot), ("part", options.part_robot)):
        nodes.append(JointStateSimNode(namespace=role, context=context, parameter_overrides=[
            Parameter("robot", value=robot), Parameter("rate_hz", value=options.rate),
            Parameter("executor", value=options.executor)]))
    # same timer phase for both simulated robots; their stamps are on the same grid of the
    # node clock (k / rate), as for two robots on one synchronised controller clock
    for sim in nodes:
        sim.timer.reset()
    for role, robot in (("tool", options.tool_robot), ("part", options.part_robot)):
        nodes.append(RobotKinematicsNode(namespace=role, context=context, parameter_overrides=[
            Parameter("robot", value=robot), Parameter("executor", value=options.executor)]))
    coop = CooperationNode(context=context, parameter_overrides=[
        Parameter("tool_robot", value=options.tool_robot),
        Parameter("part_robot", value=options.part_robot),
        Parameter("tool_base_pose", value=options.tool_base),
        Parameter("part_base_pose", value=options.part_base),
        Parameter("max_skew", value=options.max_skew),
        Parameter("executor", value=options.executor)])
    nodes.append(coop)
    if options.record is not None:
        from coop_kinematics.ros.bag_recorder import BagRecorder

        recorder = BagRecorder(options.record, [t for t, _ in Monitor.TOPICS[:2]],
                               context=context)
        nodes.append(recorder)
    monitor = Monitor(context)
    nodes.append(monitor)
    for node in nodes:
        executor.add_node(node)
    print(f"coop_demo: tool robot {options.tool_robot} (/tool), part robot "
          f"{options.part_robot} (/part), {options.rate:g} Hz each, "
          f"{options.duration:g} s; part base {options.part_base} in world")
    print("relative twist of the tool seen from the workpiece, in the part frame "
          f"'{coop.part_frame}' (m/s, rad/s):")
    print(f"{'t [s]':>7} {'pairs':>7} {'vx':>8} {'vy':>8} {'vz':>8} {'wx':>8} "
          f"{'wy':>8} {'wz':>8} {'skew[ms]':>8}")
    end = [time.monotonic() + FIRST_TWIST_TIMEOUT_S, False]  # until the first relative twist

    def end_at(now: float) -> float:
        if not end[1] and monitor.counts["/relative_twist"]:
            end[:] = [now + options.duration, True]
        return end[0]

    elapsed = spin_and_print(executor, options.print_rate,
                             lambda t: twist_row(t, monitor, coop), end_at)
    print(twist_row(elapsed, monitor, coop), flush=True)
    print_summary(elapsed, monitor, coop)
    if options.record is not None:
        recorder.close()
        print(f"  recorded {sum(recorder.counts.values())} joint_states into "
              f"{options.record} (analyze_bag {options.record} --out DIR)")
    if monitor.counts["/relative_twist"] == 0:
        print("coop_demo: error: no relative twist received", file=sys.stderr)
        return 1
    if monitor.non_finite:
        print(f"coop_demo: error: {monitor.non_finite} non-finite relative twists",
              file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console script ``coop_demo``: 0 after the run, 1 without usable output, 2 on bad args."""
    return run_demo("coop_demo", argv, parse_args, _run)


if __name__ == "__main__":
    sys.exit(main())
