"""The cell's distance queries and damper rows (coop_kinematics/collision/): exact values.

Every expected number is computed here by another route: distances of spheres and
half-spaces by hand; for other shapes coal's own ``coal.distance`` on geometries made here,
placed from ``robot.kinematics(q, frame=i).pose`` (not from the scene); gradients by central
finite differences of those distances.

Robots: the seed pair 3TR (tool) + 2R (part) with their built-in shapes, the part base 1.2 m
along x and turned to face the tool robot (as the servo demo places them).
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pytest

from coop_kinematics import load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.jit import numba_enabled
from coop_kinematics.model.collision import (
    WORLD,
    Box,
    Capsule,
    CollisionBody,
    Cylinder,
    HalfSpace,
    Sphere,
)
from coop_kinematics.rotation import rotation_from_rpy

D_I, D_S, XI = 0.05, 0.01, 0.5


def pose_matrix(xyz: list[float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
                ) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = rotation_from_rpy(*rpy)
    pose[:3, 3] = xyz
    return pose


PART_BASE = pose_matrix([1.2, 0.0, 0.0], (0.0, 0.0, math.pi))


@pytest.fixture(scope="module")
def seed_robots():
    return load_robot("3tr"), load_robot("2r")


@pytest.fixture(scope="module")
def seed_scene(seed_robots) -> CollisionScene:
    tool, part = seed_robots
    return CollisionScene(tool, part, np.eye(4), PART_BASE, tool.model.collision_bodies,
                          part.model.collision_bodies, influence_distance=D_I,
                          safety_distance=D_S, gain=XI)


def test_geometry(shape) -> coal.CollisionGeometry:
    """coal geometry made here from the shape's numbers (not by the package)."""
    if isinstance(shape, Sphere):
        return coal.Sphere(shape.radius)
    if isinstance(shape, Box):
        return coal.Box(*shape.size)
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius, shape.length)
    if isinstance(shape, Capsule):
        return coal.Capsule(shape.radius, shape.length)
    raise TypeError(shape)


test_geometry.__test__ = False  # a helper, not a test


def world_pose(robot, base: np.ndarray, body: CollisionBody, q: np.ndarray) -> np.ndarray:
    """The body's shape pose from the robot's own frame pose (not the scene's evaluation)."""
    frame = np.eye(4) if body.frame == 0 else robot.kinematics(q, frame=body.frame).pose
    return base @ frame @ body.origin


def reference_distance(robots, bases, bodies, q_tool, q_part) -> float:
    """coal.distance of two robot bodies ((side, body), side 0 tool / 1 part) placed here."""
    qs = (q_tool, q_part)
    geometries, transforms = [], []
    for side, body in bodies:
        pose = world_pose(robots[side], bases[side], body, qs[side])
        geometries.append(test_geometry(body.shape))
        transforms.append(coal.Transform3s(pose[:3, :3], pose[:3, 3]))
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    request.gjk_tolerance = request.epa_tolerance = 1e-10  # as precise as the scene's
    return coal.distance(geometries[0], transforms[0], geometries[1], transforms[1], request,
                         result)


def scene_body(robots, scene_name: str):
    side = 0 if scene_name.startswith("tool/") else 1
    name = scene_name.split("/", 1)[1]
    return side, next(b for b in robots[side].model.collision_bodies if b.name == name)


def configurations_with_rows(scene, robots, count: int, seed: int):
    tool, part = robots
    lower = np.r_[tool.lower_limits, part.lower_limits]
    upper = np.r_[tool.upper_limits, part.upper_limits]
    rng = np.random.default_rng(seed)
    found = []
    while len(found) < count:
        q = rng.uniform(lower, upper)
        rows = scene.damper_rows(q[:tool.n_joints], q[tool.n_joints:])
        if rows.pairs:
            found.append((q, rows))
    return found


