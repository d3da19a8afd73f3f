"""Tests of mm_bringup.bag: rosbag2/MCAP bags that rosbags, mcap and mcap_ros2 open.

Pure: no rclpy. Messages are serialized with rosbags' CDR serializer, which produces the exact
CDR length (rclpy's serialize_message pads its buffer, docs/design.md §7).
"""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from mm_bringup import bag
from mm_bringup.bag import (
    BagDamagedError,
    BagError,
    BagExistsError,
    BagUsageError,
    BagWriter,
    DurabilityPolicy,
    MessageDefinitionError,
    QosProfile,
    bag_info,
    message_definition,
    parse_offered_qos,
    read_messages,
    recover,
    type_description_hash,
)
from mm_bringup.analysis.columns import read_topics
from mm_description import topics
from mm_description.errors import MmError

SEPARATOR = "=" * 80


def _venv_prefix() -> Path:
    """The install prefix holding the ROS message packages (the venv)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and (Path(prefix) / "share" / "std_msgs" / "msg" / "Header.msg").is_file():
            return Path(prefix)
    return Path(sys.prefix)


PREFIX = _venv_prefix()


@pytest.fixture(autouse=True)
def _ament_prefix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))


@pytest.fixture(scope="module")
def store() -> Typestore:
    return get_typestore(Stores.ROS2_JAZZY)


def _sections(text: str) -> list[tuple[str, str]]:
    """(name, body) of every section of a ros2msg definition; the first is named ''."""
    chunks = text.split("\n" + SEPARATOR + "\n")
    out = [("", chunks[0])]
    for chunk in chunks[1:]:
        head, _, body = chunk.partition("\n")
        assert head.startswith("MSG: ")
        out.append((head[len("MSG: "):], body))
    return out


# ------------------------------------------------------------------------ message definitions


def test_odometry_definition_holds_every_dependency_once_with_its_file_text() -> None:
    text = message_definition("nav_msgs/msg/Odometry")
    sections = _sections(text)
    share = PREFIX / "share"
    assert sections[0][1] == (share / "nav_msgs/msg/Odometry.msg").read_text()
    names = [name for name, _ in sections[1:]]
    assert sorted(names) == sorted(
        [
            "builtin_interfaces/Time",
            "geometry_msgs/Point",
            "geometry_msgs/Pose",
            "geometry_msgs/PoseWithCovariance",
            "geometry_msgs/Quaternion",
            "geometry_msgs/Twist",
            "geometry_msgs/TwistWithCovariance",
            "geometry_msgs/Vector3",
            "std_msgs/Header",
        ]
    )
    for name, body in sections[1:]:
        package, type_name = name.split("/")
        # Each body is the file text; the last one has no trailing separator newline.
        assert body == (share / package / "msg" / f"{type_name}.msg").read_text()
    # rosbag2's order: sorted dependencies, depth first.
    assert names[:2] == ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose"]
    assert names[-2:] == ["std_msgs/Header", "builtin_interfaces/Time"]


@pytest.mark.parametrize("type_name", sorted({t.type for t in topics.ALL}))
def test_definition_of_every_contract_type_reproduces_the_ros_type_hash(type_name: str) -> None:
    """rosbags parses our text; the RIHS01 hash computed from it equals the one rosidl installed."""
    types = get_types_from_msg(message_definition(type_name), type_name)
    parsed = get_typestore(Stores.EMPTY)
    parsed.register(types)
    assert type_description_hash(type_name).startswith("RIHS01_")
    assert parsed.hash_rihs01(type_name) == type_description_hash(type_name)


def test_definition_parses_bounded_arrays_constants_defaults_and_bare_names(tmp_path: Path) -> None:
    msg = tmp_path / "share" / "testpkg" / "msg"
    msg.mkdir(parents=True)
    other = tmp_path / "share" / "other_pkg" / "msg"
    other.mkdir(parents=True)
    (msg / "A.msg").write_text(
        "# comment that names Fake/Type and a line\n"
        "uint8 FOO=1\n"
        "string BAR='x # not a comment'\n"
        "string<=10 bounded\n"
        "string<=5[<=3] bounded_array\n"
        "wstring w\n"
        "  B[] bs\n"
        "B[<=2] bounded_bs\n"
        "testpkg/C[3] cs\n"
        "other_pkg/D d  # trailing comment\n"
        "float64 x 1.5\n"
        "int32[] ints [1, 2]\n"
        "Header h\n"
    )
    (msg / "B.msg").write_text("C c\nbool flag true\n")
    (msg / "C.msg").write_text("float32 value\n")
    (other / "D.msg").write_text("testpkg/C c\n")
    text = message_definition("testpkg/msg/A", prefixes=[tmp_path, PREFIX])
    names = [name for name, _ in _sections(text)[1:]]
    assert names == [
        "other_pkg/D",
        "testpkg/C",
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "testpkg/B",
    ]
    assert _sections(text)[0][1] == (msg / "A.msg").read_text()
    # rosbags accepts the result as one self-contained definition.
    assert "testpkg/msg/A" in get_types_from_msg(text, "testpkg/msg/A")


def test_missing_definition_raises_a_lookup_error_naming_the_type(tmp_path: Path) -> None:
    with pytest.raises(MessageDefinitionError, match="nope_msgs/msg/Thing") as info:
        message_definition("nope_msgs/msg/Thing", prefixes=[tmp_path])
    assert isinstance(info.value, LookupError)
    assert isinstance(info.value, MmError)
    with pytest.raises(MessageDefinitionError):
        message_definition("not a type")
    assert type_description_hash("nope_msgs/msg/Thing") == ""


# ----------------------------------------------------------------------------------- writing


def _joint_state(store: Typestore, k: int) -> object:
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    return JointState(
        header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id=""),
        name=list(topics.ARM_JOINTS),
        position=np.array([0.1 * k, -0.2 * k, 0.3 + k], dtype=np.float64),
        velocity=np.array([1.0, 2.0, 3.0 * k], dtype=np.float64),
        effort=np.array([], dtype=np.float64),
    )


def _odometry(store: Typestore, k: int) -> object:
    t = store.types
    cov = np.arange(36, dtype=np.float64) * k
    return t["nav_msgs/msg/Odometry"](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=k, nanosec=7), frame_id="odom"),
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=1.0 * k, y=2.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=cov,
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](
                linear=t["geometry_msgs/msg/Vector3"](x=0.5, y=0.0, z=0.0),
                angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.25 * k),
            ),
            covariance=cov[::-1].copy(),
        ),
    )


def _clock(store: Typestore, ns: int) -> object:
    t = store.types
    return t["rosgraph_msgs/msg/Clock"](clock=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9))


def _ser(store: Typestore, msg: object, type_name: str) -> bytes:
    return bytes(store.serialize_cdr(msg, type_name))


Sent = list[tuple[str, str, int, bytes]]


def _write_run(store: Typestore, path: Path, *, steps: int = 50, **options: object) -> Sent:
    """A small synthetic run: /clock, /joint_states, /odom each step plus one /robot_description."""
    sent: Sent = []
    with BagWriter(path, **options) as writer:  # type: ignore[arg-type]
        for topic in (topics.CLOCK, topics.JOINT_STATES, topics.ODOM, topics.ROBOT_DESCRIPTION):
            writer.add_topic(topic.name, topic.type, offered_qos_profiles=[QosProfile.from_topic(topic)])
        urdf = _ser(store, store.types["std_msgs/msg/String"](data="<robot name='mm'/>"), "std_msgs/msg/String")
        writer.write(topics.ROBOT_DESCRIPTION.name, topics.ROBOT_DESCRIPTION.type, urdf, 0)
        sent.append((topics.ROBOT_DESCRIPTION.name, topics.ROBOT_DESCRIPTION.type, 0, urdf))
        for k in range(1, steps + 1):
            t_ns = k * 10_000_000  # 10 ms steps of sim time
            for topic, msg in (
                (topics.CLOCK, _clock(store, t_ns)),
                (topics.JOINT_STATES, _joint_state(store, k)),
                (topics.ODOM, _odometry(store, k)),
            ):
                data = _ser(store, msg, topic.type)
                writer.write(topic.name, topic.type, data, t_ns)
                sent.append((topic.name, topic.type, t_ns, data))
        assert writer.counts == {
            topics.CLOCK.name: steps,
            topics.JOINT_STATES.name: steps,
            topics.ODOM.name: steps,
            topics.ROBOT_DESCRIPTION.name: 1,
        }
    return sent


def test_written_bag_opens_with_rosbags_anyreader_and_deserializes(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "run"
    sent = _write_run(store, path)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            topics.CLOCK.name: topics.CLOCK.type,
            topics.JOINT_STATES.name: topics.JOINT_STATES.type,
            topics.ODOM.name: topics.ODOM.type,
            topics.ROBOT_DESCRIPTION.name: topics.ROBOT_DESCRIPTION.type,
        }
        got = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()]
        assert sorted(got) == sorted(sent)
        for connection, _, raw in reader.messages(connections=[c for c in reader.connections if c.topic == "/odom"]):
            odom = reader.deserialize(raw, connection.msgtype)
            assert odom.child_frame_id == "base_link"
            assert odom.pose.pose.position.x == float(odom.header.stamp.sec)
        durability = {
            c.topic: c.ext.offered_qos_profiles[0].durability.name for c in reader.connections  # type: ignore[union-attr]
        }
        assert durability[topics.ROBOT_DESCRIPTION.name] == "TRANSIENT_LOCAL"
        assert durability[topics.ODOM.name] == topics.ODOM.durability.name  # the contract's QoS
        assert {c.topic: c.digest for c in reader.connections}[topics.ODOM.name] == type_description_hash(
            topics.ODOM.type
        )


def test_written_bag_opens_with_mcap_reader_and_mcap_ros2_decoder(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "run"
    sent = _write_run(store, path)
    mcap_file = path / "run_0.mcap"
    with mcap_file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        assert "mm_bringup" in header.library
        summary = reader.get_summary()
        assert summary is not None
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            t.type: "ros2msg" for t in (topics.CLOCK, topics.JOINT_STATES, topics.ODOM, topics.ROBOT_DESCRIPTION)
        }
        for schema in summary.schemas.values():
            assert schema.data.decode() == message_definition(schema.name)
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert parse_offered_qos(channel.metadata["offered_qos_profiles"])[0].depth >= 1
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert summary.statistics is not None
        assert summary.statistics.message_count == len(sent)
        metadata = list(reader.iter_metadata())
        assert [m.name for m in metadata] == ["rosbag2"]
        assert metadata[0].metadata["ROS_DISTRO"] == "jazzy"
        inner = yaml.safe_load(metadata[0].metadata["serialized_metadata"])
        assert inner["message_count"] == len(sent)
        decoded = [
            (channel.topic, message.log_time, ros_msg)
            for _, channel, message, ros_msg in reader.iter_decoded_messages(topics=["/joint_states"])
        ]
    assert len(decoded) == 50
    for k, (topic, log_time, ros_msg) in enumerate(decoded, start=1):
        assert topic == "/joint_states"
        assert log_time == k * 10_000_000
        assert list(ros_msg.name) == list(topics.ARM_JOINTS)
        assert list(ros_msg.position) == pytest.approx([0.1 * k, -0.2 * k, 0.3 + k])


def test_metadata_yaml_is_rosbag2_version_8_with_matching_counts(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "run"
    sent = _write_run(store, path, steps=20)
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 8
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == len(sent) == 61
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["duration"]["nanoseconds"] == 20 * 10_000_000
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {"/clock": 20, "/joint_states": 20, "/odom": 20, "/robot_description": 1}
    for entry in info["topics_with_message_count"]:
        meta = entry["topic_metadata"]
        assert meta["serialization_format"] == "cdr"
        assert isinstance(meta["offered_qos_profiles"], str)
        assert meta["type_description_hash"] == type_description_hash(meta["type"])
    assert info["files"] == [
        {
            "path": "run_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 0},
            "duration": {"nanoseconds": 200_000_000},
            "message_count": 61,
        }
    ]
    summary = bag_info(path)
    assert summary.counts == counts
    assert summary.types["/odom"] == "nav_msgs/msg/Odometry"
    assert (summary.start_ns, summary.duration_ns, summary.end_ns) == (0, 200_000_000, 200_000_000)
    assert summary.message_count == 61


def test_read_messages_yields_exact_bytes_in_log_time_order(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "shuffled"
    type_name = topics.CLOCK.type
    times = [50, 10, 40, 20, 30, 0]
    with BagWriter(path, chunk_size=64) as writer:  # several chunks, out of order
        for t_ns in times:
            writer.write("/clock", type_name, _ser(store, _clock(store, t_ns), type_name), t_ns)
        string = store.types["std_msgs/msg/String"](data="x")
        writer.write("/other", "std_msgs/msg/String", _ser(store, string, "std_msgs/msg/String"), 25)
    got = list(read_messages(path))
    assert [m.log_time_ns for m in got] == [0, 10, 20, 25, 30, 40, 50]
    clocks = list(read_messages(path, topics=["/clock"]))
    assert [m.log_time_ns for m in clocks] == sorted(times)
    for message in clocks:
        assert message.type == type_name
        assert message.data == _ser(store, _clock(store, message.log_time_ns), type_name)
        decoded = store.deserialize_cdr(message.data, type_name)
        assert decoded.clock.nanosec == message.log_time_ns  # type: ignore[attr-defined]


def _assert_read_topics_equals_read_messages(path: Path, wanted: list[str] | None = None) -> None:
    """read_topics holds, per topic, exactly the messages read_messages yields: bytes, types, order."""
    per_topic: dict[str, list[tuple[str, int, bytes]]] = {}
    for m in read_messages(path, topics=wanted):
        per_topic.setdefault(m.topic, []).append((m.type, m.log_time_ns, m.data))
    got = read_topics(path, topics=wanted)
    assert {name for name, t in got.items() if len(t)} == set(per_topic)
    for name, messages in per_topic.items():
        t = got[name]
        assert t.topic == name and len(t) == len(messages)
        assert [(t.type, int(t.log_time_ns[i]), t.data(i)) for i in range(len(t))] == messages
        assert int(t.sizes.sum()) == len(t.buffer) and list(t.offsets[1:]) == list(np.cumsum(t.sizes)[:-1])


def test_read_topics_holds_what_read_messages_yields_in_one_pass(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "run"
    _write_run(store, path, steps=120, chunk_size=2048)
    _assert_read_topics_equals_read_messages(path)
    _assert_read_topics_equals_read_messages(path, ["/odom", "/clock"])
    only = read_topics(path, topics=["/odom", "/not_in_the_bag"])
    assert list(only) == ["/odom"] and len(only["/odom"]) == 120


def test_read_topics_orders_by_log_time_then_by_place_in_the_file(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "shuffled"
    type_name = topics.CLOCK.type
    times = [50, 10, 40, 20, 30, 0, 20, 20]  # out of order across chunks, and ties
    with BagWriter(path, chunk_size=64) as writer:
        for i, t_ns in enumerate(times):
            writer.write("/clock", type_name, _ser(store, _clock(store, 1000 * i + t_ns), type_name), t_ns)
    clock = read_topics(path)["/clock"]
    assert list(clock.log_time_ns) == sorted(times)
    stamps = [store.deserialize_cdr(clock.data(i), type_name).clock.nanosec for i in range(len(clock))]
    assert stamps == [5000, 1010, 3020, 6020, 7020, 4030, 2040, 50]
    _assert_read_topics_equals_read_messages(path)


def test_read_topics_reads_chunks_written_without_message_indexes(
    store: Typestore, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mcap.writer import IndexType
    from mcap.writer import Writer as McapWriter

    def writer_without_message_indexes(*args: object, **kwargs: object) -> McapWriter:
        return McapWriter(*args, index_types=IndexType.ALL & ~IndexType.MESSAGE, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(bag.writer, "McapWriter", writer_without_message_indexes)
    path = tmp_path / "unindexed"
    _write_run(store, path, steps=40, chunk_size=1024)
    with open(path / "unindexed_0.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and summary.chunk_indexes
    assert not any(c.message_index_offsets for c in summary.chunk_indexes)
    _assert_read_topics_equals_read_messages(path)
    _assert_read_topics_equals_read_messages(path, ["/joint_states"])


def test_read_topics_refuses_a_bag_that_was_not_finalized(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "killed"
    _write_run(store, path, steps=40, chunk_size=1024)
    mcap_file = path / "killed_0.mcap"
    mcap_file.write_bytes(mcap_file.read_bytes()[: mcap_file.stat().st_size // 2])
    with pytest.raises(BagDamagedError):
        read_topics(path)


def test_chunks_close_by_size_and_by_wall_time(store: Typestore, tmp_path: Path) -> None:
    now = [0.0]
    data = _ser(store, _clock(store, 1), topics.CLOCK.type)
    path = tmp_path / "timed"
    writer = BagWriter(path, chunk_size=10**9, flush_period=1.0, clock=lambda: now[0])
    for k in range(10):
        writer.write("/clock", topics.CLOCK.type, data, k)
    assert (writer.message_count, writer.flushed_message_count) == (10, 0)
    # Nothing flushed yet: a copy of the file made now recovers no message.
    snapshot = tmp_path / "snapshot"
    snapshot.mkdir()
    shutil.copy(writer.mcap_path, snapshot / "snapshot_0.mcap")
    assert recover(snapshot).message_count == 0
    now[0] = 1.5  # more than flush_period later: the next write closes the chunk
    writer.write("/clock", topics.CLOCK.type, data, 10)
    assert writer.flushed_message_count == 11
    shutil.rmtree(snapshot)
    snapshot.mkdir()
    shutil.copy(writer.mcap_path, snapshot / "snapshot_0.mcap")
    report = recover(snapshot)
    assert report.message_count == 11
    assert not report.was_complete
    # A periodic maybe_flush() closes an idle chunk too.
    writer.write("/clock", topics.CLOCK.type, data, 11)
    assert not writer.maybe_flush()
    now[0] = 3.0
    assert writer.maybe_flush()
    writer.close()
    with (path / "timed_0.mcap").open("rb") as stream:
        assert len(make_reader(stream).get_summary().chunk_indexes) == 2  # type: ignore[union-attr]
    small = tmp_path / "small"
    _write_run(store, small, steps=40, chunk_size=2048)
    with (small / "small_0.mcap").open("rb") as stream:
        assert len(make_reader(stream).get_summary().chunk_indexes) > 5  # type: ignore[union-attr]


def test_writer_rejects_bad_input_and_existing_bags(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "bag"
    data = _ser(store, _clock(store, 1), topics.CLOCK.type)
    with BagWriter(path) as writer:
        writer.write("/clock", topics.CLOCK.type, data, 1)
        with pytest.raises(BagUsageError, match="registered with type"):
            writer.write("/clock", "std_msgs/msg/String", data, 2)
        with pytest.raises(BagUsageError, match="log_time_ns"):
            writer.write("/clock", topics.CLOCK.type, data, -1)
        with pytest.raises(BagUsageError, match="bytes"):
            writer.write("/clock", topics.CLOCK.type, "text", 3)  # type: ignore[arg-type]
        with pytest.raises(BagUsageError, match="absolute"):
            writer.add_topic("clock", topics.CLOCK.type)
        with pytest.raises(MessageDefinitionError):
            writer.add_topic("/x", "nope_msgs/msg/Thing")
        assert writer.counts == {"/clock": 1}
    with pytest.raises(BagUsageError, match="closed"):
        writer.write("/clock", topics.CLOCK.type, data, 4)
    writer.close()  # idempotent
    with pytest.raises(BagExistsError) as info:
        BagWriter(path)
    assert isinstance(info.value, FileExistsError) and isinstance(info.value, MmError)
    with pytest.raises(BagUsageError, match="chunk_size"):
        BagWriter(tmp_path / "other", chunk_size=0)
    with BagWriter(path, overwrite=True) as writer:
        pass
    assert bag_info(path).message_count == 0
    assert list(read_messages(path)) == []


def test_an_empty_bag_opens_with_anyreader(tmp_path: Path) -> None:
    path = tmp_path / "empty"
    with BagWriter(path) as writer:
        writer.add_topic("/clock", topics.CLOCK.type)
    with AnyReader([path]) as reader:
        assert [c.topic for c in reader.connections] == ["/clock"]
        assert list(reader.messages()) == []


# --------------------------------------------------------------------------------- splitting


def _file_messages(mcap_file: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, data) of every message of one MCAP file, read alone through its own summary."""
    with mcap_file.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        # Every file holds every channel and schema: it opens without the files before it.
        assert {c.topic for c in summary.channels.values()} == {
            topics.CLOCK.name, topics.JOINT_STATES.name, topics.ODOM.name, topics.ROBOT_DESCRIPTION.name}
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
        return [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]


