"""analyze_bag: outputs, numbers, bad recordings, options (no ROS graph; rosbags-written bags).

The numbers are checked against independent oracles: the documented estimator
(``reliability_generators.ReferenceEstimator``), the documented pairing rule
(``test_reliability_fuzz.PairingOracle``) and the core's reference chain
(``Robot.kinematics(method="reference")`` + ``Cooperation.combine``). The comparison with
a live ``cooperation`` node is test/test_analyze_bag_live.py.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from reliability_generators import ReferenceEstimator
from test_reliability_fuzz import PairingOracle, _base

import coop_kinematics
from coop_kinematics.analysis.messages import OutputTemplates, serialize_with_rosbags
from coop_kinematics.analysis.pipeline import CooperationPipeline, pipeline_parameters
from coop_kinematics.analysis.recording import batched
from coop_kinematics.cli.analyze_bag import build_parser, main
from coop_kinematics.testing.recordings import (
    joint_state_cdr,
    trajectory,
    two_robot_stream,
    typestore,
    write_recording,
)

TOOL_NAMES = ("q1", "q2", "q3", "q4")  # 3tr
PART_NAMES = ("q5", "q6")  # 2r
T0 = 1_700_000_000_000_000_000
STEP = 10_000_000  # 10 ms
PART_LAG = 1_000_000  # the part's stamp 1 ms after the tool's
LATENCY = 500_000  # logged 0.5 ms after the stamp
TOOL_BASE = [0.3, -0.2, 0.1, 0.0, 0.0, 0.4]
PART_BASE = [1.1, 0.2, 0.0, 0.0, 0.0, -2.5]
OPTIONS = ["--tool-base-pose", *map(str, TOOL_BASE), "--part-base-pose", *map(str, PART_BASE),
           "--acceleration-cutoff-hz", "0.0"]


def _state(names, t_ns, shift=0.0):
    q, qd = trajectory(len(names), np.array([(t_ns - T0) * 1e-9 + shift]))
    return list(names), q[0].tolist(), qd[0].tolist()


def mixed_messages() -> tuple[list[tuple[str, int, bytes]], list[tuple[str, int, object]]]:
    """Two robots, 120 steps of 10 ms, with bad inputs mixed in; returns the recording's
    messages and, in the same order, what each carries for the oracle: (role, stamp the
    node uses, (names, q, qd) or the expected rejection reason)."""
    messages, plan = [], []
    jump = 0
    for k in range(120):
        if k == 70:
            jump = 2_000_000_000  # both robots' clocks jump 2 s (a pause)
        stamp_t = T0 + k * STEP + jump
        stamp_p = stamp_t + PART_LAG
        for role, names, stamp, shift in (("tool", TOOL_NAMES, stamp_t, 0.0),
                                          ("part", PART_NAMES, stamp_p, 0.37)):
            log = stamp + LATENCY
            names_, q, qd = _state(names, stamp, shift)
            data = None
            expect: object = (names_, q, qd)
            if role == "tool" and k == 10:
                q[1] = math.nan
                expect = "non_finite"
            elif role == "part" and k == 20:
                names_, q, qd = names_[:1], q[:1], qd[:1]
                expect = "missing_joint"
            elif role == "tool" and k == 30:
                stamp = T0 + 29 * STEP  # repeated stamp: accepted, the estimator restarts
                expect = (names_, q, qd)
            elif role == "part" and k == 40:
                data = b"\x00\x01\x00\x00garbage"
                expect = "malformed"
            elif role == "tool" and k == 50:
                names_ = [names_[0], *names_]
                q = [q[0], *q]
                qd = [qd[0], *qd]
                expect = "duplicate_name"
            elif role == "part" and k == 60:
                qd = qd[:1]
                expect = "length_mismatch"
            elif role == "tool" and k == 90:
                stamp = 0  # zero stamp: the node uses its clock at arrival (the log time)
            elif role == "tool" and k == 100:
                names_, q, qd = [*names_, "gripper"], [*q, 0.02], [*qd, 0.0]  # extra: ignored
            if data is None:
                data = joint_state_cdr(stamp, names_, q, qd)
            messages.append((f"/{role}/joint_states", log, data))
            if not isinstance(expect, str):
                expect = (names_, q, qd)
            plan.append((role, stamp or log, expect))
    return messages, plan


class FilteredReference(ReferenceEstimator):
    """The documented estimator with its acceleration filter (streams/estimator.py's
    docstring), written from its defining difference equation: the unfiltered difference
    ``r_k`` of :class:`ReferenceEstimator`, then ``qdd_k = qdd_{k-1} + a_k (r_k -
    qdd_{k-1})``, ``a_k = 1 - exp(-2 pi f_c dt_k)``, starting at the first difference
    (``qdd_1 = r_1``); a restart starts it again."""

    def __init__(self, max_gap_s: float, cutoff_hz: float) -> None:
        super().__init__(max_gap_s)
        self.cutoff_hz = cutoff_hz
        self.samples = 0
        self.filtered: np.ndarray | None = None
        self.stamp = 0

    def estimate(self, stamp_ns, q, qd_in):
        qd, raw, history = super().estimate(stamp_ns, q, qd_in)
        samples = 1 if len(history) == 1 else self.samples + 1  # since the restart
        if samples == 1:
            qdd = np.zeros_like(q)
        elif samples == 2 or self.cutoff_hz == 0.0:
            qdd = raw
        else:
            a = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * (stamp_ns - self.stamp) * 1e-9)
            qdd = self.filtered + a * (raw - self.filtered)
        return qd, qdd, (history, samples, qdd, stamp_ns)

    def commit(self, new_history, has_velocity: bool) -> None:
        history, self.samples, self.filtered, self.stamp = new_history
        super().commit(history, has_velocity)


@functools.cache
def mixed_expectation(cutoff_hz: float = 0.0
                      ) -> tuple[list[tuple[int, int, int, object]], Counter]:
    """``expected_pairs`` of ``mixed_messages`` (computed once per cutoff)."""
    return expected_pairs(mixed_messages()[1], cutoff_hz)


def expected_pairs(plan, cutoff_hz: float = 0.0
                   ) -> tuple[list[tuple[int, int, int, object]], Counter]:
    """(newer stamp, tool stamp, part stamp, CooperationState) of every pair, from the
    documented estimator (acceleration filter at ``cutoff_hz``) and pairing rule and the
    core's reference chain; rejections."""
    tool, part = coop_kinematics.load_robot("3tr"), coop_kinematics.load_robot("2r")
    robots = {"tool": tool, "part": part}
    coop = coop_kinematics.Cooperation(tool, part, tool_base=_base(TOOL_BASE),
                                       part_base=_base(PART_BASE))
    estimators = {"tool": FilteredReference(0.5, cutoff_hz),
                  "part": FilteredReference(0.5, cutoff_hz)}
    pairing = PairingOracle(5_000_000, 64)
    rejected: Counter = Counter()
    pairs = []
    for role, stamp, expect in plan:
        if isinstance(expect, str):
            rejected[(role, expect)] += 1
            continue
        names, q_msg, qd_msg = expect
        index = {n: i for i, n in enumerate(names)}
        joints = robots[role].joint_names
        q = np.array([q_msg[index[n]] for n in joints])
        qd_in = np.array([qd_msg[index[n]] for n in joints])
        qd, qdd, history = estimators[role].estimate(stamp, q, qd_in)
        estimators[role].commit(history, True)
        partner = pairing.add(role, stamp, (q, qd, qdd))
        if partner is None:
            continue
        (t_stamp, t_state), (p_stamp, p_state) = (((stamp, (q, qd, qdd)), partner)
                                                  if role == "tool" else
                                                  (partner, (stamp, (q, qd, qdd))))
        state = coop.combine(tool.kinematics(*t_state, method="reference"),
                             part.kinematics(*p_state, method="reference"))
        pairs.append((max(t_stamp, p_stamp), t_stamp, p_stamp, state))
    return pairs, rejected


