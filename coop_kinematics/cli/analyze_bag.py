"""``analyze_bag``: what the tool did relative to the part, from a recording, much faster than
real time, with the numbers the live ``cooperation`` node would have published.

Usage::

    analyze_bag RECORDING [RECORDING ...] --out DIR [--tool-robot 3tr] [--part-robot 2r]
                [--tool-topic /tool/joint_states] [--part-topic /part/joint_states]
                [--force] [--jobs N] [cooperation node parameters as --options]

``RECORDING``: a rosbag2 directory (``metadata.yaml``; sqlite3 or MCAP storage, one file
or split over several), a single ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag``; or a
directory of recordings, or a glob pattern of them. The robot, pairing and estimator
options are the ``cooperation`` node's parameters, with the same names (``--max-skew`` is
``max_skew``), defaults, ranges and descriptions: they are made from the node's own
parameter specs (``coop_kinematics.parameters``, via
``coop_kinematics.analysis.pipeline.pipeline_parameters``), not retyped.

Outputs of one recording in ``DIR``: ``relative.mcap`` and ``metadata.yaml`` (a bag ``ros2
bag play`` plays), ``relative.csv``, ``relative.parquet``, ``inputs.parquet``,
``summary.json``, ``plots/*.png``; the summary is printed on stdout. Several recordings (a
fleet, ``coop_kinematics.fleet``): ``DIR/<recording name>/`` each, analysed in parallel
processes (one per core, ``--jobs``), and the dataset ``DIR/fleet/`` (``relative/``
hive-partitioned by recording, ``summary.parquet``, ``summary.csv``, ``plots/``); a re-run
skips the recordings whose outputs are complete and up to date, unless ``--force``. See
docs/analysis.md.

Exit status: 0 when every recording was analysed whole; 2 with one line per problem on
stderr and nothing written for a bad option, an existing ``DIR`` without ``--force``, a
run-time dependency missing or of a version outside setup.py's range, and, for one
recording, a missing file, something that is not a recording, a wrong message type or a
missing topic, a recording of one robot or without a readable message, or any other
failure of the analysis; 3 when a recording was analysed only as far as it could be read
(damaged or truncated: stderr and the summary say what was skipped), or, in a fleet, when
any recording was not analysed whole (its row in ``fleet/summary.*`` says why).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from pathlib import Path
from typing import Any

__all__ = ["build_parser", "main"]

PROG = "analyze_bag"
DEFAULT_TOOL_TOPIC = "/tool/joint_states"
DEFAULT_PART_TOPIC = "/part/joint_states"


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def _parameter_options(parser: argparse.ArgumentParser) -> None:
    """One option per offline parameter of the cooperation node, from its spec."""
    from coop_kinematics.analysis.pipeline import pipeline_parameters

    group = parser.add_argument_group(
        "cooperation node parameters (same names, defaults and meaning as the node's)")
    for spec in pipeline_parameters():
        default = spec.default
        kwargs: dict[str, Any] = {"default": default, "dest": spec.name}
        shown = default
        if isinstance(default, list):
            kwargs.update(nargs=len(default), type=float, metavar=("X", "Y", "Z", "ROLL",
                                                                  "PITCH", "YAW"))
            shown = " ".join(f"{v:g}" for v in default)
        elif isinstance(default, bool):
            raise TypeError(f"no option form for the bool parameter {spec.name}")
        elif isinstance(default, int):
            kwargs.update(type=int, metavar="N")
        elif isinstance(default, float):
            kwargs.update(type=float, metavar="S" if spec.name in ("max_skew", "stale_timeout",
                                                                  "estimator_max_gap")
                          else "X")
        else:
            kwargs.update(type=str)
            if spec.choices:
                kwargs["choices"] = spec.choices
            else:
                kwargs["metavar"] = "NAME"
        text = spec.description.replace("%", "%%")
        kwargs["help"] = f"{text} (node parameter {spec.name}; default: {shown!s})"
        group.add_argument(_option(spec.name), **kwargs)


def build_parser() -> argparse.ArgumentParser:
    """The ``analyze_bag`` command line."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description=(
            "Analyse recordings of two cooperating robots' joint states offline: the tool's "
            "motion relative to the workpiece exactly as the cooperation node computes it "
            "(same validation, estimator and pairing), written as a replayable bag "
            "(relative.mcap), a CSV, a summary and plots."
        ),
        epilog=(
            "Example: analyze_bag demo_bag --tool-robot 3tr --part-robot 2r --out analysis. "
            "Exit status: 0 complete, 2 nothing analysed (bad recording or option), "
            "3 partial (damaged recording, analysed as far as readable)."
        ),
    )
    parser.add_argument("recordings", nargs="+", metavar="RECORDING",
                        help="rosbag2 directory (sqlite3 or MCAP), .mcap or .db3 file, or "
                             "ROS 1 .bag; or a directory or glob pattern of recordings")
    parser.add_argument("--out", required=True, type=Path, metavar="DIR",
                        help="output directory (refused if it exists, unless --force); with "
                             "several recordings, one subfolder per recording and the "
                             "dataset in DIR/fleet/ (an earlier fleet analysis is updated)")
    parser.add_argument("--tool-topic", default=DEFAULT_TOOL_TOPIC,
                        help=f"the tool robot's JointState topic (default {DEFAULT_TOOL_TOPIC})")
    parser.add_argument("--part-topic", default=DEFAULT_PART_TOPIC,
                        help=f"the part robot's JointState topic (default {DEFAULT_PART_TOPIC})")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing DIR that holds an earlier analysis; in a "
                             "fleet, analyse again recordings that are up to date")
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help="recordings analysed at once (default: one per core)")
    parser.add_argument("--scheduler", default=os.environ.get("DASK_SCHEDULER_ADDRESS"),
                        metavar="ADDRESS",
                        help="run the recordings' tasks on the Dask distributed cluster of "
                             "this scheduler (tcp://HOST:8786; default: "
                             "$DASK_SCHEDULER_ADDRESS, else this machine's process pool; "
                             "needs the fleet extra: pip install '.[fleet]')")
    parser.add_argument("--split-minutes", type=float, default=None, metavar="N",
                        help="a recording longer than N minutes (fractions allowed) is "
                             "analysed as several tasks of N minutes each, run in parallel, "
                             "with the same outputs as one task (a fleet run, even for one "
                             "recording; default: one task per recording)")
    parser.add_argument("--no-plots", action="store_true",
                        help="leave plots/ out (drawing them takes about a second)")
    _parameter_options(parser)
    return parser


