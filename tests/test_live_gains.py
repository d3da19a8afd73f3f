"""Live gains at topic level: a platform_controller process takes a gain set through its set_parameters service
from its next tick on (its wheel torque is the library's with the new gain), refuses a bad value with a reason
naming the gain and its range, and reports the change on /diagnostics, which the bag analysis lists."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mm_bringup.analysis import decode, tracking
from mm_bringup.bag import BagWriter
from mm_bringup.analysis.columns import read_topics
from mm_description import topics
from mm_description.dynamics import Model
from mm_description.params import PAPER
from nav_msgs.msg import Odometry
from mm_bringup.testing import Peer, contract_qos, reference_messages, sensor_messages, start_nodes, stop_nodes
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, MultiDOFJointTrajectory

from mm_control import conversions as conv
from mm_control.gains import SCHEMA, PlatformGains, load_gains
from mm_control.platform import PlatformController
from mm_control.trajectory_file import load_trajectory

GAINS = load_gains()
TRAJ = load_trajectory("paper")
SEC = 1_000_000_000
NODE = "platform_controller"
INPUTS: dict[str, type] = {"/odom": Odometry, "/joint_states": JointState,
                           "/mm/reference/platform": MultiDOFJointTrajectory, "/mm/reference/arm": JointTrajectory}
OUTPUTS: dict[str, type] = {"/mm/platform/wheel_effort": JointState}


class GainPeer(Peer):
    """The peer of one platform_controller: its inputs, its wheel effort, every /diagnostics message as received
    (bytes, as the recorder stores them), and a client of its set_parameters service."""

    def __init__(self, domain: int) -> None:
        super().__init__("live_gains_test", domain, INPUTS, OUTPUTS)
        self.diagnostics_raw: list[bytes] = []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics_raw.append,
                                      contract_qos("/diagnostics"),
                                      raw=True)
        self.set_client = self.node.create_client(SetParameters, f"/{NODE}/set_parameters")
        self.get_client = self.node.create_client(GetParameters, f"/{NODE}/get_parameters")
        self.describe_client = self.node.create_client(DescribeParameters, f"/{NODE}/describe_parameters")

    def call(self, client: Any, request: Any, what: str) -> Any:
        """The answer of `client`'s service to `request`."""
        self.spin_until(client.service_is_ready, f"the {client.srv_name} service")
        future = client.call_async(request)
        self.spin_until(future.done, f"the answer to {what}")
        return future.result()

    def set_gain(self, name: str, value: Any) -> tuple[bool, str]:
        """Call set_parameters with one parameter (its ROS type that of `value`: 2 is an integer); its
        (successful, reason)."""
        msg: ParameterMsg = Parameter(name, value=value).to_parameter_msg()
        result = self.call(self.set_client, SetParameters.Request(parameters=[msg]), f"setting {name}").results[0]
        return result.successful, result.reason

    def get(self, name: str) -> Parameter:
        """The node's parameter `name`, through its get_parameters service."""
        value = self.call(self.get_client, GetParameters.Request(names=[name]), f"getting {name}").values[0]
        return Parameter.from_parameter_msg(ParameterMsg(name=name, value=value))

    def tick(self, t: float, seed: int) -> tuple[int, np.ndarray]:
        """Publish the inputs of one tick at `t` [s] (:func:`_inputs`), wait for its wheel effort; its stamp [ns]
        and the effort [N m]."""
        stamp = int(round(t * SEC))
        for topic, msg in _inputs(t, seed, stamp).items():
            self.pub[topic].publish(msg)
        self.spin_until(lambda: stamp in self.by_stamp("/mm/platform/wheel_effort"), f"wheel effort at {t} s")
        return stamp, np.array(self.by_stamp("/mm/platform/wheel_effort")[stamp].effort)


def _inputs(t: float, seed: int, stamp: int) -> dict[str, Any]:
    """/odom, /joint_states and both references at `t`: a state near the paper reference (seeded noise)."""
    rng = np.random.default_rng(seed)
    ref = TRAJ.reference(t)
    q = np.concatenate([ref.platform.q_v_r, ref.arm.q_r_des]) + rng.normal(0.0, 0.03, 6)
    nu = np.concatenate([ref.platform.V_ref, ref.arm.q_r_des_dot]) + rng.normal(0.0, 0.05, 5)
    odom, joints = sensor_messages(q, nu, stamp)
    return {"/odom": odom, "/joint_states": joints, **reference_messages(ref, stamp)}


