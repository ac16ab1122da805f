"""Stage 1: bounds on the model constants that Proposition 1 needs (chapter §2.1 and §3).

Over a configuration domain D_q (docs/theory.md §7): the joint-limit box (or a user box) for the inertia,
Coriolis and gravity constants, restricted for the Jacobian constants to
``sigma_min(J_A) >= s_min`` and ``|cos beta| >= c_min``. Every constant is

1. sampled: the extreme over uniform random configurations, evaluated in seeded batches on all
   cores, with memory that does not grow with the sample count;
2. refined: a local optimisation (scipy's bounded Powell method, derivative-free because eigenvalues
   and norms are not smooth) started at the worst samples, kept inside D_q;
3. inflated by a safety factor (sup-constants times the factor, inf-constants divided by it).

The result is a sampled estimate, not a proof: a sampled supremum can only underestimate the true
one (docs/theory.md W4). The tensor constants k_C, k_H and k'_dJp are bounded per sample by a rigorous
over-bound of their bilinear norm, and a lower estimate is reported beside them.
"""

from __future__ import annotations

import heapq
import json
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from scipy import optimize

from .errors import DomainError, InputError, SchemaError
from .fileio import package_versions, write_json_atomic
from .model import ArmModel, analytic_jacobian, analytic_jacobian_partials, euler_zyx, pseudo_inverse_partials
from .robot import Robot, load_robot
from .tensors import tensor_norm_lower_estimate, tensor_norm_over_bound

BOUNDS_SCHEMA = "pa10_tuning.model_bounds"
BOUNDS_SCHEMA_VERSION = 1

Kind = Literal["sup", "inf"]


@dataclass(frozen=True)
class ConstantSpec:
    """What a model constant is: its name, symbol, unit, equation and whether it is a sup or an inf."""

    name: str
    symbol: str
    unit: str
    kind: Kind
    over: Literal["box", "D_q"]
    description: str


#: The sampled measures, in the order they appear in tables and files.
MEASURES: tuple[ConstantSpec, ...] = (
    ConstantSpec("lambda_min_M", "λmin{M}", "kg m^2", "inf", "box", "inf_q λmin(M(q)), Property 2 / Eq. (33)"),
    ConstantSpec("lambda_max_M", "λmax{M}", "kg m^2", "sup", "box", "sup_q λmax(M(q)), Property 2 / Eq. (33)"),
    ConstantSpec("k_C", "k_C", "kg m^2", "sup", "box", "|C(q,w)y| <= k_C |w||y|, Eq. (11), Christoffel C"),
    ConstantSpec("k_g", "k_g", "N m", "sup", "box", "|g(q)| <= k_g, Eq. (12)"),
    ConstantSpec("k_J", "k_J", "SI (m/rad, rad/rad)", "sup", "D_q", "|J(q)| <= k_J, Eq. (5)"),
    ConstantSpec("k_Jp", "k_Jp", "SI (rad/m, rad/rad)", "sup", "D_q", "|J†(q)| <= k_Jp = 1/inf σmin(J), Eq. (6)"),
    ConstantSpec("k_H", "k_H", "SI per rad", "sup", "D_q", "|Σ u_i ∂J/∂q_i| <= k_H |u|, docs/theory.md (D13)"),
    ConstantSpec(
        "k_dJp_rate",
        "k'_dJp",
        "SI s (per rad/s)",
        "sup",
        "D_q",
        "|dJ†/dt| <= k'_dJp |q̇|, Eq. (7'), docs/theory.md §6.4",
    ),
)
#: Constants derived from the measures without sampling of their own.
DERIVED: tuple[ConstantSpec, ...] = (
    ConstantSpec("k_M", "k_M", "kg m^2", "sup", "box", "|M(q)y| <= k_M |y|, Eq. (10); exactly λmax{M}"),
    ConstantSpec("k_dJp", "k_dJp", "SI (per s)", "sup", "D_q", "|dJ†/dt| <= k_dJp for |q̇| <= V̄, Eq. (7), variant A"),
)
CONSTANT_ORDER = (
    "lambda_min_M",
    "lambda_max_M",
    "k_M",
    "k_C",
    "k_g",
    "k_J",
    "k_Jp",
    "k_H",
    "k_dJp_rate",
    "k_dJp",
)
TENSOR_MEASURES = ("k_C", "k_H", "k_dJp_rate")
HISTOGRAM_EDGES = np.logspace(-6.0, 4.0, 201)
HISTOGRAM_MEASURES = ("lambda_min_M", "lambda_max_M", "sigma_min_J")


