"""What the summary and the plots show, gathered chunk by chunk in bounded memory.

``Statistics(max_skew_s, origin_ns, expected_span_s)`` takes each ``PairChunk``
(``add_pairs``) and each batch of rejected inputs (``add_rejections``). It keeps, however
long the recording:

- running extremes with where they occurred: the largest relative speed (linear m/s and
  angular rad/s, of ``relative_twist``), the smallest singular value of the relative
  Jacobian (all six rows: metres and radians mixed, as in the Jacobian itself);
- skew: count, sum, sum of squares, min, max and a histogram of 10,000 bins over
  ``[0, max_skew]`` (percentiles to half a bin width, stated in the summary);
- time series for the plots in at most ``bins`` time bins (count, min, max, sum of each
  series per bin; when the recording outgrows them, neighbouring bins merge and the bin
  width doubles), and rejected inputs per robot and reason in the same kind of bins.

The time axis of series and plots is the log time (when the recorder received the
message) in seconds since the recording's first message; pairs sit at the log time of
the message that completed them.

``sigma_min(jacobians)``: smallest singular value of each (K, 6, n) Jacobian from the
eigenvalues of its smaller Gram matrix (``numpy.linalg.eigvalsh``); the overall minimum is
recomputed by SVD, so the reported value is accurate to rounding even near a singularity.

``pair_series(chunk)`` computes a chunk's per-pair ``SERIES`` values (no state),
``Statistics.add_pairs(chunk, values)`` accumulates them, in the chunks' order. The time
bins are filled by one compiled loop (:func:`_bin_into`: numba when enabled,
``jit.compiled``), the same sums in the same order as ``numpy.add.at``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from coop_kinematics.analysis.pipeline import REJECT_REASONS, PairChunk
from coop_kinematics.jit import compiled

__all__ = ["SERIES", "Binned", "Statistics", "pair_series", "sigma_min"]

SERIES = ("vx", "vy", "vz", "wx", "wy", "wz", "speed_linear", "speed_angular", "sigma_min")
"""The plotted series per pair: relative_twist components, |v|, |w|, sigma_min."""

SKEW_BINS = 10_000


def sigma_min(jacobians: np.ndarray) -> np.ndarray:
    """Smallest singular value of each (6, n) matrix of a (K, 6, n) array."""
    rows, cols = jacobians.shape[1:]
    if cols <= rows:
        gram = np.matmul(np.swapaxes(jacobians, 1, 2), jacobians)
    else:
        gram = np.matmul(jacobians, np.swapaxes(jacobians, 1, 2))
    smallest = np.linalg.eigvalsh(gram)[:, 0]
    return np.sqrt(np.maximum(smallest, 0.0))


def pair_series(chunk: PairChunk) -> np.ndarray:
    """The per-pair ``SERIES`` values (K, 9) of ``chunk``: what ``relative.csv`` and the
    plots show beside the outputs."""
    count = len(chunk)
    values = np.empty((count, len(SERIES)))
    if count == 0:
        return values
    values[:, :6] = chunk.twist
    values[:, 6] = np.linalg.norm(chunk.twist[:, :3], axis=1)
    values[:, 7] = np.linalg.norm(chunk.twist[:, 3:], axis=1)
    values[:, 8] = sigma_min(chunk.jacobian)
    return values


@compiled
def _bin_into(index, values, count, total, low, high):  # pragma: no cover - numba or plain
    """Row k of ``values`` into bin ``index[k]``, in row order: ``numpy.add.at`` of the
    count and the sums, ``numpy.minimum.at`` / ``maximum.at`` of the extremes (NaN wins;
    of two equal values the new one, as numpy's)."""
    for k in range(index.shape[0]):
        b = index[k]
        count[b] += 1
        for c in range(values.shape[1]):
            v = values[k, c]
            total[b, c] += v
            m = low[b, c]
            low[b, c] = m if (m < v or m != m) else v
            m = high[b, c]
            high[b, c] = m if (m > v or m != m) else v


class Binned:
    """Per-bin count, min, max and sum of ``width`` series over time (see the module
    docstring); ``add(t_s, values)`` with t >= 0 seconds."""

    def __init__(self, width: int, bins: int = 2000, bin_s: float = 1e-3) -> None:
        self.bins = bins
        self.bin_s = bin_s
        self.count = np.zeros(bins, dtype=np.int64)
        self.sum = np.zeros((bins, width))
        self.min = np.full((bins, width), np.inf)
        self.max = np.full((bins, width), -np.inf)

    def _coarsen(self) -> None:
        self.bin_s *= 2.0
        half = self.bins // 2
        self.count = np.concatenate((self.count[0::2] + self.count[1::2],
                                     np.zeros(self.bins - half, dtype=np.int64)))
        for name, merge, empty in (("sum", np.add, 0.0), ("min", np.minimum, np.inf),
                                   ("max", np.maximum, -np.inf)):
            values = getattr(self, name)
            merged = merge(values[0::2], values[1::2])
            setattr(self, name, np.concatenate((merged, np.full((self.bins - half,
                                                                 values.shape[1]), empty))))

    def add(self, t_s: np.ndarray, values: np.ndarray) -> None:
        if t_s.shape[0] == 0:
            return
        while float(t_s.max()) >= self.bins * self.bin_s:
            self._coarsen()
        index = np.clip((t_s / self.bin_s).astype(np.int64), 0, self.bins - 1)
        _bin_into(index, np.ascontiguousarray(values, dtype=np.float64), self.count, self.sum,
                  self.min, self.max)

    def used(self) -> np.ndarray:
        """Indices of the bins holding data."""
        return np.flatnonzero(self.count)

    def centres_s(self) -> np.ndarray:
        return (np.arange(self.bins) + 0.5) * self.bin_s


@dataclass
class Extreme:
    """A running extreme and where it occurred (pair stamp and recording time)."""

    value: float | None = None
    stamp_ns: int | None = None
    time_s: float | None = None

    def as_dict(self) -> dict:
        return {"value": self.value, "stamp_ns": self.stamp_ns, "time_s": self.time_s}


@dataclass
class Statistics:
    """Summary numbers and plot series, accumulated chunk by chunk."""

    max_skew_s: float
    origin_ns: int
    expected_span_s: float | None = None
    bins: int = 2000
    pairs: int = 0
    skew_count: int = 0
    skew_sum: float = 0.0
    skew_sum_sq: float = 0.0
    skew_min_ns: int | None = None
    skew_max_ns: int | None = None
    first_stamp_ns: int | None = None
    last_stamp_ns: int | None = None
    largest_linear_speed: Extreme = field(default_factory=Extreme)
    largest_angular_speed: Extreme = field(default_factory=Extreme)
    smallest_sigma: Extreme = field(default_factory=Extreme)
    smallest_sigma_jacobian: np.ndarray | None = None
    rejections: int = 0

    def __post_init__(self) -> None:
        bin_s = max((self.expected_span_s or 0.0) / self.bins, 1e-3)
        bin_s = 2.0 ** math.ceil(math.log2(bin_s / 1e-3)) * 1e-3
        self.series = Binned(len(SERIES), self.bins, bin_s)
        self.rejected = Binned(2 * len(REJECT_REASONS), self.bins, bin_s)
        self.skew_histogram = np.zeros(SKEW_BINS, dtype=np.int64)
        self.skew_bin_s = max(self.max_skew_s, 1e-9) / SKEW_BINS

    def time_s(self, log_ns: np.ndarray) -> np.ndarray:
        return np.maximum((log_ns - self.origin_ns) * 1e-9, 0.0)

    def add_pairs(self, chunk: PairChunk, values: np.ndarray | None = None) -> np.ndarray:
        """Take a chunk (``values``: its :func:`pair_series`, computed here if not given);
        returns its per-pair ``SERIES`` values (K, 9) for the CSV."""
        count = len(chunk)
        if values is None:
            values = pair_series(chunk)
        if count == 0:
            return values
        t = self.time_s(chunk.log_ns)
        self.series.add(t, values)
        self.pairs += count
        skew = chunk.skew_ns
        self.skew_count += count
        self.skew_sum += float(skew.sum())
        self.skew_sum_sq += float(np.square(skew.astype(np.float64)).sum())
        low, high = int(skew.min()), int(skew.max())
        self.skew_min_ns = low if self.skew_min_ns is None else min(self.skew_min_ns, low)
        self.skew_max_ns = high if self.skew_max_ns is None else max(self.skew_max_ns, high)
        index = np.minimum((skew * 1e-9 / self.skew_bin_s).astype(np.int64), SKEW_BINS - 1)
        self.skew_histogram += np.bincount(index, minlength=SKEW_BINS)
        first, last = int(chunk.stamp_ns.min()), int(chunk.stamp_ns.max())
        self.first_stamp_ns = first if self.first_stamp_ns is None else min(self.first_stamp_ns,
                                                                            first)
        self.last_stamp_ns = last if self.last_stamp_ns is None else max(self.last_stamp_ns,
                                                                         last)
        for extreme, column, pick in ((self.largest_linear_speed, 6, np.argmax),
                                      (self.largest_angular_speed, 7, np.argmax),
                                      (self.smallest_sigma, 8, np.argmin)):
            i = int(pick(values[:, column]))
            value = float(values[i, column])
            better = (extreme.value is None
                      or (value > extreme.value if pick is np.argmax else value < extreme.value))
            if better:
                extreme.value = value
                extreme.stamp_ns = int(chunk.stamp_ns[i])
                extreme.time_s = float(t[i])
                if column == 8:
                    self.smallest_sigma_jacobian = chunk.jacobian[i].copy()
        return values

    def add_rejections(self, log_ns: np.ndarray, role: np.ndarray, reason: np.ndarray) -> None:
        if log_ns.shape[0] == 0:
            return
        one_hot = np.zeros((log_ns.shape[0], 2 * len(REJECT_REASONS)))
        one_hot[np.arange(log_ns.shape[0]), role.astype(np.int64) * len(REJECT_REASONS)
                + reason] = 1.0
        self.rejected.add(self.time_s(log_ns), one_hot)
        self.rejections += int(log_ns.shape[0])

    def skew_summary(self) -> dict:
        """Skew statistics in seconds (percentiles from the histogram)."""
        if not self.skew_count:
            return {"count": 0}
        mean = self.skew_sum / self.skew_count
        variance = max(self.skew_sum_sq / self.skew_count - mean * mean, 0.0)
        cumulative = np.cumsum(self.skew_histogram)

        def percentile(p: float) -> float:
            k = int(np.searchsorted(cumulative, p / 100.0 * self.skew_count))
            return min((k + 0.5) * self.skew_bin_s, self.skew_max_ns * 1e-9)

        return {
            "count": self.skew_count,
            "min_s": self.skew_min_ns * 1e-9,
            "mean_s": mean * 1e-9,
            "std_s": math.sqrt(variance) * 1e-9,
            "max_s": self.skew_max_ns * 1e-9,
            "p50_s": percentile(50),
            "p95_s": percentile(95),
            "p99_s": percentile(99),
            "percentile_resolution_s": self.skew_bin_s,
            "max_skew_s": self.max_skew_s,
        }

    def sigma_min_exact(self) -> float | None:
        """The smallest singular value, recomputed by SVD at the pair where it occurred."""
        if self.smallest_sigma_jacobian is None:
            return None
        return float(np.linalg.svd(self.smallest_sigma_jacobian, compute_uv=False)[-1])
