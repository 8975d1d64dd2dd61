"""The robot model from the ``robot_description`` topic, as ROS 2 Jazzy publishes it.

robot_state_publisher publishes the URDF it was given on ``robot_description``
(std_msgs/String, reliable, transient local, keep last 1), and controller_manager reads it
from there. A node of this package whose parameters name no robot does the same:

- ``DESCRIPTION_QOS``: the subscription profile (reliable, transient local, keep last 1),
  so a node started after the publisher still gets the latched description.
- ``RobotDescriptionSource(node, topic, base_link, tip_link, on_robot, names_in_flight,
  read_model=None)``: subscribes ``topic`` (relative names follow the node's namespace and
  remappings). Each description is read with ``read_model`` (default
  ``coop_kinematics.model.urdf.model_from_urdf_string``: chain ``base_link`` -> ``tip_link``;
  empty: the URDF's root link and its single leaf; ``cooperative_servo`` passes
  ``collision.parameters.description_reader``, which adds the URDF's ``<collision>``
  shapes), wrapped in the :class:`~coop_kinematics.Robot` front door and handed to
  ``on_robot(robot)``, which builds whatever the node needs from it. The rules:

  - until a first description is accepted ``robot`` is None and the node publishes nothing;
    its diagnostics say it is waiting (``status()``: WARN, ``waiting for robot_description
    on <topic>``);
  - a description equal (as text) to the one in use changes nothing (``unchanged``);
  - a later, different one is accepted only if every joint of its chain is named in the
    joint_states in flight (``names_in_flight()``: the names of the latest joint_states the
    node read, None before any; the last names seen are remembered across rebuilds), as the
    node's input check will want them; otherwise it is refused (``joint_mismatch``):
    diagnostics ERROR naming the missing joints, the old model kept;
  - a description the reader refuses (or an empty one; for the servo also one whose meshes
    cannot be found or read) is ``malformed``: counted every
    time, logged once (an ERROR line, not repeated while the same text comes again),
    diagnostics ERROR; the node keeps what it had;
  - ``on_robot`` may refuse a description that does not fit the node's other parameters by
    raising :class:`~coop_kinematics.ros.params.ConfigurationError` or ``ValueError``
    (``unusable``, like ``joint_mismatch``); any other exception it raises is counted as
    ``internal_error``. Nothing on the topic ever stops the node.

  The ERROR lasts while the latest description received is the refused one (the node does
  not run what the topic says); the next accepted or unchanged description clears it.
  ``take(text)`` applies the rules to one description (the subscription calls it).
  ``key_values(prefix)`` are the diagnostics pairs (``<prefix>.source``, ``.state``:
  ``waiting``, ``ok``, ``malformed``, ``joint_mismatch``, ``unusable``, ``internal_error``;
  ``.received``, ``.models_built``, ``.unchanged``, ``.malformed``, ``.joint_mismatch``,
  ``.unusable``, ``.internal_error``, ``.inputs_while_waiting``, ``.last_problem``,
  ``.publishers``). ``input_while_waiting()`` counts a joint_states message dropped because
  no model exists yet.
- ``robot_or_description(node, values, prefix, topic, on_robot, names_in_flight,
  read_model=None)``: the
  choice the nodes make: when the parameters (``<prefix>robot``, ``<prefix>robot_description``,
  declared with ``coop_kinematics.parameters.robot_parameter_specs``) name a robot, it is loaded now
  (a bad one stops the node at start: ConfigurationError) and given to ``on_robot``, and the
  result is None; when both are empty, a ``RobotDescriptionSource`` on ``topic``.
- ``role_descriptions(node, values, roles, on_robot, names_in_flight, read_model=None)``: the
  same for each
  role of a two-robot node (``<role>_`` parameters, ``<role>/robot_description``;
  ``on_robot(role, robot)``, ``names_in_flight(role)``): the sources of the roles whose
  robot comes from the topic.
- ``description_parameter_specs(prefix, default_robot, topic)`` (defined in
  ``coop_kinematics.parameters``): the four robot parameters, ``<prefix>robot`` saying
  where an empty one takes the description from.
- ``description_report(sources)``: the diagnostics of a node's sources (keyed by their
  values' prefix): highest level, problem lines, values; ``fill_waiting_status(status,
  sources, pairs)``: the whole status of a node that has no model yet;
  ``waiting_role_values(robots, inputs_without_model, roles)``: a two-robot node's pairs for
  it (``<role>_robot``, ``<role>.inputs_without_model``).
"""

from __future__ import annotations

import functools
import gc
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from coop_kinematics import Robot
from coop_kinematics.description_rules import DescriptionRules
from coop_kinematics.model.robot import RobotModel
from coop_kinematics.parameters import robot_from_parameters
from coop_kinematics.ros.diagnostics import key_values
from coop_kinematics.streams.input_report import OK

