"""Cell files (YAML): the static obstacles of a cell, in the world frame; and tool /
workpiece shapes given as rows of the same form (docs/collision.md, "Cell file")::

    description: two robots on a table, a fence behind the part robot
    obstacles:
      - {name: floor, shape: plane, normal: [0, 0, 1], offset: 0}   # solid below z = 0
      - {name: table, shape: box, size: [1.6, 0.8, 0.05], xyz: [0.6, 0, 0.375]}
      - {name: fence, shape: box, size: [0.02, 2.0, 1.5], xyz: [2.0, 0, 0.75]}
      - {name: post, shape: cylinder, radius: 0.05, length: 1.2, xyz: [1.0, 0.8, 0.6],
         rpy: [0, 0, 0]}

Shapes: ``plane`` (``normal``, ``offset``: the solid side is normal . x <= offset), ``box``
(``size``: full edge lengths), ``sphere`` (``radius``), ``cylinder`` and ``capsule``
(``radius``, ``length``, axis = the shape's z); ``xyz``, ``rpy`` (radians, URDF roll-pitch-yaw)
place a shape in the world. Numbers may be expressions (``pi/2``). Every error is a
:class:`RobotFileError` of one line naming the file and the key (``obstacles[1].size``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from coop_kinematics.model.collision import WORLD, CollisionBody
from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot_file import MAX_FILE_BYTES, _Reader, shape_rows

_CELL_KEYS = {"description", "obstacles"}


def load_cell_file(path: str | Path) -> tuple[CollisionBody, ...]:
    """The obstacles of a cell file (module docstring), as world bodies (frame -1)."""
    source = str(path)
    try:
        if Path(path).stat().st_size > MAX_FILE_BYTES:
            raise RobotFileError(source, "", f"file is more than {MAX_FILE_BYTES} bytes")
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RobotFileError(source, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(source, "", f"cannot be read ({exc.__class__.__name__})") from None
    return cell_from_yaml_text(text, source)


def cell_from_yaml_text(text: str, source: str = "<cell>") -> tuple[CollisionBody, ...]:
    """The obstacles of cell-file text; ``source`` names it in error messages."""
    data = _yaml(text, source)
    r = _Reader(source)
    if not isinstance(data, dict):
        r.fail("", "top level must be a mapping with keys description (optional), obstacles")
    r.no_unknown_keys(data, _CELL_KEYS, "")
    if "obstacles" not in data:
        r.fail("obstacles", "missing")
    return shape_rows(r, data["obstacles"], "obstacles", {}, lambda row, key: WORLD,
                      planes=True)


def tip_bodies(rows: Any, n_joints: int, source: str, where: str = "shapes"
               ) -> tuple[CollisionBody, ...]:
    """Tool or workpiece shapes (rows as in a cell file, without planes), fixed to the tip
    frame n + 1 of a robot with ``n_joints`` joints; ``rows`` is the parsed list or YAML text
    of it (a ROS string parameter). ``source`` / ``where`` name it in error messages."""
    if isinstance(rows, str):
        rows = _yaml(rows, source) if rows.strip() else []
    return shape_rows(_Reader(source), rows, where, {}, lambda row, key: n_joints + 1)


def _yaml(text: str, source: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise RobotFileError(source, where, f"invalid YAML: {getattr(exc, 'problem', None) or exc}"
                             ) from None
