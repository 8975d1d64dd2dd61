"""The front door: :class:`Robot` = a :class:`~coop_kinematics.model.robot.RobotModel` plus
the algorithms, and :func:`load_robot`.

A Robot holds nothing but its model. ``robot.kinematics(q, qd, qdd)`` calls the generated
evaluator of the requested frame (:mod:`coop_kinematics.kinematics.evaluator`, built on
first use, compiled code cached on disk, kept in memory per model and frame; load_robot
loads the tip's at once when its compiled code is on disk);
``method="reference"`` runs the same sweep in plain floating point
(:mod:`coop_kinematics.kinematics.reference`). Both give the same numbers to 1e-12, and
which one runs depends only on the arguments of the call.

Example:
    >>> robot = load_robot("3r")
    >>> st = robot.kinematics([0.1, -0.2, 0.3], qd=[0.5, 0.0, -0.4])
    >>> st.jacobian.shape, robot.evaluator().backend in ("numba", "python")
    ((6, 3), True)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Generic, TypeVar, overload

import numpy as np

from coop_kinematics.kinematics.evaluator import Evaluator, evaluator_for, load_if_compiled_before
from coop_kinematics.kinematics.method import KinematicsMethod, check_method
from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch
from coop_kinematics.model.collision import CollisionBody
from coop_kinematics.model.robot import Joint, JointType, RobotModel, Vec3Expr
from coop_kinematics.model.robot_file import load_robot_model

if TYPE_CHECKING:
    from coop_kinematics.kinematics.symbolic import SymbolicKinematics

ArrayLike = Sequence[float] | np.ndarray
T = TypeVar("T")


class _FromModel(Generic[T]):
    """A read-only attribute of :class:`Robot` that is its model's attribute of that name."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name
        self.__doc__ = f"The model's ``{name}`` (:class:`RobotModel`)."

    @overload
    def __get__(self, robot: None, owner: type) -> _FromModel[T]: ...
    @overload
    def __get__(self, robot: Robot, owner: type) -> T: ...
    def __get__(self, robot: Robot | None, owner: type) -> T | _FromModel[T]:
        return self if robot is None else getattr(robot._model, self.name)


