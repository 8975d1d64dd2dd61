"""A URDF's ``<collision>`` shapes -> :class:`~coop_kinematics.model.collision.CollisionBody`
on the frames of the base_link -> tip_link chain model (docs/collision.md, "URDF").

Which frame a link's shapes go on (the paper's numbering, as ``model/urdf.py`` builds it):
frame {i} is the child link of the chain's i-th moving joint, so a link is on the frame of the
last chain joint between base_link and it: base_link and the links fixed to it are on frame
0; the child of chain joint i and everything fixed below it (fixed joints are folded, as in
the chain) on frame i. Links that hang from the chain through joints that are not on it (a
gripper's fingers) are held at those joints' zero position, as Pinocchio's
``buildReducedModel`` at the neutral configuration holds them. Links outside base_link's
subtree are not part of the robot's model and are left out.

Each ``<collision>``: its ``<origin>`` (xyz, rpy as in ``urdf.py``: exact right angles)
and ``<geometry>``: ``box size``, ``cylinder radius length``, ``sphere radius``, ``capsule
radius length`` (axis z, as urdfdom's and Pinocchio's capsule) or ``mesh filename scale``.
A mesh is read with trimesh (STL, OBJ; DAE through pycollada), scaled, and reduced once,
here, to its convex hull
(:class:`ConvexMesh`, hull vertices and triangles). Mesh filenames:

- ``package://<package>/<path>``: the package's share directory from the ament index when
  ``ament_index_python`` can be imported and knows the package; else ``<dir>/<package>/<path>``
  or, for a ``<dir>`` named ``<package>``, ``<dir>/<path>``, for each ``<dir>`` of
  ``mesh_search_paths`` and then of the URDF file's directory and its parents;
- ``file://<absolute path>``; a plain path: relative to the URDF file's directory (then to
  each of ``mesh_search_paths``).

Bodies are named after their link (``<link>``, or ``<link>_<k>`` for a link's k-th shape, k
from 0, when it has several) and carry the link's name. Every problem raises RobotFileError
with one line naming the URDF and the link.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from coop_kinematics.model.collision import (
    Box,
    Capsule,
    CollisionBody,
    ConvexMesh,
    Cylinder,
    Shape,
    Sphere,
    pose_from_xyz_rpy,
    rigid_inverse,
)
from coop_kinematics.model.errors import RobotFileError, read_file_bytes
from coop_kinematics.model.robot import RobotModel
from coop_kinematics.model.urdf import model_from_urdf_string
from coop_kinematics.model.urdf_document import parse_number, read_urdf_document
from coop_kinematics.model.xml_reader import XmlElement, decode_xml_bytes, read_xml, shown
from coop_kinematics.rotation import rotation_from_rpy


def model_with_collision_from_urdf_file(
    path: str | Path, base_link: str | None = None, tip_link: str | None = None,
    mesh_search_paths: Sequence[str | Path] = (),
) -> RobotModel:
    """``model_from_urdf_file`` with the URDF's collision shapes in ``collision_bodies``."""
    source = str(path)
    data = read_file_bytes(path)
    model = model_from_urdf_string(data, base_link, tip_link, source=source)
    return with_urdf_collision(model, data, source, Path(path).resolve().parent,
                               mesh_search_paths)


def with_urdf_collision(model: RobotModel, xml: str | bytes, source: str = "robot_description",
                        urdf_directory: Path | None = None,
                        mesh_search_paths: Sequence[str | Path] = ()) -> RobotModel:
    """The same model with the collision shapes of the URDF text it was read from (module
    docstring); ``urdf_directory``: where relative mesh paths start (None: the text did not
    come from a file)."""
    bodies = urdf_collision_bodies(xml, model, source, urdf_directory, mesh_search_paths)
    return dataclasses.replace(model, collision_bodies=bodies)


