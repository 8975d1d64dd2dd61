"""Seed 001 ("... two robots of the type 3TR-2R in cooperation movements"), eqs. 2-48.

Each test transcribes one printed equation from the OCR text
(``/work/shared/seeds/001_2ace79fb25d6541f.txt``) and asserts element by element that it
equals, symbolically, what the library derives through ``robot.symbolic(...)`` for the
built-in ``3tr`` (tool robot, eqs. 2-21) and ``2r`` (workpiece robot, eqs. 22-48). OCR
misreadings are corrected in place with a comment giving what the text shows; printing errors
(the derivation gives something else) are also shown *not* to match the library, numerically
at a generic state, and are listed in docs/errata.md. The cooperation equations (49-62) are in
test_paper_seed001_cooperation.py.

Conventions: "expressed in the mobile frame {i}" is R_i0^T times the {0} vector (the library's
``*_local``); accelerations are classical (second derivative of the origin's position).
Frames: 3TR {1}..{4} are ``frame=1..4``, {T} the tip; 2R {5}, {6} are the joints ``"q5"``,
``"q6"``, {S} the tip; {G} (the point (0, 0, d7) on link 6, oriented like {6}) is the tip of
a copy of the built-in 2r file whose tip is moved to G.
"""

from __future__ import annotations

import pytest
import sympy as sp
import yaml
from symbolic_equality import assert_equal_elementwise

from coop_kinematics import load_robot
from coop_kinematics.model.builtin import builtin_robot_path

# A generic state of both robots (no special angles), for showing printing errors.
_GENERIC_Q = {"q1": 0.11, "q2": -0.05, "q3": 0.2, "q4": 0.93, "q5": 0.41, "q6": -0.77}
_GENERIC_QD = {"qd1": 0.3, "qd2": -0.2, "qd3": 0.5, "qd4": -1.1, "qd5": 1.3, "qd6": -0.6}
_GENERIC_QDD = {"qdd1": -0.4, "qdd2": 0.8, "qdd3": 0.1, "qdd4": 0.6, "qdd5": 0.7, "qdd6": 1.9}


# --------------------------------------------------------------------------- helpers
def assert_differs_numerically(derived: sp.Expr, printed: sp.Expr, sym, robot, what: str) -> None:
    """A printing error: the printed entry is not the algorithm's, at a generic state."""
    values = {**_GENERIC_Q, **_GENERIC_QD, **_GENERIC_QDD}
    subs = {s: values[s.name] for s in (*sym.q, *sym.qd, *sym.qdd)}
    subs.update(sym.substitutions(robot))
    gap = float(sp.N(sp.sympify(derived - printed).subs(subs)))
    assert abs(gap) > 1e-3, f"{what}: the printed form unexpectedly agrees with the library"


def _col(*entries) -> sp.Matrix:
    return sp.Matrix(entries)


def _symbols(sym) -> type:
    """Shorthand namespace: q4, qd4, qdd4, s4 = sin(q4), c4 = cos(q4), lengths by name."""
    ns: dict[str, object] = {}
    for q, qd, qdd in zip(sym.q, sym.qd, sym.qdd, strict=True):
        k = q.name[1:]
        ns[f"q{k}"], ns[f"qd{k}"], ns[f"qdd{k}"] = q, qd, qdd
        ns[f"s{k}"], ns[f"c{k}"] = sp.sin(q), sp.cos(q)
    ns.update(sym.lengths)
    return type("Symbols", (), ns)


# --------------------------------------------------------------------------- 3TR fixtures
@pytest.fixture(scope="module")
def tool_robot():
    return load_robot("3tr")


@pytest.fixture(scope="module")
def tr(tool_robot):
    """3TR frames {1}..{4} (keys 1-4) and the tool {T} (key "T"), closed forms."""
    out: dict[object, object] = {i: tool_robot.symbolic(frame=i)
                                 for i in (1, 2, 3, 4)}
    out["T"] = tool_robot.symbolic()
    return out


@pytest.fixture(scope="module")
def t(tr):
    return _symbols(tr["T"])


