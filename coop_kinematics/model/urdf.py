"""URDF chain -> RobotModel (the matrix of nominal geometry), and RobotModel -> URDF text.

The URDF is read as ROS reads it: the XML with tinyxml2's rules
(``coop_kinematics.model.xml_reader``), the robot, links and joints with urdfdom's
(``coop_kinematics.model.urdf_document``; docs/urdf.md lists both with their sources). The
chain from ``base_link`` down to ``tip_link`` becomes the model:

- every joint's frame at the zero configuration is the product of the fixed ``<origin>``
  transforms (xyz, rpy = Rz(yaw) Ry(pitch) Rx(roll)) from base_link down to it;
- a revolute or continuous joint becomes an ``R`` joint, a prismatic one a ``T`` joint, with
  axis k_i = R_joint_frame @ axis (in the base frame) and point p_i = the joint frame's
  origin; its joint frame {i} is the URDF joint's child link frame (frame_rotations);
- fixed joints are folded into the next frame; the tip pose is tip_link's frame at q = 0;
- joint names are the URDF joint names, base_frame = base_link, tip_frame = tip_link; the
  numbers are constants (``lengths`` is empty);
- each chain joint's limits (``UrdfChain.joint_limits``, see ``chain_joint_limits``).

Refused, each with one line naming the source and what is wrong: whatever tinyxml2 or urdfdom
refuse (see those modules), unknown links, a tip that is not below the base, a link with two
parents, loops, floating / planar / mimic joints on the chain, zero axes on the chain, lower
limits above upper ones and malformed ``drake:acceleration`` values on the chain, a chain
without a moving joint. Axes that are not unit length are normalised (as Pinocchio does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coop_kinematics.model.errors import RobotFileError, read_file_bytes
from coop_kinematics.model.robot import JointLimits, RobotModel
from coop_kinematics.model.urdf_document import (
    UrdfDocument,
    UrdfJoint,
    parse_number,
    read_urdf_document,
)
from coop_kinematics.model.xml_reader import quoted, shown
from coop_kinematics.rotation import rotation_from_rpy, rpy_from_rotation

_MOVING_TYPES = {"revolute": "R", "continuous": "R", "prismatic": "T"}
_REFUSED_TYPES = ("floating", "planar")
_AXIS_TOLERANCE = 1e-12
_LARGEST = float(np.finfo(float).max)  # 1.7976931348623157e+308


@dataclass(frozen=True)
class UrdfJointLimits:
    """One chain joint's limits as the URDF gives them (``chain_joint_limits``), with the
    field names of the model's ``JointLimits``; +-inf where the URDF sets no limit."""

    lower: float = -math.inf
    upper: float = math.inf
    velocity: float = math.inf
    acceleration: float = math.inf


@dataclass(frozen=True)
class UrdfChain:
    """The base_link -> tip_link chain of a URDF as arrays (base frame, zero configuration).

    Attributes:
        robot_name: the URDF's ``<robot name>``.
        joint_names, joint_types: moving joints in chain order, types "R" / "T".
        axes (n,3): unit axes k_i; points (n,3): joint frame origins p_i (on the axes).
        frame_rotations (n,3,3): the joint (child link) frames' orientations.
        tip_pose (4,4): tip_link's frame.
        base_link, tip_link: the chain's ends.
        ignored_tags: names of the extension elements under ``<robot>`` that were skipped
            (``gazebo``, ``transmission``, ``ros2_control``, ``drake:...``), in document order.
        joint_limits: per moving joint, its limits, or None (a continuous joint without
            ``<limit>``).
    """

    robot_name: str
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    axes: np.ndarray
    points: np.ndarray
    frame_rotations: np.ndarray
    tip_pose: np.ndarray
    base_link: str
    tip_link: str
    ignored_tags: tuple[str, ...] = ()
    joint_limits: tuple[UrdfJointLimits | None, ...] = ()


