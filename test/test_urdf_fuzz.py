"""Fuzz: mutated URDF text gives a finite Robot or one RobotFileError line, nothing else.

A valid 3-joint URDF is mutated (slices deleted, markup inserted, numbers and joint types
replaced by hostile values, real robot descriptions truncated) and read with
``robot_from_urdf_string``. The default run tries hypothesis' default number of examples per
test; ``make fuzz`` (HYPOTHESIS_PROFILE=fuzz) tries 5000.
"""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from pinocchio_reference import example_robot_chain, example_robot_urdf
from urdf_agreement import assert_matches_pinocchio, robot_from_urdf_string

from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot import RobotModel

pytestmark = pytest.mark.fuzz

SOURCE = "fz.urdf"
VALID = """<?xml version="1.0"?>
<robot name="fz">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/><link name="tip"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.4" rpy="0 0 1.5707963267948966"/><axis xyz="0 1 0"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0.3 0 0" rpy="0.1 0.2 0.3"/><axis xyz="1 0 0"/>
    <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>
  <joint name="j3" type="continuous"><parent link="c"/><child link="d"/>
    <origin xyz="0 0.2 0"/><axis xyz="0 0 1"/></joint>
  <joint name="t" type="fixed"><parent link="d"/><child link="tip"/>
    <origin xyz="0 0 0.1" rpy="3.14159 0 0"/></joint>
</robot>
"""
HOSTILE_VALUES = ["nan", "inf", "-inf", "1e400", "", " ", "1 2", "1 2 3 4", "abc", "0 0 0",
                  "&amp;", "&x;", "\u00e9", "1,2,3", "0x10", "--1", "1e-320 0 0"]
JOINT_TYPES = ["revolute", "continuous", "prismatic", "fixed", "floating", "planar", "ball",
               "", "REVOLUTE"]
MARKUP = ["<", ">", "</joint>", "<joint>", '"', "&", "<!DOCTYPE x>", "<link/>",
          '<mimic joint="j1"/>', '<axis xyz="0 0 0"/>', "<![CDATA[", "<?pi?>", "\x00", "\ufffe"]


def _check_outcome(text: str | bytes, base: str | None, tip: str | None) -> None:
    try:
        robot = robot_from_urdf_string(text, base, tip, source=SOURCE)
    except RobotFileError as exc:
        message = str(exc)
        assert message.startswith(f"{SOURCE}: "), message
        assert "\n" not in message and len(message) < 600, message
        return
    assert isinstance(robot.model, RobotModel)
    assert robot.n_joints >= 1
    for values in (robot.axes, robot.points, robot.frame_poses_zero, robot.tip_pose_zero):
        assert np.all(np.isfinite(values))
    np.testing.assert_allclose(np.linalg.norm(robot.axes, axis=1), 1.0, atol=1e-12)


