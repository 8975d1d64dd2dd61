"""The Pinocchio reference helper itself: its conventions are the ones the core claims.

These checks do not use the core: they pin down what test/pinocchio_reference.py returns
(d/dt relations by finite differences, LOCAL = R^T LWA, classical acceleration = J qdd + Jdot
qd), and that its direct screw-axis builder reproduces Pinocchio's own URDF model.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from pinocchio_reference import (
    example_robot_chain,
    example_robot_names,
    example_robot_urdf,
    express_in_base,
    frame_pose_at_neutral,
    joint_frame_id,
    pinocchio_configuration,
    pinocchio_kinematics,
    pinocchio_model_from_arrays,
    pinocchio_model_from_urdf,
)

STATES = 20


def _random_states(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [
        (rng.uniform(-np.pi, np.pi, n), rng.normal(size=n), rng.normal(size=n))
        for _ in range(STATES)
    ]


def _five_point(f, h: float):
    return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)


def _rotate_six(rotation_t: np.ndarray, value: np.ndarray) -> np.ndarray:
    six = np.zeros((6, 6))
    six[:3, :3] = rotation_t
    six[3:, 3:] = rotation_t
    return six @ value


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_reference_quantities_are_the_time_derivatives_they_claim(name: str) -> None:
    base, tip, n = example_robot_chain(name)
    model, fid, names = pinocchio_model_from_urdf(example_robot_urdf(name), base, tip)
    assert len(names) == n
    for q, qd, qdd in _random_states(n, seed=3)[:5]:
        def at(t: float, q=q, qd=qd, qdd=qdd) -> dict[str, np.ndarray]:
            angles = q + qd * t + 0.5 * qdd * t * t
            return pinocchio_kinematics(model, fid, pinocchio_configuration(model, names, angles),
                                        qd + qdd * t, qdd)

        ref = at(0.0)
        h = 1e-3
        # d(origin)/dt = linear twist; d(R)/dt = [omega] R
        pose_dot = _five_point(lambda s, at=at: at(s)["pose"], h)
        np.testing.assert_allclose(pose_dot[:3, 3], ref["twist"][:3], atol=1e-9)
        omega_hat = pose_dot[:3, :3] @ ref["pose"][:3, :3].T
        np.testing.assert_allclose([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]],
                                   ref["twist"][3:], atol=1e-9)
        # classical acceleration = d(twist)/dt in the world-aligned frame
        np.testing.assert_allclose(_five_point(lambda s, at=at: at(s)["twist"], h),
                                   ref["accel"], atol=1e-9)
        # jacobian_dot = d/dt of the LOCAL_WORLD_ALIGNED Jacobian along the motion
        np.testing.assert_allclose(_five_point(lambda s, at=at: at(s)["jacobian"], h),
                                   ref["jacobian_dot"], atol=1e-9)
        # exact identities
        np.testing.assert_allclose(ref["jacobian"] @ qd, ref["twist"], atol=1e-12)
        np.testing.assert_allclose(ref["jacobian"] @ qdd + ref["jacobian_dot"] @ qd,
                                   ref["accel"], atol=1e-12)
        rot_t = ref["pose"][:3, :3].T
        np.testing.assert_allclose(_rotate_six(rot_t, ref["jacobian"]), ref["jacobian_local"],
                                   atol=1e-12)
        np.testing.assert_allclose(_rotate_six(rot_t, ref["twist"]), ref["twist_local"],
                                   atol=1e-12)
        np.testing.assert_allclose(_rotate_six(rot_t, ref["accel"]), ref["accel_local"],
                                   atol=1e-12)


def _arrays_from_pinocchio_chain(model: pin.Model, names: tuple[str, ...], base_pose: np.ndarray):
    """Nominal geometry read off a Pinocchio chain model at q = 0, in the base frame."""
    data = model.createData()
    q0 = pinocchio_configuration(model, names, np.zeros(len(names)))
    pin.computeJointJacobians(model, data, q0)
    pin.updateFramePlacements(model, data)
    base_inv = np.linalg.inv(base_pose)
    types, axes, points, rotations = [], [], [], []
    for name in names:
        jid = model.getJointId(name)
        placement = base_inv @ data.oMi[jid].homogeneous
        column = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)[
            :, model.idx_vs[jid]]
        revolute = np.linalg.norm(column[3:]) > 0.5
        types.append("R" if revolute else "T")
        axes.append(placement[:3, :3] @ (column[3:] if revolute else column[:3]))
        points.append(placement[:3, 3])
        rotations.append(placement[:3, :3])
    return types, np.array(axes), np.array(points), np.array(rotations)


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_screw_axis_builder_reproduces_pinocchio_urdf_model(name: str) -> None:
    base, tip, n = example_robot_chain(name)
    urdf_model, urdf_fid, names = pinocchio_model_from_urdf(example_robot_urdf(name), base, tip)
    base_pose = frame_pose_at_neutral(urdf_model, base)
    types, axes, points, rotations = _arrays_from_pinocchio_chain(urdf_model, names, base_pose)
    data = urdf_model.createData()
    pin.framesForwardKinematics(urdf_model, data,
                                pinocchio_configuration(urdf_model, names, np.zeros(n)))
    tip_zero = np.linalg.inv(base_pose) @ data.oMf[urdf_fid].homogeneous
    built, built_fid = pinocchio_model_from_arrays(names, types, axes, points, tip_zero[:3, 3],
                                                   tip_zero[:3, :3], rotations, tip_frame=tip)
    assert built.nq == built.nv == n
    for q, qd, qdd in _random_states(n, seed=5):
        expected = express_in_base(pinocchio_kinematics(
            urdf_model, urdf_fid, pinocchio_configuration(urdf_model, names, q), qd, qdd),
            base_pose)
        got = pinocchio_kinematics(built, built_fid, q, qd, qdd)
        for key, value in expected.items():
            np.testing.assert_allclose(got[key], value, atol=1e-12, err_msg=key)
        # joint frames coincide too
        for name_i in names:
            joint_expected = express_in_base(pinocchio_kinematics(
                urdf_model, joint_frame_id(urdf_model, name_i),
                pinocchio_configuration(urdf_model, names, q), qd, qdd), base_pose)
            joint_got = pinocchio_kinematics(built, joint_frame_id(built, name_i), q, qd, qdd)
            np.testing.assert_allclose(joint_got["pose"], joint_expected["pose"], atol=1e-12)
            np.testing.assert_allclose(joint_got["jacobian"], joint_expected["jacobian"],
                                       atol=1e-12)


def test_example_robots_ship_a_six_and_a_seven_joint_arm() -> None:
    assert {"ur5", "panda"} <= set(example_robot_names())
    for name, joints in (("ur5", 6), ("panda", 7)):
        path = example_robot_urdf(name)
        assert path.is_file() and path.suffix == ".urdf"
        base, tip, n = example_robot_chain(name)
        model, _, names = pinocchio_model_from_urdf(path, base, tip)
        assert n == joints == len(names) == model.nv
