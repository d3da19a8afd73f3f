"""The PyBullet plant: the URDF robot on a ground plane, wheels held by friction contacts.

World: DIRECT mode (headless), gravity 9.81 m/s^2, explicit fixed-step stepping (default 2 kHz),
``deterministicOverlappingPairs``; a static plane (a PyBullet GEOM_PLANE collision shape at z = 0,
friction 1). The robot is ``generate_urdf(params)`` loaded from a temporary file with the URDF's
inertias; link damping is set to zero (PyBullet's default is 0.04). The two driven wheels carry
friction ``contact.wheel_friction``; the ball casters are frictionless (lateral, rolling and spinning
friction 0), so the nonholonomic constraint comes from the wheel contacts alone. PyBullet's default
velocity motors are disabled (VELOCITY_CONTROL with force 0); all five actuators are TORQUE_CONTROL.

Reflected rotor inertia (armature). PyBullet has no armature term, and feeding back
-J_a q_ddot explicitly is unstable when J_a = 4e-3 kg m^2 dwarfs the link inertia (2.66e-4 for
link 1). So:

- Wheels: a wheel is a leaf link spinning about its own joint axis (y of its inertial frame), so
  adding ``wheel_armature`` to the wheel link's I_yy is exact for the planar motion (it adds
  J_a (theta_dot + chassis pitch rate)^2 / 2 to the kinetic energy; the pitch rate is zero on flat
  ground).
- Arm: each servo gets a virtual rotor, a link of inertia ``servo_armature`` about its revolute axis
  on a separate, fixed-base, collision-free multibody, coupled to the arm joint by a JOINT_GEAR
  constraint (q_dot_joint - q_dot_rotor = 0, ratio -1, solved implicitly with the contacts by the
  constraint solver). This adds J_a to the joint's diagonal of M and nothing else, which is exactly
  Pinocchio's armature; the rotor's reaction goes to the world, as in the diagonal model (the true
  cross term with the stator is J_rotor x 200 = 2e-5 kg m^2, negligible).

The servos' load-dependent friction (:func:`mm_sim.actuators.load_friction`) needs each arm joint's external
torque at every physics step: it is the reduced model's bias (:func:`mm_sim.actuators.external_torques`) at
PyBullet's joint angles and rates, with the platform's v and w from the wheel rates (rolling without slip).
"""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pybullet as pb

from mm_description import kinematics as kin
from mm_description.dynamics import Model
from mm_description.params import GRAVITY, RobotParams
from mm_description.topics import ARM_JOINTS, WHEEL_JOINTS
from mm_description.urdf import generate_urdf
from mm_sim.actuators import Actuators, external_torques
from mm_sim.config import ActuatorConfig, ContactConfig
from mm_sim.plant import Array, PlantError, Truth, substeps

CASTER_LINKS = ("caster_front_link", "caster_rear_link")


_WHEEL_LINK = re.compile(r'(<link name="wheel_(?:right|left)_link">.*?</link>)', re.S)
_COLLISION_CYLINDER = re.compile(
    r'(<collision>.*?<geometry>)<cylinder radius="([^"]+)" length="[^"]+"/>(</geometry>)', re.S)


def point_contact_wheels(urdf: str) -> str:
    """The URDF with each driven wheel's collision cylinder replaced by a sphere of the same radius.

    The paper's rolling constraint is a point contact. PyBullet turns a URDF cylinder into a convex
    polygon hull (the wheel bumps as it rolls) whose line contact with the floor gives two edge
    contacts; their scrubbing resisted turning in place by about 40 % against the exact model. A
    sphere bolted to the wheel's revolute joint touches the floor at one point, rolls about the axle
    only, and its lateral friction enforces the no-slip constraint. Visual geometry and inertia are
    untouched.
    """
    count = 0

    def wheel(match: re.Match[str]) -> str:
        nonlocal count
        new, n = _COLLISION_CYLINDER.subn(r'\1<sphere radius="\2"/>\3', match.group(1))
        count += n
        return new

    out = _WHEEL_LINK.sub(wheel, urdf)
    if count != 2:
        raise PlantError(f"expected two wheel collision cylinders in the URDF, found {count}")
    return out


