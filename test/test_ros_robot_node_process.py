"""The installed console scripts as processes: clean SIGINT shutdown, configuration errors."""

import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from console_mains import run_mains

# pip puts console scripts next to the interpreter; `ros2 run` looks in <prefix>/lib/<pkg>/
SCRIPT_DIRS = (Path(sys.executable).parent, Path(sys.prefix) / "lib" / "coop_kinematics")


def script(name):
    for directory in SCRIPT_DIRS:
        if (directory / name).exists():
            return str(directory / name)
    pytest.fail(f"console script {name} not installed in {SCRIPT_DIRS}: run `make setup`")


BAD_CONFIGURATIONS = [  # (program, arguments after --ros-args, start of the one error line)
        (
            "robot_kinematics",
            ["-p", "robot:=no_such_robot"],
            "robot_kinematics: error: parameter 'robot': ",
        ),
        (
            "robot_kinematics",
            ["-p", "acceleration_mode:=fast"],
            "robot_kinematics: error: parameter 'acceleration_mode': 'fast' is not one of: "
            "estimate, zero",
        ),
        (
            "robot_kinematics",
            ["-p", "acceleration_cutoff_hz:=-2.0"],
            "robot_kinematics: error: parameter 'acceleration_cutoff_hz': -2.0 is below the "
            "minimum 0.0",
        ),
        (
            "robot_kinematics",
            ["-p", "acceleration_cutoff_hz:=abc"],
            "robot_kinematics: error: parameter 'acceleration_cutoff_hz': expected double, "
            "got 'abc' (string)",
        ),
        (
            "robot_kinematics",
            ["-p", "outputs:=[pose, velocity]"],
            "robot_kinematics: error: parameter 'outputs': 'velocity' is not one of: pose, "
            "twist, twist_local, accel, accel_local, jacobian",
        ),
        (
            "robot_kinematics",
            ["-p", "outputs:=[]"],
            "robot_kinematics: error: parameter 'outputs': no value given (expected string array)",
        ),
        (
            "robot_kinematics",
            ["-p", "robot:=/nonexistent/robot.yaml"],
            "robot_kinematics: error: parameter 'robot': /nonexistent/robot.yaml: ",
        ),
        (
            "joint_state_sim",
            ["-p", "amplitudes:=[0.1, 0.2]", "-p", "frequencies_hz:=[1.0]"],
            "joint_state_sim: error: parameters 'amplitudes'/'frequencies_hz'/'offsets': "
            "amplitudes (2) and frequencies_hz (1) must have the same length",
        ),
        (
            "joint_state_sim",
            ["-p", "rate_hz:=0.0"],
            "joint_state_sim: error: parameter 'rate_hz': 0.0 is below the minimum 0.1",
        ),
]

MALFORMED_ROS_ARGS = [  # (arguments after --ros-args, the error after "<program>: error: ")
        (["-p", "robot"], "invalid argument after -p: 'robot' (expected name:=value)"),
        (["--param", ":=3r"], "invalid argument after --param: ':=3r' (expected name:=value)"),
        (["-p", ":=3r"], "invalid argument after -p: ':=3r' (expected name:=value)"),
        (["-r", "joint_states"], "invalid argument after -r: 'joint_states' (expected from:=to)"),
        (["-r", "a:=", "-p", "x:=1"], "invalid argument after -r: 'a:=' (expected from:=to)"),
        (["-p"], "missing argument after -p (expected name:=value)"),
        (["-p", "--"], "missing argument after -p (expected name:=value)"),
]


@pytest.fixture(scope="module")
def main_runs():
    """``{(program, args): (exit code, stderr)}`` of every bad start below, run by the
    console scripts' main(argv) in one child process (test/console_mains.py)."""
    starts = [(name, tuple(args)) for name, args, _ in BAD_CONFIGURATIONS]
    starts += [(name, tuple(args)) for name in ("robot_kinematics", "cooperation")
               for args, _ in MALFORMED_ROS_ARGS]
    results = run_mains([(name, ["--ros-args", *args]) for name, args in starts])
    return dict(zip(starts, results, strict=True))


