"""The fleet's tasks run: on this machine, ``run_local(tasks, workers, progress)``, or on a
Dask distributed cluster, ``run_dask(tasks, address, progress)`` (the ``fleet`` extra).

Locally: a standard-library process pool (``multiprocessing``, forked where the platform has fork,
else one process; the first task runs in this process first, so that the workers inherit
what it compiled; a process that dies is replaced and its task run again), one task per
recording, results in the tasks' order; a progress bar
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

__all__ = ["run_dask", "run_fleet", "run_local"]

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


LOCAL_RETRIES = 3
"""Times the local pool is started again after one of its processes died (killed, out of
memory): the recordings not finished are run again (their outputs are renamed into
place, so a task cut short left nothing)."""


def run_local(tasks: Sequence[Task], workers: int, progress: bool) -> list[dict[str, Any]]:
    """Each task's result (``task.run_task``), in the tasks' order, from ``workers``
    processes."""
    bar = _Bar(len(tasks), progress)
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    try:
        workers = min(workers, len(tasks))
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            # the first task here: the kernels it compiles (or loads from numba's cache)
            # on first use are then inherited by the forked workers, not loaded by each
            results[0] = run_task(tasks[0])
            bar.done()
            _run_pool(tasks, list(range(1, len(tasks))), workers, results, bar)
        else:
            for index, task in enumerate(tasks):
                results[index] = run_task(task)
                bar.done()
    finally:
        bar.close()
    return [r for r in results if r is not None]


def _run_pool(tasks: Sequence[Task], pending: list[int], workers: int,
              results: list[dict[str, Any] | None], bar: _Bar) -> None:
    """Tasks ``pending`` in a forked process pool, started again (at most
    :data:`LOCAL_RETRIES` times) for the ones a dead process left unfinished."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("fork")
    for attempt in range(LOCAL_RETRIES + 1):
        if not pending:
            return
        with ProcessPoolExecutor(min(workers, len(pending)), mp_context=context) as pool:
            futures = {pool.submit(run_task, tasks[index]): index for index in pending}
            for future in as_completed(futures):
                try:
                    results[futures[future]] = future.result()
                except BrokenProcessPool:
                    continue
                bar.done()
        pending = [index for index in pending if results[index] is None]
        if pending and attempt == LOCAL_RETRIES:
            raise RuntimeError(f"the local pool's processes died {LOCAL_RETRIES + 1} times; "
                               f"{len(pending)} recordings not analysed")


def run_fleet(tasks: Sequence[Task], out: Path, runner: Runner, plots: bool
              ) -> list[dict[str, Any]]:
    """The tasks run by ``runner``; ``fleet/summary.*`` (every recording of this run) and,
    with ``plots``, ``fleet/plots/`` written. Returns the results in the tasks' order."""
    results = runner(tasks)
    for staging in sorted(out.glob(".*.partial-*")):  # of a worker killed mid-task
        shutil.rmtree(staging, ignore_errors=True)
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


def run_dask(tasks: Sequence[Task], address: str, progress: bool) -> list[dict[str, Any]]:
    """Each task's result, in the tasks' order, from the Dask distributed cluster whose
    scheduler is at ``address`` (``tcp://HOST:8786``). One Dask task per recording, the same
    ``run_task`` as the local pool; a task whose worker dies is run again by the scheduler
    on another worker (``retries`` more times for a task that raises; an analysis never
    raises: a failure is its row). The workers must import this package and read the
    recordings and write ``OUT`` at the same paths (a shared file system)."""
    from distributed import Client, as_completed

    bar = _Bar(len(tasks), progress)
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    client = Client(address, timeout="30s")
    try:
        futures = {client.submit(run_task, task, key=f"analyze_bag-{index}-{task.name}",
                                 pure=False, retries=1): index
                   for index, task in enumerate(tasks)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.done()
    finally:
        client.close()
        bar.close()
    return [r for r in results if r is not None]