@dataclass(frozen=True, eq=False)
class ConfigurationDomain:
    """The configuration domain D_q (docs/theory.md §7).

    Attributes:
        lower_rad, upper_rad: The box [rad], (n,).
        s_min: Smallest admissible σmin of the task Jacobian [SI] (the Jacobian constants only).
        c_min: Smallest admissible |cos beta| when Euler angles are task coordinates.
        joint_speed_bound_rad_s: V̄ [rad/s], the |q̇| bound for which the paper's k_dJp is stated.
        box_source: ``"joint limits"``, ``"operating limits"`` or ``"user"``.
    """

    lower_rad: np.ndarray
    upper_rad: np.ndarray
    s_min: float
    c_min: float
    joint_speed_bound_rad_s: float
    box_source: str = "joint limits"

    def __post_init__(self) -> None:
        for name in ("lower_rad", "upper_rad"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        if self.lower_rad.shape != self.upper_rad.shape or self.lower_rad.ndim != 1:
            raise InputError("domain", (self.lower_rad.shape, self.upper_rad.shape), "two vectors of equal length")
        bad = ~(np.isfinite(self.lower_rad) & np.isfinite(self.upper_rad) & (self.lower_rad < self.upper_rad))
        if np.any(bad):
            j = int(np.argmax(bad))
            raise InputError(
                f"domain joint {j + 1}",
                (float(self.lower_rad[j]), float(self.upper_rad[j])),
                "finite limits with lower < upper",
            )
        if not (math.isfinite(self.s_min) and self.s_min >= 0):
            raise InputError("s_min", self.s_min, "a number >= 0 (σmin(J) threshold)")
        if not (math.isfinite(self.c_min) and 0 <= self.c_min < 1):
            raise InputError("c_min", self.c_min, "a number in [0, 1) (|cos beta| threshold)")
        if not (math.isfinite(self.joint_speed_bound_rad_s) and self.joint_speed_bound_rad_s > 0):
            raise InputError("joint_speed_bound_rad_s", self.joint_speed_bound_rad_s, "a positive speed [rad/s]")

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        *,
        s_min: float = 0.1,
        c_min: float = 0.5,
        joint_speed_bound_rad_s: float | None = None,
        box: tuple[np.ndarray, np.ndarray] | None = None,
        operating_limits: bool = False,
    ) -> ConfigurationDomain:
        """The default domain of a robot: its joint-limit box (or a user box).

        Args:
            robot: The robot.
            s_min, c_min: Thresholds of docs/theory.md §7 (defaults 0.1 and 0.5: beta within ±60 deg).
            joint_speed_bound_rad_s: V̄; defaults to the norm of the robot's joint speed limits.
            box: ``(lower, upper)`` [rad] replacing the joint limits.
            operating_limits: Use the sidecar's symmetric operating limits as the box.
        """
        source = "joint limits"
        lower, upper = robot.lower_limit_rad, robot.upper_limit_rad
        if operating_limits:
            if robot.operating_limits_rad is None:
                raise InputError(
                    "operating_limits", True, f"a robot whose sidecar has operating_limits_deg ({robot.name} has none)"
                )
            lower, upper, source = -robot.operating_limits_rad, robot.operating_limits_rad, "operating limits"
        if box is not None:
            lower, upper, source = np.asarray(box[0], float), np.asarray(box[1], float), "user"
            if lower.shape != (robot.n_joints,) or upper.shape != (robot.n_joints,):
                raise InputError(
                    "box", (lower.tolist(), upper.tolist()), f"two vectors of {robot.n_joints} angles [rad]"
                )
        speed = joint_speed_bound_rad_s
        if speed is None:
            speed = float(np.linalg.norm(robot.velocity_limit_rad_s))
        return cls(lower, upper, float(s_min), float(c_min), float(speed), source)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description, with the statement of what each constant is bounded over."""
        return {
            "q_lower_rad": self.lower_rad.tolist(),
            "q_upper_rad": self.upper_rad.tolist(),
            "box_source": self.box_source,
            "s_min": self.s_min,
            "c_min": self.c_min,
            "joint_speed_bound_rad_s": self.joint_speed_bound_rad_s,
            "box_constants_over": "the box",
            "jacobian_constants_over": "D_q = {q in the box : sigma_min(J_A(q)) >= s_min and |cos beta(q)| >= c_min}",
            "statement": (
                "Certificates built on these constants hold only while q(t) stays in D_q; "
                "the analysis does not keep q(t) there (docs/theory.md §7)."
            ),
        }

    @classmethod
    def from_description(cls, data: Mapping[str, Any]) -> ConfigurationDomain:
        """Inverse of :meth:`describe`."""
        return cls(
            np.array(data["q_lower_rad"], float),
            np.array(data["q_upper_rad"], float),
            float(data["s_min"]),
            float(data["c_min"]),
            float(data["joint_speed_bound_rad_s"]),
            str(data.get("box_source", "joint limits")),
        )


@dataclass(frozen=True)
class SamplingOptions:
    """How to sample: counts, seed, batches, workers, refinement and the safety factor."""

    samples: int = 100_000
    seed: int = 0
    batch_size: int = 2048
    workers: int | None = None
    refine_starts: int = 4
    refine_evaluations: int = 400
    safety_factor: float = 1.1
    progress: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples <= 0:
            raise InputError("samples", self.samples, "a positive whole number of configurations")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError("seed", self.seed, "a non-negative whole number")
        if not isinstance(self.batch_size, int) or self.batch_size <= 0:
            raise InputError("batch_size", self.batch_size, "a positive whole number")
        if self.workers is not None and (not isinstance(self.workers, int) or self.workers <= 0):
            raise InputError("workers", self.workers, "a positive whole number of processes")
        if not isinstance(self.refine_starts, int) or self.refine_starts < 0:
            raise InputError("refine_starts", self.refine_starts, "a whole number >= 0")
        if not (math.isfinite(self.safety_factor) and self.safety_factor >= 1.0):
            raise InputError("safety_factor", self.safety_factor, "a number >= 1")

    def worker_count(self) -> int:
        """Processes to use: the option, else the CPUs this process may run on."""
        if self.workers is not None:
            return self.workers
        return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


@dataclass(frozen=True)
class ConstantBound:
    """One bounded model constant.

    Attributes:
        spec: What the constant is.
        sampled: The extreme over the samples.
        sampled_at_q: Configuration [rad] where it occurred.
        refined: The extreme after local optimisation (never less extreme than ``sampled``).
        at_q: Configuration [rad] of the refined extreme.
        safety_factor: Factor applied (sup: times; inf: divided by).
        value: The value to use: ``refined`` with the safety factor applied.
        lower_estimate: For k_C, k_H, k'_dJp, a value the true constant is known to reach (the
            sampled ``sampled`` is a per-sample over-bound of the bilinear norm).
    """

    spec: ConstantSpec
    sampled: float
    sampled_at_q: tuple[float, ...]
    refined: float
    at_q: tuple[float, ...]
    safety_factor: float
    value: float
    lower_estimate: float | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON form used in the bounds file's ``constants`` object."""
        record: dict[str, Any] = {
            "value": self.value,
            "unit": self.spec.unit,
            "sampled": self.sampled,
            "refined": self.refined,
            "safety_factor": self.safety_factor,
            "at_q": list(self.at_q),
            "sampled_at_q": list(self.sampled_at_q),
            "symbol": self.spec.symbol,
            "kind": self.spec.kind,
            "over": self.spec.over,
            "description": self.spec.description,
        }
        if self.lower_estimate is not None:
            record["lower_estimate"] = self.lower_estimate
            record["per_sample"] = "rigorous over-bound of the bilinear norm (min of unfolding spectral norms)"
        return record


