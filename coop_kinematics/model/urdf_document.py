"""A URDF document as urdfdom reads it: the robot, its links and its joints.

The XML comes from ``coop_kinematics.model.xml_reader`` (tinyxml2's grammar). The URDF rules
are urdfdom's (urdf_parser/src/model.cpp ``parseURDF``, joint.cpp ``parseJoint`` and its
helpers, pose.cpp ``parsePoseInternal``; urdfdom_headers ``Vector3::init``, ``strToDouble``,
``URDFVersion``, ``ModelInterface::initTree``), so a description that robot_state_publisher
and Pinocchio load gives the same tree here:

- the robot is the first top-level element named ``robot``; it needs a ``name`` (may be
  empty); ``version``, when given, must read as 1.0 (``URDFVersion``: two integer fields
  split at ``.``); at least one ``<link>``.
- links and joints are the ``<link>`` / ``<joint>`` children of ``<robot>``, nothing deeper
  (so ``<joint>`` inside ``<ros2_control>`` or ``<transmission>`` is not a joint); each needs a
  ``name``; names are unique. What a link contains (visuals, collisions, inertials, materials)
  is never read: urdfdom logs its errors there and keeps the link, and so does this module.
- a joint: ``type`` one of revolute, continuous, prismatic, fixed, floating, planar; the first
  ``<origin>`` (``xyz``, ``rpy`` default 0 0 0), ``<parent link>``, ``<child link>`` (both
  required, both declared links); for every type but fixed and floating the first ``<axis>``:
  absent means (1, 0, 0), ``<axis/>`` without ``xyz`` means (0, 0, 0) (``Joint::clear``).
  ``<limit>`` is required for revolute and prismatic joints; when present, on any joint, it
  needs ``effort`` and ``velocity``, and ``lower`` / ``upper`` default to 0. A present
  ``<safety_controller>`` needs ``k_velocity``, ``<mimic>`` needs ``joint``, ``<dynamics>``
  needs ``damping`` or ``friction``; every number they hold, and those of ``<calibration>``,
  must read. Only the first element of each kind counts, as in urdfdom.
- a number is a decimal floating-point literal (``strToDouble``: ``1``, ``-0.5``, ``.5``,
  ``2.``, ``1e-3``; not ``inf``, ``nan``, hex or a value beyond the double range); a vector is
  three of them. urdfdom splits vectors at spaces only and refuses whitespace after a scalar;
  here any XML whitespace separates and surrounds numbers (a superset).

Every other element (``<gazebo>``, ``<transmission>``, ``<ros2_control>``, ``<drake:...>``,
``<sdf>``, ...) and every other attribute (``drake:acceleration``, ...) is skipped, as urdfdom
skips them. Each problem raises RobotFileError with one line naming the source and the place.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.xml_reader import (
    XmlElement,
    XmlSyntaxError,
    decode_xml_bytes,
    has_undecodable,
    quoted,
    read_xml,
    shown,
)

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_STANDARD_ELEMENTS = {"link", "joint", "material"}
_XML_WHITESPACE = " \t\n\v\f\r"
# strToDouble (istream >> double in the "C" locale, the whole text consumed)
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_VERSION_FIELD = re.compile(r"[ \t\n\v\f\r]*([+-]?)([0-9]+)")


@dataclass(frozen=True)
class UrdfLimit:
    """A joint's ``<limit>`` as urdfdom reads it (``parseJointLimits``: lower and upper default
    to 0), and the raw text of Drake's ``drake:acceleration`` attribute (None when absent)."""

    lower: float
    upper: float
    effort: float
    velocity: float
    drake_acceleration: str | None


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>``: type, links, origin (xyz, rpy), axis (as urdfdom reads it; (1, 0, 0)
    for fixed and floating joints, which have none), limit, the joint it mimics, its line."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]
    axis_without_xyz: bool
    limit: UrdfLimit | None
    mimic: str | None
    line: int


