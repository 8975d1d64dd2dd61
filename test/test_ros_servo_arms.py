"""cooperative_servo through ROS with a redundant pair: UR5 (tool) + Panda (part), their
example-robot-data URDFs and collision shapes, in test/servo_cell.py's lockstep cell (the two
sims, the servo and a simulated clock advance one 10 ms period at a time; every wait is for a
message, so a run is the same whatever the load).

A constant relative twist drives a UR5 link into the Panda. Everything is measured from the
joint states the sims publish, independently of the servo: Pinocchio reads both URDFs itself
(``buildModelFromUrdf``, ``buildGeomFromUrdf``), the relative pose of the tips is its forward
kinematics, the distance is coal's, between coal's own convex hulls of the URDFs' meshes
(``buildConvexHull``) placed by Pinocchio's ``updateGeometryPlacements``, over every UR5 /
Panda pair. The servo's scene uses the same hulls (test/test_collision_urdf.py) but none of
its code is used here.

- ``around``: the 13 joints have 7 to spare. The twist takes the UR5's forearm into the
  Panda's hand (without collision checking: 10 mm deep). With it the spare joints take the
  forearm around the hand: the relative twist (finite differences of the measured relative pose)
  stays the commanded one and the state ``tracking`` (s = 1) while the dampers hold, and the
  distance stays at d_s.
- ``halt``: the twist takes the UR5's wrist onto the Panda's hand; both are fixed to their
  tips, so no spare joint can keep them apart: the servo slows along the commanded direction
  and stops at d_s (``collision_slowing``, then ``collision_halt``).
- ``sag``: the UR5's forearm slides along the Panda's link 5. The damper (eq. D2) is the
  first-order rate of the distance, and between convex hulls of meshes the nearest features
  change from one period to the next: alone, it let the distance sag to 8.94 mm. The check
  one period ahead (eqs. D3-D4) keeps it at d_s.

``nullspace_gain`` is 0 in ``around`` and ``halt``, so that only the dampers use the spare
joints. Unbounded (``nullspace_speed_share`` 100, as ``sag`` runs), eq. S4's pull at 1/s from
these starts far from mid-range drives joints at their velocity limit, and the relative twist
measured over a 10 ms period was 17 % off the command (the servo makes ``J(q_k) qd_k = v`` at
the start of each period only); the default bound (0.1 of each velocity limit) keeps it within
0.6 % (test/test_servo_qp.py).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from geometry_msgs.msg import TwistStamped
from pinocchio_reference import (
    example_robot_chain,
    example_robot_urdf,
    example_robots_directory,
    pinocchio_configuration,
)
from servo_cell import SECOND, ServoCell, base_pose, twist_by_difference

from coop_kinematics.servo import ServoState
from coop_kinematics.servo.status import StatusCode
from coop_kinematics.testing import RosHarness

PART_BASE = [0.9, 0.0, 0.0, 0.0, 0.0, math.pi]  # the Panda 0.9 m ahead, facing the UR5
D_S = 0.01
DT = 0.01
RAMP = 30  # periods: the acceleration from rest (5 rad/s^2) is over well before
EXECUTOR = "events"


@dataclass(frozen=True)
class Scenario:
    q_tool: tuple[float, ...]
    q_part: tuple[float, ...]
    twist: tuple[float, ...]  # in the part frame
    periods: int
    nullspace_gain: float = 0.0  # eq. S4's pull, off: only the dampers use the spare joints
    nullspace_speed_share: float = 0.1  # eq. S4's bound on the pull (the default)


SCENARIOS = {
    # the twist takes the UR5's forearm into the Panda's hand (10 mm deep without the
    # dampers); the forearm is not fixed to the UR5's tip, so the spare joints can take it
    # around the hand
    "around": Scenario((-0.51, -1.43, 2.33, -1.71, 1.67, 1.75),
                       (-1.66, 0.87, 1.26, -2.22, 1.39, 2.04, -1.55),
                       (0.041, 0.036, -0.095, -0.114, 0.148, 0.157), 250),
    # the twist takes the UR5's wrist 3 onto the Panda's hand (48 mm deep without the
    # dampers): both are fixed to their tips, so their distance is a function of the relative
    # pose alone, which the task prescribes: no spare joint can change it
    "halt": Scenario((-2.46, -2.58, 0.45, -0.69, 1.21, 0.91),
                     (1.06, -0.48, -1.78, -0.85, 0.21, 1.09, 1.25),
                     (0.0249, 0.028, -0.0331, 0.0, 0.0, 0.0), 400),
    # found while choosing the two above: the UR5's forearm slides along the Panda's link 5
    # (convex hulls of meshes); the first-order dampers alone let the distance sag to 8.94 mm;
    # eq. S4's pull unbounded (share 100: its joints at their velocity limit), as it was found
    "sag": Scenario((1.52, -1.84, 2.19, -2.52, -2.06, -0.92),
                    (-0.41, 1.39, 1.91, -0.64, 1.57, 1.23, 0.63),
                    (-0.024, 0.026, 0.058, 0.079, 0.072, 0.101), 160, nullspace_gain=1.0,
                    nullspace_speed_share=100.0),
}


def cell_srdf(path: Path) -> Path:
    """One SRDF for the cell: the disable_collisions pairs of example-robot-data's ur5.srdf
    and panda.srdf (the links' names do not overlap), as a MoveIt config of the two would."""
    pairs = []
    for name in ("ur_description/srdf/ur5.srdf", "panda_description/srdf/panda.srdf"):
        text = (example_robots_directory() / name).read_text()
        pairs += re.findall(r"<disable_collisions\b[^>]*/>", text)
    path.write_text('<?xml version="1.0"?>\n<robot name="cell">\n' + "\n".join(pairs)
                    + "\n</robot>\n")
    return path


class MeasuredArms:
    """The relative pose of the tips and the UR5 / Panda distance from joint states, by
    Pinocchio and coal on the URDFs (module docstring)."""

    def __init__(self) -> None:
        share = str(example_robots_directory().parents[1])
        self.roles = {}
        for role, name, base in (("tool", "ur5", np.eye(4)),
                                 ("part", "panda", base_pose(PART_BASE))):
            urdf = str(example_robot_urdf(name))
            base_link, tip_link, _ = example_robot_chain(name)
            model = pin.buildModelFromUrdf(urdf)
            geometry = pin.buildGeomFromUrdf(model, urdf, pin.COLLISION, [share])
            shapes = []
            for g in geometry.geometryObjects:
                assert np.all(g.meshScale == 1.0)
                shape = g.geometry
                if isinstance(shape, coal.BVHModelBase):
                    shape.buildConvexHull(True, "Qt")
                    shape = shape.convex
                shapes.append((g.name, shape))
            self.roles[role] = (model, model.createData(), geometry, geometry.createData(),
                                model.getFrameId(base_link), model.getFrameId(tip_link), base,
                                shapes)
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True

    def _update(self, role: str, state) -> tuple:
        model, data, geometry, geometry_data, base_id, tip_id, base, shapes = self.roles[role]
        q = pinocchio_configuration(model, list(state.name), np.array(state.position))
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, geometry, geometry_data, q)
        world = base @ np.linalg.inv(data.oMf[base_id].homogeneous)  # base_link at its pose
        return world, data, tip_id, geometry_data, shapes

    def relative_pose(self, tool_state, part_state) -> np.ndarray:
        """The UR5's tool0 in the Panda's panda_hand_tcp."""
        tips = []
        for role, state in (("tool", tool_state), ("part", part_state)):
            world, data, tip_id, _, _ = self._update(role, state)
            tips.append(world @ data.oMf[tip_id].homogeneous)
        return np.linalg.inv(tips[1]) @ tips[0]

    def closest(self, tool_state, part_state) -> tuple[float, str]:
        """(signed distance m, "UR5 geometry / Panda geometry") of the closest pair."""
        placed = {}
        for role, state in (("tool", tool_state), ("part", part_state)):
            world, _, _, geometry_data, shapes = self._update(role, state)
            placed[role] = []
            for (name, shape), placement in zip(shapes, geometry_data.oMg, strict=True):
                pose = world @ placement.homogeneous
                placed[role].append((name, coal.CollisionObject(
                    shape, coal.Transform3s(pose[:3, :3], pose[:3, 3]))))
        best = (math.inf, "")
        for (a, first), (b, second) in itertools.product(placed["tool"], placed["part"]):
            result = coal.DistanceResult()
            best = min(best, (float(coal.distance(first, second, self.request, result)),
                              f"{a} / {b}"))
        return best