def model_from_urdf_file(
    path: str | Path, base_link: str | None = None, tip_link: str | None = None
) -> RobotModel:
    """The model of the base_link -> tip_link chain of the URDF file at ``path``.

    base_link defaults to the URDF's root link, tip_link to the only leaf below base_link.
    Raises RobotFileError (one line naming the file) for every problem listed in the module
    docstring, and when the file cannot be read. The bytes are decoded as
    ``xml_reader.decode_xml_bytes`` says (UTF-8, or the encoding the XML declaration names).
    """
    source = str(path)
    data = read_file_bytes(path)
    return model_from_urdf_string(data, base_link, tip_link, source=source)


def model_from_urdf_string(
    xml: str | bytes,
    base_link: str | None = None,
    tip_link: str | None = None,
    source: str = "robot_description",
) -> RobotModel:
    """The model of the base_link -> tip_link chain of URDF text (e.g. the robot_description
    parameter). ``source`` names the text in error messages. See ``model_from_urdf_file``.
    """
    chain = urdf_chain_from_string(xml, base_link, tip_link, source=source)
    return RobotModel.from_arrays(
        name=chain.robot_name,
        joint_names=chain.joint_names,
        joint_types=chain.joint_types,
        axes=chain.axes,
        points=chain.points,
        tip_position=chain.tip_pose[:3, 3],
        tip_rotation=chain.tip_pose[:3, :3],
        base_frame=chain.base_link,
        tip_frame=chain.tip_link,
        frame_rotations=chain.frame_rotations,
        source=source,
        description=f"URDF robot {chain.robot_name!r}, chain {chain.base_link} -> "
        f"{chain.tip_link}",
        limits=chain_model_limits(chain),
    )


def chain_model_limits(chain: UrdfChain) -> tuple[JointLimits | None, ...]:
    """Per chain joint, the model's :class:`JointLimits` from the URDF's ``<limit>`` (see
    ``UrdfJointLimits`` for the conventions), or None where the URDF gives none (a continuous
    joint without ``<limit>``); chain order."""
    return tuple(
        None if limits is None else JointLimits(lower=limits.lower, upper=limits.upper,
                                                velocity=limits.velocity,
                                                acceleration=limits.acceleration)
        for limits in chain.joint_limits
    )


def urdf_chain_from_string(
    xml: str | bytes,
    base_link: str | None = None,
    tip_link: str | None = None,
    source: str = "robot_description",
) -> UrdfChain:
    """Parse URDF text and reduce it to the base_link -> tip_link chain (see module doc).

    An empty base_link / tip_link (a ROS string parameter left unset) means "not given".
    """
    base_link, tip_link = base_link or None, tip_link or None
    document = read_urdf_document(xml, source)
    base = _choose_base(document, base_link, source)
    tip = _choose_tip(document, base, tip_link, source)
    chain = _joints_between(document, base, tip, source)
    return _chain_arrays(document, chain, base, tip, source)


# -- the chain -----------------------------------------------------------------------------


def _link_list(names: tuple[str, ...] | list[str] | set[str], limit: int = 8) -> str:
    ordered = sorted(names)
    listed = ", ".join(shown(name) for name in ordered[:limit])
    return listed + (f", ... ({len(ordered)} links)" if len(ordered) > limit else "")


def _choose_base(document: UrdfDocument, base_link: str | None, source: str) -> str:
    if base_link is not None:
        if base_link not in set(document.links):
            links = _link_list(document.links)
            raise RobotFileError(source, "base_link",
                                 f"no link {quoted(base_link)} (links: {links})")
        return base_link
    roots = [name for name in document.links if name not in document.parent_joint]
    if len(roots) != 1:
        raise RobotFileError(source, "base_link", f"not given and the URDF has {len(roots)} "
                             f"root links ({_link_list(roots)}): name one")
    return roots[0]


def _choose_tip(document: UrdfDocument, base: str, tip_link: str | None, source: str) -> str:
    if tip_link is not None:
        if tip_link not in set(document.links):
            links = _link_list(document.links)
            raise RobotFileError(source, "tip_link",
                                 f"no link {quoted(tip_link)} (links: {links})")
        return tip_link
    leaves: list[str] = []
    stack = [base]
    while stack:  # a tree (loops are refused when the document is read)
        link = stack.pop()
        below = document.child_links.get(link, ())
        if not below:
            leaves.append(link)
        stack.extend(below)
    if len(leaves) != 1:
        raise RobotFileError(source, "tip_link", f"not given and {quoted(base)} has {len(leaves)} "
                             f"leaf links below it ({_link_list(leaves)}): name one")
    return leaves[0]


