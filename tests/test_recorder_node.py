"""Topic-level tests of the ``recorder`` and ``replay`` nodes (mm_bringup.nodes).

Each test runs the node as a subprocess on its own ROS domain (leased: ``ros_domain``), talks to it
from this process through rclpy, and waits on matched endpoints or on the recorder's own
/diagnostics counts, never on fixed sleeps.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import rclpy
import rclpy.signals
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from mm_bringup.bag import BagDamagedError, BagWriter, QosProfile, bag_info, read_messages, recover
from mm_bringup.orchestration.graph import per_tick_topics
from mm_bringup.nodes import message_class
from mm_bringup.orchestration.run_checks import check_counts
from mm_bringup.testing import start_nodes, stop_nodes
from mm_description import topics
from mm_description.topics import Durability, Topic
from mm_sim.bridge_config import BridgeConfig

ROOT = Path(__file__).resolve().parents[1]
STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


# --------------------------------------------------------------------------------- harness


def _qos(topic: Topic) -> QoSProfile:
    return QoSProfile(
        depth=topic.depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if topic.durability is Durability.TRANSIENT_LOCAL
            else DurabilityPolicy.VOLATILE
        ),
    )


@dataclass
class Ros:
    """rclpy on the test's own domain, and the environment for node subprocesses."""

    domain_id: int
    node: Node
    executor: SingleThreadedExecutor
    env: dict[str, str]
    logs: Path
    processes: list[subprocess.Popen[bytes]] = field(default_factory=list)

    def wait_for(
        self, what: str, predicate: Callable[[], bool], timeout: float = 10.0, state: Callable[[], object] = str
    ) -> None:
        """Spin until `predicate()` holds; fail naming `what` and `state()` after `timeout` [s]."""
        deadline = time.monotonic() + timeout
        while not predicate():
            failed = [p.args for p in self.processes if p.poll() not in (None, 0)]
            if failed:
                raise AssertionError(f"a node failed while waiting for {what}: {failed}; logs: {self._tail()}")
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"timed out after {timeout} s waiting for {what}; state: {state()}; logs: {self._tail()}"
                )
            self.executor.spin_once(timeout_sec=0.02)

    def start(self, module: str, *args: str) -> subprocess.Popen[bytes]:
        log = (self.logs / f"{module.rsplit('.', 1)[-1]}_{len(self.processes)}.log").open("wb")
        process = subprocess.Popen(
            [sys.executable, "-m", module, *args], env=self.env, stdout=log, stderr=subprocess.STDOUT
        )
        self.processes.append(process)
        return process

    def _tail(self) -> str:
        return " | ".join(p.read_text(errors="replace")[-1500:] for p in sorted(self.logs.glob("*.log")))


@pytest.fixture
def ros(tmp_path: Path, ros_domain: int) -> Iterator[Ros]:
    domain_id = ros_domain
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("recorder_test_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION=env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        AMENT_PREFIX_PATH=env.get("AMENT_PREFIX_PATH") or sys.prefix,
        PYTHONPATH=os.pathsep.join(
            [str(ROOT / "src" / "mm_description"), str(ROOT / "src" / "mm_bringup")]
            + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else [])
        ),
    )
    logs = tmp_path / "logs"
    logs.mkdir()
    harness = Ros(domain_id=domain_id, node=node, executor=executor, env=env, logs=logs)
    try:
        yield harness
    finally:
        for process in harness.processes:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _ser(msg: object, type_name: str) -> bytes:
    """Exact CDR bytes (rosbags; rclpy's serialize_message pads its buffer)."""
    return bytes(STORE.serialize_cdr(msg, type_name))


def _on_wire(data: bytes) -> bytes:
    """`data` as a subscriber in another process receives it: Fast DDS pads the RTPS serialized
    payload with zero bytes to a multiple of 4 (rosbag2 records the same padded bytes, and CDR
    readers accept up to 3 bytes of trailing padding)."""
    return data + b"\0" * (-len(data) % 4)


