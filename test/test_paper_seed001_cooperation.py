"""Seed 001, sec. 2.3: the cooperation of the 3TR (tool {T}) and 2R (workpiece {S}), eqs. 49-62.

Each test transcribes a printed equation from the OCR text
(``/work/shared/seeds/001_2ace79fb25d6541f.txt``) and compares it with what the library
computes: ``Cooperation(load_robot("3tr"), load_robot("2r"))``, symbolically through
``Cooperation.symbolic()`` and numerically through ``Cooperation.evaluate`` at random
states. The test side never uses the library's relative formulas: the relative pose is
checked by its defining relation ``T_S T_rel = T_T`` (a product of 4x4 matrices), and every
velocity is obtained by differentiating poses along the motion (chain rule in q, qd), not
read from a twist; then the printed right-hand sides are compared with those. Both robots'
bases are the common frame {0} (identity).

The papers' eq. 51 is only the first term of d/dt of eq. 49; the library exposes it as
``twist_first_term`` and gives the full derivative as ``twist`` (see docs/errata.md).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from pinocchio_reference import pinocchio_kinematics, pinocchio_model_from_robot
from symbolic_equality import assert_equal_elementwise, is_identically_zero

from coop_kinematics import Cooperation, load_robot


# --------------------------------------------------------------------------- helpers
def _skew(x) -> sp.Matrix:
    return sp.Matrix([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def robots():
    return load_robot("3tr"), load_robot("2r")


@pytest.fixture(scope="module")
def coop(robots):
    return Cooperation(*robots)


@pytest.fixture(scope="module")
def coop_sym(coop):
    return coop.symbolic()


@pytest.fixture(scope="module")
def states(robots):
    """The tool's and the part's tip closed forms, base frame {0}."""
    tool, part = robots
    return tool.symbolic(), part.symbolic()


@pytest.fixture(scope="module")
def x(states):
    """Shorthand: q1..q6, qd1..qd6, qdd1..qdd6, s<k>/c<k> = sin/cos(q<k>), the lengths."""
    ns: dict[str, object] = {}
    for sym in states:
        for q, qd, qdd in zip(sym.q, sym.qd, sym.qdd, strict=True):
            k = q.name[1:]
            ns[f"q{k}"], ns[f"qd{k}"], ns[f"qdd{k}"] = q, qd, qdd
            ns[f"s{k}"], ns[f"c{k}"] = sp.sin(q), sp.cos(q)
        ns.update(sym.lengths)
    return type("Symbols", (), ns)


@pytest.fixture(scope="module")
def ddt(states):
    """d/dt of an expression in both robots' q, qd (chain rule)."""
    pairs = [(q, qd) for sym in states for q, qd in zip(sym.q, sym.qd, strict=True)]
    pairs += [(qd, qdd) for sym in states for qd, qdd in zip(sym.qd, sym.qdd, strict=True)]

    def derivative(m: sp.Matrix) -> sp.Matrix:
        m = sp.Matrix(m)
        return sum((m.diff(a) * b for a, b in pairs), sp.zeros(*m.shape))

    return derivative


