"""The generated evaluator of one frame of one model: its "Data" and its compiled call.

An :class:`Evaluator` holds what one frame's evaluation needs besides the model: the
compiled kernel of the traced sweep (:mod:`.trace`, :mod:`.emit`, :mod:`.cache`), the
:class:`~coop_kinematics.kinematics.layout.Layout` of its output row, and a few constant
buffers. :func:`evaluator_for` builds it on first use and keeps it, in this module, keyed
weakly by the (immutable) model, per frame and backend; :class:`coop_kinematics.Robot`
calls it for every ``kinematics`` / ``kinematics_batch`` call.

Calls, fastest first:

- ``evaluator.evaluate_into(q, qd, qdd, out)``: float64 1-D arrays of the model's joint
  count (model order; rad / m and their rates), ``out`` a row from :meth:`Evaluator.new_row`;
  no validation, no allocation (the compiled function itself under numba);
- :meth:`Evaluator.state`: validated inputs, one new row, a
  :class:`~coop_kinematics.kinematics.state.KinematicState` whose fields are views of it;
- :meth:`Evaluator.batch`: N states, into new memory or an earlier batch (``out=``).
"""

from __future__ import annotations

import threading
import weakref
from typing import Any

import numpy as np

from coop_kinematics.jit import default_use_numba
from coop_kinematics.kinematics.cache import compile_program, compiled_before
from coop_kinematics.kinematics.layout import RowPool
from coop_kinematics.kinematics.reference import joint_state_matrix
from coop_kinematics.kinematics.state import KinematicState, KinematicStateBatch, new_state
from coop_kinematics.kinematics.trace import trace_frame_kinematics
from coop_kinematics.model.robot import RobotModel

_FLOAT64 = np.dtype(np.float64)


