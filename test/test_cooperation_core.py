"""The cooperation core (seed 001, eqs. 49-62): derivatives, Jacobians, Pinocchio, bases.

Checks, for the papers' pair (3TR tool robot, 2R part robot) and a 3R tool robot with the
2R part robot, with identity and non-identity base poses:

- ``twist`` is the time derivative of ``pose`` (position and orientation), ``accel`` that of
  ``twist``, ``twist_part`` that of the inverse pose; central differences along
  q(t) = q + qd t + qdd t^2 / 2;
- ``jacobian @ qd == twist``, ``jacobian_dot`` is d/dt of ``jacobian``, and
  ``accel == jacobian @ qdd + jacobian_dot @ qd``;
- agreement to 1e-9 with an independent Pinocchio computation that goes through rigid-body
  (Lie) algebra: the relative placement ``g = M_S^-1 M_T`` and its spatial velocity
  ``Ad(M_S^-1)(V_T - V_S)`` from Pinocchio's WORLD velocities, accelerations and Jacobians
  (not the vector formulas the core uses);
- a common change of world frame leaves every relative quantity unchanged;
- batch evaluation equals the per-state evaluation; symbolic evaluation equals numeric;
- the derivatives and Pinocchio are checked on the reference path (the same relative algebra
  over floats); each generated kernel (numba and plain Python) is compared with it, by name,
  and so are the flat rows the nodes use.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from pinocchio_reference import pinocchio_model_from_robot

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation, CooperationState
from coop_kinematics.jit import numba_enabled

BACKENDS = [pytest.param(False, id="python"),
            pytest.param(True, id="numba", marks=pytest.mark.skipif(
                not numba_enabled(), reason="numba not installed or disabled"))]
FIELDS = ("pose", "twist", "twist_part", "accel", "jacobian", "jacobian_dot",
          "twist_first_term")
PAIRS = (("3tr", "2r"), ("3r", "2r"))


def _pose(xyz, rpy) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    out[:3, 3] = xyz
    return out


TOOL_BASE = _pose((0.8, -0.3, 0.15), (0.2, -0.4, 0.9))
PART_BASE = _pose((-0.5, 0.6, 0.05), (-0.3, 0.25, -1.7))
BASES = {"identity": (None, None), "moved": (TOOL_BASE, PART_BASE)}


@pytest.fixture(scope="module")
def robots():
    return {name: load_robot(name) for name in ("3tr", "2r", "3r")}


def _random_motion(rng, n_tool: int, n_part: int):
    q_t, qd_t, qdd_t = rng.uniform(-1.2, 1.2, size=(3, n_tool))
    q_p, qd_p, qdd_p = rng.uniform(-1.2, 1.2, size=(3, n_part))
    return q_t, qd_t, qdd_t, q_p, qd_p, qdd_p


def _along(motion, t: float):
    """Joint state at time t of q(t) = q + qd t + qdd t^2/2 (both robots)."""
    q_t, qd_t, qdd_t, q_p, qd_p, qdd_p = motion
    return (q_t + qd_t * t + 0.5 * qdd_t * t * t, qd_t + qdd_t * t, qdd_t,
            q_p + qd_p * t + 0.5 * qdd_p * t * t, qd_p + qdd_p * t, qdd_p)


def _vee(m: np.ndarray) -> np.ndarray:
    return np.array([m[2, 1], m[0, 2], m[1, 0]])


def _pose_derivative(plus: np.ndarray, minus: np.ndarray, mid: np.ndarray, h: float):
    """(d/dt position, angular velocity in the reference frame) by central differences."""
    dp = (plus[:3, 3] - minus[:3, 3]) / (2 * h)
    dr = (plus[:3, :3] - minus[:3, :3]) / (2 * h)
    return dp, _vee(dr @ mid[:3, :3].T)


def _cases():
    for pair in PAIRS:
        for bases in BASES:
            yield pytest.param(pair, bases, id=f"{pair[0]}-{pair[1]}-{bases}")


@pytest.mark.parametrize(("pair", "bases"), list(_cases()))
def test_derivatives_and_jacobians(robots, pair, bases):
    """On the reference path; the generated kernels equal it to 1e-12
    (test_generated_paths_equal_the_reference)."""
    coop = Cooperation(robots[pair[0]], robots[pair[1]], *BASES[bases])
    rng = np.random.default_rng(49)
    h = 1e-5
    for _ in range(5):
        motion = _random_motion(rng, coop.n_tool, coop.n_part)
        mid = coop.evaluate(*_along(motion, 0.0), method="reference")
        plus = coop.evaluate(*_along(motion, h), method="reference")
        minus = coop.evaluate(*_along(motion, -h), method="reference")
        qd = np.concatenate((motion[1], motion[4]))
        qdd = np.concatenate((motion[2], motion[5]))

        dp, w = _pose_derivative(plus.pose, minus.pose, mid.pose, h)
        np.testing.assert_allclose(mid.twist[:3], dp, rtol=0, atol=1e-8)
        np.testing.assert_allclose(mid.twist[3:], w, rtol=0, atol=1e-8)
        np.testing.assert_allclose(mid.accel, (plus.twist - minus.twist) / (2 * h),
                                   rtol=0, atol=1e-8)
        inv = [np.linalg.inv(s.pose) for s in (plus, minus, mid)]
        dp_part, w_part = _pose_derivative(*inv, h)
        np.testing.assert_allclose(mid.twist_part[:3], dp_part, rtol=0, atol=1e-8)
        np.testing.assert_allclose(mid.twist_part[3:], w_part, rtol=0, atol=1e-8)

        assert mid.jacobian.shape == (6, coop.n_tool + coop.n_part)
        np.testing.assert_allclose(mid.jacobian @ qd, mid.twist, rtol=0, atol=1e-12)
        np.testing.assert_allclose(mid.jacobian_dot, (plus.jacobian - minus.jacobian) / (2 * h),
                                   rtol=0, atol=1e-8)
        np.testing.assert_allclose(mid.jacobian @ qdd + mid.jacobian_dot @ qd, mid.accel,
                                   rtol=0, atol=1e-12)


def _pin_world(model, frame_id, base, q, qd, qdd):
    """Pinocchio placement, spatial velocity/acceleration, Jacobian and its derivative, all
    in the common world frame (WORLD: spatial quantities at the world origin)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, qd, qdd)
    pin.computeJointJacobians(model, data, q)
    pin.computeJointJacobiansTimeVariation(model, data, q, qd)
    pin.updateFramePlacements(model, data)
    b = pin.SE3(base)
    ad = b.action
    world = pin.ReferenceFrame.WORLD
    return (b * data.oMf[frame_id],
            b.act(pin.getFrameVelocity(model, data, frame_id, world)),
            b.act(pin.getFrameAcceleration(model, data, frame_id, world)),
            ad @ pin.getFrameJacobian(model, data, frame_id, world),
            ad @ pin.getFrameJacobianTimeVariation(model, data, frame_id, world))


