"""The ``derive`` command: closed forms printed for built-in robots, YAML files and URDFs.

Run both as a subprocess (``python -m coop_kinematics.cli.derive``, what the console script
executes) and in-process through ``main(argv)``. The printed expressions are parsed back
(test side only) and compared with the papers' equations, so the assertions are about the
content, not the layout alone.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import sympy as sp
from sympy.parsing.sympy_parser import parse_expr

from coop_kinematics.cli.derive import QUANTITIES, main
from coop_kinematics.model.builtin import builtin_robot_path

REPO = Path(__file__).resolve().parents[1]
PYTHON = REPO / ".venv" / "bin" / "python"


def _python() -> str:
    return str(PYTHON) if PYTHON.exists() else sys.executable


def run_derive(*args: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return subprocess.run(
        [_python(), "-m", "coop_kinematics.cli.derive", *args],
        capture_output=True, text=True, cwd=REPO, env=env, timeout=300, check=False,
    )


def entries(text: str) -> dict[str, sp.Expr]:
    """``{label: expression}`` from the text format's ``label = expression`` lines."""
    names = {f"{p}{k}": sp.Symbol(f"{p}{k}", real=True)
             for p in ("q", "qd", "qdd") for k in range(1, 10)}
    out = {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        label, _, expr = line.partition(" = ")
        assert expr, f"not a 'label = expression' line: {line!r}"
        local = dict(names)
        local.update({n: sp.Symbol(n, real=True, positive=True)
                      for n in re.findall(r"\b([a-z]\w*)\b", expr)
                      if n not in names and n not in ("sin", "cos")})
        out[label] = parse_expr(expr, local_dict=local)
    return out


def _is_zero(expr: sp.Expr) -> bool:
    """Structural symbols differ (assumptions), so compare by name: rebuild, then simplify."""
    by_name = {s: sp.Symbol(s.name) for s in expr.free_symbols}
    return sp.simplify(sp.trigsimp(sp.expand(expr.xreplace(by_name)))) == 0


def _sym(name: str) -> sp.Symbol:
    return sp.Symbol(name)


q1, q2, q3 = _sym("q1"), _sym("q2"), _sym("q3")
l0, l1, l2, l3 = _sym("l0"), _sym("l1"), _sym("l2"), _sym("l3")
s1, c1, s2, c2 = sp.sin(q1), sp.cos(q1), sp.sin(q2), sp.cos(q2)
EQ38 = {  # seed 000, eq. 38: the 3R tool position
    "pose.p_x": l1 * c1 + l2 * s1 * s2 + l3 * s1 * c2,
    "pose.p_y": l2 * c2 - l3 * s2,
    "pose.p_z": l0 - l1 * s1 + l2 * c1 * s2 + l3 * c1 * c2,
}


# --------------------------------------------------------------------------- subprocess
def test_derive_3r_pose_subprocess_prints_eq38():
    result = run_derive("3r", "--what", "pose")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    values = entries(result.stdout)
    for label, expected in EQ38.items():
        assert _is_zero(values[label] - expected), (label, values[label])
    # eq. 37, one entry of the orientation, and the homogeneous row
    assert _is_zero(values["pose.R[2,3]"] + s2)
    assert [values[f"pose.T[4,{c}]"] for c in (1, 2, 3, 4)] == [0, 0, 0, 1]
    header = [line for line in result.stdout.splitlines() if line.startswith("#")]
    text = "\n".join(header)
    assert "frame: {4} (tip 'tool')" in text
    assert "linear first [vx vy vz wx wy wz]" in text
    assert "local = R^T times base" in text
    assert "classical" in text


def test_derive_help_subprocess():
    result = run_derive("--help")
    assert result.returncode == 0
    assert result.stdout.startswith("usage: derive")
    for name in QUANTITIES:
        assert name in result.stdout
    for flag in ("--what", "--frame", "--format", "--base-link", "--tip-link"):
        assert flag in result.stdout


def test_derive_unknown_robot_subprocess_exit_2_one_line():
    result = run_derive("no_such_robot")
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "no_such_robot" in lines[0]
    assert "Traceback" not in result.stderr


def test_derive_missing_file_subprocess_exit_2_one_line(tmp_path):
    missing = tmp_path / "absent.yaml"
    result = run_derive(str(missing))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(missing) in lines[0], result.stderr


# --------------------------------------------------------------------------- in-process
def test_derive_main_jacobian_of_frame3_is_eq47_49(capsys):
    """Seed 000 eqs. 47 and 49: columns 1 and 3 of frame {3}'s Jacobian."""
    assert main(["3r", "--what", "jacobian", "--frame", "3"]) == 0
    out = capsys.readouterr().out
    values = entries(out)
    eq47 = [l2 * c1 * s2 - l1 * s1, 0, -l2 * s1 * s2 - l1 * c1, 0, 1, 0]
    eq49 = [0, 0, 0, s1 * c2, -s2, c1 * c2]
    for row, e47, e49 in zip(("vx", "vy", "vz", "wx", "wy", "wz"), eq47, eq49, strict=True):
        assert _is_zero(values[f"jacobian.J[{row},q1]"] - e47), row
        assert _is_zero(values[f"jacobian.J[{row},q3]"] - e49), row
    assert "# frame: {3} (joint 'q3')" in out


def test_derive_main_frame_by_joint_name_equals_number(capsys):
    assert main(["3r", "--what", "twist", "--frame", "q2"]) == 0
    by_name = capsys.readouterr().out
    assert main(["3r", "--what", "twist", "--frame", "2"]) == 0
    assert capsys.readouterr().out == by_name


def test_derive_main_2r_twist_local_is_seed001_eq28(capsys):
    assert main(["2r", "--what", "twist_local"]) == 0
    values = entries(capsys.readouterr().out)
    q6, qd5, qd6 = _sym("q6"), _sym("qd5"), _sym("qd6")
    a8, b8, d7, d8 = _sym("a8"), _sym("b8"), _sym("d7"), _sym("d8")
    eq28 = [b8 * qd6 + (d7 + d8) * qd5 * sp.cos(q6),
            a8 * qd6 - (d7 + d8) * qd5 * sp.sin(q6),
            -qd5 * (a8 * sp.cos(q6) + b8 * sp.sin(q6))]
    for row, expected in zip(("vx", "vy", "vz"), eq28, strict=True):
        assert _is_zero(values[f"twist_local.{row}"] - expected), row
    assert _is_zero(values["twist_local.wz"] - qd6)


def test_derive_main_3tr_all_quantities_raw(capsys):
    """Every quantity is printed (with --raw: no simplification); 3TR eqs. 10 and 20."""
    assert main(["3tr", "--what", "all", "--raw"]) == 0
    out = capsys.readouterr().out
    for name in QUANTITIES:
        assert f"# {name}: " in out
    values = entries(out)
    assert len([k for k in values if k.startswith("jacobian_dot.")]) == 6 * 4
    assert _is_zero(values["twist.vx"] - _sym("qd3"))
    assert _is_zero(values["twist.vz"] + _sym("qd2"))
    assert _is_zero(values["accel.ay"] - _sym("qdd1"))
    assert _is_zero(values["accel.alpha_z"] - _sym("qdd4"))


def test_derive_main_latex(capsys):
    assert main(["3r", "--what", "pose,twist", "--format", "latex"]) == 0
    out = capsys.readouterr().out
    assert "% frame: {4} (tip 'tool')" in out
    assert r"{}^{0}T_{4} = \left[\begin{matrix}" in out
    assert r"{}^{0}\dot{X}_{4} = " in out
    assert r"l_{3} \sin{\left(q_{1} \right)} \cos{\left(q_{2} \right)}" in out  # eq. 38 term
    assert r"\dot{q}_{3}" in out and "qd3" not in out


def test_derive_main_yaml_path(tmp_path, capsys):
    path = tmp_path / "my_arm.yaml"
    path.write_text(builtin_robot_path("3r").read_text())
    assert main([str(path), "--what", "pose"]) == 0
    values = entries(capsys.readouterr().out)
    assert _is_zero(values["pose.p_y"] - EQ38["pose.p_y"])


_URDF = """<?xml version="1.0"?>
<robot name="rp">
  <link name="base"/>
  <link name="upper"/>
  <link name="flange"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="upper"/><child link="flange"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""


def test_derive_main_urdf_with_links(tmp_path, capsys):
    """A URDF chain base -> flange: p = Rz(q1) (0.25 + q2, 0, 0) + (0, 0, 0.5)."""
    path = tmp_path / "rp.urdf"
    path.write_text(_URDF)
    assert main([str(path), "--base-link", "base", "--tip-link", "flange", "--what", "pose"]) == 0
    values = entries(capsys.readouterr().out)
    assert _is_zero(values["pose.p_x"] - (sp.Rational(1, 4) + q2) * c1)
    assert _is_zero(values["pose.p_y"] - (sp.Rational(1, 4) + q2) * s1)
    assert _is_zero(values["pose.p_z"] - sp.Rational(1, 2))
    # the chain's end is what --tip-link says: one joint up to "upper"
    argv = [str(path), "--base-link", "base", "--tip-link", "upper", "--what", "jacobian"]
    assert main(argv) == 0
    values = entries(capsys.readouterr().out)
    assert len([k for k in values if k.startswith("jacobian.")]) == 6


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["no_such_robot"], "no_such_robot"),
        (["3r", "--what", "pose,velocity"], "velocity"),
        (["3r", "--what", ","], "--what"),
        (["3r", "--frame", "7"], "7"),
        (["3r", "--frame", "elbow"], "elbow"),
        (["3r", "--base-link", "base"], "base_link"),
    ],
)
def test_derive_main_bad_input_exit_2_one_line(argv, needle, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("derive: ")
    assert needle in lines[0]


def test_derive_main_bad_urdf_exit_2(tmp_path, capsys):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'/>")  # not well-formed
    assert main([str(path), "--base-link", "a", "--tip-link", "a"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0]


_URDF_NOISY = """<?xml version="1.0"?>
<robot name="elbow">
  <link name="base"/>
  <link name="upper"/>
  <link name="fore"/>
  <link name="flange"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796325 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="tool" type="fixed">
    <parent link="fore"/><child link="flange"/>
    <origin xyz="0 0 0.425" rpy="0 0 0"/>
  </joint>
</robot>
"""


def test_derive_main_urdf_float_geometry_prints_decimals(tmp_path, capsys):
    """A URDF with the usual 1.570796325 for pi/2: decimals, no 1e-9 noise terms, and the
    printed position equals the numeric kinematics."""
    path = tmp_path / "elbow.urdf"
    path.write_text(_URDF_NOISY)
    assert main([str(path), "--base-link", "base", "--tip-link", "flange", "--what", "pose"]) == 0
    out = capsys.readouterr().out
    assert "# numbers: decimals to 8 significant digits" in out
    values = entries(out)
    for label in ("pose.p_x", "pose.p_y", "pose.p_z"):
        text = sp.sstr(values[label])
        assert "e-" not in text, text  # 0.425 cos(1.570796325) = 7.6e-10 is dropped
    from coop_kinematics import load_robot

    robot = load_robot(path, base_link="base", tip_link="flange")
    q = (0.3, -0.8)
    numeric = robot.kinematics(q).pose[:3, 3]
    subs = {_sym("q1"): q[0], _sym("q2"): q[1]}
    for i, label in enumerate(("pose.p_x", "pose.p_y", "pose.p_z")):
        expr = values[label].xreplace({s: sp.Symbol(s.name) for s in values[label].free_symbols})
        assert abs(float(expr.subs(subs)) - numeric[i]) < 1e-8
    # exact on request: the same number of entries, but the noise is kept
    assert main([str(path), "--base-link", "base", "--tip-link", "flange", "--what", "pose",
                 "--numbers", "exact"]) == 0
    assert "# numbers:" not in capsys.readouterr().out
