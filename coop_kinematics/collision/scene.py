"""The cell's distance queries and velocity-damper rows (issue 20, part 2; docs/collision.md).

:class:`CollisionScene` is built once, at start: every coal geometry, transform, distance
functor and buffer is made in its constructor; a query builds nothing. One query
(:meth:`CollisionScene.damper_rows`):

1. each frame that carries a body is evaluated once, by its generated evaluator (pose and
   base-frame Jacobian, linear rows first), placed in the world by its robot's base pose, and
   every moving shape placed on its frame (one compiled loop);
2. broadphase: per body a bounding sphere, then a bounding capsule; a pair whose spheres or
   capsules are ``influence_distance`` or more apart (for a half-space: their height above
   it) is skipped, since its distance is at least that (one compiled loop; numpy without
   numba);
3. narrow phase: coal's distance between the two shapes (signed: negative when they
   overlap); for a pair closer than ``influence_distance`` its witness points p_a, p_b and
   normal, into one buffer;
4. a row per such pair (eq. D2), from the witness points' point Jacobians (eq. D1): one
   compiled loop over them all.

Every loop compiles (or loads) in the constructor, never in a query (issue 20).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import coal
import numpy as np

from coop_kinematics.collision.geometry import (
    bounding_capsule,
    bounding_sphere,
    coal_geometry,
    near_pairs_compiled,
    place_bodies_compiled,
    segment_distances,
)
from coop_kinematics.collision.jacobian import damper_rows_into
from coop_kinematics.collision.pairs import OBSTACLE, PART, TOOL, SceneBody, checked_pairs
from coop_kinematics.model.collision import (
    WORLD,
    CollisionBody,
    HalfSpace,
    renamed,
    rigid_inverse,
)
from coop_kinematics.robot import Robot

TOOL_PREFIX, PART_PREFIX = "tool/", "part/"
GJK_TOLERANCE = 1e-10
_LARGEST_DISTANCE = 1e100  # coal's failed queries return -DBL_MAX


class CollisionQueryError(RuntimeError):
    """coal could not compute the distance of a pair (its GJK / EPA did not converge, with
    the scene's tolerances and with coal's defaults): the pair's distance is unknown."""


@dataclass(frozen=True, eq=False)
class DamperRows:
    """The velocity dampers of one query: ``A @ qd >= b`` with qd = concat(qd_tool, qd_part).

    Attributes:
        A: (m, n_tool + n_part), b: (m,): one row per checked pair closer than the influence
            distance (eq. D2).
        distance: (m,) those pairs' signed distances (m; negative = overlapping).
        pairs: (m,) their body names (a, b); the row's normal points from b to a.
        min_distance: the smallest distance of a checked pair when it is below the influence
            distance (then it is the distance of the closest pair of the whole cell), else inf.
        closest_pair: that pair's names, or None.
    """

    A: np.ndarray
    b: np.ndarray
    distance: np.ndarray
    pairs: tuple[tuple[str, str], ...]
    min_distance: float
    closest_pair: tuple[str, str] | None



