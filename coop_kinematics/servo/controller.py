"""``CooperativeServo``: one period of the cooperative servo, ROS-free and deterministic.

The node (:mod:`coop_kinematics.ros.servo_node`) calls :meth:`CooperativeServo.step` once per
``publish_period`` with the latest joint positions of both robots and whether both are live;
tests call it the same way with a simulated clock. Time enters only through the ``now_ns``
arguments (command ages) and the configured period (limits and ramps), so a run is a pure
function of its inputs.

One period (``ServoConfig.period_s = dt``):

1. If either robot's joint states are stale: the target is zero (state ``stale``).
2. Else the relative pose and Jacobian are evaluated at ``q`` (:meth:`relative_state`). Without
   a live command (none received, or the last one's stamp older than ``command_timeout``) the
   target is zero: state ``halting`` while the output is still moving, ``idle`` once it is
   zero.
3. With a live command, the desired twist ``v`` in {S} is the twist command (a tool-frame
   command is rotated into {S} with the current relative orientation, both vectors) or, for a
   pose target, eq. S6 of :mod:`coop_kinematics.servo.law`. ``v`` is solved by weighted damped
   least squares (eqs. S1-S3), and for a redundant pair the null-space pull toward mid-range
   (eqs. S4-S5) is added; then one constrained solve
   (:mod:`coop_kinematics.servo.constrained`, eqs. C1-C4) holds every limit -- the position
   bounds of eq. L1, the velocity and acceleration limits (:mod:`coop_kinematics.servo.limits`)
   and the collision source's dampers -- as constraints, producing the largest feasible
   fraction ``s*`` of the commanded twist along its own direction, with the spare joints of a
   redundant pair used first. Where no constraint is active that is the damped solution itself.
4. Without a live command (or with stale states) the output decelerates to zero within the
   acceleration limits, all joints together, scaled into the position bounds; with live states
   and a damper that this stop would break, the closest motion that keeps every damper.
   Every output is checked finite (a non-finite result is counted in ``non_finite_results``
   and replaced by that stop; nothing non-finite is ever returned).

States, in priority order: ``stale``, then ``halting`` / ``idle`` (no live command), then, with
``s* < 1``: ``collision_halt`` (``s* = 0`` and a damper row active), ``collision_slowing`` (a
damper row active), ``joint_bound`` (a position bound of eq. L1 active); then ``singular`` (the
smallest singular value of ``J D`` is below ``singularity_threshold``: the damping is active),
``limited`` (``s* < 1`` from the velocity or acceleration limits), ``tracking`` (``s* = 1``:
the commanded twist is produced, possibly with constraints active on spare joints).

Halting takes ``ceil(max_i |qd_i| / (a_i dt))`` periods from the output at the moment the
command expired (all joints stop together), i.e. within ``command_timeout`` + the deceleration
time + one period of the command's stamp.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from coop_kinematics.servo.commands import (
    CommandFrame,
    PoseCommand,
    Refusal,
    RefusalReason,
    TwistCommand,
)
from coop_kinematics.servo.constrained import (
    CollisionSource,
    ConstrainedSolution,
    ConstrainedSolver,
    DamperRows,
    SolvePath,
    no_dampers,
    warm_up_solver,
)
from coop_kinematics.servo.law import (
    column_scale,
    mid_range_velocity,
    pose_error,
    solve_relative_velocity,
    twist_between_poses,
)
from coop_kinematics.servo.limits import (
    JointLimitSet,
    MotionBounds,
    acceleration_ramp,
    motion_bounds,
    stop_within,
)
from coop_kinematics.servo.lookahead import LookaheadOutcome, PairDistances, one_period_ahead

__all__ = ["CooperativeServo", "ServoConfig", "ServoState", "ServoStep"]

FloatArray = NDArray[np.float64]

REDUNDANT_ABOVE = 6  # joints beyond the 6 task dimensions make the pair redundant
TASK_SCALE_TOLERANCE = 1e-9  # s* below 1 - this is "slowed"; at most this is "halted"


def _smallest_singular_value(jacobian: FloatArray) -> float:
    """The 6th singular value of a 6 x n Jacobian (0 when n < 6)."""
    if jacobian.shape[1] < 6:
        return 0.0
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])


class ServoState(enum.StrEnum):
    """What the servo did in a period (see the module docstring)."""

    IDLE = "idle"
    TRACKING = "tracking"
    HALTING = "halting"
    SINGULAR = "singular"
    LIMITED = "limited"
    JOINT_BOUND = "joint_bound"
    COLLISION_SLOWING = "collision_slowing"
    COLLISION_HALT = "collision_halt"
    STALE = "stale"


@dataclass(frozen=True)
class ServoConfig:
    """Settings of the law; see :mod:`coop_kinematics.servo.law` for the symbols.

    - ``period_s``: the servo period ``dt`` (s, > 0): each output is held that long;
    - ``command_timeout_s``: a command older than this (s, > 0) no longer counts;
    - ``singularity_threshold``: ``eps`` of eq. S3 (>= 0; 0 = no damping);
    - ``max_damping``: ``lambda_max`` of eq. S3 (>= 0);
    - ``part_motion_share``: ``s`` of eq. S1, in [0, 1];
    - ``nullspace_gain``: ``k_null`` of eq. S4 (1/s, >= 0; used only when n > 6);
    - ``nullspace_speed_share``: ``c`` of eq. S4 (>= 0): the pull is bounded to this share of
      each joint's velocity limit;
    - ``pose_gain``: ``K_p`` of eq. S6 (1/s, >= 0, ``K_p dt <= 1`` so that one period never
      overshoots the target);
    - ``pose_feedforward``: add ``v_ff`` of eq. S6 (the twist between successive targets).
    """

    period_s: float
    command_timeout_s: float = 0.1
    singularity_threshold: float = 0.1
    max_damping: float = 0.1
    part_motion_share: float = 0.5
    nullspace_gain: float = 1.0
    nullspace_speed_share: float = 0.1
    pose_gain: float = 10.0
    pose_feedforward: bool = True

    def __post_init__(self) -> None:
        checks = {
            "period_s": self.period_s > 0.0,
            "command_timeout_s": self.command_timeout_s > 0.0,
            "singularity_threshold": self.singularity_threshold >= 0.0,
            "max_damping": self.max_damping >= 0.0,
            "part_motion_share": 0.0 <= self.part_motion_share <= 1.0,
            "nullspace_gain": self.nullspace_gain >= 0.0,
            "nullspace_speed_share": self.nullspace_speed_share >= 0.0,
            "pose_gain": 0.0 <= self.pose_gain * self.period_s <= 1.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                extra = (f" (pose_gain x period_s = {self.pose_gain * self.period_s:g} must be "
                         "in [0, 1])" if name == "pose_gain" else "")
                raise ValueError(f"{name} = {value!r} is out of range{extra}")


@dataclass(frozen=True, slots=True)
class ServoStep:
    """The result of one period.

    ``qd`` (n,) joint velocities, tool joints first (``qd_tool`` / ``qd_part``); ``q`` the
    positions they were computed at. ``sigma_min``: smallest singular value of the relative
    Jacobian ``J`` (NaN when not evaluated: stale states); ``sigma_min_weighted``: of ``J D``
    (what the damping schedule uses; equal to ``sigma_min`` at ``part_motion_share`` 0.5);
    ``damping``: ``max lambda_i``; ``task_scale``: ``s*`` of eq. C3, the fraction of the
    commanded (damped) twist produced (0 when the task was dropped for a stop; NaN without a
    live command); ``active_constraints``: bound sides and damper rows active at ``qd``;
    ``min_distance`` / ``closest_pair``: from the collision source (inf / None without one
    or without live states); ``path``: the branch of the solve
    (:class:`coop_kinematics.servo.constrained.SolvePath`; None when not solved: stale
    states, or no live command and no damper); ``command_age_s``: age of the command in use
    (None without one); ``twist``: the desired twist ``v`` in {S} (None without a live
    command).
    """

    qd: FloatArray
    q: FloatArray
    n_tool: int
    state: ServoState
    sigma_min: float = math.nan
    sigma_min_weighted: float = math.nan
    damping: float = 0.0
    task_scale: float = math.nan
    active_constraints: int = 0
    min_distance: float = math.inf
    closest_pair: tuple[str, str] | None = None
    path: SolvePath | None = None
    command_age_s: float | None = None
    twist: FloatArray | None = field(default=None)

    @property
    def qd_tool(self) -> FloatArray:
        """The tool robot's joint velocities."""
        return self.qd[: self.n_tool]

    @property
    def qd_part(self) -> FloatArray:
        """The part robot's joint velocities."""
        return self.qd[self.n_tool:]


