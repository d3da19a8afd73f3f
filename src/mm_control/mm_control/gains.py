"""Controller gains as frozen, self-validating configs, and their loader (paper Section 5).

The values live once, in ``mm_control/config/gains.yaml`` (ROS 2 params-file format keyed by node
name); :func:`load_gains` reads it. What each gain is (shape, unit, range, meaning, live or not) lives
once, in :data:`SCHEMA`: the file, the nodes' parameters and their live changes are validated by it.
Every check raises :class:`mm_description.errors.ConfigError` naming the field, the value and the
allowed range.

Matrix gains are given either as their diagonal (a list of n numbers), as n rows of n numbers, or as
n*n numbers row-major; they are stored as read-only (n, n) float arrays and must be symmetric with
every eigenvalue in the gain's range.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from mm_description.errors import ConfigError
from mm_description.files import load_yaml
from mm_description.schema import ParamSpec, ParamType
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Section of the params file every node reads (ROS 2 wildcard).
WILDCARD = "/**"
PLATFORM_NODE = "platform_controller"
ARM_NODE = "arm_controller"
COMPUTED_TORQUE_NODE = "computed_torque_controller"


def default_gains_path() -> Path:
    """Path of the shipped ``config/gains.yaml`` (package data)."""
    return Path(str(resources.files("mm_control").joinpath("config", "gains.yaml")))


#: The fastest loop rate any gain may give [1/s]: one tick at the highest control rate the bridge accepts
#: (10 kHz). A sampled loop with one tick of delay is unstable beyond rate * period = 1 (mm_sim/rate.py),
#: so a gain past its bound cannot work at any control rate of the graph. The bounds are necessary, not
#: sufficient: mm_sim.rate checks K_dr against the run's own control rate.
MAX_LOOP_RATE = 1e4


@dataclass(frozen=True)
class GainSpec:
    """One gain: its parameter name, shape, unit, allowed range, meaning, and whether it may change live.

    `size`: 1 for a scalar; n for an n x n matrix (given as its n diagonal entries, n rows of n, or n*n
    numbers row-major). The range is (0, `upper`] for a scalar and for every eigenvalue of a matrix
    (the entries of a diagonal one); 0 is excluded because the Lyapunov analysis (Section 4) needs
    every gain positive (definite). `live`: a running node takes a new value from its next tick;
    otherwise `read_only_reason` says why not.
    """

    name: str
    size: int
    unit: str
    upper: float
    meaning: str
    live: bool = True
    read_only_reason: str = ""

    @property
    def allowed(self) -> str:
        """The allowed values, in words (the text of every refusal)."""
        if self.size == 1:
            return f"a finite number > 0 and <= {self.upper:g}"
        n = self.size
        return (f"{n} finite numbers > 0 and <= {self.upper:g} (diagonal), or a symmetric positive definite {n}x{n} "
                f"matrix ({n} rows or {n * n} numbers row-major) with every eigenvalue <= {self.upper:g}")

    @property
    def description(self) -> str:
        """The ParameterDescriptor description: meaning, unit, range, and live or read-only with the reason."""
        change = ("changes live (`ros2 param set`), from the next control tick" if self.live
                  else f"read-only: {self.read_only_reason}")
        return f"{self.meaning} [{self.unit}]; {self.allowed}; {change}"

    def param(self) -> ParamSpec:
        """This gain as a node parameter: a double (a scalar) or a double array (a matrix, flat), live, its default
        from the gains file; :meth:`check` validates it. The range ROS is told is (0, upper] for a scalar (its
        descriptor starts at the smallest positive double, mm_description.runtime.parameters), none for a matrix,
        whose bound is on its eigenvalues, not its entries."""
        def accept(value: Any) -> Any:
            self.check(list(value) if isinstance(value, tuple) else value)
            return value

        return ParamSpec(self.name, ParamType.DOUBLE if self.size == 1 else ParamType.DOUBLE_ARRAY, None,
                         self.meaning, self.unit, (0.0, self.upper), low_open=True, live=self.live,
                         allowed_text=self.allowed, check=accept, default_text="config/gains.yaml",
                         range_per_element=False)

    def check(self, value: object, *, source: str | None = None) -> float | Array:
        """`value` validated: a float, or a read-only symmetric (n, n) array; ConfigError naming the gain."""
        if self.size == 1:
            return positive_scalar(self.name, value, upper=self.upper, allowed=self.allowed, source=source)
        return pd_matrix(self.name, value, self.size, upper=self.upper, allowed=self.allowed, source=source)


def positive_scalar(name: str, value: object, *, upper: float = math.inf, allowed: str | None = None,
                    source: str | None = None) -> float:
    """`value` as a finite float in (0, `upper`], or ConfigError naming `name` and `allowed`."""
    allowed = allowed or f"a finite number > 0 and <= {upper:g}"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(name, value, allowed, source=source)
    v = float(value)
    if not math.isfinite(v) or v <= 0.0 or v > upper:
        raise ConfigError(name, value, allowed, source=source)
    return v


def pd_matrix(name: str, value: object, n: int, *, upper: float = math.inf, allowed: str | None = None,
              source: str | None = None) -> Array:
    """`value` (n diagonal entries, n rows of n, or n*n row-major) as a read-only symmetric (n, n) array with
    every eigenvalue in (0, `upper`].

    Raises ConfigError naming `name` for a wrong shape, a non-finite entry, an asymmetric matrix or an
    eigenvalue out of range.
    """
    allowed = allowed or (f"{n} finite numbers > 0 (diagonal) or a symmetric positive definite {n}x{n} matrix"
                          + (f" with eigenvalues <= {upper:g}" if math.isfinite(upper) else ""))
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, value, allowed, source=source) from None
    if isinstance(value, (str, bytes)) or a.dtype == object:
        raise ConfigError(name, value, allowed, source=source)
    if a.shape == (n,):
        a = np.diag(a)
    elif a.shape == (n * n,):  # a flat row-major matrix, as a ROS double-array parameter carries it
        a = a.reshape(n, n)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ConfigError(name, value, allowed, source=source)
    if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12):
        raise ConfigError(name, value, f"{allowed}; this one is not symmetric", source=source)
    eig = np.linalg.eigvalsh(a)
    if eig.min() <= 0.0:
        raise ConfigError(name, value, f"{allowed}; smallest eigenvalue is {eig.min():.6g}", source=source)
    if eig.max() > upper:
        raise ConfigError(name, value, f"{allowed}; largest eigenvalue is {eig.max():.6g}", source=source)
    a = 0.5 * (a + a.T)
    a.setflags(write=False)
    return a


#: Every gain of the controllers, once: name, shape, unit, range, meaning, live or not. The nodes declare
#: their gain parameters from it and validate changes with it; the gains file is validated with it.
#: Upper bounds: MAX_LOOP_RATE reached by the gain's loop (README of mm_control derives each).
SCHEMA: dict[str, GainSpec] = {spec.name: spec for spec in (
    GainSpec("kx", 1, "1/s", MAX_LOOP_RATE,
             "eq. 17 gain on the longitudinal error x~ (paper Section 5: 1.5)"),
    GainSpec("k1", 1, "1/m^2", 9e7,
             "eq. 17 gain on the lateral error y~, also the heading weight of W (eq. 18) (paper Section 5: 6.5)"),
    GainSpec("k2", 1, "1/m", 9e3,
             "eq. 17 gain on sin(phi~) (paper Section 5: 1.2)"),
    GainSpec("K_dv", 2, "N s/m on v, N m s/rad on w", 200.0,
             "eq. 25 gain on z = V - V_des (paper Section 5: [3.9, 0.09])"),
    GainSpec("K", 3, "1/s", MAX_LOOP_RATE,
             "eq. 22 sliding-surface gain r = e_dot + K e, shared by the platform (eq. 25) and arm (eq. 32) laws: "
             "set it on both nodes (paper Section 5: [17.5, 25.0, 15.2])"),
    GainSpec("K_dr", 3, "N m s/rad", 40.0,
             "eq. 32 gain on r (paper Section 5: [0.5, 0.1, 0.1])"),
    GainSpec("Kp", 6, "1/s^2", MAX_LOOP_RATE**2,
             "computed-torque proportional gain on e = q_ref - q, q = [x, y, phi, q1, q2, q3] "
             "(paper Section 5: [15, 15, 3, 50, 105, 85])"),
    GainSpec("Kd", 6, "1/s", MAX_LOOP_RATE,
             "computed-torque derivative gain on e_dot (paper Section 5: [0.01, 0.01, 0.03, 15, 0.06, 0.105])"),
)}


def check_gain(name: str, value: object, *, source: str | None = None) -> float | Array:
    """`value` of gain `name` validated by its :data:`SCHEMA` entry (ConfigError naming it and its range)."""
    return SCHEMA[name].check(value, source=source)


@dataclass(frozen=True, kw_only=True, eq=False)
class KinematicGains:
    """Gains of the kinematic controller, eq. 17: all > 0.

    `kx` [1/s] on the longitudinal error x~; `k1` [1/m^2] on the lateral error y~ (also the weight of
    the heading term of W, eq. 18); `k2` [1/m] on sin(phi~).
    """

    kx: float
    k1: float
    k2: float
    source: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for name in ("kx", "k1", "k2"):
            object.__setattr__(self, name, check_gain(name, getattr(self, name), source=self.source))


@dataclass(frozen=True, kw_only=True, eq=False)
class PlatformGains:
    """Gain of the platform torque law, eq. 25: K_dv (2x2, symmetric positive definite).

    Acts on z = V - V_des = [v - v_des, w - w_des]; entries [N s/m] (v row) and [N m s/rad] (w row).
    """

    K_dv: Array
    source: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K_dv", check_gain("K_dv", self.K_dv, source=self.source))


@dataclass(frozen=True, kw_only=True, eq=False)
class ArmGains:
    """Gains of the arm: K of the sliding surface r = e_dot + K e (eq. 22) [1/s], and K_dr of eq. 32.

    Both 3x3 symmetric positive definite; K_dr in [N m s/rad]. K also enters the platform law eq. 25.
    """

    K: Array
    K_dr: Array
    source: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", check_gain("K", self.K, source=self.source))
        object.__setattr__(self, "K_dr", check_gain("K_dr", self.K_dr, source=self.source))


@dataclass(frozen=True, kw_only=True, eq=False)
class ComputedTorqueGains:
    """Gains of the computed-torque baseline (Section 5) on q = [x, y, phi, q1, q2, q3]: 6x6 each.

    `Kp` [1/s^2], `Kd` [1/s]: desired q_ddot = q_ddot_ref + Kd e_dot + Kp e (see computed_torque.py).
    """

    Kp: Array
    Kd: Array
    source: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "Kp", check_gain("Kp", self.Kp, source=self.source))
        object.__setattr__(self, "Kd", check_gain("Kd", self.Kd, source=self.source))

    @property
    def damping_ratios(self) -> Array:
        """zeta_i = Kd_ii / (2 sqrt(Kp_ii)) of each decoupled error equation e'' + Kd e' + Kp e = 0."""
        return np.diag(self.Kd) / (2.0 * np.sqrt(np.diag(self.Kp)))


