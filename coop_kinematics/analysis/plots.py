"""``plots/*.png`` of an analysis (matplotlib, Agg backend: no display needed).

From the binned series of :class:`~coop_kinematics.analysis.report.Statistics` (each line
is the per-bin mean, the band around it the per-bin min..max, so no spike is hidden by the
binning; lines break where no pair was made for 0.25 s or more):

- ``relative_twist.png``: the six components of ``relative_twist`` (tool seen from the
  part, in the part frame) against time: linear [m/s] above, angular [rad/s] below;
- ``relative_speed.png``: |linear| [m/s] and |angular| [rad/s] of ``relative_twist``;
- ``smallest_singular_value.png``: smallest singular value of ``relative_jacobian``,
  its minimum marked;
- ``skew_histogram.png``: stamp skew of the pairs [ms], ``max_skew`` marked;
- ``rejected_inputs.png``: rejected joint_states per bin, per robot and reason, and the
  moments a robot went stale.

Time axes: seconds since the recording's first message (log time).

Drawing the five figures costs about a second whatever the recording's length (the PNGs
are written with zlib level 1: the same pixels as the default level 6, about a fifth larger,
drawn a fifth faster).
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np

from coop_kinematics.analysis.pipeline import REJECT_REASONS
from coop_kinematics.analysis.report import SERIES, Statistics

__all__ = ["PLOTS", "write_plots"]

PLOTS = ("relative_twist.png", "relative_speed.png", "smallest_singular_value.png",
         "skew_histogram.png", "rejected_inputs.png")


def _pyplot() -> ModuleType:
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib import pyplot

    return pyplot


MIN_PAUSE_S = 0.25
"""A gap between pairs this long (the node's default stale_timeout) breaks the lines."""


def _with_breaks(t: np.ndarray, *columns: np.ndarray) -> list[np.ndarray]:
    """``t`` and ``columns`` with a NaN inserted wherever the data pause (a step in ``t``
    longer than :data:`MIN_PAUSE_S` and five times the typical one), so that lines do not
    bridge the pause."""
    if t.shape[0] < 3:
        return [t, *columns]
    steps = np.diff(t)
    limit = max(5.0 * float(np.median(steps)), MIN_PAUSE_S)
    pauses = np.flatnonzero(steps > limit) + 1
    return [np.insert(values, pauses, np.nan) for values in (t, *columns)]


def _band(axis, stats: Statistics, column: int, label: str, color: str | None = None) -> None:
    binned = stats.series
    used = binned.used()
    if used.size == 0:
        return
    t, mean, low, high = _with_breaks(binned.centres_s()[used],
                                      binned.sum[used, column] / binned.count[used],
                                      binned.min[used, column], binned.max[used, column])
    (line,) = axis.plot(t, mean, label=label, color=color, linewidth=1.0)
    axis.fill_between(t, low, high, color=line.get_color(), alpha=0.25, linewidth=0)


def write_plots(directory: Path, stats: Statistics, part_frame: str, tool_frame: str,
                title: str, stale_events: list[tuple[str, float]], span_s: float) -> list[Path]:
    """Write the five plots (:data:`PLOTS`) into ``directory`` (time axes over
    ``[0, span_s]``); returns their paths, in :data:`PLOTS` order."""
    plt = _pyplot()
    directory.mkdir(parents=True, exist_ok=True)
    time_label = "time since the recording's first message [s] (log time)"
    binning = f"per {stats.series.bin_s * 1e3:g} ms bin: line = mean, band = min..max"
    paths = []

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for k, name in enumerate(SERIES[:3]):
        _band(top, stats, k, name)
    for k, name in enumerate(SERIES[3:6]):
        _band(bottom, stats, 3 + k, name)
    top.set_ylabel(f"linear velocity [m/s]\nin part frame '{part_frame}'")
    bottom.set_ylabel(f"angular velocity [rad/s]\nin part frame '{part_frame}'")
    bottom.set_xlabel(time_label)
    top.set_title(f"relative_twist: tool '{tool_frame}' seen from the part\n{title}")
    for axis in (top, bottom):
        axis.grid(True, alpha=0.3)
        if stats.pairs:
            axis.legend(loc="best", fontsize="small")
    bottom.annotate(binning, (0.0, -0.28), xycoords="axes fraction", fontsize="x-small")
    paths.append(_save(fig, directory / PLOTS[0], plt, span_s))

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    _band(top, stats, 6, "|v|", "tab:blue")
    _band(bottom, stats, 7, "|w|", "tab:orange")
    for axis, extreme, unit in ((top, stats.largest_linear_speed, "m/s"),
                                (bottom, stats.largest_angular_speed, "rad/s")):
        if extreme.value is not None:
            axis.plot([extreme.time_s], [extreme.value], "v", color="black",
                      label=f"largest {extreme.value:.4g} {unit} at {extreme.time_s:.3f} s")
            axis.legend(loc="best", fontsize="small")
        axis.grid(True, alpha=0.3)
    top.set_ylabel("|linear| of relative_twist [m/s]")
    bottom.set_ylabel("|angular| of relative_twist [rad/s]")
    bottom.set_xlabel(time_label)
    top.set_title(f"Relative speed of the tool seen from the part (frame '{part_frame}')\n"
                  f"{title}")
    bottom.annotate(binning, (0.0, -0.3), xycoords="axes fraction", fontsize="x-small")
    paths.append(_save(fig, directory / PLOTS[1], plt, span_s))

    fig, axis = plt.subplots(figsize=(10, 4.5))
    _band(axis, stats, 8, "smallest singular value", "tab:green")
    extreme = stats.smallest_sigma
    if extreme.value is not None:
        axis.plot([extreme.time_s], [extreme.value], "^", color="black",
                  label=f"minimum {extreme.value:.4g} at {extreme.time_s:.3f} s")
        axis.legend(loc="best", fontsize="small")
    axis.set_ylabel("smallest singular value of\nrelative_jacobian (6 rows: m/s and rad/s "
                    "per joint rate)")
    axis.set_xlabel(time_label)
    axis.set_title(f"Distance to a singularity of the pair (0 = singular)\n{title}")
    axis.grid(True, alpha=0.3)
    paths.append(_save(fig, directory / PLOTS[2], plt, span_s))

    fig, axis = plt.subplots(figsize=(8, 4.5))
    histogram = stats.skew_histogram.reshape(100, -1).sum(axis=1)  # 100 bins for the eye
    width_ms = stats.skew_bin_s * (stats.skew_histogram.shape[0] // 100) * 1e3
    edges = np.arange(100) * width_ms
    axis.bar(edges, histogram, width=width_ms, align="edge", color="tab:blue")
    axis.axvline(stats.max_skew_s * 1e3, color="tab:red", linestyle="--",
                 label=f"max_skew {stats.max_skew_s * 1e3:g} ms")
    axis.set_xlabel("skew of a pair: |tool stamp - part stamp| [ms]")
    axis.set_ylabel("pairs")
    axis.set_title(f"Stamp skew of the {stats.pairs} pairs\n{title}")
    axis.legend(loc="best", fontsize="small")
    axis.grid(True, alpha=0.3)
    paths.append(_save(fig, directory / PLOTS[3], plt))

    fig, axis = plt.subplots(figsize=(10, 4.5))
    rejected = stats.rejected
    used = rejected.used()
    shown = False
    for role_index, role in enumerate(("tool", "part")):
        for reason_index, reason in enumerate(REJECT_REASONS):
            column = role_index * len(REJECT_REASONS) + reason_index
            counts = rejected.sum[used, column]
            some = counts > 0
            if not some.any():
                continue
            shown = True
            axis.plot(rejected.centres_s()[used][some], counts[some],
                      "o" if role == "tool" else "s", markersize=4,
                      label=f"{role}: {reason} ({int(counts.sum())})")
    for k, (role, t_s) in enumerate(stale_events):
        axis.axvline(t_s, color="tab:red" if role == "tool" else "tab:purple",
                     linestyle=":", label=f"{role} robot stale" if k < 2 else None)
        shown = True
    if not shown:
        axis.text(0.5, 0.5, "no rejected input, no robot went stale", ha="center",
                  va="center", transform=axis.transAxes)
    else:
        axis.set_ylim(bottom=0)
        axis.legend(loc="best", fontsize="small")
    axis.set_xlabel(time_label)
    axis.set_ylabel(f"rejected joint_states per {rejected.bin_s * 1e3:g} ms bin")
    axis.set_title(f"Rejected inputs ({stats.rejections}) by robot and reason\n{title}")
    axis.grid(True, alpha=0.3)
    paths.append(_save(fig, directory / PLOTS[4], plt, span_s))
    return paths


def _save(fig, path: Path, plt, span_s: float | None = None) -> Path:
    if span_s is not None and span_s > 0:
        for axis in fig.axes:
            axis.set_xlim(-0.01 * span_s, 1.01 * span_s)
    # fixed margins (in inches, for every figure size): tight_layout would measure every
    # text first, about as long as drawing the figure
    width, height = fig.get_size_inches()
    fig.subplots_adjust(left=1.0 / width, right=1.0 - 0.2 / width, bottom=0.75 / height,
                        top=1.0 - 0.75 / height, hspace=0.15)
    fig.savefig(path, dpi=100, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return path