class UsageError(Exception):
    """A bad option or output directory: one line."""


def _values(options: argparse.Namespace) -> dict[str, Any]:
    """The node parameter values, checked against the specs (one line naming the option)."""
    from coop_kinematics.analysis.pipeline import pipeline_parameters
    from coop_kinematics.parameters import validate_parameter_value

    values = {}
    for spec in pipeline_parameters():
        value = getattr(options, spec.name)
        if isinstance(value, tuple):
            value = list(value)
        problem = validate_parameter_value(spec, value)
        if problem is not None:
            raise UsageError(f"{_option(spec.name)}: {problem}")
        values[spec.name] = value
    return values


def _as_options(text: str) -> str:
    """A configuration message naming node parameters, with the options' names instead."""
    return re.sub(r"parameters? '([a-z_]+)'(?:/'([a-z_]+)')?",
                  lambda m: "/".join(_option(g) for g in m.groups() if g), text)


def _holds_analysis(directory: Path) -> bool:
    """True if ``directory`` is empty or holds analyze_bag outputs only (safe to replace)."""
    entries = list(directory.iterdir())
    if not entries:
        return True
    if (directory / "summary.json").is_file():
        return True
    return all(entry.is_dir() and ((entry / "summary.json").is_file()
                                   or (entry.name == "fleet" and (entry / "tasks").is_dir()))
               for entry in entries)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def _result(recording: Any, pipeline: Any, out_dir: Path, progress: bool | None, plots: bool
            ) -> tuple[int, str, str, list[str]]:
    """One opened recording analysed: exit code, summary text, error, skipped parts. Any
    failure is one line and exit 2 (never a traceback, never a hang)."""
    from coop_kinematics.analysis.analyze import EXIT_BAD_INPUT, analyze_recording, summary_text

    try:
        result = analyze_recording(recording, pipeline, out_dir, progress=progress,
                                   plots=plots)
    except Exception as exc:  # whatever fails: one line naming the recording, exit 2
        return EXIT_BAD_INPUT, "", f"{recording.path}: analysis failed ({_one_line(exc)})", []
    finally:
        recording.close()
    text = summary_text(result.summary, result.out_dir) if result.summary else ""
    return result.exit_code, text, result.error, list(result.problems)


