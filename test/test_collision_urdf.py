"""A URDF's <collision> shapes (coop_kinematics/model/urdf_collision.py) against Pinocchio.

Placements: every shape's pose, ours (the chain frame's pose from ``robot.kinematics`` times the
body's origin) against Pinocchio's own reading of the same URDF (``buildGeomFromUrdf`` +
``updateGeometryPlacements``, off-chain joints at their neutral value), in base_link, at random
configurations, to 1e-12. Meshes: our convex hull's vertices are vertices of Pinocchio's mesh
and contain all of it. Then the primitive shapes, mesh lookup and errors, on small URDFs
written here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    example_robots_directory,
    pinocchio_configuration,
)

from coop_kinematics import load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.model import RobotFileError
from coop_kinematics.model.collision import Box, Capsule, ConvexMesh, Cylinder, Sphere
from coop_kinematics.model.urdf_collision import model_with_collision_from_urdf_file


def pinocchio_name(bodies, body) -> str:
    """Pinocchio names a link's k-th collision geometry '<link>_<k>'."""
    same_link = [b for b in bodies if b.link == body.link]
    return f"{body.link}_{same_link.index(body)}"


@pytest.mark.parametrize("name", ["ur5", "panda", "ur10", "kinova", "z1"])
def test_placements_match_pinocchio(name: str):
    base, tip, n = example_robot_chain(name)
    urdf = example_robot_urdf(name)
    robot = load_robot(model_with_collision_from_urdf_file(urdf, base, tip))
    bodies = robot.model.collision_bodies
    assert bodies
    full = pin.buildModelFromUrdf(str(urdf))
    geometry = pin.buildGeomFromUrdf(full, str(urdf), pin.COLLISION,
                                     package_dirs=[str(example_robots_directory().parents[1])])
    data, geometry_data = full.createData(), geometry.createData()
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, n)
        q_pin = pinocchio_configuration(full, robot.joint_names, q)
        pin.framesForwardKinematics(full, data, q_pin)
        pin.updateGeometryPlacements(full, data, geometry, geometry_data, q_pin)
        base_inverse = np.linalg.inv(data.oMf[full.getFrameId(base)].homogeneous)
        for body in bodies:
            frame = np.eye(4) if body.frame == 0 else robot.kinematics(
                q, frame=body.frame, method="reference").pose
            index = geometry.getGeometryId(pinocchio_name(bodies, body))
            assert index < len(geometry.geometryObjects), body.name
            reference = base_inverse @ geometry_data.oMg[index].homogeneous
            np.testing.assert_allclose(frame @ body.origin, reference, atol=1e-12,
                                       err_msg=f"{name} {body.name}")
    # every geometry of a link below base_link is one of ours
    base_id = full.getFrameId(base)
    below = {g.name for g in geometry.geometryObjects if _below(full, g.parentFrame, base_id)}
    assert below == {pinocchio_name(bodies, body) for body in bodies}


def _below(model: pin.Model, frame_id: int, base_id: int) -> bool:
    """True when base_id is the frame itself or one of its ancestors (parentFrame chain)."""
    while frame_id != base_id:
        if frame_id == 0:
            return False
        frame_id = model.frames[frame_id].parentFrame
    return True


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_mesh_hulls_are_the_hulls_of_pinocchios_meshes(name: str):
    base, tip, _ = example_robot_chain(name)
    urdf = example_robot_urdf(name)
    bodies = model_with_collision_from_urdf_file(urdf, base, tip).collision_bodies
    geometry = pin.buildGeomFromUrdf(pin.buildModelFromUrdf(str(urdf)), str(urdf), pin.COLLISION,
                                     package_dirs=[str(example_robots_directory().parents[1])])
    meshes = [b for b in bodies if isinstance(b.shape, ConvexMesh)]
    assert len(meshes) >= 7
    for body in meshes:
        obj = geometry.geometryObjects[geometry.getGeometryId(pinocchio_name(bodies, body))]
        mesh = obj.geometry
        points = np.array(mesh.vertices()) * obj.meshScale
        hull = body.shape.vertices
        # every hull vertex is a mesh vertex
        gaps = np.linalg.norm(hull[:, None, :] - points[None, :, :], axis=2).min(axis=1)
        assert gaps.max() < 1e-12
        # every mesh vertex is inside the hull: behind every hull face's plane
        faces = hull[body.shape.faces]
        normals = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        heights = (points[:, None, :] - faces[None, :, 0]) @ np.eye(3)
        assert (np.einsum("pfi,fi->pf", heights, normals).max()) < 1e-9


