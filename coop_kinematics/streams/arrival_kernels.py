"""The per-arrival rules of the input side, compiled, on state arrays the classes own.

What happens at each input (its stamp), at each accepted state (staleness, pairing) and at
each staleness check is a few integer or float operations, but in Python each costs a
microsecond of interpreter per call: a recording of ten minutes at 1 kHz holds 1.2 million
arrivals. So each rule is one function here, compiled by numba when it is enabled
(:func:`coop_kinematics.jit.compiled`, the package's one switch; without numba
the same Python runs, on the same arrays, with the same numbers):

- ``gap_*``: :class:`~coop_kinematics.streams.counting.StampGapCounter` (its docstring has
  the rule), ``stamp_take`` :class:`~coop_kinematics.streams.counting.InputStamps` (the
  zero-stamp rule), ``stamp_take_block`` the same over a block of stamps;
- ``staleness_*``: :class:`~coop_kinematics.streams.staleness.StalenessJudge`;
- ``pairing_*``: :class:`~coop_kinematics.streams.pairing.StampPairing`;
- ``replay_arrivals``: a block of recorded arrivals through those same functions in the
  ``cooperation`` node's order (before each arrival the staleness checks that fall due,
  each dropping the waiting states of a robot that turns stale; then, for an accepted
  state, ``arrived`` and ``offer``), what the offline analysis runs.

The classes call these functions one event at a time (the nodes) and the analysis calls
``stamp_take_block`` and ``replay_arrivals`` over blocks: the same code, so the same
numbers, bit for bit (test/test_streams_arrival_kernels.py).

Numbers: stamps and stamp differences are int64, compared as integers; where the Python
rule compared an integer with a float (``dt > max_gap_ns``, a log time against a check
time) the float is turned into the integer bound that gives the same answer (``d > x``
for an integer ``d`` is ``d > floor(x)``, ``d >= x`` is ``d >= ceil(x)``); the stamp-gap
rule's other comparisons of a step with a float are those of Python for steps below 2^53
ns (104 days; ``estimator_max_gap`` allows at most an hour).

State layouts (indices below): stamp gaps ``gi`` int64[5], ``gf`` float64[4]; staleness
``si`` int64[1 + 3n], ``sf`` float64[4 + 2n] for n robots; pairing ``pi`` int64[32] and the
two robots' queues of waiting states, rings of ``capacity`` stamps ``qs`` and payload ids
``qp`` (int64[2, capacity]). A waiting state's payload id is the number of states of its
robot that waited before it: the queue always holds the robot's latest waiting states (they
join at the back and leave at the front), so ``id % capacity`` names a slot no other state
in the queue holds.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from coop_kinematics.jit import compiled

__all__ = [
    "DROPPED",
    "PAIRED",
    "WAITS",
    "floor_bound",
    "gap_observe",
    "gap_reset",
    "pairing_drop_waiting",
    "pairing_offer",
    "prepare",
    "replay_arrivals",
    "stamp_take",
    "stamp_take_block",
    "staleness_arrived",
    "staleness_check",
]

_INT64_MAX = 9223372036854775807

# -- stamp gaps: gi = [last stamp, has last, steps seen (n), zero stamps, max gap floor],
#    gf = [avg, dev, excess, max gap (ns, float)]
G_LAST, G_HAS_LAST, G_N, G_ZERO_STAMPS, G_MAX_GAP_FLOOR = range(5)
G_AVG, G_DEV, G_EXCESS, G_MAX_GAP = range(4)


def floor_bound(value: float) -> int:
    """The integer bound ``b`` with ``d > value`` exactly when ``d > b`` for integers d."""
    if value >= 9.2e18:
        return _INT64_MAX
    if value <= -9.2e18:
        return -_INT64_MAX
    return math.floor(value)


@compiled
def gap_reset(gi, gf):  # pragma: no cover - numba or plain
    """StampGapCounter.reset: forget the stream (nothing pending is counted)."""
    gi[G_HAS_LAST] = 0
    gi[G_N] = 0
    gf[G_EXCESS] = 0.0


@compiled
def gap_observe(gi, gf, stamp_ns, single_publisher):  # pragma: no cover - numba or plain
    """StampGapCounter.observe: take one stamp (ns); returns the inputs lost before it."""
    if gi[G_HAS_LAST] == 0:
        gi[G_LAST] = stamp_ns
        gi[G_HAS_LAST] = 1
        return 0
    last = gi[G_LAST]
    gi[G_LAST] = stamp_ns
    dt = stamp_ns - last
    if dt <= 0 or dt > gi[G_MAX_GAP_FLOOR] or not single_publisher:
        gi[G_N] = 0
        gf[G_EXCESS] = 0.0
        return 0
    n = gi[G_N]
    if n == 0:
        gf[G_AVG] = float(dt)
        gf[G_DEV] = 0.25 * dt
        gi[G_N] = 1
        return 0
    avg = gf[G_AVG]
    lost = 0
    excess = gf[G_EXCESS]
    if excess:
        if dt < 0.75 * avg:  # catching up after a late input: not lost
            excess += dt - avg
            gf[G_EXCESS] = excess if excess > 0.5 * avg else 0.0
            return 0
        gf[G_EXCESS] = 0.0
        lost = int(excess / avg + 0.5)
    if dt > 1.5 * avg and dt > avg + 4.0 * gf[G_DEV]:
        gf[G_EXCESS] = dt - avg
        return lost
    err = dt - avg
    gf[G_DEV] += ((err if err >= 0 else -err) - gf[G_DEV]) * 0.0625
    if n < 16:
        gf[G_AVG] = avg + err / (n + 1)
        gi[G_N] = n + 1
    elif dt >= 0.5 * avg:  # a short step (jitter) must not drag the mean down
        gf[G_AVG] = avg + err * 0.0625
    return lost


@compiled
def stamp_take(gi, gf, header_stamp_ns, losses_from_stamps, single_publisher
               ):  # pragma: no cover - numba or plain
    """InputStamps.resolve without the clock: -1 for a zero stamp (counted; the stamp-gap
    counter restarts), else the inputs its stamp says were lost before it (0 when
    ``losses_from_stamps`` is off)."""
    if header_stamp_ns == 0:
        if losses_from_stamps:
            gap_reset(gi, gf)
        gi[G_ZERO_STAMPS] += 1
        return -1
    if losses_from_stamps:
        return gap_observe(gi, gf, header_stamp_ns, single_publisher)
    return 0


@compiled
def stamp_take_block(gi, gf, header_stamps, now_ns, losses_from_stamps, single_publisher,
                     out):  # pragma: no cover - numba or plain
    """:func:`stamp_take` over a block: ``out[k]`` the stamp input k is taken at (its header
    stamp, or ``now_ns[k]`` for a zero one); returns the inputs lost (summed)."""
    lost = 0
    for k in range(header_stamps.shape[0]):
        result = stamp_take(gi, gf, header_stamps[k], losses_from_stamps, single_publisher)
        if result < 0:
            out[k] = now_ns[k]
        else:
            out[k] = header_stamps[k]
            lost += result
    return lost


# -- staleness: si = [has last call, state per robot (0 waiting, 1 live, 2 stale),
#    stale events per robot, has an arrival per robot],
#    sf = [timeout, stall, awake, last call, arrival awake per robot, last arrival per robot]
S_HAS_LAST_CALL = 0
S_TIMEOUT, S_STALL, S_AWAKE, S_LAST_CALL = range(4)
WAITING, LIVE, STALE = range(3)


@compiled
def staleness_arrived(si, sf, robot, now_s):  # pragma: no cover - numba or plain
    """StalenessJudge.arrived: an accepted input of ``robot`` at ``now_s``; True when the
    robot was stale (back)."""
    n = (si.shape[0] - 1) // 3
    if si[S_HAS_LAST_CALL] == 0:
        sf[S_LAST_CALL] = now_s
        si[S_HAS_LAST_CALL] = 1
    elif now_s > sf[S_LAST_CALL]:
        gap = now_s - sf[S_LAST_CALL]
        sf[S_LAST_CALL] = now_s
        sf[S_AWAKE] += gap if gap <= sf[S_STALL] else sf[S_STALL]
    sf[4 + robot] = sf[S_AWAKE]
    sf[4 + n + robot] = now_s
    si[1 + 2 * n + robot] = 1
    was_stale = si[1 + robot] == STALE
    si[1 + robot] = LIVE
    return was_stale


@compiled
def staleness_check(si, sf, now_s, turned):  # pragma: no cover - numba or plain
    """StalenessJudge.check: the robots that turn stale at ``now_s`` go to ``turned[:k]``
    (int64, at least n long); returns k."""
    n = (si.shape[0] - 1) // 3
    if si[S_HAS_LAST_CALL] == 0:
        sf[S_LAST_CALL] = now_s
        si[S_HAS_LAST_CALL] = 1
    else:
        gap = now_s - sf[S_LAST_CALL]
        if not gap <= 0.0:  # a clock that did not move (or went back): no time passes
            sf[S_LAST_CALL] = now_s
            if gap > sf[S_STALL]:
                sf[S_AWAKE] += sf[S_STALL]
                return 0  # the process itself stalled: what queued meanwhile is not taken
            sf[S_AWAKE] += gap
    count = 0
    awake = sf[S_AWAKE]
    for robot in range(n):
        if si[1 + robot] == LIVE and awake - sf[4 + robot] > sf[S_TIMEOUT]:
            si[1 + robot] = STALE
            si[1 + n + robot] += 1
            turned[count] = robot
            count += 1
    return count


# -- pairing: pi = [max skew, buffer limit, late limit, has late limit, last stamp x2,
#    has last x2, newest x2, pairs made, unpaired x2, late x2, last skew, has last skew,
#    largest skew, closest miss, has closest miss, queue head x2, queue length x2,
#    states enqueued x2 (the next payload id), previous offered stamp x2, has previous x2,
#    lag run x2 (offers in a row whose partner, by step 2, lagged the nearest)]
(P_SKEW, P_LIMIT, P_LATE_LIMIT, P_HAS_LATE_LIMIT, P_LAST, _P_LAST1, P_HAS_LAST, _P_HAS_LAST1,
 P_NEWEST, _P_NEWEST1, P_PAIRS, P_UNPAIRED, _P_UNPAIRED1, P_LATE, _P_LATE1, P_LAST_SKEW,
 P_HAS_LAST_SKEW, P_LARGEST_SKEW, P_CLOSEST_MISS, P_HAS_CLOSEST_MISS, P_HEAD, _P_HEAD1,
 P_LENGTH, _P_LENGTH1, P_ENQUEUED, _P_ENQUEUED1, P_PREVIOUS, _P_PREVIOUS1, P_HAS_PREVIOUS,
 _P_HAS_PREVIOUS1, P_LAG_RUN, _P_LAG_RUN1, P_SIZE) = range(33)
WAITS, PAIRED, DROPPED = range(3)
LAG_RUN = 3  # offers in a row that took a lagging first before step 2 takes the nearest


@compiled
def pairing_drop_waiting(pi, robot):  # pragma: no cover - numba or plain
    """StampPairing.drop_waiting: empty ``robot``'s queue (counted unpaired); how many."""
    count = pi[P_LENGTH + robot]
    pi[P_UNPAIRED + robot] += count
    pi[P_LENGTH + robot] = 0
    return count


