"""A deterministic, stepped servo cell for tests: two simulated robots and cooperative_servo.

``ServoCell(ros, servo_parameters, offsets)`` starts, on a ``RosHarness``, two
``joint_state_sim`` nodes in velocity-command mode (namespaces ``/tool`` and ``/part``) and a
``cooperative_servo`` node in the root namespace, none with a timer and all on one simulated
clock. ``period()`` runs one lockstep period through DDS:

1. both sims publish their state at the simulated time ``now`` (integrating the command they
   hold), and the cell waits until the servo has accepted both;
2. the servo runs one period at ``now`` and publishes both commands; the cell waits until both
   sims have received them (when it published: at rest it goes quiet);
3. the clock advances by one period.

Every wait is for a message or a counter, never for a fixed time, and time is the simulated
clock, so a run is the same whatever the machine's load. ``records`` keeps, per period, the
servo's step (its ``q`` is the state the command was computed from); ``status`` collects
``~/status`` (one a period) and ``set_paused`` calls ``~/pause_servo``. The sims' published
joint states (``JointState`` messages, collected from DDS) follow in ``states``.

The motion is measured here independently of the servo and of ``Cooperation``:
``MeasuredPair`` gives the relative pose from joint states by Pinocchio, ``position_error`` /
``rotation_error`` compare poses, ``twist_by_difference`` differentiates two poses.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from geometry_msgs.msg import PoseStamped, TwistStamped
from pinocchio_reference import pinocchio_configuration, pinocchio_model_from_robot
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, Int8
from std_srvs.srv import SetBool

from coop_kinematics.ros.servo_node import CooperativeServoNode
from coop_kinematics.ros.sim_node import JointStateSimNode
from coop_kinematics.servo import ServoStep
from coop_kinematics.testing import RosHarness

SECOND = 1_000_000_000


HANG_GUARD_S = 20.0  # only against a hang: every wait is for an event, not a duration


def wait_for_event(ros: RosHarness, predicate: Callable[[], bool], what: str) -> None:
    """Poll ``predicate`` every 0.2 ms (the harness's own wait polls every 10 ms, which would
    make a thousand lockstep periods last tens of seconds)."""
    deadline = time.monotonic() + HANG_GUARD_S
    while not predicate():
        ros.raise_pending()
        if time.monotonic() > deadline:
            raise TimeoutError(f"not within {HANG_GUARD_S} s: {what}")
        time.sleep(0.0002)


class SimulatedClock:
    """The cell's clock (ns); starts away from zero (a zero stamp means "now")."""

    def __init__(self, start_ns: int = 100 * SECOND) -> None:
        self.now_ns = start_ns

    def __call__(self) -> int:
        return self.now_ns


class PauseClient(Node):
    """A client of the servo's ``~/pause_servo``."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("servo_cell_pause_client", **node_kwargs)
        self.client = self.create_client(SetBool, "/cooperative_servo/pause_servo")


@dataclass
class PeriodRecord:
    """One period: the simulated time and the servo's step (None before it ran)."""

    now_ns: int
    step: ServoStep | None


