"""Per-evaluation results: what one frame does at one joint state (or N of them).

Every field says where it is expressed:

- ``..._local`` fields are expressed in the frame itself: ``R^T`` times the
  base-frame vector (Pinocchio's LOCAL).
- the others are expressed in the robot's base frame {0} (Pinocchio's
  LOCAL_WORLD_ALIGNED: the velocity of the frame's origin, in base axes).

6-vectors and Jacobian rows are linear first: ``[vx vy vz wx wy wz]``. Linear
velocity is d/dt of the frame origin's position, linear acceleration its second
derivative (classical, not spatial), angular acceleration d(omega)/dt.

A state is one flat float64 row (``state.row``) and its
:class:`~coop_kinematics.kinematics.layout.Layout`; each field is a view of the row in
its shape, made when the state is built (reading a field is then an attribute lookup). A
batch is N such rows (``batch.rows``, (N, size)); its fields are made when first read.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from typing import Any

import numpy as np

from coop_kinematics.kinematics.layout import Layout

#: The computed fields of a state, in the order of the row.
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


_KINEMATIC_VIEWS = operator.itemgetter(*KINEMATIC_FIELDS)  # fields of a Layout.record


class _Field:
    """A field of a batch: the view of its part of the rows, made on first access and kept."""

    def __init__(self, name: str, doc: str) -> None:
        self.name = name
        self.__doc__ = doc

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        views = obj._views
        view = views.get(self.name)
        if view is None:
            view = views[self.name] = obj.layout.batch_view(obj.rows, self.name)
        return view


class _StateSlots:
    """A :class:`KinematicState` being built: plain slots, written by ``__init__``, which
    then gives the object its class (the fast constructor: the evaluators call it)."""

    __slots__ = ("frame", "frame_name", "layout", "row", *KINEMATIC_FIELDS)

    def __init__(self, frame: int, frame_name: str, row: np.ndarray, layout: Layout) -> None:
        self.frame = frame
        self.frame_name = frame_name
        self.row = row
        self.layout = layout
        (self.pose, self.jacobian, self.jacobian_local, self.jacobian_dot, self.twist,
         self.twist_local, self.accel, self.accel_local) = _KINEMATIC_VIEWS(layout.record(row))
        self.__class__ = KinematicState  # from here on the fields are read-only


_READ_ONLY = frozenset(KINEMATIC_FIELDS)


class KinematicState(_StateSlots):
    """One frame at one joint state ``(q, qd, qdd)``.

    Attributes:
        frame: the paper's frame number, 1..n for joint frames, n+1 for the tip.
        frame_name: the joint's name for {i}, the tip frame's name for {n+1}.
        row, layout: the flat float64 row holding every field, and where each field is.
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

    The fields are views of ``row`` (the state does not copy it), made once when the state
    is built (:meth:`Layout.record <coop_kinematics.kinematics.layout.Layout.record>`) and
    read-only: ``st.pose = other`` raises AttributeError (writing into the arrays writes
    into ``row``). Reading one is a slot lookup: the state is built as a ``_StateSlots``,
    which then takes this class, whose ``__setattr__`` refuses the eight fields.
    ``KinematicState(frame, frame_name, row, layout)`` builds one the same way.
    """

    __slots__ = ()

    def __new__(cls, frame: int, frame_name: str, row: np.ndarray,
                layout: Layout) -> KinematicState:
        return _StateSlots(frame, frame_name, row, layout)  # type: ignore[return-value]

    __init__ = object.__init__  # type: ignore[assignment]  # built by _StateSlots already

    def __reduce__(self) -> tuple[type, tuple[int, str, np.ndarray, Layout]]:
        """Copied and pickled as its row and layout (the fields are views of the copy's row)."""
        return KinematicState, (self.frame, self.frame_name, self.row, self.layout)

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _READ_ONLY:
            raise AttributeError(f"KinematicState.{name} is read-only (a view of st.row: "
                                 "write into it instead)")
        object.__setattr__(self, name, value)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) orientation of the frame in the base frame."""
        return self.pose[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """(3,) position of the frame's origin in the base frame."""
        return self.pose[:3, 3]

    def __repr__(self) -> str:
        return f"KinematicState(frame {self.frame} {self.frame_name!r}, position {self.position})"


#: ``new_state(frame, frame_name, row, layout)``: a :class:`KinematicState` (the evaluators'
#: constructor: ``_StateSlots`` directly, without ``KinematicState.__new__``'s extra call).
new_state: Callable[[int, str, np.ndarray, Layout], KinematicState] = _StateSlots  # type: ignore[assignment]


class KinematicStateBatch:
    """N evaluations of one frame: the fields of :class:`KinematicState` with a leading N axis.

    ``rows`` is the (N, size) float64 array holding every field; the fields are (N, *shape)
    views of it. A batch from the generated path can be handed back as ``out=`` to
    ``kinematics_batch`` / :meth:`Evaluator.batch
    <coop_kinematics.kinematics.evaluator.Evaluator.batch>` to be overwritten by the next N
    states.
    """

    __slots__ = ("_views", "frame", "frame_name", "layout", "rows")

    pose = _Field("pose", "(N, 4, 4)")
    jacobian = _Field("jacobian", "(N, 6, n)")
    jacobian_local = _Field("jacobian_local", "(N, 6, n)")
    jacobian_dot = _Field("jacobian_dot", "(N, 6, n)")
    twist = _Field("twist", "(N, 6)")
    twist_local = _Field("twist_local", "(N, 6)")
    accel = _Field("accel", "(N, 6)")
    accel_local = _Field("accel_local", "(N, 6)")

    def __init__(self, frame: int, frame_name: str, rows: np.ndarray, layout: Layout) -> None:
        self.frame = frame
        self.frame_name = frame_name
        self.rows = rows
        self.layout = layout
        self._views: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return int(self.rows.shape[0])

    def __getitem__(self, i: int) -> KinematicState:
        """The i-th state as a :class:`KinematicState` (a view of row i)."""
        return new_state(self.frame, self.frame_name, self.rows[i], self.layout)

    def __repr__(self) -> str:
        return f"KinematicStateBatch(frame {self.frame} {self.frame_name!r}, {len(self)} states)"
