"""Recordings of two robots' joint states written with rosbags, for tests, benchmarks, demos.

- ``joint_state_cdr(stamp_ns, names, position, velocity=(), effort=())``: one
  ``sensor_msgs/JointState`` serialized (CDR, little endian) by rosbags' own serializer
  (from ``coop_kinematics.analysis.recording``).
- ``write_recording(path, messages, storage="mcap", types=None)``: a rosbag2 bag directory
  (``metadata.yaml`` and one ``.mcap`` or ``.db3`` file) holding ``messages``, an iterable
  of ``(topic, log_ns, cdr_bytes)`` in the order to record them (rosbags' ``Writer``).
  ``types`` maps topics to message types (default: every topic is a JointState).
- ``trajectory(n_joints, t_s)``: smooth joint positions and their exact velocities.
- ``two_robot_stream(duration_s, rate_hz, tool_names, part_names, start_ns=..., ...)``:
  ``(topic, log_ns, cdr)`` of two robots publishing at ``rate_hz`` for ``duration_s``, in
  log-time order; the part's stamps lag the tool's by ``part_offset_ns``, each message is
  logged ``latency_ns`` after its stamp. Messages of one name list are serialized from one
  template (rosbags' bytes, stamp and numbers written in by
  ``coop_kinematics.analysis.messages.fill_template``), so a million cost seconds.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from coop_kinematics.analysis.messages import fill_template
from coop_kinematics.analysis.recording import JOINT_STATE, jazzy_typestore, joint_state_cdr

__all__ = [
    "JOINT_STATE",
    "joint_state_cdr",
    "trajectory",
    "two_robot_stream",
    "typestore",
    "write_recording",
]

def typestore():
    """The rosbags type store of ROS 2 Jazzy (the message definitions the package uses)."""
    return jazzy_typestore()


def write_recording(path: Path | str, messages: Iterable[tuple[str, int, bytes]],
                    storage: str = "mcap", types: dict[str, str] | None = None) -> Path:
    """Write a rosbag2 directory at ``path`` (must not exist); returns ``path``.

    Topics get a connection when they first occur; their type is ``types[topic]`` or a
    JointState.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    path = Path(path)
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {}
        for topic, log_ns, data in messages:
            connection = connections.get(topic)
            if connection is None:
                msgtype = (types or {}).get(topic, JOINT_STATE)
                connection = writer.add_connection(topic, msgtype, typestore=store)
                connections[topic] = connection
            writer.write(connection, int(log_ns), data)
    return path


def trajectory(n_joints: int, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, n) and exact velocities of joint i = 0.5 sin((1 + 0.3 i) t + 0.7 i)."""
    t = np.asarray(t_s, dtype=np.float64)[:, None]
    w = 1.0 + 0.3 * np.arange(n_joints)
    phase = w * t + 0.7 * np.arange(n_joints)
    return 0.5 * np.sin(phase), 0.5 * w * np.cos(phase)


class _Template:
    """JointState bytes of one name list, with numpy views where stamp and numbers sit."""

    def __init__(self, names: Sequence[str], store) -> None:
        n = len(names)
        sentinel_q = math.pi * 1e5 + np.arange(n) * 1e-3 + 2.0**-30
        sentinel_qd = math.e * 1e5 + np.arange(n) * 1e-3 + 2.0**-30
        sec, nanosec = 0x5EC05EC0, 0x0BADF00D
        data = joint_state_cdr(sec * 1_000_000_000 + nanosec, names, sentinel_q, sentinel_qd,
                               store=store)
        self.size = len(data)
        self.template = data
        self.stamp_at = data.index(np.array([sec, nanosec], dtype="<u4").tobytes())
        self.q_at = data.index(sentinel_q.astype("<f8").tobytes())
        self.qd_at = data.index(sentinel_qd.astype("<f8").tobytes())
        self.n = n

    def fill(self, stamps_ns: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        out = np.empty((stamps_ns.shape[0], self.size), dtype=np.uint8)
        fill_template(out, self.template, self.stamp_at, stamps_ns,
                      [(self.q_at, q), (self.qd_at, qd)])
        return out


def two_robot_stream(duration_s: float, rate_hz: float, tool_names: Sequence[str],
                     part_names: Sequence[str], start_ns: int = 1_700_000_000_000_000_000,
                     part_offset_ns: int = 200_000, latency_ns: int = 300_000,
                     tool_topic: str = "/tool/joint_states",
                     part_topic: str = "/part/joint_states",
                     block: int = 10_000) -> Iterator[tuple[str, int, bytes]]:
    """Two robots at ``rate_hz`` for ``duration_s`` (see the module docstring)."""
    store = typestore()
    templates = [(tool_topic, _Template(tool_names, store), 0),
                 (part_topic, _Template(part_names, store), part_offset_ns)]
    count = round(duration_s * rate_hz)
    period_ns = round(1e9 / rate_hz)
    for first in range(0, count, block):
        k = np.arange(first, min(count, first + block), dtype=np.int64)
        rows = []
        for role, (topic, template, offset) in enumerate(templates):
            stamps = start_ns + k * period_ns + offset
            q, qd = trajectory(template.n, (stamps - start_ns) * 1e-9 + 0.37 * role)
            data = template.fill(stamps, q, qd)
            rows.append((topic, stamps + latency_ns, data))
        # log-time order: the tool's message of step k, then the part's (offset >= 0)
        for i in range(k.shape[0]):
            for topic, logs, data in rows:
                yield topic, int(logs[i]), data[i].tobytes()
