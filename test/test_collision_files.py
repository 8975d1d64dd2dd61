"""Cell files, tool / workpiece shape rows and SRDF disabled pairs (model/cell_file.py,
model/srdf.py): what they read, and one-line errors naming the file and the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pinocchio_reference import example_robot_chain, example_robot_urdf, example_robots_directory

from coop_kinematics import load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.model import RobotFileError
from coop_kinematics.model.cell_file import cell_from_yaml_text, load_cell_file, tip_bodies
from coop_kinematics.model.collision import WORLD, Box, Cylinder, HalfSpace, Sphere
from coop_kinematics.model.srdf import srdf_disabled_pairs
from coop_kinematics.model.urdf_collision import model_with_collision_from_urdf_file

CELL = """
description: a floor, a table and a post
obstacles:
  - {name: floor, shape: plane, normal: [0, 0, 2], offset: 0.2}
  - {name: table, shape: box, size: [1.6, 0.8, 0.05], xyz: [0.6, 0, 0.375]}
  - {name: post, shape: cylinder, radius: 0.05, length: 1.2, xyz: [1, 0.8, 0.6],
     rpy: [pi/2, 0, 0]}
"""


def test_cell_file_obstacles(tmp_path: Path):
    path = tmp_path / "cell.yaml"
    path.write_text(CELL)
    floor, table, post = load_cell_file(path)
    assert (floor.frame, table.frame, post.frame) == (WORLD, WORLD, WORLD)
    assert isinstance(floor.shape, HalfSpace)
    np.testing.assert_allclose(floor.shape.normal, [0, 0, 1], atol=0)
    assert floor.shape.offset == 0.1  # normal . x <= offset, both scaled to a unit normal
    assert isinstance(table.shape, Box) and table.shape.size.tolist() == [1.6, 0.8, 0.05]
    np.testing.assert_allclose(table.origin[:3, 3], [0.6, 0.0, 0.375], atol=0)
    assert post.shape == Cylinder(0.05, 1.2)
    np.testing.assert_allclose(post.origin[:3, 2], [0.0, -1.0, 0.0], atol=1e-15)


@pytest.mark.parametrize(("text", "message"), [
    ("obstacles: {floor: 1}", "cell.yaml: obstacles: must be a list of shapes"),
    ("things: []", "cell.yaml: things: unknown key (allowed: description, obstacles)"),
    ("description: x", "cell.yaml: obstacles: missing"),
    ("obstacles:\n  - {name: f, shape: plane, normal: [0, 0, 0], offset: 0}",
     "cell.yaml: obstacles[0]: half-space normal must be a non-zero 3-vector"),
    ("obstacles:\n  - {name: f, shape: plane, normal: [0, 0, 1], offset: 0, xyz: [0, 0, 1]}",
     "cell.yaml: obstacles[0].xyz: unknown key (allowed: name, normal, offset, shape)"),
    ("obstacles:\n  - {name: t, shape: box, size: [1, 1, 0]}",
     "cell.yaml: obstacles[0]: box edge length must be a finite number > 0, got 0.0"),
    ("obstacles:\n  - {name: t, shape: box, size: [1, 1, 1], frame: q1}",
     "cell.yaml: obstacles[0].frame: unknown key"),
    ("obstacles:\n  - {name: t, shape: box, size: [1, 1, 1], xyz: [0, 0, x]}",
     "cell.yaml: obstacles[0].xyz[2]: "),
    ("obstacles: [", "cell.yaml: line "),
])
def test_cell_file_errors_are_one_line_naming_file_and_key(text: str, message: str):
    with pytest.raises(RobotFileError) as error:
        cell_from_yaml_text(text, "cell.yaml")
    assert str(error.value).startswith(message) and "\n" not in str(error.value)


def test_missing_cell_file(tmp_path: Path):
    with pytest.raises(RobotFileError, match=r"cell\.yaml: no such file$"):
        load_cell_file(tmp_path / "cell.yaml")


def test_tool_shapes_from_a_parameter_string_go_on_the_tip_frame():
    tool, workpiece = tip_bodies("""
