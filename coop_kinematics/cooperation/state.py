"""The results of :class:`~coop_kinematics.cooperation.evaluator.Cooperation`."""

from __future__ import annotations

import operator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from coop_kinematics.cooperation.relative import RELATIVE_FIELDS
from coop_kinematics.kinematics.layout import Layout

FloatArray = NDArray[np.float64]
_RELATIVE_VIEWS = operator.itemgetter(*RELATIVE_FIELDS)


@dataclass(frozen=True, slots=True)
class CooperationState:
    """The tool frame {T} relative to the workpiece frame {S} at one instant.

    Fields (6-vectors linear first; a batch result has a leading N axis on each):

    - ``pose`` (4, 4): {T} in {S}; translation = ``S p_TS`` (eq. 49).
    - ``twist`` (6,): in {S}: linear = d/dt ``S p_TS`` (full derivative of eq. 49),
      angular = ``Sw_T`` (eq. 53).
    - ``twist_part`` (6,): the part relative to the tool, in {T}: linear =
      d/dt ``T p_ST`` (eqs. 54-60), angular = ``Tw_S`` (eq. 62).
    - ``accel`` (6,): time derivatives of ``twist``'s linear and angular vectors.
    - ``jacobian`` (6, n_tool + n_part): ``twist = jacobian @ [qd_tool; qd_part]``.
    - ``jacobian_dot``: d/dt of ``jacobian``.
    - ``twist_first_term`` (6,): the papers' printed eq. 51 form: linear =
      ``R_S^T (v_T - v_S)`` (first term of d/dt eq. 49 only, *not* a velocity seen
      from {S}), angular = ``Sw_T`` (eq. 53).

    From :class:`Cooperation <coop_kinematics.cooperation.evaluator.Cooperation>` the
    fields are views of one flat row (N rows for a batch), laid out by its
    ``relative_layout``.
    """

    pose: FloatArray
    twist: FloatArray
    twist_part: FloatArray
    accel: FloatArray
    jacobian: FloatArray
    jacobian_dot: FloatArray
    twist_first_term: FloatArray

    @staticmethod
    def of_row(row: FloatArray, layout: Layout) -> CooperationState:
        """The fields of one flat row, as views (made at once: :meth:`Layout.record`)."""
        return CooperationState(*_RELATIVE_VIEWS(layout.record(row)))

    @staticmethod
    def of_rows(rows: FloatArray, layout: Layout) -> CooperationState:
        """The fields of N flat rows ((N, size)), as (N, ...) views."""
        return CooperationState(*(layout.batch_view(rows, name) for name in RELATIVE_FIELDS))


@dataclass(frozen=True, slots=True)
class SymbolicCooperation:
    """The fields of :class:`CooperationState` as sympy Matrices (unsimplified).

    ``q_tool``/``qd_tool``/``qdd_tool`` and ``q_part``/``qd_part``/``qdd_part`` are the
    two robots' joint symbol tuples (from ``robot.symbolic()``); ``lengths`` maps each
    length name of either robot to its Symbol.
    """

    pose: Any
    twist: Any
    twist_part: Any
    accel: Any
    jacobian: Any
    jacobian_dot: Any
    twist_first_term: Any
    q_tool: tuple
    qd_tool: tuple
    qdd_tool: tuple
    q_part: tuple
    qd_part: tuple
    qdd_part: tuple
    lengths: dict
