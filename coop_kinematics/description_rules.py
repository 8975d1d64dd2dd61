"""What a node does with each ``robot_description`` it receives, ROS-free: the rules.

``DescriptionRules(topic, base_link, tip_link, on_robot, names_in_flight, logger,
read_model)`` applies them (``take(text)``); ``coop_kinematics/ros/robot_description.py``
subscribes the topic and documents the rules. Each description is read with
``read_model(text, base_link, tip_link, source=topic)`` (default
``coop_kinematics.model.urdf.model_from_urdf_string``: chain ``base_link`` -> ``tip_link``;
empty: the URDF's root link and its single leaf; a node that needs more of the URDF, such as
its ``<collision>`` shapes, passes its own reader) and handed to ``on_robot(robot)`` as a
:class:`~coop_kinematics.Robot`; ``DescriptionState`` is where the latest one left the node,
``status()`` and ``key_values(prefix)`` its diagnostics.
"""

from __future__ import annotations

import enum
import hashlib
from collections.abc import Callable, Sequence
from typing import Any

from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.model.robot import RobotModel
from coop_kinematics.model.urdf import model_from_urdf_string
from coop_kinematics.parameters import ConfigurationError
from coop_kinematics.robot import Robot
from coop_kinematics.streams.input_report import ERROR, OK, WARN

__all__ = ["DescriptionRules", "DescriptionState"]


class DescriptionState(enum.StrEnum):
    """Where the node stands with the latest description received (diagnostics value)."""

    WAITING = "waiting"
    OK = "ok"
    MALFORMED = "malformed"
    JOINT_MISMATCH = "joint_mismatch"
    UNUSABLE = "unusable"
    INTERNAL_ERROR = "internal_error"


_COUNTED = (
    DescriptionState.MALFORMED,
    DescriptionState.JOINT_MISMATCH,
    DescriptionState.UNUSABLE,
    DescriptionState.INTERNAL_ERROR,
)


def _digest(text: str) -> bytes:
    return hashlib.blake2b(text.encode("utf-8", "surrogatepass"), digest_size=16).digest()


