"""Suite-wide set-up: ROS 2 isolation first, then shared pytest settings.

Isolation runs at import time, before any test module (or the package's own
``coop_kinematics.testing`` harness) can import rclpy: this process reserves a ROS domain id
no other concurrent test run on this machine holds, and restricts discovery to localhost.
Subprocesses started by tests inherit both; the pytest-xdist workers of make test reserve
one each. See coop_kinematics/testing/isolation.py.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

import pytest


def _load_isolation_module():
    """Load coop_kinematics/testing/isolation.py by path, without importing its packages.

    Importing ``coop_kinematics.testing`` would run that package's ``__init__`` first, which
    may import rclpy; loading the file on its own keeps this step ROS-free.
    """
    path = Path(__file__).resolve().parents[1] / "coop_kinematics" / "testing" / "isolation.py"
    spec = importlib.util.spec_from_file_location("_coop_kinematics_test_isolation", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module


_isolation = _load_isolation_module()

# Held for the whole test process: the flock is released when the process exits.
ROS_DOMAIN_RESERVATION = _isolation.isolate_ros_environment()


def _register_hypothesis_profiles() -> None:
    """Profiles: "coop" (default) and "fuzz" (`make fuzz`, `--hypothesis-profile=fuzz`).

    Neither has a deadline: tests in make test make no timing assertions (those that depend
    on timing or load are marked ``stress`` and run by make stress), and machines are shared.
    Under CI (CI set) the default profile is derandomized so a CI run is reproducible.
    """
    try:
        from hypothesis import HealthCheck, settings
    except ImportError:  # hypothesis is a test requirement; tests that use it will say so
        return
    settings.register_profile(
        "coop",
        deadline=None,
        print_blob=True,
        derandomize=bool(os.environ.get("CI")),
        # input generation slowed by other processes is load, not a defect of the code
        # (test_streams_pairing: 2 inputs in 73 s once, make test beside three others)
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.register_profile(
        "fuzz",
        deadline=None,
        print_blob=True,
        max_examples=5000,
        suppress_health_check=[HealthCheck.too_slow],
    )
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "coop"))


_register_hypothesis_profiles()


@pytest.fixture(scope="session")
def ros_domain_reservation():
    """This test process's DomainReservation (``.held`` is False for an explicit override)."""
    return ROS_DOMAIN_RESERVATION


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    """The ROS domain id reserved for this test process (also in ROS_DOMAIN_ID)."""
    return ROS_DOMAIN_RESERVATION.domain_id


@pytest.fixture
def rclpy_context():
    """An rclpy context of its own on the domain this test process reserved."""
    from rclpy.context import Context

    ctx = Context()
    ctx.init(domain_id=int(os.environ["ROS_DOMAIN_ID"]))  # reserved by the suite's conftest
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


# make test's two workers take whole files (`--dist loadfile`), each the next file in the
# queue when it is done with its own; the run ends when the last file does. So the files that
# take longest go first and the short ones fill in at the end (the Makefile passes
# --no-loadscope-reorder, which keeps this order; pytest-xdist's own order is by number of
# tests). Seconds: each file's wall time inside the whole make test (two workers, this
# branch, 2026-12-25 13:15 UTC, load average 15 falling to 5 from the other sessions on
# the machine; 1270 passed in 441 s, the two workers' files summed to 417 s and 398 s);
# only their order matters here. Measure a single file the way make test runs it: with
# PYTHONDONTWRITEBYTECODE unset (the Makefile unexports it; inherited, every process
# compiles its imports again, which made test_reliability_fuzz.py 2.5 times the CPU).
# In a fresh clone the first file of each worker also compiles the package's numba kernels:
# the first two below need different ones (analysis; servo and streams), so the two workers
# do not compile the same kernels at the same time.
SLOWEST_FILES_FIRST = (
    "test_analyze_bag.py",          # 67 s: analyze_bag runs (subprocesses)
    "test_ros_servo.py",            # 65 s
    "test_fleet_dask.py",           # 63 s: a Dask LocalCluster
    "test_reliability_overload.py",  # 51 s: 5 node processes, bursts of 3000
    "test_reliability_fuzz.py",     # 46 s: 5 node processes, 120 generated cases each
    "test_servo_law.py",            # 35 s
    "test_collision_scene.py",      # 32 s
    "test_reliability_faults.py",   # 32 s: 6 node processes
    "test_ros_robot_node_process.py",  # 27 s
    "test_cli_derive.py",           # 27 s
    "test_fleet_dataset.py",        # 27 s
    "test_fast_path.py",            # 27 s
    "test_network_hosts.py",        # 26 s: two three-host runs
    "test_packaging.py",            # 25 s: a colcon build and a pip install
    "test_kinematics_derivatives.py",  # 21 s
    "test_analyze_bag_live.py",     # 18 s
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The files of SLOWEST_FILES_FIRST first, in that order; the others after them, most
    tests first (pytest-xdist's own rule). A file's tests keep their order and stay together
    (module fixtures run once per file)."""
    counts: dict[str, int] = {}
    for item in items:
        counts[item.path.name] = counts.get(item.path.name, 0) + 1

    def rank(item: pytest.Item) -> tuple[int, int]:
        name = item.path.name
        if name in SLOWEST_FILES_FIRST:
            return SLOWEST_FILES_FIRST.index(name), 0
        return len(SLOWEST_FILES_FIRST), -counts[name]

    items.sort(key=rank)  # stable: the order within a file and between equals is kept


def pytest_report_header(config: pytest.Config) -> str:
    """Show the isolation in pytest's header, so a cross-talk report can be checked."""
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )
