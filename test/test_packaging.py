"""The package as ROS users and pip users get it: package.xml, colcon build, ros2 run, pip.

colcon and pip come from the test environment (requirements/dev.txt). The colcon build reads
the repository itself (colcon writes nothing into the source tree); pip builds in-tree, so it
gets a copy of the repository's files.
"""

from __future__ import annotations

import configparser
import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = "coop_kinematics"

# The console scripts every install must provide (setup.py entry_points).
ENTRY_POINTS = {
    "robot_kinematics": "coop_kinematics.ros.robot_node:main",
    "cooperation": "coop_kinematics.ros.cooperation_node:main",
    "joint_state_sim": "coop_kinematics.ros.sim_node:main",
    "cooperative_servo": "coop_kinematics.ros.servo_node:main",
    "coop_demo": "coop_kinematics.ros.demo:main",
    "coop_servo_demo": "coop_kinematics.ros.servo_demo:main",
    "derive": "coop_kinematics.cli.derive:main",
    "analyze_bag": "coop_kinematics.cli.analyze_bag:main",
}
EXECUTABLES = tuple(ENTRY_POINTS)
# Each program's --help runs once in the suite (a start costs an interpreter and the package's
# imports): the ROS programs through the colcon install, as `ros2 run` finds them, the two
# plain command-line tools through the pip install, as a pip user's PATH finds them. Every
# program's presence in both installs and its entry point are checked without starting it.
ROS_EXECUTABLES = tuple(name for name, target in ENTRY_POINTS.items()
                        if target.startswith("coop_kinematics.ros."))
CLI_EXECUTABLES = tuple(name for name in EXECUTABLES if name not in ROS_EXECUTABLES)

REQUIRED_EXEC_DEPENDS = {
    "rclpy",
    "sensor_msgs",
    "geometry_msgs",
    "std_msgs",
    "diagnostic_msgs",
    "trajectory_msgs",
    "std_srvs",
    "visualization_msgs",
    "python3-numpy",
    "python3-sympy",
    "python3-yaml",
}
REQUIRED_TEST_DEPENDS = {"python3-pytest", "python3-hypothesis", "ament_index_python", "pinocchio"}

# Asks ament_index_python for the package prefix exactly as `ros2 run` does
# (ros2run.api.get_executable_path), checks the file is executable and runs it with --help.
ROS2_RUN_RESOLVER = textwrap.dedent(
    """
    import os, subprocess, sys
    from ament_index_python.packages import get_package_prefix
    prefix = get_package_prefix("coop_kinematics")
    path = os.path.join(prefix, "lib", "coop_kinematics", sys.argv[1])
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        sys.exit(f"not an executable file: {path}")
    print("PREFIX=" + prefix, flush=True)
    sys.exit(subprocess.call([path, "--help"]))
    """
)

WHERE_IS_THE_PACKAGE = textwrap.dedent(
    """
    import coop_kinematics
    from coop_kinematics.model.builtin import robot_directories
    robot = coop_kinematics.load_robot("3r")
    print("MODULE=" + coop_kinematics.__file__)
    print("ROBOTS=" + str(robot_directories()[0]))
    print("JOINTS=" + ",".join(robot.joint_types))
    """
)


def _tool(name: str) -> str:
    """The test environment's `name` (next to this interpreter), else the one on PATH."""
    beside = Path(sys.executable).parent / name
    if beside.is_file():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        pytest.fail(f"{name} is not installed next to {sys.executable} nor on PATH")
    return found


def _run(
    args: list[str], timeout: float = 60.0, **kwargs
) -> subprocess.CompletedProcess[str]:
    """Run `args` in its own session; on timeout kill the whole process group and fail.

    The timeout only guards against a hang (an executable that ignores --help, say); it is
    not a timing assertion.
    """
    with subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **kwargs,
    ) as process:
        try:
            stdout, stderr = process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            stdout, stderr = process.communicate()
            pytest.fail(
                f"command {args!r} did not finish within {timeout:.0f} s and was killed\n"
                f"--- stdout\n{stdout}\n--- stderr\n{stderr}"
            )
    return subprocess.CompletedProcess(args, process.returncode, stdout, stderr)


def _explain(result: subprocess.CompletedProcess[str]) -> str:
    return (
        f"command {result.args!r} exited {result.returncode}\n"
        f"--- stdout\n{result.stdout}\n--- stderr\n{result.stderr}"
    )


def _source_config_files() -> set[str]:
    """config/**/*.yaml of the repository, relative to config/."""
    return {p.relative_to(REPO / "config").as_posix() for p in (REPO / "config").glob("**/*.yaml")}


def _installed_config_files(share: Path) -> set[str]:
    config = share / PACKAGE / "config"
    return {p.relative_to(config).as_posix() for p in config.glob("**/*.yaml")}


def _package_xml_version() -> str:
    from catkin_pkg.package import parse_package

    return parse_package(str(REPO / "package.xml")).version


def _colcon_env(tmp: Path) -> dict[str, str]:
    """Environment for colcon with no user configuration and logs under `tmp`."""
    env = dict(os.environ)
    env["COLCON_HOME"] = str(tmp / "colcon_home")
    env["COLCON_LOG_PATH"] = str(tmp / "log")
    return env


# --------------------------------------------------------------------------- package.xml


def test_package_xml_is_format_3_ament_python_with_a_valid_maintainer_and_license():
    from catkin_pkg.package import parse_package

    package = parse_package(str(REPO / "package.xml"))
    package.validate()  # raises InvalidPackage, e.g. for an invalid maintainer e-mail
    assert package.package_format == 3
    assert package.name == PACKAGE
    assert [export.content for export in package.exports if export.tagname == "build_type"] == [
        "ament_python"
    ]
    assert package.licenses == ["Apache-2.0"]
    assert (REPO / "LICENSE").read_text().lstrip().startswith("Apache License")
    assert [m.email for m in package.maintainers] == ["maintainers@coop-kinematics.dev"]


def test_package_xml_declares_the_real_run_and_test_dependencies():
    from catkin_pkg.package import parse_package

    package = parse_package(str(REPO / "package.xml"))
    run_depends = {d.name for d in package.exec_depends + package.build_export_depends}
    assert run_depends >= REQUIRED_EXEC_DEPENDS
    assert {d.name for d in package.test_depends} >= REQUIRED_TEST_DEPENDS


def test_setup_cfg_puts_colcon_scripts_where_ros2_run_looks():
    parser = configparser.ConfigParser(interpolation=None)
    parser.read(REPO / "setup.cfg")
    assert parser.get("develop", "script_dir") == f"$base/lib/{PACKAGE}"
    assert parser.get("install", "install_scripts") == f"$base/lib/{PACKAGE}"
    assert (REPO / "resource" / PACKAGE).is_file()


# --------------------------------------------------------------------------- colcon


def test_colcon_list_finds_only_this_package_as_ros_ament_python(tmp_path):
    result = _run(
        [_tool("colcon"), "list", "--base-paths", str(REPO)], env=_colcon_env(tmp_path)
    )
    assert result.returncode == 0, _explain(result)
    assert result.stdout.splitlines() == [f"{PACKAGE}\t{REPO}\t(ros.ament_python)"]


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """`colcon build` of the repository into a temporary workspace; returns the install base."""
    work = tmp_path_factory.mktemp("colcon")
    install_base = work / "install"
    result = _run(
        [
            _tool("colcon"),
            "build",
            "--base-paths",
            str(REPO),
            "--build-base",
            str(work / "build"),
            "--install-base",
            str(install_base),
            "--event-handlers",
            "console_direct+",
        ],
        cwd=work,
        env=_colcon_env(work),
        timeout=600,
    )
    assert result.returncode == 0, _explain(result)
    return install_base


