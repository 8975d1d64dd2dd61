"""The numbers of a recording's analysis: the ``cooperation`` node's input side, pairing and
staleness on the recorded messages, then the relative kinematics in chunks. Everything
``analyze_bag`` computes from the joint states goes through this module and nothing else.

``CooperationPipeline(values)`` takes the node's parameter values (names and defaults of
``coop_kinematics.parameters``; :func:`pipeline_parameters` lists the ones used offline) and
is fed the recorded messages in the order they were recorded, a batch at a time
(:class:`~coop_kinematics.analysis.recording.MessageBatch`: serialized
``sensor_msgs/JointState`` bytes, as the node receives them with ``raw=True``, and their
log times). For each batch it yields a :class:`PairChunk`
of the pairs made: their stamps, skews and relative quantities.

The same ROS-free classes the nodes run (``coop_kinematics.streams``), not a copy of them:

- per robot, a :class:`~coop_kinematics.streams.RobotStream` (validate -> estimate qd/qdd ->
  evaluate the robot's own tip kinematics row -> finite check; a non-finite row is that
  robot's ``non_finite_result`` and restarts its estimator only). Runs of messages that
  repeat the robot's known name list go through its chunk path
  (:meth:`~coop_kinematics.streams.RobotStream.take_block`), their values gathered from the
  bytes by one compiled pass (``gather_known`` of ``coop_kinematics/streams/joint_state_cdr.py``,
  the nodes' reader); any other message (a new name list, a malformed one, another
  encoding) goes through :meth:`~coop_kinematics.streams.RobotStream.take` after that
  module's ``JointStateReader`` (``analysis.recording.joint_state_reader``), as in the node.
  Stamps: ``RobotStream.stamps.resolve`` (``resolve_block`` for a run: the same rule, one
  compiled call): a zero stamp is replaced by the node's clock at arrival, here the log
  time; lost input is estimated from stamp gaps (a recording keeps no publisher sequence
  numbers).
- :class:`~coop_kinematics.streams.StampPairing` with ``late_limit_ns = stale_timeout``; a
  zero-stamped state is offered with ``header_stamp=False`` (not judged late, not the
  other robot's reference), as the node does since main's 7fdd998.
- :class:`~coop_kinematics.streams.StalenessJudge`, its clock the log time: checked at the
  node's check period (``min(0.05, stale_timeout / 4)`` s) from the first message on, as
  the node's timer does; a robot that turns stale has its waiting states dropped.
  Staleness and pairing of a batch's accepted states run as one compiled call,
  :func:`~coop_kinematics.streams.arrival_kernels.replay_arrivals`, on the two objects'
  state: the functions their ``check`` / ``drop_waiting`` / ``arrived`` / ``offer`` call.
- the pairs' relative quantities: :meth:`Cooperation.combine_batch` of the two robots' rows
  (the node: ``combine_into`` of the same rows, to rounding: within 1e-12). A pair whose
  relative result is not finite publishes nothing and is counted (``non_finite_results``);
  no estimator restarts (the node's rule).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coop_kinematics.analysis.recording import MessageBatch, joint_state_reader
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.parameters import (
    ConfigurationError,
    ParameterSpec,
    base_pose_matrix,
    cooperation_parameter_specs,
    estimator_config,
    estimator_parameter_specs,
    robot_from_parameters,
)
from coop_kinematics.robot import Robot
from coop_kinematics.streams import (
    ROLES,
    Rejection,
    RobotStream,
    StalenessJudge,
    StampPairing,
)
from coop_kinematics.streams.arrival_kernels import replay_arrivals
from coop_kinematics.streams.input_report import INTERNAL_ERROR, REJECT_KEYS
from coop_kinematics.streams.joint_state_cdr import (
    gather_known,
    names_key,
)
from coop_kinematics.streams.joint_state_intake import read_and_take
from coop_kinematics.streams.kernels import finite_rows

__all__ = [
    "REJECT_REASONS",
    "CooperationPipeline",
    "InputLog",
    "PairChunk",
    "PipelineState",
    "RejectionLog",
    "pipeline_parameters",
]

# the cooperation node's parameters that decide the numbers offline (QoS, queue depths,
# executor, diagnostics period and the list of outputs have no offline meaning)
_OFFLINE = (
    "tool_robot", "tool_base_link", "tool_tip_link",
    "part_robot", "part_base_link", "part_tip_link",
    "tool_base_pose", "part_base_pose", "world_frame", "part_frame", "tool_frame",
    "max_skew", "stale_timeout", "pair_buffer",
    "acceleration_mode", "acceleration_cutoff_hz", "estimator_max_gap", "max_abs_joint_value",
)
REJECT_REASONS: tuple[str, ...] = REJECT_KEYS
"""Rejection reason codes, in a fixed order (``RejectionLog.reason`` indexes it): the
nodes' (``streams.input_report.REJECT_KEYS``), with ``internal_error``."""
_REASON_INDEX = {reason: i for i, reason in enumerate(REJECT_REASONS)}

