"""Malformed URDF: each case is refused with one line naming the source and what is wrong."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from coop_kinematics import load_robot
from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.urdf import robot_from_urdf_file, robot_from_urdf_string

LINKS = '<link name="a"/><link name="b"/><link name="c"/>'
ONLY = "(only revolute, continuous, prismatic and fixed joints)"


def joint(name: str, jtype: str, parent: str, child: str, extra: str = "") -> str:
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{extra}</joint>')


def robot(*parts: str, attrs: str = 'name="r"') -> str:
    return f"<robot {attrs}>{LINKS}{''.join(parts)}</robot>"


R_AB = joint("j1", "revolute", "a", "b")
AXIS_0 = '<axis xyz="0 0 0"/>'
MIMIC = '<mimic joint="j1"/>'

CASES = [
    ("not well formed", '<robot name="x"><link name="a"></robot>', None, None,
     re.compile(r"t\.urdf: xml: not well-formed XML: Opening and ending tag mismatch: link "
                r"line 1 and robot, line 1, column \d+")),
    ("root is not robot", "<sdf/>", None, None,
     "t.urdf: xml: the root element is <sdf>, not <robot>"),
    ("doctype", '<!DOCTYPE robot [<!ENTITY e "x">]>' + robot(R_AB), "a", "b",
     "t.urdf: xml: DOCTYPE declarations are not accepted in a URDF"),
    ("external entity",
     '<!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot name="&x;"/>', None, None,
     re.compile(r"t\.urdf: xml: not well-formed XML: Attribute references external entity "
                r"'x', line 1, column \d+")),
    ("empty text", "  \n ", None, None, "t.urdf: the URDF text is empty"),
    ("floating joint", robot(joint("j1", "floating", "a", "b"), joint("j2", "revolute", "b", "c")),
     "a", "c", f"t.urdf: joint 'j1': type 'floating' is not supported {ONLY}"),
    ("planar joint", robot(joint("j1", "planar", "a", "b")), "a", "b",
     f"t.urdf: joint 'j1': type 'planar' is not supported {ONLY}"),
    ("mimic joint", robot(R_AB, joint("j2", "revolute", "b", "c", MIMIC)), "a", "c",
     "t.urdf: joint 'j2': mimics joint 'j1': mimic joints are not supported"),
    ("unknown joint type", robot(joint("j1", "ball", "a", "b")), "a", "b",
     "t.urdf: urdf: ParseError in /robot[@name='r']/joint[@name='j1']: Invalid joint type: ball"),
    ("joint without type", robot('<joint name="j1"><parent link="a"/><child link="b"/></joint>'),
     "a", "b", "t.urdf: urdf: ParseError in /robot[@name='r']/joint[@name='j1']: Required "
     "attribute not set in XML: type"),
    ("joint without parent", robot('<joint name="j1" type="revolute"><child link="b"/></joint>'),
     "a", "b", "t.urdf: urdf: ParseError in /robot[@name='r']/joint[@name='j1']: Required "
     "element not set in XML: parent"),
    ("tip not below base", robot(R_AB, joint("j2", "revolute", "a", "c")), "b", "c",
     "t.urdf: tip_link: link 'c' is not below base link 'b'"),
    ("unknown base link", robot(R_AB), "zz", "b",
     "t.urdf: base_link: no link 'zz' (links: a, b, c)"),
    ("unknown tip link", robot(R_AB), "a", "zz", "t.urdf: tip_link: no link 'zz' (links: a, b, c)"),
    ("tip is base", robot(R_AB), "a", "a", "t.urdf: tip_link: 'a' is the base link itself"),
    ("only fixed joints", robot(joint("j1", "fixed", "a", "b")), "a", "b",
     "t.urdf: tip_link: no revolute, continuous or prismatic joint between 'a' and 'b'"),
    ("tip not given, two leaves", robot(R_AB, joint("j2", "revolute", "a", "c")), None, None,
     "t.urdf: tip_link: not given and 'a' has 2 leaf links below it (b, c): name one"),
    ("base not given, two roots", robot(R_AB), None, None,
     "t.urdf: base_link: not given and the URDF has 2 root links (a, c): name one"),
    ("zero axis", robot(joint("j1", "revolute", "a", "b", AXIS_0)), "a", "b",
     "t.urdf: joint 'j1': axis xyz is the zero vector (revolute joint)"),
    ("nan origin", robot(joint("j1", "prismatic", "a", "b", '<origin xyz="nan 0 0"/>')), "a", "b",
     "t.urdf: joint 'j1': origin xyz must be three finite numbers, got [nan, 0.0, 0.0]"),
    ("infinite rpy", robot(joint("j1", "revolute", "a", "b", '<origin rpy="0 inf 0"/>')), "a", "b",
     "t.urdf: joint 'j1': origin rpy must be three finite numbers, got [0.0, inf, 0.0]"),
    ("not a number", robot(joint("j1", "revolute", "a", "b", '<origin xyz="1 x 0"/>')), "a", "b",
     "t.urdf: urdf: ParseError in /robot[@name='r']/joint[@name='j1']/origin[@xyz]: could not "
     "convert string to float: 'x'"),
    ("two-number axis", robot(joint("j1", "revolute", "a", "b", '<axis xyz="0 1"/>')), "a", "b",
     "t.urdf: urdf: Invalid vector length"),
    ("undeclared link", robot(joint("j1", "revolute", "a", "q")), "a", "b",
     "t.urdf: joint 'j1': child link 'q' is not declared"),
    ("duplicate link", robot('<link name="a"/>', R_AB), "a", "b",
     "t.urdf: link 'a': declared more than once"),
    ("duplicate joint", robot(R_AB, joint("j1", "revolute", "b", "c")), "a", "c",
     "t.urdf: joint 'j1': declared more than once"),
    ("two parents", robot(joint("j1", "revolute", "a", "c"), joint("j2", "revolute", "b", "c")),
     "a", "c", "t.urdf: joint 'j2': link 'c' already has a parent joint"),
    ("loop", robot(joint("j1", "revolute", "b", "a"), joint("j2", "revolute", "a", "b")), "c", "a",
     "t.urdf: link 'a': the joints form a loop"),
    ("unsupported version", robot(R_AB, attrs='name="r" version="2.0"'), "a", "b",
     "t.urdf: urdf: Invalid version; only 1.0 is supported"),
    ("link without name", robot("<link/>", R_AB), "a", "b",
     "t.urdf: urdf: ParseError in /robot[@name='r']/link[4]: Required attribute not set in XML: "
     "name"),
]


@pytest.mark.parametrize(("xml", "base", "tip", "message"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_malformed_urdf_gives_one_clear_line(xml: str, base: str | None, tip: str | None,
                                             message: str | re.Pattern[str]) -> None:
    """Exact messages; XML syntax errors leave libxml2's column number free."""
    with pytest.raises(RobotFileError) as caught:
        robot_from_urdf_string(xml, base, tip, source="t.urdf")
    if isinstance(message, re.Pattern):
        assert message.fullmatch(str(caught.value)), str(caught.value)
    else:
        assert str(caught.value) == message
    assert "\n" not in str(caught.value)
    assert isinstance(caught.value, ValueError)


