"""The robot's frames as tf carries them, for the live view: the URDF's joints at given positions (no ROS).

What robot_state_publisher computes from ``/robot_description`` and ``/joint_states``: each joint of the URDF is
the transform of its child link in its parent link, its origin (xyz [m], fixed-axis roll-pitch-yaw rpy [rad])
then its motion by the joint position q: a rotation by q [rad] about the unit axis (revolute, continuous), a
translation by q [m] along it (prismatic), none (fixed). With the pose of the root link in ``odom`` from
``/odom`` they place every link in ``odom`` (docs/foxglove.md).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET  # the stdlib's usual alias
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from mm_description.errors import ConfigError

Array = NDArray[np.float64]

#: Joint types whose position moves the child link, and the one that does not. Others (floating, planar) are
#: not supported: robot_state_publisher does not drive them from /joint_states either.
MOVABLE_TYPES = ("revolute", "continuous", "prismatic")
FIXED_TYPE = "fixed"
#: Source named in the errors of :meth:`JointTree.from_urdf`.
SOURCE = "robot_description"


@dataclass(frozen=True)
class Transform:
    """Pose of frame `child` in frame `parent`: the child's origin [m] and axes (unit quaternion x, y, z, w)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]

    def matrix(self) -> Array:
        """The 4x4 homogeneous transform that maps a point in `child` to `parent`."""
        out = np.eye(4)
        out[:3, :3] = Rotation.from_quat(self.rotation).as_matrix()
        out[:3, 3] = self.translation
        return out