# --------------------------------------------------------------------------- 3TR, eqs. 2-21
def test_seed001_eq2_frame1_velocities(tr, t):
    """Eq. (2): 1v_1 = 0v_1 = (0, qd1, 0); 1w_1 = 0w_1 = 0. (The first line of the display is
    OCR noise repeating "w_0 = 0"; the legible entries are these.)"""
    sym = tr[1]
    assert_equal_elementwise(sym.twist, _col(0, t.qd1, 0, 0, 0, 0), "0v_1, 0w_1")
    assert_equal_elementwise(sym.twist_local, _col(0, t.qd1, 0, 0, 0, 0), "1v_1, 1w_1")


def test_seed001_eq3_frame3_velocities(tr, t):
    """Eq. (3): 3v_3 = 0v_3 = (qd3, qd1, -qd2); the angular velocities (printed with a garbled
    index, "1w_l") are 0."""
    sym = tr[3]
    v = _col(t.qd3, t.qd1, -t.qd2, 0, 0, 0)
    assert_equal_elementwise(sym.twist, v, "0v_3, 0w_3")
    assert_equal_elementwise(sym.twist_local, v, "3v_3, 3w_3")


def test_seed001_eq4_tool_linear_velocity_local(tr, t):
    """Eq. (4): 4v_4 = Tv_T = (s4 qd1 + c4 qd3, c4 qd1 - s4 qd3, -qd2), in {T}."""
    printed = _col(t.s4 * t.qd1 + t.c4 * t.qd3, t.c4 * t.qd1 - t.s4 * t.qd3, -t.qd2)
    assert_equal_elementwise(sp.Matrix(tr[4].twist_local)[:3, 0], printed, "4v_4")
    assert_equal_elementwise(sp.Matrix(tr["T"].twist_local)[:3, 0], printed, "Tv_T")


def test_seed001_eq5_tool_linear_velocity_base(tr, t):
    """Eq. (5): 0v_4 = 0v_T = (qd3, qd1, -qd2)."""
    printed = _col(t.qd3, t.qd1, -t.qd2)
    assert_equal_elementwise(sp.Matrix(tr[4].twist)[:3, 0], printed, "0v_4")
    assert_equal_elementwise(sp.Matrix(tr["T"].twist)[:3, 0], printed, "0v_T")


def test_seed001_eq6_tool_angular_velocity_local(tr, t):
    """Eq. (6): 4w_4 = Tw_T = (0, 0, qd4)."""
    assert_equal_elementwise(sp.Matrix(tr["T"].twist_local)[3:, 0], _col(0, 0, t.qd4), "Tw_T")
    assert_equal_elementwise(sp.Matrix(tr[4].twist_local)[3:, 0], _col(0, 0, t.qd4), "4w_4")


def test_seed001_eq7_tool_angular_velocity_base(tr, t):
    """Eq. (7): 0w_4 = 0w_T = (0, 0, qd4)."""
    assert_equal_elementwise(sp.Matrix(tr["T"].twist)[3:, 0], _col(0, 0, t.qd4), "0w_T")
    assert_equal_elementwise(sp.Matrix(tr[4].twist)[3:, 0], _col(0, 0, t.qd4), "0w_4")


def test_seed001_eq8_jacobian_base(tr):
    """Eq. (8): 0J, as printed (6x4, constant)."""
    printed = sp.Matrix([
        [0, 0, 1, 0],
        [1, 0, 0, 0],
        [0, -1, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0, 1],
    ])
    assert_equal_elementwise(tr["T"].jacobian, printed, "0J")