- {name: cutter, shape: cylinder, radius: 0.01, length: 0.08, xyz: [0, 0, -0.04]}
- {name: holder, shape: sphere, radius: 0.03, xyz: [0, 0, 0.03]}
""", n_joints=6, source="parameter tool_shapes")
    assert tool.frame == workpiece.frame == 7
    assert tool.shape == Cylinder(0.01, 0.08) and workpiece.shape == Sphere(0.03)
    assert tip_bodies("", 6, "parameter tool_shapes") == ()
    with pytest.raises(RobotFileError, match=r"^parameter tool_shapes: shapes\[0\]\.shape: must "
                                             r"be one of box, capsule, cylinder, sphere, got "
                                             r"'plane'$"):
        tip_bodies([{"name": "p", "shape": "plane", "normal": [0, 0, 1], "offset": 0}], 6,
                   "parameter tool_shapes")


def test_a_cell_file_floor_gives_a_row_against_the_3tr_spindle(tmp_path: Path):
    """A floor 2 cm below the 3TR's lowest tool point (q2 = 0.6 moves it down to z = 0.3): the
    spindle's bottom (the tool point) is then d = 0.02 above it, and its row says that q2
    (moving the tool down, -z) closes the gap at 1 m/m."""
    path = tmp_path / "cell.yaml"
    path.write_text("obstacles:\n  - {name: floor, shape: plane, normal: [0, 0, 1], "
                    "offset: 0.28}\n")
    tool, part = load_robot("3tr"), load_robot("2r")
    part_base = np.eye(4)
    part_base[:3, 3] = [3.0, 0.0, 0.5]
    scene = CollisionScene(tool, part, np.eye(4), part_base, tool.model.collision_bodies,
                           part.model.collision_bodies, load_cell_file(path))
    rows = scene.damper_rows(np.array([0.0, 0.6, 0.0, 0.3]), np.zeros(2))
    k = rows.pairs.index(("tool/spindle", "floor"))
    assert rows.distance[k] == pytest.approx(0.02, abs=1e-9)  # GJK, tolerance 1e-10
    np.testing.assert_allclose(rows.A[k], [0, -1, 0, 0, 0, 0], atol=1e-9)


# -- SRDF ---------------------------------------------------------------------------------

def srdf_path(name: str) -> Path:
    return example_robots_directory() / {"ur5": "ur_description/srdf/ur5.srdf",
                                         "panda": "panda_description/srdf/panda.srdf"}[name]


def test_srdf_pairs_of_the_example_robots():
    """ur5.srdf disables 10 pairs (adjacent links, and the wrists that always touch); read
    with the model's links and the scene's prefix, they remove exactly those of its self
    pairs from a UR5 + Panda scene."""
    pairs = srdf_disabled_pairs(srdf_path("ur5"))
    assert len(pairs) == 10
    assert frozenset({"wrist_1_link", "wrist_3_link"}) in pairs
    base, tip, _ = example_robot_chain("ur5")
    ur5 = load_robot(model_with_collision_from_urdf_file(example_robot_urdf("ur5"), base, tip))
    links = {body.link for body in ur5.model.collision_bodies}
    tool_pairs = srdf_disabled_pairs(srdf_path("ur5"), links, prefix="tool/")
    assert all(len(pair) == 2 and all(n.startswith("tool/") for n in pair)
               for pair in tool_pairs)
    part = load_robot("2r")
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.0]
    plain = CollisionScene(ur5, part, np.eye(4), far, ur5.model.collision_bodies, ())
    disabled = CollisionScene(ur5, part, np.eye(4), far, ur5.model.collision_bodies, (),
                              disabled_pairs=tool_pairs)
    removed = {frozenset(p) for p in plain.pairs} - {frozenset(p) for p in disabled.pairs}
    assert removed == {pair for pair in tool_pairs if frozenset(pair) in
                       {frozenset(p) for p in plain.pairs}}
    assert frozenset({"tool/wrist_1_link", "tool/wrist_3_link"}) in removed
    assert len(srdf_disabled_pairs(srdf_path("panda"))) == 35


@pytest.mark.parametrize(("text", "message"), [
    ('<robot name="r"><disable_collisions link1="a"/></robot>',
     "r.srdf: <disable_collisions> (line 1): needs link1 and link2"),
    ('<robot name="r"><disable_collisions link1="a" link2="a"/></robot>',
     "r.srdf: <disable_collisions> (line 1): link1 and link2 are both 'a'"),
    ("<group/>", "r.srdf: robot: no <robot> element at the top level"),
    ('<robot name="r"><disable_collisions link1="a" link2="b"></robot>', "r.srdf: xml: line 1"),
])
def test_srdf_errors_are_one_line(tmp_path: Path, text: str, message: str):
    path = tmp_path / "r.srdf"
    path.write_text(text)
    with pytest.raises(RobotFileError) as error:
        srdf_disabled_pairs(path)
    assert str(error.value).startswith(f"{tmp_path}/{message}"), str(error.value)
    assert "\n" not in str(error.value)


def test_srdf_pairs_outside_the_model_are_dropped(tmp_path: Path):
    path = tmp_path / "r.srdf"
    path.write_text('<robot name="r"><disable_collisions link1="a" link2="b" reason="Never"/>'
                    '<disable_collisions link1="a" link2="world"/></robot>')
    assert srdf_disabled_pairs(path, {"a", "b"}, "part/") == {frozenset({"part/a", "part/b"})}
    assert len(srdf_disabled_pairs(path)) == 2
