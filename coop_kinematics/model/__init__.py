"""What a robot is: immutable models built from robot files, URDF or arrays."""

from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot import Joint, Robot
from coop_kinematics.model.robot_file import load_robot

__all__ = ["Joint", "Robot", "RobotFileError", "load_robot"]
