"""Bad configuration stops the programs at start: one line naming file/parameter, exit 2.

Each case runs the installed console script (``robot_kinematics`` or ``cooperation``) as a
subprocess with ``--ros-args -p name:=value`` (robot files written to a temporary
directory) and checks: exit code 2, no traceback, exactly one non-empty line on stderr,
starting ``<program>: error: parameter '<name>'`` and containing the file's path and the
offending key where there is one. The cases run one after the other in one child process
(test/console_mains.py: an interpreter start and the imports paid once), each with its own
timeout: a start that hangs or kills the child fails its own case, named with its stacks, and
the cases after it run in a new child. Each test then checks one case.

Malformed ``--ros-args`` (rcl's own parser) are bad configuration too: they are checked,
for both nodes, in test_ros_robot_node_process.py (MALFORMED_ROS_ARGS).

"No code from data": some values are Python expressions that would run code if they were
ever evaluated (``__import__('os').system(...)``, attribute access, lambdas, f-strings,
comprehensions). They go through robot files (coordinates and lengths), through a robot
parameter naming such a file, through the robot parameter itself and through the base-pose
parameters as strings. Each must be refused like any other bad value, and the marker file
their code would create must not exist afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pytest
from console_mains import run_mains

ROBOT_OK = """\
name: ok
lengths: {l0: 0.4, l1: 0.2}
joints:
  - {name: q1, type: R, axis: [0, 0, 1], point: [0, 0, l0]}
  - {name: q2, type: R, axis: [0, 1, 0], point: [0, 0, l0]}
tip:
  position: [l1, 0, l0]
