"""Per-call costs of coop_kinematics.streams (the input side of the nodes and the analysis).

    nice -n 10 .venv/bin/python bench/streams.py [--robot 3tr] [--states 100000]

Prints one line per call: the least over repeats of the process CPU time per call (µs),
measured with timeit on prepared inputs, in this process (CPU time, and the least of
several runs, so that other processes on a shared machine inflate the figures less).
Inputs are what the callers hold: a name list and ``array.array('d')`` values as rclpy's
JointState gives, or numpy arrays. Per-input figures for the block calls divide a run's
time by its inputs. No assertion: figures for the report, and for ``make bench`` to turn
into ratios. Runs without numba too (``COOP_KINEMATICS_NO_NUMBA=1``).
"""

from __future__ import annotations

import argparse
import array
import time
import timeit
from collections.abc import Callable

import numpy as np

from coop_kinematics import load_robot
from coop_kinematics.jit import numba_enabled
from coop_kinematics.streams import (
    DerivativeEstimator,
    InputStamps,
    JointStateValidator,
    RobotStream,
    StalenessJudge,
    StampPairing,
)
from coop_kinematics.testing import joint_state

S = 1_000_000_000


def per_call_us(function: Callable[[], object], number: int, repeat: int = 7) -> float:
    """The least over ``repeat`` runs of the process CPU time of one call (µs)."""
    times = timeit.repeat(function, number=number, repeat=repeat, timer=time.process_time)
    return min(times) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="3tr")
    parser.add_argument("--states", type=int, default=100_000)
    args = parser.parse_args()
    robot = load_robot(args.robot)
    n = robot.n_joints
    names = list(robot.joint_names)
    rng = np.random.default_rng(0)
    positions = array.array("d", rng.normal(size=n) * 0.3)
    velocities = array.array("d", rng.normal(size=n))
    rows: list[tuple[str, float]] = []

    def row(label: str, us: float) -> None:
        rows.append((label, us))
        print(f"{us:9.3f} µs  {label}", flush=True)

    print(f"robot {robot.name} ({n} joints); numba: {numba_enabled()}")

    if numba_enabled():
        from numba import njit

        @njit(cache=False)
        def nothing(a: np.ndarray, b: np.ndarray) -> int:
            return 0

        a = np.zeros(3)
        row("reference: a compiled call with two array arguments", per_call_us(
            lambda: nothing(a, a), 200_000))

    validator = JointStateValidator(names)
    row("JointStateValidator.validate (array.array, with velocities)",
        per_call_us(lambda: validator.validate(names, positions, velocities), 100_000))
    row("JointStateValidator.validate (array.array, no velocities)",
        per_call_us(lambda: validator.validate(names, positions, ()), 100_000))
    np_pos, np_vel = np.frombuffer(positions), np.frombuffer(velocities)
    row("JointStateValidator.validate (numpy)",
        per_call_us(lambda: validator.validate(names, np_pos, np_vel), 100_000))

    estimator = DerivativeEstimator(n)
    q, qd = np.array(positions), np.array(velocities)
    stamp = [S]

    def estimate(with_velocity: bool) -> None:
        stamp[0] += 1_000_000
        estimator.update_arrays(stamp[0], q, qd if with_velocity else None)

    row("DerivativeEstimator.update_arrays (velocities given)",
        per_call_us(lambda: estimate(True), 200_000))
    row("DerivativeEstimator.update_arrays (from positions)",
        per_call_us(lambda: estimate(False), 200_000))

    stream = RobotStream(robot)

    def take() -> None:
        stamp[0] += 1_000_000
        stream.take(stamp[0], names, positions, velocities)

    def take_gathered() -> None:
        stamp[0] += 1_000_000
        stream.take_gathered(stamp[0], True)

    stream.validator.validate(names, positions, velocities)
    row("RobotStream.take (validate, estimate, evaluate, check)",
        per_call_us(take, 50_000))
    stream.validator.validate(names, positions, velocities)
    row("RobotStream.take_gathered (estimate, evaluate, check)",
        per_call_us(take_gathered, 50_000))
    evaluate = stream._evaluate_into
    row_buffer = stream.row
    row("  of which: the evaluator's evaluate_into alone",
        per_call_us(lambda: evaluate(q, qd, qd, row_buffer), 100_000))

    msg = joint_state(names, list(positions), list(velocities))

    def take_message() -> None:
        stamp[0] += 1_000_000
        stream.take(stamp[0], msg.name, msg.position, msg.velocity)

    row("RobotStream.take of the same JointState object (fields read)",
        per_call_us(take_message, 50_000))

    stamps_in = InputStamps(stream.counter, losses_from_stamps=False)
    row("InputStamps.resolve (stamped, no loss counting)",
        per_call_us(lambda: stamps_in.resolve(12345, 0), 500_000))
    counting = InputStamps(stream.counter, losses_from_stamps=True)

    def resolve_counting() -> None:
        stamp[0] += 1_000_000
        counting.resolve(stamp[0], 0)

    row("InputStamps.resolve (stamped, loss counting from stamps)",
        per_call_us(resolve_counting, 500_000))

    pairing = StampPairing(5_000_000)
    payload = np.zeros(stream.size)

    def offer_pair() -> None:  # one tool state waits, the part state pairs with it
        stamp[0] += 1_000_000
        pairing.offer(0, stamp[0], payload)
        pairing.offer(1, stamp[0] + 200_000, payload)

    row("StampPairing.offer (per state, alternating wait / pair)",
        per_call_us(offer_pair, 200_000) / 2)
    row("  payload copy: stream.row.copy()", per_call_us(lambda: row_buffer.copy(), 500_000))

    judge = StalenessJudge(0.25)
    now = [0.0]

    def arrive() -> None:
        now[0] += 0.001
        judge.arrived(0, now[0])

    row("StalenessJudge.arrived", per_call_us(arrive, 500_000))
    row("StalenessJudge.check (two robots)", per_call_us(lambda: judge.check(now[0]), 500_000))

    # blocks, for recordings: per input
    count = args.states
    block_stamps = S + np.arange(count, dtype=np.int64) * 1_000_000
    block_q = rng.normal(size=(count, n)) * 0.3
    block_qd = rng.normal(size=(count, n))
    chunk_estimator = DerivativeEstimator(n)
    row(f"DerivativeEstimator.update_chunk, per sample ({count} in one call)",
        per_call_us(lambda: chunk_estimator.update_chunk(block_stamps + 0, block_q, block_qd),
                    1, repeat=5) / count)
    row(f"JointStateValidator.validate_block, per input ({count})",
        per_call_us(lambda: validator.validate_block(names, block_q, block_qd), 1,
                    repeat=5) / count)
    offset = [0]
    for size in (8192, count):
        block_stream = RobotStream(robot)

        def blocks(size: int = size, block_stream: RobotStream = block_stream) -> None:
            offset[0] += 10 * S  # a gap: every run starts afresh (one restart per run)
            for start in range(0, count, size):
                block_stream.take_block(block_stamps[start:start + size] + offset[0], names,
                                        block_q[start:start + size],
                                        block_qd[start:start + size])

        row(f"RobotStream.take_block, per input (blocks of {size})",
            per_call_us(blocks, 1, repeat=5) / count)


if __name__ == "__main__":
    main()