class ServoCell:
    """See the module docstring."""

    def __init__(self, ros: RosHarness, servo_parameters: dict, offsets: dict[str, list[float]],
                 robots: dict[str, str] | None = None, period_ns: int = 10_000_000,
                 sim_parameters: dict[str, dict] | None = None) -> None:
        self.ros = ros
        self.clock = SimulatedClock()
        self.period_ns = period_ns
        robots = robots or {"tool": "3tr", "part": "2r"}
        extra = sim_parameters or {}  # per role, e.g. a URDF robot's base_link / tip_link
        self.sims = {
            role: ros.start_node(
                functools.partial(JointStateSimNode, start_timer=False), namespace=f"/{role}",
                parameters={"robot": robots[role], "command_topic": "commands",
                            "offsets": offsets[role], **extra.get(role, {})})
            for role in ("tool", "part")
        }
        parameters = {"tool_robot": robots["tool"], "part_robot": robots["part"],
                      "publish_period": period_ns * 1e-9, "joint_states_qos": "reliable",
                      "command_qos": "reliable", **servo_parameters}
        self.servo = ros.start_node(
            functools.partial(CooperativeServoNode, start_timer=False, clock_ns=self.clock),
            parameters=parameters)
        self.states = {role: ros.collect(f"/{role}/joint_states", JointState)
                       for role in ("tool", "part")}
        self.commands = {role: ros.collect(f"/{role}/commands", Float64MultiArray)
                         for role in ("tool", "part")}
        self.status = ros.collect("/cooperative_servo/status", Int8)
        ros.wait_for_matching(*self.states.values(), *self.commands.values(), self.status)
        self._pause_client: PauseClient | None = None
        for role, sim in self.sims.items():
            subscription = sim.command_subscription
            ros.wait_until(lambda s=subscription: s.get_publisher_count() > 0, 10.0,
                           f"the servo's {role}/commands to reach the {role} sim")
            ros.wait_until(
                lambda r=role: self.servo.joint_subscriptions[r].get_publisher_count() > 0,
                10.0, f"the {role} sim's joint_states to reach the servo")
        self.records: list[PeriodRecord] = []
        self.command_publishers = {
            TwistStamped: ros.publisher("/relative_twist_cmd", TwistStamped),
            PoseStamped: ros.publisher("/relative_pose_cmd", PoseStamped),
        }
        ros.wait_for_matching(*self.command_publishers.values())

    def send(self, msg: TwistStamped | PoseStamped) -> None:
        """Publish a command and wait until the servo has taken it (accepted, refused, or
        counted while paused)."""
        def taken() -> int:
            servo = self.servo
            return (servo.commands_accepted + sum(servo.refused.values())
                    + servo.pause.commands_while_paused)

        before = taken()
        self.command_publishers[type(msg)].publish(msg)
        wait_for_event(self.ros, lambda: taken() > before, "the servo to take the command")

    def run(self, periods: int, command: Callable[[int], TwistStamped | PoseStamped]
            ) -> tuple[list[JointState], list[JointState]]:
        """``periods`` lockstep periods with the command ``command(now_ns)``, then the final
        states: every joint state published so far, tool and part."""
        for _ in range(periods):
            self.period(command=command(self.now_ns))
        self.publish_states()
        count = len(self.records) + 1
        return self.states["tool"].wait_for(count), self.states["part"].wait_for(count)

    def set_paused(self, paused: bool) -> SetBool.Response:
        """Call the servo's ``~/pause_servo`` and wait for the response (the servo has then
        applied it: its callback runs before the response is sent)."""
        if self._pause_client is None:
            self._pause_client = self.ros.start_node(PauseClient)
        client = self._pause_client.client
        wait_for_event(self.ros, client.service_is_ready, "the ~/pause_servo service")
        future = client.call_async(SetBool.Request(data=paused))
        wait_for_event(self.ros, future.done, "the ~/pause_servo response")
        return future.result()

    @property
    def now_ns(self) -> int:
        """The simulated time."""
        return self.clock.now_ns

    def publish_states(self, roles=("tool", "part")) -> None:
        """Step 1 of ``period`` for the given robots (a robot left out goes silent)."""
        accepted = {r: self.servo.sources[r].counter.accepted for r in roles}
        for role in roles:
            self.sims[role].tick(self.clock.now_ns)
        wait_for_event(
            self.ros,
            lambda: all(self.servo.sources[r].counter.accepted > accepted[r] for r in roles),
            f"the servo to accept the states of {roles}")

    def run_servo(self) -> ServoStep | None:
        """Step 2 of ``period``: one servo period, and the sims' receipt of its commands."""
        published = self.servo.outputs.published
        received = {r: sim.commands_received for r, sim in self.sims.items()}
        # no input callback of the servo is pending here (every message of the period has
        # been taken), so stepping from this thread races with none of them
        step = self.servo.step()
        if self.servo.outputs.published > published:
            wait_for_event(
                self.ros,
                lambda: all(sim.commands_received > received[r]
                            for r, sim in self.sims.items()),
                "both sims to receive the servo's commands")
        self.records.append(PeriodRecord(self.clock.now_ns, step))
        return step

    def advance(self) -> None:
        """Step 3 of ``period``."""
        self.clock.now_ns += self.period_ns

    def period(self, roles=("tool", "part"), command: TwistStamped | PoseStamped | None = None
               ) -> ServoStep | None:
        """One lockstep period (see the module docstring); ``command`` is sent before the
        servo runs (stamped by the caller, typically with ``now_ns``)."""
        self.publish_states(roles)
        if command is not None:
            self.send(command)
        step = self.run_servo()
        self.advance()
        return step


# -- measuring the motion, independently of the servo and of Cooperation ------------------


def base_pose(xyz_rpy: list[float]) -> np.ndarray:
    """A base pose parameter ``[x, y, z, roll, pitch, yaw]`` as a 4x4 (Pinocchio's rpy)."""
    pose = np.eye(4)
    pose[:3, :3] = pin.rpy.rpyToMatrix(*map(float, xyz_rpy[3:]))
    pose[:3, 3] = xyz_rpy[:3]
    return pose


