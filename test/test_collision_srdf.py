"""SRDF: ``<disable_collisions>``, ``<disable_default_collisions>`` and ``<enable_collisions>``
read as MoveIt reads them (model/srdf.py; docs/collision.md, "SRDF").

The rule, from MoveIt's ``AllowedCollisionMatrix(const srdf::Model&)`` (moveit2
``moveit_core/collision_detection/src/collision_matrix.cpp``), written out here by hand: a pair
is off when ``disable_collisions`` names it, or when ``enable_collisions`` does not and one of
its links is a ``disable_default_collisions`` link. A real MoveIt SRDF
(test/data/srdf/panda_moveit_resources.srdf, the collision part of moveit_resources'
panda.srdf) is checked against Pinocchio's own SRDF reader (``removeCollisionPairs``), and
rewritten with defaults and re-enabled pairs it turns off the same pairs.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from pinocchio_reference import example_robot_chain, example_robot_urdf, example_robots_directory

from coop_kinematics import RobotFileError, load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.model.srdf import srdf_disabled_pairs
from coop_kinematics.model.urdf_collision import model_with_collision_from_urdf_file

MOVEIT_PANDA = Path(__file__).parent / "data" / "srdf" / "panda_moveit_resources.srdf"


def pairs(*names: str) -> set[frozenset[str]]:
    """``pairs("a b", "a c")``: sets of two link names."""
    return {frozenset(name.split()) for name in names}


def srdf(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "r.srdf"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="r">\n{body}\n</robot>\n')
    return path


@pytest.fixture(scope="module")
def panda():
    base, tip, _ = example_robot_chain("panda")
    return load_robot(model_with_collision_from_urdf_file(example_robot_urdf("panda"), base, tip))


def pinocchio_disabled_link_pairs(srdf_path: Path) -> tuple[set, set]:
    """The link pairs that Pinocchio's ``removeCollisionPairs`` takes out of all its pairs
    of the Panda's collision geometries (its own URDF and SRDF readers), and the link pairs
    that ``addAllCollisionPairs`` never adds (geometries on one Pinocchio joint)."""
    urdf = str(example_robot_urdf("panda"))
    model = pin.buildModelFromUrdf(urdf)
    geometry = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION,
                                     [str(example_robots_directory().parent.parent)])
    objects = geometry.geometryObjects
    link = [model.frames[g.parentFrame].name for g in objects]

    def link_pairs() -> set[frozenset[str]]:
        return {frozenset((link[p.first], link[p.second])) for p in geometry.collisionPairs}

    geometry.addAllCollisionPairs()
    every = link_pairs()
    same_joint = {frozenset((link[i], link[j]))
                  for i, j in itertools.combinations(range(len(objects)), 2)
                  if objects[i].parentJoint == objects[j].parentJoint and link[i] != link[j]}
    pin.removeCollisionPairs(model, geometry, str(srdf_path))
    return every - link_pairs(), same_joint


def test_a_real_moveit_srdf_turns_off_the_pairs_pinocchio_turns_off(panda):
    links = {body.link for body in panda.model.collision_bodies}
    ours = srdf_disabled_pairs(MOVEIT_PANDA, links)
    assert len(ours) == 34  # every pair of the file names two links with shapes
    removed, same_joint = pinocchio_disabled_link_pairs(MOVEIT_PANDA)
    assert same_joint == pairs("panda_link7 panda_hand")  # fixed to joint 7: never a pair
    assert ours - same_joint == removed


def test_the_same_srdf_written_with_defaults_and_re_enabled_pairs_turns_off_the_same(
        panda, tmp_path: Path):
    """moveit_resources' pairs, rewritten: panda_link0 and panda_hand disabled by default,
    and re-enabled against every link the original checks them with; the other pairs kept."""
    links = sorted({body.link for body in panda.model.collision_bodies})
    original = srdf_disabled_pairs(MOVEIT_PANDA, links)
    defaults = ("panda_link0", "panda_hand")
    lines = [f'<disable_default_collisions link="{link}"/>' for link in defaults]
    for first, second in itertools.combinations(links, 2):
        pair = frozenset((first, second))
        if pair.isdisjoint(defaults):
            if pair in original:
                lines.append(f'<disable_collisions link1="{first}" link2="{second}"/>')
        elif pair not in original:
            lines.append(f'<enable_collisions link1="{first}" link2="{second}"/>')
    rewritten = srdf(tmp_path, "\n".join(lines))
    assert "disable_collisions link1=\"panda_link0\"" not in rewritten.read_text()
    assert srdf_disabled_pairs(rewritten, links) == original


@pytest.mark.parametrize(("body", "off"), [
    # a default link: every pair with it
    ('<disable_default_collisions link="a"/>', pairs("a b", "a c", "a d")),
    # ... except the pairs enable_collisions names
    ('<disable_default_collisions link="a"/><enable_collisions link1="b" link2="a"/>',
     pairs("a c", "a d")),
    # disable_collisions wins over enable_collisions, wherever it is in the file
    ('<disable_collisions link1="a" link2="b"/><disable_default_collisions link="a"/>'
     '<enable_collisions link1="a" link2="b"/>', pairs("a b", "a c", "a d")),
    ('<enable_collisions link1="c" link2="d"/><disable_collisions link1="d" link2="c"/>',
     pairs("c d")),
    # enable_collisions without a default changes nothing
    ('<enable_collisions link1="c" link2="d"/>', set()),
    # two default links: their pair too, unless re-enabled
    ('<disable_default_collisions link="a"/><disable_default_collisions link="b"/>',
     pairs("a b", "a c", "a d", "b c", "b d")),
    ('<disable_default_collisions link="a"/><disable_default_collisions link="b"/>'
     '<enable_collisions link1="a" link2="b"/>', pairs("a c", "a d", "b c", "b d")),
    # names are trimmed (srdfdom's boost::trim_copy); a link without shapes has no pairs
    ('<disable_default_collisions link=" c "/><disable_default_collisions link="x"/>',
     pairs("a c", "b c", "c d")),
])
def test_moveits_precedence_hand_written_cases(tmp_path: Path, body: str, off: set):
    path = srdf(tmp_path, body)
    assert srdf_disabled_pairs(path, {"a", "b", "c", "d"}) == off
    assert srdf_disabled_pairs(path, {"a", "b", "c", "d"}, "tool/") == {
        frozenset("tool/" + name for name in pair) for pair in off}


def test_a_default_link_keeps_its_pairs_with_the_other_robot_and_the_obstacles(tmp_path: Path):
    """UR5 (tool) + Panda (part): an SRDF turning off every pair of the UR5's forearm by
    default removes its pairs with the UR5's own links, and no pair with the Panda."""
    base, tip, _ = example_robot_chain("ur5")
    ur5 = load_robot(model_with_collision_from_urdf_file(example_robot_urdf("ur5"), base, tip))
    base, tip, _ = example_robot_chain("panda")
    panda = load_robot(model_with_collision_from_urdf_file(example_robot_urdf("panda"), base,
                                                           tip))
    part_base = np.eye(4)
    part_base[:3, :3] = [[-1, 0, 0], [0, -1, 0], [0, 0, 1]]
    part_base[:3, 3] = [0.9, 0.0, 0.0]
    path = srdf(tmp_path, '<disable_default_collisions link="forearm_link"/>'
                          '<enable_collisions link1="forearm_link" link2="tool0"/>')
    links = {body.link for body in ur5.model.collision_bodies}
    off = srdf_disabled_pairs(path, links, "tool/")
    assert off == {frozenset(("tool/forearm_link", "tool/" + link))
                   for link in links - {"forearm_link"}}
    scene = [CollisionScene(ur5, panda, np.eye(4), part_base, ur5.model.collision_bodies,
                            panda.model.collision_bodies, disabled_pairs=disabled)
             for disabled in ((), off)]
    before, after = ({frozenset(pair) for pair in s.pairs} for s in scene)
    removed = before - after
    assert removed and all(pair in off for pair in removed)
    forearm_part = {p for p in after if "tool/forearm_link" in p
                    and any(name.startswith("part/") for name in p)}
    assert len(forearm_part) == len({b.name for b in panda.model.collision_bodies})


@pytest.mark.parametrize(("body", "message"), [
    ('<disable_default_collisions/>', "<disable_default_collisions> (line 3): needs link"),
    ('<enable_collisions link1="a"/>', "<enable_collisions> (line 3): needs link1 and link2"),
    ('<enable_collisions link1="a" link2=" a"/>',
     "<enable_collisions> (line 3): link1 and link2 are both 'a'"),
])
def test_srdf_collision_element_errors_are_one_line(tmp_path: Path, body: str, message: str):
    path = srdf(tmp_path, body)
    with pytest.raises(RobotFileError) as error:
        srdf_disabled_pairs(path)
    assert str(error.value) == f"{path}: {message}"
