"""Seed 000 ("The kinematic model of 3R robot based on function exponentials"), eq. by eq.

Each test transcribes one printed equation from the OCR text
(``/work/shared/seeds/000_34876c2e1c69c125.txt``) and asserts that it equals, symbolically
and element by element, what the library derives for the built-in ``3r`` robot through
``robot.symbolic(...)``. Where the print is wrong the transcription carries the correction,
with a comment saying what is printed, and a second assertion shows that the printed form is
*not* what the algorithm gives (numerically, at a fixed generic state) — see docs/errata.md.

Numbering: the paper numbers some equations twice. Section 2 uses (29)-(31) for the
angular/linear velocities of the frames; section 3 reuses (29)-(33) for the first two links'
matrices. Test names say which one is meant.

The per-joint exponentials are checked without the library's own frame poses: each printed
``exp(A_k q_k)`` must solve ``dE/dq_k = A_k E`` with ``E = I`` at ``q_k = 0`` (which defines
the matrix exponential), with the printed ``A_k``, which in turn must be eq. 3 of the
printed Table 1 (``A_k = [[{k_k x}, v_k], [0, 0]]``, ``v_k = p_k x k_k``, eq. 2). The
library enters only through its frame poses, which must equal the products of those
exponentials with the zero-configuration poses (eq. 11).
"""

from __future__ import annotations

import pytest
import sympy as sp
from symbolic_equality import assert_equal_elementwise

from coop_kinematics import load_robot

# A generic state (no special angles) at which printed-but-wrong forms are shown to differ.
_GENERIC = (0.37, -1.21, 0.83)
_GENERIC_RATES = (0.9, -0.4, 1.3)
_GENERIC_LENGTHS = {"l0": 0.45, "l1": 0.15, "l2": 0.6, "l3": 0.25}


# --------------------------------------------------------------------------- helpers
def _numeric(expr: sp.Expr, sym, q=_GENERIC, qd=_GENERIC_RATES) -> float:
    subs = {s: v for s, v in zip(sym.q, q, strict=True)}
    subs.update({s: v for s, v in zip(sym.qd, qd, strict=True)})
    subs.update({sym.lengths[k]: v for k, v in _GENERIC_LENGTHS.items()})
    return float(sp.N(sp.sympify(expr).subs(subs)))


def assert_differs_numerically(derived: sp.Expr, printed: sp.Expr, sym, what: str) -> None:
    """The printed (uncorrected) entry is not what the algorithm gives, at a generic state."""
    gap = _numeric(derived - printed, sym)
    assert abs(gap) > 1e-3, f"{what}: the printed form unexpectedly agrees with the library"


def _rigid_inverse(T: sp.Matrix) -> sp.Matrix:
    R, p = T[:3, :3], T[:3, 3]
    return (R.T).row_join(-R.T * p).col_join(sp.Matrix([[0, 0, 0, 1]]))


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def robot():
    return load_robot("3r")


@pytest.fixture(scope="module")
def frames(robot):
    """Symbolic kinematics (the library's default, simplified closed forms) of frames {1},
    {2}, {3} and the tool {4} (key 4)."""
    out = {i: robot.symbolic(frame=i) for i in (1, 2, 3)}
    out[4] = robot.symbolic()
    return out


@pytest.fixture(scope="module")
def s(frames):
    """Shorthand symbols: s.q1, s.qd1, s.l0, s.c1 = cos(q1), s.s1 = sin(q1), ..."""
    sym = frames[4]
    ns = {}
    for k, (q, qd, qdd) in enumerate(zip(sym.q, sym.qd, sym.qdd, strict=True), start=1):
        ns[f"q{k}"], ns[f"qd{k}"], ns[f"qdd{k}"] = q, qd, qdd
        ns[f"s{k}"], ns[f"c{k}"] = sp.sin(q), sp.cos(q)
    ns.update(sym.lengths)
    return type("Symbols", (), ns)


@pytest.fixture(scope="module")
def printed_a(s):
    """A_1 (printed with tag (33) in the display numbered (29)), A_2 (eq. 30), A_3 (eq. 33)."""
    return [
        sp.Matrix([[0, 0, 1, -s.l0], [0, 0, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 0]]),
        sp.Matrix([[0, 0, 0, 0], [0, 0, -1, s.l0], [0, 1, 0, 0], [0, 0, 0, 0]]),
        sp.Matrix([[0, -1, 0, s.l2], [1, 0, 0, -s.l1], [0, 0, 0, 0], [0, 0, 0, 0]]),
    ]


