"""QoS profiles shared by the package's nodes.

What this module offers:

- ``INPUT_QOS_CHOICES = ("sensor_data", "reliable")``.
- ``joint_state_qos(choice, depth)``: the JointState subscription profile.
  ``"sensor_data"`` is rclpy's ``qos_profile_sensor_data`` (best effort, volatile,
  keep last) as robot_state_publisher uses: it matches reliable and best-effort
  publishers. ``"reliable"``: reliable, volatile, keep last. Both keep the newest
  ``depth`` samples, so under overload the oldest queued input is dropped.
- ``output_qos(depth)``: the profile of the computed outputs (reliable, volatile, keep
  last ``depth``; best-effort subscribers match it too).
"""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

__all__ = ["INPUT_QOS_CHOICES", "joint_state_qos", "output_qos"]

INPUT_QOS_CHOICES = ("sensor_data", "reliable")


def joint_state_qos(choice: str = "sensor_data", depth: int = 5) -> QoSProfile:
    """Subscription profile for JointState input (see the module docstring)."""
    if choice not in INPUT_QOS_CHOICES:
        raise ValueError(f"QoS choice must be one of {INPUT_QOS_CHOICES}, got {choice!r}")
    reliability = (
        ReliabilityPolicy.BEST_EFFORT if choice == "sensor_data" else ReliabilityPolicy.RELIABLE
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=reliability,
        durability=DurabilityPolicy.VOLATILE,
    )


def output_qos(depth: int = 10) -> QoSProfile:
    """Publisher profile for computed outputs (reliable, volatile, keep last ``depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
