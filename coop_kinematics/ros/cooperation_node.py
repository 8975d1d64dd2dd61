"""``cooperation``: the tool's motion relative to the workpiece (seed 001, eqs. 49-62).

The tool robot (``tool_robot``) carries the tool frame {T} at its tip, the part robot
(``part_robot``) the workpiece frame {S}. docs/ros-interface-cooperation.md is the full
interface (topics, QoS, parameters, pairing, staleness, diagnostics). This file is the wiring
of the ROS-free rules (``coop_kinematics.streams``, which the offline analysis runs too):
``<role>/joint_states`` into each robot's ``RobotStream``, pairs by ``StampPairing``, each
pair's ``Cooperation.combine_into`` out on the ``outputs`` topics (``ros.outputs.RowOutputs``),
staleness by ``StalenessJudge`` on a timer, ``/diagnostics`` by
``ros.diagnostics.cooperation_status``. Robots named by no parameter come from
``<role>/robot_description`` (``ros.robot_description``; ``_use_robot`` rebuilds the pair).

``CooperationNode(**node_kwargs)`` takes rclpy ``Node`` keyword arguments; ``main(args=None)``
is the console script (exit 0 on shutdown, 2 on bad configuration).
"""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from coop_kinematics.parameters import (
    BASE_POSE_KEYS,
    OUTPUTS,
    base_pose_matrix,
    cooperation_from_parameters,
    cooperation_parameter_specs,
    estimator_config,
    input_config_changed,
    joint_state_input_specs,
    pairing_from_parameters,
    runtime_specs,
    set_stale_timeout,
    stale_check_period_s,
)
from coop_kinematics.ros.diagnostics import DiagnosticsPublisher, cooperation_status
from coop_kinematics.ros.executors import run_node_main
from coop_kinematics.ros.joint_state_input import JointStateSubscription, deserialize_joint_state
from coop_kinematics.ros.outputs import RowOutputs, output_publishers, output_specs
from coop_kinematics.ros.params import declare_parameters, install_runtime_validation
from coop_kinematics.ros.qos import joint_state_qos, output_qos
from coop_kinematics.ros.robot_description import (
    description_report,
    fill_waiting_status,
    role_descriptions,
    waiting_role_values,
)
from coop_kinematics.streams import ROLES, RejectReason, pair_stamp
from coop_kinematics.streams.input_report import (
    LOSS_COUNTING_SEQUENCE,
    LOSS_COUNTING_STAMPS,
    PeriodRate,
)
from coop_kinematics.streams.joint_state_intake import (
    JointStateIntake,
    RoleInput,
    continued_role_inputs,
)
from coop_kinematics.streams.validation import Rejection

__all__ = ["OUTPUTS", "PARAMETERS", "CooperationNode", "base_pose_matrix", "main"]

PARAMETERS = (
    # the node's own (robots, base poses, frames, pairing, outputs: ROS-free, shared with
    # analyze_bag), then the estimator/QoS and runtime ones every joint_states node has
    *cooperation_parameter_specs(),
    *joint_state_input_specs(),
    *runtime_specs(),
)