def start_and_wait_for_line(argv, marker, timeout=60.0):
    """Start argv; return (process, stderr lines so far) once ``marker`` was logged.

    The pipe is read with select() and os.read(), so ``timeout`` bounds the wait even while
    the process prints nothing (a blocking readline() would wait for ever)."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    fd = proc.stderr.fileno()
    received = b""
    deadline = time.monotonic() + timeout
    while (remaining := deadline - time.monotonic()) > 0:
        ready, _, _ = select.select([fd], [], [], remaining)
        if not ready:
            break  # timed out
        chunk = os.read(fd, 65536)
        if not chunk:
            break  # the process closed stderr (it exited)
        received += chunk
        lines = received.decode(errors="replace").splitlines(keepends=True)
        if any(marker in line for line in lines):
            return proc, lines
    proc.kill()
    _out, err = proc.communicate()
    pytest.fail(f"{argv[0]} did not log {marker!r}: {received.decode(errors='replace')}{err}")


@pytest.mark.parametrize("executor", ["events", "single_threaded"])
@pytest.mark.parametrize(
    ("name", "marker"),
    [("robot_kinematics", "publishing ["), ("joint_state_sim", "")],
)
def test_sigint_ends_the_process_with_exit_0_and_no_traceback(name, marker, executor):
    argv = [script(name), "--ros-args", "-p", f"executor:={executor}", "-p", "robot:=3r"]
    if name == "joint_state_sim":
        argv += ["--log-level", "debug"]  # it logs nothing at INFO; any debug line shows life
    proc, lines = start_and_wait_for_line(argv, marker)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"{name} ignored SIGINT")
    stderr = "".join(lines) + err
    assert proc.returncode == 0, stderr
    assert "Traceback" not in stderr and "Traceback" not in out


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_while_the_node_is_being_built_also_exits_0(sig):
    argv = [script("robot_kinematics"), "--ros-args", "-p", "robot:=3tr", "--log-level", "debug"]
    # rcl logs this when the node's construction starts (before the evaluator is built)
    proc, lines = start_and_wait_for_line(argv, "Initializing node")
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, "".join(lines) + err
    assert "Traceback" not in err


@pytest.mark.parametrize(("name", "args", "message"), BAD_CONFIGURATIONS)
def test_bad_configuration_is_one_line_and_exit_code_2(name, args, message, main_runs):
    code, stderr = main_runs[(name, tuple(args))]
    assert code == 2, stderr
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(message), lines[0]


@pytest.mark.parametrize("name", ["robot_kinematics", "cooperation"])
@pytest.mark.parametrize(("args", "message"), MALFORMED_ROS_ARGS)
def test_malformed_ros_args_exit_2_with_one_line_before_rcl_sees_them(name, args, message,
                                                                       main_runs):
    code, stderr = main_runs[(name, tuple(args))]
    assert code == 2
    assert stderr.splitlines() == [f"{name}: error: {message}"]


def test_arguments_rcl_refuses_are_one_line_of_ours_without_c_source_locations():
    result = subprocess.run(
        [script("robot_kinematics"), "--ros-args", "-p", "robot:=3r", "--log-level"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("robot_kinematics: error: invalid arguments: ")
    assert "Couldn't parse trailing log level flag" in last
    assert ", at /" not in last and ".c:" not in last


def test_console_script_in_a_namespace_with_remapping_serves_another_process():
    import numpy as np
    from geometry_msgs.msg import PoseStamped

    from coop_kinematics import load_robot
    from coop_kinematics.ros.message_conversions import pose_to_matrix
    from coop_kinematics.testing import RosHarness, joint_state

    argv = [
        script("robot_kinematics"),
        "--ros-args",
        "-r",
        "__ns:=/tool_robot",
        "-p",
        "robot:=3tr",
        "-r",
        "pose:=tip_pose",
    ]
    proc, _lines = start_and_wait_for_line(argv, "publishing [")
    try:
        with RosHarness() as ros:
            poses = ros.collect("/tool_robot/tip_pose", PoseStamped)
            states = ros.publisher("/tool_robot/joint_states")
            ros.wait_for_matching(states, poses)
            q = [0.1, -0.2, 0.3, 0.4]
            msg = joint_state(["q4", "q3", "q2", "q1"], q[::-1], stamp_ns=77)
            # across processes the node's best-effort reader may match our writer a moment
            # after we see it: repeat until the first output arrives
            ros.wait_until(lambda: states.publish(msg) or poses.messages, 20.0, "a tip_pose")
            pose = poses.messages[0]
            assert ros.probe.count_publishers("/tool_robot/pose") == 0
    finally:
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    expected = load_robot("3tr").kinematics(q, method="reference").pose
    np.testing.assert_allclose(pose_to_matrix(pose), expected, rtol=0, atol=1e-9)
    assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == (0, 77)
