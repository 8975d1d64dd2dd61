"""The recordings a fleet run reads: ``expand(arguments)`` and ``output_names(recordings)``.

An argument is a recording (a rosbag2 directory with ``metadata.yaml``, whatever its
number of files: a split recording is one recording; a ``.mcap``, ``.db3`` or ``.bag``
file), a directory of recordings (searched recursively, in name order; a rosbag2
directory's own files are not recordings of their own), or a glob pattern
(``"runs/2026-12-*"``, matches in name order, each expanded as an argument).
"""

from __future__ import annotations

import glob
from collections.abc import Sequence
from pathlib import Path

__all__ = ["RECORDING_SUFFIXES", "InputError", "expand", "output_names"]

RECORDING_SUFFIXES = (".mcap", ".db3", ".bag")
FLEET_DIR = "fleet"


class InputError(Exception):
    """An argument that names no recording: one line."""


def _is_pattern(text: str) -> bool:
    return any(c in text for c in "*?[")


def _recordings_in(directory: Path) -> list[Path]:
    found = []
    for child in sorted(directory.iterdir()):
        if child.is_dir():
            if (child / "metadata.yaml").is_file():
                found.append(child)
            else:
                found.extend(_recordings_in(child))
        elif child.suffix in RECORDING_SUFFIXES:
            found.append(child)
    return found


def expand(arguments: Sequence[str]) -> tuple[list[Path], bool]:
    """The recordings the arguments name, in order, each once; and whether any argument
    was a directory of recordings or a pattern (then the run is a fleet run even for one
    recording). A missing path that is no pattern is kept: opening it says what is wrong."""
    recordings: list[Path] = []
    expanded = False
    for argument in arguments:
        path = Path(argument)
        if not path.exists() and _is_pattern(argument):
            matches = sorted(glob.glob(argument))
            if not matches:
                raise InputError(f"{argument}: no recording matches this pattern")
            expanded = True
            candidates = [Path(m) for m in matches]
        else:
            candidates = [path]
        for candidate in candidates:
            if candidate.is_dir() and not (candidate / "metadata.yaml").is_file():
                inside = _recordings_in(candidate)
                if not inside:
                    raise InputError(f"{candidate}: not a recording (a directory without "
                                     "metadata.yaml) and no recording in it")
                expanded = True
                recordings.extend(inside)
            else:
                recordings.append(candidate)
    unique: list[Path] = []
    seen: set[Path] = set()
    for recording in recordings:
        key = recording.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(recording)
    return unique, expanded


def output_names(recordings: Sequence[Path]) -> list[str]:
    """Each recording's folder name: its directory name or file stem, ``_2``, ``_3``, ...
    appended in order when names collide (``fleet`` is the dataset's own folder)."""
    used = {FLEET_DIR}
    names = []
    for recording in recordings:
        base = (recording.name if recording.is_dir() else recording.stem) or "recording"
        name, k = base, 1
        while name in used:
            k += 1
            name = f"{base}_{k}"
        used.add(name)
        names.append(name)
    return names
