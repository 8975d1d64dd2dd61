"""SRDF files: the ``<disable_collisions link1="..." link2="..." reason="..."/>`` pairs of a
MoveIt configuration, as pairs a :class:`~coop_kinematics.collision.CollisionScene` leaves
out (docs/collision.md, "SRDF").

The XML is read with the URDF's rules (``xml_reader``: tinyxml2's grammar); the elements are
the children of the first top-level ``<robot>``. Only ``disable_collisions`` is read (MoveIt's
``disable_default_collisions`` and ``enable_collisions`` are not: a file that has them is
refused, rather than read differently from MoveIt). Pairs naming a link that has no shape in
the model are dropped (nothing to check). Errors: one line naming the file and the element.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from coop_kinematics.model.errors import RobotFileError, read_file_bytes
from coop_kinematics.model.xml_reader import XmlSyntaxError, decode_xml_bytes, read_xml, shown

_NOT_READ = ("disable_default_collisions", "enable_collisions")


def srdf_disabled_pairs(path: str | Path, links: Iterable[str] | None = None,
                        prefix: str = "") -> frozenset[frozenset[str]]:
    """The disabled pairs of an SRDF file, each a frozenset of two link names with ``prefix``
    in front (``"tool/"``, ``"part/"``, as the scene names them); only pairs of ``links``
    (default: every pair)."""
    source = str(path)
    data = read_file_bytes(path)
    try:
        top = read_xml(decode_xml_bytes(data))
    except XmlSyntaxError as exc:
        raise RobotFileError(source, "xml", str(exc)) from None
    robot = next((element for element in top if element.name == "robot"), None)
    if robot is None:
        raise RobotFileError(source, "robot", "no <robot> element at the top level")
    known = None if links is None else set(links)
    pairs: set[frozenset[str]] = set()
    for element in robot.children:
        key = f"<{shown(element.name)}> (line {element.line})"
        if element.name in _NOT_READ:
            raise RobotFileError(source, key, f"<{element.name}> is not supported (only "
                                 "disable_collisions pairs are read)")
        if element.name != "disable_collisions":
            continue
        first, second = element.attributes.get("link1"), element.attributes.get("link2")
        if not first or not second:
            raise RobotFileError(source, key, "needs link1 and link2")
        if first == second:
            raise RobotFileError(source, key, f"link1 and link2 are both '{shown(first)}'")
        if known is None or (first in known and second in known):
            pairs.add(frozenset((prefix + first, prefix + second)))
    return frozenset(pairs)
