"""``cooperative_servo``'s parameters: the servo's (``coop_kinematics/servo/parameters.py``,
ROS-free), the collision ones (``collision/parameters.py``) and the runtime ones, in that
order (``PARAMETERS``); ``SUMMARY`` (its ``--help``); ``servo_for_pair(values, robots,
limits)``: the servo the parameters build for two robots. Errors are
:class:`~coop_kinematics.parameters.ConfigurationError` naming the parameter.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from coop_kinematics.collision.parameters import COLLISION_PARAMETERS, collision_scene
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.parameters import ConfigurationError, base_pose_matrix, runtime_specs
from coop_kinematics.servo import CooperativeServo, JointLimitSet
from coop_kinematics.servo.parameters import (
    SERVO_PARAMETERS,
    joint_limits,
    servo_config,
    velocities_by_name,
)

# joint_limits, servo_config and velocities_by_name: for ros/servo_node.py
__all__ = ["PARAMETERS", "SUMMARY", "joint_limits", "servo_config", "servo_for_pair",
           "velocities_by_name"]

PARAMETERS = (*SERVO_PARAMETERS, *COLLISION_PARAMETERS, *runtime_specs())

SUMMARY = (
    "Drives the tool robot and the part robot so that the tool moves relative to the part as "
    "commanded (relative_twist_cmd or relative_pose_cmd): one constrained solve per period "
    "holds the joint limits and the collision dampers; command timeout, ~/pause_servo; "
    "publishes <role>/commands or <role>/joint_trajectory, ~/status, ~/collision_markers "
    "and /diagnostics."
)


def servo_for_pair(values: Mapping[str, Any], robots: Mapping[str, Any],
                   limits: Mapping[str, JointLimitSet]) -> CooperativeServo:
    """The servo of ``robots["tool"]`` and ``robots["part"]`` with their ``limits``, the
    base poses and the collision scene of the parameters (its constructor runs every kernel
    and branch once: warm)."""
    cooperation = Cooperation(robots["tool"], robots["part"],
                              base_pose_matrix(values["tool_base_pose"]),
                              base_pose_matrix(values["part_base_pose"]))
    scene = collision_scene(values, robots)
    try:
        return CooperativeServo(
            cooperation, JointLimitSet.concatenate(limits["tool"], limits["part"]),
            servo_config(values), collision=scene)
    except ValueError as exc:  # the damper does not fit the period
        raise ConfigurationError(f"parameters 'collision_gain' / 'publish_period': {exc}"
                                 ) from exc
