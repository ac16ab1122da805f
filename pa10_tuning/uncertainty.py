"""Uncertainty files: the ranges a Monte Carlo robustness campaign draws its perturbed plants from.

Schema ``pa10_tuning.uncertainty`` version 1 (YAML; JSON with the same keys is accepted)::

    schema: pa10_tuning.uncertainty
    schema_version: 1
    name: pa10_default
    robot: pa10_7ce                    # optional: check_robot refuses a robot of another name
    description: ...
    links:
      mass_scale: [0.9, 1.1]           # factor on each link's mass; one range for every link, or n ranges
      com_offset_m: [-0.01, 0.01]      # added to each coordinate of each link's centre of mass, link frame [m]
      inertia_scale: [0.8, 1.2]        # factor on each link's rotational inertia about its centre of mass
    payload:                           # a point mass at the tip frame, rigidly attached to the last link
      mass_kg: [0.0, 2.0]              # or, for any arm: mass_fraction_of_arm: [0.0, 0.1] (one of the two)
      com_offset_m: [[-0.02, 0.02], [-0.02, 0.02], [0.0, 0.1]]   # x, y, z in the tip frame [m] (or one range)
    friction:                          # the plant's friction, replacing the robot file's; one range or n ranges
      viscous_Nm_s_per_rad: [0.0, 2.0]
      coulomb_Nm: [0.0, 0.3]
      # or, for any arm (one of each pair): viscous_fraction_of_effort_at_speed_limit: [0.0, 0.05]
      #                                     coulomb_fraction_of_effort_limit: [0.0, 0.02]
    sensing:
      angle_quantum_rad: 0.0           # extra quantisation step of the measured q (0: only the wire's counts)
      velocity_noise_rad_s: [0.0, 0.0004]   # standard deviation of white noise on the measured joint speed
    timing:
      period_jitter_s: [0.0, 0.0005]   # standard deviation of the controller period's jitter
      lost_frame_probability: [0.0, 0.001]  # probability that one 'C' frame is lost, in [0, 1)
    start:
      offset_rad: [-0.0087, 0.0087]    # offset of the start configuration from the task's q0 [rad]
    sources: |
      where each range comes from
    source: ...                        # informational (written by to_json); ignored on reading

A range is ``[low, high]`` with ``low <= high`` (a uniform draw); a single number is a fixed value.
A per-joint field takes one range for every joint or a list of n entries, each a range or a number;
the per-joint entry ``i`` of the messages (``links.mass_scale[3]``) counts from 0, base to tip. Every
section and key is optional: a missing one carries no uncertainty (scale 1, offsets 0, payload 0,
noise 0 ...; friction missing means the robot file's friction, zero for the PA10). Unknown keys are
errors.

``payload.mass_fraction_of_arm`` states the payload relative to the arm: the drawn fraction times the arm's
moving mass (:func:`arm_moving_mass_kg`, the links' masses of the robot's model, the base excluded), so one
file fits any arm. It replaces ``payload.mass_kg`` (giving both is an error) and takes its place in the draw
order, one uniform draw either way. In the same way ``friction.coulomb_fraction_of_effort_limit`` (Coulomb
friction as a fraction of each joint's effort limit) and ``friction.viscous_fraction_of_effort_at_speed_limit``
(the viscous torque at the joint's speed limit as a fraction of its effort limit: ``b = f tau_max / qdot_max``)
replace ``coulomb_Nm`` and ``viscous_Nm_s_per_rad``, read from the robot's URDF limits.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np
import pinocchio as pin
import yaml

from .errors import InputError, SchemaError
from .fileio import yaml_number
from .robot import Robot, robot_params_dir

UNCERTAINTY_SCHEMA = "pa10_tuning.uncertainty"
UNCERTAINTY_SCHEMA_VERSION = 1

Kind = Literal["scale", "offset", "non_negative", "probability"]
_KIND_TEXT: dict[str, str] = {
    "scale": "scales > 0",
    "offset": "finite numbers",
    "non_negative": "numbers >= 0",
    "probability": "probabilities in [0, 1)",
}


class UniformRange(NamedTuple):
    """A uniform range ``[low, high]`` in SI units; ``low == high`` is a fixed value."""

    low: float
    high: float

    @property
    def fixed(self) -> bool:
        """True when the range is one value (no uncertainty)."""
        return self.low == self.high

    def to_json(self) -> list[float]:
        """``[low, high]``."""
        return [self.low, self.high]


class _Field(NamedTuple):
    """How one range field of :class:`UncertaintyModel` is written in the file and checked."""

    attribute: str
    path: str
    kind: Kind
    unit: str
    per_joint: bool


_FIELDS = (
    _Field("mass_scale", "links.mass_scale", "scale", "1", True),
    _Field("com_offset_m", "links.com_offset_m", "offset", "m", True),
    _Field("inertia_scale", "links.inertia_scale", "scale", "1", True),
    _Field("payload_mass_kg", "payload.mass_kg", "non_negative", "kg", False),
    _Field(
        "payload_mass_fraction", "payload.mass_fraction_of_arm", "non_negative", "1, of the arm's moving mass", False
    ),
    _Field("payload_com_m", "payload.com_offset_m", "offset", "m", False),
    _Field("viscous_Nm_s_per_rad", "friction.viscous_Nm_s_per_rad", "non_negative", "N m s/rad", True),
    _Field("coulomb_Nm", "friction.coulomb_Nm", "non_negative", "N m", True),
    _Field(
        "viscous_fraction",
        "friction.viscous_fraction_of_effort_at_speed_limit",
        "non_negative",
        "1, of the effort limit at the speed limit",
        True,
    ),
    _Field(
        "coulomb_fraction", "friction.coulomb_fraction_of_effort_limit", "non_negative", "1, of the effort limit", True
    ),
    _Field("angle_quantum_rad", "sensing.angle_quantum_rad", "non_negative", "rad", False),
    _Field("velocity_noise_rad_s", "sensing.velocity_noise_rad_s", "non_negative", "rad/s", False),
    _Field("period_jitter_s", "timing.period_jitter_s", "non_negative", "s", False),
    _Field("lost_frame_probability", "timing.lost_frame_probability", "probability", "1", False),
    _Field("start_offset_rad", "start.offset_rad", "offset", "rad", True),
)


def _sections() -> dict[str, tuple[str, ...]]:
    """The file's sections and their keys, in file order, from :data:`_FIELDS`."""
    sections: dict[str, tuple[str, ...]] = {}
    for spec in _FIELDS:
        section, key = spec.path.split(".")
        sections[section] = (*sections.get(section, ()), key)
    return sections


