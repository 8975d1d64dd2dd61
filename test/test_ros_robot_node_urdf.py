"""robot_kinematics with a URDF (robot_description parameter or a .urdf robot path), through
real DDS, against Pinocchio's own URDF loading (issue: robots from URDF)."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    pinocchio_configuration,
    pinocchio_kinematics,
    pinocchio_model_from_urdf,
)
from std_msgs.msg import Float64MultiArray

from coop_kinematics.ros.message_conversions import (
    accel_to_array,
    matrix_from_multiarray,
    pose_to_matrix,
    twist_to_array,
)
from coop_kinematics.ros.params import ConfigurationError
from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.testing import RosHarness, joint_state


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_node_with_robot_description_matches_pinocchio(name: str) -> None:
    path = example_robot_urdf(name)
    base, tip, n = example_robot_chain(name)
    model, frame_id, joint_names = pinocchio_model_from_urdf(path, base, tip)
    data = model.createData()
    params = {
        "robot_description": path.read_text(),
        "base_link": base,
        "tip_link": tip,
        "acceleration_mode": "zero",
    }
    rng = np.random.default_rng(4)
    with RosHarness() as ros:
        node = ros.start_node(RobotKinematicsNode, namespace=f"/{name}", parameters=params)
        assert node.robot.joint_names == tuple(joint_names)
        pose = ros.collect(f"/{name}/pose", PoseStamped)
        twist = ros.collect(f"/{name}/twist", TwistStamped)
        twist_local = ros.collect(f"/{name}/twist_local", TwistStamped)
        accel = ros.collect(f"/{name}/accel", AccelStamped)
        jac = ros.collect(f"/{name}/jacobian", Float64MultiArray)
        pub = ros.publisher(f"/{name}/joint_states")
        ros.wait_for_matching(pub, pose, twist, twist_local, accel, jac)
        sent = []
        for k in range(5):
            q = rng.uniform(-2, 2, n)
            qd = rng.uniform(-1, 1, n)
            # extra joints (fingers) in any order are ignored, as robot_state_publisher does
            names = [*reversed(joint_names), "finger_extra"]
            pub.publish(
                joint_state(names, [*q[::-1], 0.3], [*qd[::-1], 0.0], stamp_ns=(k + 1) * 10_000_000)
            )
            sent.append((q, qd))
            pose.wait_for(k + 1)
        for collector in (twist, twist_local, accel, jac):
            collector.wait_for(len(sent))
        for k, (q, qd) in enumerate(sent):
            ref = pinocchio_kinematics(
                model,
                frame_id,
                pinocchio_configuration(model, joint_names, q),
                qd,
                np.zeros(n),
                data,
            )
            np.testing.assert_allclose(pose_to_matrix(pose.messages[k]), ref["pose"], atol=1e-9)
            np.testing.assert_allclose(twist_to_array(twist.messages[k]), ref["twist"], atol=1e-9)
            np.testing.assert_allclose(
                twist_to_array(twist_local.messages[k]), ref["twist_local"], atol=1e-9
            )
            np.testing.assert_allclose(accel_to_array(accel.messages[k]), ref["accel"], atol=1e-9)
            np.testing.assert_allclose(
                matrix_from_multiarray(jac.messages[k]), ref["jacobian"], atol=1e-9
            )
        assert pose.messages[0].header.frame_id == base
        assert twist_local.messages[0].header.frame_id == tip


def test_bad_robot_description_is_a_configuration_error() -> None:
    with RosHarness() as ros:
        with pytest.raises(ConfigurationError, match="parameter 'robot_description': "):
            ros.start_node(RobotKinematicsNode, parameters={"robot_description": "<robot"})
        with pytest.raises(ConfigurationError, match=r"base_link'/'tip_link': only apply"):
            ros.start_node(RobotKinematicsNode, parameters={"robot": "3r", "tip_link": "x"})
        path = str(example_robot_urdf("ur5"))
        with pytest.raises(
            ConfigurationError,
            match=r"parameter 'robot': .*ur5_robot\.urdf: tip_link: no link 'nope'",
        ):
            ros.start_node(RobotKinematicsNode, parameters={"robot": path, "tip_link": "nope"})
