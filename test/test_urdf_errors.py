"""Broken URDF: each case is refused with one line naming the source and what is wrong.

Every case also says whether Pinocchio (urdfdom on tinyxml2, what robot_state_publisher
uses) refuses the same text: the XML and URDF rules we share with urdfdom are refused by both;
the chain's own limits (joint types, mimic, zero axes, limits the chain cannot use, link
choices) are refused by us only, on the chain, and Pinocchio loads those documents.
"""

from __future__ import annotations

import re
from pathlib import Path

import pinocchio as pin
import pytest
from urdf_agreement import robot_from_urdf_file, robot_from_urdf_string

from coop_kinematics import load_robot
from coop_kinematics.model.errors import RobotFileError

LINKS = '<link name="a"/><link name="b"/><link name="c"/>'
LIMIT = '<limit effort="1" velocity="1" lower="-1" upper="1"/>'
ONLY = "(only revolute, continuous, prismatic and fixed joints)"
TYPES = "(URDF types: revolute, continuous, prismatic, fixed, floating, planar)"


def joint(name: str, jtype: str, parent: str, child: str, extra: str = "",
          limit: bool = True) -> str:
    """A <joint>; revolute and prismatic ones get a <limit> unless ``limit`` is False."""
    needs_limit = limit and jtype in ("revolute", "prismatic")
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{extra}{LIMIT if needs_limit else ""}</joint>')


def robot(*parts: str, attrs: str = 'name="r"', links: str = LINKS) -> str:
    return f"<robot {attrs}>{links}{''.join(parts)}</robot>"


R_AB = joint("j1", "revolute", "a", "b")
R_BC = joint("j2", "revolute", "b", "c")
TREE = robot(R_AB, R_BC)  # a -> b -> c, one root: valid for urdfdom
AXIS_0 = '<axis xyz="0 0 0"/>'
MIMIC = '<mimic joint="j1"/>'


def with_j2(extra: str = "", jtype: str = "revolute", limit: bool = True) -> str:
    return robot(R_AB, joint("j2", jtype, "b", "c", extra, limit=limit))


def nested(depth: int) -> str:
    return robot(R_AB, R_BC, "<x>" * depth + "</x>" * depth)