def _relative_by_lie_algebra(m_a, v_a, a_a, j_a, jd_a, m_b, v_b, a_b, j_b, jd_b):
    """Motion of frame a seen from frame b, from spatial (world) quantities.

    g = M_b^-1 M_a; xi = Ad(M_b^-1)(V_a - V_b) is g's spatial velocity in b's coordinates,
    whose linear part is d/dt p - w x p; xi_dot = Ad(M_b^-1)(A_a - A_b) - ad(V_b body) xi.
    The Jacobians j_*, jd_* are (6, n_tool + n_part), zero in the other robot's columns.
    Returns pose, twist (d/dt p, w), accel (d2/dt2 p, dw/dt), Jacobian and its derivative.
    """
    g = m_b.actInv(m_a)
    p = g.translation
    xi = m_b.actInv(v_a - v_b)
    vb_body = m_b.actInv(v_b)
    xi_dot = m_b.actInv(a_a - a_b) - vb_body.cross(xi)
    p_dot = xi.linear + np.cross(xi.angular, p)
    p_ddot = xi_dot.linear + np.cross(xi_dot.angular, p) + np.cross(xi.angular, p_dot)
    ad_inv = m_b.inverse().action
    xj = ad_inv @ (j_a - j_b)
    xj_dot = ad_inv @ (jd_a - jd_b) - vb_body.action @ xj
    jac = np.vstack((xj[:3] - pin.skew(p) @ xj[3:], xj[3:]))
    jac_dot = np.vstack((xj_dot[:3] - pin.skew(p_dot) @ xj[3:] - pin.skew(p) @ xj_dot[3:],
                         xj_dot[3:]))
    return (g.homogeneous, np.concatenate((p_dot, xi.angular)),
            np.concatenate((p_ddot, xi_dot.angular)), jac, jac_dot)


