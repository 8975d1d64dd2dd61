"""The one exception a bad robot description raises."""

from __future__ import annotations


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
