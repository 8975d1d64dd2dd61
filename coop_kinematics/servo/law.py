"""The control law of ``cooperative_servo``: relative twist -> both robots' joint velocities.

Everything here is a pure function of numpy arrays (no ROS, no state). Notation: ``J`` is the
relative Jacobian of :class:`coop_kinematics.Cooperation` (6 x n, n = n_tool + n_part, tool
columns first), with ``v = J [qd_tool; qd_part]`` the twist of the tool frame {T} relative to
the part frame {S}, expressed in {S} (linear = d/dt of {T}'s origin seen from {S}, angular =
``Sw_T``; linear first).

**Weighted damped least squares.** With the column scaling ``D = diag(d)`` (eq. S1, from
``part_motion_share``) and ``J_w = J D = U diag(sigma) V^T`` (thin SVD), the solution is

    qd = D V diag(g_i) U^T v,   g_i = sigma_i / (sigma_i^2 + lambda_i^2)          (eq. S2)

which minimises ``|J qd - v|^2 + sum_i lambda_i^2 (v_i^T D^-1 qd)^2``: away from singularities
(every ``lambda_i = 0``) it is the minimum of ``qd^T D^-2 qd`` among the exact solutions, i.e.
``D (J D)^+ v`` -- numpy's ``lstsq`` of the scaled problem. The damping of each singular
direction is the variable damping factor of Chiaverini (1997, "Singularity-robust task-priority
redundancy resolution for real-time kinematic control of robot manipulators", IEEE Trans.
Robotics and Automation 13(3):398-410, eq. (15); the same schedule is in Chiaverini, Siciliano
and Egeland 1994, IEEE Trans. Control Systems Technology 2(2):123-134):

    lambda_i^2 = (1 - (sigma_i / eps)^2) lambda_max^2   if sigma_i < eps, else 0       (eq. S3)

``eps`` is ``singularity_threshold`` and ``lambda_max`` is ``max_damping``. Chiaverini applies it
to the smallest singular value alone, along its output direction ``u_m`` (the *numerical
filtering* of Maciejewski and Klein 1988, J. Robotic Systems 5(6):527-552: damp only the
directions that are near singular); like DQ Robotics'
``DQ_NumericalFilteredPseudoinverseController`` this module applies it to every singular value
inside the singular region. Damping is zero
outside that region and grows continuously as a singular value falls below ``eps`` (at
``sigma = 0`` the direction's gain is 0, so joint speeds stay bounded; their largest gain is at
most ``1 / (2 lambda)`` wherever ``lambda > 0``). Nakamura and Hanafusa (1986, ASME J. Dyn. Sys.
Meas. Control 108(3):163-171) switch a damping ``lambda = lambda_0 (1 - w / w_0)^2`` on below a
manipulability ``w_0`` instead (isotropic: every direction loses accuracy); Deo and Walker (1995,
J. Intelligent and Robotic Systems 14:43-68) survey these choices.

**Secondary task.** Where the pair is redundant (n > 6), the joints are pulled toward the middle
of their position ranges inside the null space of ``J_w`` (Liegeois 1977, IEEE Trans. SMC
7(12):868-871: a gradient projected onto the null space):

    qd_0 = clip(-k_null (q - q_mid), -c qd_max, c qd_max)   (joints with both position
           limits finite; 0 otherwise)                                                  (eq. S4)
    qd_null = D (I - V_r V_r^T) D qd_0                                                    (eq. S5)

The pull is bounded to a share ``c`` of each joint's velocity limit ``qd_max``
(``nullspace_speed_share``, 0.1 by default): ``J qd = v`` holds at the start of each period
only, and the relative twist drifts within it by the second order of the joint motion. From a
start far from mid-range the unbounded pull (1/s) ran UR5 + Panda's joints at their 1 rad/s
velocity limits, and the relative twist measured over 10 ms periods was
5.1 % off the command (16 % with a period of command latency, 17 % through ROS); bounded to
0.1 rad/s, 0.17 % (0.5 %), near the 0.06 % (0.18 %) without the pull
(test/test_servo_qp.py).

``V_r`` holds the right singular vectors of the ``r`` singular values above the rank tolerance,
so ``J qd_null = J_w (I - V_r V_r^T) D qd_0 = 0`` to rounding: the null-space motion never
changes the relative twist. It is the steepest descent of ``1/2 |q - q_mid|^2`` in the scaled
coordinates ``y = D^-1 qd``, so it moves the joints that ``part_motion_share`` lets move.

**Pose target.** A target pose ``T_d`` of {T} in {S} gives the commanded twist

    v = v_ff + K_p [p_d - p; theta a]                                                    (eq. S6)

with ``theta a`` the rotation vector (axis times angle in [0, pi]) of ``R_d R^T``, the rotation
still to go expressed in {S}: since the angular velocity ``w`` is in {S}, ``dR/dt = [w x] R``,
so ``w = K_p theta a`` turns ``R`` toward ``R_d`` about the fixed axis ``a`` with ``theta``
decaying as ``exp(-K_p t)`` (the angle-axis orientation error, e.g. Siciliano et al.,
"Robotics: Modelling, Planning and Control", 2009, sec. 3.7.3; MoveIt Servo's pose command uses
the same ``q_target q_current^-1`` angle-axis). ``v_ff`` is the target's own twist, estimated
from two successive targets (:func:`twist_between_poses`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from coop_kinematics.jit import compiled
from coop_kinematics.rotation import quaternion_to_rotation, rotation_vector

__all__ = [
    "RelativeVelocitySolution",
    "column_scale",
    "damping_factors",
    "mid_range_velocity",
    "pose_error",
    "quaternion_to_rotation",
    "rotation_vector",
    "solve_relative_velocity",
    "twist_between_poses",
]

FloatArray = NDArray[np.float64]

TASK_DIMENSION = 6
_EPS = float(np.finfo(float).eps)


def column_scale(part_motion_share: float, n_tool: int, n_part: int) -> FloatArray:
    """The column scaling ``d`` of eq. S1 (n_tool + n_part values).

    ``d_tool = sqrt(2 (1 - s))``, ``d_part = sqrt(2 s)`` for ``s = part_motion_share`` in
    [0, 1] (eq. S1). ``s = 0.5`` is the plain minimum-norm solution (``d = 1``); toward 1 the
    part robot takes more of the motion, and at 1 the tool robot does not move at all (its
    columns of ``J D`` vanish). The least-squares solution is ``D (J D)^+ v``: for a square
    full-rank ``J`` (3TR + 2R) that is ``J^-1 v`` whatever ``s`` in (0, 1).
    """
    if not (0.0 <= part_motion_share <= 1.0):
        raise ValueError(f"part_motion_share must be in [0, 1], got {part_motion_share!r}")
    d = np.empty(n_tool + n_part)
    d[:n_tool] = math.sqrt(2.0 * (1.0 - part_motion_share))  # eq. S1
    d[n_tool:] = math.sqrt(2.0 * part_motion_share)  # eq. S1
    return d


@compiled
def damping_squared(sigma: float, threshold: float, max_damping: float) -> float:
    """``lambda^2`` for one singular value (eq. S3, Chiaverini 1997 eq. (15))."""
    if sigma < threshold and max_damping > 0.0:
        ratio = sigma / threshold
        return (1.0 - ratio * ratio) * (max_damping * max_damping)  # eq. S3
    return 0.0


def damping_factors(sigma: FloatArray, threshold: float, max_damping: float) -> FloatArray:
    """``lambda_i^2`` for each singular value (eq. S3)."""
    return np.array([damping_squared(float(v), threshold, max_damping) for v in sigma])


@dataclass(frozen=True, slots=True)
class RelativeVelocitySolution:
    """What :func:`solve_relative_velocity` found.

    - ``qd``: (n,) joint velocities of the relative motion (eq. S2), tool joints first;
    - ``qd_null``: (n,) the null-space motion (eq. S5; zeros without a secondary task);
    - ``sigma``: the 6 singular values of ``J_w = J D`` in decreasing order (zeros beyond
      the rank: a pair with fewer than 6 joints has ``sigma[-1] = 0``);
    - ``damping``: ``max_i lambda_i`` (0 when no direction is damped);
    - ``rank``: singular values above the rank tolerance;
    - ``null_basis``: (n, n - rank) ``N = D V_perp``, the right singular vectors of ``J D``
      beyond the rank, scaled by ``D``: ``J N = 0``, and every joint velocity with the same
      relative twist as ``qd`` is ``qd + N z`` (eq. C3 of
      :mod:`coop_kinematics.servo.constrained`).
    """

    qd: FloatArray
    qd_null: FloatArray
    sigma: FloatArray
    damping: float
    rank: int
    null_basis: FloatArray

    @property
    def sigma_min(self) -> float:
        """Smallest singular value of the 6-row task (0 when rank-deficient)."""
        return float(self.sigma[-1])


def solve_relative_velocity(
    jacobian: FloatArray,
    twist: FloatArray,
    scale: FloatArray,
    singularity_threshold: float,
    max_damping: float,
    secondary: FloatArray | None = None,
) -> RelativeVelocitySolution:
    """Joint velocities producing ``twist`` (eqs. S2-S5).

    ``jacobian`` (6, n), ``twist`` (6,), ``scale`` = ``d`` of eq. S1 (n,). ``secondary`` is
    ``qd_0`` of eq. S4 (n,), projected onto the null space (eq. S5), or None.
    """
    n = jacobian.shape[1]
    u, s, vt = np.linalg.svd(jacobian * scale[None, :], full_matrices=True)  # J D
    qd, qd_null, sigma = np.empty(n), np.empty(n), np.empty(TASK_DIMENSION)
    use_secondary = secondary is not None
    damping, rank = damped_solution_into(
        u, s, vt, np.ascontiguousarray(twist, dtype=float), scale, singularity_threshold,
        max_damping, secondary if use_secondary else qd_null, use_secondary, qd, qd_null,
        sigma)
    null_basis = np.ascontiguousarray(vt[rank:].T * scale[:, None])  # D V_perp
    return RelativeVelocitySolution(qd, qd_null, sigma, damping, rank, null_basis)


@compiled
def damped_solution_into(u, s, vt, twist, scale, threshold, max_damping, secondary,
                         use_secondary, qd_out, null_out, sigma_out):  # pragma: no cover
    """Eqs. S2, S3 and S5 from the SVD ``u, s, vt`` of ``J D`` (``vt`` thin or full); fills
    ``qd_out``, ``null_out`` (zeros without a secondary task) and ``sigma_out`` (6 values,
    zeros beyond the rank); returns ``(max lambda_i, rank)``."""
    m = s.size
    n = scale.size
    tolerance = max(TASK_DIMENSION, n) * _EPS * (s[0] if m > 0 else 0.0)
    largest = 0.0
    rank = 0
    projected = np.zeros(m)
    for i in range(TASK_DIMENSION):
        si = s[i] if i < m else 0.0  # fewer joints than task rows: sigma = 0
        sigma_out[i] = si
        lam2 = damping_squared(si, threshold, max_damping)  # eq. S3
        largest = max(largest, lam2)
        if si > tolerance:
            rank += 1
        if i < m and (si > tolerance or lam2 > 0.0):
            ut_v = 0.0
            for r in range(TASK_DIMENSION):
                ut_v += u[r, i] * twist[r]
            projected[i] = si / (si * si + lam2) * ut_v  # eq. S2
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += vt[i, j] * projected[i]
        qd_out[j] = scale[j] * acc  # eq. S2: qd = D V diag(g) U^T v
        null_out[j] = 0.0
    if use_secondary and rank < n:
        y0 = scale * secondary
        coefficients = np.zeros(rank)
        for i in range(rank):
            for j in range(n):
                coefficients[i] += vt[i, j] * y0[j]
        for j in range(n):
            acc = y0[j]
            for i in range(rank):
                acc -= vt[i, j] * coefficients[i]
            null_out[j] = scale[j] * acc  # eq. S5: D (I - V_r V_r^T) D qd_0
    return math.sqrt(largest), rank


@compiled
def mid_range_velocity(q: FloatArray, lower: FloatArray, upper: FloatArray,
                       gain: float, bound: FloatArray) -> FloatArray:  # pragma: no cover
    """``qd_0`` of eq. S4: ``-gain (q - (lower + upper) / 2)`` where both limits are finite,
    within ``+-bound`` (per joint)."""
    qd0 = np.zeros(q.size)
    for i in range(q.size):
        if math.isfinite(lower[i]) and math.isfinite(upper[i]):
            pull = -gain * (q[i] - 0.5 * (lower[i] + upper[i]))
            qd0[i] = min(max(pull, -bound[i]), bound[i])  # eq. S4
    return qd0


@compiled
def rotation_between(first: FloatArray, second: FloatArray) -> FloatArray:  # pragma: no cover
    """``R_2 R_1^T`` of two 4x4 poses (3x3): the rotation that turns ``first`` into ``second``,
    in the frame both are expressed in (a loop: numba's matrix product needs SciPy)."""
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for k in range(3):
                out[i, j] += second[i, k] * first[j, k]
    return out


@compiled
def pose_error(current: FloatArray, target: FloatArray) -> FloatArray:  # pragma: no cover
    """``[p_d - p; theta a]`` of eq. S6 (6,): both poses 4x4 of {T} in {S}; error in {S}."""
    err = np.empty(6)
    for i in range(3):
        err[i] = target[i, 3] - current[i, 3]  # eq. S6
    err[3:] = rotation_vector(rotation_between(current, target))  # eq. S6: rotvec(R_d R^T)
    return err


@compiled
def twist_between_poses(first: FloatArray, second: FloatArray,
                        dt_s: float) -> FloatArray:  # pragma: no cover - numba or plain
    """The constant twist in {S} that moves pose ``first`` to ``second`` in ``dt_s`` seconds.

    Linear ``(p_2 - p_1) / dt``, angular ``rotvec(R_2 R_1^T) / dt`` (same frames as the
    relative twist): the feedforward ``v_ff`` of eq. S6 from two successive targets.
    """
    twist = np.empty(6)
    for i in range(3):
        twist[i] = (second[i, 3] - first[i, 3]) / dt_s
    twist[3:] = rotation_vector(rotation_between(first, second)) / dt_s
    return twist
