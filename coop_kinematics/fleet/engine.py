"""The fleet's tasks run on this machine: ``run_local(tasks, workers, progress)``.

A standard-library process pool (``multiprocessing``, forked where the platform has fork,
else one process), one task per recording, results in the tasks' order; a progress bar
over recordings (tqdm, on a terminal). ``run_fleet`` runs the tasks and writes the
dataset's tables and plots; ``fleet/`` then describes the recordings of this run (the
partitions and records of other names, from an earlier run, are removed; their own
folders stay).
"""

from __future__ import annotations

import multiprocessing
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from coop_kinematics.fleet.inputs import FLEET_DIR
from coop_kinematics.fleet.summary import write_plots, write_tables
from coop_kinematics.fleet.task import Task, run_task

__all__ = ["run_fleet", "run_local"]

Runner = Callable[[Sequence[Task]], list[dict[str, Any]]]


class _Bar:
    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="recordings", unit=" rec", leave=False,
                            dynamic_ncols=True)

    def done(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_local(tasks: Sequence[Task], workers: int, progress: bool) -> list[dict[str, Any]]:
    """Each task's result (``task.run_task``), in the tasks' order, from ``workers``
    processes."""
    bar = _Bar(len(tasks), progress)
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    try:
        workers = min(workers, len(tasks))
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                for index, result in pool.imap_unordered(_indexed, enumerate(tasks)):
                    results[index] = result
                    bar.done()
        else:
            for index, task in enumerate(tasks):
                results[index] = run_task(task)
                bar.done()
    finally:
        bar.close()
    return [r for r in results if r is not None]


def _indexed(item: tuple[int, Task]) -> tuple[int, dict[str, Any]]:
    return item[0], run_task(item[1])


def run_fleet(tasks: Sequence[Task], out: Path, runner: Runner, plots: bool
              ) -> list[dict[str, Any]]:
    """The tasks run by ``runner``; ``fleet/summary.*`` (every recording of this run) and,
    with ``plots``, ``fleet/plots/`` written. Returns the results in the tasks' order."""
    results = runner(tasks)
    fleet = out / FLEET_DIR
    names = {task.name for task in tasks}
    for partition in sorted((fleet / "relative").glob("recording=*")):
        if partition.name.removeprefix("recording=") not in names:  # of an earlier run
            shutil.rmtree(partition)
    for record in sorted((fleet / "tasks").glob("*.json")):
        if record.stem not in names:
            record.unlink()
    write_tables(results, fleet)
    if plots:
        write_plots(sorted(results, key=lambda r: r["recording"]), fleet / "plots")
    return results