@pytest.mark.parametrize(("pair", "bases"), list(_cases()))
def test_reference_agrees_with_pinocchio(robots, pair, bases):
    """The reference path (method="reference"); the generated kernels are compared with it
    (test_generated_paths_equal_the_reference)."""
    tool, part = robots[pair[0]], robots[pair[1]]
    tool_base, part_base = BASES[bases]
    coop = Cooperation(tool, part, tool_base, part_base)
    tool_base = np.eye(4) if tool_base is None else tool_base
    part_base = np.eye(4) if part_base is None else part_base
    model_t, fid_t = pinocchio_model_from_robot(tool)
    model_p, fid_p = pinocchio_model_from_robot(part)
    rng = np.random.default_rng(62)
    for _ in range(10):
        q_t, qd_t, qdd_t, q_p, qd_p, qdd_p = _random_motion(rng, tool.n_joints, part.n_joints)
        ours = coop.evaluate(q_t, qd_t, qdd_t, q_p, qd_p, qdd_p, method="reference")
        tool_w = _pin_world(model_t, fid_t, tool_base, q_t, qd_t, qdd_t)
        part_w = _pin_world(model_p, fid_p, part_base, q_p, qd_p, qdd_p)
        zeros_t, zeros_p = np.zeros((6, part.n_joints)), np.zeros((6, tool.n_joints))
        pose, twist, accel, jac, jac_dot = _relative_by_lie_algebra(
            *tool_w[:3], np.hstack((tool_w[3], zeros_t)), np.hstack((tool_w[4], zeros_t)),
            *part_w[:3], np.hstack((zeros_p, part_w[3])), np.hstack((zeros_p, part_w[4])))
        np.testing.assert_allclose(ours.pose, pose, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.twist, twist, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.accel, accel, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.jacobian, jac, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.jacobian_dot, jac_dot, rtol=0, atol=1e-9)
        # the part seen from the tool: the same algebra with the roles swapped
        _, twist_part, _, _, _ = _relative_by_lie_algebra(
            *part_w[:3], np.hstack((zeros_p, part_w[3])), np.hstack((zeros_p, part_w[4])),
            *tool_w[:3], np.hstack((tool_w[3], zeros_t)), np.hstack((tool_w[4], zeros_t)))
        np.testing.assert_allclose(ours.twist_part, twist_part, rtol=0, atol=1e-9)
        # eq. 51 as printed: R_S^T (v_T - v_S), with Pinocchio's classical origin velocities
        r_s = part_w[0].rotation
        v_t = tool_w[1].linear + np.cross(tool_w[1].angular, tool_w[0].translation)
        v_s = part_w[1].linear + np.cross(part_w[1].angular, part_w[0].translation)
        np.testing.assert_allclose(ours.twist_first_term[:3], r_s.T @ (v_t - v_s),
                                   rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.twist_first_term[3:], twist[3:], rtol=0, atol=1e-9)


