"""cooperative_servo's messages: joint states in, commands in, joint commands out.

- ``JointStateSource``: a robot's joint_states (the nodes' intake into a ``RobotStream``,
  positions only) and the arrival time of the latest;
- ``twist_command_from_message`` / ``pose_command_from_message``: validated commands;
- ``CommandOutputs``: ``<role>/commands`` Float64MultiArray or ``<role>/joint_trajectory``
  (``COMMAND_OUT_TYPES``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from coop_kinematics.ros.joint_state_input import joint_state_intake
from coop_kinematics.ros.message_conversions import stamp_to_ns
from coop_kinematics.ros.qos import output_qos
from coop_kinematics.servo import (
    PoseCommand,
    Refusal,
    ServoStep,
    TwistCommand,
    pose_command,
    twist_command,
)
from coop_kinematics.servo.parameters import COMMAND_OUT_TYPES
from coop_kinematics.streams.estimator import EstimatorConfig
from coop_kinematics.streams.robot_stream import RobotStream
from coop_kinematics.streams.validation import Rejection

__all__ = [
    "COMMAND_OUT_TYPES",
    "CommandOutputs",
    "JointStateSource",
    "pose_command_from_message",
    "twist_command_from_message",
]


def twist_command_from_message(msg: TwistStamped, part_frame: str, tool_frame: str
                               ) -> TwistCommand | Refusal:
    """A TwistStamped as a validated command (header.frame_id: part or tool frame)."""
    lin, ang = msg.twist.linear, msg.twist.angular
    return twist_command(stamp_to_ns(msg.header.stamp), msg.header.frame_id,
                         (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z), part_frame, tool_frame)


def pose_command_from_message(msg: PoseStamped, part_frame: str) -> PoseCommand | Refusal:
    """A PoseStamped ({T} in {S}, header.frame_id = part frame) as a validated target."""
    p, o = msg.pose.position, msg.pose.orientation
    return pose_command(stamp_to_ns(msg.header.stamp), msg.header.frame_id, (p.x, p.y, p.z),
                        (o.x, o.y, o.z, o.w), part_frame)


class JointStateSource:
    """One robot's joint_states for ``cooperative_servo``: a ``JointStateIntake`` into a
    ``RobotStream`` (the nodes' validation; the servo uses only positions, so the estimator
    runs with accelerations off), plus when the latest accepted state arrived.

    ``take(data, now_ns)`` reads one serialized JointState; on success ``q`` holds the
    positions (model order, a copy) and ``last_arrival_ns`` the arrival time on the node's
    clock; returns the rejection or None (the stream counts both). ``live(now_ns,
    timeout_s)``: a state arrived within ``timeout_s`` (False before the first).
    """

    def __init__(self, robot: Any, max_abs_value: float, losses_from_stamps: bool) -> None:
        config = EstimatorConfig(acceleration_mode="zero", cutoff_hz=0.0, max_gap_s=0.5)
        self.stream = RobotStream(robot, config, max_abs_value, need_qd=False,
                                  need_qdd=False, losses_from_stamps=losses_from_stamps)
        self.input = joint_state_intake(self.stream)
        self.counter = self.stream.counter
        self.validator = self.stream.validator
        self.q: np.ndarray | None = None
        self.last_arrival_ns: int | None = None
        self.stale_events = 0

    def take(self, data: bytes, now_ns: Callable[[], int]) -> Rejection | None:
        """One serialized JointState; see the class docstring."""
        _, rejection = self.input.take_serialized(data, now_ns)
        if rejection is not None:
            return rejection
        self.q = self.stream.q.copy()
        self.last_arrival_ns = now_ns()
        return None

    def silence_s(self, now_ns: int, started_ns: int) -> float:
        """Seconds since the last accepted state (since ``started_ns`` before the first)."""
        last = started_ns if self.last_arrival_ns is None else self.last_arrival_ns
        return (now_ns - last) * 1e-9

    def live(self, now_ns: int, timeout_s: float) -> bool:
        """A state was accepted within the last ``timeout_s`` seconds."""
        return self.last_arrival_ns is not None and (
            now_ns - self.last_arrival_ns) <= timeout_s * 1e9


class CommandOutputs:
    """Both robots' command publishers (see the module docstring); ``published`` counts.

    ``robots`` (role -> robot) may be empty: the publishers are created at once, the
    messages by ``set_robots(robots)`` (again when a robot's description changes)."""

    def __init__(self, node, out_type: str, robots: dict, depth: int, period_s: float,
                 roles: Sequence[str] = ("tool", "part")) -> None:
        if out_type not in COMMAND_OUT_TYPES:
            raise ValueError(f"command_out_type must be one of {COMMAND_OUT_TYPES}")
        self.trajectory = out_type == "trajectory"
        self.period_s = period_s
        self.published = 0
        msg_type, topic = ((JointTrajectory, "joint_trajectory") if self.trajectory
                           else (Float64MultiArray, "commands"))
        self._publishers = {role: node.create_publisher(msg_type, f"{role}/{topic}",
                                                        output_qos(depth)) for role in roles}
        self._parts = []  # (publisher, message, slice of the servo's joint vector)
        if robots:
            self.set_robots(robots)

    def set_robots(self, robots: dict) -> None:
        """The messages for ``robots`` (role -> robot, in the servo's joint order)."""
        parts = []
        start = 0
        for role, robot in robots.items():
            n = robot.n_joints
            joints = slice(start, start + n)
            start += n
            if self.trajectory:
                msg = JointTrajectory()
                msg.joint_names = list(robot.joint_names)
                point = JointTrajectoryPoint()
                sec, frac = divmod(self.period_s, 1.0)
                point.time_from_start.sec = int(sec)
                point.time_from_start.nanosec = round(frac * 1e9)
                msg.points = [point]
            else:
                msg = Float64MultiArray()
            parts.append((self._publishers[role], msg, joints))
        self._parts = parts

    def publish(self, step: ServoStep) -> None:
        """Publish ``step.qd`` (and, for trajectories, ``step.q + step.qd * period``)."""
        qd = step.qd.tolist()
        for publisher, msg, joints in self._parts:
            if self.trajectory:
                point = msg.points[0]
                point.velocities = qd[joints]
                ahead = step.q[joints] + step.qd[joints] * self.period_s
                point.positions = ahead.tolist()
            else:
                msg.data = qd[joints]
            publisher.publish(msg)
        self.published += 1