class CooperativeServo:
    """The servo loop's state: last output, command in use (see the module docstring).

    ``cooperation``: a :class:`coop_kinematics.Cooperation` of the tool and part robots;
    ``limits``: a :class:`JointLimitSet` of all ``n_tool + n_part`` joints (tool first);
    ``config``: :class:`ServoConfig`; ``collision``: a
    :class:`coop_kinematics.servo.constrained.CollisionSource` or None (no dampers). Its
    damper must keep the distance at ``d_s`` or more one period ahead:
    ``xi dt <= d_i - d_s`` (a ``ValueError`` otherwise).

    The constructor calls :meth:`warm_up`: every kernel and every branch of the solve has
    run once before the first period. Counters: ``non_finite_results``, ``solver_failures``
    (a solver failed: decelerating stop), ``infeasible_periods`` (no task scale in [0, 1]
    was feasible: branch 4 of :mod:`coop_kinematics.servo.constrained`),
    ``acceleration_overrides`` (the acceleration limit yielded to a position bound or a
    damper).
    """

    def __init__(self, cooperation: Any, limits: JointLimitSet, config: ServoConfig,
                 collision: CollisionSource | None = None) -> None:
        self.cooperation = cooperation
        self.n_tool = int(cooperation.n_tool)
        self.n_part = int(cooperation.n_part)
        self.n_joints = self.n_tool + self.n_part
        if limits.n_joints != self.n_joints:
            raise ValueError(f"limits for {limits.n_joints} joints, the pair has {self.n_joints}")
        if collision is not None:
            check_damper(collision, config.period_s)
        self.limits = limits
        self.config = config
        self.collision = collision
        self.scale = column_scale(config.part_motion_share, self.n_tool, self.n_part)
        self.unscaled = bool(np.all(self.scale == 1.0))
        self.redundant = self.n_joints > REDUNDANT_ABOVE
        share = config.nullspace_speed_share  # eq. S4's bound on the pull, per joint
        self.pull_bound = share * np.where(np.isfinite(limits.velocity), limits.velocity,
                                           math.inf if share > 0.0 else 0.0)
        self.previous = np.zeros(self.n_joints)
        self.command: TwistCommand | PoseCommand | None = None
        self.feedforward = np.zeros(6)
        self.non_finite_results = 0
        self.solver_failures = 0
        self.infeasible_periods = 0
        self.acceleration_overrides = 0
        self.lookahead_corrections = 0
        self.lookahead_holds = 0
        self.solver = ConstrainedSolver(self.n_joints)
        self._no_dampers = no_dampers(self.n_joints)
        self._row: FloatArray | None = None
        self.warm_up()

    # -- commands ----------------------------------------------------------------------

    def accept(self, command: TwistCommand | PoseCommand, now_ns: int) -> Refusal | None:
        """Take ``command`` as the one in use (the last command wins), or refuse it.

        A zero stamp is replaced by ``now_ns`` ("now"). Refused: ``expired`` (older than
        ``command_timeout`` already) and ``future_stamp`` (more than ``command_timeout``
        ahead of ``now_ns``). For a pose target following another pose target by ``0 < dt <=
        command_timeout``, the feedforward twist is the twist between the two (eq. S6).
        """
        stamp = now_ns if command.stamp_ns == 0 else command.stamp_ns
        timeout_ns = self.config.command_timeout_s * 1e9
        age_ns = now_ns - stamp
        if age_ns > timeout_ns:
            return Refusal(RefusalReason.EXPIRED,
                           f"stamp {age_ns * 1e-9:.6f} s old at arrival (command_timeout "
                           f"{self.config.command_timeout_s:g} s)")
        if -age_ns > timeout_ns:
            return Refusal(RefusalReason.FUTURE_STAMP,
                           f"stamp {-age_ns * 1e-9:.6f} s ahead of the clock")
        if stamp != command.stamp_ns:
            command = replace(command, stamp_ns=stamp)
        self.feedforward = np.zeros(6)
        previous = self.command
        if (isinstance(command, PoseCommand) and isinstance(previous, PoseCommand)
                and self.config.pose_feedforward):
            dt_ns = command.stamp_ns - previous.stamp_ns
            if 0 < dt_ns <= timeout_ns:
                self.feedforward = twist_between_poses(previous.pose, command.pose, dt_ns * 1e-9)
        self.command = command
        return None

    def command_age_s(self, now_ns: int) -> float | None:
        """Seconds since the stamp of the command in use (None without one)."""
        if self.command is None:
            return None
        return (now_ns - self.command.stamp_ns) * 1e-9

    # -- kinematics --------------------------------------------------------------------

    def relative_state(self, q_tool: FloatArray, q_part: FloatArray
                       ) -> tuple[FloatArray, FloatArray]:
        """(pose 4x4 of {T} in {S}, relative Jacobian 6 x n) at the given positions.

        The one call into the relative kinematics: ``Cooperation.evaluate_into``, both tips'
        evaluators then the relative kernel into one preallocated row (nothing allocated on
        the compiled path).
        """
        if self._row is None:
            coop = self.cooperation
            self._row = coop.new_relative_row()
            layout = coop.relative_layout
            self._pose_index = layout.indices("pose")
            self._jacobian_index = layout.indices("jacobian")
            self._zeros = (np.zeros(self.n_tool), np.zeros(self.n_part))
        zt, zp = self._zeros
        self.cooperation.evaluate_into(np.ascontiguousarray(q_tool, dtype=float), zt, zt,
                                       np.ascontiguousarray(q_part, dtype=float), zp, zp,
                                       self._row)
        return self._row[self._pose_index], self._row[self._jacobian_index]

    def desired_twist(self, pose: FloatArray) -> FloatArray:
        """``v`` in {S} for the command in use at the relative pose ``pose``."""
        command = self.command
        if isinstance(command, TwistCommand):
            if command.frame is CommandFrame.TOOL:
                rotation = pose[:3, :3]
                v = np.empty(6)
                v[:3] = rotation @ command.values[:3]
                v[3:] = rotation @ command.values[3:]
                return v
            return command.values.copy()
        assert isinstance(command, PoseCommand)
        v = self.config.pose_gain * pose_error(pose, command.pose)  # eq. S6
        return v + self.feedforward  # eq. S6

    # -- one period ---------------------------------------------------------------------

    def step(self, now_ns: int, q_tool: ArrayLike, q_part: ArrayLike,
             states_live: bool) -> ServoStep:
        """One period (see the module docstring); ``q_*`` are the latest positions."""
        cfg = self.config
        dt = cfg.period_s
        q = np.concatenate((np.asarray(q_tool, dtype=float).reshape(-1),
                            np.asarray(q_part, dtype=float).reshape(-1)))
        bounds = motion_bounds(q, self.previous, self.limits, dt)
        overridden = bounds.acceleration_yielded > 0
        stop, _ = acceleration_ramp(self.previous, np.zeros(self.n_joints),
                                    self.limits.acceleration, dt)
        info: dict[str, Any] = {}
        age = self.command_age_s(now_ns)
        solution = None
        state = ServoState.STALE
        if states_live:
            state = ServoState.IDLE
            pose, jacobian = self.relative_state(q[: self.n_tool], q[self.n_tool:])
            dampers = self._dampers(q)
            if dampers is None or not (np.isfinite(pose).all() and np.isfinite(jacobian).all()):
                self.non_finite_results += 1
                dampers = self._no_dampers
            else:
                info.update(min_distance=float(dampers.min_distance),
                            closest_pair=dampers.closest_pair)
                if age is not None and age <= cfg.command_timeout_s:
                    solution, state = self._track(q, pose, jacobian, bounds, dampers, stop,
                                                  info)
                if "sigma_min" not in info:
                    info["sigma_min"] = _smallest_singular_value(jacobian)
            if solution is None:
                solution = self._halt(q, stop, bounds, dampers)
        out = stop_within(stop, bounds) if solution is None else solution.qd
        if not np.isfinite(out).all():
            self.non_finite_results += 1
            out, solution = stop_within(stop, bounds), None
            state = ServoState.HALTING if states_live else ServoState.STALE
        if solution is not None:
            self.solver_failures += solution.solver_failed
            overridden |= solution.path is SolvePath.ACCELERATION_OVERRIDE
        self.acceleration_overrides += overridden  # periods
        if state in (ServoState.IDLE, ServoState.HALTING):
            state = ServoState.IDLE if not out.any() else ServoState.HALTING
        self.previous = out
        sigma_min = info.get("sigma_min", math.nan)
        return ServoStep(
            qd=out.copy(), q=q, n_tool=self.n_tool, state=state, sigma_min=sigma_min,
            sigma_min_weighted=info.get("sigma_min_weighted", sigma_min),
            damping=info.get("damping", 0.0), task_scale=info.get("task_scale", math.nan),
            active_constraints=solution.active_constraints if solution is not None else 0,
            min_distance=info.get("min_distance", math.inf),
            closest_pair=info.get("closest_pair"),
            path=solution.path if solution is not None else None,
            command_age_s=age, twist=info.get("twist"),
        )

    def _dampers(self, q: FloatArray) -> DamperRows | None:
        """The collision source's rows at ``q`` (no rows without a source; None if they are
        not finite or not of the right shape)."""
        if self.collision is None:
            return self._no_dampers
        rows = self.collision.damper_rows(q[: self.n_tool], q[self.n_tool:])
        a, b = _rows(rows)
        if (a.ndim != 2 or a.shape[1] != self.n_joints or b.shape != (a.shape[0],)
                or not (np.isfinite(a).all() and np.isfinite(b).all())):
            return None
        return rows

    def _halt(self, q: FloatArray, stop: FloatArray, bounds: MotionBounds,
              dampers: DamperRows) -> ConstrainedSolution | None:
        """No live command: the decelerating stop, made safe if a damper forbids it."""
        if np.size(dampers.b) == 0:
            return None
        a, b = _rows(dampers)
        return self._ahead(q, self.solver.safe_stop(stop, bounds, a, b), dampers, a, b,
                           lambda tightened: self.solver.safe_stop(stop, bounds, a, tightened))

    def _track(self, q: FloatArray, pose: FloatArray, jacobian: FloatArray,
               bounds: MotionBounds, dampers: DamperRows, stop: FloatArray,
               info: dict[str, Any]) -> tuple[ConstrainedSolution | None, ServoState]:
        """The solve and state for a live command (step 3 of the module docstring)."""
        cfg = self.config
        v = self.desired_twist(pose)
        secondary = None
        if self.redundant and cfg.nullspace_gain > 0.0:
            secondary = mid_range_velocity(q, self.limits.lower, self.limits.upper,
                                           cfg.nullspace_gain, self.pull_bound)
        solution = solve_relative_velocity(jacobian, v, self.scale, cfg.singularity_threshold,
                                           cfg.max_damping, secondary)
        info.update(sigma_min_weighted=solution.sigma_min, damping=solution.damping, twist=v)
        if self.unscaled:  # J D = J: its singular values are J's
            info["sigma_min"] = solution.sigma_min
        if not (np.isfinite(solution.qd).all() and np.isfinite(solution.qd_null).all()
                and np.isfinite(solution.null_basis).all()):
            self.non_finite_results += 1
            return None, ServoState.HALTING
        a, b = _rows(dampers)
        qd_direct = solution.qd + solution.qd_null

        def resolve(rows_b: FloatArray) -> ConstrainedSolution:
            return self.solver.solve(solution.qd, qd_direct, solution.null_basis, secondary,
                                     bounds, a, rows_b, stop)

        result = self._ahead(q, resolve(b), dampers, a, b, resolve)
        self.infeasible_periods += result.path in (SolvePath.SAFE_STOP,
                                                   SolvePath.ACCELERATION_OVERRIDE,
                                                   SolvePath.STOP)
        s = result.task_scale
        info["task_scale"] = s
        return result, tracking_state(result, solution.sigma_min < cfg.singularity_threshold)

    def _ahead(self, q: FloatArray, solution: ConstrainedSolution, dampers: DamperRows,
               a: FloatArray, b: FloatArray, resolve) -> ConstrainedSolution:
        """The solution checked one period ahead by the collision source's own distances
        (:mod:`coop_kinematics.servo.lookahead`, eqs. D3-D4), when it can measure them."""
        source = self.collision
        if b.size == 0 or not isinstance(source, PairDistances):
            return solution
        margin_ratio = (source.influence_distance - source.safety_distance) / source.gain
        checked, outcome = one_period_ahead(
            solution, resolve, source, q, self.previous, self.n_tool, self.config.period_s, a, b,
            np.asarray(dampers.distance, dtype=float), dampers.pairs, margin_ratio)
        self.lookahead_corrections += outcome is LookaheadOutcome.CORRECTED
        self.lookahead_holds += outcome is LookaheadOutcome.HELD
        return checked

    # -- warm-up -----------------------------------------------------------------------

    def warm_up(self) -> None:
        """Run every kernel and every branch of the solve once (the state is kept).

        Called by the constructor. A velocity controller holds its last command, so a branch
        first taken mid-run must not stall a period: numba compiles (or loads) each kernel at
        its first call, and DAQP allocates at its first solve. Each branch of
        :meth:`ConstrainedSolver.solve` is driven here by problems built for it, on the
        pair's own sizes; then two periods of :meth:`step` (a twist and a pose target)
        run at mid-range positions.
        """
        saved = (self.previous.copy(), self.command, self.feedforward.copy(),
                 self.non_finite_results, self.solver_failures, self.infeasible_periods,
                 self.acceleration_overrides, self.lookahead_corrections, self.lookahead_holds)
        warm_up_solver(self.solver)
        q = mid_range(self.limits)
        now = 1
        self.accept(TwistCommand(now, CommandFrame.TOOL, np.full(6, 1e-3)), now)
        self.step(now, q[: self.n_tool], q[self.n_tool:], True)
        pose, _ = self.relative_state(q[: self.n_tool], q[self.n_tool:])
        self.accept(PoseCommand(now, pose.copy()), now)
        self.accept(PoseCommand(now + 1000, pose.copy()), now + 1000)
        self.step(now + 1000, q[: self.n_tool], q[self.n_tool:], True)
        self.step(now + 1000, q[: self.n_tool], q[self.n_tool:], False)
        (previous, self.command, self.feedforward, self.non_finite_results,
         self.solver_failures, self.infeasible_periods, self.acceleration_overrides,
         self.lookahead_corrections, self.lookahead_holds) = saved
        self.previous = previous


