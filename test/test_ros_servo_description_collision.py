"""``cooperative_servo`` with a robot from its ``robot_description`` topic gets that URDF's
``<collision>`` shapes, as a URDF file does (collision/parameters.py
``description_reader``; docs/collision.md, "URDF").

The UR5 of example-robot-data, its text latched on ``/tool/robot_description`` (its meshes are
``package://example-robot-data/robots/...``, found through ``mesh_search_paths``, or the ament
index where example-robot-data is a ROS package; a text has no file directory). Every shape is
placed by the scene and compared with Pinocchio's own reading of the same URDF and meshes
(``buildGeomFromUrdf`` + ``updateGeometryPlacements``) at random configurations. Without
``mesh_search_paths`` a mesh of a package nothing knows refuses the description with one line
naming it, and the node waits on; with ``collision_check`` false no mesh is read at all.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    example_robots_directory,
    pinocchio_configuration,
)
from std_msgs.msg import String
from test_ros_robot_description import LATCHED, values_of, wait_for_status

from coop_kinematics.description_rules import DescriptionState
from coop_kinematics.model.collision import ConvexMesh
from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.testing import RosHarness

SHARE = example_robots_directory().parents[1]  # holds example-robot-data/robots/...


def servo_parameters(**extra) -> dict:
    base, tip, _ = example_robot_chain("ur5")
    part_base, part_tip, _ = example_robot_chain("panda")
    return {"tool_robot": "", "tool_base_link": base, "tool_tip_link": tip,
            "part_robot": str(example_robot_urdf("panda")), "part_base_link": part_base,
            "part_tip_link": part_tip, "part_base_pose": [0.9, 0.0, 0.0, 0.0, 0.0, math.pi],
            "tool_velocity_limits": [1.0], "part_velocity_limits": [1.0],
            "diagnostics_period": 0.05, **extra}


def test_a_robot_from_its_topic_gets_its_urdf_collision_shapes_placed_as_pinocchio_does():
    urdf_path = example_robot_urdf("ur5")
    base, _, n = example_robot_chain("ur5")
    with RosHarness() as ros:
        publisher = ros.publisher("/tool/robot_description", String, LATCHED)
        publisher.publish(String(data=urdf_path.read_text()))
        node = ros.start_node(functools.partial(CooperativeServoNode, start_timer=False),
                              parameters=servo_parameters(mesh_search_paths=[str(SHARE)]))
        ros.wait_until(lambda: node.servo is not None, 60.0, "the servo built from the topic")
        scene = node.servo.collision
        tool = node.robots["tool"]
    bodies = tool.model.collision_bodies
    meshes = [body for body in bodies if isinstance(body.shape, ConvexMesh)]
    assert len(bodies) == 8 and len(meshes) == 7  # base to wrist 3 meshes, ee_link a box
    assert {f"tool/{body.name}" for body in bodies} <= set(scene.names)
    full = pin.buildModelFromUrdf(str(urdf_path))
    geometry = pin.buildGeomFromUrdf(full, str(urdf_path), pin.COLLISION,
                                     package_dirs=[str(SHARE)])
    data, geometry_data = full.createData(), geometry.createData()
    rng = np.random.default_rng(5)
    q_part = np.zeros(7)
    for _ in range(4):
        q = rng.uniform(-math.pi, math.pi, n)
        q_pin = pinocchio_configuration(full, tool.joint_names, q)
        pin.framesForwardKinematics(full, data, q_pin)
        pin.updateGeometryPlacements(full, data, geometry, geometry_data, q_pin)
        world_from_pinocchio = np.linalg.inv(data.oMf[full.getFrameId(base)].homogeneous)
        poses = scene.body_poses(q, q_part)  # the tool base is the world (tool_base_pose 0)
        for body in bodies:
            reference = geometry_data.oMg[geometry.getGeometryId(f"{body.link}_0")]
            np.testing.assert_allclose(poses[f"tool/{body.name}"],
                                       world_from_pinocchio @ reference.homogeneous,
                                       rtol=0, atol=1e-12, err_msg=body.name)
    for body in meshes:  # the hull's vertices are vertices of Pinocchio's mesh
        shape = geometry.geometryObjects[geometry.getGeometryId(f"{body.link}_0")]
        points = np.array(shape.geometry.vertices()) * shape.meshScale
        gaps = np.linalg.norm(body.shape.vertices[:, None] - points[None], axis=2).min(axis=1)
        assert gaps.max() < 1e-12, body.name


def test_a_mesh_not_found_refuses_the_description_in_one_line_and_collision_off_reads_none():
    suffix = "/cooperative_servo: cooperative_servo"
    # a package that no ament index knows (example-robot-data may be a ROS package elsewhere)
    text = example_robot_urdf("ur5").read_text().replace("package://example-robot-data/",
                                                          "package://no_such_package/")
    with RosHarness() as ros:
        diagnostics = ros.collect("/diagnostics", DiagnosticArray)
        publisher = ros.publisher("/tool/robot_description", String, LATCHED)
        publisher.publish(String(data=text))
        node = ros.start_node(functools.partial(CooperativeServoNode, start_timer=False),
                              parameters=servo_parameters())
        source = node.descriptions["tool"]
        ros.wait_until(lambda: source.state is DescriptionState.MALFORMED, 60.0,
                       "the description refused")
        status = wait_for_status(ros, diagnostics, suffix,
                                 lambda s: s.level == DiagnosticStatus.ERROR, "the ERROR")
        assert node.servo is None and source.counts["malformed"] == 1
        problem = values_of(status)["tool.robot_description.last_problem"]
        assert problem.startswith(
            "/tool/robot_description: link 'base_link': mesh 'package://no_such_package/"
            "robots/ur_description/meshes/ur5/collision/base.stl' not found (looked in ")
        assert "set mesh_search_paths" in problem and "\n" not in problem
        without = ros.start_node(functools.partial(CooperativeServoNode, start_timer=False),
                                 namespace="/off", parameters=servo_parameters(
                                     collision_check=False))
        off_publisher = ros.publisher("/off/tool/robot_description", String, LATCHED)
        off_publisher.publish(String(data=text))
        ros.wait_until(lambda: without.servo is not None, 60.0, "the servo without collision")
        assert without.servo.collision is None
        assert without.robots["tool"].model.collision_bodies == ()
