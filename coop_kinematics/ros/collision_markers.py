"""``cooperative_servo``'s ``~/collision_markers``: the cell's collision model for RViz.

A ``visualization_msgs/MarkerArray`` every ``collision_markers_period`` (0.1 s: 10 Hz), in
``world_frame`` (RViz shows it with that fixed frame and no TF), from the latest joint
states:

- namespace ``bodies``: one marker per body of the scene (id = its index), its shape placed
  where the scene places it: ``SPHERE``, ``CUBE`` (boxes; a half-space as a 4 m x 4 m slab
  2 cm thick on its solid side), ``CYLINDER``; a capsule as its cylinder plus two spheres
  (ids 1000 + 2k, 1001 + 2k); a convex mesh as a ``TRIANGLE_LIST`` of its hull. Robot bodies
  grey-blue, obstacles grey, half transparent;
- namespace ``pairs``: one ``LINE_LIST`` (id 0) with a segment between the witness points of
  each checked pair closer than the influence distance, coloured by distance: red at or
  below the safety distance d_s, through yellow, to green at the influence distance d_i.

Published only while someone subscribes (RViz, ``ros2 topic echo``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from coop_kinematics.collision import CollisionQueryError, CollisionScene
from coop_kinematics.model.collision import Box, Capsule, ConvexMesh, Cylinder, HalfSpace, Sphere
from coop_kinematics.ros.message_conversions import fill_pose
from coop_kinematics.ros.qos import output_qos

__all__ = ["CollisionMarkers", "distance_colour"]

_ROBOT = (0.55, 0.6, 0.75, 0.5)
_OBSTACLE = (0.6, 0.6, 0.6, 0.4)
_SLAB = (4.0, 4.0, 0.02)  # a half-space drawn as a slab (m)


def distance_colour(d: float, safety: float, influence: float) -> tuple[float, float, float]:
    """Red at d <= d_s, yellow half way, green at d >= d_i (r, g, b)."""
    t = float(np.clip((d - safety) / (influence - safety), 0.0, 1.0))
    return (min(1.0, 2.0 * (1.0 - t)), min(1.0, 2.0 * t), 0.0)


class CollisionMarkers:
    """The markers of ``scene`` on ``<node>/collision_markers`` (see the module docstring)."""

    def __init__(self, node: Any, scene: CollisionScene, world_frame: str) -> None:
        self.scene = scene
        self.publisher = node.create_publisher(MarkerArray, "~/collision_markers",
                                               output_qos(1))
        self.clock = node.get_clock()
        self.published = 0
        self.failed = 0
        self.message = MarkerArray()
        self._placed: list[tuple[Marker, int, np.ndarray]] = []  # marker, body, offset pose
        for k, entry in enumerate(scene.bodies):
            self._add_body(k, entry.body.shape, entry.side == 2, world_frame)
        self.lines = Marker(ns="pairs", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        self.lines.header.frame_id = world_frame
        self.lines.scale.x = 0.005
        self.lines.pose.orientation.w = 1.0
        self.message.markers.append(self.lines)

    def _marker(self, marker_id: int, kind: int, frame: str, obstacle: bool) -> Marker:
        marker = Marker(ns="bodies", id=marker_id, type=kind, action=Marker.ADD)
        marker.header.frame_id = frame
        marker.color = ColorRGBA(**dict(zip("rgba", _OBSTACLE if obstacle else _ROBOT,
                                            strict=True)))
        self.message.markers.append(marker)
        return marker

    def _add_body(self, k: int, shape: Any, obstacle: bool, frame: str) -> None:
        offset = np.eye(4)
        if isinstance(shape, Sphere):
            marker = self._marker(k, Marker.SPHERE, frame, obstacle)
            marker.scale.x = marker.scale.y = marker.scale.z = 2.0 * shape.radius
        elif isinstance(shape, Box | HalfSpace):
            marker = self._marker(k, Marker.CUBE, frame, obstacle)
            size = shape.size if isinstance(shape, Box) else _SLAB
            marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in size)
        elif isinstance(shape, Cylinder | Capsule):
            marker = self._marker(k, Marker.CYLINDER, frame, obstacle)
            marker.scale.x = marker.scale.y = 2.0 * shape.radius
            marker.scale.z = shape.length
            if isinstance(shape, Capsule):
                for end, sign in enumerate((-1.0, 1.0)):
                    cap = self._marker(1000 + 2 * k + end, Marker.SPHERE, frame, obstacle)
                    cap.scale.x = cap.scale.y = cap.scale.z = 2.0 * shape.radius
                    shift = np.eye(4)
                    shift[2, 3] = sign * shape.length / 2.0
                    self._placed.append((cap, k, shift))
        elif isinstance(shape, ConvexMesh):
            marker = self._marker(k, Marker.TRIANGLE_LIST, frame, obstacle)
            marker.scale.x = marker.scale.y = marker.scale.z = 1.0
            faces = shape.faces if shape.faces is not None else np.zeros((0, 3), dtype=int)
            marker.points = [Point(x=float(x), y=float(y), z=float(z))
                             for x, y, z in shape.vertices[np.asarray(faces).reshape(-1)]]
        else:
            raise TypeError(f"no marker for shape {type(shape).__name__}")
        if isinstance(shape, HalfSpace):  # the slab's top face on the plane, solid below
            normal = np.asarray(shape.normal, dtype=float)
            axis = np.cross([0.0, 0.0, 1.0], normal)
            angle = np.arctan2(np.linalg.norm(axis), normal[2])
            offset = np.eye(4)
            if np.linalg.norm(axis) > 1e-12:
                axis /= np.linalg.norm(axis)
                skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]],
                                 [-axis[1], axis[0], 0]])
                offset[:3, :3] = np.eye(3) + np.sin(angle) * skew + (
                    1 - np.cos(angle)) * skew @ skew
            offset[:3, 3] = normal * (shape.offset - _SLAB[2] / 2.0)
        self._placed.append((marker, k, offset))

    def publish(self, q_tool: np.ndarray, q_part: np.ndarray) -> None:
        """Place every marker at (q_tool, q_part) and publish (a failed query is counted);
        nothing is computed or sent while no one subscribes (a UR5 + Panda message, its
        hulls' triangle lists, costs milliseconds on the servo's executor)."""
        if self.publisher.get_subscription_count() == 0:
            return
        scene = self.scene
        try:
            poses = scene.body_poses(q_tool, q_part)
            rows = scene.damper_rows(q_tool, q_part)
            witnesses = [scene.witness_points(q_tool, q_part, pair) for pair in rows.pairs]
        except (CollisionQueryError, ValueError):
            self.failed += 1
            return
        stamp = self.clock.now().to_msg()
        for marker, k, offset in self._placed:
            body_pose = poses[scene.names[k]]
            # a half-space's pose is the world's: its slab is placed by the offset alone
            fill_pose(marker, offset if scene.bodies[k].side == 2 and isinstance(
                scene.bodies[k].body.shape, HalfSpace) else body_pose @ offset)
            marker.header.stamp = stamp
        points, colours = [], []
        for d, p_a, p_b, _ in witnesses:
            r, g, b = distance_colour(d, scene.safety_distance, scene.influence_distance)
            for p in (p_a, p_b):
                points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
                colours.append(ColorRGBA(r=r, g=g, b=b, a=1.0))
        self.lines.points, self.lines.colors = points, colours
        self.lines.header.stamp = stamp
        self.publisher.publish(self.message)
        self.published += 1
