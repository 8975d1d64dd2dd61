"""What a robot is: the matrix of nominal geometry (seed 000, eq. 1) and joint limits, immutable.

A :class:`RobotModel` is an open chain of rotation (``R``) and translation (``T``) joints.
Each joint i has a unit axis ``k_i`` and a point ``p_i`` on that axis, both in the base
frame {0} at the zero configuration, optional :class:`JointLimits`, and the tip (tool) frame
{n+1} has a fixed pose at the zero configuration. Coordinates are kept twice: as parsed
:class:`~coop_kinematics.model.expressions.Expression` objects (so closed forms can be
derived in the length symbols) and as read-only numpy arrays (so the numeric algorithms
never re-evaluate anything).

The model is data only, as Pinocchio's ``Model``: it imports nothing from
:mod:`coop_kinematics.kinematics`, and the per-evaluation results and buffers live elsewhere
(:class:`~coop_kinematics.kinematics.state.KinematicState`,
:class:`~coop_kinematics.kinematics.evaluator.Evaluator`, Pinocchio's ``Data``).
:class:`coop_kinematics.Robot` puts the model and the algorithms behind one front door.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal

import numpy as np

from coop_kinematics.model.collision import CollisionBody
from coop_kinematics.model.expressions import Expression
from coop_kinematics.rotation import rotation_from_rpy

JointType = Literal["R", "T"]
Vec3Expr = tuple[Expression, Expression, Expression]

_ZERO = Expression.constant(0.0)
_PAPER_JOINT_NAME = re.compile(r"q(\d+)")


@dataclass(frozen=True)
class JointLimits:
    """Bounds of one joint: position (rad for R joints, m for T joints) and its rates.

    Attributes:
        lower, upper: position bounds, ``lower <= upper``; -inf / +inf when unbounded.
        velocity: largest |qd| (rad/s or m/s), > 0; +inf when not limited.
        acceleration: largest |qdd| (rad/s^2 or m/s^2), > 0; +inf when not limited.

    Raises:
        ValueError: a NaN, ``lower > upper``, or a rate bound that is not positive.

    Example:
        >>> JointLimits(lower=-1.5, upper=1.5, velocity=2.0).acceleration
        inf
    """

    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    acceleration: float = math.inf

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "velocity", "acceleration"):
            value = float(getattr(self, name))
            if math.isnan(value):
                raise ValueError(f"joint limit {name} is NaN")
            object.__setattr__(self, name, value)
        if self.lower > self.upper:
            raise ValueError(f"joint limits: lower {self.lower} > upper {self.upper}")
        for name in ("velocity", "acceleration"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"joint limit {name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class Joint:
    """One row of the matrix of nominal geometry.

    Attributes:
        name: the joint's name, as in ``sensor_msgs/JointState.name``.
        type: ``"R"`` (rotation, the paper's Delta_i = 1) or ``"T"`` (translation, Delta_i = 0).
        axis: unit axis k_i in the base frame at the zero configuration.
        point: a point p_i on the axis, base frame, zero configuration; also the
            origin of joint frame {i} at the zero configuration.
        frame_rpy: orientation of joint frame {i} at the zero configuration
            (roll, pitch, yaw); zeros = aligned with the base frame.
        frame_rotation: the same orientation as a matrix, for robots built from
            arrays (URDF); when given it takes precedence over ``frame_rpy``.
        limits: the joint's bounds, or None when the description gives none.
    """

    name: str
    type: JointType
    axis: Vec3Expr
    point: Vec3Expr
    frame_rpy: Vec3Expr = (_ZERO, _ZERO, _ZERO)
    frame_rotation: np.ndarray | None = None
    limits: JointLimits | None = None


_NO_LIMITS = JointLimits()


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An immutable open chain; read one with :func:`coop_kinematics.load_robot` (which wraps
    it in a :class:`coop_kinematics.Robot`) or build it with :meth:`from_arrays`.

    Numeric attributes (read-only arrays, base frame {0}, zero configuration):
    ``axes`` (n, 3), ``points`` (n, 3), ``revolute`` (n,) bool,
    ``frame_poses_zero`` (n, 4, 4) joint frames {1}..{n}, ``tip_pose_zero`` (4, 4);
    joint limits ``lower_limits``, ``upper_limits``, ``velocity_limits``,
    ``acceleration_limits`` (n,), +-inf where a joint has no bound. ``collision_bodies``:
    the shapes fixed to its frames 0..n+1 (:mod:`coop_kinematics.model.collision`; a robot
    file's ``collision:`` block, or a URDF's ``<collision>`` read by
    :func:`~coop_kinematics.model.urdf_collision.with_urdf_collision`), empty when none.

    Example:
        >>> m = RobotModel.from_arrays("slider", ["x"], ["T"], [[1, 0, 0]], [[0, 0, 0]],
        ...                            tip_position=[0.0, 0.0, 0.1])
        >>> m.n_joints, m.joint_types, m.upper_limits.tolist()
        (1, ('T',), [inf])
    """

    name: str
    joints: tuple[Joint, ...]
    tip_position: Vec3Expr
    tip_rpy: Vec3Expr = (_ZERO, _ZERO, _ZERO)
    tip_rotation: np.ndarray | None = None
    lengths: Mapping[str, float] = field(default_factory=dict)
    base_frame: str = "base_link"
    tip_frame: str = "tool"
    source: str = "<memory>"
    description: str = ""
    collision_bodies: tuple[CollisionBody, ...] = ()

    axes: np.ndarray = field(init=False, repr=False)
    points: np.ndarray = field(init=False, repr=False)
    revolute: np.ndarray = field(init=False, repr=False)
    frame_poses_zero: np.ndarray = field(init=False, repr=False)
    tip_pose_zero: np.ndarray = field(init=False, repr=False)
    lower_limits: np.ndarray = field(init=False, repr=False)
    upper_limits: np.ndarray = field(init=False, repr=False)
    velocity_limits: np.ndarray = field(init=False, repr=False)
    acceleration_limits: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lengths = MappingProxyType(dict(self.lengths))
        object.__setattr__(self, "lengths", lengths)
        n = len(self.joints)
        axes = np.empty((n, 3))
        points = np.empty((n, 3))
        frames = np.tile(np.eye(4), (n, 1, 1))
        for i, joint in enumerate(self.joints):
            k = np.array([e.evaluate(lengths) for e in joint.axis])
            axes[i] = k / np.linalg.norm(k)
            points[i] = [e.evaluate(lengths) for e in joint.point]
            if joint.frame_rotation is not None:
                frames[i, :3, :3] = joint.frame_rotation
            else:
                frames[i, :3, :3] = rotation_from_rpy(
                    *(e.evaluate(lengths) for e in joint.frame_rpy)
                )
            frames[i, :3, 3] = points[i]
        tip = np.eye(4)
        if self.tip_rotation is not None:
            tip[:3, :3] = self.tip_rotation
        else:
            tip[:3, :3] = rotation_from_rpy(*(e.evaluate(lengths) for e in self.tip_rpy))
        tip[:3, 3] = [e.evaluate(lengths) for e in self.tip_position]
        revolute = np.array([j.type == "R" for j in self.joints], dtype=bool)
        limits = [j.limits or _NO_LIMITS for j in self.joints]
        for name, value in (
            ("axes", axes),
            ("points", points),
            ("revolute", revolute),
            ("frame_poses_zero", frames),
            ("tip_pose_zero", tip),
            ("lower_limits", np.array([lim.lower for lim in limits], dtype=float)),
            ("upper_limits", np.array([lim.upper for lim in limits], dtype=float)),
            ("velocity_limits", np.array([lim.velocity for lim in limits], dtype=float)),
            ("acceleration_limits", np.array([lim.acceleration for lim in limits],
                                             dtype=float)),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # -- description ---------------------------------------------------------------

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in the model's order (the order of q, Jacobian columns)."""
        return tuple(j.name for j in self.joints)

    @property
    def joint_types(self) -> tuple[JointType, ...]:
        """``"R"`` or ``"T"`` per joint."""
        return tuple(j.type for j in self.joints)

    @property
    def joint_symbol_indices(self) -> tuple[int, ...]:
        """The k of the symbols q<k>, qd<k>, qdd<k> used in closed forms.

        Joints named ``q<k>`` (as in the papers: the 2R robot's joints are q5, q6)
        keep their number; otherwise joints are numbered 1..n.
        """
        matches = [_PAPER_JOINT_NAME.fullmatch(name) for name in self.joint_names]
        if all(matches):
            indices = tuple(int(m.group(1)) for m in matches if m)
            if len(set(indices)) == len(indices):
                return indices
        return tuple(range(1, self.n_joints + 1))

    def frame_index(self, frame: int | str | None) -> int:
        """Normalise a frame selector to the paper's number: 1..n joint frames, n+1 the tip.

        Args:
            frame: ``None`` or the tip frame's name (the tip, {n+1}); an int i in
                1..n+1 (the paper's {i}); or a joint's name (that joint's frame).

        Example:
            >>> RobotModel.from_arrays("r", ["a"], ["R"], [[0, 0, 1]], [[0, 0, 0]],
            ...                        [1.0, 0, 0]).frame_index("a")
            1
        """
        n = self.n_joints
        if frame is None or frame == self.tip_frame:
            return n + 1
        if isinstance(frame, str):
            if frame in self.joint_names:
                return self.joint_names.index(frame) + 1
            raise ValueError(
                f"robot {self.name!r} has no frame {frame!r} "
                f"(joints: {', '.join(self.joint_names)}; tip: {self.tip_frame})"
            )
        is_number = isinstance(frame, (int, np.integer)) and not isinstance(frame, bool)
        if is_number and 1 <= frame <= n + 1:
            return int(frame)
        raise ValueError(
            f"frame must be None, a joint or tip name, or a number 1..{n + 1}; got {frame!r}"
        )

    def frame_name(self, index: int) -> str:
        """The name of frame ``index`` (1..n+1): the joint's name, or the tip frame's."""
        return self.tip_frame if index == self.n_joints + 1 else self.joint_names[index - 1]

    def __repr__(self) -> str:
        types = "".join(self.joint_types)
        return f"RobotModel({self.name!r}, {types}, {self.base_frame} -> {self.tip_frame})"

    # -- construction from arrays ------------------------------------------------------

    @staticmethod
    def from_arrays(
        name: str,
        joint_names: Sequence[str],
        joint_types: Sequence[str],
        axes: np.ndarray | Sequence[Sequence[float]],
        points: np.ndarray | Sequence[Sequence[float]],
        tip_position: Sequence[float],
        tip_rotation: np.ndarray | Sequence[Sequence[float]] | None = None,
        base_frame: str = "base_link",
        tip_frame: str = "tool",
        frame_rotations: np.ndarray | None = None,
        source: str = "<arrays>",
        description: str = "",
        limits: Sequence[JointLimits | None] | None = None,
    ) -> RobotModel:
        """A model from numeric screw axes (URDF, tests), all in the base frame at q = 0.

        Args:
            joint_types: ``"R"`` or ``"T"`` per joint.
            axes: (n, 3) unit axes k_i; points: (n, 3) points p_i on the axes.
            tip_position, tip_rotation: tip pose at the zero configuration.
            frame_rotations: (n, 3, 3) joint frames' orientations at q = 0 (default identity).
            limits: one :class:`JointLimits` or None per joint (default: none).

        Raises:
            ValueError: shapes that disagree, unknown joint types, non-finite numbers,
                axes that are not of unit length (within 1e-6).
        """
        axes_a = np.asarray(axes, dtype=float).reshape(-1, 3)
        points_a = np.asarray(points, dtype=float).reshape(-1, 3)
        n = len(joint_names)
        if not (len(joint_types) == n == len(axes_a) == len(points_a)):
            raise ValueError(
                "joint_names, joint_types, axes and points must have one entry per joint"
            )
        if limits is not None and len(limits) != n:
            raise ValueError(f"limits must have one entry (JointLimits or None) per joint; "
                             f"got {len(limits)} for {n} joints")
        if len(set(joint_names)) != n:
            raise ValueError("joint names must be unique")
        for arr in (axes_a, points_a, np.asarray(tip_position, dtype=float)):
            if not np.all(np.isfinite(arr)):
                raise ValueError("axes, points and the tip position must be finite")
        norms = np.linalg.norm(axes_a, axis=1)
        if np.any(np.abs(norms - 1.0) > 1e-6):
            raise ValueError(f"axes must be unit vectors (lengths {norms.tolist()})")
        joints = []
        for i, (jname, jtype) in enumerate(zip(joint_names, joint_types, strict=True)):
            if jtype not in ("R", "T"):
                raise ValueError(f"joint {jname!r}: type must be 'R' or 'T', got {jtype!r}")
            rot = None if frame_rotations is None else np.array(frame_rotations[i], dtype=float)
            joints.append(
                Joint(
                    name=str(jname),
                    type=jtype,  # type: ignore[arg-type]
                    axis=_constants(axes_a[i] / norms[i]),
                    point=_constants(points_a[i]),
                    frame_rotation=rot,
                    limits=None if limits is None else limits[i],
                )
            )
        rot_tip = np.eye(3) if tip_rotation is None else np.array(tip_rotation, dtype=float)
        return RobotModel(
            name=name,
            joints=tuple(joints),
            tip_position=_constants(np.asarray(tip_position, dtype=float)),
            tip_rotation=rot_tip,
            base_frame=base_frame,
            tip_frame=tip_frame,
            source=source,
            description=description,
        )


def _constants(values: np.ndarray) -> Vec3Expr:
    a, b, c = (Expression.constant(float(v)) for v in values)
    return (a, b, c)
