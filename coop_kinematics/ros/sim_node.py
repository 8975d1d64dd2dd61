"""``joint_state_sim``: JointState for a robot along a smooth sum-of-sines trajectory.

The embedded stand-in for a real robot (demo, tests). Publishes ``joint_states``
(sensor_msgs/JointState, relative name, reliable, keep last 10) at ``rate_hz``, joints
named as the robot model names them, with exact velocities (and exact accelerations
available from ``SineTrajectory``; JointState has no field for them). Like a controller
sampling at a fixed rate, it publishes one sample per period of the node clock, stamped on
the grid ``k / rate_hz`` (so sims of one rate stamp alike): a timer tick that comes late
(the process stalled) publishes the samples it missed, each with its own stamp and values,
up to ``MAX_CATCH_UP`` of them (a longer stall skips the older ones).

The trajectory is ``coop_kinematics.simulation.SineTrajectory`` (ROS-free), with
t = (stamp - start stamp) in seconds.

Velocity-command mode (parameter ``command_topic`` non-empty; the loop of
``cooperative_servo`` closes on it): the node subscribes ``command_topic``
(std_msgs/Float64MultiArray, one velocity per joint in the model's joint order: what
ros2_control's JointGroupVelocityController takes on ``~/commands``) and, like such a
controller, holds the last valid command. Positions start at ``offsets`` and are integrated
exactly under that zero-order hold: at each tick ``q += qd_held (t - t_previous)``, then a
command received since the previous tick becomes ``qd_held``; the message carries ``q`` and
``qd_held``; ``command_timeout`` > 0 is a driver's watchdog (held that long after the tick
that took it, then zero). A command of the wrong length or with a non-finite number is
refused (``commands_refused``, a warning at most once a second) and the held command stays.

The robot: parameter ``robot`` (a built-in name or a .yaml/.urdf file) or
``robot_description`` (URDF text, with ``base_link``/``tip_link``). With both empty (the
default) the node reads the URDF from the ``robot_description`` topic of its namespace, as
robot_state_publisher publishes it (``coop_kinematics.ros.robot_description``): it publishes
nothing until a description arrives, a later different one rebuilds the model (joints of the
same name keep their simulated position and held velocity; a description whose joints are not
all among those it publishes is refused, the old model kept), a malformed one is counted and
logged once. In that mode it publishes ``/diagnostics`` (status ``"<node fqn>:
joint_state_sim"``, every ``diagnostics_period`` s): WARN while waiting, ERROR while the latest
description is refused, and the ``robot_description.*`` counters.

What this module offers: ``JointStateSimNode(**node_kwargs)`` (its
``trajectory`` and ``origin_ns`` attributes give the exact values of any published
message; ``tick(now_ns)`` publishes one message, for harnesses that step time themselves with
``start_timer=False``); ``main(args=None)`` (console script).
"""

from __future__ import annotations

import array
import math
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from coop_kinematics.parameters import description_parameter_specs
from coop_kinematics.ros.diagnostics import DiagnosticsPublisher, key_values
from coop_kinematics.ros.executors import DEFAULT_EXECUTOR, EXECUTOR_CHOICES, run_node_main
from coop_kinematics.ros.params import ConfigurationError, ParameterSpec, declare_parameters
from coop_kinematics.ros.qos import output_qos
from coop_kinematics.ros.robot_description import robot_or_description
from coop_kinematics.simulation import SineTrajectory

__all__ = ["MAX_CATCH_UP", "PARAMETERS", "JointStateSimNode", "main"]

MAX_CATCH_UP = 25  # samples one late tick may publish (half the nodes' default input queue)


def _finite_list(value: list[float]) -> str | None:
    if not all(math.isfinite(v) for v in value):
        return f"{value} contains a non-finite number"
    return None


def _frequencies(value: list[float]) -> str | None:
    if not all(math.isfinite(v) and v >= 0.0 for v in value):
        return f"{value}: frequencies must be finite and >= 0"
    return None


