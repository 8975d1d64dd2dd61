"""What a robot is: the matrix of nominal geometry (seed 000, eq. 1), immutable.

A :class:`Robot` is an open chain of rotation (``R``) and translation (``T``)
joints. Each joint i has a unit axis ``k_i`` and a point ``p_i`` on that axis,
both in the base frame {0} at the zero configuration, and the tip (tool) frame
{n+1} has a fixed pose at the zero configuration. Coordinates are kept twice:
as parsed :class:`~coop_kinematics.model.expressions.Expression` objects (so
:meth:`Robot.symbolic` can derive closed forms in the length symbols) and as
read-only numpy arrays (so the numeric algorithms never re-evaluate anything).

The per-evaluation results live elsewhere
(:class:`~coop_kinematics.kinematics.state.KinematicState`), as Pinocchio keeps
``Model`` apart from ``Data``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Literal

import numpy as np

from coop_kinematics.model.expressions import Expression

if TYPE_CHECKING:
    from coop_kinematics.kinematics.codegen import FastEvaluator
    from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch
    from coop_kinematics.kinematics.symbolic import SymbolicKinematics

JointType = Literal["R", "T"]
KinematicsMethod = Literal["auto", "fast", "reference"]
Vec3Expr = tuple[Expression, Expression, Expression]

_ZERO = Expression.constant(0.0)
_PAPER_JOINT_NAME = re.compile(r"q(\d+)")


def rotation_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix of URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.

    Example:
        >>> np.round(rotation_from_rpy(0.0, 0.0, math.pi / 2), 12)[:, 0]
        array([0., 1., 0.])
    """
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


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
    """

    name: str
    type: JointType
    axis: Vec3Expr
    point: Vec3Expr
    frame_rpy: Vec3Expr = (_ZERO, _ZERO, _ZERO)
    frame_rotation: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Robot:
    """An immutable open chain; build it with :func:`coop_kinematics.load_robot`.

    Numeric attributes (read-only arrays, base frame {0}, zero configuration):
    ``axes`` (n, 3), ``points`` (n, 3), ``revolute`` (n,) bool,
    ``frame_poses_zero`` (n, 4, 4) joint frames {1}..{n}, ``tip_pose_zero`` (4, 4).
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

    axes: np.ndarray = field(init=False, repr=False)
    points: np.ndarray = field(init=False, repr=False)
    revolute: np.ndarray = field(init=False, repr=False)
    frame_poses_zero: np.ndarray = field(init=False, repr=False)
    tip_pose_zero: np.ndarray = field(init=False, repr=False)
    _derived: dict = field(init=False, repr=False, default_factory=dict)  # symbolic forms, ...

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
        for name, value in (
            ("axes", axes),
            ("points", points),
            ("revolute", revolute),
            ("frame_poses_zero", frames),
            ("tip_pose_zero", tip),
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

    def __repr__(self) -> str:
        types = "".join(self.joint_types)
        return f"Robot({self.name!r}, {types}, {self.base_frame} -> {self.tip_frame})"

    # -- algorithms (plain functions in coop_kinematics.kinematics; these are shortcuts) --

    def kinematics(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray | None = None,
        qdd: Sequence[float] | np.ndarray | None = None,
        frame: int | str | None = None,
        method: KinematicsMethod = "auto",
    ) -> KinematicState:
        """Pose, Jacobians, twists and classical accelerations of one frame (default: tip).

        ``method``: ``"reference"`` is the generic algorithm
        (:func:`coop_kinematics.kinematics.chain.frame_kinematics`); ``"fast"`` the
        generated evaluator (:meth:`fast_evaluator`, prepared on first use); ``"auto"``
        the fast one when :meth:`fast_evaluator` has prepared it for this frame, else the
        reference. Both give the same numbers to 1e-12.
        """
        evaluator = self._evaluator_for(frame, method)
        if evaluator is not None:
            return evaluator.state(q, qd, qdd)
        from coop_kinematics.kinematics.chain import frame_kinematics

        return frame_kinematics(self, q, qd, qdd, frame)

    def fast_evaluator(
        self, frame: int | str | None = None, use_numba: bool | None = None
    ) -> FastEvaluator:
        """The generated evaluator of one frame, kept on the robot (built once; compiled with
        numba when available, see :mod:`coop_kinematics.kinematics.codegen`).

        ``ev = robot.fast_evaluator(); out = ev.new_buffers(); ev(q, qd, qdd, out)`` fills
        ``out.pose``, ``out.jacobian``, ... in place without allocating.
        """
        from coop_kinematics.kinematics.codegen import fast_evaluator

        evaluator = fast_evaluator(self, frame, use_numba)
        self._derived[("prepared", evaluator.frame)] = evaluator
        return evaluator

    def _evaluator_for(self, frame: int | str | None, method: str) -> FastEvaluator | None:
        if method == "reference":
            return None
        if method == "fast":
            return self.fast_evaluator(frame)
        if method == "auto":
            return self._derived.get(("prepared", self.frame_index(frame)))
        raise ValueError(f"method must be 'auto', 'fast' or 'reference'; got {method!r}")

    def frame_kinematics(
        self,
        q: Sequence[float] | np.ndarray,
        qd: Sequence[float] | np.ndarray | None = None,
        qdd: Sequence[float] | np.ndarray | None = None,
    ) -> tuple[KinematicState, ...]:
        """The states of every frame {1}..{n+1} (seed 000, eqs. 29-31).

        See :func:`coop_kinematics.kinematics.chain.all_frame_kinematics`.
        """
        from coop_kinematics.kinematics.chain import all_frame_kinematics

        return all_frame_kinematics(self, q, qd, qdd)

    def kinematics_batch(
        self,
        q: np.ndarray,
        qd: np.ndarray | None = None,
        qdd: np.ndarray | None = None,
        frame: int | str | None = None,
        method: KinematicsMethod = "auto",
        out: KinematicStateBatch | np.ndarray | None = None,
    ) -> KinematicStateBatch:
        """N states at once: the same fields as :meth:`kinematics` with a leading N axis
        (``method`` as there).

        ``out``: write into the batch of an earlier call with the same N and frame (or its
        flat (N, 40 + 18 n) float64 array) instead of new memory, and return it; see
        :meth:`~coop_kinematics.kinematics.codegen.FastEvaluator.batch`. It needs the
        generated evaluator: with ``out``, ``method="auto"`` means ``"fast"``, and
        ``"reference"`` raises ValueError.
        """
        if out is not None:
            if method == "reference":
                raise ValueError("out= needs the generated evaluator (method 'auto' or "
                                 "'fast'); the reference path always returns new arrays")
            if method == "auto":
                method = "fast"
        evaluator = self._evaluator_for(frame, method)
        if evaluator is not None:
            return evaluator.batch(q, qd, qdd, out=out)
        from coop_kinematics.kinematics.chain import frame_kinematics_batch

        return frame_kinematics_batch(self, q, qd, qdd, frame)

    def symbolic(self, frame: int | str | None = None, simplify: bool = True) -> SymbolicKinematics:
        """The same quantities as sympy closed forms in q<k>, qd<k>, qdd<k> and the lengths.

        See :func:`coop_kinematics.kinematics.symbolic.symbolic_kinematics`.
        """
        from coop_kinematics.kinematics.symbolic import symbolic_kinematics

        key = ("symbolic", self.frame_index(frame), simplify)
        if key not in self._derived:  # the model is immutable, so derive once
            self._derived[key] = symbolic_kinematics(self, frame, simplify=simplify)
        return self._derived[key]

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
    ) -> Robot:
        """A robot from numeric screw axes (URDF, tests), all in the base frame at q = 0.

        Args:
            joint_types: ``"R"`` or ``"T"`` per joint.
            axes: (n, 3) unit axes k_i; points: (n, 3) points p_i on the axes.
            tip_position, tip_rotation: tip pose at the zero configuration.
            frame_rotations: (n, 3, 3) joint frames' orientations at q = 0 (default identity).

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
                )
            )
        rot_tip = np.eye(3) if tip_rotation is None else np.array(tip_rotation, dtype=float)
        return Robot(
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
