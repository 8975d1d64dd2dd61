"""The collision model as data: robot files' ``collision:`` block, the built-in robots' shapes.

Robot-file errors are one line naming the file and the key; the built-in robots' shapes are
checked against their own lengths (each link's shape spans its link) and against themselves
(no two bodies of one robot overlap anywhere within the joint limits: the servo never halts
on a robot's own shapes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coop_kinematics import load_robot
from coop_kinematics.collision import CollisionScene
from coop_kinematics.model import RobotFileError
from coop_kinematics.model.collision import Box, Capsule, CollisionBody, Cylinder, Sphere
from coop_kinematics.model.robot_file import robot_from_yaml_text

ROBOT = """
name: arm
lengths: {l: 0.5}
joints:
  - {name: q1, type: R, axis: [0, 0, 1], point: [0, 0, 0.1]}
  - {name: q2, type: R, axis: [0, 1, 0], point: [0, 0, 0.4]}
tip: {position: [l, 0, 0.4]}
"""


def read(collision: str):
    return robot_from_yaml_text(ROBOT + collision, source="arm.yaml")


def test_collision_block_shapes_frames_and_origins():
    model = read("""collision:
  - {name: foot, frame: base_link, shape: box, size: [0.2, 0.2, 0.1], xyz: [0, 0, 0.05]}
  - {name: post, frame: q1, shape: cylinder, radius: 0.05, length: 0.3, xyz: [0, 0, 0.15]}
  - {name: beam, frame: 2, shape: capsule, radius: 0.04, length: l - 0.1,
     xyz: [l/2, 0, 0], rpy: [0, pi/2, 0]}
  - {name: grip, frame: tool, shape: sphere, radius: 0.03}