def test_first_term_differs_from_full_derivative_by_eq52_term(robots):
    """twist - twist_first_term = -Sw_S x S p_TS (the term eq. 51 leaves out, eq. 52)."""
    coop = Cooperation(robots["3tr"], robots["2r"])
    rng = np.random.default_rng(52)
    q_t, qd_t, qdd_t, q_p, qd_p, qdd_p = _random_motion(rng, 4, 2)
    st = coop.evaluate(q_t, qd_t, qdd_t, q_p, qd_p, qdd_p)
    part = robots["2r"].kinematics(q_p, qd_p, qdd_p)
    w_s_in_s = part.pose[:3, :3].T @ part.twist[3:]
    np.testing.assert_allclose(st.twist[:3] - st.twist_first_term[:3],
                               -np.cross(w_s_in_s, st.pose[:3, 3]), rtol=0, atol=1e-12)
    assert np.linalg.norm(w_s_in_s) > 0.1 and np.linalg.norm(st.twist[:3] -
                                                               st.twist_first_term[:3]) > 1e-3


def test_common_world_change_leaves_relative_motion_unchanged(robots):
    world = _pose((2.0, -1.0, 0.5), (0.7, -0.2, 2.4))
    a = Cooperation(robots["3r"], robots["2r"], TOOL_BASE, PART_BASE)
    b = Cooperation(robots["3r"], robots["2r"], world @ TOOL_BASE, world @ PART_BASE)
    rng = np.random.default_rng(7)
    motion = _random_motion(rng, 3, 2)
    sa, sb = a.evaluate(*motion), b.evaluate(*motion)
    for name in FIELDS:
        np.testing.assert_allclose(getattr(sa, name), getattr(sb, name), rtol=0, atol=1e-12)


def test_base_poses_enter_as_stated(robots):
    """With only the bases moved, the relative pose is (B_S P_S)^-1 (B_T P_T)."""
    coop = Cooperation(robots["3tr"], robots["2r"], TOOL_BASE, PART_BASE)
    q_t, q_p = np.array([0.1, -0.2, 0.3, 0.4]), np.array([0.5, -0.6])
    st = coop.evaluate(q_t, None, None, q_p, None, None)
    tool = robots["3tr"].kinematics(q_t).pose
    part = robots["2r"].kinematics(q_p).pose
    expected = np.linalg.inv(PART_BASE @ part) @ (TOOL_BASE @ tool)
    np.testing.assert_allclose(st.pose, expected, rtol=0, atol=1e-12)
    for name in ("twist", "twist_part", "accel", "jacobian_dot", "twist_first_term"):
        np.testing.assert_array_equal(getattr(st, name), np.zeros_like(getattr(st, name)))


@pytest.mark.parametrize("use_numba", BACKENDS)
@pytest.mark.parametrize("bases", list(BASES))
def test_batch_equals_per_state(robots, bases, use_numba):
    coop = Cooperation(robots["3tr"], robots["2r"], *BASES[bases], use_numba=use_numba)
    rng = np.random.default_rng(3)
    n = 7
    args = (rng.normal(size=(n, 4)), rng.normal(size=(n, 4)), rng.normal(size=(n, 4)),
            rng.normal(size=(n, 2)), rng.normal(size=(n, 2)), rng.normal(size=(n, 2)))
    batch = coop.evaluate_batch(*args)
    assert isinstance(batch, CooperationState)
    assert batch.jacobian.shape == (n, 6, 6) and batch.pose.shape == (n, 4, 4)
    for i in range(n):
        one = coop.evaluate(*(a[i] for a in args))
        for name in FIELDS:
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(one, name),
                                       rtol=0, atol=1e-12, err_msg=name)


def test_batch_without_rates_is_static(robots):
    coop = Cooperation(robots["3tr"], robots["2r"])
    q_t = np.array([[0.1, 0.2, 0.3, 0.4], [0.0, 0.0, 0.0, 0.0]])
    q_p = np.array([[0.3, -0.2], [0.0, 0.0]])
    batch = coop.evaluate_batch(q_t, None, None, q_p, None, None)
    np.testing.assert_array_equal(batch.twist, np.zeros((2, 6)))
    np.testing.assert_array_equal(batch.accel, np.zeros((2, 6)))
    np.testing.assert_allclose(batch.pose[1], coop.evaluate(q_t[1], None, None, q_p[1], None,
                                                            None).pose, rtol=0, atol=1e-15)


