"""Collision benchmark: CPU of one ``CollisionScene.damper_rows`` query (the call the servo
makes every period), for UR5 + Panda with their URDF collision shapes (convex hulls of the
meshes; 230 checked pairs) and for 3TR + 2R with their built-in shapes, each at a
configuration where some pairs are within the influence distance (rows to build).

Reference, measured in the same run: ``CollisionScene.distances`` at the same configuration,
coal's distance of every checked pair without the broadphase (what the query would cost
without it). The target is a fraction of the servo step's 300 µs budget (issue 20).
"""

from __future__ import annotations

import math

import numpy as np
from kernels import Row, compare_cpu
from pinocchio_reference import example_robot_chain, example_robot_urdf

from coop_kinematics import load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.model.urdf_collision import model_with_collision_from_urdf_file
from coop_kinematics.parameters import base_pose_matrix
from coop_kinematics.ros.servo_demo import PART_BASE


def _arm_scene() -> tuple[CollisionScene, np.ndarray, np.ndarray]:
    robots = [load_robot(model_with_collision_from_urdf_file(
        example_robot_urdf(name), *example_robot_chain(name)[:2])) for name in ("ur5", "panda")]
    scene = CollisionScene(*robots, np.eye(4), base_pose_matrix([0.9, 0, 0, 0, 0, math.pi]),
                           robots[0].model.collision_bodies, robots[1].model.collision_bodies)
    return (scene, np.array([0.3, -1.2, 1.5, -1.8, -1.5, 0.2]),
            np.array([0.1, 0.3, -0.2, -2.0, 0.1, 2.2, 0.5]))


def _seed_scene() -> tuple[CollisionScene, np.ndarray, np.ndarray]:
    tool, part = load_robot("3tr"), load_robot("2r")
    scene = CollisionScene(tool, part, np.eye(4), base_pose_matrix(PART_BASE),
                           tool.model.collision_bodies, part.model.collision_bodies)
    # the tool point driven 0.43 m toward the part robot and 0.5 m down, the table tilted:
    # the spindle 17 mm and the arm 49 mm from the table (two rows)
    return scene, np.array([-0.01, 0.5, 0.43, -0.85]), np.array([0.21, -1.07])


def bench_collision(calls: int, repeats: int) -> list[Row]:
    """Median CPU µs of damper_rows against distances (all pairs, no broadphase)."""
    rows = []
    for label, make in (("UR5 + Panda, URDF shapes", _arm_scene),
                        ("3tr + 2r, built-in shapes", _seed_scene)):
        scene, q_tool, q_part = make()
        dampers = scene.damper_rows(q_tool, q_part)
        if not dampers.pairs:
            raise AssertionError(f"collision {label}: no pair within reach at the benchmark "
                                 "configuration")
        times = compare_cpu({
            "all pairs": lambda scene=scene, q_tool=q_tool, q_part=q_part:
                scene.distances(q_tool, q_part),
            "rows": lambda scene=scene, q_tool=q_tool, q_part=q_part:
                scene.damper_rows(q_tool, q_part),
        }, max(1, calls // 10), repeats)
        what = (f"{label}: damper_rows, {len(scene.pairs)} checked pairs, "
                f"{len(dampers.pairs)} rows")
        rows.append(Row("collision", what, times["rows"], times["all pairs"], "µs/query", "",
                        "reference: coal distance of every checked pair (no broadphase)"))
        rows.append(Row("collision", f"{label}: the same against the 300 µs servo step",
                        times["rows"], 300.0, "µs/query", "a fraction (< 0.5x)"))
    return rows
