"""The controllers' input messages for a robot state and a reference, built as the bridge and the generator build them.

For topic-level tests that drive a controller node by hand: `/odom` and `/joint_states` with the bridge's own
builders (:mod:`mm_sim.conversions`), both references with the generator's (:mod:`mm_control.conversions`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from mm_control import conversions as conv
from mm_control.reference import Reference
from mm_description import topics
from mm_description.runtime.stamps import ns_to_stamp
from mm_sim import conversions as sim_conv


def sensor_messages(q: Sequence[float], nu: Sequence[float], stamp_ns: int, *,
                    wheel_angles: Sequence[float] = (0.0, 0.0),
                    wheel_rates: Sequence[float] = (0.0, 0.0)) -> tuple[Odometry, JointState]:
    """`/odom` and `/joint_states` stamped `stamp_ns` [ns] for q = [x, y, phi, q1, q2, q3] (6,) [m, rad] and
    nu = [v, w, q_r_dot] (5,) [m/s, rad/s]; the wheels at `wheel_angles` [rad] turning at `wheel_rates` [rad/s],
    zero applied effort."""
    q, nu = np.asarray(q, dtype=float), np.asarray(nu, dtype=float)
    stamp = ns_to_stamp(stamp_ns)
    odom = sim_conv.fill_odometry(sim_conv.odometry(), stamp, q[:3], nu[:2])
    joints = sim_conv.joint_state()
    joints.header.stamp = stamp
    joints.position = [float(v) for v in (*wheel_angles, *q[3:6])]
    joints.velocity = [float(v) for v in (*wheel_rates, *nu[2:5])]
    joints.effort = [0.0] * 5
    return odom, joints


def reference_messages(ref: Reference, stamp_ns: int) -> dict[str, Any]:
    """`/mm/reference/platform` and `/mm/reference/arm` of `ref`, stamped `stamp_ns` [ns]."""
    return {
        "/mm/reference/platform": conv.platform_reference_to_msg(ref.platform, stamp_ns, frame_id=topics.ODOM_FRAME),
        "/mm/reference/arm": conv.arm_reference_to_msg(ref.arm, stamp_ns, arm_joints=topics.ARM_JOINTS),
    }