def test_symbolic_matches_numeric(robots):
    import sympy as sp

    coop = Cooperation(robots["3tr"], robots["2r"], TOOL_BASE, PART_BASE)
    sym = coop.symbolic()
    rng = np.random.default_rng(53)
    q_t, qd_t, qdd_t, q_p, qd_p, qdd_p = _random_motion(rng, 4, 2)
    values = dict(zip(sym.q_tool + sym.qd_tool + sym.qdd_tool + sym.q_part + sym.qd_part
                      + sym.qdd_part, np.concatenate((q_t, qd_t, qdd_t, q_p, qd_p, qdd_p)),
                      strict=True))
    values.update({sym.lengths[k]: v for k, v in robots["3tr"].lengths.items()
                   if k in sym.lengths})
    values.update({sym.lengths[k]: v for k, v in robots["2r"].lengths.items()
                   if k in sym.lengths})
    num = coop.evaluate(q_t, qd_t, qdd_t, q_p, qd_p, qdd_p)
    for name in FIELDS:
        expr = sp.Matrix(getattr(sym, name))
        got = np.array(expr.evalf(subs=values), dtype=float).reshape(
            np.shape(getattr(num, name)))
        np.testing.assert_allclose(got, getattr(num, name), rtol=0, atol=1e-9, err_msg=name)


def test_bad_inputs_refused(robots):
    with pytest.raises(ValueError, match="tool_base: expected a 4x4"):
        Cooperation(robots["3tr"], robots["2r"], tool_base=np.eye(3))
    skewed = np.eye(4)
    skewed[0, 1] = 0.5
    with pytest.raises(ValueError, match="part_base: not a rigid transform"):
        Cooperation(robots["3tr"], robots["2r"], part_base=skewed)
    nan = np.eye(4)
    nan[0, 3] = np.nan
    with pytest.raises(ValueError, match="part_base: holds NaN"):
        Cooperation(robots["3tr"], robots["2r"], part_base=nan)
    coop = Cooperation(robots["3tr"], robots["2r"])
    with pytest.raises(ValueError, match="must share N"):
        coop.evaluate_batch(np.zeros((3, 4)), None, None, np.zeros((2, 2)), None, None)


@pytest.mark.parametrize("use_numba", BACKENDS)
@pytest.mark.parametrize("bases", list(BASES))
def test_kernel_evaluate_combine_and_batch_equal_the_reference(robots, bases, use_numba):
    """Each generated kernel (numba, plain Python) through evaluate, combine and batch: the
    reference path's numbers."""
    coop = Cooperation(robots["3r"], robots["2r"], *BASES[bases], use_numba=use_numba)
    assert coop.backend == ("numba" if use_numba else "python")
    rng = np.random.default_rng(12)
    n = 20
    args = [rng.uniform(-2, 2, size=(n, 3)) for _ in range(3)] + \
        [rng.uniform(-2, 2, size=(n, 2)) for _ in range(3)]
    batch = coop.evaluate_batch(*args)
    for i in range(n):
        one = [a[i] for a in args]
        reference = coop.evaluate(*one, method="reference")
        a = coop.evaluate(*one)
        c = coop.combine(robots["3r"].kinematics(*one[:3]), robots["2r"].kinematics(*one[3:]))
        for name in FIELDS:
            for got in (getattr(a, name), getattr(c, name), getattr(batch, name)[i]):
                np.testing.assert_allclose(got, getattr(reference, name), rtol=0, atol=1e-12,
                                           err_msg=name)