class DescriptionRules:
    """The rules for one robot's descriptions (see the module docstring); ``topic`` names
    where they come from in messages, ``logger`` (``info``, ``error``) gets the lines."""

    def __init__(
        self,
        topic: str,
        base_link: str,
        tip_link: str,
        on_robot: Callable[[Robot], None],
        names_in_flight: Callable[[], Sequence[str] | None],
        logger: Any,
        read_model: Callable[..., RobotModel] | None = None,
    ) -> None:
        self.topic = topic
        self.read_model = read_model or model_from_urdf_string
        self.logger = logger
        self.base_link = base_link or None
        self.tip_link = tip_link or None
        self.on_robot = on_robot
        self.names_in_flight = names_in_flight
        self.robot: Robot | None = None
        self.state = DescriptionState.WAITING
        self.received = 0
        self.models_built = 0
        self.unchanged = 0
        self.counts = {state.value: 0 for state in _COUNTED}
        self.inputs_while_waiting = 0
        self.last_problem = ""
        self._known_names: tuple[str, ...] | None = None
        self._in_use: bytes | None = None  # digest of the description in use
        self._logged: bytes | None = None  # digest of the last refused description logged

    def publishers(self) -> int:
        """How many publishers the description comes from (0 here; the topic's count in
        ``RobotDescriptionSource``)."""
        return 0

    def input_while_waiting(self) -> None:
        """Count one joint_states message dropped because no model exists yet."""
        self.inputs_while_waiting += 1

    def take(self, text: str) -> DescriptionState:
        """Apply the module's rules to one description; returns the resulting state."""
        self.received += 1
        digest = _digest(text)
        if digest == self._in_use:
            self.unchanged += 1
            self.state = DescriptionState.OK
            self.last_problem = ""
            return self.state
        try:
            if not text.strip():
                raise RobotFileError(self.topic, "", "empty description")
            robot = Robot(self.read_model(text, self.base_link, self.tip_link,
                                          source=self.topic))
        except RobotFileError as exc:
            return self._refuse(DescriptionState.MALFORMED, str(exc), digest)
        except Exception as exc:  # the reader must not take the node down either
            return self._refuse(DescriptionState.MALFORMED, f"{type(exc).__name__}: {exc}",
                                digest)
        missing = self._joints_not_in_flight(robot)
        if missing:
            shown = ", ".join(repr(name) for name in missing)
            in_flight = ", ".join(self._known_names or ())
            kept = self.robot
            return self._refuse(
                DescriptionState.JOINT_MISMATCH,
                f"joint(s) {shown} of robot {robot.name!r} are not in the joint_states in "
                f"flight (joints {in_flight}); keeping robot {kept.name!r} "
                f"(joints {', '.join(kept.joint_names)})",
                digest,
            )
        try:
            self.on_robot(robot)
        except (ConfigurationError, ValueError) as exc:
            return self._refuse(DescriptionState.UNUSABLE, str(exc), digest)
        except Exception as exc:  # counted and reported, never raised into the executor
            return self._refuse(DescriptionState.INTERNAL_ERROR,
                                f"{type(exc).__name__}: {exc}", digest)
        previous = self.robot
        self.robot = robot
        self._in_use = digest
        self._logged = None
        self.models_built += 1
        self.state = DescriptionState.OK
        self.last_problem = ""
        what = "rebuilt the model" if previous is not None else "model built"
        self.logger.info(
            f"{self.topic}: {what}: robot {robot.name!r} joints {list(robot.joint_names)}, "
            f"chain {robot.base_frame} -> {robot.tip_frame}"
        )
        return self.state

    def _joints_not_in_flight(self, robot: Robot) -> list[str]:
        """The new model's joints the joint_states in flight do not name (none: accepted)."""
        names = self.names_in_flight()
        if names is not None:
            self._known_names = tuple(names)
        if self.robot is None or self._known_names is None:
            return []  # the first model, or no joint_states seen yet: nothing to match
        known = set(self._known_names)
        return [name for name in robot.joint_names if name not in known]

    def _refuse(self, state: DescriptionState, problem: str, digest: bytes) -> DescriptionState:
        self.counts[state.value] += 1
        self.state = state
        kept = (f"keeping robot {self.robot.name!r}" if self.robot is not None
                else "still waiting for a usable one")
        self.last_problem = problem if state is DescriptionState.JOINT_MISMATCH else (
            f"{problem}; {kept}")
        if digest != self._logged:  # once, not again while the same text repeats
            self._logged = digest
            self.logger.error(
                f"{self.topic}: description refused ({state.value}): {self.last_problem}")
        return state

    # -- diagnostics -------------------------------------------------------------------

    def status(self) -> tuple[bytes, str | None]:
        """(level, problem text or None): WARN while waiting, ERROR while the latest
        description received is refused, OK otherwise."""
        if self.state is DescriptionState.OK:
            return OK, None
        if self.state is DescriptionState.WAITING:
            publishers = self.publishers()
            return WARN, (f"waiting for robot_description on {self.topic} "
                          f"({publishers} publisher{'' if publishers == 1 else 's'})")
        return ERROR, f"robot_description on {self.topic} refused ({self.state.value}): " \
                      f"{self.last_problem}"

    def key_values(self, prefix: str = "robot_description") -> list[tuple[str, Any]]:
        """The diagnostics pairs (see the module docstring)."""
        return [
            (f"{prefix}.source", f"topic {self.topic}"),
            (f"{prefix}.state", self.state.value),
            (f"{prefix}.received", self.received),
            (f"{prefix}.models_built", self.models_built),
            (f"{prefix}.unchanged", self.unchanged),
            *((f"{prefix}.{state}", count) for state, count in self.counts.items()),
            (f"{prefix}.inputs_while_waiting", self.inputs_while_waiting),
            (f"{prefix}.last_problem", self.last_problem),
            (f"{prefix}.publishers", self.publishers()),
        ]
