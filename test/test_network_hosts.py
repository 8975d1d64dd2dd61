"""The cell spread over three hosts, each a network namespace, talking DDS over a bridge.

Hosts (issue 16, part 3): the tool robot (``joint_state_sim`` + ``robot_kinematics`` in
namespace /tool) on one, the part robot (/part) on a second, ``cooperation`` on a third;
a fourth namespace holds the bridge (the "switch"). Every address lives inside these
namespaces (a private 10.231.x.0/24 that the machine's own network does not use); the
root namespace's network is only read, to choose that subnet. Everything is created with
names unique to this run and removed at the end, also on failure.

The run is done once per discovery mode (module fixture ``cell_run``):

- ``subnet``: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (multicast discovery; each host has
  a multicast route);
- ``static_peers``: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` with ``ROS_STATIC_PEERS``
  listing the other hosts, on a switch that floods no multicast (``mcast_flood off`` on
  every bridge port) and without multicast routes: a network without multicast.

A control pair checks that each mode is what carried the data: a simulator on the tool host
and a recorder on the cooperation host, both ``SUBNET`` without static peers, on a topic of
their own. They find each other in ``subnet`` mode and never in ``static_peers`` mode (a
missing multicast route alone would not do: Fast DDS sends its multicast per interface).

Both set ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: no shared memory between the namespaces (which
share /dev/shm), so all traffic between hosts crosses the veth links.

A recorder (``test/network_observer.py``) runs on the cooperation host and writes what that
host receives to a file. The run: wait for outputs; cut the part host's link at the switch
(``ip -n <bridge ns> link set <port> down``) until the cooperation node has reported the part
robot stale and 2 s have passed; restore it; wait for output with fresh part data. The
checks then use only recorded data, so they do not depend on timing:

- every relative_twist/relative_pose equals ``Cooperation.evaluate`` on exactly one pair of
  joint states that this host received, stamps within ``max_skew`` (1e-9);
- the tool robot's ``robot_kinematics`` twist, received here, equals the core's kinematics
  of the joint state it was computed from;
- the ERROR names the part robot; (stress, below) the tool was still heard; no output comes from a
  part state sent during the outage and stamped more than 2 x ``stale_timeout`` before the
  restore (the kernel delivers what it queued when the link returns; the node refuses
  states more than ``stale_timeout`` older than the other robot's latest, and may lag up to
  ``stale_timeout``), and none is stamped inside that span beyond what the last part state
  before the cut can pair with (``max_skew``);
- after the link returns, output resumes from fresh part data with the same process.

The timing bound (ERROR within ``stale_timeout`` + 0.1 s of the last part state, as the
node itself reports it) and the checks that depend on the node keeping up during the outage
(the tool heard throughout it, nothing paired from the part's late burst) are marked
``stress`` (``make stress``), not part of ``make test``.
Skips, with the reason, where network namespaces cannot be made (no ``ip``, no privilege).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from coop_kinematics import load_robot
from coop_kinematics.cooperation import Cooperation
from coop_kinematics.ros.cooperation_node import base_pose_matrix

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent  # the console scripts of the venv running the tests
OBSERVER = Path(__file__).resolve().parent / "network_observer.py"

RATE_HZ = 50.0
# Two unsynchronised 50 Hz timers always have stamps within half a period (10 ms) of each
# other: max_skew above that makes pairs whatever the hosts' phase.
MAX_SKEW_S = 0.015
STALE_TIMEOUT_S = 0.5
DIAGNOSTICS_PERIOD_S = 0.2
OUTAGE_S = 2.0
# the tool's states of the whole outage (and more) can wait for a partner: the part's late
# states, when they come, find them all
PAIR_BUFFER = round(4 * OUTAGE_S * RATE_HZ)
TOOL_BASE = [0.8, -0.3, 0.15, 0.2, -0.4, 0.9]
PART_BASE = [-0.5, 0.6, 0.05, -0.3, 0.25, -1.7]
OUTPUTS_EACH_SIDE = 50  # relative outputs required before the cut and after the link returns
TOLERANCE = 1e-9
ERROR = 2
UNRES_QUEUE = 8 * 1024 * 1024  # bytes queued per unreachable neighbour (default 212992)
NS_PREFIX = "coopnet"
CONTROL_TOPIC = "/control/joint_states"  # the discovery control pair's own topic
# generous guards for each phase: a phase that does not complete fails the run; how long it
# took is never asserted here
START_TIMEOUT_S = 180.0
PHASE_TIMEOUT_S = 60.0


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if check and result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip() or result.returncode}")
    return result


def _sysctl(ns: str, key: str, value: int) -> None:
    """Set a network sysctl inside namespace ``ns`` (each namespace has its own)."""
    result = subprocess.run(["ip", "netns", "exec", ns, "sysctl", "-q", "-w", f"{key}={value}"],
                            capture_output=True, text=True, timeout=30)
    if result.returncode != 0:
        raise RuntimeError(f"sysctl {key} in {ns}: {result.stderr.strip()}")


def _free_subnet() -> str:
    """A 10.231.x.0/24 that no address or route of the root namespace mentions ("10.231.x")."""
    used = _ip("-4", "-o", "addr", "show").stdout + _ip("-4", "route", "show", "table",
                                                         "all").stdout
    start = os.getpid() % 254
    for k in range(254):
        octet = 1 + (start + k) % 254
        prefix = f"10.231.{octet}"
        if not re.search(rf"\b{re.escape(prefix)}\.", used) and "10.231.0.0/16" not in used:
            return prefix
    raise RuntimeError("every 10.231.x.0/24 is in use on this machine")


def _remove_abandoned_namespaces() -> None:
    """Delete namespaces left by runs of this test whose process is gone (killed runs)."""
    listing = _ip("netns", "list", check=False).stdout
    for line in listing.splitlines():
        name = line.split()[0] if line.split() else ""
        match = re.fullmatch(rf"{NS_PREFIX}(\d+)x[0-9a-f]+-\w+", name)
        if match is None or Path(f"/proc/{match.group(1)}").exists():
            continue
        if not _ip("netns", "pids", name, check=False).stdout.strip():
            _ip("netns", "del", name, check=False)


@dataclass
class Host:
    """One namespace: its role, name, address (None for the bridge) and device."""

    role: str
    ns: str
    address: str | None = None
    device: str = "eth0"


@dataclass
class Process:
    """A process started in a namespace (own session, so its group can be signalled)."""

    label: str
    popen: subprocess.Popen
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""


class NetworkCell:
    """Three hosts and a bridge as network namespaces; see the module docstring.

    ``build()`` raises ``pytest.skip`` when namespaces or veth links cannot be made;
    ``close()`` (idempotent) stops every process this object started and deletes every
    namespace it created, which removes their links and addresses with them.
    """

    ROLES = ("tool", "part", "coop")

    def __init__(self, workdir: Path, mode: str) -> None:
        self.workdir = workdir
        self.mode = mode
        run = f"{NS_PREFIX}{os.getpid()}x{secrets.token_hex(2)}"
        self.bridge = Host("bridge", f"{run}-br", device="br0")
        self.hosts: dict[str, Host] = {role: Host(role, f"{run}-{role}") for role in self.ROLES}
        self.created: list[str] = []
        self.processes: list[Process] = []

    # -- the network ---------------------------------------------------------------------

    def build(self) -> None:
        if shutil.which("ip") is None:
            pytest.skip("no `ip` command (iproute2): cannot build network namespaces")
        _remove_abandoned_namespaces()
        subnet = _free_subnet()
        for number, host in enumerate(self.hosts.values(), start=1):
            host.address = f"{subnet}.{number}"
        first = _ip("netns", "add", self.bridge.ns, check=False)
        if first.returncode != 0:
            pytest.skip(f"cannot create a network namespace (`ip netns add`): "
                        f"{first.stderr.strip()} (needs root or CAP_SYS_ADMIN + CAP_NET_ADMIN)")
        self.created.append(self.bridge.ns)
        br = self.bridge.ns
        try:
            _ip("-n", br, "link", "set", "lo", "up")
            _ip("-n", br, "link", "add", "br0", "type", "bridge", "mcast_snooping", "0")
            _ip("-n", br, "link", "set", "br0", "up")
        except RuntimeError as exc:
            pytest.skip(f"cannot create a bridge inside a network namespace: {exc}")
        for host in self.hosts.values():
            _ip("netns", "add", host.ns)
            self.created.append(host.ns)
            port = self.port(host.role)
            try:  # both ends are created inside namespaces: nothing appears in the root one
                _ip("-n", host.ns, "link", "add", host.device, "type", "veth", "peer", "name",
                    port, "netns", br)
            except RuntimeError as exc:
                pytest.skip(f"cannot create a veth pair between network namespaces: {exc}")
            _ip("-n", br, "link", "set", port, "master", "br0")
            if self.mode == "static_peers":  # the switch passes no multicast
                _ip("-n", br, "link", "set", "dev", port, "type", "bridge_slave",
                    "mcast_flood", "off")
            _ip("-n", br, "link", "set", port, "up")
            _ip("-n", host.ns, "link", "set", "lo", "up")
            # While a neighbour is unreachable the kernel queues what is sent to it (about
            # 1 s of this cell's traffic by default) and delivers it when the link returns.
            # A bigger queue keeps the whole outage: a harsher late burst for the node.
            _sysctl(host.ns, f"net.ipv4.neigh.{host.device}.unres_qlen_bytes", UNRES_QUEUE)
            _ip("-n", host.ns, "addr", "add", f"{host.address}/24", "dev", host.device)
            _ip("-n", host.ns, "link", "set", host.device, "up")
            if self.mode == "subnet":  # DDS multicast discovery leaves through this device
                _ip("-n", host.ns, "route", "add", "224.0.0.0/4", "dev", host.device)

    @staticmethod
    def port(role: str) -> str:
        """The bridge port (in the bridge namespace) that connects ``role``'s host."""
        return f"p-{role}"

    def set_link(self, role: str, up: bool) -> None:
        """Plug or unplug ``role``'s host at the switch (its bridge port up or down)."""
        _ip("-n", self.bridge.ns, "link", "set", self.port(role), "up" if up else "down")

    # -- processes -----------------------------------------------------------------------

    def environment(self, role: str, discovery: str | None = None) -> dict[str, str]:
        """The environment of a process on ``role``'s host (``discovery``: this mode's
        settings by default, ``"subnet"`` for SUBNET without static peers)."""
        env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0",
                   FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        env.pop("ROS_STATIC_PEERS", None)
        env.pop("ROS_LOCALHOST_ONLY", None)
        if (discovery or self.mode) == "subnet":
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        else:
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            env["ROS_STATIC_PEERS"] = ";".join(
                h.address for h in self.hosts.values() if h.role != role and h.address)
        return env

    def start(self, role: str, label: str, argv: list[str], discovery: str | None = None
              ) -> Process:
        log_path = self.workdir / f"{label}.log"
        with open(log_path, "wb") as log:
            popen = subprocess.Popen(
                ["ip", "netns", "exec", self.hosts[role].ns, *argv],
                env=self.environment(role, discovery), stdout=log, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, start_new_session=True, cwd=self.workdir,
            )
        process = Process(label, popen, log_path)
        self.processes.append(process)
        return process

    def stop_all(self, keep: tuple[str, ...] = (), timeout: float = 15.0) -> dict[str, int]:
        """SIGINT to every process group at once (except those labelled in ``keep``),
        SIGKILL to those still running after ``timeout``; the exit codes by label."""
        running = [p for p in self.processes
                   if p.popen.poll() is None and p.label not in keep]
        for process in running:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.popen.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout
        for process in running:
            try:
                process.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.popen.pid, signal.SIGKILL)
                process.popen.wait()
        return {p.label: p.popen.returncode for p in self.processes
                if p.popen.returncode is not None}

    def close(self) -> None:
        self.stop_all()
        for ns in reversed(self.created):
            # anything still inside was started from here (children of our processes)
            for pid in _ip("netns", "pids", ns, check=False).stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            _ip("netns", "del", ns, check=False)
        self.created.clear()