class CooperationNode(Node):
    """The cooperation node (see the module docstring)."""

    def __init__(self, node_name: str = "cooperation", **node_kwargs) -> None:
        super().__init__(node_name, **node_kwargs)
        values = declare_parameters(self, PARAMETERS)
        self.world_frame = values["world_frame"]
        self._frames = {"part": values["part_frame"], "tool": values["tool_frame"]}
        self.stale_timeout = float(values["stale_timeout"])
        self.outputs = tuple(values["outputs"])
        self._base_values = {key: list(values[key]) for key in BASE_POSE_KEYS}
        config = estimator_config(values)
        # input lost before the callback: see JointStateSubscription
        by_sequence = values["executor"] != "events"
        self.loss_counting = LOSS_COUNTING_SEQUENCE if by_sequence else LOSS_COUNTING_STAMPS
        self._stream_args = {"config": config, "max_abs_value": values["max_abs_joint_value"],
                             "losses_from_stamps": not by_sequence}
        self.inputs: dict[str, RoleInput] = {}  # both robots' once both models are known
        self.inputs_without_model = {role: 0 for role in ROLES}
        self.pairing, self.staleness = pairing_from_parameters(values)
        self.non_finite_results = 0
        self._zero_stamp_warned = False
        # arrivals and staleness checks read this clock (tests give the node their own)
        self._monotonic: Callable[[], float] = time.monotonic
        self.pair_rate = PeriodRate(time.monotonic())  # pairs published per report period
        self._qos = output_qos(values["output_depth"])
        self.output_publishers = output_publishers(self, self._qos, self.outputs)

        in_qos = joint_state_qos(values["joint_states_qos"], values["joint_states_depth"])
        self.joint_states = {role: JointStateSubscription(
            self, f"{role}/joint_states", in_qos, by_sequence,
            functools.partial(self._joint_input, role), functools.partial(self._process, role),
            functools.partial(self._input_without_model, role)) for role in ROLES}
        self.diagnostics = DiagnosticsPublisher(
            self, f"{self.get_fully_qualified_name()}: cooperation", "", self._fill_status,
            period_s=values["diagnostics_period"])
        self._stale_timer = self.create_timer(stale_check_period_s(self.stale_timeout),
                                              self._check_stale)
        # the robots: from the parameters now, or from <role>/robot_description when
        # <role>_robot is empty (issue 16); _use_robot builds what depends on them
        self.tool_robot = self.part_robot = self.cooperation = None
        self._robots: dict = {}
        self.descriptions = role_descriptions(self, values, ROLES, self._use_robot,
                                              self._names_in_flight)
        install_runtime_validation(self, PARAMETERS, self._apply_parameters)
        if self.cooperation is None:
            self.get_logger().info(
                "waiting for " + " and ".join(d.topic for d in self.descriptions.values()))

    def _names_in_flight(self, role: str) -> list[str] | tuple[str, ...] | None:
        entry = self.inputs.get(role)
        return None if entry is None else entry.stream.validator.last_names

    def _use_robot(self, role: str, robot) -> None:
        """Take ``robot`` as the ``role`` robot (from the parameters at start, or a
        robot_description); once both are known, build everything that depends on them,
        then apply it (a failing rebuild leaves the old pair whole). A robot rebuilt with the
        same joint names keeps its validator and estimator; with other joints they start
        over; its counts go on either way. Its states waiting for a partner (rows of the
        old model) are dropped."""
        robots = {**self._robots, role: robot}
        if len(robots) < len(ROLES):
            self._robots = robots
            return
        cooperation = cooperation_from_parameters(robots, self._base_values)
        inputs = continued_role_inputs(robots, self.inputs, ROLES, self._stream_args,
                                       deserialize_joint_state)
        part_frame = self._frames["part"] or robots["part"].tip_frame
        tool_frame = self._frames["tool"] or robots["tool"].tip_frame
        specs = output_specs(self.outputs, {"part": part_frame, "tool": tool_frame},
                             cooperation.n_joints)
        output = RowOutputs(self, self._qos, specs, cooperation.relative_layout,
                            self.output_publishers)
        # everything built: apply
        for each, entry in self.inputs.items():
            if inputs[each] is not entry:
                self.pairing.drop_waiting(entry.index)
        self._robots, self.inputs, self.cooperation = robots, inputs, cooperation
        self.tool_robot, self.part_robot = robots["tool"], robots["part"]
        self.part_frame, self.tool_frame = part_frame, tool_frame
        self.output, self._row = output, cooperation.new_relative_row()
        tool, part = self.tool_robot, self.part_robot
        self.diagnostics.status.hardware_id = f"{tool.name}+{part.name}"
        self.get_logger().info(
            f"tool robot {tool.name!r} {list(tool.joint_names)} -> {tool_frame}; part robot "
            f"{part.name!r} {list(part.joint_names)} -> {part_frame}; publishing "
            f"{list(self.outputs)}")

    @property
    def pairs_made(self) -> int:
        """Pairs published (paired, and their relative kinematics finite)."""
        return self.pairing.pairs_made - self.non_finite_results

    # -- configuration -----------------------------------------------------------------

    def _apply_parameters(self, changes: dict) -> str | None:
        try:
            new, max_abs = input_config_changed(self._stream_args, changes)
        except ValueError as exc:
            return str(exc)
        bases = {key: list(changes.get(key, self._base_values[key])) for key in BASE_POSE_KEYS}
        rebuild = bases != self._base_values and self.cooperation is not None
        cooperation = cooperation_from_parameters(self._robots, bases) if rebuild else None
        # everything validated: apply
        self._base_values = bases
        self._stream_args.update(config=new, max_abs_value=max_abs)
        for entry in self.inputs.values():
            # a change restarts the estimator ("parameters changed")
            entry.stream.config, entry.stream.max_abs_value = new, max_abs
        if cooperation is not None:
            self.cooperation = cooperation
        if "max_skew" in changes:
            self.pairing.max_skew_ns = round(changes["max_skew"] * 1e9)
        if "stale_timeout" in changes:
            self.stale_timeout = float(changes["stale_timeout"])
            check_s = set_stale_timeout(self.pairing, self.staleness, self.stale_timeout)
            self.destroy_timer(self._stale_timer)
            self._stale_timer = self.create_timer(check_s, self._check_stale)
        return None

    # -- hot path ----------------------------------------------------------------------

    def _joint_input(self, role: str) -> JointStateIntake | None:
        entry = self.inputs.get(role)
        return None if entry is None else entry.joint_input

    def _input_without_model(self, role: str) -> None:
        self.inputs_without_model[role] += 1  # a robot's model not known yet: nothing to pair

    def _process(self, role: str, data: bytes) -> Rejection | None:
        """One serialized JointState of ``role``: taken, paired, the pair published."""
        entry = self.inputs[role]
        joint_input = entry.joint_input
        zero_stamps = joint_input.zero_stamps
        stamp_ns, rejection = joint_input.take_serialized(data, self._now_ns)
        stamped = joint_input.zero_stamps == zero_stamps  # a header stamp, not the node clock
        if not stamped and not self._zero_stamp_warned:
            self._zero_stamp_warned = True
            self.get_logger().warning(f"{role}/joint_states with a zero stamp: paired by the "
                                      "node clock at arrival instead")
        if rejection is not None:
            return rejection
        if self.staleness.arrived(entry.index, self._monotonic()):
            self.get_logger().info(f"{role} robot {entry.robot.name!r} is back")
            self.diagnostics.publish_now()
        row = entry.stream.row
        partner = self.pairing.offer(entry.index, stamp_ns, row.copy(), header_stamp=stamped)
        if partner is None:
            return None
        partner_stamp, partner_row = partner
        tool_row, part_row = (row, partner_row) if role == "tool" else (partner_row, row)
        self.cooperation.combine_into(tool_row, part_row, self._row)
        # nothing non-finite is published (both robots' own rows were finite, checked by
        # their streams; only the combination can overflow). No estimator restarts: a
        # restart here would happen at whatever point the other robot's stream has reached,
        # making each robot's qdd depend on how the streams interleave (docs/reliability.md)
        if not self.output.publish(self._row, pair_stamp(stamp_ns, partner_stamp)):
            self.non_finite_results += 1
            self.get_logger().warning(
                f"{RejectReason.NON_FINITE_RESULT.value}: relative kinematics of a pair is not "
                "finite (values too large); nothing published", throttle_duration_sec=1.0)
            return None
        self.pair_rate.count += 1
        return None

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- staleness and diagnostics -----------------------------------------------------

    def _check_stale(self) -> None:
        """The staleness check (a timer): ``streams.StalenessJudge`` at the node's clock."""
        turned = self.staleness.check(self._monotonic())
        for index in turned:
            role = ROLES[index]
            self.pairing.drop_waiting(index)
            self.get_logger().warning(
                f"{role} robot '{self.inputs[role].robot.name}' stale: no {role}/joint_states "
                f"for {self.staleness.silence_s(index):.3f} s of running time (stale_timeout "
                f"{self.stale_timeout:g} s)")
        if turned:
            self.diagnostics.publish_now()

    def _fill_status(self, status: DiagnosticStatus) -> None:
        sources = {f"{role}.robot_description": d for role, d in self.descriptions.items()}
        if self.cooperation is None:  # waiting for (or refused) a robot's first description
            fill_waiting_status(status, sources, waiting_role_values(
                self._robots, self.inputs_without_model, ROLES))
            return
        pair_rate = self.pair_rate.take_hz(time.monotonic())
        for role, entry in self.inputs.items():
            publishers = self.joint_states[role].subscription.get_publisher_count()
            entry.joint_input.set_single_publisher(publishers <= 1)
        cooperation_status(self, status, pair_rate, self.get_clock().now().nanoseconds,
                           self._monotonic(), description_report(sources))


_SUMMARY = (
    "Pairs tool/joint_states and part/joint_states by stamp and publishes the tool's motion "
    "relative to the workpiece: relative_pose, relative_twist, relative_velocity, "
    "relative_twist_part, relative_accel, relative_jacobian and /diagnostics."
)


def main(args: list[str] | None = None) -> int:
    """Console script ``cooperation``: returns 0 on shutdown, 2 on bad configuration."""
    return run_node_main(CooperationNode, args, "cooperation", PARAMETERS, _SUMMARY)


if __name__ == "__main__":
    sys.exit(main())