@compiled
def pairing_offer(pi, qs, qp, robot, stamp_ns, header_stamp
                  ):  # pragma: no cover - numba or plain
    """StampPairing.offer (its docstring has the rule, steps 0-3). Returns ``(outcome,
    stamp, payload id)``: ``PAIRED`` with the partner's stamp and payload id; ``WAITS``
    with this state's own payload id (it joined the queue); ``DROPPED`` (late, step 0)."""
    capacity = qs.shape[1]
    other = 1 - robot
    if stamp_ns > pi[P_NEWEST + robot]:
        pi[P_NEWEST + robot] = stamp_ns
    # step 0: a state far behind the other robot's latest is stale (a late delivery)
    has_latest_other = pi[P_HAS_LAST + other] != 0
    latest_other = pi[P_LAST + other]
    if header_stamp:
        pi[P_LAST + robot] = stamp_ns
        pi[P_HAS_LAST + robot] = 1
    if (header_stamp and pi[P_HAS_LATE_LIMIT] != 0 and has_latest_other
            and latest_other - stamp_ns > pi[P_LATE_LIMIT]):
        pi[P_UNPAIRED + robot] += 1
        pi[P_LATE + robot] += 1
        return DROPPED, 0, 0
    skew = pi[P_SKEW]
    # the previous offered stamp of this robot, for step 2's "catching up"
    previous = pi[P_PREVIOUS + robot]
    has_previous = pi[P_HAS_PREVIOUS + robot] != 0
    lag_run = pi[P_LAG_RUN + robot]
    pi[P_PREVIOUS + robot] = stamp_ns
    pi[P_HAS_PREVIOUS + robot] = 1
    pi[P_LAG_RUN + robot] = 0
    # step 1: the other robot's states that no later state of this robot can pair with
    oldest_useful = stamp_ns - skew
    head = pi[P_HEAD + other]
    length = pi[P_LENGTH + other]
    while length > 0 and qs[other, head] < oldest_useful:
        head = (head + 1) % capacity
        length -= 1
        pi[P_UNPAIRED + other] += 1
    # step 2: the first waiting state within skew (arrival order) and the nearest one
    best = -1
    best_gap = 0
    first = -1
    first_gap = 0
    for k in range(length):
        gap = qs[other, (head + k) % capacity] - stamp_ns
        if gap < 0:
            gap = -gap
        if best < 0 or gap < best_gap:
            best = k
            best_gap = gap
        if first < 0 and gap <= skew:
            first = k
            first_gap = gap
    if first >= 0 and first != best:
        # the first, unless it lags the nearest by more than half the spacing after it for
        # the LAG_RUN + 1-th offer running, this one at about that spacing after the last
        spacing = (qs[other, (head + first + 1) % capacity]
                   - qs[other, (head + first) % capacity])
        significant = 2 * (first_gap - best_gap) > spacing
        step = 2 * (stamp_ns - previous)
        if not (significant and lag_run >= LAG_RUN and has_previous
                and spacing <= step <= 3 * spacing):
            best = first
            best_gap = first_gap
            pi[P_LAG_RUN + robot] = lag_run + 1 if significant else 0
    if best < 0 or best_gap > skew:
        pi[P_HEAD + other] = head
        pi[P_LENGTH + other] = length
        # step 3: wait
        if best >= 0:
            pi[P_CLOSEST_MISS] = best_gap
            pi[P_HAS_CLOSEST_MISS] = 1
        own_head = pi[P_HEAD + robot]
        own_length = pi[P_LENGTH + robot]
        expired = pi[P_NEWEST + other] - skew
        while own_length > 0 and qs[robot, own_head] < expired:
            own_head = (own_head + 1) % capacity
            own_length -= 1
            pi[P_UNPAIRED + robot] += 1
        if own_length >= pi[P_LIMIT]:
            own_head = (own_head + 1) % capacity
            own_length -= 1
            pi[P_UNPAIRED + robot] += 1
        slot = (own_head + own_length) % capacity
        payload = pi[P_ENQUEUED + robot]
        qs[robot, slot] = stamp_ns
        qp[robot, slot] = payload
        pi[P_HEAD + robot] = own_head
        pi[P_LENGTH + robot] = own_length + 1
        pi[P_ENQUEUED + robot] = payload + 1
        return WAITS, stamp_ns, payload
    # states older than the partner can only pair with older states of this robot,
    # which have had their chance
    at = (head + best) % capacity
    partner_stamp = qs[other, at]
    partner = qp[other, at]
    pi[P_UNPAIRED + other] += best
    pi[P_HEAD + other] = (at + 1) % capacity
    pi[P_LENGTH + other] = length - best - 1
    pi[P_PAIRS] += 1
    pi[P_LAST_SKEW] = best_gap
    pi[P_HAS_LAST_SKEW] = 1
    if best_gap > pi[P_LARGEST_SKEW]:
        pi[P_LARGEST_SKEW] = best_gap
    return PAIRED, partner_stamp, partner


