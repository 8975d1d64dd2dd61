"""URDF -> Robot against Pinocchio's own URDF loading, and Robot -> URDF -> Robot round trips.

Real robot descriptions come offline from the PyPI package example-robot-data: UR5, UR3, UR10
(6 joints), Panda (7 joints, fingers outside the chain), Kinova Jaco (6 joints, continuous
ones, non-trivial rpy origins), Unitree Z1 (6 joints).

These tests check what is read from a URDF, so they evaluate the chain with the reference
sweep (``method="reference"``): no per-robot, per-frame compilation, which on a machine with
an empty cache cost minutes. That the generated evaluator equals the reference sweep, URDF
robots included, is test_fast_path.py's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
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
    pinocchio_model_from_robot,
    pinocchio_model_from_urdf,
)

from coop_kinematics import Robot, load_robot
from coop_kinematics.model import urdf
from coop_kinematics.model.urdf import (
    UrdfJointLimits,
    model_to_urdf,
    urdf_chain_from_string,
)
from coop_kinematics.rotation import rotation_from_rpy, rpy_from_rotation

FIELDS = ("pose", "jacobian", "jacobian_local", "jacobian_dot", "twist", "twist_local", "accel",
          "accel_local")
TOLERANCE = 1e-10
STATES = 40


def robot_from_urdf_file(*args, **kwargs) -> Robot:
    """The URDF's model behind the front door (these tests run its kinematics)."""
    return Robot(urdf.model_from_urdf_file(*args, **kwargs))


def robot_from_urdf_string(*args, **kwargs) -> Robot:
    """The URDF text's model behind the front door."""
    return Robot(urdf.model_from_urdf_string(*args, **kwargs))


def _states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        yield (rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n),
               rng.uniform(-5.0, 5.0, n))


def _assert_state_matches(state, reference: dict[str, np.ndarray], what: str) -> None:
    for key in FIELDS:
        np.testing.assert_allclose(getattr(state, key), reference[key], rtol=0, atol=TOLERANCE,
                                   err_msg=f"{what}: {key}")


@pytest.mark.parametrize("name", example_robot_names())
def test_urdf_robot_matches_pinocchio_urdf_loading(name: str) -> None:
    base, tip, n = example_robot_chain(name)
    path = example_robot_urdf(name)
    robot = robot_from_urdf_file(path, base, tip)
    model, fid, names = pinocchio_model_from_urdf(path, base, tip)
    assert robot.n_joints == n
    assert robot.joint_names == names
    assert (robot.base_frame, robot.tip_frame) == (base, tip)
    assert dict(robot.lengths) == {}
    base_pose = frame_pose_at_neutral(model, base)
    joint_fids = [joint_frame_id(model, j) for j in names]
    data = model.createData()
    for q, qd, qdd in _states(n, seed=11):
        q_pin = pinocchio_configuration(model, names, q)
        reference = express_in_base(pinocchio_kinematics(model, fid, q_pin, qd, qdd, data),
                                    base_pose)
        _assert_state_matches(robot.kinematics(q, qd, qdd, method="reference"), reference,
                              f"{name} tip")
        # joint frame {i} is the URDF joint's child link frame
        for i, joint_fid in enumerate(joint_fids, start=1):
            reference = express_in_base(
                pinocchio_kinematics(model, joint_fid, q_pin, qd, qdd, data), base_pose)
            _assert_state_matches(robot.kinematics(q, qd, qdd, frame=i, method="reference"),
                                  reference, f"{name} frame {i}")


def test_urdf_string_from_robot_description_text_matches_file() -> None:
    path = example_robot_urdf("panda")
    base, tip, _ = example_robot_chain("panda")
    from_file = robot_from_urdf_file(path, base, tip)
    from_text = robot_from_urdf_string(path.read_text(encoding="utf-8"), base, tip)
    assert from_text.source == "robot_description"
    assert from_file.source == str(path)
    assert from_text.joint_names == from_file.joint_names
    np.testing.assert_array_equal(from_text.axes, from_file.axes)
    np.testing.assert_array_equal(from_text.points, from_file.points)
    np.testing.assert_array_equal(from_text.tip_pose_zero, from_file.tip_pose_zero)


def test_default_links_are_root_and_single_leaf() -> None:
    # z1: root "world", one leaf "gripperMover" (the gripper joint is a revolute joint)
    robot = robot_from_urdf_file(example_robot_urdf("z1"))
    assert (robot.base_frame, robot.tip_frame) == ("world", "gripperMover")
    assert robot.joint_names == ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6",
                                 "jointGripper")