_SECTIONS = _sections()
_TOP_KEYS = ("schema", "schema_version", "name", "robot", "description", "sources", "source", *_SECTIONS)

_ONE = UniformRange(1.0, 1.0)
_ZERO = UniformRange(0.0, 0.0)
#: Fields that may be None: the robot file's friction, and no relative payload (the absolute one applies).
_OPTIONAL = ("viscous_Nm_s_per_rad", "coulomb_Nm", "payload_mass_fraction", "viscous_fraction", "coulomb_fraction")
#: The relative forms of the file (None when absent), each replacing an absolute field: relative -> absolute.
_RELATIVE = {
    "payload_mass_fraction": "payload_mass_kg",
    "viscous_fraction": "viscous_Nm_s_per_rad",
    "coulomb_fraction": "coulomb_Nm",
}


def arm_moving_mass_kg(robot: Robot) -> float:
    """The mass the joints move [kg]: the sum of the link masses of ``robot.model`` (the fixed base excluded).

    Links locked into the chain (a gripper's fingers) count with the link they are fixed to.
    """
    return float(sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints)))


def _check_range(value: UniformRange, where: str, kind: Kind, unit: str) -> None:
    """Raise :class:`SchemaError` unless ``value`` is finite, ordered and allowed for ``kind``."""
    low, high = value
    if not (math.isfinite(low) and math.isfinite(high)):
        raise SchemaError(where, value.to_json(), f"finite numbers [{unit}]")
    if low > high:
        raise SchemaError(where, value.to_json(), f"a range [low, high] with low <= high [{unit}]")
    if (
        (kind == "scale" and low <= 0)
        or (kind in ("non_negative", "probability") and low < 0)
        or (kind == "probability" and high >= 1)
    ):
        raise SchemaError(where, value.to_json(), f"{_KIND_TEXT[kind]} [{unit}]")


