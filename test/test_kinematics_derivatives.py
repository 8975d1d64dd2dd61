"""Time derivatives by finite differences, batch = per-state, and symbolic = numeric.

Along the trajectory q(t) = q0 + qd0 t + qdd t^2 / 2 (so qd(t) = qd0 + qdd t):
d(position)/dt = twist[:3], (dR/dt) R^T = {omega x}, dJ/dt = jacobian_dot and
d(twist)/dt = accel, each by a 4th-order central difference, on the reference sweep (every
other path equals it to 1e-12: test_fast_path.py). Batch = per-state and symbolic = numeric
are tested on each path by name (test/kinematics_cases.py: ``path_kinematics``): the
reference sweep, and the generated evaluator (numba on the seed robots, its plain-Python
backend on the random chains).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy
from kinematics_cases import (
    BUILTIN_ROBOTS,
    builtin,
    path_kinematics,
    path_kinematics_batch,
    random_chain,
    random_states,
)

from coop_kinematics import load_robot
from coop_kinematics.kinematics.state import KINEMATIC_FIELDS

H = 1e-4


def central_difference(f, h: float = H) -> np.ndarray:
    return (f(-2 * h) - 8 * f(-h) + 8 * f(h) - f(2 * h)) / (12 * h)


RANDOM_CHAINS = {f"random{n}": n for n in (1, 3, 5, 7)}
ROBOT_NAMES = (*BUILTIN_ROBOTS, *RANDOM_CHAINS)


@functools.cache
def robot_named(name: str):
    """A seed robot, or one of the random chains (drawn together from one seeded generator,
    so each is the same whichever test asks first). Built when a test runs, not when pytest
    collects: each xdist worker collects every file, and loading the seed robots' compiled
    evaluators then cost the other worker about 3 s."""
    if name in BUILTIN_ROBOTS:
        return builtin(name)
    rng = np.random.default_rng(5)
    chains = {key: random_chain(rng, n, name=key) for key, n in RANDOM_CHAINS.items()}
    return chains[name]


def cases():
    for name in ROBOT_NAMES:
        generated = "fast" if name in BUILTIN_ROBOTS else "fast-python"
        for path in ("reference", generated):
            yield pytest.param(name, path, id=f"{name}-{path}")


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_derivatives_match_finite_differences(name: str) -> None:
    robot = robot_named(name)
    path = "reference"
    rng = np.random.default_rng(17)
    for q0, qd0, qdd in zip(*random_states(rng, robot.n_joints, 25), strict=True):

        def at(t, q0=q0, qd0=qd0, qdd=qdd):
            return path_kinematics(robot, path, q0 + qd0 * t + 0.5 * qdd * t * t,
                                   qd0 + qdd * t, qdd)

        st = at(0.0)
        v = central_difference(lambda t, at=at: at(t).position)
        np.testing.assert_allclose(st.twist[:3], v, atol=1e-8)
        r_dot = central_difference(lambda t, at=at: at(t).rotation)
        omega_skew = r_dot @ st.rotation.T
        omega = np.array([omega_skew[2, 1], omega_skew[0, 2], omega_skew[1, 0]])
        np.testing.assert_allclose(st.twist[3:], omega, atol=1e-8)
        np.testing.assert_allclose(
            st.jacobian_dot, central_difference(lambda t, at=at: at(t).jacobian), atol=1e-8
        )
        np.testing.assert_allclose(
            st.accel, central_difference(lambda t, at=at: at(t).twist), atol=1e-7
        )
        rt = st.rotation.T
        # local = R^T base: measured bit-equal here; J qd = twist within 1.8e-15
        np.testing.assert_allclose(st.twist_local, np.r_[rt @ st.twist[:3], rt @ st.twist[3:]],
                                   rtol=0, atol=1e-14)
        np.testing.assert_allclose(st.accel_local, np.r_[rt @ st.accel[:3], rt @ st.accel[3:]],
                                   rtol=0, atol=1e-14)
        np.testing.assert_allclose(st.twist, st.jacobian @ qd0, rtol=0, atol=1e-14)


@pytest.mark.parametrize(("name", "path"), list(cases()))
def test_batch_equals_per_state(name: str, path: str) -> None:
    robot = robot_named(name)
    rng = np.random.default_rng(23)
    q, qd, qdd = random_states(rng, robot.n_joints, 50)
    for frame in (None, 1, robot.n_joints):
        batch = path_kinematics_batch(robot, path, q, qd, qdd, frame=frame)
        assert len(batch) == 50
        for i in range(50):
            one = path_kinematics(robot, path, q[i], qd[i], qdd[i], frame=frame)
            for field in KINEMATIC_FIELDS:
                np.testing.assert_allclose(
                    getattr(batch, field)[i], getattr(one, field), rtol=0, atol=1e-14
                )


SYMBOLIC_STATES = 5
SYMBOLIC_DIGITS = 40  # the arguments' precision (sympy Floats): far beyond float64


@functools.cache
def symbolic_values(name: str, frame) -> tuple[tuple, list[dict[str, np.ndarray]]]:
    """States and the symbolic form's exact values of every field at them, for both paths.

    Each field's expression (``robot.symbolic``, lengths substituted) is turned once into a
    function by ``sympy.lambdify`` (sympy's own functions) and evaluated at sympy Floats of
    ``SYMBOLIC_DIGITS`` digits, then rounded to float64: the values of
    ``subs(...).evalf()``, which cost 6 times the CPU (3r, 2026-12-25), and computed once
    per robot and frame instead of once per path.
    """
    robot = load_robot(name)
    sym = robot.symbolic(frame=frame)
    lengths = sym.substitutions(robot)
    symbols = [*sym.q, *sym.qd, *sym.qdd]
    functions = {field: sympy.lambdify(symbols, getattr(sym, field).subs(lengths), "sympy")
                 for field in KINEMATIC_FIELDS}
    states = tuple(zip(*random_states(np.random.default_rng(3), robot.n_joints,
                                      SYMBOLIC_STATES), strict=True))
    exact = []
    for state in states:
        arguments = [sympy.Float(float(x), SYMBOLIC_DIGITS) for x in np.concatenate(state)]
        exact.append({field: np.array(function(*arguments).tolist(), dtype=float)
                      for field, function in functions.items()})
    return states, exact


@pytest.mark.parametrize("path", ["reference", "fast"])
@pytest.mark.parametrize("name", BUILTIN_ROBOTS)
@pytest.mark.parametrize("frame", [None, 1, 2])
def test_symbolic_forms_equal_numeric_values(name: str, frame, path: str) -> None:
    robot = load_robot(name)
    states, exact = symbolic_values(name, frame)
    for (q, qd, qdd), values in zip(states, exact, strict=True):
        st = robot.kinematics(q, qd, qdd, frame=frame, method=path)
        for field in KINEMATIC_FIELDS:
            np.testing.assert_allclose(
                values[field].reshape(getattr(st, field).shape),
                getattr(st, field),
                atol=1e-12,
                err_msg=f"{name} frame {frame} {field}",
            )


def test_symbolic_uses_paper_joint_numbers_and_length_symbols() -> None:
    sym = load_robot("2r").symbolic()
    assert [str(s) for s in sym.q] == ["q5", "q6"]
    assert [str(s) for s in sym.qdd] == ["qdd5", "qdd6"]
    assert set(sym.lengths) == {"a8", "b8", "d7", "d8"}
    q5, q6 = sym.q
    a8, b8, d7, d8 = (sym.lengths[k] for k in ("a8", "b8", "d7", "d8"))
    assert (
        sympy.simplify(
            sym.position[0].subs(q6, 0) - (a8 * sympy.cos(q5) + (d7 + d8) * sympy.sin(q5))
        )
        == 0
    )
    # p_S = Ry(q5) (Rz(q6) (a8, -b8, 0) + (0, 0, d7 + d8)) (seed-notes, robot 3)
    expected_y = a8 * sympy.sin(q6) - b8 * sympy.cos(q6)
    assert sympy.simplify(sym.position[1] - expected_y) == 0


def test_frame_selection_by_number_and_name() -> None:
    robot = load_robot("3r")
    q = [0.3, -0.4, 0.5]
    tip = robot.kinematics(q)
    assert tip.frame == 4 and tip.frame_name == "tool"
    by_name = robot.kinematics(q, frame="q3")
    by_number = robot.kinematics(q, frame=3)
    np.testing.assert_array_equal(by_name.pose, by_number.pose)
    # frame {3} sits on joint 3's axis point (l1, l2, l0) moved by joints 1 and 2: its column 3
    # has no linear part and the axis Ry(q1) Rx(q2) z0 = (s1 c2, -s2, c1 c2) (seed 000 eq. 49);
    # measured equal to the last bit here and at 200 random q
    assert by_number.frame == 3
    s1, c1, s2, c2 = np.sin(q[0]), np.cos(q[0]), np.sin(q[1]), np.cos(q[1])
    np.testing.assert_allclose(by_number.jacobian[:, 2], [0, 0, 0, s1 * c2, -s2, c1 * c2],
                               rtol=0, atol=1e-15)
    for method in ("fast", "reference"):
        frames = robot.frame_kinematics(q, method=method)
        assert [f.frame for f in frames] == [1, 2, 3, 4]
        assert [f.frame_name for f in frames] == ["q1", "q2", "q3", "tool"]
        for f in frames:  # every frame as kinematics(frame=...) gives it
            np.testing.assert_allclose(f.row, robot.kinematics(q, frame=f.frame).row,
                                       rtol=0, atol=1e-14)
    for bad in (0, 5, "nope", True, 2.0):
        with pytest.raises(ValueError):
            robot.kinematics(q, frame=bad)


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_wrong_state_shapes_are_refused_with_the_joint_names(method: str) -> None:
    robot = load_robot("3r")
    with pytest.raises(ValueError, match="q1, q2, q3"):
        robot.kinematics([0.0, 0.0], method=method)
    with pytest.raises(ValueError, match="qd"):
        robot.kinematics([0.0, 0.0, 0.0], qd=[1.0], method=method)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        robot.kinematics_batch(np.zeros((4, 3)), np.zeros((5, 3)), method=method)


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_zero_velocity_defaults(method: str) -> None:
    st = load_robot("2r").kinematics([0.2, 0.1], method=method)
    assert not st.twist.any() and not st.accel.any() and not st.jacobian_dot.any()