def _stamp(ns: int) -> object:
    return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _clock_bytes(ns: int) -> bytes:
    return _ser(T["rosgraph_msgs/msg/Clock"](clock=_stamp(ns)), topics.CLOCK.type)


def _joint_state_bytes(ns: int, k: int) -> bytes:
    msg = T["sensor_msgs/msg/JointState"](
        header=T["std_msgs/msg/Header"](stamp=_stamp(ns), frame_id=""),
        name=list(topics.ARM_JOINTS),
        position=np.array([0.01 * k, -0.02 * k, 0.5], dtype=np.float64),
        velocity=np.array([0.1, 0.2, 0.3 * k], dtype=np.float64),
        effort=np.array([], dtype=np.float64),
    )
    return _ser(msg, topics.JOINT_STATES.type)


def _odom_bytes(ns: int, k: int) -> bytes:
    cov = np.zeros(36, dtype=np.float64)
    cov[0] = 1e-3 * k
    msg = T["nav_msgs/msg/Odometry"](
        header=T["std_msgs/msg/Header"](stamp=_stamp(ns), frame_id=topics.ODOM_FRAME),
        child_frame_id=topics.BASE_FRAME,
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.001 * k, y=0.0, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=cov,
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=0.1, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.01 * k),
            ),
            covariance=cov,
        ),
    )
    return _ser(msg, topics.ODOM.type)


def _urdf_bytes() -> bytes:
    urdf = T["std_msgs/msg/String"](data="<robot name='mm'><link name='base_link'/></robot>")
    return _ser(urdf, "std_msgs/msg/String")


class Probe:
    """The test's publishers on some contract topics and a reader of the recorder's diagnostics."""

    RAW_TOPICS = (topics.CLOCK, topics.JOINT_STATES, topics.ODOM)

    def __init__(self, ros: Ros) -> None:
        self.ros = ros
        node = ros.node
        self.pubs = {t.name: node.create_publisher(message_class(t.type), t.name, _qos(t)) for t in self.RAW_TOPICS}
        self.effort_pub = node.create_publisher(JointState, topics.WHEEL_EFFORT.name, _qos(topics.WHEEL_EFFORT))
        self.description_pub = node.create_publisher(
            message_class(topics.ROBOT_DESCRIPTION.type), topics.ROBOT_DESCRIPTION.name, _qos(topics.ROBOT_DESCRIPTION)
        )
        self.sent: dict[str, list[bytes]] = {name: [] for name in self.pubs}
        self.sent[topics.ROBOT_DESCRIPTION.name] = []
        self.efforts: list[tuple[float, float]] = []
        self.clock_values: list[int] = []
        self.status: dict[str, str] = {}
        self.level = b"\x00"
        self.message = ""
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS.name, self._on_diagnostics,
                                 _qos(topics.DIAGNOSTICS))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "recorder":
                self.status = {kv.key: kv.value for kv in status.values}
                self.level, self.message = status.level, status.message

    def publish_description(self) -> None:
        data = _urdf_bytes()
        self.description_pub.publish(data)
        self.sent[topics.ROBOT_DESCRIPTION.name].append(data)

    def all_publishers(self) -> list[rclpy.publisher.Publisher]:
        return [*self.pubs.values(), self.effort_pub, self.description_pub]

    def wait_matched(self) -> None:
        """Both directions of discovery: our writers see the recorder's readers, and the recorder's
        readers (as its diagnostics report) see our writers; before that, samples can be lost."""
        self.ros.wait_for(
            "the recorder and the probe to match on every probe topic",
            lambda: all(p.get_subscription_count() >= 1 for p in self.all_publishers())
            and all(int(self.status.get(f"matched_publishers:{p.topic_name}", "0")) >= 1
                    for p in self.all_publishers()),
            timeout=12.0,
            state=lambda: self.status,
        )

    def publish_steps(self, steps: int, *, first: int = 1) -> None:
        """`steps` control ticks of 1 ms sim time: /clock, then /joint_states, /odom, wheel effort."""
        for k in range(first, first + steps):
            ns = 1_000_000_000 + k * 1_000_000
            for name, data in (
                (topics.CLOCK.name, _clock_bytes(ns)),
                (topics.JOINT_STATES.name, _joint_state_bytes(ns, k)),
                (topics.ODOM.name, _odom_bytes(ns, k)),
            ):
                self.pubs[name].publish(data)  # raw bytes: the bag must hold exactly these
                self.sent[name].append(data)
            self.clock_values.append(ns)
            effort = JointState(name=list(topics.WHEEL_JOINTS), effort=[0.1 * k, -0.1 * k])
            effort.header.stamp.sec, effort.header.stamp.nanosec = ns // 10**9, ns % 10**9
            self.effort_pub.publish(effort)  # typed: serialized by rmw
            self.efforts.append((0.1 * k, -0.1 * k))
            if k % 10 == 0:
                self.ros.executor.spin_once(timeout_sec=0)

    def expected_counts(self) -> dict[str, int]:
        counts = {name: len(data) for name, data in self.sent.items()}
        counts[topics.WHEEL_EFFORT.name] = len(self.efforts)
        return counts

    def recorder_has_everything(self, *, flushed: bool = False) -> bool:
        if not self.status:
            return False
        if any(self.status.get(name) != str(n) for name, n in self.expected_counts().items()):
            return False
        return not flushed or self.status.get("messages_flushed") == self.status.get("messages_total")