class Robot:
    """A robot model and the algorithms on it; build it with :func:`load_robot`.

    Everything the model describes is readable here (``name``, ``joint_names``,
    ``n_joints``, ``joint_types``, ``base_frame``, ``tip_frame``, ``lengths``, ``joints``,
    ``axes``, ``points``, joint limits, ...; see :class:`RobotModel`), and ``robot.model``
    is the model itself.
    """

    __slots__ = ("_model",)

    def __init__(self, model: RobotModel) -> None:
        if not isinstance(model, RobotModel):
            raise TypeError(f"Robot wraps a RobotModel, got {type(model).__name__}")
        self._model = model

    @property
    def model(self) -> RobotModel:
        """The immutable model (geometry, limits, names)."""
        return self._model

    # -- the algorithms ------------------------------------------------------------------

    def kinematics(self, q: ArrayLike, qd: ArrayLike | None = None, qdd: ArrayLike | None = None,
                   frame: int | str | None = None, method: KinematicsMethod = "fast"
                   ) -> KinematicState:
        """Pose, Jacobians, twists and classical accelerations of one frame at one state.

        Args:
            q: (n,) joint positions (rad for R joints, m for T joints), model order.
            qd, qdd: (n,) joint velocities and accelerations; zeros when omitted.
            frame: ``None`` or the tip's name for the tip {n+1}; the paper's frame number
                1..n+1; or a joint's name (that joint's frame {i}).
            method: ``"fast"``: the generated evaluator of the frame (built on first use);
                ``"reference"``: the sweep in plain floating point. Same numbers to 1e-12.

        Returns:
            :class:`KinematicState`: ``pose`` (4, 4); ``jacobian``, ``jacobian_local``,
            ``jacobian_dot`` (6, n); ``twist``, ``twist_local``, ``accel``, ``accel_local``
            (6,); base frame unless ``_local``, linear first, accelerations classical.

        Example (seed 000, eq. 38 at q = 0: the tool point is (l1, l2, l0 + l3)):
            >>> robot = load_robot("3r")
            >>> L = robot.lengths
            >>> bool(np.allclose(robot.kinematics([0, 0, 0]).position,
            ...                  [L["l1"], L["l2"], L["l0"] + L["l3"]]))
            True
        """
        if method == "fast":
            return evaluator_for(self._model, frame).state(q, qd, qdd)
        check_method(method)
        from coop_kinematics.kinematics.reference import frame_kinematics

        return frame_kinematics(self._model, q, qd, qdd, frame)

    def kinematics_batch(self, q: np.ndarray, qd: np.ndarray | None = None,
                         qdd: np.ndarray | None = None, frame: int | str | None = None,
                         method: KinematicsMethod = "fast",
                         out: KinematicStateBatch | np.ndarray | None = None
                         ) -> KinematicStateBatch:
        """N states at once: the fields of :meth:`kinematics` with a leading N axis.

        Args:
            q, qd, qdd: (N, n) arrays (``qd``/``qdd`` None = zeros).
            frame, method: as for :meth:`kinematics`.
            out: write into the batch of an earlier call with the same N and frame (or its
                (N, size) float64 ``rows``) instead of new memory, and return it; see
                :meth:`Evaluator.batch`. Only the fast path takes it.

        Example:
            >>> batch = load_robot("2r").kinematics_batch(np.zeros((1000, 2)))
            >>> batch.jacobian.shape
            (1000, 6, 2)
        """
        if method == "fast":
            return evaluator_for(self._model, frame).batch(q, qd, qdd, out=out)
        check_method(method)
        if out is not None:
            raise ValueError("out= needs method 'fast' (the generated evaluator); the "
                             "reference path always returns new arrays")
        from coop_kinematics.kinematics.reference import frame_kinematics_batch

        return frame_kinematics_batch(self._model, q, qd, qdd, frame)

    def frame_kinematics(self, q: ArrayLike, qd: ArrayLike | None = None,
                         qdd: ArrayLike | None = None, method: KinematicsMethod = "fast"
                         ) -> tuple[KinematicState, ...]:
        """The states of every frame {1}..{n+1} at one joint state (seed 000, eqs. 29-31).

        Element i-1 is frame {i}; its ``twist_local`` is the paper's velocity "expressed in
        the mobile frame {i}". ``method`` as for :meth:`kinematics` (``"fast"``: one
        generated evaluator per frame; ``"reference"``: one sweep for all frames).

        Example (seed 000, eq. 29: frame {1} of the 3R arm turns at qd1 about y0):
            >>> frames = load_robot("3r").frame_kinematics([0.3, 0.2, 0.1], [0.5, 0.0, 0.0])
            >>> [f.frame_name for f in frames], frames[0].twist[3:].tolist()
            (['q1', 'q2', 'q3', 'tool'], [0.0, 0.5, 0.0])
        """
        if method == "fast":
            return tuple(evaluator_for(self._model, f).state(q, qd, qdd)
                         for f in range(1, self.n_joints + 2))
        check_method(method)
        from coop_kinematics.kinematics.reference import all_frame_kinematics

        return all_frame_kinematics(self._model, q, qd, qdd)

    def evaluator(self, frame: int | str | None = None) -> Evaluator:
        """The generated evaluator of one frame (the one ``kinematics`` uses): for callers
        at a high rate, ``ev.evaluate_into(q, qd, qdd, row)`` fills a row from
        ``ev.new_row()`` without allocating (``ev.layout`` says where each field is).

        Example:
            >>> ev = load_robot("2r").evaluator()
            >>> row, zeros = ev.new_row(), np.zeros(2)
            >>> ev.evaluate_into(np.array([0.0, 0.0]), zeros, zeros, row)
            >>> offset, shape = ev.layout["pose"]
            >>> row[offset:offset + 16].reshape(shape)[:3, 3].round(2).tolist()  # (a8, -b8, d7+d8)
            [0.12, -0.08, 0.6]
        """
        return evaluator_for(self._model, frame)

    def symbolic(self, frame: int | str | None = None, simplify: bool = True
                 ) -> SymbolicKinematics:
        """The same quantities as sympy closed forms in q<k>, qd<k>, qdd<k> and the lengths.

        See :func:`coop_kinematics.kinematics.symbolic.symbolic_kinematics` (derived once
        per model, frame and ``simplify``).

        Example (seed 001, eq. 5: the 3TR tool's velocity in {0} is (qd3, qd1, -qd2)):
            >>> sym = load_robot("3tr").symbolic()
            >>> list(sym.twist[:3])
            [qd3, qd1, -qd2]
        """
        from coop_kinematics.kinematics.symbolic import symbolic_kinematics

        return symbolic_kinematics(self._model, frame, simplify=simplify)

    # -- the model's description (read from the model) -----------------------------------

    name: _FromModel[str] = _FromModel()
    joints: _FromModel[tuple[Joint, ...]] = _FromModel()
    n_joints: _FromModel[int] = _FromModel()
    joint_names: _FromModel[tuple[str, ...]] = _FromModel()
    joint_types: _FromModel[tuple[JointType, ...]] = _FromModel()
    joint_symbol_indices: _FromModel[tuple[int, ...]] = _FromModel()
    base_frame: _FromModel[str] = _FromModel()
    tip_frame: _FromModel[str] = _FromModel()
    lengths: _FromModel[Mapping[str, float]] = _FromModel()
    source: _FromModel[str] = _FromModel()
    description: _FromModel[str] = _FromModel()
    tip_position: _FromModel[Vec3Expr] = _FromModel()
    tip_rpy: _FromModel[Vec3Expr] = _FromModel()
    tip_rotation: _FromModel[np.ndarray | None] = _FromModel()
    axes: _FromModel[np.ndarray] = _FromModel()
    points: _FromModel[np.ndarray] = _FromModel()
    revolute: _FromModel[np.ndarray] = _FromModel()
    frame_poses_zero: _FromModel[np.ndarray] = _FromModel()
    tip_pose_zero: _FromModel[np.ndarray] = _FromModel()
    lower_limits: _FromModel[np.ndarray] = _FromModel()
    collision_bodies: _FromModel[tuple[CollisionBody, ...]] = _FromModel()
    upper_limits: _FromModel[np.ndarray] = _FromModel()
    velocity_limits: _FromModel[np.ndarray] = _FromModel()
    acceleration_limits: _FromModel[np.ndarray] = _FromModel()

    def frame_index(self, frame: int | str | None) -> int:
        """See :meth:`RobotModel.frame_index`."""
        return self._model.frame_index(frame)

    def frame_name(self, index: int) -> str:
        """See :meth:`RobotModel.frame_name`."""
        return self._model.frame_name(index)

    def __repr__(self) -> str:
        m = self._model
        return f"Robot({m.name!r}, {''.join(m.joint_types)}, {m.base_frame} -> {m.tip_frame})"

    @staticmethod
    def from_arrays(*args: Any, **kwargs: Any) -> Robot:
        """A robot from numeric screw axes: :meth:`RobotModel.from_arrays` (the same
        arguments, the same checks), wrapped in a Robot."""
        return Robot(RobotModel.from_arrays(*args, **kwargs))


