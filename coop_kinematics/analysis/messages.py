"""The six relative outputs serialized as the live ``cooperation`` node publishes them.

Types, frames and row fields are the node's: both read them from
``RELATIVE_OUTPUT_MESSAGES`` (``coop_kinematics/output_messages.py``):

=====================  ==================================  ================================
topic                  type                                frames / content
=====================  ==================================  ================================
relative_pose          geometry_msgs/msg/PoseStamped       part frame: {T} in {S}
relative_twist         geometry_msgs/msg/TwistStamped      part frame
relative_velocity      geometry_msgs/msg/VelocityStamped   header + reference_frame_id = part
                                                           frame, body_frame_id = tool frame
relative_twist_part    geometry_msgs/msg/TwistStamped      tool frame
relative_accel         geometry_msgs/msg/AccelStamped      part frame
relative_jacobian      std_msgs/msg/Float64MultiArray      6 x n row-major, dims rows/cols
=====================  ==================================  ================================

Every header is stamped with the newer stamp of the pair; the orientation is the node's
quaternion (Shepperd, w >= 0: the very function of
``coop_kinematics.rotation``).

Two ways to the same bytes:

- ``OutputTemplates.fill(chunk)`` (the fast path, an optimisation): each message type is
  serialized once by rosbags (``Typestore.serialize_cdr``) from a prototype carrying the
  frames; where its stamp and numbers sit in those bytes is found by serializing sentinel
  values (``locate_fields``, as the nodes do with rclpy; no hand-written offsets), and a
  chunk of pairs is written into a copy of the template per pair by numpy, all pairs at
  once. The messages have a fixed size (fixed
  frame names, a fixed 6 x n Jacobian), so nothing else changes from pair to pair.
- ``serialize_with_rosbags(templates, chunk, i)``: pair ``i`` built as rosbags message
  objects and serialized by rosbags, message by message: the reference the tests compare
  the fast path with (bytes identical) and the benchmark times it against
  (``bench/analysis.py``: 140-220 µs per pair against under 1 µs, 200-300x; for the
  600,000 pairs of ten minutes at 1 kHz that alone is 1.5 to 2 minutes, several times the
  whole analysis' budget).
"""

from __future__ import annotations

import numpy as np

from coop_kinematics.analysis.pipeline import PairChunk
from coop_kinematics.jit import compiled
from coop_kinematics.output_messages import (
    RELATIVE_OUTPUT_MESSAGES,
    SerializedLayout,
    locate_fields,
    matrix_dimensions,
)
from coop_kinematics.rotation import quaternion_from_rotation

__all__ = ["OutputTemplates", "message_values", "quaternions",
           "serialize_with_rosbags"]

@compiled
def _quaternions_into(rotations, out):  # pragma: no cover - numba or plain
    for i in range(rotations.shape[0]):
        r = rotations[i]
        x, y, z, w = quaternion_from_rotation(r[0, 0], r[0, 1], r[0, 2], r[1, 0], r[1, 1],
                                              r[1, 2], r[2, 0], r[2, 1], r[2, 2])
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z
        out[i, 3] = w


def quaternions(poses: np.ndarray) -> np.ndarray:
    """(K, 4) quaternions ``x, y, z, w`` of (K, 4, 4) poses: the node's conversion, row by
    row."""
    out = np.empty((poses.shape[0], 4))
    _quaternions_into(np.ascontiguousarray(poses[:, :3, :3]), out)
    return out


def message_values(chunk: PairChunk, topic: str, quaternion: np.ndarray) -> np.ndarray:
    """(K, count) float64 numbers of ``topic`` for every pair, in CDR order."""
    field = RELATIVE_OUTPUT_MESSAGES[topic].field
    if field == "pose":
        return np.concatenate((chunk.pose[:, :3, 3], quaternion), axis=1)
    return getattr(chunk, field).reshape(len(chunk), -1)


def _message(store, topic: str, frames: dict[str, str], n_joints: int, values: np.ndarray,
             sec: int, nanosec: int):
    """A rosbags message object of ``topic`` carrying ``values`` (CDR order); ``frames``:
    frame role (``part``, ``tool``) -> frame id."""
    spec = RELATIVE_OUTPUT_MESSAGES[topic]
    t = store.types
    msg_type = t[spec.type_name]
    v = [float(x) for x in values]
    if spec.field == "jacobian":
        dim = t["std_msgs/msg/MultiArrayDimension"]
        layout = t["std_msgs/msg/MultiArrayLayout"](
            dim=[dim(label=label, size=size, stride=stride)
                 for label, size, stride in matrix_dimensions(6, n_joints)],
            data_offset=0)
        return msg_type(layout=layout, data=np.asarray(v, dtype=np.float64))
    ids = spec.frames(frames)
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=int(sec), nanosec=int(nanosec)),
        frame_id=ids.pop("header"))
    if spec.field == "pose":
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=v[0], y=v[1], z=v[2]),
            orientation=t["geometry_msgs/msg/Quaternion"](x=v[3], y=v[4], z=v[5], w=v[6]))
        return msg_type(header=header, pose=pose)
    vector3 = t["geometry_msgs/msg/Vector3"]
    linear, angular = vector3(x=v[0], y=v[1], z=v[2]), vector3(x=v[3], y=v[4], z=v[5])
    if spec.type_name.endswith("/AccelStamped"):
        return msg_type(header=header,
                        accel=t["geometry_msgs/msg/Accel"](linear=linear, angular=angular))
    body = t["geometry_msgs/msg/Twist"](linear=linear, angular=angular)
    if spec.type_name.endswith("/VelocityStamped"):
        return msg_type(header=header, velocity=body, **ids)
    return msg_type(header=header, twist=body)