@pytest.fixture(scope="module")
def printed_exponentials(s):
    """e^{A1 q1} (display (29)), e^{A2 q2} (eq. 32), e^{A3 q3} (eq. 36, its last row printed
    [0 0 0 0], corrected to [0 0 0 1])."""
    return [
        sp.Matrix([[s.c1, 0, s.s1, -s.l0 * s.s1], [0, 1, 0, 0],
                   [-s.s1, 0, s.c1, -s.l0 * s.c1 + s.l0], [0, 0, 0, 1]]),
        sp.Matrix([[1, 0, 0, 0], [0, s.c2, -s.s2, s.l0 * s.s2],
                   [0, s.s2, s.c2, s.l0 - s.l0 * s.c2], [0, 0, 0, 1]]),
        sp.Matrix([[s.c3, -s.s3, 0, s.l2 * s.s3 + s.l1 * (1 - s.c3)],
                   [s.s3, s.c3, 0, -s.l1 * s.s3 + s.l2 * (1 - s.c3)],
                   [0, 0, 1, 0], [0, 0, 0, 1]]),  # last row printed "0 0 0 0"
    ]


def assert_is_exponential(E: sp.Matrix, A: sp.Matrix, q: sp.Symbol, what: str) -> None:
    """E = exp(A q): the unique solution of dE/dq = A E with E(0) = I."""
    assert_equal_elementwise(sp.diff(E, q), A * E, f"d/dq {what} = A {what}")
    assert_equal_elementwise(E.subs(q, 0), sp.eye(4), f"{what} at q = 0")


def assert_frame_is_product(frames, exponentials, k: int, what: str) -> None:
    """Eq. (11): the library's pose of frame {k} = exp(A_1 q_1) ... exp(A_k q_k) T_k0^(0)."""
    zero = {q: 0 for q in frames[4].q}
    T = sp.Matrix(frames[k].pose)
    product = sp.eye(4)
    for E in exponentials[:k]:
        product = product * E
    assert_equal_elementwise(product * T.subs(zero), T, what)


# --------------------------------------------------------------------------- Table 1
def test_seed000_table1_nominal_geometry(robot, frames, printed_a, s):
    """Table 1: p_i^(0) (frame origins at q = 0), k_i^(0) and v_i = {p_i x} k_i (eq. 2), and
    A_i of eq. 3 built from them is the printed A_i (eqs. 30, 33).

    Row 4 (the tool) prints p_z as "l_2 +" (cut off); eq. 38 at q = 0 requires l0 + l3.
    Row 4 prints k = (1 0 0): the tool is not a joint and has no axis; its orientation is
    the one eq. 37 needs (tested there).
    """
    zero = {q: 0 for q in frames[4].q}
    printed_points = {
        1: sp.Matrix([0, 0, s.l0]),
        2: sp.Matrix([s.l1, 0, s.l0]),
        3: sp.Matrix([s.l1, s.l2, s.l0]),
        4: sp.Matrix([s.l1, s.l2, s.l0 + s.l3]),  # printed "l1 l2 l2+" (truncated)
    }
    for i, p in printed_points.items():
        assert_equal_elementwise(sp.Matrix(frames[i].pose)[:3, 3].subs(zero), p, f"p_{i}^(0)")
    printed_k = [sp.Matrix([0, 1, 0]), sp.Matrix([1, 0, 0]), sp.Matrix([0, 0, 1])]
    printed_v = [sp.Matrix([-s.l0, 0, 0]), sp.Matrix([0, s.l0, 0]), sp.Matrix([s.l2, -s.l1, 0])]
    for i in range(3):
        k, v, p = printed_k[i], printed_v[i], printed_points[i + 1]
        assert_equal_elementwise(sp.Matrix(robot.axes[i].tolist()), k, f"k_{i + 1}^(0)")
        assert_equal_elementwise(p.cross(k), v, f"v_{i + 1} = p_{i + 1} x k_{i + 1} (eq. 2)")
        skew = sp.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        a = skew.row_join(v).col_join(sp.zeros(1, 4))  # eq. 3 with Delta_i = 1
        assert_equal_elementwise(a, printed_a[i], f"A_{i + 1} (eq. 3) vs printed")
    assert robot.joint_types == ("R", "R", "R")