def load_robot(name_or_path: str | Path | RobotModel, base_link: str | None = None,
               tip_link: str | None = None) -> Robot:
    """A robot by built-in name (``"3r"``, ``"3tr"``, ``"2r"``), from a ``.yaml``/``.urdf``
    file, or around a :class:`RobotModel`.

    Args:
        name_or_path: a built-in name, a path to a robot file or a URDF, or a model.
        base_link, tip_link: for URDF files, the chain's ends (default: the URDF's root
            link and the single leaf below it).

    When a process compiled the tip's evaluator before (its code is in the disk cache),
    it is loaded here, so that the first ``kinematics`` or ``kinematics_batch`` call runs at
    full speed: in a new process that takes about a second, mostly importing numba. Otherwise
    the evaluator is generated and compiled at its first use (seconds; once per machine).

    Raises:
        RobotFileError: unknown name, unreadable or invalid file; one-line message.

    Example:
        >>> load_robot("3r").joint_names
        ('q1', 'q2', 'q3')
    """
    if isinstance(name_or_path, RobotModel):
        robot = Robot(name_or_path)
    else:
        robot = Robot(load_robot_model(name_or_path, base_link, tip_link))
    load_if_compiled_before(robot.model)  # the tip's compiled code, if on disk: see below
    return robot
