"""Robot files (YAML) -> :class:`~coop_kinematics.model.robot.RobotModel`, with one-line errors.

A robot file is the matrix of nominal geometry (seed 000, eq. 1) written out::

    name: 3r
    description: the 3R arm of seed 000, Table 1
    lengths:            # metres; symbols usable in every coordinate below
      l0: 0.45
      l1: 0.15
    base_frame: base_link
    tip_frame: tool
    joints:             # one row per joint, base frame, zero configuration
      - {name: q1, type: R, axis: [0, 1, 0], point: [0, 0, l0]}
      - {name: q2, type: R, axis: [1, 0, 0], point: [l1, 0, l0],
         limits: {lower: -pi/2, upper: pi/2, velocity: 2.0, acceleration: 6.0}}
    tip:                # the tip frame {n+1} at the zero configuration
      position: [l1, 0, l0]
      rpy: [0, 0, pi/2] # optional, radians, URDF fixed-axis roll-pitch-yaw

Joint keys: ``name``, ``type`` (``R`` rotation / ``T`` translation), ``axis``
(unit vector k_i), ``point`` (p_i on the axis; for T joints the origin of the
joint's frame), optional ``frame_rpy`` (joint frame {i}'s orientation at the zero
configuration, default aligned with the base), optional ``limits``: a mapping with any of
``lower``, ``upper`` (position bounds, rad for R joints, m for T joints; ``lower <=
upper``), ``velocity`` and ``acceleration`` (largest magnitudes, > 0); an absent bound is
infinite (:class:`~coop_kinematics.model.robot.JointLimits`).

Axes must have unit length: an axis whose length is within 1e-6 of 1 is
normalised (so that rounded decimals are accepted); anything else is refused.

An optional ``collision:`` block lists the robot's shapes (metres), each fixed to one frame
(:mod:`coop_kinematics.model.collision`)::

    collision:
      - {name: pedestal, frame: base_link, shape: cylinder, radius: 0.08, length: 0.37,
         xyz: [0, 0, 0.185]}
      - {name: upper_arm, frame: q2, shape: capsule, radius: 0.045, length: 0.34,
         xyz: [0, 0.23, 0], rpy: [pi/2, 0, 0]}

``frame``: the base frame's name (frame 0), a joint's name (its frame {i}, the link joint i
moves), the tip frame's name (n + 1), or the number 0..n+1. ``shape``: ``sphere``
(``radius``), ``box`` (``size``: full edge lengths), ``cylinder`` or ``capsule`` (``radius``,
``length``; axis = the shape's z). ``xyz``, ``rpy``: the shape's pose in that frame (the
frame's origin is the joint's point p_i, its axes those of ``frame_rpy``); default 0.

Every coordinate is a number or an expression of the declared lengths, read by
:mod:`coop_kinematics.model.expressions` (never ``eval``). Every error is a
:class:`RobotFileError` whose message is one line naming the file, the key
(``joints[1].axis``) and what is wrong.
"""

from __future__ import annotations

import functools
import keyword
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml

from coop_kinematics.model.builtin import builtin_robot_names, builtin_robot_path
from coop_kinematics.model.collision import (
    Box,
    Capsule,
    CollisionBody,
    Cylinder,
    HalfSpace,
    Sphere,
    pose_from_xyz_rpy,
)
from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.expressions import Expression, ExpressionError, parse_expression
from coop_kinematics.model.robot import Joint, JointLimits, RobotModel, Vec3Expr
from coop_kinematics.rotation import rotation_from_rpy

MAX_FILE_BYTES = 1_000_000
MAX_JOINTS = 64
AXIS_UNIT_TOLERANCE = 1e-6

_TOP_KEYS = {"name", "description", "lengths", "base_frame", "tip_frame", "joints", "tip",
             "collision"}
_REQUIRED_TOP_KEYS = ("joints", "tip")
_JOINT_KEYS = {"name", "type", "axis", "point", "frame_rpy", "limits"}
_LIMIT_KEYS = {"lower", "upper", "velocity", "acceleration"}
_TIP_KEYS = {"position", "rpy"}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_FRAME_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_/]*")