def _joints_between(document: UrdfDocument, base: str, tip: str,
                    source: str) -> list[UrdfJoint]:
    """URDF joints from base down to tip, in chain order."""
    if base == tip:
        raise RobotFileError(source, "tip_link", f"{quoted(tip)} is the base link itself")
    chain: list[UrdfJoint] = []
    link = tip
    while link != base:
        joint = document.parent_joint.get(link)
        if joint is None:
            raise RobotFileError(source, "tip_link",
                                 f"link {quoted(tip)} is not below base link {quoted(base)}")
        chain.append(joint)
        link = joint.parent
    chain.reverse()
    return chain


def chain_joint_limits(joint: UrdfJoint, source: str) -> UrdfJointLimits | None:
    """A chain joint's limits from its ``<limit>``, by the conventions ROS tools share:

    - position: revolute and prismatic joints take ``lower`` and ``upper`` as urdfdom reads
      them (0 when absent; ros2_control joint_limits_urdf.hpp ``getJointLimits``, MoveIt
      ``jointBoundsFromURDF``); continuous joints have none (ros2_control: angle wraparound).
      +-1.7976931348623157e308 (the largest double: Pinocchio's default for "no limit", and
      what ``model_to_urdf`` writes) is no bound. A lower limit above the upper one is refused.
    - velocity: ``|velocity|``; 0 means no velocity limit (MoveIt ``jointBoundsFromURDF``:
      velocity-bounded only above epsilon), which is also what ``model_to_urdf`` writes.
    - acceleration: URDF has none (urdfdom parseJointLimits reads lower, upper, effort,
      velocity). Drake's ``drake:acceleration`` attribute on ``<limit>`` is read as Drake's
      URDF parser does (detail_urdf_parser.cc ``ParseJointLimits``: +-value, infinite when
      absent); a negative value is refused. ros2_control's ``<ros2_control>`` interface limits
      and MoveIt's joint_limits.yaml are configuration of those tools and are not read.
    - effort is not a kinematic limit and is not kept.

    None for a continuous joint without ``<limit>`` (nothing is limited).
    """
    limit = joint.limit
    if limit is None:
        return None
    key = f"joint {quoted(joint.name)}"
    lower, upper = -math.inf, math.inf
    if joint.type in ("revolute", "prismatic"):
        # the largest double, Pinocchio's "no limit" and what model_to_urdf writes, is none
        lower = -math.inf if limit.lower == -_LARGEST else limit.lower
        upper = math.inf if limit.upper == _LARGEST else limit.upper
        if lower > upper:
            raise RobotFileError(source, key, f"limit lower {lower!r} is above upper {upper!r}")
    velocity = abs(limit.velocity) if abs(limit.velocity) > 0.0 else math.inf
    acceleration = math.inf
    if limit.drake_acceleration is not None:
        value = parse_number(limit.drake_acceleration)
        if value is None or value < 0.0:
            raise RobotFileError(source, key, f"limit drake:acceleration "
                                 f"{quoted(limit.drake_acceleration)} is not a number >= 0")
        acceleration = value
    return UrdfJointLimits(lower, upper, velocity, acceleration)


# -- geometry ------------------------------------------------------------------------------


def _origin_transform(joint: UrdfJoint) -> np.ndarray:
    """4x4 transform of the joint's <origin> (parent link frame -> joint frame at q = 0)."""
    transform = np.eye(4)
    transform[:3, :3] = rotation_from_rpy(*joint.rpy, exact_right_angles=True)
    transform[:3, 3] = joint.xyz
    return transform


