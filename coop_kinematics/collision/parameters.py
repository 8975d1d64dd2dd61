"""``cooperative_servo``'s collision parameters and the cell's ``CollisionScene`` they build.

The shapes of the robots' links come with their descriptions (a robot file's
``collision:`` block, a URDF's ``<collision>``: ``RobotModel.collision_bodies``); these
parameters add the cell around them and the damper's settings (docs/collision.md says what
each shape is, docs/ros-interface-servo.md how the servo uses them):

- ``collision_check`` (default true): build the scene and hold its velocity dampers; false:
  no collision checking at all;
- ``collision_influence_distance`` d_i (0.05 m), ``collision_safety_distance`` d_s (0.01 m),
  ``collision_gain`` xi (m/s; ``xi x publish_period <= d_i - d_s``);
- ``disabled_collision_pairs``: pairs never checked, each ``"name_a name_b"`` (scene body
  names such as ``tool/arm``, or link names);
- ``tool_workpiece_margin``: negative (default) leaves the tool / workpiece pair out (the
  task is to reach the surface); >= 0 checks it with that safety distance;
- ``cell``: a cell file (YAML: the world obstacles, ``model/cell_file.py``);
- ``srdf``: an SRDF file whose ``<disable_collisions>``, ``<disable_default_collisions>`` and
  ``<enable_collisions>`` turn pairs off as MoveIt reads them (``model/srdf.py``), within each
  robot (the pairs of one robot's links; pairs across the robots go in
  ``disabled_collision_pairs``);
- ``tool_shapes`` / ``workpiece_shapes``: YAML rows of shapes on the tool robot's / part
  robot's tip frame (the tool, the workpiece; rows as in a cell file);
- ``collision_markers_period`` (0.1 s): ``~/collision_markers``
  (``coop_kinematics/ros/collision_markers.py``);
- ``mesh_search_paths``: where a URDF robot's ``package://`` and relative mesh files are
  looked for (after the ament index), before the URDF's own directory.

A robot from a robot file or a built-in brings its ``collision:`` block; a URDF robot given
by ``<role>_robot`` (a .urdf file) or ``<role>_robot_description`` (text) brings its
``<collision>`` shapes, read here with ``mesh_search_paths``; a robot read from its
``<role>/robot_description`` topic brings them too, read with the description by
``description_reader(values)`` (the same reader as for text: the ament index, then
``mesh_search_paths``; no file directory).

``collision_scene(values, robots)`` builds the scene (None with ``collision_check`` false);
a bad value raises :class:`~coop_kinematics.parameters.ConfigurationError` naming the
parameter (the node then exits 2 with that one line).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from coop_kinematics.collision import CollisionScene
from coop_kinematics.model.cell_file import load_cell_file, tip_bodies
from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot import RobotModel
from coop_kinematics.model.srdf import srdf_disabled_pairs
from coop_kinematics.model.urdf import model_from_urdf_string
from coop_kinematics.model.urdf_collision import urdf_collision_bodies, with_urdf_collision
from coop_kinematics.parameters import ConfigurationError, ParameterSpec, base_pose_matrix

__all__ = ["COLLISION_PARAMETERS", "collision_scene", "description_reader", "disabled_pairs",
           "robot_bodies"]

COLLISION_PARAMETERS = (
    ParameterSpec(
        "collision_check", True,
        "Hold the velocity dampers of every checked pair of bodies closer than "
        "collision_influence_distance (docs/collision.md); false: no collision checking.",
        read_only=True),
    ParameterSpec(
        "collision_influence_distance", 0.05,
        "d_i (m): pairs closer than this are slowed by their velocity damper.",
        minimum=1e-4, maximum=10.0, read_only=True),
    ParameterSpec(
        "collision_safety_distance", 0.01,
        "d_s (m): the distance the dampers keep (below collision_influence_distance).",
        minimum=0.0, maximum=10.0, read_only=True),
    ParameterSpec(
        "collision_gain", 0.5,
        "xi (m/s): the approach speed the damper allows at d_i, falling to 0 at d_s; "
        "xi x publish_period must be <= d_i - d_s.",
        minimum=1e-6, maximum=100.0, read_only=True),
    ParameterSpec(
        "disabled_collision_pairs", [""],
        "Pairs never checked, each 'name_a name_b' (scene body names such as tool/arm or "
        "part/link1, or link names); empty strings are ignored.",
        read_only=True),
    ParameterSpec(
        "cell", "", "Cell file (YAML) of the world obstacles (docs/collision.md); empty: none.",
        read_only=True),
    ParameterSpec(
        "srdf", "",
        "SRDF file: the pairs its <disable_collisions>, <disable_default_collisions> and "
        "<enable_collisions> turn off, as MoveIt reads them, are not checked (within each "
        "robot); empty: none.", read_only=True),
    ParameterSpec(
        "tool_shapes", "",
        "The tool: YAML list of shapes on the tool robot's tip frame, rows as in a cell file "
        "(e.g. '[{name: tool, shape: cylinder, radius: 0.02, length: 0.1, xyz: [0, 0, "
        "-0.05]}]'); empty: none.", read_only=True),
    ParameterSpec(
        "workpiece_shapes", "",
        "The workpiece: YAML list of shapes on the part robot's tip frame; empty: none.",
        read_only=True),
    ParameterSpec(
        "mesh_search_paths", [""],
        "Directories where a URDF's package:// and relative mesh files are looked for (after "
        "the ament index, before the URDF's directory); empty strings are ignored.",
        read_only=True),
    ParameterSpec(
        "collision_markers_period", 0.1,
        "Period (s) of ~/collision_markers (visualization_msgs/MarkerArray in world_frame: "
        "the bodies, and the pairs within the influence distance); 0: not published.",
        minimum=0.0, maximum=3600.0, read_only=True),
    ParameterSpec(
        "tool_workpiece_margin", -1.0,
        "Safety distance (m) of the tool against the workpiece; negative: that pair is not "
        "checked (reaching the surface is the task).",
        minimum=-1.0, maximum=10.0, read_only=True),
)


def disabled_pairs(entries: list[str]) -> set[frozenset[str]]:
    """``disabled_collision_pairs`` as sets of two names (empty entries ignored)."""
    pairs = set()
    for entry in entries:
        names = entry.split()
        if not names:
            continue
        if len(names) != 2 or names[0] == names[1]:
            raise ConfigurationError(
                f"parameter 'disabled_collision_pairs': {entry!r} is not two different names "
                "separated by a space")
        pairs.add(frozenset(names))
    return pairs


def _search_paths(values: Mapping[str, Any]) -> list[str]:
    return [path for path in values["mesh_search_paths"] if path]


def description_reader(values: Mapping[str, Any]) -> Callable[..., RobotModel] | None:
    """How a robot_description from the topic is read (``RobotDescriptionSource``'s
    ``read_model``): with ``collision_check``, the chain and its URDF's ``<collision>``
    shapes, as for ``<role>_robot_description`` text (meshes from the ament index, then
    ``mesh_search_paths``; no file directory, so plain relative mesh paths are looked for
    under ``mesh_search_paths`` only); without it, None (the chain only)."""
    if not values["collision_check"]:
        return None
    searched = _search_paths(values)

    def read(text: str, base_link: str | None, tip_link: str | None,
             source: str) -> RobotModel:
        model = model_from_urdf_string(text, base_link, tip_link, source=source)
        return with_urdf_collision(model, text, source, None, searched)

    return read


def robot_bodies(values: Mapping[str, Any], role: str, robot: Any) -> tuple:
    """The ``role`` robot's link shapes, its tool or workpiece shapes added."""
    bodies = tuple(robot.model.collision_bodies)
    searched = _search_paths(values)
    given = values[f"{role}_robot"].strip()
    if not bodies and given.lower().endswith(".urdf"):
        bodies = urdf_collision_bodies(Path(given).read_bytes(), robot.model, given,
                                       Path(given).resolve().parent, searched)
    elif not bodies and not given and values[f"{role}_robot_description"].strip():
        bodies = urdf_collision_bodies(values[f"{role}_robot_description"], robot.model,
                                       f"{role}_robot_description", None, searched)
    name = "tool_shapes" if role == "tool" else "workpiece_shapes"
    return bodies + tip_bodies(values[name], robot.n_joints, f"parameter '{name}'")