def test_seed001_eq9_jacobian_local(tool_robot, tr, t):
    """Eq. (9): 4J = TJ, the Jacobian in {T}: its columns are R_T0^T times eq. 8's.

    Printed (5 rows): [s4 c4 1 | 0], [c4 -s4 0 | 0], [0 -1 0 | 0], [0 0 0 | 0], [0 0 0 | 1].
    Rows 3 and the last two are legible and correct (one zero row is lost). Rows 1-2 are
    garbled: they read [s4 c4 1 | 0] and [c4 -s4 0 | 0] where R^T gives [s4 0 c4 | 0] and
    [c4 0 -s4 | 0] (column 2 is (0, 0, -1)); the corrected matrix is asserted in full.
    """
    corrected = sp.Matrix([
        [t.s4, 0, t.c4, 0],   # printed "s4 c4 1 | 0"
        [t.c4, 0, -t.s4, 0],  # printed "c4 -s4 0 | 0"
        [0, -1, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 0, 0],         # this zero row is missing in the print
        [0, 0, 0, 1],
    ])
    sym = tr["T"]
    assert_equal_elementwise(sym.jacobian_local, corrected, "TJ")
    assert_equal_elementwise(tr[4].jacobian_local, corrected, "4J")
    J = sp.Matrix(sym.jacobian_local)
    assert_differs_numerically(J[0, 1], t.c4, sym, tool_robot, "TJ[1,2] as printed")
    assert_differs_numerically(J[1, 1], -t.s4, sym, tool_robot, "TJ[2,2] as printed")


def test_seed001_eq10_generalized_velocities_base(tr, t):
    """Eq. (10): 0X_dot = [(qd3 qd1 -qd2)^T; (0 0 qd4)^T] = 0J qd."""
    sym = tr["T"]
    printed = _col(t.qd3, t.qd1, -t.qd2, 0, 0, t.qd4)
    assert_equal_elementwise(sym.twist, printed, "0X_dot")
    assert_equal_elementwise(sp.Matrix(sym.jacobian) * sp.Matrix(sym.qd), printed, "0J qd")


def test_seed001_eq11_generalized_velocities_local(tr, t):
    """Eq. (11): 4X_dot = 4J qd = [4v_4 = Tv_T; 4w_4 = Tw_T] (eqs. 4 and 6)."""
    sym = tr["T"]
    expected = _col(t.s4 * t.qd1 + t.c4 * t.qd3, t.c4 * t.qd1 - t.s4 * t.qd3, -t.qd2, 0, 0, t.qd4)
    assert_equal_elementwise(sp.Matrix(sym.jacobian_local) * sp.Matrix(sym.qd), expected, "4J qd")
    assert_equal_elementwise(sym.twist_local, expected, "4X_dot")


def test_seed001_eq12_frame1_accelerations(tr, t):
    """Eq. (12): 1v_dot_1 = 0v_dot_1 = (0, qdd1, 0); 1w_dot_1 = 0w_dot_1 = 0."""
    sym = tr[1]
    assert_equal_elementwise(sym.accel, _col(0, t.qdd1, 0, 0, 0, 0), "0 accel of {1}")
    assert_equal_elementwise(sym.accel_local, _col(0, t.qdd1, 0, 0, 0, 0), "1 accel of {1}")


def test_seed001_eq17_tool_angular_acceleration_local(tr, t):
    """Eq. (17): 4w_dot_4 = Tw_dot_T = (0, 0, qdd4) (the printed component labels repeat
    "w_YT"; the values are legible)."""
    assert_equal_elementwise(sp.Matrix(tr["T"].accel_local)[3:, 0], _col(0, 0, t.qdd4), "Tw_dot")


def test_seed001_eq18_tool_angular_acceleration_base(tr, t):
    """Eq. (18): 0w_dot_4 = 0w_dot_T = (0, 0, qdd4)."""
    assert_equal_elementwise(sp.Matrix(tr["T"].accel)[3:, 0], _col(0, 0, t.qdd4), "0w_dot_T")
    assert_equal_elementwise(sp.Matrix(tr[4].accel)[3:, 0], _col(0, 0, t.qdd4), "0w_dot_4")


def test_seed001_eq19_jacobian_derivative_base(tr):
    """Eq. (19): d(0J)/dt = 0 (6x4; the print shows five zero rows: one is lost)."""
    assert_equal_elementwise(tr["T"].jacobian_dot, sp.zeros(6, 4), "d(0J)/dt")


def test_seed001_eq20_generalized_accelerations_base(tr, t):
    """Eq. (20): 0X_ddot = [(qdd3 qdd1 -qdd2)^T; (0 0 qdd4)^T]."""
    printed = _col(t.qdd3, t.qdd1, -t.qdd2, 0, 0, t.qdd4)
    assert_equal_elementwise(tr["T"].accel, printed, "0X_ddot")