def test_chain_below_a_moving_joint_uses_that_link_as_base() -> None:
    # a sub-chain of the UR5: base = upper_arm_link (below two joints), tip = tool0
    path = example_robot_urdf("ur5")
    robot = robot_from_urdf_file(path, "upper_arm_link", "tool0")
    assert robot.joint_names == ("elbow_joint", "wrist_1_joint", "wrist_2_joint",
                                 "wrist_3_joint")
    model, fid, names = pinocchio_model_from_urdf(path, "upper_arm_link", "tool0")
    base_pose = frame_pose_at_neutral(model, "upper_arm_link")
    for q, qd, qdd in _states(4, seed=2):
        reference = express_in_base(
            pinocchio_kinematics(model, fid, pinocchio_configuration(model, names, q), qd, qdd),
            base_pose)
        _assert_state_matches(robot.kinematics(q, qd, qdd, method="reference"), reference,
                              "ur5 sub-chain")


@pytest.mark.parametrize("name", ["3r", "3tr", "2r"])
def test_builtin_robot_round_trips_through_urdf(name: str) -> None:
    robot = load_robot(name)
    text = model_to_urdf(robot.model)
    back = robot_from_urdf_string(text, robot.base_frame, robot.tip_frame, source=f"{name}.urdf")
    assert back.name == robot.name
    assert back.joint_names == robot.joint_names
    assert back.joint_types == robot.joint_types
    assert (back.base_frame, back.tip_frame) == (robot.base_frame, robot.tip_frame)
    np.testing.assert_allclose(back.axes, robot.axes, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.points, robot.points, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.frame_poses_zero, robot.frame_poses_zero, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.tip_pose_zero, robot.tip_pose_zero, rtol=0, atol=1e-15)
    # ... and Pinocchio reads the exported text as the same robot
    model, fid, names = pinocchio_model_from_urdf(text, robot.base_frame, robot.tip_frame,
                                                  is_xml=True)
    assert names == robot.joint_names
    for q, qd, qdd in _states(robot.n_joints, seed=4):
        reference = pinocchio_kinematics(model, fid, pinocchio_configuration(model, names, q),
                                         qd, qdd)
        _assert_state_matches(robot.kinematics(q, qd, qdd, method="reference"), reference,
                              f"{name} exported")


@pytest.mark.parametrize("name", ["ur5", "panda", "kinova"])
def test_real_robot_round_trips_through_export(name: str) -> None:
    base, tip, _ = example_robot_chain(name)
    robot = robot_from_urdf_file(example_robot_urdf(name), base, tip)
    back = robot_from_urdf_string(model_to_urdf(robot.model), base, tip)
    assert back.joint_names == robot.joint_names
    np.testing.assert_allclose(back.axes, robot.axes, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.points, robot.points, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.frame_poses_zero, robot.frame_poses_zero, rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.tip_pose_zero, robot.tip_pose_zero, rtol=0, atol=1e-14)