class OutputTemplates:
    """Serialized prototypes of the six outputs for fixed frames and Jacobian width.

    ``layouts[topic]``: the topic's :class:`~coop_kinematics.output_messages.SerializedLayout`
    (its bytes, and where its stamp and numbers sit in them), located in rosbags'
    serialization by :func:`~coop_kinematics.output_messages.locate_fields`.
    """

    def __init__(self, part_frame: str, tool_frame: str, n_joints: int, store=None) -> None:
        if store is None:
            from coop_kinematics.analysis.recording import jazzy_typestore

            store = jazzy_typestore()
        self.store = store
        self.frames = {"part": part_frame, "tool": tool_frame}
        self.n_joints = n_joints
        self.layouts: dict[str, SerializedLayout] = {}
        for seed, (topic, spec) in enumerate(RELATIVE_OUTPUT_MESSAGES.items()):

            def serialize(values, sec, nanosec, topic=topic, spec=spec):
                msg = _message(store, topic, self.frames, n_joints, values, sec, nanosec)
                return bytes(store.serialize_cdr(msg, spec.type_name))

            self.layouts[topic] = locate_fields(serialize, spec.value_count(n_joints), seed,
                                                spec.stamped, topic)

    def size(self, topic: str) -> int:
        """Bytes of one serialized ``topic`` message."""
        return len(self.layouts[topic].data)

    def fill_into(self, out: np.ndarray, topic: str, chunk: PairChunk,
                  quaternion: np.ndarray) -> None:
        """Write ``topic``'s message of every pair of ``chunk`` into ``out`` ((K, size)
        uint8, any row stride)."""
        layout = self.layouts[topic]
        out[:] = np.frombuffer(layout.data, dtype=np.uint8)
        if layout.stamp_at >= 0:
            stamp = np.empty((len(chunk), 2), dtype="<u4")
            np.floor_divide(chunk.stamp_ns, 1_000_000_000, out=stamp[:, 0], casting="unsafe")
            np.remainder(chunk.stamp_ns, 1_000_000_000, out=stamp[:, 1], casting="unsafe")
            out[:, layout.stamp_at:layout.stamp_at + 8] = stamp.view(np.uint8)
        values = np.ascontiguousarray(message_values(chunk, topic, quaternion), dtype="<f8")
        out[:, layout.values_at:layout.values_at + 8 * layout.count] = values.view(np.uint8)

    def fill(self, topic: str, chunk: PairChunk, quaternion: np.ndarray | None = None
             ) -> np.ndarray:
        """(K, size) uint8: ``topic``'s serialized message for each pair of ``chunk``."""
        if quaternion is None:
            quaternion = quaternions(chunk.pose)
        out = np.empty((len(chunk), self.size(topic)), dtype=np.uint8)
        self.fill_into(out, topic, chunk, quaternion)
        return out


def serialize_with_rosbags(templates: OutputTemplates, chunk: PairChunk, index: int,
                           quaternion: np.ndarray | None = None) -> dict[str, bytes]:
    """Pair ``index`` of ``chunk``: each output as a rosbags message object, serialized by
    rosbags (the reference for :meth:`OutputTemplates.fill`)."""
    if quaternion is None:
        quaternion = quaternions(chunk.pose[index:index + 1])
    else:
        quaternion = quaternion[index:index + 1]
    one = PairChunk(*(getattr(chunk, f)[index:index + 1]
                      for f in PairChunk.__dataclass_fields__))
    sec, nanosec = divmod(int(one.stamp_ns[0]), 1_000_000_000)
    out = {}
    store = templates.store
    for topic, spec in RELATIVE_OUTPUT_MESSAGES.items():
        values = message_values(one, topic, quaternion)[0]
        msg = _message(store, topic, templates.frames, templates.n_joints, values, sec, nanosec)
        out[topic] = bytes(store.serialize_cdr(msg, spec.type_name))
    return out

