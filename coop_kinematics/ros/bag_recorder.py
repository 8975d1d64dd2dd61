"""A small in-process recorder: JointState topics into a rosbag2 (MCAP), as ``ros2 bag record``.

``BagRecorder(path, topics, context=...)`` is an rclpy node that subscribes to ``topics``
(``sensor_msgs/JointState``, taken serialized, reliable keep-last 1000: it matches the
simulators' reliable publishers) and writes every message as received, logged at the
receive time (the node clock, like ``ros2 bag record``), into a new bag directory ``path``
with rosbags' ``Writer`` (MCAP storage, no ROS bag tools needed). ``close()`` finishes the
bag (summary, ``metadata.yaml``). ``coop_demo --record DIR`` uses it, so that
``analyze_bag DIR`` has a recording to analyse (docs/analysis.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rclpy.node import Node
from sensor_msgs.msg import JointState

from coop_kinematics.ros.qos import output_qos

__all__ = ["BagRecorder"]

JOINT_STATE = "sensor_msgs/msg/JointState"


class BagRecorder(Node):
    """Records JointState topics into a new rosbag2 directory (see the module docstring)."""

    def __init__(self, path: Path | str, topics: Sequence[str], **node_kwargs) -> None:
        super().__init__("coop_bag_recorder", **node_kwargs)
        from rosbags.rosbag2 import StoragePlugin, Writer

        from coop_kinematics.analysis.recording import jazzy_typestore

        self.path = Path(path)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        store = jazzy_typestore()
        qos = output_qos(1000)  # reliable keep-last 1000, as the module docstring says
        self.counts = dict.fromkeys(topics, 0)
        for topic in topics:
            connection = self._writer.add_connection(topic, JOINT_STATE, typestore=store)
            self.create_subscription(
                JointState, topic,
                lambda data, c=connection, t=topic: self._write(c, t, data), qos, raw=True)

    def _write(self, connection, topic: str, data: bytes) -> None:
        if self._writer is not None:
            self._writer.write(connection, self.get_clock().now().nanoseconds, data)
            self.counts[topic] += 1

    def close(self) -> None:
        """Finish the bag (idempotent)."""
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