def _start_recorder(ros: Ros, bag: Path, *extra: str) -> subprocess.Popen[bytes]:
    return ros.start(
        "mm_bringup.nodes.recorder",
        "--ros-args",
        "-p", f"output:={bag}",
        "-p", "diagnostics_period:=0.1",
        "-p", "flush_period:=0.2",
        *extra,
    )


def _check_bag_holds_exactly(bag: Path, probe: Probe) -> None:
    """Every probe topic: the recorded bytes are the sent bytes, in order; log times are sim time."""
    info = bag_info(bag)
    for name, count in probe.expected_counts().items():
        assert info.counts[name] == count, name
    by_topic: dict[str, list[tuple[int, bytes]]] = {}
    for message in read_messages(bag):
        by_topic.setdefault(message.topic, []).append((message.log_time_ns, message.data))
    for name, sent in probe.sent.items():
        recorded = [data for _, data in by_topic[name]]
        assert recorded == [_on_wire(d) for d in sent], f"{name}: recorded bytes differ from sent bytes"
    assert any(len(d) % 4 for d in probe.sent[topics.ROBOT_DESCRIPTION.name])  # the padding case is exercised
    # /clock is logged at its own value; everything else at the latest /clock (0 before the first).
    assert [t for t, _ in by_topic[topics.CLOCK.name]] == probe.clock_values
    allowed = {0, *probe.clock_values}
    for name in (topics.JOINT_STATES.name, topics.ODOM.name, topics.WHEEL_EFFORT.name):
        times = [t for t, _ in by_topic[name]]
        assert set(times) <= allowed and times == sorted(times), name
    # The typed publishes arrive as rmw serialized them and decode to what was sent.
    efforts = [tuple(deserialize_message(d, JointState).effort) for _, d in by_topic[topics.WHEEL_EFFORT.name]]
    assert len(efforts) == len(probe.efforts)
    np.testing.assert_allclose(np.array(efforts), np.array(probe.efforts), rtol=0, atol=0)
    # rosbags opens the directory and deserializes every message with the embedded definitions.
    with AnyReader([bag]) as reader:
        n = 0
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            n += 1
        assert n == info.message_count