def test_damper_rows_are_the_finite_difference_gradient_of_the_distance(seed_scene,
                                                                        seed_robots):
    """A row = d(distance)/dq (central differences of coal's distance of the same shapes,
    placed from the robots' frame poses), b = -xi (d - d_s)/(d_i - d_s), d < d_i."""
    bases = (np.eye(4), PART_BASE)
    n, h = seed_robots[0].n_joints, 1e-6
    checked = 0
    for q, rows in configurations_with_rows(seed_scene, seed_robots, 12, seed=3):
        for k, pair in enumerate(rows.pairs):
            if rows.distance[k] <= 0.0:  # overlaps: test_overlapping_boxes_row_...
                continue
            bodies = [scene_body(seed_robots, name) for name in pair]
            d = reference_distance(seed_robots, bases, bodies, q[:n], q[n:])
            assert rows.distance[k] == pytest.approx(d, abs=1e-9)
            assert d < D_I
            assert rows.b[k] == pytest.approx(-XI * (d - D_S) / (D_I - D_S), abs=1e-8)
            gradient = np.zeros(len(q))
            for j in range(len(q)):
                step = np.zeros(len(q))
                step[j] = h
                up, down = q + step, q - step
                gradient[j] = (reference_distance(seed_robots, bases, bodies, up[:n], up[n:])
                               - reference_distance(seed_robots, bases, bodies, down[:n],
                                                    down[n:])) / (2 * h)
            # GJK (tolerance 1e-10) places witness points on curved rims (cylinders) to about
            # 1e-6 m, so the normal, and the row, to about 1e-4 of the ~1 m/m gradient: a
            # damper 0.01 % off in its rate; spheres are exact (below)
            np.testing.assert_allclose(rows.A[k], gradient, atol=1e-4)
            checked += 1
    assert checked >= 12


def sphere_cell(centre_a: list[float], centre_b: list[float], radius_a: float,
                radius_b: float, floor: float | None = None):
    """Two 1-joint sliders (x axis), each holding a sphere on its tip; an optional floor."""
    from coop_kinematics import Robot

    slider = Robot.from_arrays("slider", ["x"], ["T"], [[1, 0, 0]], [[0, 0, 0]],
                               tip_position=[0.0, 0.0, 0.0])
    tool_body = CollisionBody("ball", Sphere(radius_a), 1, pose_matrix(centre_a))
    part_body = CollisionBody("ball", Sphere(radius_b), 1, pose_matrix(centre_b))
    obstacles = [] if floor is None else [
        CollisionBody("floor", HalfSpace([0.0, 0.0, 1.0], floor), WORLD)]
    return CollisionScene(slider, slider, np.eye(4), np.eye(4), [tool_body], [part_body],
                          obstacles, influence_distance=D_I, safety_distance=D_S, gain=XI)