def _vee(m: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([m[2, 1], m[0, 2], m[1, 0]])


@pytest.fixture(scope="module")
def rel(states, coop_sym, ddt):
    """Quantities derived here from the two robots' tip poses (checked against eqs. 2-48 in
    test_paper_seed001.py) by the papers' defining relations and by differentiation
    (seed-notes), never from the library's cooperation code (relative pose, twists)."""
    st, ss = states
    R_T, p_T = sp.Matrix(st.pose)[:3, :3], sp.Matrix(st.pose)[:3, 3]
    R_S, p_S = sp.Matrix(ss.pose)[:3, :3], sp.Matrix(ss.pose)[:3, 3]
    w_T, w_S = _vee(ddt(R_T) * R_T.T), _vee(ddt(R_S) * R_S.T)  # dR/dt R^T = {w x}
    R_rel = R_S.T * R_T                                     # {T} in {S}
    return {
        "R_T": R_T, "R_S": R_S, "p_T": p_T, "p_S": p_S, "v_T": ddt(p_T), "v_S": ddt(p_S),
        "S_p_TS": R_S.T * (p_T - p_S),                      # eq. 49's right side
        "T_p_ST": R_T.T * (p_S - p_T),                      # eq. 54's right side
        "first_term": R_S.T * (ddt(p_T) - ddt(p_S)),        # eq. 51 as printed
        "S_w_S": R_S.T * w_S,
        "T_w_T": R_T.T * w_T,
        "S_w_T": _vee(ddt(R_rel) * R_rel.T),                # eq. 53: {T} turning in {S}
        "T_w_S": _vee(ddt(R_rel.T) * R_rel),                # eq. 62: {S} turning in {T}
    }


@pytest.fixture(scope="module")
def printed(x):
    """The printed right-hand sides, transcribed (corrections commented)."""
    return {
        # eq. 51, the first-term form R_S^T (v_T - v_S); row 1 prints "qd5 . cq5" inside the
        # parenthesis where the derivation gives qd3 cq5 (row 2 has qd3 cq5 in the same place).
        "51": sp.Matrix([
            x.qd1 * x.s6 + (x.qd2 * x.s5 + x.qd3 * x.c5) * x.c6     # printed "qd5 . cq5"
            - (x.d7 + x.d8) * x.qd5 * x.c6 - x.qd6 * x.b8,
            x.qd1 * x.c6 - (x.qd2 * x.s5 + x.qd3 * x.c5) * x.s6
            + (x.d7 + x.d8) * x.qd5 * x.s6 - x.qd6 * x.a8,
            x.qd5 * (x.a8 * x.c6 + x.b8 * x.s6) - x.qd2 * x.c5 + x.qd3 * x.s5,
        ]),
        # eq. 52, {Sw_S x}; the last row prints "-qd5 cq5, qd5 sq5" where the skew matrix of
        # Sw_S = (qd5 s6, qd5 c6, qd6) has -qd5 cq6, qd5 sq6 (rows 1-2 print q6).
        "52": sp.Matrix([
            [0, -x.qd6, x.qd5 * x.c6],
            [x.qd6, 0, -x.qd5 * x.s6],
            [-x.qd5 * x.c6, x.qd5 * x.s6, 0],  # printed "-qd5 . cq5", "qd5 . sq5"
        ]),
        "53": sp.Matrix([
            -x.qd4 * x.s5 * x.c6 - x.qd5 * x.s6,
            x.qd4 * x.s5 * x.s6 - x.qd5 * x.c6,
            x.qd4 * x.c5 - x.qd6,
        ]),
        "58": sp.Matrix([[0, -x.qd4, 0], [x.qd4, 0, 0], [0, 0, 0]]),
        "59": sp.Matrix([0, 0, x.qd4]),
        "62": sp.Matrix([
            x.qd5 * x.s4 + x.qd6 * x.c4 * x.s5,
            x.qd5 * x.c4 - x.qd6 * x.s4 * x.s5,
            -x.qd4 + x.qd6 * x.c5,
        ]),
    }


# --------------------------------------------------------------------------- tool seen from part
def test_seed001_eq49_tool_position_in_part_frame(coop_sym, states):
    """Eq. (49): the library's relative pose is {T} in {S}: T_S T_rel = T_T, a product of the
    two robots' 4x4 poses (its translation is S p_TS = R_S^T (p_T - p_S), its rotation
    R_S^T R_T)."""
    st, ss = states
    pose = sp.Matrix(coop_sym.pose)
    assert_equal_elementwise(sp.Matrix(ss.pose) * pose, sp.Matrix(st.pose), "T_S T_rel = T_T")
    assert_equal_elementwise(pose[3, :], sp.Matrix([[0, 0, 0, 1]]), "homogeneous row")


def test_seed001_eq51_first_term_form(coop_sym, rel, printed, states, robots, x):
    """Eq. (51) as printed (row 1 corrected qd5 -> qd3): R_S^T (v_T - v_S), the library's
    ``twist_first_term``. Only the first term of d/dt eq. 49 (see eq. 52's test)."""
    first = sp.Matrix(coop_sym.twist_first_term)
    assert_equal_elementwise(first[:3, 0], printed["51"], "twist_first_term (eq. 51)")
    assert_equal_elementwise(rel["first_term"], printed["51"], "R_S^T (v_T - v_S)")
    # the uncorrected row 1 is not what either gives
    as_printed = printed["51"][0] - x.qd3 * x.c5 * x.c6 + x.qd5 * x.c5 * x.c6
    subs = {x.qd3: 0.5, x.qd5: 1.3, x.q5: 0.41, x.q6: -0.77, x.qd1: 0.3, x.qd2: -0.2,
            x.qd6: -0.6}
    subs.update(states[1].substitutions(robots[1]))
    assert abs(float((first[0] - as_printed).subs(subs))) > 1e-3


def test_seed001_eq52_skew_of_part_angular_velocity(states, rel, printed, x):
    """Eq. (52): {Sw_S x} with Sw_S the part's angular velocity in {S} (from dR_S/dt, and the
    library's ``twist_local``); last row corrected cq5 -> cq6 and sq5 -> sq6."""
    assert_equal_elementwise(_skew(rel["S_w_S"]), printed["52"], "{Sw_S x}")
    assert_equal_elementwise(sp.Matrix(states[1].twist_local)[3:, 0], rel["S_w_S"],
                             "Sw_S (library)")
    assert not is_identically_zero(printed["52"][2, 0] - (-x.qd5 * x.c5))  # printed differs


def test_seed001_eq50_52_full_derivative_of_eq49(coop_sym, rel, ddt, printed):
    """d/dt S p_TS = R_S^T (v_T - v_S) - Sw_S x S p_TS: eq. 51 (first term) plus the term
    eq. 52 prepares. The library's ``twist`` linear part is this full derivative."""
    full = ddt(rel["S_p_TS"])
    assert_equal_elementwise(full, printed["51"] - printed["52"] * rel["S_p_TS"],
                             "d/dt S p_TS")
    assert_equal_elementwise(sp.Matrix(coop_sym.twist)[:3, 0], full, "twist linear")


def test_seed001_eq53_tool_angular_velocity_in_part_frame(coop_sym, rel, printed):
    """Eq. (53): Sw_T = R_S^T (w_T - w_S), as printed; the library's twist angular part."""
    assert_equal_elementwise(sp.Matrix(coop_sym.twist)[3:, 0], printed["53"], "Sw_T")
    assert_equal_elementwise(sp.Matrix(coop_sym.twist_first_term)[3:, 0], printed["53"],
                             "Sw_T (first-term twist)")
    assert_equal_elementwise(rel["S_w_T"], printed["53"], "vee(dR_TS/dt R_TS^T)")


# --------------------------------------------------------------------------- part seen from tool
def test_seed001_eq54_57_transport_theorem(coop_sym, rel, ddt):
    """Eqs. (54)-(57), (60): with eq. 54's T p_ST = R_T^T (p_S - p_T) (from the robots' poses),
    R_T^T d/dt(p_S - p_T) = {Tw_T x} T p_ST + d/dt(T p_ST) (all three from differentiating
    poses); the library's ``twist_part`` linear part is d/dt(T p_ST) (eq. 56's left side).
    The library exposes T p_ST only through that derivative (and as the inverse of its
    relative pose, which the eq. 49 test covers), so this is eq. 54's check."""
    d_T_p_ST = ddt(rel["T_p_ST"])
    assert_equal_elementwise(sp.Matrix(coop_sym.twist_part)[:3, 0], d_T_p_ST, "d/dt T p_ST")
    lhs = rel["R_T"].T * (rel["v_S"] - rel["v_T"])
    assert_equal_elementwise(lhs, _skew(rel["T_w_T"]) * rel["T_p_ST"] + d_T_p_ST, "eq. 57")


def test_seed001_eq58_skew_of_tool_angular_velocity(rel, printed):
    """Eq. (58): {Tw_T x} = [[0 -qd4 0], [qd4 0 0], [0 0 0]]."""
    assert_equal_elementwise(_skew(rel["T_w_T"]), printed["58"], "{Tw_T x}")


def test_seed001_eq59_tool_angular_velocity_local(rel, printed):
    """Eq. (59): Tw_T = (0, 0, qd4)."""
    assert_equal_elementwise(rel["T_w_T"], printed["59"], "Tw_T")


def test_seed001_eq62_part_angular_velocity_in_tool_frame(coop_sym, rel, printed):
    """Eq. (62): Tw_S = R_T^T (w_S - w_T), as printed; the library's twist_part angular part."""
    assert_equal_elementwise(sp.Matrix(coop_sym.twist_part)[3:, 0], printed["62"], "Tw_S")
    assert_equal_elementwise(rel["T_w_S"], printed["62"], "vee(dR_ST/dt R_ST^T)")


# --------------------------------------------------------------------------- numeric library
def _pinocchio_tip(robot, q, qd):
    """The tip pose (4x4) and base-frame twist (v, w) by Pinocchio, from the screw axes."""
    model, frame_id = pinocchio_model_from_robot(robot)
    ref = pinocchio_kinematics(model, frame_id, q, qd, np.zeros_like(q))
    return ref["pose"], ref["twist"][:3], ref["twist"][3:]


def test_seed001_cooperation_equations_numerically(coop, robots, printed, states):
    """Cooperation.evaluate (the numeric path) at random states against eqs. 49 and 54-62 written
    here on Pinocchio's tip poses and twists of the two robots (S p_TS = R_S^T (p_T - p_S) and
    its full derivative, T p_ST = R_T^T (p_S - p_T) and its derivative by the transport
    theorem, the relative angular velocities), and against the printed eqs. 51, 53 and 62."""
    tool, part = robots
    st, ss = states
    symbols = (*st.q, *st.qd, *ss.q, *ss.qd)
    lengths = {**st.substitutions(tool), **ss.substitutions(part)}
    exprs = {"51": printed["51"], "53": printed["53"], "62": printed["62"]}
    fns = {k: sp.lambdify(symbols, sp.Matrix(e).subs(lengths), "numpy") for k, e in exprs.items()}
    rng = np.random.default_rng(1)
    for _ in range(20):
        qt, qdt = rng.uniform(-1, 1, 4), rng.uniform(-2, 2, 4)
        qs, qds = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)
        args = (*qt, *qdt, *qs, *qds)
        out = coop.evaluate(qt, qdt, None, qs, qds, None)

        def value(key, args=args):
            return np.asarray(fns[key](*args), dtype=float).ravel()

        T_T, v_T, w_T = _pinocchio_tip(tool, qt, qdt)
        T_S, v_S, w_S = _pinocchio_tip(part, qs, qds)
        R_T, p_T, R_S, p_S = T_T[:3, :3], T_T[:3, 3], T_S[:3, :3], T_S[:3, 3]
        S_p_TS = R_S.T @ (p_T - p_S)                                          # eq. 49
        T_p_ST = R_T.T @ (p_S - p_T)                                          # eq. 54
        np.testing.assert_allclose(out.pose[:3, 3], S_p_TS, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.pose[:3, :3], R_S.T @ R_T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.twist[:3],
                                   R_S.T @ (v_T - v_S) - np.cross(R_S.T @ w_S, S_p_TS),
                                   rtol=0, atol=1e-12)                         # d/dt eq. 49
        np.testing.assert_allclose(out.twist[3:], R_S.T @ (w_T - w_S), rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.twist_part[:3],
                                   R_T.T @ (v_S - v_T) - np.cross(R_T.T @ w_T, T_p_ST),
                                   rtol=0, atol=1e-12)                         # eqs. 56-60
        np.testing.assert_allclose(out.twist_part[3:], R_T.T @ (w_S - w_T), rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.twist_first_term[:3], value("51"), rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.twist[3:], value("53"), rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.twist_part[3:], value("62"), rtol=0, atol=1e-12)
