"""The view's tf of the URDF (mm_bringup.view.tf): joint motions about their axes, and the frames composed from
the URDF place the end effector where the project's forward kinematics does."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mm_bringup.view.tf import JointTree, Transform
from mm_description.errors import ConfigError
from mm_description.kinematics import end_effector
from mm_description.params import PAPER
from mm_description.topics import ARM_JOINTS, BASE_FRAME, ODOM_FRAME, WHEEL_JOINTS
from mm_description.urdf import end_effector_offset, generate_urdf

#: A two-joint URDF with a tilted origin and an oblique axis (rpy and axis not along a frame axis).
ROLL, PITCH, YAW = 0.3, -0.7, 1.9
AXIS = np.array([1.0, 2.0, -2.0]) / 3.0
URDF = f"""<?xml version="1.0"?>
<robot name="t">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="hinge" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0.1 -0.2 0.3" rpy="{ROLL} {PITCH} {YAW}"/><axis xyz="1 2 -2"/></joint>
  <joint name="slide" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0 0 0.5" rpy="{ROLL} {PITCH} {YAW}"/><axis xyz="0 0 2"/></joint>
</robot>
"""


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's rpy: Rz(yaw) Ry(pitch) Rx(roll), written out."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                              math.sin(yaw))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def _by_child(transforms: list[Transform]) -> dict[str, Transform]:
    return {t.child: t for t in transforms}


def test_a_joint_at_zero_is_its_origin_and_at_q_turns_its_child_about_the_axis_by_q() -> None:
    tree = JointTree.from_urdf(URDF)
    assert (tree.root, tree.movable) == ("a", ("hinge", "slide"))
    zero = _by_child(tree.joint_transforms(["hinge"], [0.0]))["b"].matrix()
    np.testing.assert_allclose(zero[:3, :3], _rpy_matrix(ROLL, PITCH, YAW), atol=1e-12)
    np.testing.assert_allclose(zero[:3, 3], [0.1, -0.2, 0.3], atol=1e-15)
    perpendicular = np.cross(AXIS, [0.0, 0.0, 1.0])
    perpendicular /= np.linalg.norm(perpendicular)
    for q in (0.4, -2.5, 3.0):
        moved = _by_child(tree.joint_transforms(["hinge"], [q]))["b"].matrix()
        motion = np.linalg.inv(zero) @ moved  # the joint's own motion, in the child frame at q = 0
        np.testing.assert_allclose(motion[:3, 3], 0.0, atol=1e-12)
        np.testing.assert_allclose(motion[:3, :3] @ AXIS, AXIS, atol=1e-12)  # the axis stays put
        turned = motion[:3, :3] @ perpendicular
        angle = math.atan2(float(np.dot(np.cross(perpendicular, turned), AXIS)), float(np.dot(perpendicular, turned)))
        assert angle == pytest.approx(q, abs=1e-12)  # right-handed about the axis, by q


def test_a_prismatic_joint_moves_its_child_along_the_axis_by_q_without_turning_it() -> None:
    tree = JointTree.from_urdf(URDF)
    zero, moved = (_by_child(tree.joint_transforms(["slide"], [q]))["c"].matrix() for q in (0.0, 0.25))
    np.testing.assert_allclose(moved[:3, :3], zero[:3, :3], atol=1e-12)
    np.testing.assert_allclose(moved[:3, 3] - zero[:3, 3], 0.25 * zero[:3, :3] @ [0.0, 0.0, 1.0], atol=1e-12)


def test_the_urdf_frames_put_the_end_effector_where_the_forward_kinematics_does() -> None:
    """odom -> base_link as the bridge writes /odom (pose of C, yaw phi), then the three arm joints of the URDF,
    then the tip offset: equal to mm_description.kinematics.end_effector for random q."""
    tree = JointTree.from_urdf(generate_urdf(PAPER))
    assert tree.root == BASE_FRAME
    assert set(tree.movable) == set(WHEEL_JOINTS + ARM_JOINTS)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = np.concatenate([rng.uniform(-3.0, 3.0, 2), rng.uniform(-math.pi, math.pi, 4)])
        x, y, phi = q[:3]
        odom = Transform(ODOM_FRAME, BASE_FRAME, (x, y, 0.0), (0.0, 0.0, math.sin(phi / 2), math.cos(phi / 2)))
        joints = _by_child(tree.joint_transforms(WHEEL_JOINTS + ARM_JOINTS, [0.3, -1.2, *q[3:6]]))
        pose = odom.matrix()
        for parent, link in zip(("base_link", "arm_link_1", "arm_link_2"), ("arm_link_1", "arm_link_2", "arm_link_3")):
            assert joints[link].parent == parent
            pose = pose @ joints[link].matrix()
        tip = pose @ np.array([*end_effector_offset(PAPER), 1.0])
        np.testing.assert_allclose(tip[:3], end_effector(q, PAPER), atol=1e-9)


def test_fixed_joints_are_their_origins_and_the_payload_sits_at_the_end_effector() -> None:
    params = dataclasses.replace(PAPER, payload_mass=0.2)
    tree = JointTree.from_urdf(generate_urdf(params))
    fixed = _by_child(tree.fixed_transforms())
    assert set(fixed) == {"caster_front_link", "caster_rear_link", "payload_link"}
    assert "payload_joint" not in tree.movable
    np.testing.assert_allclose(fixed["caster_front_link"].translation,
                               (params.caster_offset, 0.0, params.caster_radius))
    q_r = [0.5, 0.4, 0.9]
    joints = _by_child(tree.joint_transforms(ARM_JOINTS, q_r))
    pose = np.eye(4)
    for link in ("arm_link_1", "arm_link_2", "arm_link_3"):
        pose = pose @ joints[link].matrix()
    pose = pose @ fixed["payload_link"].matrix()
    np.testing.assert_allclose(pose[:3, 3], end_effector(np.array([0.0, 0.0, 0.0, *q_r]), params), atol=1e-9)


def test_names_the_urdf_does_not_move_are_skipped() -> None:
    tree = JointTree.from_urdf(URDF)
    assert [t.child for t in tree.joint_transforms(["elsewhere", "slide"], [1.0, 0.1])] == ["c"]
    assert tree.joint_transforms(["elsewhere"], [1.0]) == []


@pytest.mark.parametrize(("urdf", "field"), [
    (URDF.replace('type="prismatic"', 'type="floating"'), "joint 'slide' type"),
    (URDF.replace('<axis xyz="0 0 2"/>', '<axis xyz="0 0 0"/>'), "joint 'slide' axis xyz"),
    (URDF.replace('xyz="0 0 0.5"', 'xyz="0 0.5"'), "joint 'slide' origin xyz"),
    (URDF.replace('<child link="c"/>', '<child link="b"/>'), "joint child link"),
    (URDF.replace("<robot", "<robt").replace("</robot", "</robt"), "URDF root element"),
    (URDF[:-20], "URDF"),
])
def test_a_malformed_urdf_is_an_error_naming_the_field(urdf: str, field: str) -> None:
    with pytest.raises(ConfigError) as error:
        JointTree.from_urdf(urdf)
    assert error.value.field == field


def test_joint_positions_must_match_the_names_and_be_finite() -> None:
    tree = JointTree.from_urdf(URDF)
    with pytest.raises(ConfigError, match="position"):
        tree.joint_transforms(["hinge", "slide"], [0.1])
    with pytest.raises(ConfigError, match="finite"):
        tree.joint_transforms(["hinge"], [math.nan])