# (id, text, base, tip, message, Pinocchio refuses it too)
CASES: list[tuple[str, str | bytes, str | None, str | None, str | re.Pattern[str], bool]] = [
    # -- XML, tinyxml2's rules
    ("end tag of another element", '<robot name="x"><link name="a"></robot>', None, None,
     "t.urdf: xml: line 1: <link> (line 1) is closed by </robot>", True),
    ("element never closed", '<robot name="x">\n<link name="a"/>', None, None,
     "t.urdf: xml: line 1: <robot> is never closed", True),
    ("comment never closed", TREE + "\n<!-- x", None, None,
     "t.urdf: xml: line 2: comment never closed ('-->')", True),
    ("unquoted attribute", '<robot name=r/>', None, None,
     't.urdf: xml: line 1: malformed attribute in <robot> (name="value")', True),
    ("repeated attribute", robot(R_AB, R_BC, attrs='name="r" name="s"'), None, None,
     "t.urdf: xml: line 1: attribute 'name' repeated in <robot>", True),
    ("text after the last element", TREE + "\n\ntrailing", "a", "c",
     "t.urdf: xml: line 3: text after the last element", True),
    ("element name starting with a digit", robot(R_AB, R_BC, "<1x/>"), "a", "c",
     "t.urdf: xml: line 1: '<' is not followed by an element name", True),
    ("elements nested too deep", nested(498), "a", "c",
     "t.urdf: xml: line 1: elements nested deeper than 498 levels (tinyxml2's limit)", True),
    ("UTF-16 text", TREE.encode("utf-16"), "a", "c",
     "t.urdf: xml: line 1: the text is UTF-16; urdfdom (tinyxml2) reads only UTF-8", True),
    ("empty text", "  \n ", None, None, "t.urdf: the URDF text is empty", True),
    # -- URDF, urdfdom's rules
    ("no <robot> element", "<sdf/>", None, None,
     "t.urdf: robot: no <robot> element at the top level (found <sdf>)", True),
    ("prefixed robot element", '<xacro:robot xmlns:xacro="x" name="r"/>', None, None,
     "t.urdf: robot: no <robot> element at the top level (found <xacro:robot>)", True),
    ("robot without name", robot(R_AB, R_BC, attrs='version="1.0"'), "a", "c",
     "t.urdf: robot: the <robot> element has no name attribute", True),
    ("version 1", robot(R_AB, R_BC, attrs='name="r" version="1"'), "a", "c",
     "t.urdf: robot: version '1' is not of the form 'x.y'", True),
    ("version x.0", robot(R_AB, R_BC, attrs='name="r" version="x.0"'), "a", "c",
     "t.urdf: robot: version 'x.0' is not two integers 'x.y'", True),
    ("version 2.0", robot(R_AB, R_BC, attrs='name="r" version="2.0"'), "a", "c",
     "t.urdf: robot: version '2.0' is not 1.0: ROS 2 Jazzy's urdfdom (4.x) reads only URDF 1.0",
     True),
    # Pinocchio's newer urdfdom (6.x) reads 1.1 (it adds quat_xyzw origins): Jazzy's does not
    ("version 1.1", robot(R_AB, R_BC, attrs='name="r" version="1.1"'), "a", "c",
     "t.urdf: robot: version '1.1' is not 1.0: ROS 2 Jazzy's urdfdom (4.x) reads only URDF 1.0",
     False),
    ("no link", '<robot name="r"/>', None, None,
     "t.urdf: robot: no <link> element (urdfdom needs at least one)", True),
    ("link without name", robot(R_AB, R_BC, links=LINKS + "\n<link/>"), "a", "c",
     "t.urdf: link (line 2): no name attribute", True),
    ("duplicate link", robot(R_AB, R_BC, links=LINKS + '<link name="a"/>'), "a", "c",
     "t.urdf: link 'a': declared more than once", True),
    ("joint without name", robot(R_AB, '<joint type="fixed"><parent link="b"/>'
                                 '<child link="c"/></joint>'), "a", "c",
     "t.urdf: joint (line 1): no name attribute", True),
    ("duplicate joint", robot(R_AB, joint("j1", "revolute", "b", "c")), "a", "c",
     "t.urdf: joint 'j1': declared more than once", True),
    ("joint without type", robot(R_AB, '<joint name="j2"><parent link="b"/><child link="c"/>'
                                 '</joint>'), "a", "c",
     "t.urdf: joint 'j2': no type attribute", True),
    ("unknown joint type", with_j2(jtype="ball"), "a", "c",
     f"t.urdf: joint 'j2': unknown joint type 'ball' {TYPES}", True),
    ("joint types are case-sensitive", with_j2(jtype="Revolute"), "a", "c",
     f"t.urdf: joint 'j2': unknown joint type 'Revolute' {TYPES}", True),
    ("joint without parent", robot(R_AB, '<joint name="j2" type="fixed"><child link="c"/>'
                                   '</joint>'), "a", "c",
     't.urdf: joint \'j2\': no parent link (<parent link="..."/>)', True),
    ("child link not declared", robot(R_AB, joint("j2", "revolute", "b", "q")), "a", "b",
     "t.urdf: joint 'j2': child link 'q' is not declared", True),
    ("revolute without limit", with_j2(limit=False), "a", "c",
     "t.urdf: joint 'j2': a revolute joint needs a <limit> element with effort and velocity "
     "(urdfdom refuses it without; a joint without limits is a continuous one)", True),
    ("prismatic without limit", with_j2(jtype="prismatic", limit=False), "a", "c",
     "t.urdf: joint 'j2': a prismatic joint needs a <limit> element with effort and velocity "
     "(urdfdom refuses it without; a joint without limits is a continuous one)", True),
    ("limit without velocity", with_j2('<limit effort="1"/>', limit=False), "a", "c",
     "t.urdf: joint 'j2': <limit> has no velocity (urdfdom requires effort and velocity)",
     True),
    ("limit on a fixed joint without effort",
     robot(R_AB, joint("j2", "fixed", "b", "c", '<limit velocity="1"/>')), "a", "b",
     "t.urdf: joint 'j2': <limit> has no effort (urdfdom requires effort and velocity)", True),
    ("origin not a number", with_j2('<origin xyz="1 x 0"/>'), "a", "c",
     "t.urdf: joint 'j2': origin xyz '1 x 0': 'x' is not a number", True),
    ("origin nan", with_j2('<origin xyz="nan 0 0"/>'), "a", "c",
     "t.urdf: joint 'j2': origin xyz 'nan 0 0': 'nan' is not a number", True),
    ("origin inf", with_j2('<origin rpy="0 inf 0"/>'), "a", "c",
     "t.urdf: joint 'j2': origin rpy '0 inf 0': 'inf' is not a number", True),
    ("origin beyond the double range", with_j2('<origin xyz="1e400 0 0"/>'), "a", "c",
     "t.urdf: joint 'j2': origin xyz '1e400 0 0': '1e400' is not a number", True),
    ("origin in hexadecimal", with_j2('<origin xyz="0x10 0 0"/>'), "a", "c",
     "t.urdf: joint 'j2': origin xyz '0x10 0 0': '0x10' is not a number", True),
    ("comma-separated origin", with_j2('<origin xyz="1,2,3"/>'), "a", "c",
     "t.urdf: joint 'j2': origin xyz '1,2,3': '1,2,3' is not a number", True),
    ("two-number axis", with_j2('<axis xyz="0 1"/>'), "a", "c",
     "t.urdf: joint 'j2': axis xyz '0 1' is not three numbers", True),
    ("malformed origin off the chain", with_j2('<origin xyz="0 0 0 1"/>'), "a", "b",
     "t.urdf: joint 'j2': origin xyz '0 0 0 1' is not three numbers", True),
    ("limit lower not a number", with_j2('<limit effort="1" velocity="1" lower="-1.5x"/>',
                                         limit=False), "a", "c",
     "t.urdf: joint 'j2': limit lower '-1.5x' is not a number", True),
    ("safety controller without k_velocity", with_j2('<safety_controller k_position="1"/>'),
     "a", "c", "t.urdf: joint 'j2': <safety_controller> has no k_velocity", True),
    ("mimic without joint", with_j2("<mimic/>"), "a", "b",
     "t.urdf: joint 'j2': <mimic> has no joint attribute", True),
    ("dynamics without damping or friction", with_j2("<dynamics/>"), "a", "c",
     "t.urdf: joint 'j2': <dynamics> has neither damping nor friction", True),
    ("calibration not a number", with_j2('<calibration rising="up"/>'), "a", "c",
     "t.urdf: joint 'j2': calibration rising 'up' is not a number", True),
    ("link with two parents", robot(joint("j1", "revolute", "a", "c"),
                                    joint("j2", "revolute", "b", "c")), "a", "c",
     "t.urdf: joint 'j2': link 'c' already has a parent joint ('j1')", True),
    ("loop", robot(joint("j1", "revolute", "b", "a"), joint("j2", "revolute", "a", "b"),
                   links='<link name="a"/><link name="b"/>'), "a", "b",
     "t.urdf: link 'a': the joints form a loop", True),
    ("base not given, two roots", robot(R_AB), None, None,
     "t.urdf: base_link: not given and the URDF has 2 root links (a, c): name one", True),
    # -- the chain's own limits (Pinocchio loads these documents)
    ("floating joint on the chain", with_j2(jtype="floating"), "a", "c",
     f"t.urdf: joint 'j2': type 'floating' is not supported {ONLY}", False),
    ("joint name with a quote (make fuzz, 2026-12-24)",
     robot(R_AB, joint("'j2", "floating", "b", "c")), "a", "c",
     f"t.urdf: joint \"'j2\": type 'floating' is not supported {ONLY}", False),
    ("planar joint on the chain", with_j2(jtype="planar"), "a", "c",
     f"t.urdf: joint 'j2': type 'planar' is not supported {ONLY}", False),
    ("mimic joint on the chain", with_j2(MIMIC), "a", "c",
     "t.urdf: joint 'j2': mimics joint 'j1': mimic joints are not supported", False),
    ("zero axis", with_j2(AXIS_0), "a", "c",
     "t.urdf: joint 'j2': axis xyz is the zero vector (revolute joint)", False),
    ("axis without xyz", with_j2("<axis/>", jtype="continuous"), "a", "c",
     "t.urdf: joint 'j2': <axis> has no xyz: urdfdom then reads (0, 0, 0), no axis for a "
     "continuous joint", False),
    ("lower limit above upper", with_j2('<limit effort="1" velocity="1" lower="1" upper="-1"/>',
                                        limit=False), "a", "c",
     "t.urdf: joint 'j2': limit lower 1.0 is above upper -1.0", False),
    ("drake:acceleration not a number",
     with_j2('<limit effort="1" velocity="1" drake:acceleration="fast"/>', limit=False),
     "a", "c", "t.urdf: joint 'j2': limit drake:acceleration 'fast' is not a number >= 0",
     False),
    ("negative drake:acceleration",
     with_j2('<limit effort="1" velocity="1" drake:acceleration="-2"/>', limit=False),
     "a", "c", "t.urdf: joint 'j2': limit drake:acceleration '-2' is not a number >= 0", False),
    ("name that is not UTF-8", TREE.replace('"c"', '"caf\xe9"').encode("latin-1"), "a", None,
     "t.urdf: link (line 1): name 'caf\\xe9' is not UTF-8 text (declare the file's encoding in "
     "its XML declaration)", False),
    ("tip not below base", robot(R_AB, joint("j2", "revolute", "a", "c")), "b", "c",
     "t.urdf: tip_link: link 'c' is not below base link 'b'", False),
    ("unknown base link", TREE, "zz", "b", "t.urdf: base_link: no link 'zz' (links: a, b, c)",
     False),
    ("unknown tip link", TREE, "a", "zz", "t.urdf: tip_link: no link 'zz' (links: a, b, c)",
     False),
    ("tip is base", TREE, "a", "a", "t.urdf: tip_link: 'a' is the base link itself", False),
    ("only fixed joints", robot(joint("j1", "fixed", "a", "b"), R_BC), "a", "b",
     "t.urdf: tip_link: no revolute, continuous or prismatic joint between 'a' and 'b'", False),
    ("tip not given, two leaves", robot(R_AB, joint("j2", "revolute", "a", "c")), None, None,
     "t.urdf: tip_link: not given and 'a' has 2 leaf links below it (b, c): name one", False),
]