def test_ur5_and_panda_check_at_least_60_pairs():
    """UR5 (tool) + Panda (part) with their URDF shapes: the 8 x 17 tool-part pairs but the
    two bases, and the self pairs of links two frames or more apart."""
    tool_base, tool_tip, _ = example_robot_chain("ur5")
    part_base, part_tip, _ = example_robot_chain("panda")
    tool = load_robot(model_with_collision_from_urdf_file(example_robot_urdf("ur5"), tool_base,
                                                          tool_tip))
    part = load_robot(model_with_collision_from_urdf_file(example_robot_urdf("panda"), part_base,
                                                          part_tip))
    base = np.eye(4)
    base[:3, 3] = [1.0, 0.0, 0.0]
    scene = CollisionScene(tool, part, np.eye(4), base, tool.model.collision_bodies,
                           part.model.collision_bodies)
    tool_bodies, part_bodies = len(tool.model.collision_bodies), len(part.model.collision_bodies)
    assert (tool_bodies, part_bodies) == (8, 17)
    cross = [p for p in scene.pairs if p[0].startswith("tool/") and p[1].startswith("part/")]
    assert len(cross) == 8 * 17 - 1  # not the two bases: nothing moves them
    # UR5 self pairs: frames 0..6 with 1 + 1 + 1 + 1 + 1 + 1 + 2 bodies; |i - j| >= 2
    ur5_frames = [0, 1, 2, 3, 4, 5, 6, 6]
    expected = sum(1 for i in range(8) for j in range(i + 1, 8)
                   if abs(ur5_frames[i] - ur5_frames[j]) >= 2 and ur5_frames[j] > 0)
    tool_self = [p for p in scene.pairs if p[0].startswith("tool/") and p[1].startswith("tool/")]
    assert len(tool_self) == expected
    assert len(scene.pairs) >= 60


# -- small URDFs written here --------------------------------------------------------------

URDF = """<?xml version="1.0"?>
<robot name="two">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>
  <link name="l1">
    <collision><origin xyz="0 0 0.2" rpy="0 0 0.5"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry></collision>
    <collision><geometry><sphere radius="0.07"/></geometry></collision>
  </link>
  <link name="flange">
    <collision><origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.03" length="0.2"/></geometry></collision>
  </link>
  <link name="l2">{mesh}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="fix" type="fixed"><parent link="l1"/><child link="flange"/>
    <origin xyz="0 0 0.4" rpy="0.3 0 0"/></joint>
  <joint name="j2" type="revolute"><parent link="flange"/><child link="l2"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>
"""

CUBE_OBJ = "".join(f"v {x} {y} {z}\n" for x in (0, 1) for y in (0, 1) for z in (0, 1)) + """\
f 1 2 4 3
f 5 7 8 6
f 1 5 6 2
f 3 4 8 7
f 1 3 7 5
f 2 6 8 4
"""


def write_urdf(tmp_path: Path, mesh: str = "") -> Path:
    path = tmp_path / "robots" / "two" / "urdf" / "two.urdf"
    path.parent.mkdir(parents=True)
    path.write_text(URDF.format(mesh=mesh))
    return path


def test_primitives_frames_and_fixed_joints(tmp_path: Path):
    path = write_urdf(tmp_path)
    model = model_with_collision_from_urdf_file(path, "base", "l2")
    base, cylinder, sphere, capsule = model.collision_bodies
    assert [b.name for b in model.collision_bodies] == ["base", "l1_0", "l1_1", "flange"]
    assert (base.frame, cylinder.frame, sphere.frame, capsule.frame) == (0, 1, 1, 1)
    assert isinstance(base.shape, Box) and base.shape.size.tolist() == [0.2, 0.2, 0.1]
    assert cylinder.shape == Cylinder(0.05, 0.4) and sphere.shape == Sphere(0.07)
    assert capsule.shape == Capsule(0.03, 0.2) and capsule.link == "flange"
    # frame {1} is l1's frame (origin 0.1 up); the flange is 0.4 above it, turned 0.3 about x
    np.testing.assert_allclose(cylinder.origin[:3, 3], [0.0, 0.0, 0.2], atol=1e-15)
    c, s = math.cos(0.3), math.sin(0.3)
    np.testing.assert_allclose(capsule.origin[:3, 3], [0.1, 0.0, 0.4], atol=1e-15)
    np.testing.assert_allclose(capsule.origin[:3, 2], [1.0, 0.0, 0.0] @ np.eye(3), atol=1e-15)
    assert capsule.origin[1, 1] == pytest.approx(c) and capsule.origin[2, 1] == pytest.approx(s)