""")
    foot, post, beam, grip = model.collision_bodies
    assert (foot.frame, post.frame, beam.frame, grip.frame) == (0, 1, 2, 3)
    assert isinstance(foot.shape, Box) and foot.shape.size.tolist() == [0.2, 0.2, 0.1]
    assert post.shape == Cylinder(0.05, 0.3) and grip.shape == Sphere(0.03)
    assert beam.shape == Capsule(0.04, 0.4)
    np.testing.assert_allclose(beam.origin[:3, 3], [0.25, 0.0, 0.0], atol=0)
    np.testing.assert_allclose(beam.origin[:3, :3] @ [0, 0, 1], [1.0, 0.0, 0.0], atol=1e-15)
    assert beam.link == "beam"


@pytest.mark.parametrize(("block", "message"), [
    ("collision: {a: 1}", "arm.yaml: collision: must be a list of shapes"),
    ("collision:\n  - {name: a, frame: q1, shape: cone, radius: 1}",
     "arm.yaml: collision[0].shape: must be one of box, capsule, cylinder, sphere, got 'cone'"),
    ("collision:\n  - {name: a, frame: q1, shape: sphere}",
     "arm.yaml: collision[0].radius: missing"),
    ("collision:\n  - {name: a, frame: q3, shape: sphere, radius: 0.1}",
     "arm.yaml: collision[0].frame: must be one of base_link, q1, q2, tool or a number 0..3, "
     "got 'q3'"),
    ("collision:\n  - {name: a, frame: 4, shape: sphere, radius: 0.1}",
     "arm.yaml: collision[0].frame: must be one of base_link, q1, q2, tool or a number 0..3, "
     "got 4"),
    ("collision:\n  - {name: a, frame: q1, shape: sphere, radius: -0.1}",
     "arm.yaml: collision[0]: sphere radius must be a finite number > 0, got -0.1"),
    ("collision:\n  - {name: a, frame: q1, shape: box, size: [1, 2]}",
     "arm.yaml: collision[0].size: must be a list of 3 numbers or expressions, got [1, 2]"),
    ("collision:\n  - {name: a, frame: q1, shape: sphere, radius: 0.1, length: 2}",
     "arm.yaml: collision[0].length: unknown key (allowed: frame, name, radius, rpy, shape, "
     "xyz)"),
    ("collision:\n  - {name: a, frame: q1, shape: sphere, radius: 0.1}\n"
     "  - {name: a, frame: q2, shape: sphere, radius: 0.1}",
     "arm.yaml: collision[1].name: duplicate shape name 'a'"),
    ("collision:\n  - {name: a, frame: q1, shape: sphere, radius: r}",
     "arm.yaml: collision[0].radius: "),
])
def test_collision_block_errors_are_one_line_naming_file_and_key(block: str, message: str):
    with pytest.raises(RobotFileError) as error:
        read(block)
    text = str(error.value)
    assert text.startswith(message) and "\n" not in text


# -- the built-in robots ----------------------------------------------------------------


def test_builtin_robots_shapes_span_their_links():
    """At q = 0: the 3R's hub runs from joint 1 to joint 2 (x), its upper arm toward joint 3
    (y), its wrist up to the tool point; the 3TR's spindle ends at the tool point; the 2R's
    table lies just below G (d7) and its column reaches from the tilt axis up to it."""
    three_r = load_robot("3r")
    bodies = {b.name: b for b in three_r.model.collision_bodies}
    points, lengths = three_r.points, three_r.lengths
    hub, arm, wrist = bodies["hub"], bodies["upper_arm"], bodies["wrist"]

    def segment(body: CollisionBody, frame_origin: np.ndarray) -> np.ndarray:
        half = body.shape.length / 2.0
        axis = body.origin[:3, 2]
        centre = frame_origin + body.origin[:3, 3]
        return np.array([centre - half * axis, centre + half * axis])

    ends = segment(hub, points[0])
    np.testing.assert_allclose(sorted(ends[:, 0]), [points[0][0], points[1][0]], atol=1e-15)
    ends = segment(arm, points[1])
    assert ends[:, 1].max() == pytest.approx(points[2][1], abs=1e-15)
    ends = segment(wrist, points[2])
    tool_z = three_r.tip_pose_zero[2, 3]
    assert ends[:, 2].max() + wrist.shape.radius == pytest.approx(tool_z - 0.005, abs=1e-12)
    assert bodies["pedestal"].frame == 0
    pedestal_top = bodies["pedestal"].origin[2, 3] + bodies["pedestal"].shape.length / 2
    assert pedestal_top == pytest.approx(lengths["l0"] - 0.08, abs=1e-15)

    tool = {b.name: b for b in load_robot("3tr").model.collision_bodies}
    assert tool["spindle"].origin[2, 3] - tool["spindle"].shape.length / 2 == 0.0
    part = load_robot("2r")
    table = {b.name: b for b in part.model.collision_bodies}["table"]
    d7 = part.lengths["d7"]
    assert table.origin[2, 3] + table.shape.length / 2 == pytest.approx(d7, abs=1e-15)


@pytest.mark.parametrize("name", ["3tr", "2r"])
def test_builtin_robots_never_touch_themselves_within_their_limits(name: str):
    """Over 300 random configurations within the limits, every self pair the scene checks
    stays farther apart than the default safety distance (1 cm). (Not the 3R: its q1 swings
    the arm about a horizontal axis, through its own pedestal, which its self pairs see.)"""
    robot = load_robot(name)
    other = load_robot("2r" if name == "3tr" else "3tr")
    scene = CollisionScene(robot, other, np.eye(4), np.eye(4),
                           robot.model.collision_bodies, ())
    assert scene.pairs  # each robot has at least one pair of non-adjacent links
    rng = np.random.default_rng(7)
    lower, upper = robot.lower_limits, robot.upper_limits
    closest = math.inf
    for _ in range(300):
        q = rng.uniform(lower, upper)
        closest = min(closest, min(scene.distances(q, np.zeros(other.n_joints)).values()))
    assert closest > 0.01


def test_the_3r_can_swing_into_its_pedestal_and_the_distance_says_so():
    """At q = 0 the upper arm is clear of the pedestal; q1 = q2 = pi/2 (within the limits)
    fold it down into the pedestal, and the self pair measures the overlap (d < 0)."""
    robot = load_robot("3r")
    scene = CollisionScene(robot, load_robot("2r"), np.eye(4), np.eye(4),
                           robot.model.collision_bodies, ())
    pair = ("tool/pedestal", "tool/upper_arm")
    assert scene.distances([0.0, 0.0, 0.0], [0.0, 0.0])[pair] > 0.05
    assert scene.distances([math.pi / 2, math.pi / 2, 0.0], [0.0, 0.0])[pair] < 0.0