@dataclass(frozen=True, kw_only=True, eq=False)
class Gains:
    """Every gain of the paper, as read from one params file (`computed_torque` None for the decentralized
    law's gains alone)."""

    kinematic: KinematicGains
    platform: PlatformGains
    arm: ArmGains
    computed_torque: ComputedTorqueGains | None = None


def node_parameters(node: str, *, path: str | Path | None = None) -> dict[str, Any]:
    """The ``ros__parameters`` a node named `node` gets from the params file: wildcard merged with its own.

    `path`: a params file; None for the shipped ``config/gains.yaml``.
    """
    p = Path(path) if path is not None else default_gains_path()
    source = str(p)
    doc = load_yaml(p, what="params file")
    if not isinstance(doc, Mapping):
        raise ConfigError("document", type(doc).__name__, "a mapping of node names", source=source)
    merged: dict[str, Any] = {}
    for section in (WILDCARD, node):
        entry = doc.get(section)
        if entry is None:
            continue
        params = entry.get("ros__parameters") if isinstance(entry, Mapping) else None
        if not isinstance(params, Mapping):
            raise ConfigError(f"{section}.ros__parameters", entry, "a mapping of parameter names", source=source)
        merged.update(params)
    return merged


def _required(params: Mapping[str, Any], node: str, name: str, source: str) -> Any:
    if name not in params:
        raise ConfigError(f"{node}.{name}", None, "present (missing from the file)", source=source)
    return params[name]