def _sourced_bash(install_base: Path, command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run `command` in bash after `source <install_base>/setup.bash`, as a ROS user would."""
    script = f'source "{install_base}/setup.bash" && {command}'
    return _run(["bash", "-c", script], cwd=cwd)


@pytest.mark.slow
def test_colcon_install_tree_has_the_ros2_run_layout(colcon_install):
    prefix = colcon_install / PACKAGE
    for name in EXECUTABLES:
        executable = prefix / "lib" / PACKAGE / name
        assert executable.is_file(), f"missing {executable}"
        assert os.access(executable, os.X_OK), f"not executable: {executable}"
    share = prefix / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / PACKAGE / "package.xml").read_bytes() == (REPO / "package.xml").read_bytes()
    assert "robots/3r.yaml" in _source_config_files()
    assert _installed_config_files(share) == _source_config_files()


@pytest.mark.slow
def test_colcon_install_declares_every_console_script_and_the_package_xml_version(colcon_install):
    site = Path(
        sysconfig.get_path("purelib", vars={"base": str(colcon_install / PACKAGE)})
    )
    (egg_info,) = site.glob(f"{PACKAGE}-*.egg-info")
    entry_points = configparser.ConfigParser()
    entry_points.read(egg_info / "entry_points.txt")
    assert dict(entry_points["console_scripts"]) == ENTRY_POINTS
    metadata = (egg_info / "PKG-INFO").read_text()
    assert f"\nVersion: {_package_xml_version()}\n" in metadata


@pytest.mark.slow
def test_sourced_colcon_install_sets_ament_prefix_path_and_imports_from_the_install(
    colcon_install, tmp_path
):
    result = _sourced_bash(
        colcon_install, f'"{sys.executable}" -c \'{WHERE_IS_THE_PACKAGE}\'', cwd=tmp_path
    )
    assert result.returncode == 0, _explain(result)
    prefix = colcon_install / PACKAGE
    lines = dict(line.split("=", 1) for line in result.stdout.splitlines() if "=" in line)
    assert Path(lines["MODULE"]).is_relative_to(prefix)
    assert Path(lines["ROBOTS"]) == prefix / "share" / PACKAGE / "config" / "robots"
    assert lines["JOINTS"] == "R,R,R"


@pytest.mark.slow
@pytest.mark.parametrize("executable", ROS_EXECUTABLES)
def test_executable_resolved_like_ros2_run_from_the_colcon_install_runs(
    colcon_install, tmp_path, executable
):
    """The ROS programs, as `ros2 run` finds them (every program's file in that layout:
    test_colcon_install_tree_has_the_ros2_run_layout; the other two's --help: the pip test)."""
    resolver = tmp_path / "resolve.py"
    resolver.write_text(ROS2_RUN_RESOLVER)
    result = _sourced_bash(
        colcon_install, f'"{sys.executable}" "{resolver}" {executable}', cwd=tmp_path
    )
    assert result.returncode == 0, _explain(result)
    assert f"PREFIX={colcon_install / PACKAGE}\n" in result.stdout
    assert executable in result.stdout, _explain(result)  # the usage text names the program


# --------------------------------------------------------------------------- pip


def _copy_repository_files(destination: Path) -> None:
    """Copy what a clone would hold (tracked and untracked, not ignored files) to `destination`."""
    listing = _run(
        ["git", "-C", str(REPO), "ls-files", "-z", "--cached", "--others", "--exclude-standard"]
    )
    if listing.returncode == 0:
        for relative in filter(None, listing.stdout.split("\0")):
            source = REPO / relative
            if source.is_file():
                target = destination / relative
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(source, target)
        return
    ignored = shutil.ignore_patterns(
        ".git", ".venv", "build", "install", "log", "__pycache__", "*.egg-info", ".*_cache"
    )
    shutil.copytree(REPO, destination, ignore=ignored, dirs_exist_ok=True)


@pytest.fixture(scope="module")
def pip_prefix(tmp_path_factory) -> Path:
    """`pip install --no-deps --no-build-isolation --prefix <tmp> <copy of the repo>`.

    --ignore-installed: without it pip first uninstalls the test environment's own (editable)
    coop_kinematics, even though the new copy goes to another prefix.
    """
    work = tmp_path_factory.mktemp("pip")
    source = work / "source"
    _copy_repository_files(source)
    prefix = work / "prefix"
    result = _run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--ignore-installed",
            "--prefix",
            str(prefix),
            str(source),
        ],
        cwd=work,
        timeout=600,
    )
    assert result.returncode == 0, _explain(result)
    assert "Uninstalling" not in result.stdout, _explain(result)
    return prefix


def _pip_prefix_env(prefix: Path) -> dict[str, str]:
    """PATH and PYTHONPATH that make the --prefix install the one that is found."""
    env = dict(os.environ)
    env["PATH"] = f"{prefix / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    site = sysconfig.get_path("purelib", vars={"base": str(prefix)})
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [site, env.get("PYTHONPATH")]))
    env.pop("AMENT_PREFIX_PATH", None)  # a pip install must not need a ROS workspace
    return env


@pytest.mark.slow
def test_pip_install_puts_every_console_script_in_bin_and_data_in_share(pip_prefix):
    for name in EXECUTABLES:
        script = pip_prefix / "bin" / name
        assert script.is_file(), f"missing {script}"
        assert os.access(script, os.X_OK)
    share = pip_prefix / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / PACKAGE / "package.xml").is_file()
    assert _installed_config_files(share) == _source_config_files()
    site = Path(sysconfig.get_path("purelib", vars={"base": str(pip_prefix)}))
    (dist_info,) = site.glob(f"{PACKAGE}-*.dist-info")
    assert dist_info.name == f"{PACKAGE}-{_package_xml_version()}.dist-info"
    entry_points = configparser.ConfigParser()
    entry_points.read(dist_info / "entry_points.txt")
    assert dict(entry_points["console_scripts"]) == ENTRY_POINTS
    path = _pip_prefix_env(pip_prefix)["PATH"]
    for name in EXECUTABLES:  # what a pip user's shell runs (the ROS ones' --help: colcon's)
        assert shutil.which(name, path=path) == str(pip_prefix / "bin" / name)