"""


def _replace(old: str, new: str) -> str:
    assert old in ROBOT_OK, old
    return ROBOT_OK.replace(old, new)


def _code(marker: str) -> dict[str, str]:
    """Robot-file texts whose coordinates/lengths are code that would create ``marker``."""
    touch = f"__import__('os').system('touch {marker}')"
    return {
        "code_import_in_point": _replace("point: [0, 0, l0]}\n  - {name: q2",
                                         f'point: ["{touch}", 0, l0]}}\n  - {{name: q2'),
        "code_import_in_length": _replace("l0: 0.4", f'l0: "{touch}"'),
        "code_attribute_access": _replace("position: [l1, 0, l0]",
                                          'position: ["l1.__class__.__mro__", 0, l0]'),
        "code_lambda": _replace("position: [l1, 0, l0]", 'position: ["(lambda: 1)()", 0, l0]'),
        "code_call_open": _replace("position: [l1, 0, l0]",
                                   f"position: [\"open('{marker}', 'w')\", 0, l0]"),
        "code_comprehension": _replace("position: [l1, 0, l0]",
                                       'position: ["[l1 for _ in ()]", 0, l0]'),
        "code_fstring": _replace("position: [l1, 0, l0]", "position: [\"f'{l1}'\", 0, l0]"),
        # only characters the expression grammar allows: refused by the grammar itself
        "code_call_syntax": _replace("position: [l1, 0, l0]", 'position: ["l1(0)", 0, l0]'),
        "code_dunder_name": _replace("position: [l1, 0, l0]",
                                     'position: ["__builtins__", 0, l0]'),
        "code_yaml_python_tag": _replace(
            "l0: 0.4", f"l0: !!python/object/apply:os.system ['touch {marker}']"),
    }


BAD_ROBOT_FILES: dict[str, tuple[str, str]] = {
    # name: (file text, text the error line must contain besides the path)
    "invalid_yaml": ("joints: [\n  - {name: q1", "invalid YAML"),
    "empty_file": ("", ""),
    "top_level_list": ("- 1\n- 2\n", ""),
    "missing_joints": ("name: x\ntip:\n  position: [0, 0, 1]\n", "joints"),
    "missing_tip": (ROBOT_OK.split("tip:")[0], "tip"),
    "unknown_top_key": (ROBOT_OK + "colour: red\n", "colour"),
    "unknown_joint_key": (_replace("type: R, axis: [0, 0, 1]", "type: R, axs: [0, 0, 1]"),
                          "axs"),
    "bad_joint_type": (_replace("{name: q1, type: R", "{name: q1, type: X"), "joints[0].type"),
    "non_unit_axis": (_replace("axis: [0, 0, 1]", "axis: [0, 0, 2]"), "joints[0].axis"),
    "zero_axis": (_replace("axis: [0, 0, 1]", "axis: [0, 0, 0]"), "joints[0].axis"),
    "axis_two_numbers": (_replace("axis: [0, 0, 1]", "axis: [0, 1]"), "joints[0].axis"),
    "axis_nan": (_replace("axis: [0, 0, 1]", "axis: [.nan, 0, 1]"), "joints[0].axis"),
    "duplicate_joints": (_replace("{name: q2", "{name: q1"), "q1"),
    "unknown_length_symbol": (_replace("position: [l1, 0, l0]", "position: [l9, 0, l0]"),
                              "l9"),
    "length_not_number": (_replace("l0: 0.4", "l0: abc"), "l0"),
    "length_infinite": (_replace("l0: 0.4", "l0: .inf"), "l0"),
    "no_joints": ("name: x\njoints: []\ntip:\n  position: [0, 0, 1]\n", "joints"),
    "joint_name_not_text": (_replace("{name: q1", "{name: [1, 2]"), "joints[0].name"),
    "tip_rpy_two_numbers": (ROBOT_OK + "  rpy: [0, 1]\n", "tip.rpy"),
    "point_string_garbage": (_replace("position: [l1, 0, l0]", 'position: ["1 +", 0, l0]'),
                             "tip.position"),
}


@dataclass(frozen=True)
class ConfigCase:
    """One bad start: program, ``-p`` arguments, what the error line must contain."""

    name: str
    program: str
    params: tuple[str, ...]
    must_contain: tuple[str, ...]
    marker: str | None = None


def _cases(tmp: Path) -> list[ConfigCase]:
    cases: list[ConfigCase] = []
    for name, (text, key) in BAD_ROBOT_FILES.items():
        path = tmp / f"{name}.yaml"
        path.write_text(text)
        program = "cooperation" if name.startswith(("non_unit", "duplicate")) else (
            "robot_kinematics")
        param = "part_robot" if program == "cooperation" else "robot"
        cases.append(ConfigCase(f"file_{name}", program, (f"{param}:={path}",),
                                (f"parameter '{param}'", str(path), key)))
    for name, text in _code(str(tmp / "MARKER")).items():
        path = tmp / f"{name}.yaml"
        path.write_text(text)
        for program, param in (("robot_kinematics", "robot"), ("cooperation", "tool_robot")):
            cases.append(ConfigCase(f"{name}_{program}", program, (f"{param}:={path}",),
                                    (f"parameter '{param}'", str(path)), marker="MARKER"))
    missing = tmp / "no_such_robot.yaml"
    touch = f"__import__('os').system('touch {tmp / 'MARKER'}')"
    cases += [
        ConfigCase("unknown_robot", "robot_kinematics", ("robot:=9r",), ("parameter 'robot'",
                                                                          "9r")),
        ConfigCase("missing_file", "robot_kinematics", (f"robot:={missing}",),
                   ("parameter 'robot'", str(missing))),
        ConfigCase("directory_as_robot", "robot_kinematics", (f"robot:={tmp}",),
                   ("parameter 'robot'",)),
        ConfigCase("robot_wrong_type", "robot_kinematics", ("robot:=5",),
                   ("parameter 'robot'", "string")),
        ConfigCase("robot_param_is_code", "robot_kinematics", (f'robot:="{touch}"',),
                   ("parameter 'robot'",), marker="MARKER"),
        ConfigCase("cutoff_negative", "robot_kinematics", ("acceleration_cutoff_hz:=-1.0",),
                   ("parameter 'acceleration_cutoff_hz'", "minimum")),
        ConfigCase("cutoff_string", "robot_kinematics", ("acceleration_cutoff_hz:=fast",),
                   ("parameter 'acceleration_cutoff_hz'", "double")),
        ConfigCase("max_gap_nan", "robot_kinematics", ("estimator_max_gap:=.nan",),
                   ("parameter 'estimator_max_gap'",)),
        ConfigCase("depth_zero", "robot_kinematics", ("joint_states_depth:=0",),
                   ("parameter 'joint_states_depth'", "minimum")),
        ConfigCase("depth_float", "robot_kinematics", ("joint_states_depth:=5.5",),
                   ("parameter 'joint_states_depth'", "integer")),
        ConfigCase("unknown_output", "robot_kinematics", ("outputs:=[pose, speed]",),
                   ("parameter 'outputs'", "speed")),
        ConfigCase("output_twice", "robot_kinematics", ("outputs:=[pose, pose]",),
                   ("parameter 'outputs'", "twice")),
        ConfigCase("qos_unknown", "robot_kinematics", ("joint_states_qos:=fastest",),
                   ("parameter 'joint_states_qos'", "fastest")),
        ConfigCase("diagnostics_period_zero", "robot_kinematics", ("diagnostics_period:=0.0",),
                   ("parameter 'diagnostics_period'",)),
        ConfigCase("executor_unknown", "robot_kinematics", ("executor:=multi",),
                   ("parameter 'executor'", "multi")),
        ConfigCase("singularity_above_one", "robot_kinematics",
                   ("singularity_threshold:=2.0",), ("parameter 'singularity_threshold'",)),
        ConfigCase("tool_robot_unknown", "cooperation", ("tool_robot:=7x",),
                   ("parameter 'tool_robot'", "7x")),
        ConfigCase("part_robot_missing_file", "cooperation", (f"part_robot:={missing}",),
                   ("parameter 'part_robot'", str(missing))),
        ConfigCase("base_pose_five_numbers", "cooperation",
                   ("tool_base_pose:=[0.0, 0.0, 0.0, 0.0, 0.0]",),
                   ("parameter 'tool_base_pose'", "6")),
        ConfigCase("base_pose_nan", "cooperation",
                   ("part_base_pose:=[.nan, 0.0, 0.0, 0.0, 0.0, 0.0]",),
                   ("parameter 'part_base_pose'", "finite")),
        ConfigCase("base_pose_code_string", "cooperation", (f'part_base_pose:="{touch}"',),
                   ("parameter 'part_base_pose'", "double array"), marker="MARKER"),
        ConfigCase("base_pose_string_list", "cooperation",
                   ("tool_base_pose:=['__import__(\"os\")', '0', '0', '0', '0', '0']",),
                   ("parameter 'tool_base_pose'", "double array"), marker="MARKER"),
        ConfigCase("base_pose_lambda", "cooperation", ('tool_base_pose:="lambda: [0] * 6"',),
                   ("parameter 'tool_base_pose'",)),
        ConfigCase("max_skew_negative", "cooperation", ("max_skew:=-0.001",),
                   ("parameter 'max_skew'", "minimum")),
        ConfigCase("stale_timeout_zero", "cooperation", ("stale_timeout:=0.0",),
                   ("parameter 'stale_timeout'",)),
        ConfigCase("pair_buffer_zero", "cooperation", ("pair_buffer:=0",),
                   ("parameter 'pair_buffer'",)),
        ConfigCase("coop_outputs_unknown", "cooperation", ("outputs:=[relative_speed]",),
                   ("parameter 'outputs'", "relative_speed")),
    ]
    return cases


@pytest.fixture(scope="module")
def config_runs(tmp_path_factory):
    """Run every case; ``{name: (case, (exit code, stderr))}``."""
    tmp = tmp_path_factory.mktemp("bad_config")
    cases = _cases(tmp)
    # main(argv) of each case in one child process, each failing alone (test/console_mains.py)
    results = run_mains([(case.program, ["--ros-args", *[a for p in case.params
                                                         for a in ("-p", p)]])
                         for case in cases], cwd=tmp)
    return tmp, {case.name: (case, result) for case, result in zip(cases, results, strict=True)}


def _case_names() -> list[str]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return [c.name for c in _cases(Path(d))]


@pytest.mark.parametrize("name", _case_names())
def test_bad_configuration_stops_with_one_line_and_exit_2(name, config_runs):
    tmp, runs = config_runs
    case, (code, stderr) = runs[name]
    assert "Traceback" not in stderr, stderr
    assert code == 2, (code, stderr)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith(f"{case.program}: error: "), line
    for text in case.must_contain:
        assert text in line, (text, line)
    if case.marker is not None:
        assert not (tmp / case.marker).exists(), "code from data was executed"


def test_at_least_twenty_malformed_configurations():
    """The issue asks for at least 20 malformed robot files and parameter values."""
    names = _case_names()
    assert len(names) >= 20
    assert sum(n.startswith("file_") for n in names) >= 20
    assert sum(n.startswith("code_") or "code" in n for n in names) >= 10


def test_a_node_whose_constructor_raises_is_destroyed_before_the_error_goes_on(rclpy_context):
    """run_node_main builds the node with build_whole: a bad configuration found after
    ``Node.__init__`` (publishers, subscriptions and timers already made) destroys the
    half-built node at once, while its context is up, instead of leaving it to a later
    garbage collection (which ran at arbitrary points: after the context's shutdown, or
    within the next start in the same process)."""
    from rclpy.exceptions import InvalidHandle
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from coop_kinematics.ros.executors import build_whole
    from coop_kinematics.ros.params import ConfigurationError

    built = []

    class FailsLate(Node):
        def __init__(self, **kwargs) -> None:
            super().__init__("fails_late", **kwargs)
            built.append(self)
            self.create_publisher(JointState, "out", 10)
            self.create_subscription(JointState, "in", lambda msg: None, 10)
            self.create_timer(1.0, lambda: None)
            raise ConfigurationError("parameter 'x': bad")

    with pytest.raises(ConfigurationError, match="parameter 'x'"):
        build_whole(FailsLate, context=rclpy_context)
    (node,) = built
    assert (list(node.publishers), list(node.subscriptions), list(node.timers)) == ([], [], [])
    with pytest.raises(InvalidHandle), node.handle:
        pass