# ----------------------------------------------------------------------------------- tests


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_recorder_records_exact_bytes_and_finalizes_on_signal(
    ros: Ros, tmp_path: Path, stop_signal: signal.Signals
) -> None:
    bag = tmp_path / "run"
    probe = Probe(ros)
    probe.publish_description()  # before the recorder exists: transient local must deliver it
    recorder = _start_recorder(ros, bag)
    probe.wait_matched()
    probe.publish_steps(40)
    ros.wait_for(
        "the recorder's diagnostics to count every message, its own status included",
        lambda: probe.recorder_has_everything() and int(probe.status.get(topics.DIAGNOSTICS.name, "0")) >= 1,
        state=lambda: (probe.expected_counts(), probe.status),
    )
    recorder.send_signal(stop_signal)
    assert recorder.wait(timeout=10) == 0, ros._tail()
    assert (bag / "metadata.yaml").is_file()
    _check_bag_holds_exactly(bag, probe)
    info = bag_info(bag)
    assert set(info.topics) == {t.name for t in topics.ALL}  # every contract topic is registered
    assert info.counts[topics.DIAGNOSTICS.name] >= 1  # the recorder records its own status too
    status_times = [m.log_time_ns for m in read_messages(bag, topics=[topics.DIAGNOSTICS.name])]
    assert status_times == sorted(status_times)


@pytest.mark.parametrize("split", [False, True], ids=["one_file", "split"])
def test_recorder_killed_with_sigkill_is_recovered(ros: Ros, tmp_path: Path, split: bool) -> None:
    bag = tmp_path / "killed"
    probe = Probe(ros)
    probe.publish_description()
    # 60 ticks of 1 ms sim time; split: files of at most 15 ms of log time, finalized as they are left.
    recorder = _start_recorder(ros, bag, "-p", "topics.diagnostics:=''",
                               "-p", f"max_bagfile_duration:={0.015 if split else 0.0}")
    probe.wait_matched()
    probe.publish_steps(60)
    ros.wait_for(
        "the recorder to flush every message to disk",
        lambda: probe.recorder_has_everything(flushed=True),
        state=lambda: (probe.expected_counts(), probe.status),
    )
    recorder.send_signal(signal.SIGKILL)
    recorder.wait(timeout=10)
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(BagDamagedError):
        bag_info(bag)
    report = recover(bag)
    assert not report.was_complete
    assert len(report.files) >= 4 if split else len(report.files) == 1
    assert report.message_count == sum(probe.expected_counts().values())
    assert {k: v for k, v in report.counts.items() if v} == probe.expected_counts()
    _check_bag_holds_exactly(bag, probe)


def test_recorder_that_cannot_write_says_so_stays_up_and_keeps_its_bag(ros: Ros, tmp_path: Path) -> None:
    bag = tmp_path / "blocked"
    probe = Probe(ros)
    # A new file after 10 ms of sim time; its own /diagnostics not recorded (log time 0, before /clock).
    recorder = _start_recorder(ros, bag, "-p", "max_bagfile_duration:=0.01", "-p", "topics.diagnostics:=''")
    probe.wait_matched()
    probe.publish_steps(5)  # 5 ms of sim: still the first file
    ros.wait_for("the recorder to flush the first ticks", lambda: probe.recorder_has_everything(flushed=True),
                 state=lambda: (probe.expected_counts(), probe.status))
    (bag / "blocked_1.mcap").write_bytes(b"")  # the next file's name is taken: the split must fail
    probe.publish_steps(20, first=6)
    ros.wait_for("the recorder to report that recording stopped",
                 lambda: probe.level == DiagnosticStatus.ERROR and "recording stopped" in probe.message,
                 state=lambda: (probe.level, probe.message))
    assert "blocked_1.mcap" in probe.message
    assert recorder.poll() is None  # still up: it keeps reporting
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=10) == 0, ros._tail()
    info = bag_info(bag)
    assert info.files == (bag / "blocked_0.mcap",)
    assert info.counts[topics.CLOCK.name] >= 5
    assert [m.log_time_ns for m in read_messages(bag, topics=[topics.CLOCK.name])][:5] == probe.clock_values[:5]