# --------------------------------------------------------------------------- section 2.2
def test_seed000_eq29_angular_velocities_base(frames, s):
    """Sec. 2.2, eq. (29): 0w_i = sum_j R_1..R_(j-1) k_j qd_j, frames {1}..{4}, as printed."""
    printed = {
        1: sp.Matrix([0, s.qd1, 0]),
        2: sp.Matrix([s.qd2 * s.c1, s.qd1, -s.qd2 * s.s1]),
        3: sp.Matrix([
            s.qd2 * s.c1 + s.qd3 * s.c2 * s.s1,
            s.qd1 * s.c2**2 + s.qd1 * s.s2**2 - s.qd3 * s.s2,
            s.qd3 * s.c1 * s.c2 - s.qd2 * s.s1,
        ]),
        4: sp.Matrix([
            s.qd2 * s.c1 + s.qd3 * s.c2 * s.s1,
            s.qd1 - s.qd3 * s.s2,
            s.qd3 * s.c1 * s.c2 - s.qd2 * s.s1,
        ]),
    }
    for i, w in printed.items():
        assert_equal_elementwise(sp.Matrix(frames[i].twist)[3:, 0], w, f"0w_{i}")


def test_seed000_eq31_linear_velocities_local(frames, s):
    """Sec. 2.2, eq. (31): linear velocities of the frames' origins in the mobile frames {i}.

    Legible and correct: v_1^1 (all rows); v_2^2 rows 2-3; third rows of v_3^3 and v_4^4.
    v_2^2 row 1 prints qd2 where the algorithm gives 0 (erratum, asserted below); v_3^3's
    printed first line "-sin(q3)(qd2 + l2 qd1 sin q2) - l1 qd1 cos(q3) sin(q2)" is its row 2
    with a spurious "-sin(q3) qd2" (the same stray qd2 carried into frame {3}); v_3^3 row 1
    is missing; v_4^4 rows 1-2 use an undefined sigma_1 (illegible).
    """
    v = {i: sp.Matrix(frames[i].twist_local)[:3, 0] for i in (1, 2, 3, 4)}
    assert_equal_elementwise(v[1], sp.Matrix([0, 0, 0]), "v_1^1")
    assert_equal_elementwise(v[2], sp.Matrix([0, -s.l1 * s.qd1 * s.s2, -s.l1 * s.qd1 * s.c2]),
                             "v_2^2")  # row 1 printed "qd2", corrected to 0
    third = s.l2 * s.qd2 - s.l1 * s.qd1 * s.c2
    assert_equal_elementwise(v[3], sp.Matrix([0, 0, third]), "v_3^3", entries=[(2, 0)])
    assert_equal_elementwise(v[4], sp.Matrix([0, 0, third]), "v_4^4", entries=[(2, 0)])
    # row 2 of v_3^3 without the stray term
    row2 = -s.l2 * s.qd1 * s.s2 * s.s3 - s.l1 * s.qd1 * s.c3 * s.s2
    assert_equal_elementwise(v[3], sp.Matrix([0, row2, 0]), "v_3^3", entries=[(1, 0)])
    # errata: the printed forms are not the algorithm's
    sym = frames[4]
    assert_differs_numerically(v[2][0], s.qd2, sym, "v_2^2 row 1 as printed")
    printed_row2 = -s.s3 * (s.qd2 + s.l2 * s.qd1 * s.s2) - s.l1 * s.qd1 * s.c3 * s.s2
    assert_differs_numerically(v[3][1], printed_row2, sym, "v_3^3 row 2 as printed")


# --------------------------------------------------------------------------- section 3.1
def test_seed000_eq29_exp_A1(frames, printed_a, printed_exponentials, s):
    """Sec. 3.1, first link, display numbered (29): e^{k1 x q1}, b_1 and e^{A1 q1} as printed;
    e^{A1 q1} is exp(A_1 q_1) and gives the library's frame {1}."""
    printed_rot = sp.Matrix([[s.c1, 0, s.s1], [0, 1, 0], [-s.s1, 0, s.c1]])
    printed_b = sp.Matrix([-s.l0 * s.s1, 0, -s.l0 * s.c1 + s.l0])
    E = printed_exponentials[0]
    assert_equal_elementwise(E[:3, :3], printed_rot, "e^{k1 x q1}")
    assert_equal_elementwise(E[:3, 3], printed_b, "b_1")
    assert_is_exponential(E, printed_a[0], s.q1, "e^{A1 q1}")
    assert_frame_is_product(frames, printed_exponentials, 1, "T_10 = e^{A1 q1} T_10^(0)")