def _joint_axis(joint: UrdfJoint, source: str) -> np.ndarray:
    """Unit axis of a moving joint in its own frame ((1, 0, 0) when <axis> is absent)."""
    key = f"joint {quoted(joint.name)}"
    axis = np.array(joint.axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if joint.axis_without_xyz:
        raise RobotFileError(source, key, f"<axis> has no xyz: urdfdom then reads (0, 0, 0), "
                             f"no axis for a {joint.type} joint")
    if norm < _AXIS_TOLERANCE:
        raise RobotFileError(source, key, f"axis xyz is the zero vector ({joint.type} joint)")
    return axis / norm


def _chain_arrays(document: UrdfDocument, chain: list[UrdfJoint], base: str, tip: str,
                  source: str) -> UrdfChain:
    names: list[str] = []
    types: list[str] = []
    axes: list[np.ndarray] = []
    points: list[np.ndarray] = []
    rotations: list[np.ndarray] = []
    limits: list[UrdfJointLimits | None] = []
    pose = np.eye(4)  # current frame in base_link, zero configuration
    for joint in chain:
        key = f"joint {quoted(joint.name)}"
        if joint.type in _REFUSED_TYPES:
            raise RobotFileError(source, key, f"type '{joint.type}' is not supported (only "
                                 "revolute, continuous, prismatic and fixed joints)")
        if joint.type in _MOVING_TYPES and joint.mimic is not None:
            raise RobotFileError(source, key, f"mimics joint {quoted(joint.mimic)}: mimic "
                                 "joints are not supported")
        pose = pose @ _origin_transform(joint)
        if not np.all(np.isfinite(pose)):
            raise RobotFileError(source, key, "the chain's geometry overflows (origins beyond "
                                 "the double range)")
        if joint.type == "fixed":
            continue
        names.append(joint.name)
        types.append(_MOVING_TYPES[joint.type])
        axes.append(pose[:3, :3] @ _joint_axis(joint, source))
        points.append(pose[:3, 3].copy())
        rotations.append(pose[:3, :3].copy())
        limits.append(chain_joint_limits(joint, source))
    if not names:
        raise RobotFileError(source, "tip_link",
                             f"no revolute, continuous or prismatic joint between {quoted(base)} "
                             f"and {quoted(tip)}")
    return UrdfChain(
        robot_name=document.name,
        joint_names=tuple(names),
        joint_types=tuple(types),
        axes=np.array(axes),
        points=np.array(points),
        frame_rotations=np.array(rotations),
        tip_pose=pose,
        base_link=base,
        tip_link=tip,
        ignored_tags=document.extensions,
        joint_limits=tuple(limits),
    )


# -- export --------------------------------------------------------------------------------


def _numbers(values: Any) -> str:
    """Shortest text that reads back as the same doubles (repr), -0 written as 0."""
    return " ".join(repr(float(v) + 0.0) for v in values)


def _relative_pose(parent: np.ndarray, child: np.ndarray) -> np.ndarray:
    """parent^-1 @ child for rigid 4x4 poses (transpose, not a numerical inverse)."""
    relative = np.eye(4)
    rot_t = parent[:3, :3].T
    relative[:3, :3] = rot_t @ child[:3, :3]
    relative[:3, 3] = rot_t @ (child[:3, 3] - parent[:3, 3])
    return relative


def _unique_link_name(wanted: str, taken: set[str]) -> str:
    name, k = wanted, 2
    while name in taken:
        name, k = f"{wanted}_{k}", k + 1
    taken.add(name)
    return name


def model_to_urdf(robot: RobotModel) -> str:
    """URDF text of a Robot: kinematics only (no inertia, geometry or limits).

    Link ``base_frame`` is the root; joint i (URDF name = our joint name) has the pose of our
    joint frame {i} relative to frame {i-1} as its <origin> and k_i in frame {i} as its <axis>;
    its child link is named ``<joint name>_link``; a fixed joint ``<tip_frame>_fixed_joint``
    carries the tip frame. The joints' limits are written back as this module reads them
    (:func:`_urdf_limit`): an R joint without position limits is ``continuous``, one with them
    ``revolute``; T joints are ``prismatic``, whose ``<limit>`` the URDF format requires. URDF
    has no infinity (urdfdom's strToDouble refuses ``inf``): a missing bound is the largest
    double and a missing velocity limit velocity 0, which both read back as no limit; an
    acceleration limit is ``drake:acceleration``.
    ``model_from_urdf_string(model_to_urdf(robot), robot.base_frame, robot.tip_frame)``
    reproduces the robot's numbers to rounding.
    """
    frames = np.asarray(robot.frame_poses_zero)
    tip_pose = np.asarray(robot.tip_pose_zero)
    taken = {robot.base_frame, robot.tip_frame}
    # drake:acceleration carries acceleration limits; its prefix is declared (Drake's URDF
    # namespace), so that the text is namespace-well-formed XML for every reader
    accelerations = np.asarray(robot.acceleration_limits)
    drake = ' xmlns:drake="http://drake.mit.edu"' if np.isfinite(accelerations).any() else ""
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- Robot '{robot.name}' written by coop_kinematics from its matrix of nominal "
        "geometry: kinematics only. -->",
        f'<robot name="{_xml_attr(robot.name)}"{drake}>',
        f'  <link name="{_xml_attr(robot.base_frame)}"/>',
    ]
    parent_link = robot.base_frame
    parent_pose = np.eye(4)
    for i, (name, jtype) in enumerate(zip(robot.joint_names, robot.joint_types, strict=True)):
        frame = frames[i]
        relative = _relative_pose(parent_pose, frame)
        axis_local = frame[:3, :3].T @ np.asarray(robot.axes[i])
        child = _unique_link_name(f"{name}_link", taken)
        urdf_type, limit = _urdf_limit(jtype, robot.joints[i].limits)
        lines += [
            f'  <link name="{_xml_attr(child)}"/>',
            f'  <joint name="{_xml_attr(name)}" type="{urdf_type}">',
            f'    <parent link="{_xml_attr(parent_link)}"/>',
            f'    <child link="{_xml_attr(child)}"/>',
            f'    <origin xyz="{_numbers(relative[:3, 3])}" '
            f'rpy="{_numbers(rpy_from_rotation(relative[:3, :3]))}"/>',
            f'    <axis xyz="{_numbers(axis_local)}"/>',
        ]
        if limit:
            lines.append(limit)
        lines.append("  </joint>")
        parent_link, parent_pose = child, frame
    relative = _relative_pose(parent_pose, tip_pose)
    tip_joint = f"{robot.tip_frame}_fixed_joint"
    while tip_joint in robot.joint_names:
        tip_joint += "_"
    lines += [
        f'  <link name="{_xml_attr(robot.tip_frame)}"/>',
        f'  <joint name="{_xml_attr(tip_joint)}" type="fixed">',
        f'    <parent link="{_xml_attr(parent_link)}"/>',
        f'    <child link="{_xml_attr(robot.tip_frame)}"/>',
        f'    <origin xyz="{_numbers(relative[:3, 3])}" '
        f'rpy="{_numbers(rpy_from_rotation(relative[:3, :3]))}"/>',
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)


