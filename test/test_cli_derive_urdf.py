"""`derive ROBOT --urdf` writes a URDF that loads back to the same model (issue: URDF)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from coop_kinematics import load_robot


@pytest.mark.parametrize("name", ["3r", "3tr", "2r"])
def test_derive_urdf_round_trip(name: str, tmp_path: Path) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "coop_kinematics.cli.derive", name, "--urdf"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    path = tmp_path / f"{name}.urdf"
    path.write_text(out.stdout)
    original = load_robot(name)
    back = load_robot(path, base_link=original.base_frame, tip_link=original.tip_frame)
    assert back.joint_names == original.joint_names
    assert back.joint_types == original.joint_types
    rng = np.random.default_rng(1)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-2, 2, size=(3, original.n_joints))
        a = original.kinematics(q, qd, qdd, method="reference")
        b = back.kinematics(q, qd, qdd, method="reference")
        for field in ("pose", "jacobian", "jacobian_dot", "twist", "accel", "accel_local"):
            np.testing.assert_allclose(getattr(b, field), getattr(a, field), atol=1e-12)
