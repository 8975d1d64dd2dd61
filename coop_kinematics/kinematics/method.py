"""Which path computes the kinematics: the one check of the ``method`` users pass.

``"fast"``: the generated straight-line code (``trace.py`` -> ``emit.py`` -> ``cache.py``,
run by ``evaluator.py``), filled in place; ``"reference"``: the plain floating-point sweep of
``reference.py``. The same numbers to 1e-12 (test/test_fast_path.py). ``robot.Robot``,
``cooperation.Cooperation``, ``streams.RobotStream`` and the ``kinematics_method`` parameter
take these names.
"""

from __future__ import annotations

from typing import Literal

__all__ = ["METHODS", "KinematicsMethod", "check_method"]

KinematicsMethod = Literal["fast", "reference"]
METHODS: tuple[KinematicsMethod, ...] = ("fast", "reference")


def check_method(method: str) -> None:
    """Raise ``ValueError`` (one line) unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise ValueError(f"method must be 'fast' or 'reference'; got {method!r}")
