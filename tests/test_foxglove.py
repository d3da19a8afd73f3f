"""The live Foxglove view (`foxglove_view`, `mm run --foxglove`) and the shipped Foxglove layout.

A WebSocket client speaks the Foxglove protocol to the view (serverInfo, advertise, subscribe, binary
messageData frames: opcode 1, uint32 subscription id, uint64 log time, payload) and decodes the payloads as
ROS 2 CDR, or the tf channel's as protobuf with the schema the view advertises. Waits are bounded by generous
failure limits, never timed.
"""

from __future__ import annotations

import base64
import json
import math
import re
import socket
import struct
import subprocess
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import yaml
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from websockets.sync.client import ClientConnection, connect

from mm_bringup.testing import start_nodes, stop_nodes
from mm_bringup.bag import message_definition
from mm_bringup.nodes import message_class
from mm_bringup.nodes.foxglove_view import TF_TOPIC, leads_with_stamp
from mm_bringup.orchestration.processes import find_executable
from mm_bringup.testing import sensor_messages
from mm_bringup.view.tf import JointTree
from mm_description import topics
from mm_description.params import PAPER
from mm_description.urdf import generate_urdf

#: The subprotocol foxglove-sdk 0.30's server speaks (it refuses a handshake without it).
SUBPROTOCOL = "foxglove.sdk.v1"
#: Failure bound [s] of every wait.
TIMEOUT_S = 60.0
LAYOUT = Path(__file__).resolve().parents[1] / "src/mm_bringup/mm_bringup/config/foxglove_layout.json"


def free_port() -> int:
    """A TCP port nobody listens on now (the kernel's pick for port 0)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def client(port: int) -> Iterator[ClientConnection]:
    """A Foxglove WebSocket client of ws://127.0.0.1:`port`, retried until the server listens."""
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        try:
            ws = connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=TIMEOUT_S)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
    with ws:
        yield ws


def handshake(ws: ClientConnection) -> dict[str, dict]:
    """Read serverInfo, then advertise messages until every contract topic and the tf channel are advertised:
    {topic: channel}."""
    info = json.loads(ws.recv(timeout=TIMEOUT_S))
    assert info["op"] == "serverInfo", info
    channels: dict[str, dict] = {}
    while not {t.name for t in topics.ALL} | {TF_TOPIC} <= channels.keys():
        message = ws.recv(timeout=TIMEOUT_S)
        if isinstance(message, str) and json.loads(message)["op"] == "advertise":
            channels.update({c["topic"]: c for c in json.loads(message)["channels"]})
    return channels


def subscribe(ws: ClientConnection, channels: dict[str, dict], names: list[str]) -> dict[int, str]:
    """Subscribe to `names`; {subscription id: topic}."""
    ids = {i + 1: name for i, name in enumerate(names)}
    ws.send(json.dumps({"op": "subscribe",
                        "subscriptions": [{"id": i, "channelId": channels[n]["id"]} for i, n in ids.items()]}))
    return ids


def receive(ws: ClientConnection, ids: dict[int, str], wanted: set[str]) -> dict[str, tuple[int, bytes]]:
    """The first messageData frame of each topic in `wanted`: {topic: (log time [ns], payload)}."""
    got: dict[str, tuple[int, bytes]] = {}
    deadline = time.monotonic() + TIMEOUT_S
    while not wanted <= got.keys():
        try:
            frame = ws.recv(timeout=max(deadline - time.monotonic(), 0.0))
        except TimeoutError:
            pytest.fail(f"nothing served on {sorted(wanted - got.keys())} within {TIMEOUT_S} s")
        if isinstance(frame, bytes) and frame[0] == 1:  # messageData
            subscription, log_time = struct.unpack_from("<IQ", frame, 1)
            got.setdefault(ids[subscription], (log_time, frame[13:]))
    return got


