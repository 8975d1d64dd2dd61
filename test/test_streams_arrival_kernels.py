"""The compiled per-arrival rules (streams/arrival_kernels.py) are the Python rules they
replaced, and a block of arrivals gives what the same arrivals give one at a time.

- Event by event against the plain Python of main before the rewrite (test/streams_reference.py):
  pairing, staleness, stamp gaps and the zero-stamp rule, on random sequences with repeated,
  backward and jumping stamps, zero stamps, queue overflows, drops and setting changes; every
  return value and every counter after every event.
- Block against one at a time, bit for bit: ``InputStamps.resolve_block`` against
  ``resolve`` per input, and ``arrival_kernels.replay_arrivals`` (what analyze_bag runs)
  against the node's calls per arrival (``StalenessJudge.check`` + ``drop_waiting`` at each
  check time, ``arrived`` + ``offer`` per accepted state), with the blocks cut anywhere.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from streams_reference import (
    ReferenceInputStamps,
    ReferenceStalenessJudge,
    ReferenceStampGapCounter,
    ReferenceStampPairing,
)

from coop_kinematics.streams import (
    InputCounter,
    InputStamps,
    StalenessJudge,
    StampGapCounter,
    StampPairing,
)
from coop_kinematics.streams import arrival_kernels as rules

# -- event by event against the Python rules -----------------------------------------------

_offer = st.tuples(st.just("offer"), st.integers(0, 1), st.integers(-40, 400), st.booleans())
_pairing_ops = st.lists(st.one_of(
    _offer, _offer, _offer, _offer, _offer, _offer,
    st.tuples(st.just("drop"), st.integers(0, 1)),
    st.tuples(st.just("skew"), st.integers(0, 30)),
    st.tuples(st.just("late"), st.one_of(st.none(), st.integers(0, 60)))), max_size=120)


def _pairing_view(pairing) -> tuple:
    return (pairing.pairs_made, list(pairing.unpaired), list(pairing.late),
            pairing.last_skew_ns, pairing.largest_skew_ns, pairing.closest_miss_ns,
            pairing.max_skew_ns, pairing.late_limit_ns,
            [pairing.waiting_stamps(r) for r in (0, 1)], [pairing.waiting(r) for r in (0, 1)],
            [pairing.newest_stamp_ns(r) for r in (0, 1)])


@settings(max_examples=400, deadline=None)
@given(skew=st.integers(0, 30), limit=st.integers(1, 6),
       late=st.one_of(st.none(), st.integers(0, 60)), ops=_pairing_ops)
def test_pairing_is_the_python_rule_event_by_event(skew, limit, late, ops):
    ours, theirs = StampPairing(skew, limit, late), ReferenceStampPairing(skew, limit, late)
    for k, op in enumerate(ops):
        if op[0] == "offer":
            _, robot, stamp, header = op
            payload = ("state", k)
            got = ours.offer(robot, stamp, payload, header_stamp=header)
            expected = theirs.offer(robot, stamp, payload, header_stamp=header)
            assert got == expected, (k, op)
            if got is not None:
                assert got[1] is expected[1]
        elif op[0] == "drop":
            assert ours.drop_waiting(op[1]) == theirs.drop_waiting(op[1])
        elif op[0] == "skew":
            ours.max_skew_ns = theirs.max_skew_ns = op[1]
        else:
            ours.late_limit_ns = theirs.late_limit_ns = op[1]
        assert _pairing_view(ours) == _pairing_view(theirs), (k, op)


_times = st.floats(-1.0, 3.0, allow_nan=False)
_staleness_ops = st.lists(st.one_of(
    st.tuples(st.just("arrived"), st.integers(0, 2), _times),
    st.tuples(st.just("arrived"), st.integers(0, 2), _times),
    st.tuples(st.just("check"), _times),
    st.tuples(st.just("check"), _times),
    st.tuples(st.just("check"), st.just(math.nan)),
    st.tuples(st.just("timeout"), st.floats(0.01, 1.0)),
    st.tuples(st.just("stall"), st.floats(0.01, 1.0))), max_size=120)


def _staleness_view(judge, now, robots=3) -> tuple:
    return ([judge.state(r) for r in range(robots)], list(judge.stale_events),
            list(judge.last_arrival_s), [judge.silence_s(r) for r in range(robots)],
            [judge.since_last_s(r, now) for r in range(robots)], judge.timeout_s,
            judge.stall_s)


@settings(max_examples=400, deadline=None)
@given(timeout=st.floats(0.01, 1.0), stall=st.one_of(st.none(), st.floats(0.01, 1.0)),
       ops=_staleness_ops)
def test_staleness_is_the_python_rule_event_by_event(timeout, stall, ops):
    ours = StalenessJudge(timeout, 3, stall)
    theirs = ReferenceStalenessJudge(timeout, 3, stall)
    now = 0.0
    for k, op in enumerate(ops):
        if op[0] == "arrived":
            _, robot, now = op
            assert ours.arrived(robot, now) == theirs.arrived(robot, now), (k, op)
        elif op[0] == "check":
            now = op[1]
            assert ours.check(now) == theirs.check(now), (k, op)
        elif op[0] == "timeout":
            ours.timeout_s = theirs.timeout_s = op[1]
        else:
            ours.stall_s = theirs.stall_s = op[1]
        got, expected = _staleness_view(ours, 1.5), _staleness_view(theirs, 1.5)
        assert str(got) == str(expected), (k, op)  # str: NaN == NaN


def _stamp_steps(draw_steps: list[int], start: int) -> list[int]:
    stamps, t = [], start
    for step in draw_steps:
        t += step
        stamps.append(0 if step == 7 else t)  # a step of 7 stands for a zero stamp
    return stamps


# steps: regular 10 ms with jitter, late inputs and their followers, gaps, repeats,
# backward steps, pauses beyond max_gap, zero stamps
_steps = st.lists(st.one_of(
    st.integers(9_000_000, 11_000_000), st.integers(9_000_000, 11_000_000),
    st.integers(9_000_000, 11_000_000), st.integers(2_000_000, 6_000_000),
    st.integers(15_000_000, 80_000_000), st.just(0), st.integers(-30_000_000, -1),
    st.integers(600_000_000, 900_000_000), st.just(7)), max_size=150)


@settings(max_examples=300, deadline=None)
@given(steps=_steps, max_gap=st.sampled_from([0.5, 0.05, 1e-6, 3600.0]),
       toggles=st.sets(st.integers(0, 149), max_size=6))
def test_stamp_gaps_and_zero_stamps_are_the_python_rules_event_by_event(steps, max_gap,
                                                                         toggles):
    stamps = _stamp_steps(steps, 1_700_000_000_000_000_000)
    ours, theirs = StampGapCounter(max_gap), ReferenceStampGapCounter(max_gap)
    for k, stamp in enumerate(stamps):
        if k in toggles:
            ours.single_publisher = theirs.single_publisher = not ours.single_publisher
        if stamp == 0:
            ours.reset()
            theirs.reset()
        else:
            assert ours.observe(stamp) == theirs.observe(stamp), k
        assert ours.mean_step_s == theirs.mean_step_s
    counter_a, counter_b = InputCounter(), InputCounter()
    a = InputStamps(counter_a, True, max_gap)
    b = ReferenceInputStamps(counter_b, True, max_gap)
    for k, stamp in enumerate(stamps):
        if k in toggles:
            a.stamp_gaps.single_publisher = b.stamp_gaps.single_publisher = (
                not a.stamp_gaps.single_publisher)
        assert a.resolve(stamp, lambda k=k: 5_000 + k) == b.resolve(stamp, lambda k=k: 5_000 + k)
        assert (counter_a.dropped, a.zero_stamps) == (counter_b.dropped, b.zero_stamps)


@settings(max_examples=200, deadline=None)
@given(steps=_steps, cuts=st.lists(st.integers(0, 150), max_size=8),
       losses=st.booleans())
def test_a_block_of_stamps_is_its_stamps_one_at_a_time(steps, cuts, losses):
    stamps = np.array(_stamp_steps(steps, 1_700_000_000_000_000_000), dtype=np.int64)
    now = 1_000 + np.arange(stamps.size, dtype=np.int64)
    one, block = InputStamps(InputCounter(), losses), InputStamps(InputCounter(), losses)
    expected = [one.resolve(int(s), int(t)) for s, t in zip(stamps, now, strict=True)]
    got = []
    edges = sorted({0, stamps.size, *(c for c in cuts if c <= stamps.size)})
    for lo, hi in itertools.pairwise(edges):
        got += block.resolve_block(stamps[lo:hi], now[lo:hi]).tolist()
    assert got == expected
    assert (block.counter.dropped, block.zero_stamps) == (one.counter.dropped, one.zero_stamps)


# -- a block of arrivals against the node's calls one at a time ----------------------------

def _arrivals(draw) -> dict[str, np.ndarray]:
    count = draw(st.integers(1, 300))
    roles = np.array(draw(st.lists(st.integers(0, 1), min_size=count, max_size=count)),
                     dtype=np.uint8)
    gaps = draw(st.lists(st.one_of(st.integers(0, 2_000_000), st.integers(0, 2_000_000),
                                   st.integers(100_000_000, 700_000_000)),
                         min_size=count, max_size=count))
    log_ns = 1_700_000_000_000_000_000 + np.cumsum(np.array(gaps, dtype=np.int64))
    jitter = draw(st.lists(st.integers(-3_000_000, 3_000_000), min_size=count,
                           max_size=count))
    stamps = log_ns - 300_000 + np.array(jitter, dtype=np.int64)
    accepted = np.array(draw(st.lists(st.booleans(), min_size=count, max_size=count)))
    accepted |= np.array(draw(st.lists(st.booleans(), min_size=count, max_size=count)))
    header = np.array(draw(st.lists(st.integers(0, 9), min_size=count, max_size=count))) != 0
    return {"roles": roles, "log_ns": log_ns, "stamps": stamps, "accepted": accepted,
            "header": header}


@st.composite
def _arrival_case(draw):
    return (_arrivals(draw), draw(st.integers(0, 5_000_000)), draw(st.integers(1, 8)),
            draw(st.sampled_from([0.25, 0.1, 0.04])),
            draw(st.lists(st.integers(0, 300), max_size=6)))


def _one_at_a_time(case: dict, skew: int, limit: int, timeout: float) -> tuple:
    """The node's calls, as analyze_bag made them before replay_arrivals (one per event)."""
    pairing = StampPairing(skew, limit, late_limit_ns=round(timeout * 1e9))
    judge = StalenessJudge(timeout)
    start = int(case["log_ns"][0])
    period_ns = min(0.05, timeout / 4.0) * 1e9
    checks = 0
    due = start + checks * period_ns
    waited = [0, 0]
    pairs, waits, stale = [], [], []
    for i in range(case["roles"].size):
        log = int(case["log_ns"][i])
        while log >= due:
            for robot in judge.check((due - start) * 1e-9):
                pairing.drop_waiting(robot)
                stale.append((robot, int(due)))
            checks += 1
            due = start + checks * period_ns
        if not case["accepted"][i]:
            continue
        robot = int(case["roles"][i])
        judge.arrived(robot, (log - start) * 1e-9)
        late_before = pairing.late[robot]
        partner = pairing.offer(robot, int(case["stamps"][i]), waited[robot],
                                bool(case["header"][i]))
        if partner is not None:
            pairs.append((i, partner[0], partner[1]))
        elif pairing.late[robot] == late_before:
            waits.append((i, waited[robot]))
            waited[robot] += 1
    return pairs, waits, stale, _pairing_view(pairing), _staleness_view(judge, 0.0, 2)


