"""The nodes' JointState input: the ROS-free intake with rclpy for the rare encodings.

``joint_state_intake(stream)``: a ``coop_kinematics.streams.joint_state_intake.JointStateIntake``
(the one intake, shared with analyze_bag) whose reader parses little-endian CDR in place
(``coop_kinematics/streams/joint_state_cdr.py``) and hands any other encoding to
``deserialize_joint_state``: rclpy's ``deserialize_message`` into a ``JointStateView``.
Why the nodes read JointState serialized at all: ``coop_kinematics/ros/outputs.py``.

``JointStateSubscription(node, topic, qos, by_sequence, intake, take, waiting)``: a node's
serialized ``topic`` subscription, the glue every joint_states node shares: inputs lost
before the callback counted from the message info, input without a model yet, rejections
logged, a failure counted and logged, never raised.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from coop_kinematics.streams.input_report import INTERNAL_ERROR
from coop_kinematics.streams.joint_state_cdr import JointStateView
from coop_kinematics.streams.joint_state_intake import JointStateIntake
from coop_kinematics.streams.robot_stream import RobotStream
from coop_kinematics.streams.validation import Rejection

__all__ = ["JointStateSubscription", "deserialize_joint_state", "joint_state_intake"]


def deserialize_joint_state(data: bytes) -> JointStateView:
    """A JointState in any encoding but little-endian CDR, through rclpy's message object."""
    msg = deserialize_message(data, JointState)
    as_array = np.asarray
    return JointStateView(msg.header.stamp.sec, msg.header.stamp.nanosec, list(msg.name),
                          as_array(msg.position, dtype=np.float64),
                          as_array(msg.velocity, dtype=np.float64),
                          as_array(msg.effort, dtype=np.float64))


def joint_state_intake(stream: RobotStream) -> JointStateIntake:
    """A node's ``joint_states`` subscription into ``stream`` (see the module docstring)."""
    return JointStateIntake(stream, deserialize_joint_state)


class JointStateSubscription:
    """A node's serialized JointStates on ``topic`` (see the module docstring).

    Each message goes to ``take(data)``, which returns its rejection or None, or to
    ``waiting()`` while ``intake()`` is None (no model yet). A rejection is logged as a
    warning, at most once a second; an exception ``take`` raises is counted
    (``internal_errors``, and an ``internal_error`` rejection of ``intake()``'s stream) and
    logged as an error, never raised: the node never dies on input.

    Input lost before the callback (the keep-last queue overwritten under overload, best
    effort or upstream losses) is counted exactly from gaps in the publisher's sequence
    numbers where the message info is available: with ``by_sequence`` (the single-threaded
    executor) the callback takes it (``JointStateIntake.count_lost_before``). The
    EventsExecutor of rclpy 7.1.6 fails on (msg, info) callbacks ("SystemError: null
    argument to internal routine"); there the stream estimates losses from gaps in the header
    stamps. DDS's message-lost events are not used (partial: keep-last overwrites are not
    reported; no double count).
    """

    def __init__(self, node: Any, topic: str, qos: Any, by_sequence: bool,
                 intake: Callable[[], JointStateIntake | None],
                 take: Callable[[bytes], Rejection | None], waiting: Callable[[], None]) -> None:
        self.topic = topic
        self.internal_errors = 0
        self._intake, self._take, self._waiting = intake, take, waiting
        self._logger = node.get_logger()
        callback = self.on_message_with_info if by_sequence else self.on_message
        self.subscription = node.create_subscription(JointState, topic, callback, qos, raw=True)

    def on_message_with_info(self, data: bytes, info: dict) -> None:
        """One message with its info (the single-threaded executor's callback)."""
        # The info has no publisher id, so gaps are only counted while there is one
        # publisher (JointStateIntake.set_single_publisher).
        joint_input = self._intake()
        if joint_input is not None:
            joint_input.count_lost_before(info)
        self.on_message(data)

    def on_message(self, data: bytes) -> None:
        """One message (the EventsExecutor's callback: rclpy 7.1.6's fails on message info)."""
        joint_input = self._intake()
        if joint_input is None:
            self._waiting()
            return
        try:
            rejection = self._take(data)
        except Exception as exc:  # the node never dies on input: count and report it
            self.internal_errors += 1
            text = f"{type(exc).__name__}: {exc}"
            joint_input.stream.counter.reject(INTERNAL_ERROR, text)
            self._logger.error(f"{self.topic} processing failed: {text}",
                               throttle_duration_sec=1.0)
            return
        if rejection is not None:
            self._logger.warning(
                f"{self.topic} rejected ({rejection.reason.value}): {rejection.detail}",
                throttle_duration_sec=1.0)