def collision_scene(values: Mapping[str, Any], robots: Mapping[str, Any]
                    ) -> CollisionScene | None:
    """The cell's scene for ``robots["tool"]`` and ``robots["part"]`` (see the module
    docstring); None when ``collision_check`` is false."""
    if not values["collision_check"]:
        return None
    margin = values["tool_workpiece_margin"]
    try:
        bodies = {role: robot_bodies(values, role, robots[role]) for role in ("tool", "part")}
        obstacles = load_cell_file(values["cell"]) if values["cell"] else ()
        disabled = disabled_pairs(list(values["disabled_collision_pairs"]))
        if values["srdf"]:
            for role in ("tool", "part"):
                links = {body.link for body in bodies[role]}
                disabled |= srdf_disabled_pairs(values["srdf"], links, f"{role}/")
    except (RobotFileError, OSError) as exc:
        raise ConfigurationError(f"collision model: {exc}") from exc
    try:
        return CollisionScene(
            robots["tool"], robots["part"], base_pose_matrix(values["tool_base_pose"]),
            base_pose_matrix(values["part_base_pose"]), bodies["tool"], bodies["part"],
            obstacles, disabled_pairs=disabled,
            influence_distance=values["collision_influence_distance"],
            safety_distance=values["collision_safety_distance"],
            gain=values["collision_gain"],
            tool_workpiece_margin=None if margin < 0.0 else margin)
    except ValueError as exc:
        raise ConfigurationError(f"parameters 'collision_*' / 'disabled_collision_pairs': "
                                 f"{exc}") from exc