@dataclass(frozen=True)
class UrdfDocument:
    """The robot: name, link names and joints in document order, the names of the extension
    elements under ``<robot>`` that were skipped, and the tree (child link -> its joint;
    parent link -> child links)."""

    name: str
    links: tuple[str, ...]
    joints: tuple[UrdfJoint, ...]
    extensions: tuple[str, ...]
    parent_joint: Mapping[str, UrdfJoint]
    child_links: Mapping[str, tuple[str, ...]]


def read_urdf_document(xml: str | bytes, source: str) -> UrdfDocument:
    """The URDF document in ``xml`` (module docstring); RobotFileError names ``source``."""
    try:
        text = decode_xml_bytes(bytes(xml)) if isinstance(xml, bytes | bytearray) else xml
        if not text.split("\0", 1)[0].lstrip(_XML_WHITESPACE).lstrip("\ufeff").strip(
                _XML_WHITESPACE):
            raise RobotFileError(source, "", "the URDF text is empty")
        top = read_xml(text)
    except XmlSyntaxError as exc:
        raise RobotFileError(source, "xml", str(exc)) from None
    robot = next((element for element in top if element.name == "robot"), None)
    if robot is None:
        found = f" (found <{shown(top[0].name)}>)" if top else ""
        raise RobotFileError(source, "robot", f"no <robot> element at the top level{found}")
    name = _text(robot, "name", source, "robot")
    if name is None:
        raise RobotFileError(source, "robot", "the <robot> element has no name attribute")
    _check_version(robot, source)
    links = _links(robot, source)
    joints = tuple(_joint(element, source) for element in robot.each("joint"))
    parent_joint, child_links = _tree(links, joints, source)
    extensions = tuple(dict.fromkeys(shown(child.name) for child in robot.children
                                     if child.name not in _STANDARD_ELEMENTS))
    return UrdfDocument(name, links, joints, extensions, parent_joint, child_links)


# -- robot and links -----------------------------------------------------------------------


def _check_version(robot: XmlElement, source: str) -> None:
    """urdfdom_headers URDFVersion: absent = 1.0; else "<major>.<minor>", both integers (strtol:
    leading whitespace and a sign allowed, nothing after), not negative; only 1.0 is read."""
    version = robot.attributes.get("version")
    if version is None:
        return
    fields = _split_string(version, ".")
    numbers = [_VERSION_FIELD.fullmatch(field) for field in fields]
    problem = ""
    if len(fields) != 2:
        problem = "is not of the form 'x.y'"
    elif not all(numbers):
        problem = "is not two integers 'x.y'"
    else:
        values = [int(sign + digits) for sign, digits in (m.groups() for m in numbers if m)]
        if min(values) < 0:
            problem = "has a negative number"
        elif values != [1, 0]:
            problem = "is not 1.0: ROS 2 Jazzy's urdfdom (4.x) reads only URDF 1.0"
    if problem:
        raise RobotFileError(source, "robot", f"version {quoted(version)} {problem}")


def _split_string(text: str, separator: str) -> list[str]:
    """urdf::split_string: pieces between separators; a trailing separator adds no piece."""
    pieces = text.split(separator)
    if pieces and pieces[-1] == "":
        pieces.pop()
    return pieces


def _links(robot: XmlElement, source: str) -> tuple[str, ...]:
    names: list[str] = []
    seen: set[str] = set()
    for element in robot.each("link"):
        name = _text(element, "name", source, f"link (line {element.line})")
        if name is None:
            raise RobotFileError(source, f"link (line {element.line})", "no name attribute")
        if name in seen:
            raise RobotFileError(source, f"link {quoted(name)}", "declared more than once")
        seen.add(name)
        names.append(name)
    if not names:
        raise RobotFileError(source, "robot", "no <link> element (urdfdom needs at least one)")
    return tuple(names)


# -- joints --------------------------------------------------------------------------------