def test_the_view_serves_the_contract_as_cdr_with_ros2msg_schemas_and_the_urdf_to_late_clients(ros_domain: int
                                                                                                ) -> None:
    port = free_port()
    procs = start_nodes({"foxglove_view": [f"port:={port}"]}, ros_domain, params=())
    try:
        with client(port) as ws:
            assert ws.subprotocol == SUBPROTOCOL
            channels = handshake(ws)
            for topic in topics.ALL:
                channel = channels[topic.name]
                assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == \
                    ("cdr", "ros2msg", topic.type)
                assert channel["schema"] == message_definition(topic.type)
            ids = subscribe(ws, channels, [topics.JOINT_STATES.name, topics.ROBOT_DESCRIPTION.name])
            # The bridge starts after the subscription: what it publishes first must reach the client.
            procs.update(start_nodes(
                {"bridge": ["plant:=model", "wait_for_graph:=false", "duration_s:=0.1"]}, ros_domain, params=()))
            got = receive(ws, ids, {topics.JOINT_STATES.name, topics.ROBOT_DESCRIPTION.name})
        log_time, payload = got[topics.JOINT_STATES.name]
        joints = deserialize_message(payload, JointState)
        assert tuple(joints.name) == topics.WHEEL_JOINTS + topics.ARM_JOINTS
        assert log_time == joints.header.stamp.sec * 1_000_000_000 + joints.header.stamp.nanosec  # sim time
        assert "<robot" in deserialize_message(got[topics.ROBOT_DESCRIPTION.name][1], String).data
        # A client that connects after the URDF was published still gets it, as a transient-local reader would.
        with client(port) as late:
            ids = subscribe(late, handshake(late), [topics.ROBOT_DESCRIPTION.name])
            urdf = receive(late, ids, {topics.ROBOT_DESCRIPTION.name})[topics.ROBOT_DESCRIPTION.name][1]
        assert "<robot" in deserialize_message(urdf, String).data
    finally:
        outputs = stop_nodes(procs)
    assert procs["foxglove_view"].returncode == 0, outputs["foxglove_view"]


def protobuf_class(channel: dict) -> type:
    """The message class of a protobuf channel, from the FileDescriptorSet its advertisement carries."""
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


def test_a_client_of_tf_gets_the_odometry_pose_the_urdf_joints_and_the_fixed_joints(
        ros_domain: int, peer: Callable[..., Any]) -> None:
    """/robot_description, /odom and /joint_states fed in by hand; the view's tf channel carries odom -> base_link
    as /odom gives it and each joint of the URDF at the /joint_states position, stamped as their message."""
    urdf = generate_urdf(PAPER)
    q, stamp = [0.7, -0.4, 2.1, 0.5, 0.3, 0.8], 3_250_000_001  # x, y, phi, q1, q2, q3 [m, rad]; [ns]
    odom, joints = sensor_messages(q, [0.0] * 5, stamp, wheel_angles=(0.2, -0.6))
    assert odom.child_frame_id == JointTree.from_urdf(urdf).root == "base_link"  # as the bridge writes /odom
    transforms = JointTree.from_urdf(urdf).joint_transforms(joints.name, joints.position)
    expected = {(t.parent, t.child): t for t in transforms}
    fixed = {(t.parent, t.child): t for t in JointTree.from_urdf(urdf).fixed_transforms()}
    source = peer([topics.ROBOT_DESCRIPTION.name, topics.ODOM.name, topics.JOINT_STATES.name])
    source.publish(topics.ROBOT_DESCRIPTION.name, String(data=urdf))  # transient local: the view gets it late too
    port = free_port()
    procs = start_nodes({"foxglove_view": [f"port:={port}"]}, ros_domain, params=())
    got: dict[tuple[str, str], tuple[int, object]] = {}  # (parent, child) -> (log time [ns], FrameTransform)
    try:
        with client(port) as ws:
            channels = handshake(ws)
            tf = channels[TF_TOPIC]
            assert (tf["encoding"], tf["schemaEncoding"], tf["schemaName"]) == \
                ("protobuf", "protobuf", "foxglove.FrameTransforms")
            decode = protobuf_class(tf).FromString
            ids = subscribe(ws, channels, [TF_TOPIC])
            wanted = {("odom", "base_link"), *expected, *fixed}
            deadline = time.monotonic() + TIMEOUT_S
            while not wanted <= got.keys():  # /odom and /joint_states again until the view reads them (volatile)
                assert time.monotonic() < deadline, f"not served on {TF_TOPIC}: {sorted(wanted - got.keys())}"
                source.publish(topics.ODOM.name, odom)
                source.publish(topics.JOINT_STATES.name, joints)
                try:
                    frame = ws.recv(timeout=0.2)
                except TimeoutError:
                    continue
                if (isinstance(frame, bytes) and frame[0] == 1
                        and ids[struct.unpack_from("<I", frame, 1)[0]] == TF_TOPIC):
                    log_time = struct.unpack_from("<Q", frame, 5)[0]
                    for transform in decode(frame[13:]).transforms:
                        got[(transform.parent_frame_id, transform.child_frame_id)] = (log_time, transform)
    finally:
        outputs = stop_nodes(procs)
    assert procs["foxglove_view"].returncode == 0, outputs["foxglove_view"]
    log_time, base = got[("odom", "base_link")]
    assert log_time == stamp == base.timestamp.seconds * 1_000_000_000 + base.timestamp.nanos
    assert (base.translation.x, base.translation.y, base.translation.z) == (q[0], q[1], 0.0)
    assert (base.rotation.z, base.rotation.w) == pytest.approx((math.sin(q[2] / 2), math.cos(q[2] / 2)), abs=1e-15)
    for key, want in expected.items():
        log_time, served = got[key]
        assert log_time == stamp, key
        assert (served.translation.x, served.translation.y, served.translation.z) == pytest.approx(want.translation)
        assert (served.rotation.x, served.rotation.y, served.rotation.z, served.rotation.w) == \
            pytest.approx(want.rotation), key
    for key, want in fixed.items():
        served = got[key][1]
        assert (served.translation.x, served.translation.y, served.translation.z) == pytest.approx(want.translation)


