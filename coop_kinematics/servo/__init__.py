"""The ROS-free control law of ``cooperative_servo`` (issue 14).

- :mod:`.law`: weighted damped least squares with Chiaverini's variable damping, the
  null-space pull toward mid-range, the pose error (eqs. S1-S6);
- :mod:`.limits`: ``JointLimitSet``, velocity/position bounds (eq. L1), the period's motion
  bounds (eq. C1), uniform scaling, the acceleration ramp, ``limits_from_model``;
- :mod:`.constrained`: one constrained solve per period (eqs. C1-C4: limits and collision
  dampers as constraints, task scaling, DAQP), the ``CollisionSource`` protocol;
- :mod:`.commands`: ``TwistCommand``, ``PoseCommand`` and their validation (``Refusal``);
- :mod:`.controller`: ``CooperativeServo`` (one period: ``step``), ``ServoConfig``,
  ``ServoState``, ``ServoStep``;
- :mod:`.parameters`: the node's parameter specs (but the collision ones) and what they
  build (joint limits, ``ServoConfig``).

Nothing here imports ROS; the node is :mod:`coop_kinematics.ros.servo_node`.
"""

from coop_kinematics.servo.commands import (
    CommandFrame,
    PoseCommand,
    Refusal,
    RefusalReason,
    TwistCommand,
    pose_command,
    twist_command,
)
from coop_kinematics.servo.controller import CooperativeServo, ServoConfig, ServoState, ServoStep
from coop_kinematics.servo.limits import JointLimitSet, limits_from_model

__all__ = [
    "CommandFrame",
    "CooperativeServo",
    "JointLimitSet",
    "PoseCommand",
    "Refusal",
    "RefusalReason",
    "ServoConfig",
    "ServoState",
    "ServoStep",
    "TwistCommand",
    "limits_from_model",
    "pose_command",
    "twist_command",
]