def _joint(element: XmlElement, source: str) -> UrdfJoint:
    """urdfdom parseJoint: every rule of the module docstring for one <joint>."""
    name = _text(element, "name", source, f"joint (line {element.line})")
    if name is None:
        raise RobotFileError(source, f"joint (line {element.line})", "no name attribute")
    key = f"joint {quoted(name)}"
    origin = element.first("origin")
    xyz = _vector(origin, "xyz", source, key, "origin xyz") if origin else None
    rpy = _vector(origin, "rpy", source, key, "origin rpy") if origin else None
    parent = _link_reference(element, "parent", source, key)
    child = _link_reference(element, "child", source, key)
    joint_type = _text(element, "type", source, key)
    if joint_type is None:
        raise RobotFileError(source, key, "no type attribute")
    if joint_type not in JOINT_TYPES:
        raise RobotFileError(source, key, f"unknown joint type {joint_type!r} (URDF types: "
                             f"{', '.join(JOINT_TYPES)})")
    axis = (1.0, 0.0, 0.0)
    axis_without_xyz = False
    axis_element = element.first("axis")
    if joint_type not in ("fixed", "floating") and axis_element is not None:
        written = _vector(axis_element, "xyz", source, key, "axis xyz")
        # Joint::clear() leaves (0, 0, 0) when <axis> has no xyz
        axis_without_xyz = written is None
        axis = (0.0, 0.0, 0.0) if written is None else written
    limit = _limit(element.first("limit"), source, key)
    if limit is None and joint_type in ("revolute", "prismatic"):
        raise RobotFileError(source, key, f"a {joint_type} joint needs a <limit> element "
                             "with effort and velocity (urdfdom refuses it without; a joint "
                             "without limits is a continuous one)")
    _check_numbers(element.first("safety_controller"), source, key, "safety_controller",
                   ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity"),
                   required=("k_velocity",))
    _check_numbers(element.first("calibration"), source, key, "calibration",
                   ("rising", "falling"))
    _check_numbers(element.first("dynamics"), source, key, "dynamics", ("damping", "friction"),
                   one_of=("damping", "friction"))
    mimic = _mimic(element.first("mimic"), source, key)
    return UrdfJoint(
        name=name,
        type=joint_type,
        parent=parent,
        child=child,
        xyz=xyz or (0.0, 0.0, 0.0),
        rpy=rpy or (0.0, 0.0, 0.0),
        axis=axis,
        axis_without_xyz=axis_without_xyz,
        limit=limit,
        mimic=mimic,
        line=element.line,
    )


def _link_reference(joint: XmlElement, role: str, source: str, key: str) -> str:
    element = joint.first(role)
    link = _text(element, "link", source, f"{key}: <{role}>") if element else None
    if not link:  # ModelInterface::initTree refuses a missing or empty link name
        raise RobotFileError(source, key, f"no {role} link (<{role} link=\"...\"/>)")
    return link


def _limit(element: XmlElement | None, source: str, key: str) -> UrdfLimit | None:
    """urdfdom parseJointLimits (lower, upper default 0; effort and velocity required)."""
    if element is None:
        return None
    values: dict[str, float] = {}
    for attribute in ("lower", "upper", "effort", "velocity"):
        value = _scalar(element, attribute, source, key, f"limit {attribute}")
        if value is None and attribute in ("effort", "velocity"):
            raise RobotFileError(source, key, f"<limit> has no {attribute} (urdfdom requires "
                                 "effort and velocity)")
        values[attribute] = 0.0 if value is None else value
    return UrdfLimit(drake_acceleration=element.attributes.get("drake:acceleration"), **values)


def _mimic(element: XmlElement | None, source: str, key: str) -> str | None:
    if element is None:
        return None
    joint = _text(element, "joint", source, f"{key}: <mimic>")
    if joint is None:
        raise RobotFileError(source, key, "<mimic> has no joint attribute")
    _check_numbers(element, source, key, "mimic", ("multiplier", "offset"))
    return joint


def _check_numbers(element: XmlElement | None, source: str, key: str, what: str,
                   attributes: tuple[str, ...], required: tuple[str, ...] = (),
                   one_of: tuple[str, ...] = ()) -> None:
    """The numbers of an element the chain does not use, checked as urdfdom checks them."""
    if element is None:
        return
    present = [a for a in attributes if _scalar(element, a, source, key, f"{what} {a}")
               is not None]
    for attribute in required:
        if attribute not in present:
            raise RobotFileError(source, key, f"<{what}> has no {attribute}")
    if one_of and not any(a in present for a in one_of):
        raise RobotFileError(source, key, f"<{what}> has neither {' nor '.join(one_of)}")