@dataclass(frozen=True, eq=False)
class ModelBounds:
    """Result of the bounds stage: every constant with its provenance.

    Use :meth:`value` for the number to feed the certificate.
    """

    robot: Mapping[str, Any]
    domain: ConfigurationDomain
    constants: Mapping[str, ConstantBound]
    samples: int
    admissible_samples: int
    seed: int
    batch_size: int
    workers: int
    wall_time_s: float
    versions: Mapping[str, str]
    histograms: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    checks: Mapping[str, Any] = field(default_factory=dict)
    joint_inertia: Mapping[str, Any] = field(default_factory=dict)

    def value(self, name: str) -> float:
        """Value (after the safety factor) of constant ``name``."""
        return self.constants[name].value

    @property
    def model_hash(self) -> str:
        """Hash of the robot model the bounds belong to."""
        return str(self.robot["model_hash"])

    def joint_inertia_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Sampled range of each diagonal entry M_jj(q) [kg m^2] over the box, safety factor applied.

        Falls back to [λmin{M}, λmax{M}] (which always contains M_jj) for files without the range.
        """
        if self.joint_inertia:
            return np.array(self.joint_inertia["min_kg_m2"]), np.array(self.joint_inertia["max_kg_m2"])
        n = int(self.robot["n_joints"])
        return np.full(n, self.value("lambda_min_M")), np.full(n, self.value("lambda_max_M"))

    def to_json(self) -> dict[str, Any]:
        """The versioned JSON document written by ``pa10-tune bounds``."""
        return {
            "schema": BOUNDS_SCHEMA,
            "schema_version": BOUNDS_SCHEMA_VERSION,
            "statement": (
                "Sampled bounds: extremes over random configurations, refined by local optimisation and "
                "inflated by a safety factor. They are estimates, not proofs (docs/theory.md W4)."
            ),
            "robot": dict(self.robot),
            "domain": self.domain.describe(),
            "sampling": {
                "samples": self.samples,
                "admissible_samples": self.admissible_samples,
                "admissible_fraction": self.admissible_samples / self.samples,
                "seed": self.seed,
                "batch_size": self.batch_size,
                "workers": self.workers,
                "distribution": "uniform in the box; Jacobian constants over the admissible samples only",
            },
            "constants": {name: self.constants[name].to_json() for name in CONSTANT_ORDER},
            "checks": dict(self.checks),
            "joint_inertia": dict(self.joint_inertia),
            "histograms": {k: dict(v) for k, v in self.histograms.items()},
            "versions": dict(self.versions),
            "wall_time_s": self.wall_time_s,
        }

    def save(self, path: str | Path) -> Path:
        """Write the JSON document atomically."""
        return write_json_atomic(path, self.to_json())

    @classmethod
    def from_json(cls, document: Mapping[str, Any], source: str = "bounds") -> ModelBounds:
        """Read a document written by :meth:`to_json`; raise :class:`SchemaError` if it is not one."""
        if document.get("schema") != BOUNDS_SCHEMA:
            raise SchemaError(f"{source}: schema", document.get("schema"), f"'{BOUNDS_SCHEMA}'")
        if document.get("schema_version") != BOUNDS_SCHEMA_VERSION:
            raise SchemaError(f"{source}: schema_version", document.get("schema_version"), str(BOUNDS_SCHEMA_VERSION))
        specs = {s.name: s for s in MEASURES + DERIVED}
        constants: dict[str, ConstantBound] = {}
        try:
            for name in CONSTANT_ORDER:
                record = document["constants"][name]
                value = float(record["value"])
                positive = name in (
                    "lambda_min_M",
                    "lambda_max_M",
                    "k_M",
                    "k_J",
                    "k_Jp",
                )  # others may be 0 (k_g of a SCARA)
                if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
                    expected = "a positive finite number" if positive else "a finite number >= 0"
                    raise SchemaError(f"{source}: constants.{name}.value", record["value"], expected)
                constants[name] = ConstantBound(
                    spec=specs[name],
                    sampled=float(record["sampled"]),
                    sampled_at_q=tuple(record.get("sampled_at_q", record["at_q"])),
                    refined=float(record["refined"]),
                    at_q=tuple(record["at_q"]),
                    safety_factor=float(record["safety_factor"]),
                    value=value,
                    lower_estimate=record.get("lower_estimate"),
                )
            sampling = document["sampling"]
            return cls(
                robot=_robot_record(document.get("robot"), source),
                domain=ConfigurationDomain.from_description(document["domain"]),
                constants=constants,
                samples=int(sampling["samples"]),
                admissible_samples=int(sampling["admissible_samples"]),
                seed=int(sampling["seed"]),
                batch_size=int(sampling["batch_size"]),
                workers=int(sampling["workers"]),
                wall_time_s=float(document["wall_time_s"]),
                versions=document.get("versions", {}),
                histograms=document.get("histograms", {}),
                joint_inertia=document.get("joint_inertia", {}),
                checks=document.get("checks", {}),
            )
        except SchemaError:
            raise
        except (KeyError, TypeError, ValueError) as exc:
            raise SchemaError(source, f"{type(exc).__name__}: {exc}", "a complete bounds file") from exc

    @classmethod
    def load(cls, path: str | Path) -> ModelBounds:
        """Read a bounds JSON file."""
        try:
            document = json.loads(Path(path).read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise SchemaError("bounds", str(path), "an existing bounds JSON file") from exc
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SchemaError("bounds", str(path), f"a valid JSON file ({exc})") from exc
        if not isinstance(document, dict):
            raise SchemaError("bounds", str(path), "a JSON object")
        return cls.from_json(document, source=str(path))


def _robot_record(record: Any, source: str) -> Mapping[str, Any]:
    """The ``robot`` block of a bounds file, checked for the keys the later stages read.

    The name becomes a folder name (``reports/<robot>/gains``), so it must be a plain identifier.
    """
    from .names import check_robot_name
    from .robot import TASK_COORDINATES

    where = f"{source}: robot"
    if not isinstance(record, Mapping):
        raise SchemaError(where, record, "a mapping describing the robot (name, n_joints, task_coordinates, ...)")
    check_robot_name(record.get("name"), f"{where}.name")
    n = record.get("n_joints")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise SchemaError(f"{where}.n_joints", n, "a whole number of joints >= 1")
    coordinates = record.get("task_coordinates")
    if (
        not isinstance(coordinates, list)
        or not 0 < len(coordinates) <= n
        or any(c not in TASK_COORDINATES for c in coordinates)
        or len(set(coordinates)) != len(coordinates)
    ):
        raise SchemaError(f"{where}.task_coordinates", coordinates, f"at most {n} distinct names of {TASK_COORDINATES}")
    if not isinstance(record.get("model_hash"), str):
        raise SchemaError(f"{where}.model_hash", record.get("model_hash"), "the 'sha256:...' hash of the robot files")
    for key in ("urdf", "sidecar", "tip_frame"):
        if record.get(key) is not None and not isinstance(record[key], str):
            raise SchemaError(f"{where}.{key}", record[key], "a string")
    for key in ("joint_names", "effort_limit_Nm", "velocity_limit_rad_s", "lower_limit_rad", "upper_limit_rad"):
        values = record.get(key)
        if values is not None and (not isinstance(values, list) or len(values) != n):
            raise SchemaError(f"{where}.{key}", values, f"a list of {n} entries, one per joint")
    return record


# ----------------------------------------------------------------------------------------------
# Evaluation of the measures at a batch of configurations
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RawSamples:
    """Pinocchio outputs at a batch of B configurations (the expensive, per-sample part)."""

    q: np.ndarray  # (B, n) [rad]
    mass: np.ndarray  # (B, n, n) [kg m^2]
    coriolis: np.ndarray  # (B, n, n, n), Christoffel c[i, j, k]
    gravity: np.ndarray  # (B, n) [N m]
    pose: np.ndarray  # (B, 6) [m, rad]
    geometric: np.ndarray  # (B, 6, n)
    geometric_partials: np.ndarray  # (B, n, 6, n), entry k is dJ_G/dq_k


def sample_raw(arm: ArmModel, q: np.ndarray) -> RawSamples:
    """Evaluate M, the Christoffel tensor, g, the tip placement, J_G and dJ_G/dq at each row of ``q``.

    The same quantities as :class:`~pa10_tuning.model.ArmModel`'s methods, written straight into
    preallocated arrays: the per-sample loop is the hot path of the bounds stage.
    """
    model, data, tip, frame = arm.model, arm.data, arm.tip, pin.LOCAL_WORLD_ALIGNED
    count, n = q.shape
    mass = np.empty((count, n, n))
    coriolis = np.empty((count, n, n, n))
    gravity = np.empty((count, n))
    rotation = np.empty((count, 3, 3))
    translation = np.empty((count, 3))
    geometric = np.empty((count, 6, n))
    partials = np.empty((count, n, 6, n))
    unit = np.eye(n)
    for b in range(count):
        qb = q[b]
        mass[b] = pin.crba(model, data, qb)
        for k in range(n):
            coriolis[b, :, :, k] = pin.computeCoriolisMatrix(model, data, qb, unit[k])
        gravity[b] = pin.computeGeneralizedGravity(model, data, qb)
        geometric[b] = pin.computeFrameJacobian(model, data, qb, tip, frame)
        placement = data.oMf[tip]
        rotation[b] = placement.rotation
        translation[b] = placement.translation
        for k in range(n):
            pin.computeJointJacobiansTimeVariation(model, data, qb, unit[k])
            pin.updateFramePlacements(model, data)
            partials[b, k] = pin.getFrameJacobianTimeVariation(model, data, tip, frame)
    mass = np.triu(mass) + np.swapaxes(np.triu(mass, 1), -1, -2)  # CRBA fills the upper triangle
    pose = np.concatenate([translation, euler_zyx(rotation)], axis=1)
    return RawSamples(q, mass, coriolis, gravity, pose, geometric, partials)


@dataclass(frozen=True)
class Measures:
    """Per-sample values of the measures (NaN where a Jacobian measure is outside D_q)."""

    values: Mapping[str, np.ndarray]  # name -> (B,)
    mass_diagonal: np.ndarray  # (B, n) M_jj [kg m^2]
    admissible: np.ndarray  # (B,) bool
    sigma_min: np.ndarray  # (B,)
    tensors: Mapping[str, np.ndarray]  # tensor measure -> (B, a, b, c) (zeros outside D_q)


def measures_from_raw(
    raw: RawSamples, rows: tuple[int, ...], uses_euler: bool, domain: ConfigurationDomain
) -> Measures:
    """Turn Pinocchio outputs into the measure values, batched in numpy."""
    count = raw.q.shape[0]
    eigenvalues = np.linalg.eigvalsh(raw.mass)
    full = analytic_jacobian(raw.geometric, raw.pose[:, 3:])
    jacobian = full[:, rows, :]
    singular = np.linalg.svd(jacobian, compute_uv=False)
    sigma_min, sigma_max = singular[:, -1], singular[:, 0]
    admissible = sigma_min >= domain.s_min
    if uses_euler:
        admissible &= np.abs(np.cos(raw.pose[:, 4])) >= domain.c_min
    admissible &= sigma_min > 0

    n, m = raw.q.shape[1], len(rows)
    jacobian_partials = np.zeros((count, n, m, n))
    pinv_partials = np.zeros((count, n, n, m))
    k_h = np.full(count, np.nan)
    k_dpinv = np.full(count, np.nan)
    index = np.flatnonzero(admissible)
    if index.size:
        partials = analytic_jacobian_partials(
            raw.geometric[index], raw.geometric_partials[index], raw.pose[index, 3:], full[index]
        )[:, :, rows, :]
        jacobian_partials[index] = partials
        pinv_partials[index] = pseudo_inverse_partials(jacobian[index], partials)
        k_h[index] = tensor_norm_over_bound(jacobian_partials[index])
        k_dpinv[index] = tensor_norm_over_bound(pinv_partials[index])

    def masked(values: np.ndarray) -> np.ndarray:
        return np.where(admissible, values, np.nan)

    with np.errstate(divide="ignore"):
        inverse_sigma = 1.0 / sigma_min
    values = {
        "lambda_min_M": eigenvalues[:, 0],
        "lambda_max_M": eigenvalues[:, -1],
        "k_C": tensor_norm_over_bound(raw.coriolis),
        "k_g": np.linalg.norm(raw.gravity, axis=1),
        "k_J": masked(sigma_max),
        "k_Jp": masked(inverse_sigma),
        "k_H": k_h,
        "k_dJp_rate": k_dpinv,
    }
    tensors = {"k_C": raw.coriolis, "k_H": jacobian_partials, "k_dJp_rate": pinv_partials}
    mass_diagonal = np.diagonal(raw.mass, axis1=1, axis2=2).copy()
    return Measures(values, mass_diagonal, admissible, sigma_min, tensors)


def evaluate(arm: ArmModel, q: np.ndarray, domain: ConfigurationDomain) -> Measures:
    """All measures at the configurations ``q`` (B, n) [rad]."""
    robot = arm.robot
    return measures_from_raw(sample_raw(arm, np.atleast_2d(q)), robot.task_rows, robot.uses_euler_angles, domain)


# ----------------------------------------------------------------------------------------------
# Batches: sampling, reduction and merging
# ----------------------------------------------------------------------------------------------


@dataclass
class _Extreme:
    """Running extreme of one measure: best value and where, the top candidates for refinement."""

    kind: Kind
    keep: int
    best: float = math.nan
    best_q: np.ndarray | None = None
    top: list[tuple[float, int, int, tuple[float, ...]]] = field(default_factory=list)
    lower_estimate: float = 0.0

    def score(self, value: float) -> float:
        return value if self.kind == "sup" else -value

    def merge(self, other: _Extreme) -> None:
        if other.best_q is not None and (self.best_q is None or self.score(other.best) > self.score(self.best)):
            self.best, self.best_q = other.best, other.best_q
        self.top = heapq.nlargest(self.keep, self.top + other.top)
        self.lower_estimate = max(self.lower_estimate, other.lower_estimate)


@dataclass
class _BatchSummary:
    index: int
    count: int
    admissible: int
    sigma_min_max: float
    extremes: dict[str, _Extreme]
    histograms: dict[str, np.ndarray]
    diagonal_min: np.ndarray
    diagonal_max: np.ndarray


def _batch_configurations(domain: ConfigurationDomain, seed: int, index: int, count: int) -> np.ndarray:
    """Uniform samples of batch ``index``: depend only on (seed, index), not on worker scheduling."""
    rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(index,)))
    span = domain.upper_rad - domain.lower_rad
    return domain.lower_rad + span * rng.random((count, span.size))


def _histogram(values: np.ndarray) -> np.ndarray:
    """Counts on :data:`HISTOGRAM_EDGES` with an underflow and an overflow bin (len(edges) + 1)."""
    finite = values[np.isfinite(values)]
    return np.bincount(np.searchsorted(HISTOGRAM_EDGES, finite, side="right"), minlength=HISTOGRAM_EDGES.size + 1)


def _summarise(
    arm: ArmModel, domain: ConfigurationDomain, seed: int, index: int, count: int, keep: int
) -> _BatchSummary:
    q = _batch_configurations(domain, seed, index, count)
    measures = evaluate(arm, q, domain)
    extremes: dict[str, _Extreme] = {}
    for spec in MEASURES:
        values = measures.values[spec.name]
        extreme = _Extreme(spec.kind, keep)
        finite = np.flatnonzero(np.isfinite(values))
        if finite.size:
            scores = values[finite] if spec.kind == "sup" else -values[finite]
            order = finite[np.argsort(-scores, kind="stable")[:keep]]
            extreme.best = float(values[order[0]])
            extreme.best_q = q[order[0]].copy()
            extreme.top = [(float(extreme.score(values[i])), -index, -int(i), tuple(q[i].tolist())) for i in order]
            if spec.name in TENSOR_MEASURES:
                tensor = measures.tensors[spec.name][order]
                extreme.lower_estimate = float(np.max(tensor_norm_lower_estimate(tensor)))
        extremes[spec.name] = extreme
    histograms = {
        "lambda_min_M": _histogram(measures.values["lambda_min_M"]),
        "lambda_max_M": _histogram(measures.values["lambda_max_M"]),
        "sigma_min_J": _histogram(measures.sigma_min),
    }
    sigma_min_max = float(np.max(measures.sigma_min))
    return _BatchSummary(
        index, count, int(measures.admissible.sum()), sigma_min_max, extremes, histograms,
        measures.mass_diagonal.min(axis=0), measures.mass_diagonal.max(axis=0),
    )  # fmt: skip


_WORKER: dict[str, Any] = {}


def _worker_start(spec: str, tip_frame: str, domain: dict[str, Any]) -> None:
    _WORKER["arm"] = ArmModel(load_robot(spec, tip_frame=tip_frame))
    _WORKER["domain"] = ConfigurationDomain.from_description(domain)


def _worker_batch(seed: int, index: int, count: int, keep: int) -> _BatchSummary:
    return _summarise(_WORKER["arm"], _WORKER["domain"], seed, index, count, keep)


def _worker_refine(name: str, start: tuple[float, ...], evaluations: int) -> tuple[float, tuple[float, ...]]:
    return refine_extreme(_WORKER["arm"], _WORKER["domain"], name, np.array(start), evaluations)


def refine_extreme(
    arm: ArmModel, domain: ConfigurationDomain, name: str, start: np.ndarray, evaluations: int = 400
) -> tuple[float, tuple[float, ...]]:
    """Push one measure towards its extreme by a bounded Powell search from ``start`` (inside D_q).

    Returns:
        ``(value, q)`` of the best point found, never worse than ``start``.
    """
    spec = next(s for s in MEASURES if s.name == name)
    sign = -1.0 if spec.kind == "sup" else 1.0

    def value_at(q: np.ndarray) -> float:
        return float(evaluate(arm, q[None, :], domain).values[name][0])

    start_value = value_at(start)
    best_value, best_q = start_value, start.copy()

    def objective(q: np.ndarray) -> float:
        nonlocal best_value, best_q
        value = value_at(q)
        if not math.isfinite(value):  # left D_q: worse than the start, growing with the distance
            return sign * start_value + 1.0 + float(np.linalg.norm(q - start))
        if sign * value < sign * best_value:
            best_value, best_q = value, q.copy()
        return sign * value

    bounds = list(zip(domain.lower_rad, domain.upper_rad, strict=True))
    optimize.minimize(objective, start, method="Powell", bounds=bounds, options={"maxfev": evaluations, "xtol": 1e-6})
    return float(best_value), tuple(float(v) for v in best_q)


def _batches(samples: int, batch_size: int) -> Iterator[tuple[int, int]]:
    for index, first in enumerate(range(0, samples, batch_size)):
        yield index, min(batch_size, samples - first)


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total, unit="sample", unit_scale=True, desc="bounds", disable=None if enabled else True, leave=False
    )


def compute_model_bounds(
    robot: Robot, domain: ConfigurationDomain | None = None, options: SamplingOptions | None = None
) -> ModelBounds:
    """Bound λmin{M}, λmax{M}, k_M, k_C, k_g, k_J, k_Jp, k_H, k'_dJp and k_dJp over D_q.

    Args:
        robot: The arm.
        domain: D_q; default :meth:`ConfigurationDomain.for_robot`.
        options: Sampling options; default :class:`SamplingOptions`.

    Returns:
        The bounds with their provenance.

    Raises:
        DomainError: no sample lies in D_q (s_min or c_min too large for this arm and box).
    """
    domain = domain or ConfigurationDomain.for_robot(robot)
    options = options or SamplingOptions()
    if domain.lower_rad.shape != (robot.n_joints,):
        raise InputError("domain", domain.lower_rad.tolist(), f"a box of {robot.n_joints} joints")
    started = time.perf_counter()
    workers = min(options.worker_count(), max(1, math.ceil(options.samples / options.batch_size)))
    keep = max(options.refine_starts, 1)

    extremes = {spec.name: _Extreme(spec.kind, keep) for spec in MEASURES}
    histograms = {name: np.zeros(HISTOGRAM_EDGES.size + 1, dtype=np.int64) for name in HISTOGRAM_MEASURES}
    admissible = 0
    sigma_min_max = 0.0
    diagonal_min = np.full(robot.n_joints, np.inf)
    diagonal_max = np.zeros(robot.n_joints)

    def absorb(summary: _BatchSummary) -> None:
        nonlocal admissible, sigma_min_max
        admissible += summary.admissible
        sigma_min_max = max(sigma_min_max, summary.sigma_min_max)
        np.minimum(diagonal_min, summary.diagonal_min, out=diagonal_min)
        np.maximum(diagonal_max, summary.diagonal_max, out=diagonal_max)
        for name, extreme in summary.extremes.items():
            extremes[name].merge(extreme)
        for name, counts in summary.histograms.items():
            histograms[name] += counts
        bar.update(summary.count)

    def require_admissible() -> None:
        if admissible > 0:
            return
        if sigma_min_max < domain.s_min:
            raise DomainError(
                "s_min",
                domain.s_min,
                f"at most {sigma_min_max:.4g}, the largest sigma_min(J) among {options.samples} samples "
                "(no sample lies in D_q)",
            )
        raise DomainError(
            "c_min", domain.c_min, f"a smaller |cos beta| threshold: no sample of {options.samples} lies in D_q"
        )

    arm = ArmModel(robot)
    jobs = list(_batches(options.samples, options.batch_size))
    with _progress(options.samples, options.progress) as bar:
        if workers == 1:
            for index, count in jobs:
                absorb(_summarise(arm, domain, options.seed, index, count, keep))
            require_admissible()
            refined = _refine_all(
                extremes,
                options,
                lambda name, start: refine_extreme(arm, domain, name, np.array(start), options.refine_evaluations),
            )
        else:
            context = multiprocessing.get_context("spawn")
            initargs = (robot.spec, robot.tip_frame, domain.describe())
            with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start, initargs=initargs) as pool:
                pending: list[Future[_BatchSummary]] = []
                for index, count in jobs:  # a bounded window of batches in flight: memory stays flat
                    pending.append(pool.submit(_worker_batch, options.seed, index, count, keep))
                    if len(pending) >= 3 * workers:
                        absorb(pending.pop(0).result())
                for future in pending:
                    absorb(future.result())
                require_admissible()
                futures = {
                    name: [
                        pool.submit(_worker_refine, name, top[3], options.refine_evaluations)
                        for top in extreme.top[: options.refine_starts]
                    ]
                    for name, extreme in extremes.items()
                }
                results = {name: iter([f.result() for f in fs]) for name, fs in futures.items()}
                refined = _refine_all(extremes, options, lambda name, start: next(results[name]))

    for name in TENSOR_MEASURES:  # the refined configuration may reach further than the batches did
        tensor = evaluate(arm, np.array(refined[name][1])[None, :], domain).tensors[name]
        extremes[name].lower_estimate = max(extremes[name].lower_estimate, float(tensor_norm_lower_estimate(tensor)[0]))
    constants = _assemble(extremes, refined, domain, options.safety_factor)
    n, m = robot.n_joints, robot.task_dim
    c_n = 1.0 if n == m else math.sqrt(2.0)
    d13 = c_n * constants["k_Jp"].refined ** 2 * constants["k_H"].refined
    checks = {
        "k_M_equals_lambda_max_M": constants["k_M"].value == constants["lambda_max_M"].value,
        "k_dJp_rate_D13_over_bound": d13,
        "k_dJp_rate_within_D13": constants["k_dJp_rate"].refined <= d13 * (1 + 1e-9),
    }
    return ModelBounds(
        robot=robot.provenance(),
        domain=domain,
        constants=constants,
        samples=options.samples,
        admissible_samples=admissible,
        seed=options.seed,
        batch_size=options.batch_size,
        workers=workers,
        wall_time_s=time.perf_counter() - started,
        versions=package_versions(),
        histograms={
            name: {"edges": HISTOGRAM_EDGES.tolist(), "counts": counts.tolist(), "bins": "underflow, edges, overflow"}
            for name, counts in histograms.items()
        },
        checks=checks,
        joint_inertia={
            "min_kg_m2": (diagonal_min / options.safety_factor).tolist(),
            "max_kg_m2": (diagonal_max * options.safety_factor).tolist(),
            "sampled_min_kg_m2": diagonal_min.tolist(),
            "sampled_max_kg_m2": diagonal_max.tolist(),
            "statement": "sampled range of the diagonal entries M_jj(q) over the box (used by the sampled-data checks)",
        },
    )


def _refine_all(
    extremes: Mapping[str, _Extreme],
    options: SamplingOptions,
    refine: Callable[[str, tuple[float, ...]], tuple[float, tuple[float, ...]]],
) -> dict[str, tuple[float, tuple[float, ...]]]:
    """Best refined (value, q) per measure, starting from its top samples."""
    refined: dict[str, tuple[float, tuple[float, ...]]] = {}
    for name, extreme in extremes.items():
        if extreme.best_q is None:
            continue
        best = (extreme.best, tuple(extreme.best_q.tolist()))
        for candidate in extreme.top[: options.refine_starts]:
            value, q = refine(name, candidate[3])
            if extreme.score(value) > extreme.score(best[0]):
                best = (value, q)
        refined[name] = best
    return refined


def _assemble(
    extremes: Mapping[str, _Extreme],
    refined: Mapping[str, tuple[float, tuple[float, ...]]],
    domain: ConfigurationDomain,
    factor: float,
) -> dict[str, ConstantBound]:
    constants: dict[str, ConstantBound] = {}
    for spec in MEASURES:
        extreme = extremes[spec.name]
        assert extreme.best_q is not None
        value, at_q = refined[spec.name]
        constants[spec.name] = ConstantBound(
            spec=spec,
            sampled=extreme.best,
            sampled_at_q=tuple(extreme.best_q.tolist()),
            refined=value,
            at_q=at_q,
            safety_factor=factor,
            value=value * factor if spec.kind == "sup" else value / factor,
            lower_estimate=extreme.lower_estimate if spec.name in TENSOR_MEASURES else None,
        )
    k_m, k_dJp = DERIVED
    base = constants["lambda_max_M"]
    constants["k_M"] = ConstantBound(k_m, base.sampled, base.sampled_at_q, base.refined, base.at_q, factor, base.value)
    rate, speed = constants["k_dJp_rate"], domain.joint_speed_bound_rad_s
    constants["k_dJp"] = ConstantBound(
        k_dJp, rate.sampled * speed, rate.sampled_at_q, rate.refined * speed, rate.at_q, factor, rate.value * speed
    )
    return constants


def format_bounds_table(bounds: ModelBounds) -> str:
    """Plain-text table of the constants, with the domain and the sampling statement."""
    domain = bounds.domain
    lines = [
        f"Model bounds for {bounds.robot['name']} ({bounds.robot['model_hash'][:19]}...)",
        f"  domain: {domain.box_source} box; Jacobian constants where sigma_min(J) >= {domain.s_min:g}"
        f" and |cos beta| >= {domain.c_min:g}; V̄ = {domain.joint_speed_bound_rad_s:.4g} rad/s",
        f"  {bounds.samples} samples (seed {bounds.seed}), {bounds.admissible_samples} in D_q"
        f" ({100 * bounds.admissible_samples / bounds.samples:.1f} %), {bounds.workers} worker(s),"
        f" {bounds.wall_time_s:.1f} s",
        "  SAMPLED bounds: estimates from random configurations plus local refinement, not proofs.",
        "",
        f"  {'constant':<13} {'symbol':<8} {'sampled':>11} {'refined':>11} {'value':>11}  {'unit':<22}"
        " over  at q [deg]",
    ]
    for name in CONSTANT_ORDER:
        c = bounds.constants[name]
        where = ",".join(f"{v:.0f}" for v in np.rad2deg(c.at_q))
        lines.append(
            f"  {name:<13} {c.spec.symbol:<8} {c.sampled:>11.5g} {c.refined:>11.5g} {c.value:>11.5g}  "
            f"{c.spec.unit:<22} {c.spec.over:<5} ({where})"
        )
    lines.append(
        f"  value = refined x {bounds.constants['k_g'].safety_factor:g} (sup) or / it (inf);"
        " k_C, k_H, k'_dJp per sample are rigorous over-bounds of a bilinear norm"
        f" (lower estimates: k_C >= {bounds.constants['k_C'].lower_estimate:.4g})"
    )
    return "\n".join(lines)
