"""The matrix-exponential algorithm over sympy symbols: closed forms of every quantity.

The same steps as :mod:`coop_kinematics.kinematics.chain`, with exact arithmetic:
the joint exponentials of seed 000 eqs. 5-6 (Rodrigues' formula for R joints,
``b_i = k_i q_i`` for T joints), the direct geometry of eqs. 10-13, the Jacobian
columns of eqs. 14-16. The Jacobian's time derivative is obtained here by
differentiating the Jacobian (``dJ/dt = sum_k dJ/dq_k qd_k``), independently of
the numeric recursion, so that each path checks the other.

Symbols: ``q<k>``, ``qd<k>``, ``qdd<k>`` (real), with k from the joint name when
the joints are named ``q<k>`` as in the papers (the 2R robot's q5, q6), else
1..n; one symbol per declared length (positive when its value is).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy

from coop_kinematics.model.expressions import Expression
from coop_kinematics.model.robot import Robot


@dataclass(frozen=True, eq=False)
class SymbolicKinematics:
    """Closed forms of :class:`~coop_kinematics.kinematics.state.KinematicState`'s fields.

    Attributes:
        frame, frame_name: which frame (the paper's number; n+1 = tip).
        q, qd, qdd: the joint symbols, model order.
        lengths: ``{name: Symbol}`` for the declared lengths.
        pose: 4x4; jacobian, jacobian_local, jacobian_dot: 6xn; twist, twist_local,
            accel, accel_local: 6x1 (linear first; accel classical). Frames as in
            the numeric state: base frame unless ``_local``.
    """

    frame: int
    frame_name: str
    q: tuple[sympy.Symbol, ...]
    qd: tuple[sympy.Symbol, ...]
    qdd: tuple[sympy.Symbol, ...]
    lengths: dict[str, sympy.Symbol]
    pose: sympy.Matrix
    jacobian: sympy.Matrix
    jacobian_local: sympy.Matrix
    jacobian_dot: sympy.Matrix
    twist: sympy.Matrix
    twist_local: sympy.Matrix
    accel: sympy.Matrix
    accel_local: sympy.Matrix

    @property
    def rotation(self) -> sympy.Matrix:
        """3x3 orientation of the frame in the base frame."""
        return self.pose[:3, :3]

    @property
    def position(self) -> sympy.Matrix:
        """3x1 position of the frame origin in the base frame."""
        return self.pose[:3, 3]

    def substitutions(self, robot: Robot) -> dict[sympy.Symbol, float]:
        """``{length symbol: value}`` for evaluating the closed forms numerically."""
        return {sym: robot.lengths[name] for name, sym in self.lengths.items()}


def symbol_sets(robot: Robot) -> tuple[tuple[sympy.Symbol, ...], ...]:
    """The (q, qd, qdd) symbol tuples of a robot, model order."""
    idx = robot.joint_symbol_indices
    q = tuple(sympy.Symbol(f"q{k}", real=True) for k in idx)
    qd = tuple(sympy.Symbol(f"qd{k}", real=True) for k in idx)
    qdd = tuple(sympy.Symbol(f"qdd{k}", real=True) for k in idx)
    return q, qd, qdd


def length_symbols(robot: Robot) -> dict[str, sympy.Symbol]:
    """One real symbol per declared length, positive when its value is positive."""
    return {
        name: sympy.Symbol(name, real=True, positive=True)
        if value > 0
        else sympy.Symbol(name, real=True)
        for name, value in robot.lengths.items()
    }


def skew_symbolic(k: sympy.Matrix) -> sympy.Matrix:
    """``{k x}`` over sympy expressions."""
    return sympy.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])


def rotation_from_rpy_symbolic(
    roll: sympy.Expr, pitch: sympy.Expr, yaw: sympy.Expr
) -> sympy.Matrix:
    """URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``, exact."""
    cr, sr = sympy.cos(roll), sympy.sin(roll)
    cp, sp = sympy.cos(pitch), sympy.sin(pitch)
    cy, sy = sympy.cos(yaw), sympy.sin(yaw)
    rz = sympy.Matrix([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = sympy.Matrix([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = sympy.Matrix([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz * ry * rx


def joint_exponential_symbolic(
    axis: sympy.Matrix, point: sympy.Matrix, revolute: bool, q: sympy.Symbol
) -> sympy.Matrix:
    """``exp(A_i q_i)`` in closed form (seed 000, eqs. 5-6): ``[[R_i, b_i], [0, 1]]``.

    ``R_i = I + sin(q) {k x} + (1 - cos(q)) {k x}^2`` and ``b_i = (I - R_i) p_i``
    for a rotation joint; ``R_i = I``, ``b_i = k_i q_i`` for a translation joint.
    """
    out = sympy.eye(4)
    if revolute:
        k = skew_symbolic(axis)
        rot = sympy.eye(3) + sympy.sin(q) * k + (1 - sympy.cos(q)) * k * k
        out[:3, :3] = rot
        out[:3, 3] = (sympy.eye(3) - rot) * point
    else:
        out[:3, 3] = axis * q
    return out


def _vec(exprs: tuple[Expression, ...], symbols: dict[str, sympy.Symbol]) -> sympy.Matrix:
    return sympy.Matrix([e.to_sympy(symbols) for e in exprs])


def _unit(v: sympy.Matrix) -> sympy.Matrix:
    norm2 = sympy.expand(v.dot(v))
    if norm2 == 1 or (norm2.is_Float and abs(float(norm2) - 1.0) < 1e-12):
        return v
    return v / sympy.sqrt(norm2)


def _rotation_zero(
    rpy: tuple[Expression, ...], matrix, symbols: dict[str, sympy.Symbol]
) -> sympy.Matrix:
    if matrix is not None:  # measured orientation (URDF, arrays): Floats, exact 0 and +-1
        return sympy.Matrix(
            3,
            3,
            [
                sympy.Integer(int(x)) if float(x).is_integer() else sympy.Float(float(x))
                for x in matrix.ravel()
            ],
        )
    return rotation_from_rpy_symbolic(*[e.to_sympy(symbols) for e in rpy])


def trig_canonical(expr: sympy.Expr) -> sympy.Expr:
    """A canonical form for polynomials in sines and cosines: expanded, with every
    ``sin(x)**k`` (k >= 2) rewritten through ``sin(x)**2 = 1 - cos(x)**2``.

    Two kinematic expressions are equal exactly when their canonical forms are, so
    ``trig_canonical(a - b) == 0`` is a fast exact equality test (much faster than
    ``sympy.simplify``).

    Example:
        >>> x = sympy.Symbol("x")
        >>> trig_canonical(sympy.sin(x)**2 + sympy.cos(x)**2)
        1
    """
    expr = sympy.expand(expr)
    expr = expr.replace(
        lambda e: e.is_Pow and isinstance(e.base, sympy.sin) and e.exp.is_Integer and e.exp >= 2,
        lambda e: (
            (1 - sympy.cos(e.base.args[0]) ** 2) ** (e.exp // 2)
            * sympy.sin(e.base.args[0]) ** (e.exp % 2)
        ),
    )
    expr = sympy.expand(expr)
    if expr.has(sympy.Float):  # measured geometry (URDF): drop rounding dust below 1e-12
        expr = expr.xreplace({f: 0 for f in expr.atoms(sympy.Float) if abs(f) < 1e-12})
    return expr


def _tidy(expr: sympy.Expr, simplify: bool) -> sympy.Expr:
    return trig_canonical(expr) if simplify else expr


def symbolic_kinematics(
    robot: Robot, frame: int | str | None = None, simplify: bool = True
) -> SymbolicKinematics:
    """Closed forms of one frame's pose, Jacobians, twists and classical accelerations.

    Args:
        robot: the chain.
        frame: ``None`` (tip), the paper's frame number 1..n+1, or a joint/tip name.
        simplify: bring every entry to :func:`trig_canonical` form (expanded, no
            ``sin**2``); False keeps the raw products.

    Example (seed 000, eq. 38: the 3R tool position):
        >>> from coop_kinematics import load_robot
        >>> s = load_robot("3r").symbolic(simplify=False)
        >>> sympy.simplify(s.position[2] - (s.lengths["l0"] + s.lengths["l3"]
        ...     * sympy.cos(s.q[0]) * sympy.cos(s.q[1]))) == 0
        True
    """
    index = robot.frame_index(frame)
    n = robot.n_joints
    q, qd, qdd = symbol_sets(robot)
    lengths = length_symbols(robot)

    pose = sympy.eye(4)
    axes: list[sympy.Matrix] = []
    points: list[sympy.Matrix] = []
    active = min(index, n)
    frame_pose = None
    for i, joint in enumerate(robot.joints[:active]):
        k = _unit(_vec(joint.axis, lengths))
        p = _vec(joint.point, lengths)
        rot, trans = pose[:3, :3], pose[:3, 3]
        axes.append(rot * k)
        points.append(rot * p + trans)
        pose = pose * joint_exponential_symbolic(k, p, joint.type == "R", q[i])
        if i + 1 == index:
            zero = sympy.eye(4)
            zero[:3, :3] = _rotation_zero(joint.frame_rpy, joint.frame_rotation, lengths)
            zero[:3, 3] = p
            frame_pose = pose * zero
    if frame_pose is None:  # the tip
        zero = sympy.eye(4)
        zero[:3, :3] = _rotation_zero(robot.tip_rpy, robot.tip_rotation, lengths)
        zero[:3, 3] = _vec(robot.tip_position, lengths)
        frame_pose = pose * zero
    frame_pose = frame_pose.applyfunc(lambda e: _tidy(e, simplify))

    origin = frame_pose[:3, 3]
    jac = sympy.zeros(6, n)
    for i in range(active):
        w = axes[i]
        if robot.joints[i].type == "R":
            jac[:3, i] = w.cross(origin - points[i])
            jac[3:, i] = w
        else:
            jac[:3, i] = w
    jac = jac.applyfunc(lambda e: _tidy(e, simplify))
    jac_dot = sympy.zeros(6, n)
    for k in range(n):
        jac_dot += jac.diff(q[k]) * qd[k]
    jac_dot = jac_dot.applyfunc(lambda e: _tidy(e, simplify))
    qd_vec = sympy.Matrix(qd)
    qdd_vec = sympy.Matrix(qdd)
    twist = (jac * qd_vec).applyfunc(lambda e: _tidy(e, simplify))
    accel = (jac * qdd_vec + jac_dot * qd_vec).applyfunc(lambda e: _tidy(e, simplify))
    rot_t = frame_pose[:3, :3].T
    block = sympy.diag(rot_t, rot_t)
    name = robot.tip_frame if index == n + 1 else robot.joint_names[index - 1]
    return SymbolicKinematics(
        frame=index,
        frame_name=name,
        q=q,
        qd=qd,
        qdd=qdd,
        lengths=lengths,
        pose=frame_pose,
        jacobian=jac,
        jacobian_local=(block * jac).applyfunc(lambda e: _tidy(e, simplify)),
        jacobian_dot=jac_dot,
        twist=twist,
        twist_local=(block * twist).applyfunc(lambda e: _tidy(e, simplify)),
        accel=accel,
        accel_local=(block * accel).applyfunc(lambda e: _tidy(e, simplify)),
    )