def _library_torque(t: float, seed: int, stamp: int, law: PlatformController) -> np.ndarray:
    """The wheel torque of `law` on the converted inputs of :func:`_inputs`."""
    msgs = _inputs(t, seed, stamp)
    q_v, V = conv.odometry_from_msg(msgs["/odom"], frame_id=topics.ODOM_FRAME, child_frame_id=topics.BASE_FRAME)
    q_r, q_r_dot = conv.joint_state_from_msg(msgs["/joint_states"], arm_joints=topics.ARM_JOINTS,
                                             wheel_joints=topics.WHEEL_JOINTS)
    out = law.compute(np.concatenate([q_v, q_r]), np.concatenate([V, q_r_dot]),
                      conv.platform_reference_from_msg(msgs["/mm/reference/platform"], frame_id=topics.ODOM_FRAME),
                      conv.arm_reference_from_msg(msgs["/mm/reference/arm"], arm_joints=topics.ARM_JOINTS))
    return out.tau_v


def _law(K_dv: list[float] | None = None, **kinematic: float) -> PlatformController:
    """The library's platform law with the shipped gains but `K_dv` and `kinematic` (kx, k1, k2)."""
    platform = GAINS.platform if K_dv is None else PlatformGains(K_dv=K_dv)
    return PlatformController(Model(PAPER), kinematic=dataclasses.replace(GAINS.kinematic, **kinematic),
                              platform=platform, arm=GAINS.arm)


@pytest.fixture
def peer(ros_domain: int) -> Iterator[GainPeer]:
    # diagnostics_period is long: the only /diagnostics at a tick is the gain change's (plus idle reports)
    procs = start_nodes({NODE: []}, ros_domain, params=("diagnostics_period:=100000",))
    p = GainPeer(ros_domain)
    try:
        yield p
    finally:
        p.close()
        outputs = stop_nodes(procs)
        assert procs[NODE].returncode == 0, outputs[NODE]
        assert "Traceback" not in outputs[NODE], outputs[NODE]


def _gain_reports(raw: list[bytes]) -> list[tuple[int, dict[str, str]]]:
    """(stamp [ns], values) of every "gains changed" status among the received /diagnostics."""
    from rclpy.serialization import deserialize_message

    reports = []
    for data in raw:
        msg = deserialize_message(data, DiagnosticArray)
        for status in msg.status:
            if status.name == NODE and status.message == "gains changed":
                reports.append((conv.stamp_to_ns(msg.header.stamp), {kv.key: kv.value for kv in status.values}))
    return reports


def test_a_gain_set_live_drives_the_next_tick_and_is_reported_and_a_bad_one_is_refused(
        peer: GainPeer, tmp_path: Path) -> None:
    p = peer
    p.wait_matched(list(INPUTS), list(OUTPUTS))
    t0, t1, t2, t3 = 5.0, 5.002, 5.004, 5.006

    stamp0, tau0 = p.tick(t0, 0)
    np.testing.assert_allclose(tau0, _library_torque(t0, 0, stamp0, _law()), rtol=1e-12, atol=1e-14)

    assert p.set_gain("kx", 2.0) == (True, "")
    stamp1, tau1 = p.tick(t1, 1)
    np.testing.assert_allclose(tau1, _library_torque(t1, 1, stamp1, _law(kx=2.0)), rtol=1e-12, atol=1e-14)
    assert not np.allclose(tau1, _library_torque(t1, 1, stamp1, _law()), rtol=1e-6), "kx does not change the torque"

    # refused: 0 and a negative value (outside the descriptor's range, which starts at the smallest positive
    # double), an indefinite matrix, a model parameter; the gain stays 2.0
    for bad in (0.0, -1.0):
        ok, reason = p.set_gain("kx", bad)
        assert not ok and "kx" in reason and "Min: 5e-324" in reason and f"Max: {SCHEMA['kx'].upper}" in reason, reason
    ok, reason = p.set_gain("K_dv", [1.0, 2.0, 2.0, 1.0])
    assert not ok and "K_dv" in reason and "smallest eigenvalue" in reason and "> 0" in reason, reason
    ok, reason = p.set_gain("model.d", 0.2)
    assert not ok and "read-only" in reason and "model.d" in reason, reason
    stamp2, tau2 = p.tick(t2, 2)
    np.testing.assert_allclose(tau2, _library_torque(t2, 2, stamp2, _law(kx=2.0)), rtol=1e-12, atol=1e-14)

    assert p.set_gain("K_dv", [5.0, 0.2]) == (True, "")
    stamp3, tau3 = p.tick(t3, 3)
    np.testing.assert_allclose(tau3, _library_torque(t3, 3, stamp3, _law(kx=2.0, K_dv=[5.0, 0.2])), rtol=1e-12,
                               atol=1e-14)

    # /diagnostics: one report per change, stamped with the first tick that used it, new and old values
    p.spin_until(lambda: len(_gain_reports(p.diagnostics_raw)) >= 2, "both gain-change reports")
    reports = _gain_reports(p.diagnostics_raw)
    assert [stamp for stamp, _ in reports] == [stamp1, stamp3]
    assert (reports[0][1]["gain.kx"], reports[0][1]["gain.kx.old"]) == ("2.0", "1.5")
    assert (reports[1][1]["gain.K_dv"], reports[1][1]["gain.K_dv.old"]) == ("[5.0, 0.2]", "[3.9, 0.09]")
    assert "gain.K_dv" not in reports[0][1] and "gain.kx" not in reports[1][1]

    # the bag analysis lists them from the recorded /diagnostics (the received bytes, as the recorder stores them)
    bag = tmp_path / "bag"
    with BagWriter(bag) as writer:
        for k, data in enumerate(p.diagnostics_raw):
            writer.write(topics.DIAGNOSTICS.name, topics.DIAGNOSTICS.type, data, k + 1)
    changes = decode.gain_changes(read_topics(bag, topics=[topics.DIAGNOSTICS.name])[topics.DIAGNOSTICS.name])
    assert changes == [{"t_s": pytest.approx(t1, abs=1e-12), "node": NODE, "name": "kx", "old": 1.5, "new": 2.0},
                       {"t_s": pytest.approx(t3, abs=1e-12), "node": NODE, "name": "K_dv", "old": [3.9, 0.09],
                        "new": [5.0, 0.2]}]
    assert json.loads(json.dumps(changes)) == changes  # metrics.json holds them as they are
    assert tracking.format_gain_change(changes[0]) == f"t = {t1:.4f} s  {NODE}  kx: 1.5 -> 2.0"