def load_robot_model(
    name_or_path: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
) -> RobotModel:
    """A model by built-in name (``"3r"``, ``"3tr"``, ``"2r"``) or from a ``.yaml``/``.urdf`` file.

    :func:`coop_kinematics.load_robot` takes the same arguments and wraps the model in a
    :class:`coop_kinematics.Robot` (model + algorithms).

    Args:
        name_or_path: a built-in name, or a path to a robot file or a URDF.
        base_link, tip_link: for URDF files, the chain's ends (required there).

    Raises:
        RobotFileError: unknown name, unreadable or invalid file; one-line message.

    Example:
        >>> load_robot_model("3r").joint_names
        ('q1', 'q2', 'q3')
    """
    text = str(name_or_path)
    path = Path(text)
    if path.suffix.lower() == ".urdf":
        from coop_kinematics.model.urdf import model_from_urdf_file

        return model_from_urdf_file(path, base_link, tip_link)
    if base_link is not None or tip_link is not None:
        raise RobotFileError(text, "base_link/tip_link", "only apply to URDF files")
    if isinstance(name_or_path, Path) or path.suffix.lower() in (".yaml", ".yml") or "/" in text:
        return load_robot_file(path)
    found = builtin_robot_path(text)
    if found is None:
        known = ", ".join(builtin_robot_names()) or "none found"
        raise RobotFileError(
            text, "", f"unknown robot (built-in robots: {known}; or give a .yaml or .urdf path)"
        )
    return load_robot_file(found, name=text)


def load_robot_file(path: str | Path, name: str | None = None) -> RobotModel:
    """Read and validate one YAML robot file (format in the module docstring).

    Models are immutable, so a file read before (same path, size and modification
    time) gives the same :class:`RobotModel` object.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError:
        st = None
    if st is None:
        return _load_robot_file(p, name)
    return _load_robot_file_cached(p.resolve(), name, st.st_mtime_ns, st.st_size, str(p))


@functools.lru_cache(maxsize=64)
def _load_robot_file_cached(
    resolved: Path, name: str | None, mtime_ns: int, size: int, shown: str
) -> RobotModel:
    return _load_robot_file(Path(shown), name)


def _load_robot_file(p: Path, name: str | None) -> RobotModel:
    source = str(p)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise RobotFileError(source, "", f"file is {size} bytes, more than {MAX_FILE_BYTES}")
        raw = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RobotFileError(source, "", "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(source, "", f"cannot be read ({exc.__class__.__name__})") from None
    return robot_from_yaml_text(raw, source, name)


def robot_from_yaml_text(
    text: str, source: str = "<string>", name: str | None = None
) -> RobotModel:
    """Parse and validate robot-file text; ``source`` names it in error messages."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise RobotFileError(source, where, f"invalid YAML: {problem}") from None
    return robot_from_mapping(data, source, name)


def robot_from_mapping(data: Any, source: str, name: str | None = None) -> RobotModel:
    """Validate an already-parsed robot description (the YAML file's top-level mapping)."""
    r = _Reader(source)
    if not isinstance(data, dict):
        r.fail("", f"top level must be a mapping with keys {', '.join(sorted(_TOP_KEYS))}")
    r.no_unknown_keys(data, _TOP_KEYS, "")
    for key in _REQUIRED_TOP_KEYS:
        if key not in data:
            r.fail(key, "missing")

    robot_name = name if name is not None else r.text(data, "name", "", default=Path(source).stem)
    description = r.text(data, "description", "", default="", allow_empty=True)
    lengths = r.lengths(data.get("lengths", {}))
    base_frame = r.frame_name(data, "base_frame", "base_link")
    tip_frame = r.frame_name(data, "tip_frame", "tool")
    if base_frame == tip_frame:
        r.fail("tip_frame", f"must differ from base_frame ({base_frame!r})")

    joints_raw = data["joints"]
    if not isinstance(joints_raw, list) or not joints_raw:
        r.fail("joints", "must be a non-empty list of joint rows")
    if len(joints_raw) > MAX_JOINTS:
        r.fail("joints", f"{len(joints_raw)} joints; at most {MAX_JOINTS} are supported")
    joints: list[Joint] = []
    seen: dict[str, int] = {}
    for i, row in enumerate(joints_raw):
        key = f"joints[{i}]"
        if not isinstance(row, dict):
            r.fail(key, "must be a mapping with keys name, type, axis, point")
        r.no_unknown_keys(row, _JOINT_KEYS, key)
        for required in ("name", "type", "axis", "point"):
            if required not in row:
                r.fail(f"{key}.{required}", "missing")
        jname = r.text(row, "name", key)
        if jname in seen:
            r.fail(f"{key}.name", f"duplicate joint name {jname!r} (also joints[{seen[jname]}])")
        seen[jname] = i
        jtype = row["type"]
        if jtype not in ("R", "T"):
            r.fail(f"{key}.type", f"must be R (rotation) or T (translation), got {jtype!r}")
        axis = r.unit_axis(row["axis"], f"{key}.axis", lengths)
        point = r.vec3(row["point"], f"{key}.point", lengths)
        frame_rpy = r.vec3(row.get("frame_rpy", [0, 0, 0]), f"{key}.frame_rpy", lengths)
        limits = r.limits(row["limits"], f"{key}.limits", lengths) if "limits" in row else None
        joints.append(Joint(jname, jtype, axis, point, frame_rpy, limits=limits))

    tip = data["tip"]
    if not isinstance(tip, dict):
        r.fail("tip", "must be a mapping with keys position and (optional) rpy")
    r.no_unknown_keys(tip, _TIP_KEYS, "tip")
    if "position" not in tip:
        r.fail("tip.position", "missing")
    if tip_frame in seen:
        r.fail("tip_frame", f"{tip_frame!r} is also a joint name")
    tip_position = r.vec3(tip["position"], "tip.position", lengths)
    tip_rpy = r.vec3(tip.get("rpy", [0, 0, 0]), "tip.rpy", lengths)
    frame_names = (base_frame, *seen, tip_frame)  # frame k = its number in the paper
    bodies = collision_block(r, data.get("collision", []), frame_names, lengths)
    return RobotModel(
        name=robot_name,
        joints=tuple(joints),
        tip_position=tip_position,
        tip_rpy=tip_rpy,
        lengths=lengths,
        base_frame=base_frame,
        tip_frame=tip_frame,
        source=source,
        description=description,
        collision_bodies=bodies,
    )


