"""The README's example test, written with the launch-free harness (coop_kinematics.testing)."""

import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node

from coop_kinematics.ros.robot_node import RobotKinematicsNode
from coop_kinematics.testing import RosHarness, joint_state


def test_3r_tip_pose_at_zero_configuration():
    with RosHarness() as ros:
        ros.start_node(RobotKinematicsNode, parameters={"robot": "3r"}, namespace="/arm")
        poses = ros.collect("/arm/pose", PoseStamped)
        states = ros.publisher("/arm/joint_states")
        ros.wait_for_matching(states, poses)
        states.publish(joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], stamp_ns=1))
        (pose,) = poses.wait_for(1)
    # 3r tool point at q = 0: (l1, l2, l0 + l3) = (0.15, 0.40, 0.45 + 0.25)
    p = pose.pose.position
    assert (p.x, p.y, p.z) == pytest.approx((0.15, 0.40, 0.70), abs=1e-12)
    assert pose.header.frame_id == "base_link"


def test_harness_reports_a_missing_publisher_as_timeout():
    with RosHarness() as ros:
        poses = ros.collect("/nobody/pose", PoseStamped)
        with pytest.raises(TimeoutError, match="/nobody/pose"):
            ros.wait_for_matching(poses, timeout=0.5)
        with pytest.raises(TimeoutError, match="0 of 1 messages"):
            poses.wait_for(1, timeout=0.2)


class _FailingNode(Node):
    """A node whose timer raises: the harness must surface that in the test thread."""

    def __init__(self, **kwargs):
        super().__init__("failing", **kwargs)
        self.create_timer(0.01, self._fail)

    def _fail(self):
        raise ValueError("boom from a callback")


def test_an_exception_in_a_spinning_callback_is_raised_in_the_test():
    with pytest.raises(RuntimeError) as info, RosHarness() as ros:
        ros.start_node(_FailingNode)
        ros.wait_until(lambda: False, timeout=5.0, what="never")
    assert isinstance(info.value.__cause__, ValueError)
    assert "boom from a callback" in str(info.value.__cause__)


def test_each_harness_has_its_own_context_and_stops_its_nodes():
    with RosHarness(executor="events") as ros:
        node = ros.start_node(RobotKinematicsNode, namespace="/h", parameters={"robot": "2r"})
        assert node.context is ros.context
        assert node.get_parameter("executor").value == "events"
        assert ros.context.get_domain_id() == ros.domain_id
        ros.stop_node(node)
        assert node not in ros.nodes
    assert not ros.context.ok()