@pytest.mark.parametrize("use_numba", BACKENDS)
def test_evaluate_into_a_row_holds_every_field_of_evaluate(robots, use_numba):
    """The flat row the cooperation node publishes from: row[indices(f)] is field f."""
    coop = Cooperation(robots["3tr"], robots["2r"], *BASES["moved"], use_numba=use_numba)
    rng = np.random.default_rng(5)
    row = coop.new_relative_row()
    layout = coop.relative_layout
    assert tuple(layout) == FIELDS and row.shape == (layout.size,) == (16 + 4 * 6 + 12 * 6,)
    assert layout["jacobian"] == (34, (6, 6)) and layout["twist_first_term"] == (106, (6,))
    for _ in range(5):
        args = [rng.normal(size=n) for n in (4, 4, 4, 2, 2, 2)]
        expected = coop.evaluate(*args)
        coop.evaluate_into(*args, row)
        for field in FIELDS:
            np.testing.assert_array_equal(row[layout.indices(field)], getattr(expected, field),
                                          err_msg=field)


@pytest.mark.parametrize("use_numba", BACKENDS)
def test_combine_from_tip_rows_one_and_batch(robots, use_numba):
    """combine_into / combine_batch take the robots' evaluator rows (each in its own base)
    and give what evaluate gives; combine takes states, or anything with their fields."""
    tool, part = robots["3r"], robots["2r"]
    coop = Cooperation(tool, part, *BASES["moved"], use_numba=use_numba)
    rng = np.random.default_rng(8)
    n = 9
    args = [rng.uniform(-2, 2, size=(n, 3)) for _ in range(3)] + \
        [rng.uniform(-2, 2, size=(n, 2)) for _ in range(3)]
    tool_rows = tool.kinematics_batch(*args[:3]).rows
    part_rows = part.kinematics_batch(*args[3:]).rows
    out = np.full((n, coop.relative_layout.size), np.nan)
    batch = coop.combine_batch(tool_rows, part_rows, out=out)
    assert batch.pose.base is out or np.shares_memory(batch.pose, out)
    row = coop.new_relative_row()
    for i in range(n):
        coop.combine_into(tool_rows[i], part_rows[i], row)
        one = coop.evaluate(*(a[i] for a in args))
        np.testing.assert_array_equal(out[i], row)
        for name in FIELDS:
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(one, name), rtol=0,
                                       atol=1e-12, err_msg=name)
        plain = SimpleNamespace(**{f: getattr(tool.kinematics(*(a[i] for a in args[:3])), f)
                                   for f in ("pose", "twist", "accel", "jacobian",
                                             "jacobian_dot")})
        from_fields = coop.combine(plain, part.kinematics(*(a[i] for a in args[3:])))
        np.testing.assert_allclose(from_fields.jacobian_dot, one.jacobian_dot, rtol=0,
                                   atol=1e-12)
    with pytest.raises(ValueError, match="part rows must have shape"):
        coop.combine_batch(tool_rows, part_rows[:, :-1])
    with pytest.raises(ValueError, match="out must be"):
        coop.combine_batch(tool_rows, part_rows, out=np.empty((n, 3)))


@pytest.mark.parametrize("use_numba", BACKENDS)
@pytest.mark.parametrize(("pair", "bases"), list(_cases()))
def test_generated_paths_equal_the_reference(robots, pair, bases, use_numba):
    """The generated kernel (numba and plain Python) and the relative algebra over floats
    (method="reference", which is compared with Pinocchio), on every pair and base."""
    coop = Cooperation(robots[pair[0]], robots[pair[1]], *BASES[bases], use_numba=use_numba)
    rng = np.random.default_rng(9)
    for _ in range(10):
        args = _random_motion(rng, coop.n_tool, coop.n_part)
        fast, reference = coop.evaluate(*args), coop.evaluate(*args, method="reference")
        for name in FIELDS:
            np.testing.assert_allclose(getattr(fast, name), getattr(reference, name), rtol=0,
                                       atol=1e-12, err_msg=name)
    with pytest.raises(ValueError, match="method must be"):
        coop.evaluate(*args, method="auto")