@pytest.fixture(scope="module")
def mixed_recording(tmp_path_factory) -> Path:
    messages, _ = mixed_messages()
    return write_recording(tmp_path_factory.mktemp("mixed") / "mixed", messages)


@pytest.fixture(scope="module")
def mixed_analysis(mixed_recording, tmp_path_factory) -> tuple[Path, int, str, str]:
    out = tmp_path_factory.mktemp("analysis") / "out"
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([str(mixed_recording), "--out", str(out), *OPTIONS])
    return out, code, stdout.getvalue(), stderr.getvalue()


@pytest.fixture(scope="module")
def filtered_analysis(mixed_recording, tmp_path_factory) -> tuple[Path, int, str, str]:
    """The mixed recording analysed with the default 20 Hz acceleration filter."""
    out = tmp_path_factory.mktemp("filtered") / "out"
    import contextlib
    import io

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([str(mixed_recording), "--out", str(out), "--no-plots",
                     *OPTIONS[:OPTIONS.index("--acceleration-cutoff-hz")]])
    return out, code, stdout.getvalue(), stderr.getvalue()


def _read_bag(path: Path) -> dict[str, list]:
    from rosbags.highlevel import AnyReader

    topics: dict[str, list] = {}
    with AnyReader([path], default_typestore=typestore()) as reader:
        for connection, log_ns, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            topics.setdefault(connection.topic, []).append((log_ns, msg, connection.msgtype))
    return topics


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _quaternion_matrix(o) -> np.ndarray:
    x, y, z, w = o.x, o.y, o.z, o.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _vec(v) -> list[float]:
    return [v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z]


def _close(got, expected) -> bool:
    """Within 1e-12 of the oracle, relative to the largest entry (or 1): what the pipeline
    achieves (the live test reaches the same)."""
    expected = np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.max(np.abs(expected))))
    return bool(np.allclose(got, expected, rtol=0.0, atol=1e-12 * scale))


@pytest.mark.parametrize(("analysis", "cutoff_hz"), [("mixed_analysis", 0.0),
                                                     ("filtered_analysis", 20.0)])