def test_replay_republishes_the_bag_in_order_with_clock(ros: Ros, tmp_path: Path) -> None:
    bag = tmp_path / "source"
    steps = 40
    expected: dict[str, list[bytes]] = {topics.JOINT_STATES.name: [], topics.ODOM.name: [],
                                        topics.ROBOT_DESCRIPTION.name: []}
    log_times: list[int] = []
    with BagWriter(bag) as writer:
        for t in (topics.CLOCK, topics.JOINT_STATES, topics.ODOM, topics.ROBOT_DESCRIPTION):
            writer.add_topic(t.name, t.type, offered_qos_profiles=[QosProfile.from_topic(t)])
        writer.write(topics.ROBOT_DESCRIPTION.name, topics.ROBOT_DESCRIPTION.type, _urdf_bytes(), 2_000_000_000)
        expected[topics.ROBOT_DESCRIPTION.name].append(_urdf_bytes())
        for k in range(1, steps + 1):
            ns = 2_000_000_000 + k * 10_000_000  # 10 ms of sim time per step: 0.4 s in all
            log_times.append(ns)
            writer.write(topics.CLOCK.name, topics.CLOCK.type, _clock_bytes(ns), ns)
            for name, type_name, data in (
                (topics.JOINT_STATES.name, topics.JOINT_STATES.type, _joint_state_bytes(ns, k)),
                (topics.ODOM.name, topics.ODOM.type, _odom_bytes(ns, k)),
            ):
                writer.write(name, type_name, data, ns)
                expected[name].append(data)

    received: dict[str, list[bytes]] = {name: [] for name in expected}
    clocks: list[tuple[int, float]] = []
    clock_at_arrival: list[int] = []

    def on_raw(name: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            received[name].append(data)
            if name == topics.JOINT_STATES.name:
                clock_at_arrival.append(clocks[-1][0] if clocks else -1)

        return callback

    def on_clock(data: bytes) -> None:
        stamp = deserialize_message(data, Clock).clock
        clocks.append((stamp.sec * 10**9 + stamp.nanosec, time.monotonic()))

    # The clock subscription first: when several are ready at once the executor takes them in order.
    ros.node.create_subscription(Clock, topics.CLOCK.name, on_clock, _qos(topics.CLOCK), raw=True)
    for t in (topics.JOINT_STATES, topics.ODOM, topics.ROBOT_DESCRIPTION):
        ros.node.create_subscription(message_class(t.type), t.name, on_raw(t.name), _qos(t), raw=True)

    rate = 1.0
    replay = ros.start("mm_bringup.nodes.replay", str(bag), "--rate", str(rate), "--wait-for-subscribers")
    ros.wait_for(
        "every replayed message",
        lambda: all(len(received[n]) == len(expected[n]) for n in expected) and len(clocks) == steps + 1,
        timeout=12.0,
    )
    assert replay.wait(timeout=10) == 0, ros._tail()
    for name in expected:
        assert received[name] == [_on_wire(d) for d in expected[name]], f"{name}: replayed bytes or order differ"
    # /clock: one tick per distinct log time, increasing, starting at the first message's time.
    assert [c for c, _ in clocks] == [2_000_000_000, *log_times]
    # Replay sends the clock tick of a log time before the messages of that time. DDS orders
    # samples per writer only, so across topics allow one tick (10 ms of wall time) either way.
    ticks = [2_000_000_000, *log_times, log_times[-1]]
    for i, clock_value in enumerate(clock_at_arrival):
        assert clock_value in ticks[i : i + 3], (i, clock_value, log_times[i])
    # Paced at 1x, not a flood: 0.4 s of log time take about 0.4 s of wall time. Bounds are generous (a
    # loaded machine delivers the first /clock late, which shortens what the receiver sees).
    elapsed = clocks[-1][1] - clocks[0][1]
    assert 0.5 * 0.4 / rate <= elapsed <= 0.4 / rate + 1.5


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["-p", "chunk_size:=5"], "chunk_size"),
        (["-p", "topics.clock:=''"], "topics.clock"),
        (["-p", "topics.odom:=/joint_states"], "topics.odom"),
        (["-p", "compression:=rar"], "compression"),
        (["-p", "max_bagfile_duration:=-1.0"], "max_bagfile_duration"),
        (["-p", "topics.odom:=/odom-x"], "topics.odom = '/odom-x' is invalid; allowed: an absolute ROS 2 topic name"),
        (["-p", "topics.clock:=/clock//x"], "topics.clock = '/clock//x' is invalid"),
    ],
    ids=["chunk_size", "no_clock", "duplicate_name", "compression", "max_bagfile_duration", "bad_character",
         "double_slash"],
)
def test_recorder_refuses_invalid_parameters_at_start(
    ros: Ros, tmp_path: Path, arguments: list[str], message: str
) -> None:
    bag = tmp_path / "never"
    recorder = ros.start("mm_bringup.nodes.recorder", "--ros-args", "-p", f"output:={bag}", *arguments)
    assert recorder.wait(timeout=10) == 2
    assert message in ros._tail()
    assert not (bag / "metadata.yaml").exists()


