"""Shapes of :mod:`coop_kinematics.model.collision` as coal geometries, and their bounding
spheres for the broadphase. Built once, when a :class:`~.scene.CollisionScene` is made."""

from __future__ import annotations

import coal
import numpy as np

from coop_kinematics.jit import compiled, numba_enabled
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


def bounding_capsule(shape: Shape) -> tuple[np.ndarray, np.ndarray, float]:
    """(segment end p0, segment end p1, radius), in the shape's frame, of a capsule that
    contains the shape (not for a half-space): exact for spheres, capsules and cylinders; for
    boxes and convex meshes the capsule of their vertices about their longest principal
    axis (convex, so containing the vertices contains the hull)."""
    if isinstance(shape, Sphere):
        return np.zeros(3), np.zeros(3), shape.radius
    if isinstance(shape, (Cylinder, Capsule)):
        half = np.array([0.0, 0.0, shape.length / 2.0])
        return -half, half, shape.radius
    if isinstance(shape, Box):
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        return _capsule_of_points(corners * np.asarray(shape.size) / 2.0)
    if isinstance(shape, ConvexMesh):
        return _capsule_of_points(shape.vertices)
    raise TypeError(f"no bounding capsule for {type(shape).__name__}")


def _capsule_of_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    centre = points.mean(axis=0)
    _, _, axes = np.linalg.svd(points - centre)
    axis = axes[0]
    along = (points - centre) @ axis
    across = np.linalg.norm(points - centre - np.outer(along, axis), axis=1)
    radius = float(across.max())
    reach = np.sqrt(np.maximum(radius**2 - across**2, 0.0))
    start, end = float((along + reach).min()), float((along - reach).max())
    if start > end:  # a short body: one ball about the middle
        middle = (start + end) / 2.0
        point = centre + middle * axis
        return point, point, float(np.linalg.norm(points - point, axis=1).max())
    # each point is within the radius of the segment [start, end] (its foot, or an end)
    return centre + start * axis, centre + end * axis, radius


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
                      ) -> np.ndarray:
    """(m,) distances between the segments [p0, p1] and [q0, q1] ((m, 3) each), by the clamped
    closest points of Ericson, *Real-Time Collision Detection* (2005), sec. 5.1.9."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-18
    safe_a, safe_e = np.where(a > tiny, a, 1.0), np.where(e > tiny, e, 1.0)
    denominator = a * e - b * b
    s = np.where(denominator > tiny, np.clip((b * f - c * e) / np.where(
        denominator > tiny, denominator, 1.0), 0.0, 1.0), 0.0)
    t = np.where(e > tiny, (b * s + f) / safe_e, 0.0)
    s = np.where((t < 0.0) | (e <= tiny), np.clip(-c / safe_a, 0.0, 1.0), np.where(
        t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    s = np.where(a > tiny, s, 0.0)
    t = np.where(a > tiny, t, f / safe_e)  # p a point: its foot on q
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p0 + d1 * s[:, None] - q0 - d2 * t[:, None], axis=1)


# -- the placing and the broadphase as compiled loops (numba, when enabled) ----------------


def _place_loop(frame_poses: np.ndarray, body_frame_row: np.ndarray,
                origin_rotations: np.ndarray, origin_translations: np.ndarray,
                bodies: np.ndarray, rotations: np.ndarray, translations: np.ndarray) -> None:
    """World rotation and translation of the shapes ``bodies`` (frame pose @ origin) into
    ``rotations`` (B, 3, 3) and ``translations`` (B, 3)."""
    for body in bodies:
        frame = frame_poses[body_frame_row[body]]
        for i in range(3):
            for j in range(3):
                rotations[body, i, j] = (frame[i, 0] * origin_rotations[body, 0, j]
                                         + frame[i, 1] * origin_rotations[body, 1, j]
                                         + frame[i, 2] * origin_rotations[body, 2, j])
            translations[body, i] = (frame[i, 0] * origin_translations[body, 0]
                                     + frame[i, 1] * origin_translations[body, 1]
                                     + frame[i, 2] * origin_translations[body, 2] + frame[i, 3])


place_bodies_compiled = compiled(_place_loop) if numba_enabled() else None


def _segment_gap(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """The distance of two segments (scalar ``segment_distances``: Ericson, sec. 5.1.9)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    tiny = 1e-18
    if a <= tiny and e <= tiny:
        s, t = 0.0, 0.0
    elif a <= tiny:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = d1 @ r
        if e <= tiny:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1 @ d2
            denominator = a * e - b * b
            s = min(max((b * f - c * e) / denominator, 0.0), 1.0) if denominator > tiny else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = min(max(-c / a, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    gap = p0 + d1 * s - q0 - d2 * t
    return float(np.sqrt(gap @ gap))


_segment_gap_compiled = compiled(_segment_gap) if numba_enabled() else _segment_gap


def _near_pairs_loop(rotations: np.ndarray, translations: np.ndarray, centres: np.ndarray,
                     ends: np.ndarray, pair_a: np.ndarray, pair_b: np.ndarray,
                     sphere_limit: np.ndarray, capsule_limit: np.ndarray,
                     halfspace_normal: np.ndarray, is_halfspace: np.ndarray,
                     world: np.ndarray, out: np.ndarray) -> int:
    """The broadphase of ``CollisionScene`` in one loop: each body's sphere centre and capsule
    ends in the world (into ``world`` (B, 3, 3)), then every pair's sphere and capsule test;
    writes the indices of the pairs that pass both into ``out`` and returns how many."""
    for body in range(len(rotations)):
        for i in range(3):
            for row, point in ((0, centres[body]), (1, ends[body, 0]), (2, ends[body, 1])):
                world[body, row, i] = (translations[body, i]
                                       + rotations[body, i, 0] * point[0]
                                       + rotations[body, i, 1] * point[1]
                                       + rotations[body, i, 2] * point[2])
    count = 0
    for k in range(len(pair_a)):
        a, b = pair_a[k], pair_b[k]
        if is_halfspace[k]:
            n = halfspace_normal[k]
            if world[a, 0] @ n >= sphere_limit[k]:
                continue
            if min(world[a, 1] @ n, world[a, 2] @ n) >= capsule_limit[k]:
                continue
        else:
            gap = 0.0
            for i in range(3):
                gap += (world[a, 0, i] - world[b, 0, i]) ** 2
            if np.sqrt(gap) >= sphere_limit[k]:
                continue
            if _segment_gap_compiled(world[a, 1], world[a, 2], world[b, 1], world[b, 2]
                                     ) >= capsule_limit[k]:
                continue
        out[count] = k
        count += 1
    return count


near_pairs_compiled = compiled(_near_pairs_loop) if numba_enabled() else None