@pytest.mark.slow
def test_pip_install_imports_from_its_prefix_and_finds_the_builtin_robots(pip_prefix, tmp_path):
    result = _run(
        [sys.executable, "-c", WHERE_IS_THE_PACKAGE], cwd=tmp_path, env=_pip_prefix_env(pip_prefix)
    )
    assert result.returncode == 0, _explain(result)
    lines = dict(line.split("=", 1) for line in result.stdout.splitlines() if "=" in line)
    assert Path(lines["MODULE"]).is_relative_to(pip_prefix)
    assert Path(lines["ROBOTS"]) == pip_prefix / "share" / PACKAGE / "config" / "robots"
    assert lines["JOINTS"] == "R,R,R"


@pytest.mark.slow
@pytest.mark.parametrize("executable", CLI_EXECUTABLES)
def test_pip_console_script_on_path_runs_help(pip_prefix, tmp_path, executable):
    env = _pip_prefix_env(pip_prefix)
    result = _run([executable, "--help"], cwd=tmp_path, env=env)
    assert result.returncode == 0, _explain(result)
    assert executable in result.stdout, _explain(result)


# --------------------------------------------------------------------------- make set-up


def _make_venv() -> Path:
    """The venv this suite runs in, if `make` made it (it holds an install stamp)."""
    venv = Path(sys.prefix)
    if not list(venv.glob(".installed-*")):
        pytest.skip(f"{venv} was not set up by make (no .installed-* stamp)")
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    return venv


def test_make_set_up_is_a_no_op_when_nothing_changed():
    venv = _make_venv()
    result = _run(["make", "--question", "-C", str(REPO), "setup", f"VENV={venv}"])
    assert result.returncode == 0, "make would reinstall although nothing changed\n" + _explain(
        result
    )


@pytest.mark.parametrize(
    "changed",
    [
        "requirements/base.txt",
        "requirements/dev.txt",
        "setup.py",
        "setup.cfg",
        "package.xml",
    ],
)
def test_make_set_up_reinstalls_when_an_install_input_changes(changed):
    venv = _make_venv()
    result = _run(
        ["make", "--question", "-C", str(REPO), "setup", f"VENV={venv}", f"--what-if={changed}"]
    )
    assert result.returncode == 1, f"a change of {changed} would not reinstall\n" + _explain(
        result
    )


def _setup_requirements() -> tuple[list[str], dict[str, list[str]]]:
    """setup.py's install_requires and extras_require, read from its source (ast)."""
    import ast

    call = next(node for node in ast.walk(ast.parse((REPO / "setup.py").read_text()))
                if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "setup")
    keywords = {k.arg: ast.literal_eval(k.value) for k in call.keywords
                if k.arg in ("install_requires", "extras_require")}
    return keywords["install_requires"], keywords["extras_require"]


def _pins() -> dict[str, str]:
    pins = {}
    for name in ("base.txt", "ros-wheels.txt"):
        for line in (REPO / "requirements" / name).read_text().splitlines():
            line = line.split("#")[0].strip()
            if "==" in line and not line.startswith("-"):
                package, version = line.split("==")
                pins[package.split("[")[0].strip().lower()] = version.strip()
    return pins


def test_install_requires_ranges_contain_the_pins_and_every_run_time_pin_has_a_range():
    """A plain `pip install .` gets versions compatible with the tested pins: every
    run-time requirement has a bounded range containing its pin in requirements/, and
    every run-time pin (base.txt, and numpy) is a requirement of setup.py."""
    from packaging.requirements import Requirement

    install, extras = _setup_requirements()
    pins = _pins()
    declared = {}
    for text in [*install, *extras["fast"]]:
        requirement = Requirement(text)
        name = requirement.name.lower()
        declared[name] = requirement
        assert name in pins, f"{name}: no pin in requirements/"
        assert requirement.specifier.contains(pins[name]), (text, pins[name])
        operators = {spec.operator for spec in requirement.specifier}
        assert ">=" in operators and "<" in operators, f"{text}: not a bounded range"
    run_time = {name for name in pins if not name.startswith("ros-jazzy")}
    assert run_time <= set(declared), run_time - set(declared)