def test_recorder_does_not_overwrite_an_existing_bag(ros: Ros, tmp_path: Path) -> None:
    bag = tmp_path / "existing"
    bag.mkdir()
    (bag / "keep.txt").write_text("precious")
    recorder = ros.start("mm_bringup.nodes.recorder", "--ros-args", "-p", f"output:={bag}")
    assert recorder.wait(timeout=10) == 2
    assert "not empty" in ros._tail()
    assert sorted(p.name for p in bag.iterdir()) == ["keep.txt"]


def test_with_exit_at_run_end_the_recorder_ends_itself_once_its_bag_holds_every_tick(ros_domain: int,
                                                                                    tmp_path: Path) -> None:
    """How a launch ends (experiment.launch.py): the bridge's last report, then every tick in the bag, exit 0."""
    bag = tmp_path / "bag"
    procs = start_nodes({
        "recorder": [f"output:={bag}", "exit_at_run_end:=true", "diagnostics_period:=0.25"],
        "trajectory_generator": [],
        "computed_torque_controller": [],
        # As `mm run` and the launch start it: the first tick waits until every per-tick topic has its writer,
        # and every node and the recorder have reported both sides of each of their topics matched.
        "bridge": ["plant:=model", "hardware:=ideal", "duration_s:=0.2", "wait_for_recorder:=true",
                   f"wait_for_topics:={list(per_tick_topics('computed_torque'))}",
                   f"wait_for_nodes:={['trajectory_generator', 'computed_torque_controller']}"],
    }, ros_domain, params=())
    try:
        code = procs["recorder"].wait(timeout=120)  # a failure bound: it must end by itself
    except subprocess.TimeoutExpired:
        code = None
    outputs = stop_nodes(procs)
    assert code == 0, outputs["recorder"]
    assert bag_info(bag).counts[topics.CLOCK.name] == round(0.2 * BridgeConfig.control_rate_hz)  # every tick, finalized
    assert check_counts(bag, "computed_torque") == []
    assert "Traceback" not in outputs["recorder"]


