"""The nodes' outputs: messages filled from a flat kinematics row, published serialized.

- ``output_specs(topics, frames, n_joints)``: the message type, frame ids and row field of
  each topic of ``robot_kinematics`` or ``cooperation``, from the ROS-free tables of
  ``coop_kinematics/output_messages.py`` (which analyze_bag reads too).
- ``RowOutputs(node, qos, outputs, layout, publishers=None)``: fixed-size messages
  (PoseStamped, TwistStamped, AccelStamped, VelocityStamped, a Float64MultiArray of fixed
  shape) whose numbers come from fields of a flat kinematics row (a robot's evaluator row,
  or the cooperation's relative row); ``publish(row, stamp_ns)`` writes the numbers and the
  stamp and publishes, or returns False and publishes nothing when a value is not finite.
  ``output_publishers(node, qos, topics)`` creates the topics' publishers before the row
  exists (a node waiting for its robot_description), for ``publishers=`` of every
  ``RowOutputs`` built later (``OUTPUT_TYPES``: each topic's message type).
- ``SerializedOutputs`` and the compiled ``pack_outputs`` (ROS-free:
  ``coop_kinematics/serialized_outputs.py``): the machinery under ``RowOutputs``.

**An optimisation, documented here.** Converting a message between rclpy's Python objects
and C costs about as much as publishing it, and for a JointState more than the kinematics.
``bench/profile_nodes.py`` (in-process, no subscriber, 3tr, six outputs; docs/benchmarks.md)
measured the node's whole work per message at 15.5 us against 10.1 us for a relay that only
reads the stamp of the serialized bytes and republishes six prebuilt serialized messages,
and 40.2 us for the same relay with message objects in and out. In the node benchmark
(``make bench``, ``nodes`` rows: separate processes at 1 kHz, executor and DDS included; the
quiet re-run of 2026-12-17 in docs/benchmarks.md) ``robot_kinematics`` cost 398 us of CPU
per JointState against 632 us for the message-object relay (0.63x; target <= 1.1x) and 378
us for the serialized relay (1.05x). A node with message objects would cost the
message-object relay's conversions plus its own work, at the edge of the 1.1x target (no
row measures such a node). The nodes therefore take JointState serialized and publish
serialized bytes, with two hand-written pieces:

- the JointState reader of ``coop_kinematics/streams/joint_state_cdr.py`` (ROS-free, shared
  with analyze_bag through ``coop_kinematics/streams/joint_state_intake.py``, so both take
  and refuse the same bytes): little-endian CDR parsed in place, and the compiled
  ``read_known_joint_state`` that reads a message repeating a name list already validated
  straight into the validator's arrays (``coop_kinematics/ros/joint_state_input.py`` gives
  it rclpy's ``deserialize_message`` for any other encoding);
- ``SerializedOutputs``: the outputs serialized once by rclpy from prototypes, their
  numbers and stamps rewritten in place (where they sit is found by serializing sentinels,
  ``locate_fields`` of ``coop_kinematics/output_messages.py``, the same code analyze_bag
  runs over rosbags' serializer; not a hand-written layout), published as bytes.

The message-object path beside it gives the same outputs: ``take_message`` accepts and
refuses what ``take_serialized`` does, with the same numbers, and what ``SerializedOutputs``
sends decodes to exactly the equivalent message, in as many bytes as ``serialize_message``
makes (CDR's padding bytes are unspecified, rclpy's too). test/test_ros_wire.py checks both.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, VelocityStamped
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray

from coop_kinematics.output_messages import (
    RELATIVE_OUTPUT_MESSAGES,
    ROBOT_OUTPUT_MESSAGES,
    OutputMessage,
)
from coop_kinematics.ros.message_conversions import matrix_message
from coop_kinematics.serialized_outputs import SerializedOutputs, pack_outputs, prepare

__all__ = ["OUTPUT_TYPES", "RowOutputs", "output_publishers", "output_specs"]

_NS_PER_S = 1_000_000_000


class RowOutputs:
    """Messages filled from fields of a flat row; see the module docstring.

    ``outputs``: ``(topic, message type, prototype, field)`` per topic, in order: the
    prototype's other fields (frame ids, a matrix layout) stay as given; ``field`` names the
    row field whose numbers it carries (``pose``: a 4x4 -> position and quaternion; other
    fields: all their numbers, row-major). ``layout``: the row's
    :class:`~coop_kinematics.kinematics.layout.Layout` (``indices(field)``).
    ``publishers``: the topics' publishers when they exist already (``output_publishers``;
    a model rebuilt publishes on the same ones), else they are created.
    """

    def __init__(self, node: Any, qos: Any, outputs: Sequence[tuple[str, type, Any, str]],
                 layout: Any, publishers: Mapping[str, Any] | None = None) -> None:
        if publishers is None:
            publishers = output_publishers(node, qos, [topic for topic, *_ in outputs])
        self.publishers = {topic: publishers[topic] for topic, *_ in outputs}
        parts = []
        for topic, _, prototype, field in outputs:
            count = 7 if field == "pose" else int(layout.indices(field).size)
            parts.append((self.publishers[topic], prototype, count))
        self.wire = SerializedOutputs(parts, serialize_message)
        source: list[int] = []
        target: list[int] = []
        self.rotation_at = 0
        self.quaternion_at = -1
        for index, (_, _, _, field) in enumerate(outputs):
            first = self.wire.value_start(index)
            indices = layout.indices(field)
            if field == "pose":  # position (column 3 of the 4x4), then the quaternion
                if not np.array_equal(indices[:3, :3] - indices[0, 0],
                                      [[0, 1, 2], [4, 5, 6], [8, 9, 10]]):
                    raise RuntimeError("the row does not hold the pose row-major")
                self.rotation_at = int(indices[0, 0])
                source += indices[:3, 3].tolist()
                target += [first, first + 1, first + 2]
                self.quaternion_at = first + 3
            else:
                flat = indices.ravel().tolist()
                source += flat
                target += range(first, first + len(flat))
        self._source = np.array(source, dtype=np.intp)
        self._target = np.array(target, dtype=np.intp)
        prepare()

    def publish(self, row: np.ndarray, stamp_ns: int) -> bool:
        """Fill every message from ``row`` stamped ``stamp_ns`` and publish them; False (and
        nothing published) when a value of ``row`` is not finite."""
        sec, nanosec = divmod(stamp_ns, _NS_PER_S)
        wire = self.wire
        if not pack_outputs(row, self._source, wire.doubles, self._target, self.rotation_at,
                            self.quaternion_at, wire.words, wire.stamp_words, sec, nanosec):
            return False
        wire.publish()
        return True


_MESSAGE_CLASSES: dict[str, type] = {
    "geometry_msgs/msg/PoseStamped": PoseStamped,
    "geometry_msgs/msg/TwistStamped": TwistStamped,
    "geometry_msgs/msg/VelocityStamped": VelocityStamped,
    "geometry_msgs/msg/AccelStamped": AccelStamped,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
}

_OUTPUT_MESSAGES: dict[str, OutputMessage] = {**ROBOT_OUTPUT_MESSAGES,
                                               **RELATIVE_OUTPUT_MESSAGES}
OUTPUT_TYPES: dict[str, type] = {
    topic: _MESSAGE_CLASSES[message.type_name] for topic, message in _OUTPUT_MESSAGES.items()
}
"""Each output topic's message class (``coop_kinematics/output_messages.py``'s tables)."""


def output_publishers(node: Any, qos: Any, topics: Sequence[str]) -> dict[str, Any]:
    """A publisher of its ``OUTPUT_TYPES`` type per topic of ``topics``, on ``node``."""
    return {topic: node.create_publisher(OUTPUT_TYPES[topic], topic, qos) for topic in topics}


def output_specs(topics: Sequence[str], frames: Mapping[str, str],
                 n_joints: int) -> list[tuple[str, type, Any, str]]:
    """``RowOutputs`` specs ``(topic, class, prototype, field)`` of ``topics`` (of
    ``robot_kinematics``, a robot evaluator row's fields, ``ROBOT_OUTPUT_MESSAGES``; or of
    ``cooperation``, the relative row's, ``RELATIVE_OUTPUT_MESSAGES``): each prototype carries
    its frame ids (``frames``: role -> frame id; ``base`` and ``tip``, or ``part`` and
    ``tool``) or, for a Jacobian, its 6 x ``n_joints`` layout."""
    specs = []
    for topic in topics:
        message = _OUTPUT_MESSAGES[topic]
        msg_type = _MESSAGE_CLASSES[message.type_name]
        if msg_type is Float64MultiArray:
            prototype = matrix_message(np.zeros((6, n_joints)))
        else:
            prototype = msg_type()
            for key, frame_id in message.frames(frames).items():
                if key == "header":
                    prototype.header.frame_id = frame_id
                else:
                    setattr(prototype, key, frame_id)
        specs.append((topic, msg_type, prototype, message.field))
    return specs