@pytest.mark.parametrize("port", ["0", "65536"])
def test_mm_run_rejects_a_foxglove_port_outside_1_to_65535_before_starting_a_node(tmp_path: Path, port: str
                                                                                   ) -> None:
    out = tmp_path / "run"
    result = subprocess.run([find_executable("mm"), "run", "--foxglove", port, "--out", str(out)],
                            capture_output=True, text=True, timeout=TIMEOUT_S)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "--foxglove" in result.stderr and "1..65535" in result.stderr
    assert not out.exists()


def test_a_run_goes_on_and_passes_when_its_foxglove_view_dies(tmp_path: Path, ros_domain: int) -> None:
    out = tmp_path / "run"
    with socket.socket() as taken:  # the view cannot bind this port: it exits at once
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = subprocess.run(
            [find_executable("mm"), "run", "--foxglove", str(port), "--duration", "0.1", "--plant", "model",
             "--domain-id", str(ros_domain), "--no-progress", "--out", str(out)],
            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "WARNING: node foxglove_view died with exit code 2" in result.stdout
    assert "FAILED" not in result.stdout
    params = yaml.safe_load((out / "params.yaml").read_text())
    assert params["foxglove_view"]["ros__parameters"]["port"] == port
    assert str(port) in (out / "logs" / "foxglove_view.log").read_text()
    assert (out / "metrics.json").exists()


def _field_type(type_name: str, path: str) -> str:
    """The type of message path `path` (``a.b[0].c``) in ``pkg/msg/Type``, through the generated classes."""
    for part in path.split("."):
        name, index = re.fullmatch(r"([a-z_0-9]+)(\[\d+\])?", part).groups()  # type: ignore[union-attr]
        fields = message_class(type_name).get_fields_and_field_types()
        assert name in fields, f"{type_name} has no field {name!r} (path {path})"
        type_name = fields[name]
        if index:
            element = re.fullmatch(r"sequence<(.+?)(?:, \d+)?>|(.+)\[\d+\]", type_name)
            assert element, f"{path}: {part} indexes {type_name}, no array"
            type_name = element.group(1) or element.group(2)
    return type_name


def test_every_panel_of_the_shipped_layout_reads_a_served_field() -> None:
    """The layout reads only topics the view serves and the bag holds, with fields their types have."""
    served = {t.name: t.type for t in topics.ALL}
    config = json.loads(LAYOUT.read_text(encoding="utf-8"))["configById"]
    plotted = [(panel, p) for panel, c in config.items() if panel.startswith("Plot!") for p in c["paths"]]
    assert plotted
    for panel, series in plotted:
        topic, path = series["value"].split(".", 1)
        assert topic in served, f"{panel} plots {topic}, not a contract topic"
        assert _field_type(served[topic], path) in ("double", "float"), f"{panel}: {series['value']} is no number"
        if series["timestampMethod"] == "headerStamp":
            assert leads_with_stamp(message_definition(served[topic])), f"{panel}: {topic} has no header"
    urdf = config["3D!robot"]["layers"]["urdf"]
    assert urdf["sourceType"] == "topic" and served[urdf["topic"]] == topics.ROBOT_DESCRIPTION.type
    assert served[urdf["jointStatesTopic"]] == "sensor_msgs/msg/JointState"
    tree = JointTree.from_urdf(generate_urdf(PAPER))
    frames = {topics.ODOM_FRAME} | {link for j in tree.joints for link in (j.parent, j.child)}  # what /tf serves
    named = {config["3D!robot"]["followTf"]} | {layer["frameId"] for layer in config["3D!robot"]["layers"].values()
                                                 if "frameId" in layer}
    assert topics.ODOM_FRAME in named and named <= frames, f"3D panel frames not on {TF_TOPIC}: {named - frames}"
    shown = set(re.findall(r'"([^"]+![^"]+)"', json.dumps(json.loads(LAYOUT.read_text())["layout"])))
    assert shown == set(config), "every configured panel is in the layout tree, and only those"