@compiled
def replay_arrivals(roles, accepted, stamps, header, log_ns, seconds, clock, period_ns, si,
                    sf, pi, qs, qp, turned, pair_index, pair_stamp, pair_payload, wait_index,
                    wait_payload, stale_robot, stale_log_ns, counts
                    ):  # pragma: no cover - numba or plain
    """Recorded arrivals in order, as the ``cooperation`` node takes them.

    Arrival i: robot ``roles[i]`` (uint8) logged at ``log_ns[i]``, ``seconds[i]`` the
    staleness judge's clock then; ``accepted[i]`` by its stream at stamp ``stamps[i]``,
    ``header[i]`` when that is a header stamp (not the clock). Before it, every staleness
    check that falls due judges at its own time (check k at :func:`check_time` of
    ``clock = [start_ns, checks made]``, int64, updated here, and ``period_ns``) and empties
    the queue of a robot that turns stale; then an accepted state arrives
    (:func:`staleness_arrived`) and is offered (:func:`pairing_offer`). ``si, sf, pi, qs,
    qp``: the judge's and the pairing's state; ``turned``: int64 scratch of n robots.

    Outputs (written from 0; ``counts`` int64[3] says how many): per pair, the arrival that
    completed it, the partner's stamp and payload id (``pair_*``, as long as ``roles``); per
    waiting state, its arrival and payload id (``wait_*``); per stale event, the robot and
    the check's log time as ``int()`` of it (``stale_*``, len(roles) + n long: a robot turns
    stale at most once per silence, i.e. once before and once after each of its arrivals).
    """
    start_ns = clock[0]
    checks = clock[1]
    n_pairs = 0
    n_waits = 0
    n_stale = 0
    due = check_time(start_ns, checks, period_ns)
    bound = ceil_bound(due)
    for i in range(roles.shape[0]):
        log = log_ns[i]
        while log >= bound:  # the node's staleness timer, in log time
            k = staleness_check(si, sf, (due - start_ns) * 1e-9, turned)
            for j in range(k):
                pairing_drop_waiting(pi, turned[j])
                stale_robot[n_stale] = turned[j]
                stale_log_ns[n_stale] = int_of(due)
                n_stale += 1
            checks += 1
            due = check_time(start_ns, checks, period_ns)
            bound = ceil_bound(due)
        if not accepted[i]:
            continue
        robot = np.int64(roles[i])
        staleness_arrived(si, sf, robot, seconds[i])
        outcome, stamp, payload = pairing_offer(pi, qs, qp, robot, stamps[i], header[i])
        if outcome == PAIRED:
            pair_index[n_pairs] = i
            pair_stamp[n_pairs] = stamp
            pair_payload[n_pairs] = payload
            n_pairs += 1
        elif outcome == WAITS:
            wait_index[n_waits] = i
            wait_payload[n_waits] = payload
            n_waits += 1
    clock[1] = checks
    counts[0] = n_pairs
    counts[1] = n_waits
    counts[2] = n_stale