def test_a_bag_splits_by_duration_of_log_time_into_files_that_open_alone(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "split"
    # 10 ms steps for 1 s, files of at most 0.25 s after their first message (rosbag2's max_bagfile_duration).
    sent = _write_run(store, path, steps=100, chunk_size=4096, max_bagfile_duration=0.25)
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    names = [f"split_{k}.mcap" for k in range(4)]
    assert info["relative_file_paths"] == names == [f["path"] for f in info["files"]]
    assert info["message_count"] == len(sent) == sum(f["message_count"] for f in info["files"])
    per_file = [_file_messages(path / name) for name in names]
    assert [len(m) for m in per_file] == [f["message_count"] for f in info["files"]]
    for messages, entry in zip(per_file, info["files"]):
        first, last = messages[0][1], messages[-1][1]
        assert last - first <= 250_000_000
        assert entry["starting_time"]["nanoseconds_since_epoch"] == first
        assert entry["duration"]["nanoseconds"] == last - first
    # The files cover the run in order, each message exactly once.
    assert [m for messages in per_file for m in messages] == [(topic, t, data) for topic, _, t, data in sent]
    assert bag_info(path).files == tuple(path / n for n in names)
    assert [(m.topic, m.type, m.log_time_ns, m.data) for m in read_messages(path)] == sent
    _assert_read_topics_equals_read_messages(path)
    with AnyReader([path]) as reader:
        assert sorted((c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()) == sorted(sent)


def test_a_bag_splits_by_size_once_a_file_reaches_it(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "sized"
    limit = 64 * 1024
    sent = _write_run(store, path, steps=300, chunk_size=8192, max_bagfile_size=limit, compression="none")
    files = bag_info(path).files
    assert len(files) >= 3
    for mcap_file in files[:-1]:
        # Its data reaches the limit, and passes it by at most the chunk then open (rosbag2 splits so
        # too); the rosbag2 metadata record and the summary follow.
        with mcap_file.open("rb") as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None
        (metadata_index,) = summary.metadata_indexes
        assert limit <= metadata_index.offset <= limit + 8192 + 1024
    assert [(m.topic, m.type, m.log_time_ns, m.data) for m in read_messages(path)] == sent


def test_read_messages_orders_a_split_bag_by_log_time_across_its_files(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "unordered"
    data = _ser(store, _clock(store, 1), topics.CLOCK.type)
    times = [0, 900_000_000, 2_000_000_000, 500_000_000, 2_000_000_000, 100_000_000]  # a sim reset at the 4th
    with BagWriter(path, max_bagfile_duration=1.0) as writer:
        for t_ns in times:
            writer.write("/clock", topics.CLOCK.type, data, t_ns)
    assert len(bag_info(path).files) == 3  # [0, 0.9], [2.0, 0.5] (the file now starts at 0.5), [2.0, 0.1]
    got = [m.log_time_ns for m in read_messages(path)]
    assert got == sorted(times)
    assert list(read_topics(path)["/clock"].log_time_ns) == got


def test_a_split_that_cannot_start_the_next_file_closes_the_bag_with_the_files_done(
    store: Typestore, tmp_path: Path
) -> None:
    path = tmp_path / "blocked"
    data = _ser(store, _clock(store, 1), topics.CLOCK.type)
    writer = BagWriter(path, max_bagfile_duration=0.5)
    for k in range(5):
        writer.write("/clock", topics.CLOCK.type, data, k * 100_000_000)
    (path / "blocked_1.mcap").write_bytes(b"")  # the next file's name is taken: it cannot be created
    with pytest.raises(BagError, match="blocked_1.mcap"):
        writer.write("/clock", topics.CLOCK.type, data, 1_000_000_000)
    assert writer.closed
    writer.close()  # idempotent, no error
    with pytest.raises(BagUsageError, match="closed"):
        writer.write("/clock", topics.CLOCK.type, data, 1_100_000_000)
    assert bag_info(path).files == (path / "blocked_0.mcap",)
    assert [m.log_time_ns for m in read_messages(path)] == [k * 100_000_000 for k in range(5)]


def test_recover_leaves_out_files_after_a_gap_and_says_so(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "gap"
    sent = _write_run(store, path, steps=100, chunk_size=4096, max_bagfile_duration=0.25)
    files = bag_info(path).files
    (path / "metadata.yaml").unlink()
    files[1].unlink()
    report = recover(path)
    assert report.files == (files[0],)
    assert report.message_count == len(_file_messages(files[0])) < len(sent)
    assert report.stop_reason is not None and "gap_2.mcap follows a gap" in report.stop_reason
    assert not report.was_complete


def test_splitting_options_are_checked(tmp_path: Path) -> None:
    with pytest.raises(BagUsageError, match="max_bagfile_size"):
        BagWriter(tmp_path / "a", max_bagfile_size=-1)
    with pytest.raises(BagUsageError, match="max_bagfile_duration"):
        BagWriter(tmp_path / "b", max_bagfile_duration=float("nan"))
    with pytest.raises(BagUsageError, match="max_bagfile_duration"):
        BagWriter(tmp_path / "c", max_bagfile_duration=-1.0)


# ---------------------------------------------------------------------------------- recovery


def _complete_chunk_messages(mcap_file: Path, cut: int) -> int:
    """Messages in the chunks of `mcap_file` that end at or before byte `cut` (an independent count)."""
    total = 0
    with mcap_file.open("rb") as stream:
        for record in StreamReader(stream, emit_chunks=True).records:
            if isinstance(record, Chunk) and stream.tell() <= cut:
                total += sum(isinstance(r, Message) for r in breakup_chunk(record))
    return total


def _iter_truncations(length: int) -> Iterator[int]:
    yield length // 2
    yield length * 3 // 4


def test_recover_rebuilds_a_truncated_bag_from_every_complete_chunk(store: Typestore, tmp_path: Path) -> None:
    original = tmp_path / "original"
    sent = _write_run(store, original, steps=200, chunk_size=4096)
    mcap_file = original / "original_0.mcap"
    length = mcap_file.stat().st_size
    for cut in _iter_truncations(length):
        damaged = tmp_path / f"killed_{cut}"
        damaged.mkdir()
        target = damaged / f"killed_{cut}_0.mcap"
        target.write_bytes(mcap_file.read_bytes()[:cut])  # no footer, no summary, no metadata.yaml
        with pytest.raises(BagDamagedError):
            bag_info(damaged)
        expected = _complete_chunk_messages(mcap_file, cut)
        assert 0 < expected < len(sent)
        report = recover(damaged)
        assert report.message_count == expected
        assert not report.was_complete
        assert 0 < report.bytes_discarded < length
        assert sum(report.counts.values()) == expected
        assert not (damaged / ".recovering").exists()
        # The recovered bag is the exact prefix of what was written, and rosbags opens it.
        with AnyReader([damaged]) as reader:
            got = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()]
            for connection, _, raw in reader.messages():
                reader.deserialize(raw, connection.msgtype)
        assert sorted(got) == sorted(sent[:expected])
        assert bag_info(damaged).counts == {k: v for k, v in report.counts.items()}
        assert bag_info(damaged).message_count == expected


def test_recover_keeps_a_complete_bag_intact(store: Typestore, tmp_path: Path) -> None:
    path = tmp_path / "whole"
    sent = _write_run(store, path, steps=30, chunk_size=4096)
    (path / "metadata.yaml").unlink()
    original = (path / "whole_0.mcap").read_bytes()
    report = recover(path, keep_original=True)
    assert report.was_complete and report.bytes_discarded == 0 and report.stop_reason is None
    assert report.message_count == len(sent)
    assert (path / "whole_0.mcap").read_bytes() == original  # a finalized file is kept as it is
    assert not (path / "whole_0.mcap.damaged").exists()
    got = [(m.topic, m.type, m.log_time_ns, m.data) for m in read_messages(path)]
    assert sorted(got) == sorted(sent)
    assert [m[2] for m in got] == sorted(m[2] for m in sent)
    qos = parse_offered_qos(bag_info(path).topics["/robot_description"].offered_qos_profiles)
    assert qos[0].durability is DurabilityPolicy.TRANSIENT_LOCAL


def test_recover_keeps_the_finished_files_of_a_split_bag_and_rebuilds_its_last(store: Typestore,
                                                                                 tmp_path: Path) -> None:
    original = tmp_path / "original"
    sent = _write_run(store, original, steps=100, chunk_size=4096, max_bagfile_duration=0.25)
    damaged = tmp_path / "killed"
    damaged.mkdir()
    files = bag_info(original).files
    for k, source in enumerate(files):
        target = damaged / f"killed_{k}.mcap"
        if k == len(files) - 1:  # the writer died while writing its last file
            with source.open("rb") as stream:
                summary = make_reader(stream).get_summary()
            assert summary is not None
            cut = summary.metadata_indexes[0].offset * 2 // 3  # inside its chunks
            target.write_bytes(source.read_bytes()[:cut])
            lost = len(_file_messages(source)) - _complete_chunk_messages(source, cut)
        else:
            shutil.copy(source, target)
    (damaged / f"killed_{len(files)}.mcap").write_bytes(b"")  # ... or as it started the next one
    report = recover(damaged)
    assert 0 < lost < len(_file_messages(files[-1]))
    assert report.message_count == len(sent) - lost
    assert not report.was_complete and report.bytes_discarded > 0
    assert report.files == tuple(damaged / f"killed_{k}.mcap" for k in range(len(files)))
    assert not (damaged / f"killed_{len(files)}.mcap").exists()
    assert (damaged / f"killed_{len(files)}.mcap.damaged").is_file()  # set aside, never deleted
    for k in range(len(files) - 1):  # the finalized files are kept as they are
        assert (damaged / f"killed_{k}.mcap").read_bytes() == files[k].read_bytes()
    got = [(m.topic, m.type, m.log_time_ns, m.data) for m in read_messages(damaged)]
    assert got == sent[: len(sent) - lost]
    assert bag_info(damaged).counts == report.counts
    with AnyReader([damaged]) as reader:
        assert sum(1 for _ in reader.messages()) == report.message_count


def test_recover_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="exactly one"):
        recover(tmp_path)
    (tmp_path / "junk_0.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError):
        recover(tmp_path)


def test_error_classes_derive_from_mm_error_and_builtins() -> None:
    assert issubclass(bag.BagError, MmError) and issubclass(bag.BagError, OSError)
    assert issubclass(bag.BagUsageError, ValueError)
    assert issubclass(bag.BagDamagedError, bag.BagError)


def test_mm_recover_makes_a_killed_recorders_bag_analysable_and_says_what_it_saved(
        store: Typestore, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mm_bringup.cli import main

    original = tmp_path / "original"
    _write_run(store, original, steps=200, chunk_size=4096)
    killed = tmp_path / "killed"
    killed.mkdir()
    data = (original / "original_0.mcap").read_bytes()
    (killed / "killed_0.mcap").write_bytes(data[: len(data) * 2 // 3])  # no summary, no metadata.yaml
    with pytest.raises(BagDamagedError, match="mm recover"):
        bag_info(killed)
    assert main(["recover", str(killed)]) == 0
    out = capsys.readouterr().out
    info = bag_info(killed)
    assert f"recovered {info.message_count} messages" in out and info.message_count > 0
    assert main(["recover", str(tmp_path / "absent")]) == 1


def test_offered_qos_reads_both_metadata_versions_and_names_a_missing_field() -> None:
    profile = QosProfile(depth=3, durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline_ns=1_500_000_000)
    assert parse_offered_qos(bag.dump_offered_qos([profile])) == [profile]
    v9 = {**profile.to_dict(), "durability": "transient_local", "history": "keep_last", "reliability": "reliable",
          "liveliness": "automatic"}
    assert parse_offered_qos([v9]) == [profile]
    assert parse_offered_qos("") == []
    without_deadline = {k: v for k, v in profile.to_dict().items() if k != "deadline"}
    with pytest.raises(BagError, match="deadline"):
        parse_offered_qos([without_deadline])
    with pytest.raises(BagError, match="offered_qos_profiles"):
        parse_offered_qos("[: not yaml")
