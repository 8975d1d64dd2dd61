"""Keep concurrent test runs on one machine from hearing each other's ROS 2 traffic.

The domain id comes from ``domain_coordinator`` (PyPI ``ros-jazzy-domain-coordinator``, the
coordinator ROS 2 itself uses for launch_testing and ament's isolated tests): its
``domain_id()`` context holds TCP port 32768 + id bound while it is open, so no other process
in this network namespace gets the same id, and the kernel frees the port when the process
exits, however it exits. DDS traffic with localhost discovery cannot leave a network
namespace either, so that is exactly the scope in which two runs must not share an id.

What this module adds, which the suite relies on:

- the id is held for the life of the process (the context is entered once and left only by
  ``release()`` or at exit), not for one ``with`` block;
- discovery is restricted to this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``; wider
  discovery variables are cleared);
- subprocesses inherit the environment and with it the id, so a nested test run joins its
  parent's domain (``COOP_KINEMATICS_TEST_DOMAIN_ID``) -- except the workers of a parallel
  run (pytest-xdist, ``make test`` runs two): each reserves a domain of its own, since two
  workers' nodes in one domain would hear each other (both have a ``/diagnostics``, many
  tests use the same topic names);
- a clear error naming the override variable when every id is taken.

Usage (the suite's ``test/conftest.py`` does this before anything imports rclpy)::

    from coop_kinematics.testing.isolation import isolate_ros_environment
    reservation = isolate_ros_environment()   # sets os.environ; keep the object alive

This module imports nothing from ROS but ``domain_coordinator`` (pure Python, standard
library only).
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Iterable, MutableMapping
from dataclasses import dataclass, field

import domain_coordinator

DOMAIN_ID_OVERRIDE_VARIABLE = "COOP_KINEMATICS_TEST_DOMAIN_ID"
"""If set, the domain id to use as is (nothing is reserved: the caller owns that id).

``isolate_ros_environment`` sets it after reserving, so a nested test run started by a test
(a subprocess that imports the conftest again) joins the parent's domain instead of
reserving another one.
"""

OWNER_VARIABLE = "COOP_KINEMATICS_TEST_DOMAIN_OWNER"
"""Set with the override by ``isolate_ros_environment`` when it reserved the id itself: the pid
of the reserving process (``worker:<pid>`` in an xdist worker). A pytest-xdist worker
(``PYTEST_XDIST_WORKER`` set) whose parent process is that owner reserves its own id; any
other process (a nested run, a worker's own children) joins the inherited one."""

RESERVABLE_DOMAIN_IDS = range(1, 101)
"""Ids 1..100, domain_coordinator's own choice: valid for Fast DDS's default port mapping on
Linux; 0 is left to whatever else runs on the machine."""

VALID_DOMAIN_IDS = range(0, 233)
"""What ROS 2 accepts at all (an explicit override must be in this range)."""

# Variables that would widen discovery beyond this host or redirect it elsewhere.
_DISCOVERY_VARIABLES_TO_CLEAR = ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER")


class DomainReservationError(RuntimeError):
    """No domain id could be reserved, or the override variable is malformed."""


@dataclass
class DomainReservation:
    """A ROS domain id, held by this process until ``release()`` or its exit.

    ``held`` is False for an explicit override (nothing is reserved) and after ``release()``.
    """

    domain_id: int
    _hold: contextlib.ExitStack | None = field(default=None, repr=False)

    @property
    def held(self) -> bool:
        """True while this object keeps ``domain_id`` reserved against other processes."""
        return self._hold is not None

    def release(self) -> None:
        """Give the id back (idempotent): another process may then reserve it."""
        if self._hold is not None:
            self._hold.close()
            self._hold = None


def reserve_domain_id(candidate_ids: Iterable[int] = RESERVABLE_DOMAIN_IDS) -> DomainReservation:
    """Reserve the first free domain id among ``candidate_ids`` (by domain_coordinator).

    Output: a DomainReservation holding it; keep it referenced for as long as the id is in
    use. Raises DomainReservationError when an id is outside ROS's range, or, naming the
    override variable, when every candidate is held by another process.
    """
    ids = list(candidate_ids)
    for domain_id in ids:
        if domain_id not in VALID_DOMAIN_IDS:
            raise DomainReservationError(f"ROS domain id {domain_id} is outside 0..232")
    hold = contextlib.ExitStack()
    try:
        # domain_coordinator asks the selector for an id to try, 100 times at most
        domain_id = hold.enter_context(
            domain_coordinator.domain_id(selector=itertools.cycle(ids).__next__))
    except RuntimeError:
        raise DomainReservationError(
            f"all {len(ids)} candidate ROS domain ids are held by other processes "
            f"(domain_coordinator); set {DOMAIN_ID_OVERRIDE_VARIABLE} to choose one explicitly"
        ) from None
    return DomainReservation(domain_id, hold)


def domain_id_from_override(value: str) -> int:
    """Parse the override variable's text; raise DomainReservationError naming it if invalid."""
    try:
        domain_id = int(value.strip())
    except ValueError:
        raise DomainReservationError(
            f"{DOMAIN_ID_OVERRIDE_VARIABLE}={value!r} is not an integer"
        ) from None
    if domain_id not in VALID_DOMAIN_IDS:
        raise DomainReservationError(
            f"{DOMAIN_ID_OVERRIDE_VARIABLE}={domain_id} is outside the ROS range 0..232"
        )
    return domain_id


def isolate_ros_environment(
    environ: MutableMapping[str, str] | None = None,
    candidate_ids: Iterable[int] = RESERVABLE_DOMAIN_IDS,
) -> DomainReservation:
    """Reserve a domain id and write the isolating variables into ``environ``.

    Inputs: the environment to modify (default ``os.environ``) and the ids to reserve from.
    Sets ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and the override variable
    (so nested runs share the id; an xdist worker of this process does not, see
    ``OWNER_VARIABLE``); removes ROS_LOCALHOST_ONLY, ROS_STATIC_PEERS and
    ROS_DISCOVERY_SERVER. An inherited ROS_DOMAIN_ID is ignored on purpose: a developer's
    shell value is usually shared with other programs.
    Must run before rclpy is initialised in this process. Returns the reservation, which the
    caller keeps alive.
    """
    env = os.environ if environ is None else environ
    override = env.get(DOMAIN_ID_OVERRIDE_VARIABLE)
    worker = bool(env.get("PYTEST_XDIST_WORKER"))
    if worker and env.get(OWNER_VARIABLE) == str(os.getppid()):
        override = None  # an xdist worker of the run that reserved: a domain of its own
    if override is not None and override.strip():
        reservation = DomainReservation(domain_id_from_override(override))
    else:
        reservation = reserve_domain_id(candidate_ids)
        env[OWNER_VARIABLE] = f"worker:{os.getpid()}" if worker else str(os.getpid())
    env["ROS_DOMAIN_ID"] = str(reservation.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env[DOMAIN_ID_OVERRIDE_VARIABLE] = str(reservation.domain_id)
    for name in _DISCOVERY_VARIABLES_TO_CLEAR:
        env.pop(name, None)
    return reservation
