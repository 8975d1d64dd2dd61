"""ROS domain reservation (domain_coordinator): concurrent test runs get different domain ids."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ISOLATION_FILE = (
    Path(__file__).resolve().parents[1] / "coop_kinematics" / "testing" / "isolation.py"
)


def _load_isolation():
    spec = importlib.util.spec_from_file_location("_isolation_under_test", ISOLATION_FILE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module


isolation = _load_isolation()

# Ids that the tests below reserve: valid ROS ids outside domain_coordinator's default 1..100,
# which the suite and every other run on the machine take theirs from, so that these checks
# of the reservation logic neither disturb nor depend on concurrent runs.
PRIVATE_IDS = range(200, 233)

# A child process that isolates its environment the way test/conftest.py does (from the
# given candidate ids), prints the domain id it got, and keeps its reservation until its
# stdin is closed.
HOLDER_SCRIPT = textwrap.dedent(
    """
    import importlib.util, os, sys
    spec = importlib.util.spec_from_file_location("iso", sys.argv[1])
    iso = importlib.util.module_from_spec(spec)
    sys.modules["iso"] = iso
    spec.loader.exec_module(iso)
    ids = [int(k) for k in sys.argv[2].split(",")] if len(sys.argv) > 2 else None
    reservation = (iso.isolate_ros_environment() if ids is None
                   else iso.isolate_ros_environment(candidate_ids=ids))
    print(os.environ["ROS_DOMAIN_ID"], os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], flush=True)
    sys.stdin.readline()
    """
)


def _child_env_without_override() -> dict[str, str]:
    """This process's environment minus the override, as a fresh `make test` would see it."""
    env = dict(os.environ)
    env.pop(isolation.DOMAIN_ID_OVERRIDE_VARIABLE, None)
    return env


def _is_free(domain_id: int) -> bool:
    """Whether another process could reserve ``domain_id`` now (asked of domain_coordinator
    itself, which refuses an id that any process holds)."""
    try:
        isolation.reserve_domain_id([domain_id]).release()
    except isolation.DomainReservationError:
        return False
    return True


class _Holder:
    """A running HOLDER_SCRIPT process and the domain id it reported."""

    def __init__(self, candidate_ids: range | None = None) -> None:
        args = [sys.executable, "-c", HOLDER_SCRIPT, str(ISOLATION_FILE)]
        if candidate_ids is not None:
            args.append(",".join(str(k) for k in candidate_ids))
        self.process = subprocess.Popen(
            args,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=_child_env_without_override(),
        )
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            _, stderr = self.process.communicate(timeout=60)
            pytest.fail(f"holder process printed nothing; stderr:\n{stderr}")
        domain_text, self.discovery_range = line.split()
        self.domain_id = int(domain_text)

    def stop(self) -> None:
        """Close stdin so the holder exits, and wait for it (its id is then free)."""
        if self.process.poll() is None:
            self.process.communicate(input="\n", timeout=60)


@pytest.fixture
def holders():
    started: list[_Holder] = []

    def start(candidate_ids: range | None = None) -> _Holder:
        holder = _Holder(candidate_ids)
        started.append(holder)
        return holder

    yield start
    for holder in started:
        holder.stop()


def test_two_concurrent_runs_get_different_domain_ids_held_machine_wide(
    holders, ros_domain_reservation
):
    first = holders()
    second = holders()
    assert first.domain_id != second.domain_id
    for holder in (first, second):
        assert holder.domain_id in isolation.RESERVABLE_DOMAIN_IDS
        assert holder.discovery_range == "LOCALHOST"
        assert not _is_free(holder.domain_id)
    # This test process holds its own reservation (unless it was given one explicitly), so
    # neither child may share it, and no other process can take it.
    if ros_domain_reservation.held:
        assert ros_domain_reservation.domain_id not in (first.domain_id, second.domain_id)
        assert not _is_free(ros_domain_reservation.domain_id)


def test_reservations_take_the_first_free_candidates_in_order(holders):
    free = [k for k in PRIVATE_IDS if _is_free(k)][:2]
    first = holders(range(free[0], 233))
    second = holders(range(free[0], 233))
    assert (first.domain_id, second.domain_id) == tuple(free)


def test_an_id_is_free_again_once_its_holder_process_has_exited(holders):
    first = holders(PRIVATE_IDS)
    assert not _is_free(first.domain_id)
    first.stop()
    assert first.process.returncode == 0
    reservation = isolation.reserve_domain_id([first.domain_id])
    try:
        assert reservation.held and reservation.domain_id == first.domain_id
    finally:
        reservation.release()