#: The gain parameters of each controller node (every other parameter of a node is not a gain).
GAIN_NAMES: dict[str, tuple[str, ...]] = {
    PLATFORM_NODE: ("kx", "k1", "k2", "K_dv", "K"),
    ARM_NODE: ("K", "K_dr"),
    COMPUTED_TORQUE_NODE: ("Kp", "Kd"),
}


def _check_mistyped(params: Mapping[str, Any], node: str, source: str) -> None:
    """A key that is no gain but looks like one (``kxx``, ``K_dvv``, ``k_1``) is a typo: ConfigError.

    Other keys (a node's non-gain parameters such as ``armature``) pass: the node validates them.
    """
    known = {name for names in GAIN_NAMES.values() for name in names}
    for key in params:
        if key in known:
            continue
        match = difflib.get_close_matches(str(key), sorted(known), n=1, cutoff=0.6)
        if match:
            raise ConfigError(f"{node}.{key}", params[key], f"a known parameter (did you mean {match[0]!r}? gains of "
                              f"{node}: {', '.join(GAIN_NAMES[node])})", source=source)


def check_shared_K(platform_K: Any, arm_K: Any, *, source: str | None = None) -> None:
    """Raise ConfigError unless the platform and arm controllers get one K: eq. 25 and eq. 32 use the same
    sliding surface r = e_dot + K e (eq. 22), and the cross terms of V3_dot cancel only then (eq. 44)."""
    platform = check_gain("K", platform_K, source=source)
    arm = check_gain("K", arm_K, source=source)
    if not np.array_equal(platform, arm):
        raise ConfigError(f"{PLATFORM_NODE}.K", [float(v) for v in np.diag(platform)],
                          f"the K of {ARM_NODE}, {[float(v) for v in np.diag(arm)]}: K is shared by the platform "
                          "(eq. 25) and arm (eq. 32) laws; set it once in the /** section, or on both nodes",
                          source=source)


