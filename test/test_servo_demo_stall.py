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

The same lockstep cell runs the default scenario, the circle: what the real-time circle run
(test_servo_demo.py, a stress test) claims, that the servo tracks, judged on periods rather
than on how many a loaded machine lets run in wall time.
"""

from __future__ import annotations

import argparse
import collections
import math
import os
from collections.abc import Callable

import numpy as np
import pytest
from rclpy.context import Context
from sensor_msgs.msg import JointState
from servo_cell import (
    MeasuredDistance,
    MeasuredPair,
    SimulatedClock,
    base_pose,
    position_error,
    rotation_error,
)
from std_msgs.msg import Float64MultiArray

from coop_kinematics.ros.servo_demo import (
    OBSTACLE_OFFSET,
    PART_BASE,
    SIM_COMMAND_TIMEOUT,
    circle_target,
    demo_nodes,
    parse_args,
)
from coop_kinematics.servo import PoseCommand, ServoState

STALL_PERIODS = 60  # 0.6 s at the demo's 100 Hz: what the collector's full pass can take
PERIODS = 250


def _obstacle_target(start: np.ndarray) -> np.ndarray:
    """The obstacle scenario's target: the start pose moved by ``OBSTACLE_OFFSET``."""
    target = start.copy()
    target[:3, 3] += OBSTACLE_OFFSET
    return target


def _state(sim) -> JointState:
    """The sim's simulated joint positions, by name."""
    return JointState(name=list(sim.robot.joint_names), position=sim.position.tolist())


def _run_cell(options: argparse.Namespace, stall_periods: int = 0,
              target_at: Callable[[np.ndarray, float], np.ndarray] | None = None,
              record: list[tuple[float, np.ndarray, ServoState]] | None = None,
              periods: int = PERIODS, state_delay: int = 0) -> tuple[list[float], object]:
    """Distances (m, measured at every tick) and the servo node of one lockstep run.

    The target is ``target_at(start, t)`` (default: the obstacle scenario's, ``start`` moved
    by ``OBSTACLE_OFFSET``), ``start`` the relative pose the test measures at the start;
    ``record`` collects, each period the servo runs, (t, the relative pose measured at t,
    the servo's state). With ``state_delay`` the servo steps on the sims' positions of that
    many periods before (joint states that reach it late)."""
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
        start = meter.pair.pose(_state(tool_sim), _state(part_sim))
        t0 = clock()
        distances: list[float] = []
        stalled = None
        late = collections.deque(maxlen=state_delay + 1)  # positions, oldest first
        for k in range(periods):
            now = clock()
            t = (now - t0) * 1e-9
            d, _ = meter.between_robots(_state(tool_sim), _state(part_sim))
            distances.append(d)
            late.append((tool_sim.position.copy(), part_sim.position.copy()))
            if stalled is None and d < servo.collision.influence_distance:
                stalled = k  # the spindle is within d_i: the servo now misses its periods
            if stalled is None or k >= stalled + stall_periods:
                target = _obstacle_target(start) if target_at is None else target_at(start, t)
                servo.accept(PoseCommand(now, target), now)
                out = servo.step(now, *late[0], True)
                if record is not None:
                    record.append((t, meter.pair.pose(_state(tool_sim), _state(part_sim)),
                                   out.state))
                for sim, qd in ((tool_sim, out.qd_tool), (part_sim, out.qd_part)):
                    sim.command_subscription.callback(Float64MultiArray(data=qd.tolist()))
            clock.now_ns += period_ns
            for sim in (tool_sim, part_sim):
                sim.tick(clock())
        if target_at is None:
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


@pytest.mark.slow
def test_joint_states_two_periods_late_keep_the_demo_cell_from_the_part_robot():
    """The demo's design claim (SIM_COMMAND_TIMEOUT): commands computed from positions that
    are not current, two in a row from the same ones, keep d_s. Here every command is computed
    from the positions of two periods before. (The dampers take the positions as current:
    50 ms late the same cell came to 4.2 mm, 80 ms late 3.4 mm into the table.)"""
    distances, servo = _run_cell(parse_args(["--scenario", "obstacle"]), state_delay=2)
    d_s = servo.collision.safety_distance
    assert min(distances) >= d_s - 1e-3, f"closest {min(distances) * 1e3:.3f} mm"
    assert distances[-1] == pytest.approx(d_s, abs=1e-4)


@pytest.mark.slow
def test_the_demo_circle_is_tracked_within_1mm_after_the_first_second():
    """What ``coop_servo_demo`` (default: the circle) claims when it exits 0, in lockstep: the
    servo tracks (the real-time run, test_servo_demo.py, is a stress test: on a loaded machine
    its wall-clock periods come late). The demo's own nodes and options; the error of the
    measured relative pose (Pinocchio) to the circle's target at the same instant."""
    options = parse_args([])
    record: list[tuple[float, np.ndarray, ServoState]] = []
    _run_cell(options, target_at=lambda start, t: circle_target(
        start, t, options.radius, options.lap, options.tilt), record=record, periods=400)
    assert len(record) == 400
    start = record[0][1]
    after = [(position_error(pose, circle_target(start, t)),
              rotation_error(pose, circle_target(start, t)), state)
             for t, pose, state in record if t >= 1.0]
    assert len(after) == 300
    assert all(state is ServoState.TRACKING for _, _, state in after)
    assert max(p for p, _, _ in after) < 1e-3
    assert math.degrees(max(r for _, r, _ in after)) < 0.1
