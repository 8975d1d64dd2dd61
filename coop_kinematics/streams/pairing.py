"""Pairing the accepted states of two robots by header stamp (the cooperation node's rule).

``StampPairing(max_skew_ns, buffer_limit)`` takes each robot's accepted states in the order
they arrive, ``offer(robot, stamp_ns, payload)`` (robot 0 = tool, 1 = part), and answers at
once: the partner ``(stamp_ns, payload)`` of the other robot when the state makes a pair,
else None (the state waits, or nothing it could pair with will come). Payloads are opaque:
the nodes store a copy of the robot's kinematics row, an offline replay a row number.

The rule (the ``cooperation`` node's). For a state s of robot R at stamp t, with O the other
robot and ``skew = max_skew_ns``:

0. Late states (only with ``late_limit_ns`` set; the node sets it to ``stale_timeout``): if
   O's latest offered state (its last, not its largest: a clock that jumps back on both
   robots pairs again) is stamped more than ``late_limit_ns`` after t, s is dropped at once,
   counted ``unpaired[R]`` and ``late[R]``. A network link that comes back delivers at once
   what it queued during an outage; such states are stale and must not pair with O's
   states that waited meanwhile (docs/deployment.md). The rule compares header stamps of
   one clock: a state offered with ``header_stamp=False`` (its stamp is the receiver's
   clock: the message was stamped zero) is neither judged by it nor becomes O's
   reference "latest", so that the outcome never depends on which robot's message was
   taken first.
1. O's waiting states at the front of its queue (arrival order) with stamps ``< t - skew``
   are dropped, counted ``unpaired[O]``: no later state of R can pair with them when R's
   stamps increase.
2. The partner is O's first waiting state (arrival order) within ``skew`` of t
   (``|stamp - t| <= skew``), with one exception below. O's states that wait in front of it
   are dropped (``unpaired[O]``), the partner leaves the queue, and the pair is returned.
   Its stamp, for the outputs, is the newer of the two (the caller's choice;
   ``pair_stamp``). Why the first and not the nearest: two robots at the same rate on two
   clocks have candidates about a period apart on both sides of t, and a robot that was
   held up publishes its missed states in a burst, stamped when sent. Taking the nearest
   then skips the first candidate, which the burst's next state needed: the
   benchmark's 60 s run at 1 kHz x 2 left 6 % of the states unpaired that way.
   The exception, so that a lag does not stay once a state was really lost: when the first
   lags the nearest (the waiting state nearest to t, first on a tie) by more than half the
   stamp spacing after the first, and R's last ``LAG_RUN`` (3) offers paired such a lagging
   first too, and R's stamp is between one and one and a half of that spacing after its
   previous (R is not catching up), the partner is the nearest.
3. Otherwise s waits: first R's own waiting states at the front with stamps
   ``< newest_O - skew`` (newest_O: O's newest stamp offered so far) are dropped
   (``unpaired[R]``), then, if R's queue holds ``buffer_limit`` states, its oldest is dropped
   (``unpaired[R]``), then s joins the queue. When a candidate was found but too far,
   ``closest_miss_ns`` records its distance.

``drop_waiting(robot)`` empties a robot's queue (``unpaired``), e.g. when it turns stale.
Counters: ``pairs_made``, ``unpaired[robot]`` (``late[robot]`` of them by step 0),
``last_skew_ns`` / ``largest_skew_ns`` (the stamp difference of the last / largest pair),
``closest_miss_ns``, ``waiting(robot)``.

Properties with respect to arrival order (what an offline replay can rely on):

- Decided at arrival, no added latency: a pair is returned by the ``offer`` of whichever of
  its two states arrives second; nothing waits for a better partner that might come later.
  A state pairs with a partner *already arrived* (step 2 says which).
- Deterministic: the pairs and counters are a function of the sequence of ``offer`` (robot,
  stamp) and ``drop_waiting`` calls, nothing else. A replay that offers the states in the
  same arrival order (and drops at the same points) reproduces the live pairs exactly,
  whatever the stamps (repeated, backwards, jumps).
- Order invariance (the precise condition). Suppose each robot's offered stamps strictly
  increase in its own order, no queue overflows (``buffer_limit``), nothing is dropped by
  ``drop_waiting`` and no state is late (step 0). Then two arrival orders (interleavings of
  the same two per-robot sequences) give the same pairs if every two states of different
  robots whose stamps differ by at most ``max_skew`` arrive in the same relative order in
  both. Proof sketch:
  such orders are linear extensions of one partial order (each robot's own order and the
  order of the close couples), so one turns into the other by swaps of adjacent arrivals a
  (robot A), b (robot B) that are not close, ``|t_a - t_b| > skew``; say
  ``t_a < t_b - skew``. Neither is a candidate for the other. b's step 1 (``< t_b - skew``)
  drops everything a's step 3 could drop. Arriving after b, a finds b at the back of B's
  queue, behind any partner of a, and b's step 3 drops only states a's step 1 drops. If a
  waits, no later state of B can pair with it, so whether b's step 1 drops it or a later
  arrival does, it stays unpaired. What can differ is when ``unpaired`` counts such a state
  (a later arrival may count it), and ``closest_miss_ns``.
- Unique candidates: if moreover each robot's consecutive stamps are more than
  ``2 max_skew`` apart (so that every state has at most one state of the other robot within
  ``max_skew``: 50 Hz streams with the default 5 ms, 100 Hz with less than 5 ms), then every
  such couple is paired and nothing else, in *every* arrival order: two couples cannot
  cross, so neither member of a couple is dropped before the other arrives.
- When a state has several candidates within ``max_skew`` (1 kHz streams and 5 ms), step 2
  takes the first arrived within skew, so the docstring's earlier example (tool at 0, part
  at -3 ms and +2 ms, skew 5 ms) pairs the tool with -3 in every arrival order. The proof
  sketch above is for step 2 without its exception; the exception looks at R's previous
  offers, and test/test_streams_pairing.py checks the property with it on random streams.
  A replay needs the live arrival order all the same (a recording's receive order is that
  order when the recorder and the node received the two topics in the same order).

Cost: ``offer`` is O(waiting states of the other robot), a few of them in steady state.
The rule runs compiled (:mod:`.arrival_kernels`: one function per event, the same for a
state at a time and for a block of recorded arrivals); the payloads stay here, in Python.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coop_kinematics.streams import arrival_kernels as rules

__all__ = ["PART", "ROLES", "TOOL", "StampPairing", "pair_stamp"]

TOOL, PART = 0, 1
ROLES = ("tool", "part")


def pair_stamp(stamp_a_ns: int, stamp_b_ns: int) -> int:
    """The stamp of a pair's outputs: the newer of its two states' stamps.

    Example:
        >>> pair_stamp(1_000, 1_004)
        1004
    """
    return stamp_a_ns if stamp_a_ns >= stamp_b_ns else stamp_b_ns


class StampPairing:
    """Pairs two robots' states by stamp at arrival (see the module docstring for the rule).

    Inputs: ``max_skew_ns`` the largest stamp difference within a pair (ns, >= 0; settable:
    applies from the next ``offer``), ``buffer_limit`` states kept waiting per robot (>= 1),
    ``late_limit_ns`` how far (ns) a state may be stamped behind the other robot's latest
    before it is dropped as late (None: never; settable).

    Example:
        >>> pairing = StampPairing(max_skew_ns=5)
        >>> pairing.offer(TOOL, 100, "t100") is None  # waits for a part state
        True
        >>> pairing.offer(PART, 103, "p103")  # the partner: (its stamp, its payload)
        (100, 't100')
        >>> pairing.pairs_made, pairing.last_skew_ns
        (1, 3)
    """

    __slots__ = ("_payloads", "_queue_payloads", "_queue_stamps", "_state", "buffer_limit")

    def __init__(self, max_skew_ns: int, buffer_limit: int = 64,
                 late_limit_ns: int | None = None) -> None:
        if max_skew_ns < 0:
            raise ValueError(f"max_skew_ns must be >= 0, got {max_skew_ns}")
        if buffer_limit < 1:
            raise ValueError(f"buffer_limit must be >= 1, got {buffer_limit}")
        if late_limit_ns is not None and late_limit_ns < 0:
            raise ValueError(f"late_limit_ns must be >= 0 or None, got {late_limit_ns}")
        # the rule runs in arrival_kernels.pairing_offer on these arrays (its layout there)
        self.buffer_limit = int(buffer_limit)
        self._state = np.zeros(rules.P_SIZE, dtype=np.int64)
        self._state[rules.P_LIMIT] = self.buffer_limit
        self._queue_stamps = np.zeros((2, self.buffer_limit), dtype=np.int64)
        self._queue_payloads = np.zeros((2, self.buffer_limit), dtype=np.int64)
        self._payloads: tuple[list[Any], list[Any]] = ([None] * self.buffer_limit,
                                                       [None] * self.buffer_limit)
        self.max_skew_ns = int(max_skew_ns)
        self.late_limit_ns = late_limit_ns
        rules.prepare()

    @property
    def max_skew_ns(self) -> int:
        """The largest stamp difference within a pair (ns; settable)."""
        return int(self._state[rules.P_SKEW])

    @max_skew_ns.setter
    def max_skew_ns(self, value: int) -> None:
        self._state[rules.P_SKEW] = int(value)

    @property
    def late_limit_ns(self) -> int | None:
        """How far (ns) a state may be stamped behind the other robot's latest (None: no
        limit; settable)."""
        return int(self._state[rules.P_LATE_LIMIT]) if self._state[rules.P_HAS_LATE_LIMIT] else None

    @late_limit_ns.setter
    def late_limit_ns(self, value: int | None) -> None:
        self._state[rules.P_HAS_LATE_LIMIT] = value is not None
        self._state[rules.P_LATE_LIMIT] = 0 if value is None else int(value)

    def _pair(self, base: int) -> list[int]:
        return [int(self._state[base]), int(self._state[base + 1])]

    @property
    def pairs_made(self) -> int:
        """Pairs returned so far."""
        return int(self._state[rules.P_PAIRS])

    @property
    def unpaired(self) -> list[int]:
        """States dropped without a partner, per robot (``late`` of them by step 0)."""
        return self._pair(rules.P_UNPAIRED)

    @property
    def late(self) -> list[int]:
        """States dropped at once as late (step 0), per robot."""
        return self._pair(rules.P_LATE)

    @property
    def last_skew_ns(self) -> int | None:
        """The stamp difference of the last pair (None before the first)."""
        return int(self._state[rules.P_LAST_SKEW]) if self._state[rules.P_HAS_LAST_SKEW] else None

    @property
    def largest_skew_ns(self) -> int:
        """The largest stamp difference of a pair so far (0 before the first)."""
        return int(self._state[rules.P_LARGEST_SKEW])

    @property
    def closest_miss_ns(self) -> int | None:
        """The distance of the last candidate found too far (None: none yet)."""
        state = self._state
        return int(state[rules.P_CLOSEST_MISS]) if state[rules.P_HAS_CLOSEST_MISS] else None

    def waiting(self, robot: int) -> int:
        """How many states of ``robot`` wait for a partner."""
        return int(self._state[rules.P_LENGTH + robot])

    def waiting_stamps(self, robot: int) -> list[int]:
        """The stamps of ``robot``'s waiting states, in arrival order."""
        head = int(self._state[rules.P_HEAD + robot])
        slots = (head + np.arange(self.waiting(robot))) % self.buffer_limit
        return self._queue_stamps[robot, slots].tolist()

    def newest_stamp_ns(self, robot: int) -> int:
        """The newest stamp ``robot`` has offered (0 before its first)."""
        return int(self._state[rules.P_NEWEST + robot])

    def drop_waiting(self, robot: int) -> int:
        """Drop every waiting state of ``robot`` (counted ``unpaired``); returns how many."""
        return int(rules.pairing_drop_waiting(self._state, robot))

    def offer(self, robot: int, stamp_ns: int, payload: Any,
              header_stamp: bool = True) -> tuple[int, Any] | None:
        """Offer an accepted state of ``robot`` (0 or 1) at ``stamp_ns`` (ns).

        ``header_stamp``: False when ``stamp_ns`` is the receiver's clock, not the message's
        stamp (a zero-stamped message): step 0 neither judges it nor takes it as this
        robot's latest. Returns the partner's ``(stamp_ns, payload)`` when this state makes a
        pair (it is then not kept), else None (it waits, or was dropped at once).
        """
        outcome, stamp, slot = rules.pairing_offer(self._state, self._queue_stamps,
                                                self._queue_payloads, robot, stamp_ns,
                                                header_stamp)
        if outcome == rules.WAITS:
            self._payloads[robot][slot % self.buffer_limit] = payload
            return None
        if outcome == rules.PAIRED:
            kept = self._payloads[1 - robot]
            at = slot % self.buffer_limit
            partner, kept[at] = kept[at], None
            return int(stamp), partner
        return None

    # -- a block of arrivals (the offline analysis) --------------------------------------

    @property
    def state_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rule's state (``arrival_kernels``' layout), for a block of arrivals run by
        :func:`~coop_kinematics.streams.arrival_kernels.replay_arrivals`: payload ids
        stand for the payloads there (a waiting state's id is the number of states of its
        robot that waited before it)."""
        return self._state, self._queue_stamps, self._queue_payloads