def _model_twist_matrix(robot, frames, i: int) -> sp.Matrix:
    """A_i of eq. 3 from the model's own row of nominal geometry (data, not the sweep):
    [[{k_i x}, v_i], [0, 0]] with v_i = p_i x k_i (eq. 2)."""
    lengths = frames[4].lengths
    joint = robot.joints[i]
    k = sp.Matrix([e.to_sympy(lengths) for e in joint.axis])
    p = sp.Matrix([e.to_sympy(lengths) for e in joint.point])
    skew = sp.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return skew.row_join(p.cross(k)).col_join(sp.zeros(1, 4))


def test_seed000_eq33_A1(robot, frames, printed_a):
    """Sec. 3.1, A_1 (printed with tag (33) inside the display numbered (29)): as printed,
    from the model's joint 1 by eqs. 2-3."""
    assert_equal_elementwise(_model_twist_matrix(robot, frames, 0), printed_a[0], "A_1")


def test_seed000_eq30_A2(robot, frames, printed_a):
    """Sec. 3.1, eq. (30): A_2 as printed, from the model's joint 2 by eqs. 2-3."""
    assert_equal_elementwise(_model_twist_matrix(robot, frames, 1), printed_a[1], "A_2")


def test_seed000_eq33_A3(robot, frames, printed_a):
    """Sec. 3.1, eq. (33): A_3 as printed, from the model's joint 3 by eqs. 2-3."""
    assert_equal_elementwise(_model_twist_matrix(robot, frames, 2), printed_a[2], "A_3")


def test_seed000_eq31_rotation2_b2(printed_exponentials, s):
    """Sec. 3.1, eq. (31): e^{k2 x q2} (printed "-sin_2" = -sin q2) and b_2, as printed: the
    blocks of e^{A2 q2} (eq. 32)."""
    E = printed_exponentials[1]
    printed_rot = sp.Matrix([[1, 0, 0], [0, s.c2, -s.s2], [0, s.s2, s.c2]])
    printed_b = sp.Matrix([0, s.l0 * s.s2, s.l0 - s.l0 * s.c2])
    assert_equal_elementwise(E[:3, :3], printed_rot, "e^{k2 x q2}")
    assert_equal_elementwise(E[:3, 3], printed_b, "b_2")


def test_seed000_eq32_exp_A2(frames, printed_a, printed_exponentials, s):
    """Sec. 3.1, eq. (32): e^{A2 q2} as printed is exp(A_2 q_2); with e^{A1 q1} it gives the
    library's frame {2}."""
    assert_is_exponential(printed_exponentials[1], printed_a[1], s.q2, "e^{A2 q2}")
    assert_frame_is_product(frames, printed_exponentials, 2, "T_20 = e^{A1 q1} e^{A2 q2} T_20^(0)")


def test_seed000_eq34_rotation3(printed_exponentials, s):
    """Eq. (34): e^{k3 x q3} (printed "cos_q3", "-sin_3") as printed: the block of eq. 36."""
    printed = sp.Matrix([[s.c3, -s.s3, 0], [s.s3, s.c3, 0], [0, 0, 1]])
    assert_equal_elementwise(printed_exponentials[2][:3, :3], printed, "e^{k3 x q3}")


def test_seed000_eq35_b3(printed_exponentials, s):
    """Eq. (35): b_3 as printed: the translation of eq. 36, and b = (I - e^{k3 x q3}) p_3
    for a rotation joint (eq. 5 with Delta = 1, p_3 = (l1, l2, l0) from Table 1)."""
    printed = sp.Matrix([
        s.l2 * s.s3 + s.l1 * (1 - s.c3),
        -s.l1 * s.s3 + s.l2 * (1 - s.c3),
        0,
    ])
    E = printed_exponentials[2]
    assert_equal_elementwise(E[:3, 3], printed, "b_3")
    p3 = sp.Matrix([s.l1, s.l2, s.l0])
    assert_equal_elementwise((sp.eye(3) - E[:3, :3]) * p3, printed, "(I - R_3) p_3")