def urdf_collision_bodies(xml: str | bytes, model: RobotModel, source: str = "robot_description",
                          urdf_directory: Path | None = None,
                          mesh_search_paths: Sequence[str | Path] = ()
                          ) -> tuple[CollisionBody, ...]:
    """The collision bodies of the URDF's links below ``model.base_frame``, on the model's
    frames (module docstring). ``model`` is the chain read from the same URDF."""
    document = read_urdf_document(xml, source)
    text = decode_xml_bytes(bytes(xml)) if isinstance(xml, bytes | bytearray) else xml
    robot = next(element for element in read_xml(text) if element.name == "robot")
    link_elements = {element.attributes.get("name"): element for element in robot.each("link")}
    chain_index = {name: i + 1 for i, name in enumerate(model.joint_names)}
    frames_zero = np.asarray(model.frame_poses_zero)
    finder = _MeshFinder(source, urdf_directory, mesh_search_paths)
    bodies: list[CollisionBody] = []
    # depth-first from base_link: (link, its pose at q = 0 in base_link, its frame number)
    stack: list[tuple[str, np.ndarray, int]] = [(model.base_frame, np.eye(4), 0)]
    while stack:
        link, pose, frame = stack.pop()
        element = link_elements[link]
        frame_pose = np.eye(4) if frame == 0 else frames_zero[frame - 1]
        in_frame = rigid_inverse(frame_pose) @ pose  # the link in its frame (constant)
        collisions = list(element.each("collision"))
        for k, collision in enumerate(collisions):
            name = link if len(collisions) == 1 else f"{link}_{k}"
            shape, origin = _collision(collision, finder, source, f"link '{shown(link)}'")
            bodies.append(CollisionBody(name, shape, frame, in_frame @ origin, link))
        for child in reversed(document.child_links.get(link, ())):
            joint = document.parent_joint[child]
            child_pose = pose @ pose_from_xyz_rpy(joint.xyz, _urdf_rotation(joint.rpy))
            stack.append((child, child_pose, chain_index.get(joint.name, frame)))
    return tuple(bodies)



def _urdf_rotation(rpy: tuple[float, ...]) -> np.ndarray:
    """The URDF rotation of an origin's rpy, as ``model/urdf.py`` makes the chain's (exact
    right angles), so that shapes and frames agree to the last bit."""
    return rotation_from_rpy(*rpy, exact_right_angles=True)


def _numbers(element: XmlElement, attribute: str, count: int, source: str, key: str,
             default: tuple[float, ...] | None = None) -> tuple[float, ...]:
    text = element.attributes.get(attribute)
    if text is None:
        if default is None:
            raise RobotFileError(source, key, f"<{element.name}> has no {attribute} (line "
                                 f"{element.line})")
        return default
    values = [parse_number(piece) for piece in text.split()]
    if len(values) != count or any(value is None for value in values):
        raise RobotFileError(source, key, f"<{element.name}> {attribute} '{shown(text)}' is not "
                             f"{count} number{'s' if count > 1 else ''} (line {element.line})")
    return tuple(float(value) for value in values if value is not None)


def _collision(collision: XmlElement, finder: _MeshFinder, source: str, key: str
               ) -> tuple[Shape, np.ndarray]:
    """One <collision>: its shape and its origin in the link's frame."""
    origin_element = collision.first("origin")
    xyz, rpy = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    if origin_element is not None:
        xyz = _numbers(origin_element, "xyz", 3, source, key, xyz)
        rpy = _numbers(origin_element, "rpy", 3, source, key, rpy)
    origin = pose_from_xyz_rpy(xyz, _urdf_rotation(rpy))
    geometry = collision.first("geometry")
    shapes = [] if geometry is None else list(geometry.children)
    if not shapes:
        raise RobotFileError(source, key, f"<collision> (line {collision.line}) has no "
                             "<geometry> shape (box, cylinder, sphere, capsule or mesh)")
    element = shapes[0]
    if element.name == "box":
        return _primitive(Box, element, key, source, _numbers(element, "size", 3, source, key)
                          ), origin
    if element.name == "sphere":
        return _primitive(Sphere, element, key, source,
                          *_numbers(element, "radius", 1, source, key)), origin
    if element.name in ("cylinder", "capsule"):
        (radius,) = _numbers(element, "radius", 1, source, key)
        (length,) = _numbers(element, "length", 1, source, key)
        kind = Cylinder if element.name == "cylinder" else Capsule
        return _primitive(kind, element, key, source, radius, length), origin
    if element.name == "mesh":
        filename = element.attributes.get("filename")
        if not filename:
            raise RobotFileError(source, key, f"<mesh> has no filename (line {element.line})")
        scale = _numbers(element, "scale", 3, source, key, (1.0, 1.0, 1.0))
        return convex_hull_of_mesh(finder.find(filename, key), scale, source, key), origin
    raise RobotFileError(source, key, f"unknown <geometry> shape <{shown(element.name)}> (line "
                         f"{element.line}; box, cylinder, sphere, capsule or mesh)")


