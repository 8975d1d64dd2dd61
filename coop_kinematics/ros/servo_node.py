"""``cooperative_servo``: drive both robots from a desired motion of the tool relative to the part.

The ROS wiring of :mod:`coop_kinematics.servo` (the law, its formulas and citations are there;
the full interface, timing and diagnostics are in docs/ros-interface-servo.md). Robots and
base poses are chosen as in ``cooperation`` (same parameters;
:mod:`coop_kinematics.ros.servo_parameters`). All topic names are relative.

- In: ``tool/joint_states``, ``part/joint_states``; ``relative_twist_cmd`` (TwistStamped) or
  ``relative_pose_cmd`` (PoseStamped) (messages read in ``ros.servo_io``; the last command
  received wins, refused ones are counted by reason, logged at most once a second, ignored).
- Out, on a timer every ``publish_period`` from the latest state of each robot:
  ``<role>/commands`` or ``<role>/joint_trajectory`` (``ros.servo_io.CommandOutputs``), ``~/status``
  (``servo.status``); ``/diagnostics`` (``ros.diagnostics.servo_status``);
  ``~/collision_markers`` on its own timer (``ros.collision_markers``).
- ``~/pause_servo`` (``servo.status.PauseSwitch``); the collision scene from the
  parameters (``collision.parameters``).

``CooperativeServoNode(start_timer=True, clock_ns=None, **node_kwargs)``: with
``start_timer=False`` and a ``clock_ns`` callable a harness steps it itself (``step()``,
``publish_markers()``: no timer of its own then), the same clock stamping arrivals.
``main(args=None)``: the console script (exit 0 / 2).
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from std_msgs.msg import Int8
from std_srvs.srv import SetBool

from coop_kinematics.collision.parameters import description_reader
from coop_kinematics.ros.collision_markers import CollisionMarkers
from coop_kinematics.ros.diagnostics import DiagnosticsPublisher, servo_status
from coop_kinematics.ros.executors import run_node_main
from coop_kinematics.ros.joint_state_input import JointStateSubscription
from coop_kinematics.ros.params import declare_parameters
from coop_kinematics.ros.qos import joint_state_qos, output_qos
from coop_kinematics.ros.robot_description import role_descriptions
from coop_kinematics.ros.servo_io import (
    CommandOutputs,
    JointStateSource,
    pose_command_from_message,
    twist_command_from_message,
)
from coop_kinematics.ros.servo_parameters import (
    PARAMETERS,
    SUMMARY,
    joint_limits,
    servo_config,
    servo_for_pair,
    velocities_by_name,
)
from coop_kinematics.serialized_outputs import prepare
from coop_kinematics.servo import (
    CooperativeServo,
    Refusal,
    RefusalReason,
    ServoState,
    ServoStep,
)
from coop_kinematics.servo.status import PauseSwitch, status_code

__all__ = ["PARAMETERS", "CooperativeServoNode", "main"]

ROLES = ("tool", "part")


class CooperativeServoNode(Node):
    """The cooperative_servo node (see the module docstring)."""

    def __init__(self, node_name: str = "cooperative_servo", start_timer: bool = True,
                 clock_ns: Callable[[], int] | None = None, **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        self._timers_on = start_timer
        values = declare_parameters(self, PARAMETERS)
        self._values = values
        prepare()  # the compiled JointState reader, before the first message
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
        self.markers: CollisionMarkers | None = None
        self.servo: CooperativeServo | None = None
        self.part_frame = self.tool_frame = ""
        in_qos = joint_state_qos(values["joint_states_qos"], values["joint_states_depth"])
        self.joint_states = {role: JointStateSubscription(
            self, f"{role}/joint_states", in_qos, self._by_sequence,
            functools.partial(self._joint_input, role),
            functools.partial(self._take_joint_state, role),
            functools.partial(self._input_while_waiting, role)) for role in ROLES}
        self.joint_subscriptions = {role: j.subscription for role, j in self.joint_states.items()}
        command_qos = joint_state_qos(values["command_qos"], 10)
        self.create_subscription(TwistStamped, "relative_twist_cmd", self._on_twist, command_qos)
        self.create_subscription(PoseStamped, "relative_pose_cmd", self._on_pose, command_qos)
        self.outputs = CommandOutputs(self, values["command_out_type"], {},
                                      values["output_depth"], config.period_s, ROLES)
        self.status_publisher = self.create_publisher(Int8, "~/status", output_qos(10))
        self.status = Int8()
        self.pause = PauseSwitch()
        self.create_service(SetBool, "~/pause_servo", self._on_pause)
        self.refused = {reason.value: 0 for reason in RefusalReason}
        self.last_refusal = ""
        self.commands_accepted = self.commands_without_model = 0
        self.internal_errors = self.cycles = 0
        self.periods_by_state = {state.value: 0 for state in ServoState}
        self.last_step: ServoStep | None = None
        self._at_rest = 0
        self._started_ns = self.clock_ns()
        self.descriptions = role_descriptions(self, values, ROLES, self._use_robot,
                                              self._names_in_flight, description_reader(values))
        self.diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: cooperative_servo",
            self._hardware_id(), functools.partial(servo_status, self),
            values["diagnostics_period"])
        self.timer = self.create_timer(config.period_s, self.step) if start_timer else None
        if self.servo is None:
            self.get_logger().info(
                "waiting for " + " and ".join(d.topic for d in self.descriptions.values()))

    def _hardware_id(self) -> str:
        return "+".join(self.robots[role].name for role in ROLES if role in self.robots)

    def _names_in_flight(self, role: str):
        source = self.sources.get(role)
        return source.validator.last_names if source is not None else None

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
            servo = servo_for_pair(values, robots, limits)
            if self.servo is not None:
                servo.command, servo.feedforward = self.servo.command, self.servo.feedforward
                servo.previous[:] = velocities_by_name(self.servo.previous, self.robots, robots)
        # everything built: apply
        self._limits, self.robots, self.sources[role] = limits, robots, source
        if servo is None:
            return
        self.servo = servo
        self._use_markers(servo.collision)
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

    def _use_markers(self, scene) -> None:
        """~/collision_markers of ``scene`` (a rebuild replaces them), on their own timer."""
        period = self._values["collision_markers_period"]
        if scene is None or period <= 0.0:
            return
        if self.markers is not None:
            self.destroy_publisher(self.markers.publisher)
        else:
            if self._timers_on:  # a harness that steps the node publishes them itself
                self.create_timer(period, self.publish_markers)
        self.markers = CollisionMarkers(self, scene, self.world_frame)

    def publish_markers(self) -> None:
        """~/collision_markers at the latest joint states (the markers' timer calls it)."""
        tool, part = self.sources["tool"], self.sources["part"]
        if tool.q is not None and part.q is not None:
            self.markers.publish(tool.q, part.q)

    # -- inputs ------------------------------------------------------------------------

    def _joint_input(self, role: str):
        source = self.sources.get(role)
        return None if source is None else source.input

    def _take_joint_state(self, role: str, data: bytes):
        return self.sources[role].take(data, self.clock_ns)

    def _input_while_waiting(self, role: str) -> None:
        self.descriptions[role].input_while_waiting()  # no model of this robot yet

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

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response
                  ) -> SetBool.Response:
        response.message = self.pause.set(request.data, self.servo)
        response.success = True
        self.get_logger().info(f"~/pause_servo: {response.message}")
        return response

    def _take_command(self, topic: str, command) -> None:
        if self.pause.holds():  # counted, not applied
            return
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
        servo = self.servo
        failures_before = servo.solver_failures + servo.non_finite_results
        failed = False
        try:
            out = servo.step(now, tool.q, part.q, live)
            failed = servo.solver_failures + servo.non_finite_results > failures_before
        except Exception as exc:  # an internal error stops both robots at once
            self.internal_errors += 1
            failed = True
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
        self.status.data = int(status_code(out.state, self.pause.paused, failed))
        self.status_publisher.publish(self.status)
        return out


def main(args: list[str] | None = None) -> int:
    """Console script ``cooperative_servo``: returns 0 on shutdown, 2 on bad configuration."""
    return run_node_main(CooperativeServoNode, args, "cooperative_servo", PARAMETERS, SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