__all__ = [
    "DESCRIPTION_QOS",
    "RobotDescriptionSource",
    "description_report",
    "fill_waiting_status",
    "robot_or_description",
    "role_descriptions",
    "waiting_role_values",
]

DESCRIPTION_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


class RobotDescriptionSource(DescriptionRules):
    """The ``robot_description`` topic of one robot; see the module docstring (the rules:
    ``coop_kinematics/description_rules.py``)."""

    def __init__(
        self,
        node,
        topic: str,
        base_link: str,
        tip_link: str,
        on_robot: Callable[[Robot], None],
        names_in_flight: Callable[[], Sequence[str] | None],
        read_model: Callable[..., RobotModel] | None = None,
    ) -> None:
        self.node = node
        self.subscription = node.create_subscription(String, topic, self._on_message,
                                                     DESCRIPTION_QOS)
        # the resolved name: namespace and remappings
        super().__init__(self.subscription.topic_name, base_link, tip_link, on_robot,
                         names_in_flight, node.get_logger(), read_model)

    def _on_message(self, msg: String) -> None:
        self.take(msg.data)
        # a (re)built model lives as long as the node: collected and frozen now, as
        # run_node_main does at start, not walked by a full collection later while the robots
        # move on a held command (a servo rebuilt: 1.4 s from empty caches, 0.3 s from warm)
        gc.collect()
        gc.freeze()

    def publishers(self) -> int:
        """The topic's publisher count."""
        return self.subscription.get_publisher_count()


def robot_or_description(
    node,
    values: Mapping[str, Any],
    prefix: str,
    topic: str,
    on_robot: Callable[[Robot], None],
    names_in_flight: Callable[[], Sequence[str] | None],
    read_model: Callable[..., RobotModel] | None = None,
) -> RobotDescriptionSource | None:
    """The robot the parameters name, given to ``on_robot`` now (None returned), or, when
    ``<prefix>robot`` and ``<prefix>robot_description`` are both empty, the
    ``RobotDescriptionSource`` of ``topic`` (see the module docstring).

    Raises:
        ConfigurationError: the parameters name a robot that cannot be loaded (one line).
    """
    if values[f"{prefix}robot"].strip() or values[f"{prefix}robot_description"].strip():
        on_robot(robot_from_parameters(values, prefix))
        return None
    return RobotDescriptionSource(node, topic, values[f"{prefix}base_link"],
                                  values[f"{prefix}tip_link"], on_robot, names_in_flight,
                                  read_model)


def role_descriptions(
    node,
    values: Mapping[str, Any],
    roles: Sequence[str],
    on_robot: Callable[[str, Robot], None],
    names_in_flight: Callable[[str], Sequence[str] | None],
    read_model: Callable[..., RobotModel] | None = None,
) -> dict[str, RobotDescriptionSource]:
    """``robot_or_description`` for each of ``roles`` (parameters ``<role>_robot``, ...; topic
    ``<role>/robot_description``); the sources of the roles whose robot is read from the
    topic. Raises ConfigurationError as ``robot_or_description``."""
    sources = {}
    for role in roles:
        source = robot_or_description(node, values, f"{role}_", f"{role}/robot_description",
                                      functools.partial(on_robot, role),
                                      functools.partial(names_in_flight, role), read_model)
        if source is not None:
            sources[role] = source
    return sources


def description_report(
    sources: Mapping[str, RobotDescriptionSource],
) -> tuple[bytes, list[str], list[tuple[str, Any]]]:
    """The diagnostics of a node's description sources, keyed by the prefix of their values
    (``robot_description``, ``tool.robot_description``): the highest level (OK when none),
    the problem lines, the values."""
    level, problems, pairs = OK, [], []
    for prefix, source in sources.items():
        source_level, problem = source.status()
        if problem is not None:
            level = max(level, source_level)
            problems.append(problem)
        pairs += source.key_values(prefix)
    return level, problems, pairs


def fill_waiting_status(status: DiagnosticStatus,
                        sources: Mapping[str, RobotDescriptionSource],
                        pairs: Sequence[tuple[str, Any]]) -> None:
    """``status`` of a node that has no model yet: the sources' level and problems (waiting,
    or the latest description refused), ``pairs`` then the sources' values."""
    level, problems, description_pairs = description_report(sources)
    status.level = level
    status.message = "; ".join(problems) if problems else "ok"
    status.values = key_values([*pairs, *description_pairs])


def waiting_role_values(robots: Mapping[str, Robot], inputs_without_model: Mapping[str, int],
                        roles: Sequence[str]) -> list[tuple[str, Any]]:
    """A two-robot node's values while it waits for a model: ``<role>_robot`` (the robot's
    name, ``""`` while unknown) for each of ``roles``, then ``<role>.inputs_without_model``
    (joint_states dropped because the pair was not built yet)."""
    return [
        *((f"{role}_robot", robots[role].name if role in robots else "") for role in roles),
        *((f"{role}.inputs_without_model", n) for role, n in inputs_without_model.items()),
    ]
