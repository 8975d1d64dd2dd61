"""What the nodes say about one input stream, ROS-free: level, problem lines and values.

The counts themselves are :mod:`coop_kinematics.streams.counting`'s; ``ros/diagnostics.py``
puts these into ``diagnostic_msgs/DiagnosticStatus`` reports.

- ``OK``, ``WARN``, ``ERROR``, ``STALE``: the diagnostic levels as ``bytes`` (the values of
  ``diagnostic_msgs/DiagnosticStatus``; the Python type of its ``byte`` field).
- ``input_problems(prefix, counter, period, losses_from_stamps)``: the level and problem
  lines of one input stream's report period (rejections, losses), as the nodes word them;
  ``count_values(prefix, counter)``: its ``accepted``, ``rejected``, ``rejected.<reason>``
  and ``last_rejection`` values (``REJECT_KEYS``: every reason, with ``INTERNAL_ERROR``).
- ``velocity_source_text(stream)``, ``acceleration_source_text(config)``: where qd and qdd
  come from, in words.
- ``PeriodRate(start_s)``: events counted in a report period (``count += 1``) and their
  rate (``take_hz(now_s)``, which starts the next period).
- ``LOSS_COUNTING_SEQUENCE`` / ``LOSS_COUNTING_STAMPS``: which of the two loss counts a
  node reports (publisher sequence gaps, exact; header-stamp gaps, estimated).
- ``stamp_text(stamp_ns)``: ``"<sec>.<nanosec, 9 digits>"`` (``""`` for None).
"""

from __future__ import annotations

from typing import Any

from coop_kinematics.streams.counting import InputCounter, PeriodCounts
from coop_kinematics.streams.validation import RejectReason

__all__ = [
    "ERROR",
    "INTERNAL_ERROR",
    "LOSS_COUNTING_SEQUENCE",
    "LOSS_COUNTING_STAMPS",
    "OK",
    "REJECT_KEYS",
    "STALE",
    "WAITING_FOR_FIRST",
    "WARN",
    "PeriodRate",
    "acceleration_source_text",
    "count_values",
    "input_problems",
    "stamp_text",
    "velocity_source_text",
]

OK, WARN, ERROR, STALE = b"\x00", b"\x01", b"\x02", b"\x03"  # diagnostic_msgs' levels

LOSS_COUNTING_SEQUENCE = "publisher sequence numbers"
LOSS_COUNTING_STAMPS = "estimated from header-stamp gaps"


def stamp_text(stamp_ns: int | None) -> str:
    """A stamp (ns) as ``"<sec>.<nanosec>"`` with 9 nanosecond digits; ``""`` for None."""
    if stamp_ns is None:
        return ""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return f"{sec}.{nanosec:09d}"


class PeriodRate:
    """Events per report period: ``count`` them, ``take_hz(now_s)`` gives their rate since
    the period's start (0 for an empty period) and starts the next one at ``now_s``."""

    def __init__(self, start_s: float) -> None:
        self.count = 0
        self.start_s = start_s

    def take_hz(self, now_s: float) -> float:
        """Events per second of the period ending at ``now_s``; starts the next one."""
        period_s = now_s - self.start_s
        rate = self.count / period_s if period_s > 0 else 0.0
        self.start_s = now_s
        self.count = 0
        return rate


INTERNAL_ERROR = "internal_error"  # the nodes' count of an input whose processing failed
WAITING_FOR_FIRST = "waiting for first joint_states"  # a robot not heard yet (not stale)
REJECT_KEYS = (*(r.value for r in RejectReason), INTERNAL_ERROR)


def input_problems(prefix: str, counter: InputCounter, period: PeriodCounts,
                   losses_from_stamps: bool, rejections: bool = True) -> tuple[bytes, list[str]]:
    """Level and problem lines of one input's period: all / some rejected (unless not
    ``rejections``), inputs lost. ``prefix`` starts each line (``""``, or
    ``"tool robot '3tr': "``).
    """
    level = OK
    problems = []
    last = f"(last: {counter.last_reason}: {counter.last_detail})"
    if not rejections:
        pass
    elif period.received > 0 and period.accepted == 0:
        level = ERROR
        problems.append(f"{prefix}all {period.rejected} joint_states rejected {last}")
    elif period.rejected > 0:
        level = WARN
        problems.append(f"{prefix}{period.rejected} of {period.received} joint_states "
                        f"rejected {last}")
    if period.dropped > 0:
        level = max(level, WARN)
        estimated = "; estimated from stamp gaps" if losses_from_stamps else ""
        problems.append(f"{prefix}{period.dropped} joint_states lost (queue overflow or "
                        f"transport{estimated})")
    return level, problems


def count_values(prefix: str, counter: InputCounter) -> list[tuple[str, object]]:
    """``<prefix>accepted``, ``rejected``, ``rejected.<reason>`` (every reason, 0 when
    none), ``last_rejection`` (``"<reason>: <detail>"``, ``""`` before the first)."""
    values: list[tuple[str, object]] = [(f"{prefix}accepted", counter.accepted),
                                        (f"{prefix}rejected", counter.rejected)]
    values += [(f"{prefix}rejected.{r}", counter.rejected_by_reason.get(r, 0))
               for r in REJECT_KEYS]
    last = f"{counter.last_reason}: {counter.last_detail}" if counter.last_reason else ""
    values.append((f"{prefix}last_rejection", last))
    return values


def velocity_source_text(stream: Any) -> str:
    """How qd is obtained for the last accepted message of a ``RobotStream`` (diagnostics
    value)."""
    source = stream.velocity_source
    if source == "message":
        return "from JointState.velocity"
    if source == "positions":
        return "estimated from positions (3-point backward difference over stamps)"
    return "no input yet"


def acceleration_source_text(config: Any) -> str:
    """How qdd is obtained with an ``EstimatorConfig`` (diagnostics value)."""
    if config.acceleration_mode == "zero":
        return "zero (acceleration_mode=zero)"
    cutoff = "unfiltered" if config.cutoff_hz == 0 else f"{config.cutoff_hz:g} Hz low-pass"
    return f"estimated from velocity differences ({cutoff})"