def test_seed001_eq21_generalized_accelerations_local(tr, t):
    """Eq. (21): 4X_ddot = [(s4 qdd1 + c4 qdd3, c4 qdd1 - s4 qdd3, -qdd2)^T; (0 0 qdd4)^T]."""
    printed = _col(t.s4 * t.qdd1 + t.c4 * t.qdd3, t.c4 * t.qdd1 - t.s4 * t.qdd3, -t.qdd2,
                   0, 0, t.qdd4)
    assert_equal_elementwise(tr["T"].accel_local, printed, "TX_ddot")
    assert_equal_elementwise(tr[4].accel_local, printed, "4X_ddot")


# --------------------------------------------------------------------------- 2R fixtures
@pytest.fixture(scope="module")
def part_robot():
    return load_robot("2r")


@pytest.fixture(scope="module")
def robot_g(tmp_path_factory):
    """The built-in 2r file with its tip moved to G = (0, 0, d7) (eqs. 26-27, 38-39)."""
    data = yaml.safe_load(builtin_robot_path("2r").read_text())
    data["name"] = "2r_g"
    data["tip_frame"] = "G"
    data["tip"] = {"position": [0, 0, "d7"]}
    path = tmp_path_factory.mktemp("robots") / "2r_g.yaml"
    path.write_text(yaml.safe_dump(data))
    return load_robot(path)


@pytest.fixture(scope="module")
def wr(part_robot, robot_g):
    """2R frames {5}, {6} (keys 5, 6), the part {S} and the point/frame {G}."""
    return {
        5: part_robot.symbolic(frame="q5"),
        6: part_robot.symbolic(frame="q6"),
        "S": part_robot.symbolic(),
        "G": robot_g.symbolic(),
    }


@pytest.fixture(scope="module")
def w(wr):
    return _symbols(wr["S"])


@pytest.fixture(scope="module")
def uwh(w):
    """The recurring groups: u = a8 c6 + b8 s6, m = a8 s6 - b8 c6, h = d7 + d8."""
    return (w.a8 * w.c6 + w.b8 * w.s6, w.a8 * w.s6 - w.b8 * w.c6, w.d7 + w.d8)


# --------------------------------------------------------------------------- 2R, eqs. 22-48
def test_seed001_eq22_frame5_velocities(wr, w):
    """Eq. (22): 5v_5 = 0v_5 = 0; 5w_5 = 0w_5 = (0, qd5, 0)."""
    expected = _col(0, 0, 0, 0, w.qd5, 0)
    assert_equal_elementwise(wr[5].twist, expected, "0v_5, 0w_5")
    assert_equal_elementwise(wr[5].twist_local, expected, "5v_5, 5w_5")


def test_seed001_eq23_frame6_linear_velocity(wr):
    """Eq. (23): 6v_6 = 0v_6 = 0 (frame {6}'s origin is the fixed base origin)."""
    assert_equal_elementwise(sp.Matrix(wr[6].twist)[:3, 0], sp.zeros(3, 1), "0v_6")
    assert_equal_elementwise(sp.Matrix(wr[6].twist_local)[:3, 0], sp.zeros(3, 1), "6v_6")


def test_seed001_eq24_angular_velocity_frames_6_G_S_local(wr, w):
    """Display after (23), unnumbered in the OCR (eqs. 24-25): 6w_6 = Gw_G = Sw_S =
    (qd5 s6, qd5 c6, qd6). The print shows "qd5 s" and "qd5 c": the argument q6 is lost.
    The base-frame form that follows is garbled (only its last entry, qd6, is legible; it
    is not asserted).
    """
    expected = _col(w.qd5 * w.s6, w.qd5 * w.c6, w.qd6)  # printed "qd5 . s", "qd5 . c"
    for key in (6, "G", "S"):
        assert_equal_elementwise(sp.Matrix(wr[key].twist_local)[3:, 0], expected, f"{key}w")