def _run(options: argparse.Namespace) -> int:
    from coop_kinematics.analysis.dependencies import check_dependencies

    problems = check_dependencies()
    if problems:  # a wrong version first on the path: stop before reading anything
        raise UsageError(problems[0])
    from coop_kinematics.analysis.analyze import EXIT_BAD_INPUT
    from coop_kinematics.analysis.pipeline import CooperationPipeline
    from coop_kinematics.analysis.recording import RecordingError, open_recording
    from coop_kinematics.fleet.inputs import InputError, expand
    from coop_kinematics.parameters import ConfigurationError

    values = _values(options)
    if options.jobs is not None and options.jobs < 1:
        raise UsageError(f"--jobs: must be at least 1, got {options.jobs}")
    if options.split_minutes is not None and not options.split_minutes > 0:
        raise UsageError(f"--split-minutes: must be more than 0, got {options.split_minutes:g}")
    try:  # robots, bases, estimator: checked (and compiled) once, before anything is read
        pipeline = CooperationPipeline(values)
    except ConfigurationError as exc:
        raise UsageError(_as_options(str(exc))) from exc
    try:
        recordings, expanded = expand(options.recordings)
    except InputError as exc:
        raise UsageError(str(exc)) from exc
    if len(recordings) > 1 or expanded or options.scheduler or options.split_minutes:
        return _fleet_run(options, values, recordings)
    out = Path(options.out)
    if out.exists():
        if not options.force:
            raise UsageError(f"{out}: exists already (give --force to replace it)")
        if not out.is_dir() or not _holds_analysis(out):
            raise UsageError(f"{out}: exists and does not hold an analyze_bag output; not "
                             "replacing it")
    try:
        recording = open_recording(recordings[0], options.tool_topic, options.part_topic)
    except RecordingError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    exit_code, text, error, skipped = _result(recording, pipeline, out, None,
                                              not options.no_plots)
    if text:
        print(text, flush=True)
    for line in skipped:
        print(f"{PROG}: warning: {line}", file=sys.stderr)
    if error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
    return exit_code


def _fleet_run(options: argparse.Namespace, values: dict[str, Any],
               recordings: list[Path]) -> int:
    """Several recordings (or a directory or pattern of them): one task each, the dataset
    in ``OUT/fleet/`` (``coop_kinematics.fleet``); exit 3 when any recording was not
    analysed whole."""
    from coop_kinematics.analysis.analyze import EXIT_OK, EXIT_PARTIAL
    from coop_kinematics.fleet.engine import run_dask, run_fleet, run_local
    from coop_kinematics.fleet.inputs import FLEET_DIR, output_names
    from coop_kinematics.fleet.task import Task

    if options.scheduler:
        import importlib.util

        if importlib.util.find_spec("distributed") is None:
            raise UsageError("--scheduler: Dask distributed is not installed (pip install "
                             "'coop_kinematics[fleet]')")
    out = Path(options.out)
    if out.exists():
        if not out.is_dir():
            raise UsageError(f"{out}: exists and is not a directory")
        if not (out / FLEET_DIR).is_dir():
            if any(out.iterdir()) and not options.force:
                raise UsageError(f"{out}: exists already and holds no fleet analysis (give "
                                 "--force to replace it)")
            if not _holds_analysis(out):
                raise UsageError(f"{out}: exists and does not hold an analyze_bag output; "
                                 "not replacing it")
            import shutil

            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [Task(str(r), name, str(out), values, options.tool_topic, options.part_topic,
                  not options.no_plots, options.force)
             for r, name in zip(recordings, output_names(recordings), strict=True)]
    workers = options.jobs or os.cpu_count() or 1
    progress = sys.stderr.isatty()
    if options.scheduler:
        def runner(function: Any, items: list[Any]) -> list[Any]:
            return run_dask(function, items, options.scheduler, progress)
    else:
        def runner(function: Any, items: list[Any]) -> list[Any]:
            return run_local(function, items, workers, progress)
    results = run_fleet(tasks, out, runner, not options.no_plots, options.split_minutes)
    code = EXIT_OK
    for result in results:
        if result["text"]:
            print(result["text"], flush=True)
        for line in result["problems"]:
            print(f"{PROG}: warning: {line}", file=sys.stderr)
        if result["error"]:
            print(f"{PROG}: error: {result['error']}", file=sys.stderr)
        if result["exit_status"] != EXIT_OK:
            code = EXIT_PARTIAL
    skipped = sum(r["up_to_date"] for r in results)
    failed = sum(r["exit_status"] != EXIT_OK for r in results)
    split = [r["parts"] for r in results if "parts" in r]
    print(f"fleet: {len(results)} recordings ({skipped} up to date, not redone; {failed} "
          f"not analysed whole" + (f"; {len(split)} split into {sum(split)} tasks"
                                   if split else "")
          + f"): {out / FLEET_DIR}/summary.csv", flush=True)
    return code


def main(argv: list[str] | None = None) -> int:
    """Console script ``analyze_bag``: exit 0, 2 or 3 (see the module docstring)."""
    parser = build_parser()
    try:
        options = parser.parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:  # --help (0) or argparse's usage error (2)
        return int(exc.code or 0)
    try:
        return _run(options)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # whatever else fails (a dependency, the machine): one line
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
