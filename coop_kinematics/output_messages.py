"""The package's output messages, ROS-free: what each topic carries, and where its numbers sit
once serialized.

Shared by the nodes (``coop_kinematics/ros/outputs.py``, messages serialized by rclpy) and by
analyze_bag (``coop_kinematics/analysis/messages.py``, serialized by rosbags), so that the
two publish the same topics with the same types, frames and bytes:

- ``ROBOT_OUTPUT_MESSAGES`` (``robot_kinematics``) and ``RELATIVE_OUTPUT_MESSAGES``
  (``cooperation``): an :class:`OutputMessage` per topic, in publishing order: its message
  type, the row field whose numbers it carries and the frame role of its frame ids;
- :func:`locate_fields`: a message serialized once with sentinel numbers and stamp, by a
  serializer the caller passes in, and where its stamp and numbers sit in the bytes (found,
  not hand-written, so that they follow the serializer);
- ``MATRIX_LABELS`` and :func:`matrix_dimensions`: the ``layout.dim`` of a Jacobian as a
  ``Float64MultiArray`` (row-major, dims ``rows`` and ``cols``).

Example:
    >>> RELATIVE_OUTPUT_MESSAGES["relative_velocity"].frame_ids
    {'header': 'part', 'body_frame_id': 'tool', 'reference_frame_id': 'part'}
    >>> ROBOT_OUTPUT_MESSAGES["jacobian"].value_count(6)
    36
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from dataclasses import field as dataclass_field

import numpy as np

from coop_kinematics.streams.joint_state_cdr import CDR_LITTLE_ENDIAN

__all__ = [
    "MATRIX_LABELS",
    "RELATIVE_OUTPUT_MESSAGES",
    "ROBOT_OUTPUT_MESSAGES",
    "STAMP_SENTINEL",
    "OutputMessage",
    "SerializedLayout",
    "locate_fields",
    "matrix_dimensions",
    "sentinel_values",
]

POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
VELOCITY = "geometry_msgs/msg/VelocityStamped"
ACCEL = "geometry_msgs/msg/AccelStamped"
MATRIX = "std_msgs/msg/Float64MultiArray"


@dataclass(frozen=True)
class OutputMessage:
    """One output topic: ``type_name`` (``package/msg/Type``), the kinematics row ``field``
    whose numbers it carries (``pose``: the 4x4, sent as position and quaternion; other
    fields all their numbers, row-major), and ``frame_ids``: each frame-id field of the
    message (``header`` for ``header.frame_id``) and the frame role it names (``base``,
    ``tip``: a robot's; ``part``, ``tool``: the cooperation's). A message without a header
    (the Jacobian) has none."""

    topic: str
    type_name: str
    field: str
    frame_ids: dict[str, str] = dataclass_field(default_factory=dict)

    @property
    def stamped(self) -> bool:
        """Whether the message has a header (and so a stamp)."""
        return "header" in self.frame_ids

    def value_count(self, n_joints: int) -> int:
        """How many float64 numbers the message carries: 7 for a pose (position,
        quaternion x y z w), 6 for a twist or acceleration, 6 x ``n_joints`` for a
        Jacobian."""
        if self.type_name == POSE:
            return 7
        if self.type_name == MATRIX:
            return 6 * n_joints
        return 6

    def frames(self, names: dict[str, str]) -> dict[str, str]:
        """Each frame-id field's value, from ``names``: frame role -> frame id."""
        return {key: names[role] for key, role in self.frame_ids.items()}


def _table(*messages: OutputMessage) -> dict[str, OutputMessage]:
    return {message.topic: message for message in messages}


ROBOT_OUTPUT_MESSAGES: dict[str, OutputMessage] = _table(
    OutputMessage("pose", POSE, "pose", {"header": "base"}),
    OutputMessage("twist", TWIST, "twist", {"header": "base"}),
    OutputMessage("twist_local", TWIST, "twist_local", {"header": "tip"}),
    OutputMessage("accel", ACCEL, "accel", {"header": "base"}),
    OutputMessage("accel_local", ACCEL, "accel_local", {"header": "tip"}),
    OutputMessage("jacobian", MATRIX, "jacobian"),
)
"""``robot_kinematics``' outputs: fields of a robot evaluator row (``base``: the robot's base
frame, ``tip``: its tip frame)."""

