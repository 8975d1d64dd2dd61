"""The fleet's tasks run: on this machine, ``run_local(function, items, workers, progress)``,
or on a Dask distributed cluster, ``run_dask(function, items, address, progress)`` (the
``fleet`` extra): ``function(item)`` of each item, results in the items' order.

Locally: a standard-library process pool (``multiprocessing``, forked where the platform has fork,
else one process; the first item runs in this process first, so that the workers inherit
what it compiled; a process that dies is replaced and its item run again); a progress bar
over the items (tqdm, on a terminal). ``run_fleet`` runs the tasks (one per recording; a
recording longer than ``split_minutes`` as several, ``fleet/split.py``: its parts' plan,
its parts beside the other recordings' tasks, then their joining) and writes the
dataset's tables and plots; ``fleet/`` then describes the recordings of this run (the
partitions and records of other names, from an earlier run, are removed; their own
folders stay).
"""

from __future__ import annotations

import functools
import multiprocessing
import shutil
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from coop_kinematics.fleet.inputs import FLEET_DIR
from coop_kinematics.fleet.split import Part, join_parts, plan_parts, run_part
from coop_kinematics.fleet.summary import write_plots, write_tables
from coop_kinematics.fleet.task import Task, run_task

__all__ = ["run_dask", "run_fleet", "run_local"]

Runner = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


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


_PENDING = object()


def run_local(function: Callable[[Any], Any], items: Sequence[Any], workers: int,
              progress: bool) -> list[Any]:
    """``function(item)`` of each item, in the items' order, from ``workers`` processes."""
    bar = _Bar(len(items), progress)
    results: list[Any] = [_PENDING] * len(items)
    try:
        workers = min(workers, len(items))
        if workers > 1 and "fork" in multiprocessing.get_all_start_methods():
            # the first item here: the kernels it compiles (or loads from numba's cache)
            # on first use are then inherited by the forked workers, not loaded by each
            results[0] = function(items[0])
            bar.done()
            _run_pool(function, items, list(range(1, len(items))), workers, results, bar)
        else:
            for index, item in enumerate(items):
                results[index] = function(item)
                bar.done()
    finally:
        bar.close()
    return results


def _run_pool(function: Callable[[Any], Any], items: Sequence[Any], pending: list[int],
              workers: int, results: list[Any], bar: _Bar) -> None:
    """Items ``pending`` in a forked process pool, started again (at most
    :data:`LOCAL_RETRIES` times) for the ones a dead process left unfinished."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("fork")
    for attempt in range(LOCAL_RETRIES + 1):
        if not pending:
            return
        with ProcessPoolExecutor(min(workers, len(pending)), mp_context=context) as pool:
            futures = {pool.submit(function, items[index]): index for index in pending}
            for future in as_completed(futures):
                try:
                    results[futures[future]] = future.result()
                except BrokenProcessPool:
                    continue
                bar.done()
        pending = [index for index in pending if results[index] is _PENDING]
        if pending and attempt == LOCAL_RETRIES:
            raise RuntimeError(f"the local pool's processes died {LOCAL_RETRIES + 1} times; "
                               f"{len(pending)} recordings not analysed")


def _run_work(item: Task | Part) -> dict[str, Any]:
    return run_part(item) if isinstance(item, Part) else run_task(item)


def _join(job: tuple[list[Part], list[dict[str, Any]]]) -> dict[str, Any]:
    return join_parts(*job)


def run_fleet(tasks: Sequence[Task], out: Path, runner: Runner, plots: bool,
              split_minutes: float | None = None) -> list[dict[str, Any]]:
    """The tasks run by ``runner``; ``fleet/summary.*`` (every recording of this run) and,
    with ``plots``, ``fleet/plots/`` written. Returns the results in the tasks' order."""
    plans: list[list[Part] | None] = [None] * len(tasks)
    if split_minutes is not None:
        plans = runner(functools.partial(plan_parts, minutes=split_minutes), tasks)
    work: list[Task | Part] = [task for task, plan in zip(tasks, plans, strict=True)
                               if plan is None]
    work += [part for plan in plans if plan is not None for part in plan]
    done = iter(runner(_run_work, work))
    results: list[dict[str, Any]] = [next(done) if plan is None else {} for plan in plans]
    split = [k for k, plan in enumerate(plans) if plan is not None]
    jobs = [(plans[k], [next(done) for _ in plans[k]]) for k in split]
    for k, result in zip(split, runner(_join, jobs) if jobs else [], strict=True):
        results[k] = result
    for staging in sorted(out.glob(".*.partial-*")):  # of a worker killed mid-task
        shutil.rmtree(staging, ignore_errors=True)
    for parts in sorted(out.glob(".*.split")):  # of a run killed before its joining
        shutil.rmtree(parts, ignore_errors=True)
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


def run_dask(function: Callable[[Any], Any], items: Sequence[Any], address: str,
             progress: bool) -> list[Any]:
    """``function(item)`` of each item, in the items' order, from the Dask distributed
    cluster whose scheduler is at ``address`` (``tcp://HOST:8786``). One Dask task per item
    (the same functions as the local pool's); a task whose worker dies is run again by the
    scheduler on another worker (``retries`` more times for a task that raises; an analysis
    never raises: a failure is its row). The workers must import this package and read the
    recordings and write ``OUT`` at the same paths (a shared file system)."""
    from distributed import Client, as_completed

    bar = _Bar(len(items), progress)
    results: list[Any] = [_PENDING] * len(items)
    name = getattr(function, "__name__", None) or function.func.__name__  # type: ignore[attr-defined]
    run = uuid.uuid4().hex[:12]  # keys of this run only (other runs may share the cluster)
    client = Client(address, timeout="30s")
    try:
        futures = {client.submit(function, item, key=f"analyze_bag-{run}-{name}-{index}",
                                 pure=False, retries=1): index
                   for index, item in enumerate(items)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.done()
    finally:
        client.close()
        bar.close()
    return results
