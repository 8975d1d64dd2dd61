"""The obstacle demo's cell when the servo stalls: the robots never reach the part robot.

Why (issue 20's open finding): in one fresh-clone run the real-time ``coop_servo_demo
--scenario obstacle`` printed d_min -47.124 mm on every collision line. The demo runs every
node in one process; a pause of that process (a full pass of the garbage collector over the
start-up heap, 0.4 to 1.6 s measured with empty caches) stops the servo while the simulated
robots catch up with the velocity they hold, so a command computed to be safe for one period
was applied for the whole pause, and drove the spindle through the table (reproduced by
hand: a 0.3 s pause gave -37.9 mm, 0.6 s -56.3 mm, frozen there in ``collision_halt``).

Here the demo's own nodes (``demo_nodes``) run in lockstep on a simulated clock, without
DDS: each period the sims tick, the servo steps on their positions and its commands go to
the sims, except for ``STALL_PERIODS`` periods right after the spindle enters the influence
distance, when the servo does not run (the sims tick on). The distance is measured by the
test's own route (Pinocchio frame poses, the test's coal shapes: ``MeasuredDistance``), at
every tick. No wall clock is involved, so the result is the same on any machine.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import pytest
from rclpy.context import Context
from sensor_msgs.msg import JointState
from servo_cell import MeasuredDistance, MeasuredPair, SimulatedClock, base_pose
from std_msgs.msg import Float64MultiArray

from coop_kinematics.ros.servo_demo import (
    OBSTACLE_OFFSET,
    PART_BASE,
    SIM_COMMAND_TIMEOUT,
    demo_nodes,
    parse_args,
)
from coop_kinematics.servo import PoseCommand

STALL_PERIODS = 60  # 0.6 s at the demo's 100 Hz: what the collector's full pass can take
PERIODS = 250


def _state(sim) -> JointState:
    """The sim's simulated joint positions, by name."""
    return JointState(name=list(sim.robot.joint_names), position=sim.position.tolist())


def _run_cell(options: argparse.Namespace, stall_periods: int) -> tuple[list[float], object]:
    """Distances (m, measured at every tick) and the servo node of one lockstep run."""
    context = Context()
    context.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    clock = SimulatedClock()
    nodes = demo_nodes(context, options, clock_ns=clock)
    try:
        tool_sim, part_sim, node = nodes[0], nodes[2], nodes[-1]
        servo = node.servo
        meter = MeasuredDistance(MeasuredPair(tool_sim.robot, part_sim.robot, np.eye(4),
                                              base_pose(PART_BASE)))
        period_ns = round(1e9 / options.rate)
        for sim in (tool_sim, part_sim):
            sim.tick(clock())
        start, _ = servo.relative_state(tool_sim.position, part_sim.position)
        target = start.copy()
        target[:3, 3] += OBSTACLE_OFFSET
        distances: list[float] = []
        stalled = None
        for k in range(PERIODS):
            now = clock()
            d, _ = meter.between_robots(_state(tool_sim), _state(part_sim))
            distances.append(d)
            if stalled is None and d < servo.collision.influence_distance:
                stalled = k  # the spindle is within d_i: the servo now misses its periods
            if stalled is None or k >= stalled + stall_periods:
                servo.accept(PoseCommand(now, target.copy()), now)
                out = servo.step(now, tool_sim.position.copy(), part_sim.position.copy(),
                                 True)
                for sim, qd in ((tool_sim, out.qd_tool), (part_sim, out.qd_part)):
                    sim.command_subscription.callback(Float64MultiArray(data=qd.tolist()))
            clock.now_ns += period_ns
            for sim in (tool_sim, part_sim):
                sim.tick(clock())
        assert stalled is not None, "the spindle never came within the influence distance"
        return distances, servo
    finally:
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()


@pytest.mark.slow
def test_a_stalled_servo_does_not_drive_the_demo_robots_into_the_part_robot():
    options = parse_args(["--scenario", "obstacle"])
    distances, servo = _run_cell(options, STALL_PERIODS)
    d_s = servo.collision.safety_distance
    # held at most SIM_COMMAND_TIMEOUT (< (d_i - d_s) / (2 xi): two commands in a row from
    # the same positions keep d_s), a damper-safe command keeps d_s
    assert min(distances) >= d_s - 1e-3, f"closest {min(distances) * 1e3:.3f} mm"
    assert distances[-1] == pytest.approx(d_s, abs=1e-4)  # and the servo stops at d_s
    scene = servo.collision
    assert (scene.influence_distance - d_s) / scene.gain > 2 * SIM_COMMAND_TIMEOUT


@pytest.mark.slow
def test_without_the_stall_the_demo_cell_stops_at_the_safety_distance():
    distances, servo = _run_cell(parse_args(["--scenario", "obstacle"]), 0)
    d_s = servo.collision.safety_distance
    assert min(distances) >= d_s - 1e-3
    assert distances[-1] == pytest.approx(d_s, abs=1e-4)
