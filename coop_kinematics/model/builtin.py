"""Where the built-in robot files (``config/robots/*.yaml``) are found.

The same files serve a source checkout, a ``pip install`` and a colcon install;
they are looked up, in order, in:

1. the source tree: ``<repo>/config/robots`` beside the ``coop_kinematics`` package;
2. the install prefix the package was installed into:
   ``<prefix>/share/coop_kinematics/config/robots`` (colcon and pip both put
   them there via ``data_files``);
3. ``sys.prefix`` (a virtual environment);
4. every prefix on ``AMENT_PREFIX_PATH`` (a sourced ROS workspace).

No ROS import is needed for this: ``AMENT_PREFIX_PATH`` is read directly.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

PACKAGE = "coop_kinematics"
_SHARE_SUBDIR = Path("share") / PACKAGE / "config" / "robots"


def robot_directories() -> list[Path]:
    """Existing directories that may hold built-in robot files, in lookup order."""
    here = Path(__file__).resolve()
    package_dir = here.parents[1]  # .../coop_kinematics
    candidates = [package_dir.parent / "config" / "robots"]
    # <prefix>/lib/pythonX.Y/site-packages/coop_kinematics -> <prefix>
    if len(package_dir.parents) >= 4:
        candidates.append(package_dir.parents[3] / _SHARE_SUBDIR)
    candidates.append(Path(sys.prefix) / _SHARE_SUBDIR)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(Path(prefix) / _SHARE_SUBDIR)
    seen: set[Path] = set()
    found = []
    for c in candidates:
        if c.is_dir() and c not in seen:
            seen.add(c)
            found.append(c)
    return found


def builtin_robot_names() -> list[str]:
    """Names of the built-in robots (file stems), sorted."""
    names: set[str] = set()
    for d in robot_directories():
        names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def builtin_robot_path(name: str) -> Path | None:
    """The file of built-in robot ``name``, or None when there is none."""
    for d in robot_directories():
        candidate = d / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    return None
