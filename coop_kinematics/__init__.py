"""coop_kinematics: matrix-exponential kinematics of cooperating robots.

The core (this package's ``model``, ``kinematics`` and ``cooperation`` modules)
imports nothing from ROS; ``coop_kinematics.ros`` is the thin ROS 2 layer.

Example:
    >>> from coop_kinematics import load_robot
    >>> robot = load_robot("3r")
    >>> state = robot.kinematics([0.1, -0.2, 0.3], qd=[0.5, 0.0, -0.4])
    >>> state.jacobian.shape
    (6, 3)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch
from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot import Joint, Robot
from coop_kinematics.model.robot_file import load_robot

if TYPE_CHECKING:
    from coop_kinematics.cooperation import Cooperation, CooperationState, SymbolicCooperation

__all__ = [
    "Cooperation",
    "CooperationState",
    "Joint",
    "KinematicState",
    "KinematicStateBatch",
    "Robot",
    "RobotFileError",
    "SymbolicCooperation",
    "load_robot",
]


def __getattr__(name: str) -> Any:
    # The cooperation module is imported on first use, so that a robot node never pays for it.
    if name in ("Cooperation", "CooperationState", "SymbolicCooperation"):
        from coop_kinematics import cooperation

        return getattr(cooperation, name)
    raise AttributeError(f"module 'coop_kinematics' has no attribute {name!r}")
