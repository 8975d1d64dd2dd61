"""Executor choice and the common ``main`` of the package's node executables.

What this module offers:

- ``make_executor(name, context=None)``: ``"single_threaded"`` (rclpy's
  SingleThreadedExecutor, ``DEFAULT_EXECUTOR``) or ``"events"``
  (``rclpy.experimental.EventsExecutor``); ``coop_kinematics/parameters.py`` says why.
- ``spin_until_shutdown(executor, context=None, should_stop=None)``: a ``spin_once``
  loop. Use it instead of ``executor.spin()``: on this rclpy (7.1.6) the EventsExecutor's
  ``spin()`` busy-polls (it uses CPU while no message comes) and never returns to Python,
  so Ctrl-C is not seen; its ``spin_once(timeout)`` loop idles and is interruptible.
- ``run_node_main(node_class, args, prog, parameters=(), summary="")``: the body of a
  node's ``main(args=None)``: ``--help`` (the arguments that are not ``--ros-args``)
  prints the summary and the parameter table and returns 0 without starting ROS; an
  unknown argument returns 2; otherwise
  ``rclpy.init(args)``, ``node = build_whole(node_class)``, spin it on the executor named by the
  node's ``executor`` parameter (if it has one), and return the exit code: 0 after
  Ctrl-C / SIGTERM (at any moment, start-up included) / ``ExternalShutdownException``;
  2 with one line on stderr for a ``ConfigurationError``, a ``RobotFileError`` or
  invalid ``--ros-args``.
- ``ros_args_problem(argv)``: the common mistakes in ``--ros-args`` (``-p`` / ``--param``
  without ``name:=value``, ``-r`` / ``--remap`` without ``from:=to``, either flag last),
  found before rcl sees them, so the one line printed is ours (rcl logs its own
  ``[ERROR] ... Failed to parse global arguments`` line, which cannot be suppressed, for
  whatever it refuses itself; our line then carries its message, cut before the C source
  locations).
- ``build_whole(node_class)``: ``node_class()``, destroying the half-built node when its
  constructor raises.
- The demos' ``main`` (``coop_demo``, ``coop_servo_demo``): ``run_demo(prog, argv,
  parse_args, run)`` (options, a private context, exit code 2 with one line for bad
  configuration, every node destroyed at the end), ``spin_and_print(executor, print_rate,
  row, end_at)`` (the live table), ``positive_number`` (an argparse type).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import math
import signal
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from coop_kinematics.model.errors import RobotFileError
from coop_kinematics.parameters import (
    DEFAULT_EXECUTOR,
    EXECUTOR_CHOICES,
    ConfigurationError,
    ParameterSpec,
)

__all__ = [
    "DEFAULT_EXECUTOR",
    "EXECUTOR_CHOICES",
    "build_whole",
    "make_executor",
    "positive_number",
    "ros_args_problem",
    "run_demo",
    "run_node_main",
    "spin_and_print",
    "spin_until_shutdown",
]


def make_executor(name: str = DEFAULT_EXECUTOR, context=None):
    """A new executor: ``"events"`` (EventsExecutor) or ``"single_threaded"``."""
    if name == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    if name == "single_threaded":
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor must be one of {EXECUTOR_CHOICES}, got {name!r}")


def spin_until_shutdown(
    executor,
    context=None,
    should_stop: Callable[[], bool] | None = None,
    period_s: float = 0.1,
) -> None:
    """Run ``executor.spin_once(period_s)`` until the context shuts down or ``should_stop()``."""
    if context is None:
        context = rclpy.get_default_context()
    while context.ok() and not (should_stop is not None and should_stop()):
        executor.spin_once(timeout_sec=period_s)


def _first_line(exc: BaseException) -> str:
    """The first line of the message; rcl's is cut before its C source locations."""
    text = str(exc).strip()
    line = text.splitlines()[0] if text else type(exc).__name__
    cut = line.find(", at /")
    return line[:cut] if cut > 0 else line


_VALUE_FLAGS = {
    "-p": "name:=value",
    "--param": "name:=value",
    "-r": "from:=to",
    "--remap": "from:=to",
}


def ros_args_problem(argv: Sequence[str]) -> str | None:
    """What is wrong with a ``-p``/``-r`` rule inside ``--ros-args`` in ``argv``, or None."""
    in_ros_args = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg in _VALUE_FLAGS:
            expected = _VALUE_FLAGS[arg]
            if i + 1 >= len(argv) or argv[i + 1] in ("--", "--ros-args"):
                return f"missing argument after {arg} (expected {expected})"
            i += 1
            rule = argv[i]
            left, sep, right = rule.partition(":=")
            needs_right = expected == "from:=to"
            if not sep or not left or left.startswith(":") or (needs_right and not right):
                return f"invalid argument after {arg}: {rule!r} (expected {expected})"
        i += 1
    return None


def parameter_help(parameters: Sequence[ParameterSpec]) -> str:
    """The parameter table of a node's ``--help``: name, default, description."""
    lines = ["ROS parameters (set with --ros-args -p name:=value):"]
    for spec in parameters:
        lines.append(f"  {spec.name} (default: {spec.default!r})")
        lines.extend(
            textwrap.wrap(spec.description, 76, initial_indent="      ", subsequent_indent="      ")
        )
    return "\n".join(lines)