def _pose(value: object, what: str) -> np.ndarray:
    pose = np.array(value, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"{what} must be a finite (4, 4) pose")
    rotation = pose[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-9 or abs(
            np.linalg.det(rotation) - 1.0) > 1e-9:
        raise ValueError(f"{what} is not a rigid transform")
    return pose


class _RobotFrames:
    """One robot's frames that carry bodies, evaluated once per query into one buffer whose
    pose and Jacobian parts are seen through views (base frame; Jacobians linear first)."""

    def __init__(self, robot: Robot, base: np.ndarray, frames: Sequence[int],
                 columns: slice) -> None:
        self.base = base
        self.base_inverse = rigid_inverse(base)
        self.frames = tuple(frames)  # paper numbers 1..n+1
        self.columns = columns
        self.n = robot.n_joints
        self.evaluators = [robot.evaluator(frame) for frame in self.frames]
        size = self.evaluators[0].new_row().size if self.frames else 16 + 6 * self.n
        self.rows = np.zeros((len(self.frames), size))
        self.zeros = np.zeros(self.n)
        layouts = {(ev.layout["pose"][0], ev.layout["jacobian"][0]) for ev in self.evaluators}
        if len(layouts) > 1:
            raise ValueError(f"robot {robot.name!r}: its frames' evaluators disagree on the "
                             "row layout")
        pose_at, jacobian_at = layouts.pop() if layouts else (0, 16)
        # views into the rows (the pose and Jacobian parts are contiguous in a row)
        self.poses = self.rows[:, pose_at:pose_at + 16].reshape(-1, 4, 4)
        self.jacobians = self.rows[:, jacobian_at:jacobian_at + 6 * self.n].reshape(
            -1, 6, self.n)

    def evaluate(self, q: np.ndarray, world_poses: np.ndarray) -> None:
        """Evaluate every frame at q; write their world poses into ``world_poses`` (F, 4, 4)."""
        for k, ev in enumerate(self.evaluators):
            ev.evaluate_into(q, self.zeros, self.zeros, self.rows[k])
        np.matmul(self.base, self.poses, out=world_poses)


class CollisionScene:
    """The bodies of a cell of two robots and their obstacles, and the queries on them.

    Args:
        tool_robot, part_robot: the robots (:class:`coop_kinematics.Robot`).
        tool_base, part_base: (4, 4) the robots' base poses in the world.
        tool_bodies, part_bodies: the robots' bodies (links, and the tool / workpiece on
            frame n + 1); named in the scene with the prefix ``tool/`` / ``part/``.
        obstacles: world bodies (frame -1); their names as given.
        disabled_pairs: pairs of scene names (bodies or links) never checked.
        influence_distance: d_i (m): pairs closer than this get a damper row.
        safety_distance: d_s (m), 0 <= d_s < d_i: the distance the dampers keep.
        gain: xi (m/s), > 0: the approach speed the damper allows at d_i.
        tool_workpiece_margin: None leaves the tool / workpiece pairs out; a number checks
            them with d_s = margin and d_i = margin + (d_i - d_s).

    Raises ValueError for a bad argument (names, poses, distances), naming it.
    """

    def __init__(self, tool_robot: Robot, part_robot: Robot, tool_base: np.ndarray,
                 part_base: np.ndarray, tool_bodies: Iterable[CollisionBody],
                 part_bodies: Iterable[CollisionBody],
                 obstacles: Iterable[CollisionBody] = (),
                 disabled_pairs: Iterable[frozenset[str]] = (),
                 influence_distance: float = 0.05, safety_distance: float = 0.01,
                 gain: float = 0.5, tool_workpiece_margin: float | None = None) -> None:
        d_i, d_s, xi = float(influence_distance), float(safety_distance), float(gain)
        if not (math.isfinite(d_i) and math.isfinite(d_s) and 0.0 <= d_s < d_i):
            raise ValueError(f"need 0 <= safety_distance < influence_distance, got "
                             f"{safety_distance!r} and {influence_distance!r}")
        if not (math.isfinite(xi) and xi > 0.0):
            raise ValueError(f"gain must be a finite number > 0 (m/s), got {gain!r}")
        if tool_workpiece_margin is not None and not (
                math.isfinite(float(tool_workpiece_margin)) and tool_workpiece_margin >= 0.0):
            raise ValueError(f"tool_workpiece_margin must be None or a number >= 0, got "
                             f"{tool_workpiece_margin!r}")
        self.influence_distance, self.safety_distance, self.gain = d_i, d_s, xi
        self.robots = (tool_robot, part_robot)
        n_tool, n_part = tool_robot.n_joints, part_robot.n_joints
        self.n_columns = n_tool + n_part

        entries = [SceneBody(renamed(body, TOOL_PREFIX), TOOL, n_tool) for body in tool_bodies]
        entries += [SceneBody(renamed(body, PART_PREFIX), PART, n_part) for body in part_bodies]
        entries += [SceneBody(body, OBSTACLE, 0) for body in obstacles]
        names = [entry.body.name for entry in entries]
        duplicates = sorted({name for name in names if names.count(name) > 1})
        if duplicates:
            raise ValueError(f"body name {duplicates[0]!r} is used more than once")
        for entry in entries:
            limit = entry.n_joints + 1 if entry.side != OBSTACLE else WORLD
            frame = entry.body.frame
            if entry.side == OBSTACLE and frame != WORLD:
                raise ValueError(f"obstacle {entry.body.name!r} must be on the world frame (-1)")
            if entry.side != OBSTACLE and not 0 <= frame <= limit:
                raise ValueError(f"body {entry.body.name!r}: frame {frame} is not one of the "
                                 f"robot's frames 0..{limit}")
        self.bodies = tuple(entries)
        self.names = tuple(names)

        # frames: one table over both robots; rows 0 (world), 1 (tool base), 2 (part base)
        bases = (_pose(tool_base, "tool_base"), _pose(part_base, "part_base"))
        columns = (slice(0, n_tool), slice(n_tool, n_tool + n_part))
        self._robot_frames: list[_RobotFrames] = []
        self._frame_table_start: list[int] = []
        static = [np.eye(4), bases[0], bases[1]]
        start = len(static)
        for side, robot in ((TOOL, tool_robot), (PART, part_robot)):
            frames = sorted({e.body.frame for e in entries if e.side == side and e.body.frame})
            self._robot_frames.append(_RobotFrames(robot, bases[side], frames, columns[side]))
            self._frame_table_start.append(start)
            start += len(frames)
        self._frame_poses = np.zeros((start, 4, 4))
        self._frame_poses[:3] = static
        # per frame row: which robot (-1: static) and which of its frames
        self._frame_robot = np.full(start, -1)
        self._frame_local = np.zeros(start, dtype=int)
        body_frame_row = np.zeros(len(entries), dtype=int)
        for k, entry in enumerate(entries):
            frame = entry.body.frame
            if entry.side == OBSTACLE:
                body_frame_row[k] = 0
            elif frame == 0:
                body_frame_row[k] = 1 + entry.side
            else:
                local = self._robot_frames[entry.side].frames.index(frame)
                row = self._frame_table_start[entry.side] + local
                body_frame_row[k] = row
                self._frame_robot[row] = entry.side
                self._frame_local[row] = local
        self._body_frame_row = body_frame_row
        self._origins = np.array([entry.body.origin for entry in entries]).reshape(-1, 4, 4)

        # broadphase data: bounding spheres (centre in the body's frame, radius)
        is_halfspace = [isinstance(e.body.shape, HalfSpace) for e in entries]
        spheres = [(np.zeros(3), 0.0) if flat else bounding_sphere(e.body.shape)
                   for e, flat in zip(entries, is_halfspace, strict=True)]
        self._centres_local = np.array([centre for centre, _ in spheres]).reshape(-1, 3)
        radii = np.array([radius for _, radius in spheres])
        capsules = [(np.zeros(3), np.zeros(3), 0.0) if flat else bounding_capsule(e.body.shape)
                    for e, flat in zip(entries, is_halfspace, strict=True)]
        self._capsule_ends = np.array([[p0, p1] for p0, p1, _ in capsules]).reshape(-1, 2, 3)
        capsule_radii = np.array([radius for _, _, radius in capsules])

        # the pairs, each with its coal functor and its d_s, d_i
        self._geometries = [coal_geometry(e.body.shape) for e in entries]
        pairs = checked_pairs(entries, disabled_pairs, tool_workpiece_margin is not None)
        self.pairs = tuple((names[i], names[j]) for i, j in pairs)
        self._pair_index = {pair: k for k, pair in enumerate(self.pairs)}
        self._pair_a = np.array([i for i, _ in pairs], dtype=int)
        self._pair_b = np.array([j for _, j in pairs], dtype=int)
        self._functors = [coal.ComputeDistance(self._geometries[i], self._geometries[j])
                          for i, j in pairs]
        tip_pair = np.array([entries[i].is_tip and entries[j].is_tip and entries[i].side !=
                             entries[j].side for i, j in pairs], dtype=bool)
        margin = 0.0 if tool_workpiece_margin is None else float(tool_workpiece_margin)
        self._safety = np.where(tip_pair, margin, d_s)
        self._influence = np.where(tip_pair, margin + (d_i - d_s), d_i)
        halfspace_pair = np.array([is_halfspace[j] for j in self._pair_b], dtype=bool)
        self._is_halfspace_pair = halfspace_pair
        self._halfspace_pairs = np.flatnonzero(halfspace_pair)
        self._hs_normal = np.array([entries[self._pair_b[k]].body.shape.normal
                                    for k in self._halfspace_pairs]).reshape(-1, 3)
        hs_offset = np.zeros(len(pairs))
        hs_offset[self._halfspace_pairs] = [entries[self._pair_b[k]].body.shape.offset
                                            for k in self._halfspace_pairs]
        # a pair goes to the narrow phase when gap < d_i + r_a + r_b (+ offset): the sphere
        # gap (or height above the half-space) is then below d_i
        self._broadphase_limit = (self._influence + radii[self._pair_a] + radii[self._pair_b]
                                  + hs_offset) if pairs else np.zeros(0)
        self._capsule_limit = (self._influence + capsule_radii[self._pair_a]
                               + capsule_radii[self._pair_b] + hs_offset) if pairs else np.zeros(0)
        self._halfspace_normal = np.zeros((len(pairs), 3))
        self._halfspace_normal[self._halfspace_pairs] = self._hs_normal
        self._near = np.zeros(len(pairs), dtype=np.int64)
        self._world_points = np.zeros((len(entries), 3, 3))  # sphere centre, capsule ends

        self._transforms = [coal.Transform3s() for _ in entries]
        self._moving = np.array([e.moves for e in entries], dtype=bool)
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        # coal's default GJK / EPA tolerance (1e-6) leaves the witness points of curved
        # shapes (cylinder rims) 1e-4 m off, and the rows' normals 1e-2 with them; 1e-10
        # costs about 30 % more per narrow-phase query and gives the rows to 1e-4
        # (test_collision_scene)
        self._request.gjk_tolerance = GJK_TOLERANCE
        # EPA (the depth of overlapping shapes) can fail to converge below its default 1e-6
        # and then returns -DBL_MAX: it keeps coal's default; a failed query is retried with
        # coal's default request (_distance)
        self._default_request = coal.DistanceRequest()
        self._default_request.enable_signed_distance = True
        self._result = coal.DistanceResult()
        # world poses of the shapes as rotations and translations (contiguous, for coal)
        self._rotations = np.zeros((len(entries), 3, 3))
        self._translations = np.zeros((len(entries), 3))
        self._origin_rotations = np.ascontiguousarray(self._origins[:, :3, :3])
        self._origin_translations = np.ascontiguousarray(self._origins[:, :3, 3])
        self._moving_bodies = np.flatnonzero(self._moving)
        self._moving_rows = self._body_frame_row[self._moving_bodies]
        # per body: its coal transform holds this query's pose (Python lists: read per pair)
        self._placed = [False] * len(entries)
        self._place_bodies(np.flatnonzero(~self._moving))  # static: placed once, here
        for body in np.flatnonzero(~self._moving).tolist():
            self._set_transform(body)
        self._placed_at_start = list(self._placed)
        self._pair_bodies = list(zip(self._pair_a.tolist(), self._pair_b.tolist(), strict=True))
        self._influence_values = self._influence.tolist()
        # the query's buffers: per kept pair its witness points and normal, pair index,
        # distance and row
        self._witness = np.zeros((len(pairs), 3, 3))
        self._row_pairs = np.zeros(len(pairs), dtype=np.int64)
        self._distances = np.zeros(len(pairs))
        self._rates = np.zeros((len(pairs), self.n_columns))
        self._bounds = np.zeros(len(pairs))
        self._base_inverses = np.array([frames.base_inverse for frames in self._robot_frames])
        # compile (or load) the kernels now, not in the first period
        self._broadphase()
        self._rows_into(0)

    # -- the queries ------------------------------------------------------------------

    def damper_rows(self, q_tool: np.ndarray, q_part: np.ndarray) -> DamperRows:
        """The velocity dampers at (q_tool, q_part): one row per checked pair closer than its
        influence distance (eq. D2). Raises ValueError for a q of the wrong size or not
        finite, CollisionQueryError when coal fails on a pair (no rows are then known)."""
        self._update(q_tool, q_part)
        count = 0
        for k in self._broadphase().tolist():
            d = self._measure(k)
            if d < self._influence_values[k]:
                self._witness_into(count, k)
                self._distances[count] = d
                count += 1
        self._check_witnesses(count)
        closest = self._rows_into(count)  # eq. D2 (eq. D1's point Jacobians)
        names = tuple(self.pairs[k] for k in self._row_pairs[:count].tolist())
        return DamperRows(
            A=self._rates[:count].copy(),
            b=self._bounds[:count].copy(),
            distance=self._distances[:count].copy(),
            pairs=names,
            min_distance=float(self._distances[closest]) if count else math.inf,
            closest_pair=names[closest] if count else None,
        )

    def distances(self, q_tool: np.ndarray, q_part: np.ndarray) -> dict[tuple[str, str], float]:
        """The signed distance of every checked pair at (q_tool, q_part) (no broadphase)."""
        self._update(q_tool, q_part)
        return {self.pairs[k]: self._measure(k) for k in range(len(self.pairs))}

    def pair_distances(self, q_tool: np.ndarray, q_part: np.ndarray,
                       pairs: Sequence[tuple[str, str]]) -> np.ndarray:
        """The signed distances of the checked ``pairs`` (names as in ``DamperRows.pairs``)
        at (q_tool, q_part): one frame evaluation and one coal query per pair."""
        self._update(q_tool, q_part)
        return np.array([self._measure(self._pair_index[tuple(pair)]) for pair in pairs],
                        dtype=float)

    def witness_points(self, q_tool: np.ndarray, q_part: np.ndarray, pair: tuple[str, str]
                       ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(signed distance, p_a, p_b, unit normal from b to a) of one checked pair, world
        frame."""
        self._update(q_tool, q_part)
        k = self.pairs.index(tuple(pair))
        d = self._measure(k)
        self._witness_into(0, k)
        self._check_witnesses(1)
        p_a, p_b, coal_normal = self._witness[0].copy()
        return d, p_a, p_b, -coal_normal

    def body_poses(self, q_tool: np.ndarray, q_part: np.ndarray) -> dict[str, np.ndarray]:
        """Every body's shape pose in the world at (q_tool, q_part)."""
        self._update(q_tool, q_part)
        poses = {}
        for k, name in enumerate(self.names):
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = self._rotations[k], self._translations[k]
            poses[name] = pose
        return poses

    # -- one query's steps --------------------------------------------------------------

    def _update(self, q_tool: np.ndarray, q_part: np.ndarray) -> None:
        """Evaluate every frame once and place every moving shape in the world (their coal
        transforms are set when a pair first needs them)."""
        for side, q in ((TOOL, q_tool), (PART, q_part)):
            frames = self._robot_frames[side]
            q_array = np.asarray(q, dtype=float)
            if q_array.shape != (frames.n,) or not np.isfinite(q_array).all():
                which = ("q_tool", "q_part")[side]
                raise ValueError(f"{which} must be {frames.n} finite joint positions, got "
                                 f"shape {q_array.shape}")
            start = self._frame_table_start[side]
            frames.evaluate(q_array, self._frame_poses[start:start + len(frames.frames)])
        self._place_bodies(self._moving_bodies)
        self._placed = list(self._placed_at_start)

    def _place_bodies(self, bodies: np.ndarray) -> None:
        """World rotation and translation of the shapes ``bodies``: frame pose @ origin (the
        compiled loop when numba is on, else numpy)."""
        if place_bodies_compiled is not None:
            place_bodies_compiled(self._frame_poses, self._body_frame_row,
                                  self._origin_rotations, self._origin_translations, bodies,
                                  self._rotations, self._translations)
            return
        frames = self._frame_poses[self._body_frame_row[bodies]]
        rotations = frames[:, :3, :3]
        self._rotations[bodies] = np.matmul(rotations, self._origin_rotations[bodies])
        self._translations[bodies] = np.einsum(
            "kij,kj->ki", rotations, self._origin_translations[bodies]) + frames[:, :3, 3]

    def _broadphase(self) -> np.ndarray:
        """Indices of the pairs that may be closer than their influence distance (the
        compiled loop when numba is on, else numpy; the same tests, the same pairs)."""
        if near_pairs_compiled is None:
            return self._broadphase_numpy()
        count = near_pairs_compiled(
            self._rotations, self._translations, self._centres_local, self._capsule_ends,
            self._pair_a, self._pair_b, self._broadphase_limit, self._capsule_limit,
            self._halfspace_normal, self._is_halfspace_pair, self._world_points, self._near)
        return self._near[:count]

    def _broadphase_numpy(self) -> np.ndarray:
        """Indices of the pairs that may be closer than their influence distance: first the
        bounding spheres (centre gap minus radii, or a centre's height above a half-space),
        then, for those left, the bounding capsules (segment gap minus radii, or the lower
        end's height); both are lower bounds of the distance."""
        centres = np.einsum("kij,kj->ki", self._rotations, self._centres_local)
        centres += self._translations
        gaps = np.linalg.norm(centres[self._pair_a] - centres[self._pair_b], axis=1)
        # half-space pairs: the "gap" is the centre's height above the plane through 0
        gaps[self._halfspace_pairs] = np.einsum(
            "ki,ki->k", centres[self._pair_a[self._halfspace_pairs]], self._hs_normal)
        near = np.flatnonzero(gaps < self._broadphase_limit)
        # the capsules of the bodies of those pairs, in the world
        a, b = self._pair_a[near], self._pair_b[near]
        ends_a = np.einsum("kij,kej->kei", self._rotations[a], self._capsule_ends[a])
        ends_a += self._translations[a][:, None, :]
        ends_b = np.einsum("kij,kej->kei", self._rotations[b], self._capsule_ends[b])
        ends_b += self._translations[b][:, None, :]
        gaps = segment_distances(ends_a[:, 0], ends_a[:, 1], ends_b[:, 0], ends_b[:, 1])
        flat = self._is_halfspace_pair[near]
        heights = np.einsum("kei,ki->ke", ends_a, self._halfspace_normal[near]).min(axis=1)
        gaps = np.where(flat, heights, gaps)
        return near[gaps < self._capsule_limit[near]]

    def _measure(self, k: int) -> float:
        """coal's signed distance of pair k; its result stays in ``self._result``."""
        a, b = self._pair_bodies[k]
        if not self._placed[a]:
            self._set_transform(a)
        if not self._placed[b]:
            self._set_transform(b)
        result = self._result
        for request in (self._request, self._default_request):
            result.clear()  # a result keeps the smallest distance it has seen
            d = float(self._functors[k](self._transforms[a], self._transforms[b], request,
                                        result))
            if abs(d) < _LARGEST_DISTANCE:
                return d
        raise CollisionQueryError(f"coal's distance of {self.pairs[k][0]!r} and "
                                  f"{self.pairs[k][1]!r} failed (returned {d!r})")

    def _witness_into(self, row: int, k: int) -> None:
        """Keep the witness points on a and b (world) of pair k, which ``_measure`` just
        measured, and coal's unit normal (from o1 = a to o2 = b: the scene's n negated), as
        row ``row`` of the query's witness buffer."""
        result, witness = self._result, self._witness[row]
        witness[0] = result.getNearestPoint1()
        witness[1] = result.getNearestPoint2()
        witness[2] = result.normal
        self._row_pairs[row] = k

    def _check_witnesses(self, count: int) -> None:
        """CollisionQueryError naming the first of the ``count`` kept pairs whose witness
        points or normal are not finite."""
        if np.isfinite(self._witness[:count]).all():
            return
        finite = np.isfinite(self._witness[:count]).all(axis=(1, 2))
        k = self._row_pairs[int(np.argmin(finite))]
        raise CollisionQueryError(f"coal's witness points of {self.pairs[k][0]!r} and "
                                      f"{self.pairs[k][1]!r} are not finite")

    def _set_transform(self, body: int) -> None:
        """Give a shape's coal transform its world pose (its first pair in a query)."""
        self._transforms[body].setTransform(self._rotations[body], self._translations[body])
        self._placed[body] = True

    def _rows_into(self, count: int) -> int:
        """The first ``count`` rows and bounds of the kept pairs (eq. D2) into ``self._rates``
        and ``self._bounds``, by one compiled loop
        (:func:`~coop_kinematics.collision.jacobian.damper_rows_into`); returns the closest
        row's index (-1 if none)."""
        tool, part = self._robot_frames
        return int(damper_rows_into(
            self._rates, self._bounds, self._witness, self._distances, count, self._row_pairs,
            self._safety, self._influence, self.gain, self._pair_a, self._pair_b,
            self._body_frame_row, self._frame_robot, self._frame_local, self._base_inverses,
            tool.poses, tool.jacobians, part.poses, part.jacobians, tool.n))
