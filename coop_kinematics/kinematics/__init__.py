"""The matrix-exponential algorithm (seed 000, section 2): numeric, batched and symbolic."""

from coop_kinematics.kinematics.chain import (
    all_frame_kinematics,
    frame_kinematics,
    frame_kinematics_batch,
)
from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch

__all__ = [
    "KinematicState",
    "KinematicStateBatch",
    "all_frame_kinematics",
    "frame_kinematics",
    "frame_kinematics_batch",
]
