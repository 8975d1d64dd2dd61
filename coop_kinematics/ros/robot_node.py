"""``robot_kinematics``: JointState in; tip pose, twists, accelerations and Jacobian out.

One process per robot; all topic names are relative (``-r __ns:=/tool_robot``). The full
interface (topics, QoS, parameters, diagnostics) is docs/ros-interface-robot.md. This file
is the wiring: ``joint_states`` (serialized, ``ros.joint_state_input``) into the robot's
``streams.RobotStream`` (validate -> estimate qd/qdd -> evaluate -> finite check), the row
out through ``ros.outputs.RowOutputs`` (only the topics in ``outputs``), ``/diagnostics``
(``"<node fqn>: kinematics"``, ``ros.diagnostics.robot_status``). The robot comes from
``robot`` / ``robot_description``, else from the ``robot_description`` topic
(``ros.robot_description``; a later different one rebuilds the model: ``_use_robot``).

``RobotKinematicsNode(**node_kwargs)`` takes rclpy ``Node`` keyword arguments
(``context``, ``namespace``, ``parameter_overrides``, ``cli_args``, ...) so the
testing harness can run it in-process. ``PARAMETERS`` lists the parameter specs
(``coop_kinematics.parameters``). ``main(args=None)`` is the console script.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from coop_kinematics.parameters import (
    ROBOT_OUTPUTS,
    description_parameter_specs,
    estimator_config,
    input_config_changed,
    joint_state_input_specs,
    robot_kinematics_method_specs,
    robot_output_specs,
    robot_singularity_specs,
    runtime_specs,
)
from coop_kinematics.ros.diagnostics import DiagnosticsPublisher, robot_status
from coop_kinematics.ros.executors import run_node_main
from coop_kinematics.ros.joint_state_input import JointStateSubscription, deserialize_joint_state
from coop_kinematics.ros.outputs import RowOutputs, output_publishers, output_specs
from coop_kinematics.ros.params import declare_parameters, install_runtime_validation
from coop_kinematics.ros.qos import joint_state_qos, output_qos
from coop_kinematics.ros.robot_description import (
    description_report,
    fill_waiting_status,
    robot_or_description,
)
from coop_kinematics.streams import RobotStream
from coop_kinematics.streams.input_report import (
    LOSS_COUNTING_SEQUENCE,
    LOSS_COUNTING_STAMPS,
)
from coop_kinematics.streams.joint_state_intake import continued_input
from coop_kinematics.streams.validation import Rejection

__all__ = ["OUTPUTS", "PARAMETERS", "RobotKinematicsNode", "main"]

OUTPUTS = ROBOT_OUTPUTS

PARAMETERS = (
    *description_parameter_specs(),
    *robot_output_specs(),  # base_frame, tip_frame, outputs
    *joint_state_input_specs(),
    *robot_kinematics_method_specs(),
    *runtime_specs(),
    *robot_singularity_specs(),
)


class RobotKinematicsNode(Node):
    """The robot_kinematics node (see the module docstring)."""

    def __init__(self, node_name: str = "robot_kinematics", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        values = declare_parameters(self, PARAMETERS)
        self._frames = (values["base_frame"], values["tip_frame"])
        self.outputs = tuple(values["outputs"])
        self.singularity_threshold = values["singularity_threshold"]
        config = estimator_config(values)
        # input lost before the callback: see JointStateSubscription
        by_sequence = values["executor"] != "events"
        self.loss_counting = LOSS_COUNTING_SEQUENCE if by_sequence else LOSS_COUNTING_STAMPS
        # the one input side (built with each model): validate -> estimate -> evaluate the
        # tip row -> finite check
        self._stream_args = {
            "config": config, "max_abs_value": values["max_abs_joint_value"],
            "need_qd": any(o in self.outputs for o in ("twist", "twist_local", "accel",
                                                       "accel_local")),
            "need_qdd": any(o in self.outputs for o in ("accel", "accel_local")),
            "method": values["kinematics_method"], "losses_from_stamps": not by_sequence,
        }
        self._zero_stamp_warned = False
        self._qos = output_qos(values["output_depth"])
        self.output_publishers = output_publishers(self, self._qos, self.outputs)
        self.robot = self.stream = self.joint_input = None  # until _use_robot
        self.joint_states = JointStateSubscription(
            self, "joint_states",
            joint_state_qos(values["joint_states_qos"], values["joint_states_depth"]),
            by_sequence, lambda: self.joint_input, self._process,
            lambda: self.robot_description.input_while_waiting())
        self.subscription = self.joint_states.subscription
        self.diagnostics = DiagnosticsPublisher(
            self,
            f"{self.get_fully_qualified_name()}: kinematics",
            "",
            self._fill_status,
            period_s=values["diagnostics_period"],
        )
        # the robot: from the parameters now, or from the robot_description topic when it
        # arrives (issue 16); _use_robot builds everything that depends on it
        self.robot_description = robot_or_description(
            self, values, "", "robot_description", self._use_robot,
            lambda: None if self.stream is None else self.stream.validator.last_names,
        )
        install_runtime_validation(self, PARAMETERS, self._apply_parameters)
        if self.robot is None:
            self.get_logger().info(f"waiting for robot_description on "
                                   f"{self.robot_description.topic}; then publishing "
                                   f"{list(self.outputs)}")

    def _use_robot(self, robot) -> None:
        """Build everything that depends on the robot model, at start or when a new
        robot_description arrives (the counters go on, the estimator restarts). The stream
        first (it compiles the evaluator: the step that can fail): a failing rebuild leaves
        the old model whole."""
        stream = RobotStream(robot, **self._stream_args)
        base_frame = self._frames[0] or robot.base_frame
        tip_frame = self._frames[1] or robot.tip_frame
        specs = output_specs(self.outputs, {"base": base_frame, "tip": tip_frame},
                             robot.n_joints)
        output = RowOutputs(self, self._qos, specs, stream.layout, self.output_publishers)
        joint_input = continued_input(stream, self.joint_input, False, deserialize_joint_state)
        self.stream, self.joint_input, self.output = stream, joint_input, output
        self.base_frame, self.tip_frame = base_frame, tip_frame
        self.diagnostics.status.hardware_id = robot.name
        self.robot = robot
        self.get_logger().info(
            f"robot {robot.name!r} joints {list(robot.joint_names)}; "
            f"publishing {list(self.outputs)} in frames {base_frame}/{tip_frame}"
        )

    # -- runtime parameters --------------------------------------------------------------

    def _apply_parameters(self, changes: dict) -> str | None:
        try:
            new, max_abs = input_config_changed(self._stream_args, changes)
        except ValueError as exc:
            return str(exc)
        self._stream_args.update(config=new, max_abs_value=max_abs)
        if self.robot is not None:
            # a change restarts the estimator ("parameters changed")
            self.stream.config, self.stream.max_abs_value = new, max_abs
        if "singularity_threshold" in changes:
            self.singularity_threshold = changes["singularity_threshold"]
        return None

    # -- hot path ------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _process(self, data: bytes) -> Rejection | None:
        """One serialized JointState: through the stream (counted there), then published."""
        stamp_ns, rejection = self.joint_input.take_serialized(data, self._now_ns)
        if self.joint_input.zero_stamps and not self._zero_stamp_warned:
            self._zero_stamp_warned = True
            self.get_logger().warning(
                "joint_states with a zero stamp: outputs are stamped with the node clock"
            )
        if rejection is None:  # the stream checked the whole row: every value is finite
            self.output.publish(self.stream.row, stamp_ns)
        return rejection

    # -- diagnostics ---------------------------------------------------------------------

    def _fill_status(self, status: DiagnosticStatus) -> None:
        publishers = self.subscription.get_publisher_count()
        description = self.robot_description
        sources = {} if description is None else {"robot_description": description}
        if self.robot is None:  # waiting for (or refused) the first robot_description
            fill_waiting_status(status, sources, [
                ("robot", ""), ("outputs", ",".join(self.outputs)),
                ("joint_states_publishers", publishers)])
            return
        self.joint_input.set_single_publisher(publishers <= 1)
        robot_status(self, status, publishers, self.get_clock().now().nanoseconds,
                     description_report(sources))


_SUMMARY = (
    "JointState in; tip pose, twists, classical accelerations and Jacobian out (one robot). "
    "Subscribes joint_states; publishes pose, twist, twist_local, accel, accel_local, "
    "jacobian and /diagnostics (relative names: use -r __ns:=/my_robot)."
)


def main(args: list[str] | None = None) -> int:
    """Console script ``robot_kinematics``: returns 0 on shutdown, 2 on bad configuration."""
    return run_node_main(RobotKinematicsNode, args, "robot_kinematics", PARAMETERS, _SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