def test_seed001_eq26_G_linear_velocity_local(wr, w):
    """Eq. (26): Gv_G = (d7 qd5 c6, -d7 qd5 s6, 0), in {G}."""
    printed = _col(w.d7 * w.qd5 * w.c6, -w.d7 * w.qd5 * w.s6, 0)
    assert_equal_elementwise(sp.Matrix(wr["G"].twist_local)[:3, 0], printed, "Gv_G")


def test_seed001_eq27_G_linear_velocity_base(wr, w):
    """Eq. (27): 0v_G = p_dot_G = (d7 qd5 c5, 0, -d7 qd5 s5)."""
    printed = _col(w.d7 * w.qd5 * w.c5, 0, -w.d7 * w.qd5 * w.s5)
    G = wr["G"]
    assert_equal_elementwise(sp.Matrix(G.twist)[:3, 0], printed, "0v_G")
    p_dot = sp.Matrix(G.pose)[:3, 3].jacobian(sp.Matrix(G.q)) * sp.Matrix(G.qd)
    assert_equal_elementwise(p_dot, printed, "d p_G / dt")


def test_seed001_eq28_S_linear_velocity_local(wr, w):
    """Eq. (28): Sv_S = (b8 qd6 + (d7 + d8) qd5 c6, a8 qd6 - (d7 + d8) qd5 s6,
    -qd5 (a8 c6 + b8 s6)). The print is cut at the right edge: rows 1-2 end at "qd" and
    row 3 at "b8 ."; the completions (q5 c6, q5 s6, s6) are the only ones consistent with
    eq. 29 rotated into {S} and with eq. 40's terms.
    """
    printed = _col(w.b8 * w.qd6 + (w.d7 + w.d8) * w.qd5 * w.c6,   # cut after "qd"
                   w.a8 * w.qd6 - (w.d7 + w.d8) * w.qd5 * w.s6,   # cut after "qd"
                   -w.qd5 * (w.a8 * w.c6 + w.b8 * w.s6))           # cut after "b8 ."
    assert_equal_elementwise(sp.Matrix(wr["S"].twist_local)[:3, 0], printed, "Sv_S")


def test_seed001_eq29_S_linear_velocity_base(part_robot, wr, w, uwh):
    """Eq. (29): 0v_S. OCR misreadings corrected: "a_7" -> d7, "b_3" -> b8 (row 1).
    Row 1's last factor prints cq6 where the derivation gives cq5 (eq. 32, the same vector,
    prints cq5)."""
    u, m, h = uwh
    printed = _col(
        h * w.qd5 * w.c5 - u * w.qd5 * w.s5 + (-w.a8 * w.s6 + w.b8 * w.c6) * w.qd6 * w.c5,
        u * w.qd6,
        -h * w.qd5 * w.s5 - u * w.qd5 * w.c5 + m * w.qd6 * w.s5,
    )  # row 1 ends "qd6 . cq6" in the print
    sym = wr["S"]
    v = sp.Matrix(sym.twist)[:3, 0]
    assert_equal_elementwise(v, printed, "0v_S")
    as_printed = h * w.qd5 * w.c5 - u * w.qd5 * w.s5 + (-w.a8 * w.s6 + w.b8 * w.c6) * w.qd6 * w.c6
    assert_differs_numerically(v[0], as_printed, sym, part_robot, "0v_S row 1 as printed")


def test_seed001_eq30_jacobian_base(wr, w, uwh):
    """Eq. (30): 0J with chi_1 = -(a8 c6 + b8 s6) s5 + (d7 + d8) c5 and
    chi_2 = -(a8 c6 + b8 s6) c5 - (d7 + d8) s5, as printed."""
    u, m, h = uwh
    chi1 = -u * w.s5 + h * w.c5
    chi2 = -u * w.c5 - h * w.s5
    printed = sp.Matrix([
        [chi1, (-w.a8 * w.s6 + w.b8 * w.c6) * w.c5],
        [0, u],
        [chi2, m * w.s5],
        [0, w.s5],
        [1, 0],
        [0, w.c5],
    ])
    assert_equal_elementwise(wr["S"].jacobian, printed, "0J")