@pytest.fixture(scope="module")
def arms() -> MeasuredArms:
    return MeasuredArms()


def twist_msg(stamp_ns: int, values) -> TwistStamped:
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, SECOND)
    msg.header.frame_id = "panda_hand_tcp"
    t = msg.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = map(float,
                                                                                       values)
    return msg


def run_cell(scenario: Scenario, srdf: Path, collision_check: bool):
    """The scenario in the lockstep cell: (tool states, part states, servo records, codes,
    the node's CooperativeServo, for its counters)."""
    chains = {role: example_robot_chain(name)[:2] for role, name in (("tool", "ur5"),
                                                                    ("part", "panda"))}
    robots = {"tool": str(example_robot_urdf("ur5")), "part": str(example_robot_urdf("panda"))}
    parameters = {"part_base_pose": PART_BASE, "collision_check": collision_check,
                  "nullspace_gain": scenario.nullspace_gain,
                  "nullspace_speed_share": scenario.nullspace_speed_share,
                  "srdf": str(srdf), "tool_velocity_limits": [1.0], "part_velocity_limits": [1.0],
                  "tool_acceleration_limits": [5.0], "part_acceleration_limits": [5.0]}
    for role, (base, tip) in chains.items():
        parameters |= {f"{role}_base_link": base, f"{role}_tip_link": tip}
    sims = {role: {"base_link": base, "tip_link": tip} for role, (base, tip) in chains.items()}
    offsets = {"tool": list(scenario.q_tool), "part": list(scenario.q_part)}
    with RosHarness(executor=EXECUTOR) as ros:
        cell = ServoCell(ros, parameters, offsets, robots=robots, sim_parameters=sims)
        tool_states, part_states = cell.run(scenario.periods,
                                            lambda now: twist_msg(now, scenario.twist))
        codes = [m.data for m in cell.status.wait_for(scenario.periods)]
        servo = cell.servo.servo
    return tool_states, part_states, [record.step for record in cell.records], codes, servo


