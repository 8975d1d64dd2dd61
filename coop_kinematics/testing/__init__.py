"""Launch-free pytest harness for the package's nodes (see ``harness``'s docstring).

``RosHarness`` runs nodes in-process on an isolated context and domain, publishes
JointState, waits for matching, collects messages by topic and shuts down cleanly;
``joint_state(...)`` builds a JointState. ``isolation`` (ROS-free) reserves domain ids.

Example::

    with RosHarness() as ros:
        ros.start_node(RobotKinematicsNode, parameters={"robot": "3r"}, namespace="/arm")
        poses = ros.collect("/arm/pose", PoseStamped)
        states = ros.publisher("/arm/joint_states")
        ros.wait_for_matching(states, poses)
        states.publish(joint_state(["q1", "q2", "q3"], [0.0, 0.0, 0.0], stamp_ns=1))
        (pose,) = poses.wait_for(1)
"""

from coop_kinematics.testing.harness import Collector, RosHarness, joint_state

__all__ = ["Collector", "RosHarness", "joint_state"]
