"""rclpy shell ``foxglove_view``: the run's topics and the robot's URDF, live, for Foxglove.

Subscribes, with ``raw=True``, to every topic of :data:`mm_description.topics.ALL` (QoS of the contract)
and forwards each message's CDR bytes unchanged on a `foxglove-sdk` channel of the same name, served
over the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``) on ``host:port``. Each channel
has message encoding ``cdr`` and a ``ros2msg`` schema named ``pkg/msg/Type`` whose text is
:func:`mm_bringup.bag.message_definition`, what the recorder writes into the bag, so one Foxglove
layout reads a live run and its bag alike (docs/foxglove.md).

Design: raw CDR with the ROS 2 schema, as foxglove_bridge serves it: no deserialization, no
conversion to write or to keep in step with the contract, and Foxglove decodes every message as it
decodes the bag.

Log time [ns] is sim time: the header stamp of a message that has one (a ``/clock`` message its own
value), else (``/robot_description``) the latest ``/clock`` received. The server also advertises the
``time`` capability and broadcasts the latest ``/clock`` (at most every :data:`TIME_PERIOD_S` of wall
time), so Foxglove's clock is the run's.

``/robot_description`` is transient local: its one message is kept and logged again whenever a
client subscribes to it, so a Foxglove that connects late still gets the URDF.

One more channel, :data:`TF_TOPIC` (``foxglove.FrameTransforms``, the SDK's own schema and protobuf encoding),
carries what robot_state_publisher and the odometry would put on tf, computed by
:class:`mm_bringup.view.tf.JointTree` from the URDF received: ``odom`` -> ``base_link`` from each ``/odom``,
every movable joint from each ``/joint_states`` (log time the message's stamp), and the fixed joints once per
subscribing client and per URDF (log time the latest ``/clock``). Nothing is decoded while no client
subscribes to it. The ROS graph has no /tf: bags hold the contract only.

Never slows or blocks the lockstep graph: the view is its own process and no node waits for it;
its readers are keep-last, so a view that falls behind loses its oldest samples and the writers
never wait; a message goes out only while a client subscribes to its topic, and the server drops a
slow client's oldest messages rather than wait (``message_backlog_size``).

Parameters (read at start, read-only): :data:`mm_bringup.view.config.PARAMETERS` (``port``, ``host``),
tabled in the package README; ``use_sim_time`` defaults to true for this node.
Exit status: 0 when stopped by SIGINT/SIGTERM, 2 on a bad parameter or a port that cannot be bound.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence

import foxglove
from foxglove.channels import FrameTransformsChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
from foxglove.websocket import Capability, ChannelView, Client, ServerListener, WebSocketServer
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosbags.typesys import Stores, get_typestore

from mm_bringup.bag import message_definition
from mm_bringup.nodes import message_class
from mm_bringup.view.config import NODE_NAME, PARAMETERS
from mm_bringup.view.tf import JointTree, Transform
from mm_description import topics
from mm_description.errors import ConfigError
from mm_description.runtime.parameters import declare_schema
from mm_description.runtime.qos import contract_qos
from mm_description.runtime.stamps import cdr_stamp_ns
from mm_description.runtime.process import run_node

#: Default TCP port of the server and the address it binds to.
DEFAULT_PORT, DEFAULT_HOST = PARAMETERS["port"].default, PARAMETERS["host"].default
#: Wall seconds between two broadcasts of the sim time to the clients.
TIME_PERIOD_S = 0.05
#: The channel of the robot's frames (not a ROS topic).
TF_TOPIC = "/tf"
#: CDR decoder of the tf channel's inputs (rosbags: about twice as fast as rclpy's for an Odometry).
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def leads_with_stamp(definition: str) -> bool:
    """Whether the first field of a ``ros2msg`` definition is a ``std_msgs/Header`` or a ``builtin_interfaces/Time``:
    the message's CDR then starts with the stamp (:func:`mm_description.runtime.stamps.cdr_stamp_ns`)."""
    for line in definition.splitlines():
        field = line.split("#", 1)[0].split()
        if field:
            return field[0] in ("std_msgs/Header", "Header", "builtin_interfaces/Time")
    return False