def _urdf_limit(joint_type: str, limits: JointLimits | None) -> tuple[str, str]:
    """The URDF joint type and ``<limit>`` line (or "") of a model joint, such that reading
    it back gives ``limits`` again (or None for an unlimited R joint)."""
    lower = -math.inf if limits is None else limits.lower
    upper = math.inf if limits is None else limits.upper
    velocity = math.inf if limits is None else limits.velocity
    acceleration = math.inf if limits is None else limits.acceleration
    positioned = math.isfinite(lower) or math.isfinite(upper)
    if joint_type == "R" and not positioned:
        urdf_type = "continuous"
        if limits is None:
            return urdf_type, ""
    else:
        urdf_type = "revolute" if joint_type == "R" else "prismatic"
    attributes = []
    if urdf_type != "continuous":
        low = -_LARGEST if math.isinf(lower) else lower
        high = _LARGEST if math.isinf(upper) else upper
        attributes += [f'lower="{low!r}"', f'upper="{high!r}"']
    attributes += ['effort="0"', f'velocity="{velocity if math.isfinite(velocity) else 0.0!r}"']
    if math.isfinite(acceleration):
        attributes.append(f'drake:acceleration="{acceleration!r}"')
    return urdf_type, f"    <limit {' '.join(attributes)}/>"


def _xml_attr(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))
