"""Per-evaluation results: what one frame does at one joint state (or N of them).

Every field says where it is expressed:

- ``..._local`` fields are expressed in the frame itself: ``R^T`` times the
  base-frame vector (Pinocchio's LOCAL).
- the others are expressed in the robot's base frame {0} (Pinocchio's
  LOCAL_WORLD_ALIGNED: the velocity of the frame's origin, in base axes).

6-vectors and Jacobian rows are linear first: ``[vx vy vz wx wy wz]``. Linear
velocity is d/dt of the frame origin's position, linear acceleration its second
derivative (classical, not spatial), angular acceleration d(omega)/dt.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The computed fields of a state, in the order the documentation lists them.
KINEMATIC_FIELDS: tuple[str, ...] = (
    "pose",
    "jacobian",
    "jacobian_local",
    "jacobian_dot",
    "twist",
    "twist_local",
    "accel",
    "accel_local",
)


@dataclass(frozen=True, eq=False)
class KinematicState:
    """One frame at one joint state ``(q, qd, qdd)``.

    Attributes:
        frame: the paper's frame number, 1..n for joint frames, n+1 for the tip.
        frame_name: the joint's name for {i}, the tip frame's name for {n+1}.
        pose: (4, 4) homogeneous transform of the frame in the base frame (eq. 10).
        jacobian: (6, n) base-frame geometric Jacobian of the frame's origin (eqs. 14-16).
        jacobian_local: (6, n) the same expressed in the frame: blockdiag(R^T, R^T) @ jacobian.
        jacobian_dot: (6, n) time derivative of ``jacobian``.
        twist: (6,) ``jacobian @ qd``: origin velocity and angular velocity, base frame.
        twist_local: (6,) ``twist`` expressed in the frame.
        accel: (6,) ``jacobian @ qdd + jacobian_dot @ qd``: classical linear and
            angular acceleration, base frame (seed 001, eq. 46).
        accel_local: (6,) ``accel`` expressed in the frame (R^T times it, not the
            derivative of ``twist_local``).
    """

    frame: int
    frame_name: str
    pose: np.ndarray
    jacobian: np.ndarray
    jacobian_local: np.ndarray
    jacobian_dot: np.ndarray
    twist: np.ndarray
    twist_local: np.ndarray
    accel: np.ndarray
    accel_local: np.ndarray

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) orientation of the frame in the base frame."""
        return self.pose[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """(3,) position of the frame's origin in the base frame."""
        return self.pose[:3, 3]


@dataclass(frozen=True, eq=False)
class KinematicStateBatch:
    """N evaluations of one frame: the fields of :class:`KinematicState` with a leading N axis.

    From the generated path (``robot.kinematics_batch``, ``FastEvaluator.batch``) the fields
    are views of one (N, 40 + 18 n) array, so the batch can be handed back as ``out=`` to be
    overwritten by the next N states.
    """

    frame: int
    frame_name: str
    pose: np.ndarray
    jacobian: np.ndarray
    jacobian_local: np.ndarray
    jacobian_dot: np.ndarray
    twist: np.ndarray
    twist_local: np.ndarray
    accel: np.ndarray
    accel_local: np.ndarray

    def __len__(self) -> int:
        return int(self.pose.shape[0])

    def __getitem__(self, i: int) -> KinematicState:
        """The i-th state as a :class:`KinematicState`."""
        return KinematicState(
            self.frame,
            self.frame_name,
            self.pose[i],
            self.jacobian[i],
            self.jacobian_local[i],
            self.jacobian_dot[i],
            self.twist[i],
            self.twist_local[i],
            self.accel[i],
            self.accel_local[i],
        )
