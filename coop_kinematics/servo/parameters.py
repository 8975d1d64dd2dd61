"""``cooperative_servo``'s parameters as data and what they build, ROS-free.

The robots are chosen as in ``cooperation``, with the same parameters (``tool_robot``,
``part_robot``, ``*_robot_description``, ``*_base_link``, ``*_tip_link``, ``tool_base_pose``,
``part_base_pose``, ``world_frame``, ``part_frame``, ``tool_frame``: the very specs of
``coop_kinematics.parameters.cooperation_parameter_specs``, read-only here).

- ``SERVO_PARAMETERS``: the specs (``coop_kinematics/ros/servo_parameters.py`` adds the
  collision and runtime ones); ``COMMAND_OUT_TYPES``, ``LIMIT_KINDS``;
- ``joint_limits(values, role, robot)``: the ``<role>_*_limits`` overrides merged with the
  robot description's limits; ``servo_config(values)``: the law's
  :class:`~coop_kinematics.servo.ServoConfig`. Both raise
  :class:`~coop_kinematics.parameters.ConfigurationError` naming the parameter;
- ``velocities_by_name(previous, old, new)``: a servo's joint velocities carried into the
  joint order of rebuilt robots.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from coop_kinematics.parameters import (
    ConfigurationError,
    ParameterSpec,
    cooperation_parameter_specs,
    description_parameter_specs,
    joint_state_input_specs,
)
from coop_kinematics.servo.controller import ServoConfig
from coop_kinematics.servo.limits import JointLimitSet, limits_from_model

__all__ = ["COMMAND_OUT_TYPES", "LIMIT_KINDS", "SERVO_PARAMETERS", "joint_limits",
           "servo_config", "velocities_by_name"]

COMMAND_OUT_TYPES = ("velocities", "trajectory")
LIMIT_KINDS = ("lower", "upper", "velocity", "acceleration")
_COOPERATION = {spec.name: spec for spec in cooperation_parameter_specs()}
_INPUT = {spec.name: spec for spec in joint_state_input_specs()}
_LIMIT_TEXT = {
    "lower": "Lower position limits (rad or m)",
    "upper": "Upper position limits (rad or m)",
    "velocity": "Velocity limits (rad/s or m/s, > 0; every joint needs a finite one)",
    "acceleration": "Acceleration limits (rad/s^2 or m/s^2, > 0; inf = steps allowed)",
}


def _limit_specs(role: str) -> tuple[ParameterSpec, ...]:
    return tuple(
        ParameterSpec(
            f"{role}_{kind}_limits",
            [math.nan],
            f"{_LIMIT_TEXT[kind]} of the {role} robot's joints, model order: one value for "
            "every joint or one per joint; NaN = the robot description's value (URDF <limit>, "
            "robot-file limits; none where it gives none), inf = no limit.",
        )
        for kind in LIMIT_KINDS
    )


SERVO_PARAMETERS = (
    *description_parameter_specs("tool_", "3tr", "tool/robot_description"),
    *description_parameter_specs("part_", "2r", "part/robot_description"),
    *(replace(_COOPERATION[name], read_only=True)
      for name in ("tool_base_pose", "part_base_pose", "world_frame")),
    replace(_COOPERATION["part_frame"],
            description="The part frame: the frame_id of relative_pose_cmd and of part-frame "
            "twist commands; empty: the part robot's tip frame."),
    replace(_COOPERATION["tool_frame"],
            description="The tool frame: the frame_id of tool-frame twist commands (rotated "
            "into the part frame); empty: the tool robot's tip frame."),
    ParameterSpec(
        "publish_period", 0.01,
        "Servo period (s): one command per robot every period, from the latest joint states.",
        minimum=1e-4, maximum=1.0),
    ParameterSpec(
        "command_out_type", "velocities",
        "'velocities': <role>/commands (Float64MultiArray, for JointGroupVelocityController); "
        "'trajectory': <role>/joint_trajectory (JointTrajectory, one point a period ahead).",
        choices=COMMAND_OUT_TYPES),
    ParameterSpec(
        "command_timeout", 0.1,
        "A command whose stamp is older than this (s) stops counting: both robots decelerate "
        "to zero. A zero stamp means the arrival time.",
        minimum=1e-3, maximum=60.0),
    ParameterSpec(
        "stale_timeout", 0.25,
        "A robot with no accepted joint_states for longer than this (s) is stale: both robots "
        "decelerate to zero, state 'stale'.",
        minimum=1e-3, maximum=3600.0),
    ParameterSpec(
        "singularity_threshold", 0.1,
        "Singular values of the (weighted) relative Jacobian below this are damped "
        "(Chiaverini 1997 eq. 15); state 'singular'. 0 = no damping.",
        minimum=0.0, maximum=100.0),
    ParameterSpec(
        "max_damping", 0.1,
        "Damping factor lambda_max at a zero singular value; equal to singularity_threshold, "
        "no direction's gain exceeds 1/singularity_threshold.",
        minimum=0.0, maximum=100.0),
    ParameterSpec(
        "part_motion_share", 0.5,
        "Where the pair is redundant, how much of the motion the part robot takes: 0 = none "
        "(tool only), 1 = all; no effect on an exactly determined pair such as 3TR + 2R.",
        minimum=0.0, maximum=1.0),
    ParameterSpec(
        "nullspace_gain", 1.0,
        "Rate (1/s) of the null-space pull toward mid-range of joints with finite position "
        "limits, for redundant pairs (more than 6 joints); 0 = off.",
        minimum=0.0, maximum=1000.0),
    ParameterSpec(
        "nullspace_speed_share", 0.1,
        "The null-space pull is bounded to this share of each joint's velocity limit (the "
        "relative twist drifts within a period by the second order of the joint motion); "
        "above 1 the pull may exceed the limit before its projection onto the null space.",
        minimum=0.0, maximum=1000.0),
    ParameterSpec(
        "pose_gain", 10.0,
        "Proportional gain (1/s) on the pose error of relative_pose_cmd; pose_gain x "
        "publish_period must be <= 1.",
        minimum=0.0, maximum=1.0e4),
    ParameterSpec(
        "pose_feedforward", True,
        "Add the twist between successive pose targets (within command_timeout) to the "
        "proportional term."),
    *_limit_specs("tool"),
    *_limit_specs("part"),
    ParameterSpec(
        "halt_message_count", 4,
        "Zero commands published once at rest (idle or stale) before going quiet; 0 = keep "
        "publishing every period.",
        minimum=0, maximum=1000000),
    *(replace(_INPUT[name], read_only=True)
      for name in ("max_abs_joint_value", "joint_states_qos", "joint_states_depth")),
    ParameterSpec(
        "command_qos", "sensor_data",
        "relative_twist_cmd / relative_pose_cmd subscription QoS (keep last 10): "
        "'sensor_data' (best effort, matches every publisher) or 'reliable'.",
        choices=_INPUT["joint_states_qos"].choices),
)
"""The servo's parameters up to the collision ones (``ros/servo_parameters.py`` adds those
and the runtime ones, in this order)."""


def joint_limits(values: Mapping[str, Any], role: str, robot: Any) -> JointLimitSet:
    """The ``role`` robot's limits: the ``<role>_*_limits`` overrides over the description's."""
    described = limits_from_model(robot)  # the model's limits (URDF, YAML, built-ins)
    n = robot.n_joints
    chosen = {}
    for kind in LIMIT_KINDS:
        name = f"{role}_{kind}_limits"
        given = list(values[name])
        if len(given) not in (1, n):
            raise ConfigurationError(
                f"parameter '{name}': expected 1 or {n} values (joints "
                f"{list(robot.joint_names)}), got {len(given)}")
        given_array = np.array(given * n if len(given) == 1 else given, dtype=float)
        chosen[kind] = np.where(np.isnan(given_array), getattr(described, kind), given_array)
    for i, joint in enumerate(robot.joint_names):
        velocity = chosen["velocity"][i]
        if not (math.isfinite(velocity) and velocity > 0.0):
            raise ConfigurationError(
                f"parameter '{role}_velocity_limits': joint '{joint}' has no finite velocity "
                f"limit > 0 (got {velocity}; the robot description gives "
                f"{described.velocity[i]}): give one")
    try:
        return JointLimitSet(**chosen)
    except ValueError as exc:
        raise ConfigurationError(f"parameters '{role}_*_limits': {exc}") from exc


def servo_config(values: Mapping[str, Any]) -> ServoConfig:
    """The law's settings from the parameters."""
    try:
        return ServoConfig(
            period_s=values["publish_period"],
            command_timeout_s=values["command_timeout"],
            singularity_threshold=values["singularity_threshold"],
            max_damping=values["max_damping"],
            part_motion_share=values["part_motion_share"],
            nullspace_gain=values["nullspace_gain"],
            nullspace_speed_share=values["nullspace_speed_share"],
            pose_gain=values["pose_gain"],
            pose_feedforward=values["pose_feedforward"],
        )
    except ValueError as exc:
        raise ConfigurationError(f"parameters 'pose_gain'/'publish_period': {exc}") from exc


def velocities_by_name(previous: np.ndarray, old: Mapping[str, Any],
                       new: Mapping[str, Any]) -> np.ndarray:
    """A servo's joint velocities ``previous`` (robots ``old``, tool first) carried by joint
    name into the joint order of the robots ``new`` (0 for a joint ``old`` has not)."""
    before = {}
    start = 0
    for role in ("tool", "part"):
        names = old[role].joint_names
        for i, name in enumerate(names):
            before[(role, name)] = previous[start + i]
        start += len(names)
    return np.array([before.get((role, name), 0.0) for role in ("tool", "part")
                     for name in new[role].joint_names])