def _primitive(kind: type, element: XmlElement, key: str, source: str, *sizes: object) -> Shape:
    try:
        return kind(*sizes)
    except ValueError as exc:
        raise RobotFileError(source, key, f"{exc} (line {element.line})") from None


class _MeshFinder:
    """Where mesh filenames point (module docstring)."""

    def __init__(self, source: str, urdf_directory: Path | None,
                 mesh_search_paths: Sequence[str | Path]) -> None:
        self.source = source
        self.search = [Path(path) for path in mesh_search_paths]
        self.urdf_directory = urdf_directory
        around = [] if urdf_directory is None else [urdf_directory, *urdf_directory.parents]
        self.package_roots = [*self.search, *around]

    def find(self, filename: str, key: str) -> Path:
        tried: list[Path] = []
        if filename.startswith("package://"):
            package, _, rest = filename[len("package://"):].partition("/")
            share = _ament_share_directory(package)
            candidates = [] if share is None else [Path(share) / rest]
            for root in self.package_roots:
                candidates.append(root / package / rest)
                if root.name == package:
                    candidates.append(root / rest)
        elif filename.startswith("file://"):
            candidates = [Path(filename[len("file://"):])]
        else:
            starts = ([] if self.urdf_directory is None else [self.urdf_directory]) + self.search
            candidates = [Path(filename)] if Path(filename).is_absolute() else [
                start / filename for start in starts]
        for candidate in candidates:
            tried.append(candidate)
            if candidate.is_file():
                return candidate
        where = ", ".join(str(path) for path in tried[:4]) or "no search path given"
        more = f", ... ({len(tried)} places)" if len(tried) > 4 else ""
        raise RobotFileError(self.source, key, f"mesh '{shown(filename)}' not found (looked in "
                             f"{where}{more}; set mesh_search_paths)")


def _ament_share_directory(package: str) -> str | None:
    """The package's share directory from the ament index, or None (no ROS, not found)."""
    try:
        from ament_index_python.packages import get_package_share_directory
    except ImportError:
        return None
    try:
        return get_package_share_directory(package)
    except (LookupError, ValueError, OSError):  # PackageNotFoundError is a KeyError
        return None


@functools.lru_cache(maxsize=256)
def _hull(path: Path, mtime_ns: int, scale: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    mesh = trimesh.load(str(path), force="mesh")
    vertices = np.asarray(mesh.vertices, dtype=float) * np.asarray(scale)
    hull = trimesh.Trimesh(vertices=vertices, process=False).convex_hull
    return np.array(hull.vertices, dtype=float), np.array(hull.faces, dtype=np.int64)


def convex_hull_of_mesh(path: Path, scale: Sequence[float] = (1.0, 1.0, 1.0),
                        source: str = "", key: str = "") -> ConvexMesh:
    """The convex hull of a mesh file (STL, OBJ, DAE; trimesh), its vertices scaled by
    ``scale`` first. Read once per file, scale and modification time."""
    try:
        vertices, faces = _hull(path.resolve(), path.stat().st_mtime_ns, tuple(scale))
        return ConvexMesh(vertices, faces)
    except Exception as exc:  # trimesh raises many types (ValueError, KeyError, IndexError)
        raise RobotFileError(source or str(path), key, f"mesh '{path}' cannot be read as a "
                             f"solid with volume ({type(exc).__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})") from None