DEFAULT_BATCH = 4096
# a pair is published only when all of these are finite (the node's rule)
_CHECKED_FIELDS = ("pose", "twist", "twist_part", "accel", "jacobian", "jacobian_dot",
                   "twist_first_term")


def _specs() -> tuple[ParameterSpec, ...]:
    return (*cooperation_parameter_specs(), *estimator_parameter_specs())


def pipeline_parameters() -> tuple[ParameterSpec, ...]:
    """The ``cooperation`` node's parameter specs that the offline analysis takes."""
    by_name = {spec.name: spec for spec in _specs()}
    return tuple(by_name[name] for name in _OFFLINE)


def parameter_defaults() -> dict[str, Any]:
    """``{name: default}`` of the node's ROS-free parameters (offline ones and the rest)."""
    return {spec.name: spec.default for spec in _specs()}


@dataclass
class PairChunk:
    """Pairs made, in the order the node publishes them, with their relative quantities.

    Arrays have one row per pair. ``stamp_ns``: the newer header stamp of the pair (the
    outputs' stamp); ``log_ns``: the log time of the message that completed the pair (when
    the node would have published); ``skew_ns = |tool_stamp_ns - part_stamp_ns|``. The
    quantity fields are those of ``CooperationState`` (pose (K, 4, 4), twist, twist_part,
    accel (K, 6), jacobian (K, 6, n_tool + n_part)); only pairs whose whole result is
    finite are here (the node publishes nothing else).
    """

    tool_stamp_ns: np.ndarray
    part_stamp_ns: np.ndarray
    stamp_ns: np.ndarray
    log_ns: np.ndarray
    skew_ns: np.ndarray
    pose: np.ndarray
    twist: np.ndarray
    twist_part: np.ndarray
    accel: np.ndarray
    jacobian: np.ndarray

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])


