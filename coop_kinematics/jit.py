"""The package's one numba-or-plain switch, at the ground floor (imports nothing of ours).

- ``COOP_KINEMATICS_NO_NUMBA=1`` (or true/yes/on): use the plain Python/numpy functions even
  when numba is installed (numba is optional: ``pip install '.[fast]'``).
- :func:`default_use_numba`: the backend of the generated evaluators built without an explicit
  ``use_numba``, read once per process.
- :func:`compiled`: the same switch for a hand-written kernel (numba ``njit(cache=True)`` or
  the plain function), used the same way by every room of the package.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

NO_NUMBA_ENV = "COOP_KINEMATICS_NO_NUMBA"


@functools.cache
def numba_installed() -> bool:
    """True when numba can be imported (looked up once per process)."""
    return importlib.util.find_spec("numba") is not None


def numba_enabled() -> bool:
    """True when numba is installed and ``COOP_KINEMATICS_NO_NUMBA`` is not set to 1/true."""
    if os.environ.get(NO_NUMBA_ENV, "").strip().lower() in ("1", "true", "yes", "on"):
        return False
    return numba_installed()


@functools.cache
def default_use_numba() -> bool:
    """The backend of evaluators built without ``use_numba``: :func:`numba_enabled`, read
    once per process (reading the environment costs more than a whole evaluation)."""
    return numba_enabled()


_QUIET = threading.local()  # per thread: inside a plain kernel, numpy's warnings are off


def compiled(function: Callable[..., Any]) -> Callable[..., Any]:
    """``function`` compiled by numba (``njit(cache=True, nogil=True)``) when
    :func:`numba_enabled`, else the function itself: the one switch for every hand-written
    kernel of the package (the streams' per-sample arithmetic, the analysis' output
    conversion), the same one the generated evaluators follow, so that a process runs all of
    them compiled or all plain, with the same numbers.

    Without numba the function runs with numpy's floating-point warnings off: overflow to
    inf is expected and checked by the callers, as compiled code has no warnings (a kernel
    calling another pays for the switch once, not per call). The plain
    wrapper keeps the source as ``py_func`` (as a numba dispatcher does), so tests can run
    both side by side.

    Example (in a module file: numba caches by file)::

        @compiled
        def twice(x):
            return 2.0 * x
    """
    if not numba_enabled():

        @functools.wraps(function)
        def plain(*args: Any) -> Any:
            if getattr(_QUIET, "on", False):  # called from a kernel: warnings are off
                return function(*args)
            with np.errstate(all="ignore"):
                _QUIET.on = True
                try:
                    return function(*args)
                finally:
                    _QUIET.on = False

        plain.py_func = function  # type: ignore[attr-defined]
        return plain
    from numba import njit

    return njit(cache=True, nogil=True)(function)