RELATIVE_OUTPUT_MESSAGES: dict[str, OutputMessage] = _table(
    OutputMessage("relative_pose", POSE, "pose", {"header": "part"}),
    OutputMessage("relative_twist", TWIST, "twist", {"header": "part"}),
    OutputMessage("relative_velocity", VELOCITY, "twist",
                  {"header": "part", "body_frame_id": "tool", "reference_frame_id": "part"}),
    OutputMessage("relative_twist_part", TWIST, "twist_part", {"header": "tool"}),
    OutputMessage("relative_accel", ACCEL, "accel", {"header": "part"}),
    OutputMessage("relative_jacobian", MATRIX, "jacobian"),
)
"""``cooperation``'s outputs (and analyze_bag's): fields of the relative row (``part``: the
part robot's tip frame, in which the tool's motion is seen; ``tool``: the tool's tip frame)."""

MATRIX_LABELS = ("rows", "cols")


def matrix_dimensions(rows: int, cols: int) -> list[tuple[str, int, int]]:
    """``(label, size, stride)`` of each ``layout.dim`` entry of a row-major ``rows`` x
    ``cols`` ``Float64MultiArray`` (``data_offset`` 0)."""
    return [(MATRIX_LABELS[0], rows, rows * cols), (MATRIX_LABELS[1], cols, cols)]


# -- where the numbers sit in the serialized bytes ------------------------------------------

STAMP_SENTINEL = (0x5EC0_5EC0, 0x0BAD_F00D)
"""``header.stamp`` (sec, nanosec) of a message while its layout is located."""


def sentinel_values(count: int, seed: int) -> np.ndarray:
    """``count`` float64 values whose byte patterns occur nowhere else in a small message
    (distinct per ``seed``, so messages located together differ too)."""
    return np.pi * 1.0e5 + seed * 1.0e3 + np.arange(count) * 1.0e-3 + 2.0**-30


def _find_once(data: bytes, pattern: bytes, what: str) -> int:
    offset = data.find(pattern)
    if offset < 0 or data.find(pattern, offset + 1) >= 0:
        raise ValueError(f"cannot locate {what} in the serialized prototype")
    return offset


@dataclass(frozen=True)
class SerializedLayout:
    """A message serialized once (``data``, little-endian CDR with its 4-byte encapsulation
    header) and where its varying parts are: the ``count`` float64 numbers from byte
    ``values_at`` on, in CDR order, and ``header.stamp`` (int32 sec, uint32 nanosec) at
    byte ``stamp_at`` (-1: no header). Everything else stays the same from message to
    message."""

    data: bytes
    values_at: int
    count: int
    stamp_at: int


def locate_fields(serialize: Callable[[np.ndarray, int, int], bytes], count: int, seed: int,
                  stamped: bool, what: str) -> SerializedLayout:
    """Serialize a message once and locate its stamp and numbers.

    ``serialize(values, sec, nanosec)`` returns the message (fixed frame ids and sizes)
    carrying ``values`` (``count`` float64 numbers, in CDR order) and, if ``stamped``, that
    stamp, serialized. ``seed`` keeps the sentinels of several messages apart; ``what``
    names the message in errors. Raises ValueError when the bytes are not little-endian CDR
    or a sentinel is not found exactly once.

    Example:
        >>> import struct
        >>> def serialize(values, sec, nanosec):  # a header-less message of two float64
        ...     return CDR_LITTLE_ENDIAN + bytes(6) + struct.pack("<2d", *values)
        >>> layout = locate_fields(serialize, 2, 0, False, "two numbers")
        >>> layout.values_at, layout.stamp_at
        (8, -1)
    """
    sentinel = sentinel_values(count, seed)
    data = bytes(serialize(sentinel, *STAMP_SENTINEL))
    if data[:2] != CDR_LITTLE_ENDIAN:
        raise ValueError(f"{what}: serialized prototype is not little-endian CDR: {data[:4]!r}")
    values_at = _find_once(data, sentinel.astype("<f8").tobytes(), f"the numbers of {what}")
    stamp_at = -1
    if stamped:
        stamp_at = _find_once(data, np.array(STAMP_SENTINEL, "<u4").tobytes(),
                              f"the stamp of {what}")
    return SerializedLayout(data, values_at, count, stamp_at)
