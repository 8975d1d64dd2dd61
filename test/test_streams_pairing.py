"""streams.pairing: the documented rule case by case, and what arrival order can change.

Every step of the rule with exact stamps and counters; then the arrival-order properties the
module docstring states: the docstring's example pairs the same in every order, swapping far
states never changes the pairs, and with unique candidates every order pairs the same
couples; last, two stand-in clocks at 1 kHz with jitter and bursts, also drifting apart
over 60 s (deterministic streams, no timing): at least 999 states in 1,000 paired.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from coop_kinematics.streams.pairing import PART, TOOL, StampPairing, pair_stamp


def test_a_state_within_skew_of_a_waiting_one_pairs_at_once():
    pairing = StampPairing(max_skew_ns=5)
    payload = object()
    assert pairing.offer(TOOL, 100, payload) is None
    assert (pairing.waiting(TOOL), pairing.waiting(PART)) == (1, 0)
    partner = pairing.offer(PART, 104, "p")
    assert partner[0] == 100 and partner[1] is payload  # payloads are handed back as given
    assert (pairing.waiting(TOOL), pairing.waiting(PART)) == (0, 0)
    assert (pairing.pairs_made, pairing.last_skew_ns, pairing.largest_skew_ns) == (1, 4, 4)
    assert pairing.offer(PART, 200, "p") is None
    assert pairing.offer(TOOL, 199, "t") == (200, "p")
    assert (pairing.pairs_made, pairing.last_skew_ns, pairing.largest_skew_ns) == (2, 1, 4)
    assert pairing.unpaired == [0, 0] and pairing.closest_miss_ns is None
    assert pair_stamp(199, 200) == pair_stamp(200, 199) == 200


def test_the_skew_bound_is_inclusive():
    pairing = StampPairing(max_skew_ns=5)
    pairing.offer(PART, 106, "p")
    assert pairing.offer(TOOL, 100, "t") is None  # 6 > 5: waits
    assert pairing.closest_miss_ns == 6
    assert pairing.offer(TOOL, 111, "t2") == (106, "p")  # exactly 5
    assert pairing.last_skew_ns == 5
    assert pairing.waiting_stamps(TOOL) == [100]
    assert pairing.offer(PART, 106, "q") is None  # 100 is dropped now: < 106 - 5
    assert pairing.unpaired == [1, 0]


def test_the_first_waiting_state_within_skew_is_the_partner():
    pairing = StampPairing(max_skew_ns=10)
    for stamp in (91, 96, 99, 104, 110):
        pairing.offer(PART, stamp, stamp)
    assert pairing.offer(TOOL, 100, "t") == (91, 91)  # not the nearest (99): nothing dropped
    assert pairing.unpaired == [0, 0] and pairing.last_skew_ns == 9
    assert pairing.waiting_stamps(PART) == [96, 99, 104, 110]
    pairing.offer(PART, 120, 120)
    assert pairing.offer(TOOL, 125, "t") == (120, 120)  # 96..110 are < 115: dropped first
    assert pairing.unpaired == [0, 4]


def test_a_lag_that_persists_at_the_streams_spacing_goes_to_the_nearest():
    """Part every 10 ns; a tool state was lost, so each tool state's first candidate lags
    the nearest by a whole spacing. Three times running it still pairs the first (a burst
    of late tool states would need it); the fourth, its stamps having come at the spacing,
    the nearest, and the state skipped is dropped."""
    pairing = StampPairing(max_skew_ns=15)
    pairing.offer(PART, 3, "p3")
    partners = []
    for tool in (16, 26, 36, 46):
        pairing.offer(PART, tool - 3, f"p{tool - 3}")
        partners.append(pairing.offer(TOOL, tool, f"t{tool}"))
    assert partners == [(3, "p3"), (13, "p13"), (23, "p23"), (43, "p43")]
    assert pairing.unpaired == [0, 1] and pairing.waiting(PART) == 0


def test_a_robot_catching_up_keeps_pairing_the_first():
    """A tool late by three part periods publishes its missed states at once (stamped when
    sent, as the stand-ins do): each takes the oldest part state, so none is dropped."""
    pairing = StampPairing(max_skew_ns=50)
    assert pairing.offer(TOOL, 0, "t0") is None
    assert pairing.offer(PART, 2, "p2") == (0, "t0")
    for stamp in (12, 22, 32):
        pairing.offer(PART, stamp, f"p{stamp}")
    partners = [pairing.offer(TOOL, stamp, stamp) for stamp in (35, 36, 37)]
    assert partners == [(12, "p12"), (22, "p22"), (32, "p32")]
    assert pairing.unpaired == [0, 0] and pairing.pairs_made == 4


def test_a_tie_goes_to_the_first_arrived():
    pairing = StampPairing(max_skew_ns=5)
    pairing.offer(PART, 103, "late")
    pairing.offer(PART, 97, "early")  # arrival order, not stamp order
    assert pairing.offer(TOOL, 100, "t") == (103, "late")
    assert pairing.waiting_stamps(PART) == [97]
    assert pairing.unpaired == [0, 0]


def test_states_too_old_for_a_new_state_are_dropped_from_the_front():
    pairing = StampPairing(max_skew_ns=5)
    pairing.offer(PART, 10, "a")
    pairing.offer(PART, 94, "b")
    pairing.offer(PART, 96, "c")
    assert pairing.offer(TOOL, 100, "t") == (96, "c")  # 10 < 95 dropped, then 94 < 96's turn
    assert pairing.unpaired == [0, 2]
    pairing.offer(PART, 50, "d")  # a stamp that went back: behind newer ones it stays
    pairing.offer(PART, 200, "e")
    assert pairing.offer(TOOL, 150, "t2") is None  # 50 dropped (< 145); 200 is too far
    assert pairing.waiting_stamps(PART) == [200]
    assert pairing.unpaired == [0, 3]
    assert pairing.closest_miss_ns == 50


def test_a_waiting_state_older_than_the_other_robots_newest_is_dropped_by_the_next():
    pairing = StampPairing(max_skew_ns=5)
    assert pairing.offer(PART, 100, "p") is None
    assert pairing.offer(TOOL, 0, "t0") is None  # arrives late; the part is at 100 already
    assert pairing.waiting_stamps(TOOL) == [0]
    assert pairing.offer(TOOL, 1, "t1") is None  # 0 < 100 - 5: it can never pair
    assert pairing.waiting_stamps(TOOL) == [1] and pairing.unpaired == [1, 0]
    assert pairing.newest_stamp_ns(PART) == 100 and pairing.newest_stamp_ns(TOOL) == 1


def test_a_full_buffer_drops_its_oldest():
    pairing = StampPairing(max_skew_ns=5, buffer_limit=3)
    for stamp in (0, 100, 200, 300):
        assert pairing.offer(TOOL, stamp, stamp) is None
    assert pairing.waiting_stamps(TOOL) == [100, 200, 300]
    assert pairing.unpaired == [1, 0]


def test_drop_waiting_empties_one_robot_and_counts():
    pairing = StampPairing(max_skew_ns=5)
    for stamp in (0, 100, 200):
        pairing.offer(TOOL, stamp, stamp)
    assert pairing.drop_waiting(TOOL) == 3
    assert (pairing.waiting(TOOL), pairing.unpaired) == (0, [3, 0])
    assert pairing.drop_waiting(TOOL) == 0
    assert pairing.offer(PART, 201, "p") is None  # nothing left to pair with


def test_a_wider_skew_applies_from_the_next_offer():
    pairing = StampPairing(max_skew_ns=5)
    pairing.offer(TOOL, 100, "t")
    assert pairing.offer(PART, 108, "p") is None
    pairing.max_skew_ns = 10
    assert pairing.offer(TOOL, 112, "t2") == (108, "p")


def test_a_state_far_behind_the_other_robots_latest_is_late_and_never_pairs():
    # a link back after an outage: the part's queued states arrive behind the tool's latest
    pairing = StampPairing(max_skew_ns=5, late_limit_ns=500)
    pairing.offer(TOOL, 1_000, "t1000")
    pairing.offer(TOOL, 2_000, "t2000")  # waits
    assert pairing.offer(PART, 1_499, "p1499") is None  # 501 behind the tool's latest: late
    assert (pairing.late, pairing.unpaired, pairing.waiting(PART)) == ([0, 1], [0, 1], 0)
    assert pairing.offer(PART, 1_500, "p1500") is None  # 500 behind: not late, waits
    assert (pairing.late, pairing.unpaired) == ([0, 1], [1, 1])  # t1000 expired by it
    assert pairing.offer(PART, 2_003, "p2003") == (2_000, "t2000")  # caught up: pairs


def test_a_state_at_the_receivers_clock_neither_is_judged_late_nor_makes_others_late():
    # the node's zero-stamp rule (make fuzz found it): a tool input without a stamp is taken
    # at the node clock, far ahead of the header stamps; the part's stamped states must not
    # read as late next to it, or the pairs would depend on which topic is taken first
    pairing = StampPairing(max_skew_ns=5, late_limit_ns=500)
    assert pairing.offer(TOOL, 1_000, "t1000") is None
    assert pairing.offer(TOOL, 9_000_000, "clock", header_stamp=False) is None
    assert pairing.offer(PART, 1_002, "p1002") == (1_000, "t1000")
    assert pairing.late == [0, 0] and pairing.unpaired == [0, 0]
    # nor is it judged itself: far behind the part's latest, it still waits
    assert pairing.offer(PART, 20_000_000, "p") is None
    assert pairing.offer(TOOL, 2_000, "clock2", header_stamp=False) is None
    assert pairing.late == [0, 0] and pairing.waiting(TOOL) == 1  # ("clock" expired)
    # the same states all stamped: the part's state is late next to the tool's latest
    stamped = StampPairing(max_skew_ns=5, late_limit_ns=500)
    stamped.offer(TOOL, 1_000, "t1000")
    stamped.offer(TOOL, 9_000_000, "t")
    assert stamped.offer(PART, 1_002, "p1002") is None
    assert stamped.late == [0, 1]


def test_lateness_is_judged_against_the_latest_state_not_the_largest():
    # both robots' clocks jump 10 s back: the tool's latest is then behind its largest stamp,
    # and the part's first state after the jump still pairs
    pairing = StampPairing(max_skew_ns=5, late_limit_ns=500)
    pairing.offer(TOOL, 10_000_000, "old")
    pairing.offer(TOOL, 100, "t100")
    assert pairing.offer(PART, 102, "p102") == (100, "t100")
    assert pairing.late == [0, 0]


def test_without_a_late_limit_nothing_is_late():
    pairing = StampPairing(max_skew_ns=5)
    pairing.offer(TOOL, 10_000, "t")
    assert pairing.offer(PART, 0, "p") is None
    assert (pairing.late, pairing.waiting(PART)) == ([0, 0], 1)


@pytest.mark.parametrize(("skew", "limit", "late"), [(-1, 1, None), (0, 0, None), (0, 1, -1)])
def test_invalid_settings_are_refused(skew, limit, late):
    with pytest.raises(ValueError):
        StampPairing(skew, limit, late)


def _pairs(arrivals, skew, buffer_limit=10_000):
    """Feed (robot, stamp) arrivals; the set of (tool stamp, part stamp) pairs."""
    pairing = StampPairing(skew, buffer_limit)
    pairs = set()
    for robot, stamp in arrivals:
        partner = pairing.offer(robot, stamp, stamp)
        if partner is not None:
            pairs.add((stamp, partner[0]) if robot == TOOL else (partner[0], stamp))
    return pairs, pairing


def test_the_first_arrived_candidate_pairs_in_every_order_of_the_docstrings_example():
    ms = 1_000_000
    tool, part = [0], [-3 * ms, 2 * ms]
    for order in set(itertools.permutations([TOOL, PART, PART])):
        queues = {TOOL: iter(tool), PART: iter(part)}
        pairs, pairing = _pairs([(robot, next(queues[robot])) for robot in order], 5 * ms)
        assert pairs == {(0, -3 * ms)} and pairing.unpaired == [0, 0], order


def _streams(draw, min_step):
    skew = draw(st.integers(0, 12))
    steps = st.lists(st.integers(max(1, min_step(skew)), 25), min_size=1, max_size=25)
    tool = list(itertools.accumulate(draw(steps), initial=draw(st.integers(0, 30))))
    part = list(itertools.accumulate(draw(steps), initial=draw(st.integers(0, 30))))
    return skew, tool, part


def _interleave(draw, tool, part):
    order = draw(st.permutations([TOOL] * len(tool) + [PART] * len(part)))
    queues = {TOOL: iter(tool), PART: iter(part)}
    return [(robot, next(queues[robot])) for robot in order]


@given(st.data())
def test_swapping_states_that_are_not_close_never_changes_the_pairs(data):
    skew, tool, part = _streams(data.draw, lambda skew: 1)
    arrivals = _interleave(data.draw, tool, part)
    swapped = list(arrivals)
    for i in data.draw(st.lists(st.integers(0, len(arrivals) - 2), max_size=60)):
        (ra, ta), (rb, tb) = swapped[i], swapped[i + 1]
        if ra != rb and abs(ta - tb) > skew:  # far: the documented condition allows it
            swapped[i], swapped[i + 1] = swapped[i + 1], swapped[i]
    pairs, first = _pairs(arrivals, skew)
    again, second = _pairs(swapped, skew)
    assert pairs == again
    assert first.pairs_made == second.pairs_made
    # every state is paired, dropped or still waiting, in both
    for pairing in (first, second):
        for robot, stamps in ((TOOL, tool), (PART, part)):
            assert pairing.pairs_made + pairing.unpaired[robot] + pairing.waiting(robot) == len(
                stamps)


@given(st.data())
def test_with_unique_candidates_every_order_pairs_exactly_the_close_couples(data):
    skew, tool, part = _streams(data.draw, lambda skew: 2 * skew + 1)
    couples = {(t, p) for t in tool for p in part if abs(t - p) <= skew}
    for _ in range(3):
        pairs, _ = _pairs(_interleave(data.draw, tool, part), skew)
        assert pairs == couples


def test_a_state_stamped_by_the_receivers_clock_is_neither_judged_late_nor_a_reference():
    # the cooperation node's rule since main's 7fdd998: the late rule compares header stamps
    judged = StampPairing(max_skew_ns=5, late_limit_ns=10)
    judged.offer(TOOL, 1_000, "t")
    assert judged.offer(PART, 50, "p") is None and judged.late == [0, 1]  # header stamp: late
    pairing = StampPairing(max_skew_ns=5, late_limit_ns=10)
    pairing.offer(TOOL, 1_000, "t")
    assert pairing.offer(PART, 50, "clock", header_stamp=False) is None
    assert pairing.late == [0, 0] and pairing.waiting_stamps(PART) == [50]  # not judged
    # nor does its (clock) stamp become the part's latest: a tool state far behind it pairs
    assert pairing.offer(TOOL, 48, "t48") == (50, "clock")
    assert pairing.late == [0, 0]


# -- two independent 1 kHz clocks, as the benchmark's stand-ins produce them ---------------

MS = 1_000_000


def _stand_in_stamps(rng, count: int, phase_ns: int, lost: float = 0.0,
                     drift_ppm: float = 0.0) -> list[int]:
    """What bench/joint_publisher.py stamps: paced against deadlines k periods + phase,
    stamped with the clock when it publishes; now and then it is held up (0.5-3 periods) and
    then publishes its missed states back to back; ``lost`` of the states never arrive. The
    period is 1 ms on the stamping clock, or ``drift_ppm`` off it: a robot whose control
    loop runs on its own timer, stamped by the synchronised clock."""
    stamps, clock = [], phase_ns
    period = MS * (1.0 + drift_ppm * 1e-6)
    for k in range(count):
        deadline = phase_ns + int(k * period)
        if rng.random() < 0.03:
            clock = max(clock, deadline) + int(rng.uniform(0.5, 3.0) * MS)
        clock = max(clock, deadline) + int(abs(rng.normal(0.0, 30_000)))
        stamps.append(clock)
        clock += 10_000
    return [s for s in stamps if rng.random() >= lost]


def _arrivals(rng, tool: list[int], part: list[int]) -> list[tuple[int, int]]:
    """Delivery: each topic in its own order after a random delay; now and then the node is
    held up for 2-8 ms and then takes what queued meanwhile one topic after the other."""
    events = []
    for robot, stamps in ((TOOL, tool), (PART, part)):
        arrival = 0
        for stamp in stamps:
            arrival = max(arrival, stamp + int(rng.exponential(200_000)))
            events.append((arrival, robot, stamp))
    events.sort()
    order, i = [], 0
    while i < len(events):
        if rng.random() < 0.01:
            end = events[i][0] + int(rng.uniform(2.0, 8.0) * MS)
            j = i
            while j < len(events) and events[j][0] < end:
                j += 1
            first = int(rng.integers(2))
            order += sorted(events[i:j], key=lambda e: (e[1] != first, e[0]))
            i = j
        else:
            order.append(events[i])
            i += 1
    return [(robot, stamp) for _, robot, stamp in order]


def _pair_all(arrivals: list[tuple[int, int]]) -> tuple[StampPairing, list[int]]:
    pairing = StampPairing(max_skew_ns=5 * MS)  # the cooperation node's default
    skews, used = [], set()
    for robot, stamp in arrivals:
        partner = pairing.offer(robot, stamp, (robot, stamp))
        if partner is not None:
            assert partner[1] not in used and partner[1][0] == 1 - robot  # each state once
            used.add(partner[1])
            skews.append(abs(partner[0] - stamp))
    return pairing, skews


@pytest.mark.parametrize("seed", range(4))
def test_two_stand_in_clocks_with_jitter_and_bursts_pair_all_but_one_in_a_thousand(seed):
    """20,000 states each, phases apart by anything in a period, bursts on both sides (the
    benchmark's 60 s run lost 6 % to the nearest-partner rule: a burst of one robot made
    its states take a later partner than their own and dropped the one between)."""
    rng = np.random.default_rng(seed)
    count = 20_000
    tool = _stand_in_stamps(rng, count, 0)
    part = _stand_in_stamps(rng, count, int(rng.integers(0, MS)))
    pairing, skews = _pair_all(_arrivals(rng, tool, part))
    assert pairing.pairs_made >= 0.999 * count
    assert pairing.pairs_made + pairing.unpaired[TOOL] + pairing.waiting(TOOL) == count
    assert max(skews) <= 5 * MS and sum(skews) / len(skews) < 0.75 * MS


@pytest.mark.parametrize("seed", range(2))
def test_after_lost_states_the_pairs_come_back_to_the_nearest(seed):
    """One part state in 500 never arrives: each loss costs its tool state, and the lag it
    leaves does not stay (pairing the oldest for ever would drift to 5 ms: mean > 1.5 ms)."""
    rng = np.random.default_rng(100 + seed)
    count = 20_000
    tool = _stand_in_stamps(rng, count, 0)
    part = _stand_in_stamps(rng, count, int(rng.integers(0, MS)), lost=0.002)
    pairing, skews = _pair_all(_arrivals(rng, tool, part))
    lost = count - len(part)
    assert pairing.pairs_made >= 0.999 * count - lost
    assert sum(skews) / len(skews) < 0.75 * MS


@pytest.mark.parametrize("seed", range(2))
def test_two_drifting_1khz_clocks_over_60_s_pair_all_but_one_in_a_thousand(seed):
    """Issue 21's end-to-end target at 1 kHz x 2 without the machine: 60 s of two robots
    whose loops run on independent timers up to 100 ppm apart (their phase slides through
    several periods over the run), stamp jitter, bursts after hold-ups, and delivery as a
    node takes it (delays, and now and then one topic's queue before the other's).
    At least 99.9 % of the states pair; a state is in at most one pair, every pair is within
    the skew, and every state is counted: paired, dropped unpaired, or still waiting."""
    rng = np.random.default_rng(200 + seed)
    count = 60_000
    drift_tool, drift_part = rng.uniform(20.0, 100.0) * np.array([1.0, -1.0]) * (-1) ** seed
    tool = _stand_in_stamps(rng, count, 0, drift_ppm=drift_tool)
    part = _stand_in_stamps(rng, count, int(rng.integers(0, MS)), drift_ppm=drift_part)
    # the phase slides by the drift difference: 2.4-12 ms over the run, several periods
    assert abs((tool[-1] - tool[0]) - (part[-1] - part[0])) > 2 * MS
    pairing, skews = _pair_all(_arrivals(rng, tool, part))
    assert pairing.pairs_made >= 0.999 * count
    for robot in (TOOL, PART):
        assert pairing.pairs_made + pairing.unpaired[robot] + pairing.waiting(robot) == count
    assert max(skews) <= 5 * MS and sum(skews) / len(skews) < 0.75 * MS