@pytest.mark.parametrize("how", ["package", "search path", "relative", "file"])
def test_meshes_are_found_and_reduced_to_their_hull(tmp_path: Path, how: str):
    meshes = tmp_path / "robots" / "two" / "meshes"
    meshes.mkdir(parents=True)
    (meshes / "cube.obj").write_text(CUBE_OBJ)
    other = tmp_path / "elsewhere" / "two_pkg" / "meshes"
    other.mkdir(parents=True)
    (other / "cube.obj").write_text(CUBE_OBJ)
    filename, search = {
        "package": ("package://two/meshes/cube.obj", ()),  # the URDF's parents hold 'two'
        "search path": ("package://two_pkg/meshes/cube.obj", (tmp_path / "elsewhere",)),
        "relative": ("../meshes/cube.obj", ()),
        "file": (f"file://{meshes / 'cube.obj'}", ()),
    }[how]
    mesh = (f'<collision><geometry><mesh filename="{filename}" scale="0.1 0.2 0.3"/>'
            "</geometry></collision>")
    path = write_urdf(tmp_path, mesh)
    model = model_with_collision_from_urdf_file(path, "base", "l2", mesh_search_paths=search)
    body = model.collision_bodies[-1]
    assert body.name == "l2" and body.frame == 2
    assert isinstance(body.shape, ConvexMesh)
    corners = {tuple(v) for v in np.round(body.shape.vertices, 12)}
    assert corners == {(x, y, z) for x in (0.0, 0.1) for y in (0.0, 0.2) for z in (0.0, 0.3)}
    assert body.shape.faces.shape == (12, 3)


@pytest.mark.parametrize(("mesh", "message"), [
    ('<collision><geometry><mesh filename="package://nowhere/m.stl"/></geometry></collision>',
     "link 'l2': mesh 'package://nowhere/m.stl' not found (looked in "),
    ('<collision><geometry><cone radius="1"/></geometry></collision>',
     "link 'l2': unknown <geometry> shape <cone> (line "),
    ("<collision><origin xyz='0 0'/><geometry><sphere radius='1'/></geometry></collision>",
     "link 'l2': <origin> xyz '0 0' is not 3 numbers (line "),
    ("<collision><geometry><sphere radius='-1'/></geometry></collision>",
     "link 'l2': sphere radius must be a finite number > 0, got -1.0 (line "),
    ("<collision><geometry><cylinder radius='1'/></geometry></collision>",
     "link 'l2': <cylinder> has no length (line "),
    ("<collision/>", "link 'l2': <collision> (line "),
    ('<collision><geometry><mesh filename="two.urdf"/></geometry></collision>',
     "link 'l2': mesh "),
])
def test_bad_collision_elements_are_one_line_errors(tmp_path: Path, mesh: str, message: str):
    path = write_urdf(tmp_path, mesh)
    with pytest.raises(RobotFileError) as error:
        model_with_collision_from_urdf_file(path, "base", "l2")
    text = str(error.value)
    assert text.startswith(f"{path}: {message}"), text
    assert "\n" not in text


def test_the_broadphase_never_drops_a_ur5_panda_pair_within_reach():
    """UR5 + Panda facing each other 0.9 m apart: over random configurations the pairs with
    rows are exactly the checked pairs closer than d_i by coal (no broadphase)."""
    robots = []
    for name in ("ur5", "panda"):
        base, tip, _ = example_robot_chain(name)
        robots.append(load_robot(model_with_collision_from_urdf_file(example_robot_urdf(name),
                                                                     base, tip)))
    part_base = np.eye(4)
    part_base[:3, :3] = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]
    part_base[:3, 3] = [0.9, 0.0, 0.0]
    scene = CollisionScene(*robots, np.eye(4), part_base, robots[0].model.collision_bodies,
                           robots[1].model.collision_bodies)
    rng = np.random.default_rng(8)
    within = 0
    for _ in range(40):
        q_tool, q_part = rng.uniform(-2.5, 2.5, 6), rng.uniform(-2.5, 2.5, 7)
        rows = scene.damper_rows(q_tool, q_part)
        near = {pair for pair, d in scene.distances(q_tool, q_part).items() if d < 0.05}
        assert set(rows.pairs) == near
        within += len(near)
    assert within >= 40
