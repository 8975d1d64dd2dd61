"""``diagnostic_msgs/DiagnosticArray`` building for the package's nodes.

The input counts and what the nodes say about them are ROS-free
(``coop_kinematics.streams.counting``, ``coop_kinematics.streams.input_report``: levels,
``input_problems``, ``count_values``, ...); this module turns them into statuses:

- ``DiagnosticsPublisher(node, name, hardware_id, build, period_s=1.0)``: creates the
  absolute ``/diagnostics`` publisher and a timer; every period it calls
  ``build(status)`` with a reused ``DiagnosticStatus`` (``name``, ``hardware_id`` set)
  which fills ``level``, ``message`` and ``values`` (``status.values = [KeyValue...]``)
  and publishes the array stamped with the node clock.
- ``key_values(pairs)``: list of ``KeyValue`` from ``(key, value)`` pairs (``str(value)``);
  ``fill_status(status, level, problems, pairs)``: a status's level, message and values.
- ``manipulability(jacobian)``: (w, inverse condition number) from the singular values.
- ``cooperation_status(node, status, ...)``: the cooperation node's report (with
  ``extra``: another part's level, problem lines and values appended, e.g. the
  robot_description sources' of ``robot_description.description_report``).
- ``robot_status(node, status, ...)``: the robot_kinematics node's report once it has a
  model; ``servo_status(node, status)``: the cooperative_servo node's (a waiting report
  until it has both robots).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from coop_kinematics.servo import ServoState
from coop_kinematics.streams.input_report import (
    ERROR,
    OK,
    WAITING_FOR_FIRST,
    WARN,
    acceleration_source_text,
    count_values,
    input_problems,
    stamp_text,
    velocity_source_text,
)
from coop_kinematics.streams.staleness import Liveness

__all__ = [
    "DiagnosticsPublisher",
    "cooperation_status",
    "fill_status",
    "key_values",
    "manipulability",
    "output_subscribers",
    "robot_status",
    "servo_status",
]

def manipulability(jacobian: np.ndarray) -> tuple[float, float]:
    """Manipulability of an (m, n) Jacobian (or some of its rows): ``(w, inverse condition)``.

    w is the product of the min(m, n) singular values (Yoshikawa's sqrt(det(J J^T)) for
    n >= m, sqrt(det(J^T J)) for n < m); the inverse condition number is sigma_min /
    sigma_max in [0, 1] (0 at a singular configuration). Mixing linear and angular rows
    mixes metres and radians: the robot node passes the linear rows only.
    """
    sigma = np.linalg.svd(jacobian, compute_uv=False)
    if sigma.size == 0 or sigma[0] == 0.0:
        return 0.0, 0.0
    return float(np.prod(sigma)), float(sigma[-1] / sigma[0])


def key_values(pairs: Iterable[tuple[str, object]]) -> list[KeyValue]:
    """``KeyValue`` messages from ``(key, value)`` pairs (values through ``str``)."""
    return [KeyValue(key=k, value=str(v)) for k, v in pairs]


def fill_status(status: DiagnosticStatus, level: bytes, problems: list[str],
                pairs: Iterable[tuple[str, object]]) -> None:
    """``status``'s level, message (the problem lines joined by ``; ``, or ``ok``) and
    values."""
    status.level = level
    status.message = "; ".join(problems) if problems else "ok"
    status.values = key_values(pairs)


class DiagnosticsPublisher:
    """Publish one DiagnosticStatus on ``/diagnostics`` every ``period_s`` seconds.

    name: the status name (convention: ``"<node fully qualified name>: <topic>"``).
    build: called with the reused ``DiagnosticStatus``; sets level, message, values.
    """

    def __init__(
        self,
        node,
        name: str,
        hardware_id: str,
        build: Callable[[DiagnosticStatus], None],
        period_s: float = 1.0,
        qos_depth: int = 10,
    ) -> None:
        self._node = node
        self._build = build
        self.status = DiagnosticStatus(name=name, hardware_id=hardware_id)
        self._array = DiagnosticArray()
        self._array.status = [self.status]
        self._pub = node.create_publisher(DiagnosticArray, "/diagnostics", qos_depth)
        self._timer = node.create_timer(period_s, self.publish_now)

    def publish_now(self) -> None:
        """Build and publish the status now (the timer calls this)."""
        self._build(self.status)
        self._array.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(self._array)

    def destroy(self) -> None:
        """Destroy the timer and the publisher."""
        self._node.destroy_timer(self._timer)
        self._node.destroy_publisher(self._pub)


def output_subscribers(publishers: dict[str, Any]) -> int:
    """The fewest subscriptions matched by any output publisher (0 without outputs): what a
    tool waits for before it sends input, so that no output is published unheard (a volatile
    writer drops what it publishes before it matches a reader)."""
    return min((p.get_subscription_count() for p in publishers.values()), default=0)


def cooperation_status(node: Any, status: DiagnosticStatus, pair_rate: float, now_ns: int,
                       now_s: float, extra: tuple[bytes, list[str], list] | None = None
                       ) -> None:
    """The cooperation node's report (docs/ros-interface-cooperation.md) into ``status``.

    Reads the node's ``pairing`` (StampPairing), ``staleness`` (StalenessJudge), ``inputs``
    (per role: ``index``, ``robot``, ``stream``, ``joint_input``), its frames, ``outputs``,
    ``pairs_made``, ``non_finite_results``, ``loss_counting``; starts each input's next
    report period at ``now_ns`` (node clock); ``now_s`` is the staleness clock; ``extra``
    (level, problem lines, values) is added last.
    """
    pairing, staleness = node.pairing, node.staleness
    level = OK
    problems: list[str] = []
    pairs = [
        ("tool_robot", node.tool_robot.name),
        ("part_robot", node.part_robot.name),
        ("world_frame", node.world_frame),
        ("part_frame", node.part_frame),
        ("tool_frame", node.tool_frame),
        ("outputs", ",".join(node.outputs)),
        ("output_subscribers", output_subscribers(node.output_publishers)),
        ("pairs_made", node.pairs_made),
        ("pair_rate_hz", f"{pair_rate:.3f}"),
        ("max_skew_s", f"{pairing.max_skew_ns * 1e-9:g}"),
        ("last_skew_s", _seconds(pairing.last_skew_ns)),
        ("largest_skew_s", f"{pairing.largest_skew_ns * 1e-9:.6f}"),
        ("closest_unpaired_skew_s", _seconds(pairing.closest_miss_ns)),
        ("non_finite_results", node.non_finite_results),
    ]
    for role, entry in node.inputs.items():
        counter = entry.stream.counter
        period = counter.period_snapshot(now_ns)
        robot = entry.index
        state = staleness.state(robot)
        name = f"{role} robot {entry.robot.name!r}"
        if state is Liveness.STALE:
            level = ERROR
            problems.append(f"{name} stale: no {role}/joint_states for "
                            f"{staleness.silence_s(robot):.3f} s")
        elif state is Liveness.WAITING and period.received == 0:
            level = max(level, WARN)
            problems.append(f"{name}: {WAITING_FOR_FIRST} (on {role}/joint_states)")
        input_level, lines = input_problems(
            f"{name}: ", counter, period, entry.joint_input.losses_from_stamps,
            rejections=state is not Liveness.STALE)
        level = max(level, input_level)
        problems += lines
        since = staleness.since_last_s(robot, now_s)
        pairs += [
            *count_values(f"{role}.", counter),
            (f"{role}.lost", counter.dropped),
            (f"{role}.loss_counting", node.loss_counting),
            (f"{role}.unpaired_dropped", pairing.unpaired[robot]),
            (f"{role}.waiting", pairing.waiting(robot)),
            (f"{role}.input_rate_hz", f"{period.input_rate_hz:.3f}"),
            (f"{role}.seconds_since_last", "" if since is None else f"{since:.3f}"),
            (f"{role}.input",
             WAITING_FOR_FIRST if state is Liveness.WAITING else state.value),
            (f"{role}.first_input_stamp", stamp_text(entry.joint_input.first_stamp_ns)),
            (f"{role}.stale", state is Liveness.STALE),
            (f"{role}.stale_events", staleness.stale_events[robot]),
            (f"{role}.zero_stamps", entry.joint_input.zero_stamps),
        ]
    if level == OK and all(e.stream.counter.accepted for e in node.inputs.values()) \
            and pair_rate == 0.0:
        level = WARN
        miss = pairing.closest_miss_ns
        closest = "" if miss is None else f" (closest stamps {miss * 1e-9:.6f} s apart)"
        problems.append(f"no pairs in the last period: stamps differ by more than "
                        f"max_skew {pairing.max_skew_ns * 1e-9:g} s{closest}")
    if extra is not None:
        level = max(level, extra[0])
        problems += extra[1]
        pairs += extra[2]
    fill_status(status, level, problems, pairs)


def robot_status(node: Any, status: DiagnosticStatus, publishers: int, now_ns: int,
                 extra: tuple[bytes, list[str], list]) -> None:
    """The robot_kinematics node's report (docs/ros-interface-robot.md) into ``status``.

    Reads the node's ``robot``, ``stream``, ``joint_input``, ``outputs``,
    ``singularity_threshold``, ``loss_counting``; ``publishers`` of joint_states; starts the
    input's next report period at ``now_ns`` (node clock); ``extra`` (level, problem lines,
    values: the robot_description source's) is added last.
    """
    stream = node.stream
    counter = stream.counter
    period = counter.period_snapshot(now_ns)
    problems: list[str] = []
    level = OK
    inv_cond_text = "n/a"
    w_text = "n/a"
    if stream.velocity_source:  # a state this model took (none just after a rebuild)
        jacobian = node.robot.kinematics(stream.q, method="reference").jacobian
        # linear rows: how well the tip point can be moved (the 6 x n Jacobian of a
        # 3-joint arm keeps rank 3 even where the tip point cannot move in a direction)
        w, inv_cond = manipulability(jacobian[:3])
        w_text, inv_cond_text = f"{w:.6g}", f"{inv_cond:.6g}"
        if inv_cond < node.singularity_threshold:
            level = WARN
            problems.append(
                f"near a singular configuration (inverse condition number {inv_cond:.3g})"
            )
    if period.received == 0:
        level = max(level, WARN)
        problems.append(
            "no joint_states received"
            if counter.accepted + counter.rejected == 0
            else "no joint_states in the last period"
        )
    input_level, input_lines = input_problems("", counter, period,
                                              node.joint_input.losses_from_stamps)
    description_level, description_lines, description_pairs = extra
    level = max(level, input_level, description_level)
    problems += input_lines + description_lines
    estimator = stream.estimator
    pairs = [
        ("robot", node.robot.name),
        ("joints", ",".join(node.robot.joint_names)),
        ("outputs", ",".join(node.outputs)),
        ("output_subscribers", output_subscribers(node.output_publishers)),
        *count_values("", counter),
        ("dropped", counter.dropped),
        ("dropped_counting", node.loss_counting),
        ("first_input_stamp", stamp_text(node.joint_input.first_stamp_ns)),
        ("joint_states_publishers", publishers),
        ("input_rate_hz", f"{period.input_rate_hz:.3f}"),
        ("velocity_source", velocity_source_text(stream)),
        ("acceleration_source", acceleration_source_text(stream.config)),
        ("estimator_resets", estimator.reset_count),
        ("last_estimator_reset", estimator.last_reset_cause),
        ("zero_stamps", node.joint_input.zero_stamps),
        ("manipulability_linear", w_text),
        ("inverse_condition_number_linear", inv_cond_text),
        *description_pairs,
    ]
    fill_status(status, level, problems, pairs)


def servo_status(node: Any, status: DiagnosticStatus) -> None:
    """The cooperative_servo node's report (docs/ros-interface-servo.md) into ``status``.

    Reads the node's ``clock_ns``, ``last_step``, ``servo``, ``sources``, ``descriptions``
    (robot_description sources), frames, command and refusal counts, ``pause``, ``status``,
    ``outputs``. Until both robots' models exist: the descriptions' problems, ``state``
    ``waiting`` and ``commands_without_model``.
    """
    described = [(level, problem) for level, problem in
                 (d.status() for d in node.descriptions.values()) if problem is not None]
    description_pairs = [pair for role, d in node.descriptions.items()
                         for pair in d.key_values(f"{role}.robot_description")]
    if node.servo is None:  # waiting for (or refused) a robot's first description
        fill_status(status, max(level for level, _ in described),
                    [problem for _, problem in described],
                    [("state", "waiting"), ("commands_without_model", node.commands_without_model),
                     *description_pairs])
        return
    now = node.clock_ns()
    out = node.last_step
    state = out.state if out is not None else ServoState.STALE
    level, problems = _SERVO_LEVELS[state], []
    if out is None:
        problems.append("no joint_states from " + " and ".join(
            role for role, s in node.sources.items() if s.q is None) + " yet")
    elif state is not ServoState.TRACKING and state is not ServoState.IDLE:
        problems.append(f"state {state.value}")
    if node.pause.paused:
        level = max(level, WARN)
        problems.append("paused (~/pause_servo)")
    if any(node.refused.values()):
        level = max(level, WARN)
        problems.append(f"commands refused: {node.last_refusal}")
    for description_level, problem in described:
        level = max(level, description_level)
        problems.append(problem)
    age = node.servo.command_age_s(now)
    pairs = [
        ("state", state.value), ("part_frame", node.part_frame),
        ("tool_frame", node.tool_frame), ("world_frame", node.world_frame),
        ("sigma_min", _number(out.sigma_min if out else None)),
        ("sigma_min_weighted", _number(out.sigma_min_weighted if out else None)),
        ("damping", _number(out.damping if out else None)),
        ("task_scale", _number(out.task_scale if out else None)),
        ("active_constraints", out.active_constraints if out else 0),
        ("min_distance", _number(out.min_distance if out else None)),
        ("closest_pair", " <-> ".join(out.closest_pair) if out and out.closest_pair else ""),
        ("status_code", node.status.data), ("paused", node.pause.paused),
        ("commands_while_paused", node.pause.commands_while_paused),
        ("command_type", type(node.servo.command).__name__ if node.servo.command else ""),
        ("command_age_s", _number(age)),
        ("commands_accepted", node.commands_accepted),
        *((f"refused.{reason}", count) for reason, count in node.refused.items()),
        ("last_refusal", node.last_refusal), ("cycles", node.cycles),
        *((f"periods.{state}", n) for state, n in node.periods_by_state.items()),
        ("commands_published", node.outputs.published),
        ("non_finite_results", node.servo.non_finite_results),
        ("solver_failures", node.servo.solver_failures),
        ("infeasible_periods", node.servo.infeasible_periods),
        ("acceleration_overrides", node.servo.acceleration_overrides),
        ("lookahead_corrections", node.servo.lookahead_corrections),
        ("lookahead_holds", node.servo.lookahead_holds),
        ("internal_errors", node.internal_errors + sum(
            j.internal_errors for j in node.joint_states.values())),
        ("commands_without_model", node.commands_without_model),
        *description_pairs,
    ]
    for role, source in node.sources.items():
        counter, silence = source.counter, source.silence_s(now, node._started_ns)
        stale = not source.live(now, node.stale_timeout)
        if stale:
            problems.append(f"{role} robot stale: no {role}/joint_states for {silence:.3f} s")
        pairs += [(f"{role}.accepted", counter.accepted),
                  (f"{role}.rejected", counter.rejected),
                  *((f"{role}.rejected.{r}", n) for r, n in counter.rejected_by_reason.items()),
                  (f"{role}.lost", counter.dropped), (f"{role}.stale", stale),
                  (f"{role}.stale_events", source.stale_events),
                  (f"{role}.seconds_since_last", f"{silence:.3f}")]
    fill_status(status, level, problems, pairs)


_SERVO_LEVELS = {ServoState.IDLE: OK, ServoState.TRACKING: OK, ServoState.HALTING: WARN,
                 ServoState.SINGULAR: WARN, ServoState.LIMITED: WARN,
                 ServoState.JOINT_BOUND: WARN, ServoState.COLLISION_SLOWING: WARN,
                 ServoState.COLLISION_HALT: WARN, ServoState.STALE: ERROR}


def _number(value: float | None) -> str:
    return "" if value is None else f"{value:.6g}"


def _seconds(ns: int | None) -> str:
    """A duration (ns) in seconds with 6 decimals for diagnostics; ``""`` for None."""
    return "" if ns is None else f"{ns * 1e-9:.6f}"