def test_mixed_recording_outputs_the_documented_pairs_and_numbers(request, analysis,
                                                                  cutoff_hz):
    """Every output of every pair against the oracle, unfiltered and with the default
    20 Hz acceleration filter."""
    out, code, stdout, _ = request.getfixturevalue(analysis)
    assert code == 0, stdout
    pairs, _ = mixed_expectation(cutoff_hz)
    topics = _read_bag(out / "relative.mcap")
    assert sorted(topics) == sorted(f"/{t}" for t in (
        "relative_pose", "relative_twist", "relative_velocity", "relative_twist_part",
        "relative_accel", "relative_jacobian"))
    for topic, messages in topics.items():
        assert len(messages) == len(pairs), topic
    failures = []
    for i, (stamp, _, _, st) in enumerate(pairs):
        pose = topics["/relative_pose"][i][1]
        twist = topics["/relative_twist"][i][1]
        velocity = topics["/relative_velocity"][i][1]
        twist_part = topics["/relative_twist_part"][i][1]
        accel = topics["/relative_accel"][i][1]
        jacobian = topics["/relative_jacobian"][i][1]
        for msg in (pose, twist, velocity, twist_part, accel):
            if _stamp(msg) != stamp:
                failures.append(f"pair {i}: stamp {_stamp(msg)} != {stamp}")
        matrix = np.eye(4)
        matrix[:3, :3] = _quaternion_matrix(pose.pose.orientation)
        p = pose.pose.position
        matrix[:3, 3] = (p.x, p.y, p.z)
        checks = [("pose", matrix, st.pose), ("twist", _vec(twist.twist), st.twist),
                  ("velocity", _vec(velocity.velocity), st.twist),
                  ("twist_part", _vec(twist_part.twist), st.twist_part),
                  ("accel", _vec(accel.accel), st.accel),
                  ("jacobian", np.asarray(jacobian.data).reshape(6, 6), st.jacobian)]
        failures += [f"pair {i} {name}" for name, got, want in checks if not _close(got, want)]
    assert not failures, failures[:10]


def test_outputs_carry_the_nodes_types_frames_and_layout(mixed_analysis):
    out = mixed_analysis[0]
    topics = _read_bag(out)  # the output folder is a bag directory too (metadata.yaml)
    types = {topic: messages[0][2] for topic, messages in topics.items()}
    assert types == {
        "/relative_pose": "geometry_msgs/msg/PoseStamped",
        "/relative_twist": "geometry_msgs/msg/TwistStamped",
        "/relative_velocity": "geometry_msgs/msg/VelocityStamped",
        "/relative_twist_part": "geometry_msgs/msg/TwistStamped",
        "/relative_accel": "geometry_msgs/msg/AccelStamped",
        "/relative_jacobian": "std_msgs/msg/Float64MultiArray",
    }
    tool, part = coop_kinematics.load_robot("3tr"), coop_kinematics.load_robot("2r")
    first = {topic: messages[0][1] for topic, messages in topics.items()}
    for topic in ("/relative_pose", "/relative_twist", "/relative_velocity", "/relative_accel"):
        assert first[topic].header.frame_id == part.tip_frame, topic
    assert first["/relative_twist_part"].header.frame_id == tool.tip_frame
    assert first["/relative_velocity"].body_frame_id == tool.tip_frame
    assert first["/relative_velocity"].reference_frame_id == part.tip_frame
    layout = first["/relative_jacobian"].layout
    assert [(d.label, d.size, d.stride) for d in layout.dim] == [("rows", 6, 36),
                                                                 ("cols", 6, 6)]
    assert layout.data_offset == 0
    # logged when the live node would have published: the completing input's log time
    pairs, _ = mixed_expectation()
    logs = [log for log, _, _ in topics["/relative_twist"]]
    assert logs == sorted(logs)
    assert logs[0] == max(pairs[0][1], pairs[0][2]) + LATENCY


def test_summary_counts_rejections_unpaired_and_skew(mixed_analysis):
    out, _, stdout, _ = mixed_analysis
    summary = json.loads((out / "summary.json").read_text())
    pairs, rejected = mixed_expectation()
    assert summary["pairs"]["made"] == len(pairs)
    for role in ("tool", "part"):
        got = {r: n for r, n in summary["rejected"][role].items() if r != "total"}
        assert got == {reason: n for (r, reason), n in rejected.items() if r == role}, role
        assert summary["robots"][role]["messages"] == 120
    assert summary["robots"]["tool"]["zero_stamps"] == 1
    tool_span = summary["robots"]["tool"]["log_time"]
    assert tool_span["first_ns"] == T0 + LATENCY
    assert tool_span["last_ns"] == T0 + 119 * STEP + 2_000_000_000 + LATENCY
    skews = [abs(t - p) for _, t, p, _ in pairs]
    assert summary["skew"]["count"] == len(pairs)
    assert summary["skew"]["max_s"] == pytest.approx(max(skews) * 1e-9, abs=1e-15)
    assert summary["skew"]["min_s"] == pytest.approx(min(skews) * 1e-9, abs=1e-15)
    assert summary["skew"]["mean_s"] == pytest.approx(np.mean(skews) * 1e-9, rel=1e-12)
    accepted = {r: 120 - sum(n for (role, _), n in rejected.items() if role == r)
                for r in ("tool", "part")}
    for role in ("tool", "part"):
        assert summary["robots"][role]["accepted"] == accepted[role]
        # every accepted state is either in a pair or left unpaired
        assert summary["unpaired"][role] == accepted[role] - len(pairs)
    speeds = [float(np.linalg.norm(st.twist[:3])) for *_, st in pairs]
    best = int(np.argmax(speeds))
    assert summary["largest_relative_speed"]["linear_m_s"]["value"] == pytest.approx(
        speeds[best], rel=1e-9)
    assert summary["largest_relative_speed"]["linear_m_s"]["stamp_ns"] == pairs[best][0]
    sigmas = [float(np.linalg.svd(st.jacobian, compute_uv=False)[-1]) for *_, st in pairs]
    low = int(np.argmin(sigmas))
    assert summary["smallest_singular_value"]["value"] == pytest.approx(sigmas[low], rel=1e-9)
    assert summary["smallest_singular_value"]["stamp_ns"] == pairs[low][0]
    assert summary["skipped"] == [] and summary["recording"]["complete"] is True
    assert f"pairs made: {len(pairs)}" in stdout
    assert "non_finite 1" in stdout and "malformed 1" in stdout


