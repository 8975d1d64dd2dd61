"""The input side's per-arrival rules as plain Python, copied from main before they were
compiled (coop_kinematics/streams/arrival_kernels.py): the oracle
test/test_streams_arrival_kernels.py holds the compiled rules to, event by event.

Only the class names and docstrings differ from the code that ran in the nodes until then
(streams/pairing.py, staleness.py, counting.py); the rules' own docstrings are there.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

from coop_kinematics.streams.counting import InputCounter
from coop_kinematics.streams.staleness import Liveness


class ReferenceStampPairing:
    """The pure-Python pairing rule (main's before the compiled rewrite; step 2 as of issue 21)."""

    __slots__ = (
        "_lag_run",
        "_last",
        "_newest",
        "_previous",
        "_queues",
        "buffer_limit",
        "closest_miss_ns",
        "largest_skew_ns",
        "last_skew_ns",
        "late",
        "late_limit_ns",
        "max_skew_ns",
        "pairs_made",
        "unpaired",
    )

    def __init__(self, max_skew_ns: int, buffer_limit: int = 64,
                 late_limit_ns: int | None = None) -> None:
        if max_skew_ns < 0:
            raise ValueError(f"max_skew_ns must be >= 0, got {max_skew_ns}")
        if buffer_limit < 1:
            raise ValueError(f"buffer_limit must be >= 1, got {buffer_limit}")
        self.max_skew_ns = int(max_skew_ns)
        self.buffer_limit = int(buffer_limit)
        if late_limit_ns is not None and late_limit_ns < 0:
            raise ValueError(f"late_limit_ns must be >= 0 or None, got {late_limit_ns}")
        self.late_limit_ns = late_limit_ns
        self._last: list[int | None] = [None, None]
        self.late = [0, 0]
        self._queues: tuple[deque[tuple[int, Any]], deque[tuple[int, Any]]] = (deque(), deque())
        self._newest = [0, 0]
        self._previous: list[int | None] = [None, None]
        self._lag_run = [0, 0]
        self.pairs_made = 0
        self.unpaired = [0, 0]
        self.last_skew_ns: int | None = None
        self.largest_skew_ns = 0
        self.closest_miss_ns: int | None = None

    def waiting(self, robot: int) -> int:
        """How many states of ``robot`` wait for a partner."""
        return len(self._queues[robot])

    def waiting_stamps(self, robot: int) -> list[int]:
        """The stamps of ``robot``'s waiting states, in arrival order."""
        return [stamp for stamp, _ in self._queues[robot]]

    def newest_stamp_ns(self, robot: int) -> int:
        """The newest stamp ``robot`` has offered (0 before its first)."""
        return self._newest[robot]

    def drop_waiting(self, robot: int) -> int:
        """Drop every waiting state of ``robot`` (counted ``unpaired``); returns how many."""
        queue = self._queues[robot]
        count = len(queue)
        self.unpaired[robot] += count
        queue.clear()
        return count

    def offer(self, robot: int, stamp_ns: int, payload: Any,
              header_stamp: bool = True) -> tuple[int, Any] | None:
        """Offer an accepted state of ``robot`` (0 or 1) at ``stamp_ns`` (ns).

        ``header_stamp``: False when ``stamp_ns`` is the receiver's clock, not the message's
        stamp (a zero-stamped message): step 0 neither judges it nor takes it as this
        robot's latest. Returns the partner's ``(stamp_ns, payload)`` when this state makes a
        pair (it is then not kept), else None (it waits, or was dropped at once).
        """
        other = 1 - robot
        if stamp_ns > self._newest[robot]:
            self._newest[robot] = stamp_ns
        # step 0: a state far behind the other robot's latest is stale (a late delivery)
        latest_other = self._last[other]
        if header_stamp:
            self._last[robot] = stamp_ns
        if (header_stamp and self.late_limit_ns is not None and latest_other is not None
                and latest_other - stamp_ns > self.late_limit_ns):
            self.unpaired[robot] += 1
            self.late[robot] += 1
            return None
        skew = self.max_skew_ns
        waiting = self._queues[other]
        previous, self._previous[robot] = self._previous[robot], stamp_ns
        lag_run, self._lag_run[robot] = self._lag_run[robot], 0
        # step 1: the other robot's states that no later state of this robot can pair with
        oldest_useful = stamp_ns - skew
        while waiting and waiting[0][0] < oldest_useful:
            waiting.popleft()
            self.unpaired[other] += 1
        # step 2: the first waiting state within skew; the nearest once a lag persists
        gaps = [abs(candidate[0] - stamp_ns) for candidate in waiting]
        best = None
        best_gap = 0
        if gaps:
            near = gaps.index(min(gaps))
            best, best_gap = waiting[near], gaps[near]
            within = [k for k, gap in enumerate(gaps) if gap <= skew]
            if within and within[0] != near:
                first = within[0]
                spacing = waiting[first + 1][0] - waiting[first][0]
                significant = 2 * (gaps[first] - gaps[near]) > spacing
                at_spacing = (previous is not None
                              and spacing <= 2 * (stamp_ns - previous) <= 3 * spacing)
                if not (significant and lag_run >= 3 and at_spacing):
                    best, best_gap = waiting[first], gaps[first]
                    self._lag_run[robot] = lag_run + 1 if significant else 0
        if best is None or best_gap > skew:
            # step 3: wait
            if best is not None:
                self.closest_miss_ns = best_gap
            own = self._queues[robot]
            expired = self._newest[other] - skew
            while own and own[0][0] < expired:
                own.popleft()
                self.unpaired[robot] += 1
            if len(own) >= self.buffer_limit:
                own.popleft()
                self.unpaired[robot] += 1
            own.append((stamp_ns, payload))
            return None
        # states older than the partner can only pair with older states of this robot,
        # which have had their chance
        while waiting[0] is not best:
            waiting.popleft()
            self.unpaired[other] += 1
        waiting.popleft()
        self.pairs_made += 1
        self.last_skew_ns = best_gap
        if best_gap > self.largest_skew_ns:
            self.largest_skew_ns = best_gap
        return best


class ReferenceStalenessJudge:
    """The pure-Python staleness rule of main before the compiled rewrite."""

    __slots__ = ("_arrival_awake", "_awake_s", "_last_call_s", "_states", "last_arrival_s",
                 "stale_events", "stall_s", "timeout_s")

    def __init__(self, timeout_s: float, n_robots: int = 2, stall_s: float | None = None) -> None:
        if not timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.stall_s = float(stall_s) if stall_s is not None else self.timeout_s / 2.0
        if not self.stall_s > 0.0:
            raise ValueError(f"stall_s must be > 0, got {stall_s}")
        self._states = [Liveness.WAITING] * n_robots
        self._arrival_awake = [0.0] * n_robots
        self.last_arrival_s: list[float | None] = [None] * n_robots
        self.stale_events = [0] * n_robots
        self._awake_s = 0.0
        self._last_call_s: float | None = None

    def state(self, robot: int) -> Liveness:
        """The robot's state as of the last call."""
        return self._states[robot]

    def _advance(self, now_s: float) -> bool:
        """Move the awake clock to ``now_s``; True when the gap since the last call is a stall."""
        last = self._last_call_s
        if last is None:
            self._last_call_s = now_s
            return False
        gap = now_s - last
        if gap <= 0.0:  # a clock that did not move (or went back): no time passes
            return False
        self._last_call_s = now_s
        if gap > self.stall_s:
            self._awake_s += self.stall_s
            return True
        self._awake_s += gap
        return False

    def arrived(self, robot: int, now_s: float) -> bool:
        """An accepted input of ``robot`` at ``now_s``; True when the robot was stale (back)."""
        last = self._last_call_s  # _advance, inline: this runs for every input
        if last is None:
            self._last_call_s = now_s
        elif now_s > last:
            gap = now_s - last
            self._last_call_s = now_s
            self._awake_s += gap if gap <= self.stall_s else self.stall_s
        self._arrival_awake[robot] = self._awake_s
        self.last_arrival_s[robot] = now_s
        was_stale = self._states[robot] is Liveness.STALE
        self._states[robot] = Liveness.LIVE
        return was_stale

    def check(self, now_s: float) -> list[int]:
        """Judge at ``now_s``: the robots that turn stale now (each once per silence)."""
        if self._advance(now_s):
            return []  # the process itself stalled: what queued meanwhile is not taken yet
        turned = []
        awake = self._awake_s
        timeout = self.timeout_s
        for robot, state in enumerate(self._states):
            if state is Liveness.LIVE and awake - self._arrival_awake[robot] > timeout:
                self._states[robot] = Liveness.STALE
                self.stale_events[robot] += 1
                turned.append(robot)
        return turned

    def silence_s(self, robot: int) -> float | None:
        """Awake seconds since the robot's last arrival, as of the last call (what the
        judgment uses); None before its first arrival."""
        if self.last_arrival_s[robot] is None:
            return None
        return self._awake_s - self._arrival_awake[robot]

    def since_last_s(self, robot: int, now_s: float) -> float | None:
        """Clock seconds from the robot's last arrival to ``now_s`` (None before the first)."""
        last = self.last_arrival_s[robot]
        return None if last is None else now_s - last


class ReferenceStampGapCounter:
    """The pure-Python stamp-gap rule of main before the compiled rewrite."""

    __slots__ = ("_avg", "_dev", "_excess", "_last_ns", "_n", "max_gap_ns", "single_publisher")

    def __init__(self, max_gap_s: float = 0.5) -> None:
        self.max_gap_ns = max_gap_s * 1e9
        self.single_publisher = True
        self._last_ns: int | None = None
        self._avg = 0.0
        self._dev = 0.0
        self._n = 0
        self._excess = 0.0
        self.reset()

    @property
    def mean_step_s(self) -> float:
        """The current mean stamp step (s); 0 before two stamps of a stream were seen."""
        return self._avg * 1e-9 if self._n else 0.0

    def reset(self) -> None:
        """Forget the stream: the next stamp starts it again (nothing pending is counted)."""
        self._last_ns = None
        self._n = 0
        self._excess = 0.0

    def observe(self, stamp_ns: int) -> int:
        """Take the stamp (ns) of a received input; return the inputs lost before it."""
        last = self._last_ns
        self._last_ns = stamp_ns
        if last is None:
            return 0
        dt = stamp_ns - last
        if dt <= 0 or dt > self.max_gap_ns or not self.single_publisher:
            self._n = 0
            self._excess = 0.0
            return 0
        n = self._n
        if n == 0:
            self._avg = float(dt)
            self._dev = 0.25 * dt
            self._n = 1
            return 0
        avg = self._avg
        lost = 0
        excess = self._excess
        if excess:
            if dt < 0.75 * avg:  # catching up after a late input: not lost
                excess += dt - avg
                self._excess = excess if excess > 0.5 * avg else 0.0
                return 0
            self._excess = 0.0
            lost = int(excess / avg + 0.5)
        if dt > 1.5 * avg and dt > avg + 4.0 * self._dev:
            self._excess = dt - avg
            return lost
        err = dt - avg
        self._dev += ((err if err >= 0 else -err) - self._dev) * 0.0625
        if n < 16:
            self._avg = avg + err / (n + 1)
            self._n = n + 1
        elif dt >= 0.5 * avg:  # a short step (jitter) must not drag the mean down
            self._avg = avg + err * 0.0625
        return lost


class ReferenceInputStamps:
    """The pure-Python zero-stamp rule of main before the compiled rewrite."""

    __slots__ = ("counter", "losses_from_stamps", "stamp_gaps", "zero_stamps")

    def __init__(self, counter: InputCounter, losses_from_stamps: bool = False,
                 max_gap_s: float = 0.5) -> None:
        self.counter = counter
        self.losses_from_stamps = losses_from_stamps
        self.stamp_gaps = ReferenceStampGapCounter(max_gap_s)
        self.zero_stamps = 0

    def resolve(self, header_stamp_ns: int, now_ns: int | Callable[[], int]) -> int:
        """The stamp (ns) to take an input with ``header_stamp_ns`` at; see the class doc.

        ``now_ns``: the receiver's clock (ns), or a function giving it (called only for a
        zero stamp).
        """
        if header_stamp_ns == 0:
            if self.losses_from_stamps:
                self.stamp_gaps.reset()
            self.zero_stamps += 1
            return now_ns() if callable(now_ns) else now_ns
        if self.losses_from_stamps:
            lost = self.stamp_gaps.observe(header_stamp_ns)
            if lost:
                self.counter.drop(lost)
        return header_stamp_ns