@dataclass
class RejectionLog:
    """Rejected inputs since the last drain: log time, role index (0 tool, 1 part) and
    reason index into :data:`REJECT_REASONS`, plus the first detail line per reason."""

    log_ns: list[np.ndarray] = field(default_factory=list)
    role: list[np.ndarray] = field(default_factory=list)
    reason: list[np.ndarray] = field(default_factory=list)
    first_detail: dict[tuple[str, str], str] = field(default_factory=dict)

    def add(self, log_ns: list[int], role: int, reasons: list[int]) -> None:
        """Rejections of robot ``role`` at ``log_ns`` with reason indices ``reasons``."""
        if log_ns:
            self.log_ns.append(np.array(log_ns, dtype=np.int64))
            self.role.append(np.full(len(log_ns), role, dtype=np.int8))
            self.reason.append(np.array(reasons, dtype=np.int8))

    def drain(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rejections logged since the last call, as arrays (in log-time order);
        empties the log."""
        if not self.log_ns:
            return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8),
                    np.zeros(0, dtype=np.int8))
        log_ns = np.concatenate(self.log_ns)
        order = np.argsort(log_ns, kind="stable")
        out = (log_ns[order], np.concatenate(self.role)[order],
               np.concatenate(self.reason)[order])
        self.log_ns.clear()
        self.role.clear()
        self.reason.clear()
        return out


class InputLog:
    """One row per input JointState fed, in the order fed (``inputs.parquet``): log time,
    robot (0 tool, 1 part), the stamp the node uses (0: never read), status (-1 accepted,
    else an index into :data:`REJECT_REASONS`) and whether the pairing matched it. Kept
    for the whole recording (about 26 bytes per message): a waiting state is known to be
    paired only when its partner arrives."""

    def __init__(self) -> None:
        self.rows = 0
        self._columns: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._arrivals: list[np.ndarray] = []  # rows that completed a pair
        self._waits: tuple[list[np.ndarray], ...] = ([], [])  # per robot, rows by wait id
        self._partners: tuple[list[np.ndarray], ...] = ([], [])  # per robot, wait ids paired

    def add(self, log_ns: np.ndarray, roles: np.ndarray, stamps: np.ndarray,
            status: np.ndarray, arrivals: np.ndarray, partners: np.ndarray,
            waits: np.ndarray) -> None:
        """A batch: its per-message columns; the batch indices of the arrivals that made
        pairs and their partners' wait ids (of the other robot); the waiting states'
        batch indices, in the order they waited."""
        base = self.rows
        self._columns.append((log_ns.copy(), roles.astype(np.int8), stamps.copy(),
                              status.copy()))
        self._arrivals.append(base + arrivals)
        for role in range(len(ROLES)):
            self._waits[role].append(base + waits[roles[waits] == role])
            self._partners[role].append(partners[roles[arrivals] != role])
        self.rows += int(log_ns.shape[0])

    def columns(self) -> dict[str, np.ndarray]:
        """``log_ns``, ``role``, ``stamp_ns``, ``status`` and ``paired``, one per input."""
        names = ("log_ns", "role", "stamp_ns", "status")
        if not self._columns:
            return {name: np.zeros(0, dtype=np.int64) for name in names} | {
                "paired": np.zeros(0, dtype=bool)}
        out = {name: np.concatenate([c[k] for c in self._columns])
               for k, name in enumerate(names)}
        paired = np.zeros(self.rows, dtype=bool)
        paired[np.concatenate(self._arrivals)] = True
        for role in range(len(ROLES)):
            waited = np.concatenate(self._waits[role])
            paired[waited[np.concatenate(self._partners[role]).astype(np.intp)]] = True
        out["paired"] = paired
        return out


# -- the state a recording's messages leave (snapshot / resume) ------------------------------

_STATE_MODULES = ("coop_kinematics.streams.", "coop_kinematics.analysis.pipeline")
_PLAIN = (int, float, str, bool, bytes, tuple, list, dict, set, frozenset, type(None))


class _NotState:
    """In a state: an attribute that is configuration (robots, evaluators, functions), the
    same in a pipeline built from the same values, or an alias of state kept elsewhere."""


_NOT_STATE = _NotState()


@dataclass
class _ObjectState:
    """An object's data attributes, by name (nested objects of the streams as their own)."""

    fields: dict[str, Any]


def _attribute_names(obj: object) -> list[str]:
    names = list(vars(obj)) if hasattr(obj, "__dict__") else []
    for cls in type(obj).__mro__:
        slots = getattr(cls, "__slots__", ())
        names += [n for n in ((slots,) if isinstance(slots, str) else slots)
                  if n not in names and n != "__dict__" and hasattr(obj, n)]
    return names


def _is_state_object(value: object) -> bool:
    """An object of the streams (or of this module) whose attributes are state; frozen
    dataclasses are values."""
    module = type(value).__module__ + "."
    if not any(module.startswith(m) for m in _STATE_MODULES):
        return False
    return not (dataclasses.is_dataclass(value) and type(value).__dataclass_params__.frozen)  # type: ignore[union-attr]


def _captured(value: Any, seen: set[int]) -> Any:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, _PLAIN) or (dataclasses.is_dataclass(value)
                                      and not _is_state_object(value)):
        return copy.deepcopy(value)
    if not _is_state_object(value) or id(value) in seen:  # (an alias: restored once)
        return _NOT_STATE
    seen.add(id(value))
    return _ObjectState({name: _captured(getattr(value, name), seen)
                         for name in _attribute_names(value)})


def _restore(target: object, state: _ObjectState) -> None:
    """``state`` into ``target`` in place: arrays copied into the arrays there (views of
    them stay views), nested objects restored into the objects there (aliases stay)."""
    for name, saved in state.fields.items():
        if isinstance(saved, _NotState):
            continue
        current = getattr(target, name)
        if isinstance(saved, _ObjectState):
            _restore(current, saved)
        elif (isinstance(saved, np.ndarray) and isinstance(current, np.ndarray)
              and current.shape == saved.shape and current.dtype == saved.dtype):
            current[...] = saved
        else:
            setattr(target, name, copy.deepcopy(saved))