class ObserverLog:
    """Incremental reader of the recorder's JSON lines, grouped by topic."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._partial = b""
        self.records: dict[str, list[dict[str, Any]]] = {}

    def poll(self) -> None:
        if not self.path.exists():
            return
        with open(self.path, "rb") as f:
            f.seek(self._offset)
            data = f.read()
        self._offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        for line in lines:
            if line:
                record = json.loads(line)
                self.records.setdefault(record["topic"], []).append(record)

    def of(self, topic: str) -> list[dict[str, Any]]:
        return self.records.get(topic, [])


@dataclass
class Matched:
    """The pair of received states an output was computed from, and when it arrived."""

    stamp_ns: int
    tool_stamp_ns: int
    part_stamp_ns: int
    recv_ns: int


@dataclass
class CellRun:
    """What one run recorded, and the wall-clock (ns) instants of the cut and restore.

    ``cut_requested_ns``: just before the part host's port was set down; ``cut_ns``: just
    after (the port is down); ``restored_ns``: just before it was set up again. So the link
    was down for all of (cut_ns, restored_ns).
    """

    mode: str
    addresses: dict[str, str]
    records: dict[str, list[dict[str, Any]]]
    cut_requested_ns: int
    cut_ns: int
    restored_ns: int
    error_status: dict[str, Any] | None
    recovered_status: dict[str, Any] | None
    cooperation_alive_at_end: bool
    cooperation_started: int
    control_states: int
    live_after_s: float
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    logs: dict[str, str] = field(default_factory=dict)
    _matched: tuple[list[Matched], list[str]] | None = None

    def matched(self) -> tuple[list[Matched], list[str]]:
        """``_match_outputs(self)``, computed once per run."""
        if self._matched is None:
            self._matched = _match_outputs(self)
        return self._matched

    def of(self, topic: str) -> list[dict[str, Any]]:
        return self.records.get(topic, [])

    def late_to_ns(self) -> int:
        """Part states stamped in (cut_ns, late_to_ns()) must never be paired.

        The node refuses a state more than stale_timeout older than the tool's latest, and
        that one is behind the restore by at most a period, max_skew and the node's
        processing lag; the bound allows a lag of up to stale_timeout.
        """
        period_ns = round(1e9 / RATE_HZ)
        stale_ns = round(STALE_TIMEOUT_S * 1e9)
        return self.restored_ns - 2 * stale_ns - period_ns - round(MAX_SKEW_S * 1e9)

    def summary(self) -> str:
        """One line of figures for the docs (printed with ``pytest -s``)."""
        parts = [f"[{self.mode}] outputs from both robots {self.live_after_s:.1f} s after the "
                 f"start; outage {(self.restored_ns - self.cut_ns) * 1e-9:.2f} s"]
        if self.error_status is not None:
            parts.append(
                f"ERROR: node-reported silence "
                f"{float(self.error_status['values']['part.seconds_since_last']):.3f} s, "
                f"received {(self.error_status['recv_ns'] - self.cut_requested_ns) * 1e-9:.3f} s "
                "after the cut")
        late = [r for r in self.of("/part/joint_states")
                if self.cut_ns < r["stamp_ns"] < self.restored_ns]
        if late:
            parts.append(
                f"{len(late)} part states stamped during the outage arrived after it, "
                f"up to {max(r['recv_ns'] - r['stamp_ns'] for r in late) * 1e-9:.2f} s late")
        matched, _ = self.matched()
        from_outage = [m for m in matched if self.cut_ns < m.part_stamp_ns < self.restored_ns]
        text = (f"{len(from_outage)} outputs from them (none allowed from states stamped "
                f"{(self.restored_ns - self.late_to_ns()) * 1e-9:.2f} s or more before the "
                "restore)")
        if from_outage:
            oldest = min(m.part_stamp_ns for m in from_outage)
            before_s = (self.restored_ns - oldest) * 1e-9
            text += f", the oldest stamped {before_s:.2f} s before the restore"
        parts.append(text)
        if self.recovered_status is not None:
            parts.append(f"recovered: status received "
                         f"{(self.recovered_status['recv_ns'] - self.restored_ns) * 1e-9:.3f}"
                         " s after the restore")
        return "; ".join(parts)

    def tails(self) -> str:
        return "\n".join(f"--- {k} ---\n{v[-1500:]}" for k, v in self.logs.items())


def _wait(log: ObserverLog, cell: NetworkCell, predicate: Callable[[], Any], timeout: float,
          what: str) -> Any:
    """Poll the log until ``predicate()`` is truthy; return it, or None after ``timeout``."""
    deadline = time.monotonic() + timeout
    while True:
        log.poll()
        value = predicate()
        if value:
            return value
        for process in cell.processes:
            if process.popen.poll() is not None:
                raise RuntimeError(f"{process.label} exited ({process.popen.returncode}) "
                                   f"while waiting for {what}:\n{process.log()[-3000:]}")
        if time.monotonic() > deadline:
            return None
        time.sleep(0.05)


def _ros_args(namespace: str | None, params: dict[str, Any]) -> list[str]:
    args = ["--ros-args"]
    if namespace:
        args += ["-r", f"__ns:={namespace}"]
    for key, value in params.items():
        if isinstance(value, list):
            text = "[" + ",".join(str(v) for v in value) + "]"
        else:
            text = str(value)
        args += ["-p", f"{key}:={text}"]
    return args


def _run_cell(workdir: Path, mode: str, cell: NetworkCell) -> CellRun:
    began = time.monotonic()
    cell.build()
    out = workdir / "observed.jsonl"
    log = ObserverLog(out)
    cell.start("coop", "observer", [sys.executable, str(OBSERVER), str(out)])
    control_out = workdir / "control.jsonl"
    control = ObserverLog(control_out)
    cell.start("coop", "control_recorder", [sys.executable, str(OBSERVER), str(control_out),
                                            CONTROL_TOPIC], discovery="subnet")
    cell.start("tool", "control_sim", [str(BIN / "joint_state_sim"), *_ros_args(
        "/control", {"robot": "3r", "rate_hz": 5.0})], discovery="subnet")
    for role, robot in (("tool", "3tr"), ("part", "2r")):
        cell.start(role, f"{role}_sim", [str(BIN / "joint_state_sim"), *_ros_args(
            f"/{role}", {"robot": robot, "rate_hz": RATE_HZ})])
        cell.start(role, f"{role}_kinematics", [str(BIN / "robot_kinematics"), *_ros_args(
            f"/{role}", {"robot": robot, "outputs": ["twist"]})])
    coop = cell.start("coop", "cooperation", [str(BIN / "cooperation"), *_ros_args(None, {
        "tool_robot": "3tr", "part_robot": "2r",
        "tool_base_pose": TOOL_BASE, "part_base_pose": PART_BASE,
        "max_skew": MAX_SKEW_S, "stale_timeout": STALE_TIMEOUT_S, "pair_buffer": PAIR_BUFFER,
        "joint_states_depth": PAIR_BUFFER,  # the whole late burst reaches the node
        "diagnostics_period": DIAGNOSTICS_PERIOD_S,
        "outputs": ["relative_pose", "relative_twist"],
    })])

    # everything starts at once; the recorders may match the publishers after the nodes do
    # (the checks start from the states they have: _complete_from)
    for what, probe in (("the recorder", log), ("the control recorder", control)):
        if _wait(probe, cell, lambda p=probe: p.of("ready"), START_TIMEOUT_S, what) is None:
            raise RuntimeError(f"{what} did not start")

    def last_status() -> dict[str, Any] | None:
        statuses = log.of("/diagnostics")
        return statuses[-1] if statuses else None

    def both_live() -> bool:
        status = last_status()
        start = _complete_from(log.records)
        checkable = [m for m in log.of("/relative_twist") if start and m["stamp_ns"] >= start]
        return (len(checkable) >= OUTPUTS_EACH_SIDE and status is not None
                and status["values"].get("part.stale") == "False"
                and status["values"].get("tool.stale") == "False")

    if not _wait(log, cell, both_live, START_TIMEOUT_S, "outputs with both robots live"):
        raise RuntimeError(f"no steady output before the cut ({mode}):\n"
                           + "\n".join(p.label + ": " + p.log()[-800:] for p in cell.processes))

    live_after_s = time.monotonic() - began
    cut_requested_ns = time.time_ns()
    cell.set_link("part", up=False)
    cut_ns = time.time_ns()  # the port is down: nothing sent from now on crosses it

    def error_after_cut() -> dict[str, Any] | None:
        for status in log.of("/diagnostics"):
            if status["recv_ns"] > cut_requested_ns and status["level"] == ERROR \
                    and status["values"].get("part.stale") == "True":
                return status
        return None

    error_status = _wait(log, cell, error_after_cut, PHASE_TIMEOUT_S, "the part robot's ERROR")
    # the outage lasts OUTAGE_S, and in any case until the ERROR was seen (pacing only)
    remaining = cut_ns * 1e-9 + OUTAGE_S - time.time()
    if remaining > 0:
        time.sleep(remaining)
    restored_ns = time.time_ns()  # before the port is up: nothing crosses it before this
    cell.set_link("part", up=True)

    # an output stamped after this pairs a part state sent after the restore (its pair is
    # within max_skew, and its stamp is the newer of the two)
    fresh_from = restored_ns + round(MAX_SKEW_S * 1e9)

    def recovered() -> dict[str, Any] | None:
        fresh = [m for m in log.of("/relative_twist") if m["stamp_ns"] > fresh_from]
        if len(fresh) < OUTPUTS_EACH_SIDE:
            return None
        control.poll()
        if mode == "subnet" and not control.of(CONTROL_TOPIC):
            return None  # multicast discovery of the control pair: must come, wait for it
        for status in log.of("/diagnostics"):
            if status["recv_ns"] > restored_ns and status["level"] < ERROR \
                    and status["values"].get("part.stale") == "False":
                return status
        return None

    recovered_status = _wait(log, cell, recovered, PHASE_TIMEOUT_S, "recovery")
    alive = coop.popen.poll() is None
    # the nodes first, so the recorders hear everything they published
    exit_codes = cell.stop_all(keep=("observer", "control_recorder"))
    exit_codes.update(cell.stop_all())
    log.poll()
    control.poll()
    return CellRun(
        mode=mode,
        addresses={role: h.address or "" for role, h in cell.hosts.items()},
        records=log.records,
        cut_requested_ns=cut_requested_ns,
        cut_ns=cut_ns,
        restored_ns=restored_ns,
        error_status=error_status,
        recovered_status=recovered_status,
        cooperation_alive_at_end=alive,
        cooperation_started=sum(p.label == "cooperation" for p in cell.processes),
        control_states=len(control.of(CONTROL_TOPIC)),
        live_after_s=live_after_s,
        exit_codes=exit_codes,
        logs={p.label: p.log() for p in cell.processes},
    )


@pytest.fixture(scope="module", params=["subnet", "static_peers"])
def cell_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
             ) -> Iterator[CellRun]:
    mode = request.param
    workdir = tmp_path_factory.mktemp(f"network-{mode}")
    cell = NetworkCell(workdir, mode)
    try:
        run = _run_cell(workdir, mode, cell)
        print(run.summary())
        yield run
    finally:
        cell.close()


# -- checks on the recorded data --------------------------------------------------------------

def _states(run: CellRun, role: str) -> dict[int, dict[str, Any]]:
    """Joint states received by the cooperation host, by stamp (model order checked)."""
    names = {"tool": ["q1", "q2", "q3", "q4"], "part": ["q5", "q6"]}[role]
    states = {}
    for record in run.of(f"/{role}/joint_states"):
        assert record["name"] == names, record["name"]
        states[record["stamp_ns"]] = record
    return states


def _complete_from(records: dict[str, list[dict[str, Any]]]) -> int | None:
    """First output stamp from which the recorder certainly has everything to check (ns).

    The recorder hears each publisher from its own matching on (reliable, volatile), which
    can come after the cooperation node's, and one topic's matching after another's: the
    first outputs may pair states sent before that, or have a twist recorded but not the
    pose. From the later of the first recorded joint-state stamps + max_skew, and of the
    first recorded twist and pose, every state within max_skew of an output stamp and both
    outputs of a pair were recorded.
    """
    firsts = [records.get(topic) for topic in ("/tool/joint_states", "/part/joint_states",
                                                "/relative_twist", "/relative_pose")]
    if not all(firsts):
        return None
    tool, part, twist, pose = (r[0]["stamp_ns"] for r in firsts)
    return max(max(tool, part) + round(MAX_SKEW_S * 1e9), twist, pose)


def _pose_matrix(values: list[float]) -> np.ndarray:
    x, y, z, qx, qy, qz, qw = values
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
        [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
        [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)],
    ]
    T[:3, 3] = [x, y, z]
    return T


def _match_outputs(run: CellRun) -> tuple[list[Matched], list[str]]:
    """Each relative output, with the one received pair within max_skew it equals."""
    coop = Cooperation(load_robot("3tr"), load_robot("2r"), base_pose_matrix(TOOL_BASE),
                       base_pose_matrix(PART_BASE))
    tool, part = _states(run, "tool"), _states(run, "part")
    tool_stamps, part_stamps = np.array(sorted(tool)), np.array(sorted(part))
    skew = round(MAX_SKEW_S * 1e9)
    poses = {m["stamp_ns"]: m for m in run.of("/relative_pose")}
    matched, problems = [], []
    complete_from = _complete_from(run.records)
    # the last output's pose can be the one a recorder stopped before; check up to the
    # last stamp both output topics have
    complete_to = min(run.of("/relative_twist")[-1]["stamp_ns"],
                      run.of("/relative_pose")[-1]["stamp_ns"])
    twists = [m for m in run.of("/relative_twist")
              if complete_from <= m["stamp_ns"] <= complete_to]
    if len({m["stamp_ns"] for m in twists}) != len(twists):
        problems.append("two relative_twist messages carry the same stamp")
    for twist in twists:
        stamp = twist["stamp_ns"]
        pose = poses.get(stamp)
        if pose is None:
            problems.append(f"relative_twist at {stamp} has no relative_pose of that stamp")
            continue
        candidates = set()
        if stamp in tool:  # the newer state is the tool's: the part's is up to skew older
            window = part_stamps[(part_stamps >= stamp - skew) & (part_stamps <= stamp)]
            candidates |= {(stamp, int(p)) for p in window}
        if stamp in part:
            window = tool_stamps[(tool_stamps >= stamp - skew) & (tool_stamps <= stamp)]
            candidates |= {(int(t), stamp) for t in window}
        hits = []
        for t_stamp, p_stamp in sorted(candidates):
            t, p = tool[t_stamp], part[p_stamp]
            want = coop.evaluate(t["position"], t["velocity"], None,
                                 p["position"], p["velocity"], None)
            if np.max(np.abs(np.asarray(twist["values"]) - want.twist)) <= TOLERANCE and \
                    np.max(np.abs(_pose_matrix(pose["values"]) - want.pose)) <= TOLERANCE:
                hits.append(Matched(stamp, t_stamp, p_stamp, twist["recv_ns"]))
        if len(hits) != 1:
            problems.append(f"output at {stamp}: {len(hits)} of {len(candidates)} received "
                            f"pairs within max_skew give its twist and pose (want exactly 1)")
        else:
            matched.extend(hits)
    return matched, problems


def _in_outage(run: CellRun, status: dict[str, Any]) -> bool:
    return run.cut_ns < status["recv_ns"] < run.restored_ns


def test_relative_outputs_equal_the_single_host_result(cell_run: CellRun) -> None:
    run = cell_run
    matched, problems = run.matched()
    assert not problems, f"[{run.mode}] " + "\n".join(problems[:10])
    before = [m for m in matched if m.stamp_ns < run.cut_ns]
    after = [m for m in matched if m.stamp_ns > run.restored_ns + MAX_SKEW_S * 1e9]
    assert len(before) >= OUTPUTS_EACH_SIDE, (len(before), run.tails())
    assert len(after) >= OUTPUTS_EACH_SIDE, (len(after), run.tails())
    assert all(m.part_stamp_ns > run.restored_ns for m in after)  # fresh part data
    # the two hosts' sims stamp on the same grid k / rate_hz (sim_node.py), so a pair's
    # stamps are equal unless a sample was lost; never further apart than max_skew
    assert all(abs(m.tool_stamp_ns - m.part_stamp_ns) <= MAX_SKEW_S * 1e9 for m in matched)


def test_the_mode_under_test_is_what_carried_the_data(cell_run: CellRun) -> None:
    """SUBNET discovery works on the subnet network and finds nothing on the one without
    multicast, where everything above flowed through the static peers."""
    if cell_run.mode == "subnet":
        assert cell_run.control_states > 0
    else:
        assert cell_run.control_states == 0, (
            f"{cell_run.control_states} control states crossed a switch meant to pass no "
            "multicast: the static-peers run does not show discovery without multicast")


def test_robot_kinematics_output_crosses_the_network_unchanged(cell_run: CellRun) -> None:
    robot = load_robot("3tr")
    tool = _states(cell_run, "tool")
    twists = cell_run.of("/tool/twist")
    compared = 0
    for twist in twists:
        state = tool.get(twist["stamp_ns"])
        if state is None:  # computed from a state this host did not receive (the cut)
            continue
        want = robot.kinematics(state["position"], state["velocity"]).twist
        np.testing.assert_allclose(twist["values"], want, rtol=0, atol=TOLERANCE)
        compared += 1
    assert compared >= 2 * OUTPUTS_EACH_SIDE, (compared, len(twists))


def test_part_link_down_error_names_part_robot(cell_run: CellRun) -> None:
    """The run waits for it (no timing here): after the cut, an ERROR naming the part."""
    run = cell_run
    status = run.error_status
    assert status is not None, f"[{run.mode}] no ERROR after the cut\n{run.tails()}"
    assert "part robot '2r' stale" in status["message"], status["message"]
    assert status["values"]["part.stale"] == "True"


@pytest.mark.stress
def test_part_link_down_tool_still_heard_and_nothing_stale_published(cell_run: CellRun) -> None:
    """Load-dependent (make stress): how many tool states and statuses fall inside the 2 s
    outage is wall-clock, and whether the part's queued burst finds the tool's latest state
    already accepted depends on the node keeping up (the bound allows a lag of
    stale_timeout, which a loaded machine can exceed)."""
    run = cell_run
    assert run.error_status is not None, f"[{run.mode}] no ERROR after the cut"
    # the tool host was still heard during the outage: the node kept accepting its states
    during = [s for s in run.of("/diagnostics") if _in_outage(run, s)]
    accepted = [int(s["values"]["tool.accepted"]) for s in during]
    assert len(accepted) >= 2 and accepted[-1] > accepted[0], accepted
    tool_during = [s for s in _states(run, "tool") if run.cut_ns < s < run.restored_ns]
    assert len(tool_during) >= 10, len(tool_during)
    # Nothing from stale data. A part state stamped after the cut was sent while the link
    # was down (a stamp is taken before its message is sent), so it reached this host only
    # after the restore (the kernel delivers what it queued for the unreachable neighbour).
    # The tool's states of the whole outage wait for partners (pair_buffer), so a node
    # without the staleness rule pairs that whole burst. The rule refuses states more than
    # stale_timeout older than the tool's latest: none from before late_to (see there) may
    # be paired, nor may a pre-cut part state be paired with later tool data (every
    # output's pair is within max_skew: checked exactly by _match_outputs).
    matched, problems = run.matched()
    assert not problems, "\n".join(problems[:10])
    late_from, late_to = run.cut_ns, run.late_to_ns()
    from_late = [m for m in matched if late_from < m.part_stamp_ns < late_to]
    assert not from_late, (
        f"[{run.mode}] {len(from_late)} outputs from part states stamped during the outage "
        f"{(run.restored_ns - late_to) * 1e-9:.3f} s or more before the restore (first "
        f"{from_late[0]})")
    # no output at all is stamped in the outage beyond what the last part state before the
    # cut can pair with
    inside = [m.stamp_ns for m in matched if late_from + MAX_SKEW_S * 1e9 < m.stamp_ns < late_to]
    assert not inside, f"{len(inside)} outputs stamped while the part robot was cut off"


def test_recovers_by_itself_after_the_link_returns(cell_run: CellRun) -> None:
    run = cell_run
    status = run.recovered_status
    assert status is not None, f"[{run.mode}] no recovery after the link returned\n{run.tails()}"
    assert status["values"]["part.stale"] == "False"
    assert "part robot '2r' stale" not in status["message"]
    assert int(status["values"]["part.stale_events"]) >= 1  # the same node saw the outage
    fresh = [m for m in run.of("/relative_twist") if m["stamp_ns"] > run.restored_ns]
    assert len(fresh) >= OUTPUTS_EACH_SIDE
    assert run.cooperation_started == 1 and run.cooperation_alive_at_end
    assert run.exit_codes["cooperation"] == 0, run.logs["cooperation"][-2000:]


@pytest.mark.stress
def test_error_within_stale_timeout_plus_100ms(cell_run: CellRun) -> None:
    """Timing (make stress): the node reports the part robot stale within stale_timeout +
    0.1 s of the last part state it received (its own ``part.seconds_since_last`` in the
    ERROR it publishes at once); the tool robot is never reported stale meanwhile."""
    run = cell_run
    status = run.error_status
    assert status is not None
    silence = float(status["values"]["part.seconds_since_last"])
    seen_after_cut = (status["recv_ns"] - run.cut_requested_ns) * 1e-9
    print(f"[{run.mode}] ERROR: node-reported silence {silence:.3f} s; "
          f"received {seen_after_cut:.3f} s after the cut")
    assert silence <= STALE_TIMEOUT_S + 0.1
    during = [s for s in run.of("/diagnostics") if _in_outage(run, s)]
    assert all(s["values"]["tool.stale"] == "False" for s in during)