class Evaluator:
    """Generated evaluator of one frame of one model (get one with :func:`evaluator_for` or
    ``robot.evaluator(frame)``).

    Attributes:
        frame, frame_name: the paper's frame number (n+1 = tip) and its name.
        n_joints: the model's joint count.
        backend: ``"numba"`` or ``"python"``.
        layout, size: the output row's fields (``layout[name] -> (offset, shape)``) and length.
        n_operations: scalar assignments in the generated body.
        evaluate_into: ``evaluate_into(q, qd, qdd, out)``, see the module docstring.

    Example:
        >>> from coop_kinematics.model import load_robot_model
        >>> ev = evaluator_for(load_robot_model("2r"))
        >>> row = ev.new_row()
        >>> q = np.array([0.2, 0.1]); zeros = np.zeros(2)
        >>> ev.evaluate_into(q, zeros, zeros, row)
        >>> offset, shape = ev.layout["jacobian"]
        >>> row[offset:offset + 12].reshape(shape).shape
        (6, 2)
    """

    def __init__(self, model: RobotModel, frame: int | str | None = None,
                 use_numba: bool | None = None) -> None:
        self.frame = model.frame_index(frame)
        self.frame_name = model.frame_name(self.frame)
        self.n_joints = model.n_joints
        self.model_name = model.name
        self.joint_names = model.joint_names
        program = trace_frame_kinematics(model, self.frame)
        self.layout = program.layout
        self.size = program.layout.size
        self.n_operations = len(program.lines)
        self.kernel = compile_program(program, use_numba)
        self.backend = self.kernel.backend
        self.module = self.kernel.module
        self.evaluate_into = self.kernel.into
        self._batch_into = self.kernel.batch_into
        self._lists_into = getattr(self.module, "evaluate_lists_into", None)
        self._shape = (self.n_joints,)
        self._zeros = np.zeros(self.n_joints)  # writable: a read-only array is another numba type
        self._zero_list = [0.0] * self.n_joints
        self.batch_memory = RowPool()  # rows of returned batches, reused once dropped

    def new_row(self) -> np.ndarray:
        """A zeroed output row for :attr:`evaluate_into` (allocate once, reuse)."""
        return np.zeros(self.size)

    def view(self, row: np.ndarray) -> KinematicState:
        """A :class:`KinematicState` over an existing row (no copy: it changes with the row)."""
        return new_state(self.frame, self.frame_name, row, self.layout)

    def state(self, q: Any, qd: Any = None, qdd: Any = None) -> KinematicState:
        """A new :class:`KinematicState` at one joint state (inputs validated; None = zeros).

        Args:
            q, qd, qdd: (n,) joint positions, velocities, accelerations, model order.

        Raises:
            ValueError: an input of the wrong shape (the message names the joints).
        """
        row = np.empty(self.size)
        if self._lists_into is not None:  # plain Python: lists of floats are its input
            self._lists_into(self._list(q, "q"), self._list(qd, "qd"), self._list(qdd, "qdd"),
                             row)
        elif (type(q) is type(qd) is type(qdd) is np.ndarray
              and q.dtype is qd.dtype is qdd.dtype is _FLOAT64
              and q.shape == qd.shape == qdd.shape == self._shape):
            self.evaluate_into(q, qd, qdd, row)  # the usual call: three float64 (n,) arrays
        else:
            self.evaluate_into(self._vector(q, "q"), self._vector(qd, "qd"),
                               self._vector(qdd, "qdd"), row)
        return new_state(self.frame, self.frame_name, row, self.layout)

    def batch(self, q: Any, qd: Any = None, qdd: Any = None,
              out: KinematicStateBatch | np.ndarray | None = None) -> KinematicStateBatch:
        """N states at once: (N, n) inputs (None = zeros) -> :class:`KinematicStateBatch`.

        numba: one compiled loop (:mod:`.emit`). Without numba: the generated assignments
        over numpy columns, ``COLUMN_CHUNK`` rows at a time.

        ``out``: where to write, instead of new memory: a batch returned by an earlier call
        of this evaluator with the same N (it is overwritten and returned), or such a flat
        (N, size) float64 array (row k = state k, :attr:`layout`). A wrong shape, dtype,
        layout or frame, or memory shared with the inputs, raises ValueError. Without
        ``out``, the rows of a batch returned earlier and since dropped by the caller are
        reused (:class:`~coop_kinematics.kinematics.layout.RowPool`, ``batch_memory``), so
        a loop of calls does not pay the first touch of new memory each time.
        """
        q_arr = self._matrix(q, "q", None)
        n_states = q_arr.shape[0]
        qd_arr = self._matrix(qd, "qd", n_states)
        qdd_arr = self._matrix(qdd, "qdd", n_states)
        if out is None:
            rows = self.batch_memory.take((n_states, self.size))
        else:
            rows = self._output_rows(out, n_states)
            if any(np.may_share_memory(rows, arr) for arr in (q_arr, qd_arr, qdd_arr)):
                raise ValueError("out shares memory with q, qd or qdd")
        self._batch_into(q_arr, qd_arr, qdd_arr, rows)
        if isinstance(out, KinematicStateBatch):
            return out
        return KinematicStateBatch(self.frame, self.frame_name, rows, self.layout)

    def _output_rows(self, out: Any, n_states: int) -> np.ndarray:
        """The flat (N, size) array behind ``out`` (see :meth:`batch`), checked."""
        shape = (n_states, self.size)
        if isinstance(out, KinematicStateBatch):
            if (out.frame, out.frame_name) != (self.frame, self.frame_name):
                raise ValueError(f"out holds frame {out.frame} ({out.frame_name!r}); this "
                                 f"evaluator computes frame {self.frame} ({self.frame_name!r})")
            if len(out) != n_states:
                raise ValueError(f"out holds {len(out)} states; q has {n_states}")
            if out.layout != self.layout or not self._is_rows(out.rows, shape):
                raise ValueError("out is not a batch returned by batch() of the generated "
                                 "evaluator (its rows must be a writable C-contiguous "
                                 f"float64 array of shape {shape})")
            return out.rows
        if not self._is_rows(out, shape):
            got = (f"a {out.dtype} array of shape {out.shape}"
                   + ("" if out.flags.c_contiguous else ", not C-contiguous")
                   + ("" if out.flags.writeable else ", read-only")
                   if isinstance(out, np.ndarray) else type(out).__name__)
            raise ValueError("out must be a KinematicStateBatch from an earlier batch() or a "
                             f"writable C-contiguous float64 array of shape {shape}; got {got}")
        return out

    @staticmethod
    def _is_rows(rows: Any, shape: tuple[int, int]) -> bool:
        return (isinstance(rows, np.ndarray) and rows.shape == shape
                and rows.dtype == np.float64 and rows.flags.c_contiguous
                and rows.flags.writeable)

    def _vector(self, values: Any, what: str) -> np.ndarray:
        if values is None:
            return self._zeros
        if type(values) is np.ndarray and values.shape == self._shape and \
                values.dtype is _FLOAT64:
            return values  # (a strided one too: numba takes it as it is)
        arr = np.ascontiguousarray(values, dtype=float)
        if arr.shape != self._shape:
            self._shape_error(values, what)
        return arr

    def _list(self, values: Any, what: str) -> list:
        if values is None:
            return self._zero_list
        if type(values) is list and len(values) == self.n_joints:
            return values
        if type(values) is np.ndarray and values.shape == self._shape and \
                values.dtype is _FLOAT64:
            return values.tolist()
        arr = np.asarray(values, dtype=float)
        if arr.shape != self._shape:
            self._shape_error(values, what)
        return arr.tolist()

    def _shape_error(self, values: Any, what: str) -> None:
        raise ValueError(
            f"{what} for robot {self.model_name!r} must have shape ({self.n_joints},) "
            f"(joints {', '.join(self.joint_names)}); got {np.shape(values)}"
        )

    def _matrix(self, values: Any, what: str, n_states: int | None) -> np.ndarray:
        return np.ascontiguousarray(joint_state_matrix(self, values, what, n_states))

    @property
    def name(self) -> str:
        """The model's name (for messages, as :func:`joint_state_matrix` reads it)."""
        return self.model_name

    def __repr__(self) -> str:
        return (f"Evaluator({self.model_name!r}, frame {self.frame} {self.frame_name!r}, "
                f"{self.backend}, {self.n_operations} operations)")