def test_problems_off_the_chain_are_not_refused() -> None:
    # a floating joint and a mimic joint on another branch do not matter
    text = ('<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>'
            + joint("j1", "revolute", "a", "b") + joint("f", "floating", "a", "c")
            + joint("m", "revolute", "a", "d", MIMIC) + "</robot>")
    assert robot_from_urdf_string(text, "a", "b").joint_names == ("j1",)


def test_xml_declaration_with_encoding_is_accepted_in_a_string() -> None:
    text = '<?xml version="1.0" encoding="utf-8"?>\n' + robot(R_AB)
    assert robot_from_urdf_string(text, "a", "b").joint_names == ("j1",)


def test_empty_link_names_mean_not_given() -> None:
    # ROS string parameters left unset arrive as ""
    text = robot(R_AB, joint("j2", "prismatic", "b", "c"))
    assert robot_from_urdf_string(text, "", "").joint_names == ("j1", "j2")


def test_default_source_is_robot_description() -> None:
    with pytest.raises(RobotFileError, match=r"^robot_description: tip_link: no link 'zz'"):
        robot_from_urdf_string(robot(R_AB), "a", "zz")


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    missing = tmp_path / "absent.urdf"
    with pytest.raises(RobotFileError) as caught:
        robot_from_urdf_file(missing, "a", "b")
    assert str(caught.value) == f"{missing}: cannot read the file: No such file or directory"


def test_file_errors_name_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(robot(joint("j1", "planar", "a", "b")), encoding="utf-8")
    with pytest.raises(RobotFileError) as caught:
        load_robot(path, base_link="a", tip_link="b")
    assert str(caught.value) == f"{path}: joint 'j1': type 'planar' is not supported {ONLY}"
