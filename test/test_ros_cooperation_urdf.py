"""The cooperation node with a URDF tool robot (tool_robot_description), through real DDS:
its relative pose and twist equal the core's Cooperation of the same two models, and the
tool robot's model is Pinocchio's reading of the same URDF (issue: robots from URDF)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    pinocchio_configuration,
    pinocchio_kinematics,
    pinocchio_model_from_urdf,
)

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.cooperation_node import CooperationNode
from coop_kinematics.ros.message_conversions import pose_to_matrix, twist_to_array
from coop_kinematics.testing import RosHarness, joint_state

T0 = 1_700_000_000_000_000_000


def test_cooperation_with_a_urdf_tool_robot() -> None:
    path = example_robot_urdf("ur5")
    base, tip, n = example_robot_chain("ur5")
    params = {
        "tool_robot_description": path.read_text(),
        "tool_base_link": base,
        "tool_tip_link": tip,
        "acceleration_mode": "zero",
    }
    rng = np.random.default_rng(8)
    with RosHarness() as ros:
        node = ros.start_node(CooperationNode, parameters=params)
        tool = node.tool_robot
        assert tool.n_joints == n and tool.tip_frame == tip
        poses = ros.collect("/relative_pose", PoseStamped)
        twists = ros.collect("/relative_twist", TwistStamped)
        tool_pub = ros.publisher("/tool/joint_states")
        part_pub = ros.publisher("/part/joint_states")
        ros.wait_for_matching(tool_pub, part_pub, poses, twists)
        q_t, qd_t = rng.uniform(-2, 2, n), rng.uniform(-1, 1, n)
        q_p, qd_p = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        tool_pub.publish(joint_state(list(tool.joint_names), q_t, qd_t, stamp_ns=T0))
        part_pub.publish(joint_state(["q5", "q6"], q_p, qd_p, stamp_ns=T0 + 1_000_000))
        (pose,) = poses.wait_for(1)
        (twist,) = twists.wait_for(1)
    expected = Cooperation(tool, load_robot("2r")).evaluate(
        q_t, qd_t, np.zeros(n), q_p, qd_p, np.zeros(2)
    )
    np.testing.assert_allclose(pose_to_matrix(pose), expected.pose, atol=1e-9)
    np.testing.assert_allclose(twist_to_array(twist), expected.twist, atol=1e-9)
    assert pose.header.frame_id == "part"
    # the tool robot's tip, as Pinocchio reads the same URDF
    model, frame_id, names = pinocchio_model_from_urdf(path, base, tip)
    ref = pinocchio_kinematics(
        model, frame_id, pinocchio_configuration(model, names, q_t), qd_t, np.zeros(n)
    )
    ours = tool.kinematics(q_t, qd_t, method="reference")
    np.testing.assert_allclose(ours.pose, ref["pose"], atol=1e-10)
    np.testing.assert_allclose(ours.twist, ref["twist"], atol=1e-10)