def test_seed001_eq31_jacobian_local_rows_1_3(wr, w, uwh):
    """Eq. (31): the Jacobian in {S} (printed "6J"; {S} and {6} have the same axes). Rows 1-3
    are legible as "(d7 + d8) c6 | b8", "-(d7 + d8) s6 | a8", "-a8 c6 - b8 s6 | 0". Rows 4-6
    are garbled (they print "-cq6 + 0", "0", "1"); the algorithm gives [s6 0], [c6 0], [0 1],
    asserted separately as the angular velocity of eq. 24 split by joint."""
    u, _, h = uwh
    printed = sp.Matrix([
        [h * w.c6, w.b8],
        [-h * w.s6, w.a8],
        [-u, 0],
    ])
    J = sp.Matrix(wr["S"].jacobian_local)
    assert_equal_elementwise(J[:3, :], printed, "SJ rows 1-3")
    assert_equal_elementwise(J[3:, :], sp.Matrix([[w.s6, 0], [w.c6, 0], [0, 1]]), "SJ rows 4-6")


def test_seed001_eq32_generalized_velocities_base(wr, w, uwh):
    """Eq. (32): 0X_dot = 0J qd, linear rows as printed. OCR misreadings in row 3:
    "a_0" -> a8, "cq_c" -> cq6, "b_0" -> b8. The angular rows are garbled."""
    u, m, h = uwh
    printed = _col(
        h * w.qd5 * w.c5 - u * w.qd5 * w.s5 + (-w.a8 * w.s6 + w.b8 * w.c6) * w.qd6 * w.c5,
        u * w.qd6,
        -h * w.qd5 * w.s5 - u * w.qd5 * w.c5 + m * w.qd6 * w.s5,
    )
    sym = wr["S"]
    jqd = sp.Matrix(sym.jacobian) * sp.Matrix(sym.qd)
    assert_equal_elementwise(jqd[:3, 0], printed, "0J qd")
    assert_equal_elementwise(sp.Matrix(sym.twist)[:3, 0], printed, "0X_dot")


def test_seed001_eq35_frame6_linear_acceleration(wr):
    """Eq. (35): 6v_dot_6 = 0v_dot_6 = 0."""
    assert_equal_elementwise(sp.Matrix(wr[6].accel)[:3, 0], sp.zeros(3, 1), "0 a_6")
    assert_equal_elementwise(sp.Matrix(wr[6].accel_local)[:3, 0], sp.zeros(3, 1), "6 a_6")


def test_seed001_eq36_angular_acceleration_local(wr, w):
    """Eq. (36) (= eq. 48): 6w_dot_6 = Gw_dot_G = Sw_dot_S =
    (qdd5 s6 + qd5 qd6 c6, qdd5 c6 - qd5 qd6 s6, qdd6). "Expressed in {S}" = R_S0^T times
    d(0w)/dt, which here equals d(Sw_S)/dt since d(R^T)/dt 0w = -R^T (0w x 0w) = 0."""
    printed = _col(w.qdd5 * w.s6 + w.qd5 * w.qd6 * w.c6,
                   w.qdd5 * w.c6 - w.qd5 * w.qd6 * w.s6,
                   w.qdd6)
    for key in (6, "G", "S"):
        assert_equal_elementwise(sp.Matrix(wr[key].accel_local)[3:, 0], printed, f"{key}w_dot")


def test_seed001_eq37_angular_acceleration_base(wr, w):
    """Eq. (37): 0w_dot_6 = (qdd6 s5 + qd5 qd6 c5, qdd5, qdd6 c5 - qd5 qd6 s5)."""
    printed = _col(w.qdd6 * w.s5 + w.qd5 * w.qd6 * w.c5,
                   w.qdd5,
                   w.qdd6 * w.c5 - w.qd5 * w.qd6 * w.s5)
    for key in (6, "S"):
        assert_equal_elementwise(sp.Matrix(wr[key].accel)[3:, 0], printed, f"0w_dot of {key}")


def test_seed001_eq38_G_linear_acceleration_local(wr, w):
    """Eq. (38): Gv_dot_G = (d7 qdd5 c6, -d7 qdd5 s6, -d7 qd5^2), in {G}."""
    printed = _col(w.d7 * w.qdd5 * w.c6, -w.d7 * w.qdd5 * w.s6, -w.d7 * w.qd5**2)
    assert_equal_elementwise(sp.Matrix(wr["G"].accel_local)[:3, 0], printed, "Gv_dot_G")