@st.composite
def mutated_urdf(draw: st.DrawFn) -> str:
    text = VALID
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "insert", "value", "type"]))
        if kind == "delete":
            start = draw(st.integers(0, len(text) - 1))
            text = text[:start] + text[start + draw(st.integers(1, 40)):]
        elif kind == "insert":
            at = draw(st.integers(0, len(text)))
            piece = draw(st.sampled_from(MARKUP) | st.text(max_size=8))
            text = text[:at] + piece + text[at:]
        elif kind == "value":
            quotes = [i for i, ch in enumerate(text) if ch == '"']
            if len(quotes) >= 2:
                k = draw(st.integers(0, len(quotes) // 2 - 1)) * 2
                i, j = quotes[k], quotes[k + 1]
                text = text[: i + 1] + draw(st.sampled_from(HOSTILE_VALUES)) + text[j:]
        else:
            for name in ("revolute", "prismatic", "continuous"):
                if draw(st.booleans()):
                    text = text.replace(f'type="{name}"',
                                        f'type="{draw(st.sampled_from(JOINT_TYPES))}"', 1)
    return text


@given(text=mutated_urdf(), ends=st.sampled_from([("a", "tip"), (None, None), ("b", "d"),
                                                   ("tip", "a"), ("a", "zz")]))
def test_mutated_urdf_gives_a_robot_or_one_line(text: str, ends: tuple[str | None, str | None]
                                                ) -> None:
    _check_outcome(text, *ends)


@given(fraction=st.floats(0.0, 1.0), as_bytes=st.booleans())
def test_truncated_real_description_gives_a_robot_or_one_line(fraction: float,
                                                              as_bytes: bool) -> None:
    data = example_robot_urdf("panda").read_bytes()
    base, tip, _ = example_robot_chain("panda")
    cut = data[: int(len(data) * fraction)]
    _check_outcome(cut if as_bytes else cut.decode("utf-8", errors="replace"), base, tip)


# What we refuse although urdfdom and Pinocchio load the text: what the chain cannot hold or
# use, and the deliberate differences of docs/urdf.md. Names are quoted as repr quotes them
# (a name holding ' is written in double quotes; ' and \ inside are escaped).
_QUOTED = r"""(?:'(?:[^'\\]|\\.)*'|"(?:[^"\\]|\\.)*")"""
_OURS_ONLY = re.compile(
    r"fz\.urdf: (base_link|tip_link): .*"
    rf"|fz\.urdf: joint {_QUOTED}: (type '(floating|planar)' is not supported|mimics joint"
    r"|axis xyz is the zero vector|<axis> has no xyz|limit lower .* is above upper"
    r"|limit drake:acceleration|the chain's geometry overflows).*"
    rf"|fz\.urdf: robot: version {_QUOTED} is not 1\.0: .*"
    r"|fz\.urdf: .* is not UTF-8 text .*")


# Found by this test (2026-12-22): an origin of 5.7e15 m; both sides are right, and the
# tolerance has to grow with the geometry (urdf_agreement.geometry_scale).
_HUGE_ORIGIN = (
    '<?xml version="1.0"?>\n<robot name="fz">\n  <link name="a"/><link name="b"/>'
    '<link name="c"/><link name="d"/><link name="tip"/>\n'
    '  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>\n'
    '    <origin xyz="0 0 5707963267948966"/><axis xyz="0 1 0"/>\n'
    '    <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>\n'
    '  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>\n'
    '    <origin xyz="0.3 0 0" rpy="0.1 0.2 0.3"/><axis xyz="1 0 0"/>\n'
    '    <limit effort="1" velocity="1" lower="-1" upper="1"/></joint>\n'
    '  <joint name="j3" type="continuous"><parent link="c"/><child link="d"/>\n'
    '    <origin xyz="0 0.2 0"/><axis xyz="0 0 1"/></joint>\n'
    '  <joint name="t" type="fixed"><parent link="d"/><child link="tip"/>\n'
    '    <origin xyz="0 0 0.1" rpy="3.14159 0 0"/></joint>\n</robot>\n')


@given(text=mutated_urdf(), ends=st.sampled_from([("a", "tip"), ("b", "d"), ("a", "c")]))
@example(text=_HUGE_ORIGIN, ends=("a", "tip"))
def test_mutated_urdf_pinocchio_loads_loads_here_with_its_chain(
        text: str, ends: tuple[str, str]) -> None:
    """Every mutation urdfdom and Pinocchio accept loads here, with Pinocchio's chain, or is
    refused for one of the chain's own reasons."""
    try:
        pin.buildModelFromXML(text)
    except (ValueError, RuntimeError):
        return
    try:
        robot = robot_from_urdf_string(text, *ends, source=SOURCE)
    except RobotFileError as exc:
        assert _OURS_ONLY.fullmatch(str(exc)), str(exc)
        return
    assert_matches_pinocchio(robot, text, *ends, states=2, what="mutated")


def test_valid_base_text_is_a_robot() -> None:
    robot = robot_from_urdf_string(VALID, "a", "tip", source=SOURCE)
    assert robot.joint_names == ("j1", "j2", "j3")
    assert robot.joint_types == ("R", "T", "R")
