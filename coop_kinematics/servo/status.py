"""``cooperative_servo``'s ``~/status`` code and its ``~/pause_servo`` switch.

**Status codes** (``std_msgs/Int8`` on ``~/status``, one message every servo period): the
values of MoveIt Servo's ``moveit_servo::StatusCode`` (Jazzy,
``moveit_ros/moveit_servo/include/moveit_servo/utils/datatypes.hpp``) where the meaning is the
same; MoveIt Servo leaves 2 (``HALT_FOR_SINGULARITY``) and 3
(``DECELERATE_FOR_LEAVING_SINGULARITY``) to its singularity scaling, which this servo does not
have (it damps and goes on), so they never appear here. Codes from 100 up are this servo's
own (states MoveIt Servo has no code for); ``docs/ros-interface-servo.md`` lists them.

**Pause** (``std_srvs/SetBool`` on ``~/pause_servo``, MoveIt Servo's service name): ``true``
pauses: the command in use is dropped, both robots decelerate to zero within their
acceleration limits and stay there (the dampers still hold); commands received while paused
are counted (``commands_while_paused``), not applied. ``false`` resumes: the next command
received applies.
"""

from __future__ import annotations

import enum
from typing import Any

from coop_kinematics.servo import ServoState

__all__ = ["STATE_CODES", "PauseSwitch", "StatusCode", "status_code"]


class StatusCode(enum.IntEnum):
    """The ``~/status`` values (see the module docstring)."""

    INVALID = -1  # MoveIt's INVALID: the period's computation failed (decelerating stop)
    NO_WARNING = 0  # idle or tracking
    DECELERATE_FOR_APPROACHING_SINGULARITY = 1  # state singular: the damping is active
    DECELERATE_FOR_COLLISION = 4  # collision_slowing
    HALT_FOR_COLLISION = 5  # collision_halt
    JOINT_BOUND = 6  # joint_bound: a position limit holds the task scale below 1
    LIMITED = 100  # a velocity or acceleration limit holds the task scale below 1
    HALTING = 101  # no live command: decelerating to zero
    STALE = 102  # a robot's joint states are stale: decelerating to zero
    PAUSED = 103  # paused by ~/pause_servo


STATE_CODES: dict[ServoState, StatusCode] = {
    ServoState.IDLE: StatusCode.NO_WARNING,
    ServoState.TRACKING: StatusCode.NO_WARNING,
    ServoState.SINGULAR: StatusCode.DECELERATE_FOR_APPROACHING_SINGULARITY,
    ServoState.COLLISION_SLOWING: StatusCode.DECELERATE_FOR_COLLISION,
    ServoState.COLLISION_HALT: StatusCode.HALT_FOR_COLLISION,
    ServoState.JOINT_BOUND: StatusCode.JOINT_BOUND,
    ServoState.LIMITED: StatusCode.LIMITED,
    ServoState.HALTING: StatusCode.HALTING,
    ServoState.STALE: StatusCode.STALE,
}


def status_code(state: ServoState, paused: bool, failed: bool) -> StatusCode:
    """The code of a period: ``INVALID`` if its computation failed (an internal error, a
    solver failure or a non-finite result), else ``PAUSED`` while paused, else the state's."""
    if failed:
        return StatusCode.INVALID
    if paused:
        return StatusCode.PAUSED
    return STATE_CODES[state]


class PauseSwitch:
    """The pause state of a servo node (see the module docstring)."""

    def __init__(self) -> None:
        self.paused = False
        self.commands_while_paused = 0
        self.pauses = 0

    def set(self, paused: bool, servo: Any) -> str:
        """Pause (drop ``servo``'s command, if a servo exists yet) or resume; returns the
        service response's message."""
        if paused == self.paused:
            return "already paused" if paused else "not paused"
        self.paused = paused
        if not paused:
            return "resumed: the next command applies"
        self.pauses += 1
        if servo is not None:
            servo.command = None  # no live command: both robots decelerate to zero
        return "paused: decelerating to zero; commands are counted, not applied"

    def holds(self) -> bool:
        """True while paused; counts the command that it keeps from the servo."""
        if self.paused:
            self.commands_while_paused += 1
        return self.paused