@dataclass
class PipelineState:
    """What the messages fed so far left in a :class:`CooperationPipeline`: plain data
    (picklable, to send to another process or machine), from :meth:`CooperationPipeline.snapshot`,
    for :meth:`CooperationPipeline.resume`."""

    parts: dict[str, Any]



class _RobotInput:
    """One robot's stream and what the pipeline keeps beside it: the name list it reads
    in the compiled pass, its waiting states' rows (a ring: see ``_remember``)."""

    def __init__(self, robot: Robot, values: dict[str, Any], ring_size: int) -> None:
        self.robot = robot
        self.stream = RobotStream(robot, estimator_config(values), values["max_abs_joint_value"],
                                  losses_from_stamps=True)
        self.reader = joint_state_reader()
        self.key = np.zeros(0, dtype=np.uint8)
        self.index = np.zeros(robot.n_joints, dtype=np.intp)
        self.identity = robot.joint_names
        self.ring = np.empty((ring_size, self.stream.size))
        self.messages = 0
        self.first_log: int | None = None
        self.last_log = 0

    def learn_names(self, names: list[str]) -> None:
        """After ``names`` was matched by the validator: read it in the compiled pass."""
        index = self.stream.validator.index
        if index is not None and self.stream.validator.matched(names):
            self.key = names_key(names)
            self.index = np.array(index, dtype=np.intp)