def frame_transforms(transforms: Sequence[Transform], stamp: int) -> FrameTransforms:
    """`transforms` as one Foxglove FrameTransforms message, each stamped `stamp` [ns]."""
    time_ = Timestamp(stamp // 1_000_000_000, stamp % 1_000_000_000)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=time_, parent_frame_id=t.parent, child_frame_id=t.child,
                       translation=Vector3(x=t.translation[0], y=t.translation[1], z=t.translation[2]),
                       rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2], w=t.rotation[3]))
        for t in transforms])


class _Subscriptions(ServerListener):
    """The server's listener: calls `on_subscribe(topic)` when a client subscribes to a channel."""

    def __init__(self, on_subscribe: Callable[[str], None]) -> None:
        self._on_subscribe = on_subscribe

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:  # the protocol's signature
        self._on_subscribe(channel.topic)


class FoxgloveView(Node):
    """The ``foxglove_view`` node: raw subscriptions to the contract → foxglove-sdk channels → WebSocket server."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)  # type: ignore[arg-type]
        if "use_sim_time" not in self._parameter_overrides:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        values = declare_schema(self, PARAMETERS.values())
        port, host = int(values["port"]), str(values["host"])
        self._clock_ns = 0
        self._last_time_broadcast = float("-inf")
        self._urdf: bytes | None = None
        self._tree: JointTree | None = None
        self._odom_child_warned = False
        self._server: WebSocketServer | None = None
        # This node's channels and server only (a process may host two views); channels live as long as it.
        self._foxglove = context = foxglove.Context()
        self._channels = {
            topic.name: foxglove.Channel(
                topic.name, message_encoding="cdr", context=context,
                schema=foxglove.Schema(name=topic.type, encoding="ros2msg",
                                       data=message_definition(topic.type).encode("utf-8")))
            for topic in topics.ALL
        }
        self._tf = FrameTransformsChannel(TF_TOPIC, context=context)
        try:
            self._server = foxglove.start_server(
                name=f"mm {NODE_NAME}", host=host, port=port, capabilities=[Capability.Time],
                server_listener=_Subscriptions(self._on_client_subscribe), context=context)
        except Exception as exc:  # foxglove-sdk raises its own error type when the address cannot be bound
            raise ConfigError("port", port, f"a TCP port free on {host} ({exc})") from exc
        for topic in topics.ALL:
            self.create_subscription(message_class(topic.type), topic.name, self._forwarder(topic),
                                     contract_qos(topic), raw=True)
        self.get_logger().info(f"serving {len(self._channels)} topics and {TF_TOPIC} on "
                               f"ws://{host}:{self._server.port} (Foxglove: Open connection > Foxglove WebSocket)")

    @property
    def port(self) -> int:
        """The TCP port the server listens on."""
        return 0 if self._server is None else self._server.port

    def _stamp_ns(self, raw: bytes) -> int:
        """Log time [ns] of a message that leads with its stamp (mm_description.runtime.stamps.cdr_stamp_ns); the
        latest /clock for an encapsulation other than plain CDR."""
        ns = cdr_stamp_ns(raw)
        return self._clock_ns if ns is None else ns

    def _forwarder(self, topic: topics.Topic) -> Callable[[bytes], None]:
        channel = self._channels[topic.name]
        if topic is topics.CLOCK:
            def on_clock(raw: bytes) -> None:
                self._clock_ns = self._stamp_ns(raw)
                if channel.has_sinks():
                    channel.log(raw, log_time=self._clock_ns)
                now = time.monotonic()
                if self._server is not None and now - self._last_time_broadcast >= TIME_PERIOD_S:
                    self._last_time_broadcast = now
                    self._server.broadcast_time(self._clock_ns)

            return on_clock
        if topic is topics.ROBOT_DESCRIPTION:
            def on_urdf(raw: bytes) -> None:
                self._urdf = raw
                channel.log(raw, log_time=self._clock_ns)
                self._tree = self._joint_tree(raw)
                if self._tf.has_sinks():
                    self._log_fixed_transforms()

            return on_urdf
        stamped = leads_with_stamp(message_definition(topic.type))
        to_tf = {topics.ODOM.name: self._odom_tf, topics.JOINT_STATES.name: self._joint_tf}.get(topic.name)

        def on_message(raw: bytes) -> None:
            if channel.has_sinks():  # nobody subscribed: nothing to send
                channel.log(raw, log_time=self._stamp_ns(raw) if stamped else self._clock_ns)
            if to_tf is not None and self._tf.has_sinks():
                to_tf(raw)

        return on_message

    def _joint_tree(self, raw: bytes) -> JointTree | None:
        """The joint tree of the URDF in a ``/robot_description`` message; None (and an error logged) if malformed."""
        try:
            return JointTree.from_urdf(_TYPESTORE.deserialize_cdr(raw, topics.ROBOT_DESCRIPTION.type).data)
        except ConfigError as exc:
            self.get_logger().error(f"no {TF_TOPIC} for this URDF: {exc}")
            return None

    def _log_fixed_transforms(self) -> None:
        """The fixed joints' transforms on the tf channel, stamped with the latest /clock."""
        tree = self._tree
        if tree is not None:
            self._tf.log(frame_transforms(tree.fixed_transforms(), self._clock_ns), log_time=self._clock_ns)

    def _odom_tf(self, raw: bytes) -> None:
        """``odom`` -> base frame from an ``/odom`` message: the pose of C, as the message gives it."""
        msg = _TYPESTORE.deserialize_cdr(raw, topics.ODOM.type)
        tree = self._tree
        if tree is not None and msg.child_frame_id != tree.root and not self._odom_child_warned:
            self._odom_child_warned = True
            self.get_logger().warning(f"{topics.ODOM.name} child_frame_id {msg.child_frame_id!r} is not the URDF's "
                                      f"root link {tree.root!r}: the robot model is not placed in "
                                      f"{msg.header.frame_id!r}")
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        transform = Transform(msg.header.frame_id, msg.child_frame_id, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
        stamp = self._stamp_ns(raw)
        self._tf.log(frame_transforms([transform], stamp), log_time=stamp)

    def _joint_tf(self, raw: bytes) -> None:
        """Every movable joint of the URDF named in a ``/joint_states`` message, at its position."""
        tree = self._tree
        if tree is None:
            return
        msg = _TYPESTORE.deserialize_cdr(raw, topics.JOINT_STATES.type)
        try:
            transforms = tree.joint_transforms(list(msg.name), list(msg.position))
        except ConfigError as exc:
            self.get_logger().warning(f"{topics.JOINT_STATES.name} skipped for {TF_TOPIC}: {exc}",
                                      throttle_duration_sec=5.0)
            return
        if transforms:
            stamp = self._stamp_ns(raw)
            self._tf.log(frame_transforms(transforms, stamp), log_time=stamp)

    def _on_client_subscribe(self, topic: str) -> None:
        """On the server's thread: a client that subscribes to the URDF gets the one message at once, one that
        subscribes to the tf channel the fixed joints (robot_state_publisher's transient-local /tf_static)."""
        urdf = self._urdf
        if topic == topics.ROBOT_DESCRIPTION.name and urdf is not None:
            self._channels[topic].log(urdf, log_time=self._clock_ns)
        elif topic == TF_TOPIC:
            self._log_fixed_transforms()

    def destroy_node(self) -> None:
        """Stop the server (clients are disconnected), close the channels, then destroy the node."""
        server, self._server = self._server, None
        if server is not None:
            server.stop()
        for channel in self._channels.values():
            channel.close()
        self._tf.close()
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    """Console script ``foxglove_view``: serve until SIGINT/SIGTERM."""
    return run_node(FoxgloveView, args)


if __name__ == "__main__":
    sys.exit(main())