def _parse_command_line(
    args: list[str] | None, prog: str, parameters: Sequence[ParameterSpec], summary: str
) -> int | None:
    """Handle ``--help`` and unknown arguments; None means: go on and start the node."""
    parser = argparse.ArgumentParser(
        prog=prog,
        usage=f"{prog} [-h] [--ros-args ...]",
        description=summary,
        epilog=parameter_help(parameters),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    argv = list(sys.argv if args is None else args)
    problem = ros_args_problem(argv)
    if problem is not None:  # before rcl sees them: rcl would log a line of its own first
        print(f"{prog}: error: {problem}", file=sys.stderr)
        return 2
    try:
        own_args = remove_ros_args(argv)[1:]
    except Exception as exc:  # rcl refuses malformed --ros-args with RCLError
        print(f"{prog}: error: invalid arguments: {_first_line(exc)}", file=sys.stderr)
        return 2
    try:
        parser.parse_args(own_args)
    except SystemExit as exc:  # --help (0) or an unknown argument (2, message printed)
        return int(exc.code or 0)
    return None


def build_whole(node_class: type[Node], **node_kwargs: Any) -> Node:
    """``node_class(**node_kwargs)``; if its constructor raises (bad configuration), the
    half-built node is destroyed before the exception goes on.

    A constructor that fails after ``Node.__init__`` leaves an rcl node with publishers,
    subscriptions and timers that nothing destroys: the exception's traceback and the
    node's own reference cycles keep them until some later garbage collection, which then
    finalizes rcl and DDS entities at an arbitrary point -- after ``rclpy.try_shutdown()``,
    or in the middle of the next start in the same process. Destroyed here, they go while
    their context is still up, in a fixed order (rclpy's own ``Node.destroy_node`` destroys
    entities eagerly for the same reason: ros2/build_cop#248, a possible hang).
    """
    node = node_class.__new__(node_class)
    try:
        node.__init__(**node_kwargs)
    except BaseException:
        # (if Node.__init__ itself failed, there is no rcl node to destroy)
        with contextlib.suppress(Exception):
            node.destroy_node()
        raise
    return node


def run_node_main(
    node_class: type[Node],
    args: list[str] | None,
    prog: str,
    parameters: Sequence[ParameterSpec] = (),
    summary: str = "",
) -> int:
    """Run one node until shutdown; return the process exit code (0 or 2)."""
    early = _parse_command_line(args, prog, parameters, summary)
    if early is not None:
        return early
    node = None
    executor = None
    # Ctrl-C / SIGTERM only set a flag, checked between spin_once calls (<= 0.1 s). rclpy's
    # own handlers are off: they shut the context down at once, which during start-up makes
    # rcl or executor construction fail halfway (tracebacks from rcl and Executor.__del__).
    stop = threading.Event()

    def request_stop(signum, frame) -> None:
        stop.set()

    previous = {}
    if threading.current_thread() is threading.main_thread():  # signal.signal's requirement
        previous = {
            sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)
        }
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except rclpy.exceptions.ROSInterruptException:
            return 0
        except Exception as exc:  # rcl refuses malformed --ros-args with RCLError
            print(f"{prog}: error: invalid arguments: {_first_line(exc)}", file=sys.stderr)
            return 2
        node = build_whole(node_class)
        name = DEFAULT_EXECUTOR
        if node.has_parameter("executor"):
            name = node.get_parameter("executor").value
        executor = make_executor(name)
        executor.add_node(node)
        # what exists now lives as long as the node (modules, numba, the model): frozen, it is
        # left out of the cyclic collector's full passes, which otherwise walk all of it in
        # the middle of the message stream
        gc.collect()
        gc.freeze()
        spin_until_shutdown(executor, should_stop=stop.is_set)
    except (ConfigurationError, RobotFileError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


# -- the demos ---------------------------------------------------------------------------


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def run_demo(prog: str, argv: list[str] | None,
             parse_args: Callable[[list[str]], argparse.Namespace],
             run: Callable[[argparse.Namespace, Context, Any, list[Node]], int]) -> int:
    """A demo's ``main``: ``parse_args(argv)`` (``--help``: 0, a usage error: 2), then
    ``run(options, context, executor, nodes)`` on a new private context and an executor of
    ``options.executor``; afterwards the executor is shut down and the nodes ``run`` appended
    to ``nodes`` closed (those with a ``close()``: a recorder finishes its bag even after an
    error) and destroyed. Returns what ``run`` returns, or 2 with one line on stderr for a
    ``ConfigurationError`` / ``RobotFileError``."""
    try:
        options = parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    context = Context()
    rclpy.init(context=context)
    executor = make_executor(options.executor, context=context)
    nodes: list[Node] = []
    try:
        return run(options, context, executor, nodes)
    except (ConfigurationError, RobotFileError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    finally:
        for node in nodes:
            if hasattr(node, "close"):
                node.close()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()


def spin_and_print(executor: Any, print_rate: float, row: Callable[[float], str],
                   end_at: Callable[[float], float],
                   after_spin: Callable[[], None] | None = None) -> float:
    """Spin ``executor`` until the monotonic time reaches ``end_at(now)`` (asked every turn),
    printing ``row(seconds since the start)`` ``print_rate`` times a second and calling
    ``after_spin()`` after each ``spin_once``; Ctrl-C ends it early (``interrupted``).
    Returns the seconds it ran."""
    start = time.monotonic()
    next_print = start + 1.0 / print_rate
    try:
        while (now := time.monotonic()) < (end := end_at(now)):
            if now >= next_print:
                print(row(now - start), flush=True)
                next_print += 1.0 / print_rate
            executor.spin_once(timeout_sec=min(0.05, max(0.0, min(next_print, end) - now)))
            if after_spin is not None:
                after_spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        print("interrupted", flush=True)
    return time.monotonic() - start