def test_csv_has_one_row_per_pair_with_the_bags_numbers(mixed_analysis):
    out = mixed_analysis[0]
    with (out / "relative.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    pairs, _ = mixed_expectation()
    assert len(rows) == len(pairs)
    joints = [f"tool_{n}" for n in TOOL_NAMES] + [f"part_{n}" for n in PART_NAMES]
    for row, (stamp, t_stamp, p_stamp, st) in zip(rows, pairs, strict=True):
        assert int(row["stamp_ns"]) == stamp
        assert (int(row["tool_stamp_ns"]), int(row["part_stamp_ns"])) == (t_stamp, p_stamp)
        assert int(row["skew_ns"]) == abs(t_stamp - p_stamp)
        twist = [float(row[f"twist_{a}"]) for a in ("vx", "vy", "vz", "wx", "wy", "wz")]
        assert _close(twist, st.twist)
        position = [float(row[f"pose_{a}"]) for a in "xyz"]
        assert _close(position, st.pose[:3, 3])
        jacobian = [[float(row[f"jacobian_{r}_{j}"]) for j in joints]
                    for r in ("vx", "vy", "vz", "wx", "wy", "wz")]
        assert _close(jacobian, st.jacobian)
        assert float(row["speed_linear"]) == pytest.approx(np.linalg.norm(st.twist[:3]),
                                                           rel=1e-9)


def test_csv_numbers_read_back_within_a_few_ulp_of_the_bags_doubles(mixed_analysis):
    out = mixed_analysis[0]
    topics = _read_bag(out / "relative.mcap")
    with (out / "relative.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    for row, (_, accel, _) in zip(rows, topics["/relative_accel"], strict=True):
        got = np.array([float(row[f"accel_{a}"]) for a in ("ax", "ay", "az", "alpha_x",
                                                            "alpha_y", "alpha_z")])
        want = np.array(_vec(accel.accel))
        assert np.all(np.abs(got - want) <= 5e-16 * np.abs(want)), (got, want)


def test_plots_are_written_as_png(mixed_analysis):
    out = mixed_analysis[0]
    names = sorted(p.name for p in (out / "plots").iterdir())
    assert names == sorted(["relative_twist.png", "relative_speed.png",
                            "smallest_singular_value.png", "skew_histogram.png",
                            "rejected_inputs.png"])
    for name in names:
        data = (out / "plots" / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and len(data) > 10_000, name


@pytest.fixture(scope="module")
def good_analysis(bad_recordings, tmp_path_factory) -> tuple[Path, int, str, str]:
    """``analyze_bag good --out DIR`` once for the tests that read a whole analysis: (DIR,
    exit code, stdout, stderr; stdout is not a terminal)."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("good") / "out"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main([str(bad_recordings["good"]), "--out", str(out), "--no-plots"])
    return out, code, stdout.getvalue(), stderr.getvalue()


def test_relative_mcap_is_a_valid_indexed_rosbag2_file(good_analysis):
    """Read by the mcap library (independent of rosbags): CRCs, chunk indexes, statistics,
    the rosbag2 metadata record; and metadata.yaml names the file with the right counts."""
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    from ruamel.yaml import YAML

    out, code, _, _ = good_analysis
    assert code == 0
    path = out / "relative.mcap"
    with path.open("rb") as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert len(summary.chunk_indexes) == 2  # 1200 pairs, 1024 per chunk
        topics = {c.topic: (c.message_encoding, summary.schemas[c.schema_id].name,
                            summary.schemas[c.schema_id].encoding)
                  for c in summary.channels.values()}
        assert topics["/relative_velocity"] == ("cdr", "geometry_msgs/msg/VelocityStamped",
                                                "ros2msg")
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        assert set(summary.statistics.channel_message_counts.values()) == {1200}
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        assert len(times) == 7_200 and times == sorted(times)
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
    with path.open("rb") as stream:
        records = list(StreamReader(stream, validate_crcs=True).records)
    assert type(records[-1]).__name__ == "Footer"
    info = YAML(typ="safe").load((out / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["relative.mcap"]
    assert info["message_count"] == 7_200
    assert {t["topic_metadata"]["name"]: t["message_count"]
            for t in info["topics_with_message_count"]} == {
        f"/{name}": 1200 for name in ("relative_pose", "relative_twist", "relative_velocity",
                                      "relative_twist_part", "relative_accel",
                                      "relative_jacobian")}


def test_fast_serialization_gives_rosbags_bytes():
    pipeline = CooperationPipeline({"tool_robot": "3tr", "part_robot": "2r"})
    messages, _ = mixed_messages()
    roles = {"/tool/joint_states": 0, "/part/joint_states": 1}
    chunks = list(pipeline.run(batched(((roles[t], log, d) for t, log, d in messages), 4096)))
    chunk = next(c for c in chunks if len(c))
    templates = OutputTemplates("part frame", "tool", pipeline.n_joints)
    for i in (0, 1, len(chunk) - 1):
        reference = serialize_with_rosbags(templates, chunk, i)
        for topic, data in reference.items():
            assert templates.fill(topic, chunk)[i].tobytes() == data, (topic, i)


def _run(args: list[str], capsys) -> tuple[int, str, str]:
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _chunk_offsets(data: bytes) -> list[int]:
    pos, chunks = 8, []
    while pos < len(data):
        opcode = data[pos]
        (size,) = struct.unpack_from("<Q", data, pos + 1)
        if opcode == 0x06:
            chunks.append(pos)
        if opcode == 0x0F:
            break
        pos += 9 + size
    return chunks


@pytest.fixture(scope="module")
def bad_recordings(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("bad")
    # 1.2 s at 1 kHz: 1200 pairs, two chunks of relative.mcap (1024 pairs each)
    good = write_recording(base / "good", two_robot_stream(1.2, 1000.0, TOOL_NAMES,
                                                           PART_NAMES))
    # the damaged ones from a recording of several MCAP chunks (rosbags closes one per MiB):
    # messages made larger by 60 joints the models do not have (ignored)
    extra = tuple(f"spare_joint_{k}" for k in range(60))
    several = write_recording(base / "several", two_robot_stream(
        1.0, 1000.0, TOOL_NAMES + extra, PART_NAMES + extra))
    data = bytearray((several / "several.mcap").read_bytes())
    chunks = _chunk_offsets(bytes(data))
    assert len(chunks) >= 3
    store = typestore()
    string = bytes(store.serialize_cdr(store.types["std_msgs/msg/String"](data="x"),
                                       "std_msgs/msg/String"))
    paths = {"good": good, "several": several, "missing": base / "missing.mcap"}
    (base / "notes.mcap").write_text("not a recording\n" * 10)
    paths["not_a_recording"] = base / "notes.mcap"
    (base / "empty_dir").mkdir()
    paths["directory_without_metadata"] = base / "empty_dir"
    paths["wrong_type"] = write_recording(
        base / "wrong_type",
        [("/tool/joint_states", T0, string),
         ("/part/joint_states", T0, joint_state_cdr(T0, PART_NAMES, [0.0, 0.0]))],
        types={"/tool/joint_states": "std_msgs/msg/String"})
    paths["topic_missing"] = write_recording(
        base / "topic_missing", [("/tool/joint_states", T0, joint_state_cdr(T0, TOOL_NAMES,
                                                                            [0.0] * 4))])

    def one_robot():  # the part topic is declared but never carries a message
        yield "/tool/joint_states", T0, joint_state_cdr(T0, TOOL_NAMES, [0.0] * 4)

    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(base / "one_robot", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        tool = writer.add_connection("/tool/joint_states", "sensor_msgs/msg/JointState",
                                     typestore=store)
        writer.add_connection("/part/joint_states", "sensor_msgs/msg/JointState",
                              typestore=store)
        for _, log, payload in one_robot():
            writer.write(tool, log, payload)
    paths["one_robot"] = base / "one_robot"
    unreadable = bytearray(data)
    for offset in chunks:  # every chunk fails its CRC: nothing readable
        struct.pack_into("<I", unreadable, offset + 9 + 24, 0xDEADBEEF)
    (base / "unreadable.mcap").write_bytes(bytes(unreadable))
    paths["nothing_readable"] = base / "unreadable.mcap"
    damaged = bytearray(data)
    struct.pack_into("<I", damaged, chunks[1] + 9 + 24, 0xDEADBEEF)
    (base / "damaged.mcap").write_bytes(bytes(damaged))
    paths["damaged_chunk"] = base / "damaged.mcap"
    (base / "truncated.mcap").write_bytes(bytes(data[: int(len(data) * 0.6)]))
    paths["truncated"] = base / "truncated.mcap"
    return paths


@pytest.mark.parametrize(("case", "problem"), [
    ("missing", "no such file or directory"),
    ("not_a_recording", "not a recording"),
    ("directory_without_metadata", "not a recording (a directory without metadata.yaml)"),
    ("wrong_type", "'/tool/joint_states' carries std_msgs/msg/String, not "
                   "sensor_msgs/msg/JointState"),
    ("topic_missing", "topic '/part/joint_states' (part robot) is not in the recording"),
    ("one_robot", "only one robot recorded: no message on /part/joint_states"),
    ("nothing_readable", "no readable message on /tool/joint_states or /part/joint_states"),
])
def test_bad_recording_stops_with_one_line_exit_2_and_writes_nothing(
        bad_recordings, tmp_path, capsys, case, problem):
    out = tmp_path / "out"
    code, stdout, stderr = _run([str(bad_recordings[case]), "--out", str(out)], capsys)
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith(f"analyze_bag: error: {bad_recordings[case]}: "), lines[0]
    assert problem in lines[0]
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # no staging folder left either
    assert stdout == ""


@pytest.mark.parametrize(("case", "said"), [
    ("damaged_chunk", "(ValueError: chunk checksum mismatch); skipped"),
    ("truncated", "(truncated recording); analysed up to there"),
])
def test_damaged_recording_is_analysed_as_far_as_readable_exit_3(
        bad_recordings, tmp_path, capsys, case, said):
    out = tmp_path / "out"
    code, stdout, stderr = _run([str(bad_recordings[case]), "--out", str(out), "--no-plots"],
                                capsys)
    assert code == 3, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recording"]["complete"] is False
    assert any(said in line for line in summary["skipped"]), summary["skipped"]
    assert any(said in line for line in stderr.splitlines()), stderr
    assert all(line.startswith("analyze_bag: warning: ") for line in stderr.splitlines())
    assert 0 < summary["pairs"]["made"] < 1000
    assert (out / "relative.mcap").is_file() and (out / "relative.csv").is_file()
    with (out / "relative.csv").open() as stream:
        assert sum(1 for _ in stream) == summary["pairs"]["made"] + 1
    assert "PARTIAL" in stdout


def _library_messages(path: Path, lost: tuple[int, int] | None = None
                      ) -> list[tuple[int, int, bytes]]:
    """The robots' messages of an intact MCAP file as the mcap library's own per-message
    reader gives them (log-time order), without those logged in ``lost`` ([first, last])."""
    from mcap.reader import make_reader

    roles = {"/tool/joint_states": 0, "/part/joint_states": 1}
    with path.open("rb") as stream:
        return [(roles[c.topic], m.log_time, bytes(m.data))
                for _, c, m in make_reader(stream).iter_messages(log_time_order=True)
                if c.topic in roles and not (lost and lost[0] <= m.log_time <= lost[1])]


@pytest.mark.parametrize("case", ["good", "damaged_chunk", "truncated"])
def test_damaged_recordings_give_the_readable_messages_of_the_intact_file(bad_recordings,
                                                                         case):
    """What analyze_bag reads from a damaged file: every message of the intact file (read by
    the mcap library) except those of the chunk that fails its checksum, or after the
    last whole chunk of a truncated file; in order, with the notes that say so."""
    from mcap.reader import make_reader

    from coop_kinematics.analysis.recording import open_recording

    topics = ("/tool/joint_states", "/part/joint_states")
    intact = bad_recordings["several"] / "several.mcap"
    with intact.open("rb") as stream:
        chunks = sorted(make_reader(stream).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    path = {"good": intact, "damaged_chunk": bad_recordings["damaged_chunk"],
            "truncated": bad_recordings["truncated"]}[case]
    if case == "good":
        lost = None
    elif case == "damaged_chunk":
        lost = (chunks[1].message_start_time, chunks[1].message_end_time)
    else:  # the chunks that end past the cut are lost
        cut = path.stat().st_size
        first_lost = next(c for c in chunks if c.chunk_start_offset + c.chunk_length > cut)
        lost = (first_lost.message_start_time, 2**63)
    recording = open_recording(path, *topics)
    got = list(recording.messages())
    recording.close()
    expected = _library_messages(intact, lost)
    assert len(expected) > 300
    assert got == expected
    assert recording.read_counts == [sum(1 for r, _, _ in expected if r == role)
                                     for role in (0, 1)]
    assert bool(recording.problems) == (case != "good")


def test_single_mcap_and_db3_files_and_sqlite_bags_are_read(bad_recordings, tmp_path, capsys):
    good = bad_recordings["good"]
    sqlite = write_recording(tmp_path / "sqlite", two_robot_stream(0.25, 1000.0, TOOL_NAMES,
                                                                   PART_NAMES),
                             storage="sqlite3")
    results = {}
    for name, path in (("mcap_file", good / "good.mcap"), ("sqlite_dir", sqlite),
                       ("db3_file", next(sqlite.glob("*.db3")))):
        out = tmp_path / name
        code, _, stderr = _run([str(path), "--out", str(out), "--no-plots"], capsys)
        assert code == 0, stderr
        results[name] = json.loads((out / "summary.json").read_text())["pairs"]["made"]
    assert results == {"mcap_file": 1200, "sqlite_dir": 250, "db3_file": 250}


def test_ros1_bag_is_read_as_its_cdr_conversion(tmp_path, capsys):
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    types = store.types
    path = tmp_path / "robots.bag"
    with Writer1(path) as writer:
        connections = {r: writer.add_connection(f"/{r}/joint_states",
                                                "sensor_msgs/msg/JointState", typestore=store)
                       for r in ("tool", "part")}
        for k in range(50):
            for role, names in (("tool", TOOL_NAMES), ("part", PART_NAMES)):
                stamp = T0 + k * STEP + (PART_LAG if role == "part" else 0)
                names_, q, qd = _state(names, stamp)
                msg = types["sensor_msgs/msg/JointState"](
                    header=types["std_msgs/msg/Header"](
                        seq=k, stamp=types["builtin_interfaces/msg/Time"](
                            sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=""),
                    name=names_, position=np.array(q), velocity=np.array(qd),
                    effort=np.zeros(0))
                writer.write(connections[role], stamp + LATENCY,
                             bytes(store.serialize_ros1(msg, "sensor_msgs/msg/JointState")))
    out = tmp_path / "out"
    code, _, stderr = _run([str(path), "--out", str(out), "--acceleration-mode", "zero",
                            "--no-plots"], capsys)
    assert code == 0, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["pairs"]["made"] == 50
    assert summary["rejected"] == {"tool": {"total": 0}, "part": {"total": 0}}


def test_existing_output_is_refused_without_force_and_replaced_with_it(
        bad_recordings, good_analysis, tmp_path, capsys):
    import shutil

    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, _, stderr = _run([str(bad_recordings["good"]), "--out", str(out)], capsys)
    assert code == 2 and "exists already (give --force to replace it)" in stderr
    code, _, stderr = _run([str(bad_recordings["good"]), "--out", str(out), "--force"], capsys)
    assert code == 2 and "does not hold an analyze_bag output; not replacing it" in stderr
    assert (out / "keep.txt").read_text() == "mine"
    shutil.rmtree(out)
    shutil.copytree(good_analysis[0], out)  # an earlier analysis: replaced with --force
    first = (out / "summary.json").read_text()
    assert _run([str(bad_recordings["good"]), "--out", str(out), "--force", "--no-plots",
                 "--max-skew", "0.0001"], capsys)[0] == 0
    assert json.loads((out / "summary.json").read_text())["parameters"]["max_skew"] == 0.0001
    assert first != (out / "summary.json").read_text()


def test_several_recordings_go_to_their_own_subfolders(
        bad_recordings, mixed_recording, tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, stderr = _run([str(bad_recordings["good"]), str(mixed_recording),
                                 "--out", str(out), "--jobs", "1", "--no-plots", *OPTIONS],
                                capsys)
    assert code == 0, stderr
    assert sorted(p.name for p in out.iterdir()) == ["fleet", "good", "mixed"]
    made = {name: json.loads((out / name / "summary.json").read_text())["pairs"]["made"]
            for name in ("good", "mixed")}
    assert made == {"good": 1200, "mixed": len(mixed_expectation()[0])}
    assert stdout.count("pairs made:") == 2


@pytest.mark.stress
def test_many_recordings_are_analysed_in_parallel_processes(
        bad_recordings, mixed_recording, tmp_path, capsys):
    """The parallel run (one process per core) of many recordings, each to its subfolder
    with the numbers of its own analysis (make stress: long)."""
    import shutil

    copies = []
    for k in range(3):
        for source in (bad_recordings["good"], mixed_recording):
            copy = tmp_path / "in" / f"{source.name}_{k}"  # metadata.yaml names its file
            shutil.copytree(source, copy)
            copies.append(copy)
    out = tmp_path / "out"
    code, stdout, stderr = _run([*map(str, copies), "--out", str(out), "--jobs", "2",
                                 *OPTIONS], capsys)
    assert code == 0, stderr
    made = {c.name: json.loads((out / c.name / "summary.json").read_text())["pairs"]["made"]
            for c in copies}
    assert made == {c.name: 1200 if c.name.startswith("good") else len(mixed_expectation()[0])
                    for c in copies}
    assert stdout.count("pairs made:") == len(copies)


def test_no_progress_bar_when_stdout_is_not_a_terminal(good_analysis):
    _, code, stdout, stderr = good_analysis
    assert code == 0
    assert stderr == ""  # tqdm would draw on stderr ("\r", "%|")
    assert "\r" not in stdout


def test_no_plots_leaves_the_plots_out_and_says_so(good_analysis):
    out, code, stdout, _ = good_analysis  # run with --no-plots
    assert code == 0 and not (out / "plots").exists()
    assert json.loads((out / "summary.json").read_text())["outputs"]["plots"] == []
    assert "summary.json)" in stdout and "plots/" not in stdout


def test_one_bad_recording_among_several_is_its_row_and_the_rest_is_analysed(
        bad_recordings, tmp_path, capsys):
    """A fleet goes on past a bad recording (issue 22): its row says exit 2 and why, the
    command exits 3; a bad option still stops everything before anything is written."""
    out = tmp_path / "out"
    code, _, stderr = _run([str(bad_recordings["good"]), str(bad_recordings["wrong_type"]),
                            "--out", str(out), "--no-plots"], capsys)
    assert code == 3
    assert stderr.count("analyze_bag: error:") == 1 and "std_msgs/msg/String" in stderr
    assert sorted(p.name for p in out.iterdir()) == ["fleet", "good"]
    code, _, _ = _run([str(bad_recordings["good"]), str(bad_recordings["wrong_type"]),
                       "--out", str(tmp_path / "o2"), "--max-skew", "-1"], capsys)
    assert code == 2 and not (tmp_path / "o2").exists()


def test_options_are_the_cooperation_nodes_parameters_with_their_defaults():
    parser = build_parser()
    options = parser.parse_args(["x", "--out", "y"])
    for spec in pipeline_parameters():
        value = getattr(options, spec.name)
        assert (list(value) if isinstance(value, tuple) else value) == spec.default, spec.name
        assert f"--{spec.name.replace('_', '-')}" in parser.format_help()
    names = {spec.name for spec in pipeline_parameters()}
    assert {"max_skew", "pair_buffer", "stale_timeout", "acceleration_mode",
            "acceleration_cutoff_hz", "estimator_max_gap", "max_abs_joint_value",
            "tool_robot", "part_robot", "tool_base_pose", "part_base_pose",
            "tool_base_link", "tool_tip_link"} <= names


@pytest.mark.parametrize(("args", "said"), [
    (["--max-skew", "-1.0"], "analyze_bag: error: --max-skew: -1.0 is below the minimum 0.0"),
    (["--tool-robot", "nosuch"], "analyze_bag: error: --tool-robot: "),
    (["--part-base-pose", "0", "0", "0", "0", "0", "nan"], "--part-base-pose: "),
    (["--tool-base-link", "base"], "--tool-base-link/--tool-tip-link: only apply to a URDF"),
])
def test_bad_option_stops_with_one_line_exit_2(bad_recordings, tmp_path, capsys, args, said):
    code, _, stderr = _run([str(bad_recordings["good"]), "--out", str(tmp_path / "o"), *args],
                           capsys)
    assert code == 2
    assert len(stderr.strip().splitlines()) == 1 and said in stderr, stderr
    assert not (tmp_path / "o").exists()


def test_the_command_gives_the_outputs_of_the_analysis_in_this_process(
        mixed_recording, mixed_analysis, tmp_path):
    """`analyze_bag` as a user runs it, in a process of its own, gives the outputs of the
    fixture's analysis in this test process: same bytes, same pixels."""
    import subprocess
    import sys

    from PIL import Image

    out = tmp_path / "command"
    result = subprocess.run([sys.executable, "-m", "coop_kinematics.cli.analyze_bag",
                             str(mixed_recording), "--out", str(out), *OPTIONS],
                            capture_output=True, text=True, check=False, timeout=600)
    assert result.returncode == 0, result.stderr
    expected = mixed_analysis[0]
    for name in ("relative.csv", "relative.mcap", "metadata.yaml"):
        assert (out / name).read_bytes() == (expected / name).read_bytes(), name
    summaries = [json.loads((d / "summary.json").read_text()) for d in (out, expected)]
    for summary in summaries:
        summary.pop("analysis_seconds")
    assert summaries[0] == summaries[1]
    for name in summaries[0]["outputs"]["plots"]:
        got, want = (np.asarray(Image.open(d / name)) for d in (out, expected))
        assert got.shape == want.shape and (got == want).all(), name


@pytest.mark.parametrize("values", [
    {"tool_base_pose": TOOL_BASE, "part_base_pose": PART_BASE},
    {"pair_buffer": 2, "max_skew": 0.02, "stale_timeout": 0.05},
])
def test_the_pairs_do_not_depend_on_how_the_messages_are_batched(values):
    """Rows of states that wait across batches come from the pipeline's ring, the others
    from their batch: the same pairs, numbers and counts for batches of 1 message to all."""
    messages, _ = mixed_messages()
    roles = {"/tool/joint_states": 0, "/part/joint_states": 1}
    records = [(roles[t], log, d) for t, log, d in messages]
    results = []
    for size in (4096, 1, 2, 7, 64):
        pipeline = CooperationPipeline({"tool_robot": "3tr", "part_robot": "2r", **values},
                                       batch_size=max(size, 64))
        chunks = [c for c in pipeline.run(batched(records, size)) if len(c)]
        fields = {name: np.concatenate([getattr(c, name) for c in chunks])
                  for name in ("stamp_ns", "tool_stamp_ns", "part_stamp_ns", "log_ns",
                               "pose", "twist", "twist_part", "accel", "jacobian")}
        counts = pipeline.counts()
        results.append((fields, counts, list(pipeline.stale_events_log_ns)))
    reference = results[0]
    assert len(reference[0]["stamp_ns"]) > 50
    for fields, counts, stale in results[1:]:
        assert counts == reference[1] and stale == reference[2]
        for name, array in fields.items():
            assert array.tobytes() == reference[0][name].tobytes(), name


def test_a_dependency_of_a_wrong_version_stops_with_one_line_exit_2(bad_recordings, tmp_path):
    """rosbags 0.10.11 found first on the path (the case that hung before): the command
    a user types stops at once, one line naming the version and the range, nothing
    written."""
    import subprocess
    import sys

    fake = tmp_path / "site" / "rosbags-0.10.11.dist-info"
    fake.mkdir(parents=True)
    (fake / "METADATA").write_text("Metadata-Version: 2.1\nName: rosbags\nVersion: 0.10.11\n")
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "coop_kinematics.cli.analyze_bag",
                             str(bad_recordings["good"]), "--out", str(out)],
                            capture_output=True, text=True, check=False, timeout=120,
                            env={**__import__("os").environ,
                                 "PYTHONPATH": str(tmp_path / "site")})
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("analyze_bag: error: rosbags 0.10.11 is installed, but "
                               "coop_kinematics needs rosbags"), lines[0]
    assert ">=0.11.9" in lines[0] and "<0.12" in lines[0], lines[0]
    assert result.stdout == "" and not out.exists()


def test_a_failure_inside_the_analysis_is_one_line_exit_2(bad_recordings, tmp_path, capsys,
                                                          monkeypatch):
    """Whatever fails while analysing (here the MCAP writer) ends the command with one
    line naming the recording and the error, exit 2, and leaves nothing behind."""
    from coop_kinematics.analysis import bag_writer

    def broken(*args, **kwargs):
        raise OSError("disk full\nsecond line")

    monkeypatch.setattr(bag_writer.RelativeBagWriter, "commit", broken)
    out = tmp_path / "out"
    code, stdout, stderr = _run([str(bad_recordings["good"]), "--out", str(out),
                                 "--no-plots"], capsys)
    assert code == 2
    assert stderr.splitlines() == [f"analyze_bag: error: {bad_recordings['good']}: analysis "
                                   "failed (OSError: disk full)"]
    assert stdout == "" and list(tmp_path.iterdir()) == []