@dataclass(frozen=True)
class Joint:
    """One URDF joint: its `origin` (translation `xyz` [m] and rotation, child link at q = 0 in the parent link)
    and its unit `axis` in the child link."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    origin: Rotation
    axis: tuple[float, float, float]


def _vector(element: ET.Element | None, attribute: str, default: tuple[float, float, float], field: str
            ) -> tuple[float, float, float]:
    text = None if element is None else element.get(attribute)
    if text is None:
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ConfigError(field, text, "three finite numbers", source=SOURCE)
    return values  # type: ignore[return-value]


def _joint(element: ET.Element) -> Joint:
    name = element.get("name", "")
    kind = element.get("type", "")
    if kind not in (FIXED_TYPE, *MOVABLE_TYPES):
        raise ConfigError(f"joint {name!r} type", kind, ", ".join((FIXED_TYPE, *MOVABLE_TYPES)), source=SOURCE)
    links = {}
    for end in ("parent", "child"):
        tag = element.find(end)
        links[end] = "" if tag is None else tag.get("link", "")
        if not links[end]:
            raise ConfigError(f"joint {name!r} {end} link", links[end], "a link name", source=SOURCE)
    origin = element.find("origin")
    xyz = _vector(origin, "xyz", (0.0, 0.0, 0.0), f"joint {name!r} origin xyz")
    rpy = _vector(origin, "rpy", (0.0, 0.0, 0.0), f"joint {name!r} origin rpy")
    axis = np.asarray(_vector(element.find("axis"), "xyz", (1.0, 0.0, 0.0), f"joint {name!r} axis xyz"))
    norm = float(np.linalg.norm(axis))
    if kind != FIXED_TYPE and norm == 0.0:
        raise ConfigError(f"joint {name!r} axis xyz", "0 0 0", "a non-zero vector", source=SOURCE)
    unit = axis / norm if norm > 0.0 else axis
    # URDF rpy: roll about the parent's x, then pitch about its y, then yaw about its z (extrinsic x-y-z).
    return Joint(name, kind, links["parent"], links["child"], xyz, Rotation.from_euler("xyz", rpy),
                 (float(unit[0]), float(unit[1]), float(unit[2])))


class JointTree:
    """The joints of one URDF: its root link, the fixed joints' transforms, the movable joints' at positions q."""

    def __init__(self, joints: Sequence[Joint], links: Sequence[str]) -> None:
        children = [j.child for j in joints]
        twice = sorted({c for c in children if children.count(c) > 1})
        if twice:
            raise ConfigError("joint child link", twice[0], "each link the child of one joint at most", source=SOURCE)
        roots = [link for link in links if link not in children]
        if len(roots) != 1:
            raise ConfigError("root link", roots, "exactly one link that is no joint's child", source=SOURCE)
        #: The link no joint moves: the frame /odom's child_frame_id must name.
        self.root = roots[0]
        self.joints = tuple(joints)
        movable = [j for j in joints if j.kind in MOVABLE_TYPES]
        #: Names of the movable joints, in URDF order.
        self.movable = tuple(j.name for j in movable)
        # name -> (joint, origin quaternion x y z w, axis in the parent link): what each position needs.
        self._motion = {j.name: (j, tuple(j.origin.as_quat().tolist()), tuple(j.origin.apply(j.axis).tolist()))
                        for j in movable}
        self._fixed = tuple(Transform(j.parent, j.child, j.xyz, tuple(float(v) for v in j.origin.as_quat()))
                            for j in joints if j.kind == FIXED_TYPE)  # type: ignore[arg-type]

    @classmethod
    def from_urdf(cls, text: str) -> JointTree:
        """The tree of URDF `text` (a ``<robot>`` document). Raises :class:`ConfigError` naming the field at fault.

        Parsed with the stdlib's ElementTree: urdf_parser_py and yourdfpy are not installed, and Pinocchio's model
        merges fixed joints and has no per-joint parent -> child transform as tf needs it."""
        try:
            robot = ET.fromstring(text.encode("utf-8"))
        except ET.ParseError as exc:
            raise ConfigError("URDF", f"{text[:40]}...", f"well-formed XML ({exc})", source=SOURCE) from exc
        if robot.tag != "robot":
            raise ConfigError("URDF root element", robot.tag, "robot", source=SOURCE)
        links = [link.get("name", "") for link in robot.findall("link")]
        return cls([_joint(j) for j in robot.findall("joint")], links)

    def fixed_transforms(self) -> list[Transform]:
        """The fixed joints' transforms (what robot_state_publisher sends once on /tf_static)."""
        return list(self._fixed)

    def joint_transforms(self, names: Sequence[str], positions: Sequence[float]) -> list[Transform]:
        """The transforms of the movable joints named in `names`, at `positions` (JointState's name and position:
        [rad] for revolute and continuous joints, [m] for prismatic ones). Names the URDF does not move are
        skipped, as robot_state_publisher skips them. Raises :class:`ConfigError` if the lengths differ or a
        position is not finite."""
        if len(positions) != len(names):
            raise ConfigError("position", f"{len(positions)} values", f"one per name ({len(names)})",
                              source="joint_states")
        out = []
        for name, position in zip(names, positions):
            if name not in self._motion:
                continue
            q = float(position)
            if not math.isfinite(q):
                raise ConfigError(f"position of {name}", q, "a finite number", source="joint_states")
            joint, origin, axis_in_parent = self._motion[name]
            # Child in parent = origin (translation xyz, rotation R_o) then the motion: R = R_o rot(axis, q) and
            # t = xyz for a revolute joint; R = R_o and t = xyz + q R_o axis for a prismatic one.
            if joint.kind == "prismatic":
                xyz = tuple(p + q * a for p, a in zip(joint.xyz, axis_in_parent))
                rotation = origin
            else:
                s = math.sin(0.5 * q)
                turn = (joint.axis[0] * s, joint.axis[1] * s, joint.axis[2] * s, math.cos(0.5 * q))
                xyz, rotation = joint.xyz, _quaternion_product(origin, turn)
            out.append(Transform(joint.parent, joint.child, xyz, rotation))  # type: ignore[arg-type]
        return out


# Written out: scipy's Rotation costs about 0.2 ms a call here (array-API dispatch), and /joint_states comes at
# 500 Hz; the product of two quaternions is sixteen products.
def _quaternion_product(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """The Hamilton product a b of quaternions given as (x, y, z, w): the rotation b, then a."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)
