"""Generated modules on disk and in memory, and the compiled kernel of a program.

:func:`compile_program` writes a program's source (:mod:`.emit`) to a per-user cache
directory, named by a hash of the text (the text is a function of the model's numbers
only), imports it and, under numba, compiles its functions with ``cache=True`` so that
numba keeps their machine code beside the file: a new process loads it instead of
compiling. Modules are shared by hash within the process.

- ``COOP_KINEMATICS_CACHE_DIR``: the cache directory (default
  ``$XDG_CACHE_HOME/coop_kinematics`` or ``~/.cache/coop_kinematics``; one sub-directory
  per code-generation version, ``codegen-v3``);
- the backend (numba or plain Python) follows :mod:`coop_kinematics.jit`, the package's one
  switch (``COOP_KINEMATICS_NO_NUMBA=1``).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import os
import platform
import sys
import tempfile
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from coop_kinematics.jit import default_use_numba
from coop_kinematics.kinematics.emit import EMIT_VERSION, generate_source
from coop_kinematics.kinematics.trace import Program

CODEGEN_VERSION = EMIT_VERSION
CACHE_DIR_ENV = "COOP_KINEMATICS_CACHE_DIR"
#: Rows per numpy step of the plain batch (its temporaries stay in the processor's cache).
COLUMN_CHUNK = 2048


def cache_directory() -> Path:
    """Where generated modules (and numba's compiled code beside them) are kept.

    ``$COOP_KINEMATICS_CACHE_DIR``, else ``$XDG_CACHE_HOME/coop_kinematics``, else
    ``~/.cache/coop_kinematics``; one sub-directory per codegen version.
    """
    base = os.environ.get(CACHE_DIR_ENV)
    if base:
        root = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        root = (Path(xdg) if xdg else Path.home() / ".cache") / "coop_kinematics"
    return root / f"codegen-v{CODEGEN_VERSION}"


@functools.cache
def support_fingerprint() -> str:
    """Hash of numba_support's source and the machine type, written into numba modules.

    Compiled code of the helpers is cached inside each generated module's cache, so a
    change to them (or another architecture sharing the cache directory) must change the
    generated text, hence its name.
    """
    spec = importlib.util.find_spec("coop_kinematics.kinematics.numba_support")
    assert spec is not None and spec.origin is not None
    text = Path(spec.origin).read_bytes() + platform.machine().encode()
    return hashlib.sha256(text).hexdigest()[:16]


_LOAD_LOCK = threading.Lock()
_MODULES: dict[str, ModuleType] = {}


def _write_module(directory: Path, name: str, source: str) -> Path | None:
    """Write ``source`` to ``directory/name.py`` atomically; None when not writable."""
    path = directory / f"{name}.py"
    try:
        if path.is_file() and path.read_text() == source:
            return path
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(source)
        os.replace(tmp, path)
        return path
    except OSError:
        return None


def _module_name(source: str) -> str:
    return f"coop_kinematics_generated_{hashlib.sha256(source.encode()).hexdigest()[:32]}"


def load_generated_module(source: str) -> ModuleType:
    """Import generated source as a module (file-backed in the cache dir, so numba can cache).

    Modules are shared by source hash within the process. When the cache directory cannot
    be written, the source is compiled from memory (numba then recompiles each process).
    """
    name = _module_name(source)
    with _LOAD_LOCK:
        module = _MODULES.get(name)
        if module is not None:
            return module
        path = _write_module(cache_directory(), name, source)
        if path is not None:
            spec = importlib.util.spec_from_file_location(name, path)
            assert spec is not None and spec.loader is not None
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        else:
            module = ModuleType(name)
            memory_source = source.replace("cache=True", "cache=False")
            exec(compile(memory_source, f"<{name}>", "exec"), module.__dict__)
        _MODULES[name] = module
        return module


@dataclass(frozen=True, eq=False)
class Kernel:
    """The compiled functions of one program.

    Attributes:
        backend: ``"numba"`` or ``"python"``.
        module: the generated module.
        into: ``into(*arrays, out)``: 1-D float64 inputs (the program's arguments), fills
            the flat row ``out``; under numba the compiled function itself.
        batch_into: ``batch_into(*arrays, OUT)``: (N, length) C-contiguous inputs for the
            per-state arguments (1-D for the others), fills the (N, size) ``OUT``.
    """

    backend: str
    module: ModuleType
    into: Callable[..., None]
    batch_into: Callable[..., None]


def compile_program(program: Program, use_numba: bool | None = None) -> Kernel:
    """Generate, load and (under numba) compile ``program``; compiled code comes from the
    disk cache when a process compiled the same text before.

    The single-state function is loaded now (a call with zeros), not at its first use. So
    is the batch function when its machine code is on disk; when it is not, numba compiles
    it at the first batch call instead. Compiling it costs about as much as the single one
    (3.2 s of UR5's 5.7 s, 2026-12-22), and most frames are never batched: a node
    evaluates one state at a time."""
    if use_numba is None:
        use_numba = default_use_numba()
    source = generate_source(program, use_numba, support_fingerprint() if use_numba else "")
    module = load_generated_module(source)
    if use_numba:
        kernel = Kernel("numba", module, module.evaluate_into, module.evaluate_batch_into)
    else:
        kernel = Kernel("python", module, _lists_caller(module.evaluate_lists_into),
                        _columns_caller(program, module.evaluate_columns_into))
    singles = [np.zeros(arg.length) for arg in program.arguments]
    batches = [np.zeros((1, arg.length)) if arg.per_state else np.zeros(arg.length)
               for arg in program.arguments]
    kernel.into(*singles, np.empty(program.layout.size))
    if not use_numba or machine_code_on_disk(module.evaluate_batch_into):
        kernel.batch_into(*batches, np.empty((1, program.layout.size)))
    return kernel


def machine_code_on_disk(dispatcher: Any) -> bool:
    """True when numba's disk cache holds compiled code of ``dispatcher`` (an ``@njit(
    cache=True)`` function): its index file exists. numba has no public call for this; its
    cache's index path is read from the (pinned) numba's ``FunctionCache``. Where that
    attribute is missing the answer is True, so the caller loads (or compiles) now, as
    before this check existed."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    index = getattr(cache_file, "_index_path", None)
    return index is None or os.path.exists(index)


def compiled_before(program: Program) -> bool:
    """True when ``program`` runs under numba by default and a process compiled it before:
    its generated module is in the cache directory (numba's machine code is kept beside it),
    so loading it costs no compilation, only numba's start-up in a new process."""
    if not default_use_numba():
        return False
    source = generate_source(program, True, support_fingerprint())
    name = _module_name(source)
    return name in _MODULES or (cache_directory() / f"{name}.py").is_file()


def _lists_caller(function: Callable[..., None]) -> Callable[..., None]:
    def into(*arrays_and_out: np.ndarray) -> None:
        *arrays, out = arrays_and_out
        function(*(a.tolist() for a in arrays), out)

    return into


def _columns_caller(program: Program, function: Callable[..., None]) -> Callable[..., None]:
    per_state = [arg.per_state for arg in program.arguments]

    def batch_into(*arrays_and_out: np.ndarray) -> None:
        *arrays, out = arrays_and_out
        for start in range(0, out.shape[0], COLUMN_CHUNK):
            part = slice(start, start + COLUMN_CHUNK)
            function(*(a[part] if each else a for a, each in zip(arrays, per_state,
                                                                  strict=True)), out[part])

    return batch_into