def load_gains(path: str | Path | None = None) -> Gains:
    """Read every gain from a ROS 2 params file (default: the shipped ``config/gains.yaml``).

    Raises ConfigError naming the file, the parameter, its value and the allowed range; a key that
    looks like a mistyped gain name is an error too.
    """
    source = str(Path(path) if path is not None else default_gains_path())
    pc = node_parameters(PLATFORM_NODE, path=source)
    ac = node_parameters(ARM_NODE, path=source)
    ct = node_parameters(COMPUTED_TORQUE_NODE, path=source)
    for node, params in ((PLATFORM_NODE, pc), (ARM_NODE, ac), (COMPUTED_TORQUE_NODE, ct)):
        _check_mistyped(params, node, source)
    check_shared_K(_required(pc, PLATFORM_NODE, "K", source), _required(ac, ARM_NODE, "K", source), source=source)
    return Gains(
        kinematic=KinematicGains(kx=_required(pc, PLATFORM_NODE, "kx", source),
                                 k1=_required(pc, PLATFORM_NODE, "k1", source),
                                 k2=_required(pc, PLATFORM_NODE, "k2", source), source=source),
        platform=PlatformGains(K_dv=_required(pc, PLATFORM_NODE, "K_dv", source), source=source),
        arm=ArmGains(K=_required(ac, ARM_NODE, "K", source), K_dr=_required(ac, ARM_NODE, "K_dr", source),
                     source=source),
        computed_torque=ComputedTorqueGains(Kp=_required(ct, COMPUTED_TORQUE_NODE, "Kp", source),
                                            Kd=_required(ct, COMPUTED_TORQUE_NODE, "Kd", source),
                                            source=source),
    )
