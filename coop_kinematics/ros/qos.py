"""QoS profiles shared by the package's nodes.

- ``joint_state_qos(choice, depth)``: the JointState subscription profile, ``choice`` among
  ``INPUT_QOS_CHOICES`` (``coop_kinematics/parameters.py``). ``"sensor_data"`` is best
  effort, volatile, keep last, as rclpy's ``qos_profile_sensor_data`` that
  robot_state_publisher uses: it matches reliable and best-effort publishers.
  ``"reliable"``: reliable, volatile, keep last. Both keep the newest ``depth`` samples, so
  under overload the oldest queued input is dropped.
- ``output_qos(depth)``: the profile of the computed outputs (reliable, volatile, keep
  last ``depth``; best-effort subscribers match it too).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from coop_kinematics.parameters import INPUT_QOS_CHOICES

__all__ = ["joint_state_qos", "output_qos"]


def joint_state_qos(choice: str = "sensor_data", depth: int = 5) -> QoSProfile:
    """Subscription profile for JointState input (see the module docstring)."""
    if choice not in INPUT_QOS_CHOICES:
        raise ValueError(f"QoS choice must be one of {INPUT_QOS_CHOICES}, got {choice!r}")
    return _keep_last(depth, reliable=choice == "reliable")


def output_qos(depth: int = 10) -> QoSProfile:
    """Publisher profile for computed outputs (reliable, volatile, keep last ``depth``)."""
    return _keep_last(depth, reliable=True)


def _keep_last(depth: int, reliable: bool) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
    )