@pytest.mark.parametrize(("xml", "base", "tip", "message", "pinocchio_refuses"),
                         [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_broken_urdf_gives_one_clear_line(xml: str | bytes, base: str | None, tip: str | None,
                                          message: str | re.Pattern[str],
                                          pinocchio_refuses: bool) -> None:
    with pytest.raises(RobotFileError) as caught:
        robot_from_urdf_string(xml, base, tip, source="t.urdf")
    if isinstance(message, re.Pattern):
        assert message.fullmatch(str(caught.value)), str(caught.value)
    else:
        assert str(caught.value) == message
    assert "\n" not in str(caught.value)
    assert isinstance(caught.value, ValueError)
    refused = False
    try:
        pin.buildModelFromXML(xml)
    except (ValueError, RuntimeError):
        refused = True
    assert refused == pinocchio_refuses


def test_problems_off_the_chain_are_not_refused() -> None:
    # a floating joint, a planar joint, a mimic joint and a zero axis on other branches
    text = robot(R_AB, joint("f", "floating", "a", "c"), joint("p", "planar", "a", "d"),
                 joint("m", "revolute", "a", "e", MIMIC + AXIS_0),
                 links='<link name="a"/><link name="b"/><link name="c"/><link name="d"/>'
                       '<link name="e"/>')
    assert robot_from_urdf_string(text, "a", "b").joint_names == ("j1",)
    pin.buildModelFromXML(text)


def test_several_root_links_are_accepted_when_base_link_is_named() -> None:
    # urdfdom refuses a second root link ("Two root links found"); a named base_link makes the
    # chain well defined, so it is accepted here (docs/urdf.md)
    text = robot(R_AB)
    assert robot_from_urdf_string(text, "a", "b").joint_names == ("j1",)
    with pytest.raises(ValueError):
        pin.buildModelFromXML(text)


def test_empty_link_names_mean_not_given() -> None:
    # ROS string parameters left unset arrive as ""
    text = robot(R_AB, joint("j2", "prismatic", "b", "c"))
    assert robot_from_urdf_string(text, "", "").joint_names == ("j1", "j2")


def test_default_source_is_robot_description() -> None:
    with pytest.raises(RobotFileError, match=r"^robot_description: tip_link: no link 'zz'"):
        robot_from_urdf_string(TREE, "a", "zz")


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "absent.urdf"
    with pytest.raises(RobotFileError) as caught:
        robot_from_urdf_file(missing, "a", "b")
    assert str(caught.value) == f"{missing}: cannot read the file: No such file or directory"


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(with_j2(jtype="planar"), encoding="utf-8")
    with pytest.raises(RobotFileError) as caught:
        load_robot(path, base_link="a", tip_link="c")
    assert str(caught.value) == f"{path}: joint 'j2': type 'planar' is not supported {ONLY}"