@compiled
def check_time(start_ns, checks, period_ns):  # pragma: no cover - numba or plain
    """The log time (ns, a float) of staleness check number ``checks``: ``start_ns +
    checks * period_ns`` as Python computes ``int + int * float`` (each int rounded to the
    nearest double first)."""
    return float(start_ns) + float(checks) * period_ns


@compiled
def ceil_bound(value):  # pragma: no cover - numba or plain
    """The integer bound ``b`` with ``d >= value`` exactly when ``d >= b`` for int64 d."""
    if value >= 9.2e18:
        return _INT64_MAX
    if value <= -9.2e18:
        return -_INT64_MAX
    return np.int64(math.ceil(value))


@compiled
def int_of(value):  # pragma: no cover - numba or plain
    """``int(value)`` of a float within int64 (truncation toward zero)."""
    return np.int64(value)


@functools.cache
def prepare() -> None:
    """Compile (or load from numba's cache) every kernel now, not at the first input."""
    gi, gf = np.zeros(5, dtype=np.int64), np.zeros(4)
    gap_reset(gi, gf)
    gap_observe(gi, gf, 1, True)
    stamp_take(gi, gf, 1, True, True)
    one = np.ones(1, dtype=np.int64)
    stamp_take_block(gi, gf, one, one, True, True, np.zeros(1, dtype=np.int64))
    si, sf = np.zeros(7, dtype=np.int64), np.zeros(8)
    turned = np.zeros(2, dtype=np.int64)
    staleness_arrived(si, sf, 0, 1.0)
    staleness_check(si, sf, 1.0, turned)
    pi = np.zeros(P_SIZE, dtype=np.int64)
    pi[P_LIMIT] = 1
    queue = np.zeros((2, 1), dtype=np.int64)
    pairing_offer(pi, queue, queue.copy(), 0, 1, True)
    pairing_drop_waiting(pi, 0)
    flags = np.ones(1, dtype=np.bool_)
    out = [np.zeros(3, dtype=np.int64) for _ in range(7)]
    replay_arrivals(np.zeros(1, dtype=np.uint8), flags, one, flags, one, np.ones(1),
                    np.zeros(2, dtype=np.int64), 1e9, si, sf, pi, queue, queue.copy(), turned,
                    *out, np.zeros(3, dtype=np.int64))
