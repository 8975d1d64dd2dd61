"""Shapes of :mod:`coop_kinematics.model.collision` as coal geometries, and their bounding
spheres for the broadphase. Built once, when a :class:`~.scene.CollisionScene` is made."""

from __future__ import annotations

import coal
import numpy as np

from coop_kinematics.model.collision import (
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    HalfSpace,
    Shape,
    Sphere,
)


def _points(vertices: np.ndarray) -> coal.StdVec_Vec3s:
    points = coal.StdVec_Vec3s()
    points.extend(np.array(vertex, dtype=float) for vertex in vertices)
    return points


def coal_geometry(shape: Shape) -> coal.CollisionGeometry:
    """The coal geometry of a shape (coal's documented shape classes; a ConvexMesh becomes a
    ``coal.Convex`` of its hull triangles, or ``coal.Convex.convexHull`` of its vertices)."""
    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius)
    if isinstance(shape, Box):
        return coal.Box(*(float(edge) for edge in shape.size))
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    if isinstance(shape, Capsule):
        return coal.Capsule(shape.radius, shape.length)
    if isinstance(shape, ConvexMesh):
        if shape.faces is None:
            return coal.Convex.convexHull(_points(shape.vertices), False, None)
        triangles = coal.StdVec_Triangle()
        triangles.extend(coal.Triangle(int(a), int(b), int(c)) for a, b, c in shape.faces)
        return coal.Convex(_points(shape.vertices), triangles)
    if isinstance(shape, HalfSpace):
        return coal.Halfspace(np.array(shape.normal), shape.offset)
    raise TypeError(f"not a collision shape: {type(shape).__name__}")


def bounding_sphere(shape: Shape) -> tuple[np.ndarray, float]:
    """(centre in the shape's frame, radius) of a ball that contains the shape (not for a
    half-space, which has none)."""
    if isinstance(shape, Sphere):
        return np.zeros(3), shape.radius
    if isinstance(shape, Box):
        return np.zeros(3), float(np.linalg.norm(shape.size)) / 2.0
    if isinstance(shape, Cylinder):
        return np.zeros(3), float(np.hypot(shape.radius, shape.length / 2.0))
    if isinstance(shape, Capsule):
        return np.zeros(3), shape.radius + shape.length / 2.0
    if isinstance(shape, ConvexMesh):
        vertices = shape.vertices
        centre = (vertices.min(axis=0) + vertices.max(axis=0)) / 2.0
        return centre, float(np.linalg.norm(vertices - centre, axis=1).max())
    raise TypeError(f"no bounding sphere for {type(shape).__name__}")
