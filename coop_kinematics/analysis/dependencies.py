"""The installed run-time dependencies against the ranges this package declares.

``check_dependencies()`` reads the package's own requirements from its installed metadata
(``importlib.metadata.requires``: setup.py's ``install_requires``, the one place the
ranges are written) and returns one line per dependency that is missing or of a version
outside its range. ``analyze_bag`` stops on the first with exit 2 before reading anything:
an incompatible version found first on the path (the issue's case was rosbags 0.10.11,
which reads differently) fails with one line instead of failing, or hanging, later.

The ranges are written as ``>=X`` / ``<Y`` / ``==Z`` clauses of dotted release numbers (the
only forms setup.py uses); a version's release part is compared number by number.
"""

from __future__ import annotations

import importlib.metadata
import re

__all__ = ["check_dependencies"]

_CLAUSE = re.compile(r"^(>=|<=|==|!=|<|>)\s*([0-9][0-9.]*)$")
_REQUIREMENT = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?\s*(.*)$")


def _release(version: str) -> tuple[int, ...]:
    """The release numbers at the start of ``version`` ("0.11.9" -> (0, 11, 9))."""
    match = re.match(r"^[0-9]+(\.[0-9]+)*", version.strip())
    if match is None:
        raise ValueError(f"not a version: {version!r}")
    return tuple(int(part) for part in match.group(0).split("."))


def _compare(a: tuple[int, ...], b: tuple[int, ...]) -> int:
    width = max(len(a), len(b))
    a, b = a + (0,) * (width - len(a)), b + (0,) * (width - len(b))
    return (a > b) - (a < b)


def _satisfies(version: str, clauses: str) -> bool:
    """True when ``version`` meets every clause of ``clauses`` (">=0.11.9,<0.12")."""
    have = _release(version)
    tests = {">=": lambda c: c >= 0, "<=": lambda c: c <= 0, ">": lambda c: c > 0,
             "<": lambda c: c < 0, "==": lambda c: c == 0, "!=": lambda c: c != 0}
    for clause in filter(None, (c.strip() for c in clauses.split(","))):
        match = _CLAUSE.match(clause)
        if match is None:
            raise ValueError(f"unsupported version clause {clause!r}")
        if not tests[match.group(1)](_compare(have, _release(match.group(2)))):
            return False
    return True


def check_dependencies(package: str = "coop_kinematics") -> list[str]:
    """One line per run-time dependency of ``package`` that is not installed or whose
    installed version is outside the declared range (extras' dependencies are not
    checked); [] when all are fine or the package's metadata is not installed."""
    try:
        requirements = importlib.metadata.requires(package) or []
    except importlib.metadata.PackageNotFoundError:
        return []
    problems = []
    for requirement in requirements:
        if ";" in requirement:  # an extra's, or for another platform
            continue
        match = _REQUIREMENT.match(requirement.strip())
        if match is None:
            continue
        name, clauses = match.group(1), match.group(3).strip().strip("()")
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            problems.append(f"{name} is not installed ({package} needs {name}{clauses})")
            continue
        if clauses and not _satisfies(version, clauses):
            problems.append(f"{name} {version} is installed, but {package} needs "
                            f"{name}{clauses} (pip install '{name}{clauses}')")
    return problems