def test_reservation_fails_with_a_clear_message_when_every_candidate_is_held():
    a = isolation.reserve_domain_id(PRIVATE_IDS)
    b = isolation.reserve_domain_id(PRIVATE_IDS)
    both = [a.domain_id, b.domain_id]
    try:
        assert a.domain_id != b.domain_id
        with pytest.raises(isolation.DomainReservationError, match="set COOP_KINEMATICS_TEST"):
            isolation.reserve_domain_id(both)
        a.release()
        assert not a.held
        a.release()  # idempotent
        again = isolation.reserve_domain_id(both)
        assert again.domain_id == both[0]
        again.release()
    finally:
        a.release()
        b.release()


def test_reserving_an_id_outside_the_ros_range_is_refused():
    with pytest.raises(isolation.DomainReservationError, match=r"233 is outside 0\.\.232"):
        isolation.reserve_domain_id([233])


def test_isolate_ros_environment_sets_domain_and_localhost_and_clears_wider_discovery():
    env = {
        "ROS_DOMAIN_ID": "0",
        "ROS_LOCALHOST_ONLY": "0",
        "ROS_STATIC_PEERS": "192.0.2.7",
        "ROS_DISCOVERY_SERVER": "127.0.0.1:11811",
        "UNRELATED": "kept",
    }
    reservation = isolation.isolate_ros_environment(env, PRIVATE_IDS)
    try:
        assert reservation.held and reservation.domain_id in PRIVATE_IDS
        k = str(reservation.domain_id)
        assert env == {
            "ROS_DOMAIN_ID": k,
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "COOP_KINEMATICS_TEST_DOMAIN_ID": k,
            "COOP_KINEMATICS_TEST_DOMAIN_OWNER": str(os.getpid()),
            "UNRELATED": "kept",
        }
    finally:
        reservation.release()


def test_an_xdist_worker_of_the_reserving_run_reserves_a_domain_of_its_own():
    """make test runs two pytest-xdist workers, children of the run that reserved: each gets
    its own domain (not the inherited one), and its own children join the worker's."""
    parent = isolation.isolate_ros_environment({}, PRIVATE_IDS)
    try:
        # what a worker inherits: the parent's override, owned by its parent process
        env = {"COOP_KINEMATICS_TEST_DOMAIN_ID": str(parent.domain_id),
               "COOP_KINEMATICS_TEST_DOMAIN_OWNER": str(os.getppid()),
               "PYTEST_XDIST_WORKER": "gw0"}
        worker = isolation.isolate_ros_environment(env, PRIVATE_IDS)
        try:
            assert worker.held and worker.domain_id != parent.domain_id
            assert env["ROS_DOMAIN_ID"] == str(worker.domain_id)
            assert env["COOP_KINEMATICS_TEST_DOMAIN_OWNER"] == f"worker:{os.getpid()}"
            # a process started by that worker (it inherits PYTEST_XDIST_WORKER) joins it
            child = isolation.isolate_ros_environment(dict(env), PRIVATE_IDS)
            assert child.domain_id == worker.domain_id and not child.held
        finally:
            worker.release()
    finally:
        parent.release()


def test_an_explicit_override_is_used_as_is_without_a_reservation():
    env = {"COOP_KINEMATICS_TEST_DOMAIN_ID": " 42 "}
    reservation = isolation.isolate_ros_environment(env)
    assert reservation.domain_id == 42
    assert not reservation.held
    assert env["ROS_DOMAIN_ID"] == "42"


@pytest.mark.parametrize(
    ("value", "message"),
    [("abc", r"'abc' is not an integer"), ("233", r"233 is outside the ROS range 0\.\.232")],
)
def test_a_malformed_override_is_refused_naming_the_variable(value, message):
    env = {"COOP_KINEMATICS_TEST_DOMAIN_ID": value}
    with pytest.raises(isolation.DomainReservationError, match=message) as excinfo:
        isolation.isolate_ros_environment(env)
    assert "COOP_KINEMATICS_TEST_DOMAIN_ID" in str(excinfo.value)


def test_this_test_process_holds_its_domain_and_rclpy_in_a_subprocess_uses_it(ros_domain_id):
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain_id)
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    script = textwrap.dedent(
        """
        import rclpy
        rclpy.init()
        try:
            print(rclpy.get_default_context().get_domain_id())
        finally:
            rclpy.shutdown()
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert int(result.stdout.split()[-1]) == ros_domain_id
