"""``cooperative_servo``: drive both robots from a desired motion of the tool relative to the part.

The ROS wiring of :mod:`coop_kinematics.servo` (the law, its formulas and citations are there;
the full interface, timing and diagnostics are in docs/ros-interface-servo.md). Robots and
base poses are chosen as in ``cooperation`` (same parameters;
:mod:`coop_kinematics.ros.servo_parameters`). All topic names are relative.

- In: ``tool/joint_states``, ``part/joint_states``; ``relative_twist_cmd`` (TwistStamped) or
  ``relative_pose_cmd`` (PoseStamped) (messages read in ``ros.servo_io``; the last command
  received wins, refused ones are counted by reason, logged at most once a second, ignored).
- Out, on a timer every ``publish_period`` from the latest state of each robot:
  ``<role>/commands`` or ``<role>/joint_trajectory`` (``ros.servo_io.CommandOutputs``);
  ``/diagnostics`` (``ros.diagnostics.servo_status``).

``CooperativeServoNode(start_timer=True, clock_ns=None, **node_kwargs)``: with
``start_timer=False`` and a ``clock_ns`` callable a harness steps it itself (``step()``), the
same clock stamping arrivals. ``main(args=None)``: the console script (exit 0 / 2).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.cooperation_node import base_pose_matrix
from coop_kinematics.ros.diagnostics import DiagnosticsPublisher, key_values, servo_status
from coop_kinematics.ros.executors import run_node_main
from coop_kinematics.ros.params import declare_parameters
from coop_kinematics.ros.qos import joint_state_qos
from coop_kinematics.ros.robot_description import robot_or_description
from coop_kinematics.ros.servo_io import (
    CommandOutputs,
    JointStateSource,
    pose_command_from_message,
    twist_command_from_message,
)
from coop_kinematics.ros.servo_parameters import PARAMETERS, joint_limits, servo_config
from coop_kinematics.servo import (
    CooperativeServo,
    JointLimitSet,
    Refusal,
    RefusalReason,
    ServoState,
    ServoStep,
)
from coop_kinematics.streams.joint_state_intake import names_last_matched

__all__ = ["PARAMETERS", "CooperativeServoNode", "main"]

ROLES = ("tool", "part")
INTERNAL_ERROR = "internal_error"


class CooperativeServoNode(Node):
    """The cooperative_servo node (see the module docstring)."""

    def __init__(self, node_name: str = "cooperative_servo", start_timer: bool = True,
                 clock_ns: Callable[[], int] | None = None, **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        values = declare_parameters(self, PARAMETERS)
        self._values = values
        self.clock_ns = clock_ns or (lambda: self.get_clock().now().nanoseconds)
        self.world_frame = values["world_frame"]
        config = servo_config(values)
        self.stale_timeout = values["stale_timeout"]
        self.halt_message_count = values["halt_message_count"]
        self._by_sequence = values["executor"] != "events"
        # filled by _use_robot: from the parameters now, or from <role>/robot_description
        self.robots: dict = {}
        self._limits: dict = {}
        self.sources: dict = {}
        self.servo: CooperativeServo | None = None
        self.part_frame = self.tool_frame = ""
        in_qos = joint_state_qos(values["joint_states_qos"], values["joint_states_depth"])
        self.joint_subscriptions = {}
        for role in ROLES:
            handler = self._on_joint_state_info if self._by_sequence else self._on_joint_state
            self.joint_subscriptions[role] = self.create_subscription(
                JointState, f"{role}/joint_states", functools.partial(handler, role), in_qos,
                raw=True)
        command_qos = joint_state_qos(values["command_qos"], 10)
        self.create_subscription(TwistStamped, "relative_twist_cmd", self._on_twist, command_qos)
        self.create_subscription(PoseStamped, "relative_pose_cmd", self._on_pose, command_qos)
        self.outputs = CommandOutputs(self, values["command_out_type"], {},
                                      values["output_depth"], config.period_s, ROLES)
        self.refused = {reason.value: 0 for reason in RefusalReason}
        self.last_refusal = ""
        self.commands_accepted = 0
        self.commands_without_model = 0
        self.internal_errors = 0
        self.cycles = 0
        self.periods_by_state = {state.value: 0 for state in ServoState}
        self.last_step: ServoStep | None = None
        self._at_rest = 0
        self._started_ns = self.clock_ns()
        self.descriptions = {}
        for role in ROLES:
            source = robot_or_description(
                self, values, f"{role}_", f"{role}/robot_description",
                functools.partial(self._use_robot, role),
                functools.partial(self._names_in_flight, role))
            if source is not None:
                self.descriptions[role] = source
        self.diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: cooperative_servo",
            self._hardware_id(), self._fill_status, values["diagnostics_period"])
        self.timer = self.create_timer(config.period_s, self.step) if start_timer else None
        if self.servo is None:
            self.get_logger().info(
                "waiting for " + " and ".join(d.topic for d in self.descriptions.values()))

    def _hardware_id(self) -> str:
        return "+".join(self.robots[role].name for role in ROLES if role in self.robots)

    def _names_in_flight(self, role: str):
        source = self.sources.get(role)
        return names_last_matched(source.validator) if source is not None else None

    def _use_robot(self, role: str, robot) -> None:
        """Take ``robot`` as the ``role`` robot (from the parameters at start, or a
        robot_description); once both are known, build the servo for the pair. A rebuild
        keeps the command in use and the previous velocities of joints of the same name (the
        acceleration limits go on from them). Raises ConfigurationError (limits, frames)."""
        values = self._values
        limits = {**self._limits, role: joint_limits(values, role, robot)}
        robots = {**self.robots, role: robot}
        old = self.robots.get(role)
        same_joints = old is not None and old.joint_names == robot.joint_names
        source = self.sources.get(role) if same_joints else JointStateSource(
            robot, values["max_abs_joint_value"], not self._by_sequence)
        servo = None
        if len(robots) == len(ROLES):
            tool, part = robots["tool"], robots["part"]
            cooperation = Cooperation(tool, part, base_pose_matrix(values["tool_base_pose"]),
                                      base_pose_matrix(values["part_base_pose"]))
            servo = CooperativeServo(
                cooperation, JointLimitSet.concatenate(limits["tool"], limits["part"]),
                servo_config(values))
            servo.relative_state(np.zeros(tool.n_joints), np.zeros(part.n_joints))
            if self.servo is not None:
                servo.command, servo.feedforward = self.servo.command, self.servo.feedforward
                servo.previous[:] = self._previous_by_name(robots)
        # everything built: apply
        self._limits, self.robots, self.sources[role] = limits, robots, source
        if servo is None:
            return
        self.servo = servo
        self.part_frame = values["part_frame"] or robots["part"].tip_frame
        self.tool_frame = values["tool_frame"] or robots["tool"].tip_frame
        self.outputs.set_robots({r: robots[r] for r in ROLES})
        if getattr(self, "diagnostics", None) is not None:
            self.diagnostics.status.hardware_id = self._hardware_id()
        tool, part = robots["tool"], robots["part"]
        self.get_logger().info(
            f"tool robot '{tool.name}' {list(tool.joint_names)} -> {self.tool_frame}; part "
            f"robot '{part.name}' {list(part.joint_names)} -> {self.part_frame}; every "
            f"{servo.config.period_s:g} s to {values['command_out_type']}")

    def _previous_by_name(self, robots: dict) -> np.ndarray:
        """The servo's previous joint velocities, carried by joint name into ``robots``."""
        old = self.servo
        before = {}
        start = 0
        for role in ROLES:
            names = self.robots[role].joint_names
            for i, name in enumerate(names):
                before[(role, name)] = old.previous[start + i]
            start += len(names)
        return np.array([before.get((role, name), 0.0) for role in ROLES
                         for name in robots[role].joint_names])

    # -- inputs ------------------------------------------------------------------------

    def _on_joint_state_info(self, role: str, data: bytes, info: dict) -> None:
        if role in self.sources:
            self.sources[role].input.count_lost_before(info)
        self._on_joint_state(role, data)

    def _on_joint_state(self, role: str, data: bytes) -> None:
        if role not in self.sources:  # no model of this robot yet
            self.descriptions[role].input_while_waiting()
            return
        try:
            rejection = self.sources[role].take(data, self.clock_ns)
        except Exception as exc:  # the node never dies on input: count and report it
            self.internal_errors += 1
            self.sources[role].counter.reject(INTERNAL_ERROR, f"{type(exc).__name__}: {exc}")
            self.get_logger().error(f"{role}/joint_states processing failed: {exc}",
                                    throttle_duration_sec=1.0)
            return
        if rejection is not None:
            self.get_logger().warning(
                f"{role}/joint_states rejected ({rejection.reason.value}): {rejection.detail}",
                throttle_duration_sec=1.0)

    def _on_twist(self, msg: TwistStamped) -> None:
        if self.servo is None:  # a robot's model not known yet: nothing to command
            self.commands_without_model += 1
            return
        self._take_command("relative_twist_cmd",
                           twist_command_from_message(msg, self.part_frame, self.tool_frame))

    def _on_pose(self, msg: PoseStamped) -> None:
        if self.servo is None:
            self.commands_without_model += 1
            return
        self._take_command("relative_pose_cmd", pose_command_from_message(msg, self.part_frame))

    def _take_command(self, topic: str, command) -> None:
        refusal = command if isinstance(command, Refusal) else self.servo.accept(
            command, self.clock_ns())
        if refusal is None:
            self.commands_accepted += 1
            return
        self.refused[refusal.reason.value] += 1
        self.last_refusal = f"{topic}: {refusal.reason.value}: {refusal.detail}"
        self.get_logger().warning(f"{topic} refused ({refusal.reason.value}): {refusal.detail}",
                                  throttle_duration_sec=1.0)

    # -- one period --------------------------------------------------------------------

    def step(self, now_ns: int | None = None) -> ServoStep | None:
        """One servo period at ``now_ns`` (default: the clock); publishes; returns the step."""
        now = self.clock_ns() if now_ns is None else now_ns
        if self.servo is None:
            return None  # a robot's model not known yet: nothing to command
        tool, part = self.sources["tool"], self.sources["part"]
        if tool.q is None or part.q is None:
            return None  # no positions known yet: nothing to command
        live = all(s.live(now, self.stale_timeout) for s in self.sources.values())
        previous = self.last_step.state if self.last_step is not None else None
        try:
            out = self.servo.step(now, tool.q, part.q, live)
        except Exception as exc:  # an internal error stops both robots at once
            self.internal_errors += 1
            self.get_logger().error(f"servo period failed: {type(exc).__name__}: {exc}",
                                    throttle_duration_sec=1.0)
            self.servo.previous[:] = 0.0
            out = ServoStep(qd=np.zeros(self.servo.n_joints), q=np.concatenate((tool.q, part.q)),
                            n_tool=self.servo.n_tool, state=ServoState.HALTING)
        self.cycles += 1
        self.periods_by_state[out.state.value] += 1
        self.last_step = out
        if out.state is not previous:
            if out.state is ServoState.STALE:
                for source in self.sources.values():
                    source.stale_events += not source.live(now, self.stale_timeout)
            if ServoState.STALE in (out.state, previous):
                self.diagnostics.publish_now()  # at once, not at the next period
            self.get_logger().info(f"state {previous} -> {out.state}", throttle_duration_sec=1.0)
        resting = out.state in (ServoState.IDLE, ServoState.STALE) and not out.qd.any()
        self._at_rest = self._at_rest + 1 if resting else 0
        if self.halt_message_count == 0 or self._at_rest <= self.halt_message_count:
            self.outputs.publish(out)
        return out

    # -- diagnostics -------------------------------------------------------------------

    def _fill_status(self, status: DiagnosticStatus) -> None:
        described = [(level, problem) for level, problem in
                     (d.status() for d in self.descriptions.values()) if problem is not None]
        description_pairs = [pair for role, d in self.descriptions.items()
                             for pair in d.key_values(f"{role}.robot_description")]
        if self.servo is None:  # waiting for (or refused) a robot's first description
            status.level = max(level for level, _ in described)
            status.message = "; ".join(problem for _, problem in described)
            status.values = key_values([("state", "waiting"),
                                        ("commands_without_model", self.commands_without_model),
                                        *description_pairs])
            return
        servo_status(self, status, described, description_pairs)


_SUMMARY = (
    "Drives the tool robot and the part robot so that the tool moves relative to the part as "
    "commanded (relative_twist_cmd or relative_pose_cmd): damped least squares on the relative "
    "Jacobian, joint limits, command timeout; publishes <role>/commands or "
    "<role>/joint_trajectory and /diagnostics."
)


def main(args: list[str] | None = None) -> int:
    """Console script ``cooperative_servo``: returns 0 on shutdown, 2 on bad configuration."""
    return run_node_main(CooperativeServoNode, args, "cooperative_servo", PARAMETERS, _SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