# -- values --------------------------------------------------------------------------------


def _text(element: XmlElement | None, attribute: str, source: str, key: str) -> str | None:
    """An attribute that is read as text; bytes that did not decode are refused there."""
    if element is None:
        return None
    value = element.attributes.get(attribute)
    if value is not None and has_undecodable(value):
        raise RobotFileError(source, key, f"{attribute} {quoted(value)} is not UTF-8 text "
                             "(declare the file's encoding in its XML declaration)")
    return value


def parse_number(text: str) -> float | None:
    """The number a URDF attribute holds (strToDouble's literals; surrounding whitespace
    allowed), or None when it is not one urdfdom reads (inf, nan, hex, out of range)."""
    stripped = text.strip(_XML_WHITESPACE)
    if not _DECIMAL.fullmatch(stripped):
        return None
    value = float(stripped)
    return value if math.isfinite(value) else None


def _scalar(element: XmlElement, attribute: str, source: str, key: str,
            what: str) -> float | None:
    text = element.attributes.get(attribute)
    if text is None:
        return None
    value = parse_number(text)
    if value is None:
        raise RobotFileError(source, key, f"{what} {quoted(text)} is not a number")
    return value


def _vector(element: XmlElement, attribute: str, source: str, key: str,
            what: str) -> tuple[float, float, float] | None:
    """Vector3::init: three numbers (here separated by any XML whitespace)."""
    text = element.attributes.get(attribute)
    if text is None:
        return None
    pieces = text.split()
    values = [parse_number(piece) for piece in pieces]
    for piece, value in zip(pieces, values, strict=True):
        if value is None:
            raise RobotFileError(source, key, f"{what} {quoted(text)}: {quoted(piece)} is "
                                 "not a number")
    if len(values) != 3:
        raise RobotFileError(source, key, f"{what} {quoted(text)} is not three numbers")
    x, y, z = (float(v) for v in values if v is not None)
    return (x, y, z)


# -- tree ----------------------------------------------------------------------------------


def _tree(links: tuple[str, ...], joints: tuple[UrdfJoint, ...], source: str
          ) -> tuple[dict[str, UrdfJoint], dict[str, tuple[str, ...]]]:
    """Unique joint names, declared links, one parent joint per link, no loop."""
    declared = set(links)
    parent_joint: dict[str, UrdfJoint] = {}
    children: dict[str, list[str]] = {}
    names: set[str] = set()
    for joint in joints:
        key = f"joint {quoted(joint.name)}"
        if joint.name in names:
            raise RobotFileError(source, key, "declared more than once")
        names.add(joint.name)
        for role, link in (("parent", joint.parent), ("child", joint.child)):
            if link not in declared:
                raise RobotFileError(source, key, f"{role} link {quoted(link)} is not declared")
        if joint.child in parent_joint:
            raise RobotFileError(source, key, f"link {quoted(joint.child)} already has a parent "
                                 f"joint ({quoted(parent_joint[joint.child].name)})")
        parent_joint[joint.child] = joint
        children.setdefault(joint.parent, []).append(joint.child)
    _check_no_loop(links, parent_joint, source)
    return parent_joint, {link: tuple(below) for link, below in children.items()}


def _check_no_loop(links: tuple[str, ...], parent_joint: Mapping[str, UrdfJoint],
                   source: str) -> None:
    """Every link's ancestors end at a root (each link has at most one parent already)."""
    reaches_root: set[str] = set()
    for start in links:
        path: list[str] = []
        on_path: set[str] = set()
        link = start
        while link not in reaches_root and link in parent_joint:
            if link in on_path:
                raise RobotFileError(source, f"link {quoted(link)}", "the joints form a loop")
            path.append(link)
            on_path.add(link)
            link = parent_joint[link].parent
        reaches_root.update(path)
        reaches_root.add(link)
