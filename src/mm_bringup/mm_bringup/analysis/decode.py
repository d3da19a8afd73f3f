"""Decoding of this graph's bag messages into stamped arrays (no ROS: the `rosbags` type store).

:func:`decode_topic` turns the messages of one per-tick topic into their header stamps [ns] and one
row of SI values each (:data:`DECODERS`: which fields, in which order); :func:`gain_changes` reads the
gain changes the controllers report on /diagnostics. The alignment on the control ticks and the
paper's metrics: :mod:`mm_bringup.analysis.tracking`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys import Stores, get_typestore

from mm_bringup.analysis.columns import Columns, MessageColumns, Stack, TopicMessages, group_by_layout, payload_rows
from mm_description import topics as T
from mm_description.errors import MmError

Array = NDArray[np.float64]

_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class AnalysisError(MmError, ValueError):
    """The bag lacks what the analysis needs (a topic, or any common stamp)."""


def _atan2(y: Array, x: Array) -> Array:
    """atan2 of each pair, computed by ``math.atan2`` (libm): numpy's SIMD arctan2 may differ in the last bit."""
    return np.fromiter(map(math.atan2, y.tolist(), x.tolist()), dtype=float, count=len(y))


def _yaw(qz: Array, qw: Array, qx: Array, qy: Array) -> Array:
    """Heading phi [rad] of unit quaternions (rotation about z of the ZYX angles)."""
    return _atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _stamp_ns(m: Columns) -> NDArray[np.int64]:
    """header.stamp of each message [ns]."""
    return m.number("header.stamp.sec").astype(np.int64) * 1_000_000_000 + m.number("header.stamp.nanosec").astype(
        np.int64)


def _odom(m: Columns) -> Array:
    """nav_msgs/Odometry → x, y [m], phi [rad] in the pose frame; v [m/s], w [rad/s] in the child frame."""
    p, o, tw = "pose.pose.position.", "pose.pose.orientation.", "twist.twist."
    yaw = _yaw(m.number(o + "z"), m.number(o + "w"), m.number(o + "x"), m.number(o + "y"))
    return np.column_stack([m.number(p + "x"), m.number(p + "y"), yaw, m.number(tw + "linear.x"),
                            m.number(tw + "angular.z")])


def _joints(names: Iterable[str]) -> Callable[[Columns], Array]:
    """sensor_msgs/JointState → position, velocity, effort of each of `names` (NaN where absent)."""
    wanted = tuple(names)

    def decode(m: Columns) -> Array:
        index = {n: i for i, n in enumerate(m.strings("name"))}
        values = (m.numbers("position"), m.numbers("velocity"), m.numbers("effort"))
        nan = np.full(len(m), math.nan)
        out = []
        for n in wanted:
            i = index[n]
            out += [v[:, i] if v.shape[1] > i else nan for v in values]
        return np.column_stack(out)

    return decode


def _effort(m: Columns) -> Array:
    """sensor_msgs/JointState → its efforts [N m]."""
    return m.numbers("effort").astype(float)


def _multidof(m: Columns) -> Array:
    """First point of a MultiDOFJointTrajectory → x, y [m], phi [rad], v, w, v_dot, w_dot (SI)."""
    pt = "points[0]."
    tr, ve, ac = pt + "transforms[0].", pt + "velocities[0].", pt + "accelerations[0]."
    yaw = _yaw(m.number(tr + "rotation.z"), m.number(tr + "rotation.w"), m.number(tr + "rotation.x"),
               m.number(tr + "rotation.y"))
    return np.column_stack([m.number(tr + "translation.x"), m.number(tr + "translation.y"), yaw,
                            m.number(ve + "linear.x"), m.number(ve + "angular.z"),
                            m.number(ac + "linear.x"), m.number(ac + "angular.z")])


def _arm_ref(m: Columns) -> Array:
    """First point of a JointTrajectory → positions [rad], velocities [rad/s], accelerations [rad/s^2]."""
    pt = "points[0]."
    return np.hstack([m.numbers(pt + "positions"), m.numbers(pt + "velocities"), m.numbers(pt + "accelerations")])


def _point(m: Columns) -> Array:
    """geometry_msgs/PointStamped → x, y, z [m]."""
    return np.column_stack([m.number("point.x"), m.number("point.y"), m.number("point.z")])