@dataclass(frozen=True, eq=False)
class UncertaintyModel:
    """The ranges of an uncertainty file; :meth:`sample` draws one :class:`Perturbation` from them.

    Per-joint fields hold one range (every joint) or n ranges, base to tip; ``check_robot`` checks n.

    Attributes:
        name: Model name.
        robot: Name of the robot the ranges are written for, or None (any robot).
        mass_scale: Factor on each link's mass [1], ``links.mass_scale``.
        com_offset_m: Added to each coordinate of each link's centre of mass, link frame [m].
        inertia_scale: Factor on each link's rotational inertia about its centre of mass [1].
        payload_mass_kg: Point mass at the tip frame [kg].
        payload_mass_fraction: The payload as a fraction of the arm's moving mass [1]
            (``payload.mass_fraction_of_arm``), or None: then ``payload_mass_kg`` applies. Not both.
        payload_com_m: Its position in the tip frame, x, y, z [m].
        viscous_Nm_s_per_rad, coulomb_Nm: The plant's friction per joint, or None for the robot
            file's friction.
        viscous_fraction: Viscous torque at each joint's speed limit as a fraction of its effort limit [1]
            (``friction.viscous_fraction_of_effort_at_speed_limit``), or None; replaces viscous_Nm_s_per_rad.
        coulomb_fraction: Coulomb friction as a fraction of each joint's effort limit [1]
            (``friction.coulomb_fraction_of_effort_limit``), or None; replaces coulomb_Nm.
        angle_quantum_rad: Extra quantisation step of the measured joint angles [rad].
        velocity_noise_rad_s: Standard deviation of white noise on the measured joint speeds [rad/s].
        period_jitter_s: Standard deviation of the controller period's jitter [s].
        lost_frame_probability: Probability that one 'C' frame is lost [1], in [0, 1).
        start_offset_rad: Offset of the start configuration from the task's q0, per joint [rad].
        source: The file the model was read from, or None.
    """

    name: str
    robot: str | None = None
    description: str = ""
    sources: str = ""
    source: Path | None = None
    mass_scale: tuple[UniformRange, ...] = (_ONE,)
    com_offset_m: tuple[UniformRange, ...] = (_ZERO,)
    inertia_scale: tuple[UniformRange, ...] = (_ONE,)
    payload_mass_kg: UniformRange = _ZERO
    payload_mass_fraction: UniformRange | None = None
    payload_com_m: tuple[UniformRange, UniformRange, UniformRange] = (_ZERO, _ZERO, _ZERO)
    viscous_Nm_s_per_rad: tuple[UniformRange, ...] | None = None
    coulomb_Nm: tuple[UniformRange, ...] | None = None
    viscous_fraction: tuple[UniformRange, ...] | None = None
    coulomb_fraction: tuple[UniformRange, ...] | None = None
    angle_quantum_rad: UniformRange = _ZERO
    velocity_noise_rad_s: UniformRange = _ZERO
    period_jitter_s: UniformRange = _ZERO
    lost_frame_probability: UniformRange = _ZERO
    start_offset_rad: tuple[UniformRange, ...] = (_ZERO,)

    def __post_init__(self) -> None:
        for spec in _FIELDS:
            value = getattr(self, spec.attribute)
            if value is None and spec.attribute in _OPTIONAL:
                continue  # the robot file's friction, or no relative payload
            where = f"{self._where}{spec.path}"
            several = spec.per_joint or spec.attribute == "payload_com_m"
            try:
                ranges = (
                    tuple(UniformRange(float(low), float(high)) for low, high in value)
                    if several
                    else UniformRange(float(value[0]), float(value[1]))
                )
            except (TypeError, ValueError, IndexError) as exc:
                expected = "a tuple of ranges (low, high)" if several else "a range (low, high)"
                raise SchemaError(where, value, f"{expected} of numbers [{spec.unit}]") from exc
            if isinstance(ranges, UniformRange):
                _check_range(ranges, where, spec.kind, spec.unit)
            else:
                if spec.attribute == "payload_com_m" and len(ranges) != 3:
                    raise SchemaError(where, list(value), "three ranges, x, y, z in the tip frame [m]")
                if not ranges:
                    raise SchemaError(where, list(value), "one range for every joint, or one per joint")
                for i, item in enumerate(ranges):
                    _check_range(item, f"{where}[{i}]" if len(ranges) > 1 else where, spec.kind, spec.unit)
            object.__setattr__(self, spec.attribute, ranges)
        paths = {spec.attribute: spec.path for spec in _FIELDS}
        for relative, absolute in _RELATIVE.items():
            value, other = getattr(self, relative), getattr(self, absolute)
            if value is not None and other is not None and other != _ZERO:
                shown = value.to_json() if isinstance(value, UniformRange) else [r.to_json() for r in value]
                raise SchemaError(
                    f"{self._where}{paths[relative]}",
                    shown,
                    f"absent when {paths[absolute]} is given: one of the two (an absolute or a relative range)",
                )

    @property
    def _where(self) -> str:
        return f"{self.source or self.name}: "

    def check_robot(self, robot: Robot) -> None:
        """Raise :class:`SchemaError` unless the ranges fit ``robot``: its name, and n per-joint ranges."""
        if self.robot is not None and self.robot != robot.name:
            raise SchemaError(
                f"{self._where}robot", self.robot, f"'{robot.name}', the robot given (or no robot key, for any robot)"
            )
        n = robot.n_joints
        for spec in _FIELDS:
            value = getattr(self, spec.attribute)
            if spec.per_joint and value is not None and len(value) not in (1, n):
                raise SchemaError(
                    f"{self._where}{spec.path}",
                    [r.to_json() for r in value],
                    f"one range or {n} ranges, one per joint (robot '{robot.name}' has n = {n} joints)",
                )

    def _bounds(self, attribute: str, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of a per-joint field as (n,) arrays; None friction is the robot file's."""
        relative = {"viscous_Nm_s_per_rad": "viscous_fraction", "coulomb_Nm": "coulomb_fraction"}.get(attribute)
        if relative is not None and getattr(self, relative) is not None:
            low, high = self._bounds(relative, robot)
            effort = np.asarray(robot.effort_limit_Nm, dtype=float)
            scale = (
                effort / np.asarray(robot.velocity_limit_rad_s, dtype=float)
                if relative == "viscous_fraction"
                else effort
            )
            if not (np.all(np.isfinite(scale)) and np.all(scale > 0)):
                path = next(spec.path for spec in _FIELDS if spec.attribute == relative)
                raise SchemaError(
                    f"{self._where}{path}",
                    f"robot '{robot.name}'",
                    "a robot with positive finite effort and velocity limits in its URDF (or absolute friction ranges)",
                )
            return low * scale, high * scale
        ranges = getattr(self, attribute)
        if ranges is None:
            friction = {
                "viscous_Nm_s_per_rad": robot.viscous_friction_Nm_s_per_rad,
                "coulomb_Nm": robot.coulomb_friction_Nm,
            }
            nominal = np.array(friction[attribute], dtype=float)
            return nominal, nominal.copy()
        array = np.broadcast_to(np.array(ranges, dtype=float).reshape(-1, 2), (robot.n_joints, 2))
        return array[:, 0].copy(), array[:, 1].copy()

    def sample(self, rng: np.random.Generator, robot: Robot) -> Perturbation:
        """Draw one perturbation, every value uniform in its range.

        The draws are always the same calls in the same order, whatever the ranges (a fixed value is
        still drawn, from a zero-width range), so the same Generator state gives the same
        Perturbation and leaves the Generator in the same state: links (mass, centre of mass x, y, z
        per link, inertia), payload (mass, x, y, z), friction (viscous, Coulomb), sensing, timing,
        start offset, and last ``noise_seed = rng.integers(2**63)``.
        """
        self.check_robot(robot)

        def per_joint(attribute: str, columns: int = 0) -> np.ndarray:
            low, high = self._bounds(attribute, robot)
            if columns:
                low, high = np.repeat(low[:, None], columns, axis=1), np.repeat(high[:, None], columns, axis=1)
            return rng.uniform(low, high)

        def scalar(value: UniformRange) -> float:
            return float(rng.uniform(value.low, value.high))

        mass_scale = per_joint("mass_scale")
        com_offset = per_joint("com_offset_m", columns=3)
        inertia_scale = per_joint("inertia_scale")
        if self.payload_mass_fraction is None:
            payload_mass = scalar(self.payload_mass_kg)
        else:  # the same single draw, on the range scaled to this arm
            moving = arm_moving_mass_kg(robot)
            fraction = self.payload_mass_fraction
            payload_mass = scalar(UniformRange(fraction.low * moving, fraction.high * moving))
        payload_com = np.array([scalar(r) for r in self.payload_com_m])
        viscous = per_joint("viscous_Nm_s_per_rad")
        coulomb = per_joint("coulomb_Nm")
        quantum = scalar(self.angle_quantum_rad)
        noise = scalar(self.velocity_noise_rad_s)
        jitter = scalar(self.period_jitter_s)
        lost = scalar(self.lost_frame_probability)
        start = per_joint("start_offset_rad")
        return Perturbation(
            mass_scale=mass_scale,
            com_offset_m=com_offset,
            inertia_scale=inertia_scale,
            payload_mass_kg=payload_mass,
            payload_com_m=payload_com,
            viscous_Nm_s_per_rad=viscous,
            coulomb_Nm=coulomb,
            angle_quantum_rad=quantum,
            velocity_noise_rad_s=noise,
            period_jitter_s=jitter,
            lost_frame_probability=lost,
            start_offset_rad=start,
            noise_seed=int(rng.integers(2**63)),
        )

    def nominal(self, robot: Robot) -> Perturbation:
        """No perturbation at all: scales 1, offsets 0, no payload or noise, the robot file's friction."""
        self.check_robot(robot)
        n = robot.n_joints
        return Perturbation(
            mass_scale=np.ones(n),
            com_offset_m=np.zeros((n, 3)),
            inertia_scale=np.ones(n),
            payload_mass_kg=0.0,
            payload_com_m=np.zeros(3),
            viscous_Nm_s_per_rad=np.array(robot.viscous_friction_Nm_s_per_rad, dtype=float),
            coulomb_Nm=np.array(robot.coulomb_friction_Nm, dtype=float),
            angle_quantum_rad=0.0,
            velocity_noise_rad_s=0.0,
            period_jitter_s=0.0,
            lost_frame_probability=0.0,
            start_offset_rad=np.zeros(n),
            noise_seed=0,
        )

    def to_json(self) -> dict[str, Any]:
        """The file's mapping (readable again by :func:`uncertainty_from_dict`), plus ``source``."""
        document: dict[str, Any] = {
            "schema": UNCERTAINTY_SCHEMA,
            "schema_version": UNCERTAINTY_SCHEMA_VERSION,
            "name": self.name,
            "robot": self.robot,
            "description": self.description,
        }
        for spec in _FIELDS:
            section, key = spec.path.split(".")
            value = getattr(self, spec.attribute)
            if value is None and spec.attribute in _RELATIVE:
                continue  # files without the relative forms read and write as before
            if any(getattr(self, r) is not None for r, a in _RELATIVE.items() if a == spec.attribute):
                continue  # the relative form replaces this absolute one
            entry: list[float] | list[list[float]] | None
            if value is None or isinstance(value, UniformRange):
                entry = None if value is None else value.to_json()
            elif len(value) == 1:
                entry = value[0].to_json()
            else:
                entry = [r.to_json() for r in value]
            document.setdefault(section, {})[key] = entry
        document["sources"] = self.sources
        document["source"] = None if self.source is None else str(self.source)
        return document


def _readonly(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(where, value, f"numbers, shape {shape}") from exc
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InputError(where, value, f"finite numbers, shape {shape}")
    array.setflags(write=False)
    return array


_ARRAYS = (
    "mass_scale",
    "com_offset_m",
    "inertia_scale",
    "payload_com_m",
    "viscous_Nm_s_per_rad",
    "coulomb_Nm",
    "start_offset_rad",
)


def _scalar(value: Any, where: str, low: float, high: float) -> float:
    """``float(value)``, refused unless ``low <= value < high`` (``high`` = inf: finite)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(where, value, "a number")
    number = float(value)
    if not (math.isfinite(number) and low <= number < high):
        expected = f"a finite number >= {low:g}" if math.isinf(high) else f"a number in [{low:g}, {high:g})"
        raise InputError(where, value, expected)
    return number


@dataclass(frozen=True, eq=False)
class Perturbation:
    """One draw of an :class:`UncertaintyModel`: the plant, sensing, timing and start of one run.

    Attributes:
        mass_scale: Factor on each link's mass, (n,).
        com_offset_m: Added to each link's centre of mass, link frame [m], (n, 3).
        inertia_scale: Factor on each link's rotational inertia about its centre of mass, (n,).
        payload_mass_kg: Point mass at the tip frame [kg].
        payload_com_m: Its position in the tip frame [m], (3,).
        viscous_Nm_s_per_rad: The plant's viscous friction [N m s/rad], (n,).
        coulomb_Nm: The plant's Coulomb friction [N m], (n,).
        angle_quantum_rad: Extra quantisation step of the measured joint angles [rad] (0: none).
        velocity_noise_rad_s: Standard deviation of white noise on the measured joint speeds [rad/s].
        period_jitter_s: Standard deviation of the controller period's jitter [s].
        lost_frame_probability: Probability that one 'C' frame is lost, in [0, 1).
        start_offset_rad: Offset of the start configuration from the task's q0 [rad], (n,).
        noise_seed: Seed of the in-run randomness (noise, jitter, lost frames), in [0, 2**63).
    """

    mass_scale: np.ndarray
    com_offset_m: np.ndarray
    inertia_scale: np.ndarray
    payload_mass_kg: float
    payload_com_m: np.ndarray
    viscous_Nm_s_per_rad: np.ndarray
    coulomb_Nm: np.ndarray
    angle_quantum_rad: float
    velocity_noise_rad_s: float
    period_jitter_s: float
    lost_frame_probability: float
    start_offset_rad: np.ndarray
    noise_seed: int = field(default=0)

    def __post_init__(self) -> None:
        n = int(np.size(self.mass_scale))
        shapes = {"com_offset_m": (n, 3), "payload_com_m": (3,)}
        for name in _ARRAYS:
            array = _readonly(getattr(self, name), shapes.get(name, (n,)), f"perturbation.{name}")
            object.__setattr__(self, name, array)
        checks = (
            ("mass_scale", np.all(self.mass_scale > 0), "factors > 0"),
            ("inertia_scale", np.all(self.inertia_scale > 0), "factors > 0"),
            ("viscous_Nm_s_per_rad", np.all(self.viscous_Nm_s_per_rad >= 0), "friction >= 0"),
            ("coulomb_Nm", np.all(self.coulomb_Nm >= 0), "friction >= 0"),
        )
        for name, ok, expected in checks:
            if not ok:
                raise InputError(f"perturbation.{name}", getattr(self, name).tolist(), expected)
        for name in ("payload_mass_kg", "angle_quantum_rad", "velocity_noise_rad_s", "period_jitter_s"):
            object.__setattr__(self, name, _scalar(getattr(self, name), f"perturbation.{name}", 0.0, math.inf))
        probability = _scalar(self.lost_frame_probability, "perturbation.lost_frame_probability", 0.0, 1.0)
        object.__setattr__(self, "lost_frame_probability", probability)
        if isinstance(self.noise_seed, bool) or not isinstance(self.noise_seed, int | np.integer):
            raise InputError("perturbation.noise_seed", self.noise_seed, "an integer in [0, 2**63)")
        if not 0 <= int(self.noise_seed) < 2**63:
            raise InputError("perturbation.noise_seed", self.noise_seed, "an integer in [0, 2**63)")
        object.__setattr__(self, "noise_seed", int(self.noise_seed))

    @property
    def n_joints(self) -> int:
        """Number n of joints the perturbation is drawn for."""
        return int(self.mass_scale.size)

    def apply(self, robot: Robot) -> Robot:
        """A copy of ``robot`` with the perturbed inertias, the payload and this friction; ``robot`` is untouched.

        Link i's spatial inertia becomes ``Inertia(m_i s_i, c_i + Δc_i, I_i r_i)`` (Pinocchio's
        ``Inertia.inertia`` is about the centre of mass, so r_i scales the rotational part alone; the
        armature, a rotor inertia, is not scaled). The payload is a point mass added to the inertia of
        the tip frame's parent joint at ``placement.act(payload_com_m)``; a zero payload adds nothing,
        so the nominal perturbation leaves M(q) and g(q) unchanged to the bit. The model hash, limits
        and sources stay those of the nominal robot files.

        Raises:
            InputError: the robot has another number of joints.
        """
        n = robot.n_joints
        if n != self.n_joints:
            raise InputError(
                "perturbation", f"{self.n_joints} joints", f"a robot of {self.n_joints} joints ('{robot.name}' has {n})"
            )
        model = robot.model.copy()
        for joint in range(1, model.njoints):
            i = joint - 1  # one coordinate per joint, base to tip (load_robot checks it)
            inertia = model.inertias[joint]
            model.inertias[joint] = pin.Inertia(
                inertia.mass * self.mass_scale[i],
                inertia.lever + self.com_offset_m[i],
                inertia.inertia * self.inertia_scale[i],
            )
        if self.payload_mass_kg > 0:
            frame = model.frames[robot.tip_frame_id]
            point = frame.placement.act(np.array(self.payload_com_m))  # tip frame -> parent joint frame
            payload = pin.Inertia(self.payload_mass_kg, point, np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + payload
        return dataclasses.replace(
            robot,
            model=model,
            viscous_friction_Nm_s_per_rad=self.viscous_Nm_s_per_rad,
            coulomb_friction_Nm=self.coulomb_Nm,
        )

    def as_row(self) -> dict[str, float | int]:
        """Flat columns for a results table: per-joint values numbered 1..n, base to tip."""
        joints = range(1, self.n_joints + 1)
        row: dict[str, float | int] = {}
        row.update({f"mass_scale_{i}": float(v) for i, v in zip(joints, self.mass_scale, strict=True)})
        for axis, column in zip("xyz", self.com_offset_m.T, strict=True):
            row.update({f"com_offset_{axis}_{i}": float(v) for i, v in zip(joints, column, strict=True)})
        row.update({f"inertia_scale_{i}": float(v) for i, v in zip(joints, self.inertia_scale, strict=True)})
        row["payload_mass_kg"] = self.payload_mass_kg
        row.update({f"payload_com_{axis}_m": float(v) for axis, v in zip("xyz", self.payload_com_m, strict=True)})
        row.update({f"viscous_{i}": float(v) for i, v in zip(joints, self.viscous_Nm_s_per_rad, strict=True)})
        row.update({f"coulomb_{i}": float(v) for i, v in zip(joints, self.coulomb_Nm, strict=True)})
        for name in ("angle_quantum_rad", "velocity_noise_rad_s", "period_jitter_s", "lost_frame_probability"):
            row[name] = getattr(self, name)
        row.update({f"start_offset_{i}_rad": float(v) for i, v in zip(joints, self.start_offset_rad, strict=True)})
        row["noise_seed"] = self.noise_seed
        return row

    @classmethod
    def from_row(cls, row: Mapping[str, Any], n: int) -> Perturbation:
        """The perturbation of a table row written by :meth:`as_row` (exact inverse), for n joints."""

        def number(column: str) -> float:
            if column not in row:
                raise InputError(f"row.{column}", None, f"a number (the column is missing; as_row of {n} joints)")
            try:
                return float(row[column])
            except (TypeError, ValueError) as exc:
                raise InputError(f"row.{column}", row[column], "a number") from exc

        def vector(pattern: str) -> np.ndarray:
            return np.array([number(pattern.format(i)) for i in range(1, n + 1)])

        if "noise_seed" not in row:
            raise InputError("row.noise_seed", None, "an integer (the column is missing)")
        seed = row["noise_seed"]
        if isinstance(seed, str) and seed.strip().isdigit():
            seed = int(seed)
        if isinstance(seed, float | np.floating):
            raise InputError("row.noise_seed", seed, "an integer (a float loses the low digits of the seed)")
        return cls(
            mass_scale=vector("mass_scale_{}"),
            com_offset_m=np.column_stack([vector(f"com_offset_{axis}_{{}}") for axis in "xyz"]),
            inertia_scale=vector("inertia_scale_{}"),
            payload_mass_kg=number("payload_mass_kg"),
            payload_com_m=np.array([number(f"payload_com_{axis}_m") for axis in "xyz"]),
            viscous_Nm_s_per_rad=vector("viscous_{}"),
            coulomb_Nm=vector("coulomb_{}"),
            angle_quantum_rad=number("angle_quantum_rad"),
            velocity_noise_rad_s=number("velocity_noise_rad_s"),
            period_jitter_s=number("period_jitter_s"),
            lost_frame_probability=number("lost_frame_probability"),
            start_offset_rad=vector("start_offset_{}_rad"),
            noise_seed=seed,  # type: ignore[arg-type]  # checked by __post_init__
        )


def _range(value: Any, where: str) -> UniformRange:
    """A range ``[low, high]`` or a number (a fixed value) from a file; ordering is checked by the model."""
    value = yaml_number(value)
    items = value if isinstance(value, list) else [value, value]
    if len(items) == 2:
        numbers = [yaml_number(v) for v in items]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in numbers):
            return UniformRange(float(numbers[0]), float(numbers[1]))
    raise SchemaError(where, value, "a number (a fixed value) or a range [low, high] of two numbers")


def _ranges(value: Any, where: str, count: int | None = None) -> tuple[UniformRange, ...]:
    """One range (a number or ``[low, high]``) or a list of ranges and numbers (n per joint, or ``count``).

    A list of numbers is one range (two numbers), except a list of exactly ``count`` numbers when
    ``count`` is not 2 (the payload's x, y, z).
    """
    if isinstance(value, list) and count is not None and len(value) == count and count != 2:
        return tuple(_range(v, f"{where}[{i}]") for i, v in enumerate(value))  # one number per coordinate
    if isinstance(value, list) and any(isinstance(v, list) for v in value):
        if count is not None and len(value) != count:
            raise SchemaError(where, value, f"one range for all coordinates, or {count} ranges (x, y, z)")
        return tuple(_range(v, f"{where}[{i}]") for i, v in enumerate(value))
    one = _range(value, where)
    return (one,) * (count or 1)


def uncertainty_from_dict(data: Mapping[str, Any], source: str | Path | None = None) -> UncertaintyModel:
    """Build an :class:`UncertaintyModel` from a file's mapping; raise :class:`SchemaError` on any bad key."""
    origin = str(source) if source is not None else "uncertainty"
    if not isinstance(data, Mapping):
        raise SchemaError(origin, type(data).__name__, "a mapping of uncertainty-file keys")
    if data.get("schema") != UNCERTAINTY_SCHEMA:
        raise SchemaError(f"{origin}: schema", data.get("schema"), f"'{UNCERTAINTY_SCHEMA}'")
    if data.get("schema_version") != UNCERTAINTY_SCHEMA_VERSION:
        raise SchemaError(f"{origin}: schema_version", data.get("schema_version"), str(UNCERTAINTY_SCHEMA_VERSION))
    where = f"{origin}: "
    for key in data:
        if key not in _TOP_KEYS:
            raise SchemaError(
                f"{where}{key}", data[key], f"a known key (unknown key; the schema's keys are {', '.join(_TOP_KEYS)})"
            )
    values: dict[str, Any] = {}
    paths = {spec.path: spec for spec in _FIELDS}
    paths_of = {spec.attribute: spec.path for spec in _FIELDS}
    for section, keys in _SECTIONS.items():
        block = data.get(section)
        if block is None:
            continue
        if not isinstance(block, Mapping):
            raise SchemaError(f"{where}{section}", block, f"a mapping with keys among {', '.join(keys)}")
        for key, value in block.items():
            if key not in keys:
                raise SchemaError(
                    f"{where}{section}.{key}",
                    value,
                    f"a known key (unknown key; the keys of {section} are {', '.join(keys)})",
                )
            if value is None:
                continue
            spec = paths[f"{section}.{key}"]
            path = f"{where}{spec.path}"
            if spec.attribute == "payload_com_m":
                values[spec.attribute] = _ranges(value, path, count=3)
            elif spec.per_joint:
                values[spec.attribute] = _ranges(value, path)
            else:
                values[spec.attribute] = _range(value, path)
    for relative, absolute in _RELATIVE.items():
        if relative in values and absolute in values:
            section, key = paths_of[relative].split(".")
            raise SchemaError(
                f"{where}{paths_of[relative]}",
                data[section][key],
                f"absent when {paths_of[absolute]} is given: one of the two (an absolute or a relative range)",
            )
    robot = data.get("robot")
    if robot is not None and not isinstance(robot, str):
        raise SchemaError(f"{where}robot", robot, "a robot name (a string) or no robot key")
    return UncertaintyModel(
        name=str(data.get("name") or (Path(source).stem if source is not None else "uncertainty")),
        robot=robot or None,
        description=str(data.get("description") or "").strip(),
        sources=str(data.get("sources") or "").strip(),
        source=None if source is None else Path(source),
        **values,
    )


def shipped_uncertainty_names() -> tuple[str, ...]:
    """Names of the uncertainty files shipped under ``robot_params/uncertainty/``."""
    folder = robot_params_dir() / "uncertainty"
    return tuple(sorted(p.stem for p in folder.glob("*.yaml")))


def load_uncertainty(source: str | Path) -> UncertaintyModel:
    """Read an uncertainty file (YAML, or JSON by suffix); a bare name finds a shipped one (pa10_default).

    Raises:
        SchemaError: the file is missing, unreadable, not valid YAML/JSON, or breaks the schema.
    """
    file = Path(source)
    if not file.is_file():
        shipped = robot_params_dir() / "uncertainty" / f"{source}.yaml"
        if "/" in str(source) or not shipped.is_file():
            raise SchemaError(
                "uncertainty",
                str(source),
                f"an existing uncertainty file or a shipped name ({', '.join(shipped_uncertainty_names())})",
            )
        file = shipped
    try:
        text = file.read_text(encoding="utf-8")
        data = json.loads(text) if file.suffix == ".json" else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError) as exc:
        raise SchemaError("uncertainty", str(file), f"a readable UTF-8 file ({type(exc).__name__})") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise SchemaError("uncertainty", str(file), f"valid YAML (parse error{line})") from exc
    except json.JSONDecodeError as exc:
        raise SchemaError("uncertainty", str(file), f"valid JSON (parse error at line {exc.lineno})") from exc
    return uncertainty_from_dict(data, source=file)