def _floats(a: Array) -> list[float]:
    """The elements of `a` as Python floats, the same values (a float64 array's ``tolist``, else one by one)."""
    return a.tolist() if isinstance(a, np.ndarray) and a.dtype.char == "d" else [float(v) for v in a]


class PyBulletPlant:
    """The robot in a PyBullet world (see the module docstring for the physics choices).

    `physics_dt`: fixed physics step [s]. `contact`: wheel friction and solver iterations.
    """

    def __init__(self, params: RobotParams, actuators: ActuatorConfig, *, contact: ContactConfig | None = None,
                 physics_dt: float = 1.0 / 2000.0) -> None:
        self.params = params
        self.physics_dt = float(physics_dt)
        self.contact = contact or ContactConfig()
        self.actuators = Actuators(params, actuators, physics_dt=self.physics_dt)
        self._armature = actuators.armature
        #: The reduced model the external torques come from, when the friction needs them.
        self.model = Model(params, armature=actuators.armature) if self.actuators.load_dependent else None
        self._E = kin.wheel_map(params.r, params.L)
        self._cid = pb.connect(pb.DIRECT)
        if self._cid < 0:
            raise PlantError("could not connect to PyBullet in DIRECT mode")
        try:
            self._build()
        except Exception:
            pb.disconnect(self._cid)
            raise
        self._tau_m: list[float] = [0.0] * 5  # motor torques of the last physics step [N m]
        self._k = 0
        self._phi = 0.0
        self._rates: list[float] = []  # the joint rates state() read [rad/s] ...
        self._rates_k = -1  # ... at this physics step (-1: none)

    # -- construction -------------------------------------------------------------------------------

    def _build(self) -> None:
        c = self._cid
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=self.physics_dt, numSubSteps=0,
                                     numSolverIterations=self.contact.solver_iterations,
                                     deterministicOverlappingPairs=1, physicsClientId=c)
        plane_shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.plane = pb.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=plane_shape, physicsClientId=c)
        pb.changeDynamics(self.plane, -1, lateralFriction=1.0, restitution=0.0, physicsClientId=c)
        with tempfile.TemporaryDirectory(prefix="mm_sim_") as tmp:
            path = Path(tmp) / "mm_robot.urdf"
            path.write_text(point_contact_wheels(generate_urdf(self.params)), encoding="utf-8")
            self.body = pb.loadURDF(str(path), useFixedBase=False, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                                    physicsClientId=c)
        n = pb.getNumJoints(self.body, physicsClientId=c)
        infos = [pb.getJointInfo(self.body, j, physicsClientId=c) for j in range(n)]
        joint_index = {info[1].decode(): j for j, info in enumerate(infos)}
        link_index = {info[12].decode(): j for j, info in enumerate(infos)}
        self._wheels = [joint_index[name] for name in WHEEL_JOINTS]
        self._arm = [joint_index[name] for name in ARM_JOINTS]
        self._act = self._wheels + self._arm
        movable = [j for j, info in enumerate(infos) if info[2] != pb.JOINT_FIXED]
        pb.setJointMotorControlArray(self.body, movable, pb.VELOCITY_CONTROL, forces=[0.0] * len(movable),
                                     physicsClientId=c)
        for link in range(-1, n):
            pb.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                              restitution=0.0, physicsClientId=c)
        for j in self._wheels:
            pb.changeDynamics(self.body, j, lateralFriction=self.contact.wheel_friction, rollingFriction=0.0,
                              spinningFriction=0.0, physicsClientId=c)
            if self._armature:
                ixx, iyy, izz = pb.getDynamicsInfo(self.body, j, physicsClientId=c)[2]
                pb.changeDynamics(self.body, j, localInertiaDiagonal=[ixx, iyy + self.params.wheel_armature, izz],
                                  physicsClientId=c)
        for name in CASTER_LINKS:
            pb.changeDynamics(self.body, link_index[name], lateralFriction=0.0, rollingFriction=0.0,
                              spinningFriction=0.0, physicsClientId=c)
        # the base's centre of mass from C, in the base frame [m]
        self._com_offset: tuple[float, float, float] = tuple(pb.getDynamicsInfo(self.body, -1, physicsClientId=c)[3])
        self.rotors: int | None = None
        if self._armature:
            self._build_rotors()

    def _build_rotors(self) -> None:
        c, n, Ja = self._cid, len(ARM_JOINTS), self.params.servo_armature
        self.rotors = pb.createMultiBody(
            baseMass=0.0, basePosition=[0.0, 0.0, -10.0],
            linkMasses=[1.0e-3] * n, linkCollisionShapeIndices=[-1] * n, linkVisualShapeIndices=[-1] * n,
            linkPositions=[[0.1 * i, 0.0, 0.0] for i in range(n)], linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkInertialFramePositions=[[0.0, 0.0, 0.0]] * n,
            linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_REVOLUTE] * n, linkJointAxis=[[0.0, 0.0, 1.0]] * n,
            physicsClientId=c,
        )
        pb.setJointMotorControlArray(self.rotors, list(range(n)), pb.VELOCITY_CONTROL, forces=[0.0] * n,
                                     physicsClientId=c)
        for j, arm_joint in enumerate(self._arm):
            pb.changeDynamics(self.rotors, j, localInertiaDiagonal=[Ja, Ja, Ja], linearDamping=0.0,
                              angularDamping=0.0, jointDamping=0.0, physicsClientId=c)
            gear = pb.createConstraint(self.body, arm_joint, self.rotors, j, pb.JOINT_GEAR, [0.0, 0.0, 1.0],
                                       [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)
            pb.changeConstraint(gear, gearRatio=-1.0, maxForce=1.0e4, erp=0.0, physicsClientId=c)

    # -- the Plant interface --------------------------------------------------------------------------

    def reset(self, q0: Array, nu0: Array | None = None) -> None:
        """Rebuild the world (so that contact caches and solver warm starts cannot leak from an
        earlier run: two runs from one reset are bit-identical), then place the robot."""
        self._build()
        self.actuators.reset()
        c = self._cid
        q0 = np.asarray(q0, dtype=float).reshape(6)
        nu0 = np.zeros(5) if nu0 is None else np.asarray(nu0, dtype=float).reshape(5)
        x, y, phi = float(q0[0]), float(q0[1]), float(q0[2])
        orn = pb.getQuaternionFromEuler([0.0, 0.0, phi])
        R = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        p_C = np.array([x, y, 0.0])
        pb.resetBasePositionAndOrientation(self.body, (p_C + R @ self._com_offset).tolist(), orn, physicsClientId=c)
        q_dot_v = kin.S(phi, self.params.d) @ nu0[:2]
        omega = np.array([0.0, 0.0, q_dot_v[2]])
        v_com = np.array([q_dot_v[0], q_dot_v[1], 0.0]) + np.cross(omega, R @ self._com_offset)
        pb.resetBaseVelocity(self.body, v_com.tolist(), omega.tolist(), physicsClientId=c)
        wheel_rates = self._E @ nu0[:2]
        for k, j in enumerate(self._wheels):
            pb.resetJointState(self.body, j, 0.0, float(wheel_rates[k]), physicsClientId=c)
        for k, j in enumerate(self._arm):
            pb.resetJointState(self.body, j, float(q0[3 + k]), float(nu0[2 + k]), physicsClientId=c)
            if self.rotors is not None:
                pb.resetJointState(self.rotors, k, float(q0[3 + k]), float(nu0[2 + k]), physicsClientId=c)
        self._phi = phi
        self._k = 0
        self._tau_m = [0.0] * 5
        self._rates_k = -1

    def step(self, tau_wheels: Array, tau_arm: Array, dt: float) -> None:
        # Per physics step: the joint rates (one getJointStates, but for a first step right after state()), the
        # actuator model on plain floats, the joint torques (one setJointMotorControlArray), the step.
        # stepSimulation is most of it.
        n = substeps(dt, self.physics_dt)
        c, body, act, actuators = self._cid, self.body, self._act, self.actuators
        tau_cmd = _floats(tau_wheels) + _floats(tau_arm)  # [R, L, q1, q2, q3] [N m]
        torque = pb.TORQUE_CONTROL
        tau_m = self._tau_m
        # The first step's rates: those state() read at this physics step if it did (the same world, unchanged).
        omega = self._rates if self._rates_k == self._k else None
        for _ in range(n):
            if self.model is not None:  # the external torques need the angles too
                states = pb.getJointStates(body, act, physicsClientId=c)
                omega = [s[1] for s in states]
                tau_m, tau_joint = actuators.joint_torque(tau_cmd, omega, self._external_torques(states))
            else:
                if omega is None:
                    omega = [s[1] for s in pb.getJointStates(body, act, physicsClientId=c)]
                tau_m, tau_joint = actuators.joint_torque(tau_cmd, omega)
            pb.setJointMotorControlArray(body, act, torque, forces=tau_joint, physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
            omega = None
        self._tau_m = tau_m
        self._k += n

    def _external_torques(self, states: list[tuple[float, float, object, float]]) -> list[float]:
        """The joints' external torques [N m] (:func:`external_torques`) at the joint `states` of getJointStates."""
        (_, rR, _, _), (_, rL, _, _), (a1, r1, _, _), (a2, r2, _, _), (a3, r3, _, _) = states
        nu = np.concatenate((kin.platform_velocity([rR, rL], self.params), [r1, r2, r3]))
        return external_torques(self.model.terms_nu(np.array([0.0, 0.0, self._phi, a1, a2, a3]), nu), nu)

    def state(self) -> Truth:
        c = self._cid
        pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=c)
        lin, ang = pb.getBaseVelocity(self.body, physicsClientId=c)
        R = pb.getMatrixFromQuaternion(orn)  # base frame -> world, row-major 3x3
        ox, oy, oz = self._com_offset
        # offset = R com_offset: from C to the base's centre of mass, in the world [m]
        offset = (R[0] * ox + R[1] * oy + R[2] * oz, R[3] * ox + R[4] * oy + R[5] * oz,
                  R[6] * ox + R[7] * oy + R[8] * oz)
        x_C, y_C = pos[0] - offset[0], pos[1] - offset[1]
        # v_C = v_com - omega x offset (the z component is not needed)
        wx, wy, wz = ang
        vx_C = lin[0] - (wy * offset[2] - wz * offset[1])
        vy_C = lin[1] - (wz * offset[0] - wx * offset[2])
        yaw = math.atan2(R[3], R[0])
        self._phi += math.remainder(yaw - self._phi, 2.0 * math.pi)  # continuous heading
        phi = self._phi
        cphi, sphi = math.cos(phi), math.sin(phi)
        # (angle, rate, reaction, applied torque) of R, L, q1, q2, q3
        (aR, rR, _, _), (aL, rL, _, _), (a1, r1, _, _), (a2, r2, _, _), (a3, r3, _, _) = pb.getJointStates(
            self.body, self._act, physicsClientId=c)
        if not all(map(math.isfinite, (x_C, y_C, aR, aL, a1, a2, a3, rR, rL, r1, r2, r3))):
            raise PlantError(f"PyBullet state became non-finite at t = {self._k * self.physics_dt:.6f} s")
        self._rates, self._rates_k = [rR, rL, r1, r2, r3], self._k
        # one array, the fields views of it (one numpy call instead of six)
        v = np.array([x_C, y_C, phi, a1, a2, a3, cphi * vx_C + sphi * vy_C, wz, r1, r2, r3, aR, aL, rR, rL,
                      *self._tau_m])
        return Truth(t=self._k * self.physics_dt, q=v[0:6], V=v[6:8], q_r_dot=v[8:11], wheel_angles=v[11:13],
                     wheel_rates=v[13:15], tau_motor=v[15:20],
                     lateral_speed=-sphi * vx_C + cphi * vy_C - self.params.d * wz)

    @property
    def saturations(self) -> int:
        return self.actuators.saturations

    def close(self) -> None:
        """Disconnect from PyBullet (idempotent)."""
        if self._cid >= 0:
            try:
                pb.disconnect(self._cid)
            except pb.error:
                pass
            self._cid = -1

    def __del__(self) -> None:
        self.close()
