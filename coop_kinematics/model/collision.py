"""The collision model of a cell, as plain immutable data (metres; no collision library here).

- Shapes: :class:`Sphere`, :class:`Box`, :class:`Cylinder`, :class:`Capsule` (axis = local z,
  centred on the origin), :class:`ConvexMesh` (the vertices of a convex hull, e.g. a URDF mesh
  reduced once at load), :class:`HalfSpace` (world obstacles only: the solid side is
  ``normal . x <= offset``).
- :class:`CollisionBody`: one shape fixed to one frame of one robot, in the paper's numbering
  of that robot's frames (0 the base, i the frame of joint i, i.e. the link joint i moves,
  n + 1 the tip), with the shape's pose ``origin`` in that frame. World obstacles have frame
  ``WORLD`` (-1) and their origin in the world frame.

Where they come from: a robot file's ``collision:`` block (``robot_file.py``), a URDF's
``<collision>`` elements (``urdf_collision.py``), a cell file (``cell_file.py``), tool and
workpiece shapes (:func:`tip_body`). The distance queries on them live in
:mod:`coop_kinematics.collision` (docs/collision.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

WORLD = -1  # the frame of a world obstacle


def _frozen_array(values: object, shape: tuple[int, ...] | None, what: str) -> np.ndarray:
    array = np.array(values, dtype=float)
    if shape is not None and array.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} must be finite")
    array.setflags(write=False)
    return array


def _positive(value: float, what: str) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{what} must be a finite number > 0, got {value!r}")
    return number


@dataclass(frozen=True)
class Sphere:
    """A ball of ``radius`` about the origin."""

    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))


@dataclass(frozen=True, eq=False)
class Box:
    """A box centred on the origin; ``size`` = its three full edge lengths (x, y, z)."""

    size: np.ndarray

    def __post_init__(self) -> None:
        size = _frozen_array(self.size, (3,), "box size")
        for edge in size.tolist():
            _positive(edge, "box edge length")
        object.__setattr__(self, "size", size)


@dataclass(frozen=True)
class Cylinder:
    """A cylinder along local z, centred on the origin; ``length`` = its full length."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "length", _positive(self.length, "cylinder length"))


@dataclass(frozen=True)
class Capsule:
    """A capsule along local z, centred on the origin: the points within ``radius`` of the
    segment from z = -length/2 to z = +length/2 (``length`` excludes the end caps)."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, "capsule radius"))
        length = float(self.length)
        if not (math.isfinite(length) and length >= 0.0):
            raise ValueError(f"capsule length must be a finite number >= 0, got {self.length!r}")
        object.__setattr__(self, "length", length)


@dataclass(frozen=True, eq=False)
class ConvexMesh:
    """A convex polytope: ``vertices`` (k, 3), already the vertices of the convex hull, and
    optionally the hull's triangles ``faces`` (m, 3) (vertex indices, outward order)."""

    vertices: np.ndarray
    faces: np.ndarray | None = None

    def __post_init__(self) -> None:
        vertices = _frozen_array(self.vertices, None, "convex mesh vertices")
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 4:
            raise ValueError(f"convex mesh vertices must be (k >= 4, 3), got {vertices.shape}")
        object.__setattr__(self, "vertices", vertices)
        if self.faces is not None:
            faces = np.array(self.faces, dtype=np.int64)
            if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or (
                    faces.max() >= len(vertices)):
                raise ValueError("convex mesh faces must be (m, 3) indices of its vertices")
            faces.setflags(write=False)
            object.__setattr__(self, "faces", faces)


@dataclass(frozen=True, eq=False)
class HalfSpace:
    """The solid half-space ``normal . x <= offset`` (world frame; ``normal`` is made unit,
    ``offset`` scaled with it): a floor at height h is ``HalfSpace((0, 0, 1), h)``."""

    normal: np.ndarray
    offset: float

    def __post_init__(self) -> None:
        normal = np.array(self.normal, dtype=float)
        norm = float(np.linalg.norm(normal)) if normal.shape == (3,) else 0.0
        if not (math.isfinite(norm) and norm > 0.0):
            raise ValueError(f"half-space normal must be a non-zero 3-vector, got {self.normal!r}")
        offset = float(self.offset)
        if not math.isfinite(offset):
            raise ValueError(f"half-space offset must be finite, got {self.offset!r}")
        unit = normal / norm
        unit.setflags(write=False)
        object.__setattr__(self, "normal", unit)
        object.__setattr__(self, "offset", offset / norm)


Shape = Sphere | Box | Cylinder | Capsule | ConvexMesh | HalfSpace


@dataclass(frozen=True, eq=False)
class CollisionBody:
    """A shape fixed to one frame: ``frame`` in the paper's numbering of the robot's frames
    (0 base, i = joint i's frame, n + 1 the tip; ``WORLD`` for an obstacle) and ``origin``
    (4, 4), the shape's pose in that frame. ``link``: the URDF link (or robot-file group) it
    belongs to, which ``disabled_pairs`` and an SRDF may name instead of the body."""

    name: str
    shape: Shape
    frame: int
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    link: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError("a collision body needs a non-empty name")
        origin = _frozen_array(self.origin, (4, 4), f"body {self.name!r} origin")
        rotation = origin[:3, :3]
        if (np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-9
                or abs(np.linalg.det(rotation) - 1.0) > 1e-9
                or np.any(origin[3] != (0.0, 0.0, 0.0, 1.0))):
            raise ValueError(f"body {self.name!r} origin is not a rigid transform")
        object.__setattr__(self, "origin", origin)
        if isinstance(self.shape, HalfSpace) and self.frame != WORLD:
            raise ValueError(f"body {self.name!r}: a half-space is a world obstacle (frame -1)")
        if not isinstance(self.frame, int) or self.frame < WORLD:
            raise ValueError(f"body {self.name!r}: frame must be -1 (world) or >= 0")
        object.__setattr__(self, "link", self.link or self.name)


def pose_from_xyz_rpy(xyz: object, rotation: np.ndarray) -> np.ndarray:
    """The (4, 4) pose with translation ``xyz`` and rotation matrix ``rotation``."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = np.asarray(xyz, dtype=float)
    return pose


def rigid_inverse(pose: np.ndarray) -> np.ndarray:
    """The inverse of a rigid (4, 4) pose (transpose, not a numerical inverse)."""
    inverse = np.eye(4)
    inverse[:3, :3] = pose[:3, :3].T
    inverse[:3, 3] = -pose[:3, :3].T @ pose[:3, 3]
    return inverse


def renamed(body: CollisionBody, prefix: str) -> CollisionBody:
    """The same body with ``prefix`` in front of its name and link (``tool/``, ``part/``)."""
    return CollisionBody(prefix + body.name, body.shape, body.frame, body.origin,
                         prefix + body.link)