def collision_block(r: _Reader, raw: Any, frame_names: tuple[str, ...],
                    lengths: Mapping[str, float]) -> tuple[CollisionBody, ...]:
    """The ``collision:`` block: a list of shapes, each fixed to one frame (module docstring).
    ``frame_names``: the frames 0..n+1 by name (base frame, joints, tip frame)."""

    def frame_of(row: dict, key: str) -> int:
        frame = row["frame"]
        if frame in frame_names:
            return frame_names.index(frame)
        if isinstance(frame, int) and not isinstance(frame, bool) and (
                0 <= frame < len(frame_names)):
            return frame
        return r.fail(f"{key}.frame", f"must be one of {', '.join(frame_names)} or a number "
                                      f"0..{len(frame_names) - 1}, got {frame!r}")

    return shape_rows(r, raw, "collision", lengths, frame_of, with_frame=True)


def shape_rows(r: _Reader, raw: Any, where: str, lengths: Mapping[str, float],
               frame_of: Callable[[dict, str], int], with_frame: bool = False,
               planes: bool = False) -> tuple[CollisionBody, ...]:
    """A list of shape rows (name, shape, its sizes, optional xyz and rpy; ``frame`` when
    ``with_frame``) as bodies on ``frame_of(row, key)``. ``planes``: also ``shape: plane``
    (``normal``, ``offset``: the solid side normal . x <= offset, world obstacles only)."""
    kinds = {**_SHAPE_KEYS, **({"plane": ("normal", "offset")} if planes else {})}
    if not isinstance(raw, list):
        r.fail(where, f"must be a list of shapes (name, {'frame, ' if with_frame else ''}"
                      "shape, its sizes, optional xyz and rpy)")
    bodies: list[CollisionBody] = []
    names: set[str] = set()
    for i, row in enumerate(raw):
        key = f"{where}[{i}]"
        if not isinstance(row, dict):
            r.fail(key, f"must be a mapping with keys name, {'frame, ' if with_frame else ''}"
                        "shape and its sizes")
        kind = row.get("shape")
        if kind not in kinds:
            r.fail(f"{key}.shape", f"must be one of {', '.join(sorted(kinds))}, got {kind!r}")
        placed = () if kind == "plane" else ("xyz", "rpy")
        fixed = ("frame",) if with_frame else ()
        r.no_unknown_keys(row, {"name", "shape", *fixed, *placed, *kinds[kind]}, key)
        for required in ("name", *fixed, *kinds[kind]):
            if required not in row:
                r.fail(f"{key}.{required}", "missing")
        name = r.text(row, "name", key)
        if name in names:
            r.fail(f"{key}.name", f"duplicate shape name {name!r}")
        names.add(name)
        frame = frame_of(row, key)
        sizes = {k: r.expression(row[k], f"{key}.{k}", lengths).evaluate(lengths)
                 for k in ("radius", "length", "offset") if k in row}
        for k in ("size", "normal"):
            if k in row:
                sizes[k] = [e.evaluate(lengths) for e in r.vec3(row[k], f"{key}.{k}", lengths)]
        xyz = [e.evaluate(lengths) for e in r.vec3(row.get("xyz", [0, 0, 0]), f"{key}.xyz",
                                                    lengths)]
        rpy = [e.evaluate(lengths) for e in r.vec3(row.get("rpy", [0, 0, 0]), f"{key}.rpy",
                                                    lengths)]
        try:
            shape = _SHAPES[kind](**sizes)
            body = CollisionBody(name, shape, frame,
                                 pose_from_xyz_rpy(xyz, rotation_from_rpy(*rpy)))
        except ValueError as exc:
            r.fail(key, str(exc))
        bodies.append(body)
    return tuple(bodies)


_SHAPES = {"sphere": Sphere, "box": Box, "cylinder": Cylinder, "capsule": Capsule,
           "plane": HalfSpace}