def test_seed001_eq39_G_linear_acceleration_base(wr, w):
    """Eq. (39): 0v_dot_G = (-d7 (qd5^2 s5 - qdd5 c5), 0, -d7 (qd5^2 c5 + qdd5 s5))."""
    printed = _col(-w.d7 * (w.qd5**2 * w.s5 - w.qdd5 * w.c5),
                   0,
                   -w.d7 * (w.qd5**2 * w.c5 + w.qdd5 * w.s5))
    assert_equal_elementwise(sp.Matrix(wr["G"].accel)[:3, 0], printed, "0v_dot_G")


def test_seed001_eq40_S_linear_acceleration_local(part_robot, wr, w, uwh):
    """Eq. (40): Sv_dot_S. OCR misreadings: "b_R" -> b8, "d_R" -> d8, "a_B" -> a8.
    Printing error in row 3: "2 qd5^2 qd6^2 (a8 s6 - b8 c6)" where the derivation gives
    2 qd5 qd6 (a8 s6 - b8 c6) (dimension check: every other term has two rates)."""
    u, m, h = uwh
    printed = _col(
        w.b8 * w.qdd6 + h * w.qdd5 * w.c6 - w.qd5**2 * w.c6 * u - w.qd6**2 * w.a8,
        w.a8 * w.qdd6 - h * w.qdd5 * w.s6 + w.qd5**2 * w.s6 * u + w.qd6**2 * w.b8,
        -w.qdd5 * u + 2 * w.qd5 * w.qd6 * m - w.qd5**2 * h,  # printed "2 qd5^2 qd6^2"
    )
    sym = wr["S"]
    a = sp.Matrix(sym.accel_local)[:3, 0]
    assert_equal_elementwise(a, printed, "Sv_dot_S")
    as_printed = -w.qdd5 * u + 2 * w.qd5**2 * w.qd6**2 * m - w.qd5**2 * h
    assert_differs_numerically(a[2], as_printed, sym, part_robot, "Sv_dot_S row 3 as printed")


def test_seed001_eq41_S_linear_acceleration_base(part_robot, wr, w, uwh):
    """Eq. (41): 0v_dot_S. OCR misreadings: "d_7 + a_8" -> d7 + d8 (row 1), "a_6", "b_6" ->
    a8, b8 (row 2). Two printing errors (docs/errata.md):
    row 2 ends "... qd5^2" where d/dt (u qd6) = u qdd6 - m qd6^2 gives qd6^2;
    row 3 begins "-(d7 + d8) (qdd5 s5 - qd5^2 c5)" where d/dt (-(d7 + d8) qd5 s5) gives
    -(d7 + d8) (qdd5 s5 + qd5^2 c5)."""
    u, m, h = uwh
    printed = _col(
        h * (w.qdd5 * w.c5 - w.qd5**2 * w.s5)
        + m * (2 * w.qd5 * w.qd6 * w.s5 - w.qdd6 * w.c5)
        - u * ((w.qd5**2 + w.qd6**2) * w.c5 + w.qdd5 * w.s5),
        u * w.qdd6 - m * w.qd6**2,  # printed "... qd5^2"
        -h * (w.qdd5 * w.s5 + w.qd5**2 * w.c5)  # printed "(qdd5 s5 - qd5^2 c5)"
        + m * (2 * w.qd5 * w.qd6 * w.c5 + w.qdd6 * w.s5)
        + u * ((w.qd5**2 + w.qd6**2) * w.s5 - w.qdd5 * w.c5),
    )
    sym = wr["S"]
    a = sp.Matrix(sym.accel)[:3, 0]
    assert_equal_elementwise(a, printed, "0v_dot_S")
    row2_printed = u * w.qdd6 - m * w.qd5**2
    row3_printed = (-h * (w.qdd5 * w.s5 - w.qd5**2 * w.c5)
                    + m * (2 * w.qd5 * w.qd6 * w.c5 + w.qdd6 * w.s5)
                    + u * ((w.qd5**2 + w.qd6**2) * w.s5 - w.qdd5 * w.c5))
    assert_differs_numerically(a[1], row2_printed, sym, part_robot, "0v_dot_S row 2 as printed")
    assert_differs_numerically(a[2], row3_printed, sym, part_robot, "0v_dot_S row 3 as printed")