PARAMETERS = (
    *description_parameter_specs(),
    ParameterSpec("rate_hz", 100.0, "Publishing rate (Hz).", minimum=0.1, maximum=100000.0),
    ParameterSpec(
        "amplitudes",
        [0.4, 0.1],
        "Amplitudes A_k of the sines (rad for rotation joints, m for translations).",
        check=_finite_list,
    ),
    ParameterSpec(
        "frequencies_hz",
        [0.2, 0.7],
        "Frequencies f_k (Hz) of the sines; as many as amplitudes.",
        check=_frequencies,
    ),
    ParameterSpec(
        "offsets",
        [0.0],
        "Per-joint offsets (one value for all joints, or one per joint).",
        check=_finite_list,
    ),
    ParameterSpec(
        "publish_velocity",
        True,
        "Publish exact velocities (false: positions only, to exercise estimation).",
    ),
    ParameterSpec(
        "executor",
        DEFAULT_EXECUTOR,
        "Executor of the console script: 'events' or 'single_threaded'.",
        choices=EXECUTOR_CHOICES,
    ),
    ParameterSpec(
        "command_topic",
        "",
        "Velocity-command mode when set: integrate the joint velocities received on this "
        "topic (std_msgs/Float64MultiArray, the robot's joint order), starting at offsets; "
        "empty: the sum-of-sines trajectory.",
    ),
    ParameterSpec(
        "command_timeout", 0.0,
        "Velocity-command mode: seconds a command is held after the tick that took it, zero "
        "after that unless a new one came (a driver's watchdog); 0: held until the next "
        "command, as ros2_control's JointGroupVelocityController does.",
        minimum=0.0, maximum=3600.0),
    ParameterSpec(
        "diagnostics_period",
        1.0,
        "Period (s) of the /diagnostics status (published only while the description comes "
        "from the robot_description topic).",
        minimum=0.01,
        maximum=3600.0,
    ),
)


