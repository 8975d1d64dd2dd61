"""SRDF files: the collision pairs a MoveIt configuration turns off, as pairs a
:class:`~coop_kinematics.collision.CollisionScene` leaves out (docs/collision.md, "SRDF").

Three elements are read, children of the first top-level ``<robot>`` (the XML with the URDF's
rules, ``xml_reader``: tinyxml2's grammar), as srdfdom reads them (``src/model.cpp``,
``loadCollisionDefaults`` and ``loadCollisionPairs``; names trimmed):

- ``<disable_collisions link1="..." link2="..."/>``: that pair is not checked;
- ``<disable_default_collisions link="..."/>``: no pair with that link is checked ...
- ``<enable_collisions link1="..." link2="..."/>``: ... except this one.

Precedence as MoveIt's ``AllowedCollisionMatrix(const srdf::Model&)`` builds it
(moveit2 ``moveit_core/collision_detection/src/collision_matrix.cpp``): the default links get
a default entry "allowed", then each ``enable_collisions`` pair an entry "not allowed", then
each ``disable_collisions`` pair an entry "allowed", written last; a pair's own entry wins
over the defaults (``getAllowedCollision``: ``getEntry || getDefaultEntry``). So a pair is
disabled when ``disable_collisions`` names it, or when ``enable_collisions`` does not and one
of its links is a default link. Only pairs of the ``links`` given are returned: the SRDF
describes one robot, and its defaults turn off that robot's own pairs, never a pair with the
other robot or an obstacle (MoveIt's default entry also allows a link against the planning
scene's objects; this cell keeps those checked: only ``disabled_collision_pairs`` turns them
off). Pairs naming a link that has no shape in the model are dropped (nothing to check).
Errors: one line naming the file and the element.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from coop_kinematics.model.errors import RobotFileError, read_file_bytes
from coop_kinematics.model.xml_reader import (
    XmlElement,
    XmlSyntaxError,
    decode_xml_bytes,
    read_xml,
    shown,
)

__all__ = ["srdf_disabled_pairs"]


def srdf_disabled_pairs(path: str | Path, links: Iterable[str] | None = None,
                        prefix: str = "") -> frozenset[frozenset[str]]:
    """The pairs of ``links`` that the SRDF file turns off (module docstring), each a
    frozenset of two link names with ``prefix`` in front (``"tool/"``, ``"part/"``, as the
    scene names them). ``links`` default: every link the file's collision elements name."""
    source = str(path)
    data = read_file_bytes(path)
    try:
        top = read_xml(decode_xml_bytes(data))
    except XmlSyntaxError as exc:
        raise RobotFileError(source, "xml", str(exc)) from None
    robot = next((element for element in top if element.name == "robot"), None)
    if robot is None:
        raise RobotFileError(source, "robot", "no <robot> element at the top level")
    disabled: set[frozenset[str]] = set()
    enabled: set[frozenset[str]] = set()
    default_links: set[str] = set()
    for element in robot.children:
        if element.name == "disable_default_collisions":
            link = element.attributes.get("link", "").strip()
            if not link:
                raise RobotFileError(source, _key(element), "needs link")
            default_links.add(link)
        elif element.name in ("disable_collisions", "enable_collisions"):
            pair = _pair(element, source)
            (disabled if element.name == "disable_collisions" else enabled).add(pair)
    named = default_links.union(*disabled, *enabled)
    known = sorted(named if links is None else set(links))
    pairs = set()
    for i, first in enumerate(known):
        for second in known[i + 1:]:
            pair = frozenset((first, second))
            if pair in disabled or (pair not in enabled and not default_links.isdisjoint(pair)):
                pairs.add(frozenset((prefix + first, prefix + second)))
    return frozenset(pairs)


def _key(element: XmlElement) -> str:
    return f"<{shown(element.name)}> (line {element.line})"


def _pair(element: XmlElement, source: str) -> frozenset[str]:
    """The two links of a ``disable_collisions`` / ``enable_collisions`` element."""
    first = element.attributes.get("link1", "").strip()
    second = element.attributes.get("link2", "").strip()
    if not first or not second:
        raise RobotFileError(source, _key(element), "needs link1 and link2")
    if first == second:
        raise RobotFileError(source, _key(element), f"link1 and link2 are both '{shown(first)}'")
    return frozenset((first, second))