def test_gains_are_taken_as_ros_users_type_them_and_described_as_checked(peer: GainPeer) -> None:
    p = peer
    assert p.set_gain("kx", 2) == (True, "")  # ros2 param set /platform_controller kx 2: an integer
    kx = p.get("kx")
    assert (kx.type_, kx.value) == (Parameter.Type.DOUBLE, 2.0)
    assert p.set_gain("K_dv", [5, 1]) == (True, "")  # a list of integers for a matrix gain's diagonal
    K_dv = p.get("K_dv")
    assert (K_dv.type_, list(K_dv.value)) == (Parameter.Type.DOUBLE_ARRAY, [5.0, 1.0])
    assert not p.set_gain("kx", "2")[0]  # a string stays a type error

    kx_d, K_dv_d = p.call(p.describe_client, DescribeParameters.Request(names=["kx", "K_dv"]), "the descriptors"
                          ).descriptors
    upper = SCHEMA["kx"].upper
    (scalar_range,) = kx_d.floating_point_range
    assert (scalar_range.from_value, scalar_range.to_value) == (5e-324, upper)  # (0, upper]: its smallest value
    assert kx_d.additional_constraints == SCHEMA["kx"].allowed and "> 0" in kx_d.additional_constraints
    # a matrix gain bounds its eigenvalues, not its entries: no range; its constraints say the rule
    assert not K_dv_d.floating_point_range and K_dv_d.additional_constraints == SCHEMA["K_dv"].allowed
    assert p.set_gain("K_dv", [2.0, -1.0, -1.0, 2.0]) == (True, "")  # an entry < 0, eigenvalues 1 and 3

    # what the descriptor's range allows is what the node accepts, at both ends, as integers too
    for value in (0, 0.0, -1.0, 5e-324, 1e-9, 1, upper, float(np.nextafter(upper, np.inf)), 2 * upper):
        ok, reason = p.set_gain("kx", value)
        assert ok == (scalar_range.from_value <= value <= scalar_range.to_value), (value, reason)
        if not ok:
            assert "kx" in reason, reason


def _still_run(n: int, gain_changes: list[dict[str, Any]]) -> tracking.RunData:
    """A run of `n` ticks at rest on the reference (all errors zero) with the given gain changes."""
    z = np.zeros
    return tracking.RunData(t=np.arange(n) * 0.002, gt_odom=z((n, 5)), odom=z((n, 5)), gt_joints=z((n, 15)),
                            joints=z((n, 15)), ref_platform=z((n, 7)), ref_arm=z((n, 9)), V_des=z((n, 7)),
                            ee_des=z((n, 3)), wheel_effort=z((n, 2)), arm_effort=z((n, 3)), gain_changes=gain_changes)


def test_metrics_and_report_list_the_gain_changes_only_when_there_are_some(tmp_path: Path) -> None:
    change = {"t_s": 0.004, "node": NODE, "name": "kx", "old": 1.5, "new": 2.0}
    metrics = tracking.compute_metrics(_still_run(10, [change]))
    assert metrics["gain_changes"] == [change]
    tracking.write_report(metrics, tmp_path / "report.md")
    assert f"t = 0.0040 s  {NODE}  kx: 1.5 -> 2.0" in (tmp_path / "report.md").read_text(encoding="utf-8")

    quiet = tracking.compute_metrics(_still_run(10, []))
    assert "gain_changes" not in quiet
    tracking.write_report(quiet, tmp_path / "quiet.md")
    assert "Gain changes" not in (tmp_path / "quiet.md").read_text(encoding="utf-8")