#: Per topic: the decoder of its messages and the width of its rows.
DECODERS: dict[str, tuple[Callable[[Columns], Array], int]] = {
    T.GROUND_TRUTH_ODOM.name: (_odom, 5),
    T.ODOM.name: (_odom, 5),
    T.JOINT_STATES.name: (_joints(T.WHEEL_JOINTS + T.ARM_JOINTS), 15),
    T.GROUND_TRUTH_JOINT_STATES.name: (_joints(T.WHEEL_JOINTS + T.ARM_JOINTS), 15),
    T.REFERENCE_PLATFORM.name: (_multidof, 7),
    T.REFERENCE_ARM.name: (_arm_ref, 9),
    T.REFERENCE_END_EFFECTOR.name: (_point, 3),
    T.PLATFORM_DESIRED_VELOCITY.name: (_multidof, 7),
    T.WHEEL_EFFORT.name: (_effort, 2),
    T.ARM_EFFORT.name: (_effort, 3),
}


@dataclass(frozen=True)
class TopicSeries:
    """One topic decoded: its messages' header stamps [ns] and one row of values each (bag order)."""

    stamps_ns: NDArray[np.int64]
    rows: Array


def decode_topic(messages: TopicMessages, *, vectorized: bool = True) -> TopicSeries:
    """Stamps and rows (:data:`DECODERS`) of every message of one topic.

    `vectorized`: read the messages that share a byte layout as columns (:mod:`mm_bringup.analysis.columns`);
    False decodes each message with the general decoder (``rosbags``), as a reference. The
    messages the fast path cannot read go to the general decoder either way.

    Raises :class:`AnalysisError` for a message without the fields its row needs.
    """
    decoder, width = DECODERS[messages.topic]
    n = len(messages)
    stamps = np.zeros(n, dtype=np.int64)
    rows = np.full((n, width), math.nan)
    if vectorized:
        groups = group_by_layout(messages.buffer, messages.offsets, messages.sizes, messages.type, _TYPESTORE)
    else:
        groups = [(None, np.arange(n))]
    for layout, indices in groups:
        if layout is not None:
            payloads = payload_rows(messages.buffer, messages.offsets[indices], layout.size)
            parts = [(indices, Stack(layout, payloads))]
        else:  # one message at a time: each may have its own fields
            parts = [(indices[k:k + 1], MessageColumns([_TYPESTORE.deserialize_cdr(messages.data(int(i)),
                                                                                    messages.type)]))
                     for k, i in enumerate(indices)]
        for where, columns in parts:
            try:
                stamps[where] = _stamp_ns(columns)
                values = decoder(columns)
            except (KeyError, IndexError) as exc:
                stamp = int(stamps[where[0]])
                raise AnalysisError(f"malformed {messages.topic} message at stamp {stamp} ns: {exc!r}") from exc
            if values.shape != (len(where), width):
                raise AnalysisError(f"malformed {messages.topic} message at stamp {int(stamps[where[0]])} ns: "
                                    f"{values.shape[1]} values where the analysis reads {width}")
            rows[where] = values
    return TopicSeries(stamps_ns=stamps, rows=rows)


#: Key prefix of a gain change in a controller's /diagnostics status (mm_control.nodes.common.MmNode.finish_tick):
#: ``gain.<name>`` holds the new value and ``gain.<name>.old`` the one before, both JSON.
GAIN_PREFIX, OLD_SUFFIX = "gain.", ".old"


def gain_changes(messages: TopicMessages) -> list[dict[str, Any]]:
    """The gain changes that /diagnostics `messages` report, in bag order: each a dict with `t_s` (the stamp of the
    first tick computed with the new value [s]), `node`, `name`, `old` and `new` (a number, or a list for a matrix).

    Only messages whose bytes hold the prefix are decoded: the others cannot report a change.
    """
    changes: list[dict[str, Any]] = []
    marker = GAIN_PREFIX.encode()
    for i in range(len(messages)):
        data = messages.data(i)
        if marker not in data:
            continue
        msg = _TYPESTORE.deserialize_cdr(data, messages.type)
        t_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            for key, new in values.items():
                if not key.startswith(GAIN_PREFIX) or key.endswith(OLD_SUFFIX):
                    continue
                name = key[len(GAIN_PREFIX):]
                try:
                    old = json.loads(values.get(key + OLD_SUFFIX, "null"))
                    changes.append({"t_s": t_s, "node": status.name, "name": name, "old": old,
                                    "new": json.loads(new)})
                except json.JSONDecodeError as exc:
                    raise AnalysisError(f"malformed gain change {key} of {status.name} at {t_s:.6f} s: {exc}") from exc
    return changes