# model id -> {(frame selector, use_numba): Evaluator}; an entry goes with its model (a
# finalizer removes it before the id can be reused). A plain dict: looked up on every call.
_EVALUATORS: dict[int, dict[tuple[Any, bool], Evaluator]] = {}
_BUILD_LOCK = threading.RLock()


def _forget(model_id: int) -> None:
    _EVALUATORS.pop(model_id, None)


def evaluator_for(model: RobotModel, frame: int | str | None = None,
                  use_numba: bool | None = None) -> Evaluator:
    """The :class:`Evaluator` of ``model``'s frame (default the tip), built on first use.

    ``use_numba=None``: :func:`coop_kinematics.jit.default_use_numba` (numba when installed and
    ``COOP_KINEMATICS_NO_NUMBA`` is unset, read once per process). Evaluators are kept per
    model (they go with it), frame and backend, so asking again costs a dictionary lookup.
    """
    backend = default_use_numba() if use_numba is None else bool(use_numba)
    as_given = frame is None or type(frame) is int or type(frame) is str  # not True, 2.0
    per_model = _EVALUATORS.get(id(model))
    if per_model is not None and as_given:
        found = per_model.get((frame, backend))
        if found is not None:
            return found
    with _BUILD_LOCK:
        per_model = _EVALUATORS.get(id(model))
        if per_model is None:
            per_model = _EVALUATORS[id(model)] = {}
            weakref.finalize(model, _forget, id(model))
        index = model.frame_index(frame)
        found = per_model.get((index, backend))
        if found is None:
            found = Evaluator(model, index, use_numba=backend)
            per_model[(index, backend)] = found
        if as_given:
            per_model[(frame, backend)] = found  # the selector as given: the next lookup
        return found


def load_if_compiled_before(model: RobotModel, frame: int | str | None = None) -> bool:
    """Build the evaluator of ``model``'s frame now if its compiled code is on disk
    (:func:`~.cache.compiled_before`), so that its first call costs no loading; True when
    the evaluator is built (now or before). Otherwise nothing happens here, and
    :func:`evaluator_for` generates and compiles it on first use (seconds). ``load_robot``
    calls this for the tip."""
    if _EVALUATORS.get(id(model), {}).get((frame, default_use_numba())) is not None:
        return True
    if not compiled_before(trace_frame_kinematics(model, model.frame_index(frame))):
        return False
    evaluator_for(model, frame)
    return True