def test_a_stray_writer_on_a_command_topic_fails_the_end_of_run_checks_of_mm_run_and_of_the_launch(
        ros: Ros, tmp_path: Path) -> None:
    """The launch's graph (recorder with exit_at_run_end) beside a node outside it that holds a writer on the wheel
    effort topic: the run ends as usual, the counts alone do not see it, the shared checks name the topic."""
    from mm_bringup.orchestration.launch_args import LaunchPlan, end_of_run
    from mm_bringup.orchestration.run_checks import check_run

    stray = ros.node.create_publisher(JointState, topics.WHEEL_EFFORT.name, _qos(topics.WHEEL_EFFORT))
    bag = tmp_path / "bag"
    procs = start_nodes({
        "recorder": [f"output:={bag}", "exit_at_run_end:=true", "diagnostics_period:=0.25"],
        "trajectory_generator": [],
        "computed_torque_controller": [],
        "bridge": ["plant:=model", "hardware:=ideal", "duration_s:=0.5", "wait_for_recorder:=true",
                   f"wait_for_topics:={list(per_tick_topics('computed_torque'))}",
                   f"wait_for_nodes:={['trajectory_generator', 'computed_torque_controller']}"],
    }, ros.domain_id, params=())
    try:
        code = procs["recorder"].wait(timeout=120)  # a failure bound: it must end by itself
    except subprocess.TimeoutExpired:
        code = None
    outputs = stop_nodes(procs)
    ros.node.destroy_publisher(stray)
    assert code == 0, outputs["recorder"]
    assert check_counts(bag, "computed_torque") == []  # it sent nothing: one message per tick on every topic
    named = f"2 publishers on {topics.WHEEL_EFFORT.name}, the run's graph has 1"
    checks = check_run(bag, "computed_torque", realtime=False, control_rate_hz=500.0)
    assert [f for f in checks.failures if f.startswith(named)], checks.failures
    ok, message = end_of_run(LaunchPlan(nodes=(), record=True, bag=str(bag), duration_s=0.5,
                                        controller="computed_torque"))
    assert not ok and f"FAILED: {named}" in message, message


def test_with_exit_at_run_end_the_recorder_waits_while_ticks_arrive_and_ends_when_they_stop(ros: Ros,
                                                                                          tmp_path: Path) -> None:
    """A recorder far behind the bridge: after the bridge's final report (100 ticks) the ticks trickle in, one
    every 0.5 s for 12 s; the bag gets every one of them, then, none arriving, the recorder ends (exit 0) and
    warns what the bag misses."""
    from diagnostic_msgs.msg import KeyValue

    bag = tmp_path / "bag"
    recorder = _start_recorder(ros, bag, "-p", "exit_at_run_end:=true")
    probe = Probe(ros)
    report = ros.node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name, _qos(topics.DIAGNOSTICS))
    probe.wait_matched()
    ros.wait_for("the recorder's /diagnostics reader", lambda: report.get_subscription_count() >= 2)  # and the probe's
    probe.publish_steps(1)
    final = DiagnosticArray(status=[DiagnosticStatus(name=topics.BRIDGE_STATUS, values=[
        KeyValue(key=topics.FINISHED, value="1"), KeyValue(key=topics.TICKS, value="100")])])
    report.publish(final)
    for k in range(2, 26):
        pause = time.monotonic() + 0.5
        while time.monotonic() < pause:
            ros.executor.spin_once(timeout_sec=0.05)
        assert recorder.poll() is None, f"the recorder ended while ticks still arrived (tick {k}): {ros._tail()}"
        probe.publish_steps(1, first=k)
    assert recorder.wait(timeout=60) == 0, ros._tail()
    assert bag_info(bag).counts[topics.JOINT_STATES.name] == 25
    assert "misses ticks" in ros._tail()


def test_a_recorder_that_fails_while_subscribing_leaves_a_finalized_bag(tmp_path: Path, ros_domain: int,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A failure after the bag was opened (here: while it makes its subscriptions' callbacks) leaves a readable,
    empty bag."""
    from rclpy.parameter import Parameter

    from mm_bringup.nodes.recorder import Recorder

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise RuntimeError("no callback")

    bag = tmp_path / "bag"
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    monkeypatch.setattr(Recorder, "_make_callback", refuse)
    try:
        with pytest.raises(RuntimeError, match="no callback"):
            Recorder(context=context, parameter_overrides=[Parameter("output", value=str(bag))])
    finally:
        rclpy.try_shutdown(context=context)
    assert bag_info(bag).message_count == 0  # metadata.yaml written: not a damaged bag
