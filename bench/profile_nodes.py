"""CPU per input message of a node's hot path in-process, without DDS delivery (and a profile).

Feeds JointState messages straight into ``RobotKinematicsNode._process`` or
``CooperationNode._process`` (a tool and a part message per pair), so what is measured is the
node's own Python work plus its ``publish`` calls (no subscribers matched). A diagnostic aid
for the node benchmark in bench/run.py, not part of its table.

    .venv/bin/python bench/profile_nodes.py robot [--profile]
    .venv/bin/python bench/profile_nodes.py relay     # the bare relay of the node benchmark
    .venv/bin/python bench/profile_nodes.py cooperation [--prepare-fast] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/relay_node.py

from coop_kinematics.testing.isolation import isolate_ros_environment

_RESERVATION = isolate_ros_environment()

import rclpy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402


def _message(names: tuple[str, ...]) -> JointState:
    msg = JointState()
    msg.name = list(names)
    return msg


def _fill(msg: JointState, k: int, n: int) -> None:
    t = k * 1e-3
    msg.position = [0.3 * math.sin(1.1 * t + i) for i in range(n)]
    msg.velocity = [0.33 * math.cos(1.1 * t + i) for i in range(n)]
    stamp = msg.header.stamp
    stamp.sec, stamp.nanosec = divmod(1_000_000_000 + k * 1_000_000, 1_000_000_000)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("node", choices=("robot", "relay", "cooperation"))
    parser.add_argument("--prepare-fast", action="store_true",
                        help="cooperation: prepare both robots' fast evaluators first")
    parser.add_argument("--profile", action="store_true", help="print a cProfile summary")
    parser.add_argument("--messages", type=int, default=2000)
    args = parser.parse_args()
    rclpy.init()
    if args.node == "robot":
        from coop_kinematics.ros.robot_node import RobotKinematicsNode

        node = RobotKinematicsNode()
        msg = _message(node.robot.joint_names)
        n = node.robot.n_joints

        def run(count: int) -> None:
            for k in range(count):
                _fill(msg, k, n)
                node._process(msg)
    elif args.node == "relay":
        from relay_node import RelayNode

        from coop_kinematics import load_robot

        robot = load_robot("3r")  # the robot node's default robot: same messages
        node = RelayNode(robot.n_joints)
        msg = _message(robot.joint_names)

        def run(count: int) -> None:
            for k in range(count):
                _fill(msg, k, robot.n_joints)
                node._on_joint_state(msg)
    else:
        from coop_kinematics.ros.cooperation_node import CooperationNode

        node = CooperationNode()
        if args.prepare_fast:
            node.tool_robot.fast_evaluator()
            node.part_robot.fast_evaluator()
        inputs = [(_message(r.joint_names), r.n_joints, role)
                  for r, role in ((node.tool_robot, "tool"), (node.part_robot, "part"))]

        def run(count: int) -> None:
            for k in range(count):
                for msg, n, role in inputs:
                    _fill(msg, k, n)
                    node._process(role, msg)
    run(100)
    start = time.process_time()
    run(args.messages)
    per = (time.process_time() - start) / args.messages * 1e6
    unit = "pair (two JointStates)" if args.node == "cooperation" else "JointState"
    print(f"{args.node}: {per:.1f} µs CPU per {unit}")
    if args.profile:
        profiler = cProfile.Profile()
        profiler.runcall(run, args.messages)
        pstats.Stats(profiler).sort_stats("tottime").print_stats(15)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