def test_seed000_eq36_exp_A3(frames, printed_a, printed_exponentials, s):
    """Eq. (36): e^{A3 q3}; the last row prints [0 0 0 0], corrected to [0 0 0 1]: with that
    row it is exp(A_3 q_3) and the three exponentials give the library's frame {3}."""
    E = printed_exponentials[2]
    assert_is_exponential(E, printed_a[2], s.q3, "e^{A3 q3}")
    assert_frame_is_product(frames, printed_exponentials, 3, "T_30 = e^{A1 q1} ... T_30^(0)")


def test_seed000_eq37_tool_orientation(frames, s):
    """Eq. (37): R_40 of T_40 = prod exp(A_i q_i) T_40^(0), the 3x3 block as printed.

    Holds because the built-in tool frame is turned +90 deg about z0 at q = 0
    (R_40 = Ry(q1) Rx(q2) Rz(q3) Rz(pi/2)); the bottom row [0 0 0 1] is printed too.
    """
    printed = sp.Matrix([
        [s.c3 * s.s1 * s.s2 - s.c1 * s.s3, -s.s1 * s.s2 * s.s3 - s.c1 * s.c3, s.c2 * s.s1],
        [s.c2 * s.c3, -s.c2 * s.s3, -s.s2],
        [s.c1 * s.s2 * s.c3 + s.s1 * s.s3, -s.c1 * s.s2 * s.s3 + s.s1 * s.c3, s.c1 * s.c2],
    ])
    pose = sp.Matrix(frames[4].pose)
    assert_equal_elementwise(pose[:3, :3], printed, "R_40")
    assert_equal_elementwise(pose[3, :], sp.Matrix([[0, 0, 0, 1]]), "T_40 last row")


def test_seed000_eq38_tool_position(frames, s):
    """Eq. (38): p_4, the tool point, as printed."""
    printed = sp.Matrix([
        s.l1 * s.c1 + s.l2 * s.s1 * s.s2 + s.l3 * s.s1 * s.c2,
        s.l2 * s.c2 - s.l3 * s.s2,
        s.l0 - s.l1 * s.s1 + s.l2 * s.c1 * s.s2 + s.l3 * s.c1 * s.c2,
    ])
    assert_equal_elementwise(sp.Matrix(frames[4].pose)[:3, 3], printed, "p_4")


def test_seed000_exponential_product_is_tool_pose(frames, printed_exponentials):
    """Eq. (11) / the display before eq. (37): T_40 = e^{A1 q1} e^{A2 q2} e^{A3 q3} T_40^(0),
    the printed exponentials (each checked to be exp(A_k q_k)) times the tool's zero pose."""
    assert_frame_is_product(frames, printed_exponentials, 3, "T_30")
    zero = {q: 0 for q in frames[4].q}
    T = sp.Matrix(frames[4].pose)
    E1, E2, E3 = printed_exponentials
    assert_equal_elementwise(E1 * E2 * E3 * T.subs(zero), T, "T_40")


# --------------------------------------------------------------------------- section 3.2
def test_seed000_eq47_jacobian_column1_of_frame3(frames, s):
    """Eq. (47): 0J_1, first Jacobian column, as printed; it is the column of frame {3}'s origin.

    The printed column has no l3 term, so it is not the tool point's column: it is frame {3}'s
    (origin (l1, l2, l0) at q = 0). The tool's column differs by w_1 x (l3 z_3) (asserted).
    """
    printed = sp.Matrix([
        s.l2 * s.c1 * s.s2 - s.l1 * s.s1,
        0,
        -s.l2 * s.s1 * s.s2 - s.l1 * s.c1,
        0,
        1,
        0,
    ])
    assert_equal_elementwise(sp.Matrix(frames[3].jacobian)[:, 0], printed, "0J_1 of frame {3}")
    tool = sp.Matrix(frames[4].jacobian)[:, 0]
    assert_differs_numerically(tool[0], printed[0], frames[4], "0J_1 row 1 of the tool")
    l3_term = s.l3 * sp.Matrix([s.c1 * s.c2, 0, -s.s1 * s.c2, 0, 0, 0])
    assert_equal_elementwise(tool, printed + l3_term, "0J_1 of the tool")