def _in_blocks(case: dict, skew: int, limit: int, timeout: float, cuts: list[int]) -> tuple:
    pairing = StampPairing(skew, limit, late_limit_ns=round(timeout * 1e9))
    judge = StalenessJudge(timeout)
    start = int(case["log_ns"][0])
    clock = np.array([start, 0], dtype=np.int64)
    period_ns = min(0.05, timeout / 4.0) * 1e9
    si, sf = judge.state_arrays
    pi, qs, qp = pairing.state_arrays
    pairs, waits, stale = [], [], []
    count = case["roles"].size
    edges = sorted({0, count, *(c for c in cuts if c <= count)})
    for lo, hi in itertools.pairwise(edges):
        part = {key: np.ascontiguousarray(value[lo:hi]) for key, value in case.items()}
        n = hi - lo
        out = [np.zeros(n, dtype=np.int64) for _ in range(5)]
        stale_robot, stale_log = np.zeros(n + 2, dtype=np.int64), np.zeros(n + 2, np.int64)
        counts = np.zeros(3, dtype=np.int64)
        seconds = (part["log_ns"] - start) * 1e-9
        rules.replay_arrivals(part["roles"], part["accepted"], part["stamps"], part["header"],
                              part["log_ns"], seconds, clock, period_ns, si, sf, pi, qs, qp,
                              np.zeros(2, dtype=np.int64), *out, stale_robot, stale_log,
                              counts)
        n_pairs, n_waits, n_stale = counts.tolist()
        pairs += [(lo + int(i), int(s), int(p)) for i, s, p in
                  zip(out[0][:n_pairs], out[1][:n_pairs], out[2][:n_pairs], strict=True)]
        waits += [(lo + int(i), int(p)) for i, p in
                  zip(out[3][:n_waits], out[4][:n_waits], strict=True)]
        stale += [(int(r), int(t)) for r, t in
                  zip(stale_robot[:n_stale], stale_log[:n_stale], strict=True)]
    return pairs, waits, stale, _pairing_view(pairing), _staleness_view(judge, 0.0, 2)


@settings(max_examples=100, deadline=None)  # 44 ms each: the Python rules, event by event
@given(case=_arrival_case())
def test_a_block_of_arrivals_is_the_nodes_calls_one_at_a_time(case):
    arrivals, skew, limit, timeout, cuts = case
    expected = _one_at_a_time(arrivals, skew, limit, timeout)
    got = _in_blocks(arrivals, skew, limit, timeout, cuts)
    assert str(got) == str(expected)


def test_the_bounds_turn_float_comparisons_into_integer_ones():
    for value in (0.5, -0.5, 3.0, 1.7e18 + 0.0, 2.0**53 + 2.0, -2.0**60, 1e19, -1e19):
        bound = rules.floor_bound(value)
        ceil = int(rules.ceil_bound(value))
        for d in (bound - 1, bound, bound + 1, ceil - 1, ceil, ceil + 1):
            if abs(d) < 2**63 - 2:
                assert (d > value) == (d > bound)
                assert (d >= value) == (d >= ceil)
