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
  task is to reach the surface); >= 0 checks it with that safety distance.

``collision_scene(values, robots)`` builds the scene (None with ``collision_check`` false);
a bad value raises :class:`~coop_kinematics.ros.params.ConfigurationError` naming the
parameter (the node then exits 2 with that one line).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from coop_kinematics.collision import CollisionScene
from coop_kinematics.ros.cooperation_node import base_pose_matrix
from coop_kinematics.ros.params import ConfigurationError, ParameterSpec

__all__ = ["COLLISION_PARAMETERS", "collision_scene", "disabled_pairs"]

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


def collision_scene(values: Mapping[str, Any], robots: Mapping[str, Any]
                    ) -> CollisionScene | None:
    """The cell's scene for ``robots["tool"]`` and ``robots["part"]`` (see the module
    docstring); None when ``collision_check`` is false."""
    if not values["collision_check"]:
        return None
    margin = values["tool_workpiece_margin"]
    try:
        return CollisionScene(
            robots["tool"], robots["part"], base_pose_matrix(values["tool_base_pose"]),
            base_pose_matrix(values["part_base_pose"]),
            robots["tool"].model.collision_bodies, robots["part"].model.collision_bodies,
            disabled_pairs=disabled_pairs(list(values["disabled_collision_pairs"])),
            influence_distance=values["collision_influence_distance"],
            safety_distance=values["collision_safety_distance"],
            gain=values["collision_gain"],
            tool_workpiece_margin=None if margin < 0.0 else margin)
    except ValueError as exc:
        raise ConfigurationError(f"parameters 'collision_*' / 'disabled_collision_pairs': "
                                 f"{exc}") from exc