def test_seed000_eq49_jacobian_column3_of_frame3(frames, s):
    """Eq. (49) (second use of the number): 0J_3 = [0 0 0 s1 c2, -s2, c1 c2]^T as printed.

    Zero linear part: frame {3}'s origin lies on joint 3's axis. The tool point lies on that
    axis too, so here frame {3}'s column and the tool's coincide.
    """
    printed = sp.Matrix([0, 0, 0, s.s1 * s.c2, -s.s2, s.c1 * s.c2])
    assert_equal_elementwise(sp.Matrix(frames[3].jacobian)[:, 2], printed, "0J_3 of frame {3}")
    assert_equal_elementwise(sp.Matrix(frames[4].jacobian)[:, 2], printed, "0J_3 of the tool")


def test_seed000_eq30_linear_velocity_is_jacobian_times_qd(frames):
    """Sec. 2.2, eq. (30): 0v_i = sum_j (ME{J_j1} ME{J_j2} ME{J_j3} M_jv) qd_j = J qd.

    (Eq. (48), the column 0J_2, is blank in the print.) Checked by differentiating the pose:
    for frame {3} and the tool, the Jacobian's linear rows are d p / dq (so J qd is d p/dt)
    and the twist's linear part is d p/dt; its angular rows times qd are the angular
    velocity read from dR/dt R^T.
    """
    for key in (3, 4):
        sym = frames[key]
        q, qd = sp.Matrix(sym.q), sp.Matrix(sym.qd)
        pose = sp.Matrix(sym.pose)
        dp_dq = pose[:3, 3].jacobian(q)
        p_dot = dp_dq * qd
        assert_equal_elementwise(sp.Matrix(sym.jacobian)[:3, :], dp_dq, f"J_v = dp/dq, {key}")
        assert_equal_elementwise(sp.Matrix(sym.twist)[:3, 0], p_dot, f"d p/dt of frame {key}")
        rotation = pose[:3, :3]
        r_dot = sum((rotation.diff(a) * b for a, b in zip(q, qd, strict=True)), sp.zeros(3, 3))
        omega_skew = r_dot * rotation.T
        omega = sp.Matrix([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
        assert_equal_elementwise(sp.Matrix(sym.jacobian)[3:, :] * qd, omega, f"J_w qd, {key}")


def test_seed000_unnumbered_rotation_product_after_eq49(frames, printed_exponentials, s):
    """The unnumbered display after the first eq. (49), e^{sum_k {k_k x} q_k Delta_k}, prints
    the entries of R_40 (eq. 37). The product of the three rotation exponentials (the
    blocks of the printed e^{A_k q_k}) is Ry(q1) Rx(q2) Rz(q3); R_40 is that times
    R_40^(0) = Rz(pi/2), so the display shows R_40, not the exponential product (whose (1,1)
    entry is c1 c3 + s1 s2 s3)."""
    E1, E2, E3 = printed_exponentials
    rotation_product = E1[:3, :3] * E2[:3, :3] * E3[:3, :3]
    expected = sp.Matrix([
        [s.c1 * s.c3 + s.s1 * s.s2 * s.s3, s.s1 * s.s2 * s.c3 - s.c1 * s.s3, s.s1 * s.c2],
        [s.c2 * s.s3, s.c2 * s.c3, -s.s2],
        [s.c1 * s.s2 * s.s3 - s.s1 * s.c3, s.c1 * s.s2 * s.c3 + s.s1 * s.s3, s.c1 * s.c2],
    ])
    assert_equal_elementwise(rotation_product, expected, "e^{sum k x q}")
    printed_11 = s.c3 * s.s1 * s.s2 - s.c1 * s.s3  # the display's (1,1) entry = R_40[1,1]
    assert_differs_numerically(rotation_product[0, 0], printed_11, frames[4], "display (1,1)")
    quarter_turn = sp.Matrix([[0, -1, 0], [1, 0, 0], [0, 0, 1]])  # Rz(pi/2)
    assert_equal_elementwise(rotation_product * quarter_turn, sp.Matrix(frames[4].pose)[:3, :3],
                             "e^{sum k x q} R_40^(0)")