class CooperationPipeline:
    """The cooperation node's numbers for recorded input (see the module docstring).

    Raises ``ConfigurationError`` (one line naming the parameter) for a bad robot, base
    pose or estimator setting.
    """

    def __init__(self, values: dict[str, Any], batch_size: int = DEFAULT_BATCH) -> None:
        merged = parameter_defaults()
        merged.update(values)
        values = merged
        self.values = values
        self.robots: dict[str, Robot] = {
            role: robot_from_parameters(values, f"{role}_") for role in ROLES
        }
        self.tool_robot, self.part_robot = self.robots["tool"], self.robots["part"]
        self.part_frame = values["part_frame"] or self.part_robot.tip_frame
        self.tool_frame = values["tool_frame"] or self.tool_robot.tip_frame
        self.world_frame = values["world_frame"]
        self.max_skew_ns = round(values["max_skew"] * 1e9)
        self.stale_timeout = float(values["stale_timeout"])
        estimator_config(values)  # a bad setting stops here, before anything is read
        try:
            self.cooperation = Cooperation(
                self.tool_robot, self.part_robot,
                base_pose_matrix(values["tool_base_pose"]),
                base_pose_matrix(values["part_base_pose"]),
            )
        except ValueError as exc:
            raise ConfigurationError(f"base poses: {exc}") from exc
        self.n_tool = self.cooperation.n_tool
        self.n_joints = self.cooperation.n_joints
        layout = self.cooperation.relative_layout
        covered = np.zeros(layout.size, dtype=bool)
        for name in _CHECKED_FIELDS:
            covered[layout.indices(name)] = True
        # the fields checked for a finite result fill the whole row: one pass over the rows
        self._checked_fields_are_the_row = bool(covered.all())
        pair_buffer = int(values["pair_buffer"])
        # a waiting state's row must outlive every row written after it while it can still
        # pair: at most pair_buffer wait, plus one batch of new ones
        ring = pair_buffer + batch_size + 1
        self.batch_size = batch_size
        self.inputs = [_RobotInput(self.robots[role], values, ring) for role in ROLES]
        # the node compares integer stamp differences with stale_timeout * 1e9 (a float):
        # d > x for an integer d is d > floor(x)
        self.pairing = StampPairing(self.max_skew_ns, pair_buffer,
                                    late_limit_ns=round(self.stale_timeout * 1e9))
        self.staleness = StalenessJudge(self.stale_timeout)
        self.check_period_s = min(0.05, self.stale_timeout / 4.0)
        self._start_ns: int | None = None
        # the staleness timer: [its start (the first message's log time), checks made]
        self._clock = np.zeros(2, dtype=np.int64)
        self._turned = np.zeros(len(ROLES), dtype=np.int64)
        self.rejections = RejectionLog()
        self.pairs_made = 0
        self.non_finite_results = 0
        self.non_finite_stamps_ns: list[int] = []
        self.internal_errors = 0
        self.stale_events_log_ns: list[tuple[str, int]] = []
        self.last_log_ns = 0
        self.input_log: InputLog | None = None  # set to an InputLog to keep one row per input
        self._status = np.zeros(0, dtype=np.int8)

    @property
    def messages(self) -> list[int]:
        """Messages fed, per robot."""
        return [entry.messages for entry in self.inputs]

    # -- a recording in parts: its state carried across ------------------------------------

    _STATE = ("pairing", "staleness", "rejections", "_start_ns", "_clock", "_turned",
              "pairs_made", "non_finite_results", "non_finite_stamps_ns", "internal_errors",
              "stale_events_log_ns", "last_log_ns")

    def snapshot(self) -> PipelineState:
        """The state the messages fed so far left (between two :meth:`feed` calls): each
        robot's stream (validator, estimator, stamp counters, counts), its waiting states'
        rows, the pairing, the staleness judge and clock, the counts and the rejections not
        drained. A pipeline built from the same values and :meth:`resume` d from it gives,
        for the messages that follow, what this one gives: the same chunks to the bit
        (``fleet/split.py`` analyses a recording in parts so; test/test_fleet_split.py).
        Not in it: ``input_log`` (the caller's) and ``evaluation_seconds``."""
        seen: set[int] = set()
        parts = {name: _captured(getattr(self, name), seen) for name in self._STATE}
        parts["inputs"] = [_captured(entry, seen) for entry in self.inputs]
        return PipelineState(parts)

    def resume(self, state: PipelineState) -> None:
        """Continue from ``state`` (:meth:`snapshot` of a pipeline built from the same
        values): this pipeline's state is replaced by it."""
        parts = dict(state.parts)
        for entry, saved in zip(self.inputs, parts.pop("inputs"), strict=True):
            _restore(entry, saved)
        _restore(self, _ObjectState(parts))

    # -- one batch ------------------------------------------------------------------------

    def run(self, batches: Iterable[MessageBatch]) -> Iterator[PairChunk]:
        """:meth:`feed` every batch (``batch_size`` messages at a time); yields each part's
        chunk, the last from :meth:`finish`."""
        size = self.batch_size
        for batch in batches:
            if len(batch) <= size:
                yield self.feed(batch)
                continue
            for first in range(0, len(batch), size):
                yield self.feed(batch.part(first, min(len(batch), first + size)))
        yield self.finish()

    def feed(self, batch: MessageBatch) -> PairChunk:
        """The recorded messages of ``batch``, in order; returns the pairs they completed."""
        count = len(batch)
        if count == 0:
            return self.finish()
        if count > self.batch_size:
            raise ValueError(f"a batch of {count} messages, more than batch_size "
                             f"{self.batch_size} (the waiting rows' ring is sized for it)")
        if self._start_ns is None:
            self._start_ns = int(batch.log_ns[0])  # the node's start: the first message
            self._clock[0] = self._start_ns
        ends = np.ascontiguousarray(batch.ends, dtype=np.int64)
        starts = batch.starts()
        roles = np.ascontiguousarray(batch.roles, dtype=np.uint8)
        blob = np.frombuffer(batch.blob, dtype=np.uint8)
        n_max = max(entry.stream.n for entry in self.inputs)
        stamps, known, has_velocity, q, qd = gather_known(
            blob, starts, ends, roles, (self.inputs[0].key, self.inputs[1].key),
            (self.inputs[0].index, self.inputs[1].index), n_max)
        log_ns = np.ascontiguousarray(batch.log_ns, dtype=np.int64)
        # per robot, in its own order: stamps resolved, inputs taken (validate, estimate,
        # evaluate): its accepted states' rows and stamps
        accepted = np.zeros(count, dtype=bool)
        resolved = np.zeros(count, dtype=np.int64)
        header = np.ones(count, dtype=bool)
        row_of = np.zeros(count, dtype=np.int64)  # row in the robot's rows of this batch
        self._status = np.full(count, -1, dtype=np.int8)  # the rejection reasons (InputLog)
        rows = []
        for role, entry in enumerate(self.inputs):
            mine = np.flatnonzero(roles == role)
            rows.append(self._take(entry, role, batch, mine, stamps, known, has_velocity,
                                   q, qd, log_ns, accepted, resolved, header, row_of))
        return self._pair(roles, log_ns, accepted, resolved, header, row_of, rows)

    def _take(self, entry: _RobotInput, role: int, batch: MessageBatch, mine: np.ndarray,
              stamps: np.ndarray, known: np.ndarray, has_velocity: np.ndarray, q: np.ndarray,
              qd: np.ndarray, log_ns: np.ndarray, accepted: np.ndarray, resolved: np.ndarray,
              header: np.ndarray, row_of: np.ndarray) -> np.ndarray:
        """Robot ``role``'s messages ``mine`` (batch indices, in order) through its stream;
        fills ``accepted`` / ``resolved`` / ``header`` / ``row_of`` at those indices and
        returns their rows (one per message of ``mine``, valid where accepted)."""
        stream = entry.stream
        n = stream.n
        total = mine.size
        if total == 0:
            return np.empty((0, stream.size))
        out = None  # the rows: one run's block.rows itself, else filled run by run
        entry.messages += total
        if entry.first_log is None:
            entry.first_log = int(log_ns[mine[0]])
        entry.last_log = int(log_ns[mine[-1]])
        rejected_log: list[int] = []
        rejected_reason: list[int] = []
        known_mine = known[mine]
        position = 0
        while position < total:
            if known_mine[position]:
                # a run of messages with the known name list: one take_block
                unknown = np.flatnonzero(~known_mine[position:])
                stop = position + int(unknown[0]) if unknown.size else total
                run = mine[position:stop]
                run_headers = stamps[run]
                header[run] = run_headers != 0
                run_stamps = stream.stamps.resolve_block(run_headers, log_ns[run])
                block = stream.take_block(run_stamps, entry.identity, q[run, :n], qd[run, :n],
                                          has_velocity[run])
                accepted[run] = block.accepted
                resolved[run] = run_stamps
                if position == 0 and stop == total:
                    out = block.rows
                else:
                    if out is None:
                        out = np.empty((total, stream.size))
                    out[position:stop] = block.rows
                for k, rejection in block.rejections:
                    self._rejected(role, int(run[k]), log_ns, rejection, rejected_log,
                                   rejected_reason)
                position = stop
                continue
            i = int(mine[position])
            key = entry.key
            rejection = self._take_one(entry, batch.message(i), int(log_ns[i]), i, resolved,
                                       header)
            if entry.key is not key and position + 1 < total:
                # a name list learnt: the rest of this robot's messages in the batch are
                # read again by the compiled pass
                rest = mine[position + 1:]
                self._gather_known(batch, rest, role, stamps, known, has_velocity, q, qd)
                known_mine[position + 1:] = known[rest]
            if rejection is None:
                accepted[i] = True
                if out is None:
                    out = np.empty((total, stream.size))
                out[position] = stream.row
            else:
                self._rejected(role, i, log_ns, rejection, rejected_log, rejected_reason)
            position += 1
        row_of[mine] = np.arange(total)
        self.rejections.add(rejected_log, role, rejected_reason)
        return out if out is not None else np.empty((total, stream.size))

    def _rejected(self, role: int, i: int, log_ns: np.ndarray, rejection: Rejection,
                  rejected_log: list[int], rejected_reason: list[int]) -> None:
        """Message ``i`` of robot ``role`` rejected: logged, its status and first detail."""
        reason = str(rejection.reason)
        rejected_log.append(int(log_ns[i]))
        rejected_reason.append(_REASON_INDEX[reason])
        self._status[i] = rejected_reason[-1]
        self.rejections.first_detail.setdefault((ROLES[role], reason), rejection.detail)

    def _gather_known(self, batch: MessageBatch, which: np.ndarray, role: int,
                      stamps: np.ndarray, known: np.ndarray, has_velocity: np.ndarray,
                      q: np.ndarray, qd: np.ndarray) -> None:
        """The compiled pass over messages ``which`` (batch indices) of robot ``role``, its
        results written into the batch's arrays at those indices."""
        ends = np.ascontiguousarray(batch.ends, dtype=np.int64)
        starts = batch.starts()[which]
        entry = self.inputs[role]
        roles = np.full(which.size, role, dtype=np.uint8)
        got = gather_known(np.frombuffer(batch.blob, dtype=np.uint8), starts, ends[which],
                           roles, (entry.key, entry.key), (entry.index, entry.index),
                           q.shape[1])
        for array, values in zip((stamps, known, has_velocity, q, qd), got, strict=True):
            array[which] = values

    def _take_one(self, entry: _RobotInput, data: bytes, log_ns: int, i: int,
                  resolved: np.ndarray, header: np.ndarray) -> Rejection | None:
        """One message outside the compiled pass: read, then ``RobotStream.take``."""
        stream = entry.stream
        try:
            msg, stamp_ns, rejection = read_and_take(stream, entry.reader, data, log_ns)
            if msg is None:  # malformed: counted by the stream
                return rejection
            header[i] = msg.stamp_sec * 1_000_000_000 + msg.stamp_nanosec != 0
            resolved[i] = stamp_ns
            entry.learn_names(msg.name)
            return rejection
        except Exception as exc:  # as the node: never stop on input, count and report it
            self.internal_errors += 1
            rejection = Rejection(INTERNAL_ERROR, f"{type(exc).__name__}: {exc}")  # type: ignore[arg-type]
            stream.counter.reject(INTERNAL_ERROR, rejection.detail)
            return rejection

    def _pair(self, roles: np.ndarray, log_ns: np.ndarray, accepted: np.ndarray,
              resolved: np.ndarray, header: np.ndarray, row_of: np.ndarray,
              rows: list[np.ndarray]) -> PairChunk:
        """The accepted states in arrival order: staleness, then pairing (the node's calls,
        replayed by ``arrival_kernels.replay_arrivals``)."""
        count = roles.shape[0]
        start = self._start_ns
        seconds = (log_ns - start) * 1e-9  # the judge's clock
        pair_index, pair_stamp, pair_payload, wait_index, wait_payload = (
            np.empty(count, dtype=np.int64) for _ in range(5))
        stale_robot = np.empty(count + len(ROLES), dtype=np.int64)
        stale_log = np.empty(count + len(ROLES), dtype=np.int64)
        counts = np.zeros(3, dtype=np.int64)
        replay_arrivals(roles, accepted, resolved, header, log_ns, seconds, self._clock,
                        self.check_period_s * 1e9, *self.staleness.state_arrays,
                        *self.pairing.state_arrays, self._turned, pair_index, pair_stamp,
                        pair_payload, wait_index, wait_payload, stale_robot, stale_log, counts)
        n_pairs, n_waits, n_stale = counts.tolist()
        for robot, at in zip(stale_robot[:n_stale].tolist(), stale_log[:n_stale].tolist(),
                             strict=True):
            self.stale_events_log_ns.append((ROLES[robot], at))
        self.last_log_ns = int(log_ns[-1])
        if self.input_log is not None:
            self.input_log.add(log_ns, roles, resolved, self._status, pair_index[:n_pairs],
                               pair_payload[:n_pairs], wait_index[:n_waits])
        rings = [entry.ring for entry in self.inputs]
        ring_size = rings[0].shape[0]
        arrival = pair_index[:n_pairs]
        made_by = roles[arrival]
        partner = pair_payload[:n_pairs]
        # per pair: where each row is (>= 0: a row of this batch; < 0: -1 - ring slot). A
        # partner that waited in this batch is read from the batch's rows; one from an
        # earlier batch from its robot's ring, where the states still waiting at the end
        # of each batch keep their rows (the ring's size keeps every slot a pair can name
        # distinct)
        there = -1 - partner % ring_size
        waiting = wait_index[:n_waits]
        waited = roles[waiting]
        for role in range(len(ROLES)):
            mine = waited == role
            if not mine.any():
                continue
            ids = wait_payload[:n_waits][mine]  # consecutive: the robot's states as they waited
            first = int(ids[0])
            batch_rows = row_of[waiting[mine]]
            local = (made_by != role) & (partner >= first)
            there[local] = batch_rows[partner[local] - first]
            still = max(0, ids.size - self.pairing.waiting(role))
            rings[role][ids[still:] % ring_size] = rows[role][batch_rows[still:]]
        tool_made = made_by == 0
        own_stamp, other_stamp = resolved[arrival], pair_stamp[:n_pairs]
        here = row_of[arrival]
        return self._chunk(np.where(tool_made, own_stamp, other_stamp),
                           np.where(tool_made, other_stamp, own_stamp), log_ns[arrival],
                           np.where(tool_made, here, there), np.where(tool_made, there, here),
                           rows, rings)

    def _chunk(self, tool_stamps: np.ndarray, part_stamps: np.ndarray, logs: np.ndarray,
               tool_at: np.ndarray, part_at: np.ndarray, rows: list[np.ndarray],
               rings: list[np.ndarray]) -> PairChunk:
        """The pairs' relative quantities (``Cooperation.combine_batch`` of their rows);
        pairs whose result is not finite are counted and left out."""
        count = tool_stamps.shape[0]
        tool_rows = self._gather(tool_at, rows[0] if rows else None, rings[0] if rings else None,
                                 self.inputs[0].stream.size)
        part_rows = self._gather(part_at, rows[1] if rows else None, rings[1] if rings else None,
                                 self.inputs[1].stream.size)
        # (the evaluator's own batch memory, reused once nothing refers to it)
        out = self.cooperation.batch_memory.take((count, self.cooperation.relative_layout.size))
        with np.errstate(all="ignore"):
            state = self.cooperation.combine_batch(tool_rows, part_rows, out=out)
        finite = np.empty(count, dtype=bool)
        if self._checked_fields_are_the_row:
            finite_rows(out, finite)
        else:
            finite[:] = True
            for name in _CHECKED_FIELDS:
                values = getattr(state, name)
                finite &= np.isfinite(values.reshape(count, math.prod(values.shape[1:]))).all(
                    axis=1)
        stamp = np.maximum(tool_stamps, part_stamps)
        if not finite.all():
            bad = ~finite
            self.non_finite_results += int(bad.sum())
            self.non_finite_stamps_ns.extend(stamp[bad].tolist())
            tool_stamps, part_stamps, logs, stamp = (tool_stamps[finite], part_stamps[finite],
                                                     logs[finite], stamp[finite])
            pick = finite
        else:
            pick = slice(None)
        self.pairs_made += int(stamp.shape[0])
        return PairChunk(
            tool_stamp_ns=tool_stamps,
            part_stamp_ns=part_stamps,
            stamp_ns=stamp,
            log_ns=logs,
            skew_ns=np.abs(tool_stamps - part_stamps),
            pose=state.pose[pick],
            twist=state.twist[pick],
            twist_part=state.twist_part[pick],
            accel=state.accel[pick],
            jacobian=state.jacobian[pick],
        )

    @staticmethod
    def _gather(at: np.ndarray, rows: np.ndarray | None, ring: np.ndarray | None,
                size: int) -> np.ndarray:
        """The rows ``at`` points to (>= 0: ``rows``; < 0: ``ring[-1 - at]``)."""
        where = np.asarray(at, dtype=np.int64)
        out = np.empty((where.shape[0], size))
        if where.shape[0] == 0:
            return out
        here = where >= 0
        if here.all():
            np.take(rows, where, axis=0, out=out)
        else:
            out[here] = rows[where[here]]
            out[~here] = ring[-1 - where[~here]]
        return out

    def finish(self) -> PairChunk:
        """Nothing more to feed: an empty chunk (the node publishes at arrival, so nothing
        waits to be evaluated). States still waiting for a partner count as unpaired."""
        empty = np.zeros(0, dtype=np.int64)
        return self._chunk(empty, empty, empty, empty, empty, [], [])

    # -- results --------------------------------------------------------------------------

    def counts(self) -> dict[str, Any]:
        """Per robot: messages, accepted, rejected by reason, unpaired (dropped or still
        waiting at the end), estimated lost, zero stamps, stale events; the node-wide
        counts."""
        robots = {}
        pairing = self.pairing
        for index, entry in enumerate(self.inputs):
            stream = entry.stream
            counter = stream.counter
            robots[ROLES[index]] = {
                "robot": entry.robot.name,
                "joints": list(entry.robot.joint_names),
                "messages": entry.messages,
                "accepted": counter.accepted,
                "rejected": counter.rejected,
                "rejected_by_reason": {r: counter.rejected_by_reason.get(r, 0)
                                       for r in REJECT_REASONS},
                "unpaired": pairing.unpaired[index] + pairing.waiting(index),
                "lost_estimated_from_stamp_gaps": counter.dropped,
                "zero_stamps": stream.stamps.zero_stamps,
                "stale_events": self.staleness.stale_events[index],
                "estimator_resets": stream.estimator.reset_count,
                "log_time": {
                    "first_ns": entry.first_log,
                    "last_ns": entry.last_log if entry.first_log is not None else None,
                    "span_s": (None if entry.first_log is None else
                               (entry.last_log - entry.first_log) * 1e-9),
                },
            }
        return {
            "robots": robots,
            "pairs_made": self.pairs_made,
            "non_finite_results": self.non_finite_results,
            "internal_errors": self.internal_errors,
            "closest_unpaired_skew_ns": pairing.closest_miss_ns,
        }
