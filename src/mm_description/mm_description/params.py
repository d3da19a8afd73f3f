"""Physical parameters of the mobile manipulator: Table I of the paper, and every value it leaves open.

Fareh et al., "Trajectory tracking and stability analysis for mobile manipulators based on
decentralized control", Robotica 2019, Table I and Section 5. Each value the paper does not give is
chosen here, once, with its reason in the field's comment; the package README repeats the list.

Frames and conventions (REP-103): SI units; `base_link` has its origin at the point C of the paper
(where the arm is mounted, on the ground plane under the arm's first joint), x forward, z up. The
wheel axle lies at x = -d in `base_link` (d = 0: C is the axle midpoint).

Arm joints and zero positions: q1 rotates about the vertical z axis at C (q1 = 0 points the arm
forward); q2 and q3 are elevations about horizontal axes (q2 = q3 = 0 stretches links 2 and 3
horizontally forward; positive angles raise the link); link 1 is the vertical column of length L1.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import yaml

from mm_description.errors import ConfigError
from mm_description.files import DuplicateKeyError, parse_yaml

#: Gravity [m/s^2], along -z of the world (the dynamics model's and both plants').
GRAVITY = 9.81
#: Reflected inertia of a Dynamixel MX-64T joint [kg m^2]: rotor inertia about 1e-7 kg m^2 times the
#: square of its 200:1 gear ratio. Published identifications of the whole MX-64 gear train give up to
#: about 1.2e-2 kg m^2; we take the rotor-only figure as the conservative value.
MX64_ROTOR_INERTIA = 1.0e-7
MX64_GEAR_RATIO = 200.0


@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """All physical parameters of the robot. Validated on construction.

    Table I of the paper (exact values):

    `m_v`: mass of the platform, wheels and casters included [kg].
    `m1`, `m2`, `m3`: masses of links 1..3 [kg].
    `r`: wheel radius [m]. `L`: half track, half the distance between the wheels (2L = 0.27 m) [m].
    `L1`, `L2`, `L3`: lengths of links 1..3 [m].
    `I_v`: yaw inertia of the platform about the vertical axis through C [kg m^2].
    `I1`, `I2`, `I3`: inertias of links 1..3 about the axis through their centre of mass parallel to
    their joint axis [kg m^2]. This is the only physical reading: about the joint itself
    I2 would have to exceed m2 (L2/2)^2 = 5e-3 kg m^2, and it is 4.16e-4.

    Left open by the paper, chosen here:

    `d`: distance by which C lies ahead of the wheel-axle midpoint G (eq. 14) [m].
    0 by default: the Appendix uses A_v = [-sin phi, cos phi, 0], which holds only for d = 0; the
    general constraint is A_v = [-sin phi, cos phi, -d].
    `mount_height`: height of the arm's first joint (bottom of link 1) above the ground [m]; the
    platform deck of a robot with 0.05 m wheels.
    `m_wheel`: mass of each driven wheel [kg], part of `m_v`. `wheel_width` [m].
    `m_caster`: mass of each of the two passive ball casters (front and rear, so that the arm cannot
    tip the platform over the axle) [kg], part of `m_v`. `caster_offset`: their distance from C
    along x [m]. `caster_radius` [m].
    `chassis_height`: thickness of the chassis box whose centre sits at `chassis_z` [m], below `mount_height`.
    `link_axial_ratio`: inertia of links 2, 3 about their own long axis, and of link 1 about the
    horizontal axes, as a fraction of the Table I value (thin links: 0.1). Only the Table I value
    is given; a rod's inertia about its long axis is much smaller than about a transverse axis.
    `payload_mass`: a point mass held at the end effector [kg]; 0 in the paper.

    Actuators (Section 5 hardware; sources in mm_sim's presets):

    `servo_armature`: reflected rotor inertia of each MX-64T joint [kg m^2]
    (1e-7 kg m^2 x 200^2 = 4e-3). It dwarfs I1 and I3 and is what makes the sampled arm law stable.
    `wheel_armature`: reflected rotor inertia of each 30:1 wheel motor [kg m^2]; with the wheel
    disc's own 0.5 m_wheel r^2 = 1.25e-4 it makes the 6e-4 kg m^2 per wheel of the drive's data.
    `servo_torque_limit` [N m] (MX-64T stall torque at 12 V), `servo_speed_limit` [rad/s]
    (63 rpm no load at 12 V). `wheel_torque_limit` [N m], `wheel_speed_limit` [rad/s]
    (200 rpm at the gearbox output).
    `servo_viscous` [N m s/rad], `servo_coulomb` [N m], `wheel_viscous` [N m s/rad],
    `wheel_coulomb` [N m]: joint friction of the plant. The paper's laws do not compensate it.
    `servo_stribeck` [N m], `servo_stribeck_velocity` [rad/s], `servo_stribeck_exponent`: the servos'
    Stribeck friction, tau_s exp(-|omega / omega_st|^alpha) added to the Coulomb level near rest (0: none;
    the velocity and exponent of Rhoban BAM's MX-64 "m2" identification).
    `servo_load_friction_motor`, `servo_load_friction_external` [-]: the servos' load-dependent friction,
    |k_e tau_e - k_m tau_m| added to the Coulomb level, with tau_m the motor torque and tau_e the joint's
    external (bias) torque [N m]; `servo_load_friction_motor_stribeck`, `servo_load_friction_external_stribeck`
    [-]: the same term times the Stribeck factor exp(-|omega / omega_st|^alpha); `servo_load_friction_motor_quad`,
    `servo_load_friction_external_quad` [1/(N m)]: the quadratic term near rest when tau_e opposes tau_m
    (Rhoban BAM's models m3-m6, :data:`BAM_MX64`; 0: none). The model is in docs/hardware.md.
    """

    # Table I
    m_v: float = 2.0
    m1: float = 0.5
    m2: float = 0.5
    m3: float = 0.2
    r: float = 0.05
    L: float = 0.135
    L1: float = 0.16
    L2: float = 0.2
    L3: float = 0.12
    I_v: float = 0.0122
    I1: float = 2.66e-4
    I2: float = 4.16e-4
    I3: float = 6.0e-5
    # Left open by the paper
    d: float = 0.0
    mount_height: float = 0.10
    m_wheel: float = 0.10
    wheel_width: float = 0.025
    m_caster: float = 0.05
    caster_offset: float = 0.12
    caster_radius: float = 0.02
    chassis_height: float = 0.04
    link_axial_ratio: float = 0.1
    payload_mass: float = 0.0
    # Actuators
    servo_armature: float = MX64_ROTOR_INERTIA * MX64_GEAR_RATIO**2
    wheel_armature: float = 4.75e-4
    servo_torque_limit: float = 6.0
    servo_speed_limit: float = 63.0 * 2.0 * math.pi / 60.0
    wheel_torque_limit: float = 0.5
    wheel_speed_limit: float = 200.0 * 2.0 * math.pi / 60.0
    servo_viscous: float = 0.012
    servo_coulomb: float = 0.09
    wheel_viscous: float = 0.002
    wheel_coulomb: float = 0.02
    servo_stribeck: float = 0.0
    servo_stribeck_velocity: float = 1.12
    servo_stribeck_exponent: float = 3.0
    servo_load_friction_motor: float = 0.0
    servo_load_friction_external: float = 0.0
    servo_load_friction_motor_stribeck: float = 0.0
    servo_load_friction_external_stribeck: float = 0.0
    servo_load_friction_motor_quad: float = 0.0
    servo_load_friction_external_quad: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if _finite(value) is None:
                raise ConfigError(f.name, value, "a finite number")
            lower_ok = value >= 0.0 if f.name in _MAY_BE_ZERO else value > 0.0
            if not lower_ok:
                raise ConfigError(f.name, value, ">= 0" if f.name in _MAY_BE_ZERO else "> 0")
        if self.chassis_mass <= 0.0:
            raise ConfigError(
                "m_v", self.m_v, f"> 2 m_wheel + 2 m_caster = {2 * self.m_wheel + 2 * self.m_caster}"
            )
        if self.chassis_izz <= 0.0:
            raise ConfigError("I_v", self.I_v, f"> wheels' and casters' share {self.I_v - self.chassis_izz:.6g}")
        for name, m, length, inertia in (("I2", self.m2, self.L2, self.I2), ("I3", self.m3, self.L3, self.I3)):
            if inertia >= m * (length / 2.0) ** 2:
                raise ConfigError(name, inertia, f"< m (L/2)^2 = {m * (length / 2.0) ** 2:.6g} (inertia about the COM)")
        if self.link_axial_ratio > 2.0:
            raise ConfigError("link_axial_ratio", self.link_axial_ratio, "(0, 2] (triangle inequality)")
        if self.caster_radius >= self.mount_height:
            raise ConfigError("caster_radius", self.caster_radius, f"< mount_height = {self.mount_height}")
        if self.chassis_height >= self.mount_height:
            raise ConfigError("chassis_height", self.chassis_height,
                              f"(0, mount_height = {self.mount_height:g}) m (the chassis box hangs below the arm "
                              "mount, above the ground)")

    # Derived quantities, each computed from the fields above so that Table I stays the only input.
    @property
    def total_mass(self) -> float:
        """Mass of the whole robot: the platform (wheels and casters included), the arm and the payload [kg]."""
        return self.m_v + self.m1 + self.m2 + self.m3 + self.payload_mass

    @property
    def chassis_mass(self) -> float:
        """Mass of the chassis box alone: m_v less wheels and casters [kg]."""
        return self.m_v - 2.0 * self.m_wheel - 2.0 * self.m_caster

    @property
    def wheel_izz(self) -> float:
        """Inertia of one wheel (solid disc) about its own vertical diameter [kg m^2]."""
        return self.m_wheel * (3.0 * self.r**2 + self.wheel_width**2) / 12.0

    @property
    def chassis_izz(self) -> float:
        """Yaw inertia of the chassis about C such that the whole platform has I_v [kg m^2]."""
        wheels = 2.0 * (self.wheel_izz + self.m_wheel * (self.L**2 + self.d**2))
        casters = 2.0 * (0.4 * self.m_caster * self.caster_radius**2 + self.m_caster * self.caster_offset**2)
        return self.I_v - wheels - casters

    @property
    def chassis_z(self) -> float:
        """Height of the chassis box centre above the ground [m]: its top is the arm mount."""
        return self.mount_height - self.chassis_height / 2.0

    @property
    def arm_reach(self) -> tuple[float, float]:
        """Smallest and largest distance from joint 2 to the end effector [m]."""
        return (abs(self.L2 - self.L3), self.L2 + self.L3)

    def with_overrides(self, **changes: float) -> RobotParams:
        """A copy with some fields changed (validated again)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ConfigError(sorted(unknown)[0], changes[sorted(unknown)[0]], "a field of RobotParams")
        return replace(self, **changes)


#: The servos' load-dependent friction coefficients (:class:`RobotParams`; all 0: no load dependence).
LOAD_FRICTION_FIELDS = ("servo_load_friction_motor", "servo_load_friction_external",
                        "servo_load_friction_motor_stribeck", "servo_load_friction_external_stribeck",
                        "servo_load_friction_motor_quad", "servo_load_friction_external_quad")


def _finite(value: Any) -> float | None:
    """`value` as a float if it is a finite number; None for a bool, a non-number, nan, inf or an int beyond float."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


_MAY_BE_ZERO = frozenset(
    {"d", "payload_mass", "servo_armature", "wheel_armature", "servo_viscous", "servo_coulomb", "wheel_viscous",
     "wheel_coulomb", "servo_stribeck", *LOAD_FRICTION_FIELDS}
)

#: The robot of the paper, with the choices above.
PAPER = RobotParams()

#: Rhoban BAM's identifications of the Dynamixel MX-64 (repository Rhoban/bam, ``bam/params/mx64/m1.json`` to
#: ``m6.json``) as :class:`RobotParams` overrides, to three digits (values below 1e-6 as 0): m1 Coulomb and viscous,
#: m2 with Stribeck, m3 load-dependent, m4 load-dependent with Stribeck, m5 directional, m6 directional and
#: quadratic. m3 and m4's single coefficient k on |tau_e - tau_m| is k_e = k_m = k here. The armature is BAM's
#: whole gear train. BAM fitted each together with its voltage-drive motor model (k_t 1.59-1.66 N m/A, R 2.3-3.9
#: ohm), which is not carried over: the drive is the hardware file's.
BAM_MX64: dict[str, dict[str, float]] = {
    "m1": {"servo_armature": 0.0120, "servo_coulomb": 0.0904, "servo_viscous": 0.0117},
    "m2": {"servo_armature": 0.0119, "servo_coulomb": 0.0561, "servo_viscous": 0.0192, "servo_stribeck": 0.0819,
           "servo_stribeck_velocity": 1.12, "servo_stribeck_exponent": 3.00},
    "m3": {"servo_armature": 0.0112, "servo_coulomb": 0.102, "servo_viscous": 0.000630,
           "servo_load_friction_motor": 0.0758, "servo_load_friction_external": 0.0758},
    "m4": {"servo_armature": 0.0110, "servo_coulomb": 0.0615, "servo_viscous": 0.0148, "servo_stribeck": 0.0239,
           "servo_stribeck_velocity": 1.52, "servo_stribeck_exponent": 1.33,
           "servo_load_friction_motor_stribeck": 0.234, "servo_load_friction_external_stribeck": 0.234},
    "m5": {"servo_armature": 0.0117, "servo_coulomb": 0.0750, "servo_viscous": 0.0149, "servo_stribeck": 0.0222,
           "servo_stribeck_velocity": 0.746, "servo_stribeck_exponent": 1.29, "servo_load_friction_motor": 0.385,
           "servo_load_friction_motor_stribeck": 0.0301, "servo_load_friction_external_stribeck": 0.166},
    "m6": {"servo_armature": 0.0123, "servo_coulomb": 0.0, "servo_viscous": 0.0253, "servo_stribeck": 0.123,
           "servo_stribeck_velocity": 2.58, "servo_stribeck_exponent": 0.841, "servo_load_friction_motor": 0.311,
           "servo_load_friction_motor_stribeck": 0.188, "servo_load_friction_external_stribeck": 0.0141,
           "servo_load_friction_motor_quad": 0.00691, "servo_load_friction_external_quad": 0.0100},
}


#: Fields that `mass_scale` multiplies [kg] (the payload is a separate, absolute value).
MASS_FIELDS = ("m_v", "m1", "m2", "m3", "m_wheel", "m_caster")
#: Fields that `inertia_scale` multiplies [kg m^2] (Table I inertias; actuator armatures are apart).
INERTIA_FIELDS = ("I_v", "I1", "I2", "I3")
#: Relative forms accepted by :func:`apply_overrides` besides the fields themselves and ``<field>_scale``.
RELATIVE_KEYS = {"mass_scale": MASS_FIELDS, "inertia_scale": INERTIA_FIELDS}


def field_names() -> tuple[str, ...]:
    """Every field of :class:`RobotParams`, in declaration order."""
    return tuple(f.name for f in fields(RobotParams))


def override_keys() -> tuple[str, ...]:
    """Every key :func:`apply_overrides` accepts: the fields, ``<field>_scale`` and the group scales."""
    names = field_names()
    return names + tuple(f"{n}_scale" for n in names) + tuple(RELATIVE_KEYS)


def parse_override_items(items: Iterable[str | Mapping[str, Any]], *, option: str) -> dict[str, Any]:
    """``KEY=VALUE`` strings, YAML files of such a mapping, or mappings, merged in order (later wins).

    `option` names the source in errors (e.g. ``--model``). Values are parsed as YAML scalars
    (:func:`mm_description.files.parse_yaml`: ``1e9`` is a number).
    """
    out: dict[str, Any] = {}
    for item in items:
        if isinstance(item, Mapping):
            out.update(item)
            continue
        text = str(item)
        if "=" in text:
            key, raw = text.split("=", 1)
            try:
                out[key.strip()] = parse_yaml(raw)
            except yaml.YAMLError as exc:
                raise ConfigError(option, text, f"KEY=VALUE with a YAML number ({exc})") from None
            except ValueError:  # an integer beyond Python's digit limit
                raise ConfigError(f"{option}.{key.strip()}", f"{raw[:20]}... ({len(raw)} characters)",
                                  "a finite number") from None
            continue
        path = Path(text)
        try:
            doc = parse_yaml(path.read_text(encoding="utf-8"))
        except OSError:
            raise ConfigError(option, text, "KEY=VALUE (e.g. mass_scale=1.1) or a readable YAML file") from None
        except DuplicateKeyError as exc:
            raise exc.config_error(text) from None
        except (yaml.YAMLError, ValueError) as exc:
            raise ConfigError(option, text, f"a YAML mapping ({str(exc).splitlines()[0]})") from None
        if not isinstance(doc, Mapping):
            raise ConfigError(option, text, "a YAML file holding a mapping of RobotParams fields")
        out.update(doc)
    return out


def apply_overrides(base: RobotParams, overrides: Mapping[str, Any], *, option: str = "robot") -> RobotParams:
    """`base` with `overrides` applied: absolute fields first, then relative forms multiply the result.

    Keys: a field (``d: 0.05``), ``<field>_scale`` (``m3_scale: 1.2``), ``mass_scale`` (every mass of
    :data:`MASS_FIELDS`) or ``inertia_scale`` (:data:`INERTIA_FIELDS`). An unknown key raises
    :class:`ConfigError` naming `option`, the key and the nearest known key.
    """
    names = set(field_names())
    absolute: dict[str, float] = {}
    scales: dict[str, float] = {}
    for key, value in overrides.items():
        key = str(key)
        number = _finite(value)
        if number is None:
            raise ConfigError(f"{option}.{key}", value, "a finite number")
        if key in names:
            absolute[key] = number
            continue
        targets = RELATIVE_KEYS.get(key) or ((key[:-6],) if key.endswith("_scale") and key[:-6] in names else None)
        if targets is None:
            near = difflib.get_close_matches(key, override_keys(), n=1, cutoff=0.5)
            hint = f"did you mean {near[0]!r}? " if near else ""
            raise ConfigError(f"{option}.{key}", value, f"{hint}a RobotParams field, <field>_scale, mass_scale or "
                              "inertia_scale (mm model lists the fields)")
        if number <= 0.0:
            raise ConfigError(f"{option}.{key}", value, "a scale > 0")
        for name in targets:
            scales[name] = scales.get(name, 1.0) * number
    changed = dict(absolute)
    for name, factor in scales.items():
        changed[name] = changed.get(name, getattr(base, name)) * factor
    try:
        return replace(base, **changed)
    except ConfigError as err:
        raise ConfigError(f"{option}.{err.field}", err.value, err.allowed) from None


def as_dict(params: RobotParams) -> dict[str, float]:
    """Every field of `params` as a plain mapping (what params.yaml, run.json and metrics.json record)."""
    return {k: float(v) for k, v in asdict(params).items()}


def from_dict(values: Mapping[str, Any], *, base: RobotParams = PAPER, option: str = "robot") -> RobotParams:
    """A :class:`RobotParams` from recorded fields (as :func:`as_dict` wrote them), on `base`."""
    return apply_overrides(base, {k: v for k, v in values.items() if k in set(field_names())}, option=option)