def _rows(dampers: DamperRows) -> tuple[FloatArray, FloatArray]:
    """``A`` and ``b`` as C-contiguous float64 (one compiled signature for every source)."""
    return (np.ascontiguousarray(dampers.A, dtype=np.float64),
            np.ascontiguousarray(dampers.b, dtype=np.float64))


def tracking_state(result: ConstrainedSolution, singular: bool) -> ServoState:
    """The state of a tracking period (module docstring): what holds ``s*`` below 1."""
    s = result.task_scale
    if s < 1.0 - TASK_SCALE_TOLERANCE:
        if result.damper_active:
            return (ServoState.COLLISION_HALT if s <= TASK_SCALE_TOLERANCE
                    else ServoState.COLLISION_SLOWING)
        if result.position_bound_active:
            return ServoState.JOINT_BOUND
    if singular:
        return ServoState.SINGULAR
    if s < 1.0 - TASK_SCALE_TOLERANCE:
        return ServoState.LIMITED
    return ServoState.TRACKING


def mid_range(limits: JointLimitSet) -> FloatArray:
    """The middle of each joint's range (0 where a limit is infinite)."""
    mid = 0.5 * (limits.lower + limits.upper)
    return np.where(np.isfinite(mid), mid, 0.0)


def check_damper(collision: CollisionSource, period_s: float) -> None:
    """``xi dt <= d_i - d_s``: one period of the damper never passes ``d_s`` (ValueError)."""
    d_i, d_s, gain = (float(getattr(collision, name)) for name in
                      ("influence_distance", "safety_distance", "gain"))
    if not (0.0 <= d_s < d_i and gain > 0.0 and math.isfinite(d_i) and math.isfinite(gain)):
        raise ValueError(f"collision damper: need 0 <= safety_distance ({d_s:g}) < "
                         f"influence_distance ({d_i:g}) and gain ({gain:g}) > 0")
    if gain * period_s > d_i - d_s:
        raise ValueError(f"collision damper: gain x period ({gain:g} m/s x {period_s:g} s = "
                         f"{gain * period_s:g} m) exceeds influence_distance - "
                         f"safety_distance ({d_i - d_s:g} m): one period could pass d_s")
