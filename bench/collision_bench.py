"""Collision benchmarks (issue 20, "Speed"), for UR5 + Panda with their URDF collision shapes
(convex hulls of the meshes; 230 checked pairs) and for 3TR + 2R with their built-in shapes,
each at a configuration where some pairs are within the influence distance (rows to build):

- ``bench_collision``: CPU of one ``CollisionScene.damper_rows`` query (the call the servo
  makes every period), against ``CollisionScene.distances`` at the same configuration, coal's
  distance of every checked pair without the broadphase (what the query would cost without
  it), measured in the same run;
- ``bench_collision_step``: CPU of the whole servo period with that scene as its collision
  source (``CooperativeServo.step``: relative kinematics, the query, the constrained solve),
  against the same step without a collision source in the same run, and against the 300 µs
  aim; with the query's share of the step.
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
from coop_kinematics.servo import twist_command

# UR5 + Panda near each other without touching (closest pair 13.8 mm, tool forearm to part
# hand; 17 pairs within d_i): a twist along x there needs the spare joints (the stage-2 QP)
ARM_NEAR = (np.array([0.226, -1.132, 1.433, -2.111, -1.547, 0.181]),
            np.array([0.309, -0.161, -0.826, -2.147, 0.019, 2.133, 1.281]))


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


def bench_collision_step(calls: int, repeats: int) -> list[Row]:
    """Median CPU µs of ``CooperativeServo.step`` with a ``CollisionScene`` against the step
    without a collision source, and the query's share (see the module docstring)."""
    from servo_bench import SECOND, _arm_servo, _seed_servo

    now = 10 * SECOND
    rows = []
    cases = (("UR5 + Panda, URDF shapes", _arm_scene, _arm_servo, ARM_NEAR,
              [0.05, 0.0, 0.0, 0.0, 0.0, 0.0]),
             ("3tr + 2r, built-in shapes", _seed_scene, _seed_servo, None,
              [0.01, -0.005, 0.008, 0.02, -0.03, 0.05]))
    for label, make_scene, make_servo, q_near, v in cases:
        scene, q_tool, q_part = make_scene()
        if q_near is not None:
            q_tool, q_part = q_near
        servos = {"without": make_servo()[0], "with": make_servo(scene)[0]}
        for servo in servos.values():
            servo.accept(twist_command(now, "part", v, "part", "tool"), now)
            for _ in range(1000):  # past the acceleration ramp from rest
                step = servo.step(now, q_tool, q_part, True)
        dampers = scene.damper_rows(q_tool, q_part)
        if not dampers.pairs or step.state.value != "tracking" or step.task_scale != 1.0:
            raise AssertionError(f"collision step {label}: {len(dampers.pairs)} rows, state "
                                 f"{step.state.value}, s* {step.task_scale}")
        times = compare_cpu({
            **{name: lambda servo=servo, q_tool=q_tool, q_part=q_part:
               servo.step(now, q_tool, q_part, True) for name, servo in servos.items()},
            "query": lambda scene=scene, q_tool=q_tool, q_part=q_part:
                scene.damper_rows(q_tool, q_part),
        }, max(1, calls // 5), repeats)
        what = (f"{label}: CooperativeServo.step with its CollisionScene, "
                f"{len(scene.pairs)} checked pairs, {len(dampers.pairs)} rows, solve path "
                f"{step.path.value}, {step.active_constraints} active, s* 1")
        rows.append(Row("collision", what, times["with"], times["without"], "µs/period", "",
                        "reference: the same step without a collision source"))
        rows.append(Row("collision", f"{label}: the same step against the 300 µs aim",
                        times["with"], 300.0, "µs/period", "<= 1x"))
        rows.append(Row("collision", f"{label}: the query alone (damper_rows) in that step",
                        times["query"], times["with"], "µs/query", "",
                        "reference: the whole step (ratio = the query's share)"))
    return rows
