"""No lazy compile: the servo's first periods in a fresh process, every branch taken first.

Run by ``bench_servo_first_periods`` (bench/servo_bench.py) as a child process with empty
numba and generated-code caches (``NUMBA_CACHE_DIR``, ``COOP_KINEMATICS_CACHE_DIR``: a
machine that never ran the package). It builds the servo exactly as ``cooperative_servo``
does from its parameters (``servo_for_pair``: the 3TR + 2R pair, their collision shapes, the
demo's limits with the tool's slides widened to +-1 m), which warms every kernel, collects
and freezes the heap as ``run_node_main`` does, and only then starts its clock: it steps the
servo on the simulated robots (``q += qd dt``) through idle, a part-frame and a tool-frame
twist, pose targets (feedforward), a twist that drives the spindle into the part robot's
table (``collision_slowing`` / ``collision_halt``), a twist into the tool's position limits
(``joint_bound``), the spindle put deep inside the table (dampers that no velocity within the
limits meets: the solve's stop branches), the command's expiry (``halting``) and stale
states, timing each period; then the same again on a second servo (every branch now taken
before: the reference under the same load). Prints one JSON line: the longest period of the
first pass (s), its phase, the second pass's longest and its value in that phase, each pass's
largest CPU time of a period (this thread's: what a compile would cost, whatever the
machine's load), the states seen, the publish period.
"""

from __future__ import annotations

import gc
import json
import time

import numpy as np

from coop_kinematics import load_robot
from coop_kinematics.ros.servo_demo import DEMO_LIMITS, PART_BASE
from coop_kinematics.ros.servo_parameters import PARAMETERS, servo_for_pair
from coop_kinematics.servo import CommandFrame, PoseCommand, TwistCommand
from coop_kinematics.servo.parameters import joint_limits

PERIOD = 0.01
# the spindle 37.9 mm deep in the table (the demo's stall of issue 20): the dampers ask for
# more than the velocity limits give, so the solve ends in its stop branches
INSIDE_THE_TABLE = np.array([-0.107, 0.528, 0.379, 0.1, 0.6, 0.2])


def scenario(servo) -> tuple[dict[str, float], set[str]]:
    """Step ``servo`` through every branch (module docstring): each phase's longest period
    (s) and the states seen."""
    now = 10**12
    q = np.array([0.0, 0.45, 0.30, 0.1, 0.6, 0.2])
    worst: dict[str, float] = {}
    states: set[str] = set()

    def run(phase: str, periods: int, command=None, live: bool = True) -> None:
        nonlocal now, q
        for _ in range(periods):
            if command is not None:
                servo.accept(command(now), now)
            started, cpu = time.perf_counter(), time.thread_time()
            step = servo.step(now, q[:4], q[4:], live)
            elapsed = time.perf_counter() - started
            worst[phase] = max(worst.get(phase, 0.0), elapsed)
            worst["cpu"] = max(worst.get("cpu", 0.0), time.thread_time() - cpu)
            states.add(step.state.value)
            q = q + step.qd * PERIOD
            now += round(PERIOD * 1e9)

    def twist(values_, frame=CommandFrame.PART):
        return lambda stamp: TwistCommand(stamp, frame, np.array(values_, dtype=float))

    run("idle", 5)
    run("part-frame twist", 30, twist([0.01, 0.0, 0.0, 0.0, 0.0, 0.05]))
    run("tool-frame twist", 30, twist([0.0, 0.01, 0.0, 0.0, 0.0, 0.0], CommandFrame.TOOL))
    pose, _ = servo.relative_state(q[:4], q[4:])
    target = np.array(pose)

    def moving_target(stamp: int) -> PoseCommand:
        target[:3, 3] += 1e-4
        return PoseCommand(stamp, target.copy())

    run("pose targets", 30, moving_target)
    run("toward the table (collision)", 300, twist([0.0, 0.07, -0.07, 0.0, 0.0, 0.0]))
    run("away", 100, twist([0.0, -0.1, 0.1, 0.0, 0.0, 0.0]))
    run("into the slides' limits", 500, twist([0.25, 0.0, 0.0, 0.0, 0.0, 0.0]))
    q = INSIDE_THE_TABLE.copy()  # where a stalled servo once left it: no damper can be met
    run("inside the table (the stop)", 30, twist([0.0, 0.07, -0.07, 0.0, 0.0, 0.0]))
    now += round(0.5 * 1e9)  # the command expires
    run("halting", 30)
    run("stale", 10, live=False)
    return worst, states


def main() -> None:
    values = {spec.name: spec.default for spec in PARAMETERS}
    values.update(DEMO_LIMITS)
    values.update(part_base_pose=PART_BASE, publish_period=PERIOD,
                  tool_lower_limits=[-1.0, -1.0, -1.0, -3.0],
                  tool_upper_limits=[1.0, 1.0, 1.0, 3.0])
    robots = {"tool": load_robot("3tr"), "part": load_robot("2r")}
    limits = {role: joint_limits(values, role, robot) for role, robot in robots.items()}
    servo = servo_for_pair(values, robots, limits)  # built and warmed
    gc.collect()  # as run_node_main does before the node spins: the clock starts now
    gc.freeze()
    first, states = scenario(servo)
    again, _ = scenario(servo_for_pair(values, robots, limits))  # every branch taken before
    cpu, again_cpu = first.pop("cpu"), again.pop("cpu")
    phase = max(first, key=first.get)
    print(json.dumps({"first_s": first[phase], "phase": phase,
                      "again_s": max(again.values()), "again_same_phase_s": again[phase],
                      "first_cpu_s": cpu, "again_cpu_s": again_cpu,
                      "states": sorted(states), "period_s": PERIOD}))


if __name__ == "__main__":
    main()
