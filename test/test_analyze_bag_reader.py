"""The compiled pass that reads recorded JointStates (``gather_known`` of
coop_kinematics/streams/joint_state_cdr.py) takes exactly what the general reader takes, and
leaves everything else to it; analyze_bag's reader and the nodes' are one.

Messages of every alignment (frame ids of 0..8 characters, names of 1..9), with and without
velocities and efforts, extra joints in any order, and each of them cut at every length.
"""

from __future__ import annotations

import numpy as np
import pytest

from coop_kinematics.analysis.recording import JOINT_STATE, jazzy_typestore, joint_state_reader
from coop_kinematics.streams.joint_state_cdr import (
    MalformedJointStateError,
    gather_known,
    names_key,
)

MODEL = ("q5", "q6")


def read_joint_state(data: bytes) -> tuple:
    """analyze_bag's reader: ``(sec, nanosec, names, positions, velocities)``."""
    view = joint_state_reader().read(data)
    return view.stamp_sec, view.stamp_nanosec, view.name, view.position, view.velocity


def _cdr(stamp_ns: int, frame: str, names, position, velocity=(), effort=(),
         little_endian: bool = True) -> bytes:
    store = jazzy_typestore()
    types = store.types
    msg = types[JOINT_STATE](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                       nanosec=stamp_ns % 10**9),
            frame_id=frame),
        name=list(names), position=np.asarray(position, dtype=float),
        velocity=np.asarray(velocity, dtype=float), effort=np.asarray(effort, dtype=float))
    return bytes(store.serialize_cdr(msg, JOINT_STATE, little_endian=little_endian))


def _messages() -> list[bytes]:
    out = []
    rng = np.random.default_rng(3)
    for frame_len in range(9):
        for extra in ("", "j", "long_extra_joint"):
            names = ["q6", *([extra] if extra else []), "q5"]
            q = rng.uniform(-3, 3, len(names)).tolist()
            for velocity in ([], rng.uniform(-1, 1, len(names)).tolist()):
                for effort in ([], [0.5] * len(names)):
                    out.append(_cdr(1_700_000_000_123_456_789 + frame_len, "f" * frame_len,
                                    names, q, velocity, effort))
    return out


def _gather(messages: list[bytes], key_names) -> tuple:
    blob = np.frombuffer(b"".join(messages), dtype=np.uint8)
    ends = np.cumsum([len(m) for m in messages]).astype(np.int64)
    starts = np.concatenate(([0], ends[:-1])).astype(np.int64)
    roles = np.ones(len(messages), dtype=np.uint8)
    index = np.array([list(key_names).index(n) for n in MODEL], dtype=np.intp)
    return gather_known(blob, starts, ends, roles, (np.zeros(0, dtype=np.uint8),
                                                    names_key(key_names)),
                        (np.zeros(0, dtype=np.intp), index), 2)


@pytest.mark.parametrize("extra", ["", "j", "long_extra_joint"])
def test_compiled_pass_reads_the_known_name_list_as_the_general_reader(extra):
    key_names = ["q6", *([extra] if extra else []), "q5"]
    messages = _messages()
    stamps, known, has_velocity, q, qd = _gather(messages, key_names)
    for i, data in enumerate(messages):
        sec, nanosec, names, positions, velocities = read_joint_state(data)
        assert stamps[i] == sec * 10**9 + nanosec
        assert known[i] == (names == key_names), (i, names)
        if known[i]:
            order = [names.index(n) for n in MODEL]
            assert q[i].tolist() == positions[order].tolist()
            assert has_velocity[i] == (len(velocities) > 0)
            if has_velocity[i]:
                assert qd[i].tolist() == velocities[order].tolist()


def test_cut_messages_big_endian_ones_and_wrong_lengths_are_left_to_the_general_reader():
    key_names = ["q6", "q5"]
    good = _cdr(1_700_000_000_000_000_000, "base", key_names, [0.1, 0.2], [0.3, 0.4], [1, 2])
    cut = [good[:length] for length in range(len(good))]
    odd = [_cdr(5, "", key_names, [0.1, 0.2], [0.3, 0.4], little_endian=False),
           _cdr(5, "", key_names, [0.1, 0.2], [0.3]),  # velocity length mismatch
           _cdr(5, "", ["q6", "q5", "q5"], [0.1, 0.2, 0.2])]  # another name list
    _, known, _, _, _ = _gather([*cut, *odd], key_names)
    assert not known.any()
    for data in cut:  # each cut either fails to parse or is read the same by both readers
        try:
            read_joint_state(data)
        except MalformedJointStateError:
            continue
        raise AssertionError(f"a message cut at {len(data)} of {len(good)} bytes parsed")
    assert read_joint_state(odd[0])[2] == key_names  # big endian: rosbags reads it


def test_analyze_bag_reads_every_message_and_every_cut_as_the_nodes_reader_does():
    # one reader (streams/joint_state_cdr.py), given rclpy's deserializer in the nodes
    # (ros/joint_state_input.py) and rosbags' in analyze_bag for other encodings: the same
    # bytes taken and refused, one reader kept across messages as in a node
    from coop_kinematics.ros.joint_state_input import deserialize_joint_state
    from coop_kinematics.streams.joint_state_cdr import JointStateReader

    node_reader = JointStateReader(deserialize_joint_state)
    good = _cdr(1_700_000_000_000_000_000, "base", ["q6", "q5"], [0.1, 0.2], [0.3, 0.4], [1, 2])
    for data in [*_messages(), *(good[:length] for length in range(len(good)))]:
        try:
            ours = read_joint_state(data)
        except MalformedJointStateError:
            ours = None
        try:
            view = node_reader.read(data)
            nodes = (view.stamp_sec, view.stamp_nanosec, list(view.name),
                     view.position.tolist(), view.velocity.tolist())
        except MalformedJointStateError:
            nodes = None
        if ours is not None:
            ours = (ours[0], ours[1], list(ours[2]), ours[3].tolist(), ours[4].tolist())
        assert ours == nodes, (len(data), ours, nodes)