_SHAPE_KEYS = {"sphere": ("radius",), "box": ("size",), "cylinder": ("radius", "length"),
               "capsule": ("radius", "length")}


class _Reader:
    """Validation helpers that turn every problem into one RobotFileError line."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.symbols: frozenset[str] = frozenset()

    def fail(self, key: str, problem: str) -> Any:
        raise RobotFileError(self.source, key, problem)

    def no_unknown_keys(self, mapping: dict, allowed: set[str], where: str) -> None:
        for k in mapping:
            if k not in allowed:
                key = f"{where}.{k}" if where else str(k)
                self.fail(key, f"unknown key (allowed: {', '.join(sorted(allowed))})")

    def text(
        self,
        mapping: dict,
        key: str,
        where: str,
        default: str | None = None,
        allow_empty: bool = False,
    ) -> str:
        full = f"{where}.{key}" if where else key
        if key not in mapping:
            if default is None:
                self.fail(full, "missing")
            return default  # type: ignore[return-value]
        value = mapping[key]
        if not isinstance(value, str):
            self.fail(full, f"must be a string, got {type(value).__name__}")
        if not allow_empty and not value.strip():
            self.fail(full, "must not be empty")
        return value

    def frame_name(self, mapping: dict, key: str, default: str) -> str:
        value = self.text(mapping, key, "", default=default)
        if not _FRAME_NAME.fullmatch(value):
            self.fail(key, f"{value!r} is not a valid frame name (letters, digits, _ and /)")
        return value

    def lengths(self, raw: Any) -> dict[str, float]:
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            self.fail("lengths", "must be a mapping of symbol: value in metres")
        out: dict[str, float] = {}
        for sym, value in raw.items():
            key = f"lengths.{sym}"
            if not isinstance(sym, str) or not _IDENTIFIER.fullmatch(sym):
                self.fail(key, "symbol names must be identifiers (letters, digits, _)")
            if sym == "pi" or keyword.iskeyword(sym) or sym.startswith("_"):
                self.fail(key, f"{sym!r} is reserved")
            out[sym] = self.finite_number(value, key)
        self.symbols = frozenset(out)
        return out

    def finite_number(self, value: Any, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {type(value).__name__} {value!r}")
        number = float(value)
        if not math.isfinite(number):
            self.fail(key, f"must be finite, got {value!r}")
        return number

    def expression(self, value: Any, key: str, lengths: Mapping[str, float]) -> Expression:
        if isinstance(value, bool):
            self.fail(key, f"must be a number or an expression, got {value!r}")
        if isinstance(value, (int, float)):
            return Expression.constant(self.finite_number(value, key), exact=True)
        if not isinstance(value, str):
            self.fail(key, f"must be a number or an expression, got {type(value).__name__}")
        try:
            expr = parse_expression(value, self.symbols)
            number = expr.evaluate(lengths)
        except ExpressionError as exc:
            self.fail(key, str(exc))
        if not math.isfinite(number):
            self.fail(key, f"{value!r} is not finite")
        return expr

    def vec3(self, value: Any, key: str, lengths: Mapping[str, float]) -> Vec3Expr:
        if not isinstance(value, list) or len(value) != 3:
            self.fail(key, f"must be a list of 3 numbers or expressions, got {value!r}")
        a, b, c = (self.expression(v, f"{key}[{i}]", lengths) for i, v in enumerate(value))
        return (a, b, c)

    def limits(self, raw: Any, key: str, lengths: Mapping[str, float]) -> JointLimits:
        if not isinstance(raw, dict) or not raw:
            self.fail(key, f"must be a mapping with any of {', '.join(sorted(_LIMIT_KEYS))}, "
                           f"got {raw!r}")
        self.no_unknown_keys(raw, _LIMIT_KEYS, key)
        values = {}
        for name, value in raw.items():
            number = self.expression(value, f"{key}.{name}", lengths).evaluate(lengths)
            if name in ("velocity", "acceleration") and not number > 0.0:
                self.fail(f"{key}.{name}", f"must be > 0, got {value!r}")
            values[name] = number
        lower, upper = values.get("lower", -math.inf), values.get("upper", math.inf)
        if lower > upper:
            self.fail(key, f"lower ({lower:g}) must not exceed upper ({upper:g})")
        return JointLimits(**values)

    def unit_axis(self, value: Any, key: str, lengths: Mapping[str, float]) -> Vec3Expr:
        axis = self.vec3(value, key, lengths)
        norm = math.sqrt(sum(e.evaluate(lengths) ** 2 for e in axis))
        if abs(norm - 1.0) > AXIS_UNIT_TOLERANCE:
            self.fail(
                key,
                f"must be a unit vector (length {norm:.6g}; lengths within "
                f"{AXIS_UNIT_TOLERANCE:g} of 1 are normalised)",
            )
        return axis
