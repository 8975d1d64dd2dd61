"""Imports point only toward the model (docs/architecture.md), and the core never imports ROS.

Read from the source (the import statements of every module), since importing a subpackage
imports the package above it first.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "coop_kinematics"

# what each part of the core may import from coop_kinematics
ALLOWED = {
    "jit": set(),
    "model": {"model", "rotation"},
    "kinematics": {"jit", "model", "kinematics", "rotation"},
    "cooperation": {"jit", "model", "kinematics", "cooperation", "rotation"},
    "robot": {"jit", "model", "kinematics", "rotation"},
    "rotation": {"jit"},
}
ROS_MODULES = {"rclpy", "rosidl_runtime_py", "std_msgs", "geometry_msgs", "sensor_msgs",
               "diagnostic_msgs", "builtin_interfaces"}


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _files(part: str) -> list[Path]:
    target = PACKAGE / part
    return sorted(target.rglob("*.py")) if target.is_dir() else [PACKAGE / f"{part}.py"]


@pytest.mark.parametrize("part", sorted(ALLOWED))
def test_imports_point_only_toward_the_model(part: str) -> None:
    files = _files(part)
    assert files and all(f.is_file() for f in files)
    for path in files:
        for name in _imports(path):
            top = name.split(".")[0]
            assert top not in ROS_MODULES, f"{path.name} imports {name} (ROS)"
            if top != "coop_kinematics":
                continue
            inner = name.split(".")[1] if "." in name else ""
            assert inner in ALLOWED[part], (
                f"{path.relative_to(PACKAGE)} imports {name}: {part} may import only "
                f"{sorted(ALLOWED[part])}")


# parts that run without ROS (offline, in plain Python): nothing from coop_kinematics.ros and
# no ROS package, even inside a function (ast.walk sees every import statement)
ROS_FREE = ("analysis", "cli/analyze_bag.py", "description_rules.py", "fleet", "output_messages.py",
            "parameters.py", "rotation.py", "serialized_outputs.py", "streams")


@pytest.mark.parametrize("part", ROS_FREE)
def test_the_offline_analysis_and_what_it_runs_never_import_ros(part: str) -> None:
    target = PACKAGE / part
    files = sorted(target.rglob("*.py")) if target.is_dir() else [target]
    assert files and all(f.is_file() for f in files)
    for path in files:
        for name in _imports(path):
            assert name.split(".")[0] not in ROS_MODULES, f"{path.name} imports {name} (ROS)"
            assert name != "coop_kinematics.ros" and not name.startswith("coop_kinematics.ros."), (
                f"{path.relative_to(PACKAGE)} imports {name}: {part} must run without ROS")


# issue 13: a node file holds wiring only (subscriptions, publishers, timers, callbacks handing
# work to the core); specs, status builders and message code live in their own modules
NODE_FILE_MAX_LINES = 300


def test_every_node_file_is_at_most_300_lines() -> None:
    nodes = sorted((PACKAGE / "ros").glob("*_node.py"))
    assert {"cooperation_node.py", "robot_node.py", "servo_node.py", "sim_node.py"} <= {
        path.name for path in nodes}
    lines = {path.name: len(path.read_text().splitlines()) for path in nodes}
    too_long = {name: n for name, n in lines.items() if n > NODE_FILE_MAX_LINES}
    assert not too_long, (f"node files over {NODE_FILE_MAX_LINES} lines (move what is not "
                          f"wiring out, issue 13): {too_long}")