class JointStateSimNode(Node):
    """The joint_state_sim node (see the module docstring)."""

    def __init__(self, node_name: str = "joint_state_sim", start_timer: bool = True,
                 **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        values = declare_parameters(self, PARAMETERS)
        self._values = values
        try:  # what does not depend on the robot is checked at start, whatever the source
            SineTrajectory(values["amplitudes"], values["frequencies_hz"], [0.0], 1)
        except ValueError as exc:
            raise ConfigurationError(
                f"parameters 'amplitudes'/'frequencies_hz'/'offsets': {exc}"
            ) from exc
        self.publish_velocity = values["publish_velocity"]
        self.robot = None  # until robot_description arrives (description from the topic)
        self.publisher = self.create_publisher(JointState, "joint_states", output_qos(10))
        self.origin_ns = self.get_clock().now().nanoseconds
        self.published = 0
        self.command_topic = values["command_topic"]
        self.commands_received = self.commands_refused = 0
        self._last_tick_ns: int | None = None
        self.command_timeout_ns = round(values["command_timeout"] * 1e9)
        self._held_until_ns: float = math.inf  # the watchdog's end of the held command
        self._command_new = False  # a command arrived since the last tick
        self.robot_description = robot_or_description(
            self, values, "", "robot_description", self._use_robot,
            lambda: self._msg.name if self.published else None)
        if self.command_topic:
            self.command_subscription = self.create_subscription(
                Float64MultiArray, self.command_topic, self._on_command, output_qos(10))
        self.period_ns = max(1, round(1e9 / values["rate_hz"]))
        self._next_sample: int | None = None  # index k of the next sample, stamp k * period
        self.timer = None
        if start_timer:
            self.timer = self.create_timer(1.0 / values["rate_hz"], self._on_timer)
        self.diagnostics = None
        if self.robot_description is not None:
            self.diagnostics = DiagnosticsPublisher(
                self, f"{self.get_fully_qualified_name()}: joint_state_sim", "",
                self._fill_status, period_s=values["diagnostics_period"])

    def _use_robot(self, robot) -> None:
        """Build what the published messages need from ``robot`` (at start, or when a new
        description arrives: joints of the same name keep their simulated positions and held
        velocities). Raises ConfigurationError when the parameters do not fit it."""
        values = self._values
        n = robot.n_joints
        try:
            trajectory = SineTrajectory(
                values["amplitudes"], values["frequencies_hz"], values["offsets"], n
            )
        except ValueError as exc:
            raise ConfigurationError(
                f"parameters 'amplitudes'/'frequencies_hz'/'offsets': {exc}"
            ) from exc
        position = trajectory.offsets.copy()
        held = np.zeros(n)
        if self.robot is not None:
            old = {name: i for i, name in enumerate(self.robot.joint_names)}
            for i, name in enumerate(robot.joint_names):
                if name in old:
                    position[i] = self.position[old[name]]
                    held[i] = self.held_velocity[old[name]]
        msg = JointState()
        msg.name = list(robot.joint_names)
        # the setters may copy: keep the arrays the message actually holds
        msg.position = array.array("d", bytes(8 * n))
        velocity = array.array("d", bytes(8 * n))
        if self.publish_velocity:
            msg.velocity = velocity
            velocity = msg.velocity
        self.trajectory = trajectory
        self._msg = msg
        self._position = msg.position
        self._velocity = velocity
        self._position_view = np.frombuffer(self._position, dtype=np.float64)
        self._velocity_view = np.frombuffer(self._velocity, dtype=np.float64)
        self.held_velocity = held
        self._newest_command = held
        self.position = position
        self.robot = robot

    def _on_command(self, msg: Float64MultiArray) -> None:
        values = np.asarray(msg.data, dtype=float)
        n = self.robot.n_joints if self.robot is not None else 0
        if self.robot is None or values.shape != (n,) or not np.isfinite(values).all():
            self.commands_refused += 1
            expected = (f"{n} finite joint velocities" if self.robot is not None
                        else "no model yet: waiting for robot_description")
            self.get_logger().warning(
                f"{self.command_topic}: refused a command of {values.size} values ({expected})",
                throttle_duration_sec=1.0)
            return
        self.commands_received += 1
        self._newest_command = values
        self._command_new = True

    def _on_timer(self) -> None:
        """The samples due on the grid ``k * period_ns`` since the last tick (catching up)."""
        due = self.get_clock().now().nanoseconds // self.period_ns  # the newest sample due
        if self._next_sample is None or due - self._next_sample >= MAX_CATCH_UP:
            self._next_sample = due  # the first tick, or after a long stall
        while self._next_sample <= due:
            self.tick(self._next_sample * self.period_ns)
            self._next_sample += 1

    def tick(self, now_ns: int | None = None) -> None:
        """Publish the state at ``now_ns`` (default: the node clock) and count it."""
        if self.robot is None:
            return  # no model yet (waiting for robot_description): nothing to publish
        if now_ns is None:
            now_ns = self.get_clock().now().nanoseconds
        if self.command_topic:
            if self._last_tick_ns is not None:
                held_ns = min(now_ns, self._held_until_ns) - self._last_tick_ns
                self.position += self.held_velocity * (max(0.0, held_ns) * 1e-9)
            self._last_tick_ns = now_ns
            if self._command_new:
                self.held_velocity, self._command_new = self._newest_command, False
                self._held_until_ns = now_ns + (self.command_timeout_ns or math.inf)
            elif now_ns >= self._held_until_ns and self.held_velocity.any():  # not renewed
                self.held_velocity = np.zeros_like(self.held_velocity)
            q, qd = self.position, self.held_velocity
        else:
            q, qd, _ = self.trajectory.evaluate((now_ns - self.origin_ns) * 1e-9)
        self._position_view[...] = q
        if self.publish_velocity:
            self._velocity_view[...] = qd
        stamp = self._msg.header.stamp
        stamp.sec, stamp.nanosec = divmod(now_ns, 1_000_000_000)
        self.publisher.publish(self._msg)
        self.published += 1

    def _fill_status(self, status: DiagnosticStatus) -> None:
        """The description's state (waiting / refused) and what is published."""
        level, problem = self.robot_description.status()
        robot = self.robot
        status.hardware_id = robot.name if robot is not None else ""
        status.level = level
        status.message = problem or "ok"
        pairs = [
            ("robot", robot.name if robot is not None else ""),
            ("joints", ",".join(robot.joint_names) if robot is not None else ""),
            ("published", self.published),
            ("commands_received", self.commands_received),
            ("commands_refused", self.commands_refused),
            *self.robot_description.key_values(),
        ]
        status.values = key_values(pairs)


_SUMMARY = (
    "Publishes joint_states for a robot model along a smooth sum-of-sines trajectory, with "
    "exact velocities."
)


def main(args: list[str] | None = None) -> int:
    """Console script ``joint_state_sim``: returns 0 on shutdown, 2 on bad configuration."""
    return run_node_main(JointStateSimNode, args, "joint_state_sim", PARAMETERS, _SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