@pytest.mark.parametrize("collision_check", [True, False])
def test_around_the_panda_the_spare_joints_avoid_while_the_twist_stays_exact(
        arms, tmp_path, collision_check):
    scenario = SCENARIOS["around"]
    tool_states, part_states, steps, _, _ = run_cell(scenario, cell_srdf(tmp_path / "cell.srdf"),
                                                  collision_check)
    measured = [arms.closest(t, p) for t, p in zip(tool_states, part_states, strict=True)]
    closest, where = min(measured)
    print(f"around, collision_check {collision_check}: closest {closest * 1e3:.3f} mm "
          f"({where})")
    if not collision_check:
        assert closest < D_S - 1e-3  # the command goes into the Panda
        return
    assert closest >= D_S - 1e-3
    poses = [arms.relative_pose(t, p) for t, p in zip(tool_states, part_states, strict=True)]
    v = np.array(scenario.twist)
    errors = [np.linalg.norm(twist_by_difference(poses[k], poses[k + 1], DT) - v)
              / np.linalg.norm(v) for k in range(RAMP, scenario.periods)]
    worst = int(np.argmax(errors)) + RAMP
    print(f"relative twist error max {max(errors):.2e} (period {worst}), median "
          f"{np.median(errors):.2e} (relative)")
    # s = 1: the twist over each period is the command's up to the O(dt) of a 10 ms finite
    # difference of the avoiding motion (1.3e-2 at most, measured; 1.8e-3 before the dampers
    # act); a task slowed to s <= 0.98 would fail here
    assert max(errors) < 2e-2
    held = [k for k in range(RAMP, scenario.periods) if steps[k].active_constraints > 0]
    assert len(held) > 50  # the dampers held for over half a second ...
    assert all(steps[k].state is ServoState.TRACKING and steps[k].task_scale == 1.0
               for k in range(RAMP, scenario.periods))  # ... and never slowed the task


@pytest.mark.parametrize("collision_check", [True, False])
def test_the_twist_onto_the_panda_slows_and_halts_at_the_safety_distance(
        arms, tmp_path, collision_check):
    scenario = SCENARIOS["halt"]
    tool_states, part_states, steps, codes, _ = run_cell(
        scenario, cell_srdf(tmp_path / "cell.srdf"), collision_check)
    measured = [arms.closest(t, p) for t, p in zip(tool_states, part_states, strict=True)]
    closest, where = min(measured)
    print(f"halt, collision_check {collision_check}: closest {closest * 1e3:.3f} mm ({where})")
    if not collision_check:
        assert closest < D_S - 1e-3  # the command goes into the Panda
        return
    assert D_S - 1e-3 <= closest < D_S + 1e-3  # it came up to d_s, never below d_s - 1 mm
    states = [step.state for step in steps]
    assert ServoState.COLLISION_SLOWING in states and states[-1] is ServoState.COLLISION_HALT
    slowed = [k for k, s in enumerate(states)
              if s in (ServoState.COLLISION_SLOWING, ServoState.COLLISION_HALT)]
    assert all(codes[k] in (StatusCode.DECELERATE_FOR_COLLISION, StatusCode.HALT_FOR_COLLISION)
               for k in slowed)
    # at the halt the measured motion has stopped
    last = twist_by_difference(arms.relative_pose(tool_states[-2], part_states[-2]),
                               arms.relative_pose(tool_states[-1], part_states[-1]), DT)
    assert np.linalg.norm(last) < 0.05 * np.linalg.norm(scenario.twist)


def test_sliding_along_a_mesh_hull_never_goes_below_d_s(arms, tmp_path):
    """The forearm slides along the Panda's link 5 (convex hulls of meshes): the first-order
    dampers alone let the distance sag to 8.94 mm; checked one period ahead (eqs. D3-D4,
    coop_kinematics/servo/lookahead.py) it never goes below d_s, by more than the scene's and
    this test's distances differ (1e-6 m)."""
    scenario = SCENARIOS["sag"]
    tool_states, part_states, _, _, servo = run_cell(scenario,
                                                     cell_srdf(tmp_path / "cell.srdf"), True)
    corrections, holds = servo.lookahead_corrections, servo.lookahead_holds
    closest, where = min(arms.closest(t, p)
                         for t, p in zip(tool_states, part_states, strict=True))
    print(f"sag: closest {closest * 1e3:.4f} mm ({where}); {corrections} periods corrected, "
          f"{holds} held")
    assert D_S - 1e-5 <= closest < D_S + 1e-4  # it slid along d_s, never below it
    assert corrections > 0 and holds == 0  # the re-solves did it, not the zero motion
