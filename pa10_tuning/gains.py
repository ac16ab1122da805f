"""Gain files: outer-loop K, inner-loop PI, where the PI runs, periods and the null-space gain.

Schema ``pa10_tuning.gains`` version 1 (YAML; JSON with the same keys is accepted)::

    schema: pa10_tuning.gains
    schema_version: 1
    name: paper_case_a
    robot: pa10_7ce                        # optional: checked against the bounds file's model hash
    outer_loop:
      K_per_s: [40, 50, 40, 12, 12, 12]    # diagonal of K [1/s], or the full symmetric matrix (rows)
    inner_loop:
      location: controller                 # controller (drives in torque mode) | drives (velocity mode)
      architecture: pi                     # pi (the chapter's) | pi+gravity | scheduled (torque mode only)
      Kp_Nm_s_per_rad: [80, 120, ...]      # one number (scalar gain) or one per joint; null if unknown
      Ki_Nm_per_rad: [36, 50, ...]         # same shape rules as Kp
      # scheduled: Kp_per_s (ω [1/s]) and Ki_per_s2 (ω α [1/s²]) per unit inertia instead
      period_s: 0.01                       # PI period where it runs (controller: a divisor of controller.period_s)
    controller:
      period_s: 0.01                       # RMRC period [s]
    null_space:
      gain: 2.5                            # λ of the secondary task, Eq. (55) (0: none)

The PI law is Eqs. (14)-(15): ``tau = Kp ṽ + Ki ξ``, ``ξ̇ = ṽ``, ``ṽ = v_d - q̇``; the RMRC law is
Eq. (13): ``v_d = J†(ẋ_d + K x̃) + (I - J†J) q̇0``. The architectures ``pi+gravity`` and ``scheduled`` add the
controller's nominal model to the PI (:mod:`pa10_tuning.architecture`, docs/theory.md §16).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

from .architecture import ARCHITECTURES, DEFAULT_ARCHITECTURE, GAIN_KEYS, Architecture
from .errors import InputError, SchemaError
from .fileio import yaml_number
from .names import check_name
from .robot import read_robot_reference
from .task import is_robot_name, robot_names

GAINS_SCHEMA = "pa10_tuning.gains"
GAINS_SCHEMA_VERSION = 1
Location = Literal["controller", "drives"]
#: Largest gain a file may hold, in its SI unit (K [1/s], K_p [N m s/rad], K_i [N m/rad]). No controller runs
#: beyond it: K_p = 1e12 N m s/rad turns a speed error of 1 nrad/s, far below any encoder's resolution, into
#: 1 kN m, and K = 1e12 1/s is a picosecond time constant. The certificate's arithmetic (products of gains and
#: model constants) stays finite far above it; at 1e300 it overflows.
GAIN_MAX = 1e12
_GAIN_RULE = f"a positive number <= {GAIN_MAX:g} (no controller runs larger gains)"


@dataclass(frozen=True, eq=False)
class GainSet:
    """The gains of the two-loop controller.

    Attributes:
        K: Outer-loop gain [1/s], (m, m), symmetric positive definite.
        Kp: Inner-loop proportional gains [N m s/rad], (n,) or (1,) for a scalar gain; None if unknown. For the
            ``scheduled`` architecture, ω [1/s] per unit inertia.
        Ki: Inner-loop integral gains [N m/rad], same shape as Kp; None if unknown. For ``scheduled``, ω α [1/s²].
        architecture: The torque-mode inner loop (:data:`~pa10_tuning.architecture.ARCHITECTURES`): ``pi`` (the
            chapter's), ``pi+gravity`` or ``scheduled`` (docs/theory.md §16).
        location: Where the PI runs: ``controller`` (torque mode) or ``drives`` (velocity mode).
        inner_period_s: Sampling period of the PI [s].
        controller_period_s: Period of the RMRC loop [s].
        null_space_gain: λ of Eq. (55) [dimensionless, as in the chapter]; 0 disables the term.
        notes: Free text lines carried into outputs (for example why the PI gains are unknown).
        robot: The robot the set is for, "" if not named: a shipped robot's name, or the absolute path of its files
            (a path in the gain file is relative to that file).
        provenance: Where the set came from (written by ``tune``), free-form.
    """

    name: str
    K: np.ndarray
    Kp: np.ndarray | None
    Ki: np.ndarray | None
    location: Location
    inner_period_s: float
    controller_period_s: float
    null_space_gain: float = 0.0
    robot: str = ""
    description: str = ""
    source: str = ""
    notes: tuple[str, ...] = field(default=())
    provenance: Mapping[str, Any] = field(default_factory=dict)
    robots: tuple[str, ...] = field(default=())
    architecture: Architecture = DEFAULT_ARCHITECTURE

    @property
    def fits(self) -> tuple[str, ...]:
        """Names of the robots these gains are written for (``robots``, else the robot's own name)."""
        return self.robots or ((self.robot,) if is_robot_name(self.robot) else ())  # a path names no model

    @property
    def inner_gains_known(self) -> bool:
        """False when the PI gains are not known (the PA10 drives' velocity PI, Case B)."""
        return self.Kp is not None and self.Ki is not None

    def joint_gains(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(Kp, Ki)`` as (n,) arrays, a scalar gain broadcast to every joint.

        Raises:
            SchemaError: the gains are unknown, or K_p or K_i has neither 1 nor n entries (naming which).
        """
        if self.Kp is None or self.Ki is None:
            raise SchemaError(f"{self.source or self.name}: inner_loop", None, "known Kp and Ki")
        self._check_inner(n)
        return np.broadcast_to(self.Kp, (n,)).copy(), np.broadcast_to(self.Ki, (n,)).copy()

    @property
    def gain_keys(self) -> tuple[str, str]:
        """The file keys of K_p and K_i for this set's architecture (``Kp_per_s``/``Ki_per_s2`` when scheduled)."""
        (kp, _), (ki, _) = GAIN_KEYS[self.architecture]
        return kp, ki

    def _check_inner(self, n: int) -> None:
        for key, gains in zip(self.gain_keys, (self.Kp, self.Ki), strict=True):
            if gains is not None and gains.size not in (1, n):
                raise SchemaError(
                    f"{self.source or self.name}: inner_loop.{key}",
                    gains.tolist(),
                    f"one number or {n} numbers (the robot has n = {n} joints)",
                )

    def check_dimensions(self, n: int, m: int) -> None:
        """Raise :class:`SchemaError` unless K is (m, m) and Kp, Ki have 1 or n entries."""
        where = self.source or self.name
        if self.K.shape != (m, m):
            raise SchemaError(
                f"{where}: outer_loop.K_per_s",
                self.K.tolist(),
                f"{m} diagonal entries or an {m}x{m} matrix (task dimension m = {m})",
            )
        self._check_inner(n)

    def to_dict(self) -> dict[str, Any]:
        """The YAML/JSON mapping of this gain set (inverse of :func:`gains_from_dict`)."""
        diagonal = np.allclose(self.K, np.diag(np.diag(self.K)), rtol=0, atol=0)

        def gains(values: np.ndarray | None) -> Any:
            if values is None:
                return None
            return float(values[0]) if values.size == 1 else [float(v) for v in values]

        document: dict[str, Any] = {
            "schema": GAINS_SCHEMA,
            "schema_version": GAINS_SCHEMA_VERSION,
            "name": self.name,
            "robot": self.robot,
            **({"robots": list(self.robots)} if self.robots else {}),
            "description": self.description,
            "outer_loop": {"K_per_s": [float(v) for v in np.diag(self.K)] if diagonal else self.K.tolist()},
            "inner_loop": {
                "location": self.location,
                "architecture": self.architecture,
                self.gain_keys[0]: gains(self.Kp),
                self.gain_keys[1]: gains(self.Ki),
                "period_s": self.inner_period_s,
            },
            "controller": {"period_s": self.controller_period_s},
            "null_space": {"gain": self.null_space_gain},
        }
        if self.notes:
            document["notes"] = list(self.notes)
        if self.provenance:
            document["provenance"] = dict(self.provenance)
        return document

    def to_yaml(self) -> str:
        """YAML text of :meth:`to_dict`."""
        return yaml.safe_dump(self.to_dict(), sort_keys=False, allow_unicode=True, width=100)


def _positive(value: Any, where: str, unit: str) -> float:
    value = yaml_number(value)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise SchemaError(where, value, f"a positive finite number [{unit}]")
    return float(value)


def _gain(value: Any, where: str, unit: str) -> float:
    gain = _positive(value, where, unit)
    if gain > GAIN_MAX:
        raise SchemaError(where, gain, f"{_GAIN_RULE} [{unit}]")
    return gain


def check_pi_period(controller_period_s: float, inner_period_s: float, field: str) -> None:
    """Raise :class:`InputError` naming ``field`` unless the PI period divides the controller period.

    In torque mode the controller runs the PI every frame and the RMRC every controller period, so the
    controller period must be a whole number (>= 1) of PI periods.
    """
    ratio = controller_period_s / inner_period_s
    if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
        raise InputError(
            field, inner_period_s,
            f"a divisor of the controller period {controller_period_s:g} s (the controller runs the PI every frame"
            " and the RMRC every controller period)",
        )  # fmt: skip


def _gain_vector(value: Any, where: str, unit: str) -> np.ndarray | None:
    if value is None:
        return None
    items = value if isinstance(value, list) else [value]
    if not items:
        raise SchemaError(where, value, f"a positive number or a list of positive numbers [{unit}]")
    return np.array([_gain(v, where, unit) for v in items])


def _outer_gain(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise SchemaError(where, value, "a list of diagonal entries or a list of matrix rows [1/s]")
    if all(isinstance(row, list) for row in value):
        entries = [[yaml_number(v) for v in row] for row in value]
        if any(isinstance(v, bool) or not isinstance(v, int | float) for row in entries for v in row):
            raise SchemaError(where, value, "a square matrix of numbers [1/s]")
        try:
            matrix = np.array(entries, dtype=float)
        except (TypeError, ValueError) as exc:
            raise SchemaError(where, value, "a square matrix of numbers [1/s]") from exc
        if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or not np.all(np.isfinite(matrix)):
            raise SchemaError(where, value, "a square matrix of finite numbers [1/s]")
        if not np.allclose(matrix, matrix.T, rtol=1e-12, atol=1e-12 * np.abs(matrix).max()):
            raise SchemaError(where, value, "a symmetric positive definite matrix (K is not symmetric)")
    else:
        entries = [yaml_number(v) for v in value]
        for v in entries:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise SchemaError(where, value, "finite numbers [1/s]")
        matrix = np.diag(np.array(entries, dtype=float))
    if np.abs(matrix).max() > GAIN_MAX:
        raise SchemaError(where, value, f"entries of magnitude <= {GAIN_MAX:g} [1/s] (no controller runs larger gains)")
    eigenvalues = np.linalg.eigvalsh(matrix)
    if eigenvalues[0] <= 0:
        raise SchemaError(
            where, value, f"a symmetric positive definite matrix (smallest eigenvalue {eigenvalues[0]:.4g})"
        )
    return matrix


def gains_from_dict(data: Mapping[str, Any], source: str = "gains") -> GainSet:
    """Build a :class:`GainSet` from a gain file's mapping; raise :class:`SchemaError` on any bad key."""
    if not isinstance(data, Mapping):
        raise SchemaError(source, type(data).__name__, "a mapping of gain-file keys")
    if data.get("schema") != GAINS_SCHEMA:
        raise SchemaError(f"{source}: schema", data.get("schema"), f"'{GAINS_SCHEMA}'")
    if data.get("schema_version") != GAINS_SCHEMA_VERSION:
        raise SchemaError(f"{source}: schema_version", data.get("schema_version"), str(GAINS_SCHEMA_VERSION))
    where = f"{source}: "
    outer = data.get("outer_loop") or {}
    inner = data.get("inner_loop") or {}
    controller = data.get("controller") or {}
    null_space = data.get("null_space") or {}
    for key, block in (
        ("outer_loop", outer),
        ("inner_loop", inner),
        ("controller", controller),
        ("null_space", null_space),
    ):
        if not isinstance(block, Mapping):
            raise SchemaError(f"{where}{key}", block, "a mapping")
    K = _outer_gain(outer.get("K_per_s"), f"{where}outer_loop.K_per_s")
    location = inner.get("location")
    if location not in ("controller", "drives"):
        raise SchemaError(
            f"{where}inner_loop.location", location, "'controller' (torque mode) or 'drives' (velocity mode)"
        )
    architecture = inner.get("architecture", DEFAULT_ARCHITECTURE)
    if architecture not in ARCHITECTURES:
        raise SchemaError(
            f"{where}inner_loop.architecture", architecture,
            "one of " + ", ".join(f"'{a}'" for a in ARCHITECTURES) + " ('pi' is the chapter's PI)",
        )  # fmt: skip
    if architecture != "pi" and location != "controller":
        raise SchemaError(
            f"{where}inner_loop.architecture", architecture,
            "'pi' in velocity mode (location: drives): the drives' own PI has no model; the others run in the"
            " controller",
        )  # fmt: skip
    (kp_key, kp_unit), (ki_key, ki_unit) = GAIN_KEYS[architecture]
    for (other, _), mine in zip(
        GAIN_KEYS["scheduled" if kp_key == "Kp_Nm_s_per_rad" else "pi"], (kp_key, ki_key), strict=True
    ):
        if other in inner:
            raise SchemaError(
                f"{where}inner_loop.{other}", inner[other], f"'{mine}' for the {architecture} architecture"
            )
    Kp = _gain_vector(inner.get(kp_key), f"{where}inner_loop.{kp_key}", kp_unit)
    Ki = _gain_vector(inner.get(ki_key), f"{where}inner_loop.{ki_key}", ki_unit)
    if (Kp is None) != (Ki is None):
        raise SchemaError(f"{where}inner_loop", "one of Kp, Ki is null", "both Kp and Ki given, or both null (unknown)")
    if Kp is not None and Ki is not None and Kp.size != Ki.size:  # which one is wrong needs the robot: name both
        raise SchemaError(
            f"{where}inner_loop.{kp_key}/{ki_key}",
            f"{Kp.size} and {Ki.size} numbers",
            "the same count in both: one number each (a gain for every joint) or one per joint",
        )
    if Kp is None and location == "controller":
        raise SchemaError(f"{where}inner_loop.{kp_key}", None, "known gains when the PI runs in the controller")
    controller_period = _positive(controller.get("period_s"), f"{where}controller.period_s", "s")
    inner_period = _positive(inner.get("period_s", controller_period), f"{where}inner_loop.period_s", "s")
    if location == "controller":
        try:
            check_pi_period(controller_period, inner_period, f"{where}inner_loop.period_s")
        except InputError as exc:
            raise SchemaError(exc.field, exc.value, exc.expected) from None
    gain = yaml_number(null_space.get("gain", 0.0))
    if isinstance(gain, bool) or not isinstance(gain, int | float) or not math.isfinite(gain) or gain < 0:
        raise SchemaError(f"{where}null_space.gain", gain, "a number >= 0 (λ of Eq. (55))")
    notes = data.get("notes") or []
    if not isinstance(notes, list):
        raise SchemaError(f"{where}notes", notes, "a list of sentences")
    return GainSet(
        name=check_name(str(data["name"]) if "name" in data else Path(source).stem, f"{where}name"),
        K=K,
        Kp=Kp,
        Ki=Ki,
        location=location,
        inner_period_s=inner_period,
        controller_period_s=controller_period,
        null_space_gain=float(gain),
        robot=read_robot_reference(data.get("robot"), f"{where}robot", source),
        robots=robot_names(data.get("robots"), f"{source}: robots"),
        description=str(data.get("description") or ""),
        source=source,
        notes=tuple(str(n).strip() for n in notes),
        provenance=dict(data.get("provenance") or {}),
        architecture=architecture,
    )


def load_gains(path: str | Path) -> GainSet:
    """Read a gain file (YAML, or JSON by suffix); a bare name finds a shipped set (paper_case_a)."""
    file = Path(path)
    if not file.is_file():
        from .robot import robot_params_dir

        shipped = robot_params_dir() / "gains" / f"{path}.yaml"
        if "/" in str(path) or not shipped.is_file():
            raise SchemaError("gains", str(path), "an existing gain file or a shipped set (paper_case_a, paper_case_b)")
        file = shipped
    try:
        text = file.read_text(encoding="utf-8")
        data = json.loads(text) if file.suffix == ".json" else yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError, json.JSONDecodeError) as exc:
        raise SchemaError("gains", str(path), f"a readable YAML or JSON file ({type(exc).__name__})") from exc
    return gains_from_dict(data, source=str(file))
