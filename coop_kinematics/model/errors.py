"""The one exception a bad robot description raises, and reading a description's file."""

from __future__ import annotations

from pathlib import Path


class RobotFileError(ValueError):
    """A robot description (YAML file, URDF, built-in name) that cannot be used.

    The message is one line: ``<source>: <key>: <what is wrong>``, so a program can
    print it as it is and exit.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {problem}")


def read_file_bytes(path: str | Path) -> bytes:
    """The bytes of the file at ``path``; RobotFileError naming it when it cannot be read."""
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise RobotFileError(str(path), "", f"cannot read the file: {exc.strerror or exc}"
                             ) from None