def test_random_chain_round_trips_and_matches_pinocchio() -> None:
    # random axes, points, joint-frame and tip orientations (incl. pitch = +-pi/2 frames)
    rng = np.random.default_rng(8)
    for n in range(1, 8):
        axes = rng.normal(size=(n, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        rpys = rng.uniform(-np.pi, np.pi, size=(n, 3))
        rpys[::3, 1] = np.pi / 2
        frames = np.array([rotation_from_rpy(*r) for r in rpys])
        robot = Robot.from_arrays(
            f"random{n}", [f"j{i}" for i in range(n)], list(rng.choice(["R", "T"], size=n)),
            axes, rng.uniform(-1, 1, size=(n, 3)), rng.uniform(-1, 1, 3),
            rotation_from_rpy(*rng.uniform(-np.pi, np.pi, 3)), "base", "tip",
            frame_rotations=frames)
        text = model_to_urdf(robot.model)
        back = robot_from_urdf_string(text, "base", "tip")
        np.testing.assert_allclose(back.frame_poses_zero, robot.frame_poses_zero, atol=1e-14)
        np.testing.assert_allclose(back.axes, robot.axes, atol=1e-14)
        np.testing.assert_allclose(back.tip_pose_zero, robot.tip_pose_zero, atol=1e-14)
        model_urdf, fid_urdf, names = pinocchio_model_from_urdf(text, "base", "tip", is_xml=True)
        model_direct, fid_direct = pinocchio_model_from_robot(robot)
        for q, qd, qdd in list(_states(n, seed=n))[:10]:
            via_urdf = pinocchio_kinematics(model_urdf, fid_urdf,
                                            pinocchio_configuration(model_urdf, names, q), qd, qdd)
            direct = pinocchio_kinematics(model_direct, fid_direct, q, qd, qdd)
            for key in FIELDS:
                np.testing.assert_allclose(via_urdf[key], direct[key], atol=TOLERANCE,
                                           err_msg=key)
            _assert_state_matches(back.kinematics(q, qd, qdd, method="reference"), direct,
                                  f"random{n}")


def test_rpy_from_rotation_inverts_urdf_rpy() -> None:
    rng = np.random.default_rng(1)
    cases = [rng.uniform(-np.pi, np.pi, 3) for _ in range(200)]
    cases += [np.array([0.3, np.pi / 2, -1.0]), np.array([0.3, -np.pi / 2, 2.0]),
              np.zeros(3), np.array([np.pi, 0.0, 0.0])]
    for rpy in cases:
        rotation = rotation_from_rpy(*rpy)
        recovered = rpy_from_rotation(rotation)
        assert -np.pi / 2 <= recovered[1] <= np.pi / 2
        np.testing.assert_allclose(rotation_from_rpy(*recovered), rotation, atol=2e-15)


def test_exported_urdf_names_links_and_joints() -> None:
    robot = load_robot("3tr")
    document = urdf_chain_from_string(model_to_urdf(robot.model), robot.base_frame, robot.tip_frame)
    assert document.joint_names == robot.joint_names
    assert document.joint_types == ("T", "T", "T", "R")
    text = model_to_urdf(robot.model)
    assert text.count('type="prismatic"') == 3
    # the built-in limits travel: 3 prismatic and the revolute q4 (+-pi), velocities and
    # Drake's acceleration attribute, read back exactly
    assert text.count('type="revolute"') == 1
    assert text.count('drake:acceleration=') == 4
    assert document.joint_limits == tuple(
        UrdfJointLimits(lower=j.limits.lower, upper=j.limits.upper, velocity=j.limits.velocity,
                        acceleration=j.limits.acceleration) for j in robot.joints)
    assert f'<link name="{robot.tip_frame}"/>' in text


def test_missing_axis_defaults_to_x_and_axes_are_normalised() -> None:
    text = """<robot name="r">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 1" rpy="0 0 1.5707963267948966"/>
        <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
      <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
        <axis xyz="0 0 2"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
    </robot>"""
    robot = robot_from_urdf_string(text, "a", "c")
    # x of joint frame j1 is the base y axis (yaw 90 deg)
    np.testing.assert_allclose(robot.axes, [[0, 1, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(robot.points, [[0, 0, 1], [0, 0, 1]], atol=1e-15)


def test_unknown_tags_are_skipped_silently(capsys: pytest.CaptureFixture[str]) -> None:
    path = example_robot_urdf("kinova")
    text = Path(path).read_text(encoding="utf-8")
    chain = urdf_chain_from_string(text, "base", "j2s6s200_end_effector")
    assert chain.ignored_tags == ("transmission",)
    captured = capsys.readouterr()
    assert captured.err == "" and captured.out == ""


def test_load_robot_dispatches_urdf_paths() -> None:
    base, tip, _ = example_robot_chain("ur5")
    path = example_robot_urdf("ur5")
    robot = load_robot(str(path), base_link=base, tip_link=tip)
    direct = robot_from_urdf_file(path, base, tip)
    assert robot.joint_names == direct.joint_names
    np.testing.assert_array_equal(robot.axes, direct.axes)


def urdf_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return rotation_from_rpy(roll, pitch, yaw, exact_right_angles=True)


def test_urdf_rotation_is_rpy_with_exact_right_angles() -> None:
    rng = np.random.default_rng(3)
    for rpy in rng.uniform(-np.pi, np.pi, size=(200, 3)):
        np.testing.assert_allclose(urdf_rotation(*rpy), rotation_from_rpy(*rpy), atol=1e-15)
    # multiples of pi/2 give exact 0 / +-1 entries (cos(pi/2) = 6e-17 is snapped) ...
    quarter = urdf_rotation(np.pi / 2, -np.pi, 3 * np.pi / 2)
    assert set(np.unique(quarter)) <= {-1.0, 0.0, 1.0}
    # ... but angles the URDF wrote slightly off pi keep their geometry
    assert urdf_rotation(3.14159265359, 0.0, 0.0)[2, 1] == pytest.approx(np.sin(3.14159265359))


def test_panda_axes_come_out_axis_aligned() -> None:
    base, tip, _ = example_robot_chain("panda")
    robot = robot_from_urdf_file(example_robot_urdf("panda"), base, tip)
    np.testing.assert_array_equal(robot.axes, [[0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0],
                                               [0, 0, 1], [0, -1, 0], [0, 0, -1]])
    np.testing.assert_array_equal(robot.points[:, 1], np.zeros(7))