class MeasuredPair:
    """The relative pose of the tool frame in the part frame, measured from joint states.

    ``(part_base T_part)^-1 tool_base T_tool``, each tip pose by Pinocchio on a model built
    from the robot's screw axes (test/pinocchio_reference.py), never through ``Cooperation``
    or the servo: what a test compares the servo's effect with.
    """

    def __init__(self, tool: Any, part: Any, tool_base: np.ndarray, part_base: np.ndarray
                 ) -> None:
        self.robots = {"tool": tool, "part": part}
        self.bases = {"tool": tool_base, "part": part_base}
        self.models = {role: pinocchio_model_from_robot(robot)
                       for role, robot in self.robots.items()}
        self.data = {role: model.createData() for role, (model, _) in self.models.items()}

    def world_pose(self, role: str, names: list[str], positions: list[float]) -> np.ndarray:
        """The ``role`` robot's tip in the world at joint positions given by name."""
        model, tip = self.models[role]
        data = self.data[role]
        pin.framesForwardKinematics(model, data,
                                    pinocchio_configuration(model, names, np.array(positions)))
        return self.bases[role] @ data.oMf[tip].homogeneous

    def frame_poses(self, role: str, names: list[str], positions: list[float]
                    ) -> list[np.ndarray]:
        """The world poses of the ``role`` robot's frames 0..n+1 (base, joint frames, tip) by
        Pinocchio: joint i of the model is frame {i}."""
        model, tip = self.models[role]
        data = self.data[role]
        pin.framesForwardKinematics(model, data,
                                    pinocchio_configuration(model, names, np.array(positions)))
        base = self.bases[role]
        n = self.robots[role].n_joints
        return [base] + [base @ data.oMi[i].homogeneous for i in range(1, n + 1)] + [
            base @ data.oMf[tip].homogeneous]

    def pose(self, tool_state: Any, part_state: Any) -> np.ndarray:
        """From two JointState messages (positions by name)."""
        return self.pose_at(tool_state.name, tool_state.position, part_state.name,
                            part_state.position)

    def pose_at(self, tool_names: list[str], q_tool: Any, part_names: list[str], q_part: Any
                ) -> np.ndarray:
        """From positions given with their joint names."""
        tool = self.world_pose("tool", list(tool_names), list(q_tool))
        part = self.world_pose("part", list(part_names), list(q_part))
        return np.linalg.inv(part) @ tool


def position_error(pose: np.ndarray, target: np.ndarray) -> float:
    """``|p - p*|`` (m)."""
    return float(np.linalg.norm(pose[:3, 3] - target[:3, 3]))


def rotation_error(pose: np.ndarray, target: np.ndarray) -> float:
    """``arccos((tr(R^T R*) - 1) / 2)`` (rad)."""
    cosine = (np.trace(pose[:3, :3].T @ target[:3, :3]) - 1.0) / 2.0
    return float(np.arccos(np.clip(cosine, -1.0, 1.0)))


def twist_by_difference(first: np.ndarray, second: np.ndarray, dt: float) -> np.ndarray:
    """The relative twist between two relative poses ``dt`` apart, in the part frame:
    ``[(p2 - p1) / dt; log(R2 R1^T) / dt]`` (Pinocchio's log3), linear = d/dt of the
    position, angular = the rotation rate in the part frame (dR/dt = [w x] R)."""
    twist = np.empty(6)
    twist[:3] = (second[:3, 3] - first[:3, 3]) / dt
    twist[3:] = pin.log3(second[:3, :3] @ first[:3, :3].T) / dt
    return twist


def coal_geometry(shape: Any) -> coal.CollisionGeometry:
    """A primitive of ``coop_kinematics.model.collision`` as the test's own coal shape."""
    kind = type(shape).__name__
    if kind == "Sphere":
        return coal.Sphere(shape.radius)
    if kind == "Box":
        return coal.Box(*map(float, shape.size))
    if kind == "Capsule":
        return coal.Capsule(shape.radius, shape.length)
    if kind == "Cylinder":
        return coal.Cylinder(shape.radius, shape.length)
    raise NotImplementedError(f"no test shape for {kind}")


class MeasuredDistance:
    """The smallest signed distance between the tool robot's and the part robot's bodies,
    measured independently of the servo's scene: the test's own coal shapes, placed from
    Pinocchio's frame poses (``MeasuredPair.frame_poses``) and each body's origin."""

    def __init__(self, pair: MeasuredPair) -> None:
        self.pair = pair
        self.bodies = {role: [(body.name, body.frame, body.origin, coal_geometry(body.shape))
                              for body in robot.model.collision_bodies]
                       for role, robot in pair.robots.items()}
        self.request = coal.DistanceRequest()
        self.request.enable_signed_distance = True

    def between_robots(self, tool_state: Any, part_state: Any) -> tuple[float, str]:
        """(distance m, "tool body / part body") of the closest tool/part pair."""
        placed = {}
        for role, state in (("tool", tool_state), ("part", part_state)):
            frames = self.pair.frame_poses(role, list(state.name), list(state.position))
            placed[role] = []
            for name, frame, origin, geometry in self.bodies[role]:
                pose = frames[frame] @ origin
                placed[role].append((name, coal.CollisionObject(
                    geometry, coal.Transform3s(pose[:3, :3], pose[:3, 3]))))
        best = (math.inf, "")
        for tool_name, tool_object in placed["tool"]:
            for part_name, part_object in placed["part"]:
                result = coal.DistanceResult()
                d = coal.distance(tool_object, part_object, self.request, result)
                best = min(best, (float(d), f"{tool_name} / {part_name}"))
        return best
