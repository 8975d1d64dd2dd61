"""The one JointState intake: serialized JointStates read and taken into a robot's stream.

"Read a JointState, reject it if it is malformed, take it into the stream" is written once,
here, ROS-free, and run by the nodes and by analyze_bag alike:

- :func:`read_and_take(stream, reader, data, now_ns)`: one message's bytes read by a
  :class:`~coop_kinematics.streams.joint_state_cdr.JointStateReader`; bytes that are not a
  JointState are the stream's ``malformed`` rejection (counted), anything else is taken at
  its header stamp (``stream.stamps.resolve``: ``now_ns`` for a zero stamp). analyze_bag
  (``analysis/pipeline.py``) calls it for every message outside its compiled batch pass.
- :class:`JointStateIntake`: one ``joint_states`` subscription of a node (built by
  ``coop_kinematics/ros/joint_state_input.py`` with rclpy's deserializer for encodings other
  than little-endian CDR), from serialized bytes (``take_serialized``: the compiled read of a
  repeated name list, else :func:`read_and_take`) or from message objects
  (``take_message``): the same stamps, checks, counts and numbers either way
  (test/test_ros_wire.py). It keeps what only a subscription knows: the inputs lost before
  the callback (publisher sequence gaps, ``count_lost_before``) and the stamp of the first
  input taken (``first_stamp_ns``).
- ``continued_input(stream, old, keep_state, other_encoding)``: the intake of a
  ``RobotStream`` just built for a new model (a node's robot_description changed), going on
  from the previous model's ``old``: its counts always; with ``keep_state`` and the same
  joint names also its validator (the names in flight), estimator and last accepted state.
- ``RoleInput``: one robot's input side in a two-robot node (role, index, robot, stream,
  intake); ``continued_role_inputs(robots, old, roles, stream_args, other_encoding)``: the
  inputs of a pair just (re)built, each robot's going on from ``old`` (``continued_input``,
  keeping its state) unless it is the same robot, then kept as it is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from coop_kinematics.streams.counting import SequenceGapCounter
from coop_kinematics.streams.joint_state_cdr import (
    READ_OK,
    JointStateReader,
    JointStateView,
    MalformedJointStateError,
    read_known_joint_state,
)
from coop_kinematics.streams.robot_stream import RobotStream
from coop_kinematics.streams.validation import Rejection, RejectReason

__all__ = ["JointStateIntake", "RoleInput", "continued_input", "continued_role_inputs",
           "read_and_take"]

_NS_PER_S = 1_000_000_000


def read_and_take(stream: RobotStream, reader: JointStateReader, data: bytes,
                  now_ns: int | Callable[[], int]
                  ) -> tuple[JointStateView | None, int, Rejection | None]:
    """One serialized JointState into ``stream``: ``(message, stamp_ns, rejection)``.

    ``message`` is None (and ``stamp_ns`` 0) for bytes that are not a JointState: the
    stream counts them as ``malformed``. Otherwise ``stamp_ns`` is the stamp the stream took
    it at and ``rejection`` None when it was accepted (see ``RobotStream.take``).
    """
    try:
        msg = reader.read(data)
    except MalformedJointStateError as exc:
        rejection = Rejection(RejectReason.MALFORMED, str(exc))
        stream.reject(rejection)
        return None, 0, rejection
    stamp_ns = stream.stamps.resolve(msg.stamp_sec * _NS_PER_S + msg.stamp_nanosec, now_ns)
    return msg, stamp_ns, stream.take(stamp_ns, msg.name, msg.position, msg.velocity)


class JointStateIntake:
    """One ``joint_states`` subscription into ``stream`` (see the module docstring);
    ``other_encoding`` reads what is not little-endian CDR (``JointStateReader``'s argument).

    ``take_serialized(data, now_ns)`` / ``take_message(msg, now_ns)`` -> ``(stamp_ns,
    rejection)``: ``stamp_ns`` is the header stamp, or ``now_ns()`` for a zero stamp
    (``stream.stamps``: counted in ``zero_stamps``); ``rejection`` None when the stream
    accepted the input (its ``q``, ``qd``, ``qdd``, ``row`` then describe it). The stream
    counts every input; bytes that are not a JointState are its ``malformed`` rejection
    (stamp 0).
    """

    def __init__(self, stream: RobotStream,
                 other_encoding: Callable[[bytes], JointStateView]) -> None:
        self.stream = stream
        self.reader = JointStateReader(other_encoding)
        self.sequence_gaps = SequenceGapCounter()
        self.first_stamp_ns: int | None = None
        self._names_key: np.ndarray | None = None  # CDR name bytes of the validated list

    @property
    def zero_stamps(self) -> int:
        """Inputs with a zero header stamp (taken at the node clock)."""
        return self.stream.stamps.zero_stamps

    @property
    def losses_from_stamps(self) -> bool:
        """Whether lost inputs are estimated from stamp gaps (no message info)."""
        return self.stream.stamps.losses_from_stamps

    def count_lost_before(self, info: Mapping[str, int | None]) -> None:
        """Count the inputs lost before this one from its publisher sequence number."""
        lost = self.sequence_gaps.lost(info)
        if lost:
            self.stream.counter.drop(lost)

    def set_single_publisher(self, single: bool) -> None:
        """Loss counting works only while one publisher feeds the topic (stamps and sequence
        numbers of several interleave); the nodes say so from their publisher count."""
        self.sequence_gaps.single_publisher = single
        self.stream.stamps.stamp_gaps.single_publisher = single

    def _first(self, stamp_ns: int) -> int:
        if self.first_stamp_ns is None:
            self.first_stamp_ns = stamp_ns  # 0 for a malformed first input: it has no stamp
        return stamp_ns

    def take_serialized(self, data: bytes,
                        now_ns: Callable[[], int]) -> tuple[int, Rejection | None]:
        """One serialized JointState (``raw=True`` subscription)."""
        stream = self.stream
        validator = stream.validator
        key = self._names_key
        if key is not None:
            status, sec, nanosec, has_velocity = read_known_joint_state(
                np.frombuffer(data, dtype=np.uint8), 0, len(data), key, validator.index,
                True, validator.range_limit_sq, validator.q, validator.qd)
            if status == READ_OK:
                stamp_ns = self._first(stream.stamps.resolve(
                    int(sec) * _NS_PER_S + int(nanosec), now_ns))
                return stamp_ns, stream.take_gathered(stamp_ns, bool(has_velocity))
        msg, stamp_ns, rejection = read_and_take(stream, self.reader, data, now_ns)
        self._first(stamp_ns)
        if msg is not None:
            names_bytes = self.reader.names_bytes
            # the compiled reader may take the next messages with these name bytes
            self._names_key = (np.frombuffer(names_bytes, dtype=np.uint8)
                               if names_bytes and validator.matched(msg.name) else None)
        return stamp_ns, rejection

    def take_message(self, msg: Any,
                     now_ns: Callable[[], int]) -> tuple[int, Rejection | None]:
        """One JointState message object: as :meth:`take_serialized` of its bytes."""
        stamp = msg.header.stamp
        stamp_ns = self._first(self.stream.stamps.resolve(
            stamp.sec * _NS_PER_S + stamp.nanosec, now_ns))
        return stamp_ns, self.stream.take(stamp_ns, msg.name, msg.position, msg.velocity)


def continued_input(stream: RobotStream, old: JointStateIntake | None, keep_state: bool,
                    other_encoding: Callable[[bytes], JointStateView]) -> JointStateIntake:
    """The joint_states input of ``stream``, just built for a new model, going on from
    ``old`` (the previous model's; None for the first model). ``stream`` takes over the
    counts: accepted, rejected and lost inputs, zero stamps and stamp gaps; the input its
    sequence gaps and first input stamp. With ``keep_state`` and the same joint names it
    also takes the validator (the names in flight), the estimator (qd/qdd go on) and the
    last accepted state; otherwise those start over. ``old`` and its stream are not
    changed (a rebuild that fails later leaves them whole). ``other_encoding``: as for
    :class:`JointStateIntake`."""
    joint_input = JointStateIntake(stream, other_encoding)
    if old is None:
        return joint_input
    previous = old.stream
    stream.counter, stream.stamps = previous.counter, previous.stamps
    joint_input.sequence_gaps = old.sequence_gaps
    joint_input.first_stamp_ns = old.first_stamp_ns
    if keep_state and previous.validator.joint_names == stream.validator.joint_names:
        stream.validator, stream.estimator = previous.validator, previous.estimator
        stream.q, stream.stamp_ns = previous.q, previous.stamp_ns
        stream.velocity_source = previous.velocity_source
    return joint_input


@dataclass
class RoleInput:
    """One robot's input side: its stream and its subscription's reader."""

    role: str
    index: int  # the robot's number in the pairing and the staleness judge (0 tool, 1 part)
    robot: Any
    stream: RobotStream
    joint_input: JointStateIntake


def continued_role_inputs(robots: Mapping[str, Any], old: Mapping[str, RoleInput],
                          roles: Sequence[str], stream_args: Mapping[str, Any],
                          other_encoding: Callable[[bytes], JointStateView]
                          ) -> dict[str, RoleInput]:
    """The ``RoleInput`` of each of ``roles`` for ``robots``: the one in ``old`` when its
    robot is the same object, else a new ``RobotStream(robot, **stream_args)`` whose input
    goes on from the old one (``continued_input(..., keep_state=True)``). ``old`` is not
    changed."""
    inputs = dict(old)
    for index, role in enumerate(roles):
        previous = old.get(role)
        if previous is None or previous.robot is not robots[role]:
            stream = RobotStream(robots[role], **stream_args)
            joint_input = continued_input(stream, previous and previous.joint_input,
                                          True, other_encoding)
            inputs[role] = RoleInput(role, index, robots[role], stream, joint_input)
    return inputs