def test_seed001_eq45_angular_rows_are_base_frame(part_robot, wr, w):
    """Eq. (45) labels its vector "[Sv_dot_S; 6w_dot_6 = Sw_dot_S]" but prints
    (qdd6 s5 + qd5 qd6 c5, qdd5, qdd6 c5 - qd5 qd6 s5): that is 0w_dot (eq. 37), in {0},
    not Sw_dot_S (eq. 36/48). The values are asserted against the base-frame result."""
    printed = _col(w.qdd6 * w.s5 + w.qd5 * w.qd6 * w.c5,
                   w.qdd5,
                   w.qdd6 * w.c5 - w.qd5 * w.qd6 * w.s5)
    sym = wr["S"]
    assert_equal_elementwise(sp.Matrix(sym.accel)[3:, 0], printed, "0w_dot_S")
    local = sp.Matrix(sym.accel_local)[3:, 0]
    assert_differs_numerically(local[1], printed[1], sym, part_robot, "Sw_dot_S vs eq. 45")


def _time_derivative(m: sp.Matrix, sym) -> sp.Matrix:
    """d/dt of an expression in q, qd along the motion (chain rule: q' = qd, qd' = qdd)."""
    m = sp.Matrix(m)
    out = sp.zeros(*m.shape)
    for q, qd, qdd in zip(sym.q, sym.qd, sym.qdd, strict=True):
        out += m.diff(q) * qd + m.diff(qd) * qdd
    return out


def test_seed001_eq46_accelerations_from_jacobian_and_derivative(wr, tr):
    """Eq. (46): X_ddot = [J  J_dot] [qdd; qd] (base frame {0}), for {S} and {T}.

    Everything here comes from differentiating the library's pose, not from its Jacobian,
    twist or acceleration: J = [d p/dq; d omega/d qd] with omega read from dR/dt R^T,
    J_dot = d/dt J, and X_ddot = (d^2 p/dt^2, d omega/dt). For these eq. 46 is the chain rule
    (an identity, so not asserted); what is asserted is that the library's ``jacobian``,
    ``jacobian_dot`` and ``accel`` are them, so its accel is [J Jdot][qdd; qd].
    """
    for sym in (wr["S"], tr["T"]):
        q, qd = sp.Matrix(sym.q), sp.Matrix(sym.qd)
        pose = sp.Matrix(sym.pose)
        position, rotation = pose[:3, 3], pose[:3, :3]
        omega_skew = _time_derivative(rotation, sym) * rotation.T
        omega = sp.Matrix([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
        jacobian = position.jacobian(q).col_join(omega.jacobian(qd))
        jacobian_dot = _time_derivative(jacobian, sym)
        x_ddot = _time_derivative(_time_derivative(position, sym), sym).col_join(
            _time_derivative(omega, sym))
        name = sym.frame_name
        assert_equal_elementwise(sym.jacobian, jacobian, f"J of {name}")
        assert_equal_elementwise(sym.jacobian_dot, jacobian_dot, f"J_dot of {name}")
        assert_equal_elementwise(sym.accel, x_ddot, f"X_ddot of {name}")


def test_seed001_eq48_angular_acceleration_frame6_local(wr, w):
    """Eq. (48): 6w_dot_6 = (qdd5 s6 + qd5 qd6 c6, qdd5 c6 - qd5 qd6 s6, qdd6) (= eq. 36)."""
    printed = _col(w.qdd5 * w.s6 + w.qd5 * w.qd6 * w.c6,
                   w.qdd5 * w.c6 - w.qd5 * w.qd6 * w.s6,
                   w.qdd6)
    assert_equal_elementwise(sp.Matrix(wr[6].accel_local)[3:, 0], printed, "6w_dot_6")