@pytest.mark.parametrize("gap", [0.03, 0.0, -0.02])
def test_two_spheres_signed_distance_normal_and_row(gap: float):
    """Spheres of radii 0.1 and 0.2 on two x sliders, centres 0.3 + gap apart along x (gap < 0:
    they overlap by -gap): d = gap, the normal from b's witness point to a's is -x (a lies on
    -x of b), the witness points are on the spheres' surfaces facing each other, and the row is
    n^T (J_a - J_b) = [-1, +1] (sliding a toward +x closes the gap)."""
    scene = sphere_cell([0.0, 0.0, 0.5], [0.3 + gap, 0.0, 0.5], 0.1, 0.2, floor=None)
    d, p_a, p_b, normal = scene.witness_points([0.0], [0.0], ("tool/ball", "part/ball"))
    assert d == pytest.approx(gap, abs=1e-12)
    np.testing.assert_allclose(normal, [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(p_a, [0.1, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(p_b, [0.1 + gap, 0.0, 0.5], atol=1e-12)
    rows = scene.damper_rows([0.0], [0.0])
    assert rows.pairs == (("tool/ball", "part/ball"),)
    np.testing.assert_allclose(rows.A, [[-1.0, 1.0]], atol=1e-12)
    assert rows.b[0] == pytest.approx(-XI * (gap - D_S) / (D_I - D_S), abs=1e-12)
    assert rows.min_distance == pytest.approx(gap, abs=1e-12)
    assert rows.closest_pair == ("tool/ball", "part/ball")


@pytest.mark.parametrize("height", [0.13, 0.1, 0.05])
def test_sphere_above_a_floor_half_space(height: float):
    """A sphere of radius 0.1 centred ``height`` above the floor z = 0: d = height - 0.1 (the
    floor below it when negative), normal +z (from the floor up to the sphere), the
    floor's witness point on z = 0, and a slider along x does not change d (zero row)."""
    scene = sphere_cell([0.0, 0.0, height], [5.0, 0.0, 0.5], 0.1, 0.1, floor=0.0)
    d, p_a, p_b, normal = scene.witness_points([0.0], [0.0], ("tool/ball", "floor"))
    assert d == pytest.approx(height - 0.1, abs=1e-12)
    np.testing.assert_allclose(normal, [0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(p_a, [0.0, 0.0, height - 0.1], atol=1e-12)
    assert p_b[2] == pytest.approx(0.0, abs=1e-12)
    rows = scene.damper_rows([0.0], [0.0])
    assert rows.pairs == (("tool/ball", "floor"),)
    np.testing.assert_allclose(rows.A, [[0.0, 0.0]], atol=1e-12)


def test_nothing_within_reach_gives_no_rows():
    scene = sphere_cell([0.0, 0.0, 0.5], [0.36, 0.0, 0.5], 0.1, 0.2, floor=0.0)
    rows = scene.damper_rows([0.0], [0.0])
    assert rows.A.shape == (0, 2) and rows.b.shape == (0,) and rows.pairs == ()
    assert rows.min_distance == math.inf and rows.closest_pair is None
    assert scene.distances([0.0], [0.0]) == pytest.approx(
        {("tool/ball", "part/ball"): 0.06, ("tool/ball", "floor"): 0.4,
         ("part/ball", "floor"): 0.3}, abs=1e-12)


def test_overlapping_boxes_row_is_the_gradient_of_the_signed_distance():
    """Penetration: two boxes overlapping by 2 cm, the tool one turned about z; the row still
    is the finite-difference gradient of coal's signed (negative) distance."""
    from coop_kinematics import Robot

    arm = Robot.from_arrays("arm", ["a", "b"], ["R", "R"], [[0, 0, 1], [0, 1, 0]],
                            [[0, 0, 0], [0.3, 0, 0]], tip_position=[0.6, 0.0, 0.0])
    box_a = CollisionBody("box", Box([0.3, 0.1, 0.1]), 2, pose_matrix([0.45, 0.0, 0.0]))
    box_b = CollisionBody("box", Box([0.2, 0.2, 0.2]), 0, pose_matrix([0.0, 0.0, 0.0]))
    part_base = pose_matrix([0.68, 0.05, 0.0], (0.0, 0.0, 0.3))
    scene = CollisionScene(arm, arm, np.eye(4), part_base, [box_a], [box_b],
                           influence_distance=D_I, safety_distance=D_S, gain=XI)
    q_tool, q_part = np.array([0.05, 0.1]), np.zeros(2)
    rows = scene.damper_rows(q_tool, q_part)
    assert rows.pairs == (("tool/box", "part/box"),)
    assert rows.distance[0] < -0.005
    bodies = [(0, box_a), (1, box_b)]
    bases = (np.eye(4), part_base)
    gradient = np.zeros(4)
    for j in range(2):
        step = np.zeros(2)
        step[j] = 1e-6
        gradient[j] = (reference_distance((arm, arm), bases, bodies, q_tool + step, q_part)
                       - reference_distance((arm, arm), bases, bodies, q_tool - step, q_part)
                       ) / 2e-6
    np.testing.assert_allclose(rows.A[0], gradient, atol=2e-5)
    assert rows.b[0] > 0.0  # overlapping: the pair must separate


def test_seed_pair_selection(seed_scene):
    """Which pairs the 3TR + 2R cell checks: all 4 x 4 tool-part pairs, the self pairs of links
    two or more frames apart, never adjacent links or the two static bases."""
    pairs = set(seed_scene.pairs)
    tool = ["tool/column", "tool/carriage", "tool/arm", "tool/spindle"]
    part = ["part/base", "part/cradle", "part/column", "part/table"]
    assert {(a, b) for a in tool for b in part} <= pairs
    assert {("tool/column", "tool/arm"), ("tool/column", "tool/spindle"),
            ("tool/carriage", "tool/spindle"), ("part/base", "part/column"),
            ("part/base", "part/table")} <= pairs
    assert len(pairs) == 16 + 5
    for adjacent in [("tool/column", "tool/carriage"), ("tool/arm", "tool/spindle"),
                     ("part/base", "part/cradle"), ("part/column", "part/table")]:
        assert adjacent not in pairs


def test_disabled_pairs_tool_and_workpiece(seed_robots):
    tool, part = seed_robots
    tool_tip = CollisionBody("tool", Cylinder(0.01, 0.05), tool.n_joints + 1,
                             pose_matrix([0.0, 0.0, -0.025]))
    workpiece = CollisionBody("workpiece", Box([0.1, 0.1, 0.02]), part.n_joints + 1)
    bodies = ([*tool.model.collision_bodies, tool_tip], [*part.model.collision_bodies,
                                                          workpiece])
    plain = CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies)
    assert ("tool/tool", "part/workpiece") not in plain.pairs
    assert ("tool/tool", "part/table") in plain.pairs
    assert ("tool/arm", "part/workpiece") in plain.pairs
    with_margin = CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies,
                                 tool_workpiece_margin=0.002)
    assert ("tool/tool", "part/workpiece") in with_margin.pairs
    assert len(with_margin.pairs) == len(plain.pairs) + 1
    disabled = CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies, disabled_pairs=[
        frozenset({"tool/arm", "part/table"}), frozenset({"tool/column", "tool/arm"})])
    assert set(plain.pairs) - set(disabled.pairs) == {("tool/arm", "part/table"),
                                                      ("tool/column", "tool/arm")}
    with pytest.raises(ValueError, match="no body or link 'tool/elbow'"):
        CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies,
                       disabled_pairs=[frozenset({"tool/elbow", "part/table"})])


def test_tool_workpiece_margin_shifts_the_damper():
    """With a margin m, the tool / workpiece pair keeps m instead of d_s, and its row starts
    at m + (d_i - d_s)."""
    from coop_kinematics import Robot

    slider = Robot.from_arrays("slider", ["x"], ["T"], [[1, 0, 0]], [[0, 0, 0]],
                               tip_position=[0.0, 0.0, 0.0])
    tool_tip = CollisionBody("tip", Sphere(0.01), 2)
    workpiece = CollisionBody("piece", Sphere(0.05), 2, pose_matrix([0.07, 0.0, 0.0]))
    scene = CollisionScene(slider, slider, np.eye(4), np.eye(4), [tool_tip], [workpiece],
                           influence_distance=D_I, safety_distance=D_S, gain=XI,
                           tool_workpiece_margin=0.002)
    rows = scene.damper_rows([0.0], [0.0])
    d = 0.07 - 0.06
    assert rows.distance[0] == pytest.approx(d, abs=1e-12)
    assert rows.b[0] == pytest.approx(-XI * (d - 0.002) / (D_I - D_S), abs=1e-12)


def test_body_poses_are_the_frames_poses_times_the_origins(seed_scene, seed_robots):
    tool, part = seed_robots
    q_tool, q_part = np.array([0.1, 0.2, -0.3, 0.7]), np.array([0.4, -1.0])
    poses = seed_scene.body_poses(q_tool, q_part)
    for side, robot, base, q in ((0, tool, np.eye(4), q_tool), (1, part, PART_BASE, q_part)):
        prefix = ("tool/", "part/")[side]
        for body in robot.model.collision_bodies:
            np.testing.assert_allclose(poses[prefix + body.name],
                                       world_pose(robot, base, body, q), atol=1e-12)


def test_bad_arguments_are_refused(seed_robots):
    tool, part = seed_robots
    bodies = (tool.model.collision_bodies, part.model.collision_bodies)
    with pytest.raises(ValueError, match="safety_distance < influence_distance"):
        CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies, influence_distance=0.01,
                       safety_distance=0.02)
    with pytest.raises(ValueError, match="gain"):
        CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies, gain=0.0)
    with pytest.raises(ValueError, match="part_base is not a rigid transform"):
        CollisionScene(tool, part, np.eye(4), 2 * PART_BASE, *bodies)
    with pytest.raises(ValueError, match=r"frame 9 is not one of the robot's frames 0\.\.5"):
        CollisionScene(tool, part, np.eye(4), PART_BASE,
                       [CollisionBody("x", Sphere(0.1), 9)], bodies[1])
    scene = CollisionScene(tool, part, np.eye(4), PART_BASE, *bodies)
    with pytest.raises(ValueError, match="q_tool must be 4 finite joint positions"):
        scene.damper_rows([0.0, 0.0, math.nan, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="q_part must be 2 finite"):
        scene.damper_rows(np.zeros(4), np.zeros(3))


def close_seed_cell(robots, obstacles=()):
    """The seed pair with the part robot 0.8 m from the tool robot (they often come close),
    and random configurations within the limits."""
    tool, part = robots
    scene = CollisionScene(tool, part, np.eye(4), pose_matrix([0.8, 0.2, 0.0], (
        0.0, 0.0, math.pi)), tool.model.collision_bodies, part.model.collision_bodies,
        obstacles)

    def configurations(count: int, seed: int):
        rng = np.random.default_rng(seed)
        lower = np.r_[tool.lower_limits, part.lower_limits]
        upper = np.r_[tool.upper_limits, part.upper_limits]
        for _ in range(count):
            q = rng.uniform(lower, upper)
            yield q[:4], q[4:]

    return scene, configurations


def test_the_broadphase_never_drops_a_pair_within_reach(seed_robots):
    """Over random configurations, the pairs with rows are exactly the checked pairs whose
    distance (every pair through coal, no broadphase) is below d_i."""
    seed_scene, configurations = close_seed_cell(seed_robots)
    within = 0
    for q_tool, q_part in configurations(400, seed=5):
        rows = seed_scene.damper_rows(q_tool, q_part)
        near = {pair for pair, d in seed_scene.distances(q_tool, q_part).items() if d < D_I}
        assert set(rows.pairs) == near
        within += len(near)
    assert within >= 15


def test_segment_distances_and_bounding_capsules():
    """Segment distances against a dense sampling of both segments (never above it, within
    its resolution); every vertex of a box and of a random hull within its capsule."""
    from coop_kinematics.collision.geometry import bounding_capsule, segment_distances
    from coop_kinematics.model.collision import ConvexMesh

    rng = np.random.default_rng(2)
    s = np.linspace(0.0, 1.0, 801)
    for case in range(300):
        p0, p1, q0, q1 = rng.normal(size=(4, 1, 3))
        if case % 5 == 1:
            p1 = p0.copy()  # a point
        if case % 7 == 2:
            q1 = q0 + 0.5 * (p1 - p0)  # parallel
        d = segment_distances(p0, p1, q0, q1)[0]
        sampled = np.linalg.norm((p0 + (p1 - p0) * s[:, None])[:, None]
                                 - (q0 + (q1 - q0) * s[:, None])[None], axis=2).min()
        assert sampled - 0.01 <= d <= sampled + 1e-12
    hull = ConvexMesh(rng.normal(size=(60, 3)) * [0.3, 0.05, 0.08])
    for shape, points in ((Box([0.4, 0.1, 0.2]), np.array(
            [[x, y, z] for x in (-0.2, 0.2) for y in (-0.05, 0.05) for z in (-0.1, 0.1)])),
            (hull, hull.vertices)):
        p0, p1, radius = bounding_capsule(shape)
        gaps = segment_distances(np.tile(p0, (len(points), 1)), np.tile(p1, (len(points), 1)),
                                 points, points)
        assert gaps.max() <= radius + 1e-12
        assert radius < 0.2  # about the long axis, not a ball


def test_the_compiled_broadphase_and_the_numpy_one_pick_the_same_pairs(seed_robots):
    """The broadphase loop (numba when enabled) and its numpy form agree pair for pair."""
    floor = CollisionBody("floor", HalfSpace([0.0, 0.0, 1.0], 0.3), WORLD)
    scene, configurations = close_seed_cell(seed_robots, [floor])
    picked = 0
    for q_tool, q_part in configurations(200, seed=9):
        scene.damper_rows(q_tool, q_part)
        compiled_pairs = scene._broadphase().tolist()
        assert compiled_pairs == scene._broadphase_numpy().tolist()
        picked += len(compiled_pairs)
    assert picked > 200


def test_a_scene_without_pairs_answers_empty(seed_robots):
    tool, part = seed_robots
    scene = CollisionScene(tool, part, np.eye(4), PART_BASE, (), ())
    rows = scene.damper_rows(np.zeros(4), np.zeros(2))
    assert rows.A.shape == (0, 6) and rows.pairs == () and rows.min_distance == math.inf
    assert scene.distances(np.zeros(4), np.zeros(2)) == {}
    assert tool.collision_bodies == tool.model.collision_bodies


def _collision_kernels() -> dict[str, int]:
    """Compiled signatures of every numba kernel of the collision modules."""
    from coop_kinematics.collision import geometry, jacobian

    return {f"{module.__name__}.{name}": len(kernel.signatures)
            for module in (geometry, jacobian) for name in dir(module)
            if (kernel := getattr(module, name)) is not None
            and getattr(kernel, "signatures", None) is not None}


def test_a_scene_compiles_its_kernels_when_built_never_in_a_query(seed_robots):
    """Issue 20: no kernel compiles lazily in operation. Building the scene compiles (or
    loads) the placing, broadphase and row kernels; queries with and without rows, every
    pair measured, and witness points then add no compiled signature."""
    floor = CollisionBody("floor", HalfSpace([0.0, 0.0, 1.0], 0.3), WORLD)
    scene, configurations = close_seed_cell(seed_robots, [floor])
    before = _collision_kernels()
    if numba_enabled():
        assert all(before[f"coop_kinematics.collision.{name}"] >= 1 for name in (
            "geometry.place_bodies_compiled", "geometry.near_pairs_compiled",
            "jacobian.damper_rows_into"))
    rows = 0
    for q_tool, q_part in configurations(100, seed=11):
        rows += len(scene.damper_rows(q_tool, q_part).pairs)
        scene.distances(q_tool, q_part)
    scene.witness_points(q_tool, q_part, scene.pairs[0])
    assert rows > 20
    assert _collision_kernels() == before
