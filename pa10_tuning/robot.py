"""Robot descriptions: a URDF plus an optional sidecar YAML.

The PA10-7CE in ``robot_params/pa10_7ce`` is only the default; any fixed-base serial arm whose URDF
Pinocchio reads works. The sidecar carries what URDF cannot: rotor inertias (Pinocchio armature),
gear ratios, drive data, the tip frame and task coordinates, and the sources and assumptions that
travel with the model into every report.

Joints that do not move the tip frame (a gripper's fingers, say) are locked at their reference
configuration, so the analysed model is the serial chain from the base to the tip.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import os
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import yaml

from .errors import RobotModelError
from .names import check_robot_name

SIDECAR_SCHEMA_VERSION = 1
#: Prefix of a sidecar ``urdf:`` naming a file of the installed example-robot-data distribution.
EXAMPLE_ROBOT_DATA = "example-robot-data"
_EXAMPLE_ROBOT_DATA_SHARE = ("share", "example-robot-data")
SIDECAR_NAME = "robot.yaml"
TASK_COORDINATES = ("x", "y", "z", "alpha", "beta", "gamma")
DEFAULT_ROBOT = "pa10_7ce"


def robot_params_dir() -> Path:
    """Folder holding the shipped robots, gains and tasks.

    A source checkout has it beside the package; an installed wheel carries it as the package data
    ``pa10_tuning.robot_params``.
    """
    checkout = Path(__file__).resolve().parents[1] / "robot_params"
    if checkout.is_dir():
        return checkout
    return Path(str(resources.files("pa10_tuning") / "robot_params"))


def _readonly(values: Sequence[float] | np.ndarray) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base serial arm ready for analysis.

    Attributes:
        name: Robot name (from the sidecar, else the URDF's robot name).
        model: Pinocchio model of the chain from the base to ``tip_frame``, armature set.
        tip_frame: Name of the end-effector frame whose pose is controlled.
        task_coordinates: Which of ``x, y, z, alpha, beta, gamma`` (position [m], ZYX Euler angles
            [rad], chapter section 4.2) form the task vector.
        joint_names: Names of the n actuated joints, base to tip.
        lower_limit_rad, upper_limit_rad: Position limits [rad] (or [m] for prismatic joints), (n,).
        velocity_limit_rad_s: Joint speed limits [rad/s], (n,).
        effort_limit_Nm: Joint torque limits [N m], (n,).
        armature_kg_m2: Link-referenced rotor inertias added to diag M(q) [kg m^2], (n,).
        gear_ratio: Gear ratios (n,), or None when unknown.
        operating_limits_rad: Optional narrower operating limits [rad], (n,) symmetric, or None.
        drives: Drive data from the sidecar (periods [s] and such), unvalidated beyond being a mapping.
        viscous_friction_Nm_s_per_rad, coulomb_friction_Nm: Friction per joint, (n,).
        sources: Where the parameters come from, as text for reports.
        assumptions: Labelled assumptions (A1..A7 for the PA10) as text for reports.
        urdf_path, sidecar_path: The files the robot was built from.
        model_hash: ``sha256:`` of the URDF bytes followed by the sidecar bytes.
    """

    name: str
    description: str
    model: pin.Model
    tip_frame: str
    task_coordinates: tuple[str, ...]
    joint_names: tuple[str, ...]
    lower_limit_rad: np.ndarray
    upper_limit_rad: np.ndarray
    velocity_limit_rad_s: np.ndarray
    effort_limit_Nm: np.ndarray
    armature_kg_m2: np.ndarray
    gear_ratio: np.ndarray | None
    operating_limits_rad: np.ndarray | None
    drives: Mapping[str, Any]
    viscous_friction_Nm_s_per_rad: np.ndarray
    coulomb_friction_Nm: np.ndarray
    sources: str
    assumptions: Mapping[str, str]
    urdf_path: Path
    sidecar_path: Path | None
    model_hash: str
    locked_joints: tuple[str, ...] = field(default=())

    @property
    def n_joints(self) -> int:
        """Number n of actuated joints."""
        return int(self.model.nv)

    @property
    def task_dim(self) -> int:
        """Task dimension m."""
        return len(self.task_coordinates)

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio frame index of the tip frame."""
        return int(self.model.getFrameId(self.tip_frame))

    @property
    def task_rows(self) -> tuple[int, ...]:
        """Rows of the full 6-row pose ``[p; alpha, beta, gamma]`` that form the task vector."""
        return tuple(TASK_COORDINATES.index(c) for c in self.task_coordinates)

    @property
    def uses_euler_angles(self) -> bool:
        """True when an Euler angle is a task coordinate (then cos(beta) = 0 is a singularity)."""
        return any(c in ("alpha", "beta", "gamma") for c in self.task_coordinates)

    @property
    def files(self) -> tuple[Path, ...]:
        """The robot files, URDF first."""
        return (self.urdf_path,) if self.sidecar_path is None else (self.urdf_path, self.sidecar_path)

    @property
    def spec(self) -> str:
        """What :func:`load_robot` needs (with ``tip_frame=self.tip_frame``) to load this robot again."""
        return str(self.sidecar_path if self.sidecar_path is not None else self.urdf_path)

    def provenance(self) -> dict[str, Any]:
        """JSON-ready description of the robot files, for result files and reports."""
        return {
            "name": self.name,
            "urdf": str(self.urdf_path),
            "sidecar": None if self.sidecar_path is None else str(self.sidecar_path),
            "model_hash": self.model_hash,
            "n_joints": self.n_joints,
            "joint_names": list(self.joint_names),
            "locked_joints": list(self.locked_joints),
            "tip_frame": self.tip_frame,
            "task_coordinates": list(self.task_coordinates),
            "effort_limit_Nm": self.effort_limit_Nm.tolist(),
            "velocity_limit_rad_s": self.velocity_limit_rad_s.tolist(),
            "lower_limit_rad": self.lower_limit_rad.tolist(),
            "upper_limit_rad": self.upper_limit_rad.tolist(),
        }


def resolve_robot_files(spec: str | Path) -> tuple[Path, Path | None]:
    """Find the URDF and optional sidecar named by ``spec``.

    Args:
        spec: A shipped robot name (``pa10_7ce``), a folder holding ``robot.yaml`` (or one URDF), a
            sidecar ``.yaml`` file, or a ``.urdf`` file (its sidecar, if any, is ``<stem>.yaml`` or
            ``robot.yaml`` beside it and must name that URDF). A sidecar's ``urdf:`` is a file name relative
            to the sidecar, or ``example-robot-data:<path>`` for a file of the installed example-robot-data
            distribution (``example-robot-data:robots/ur_description/urdf/ur5_robot.urdf``; the ``arms`` extra).

    Returns:
        ``(urdf_path, sidecar_path_or_None)``.
    """
    text = str(spec)
    path = Path(text).expanduser()
    if not path.exists() and "/" not in text and not text.endswith((".urdf", ".yaml", ".yml")):
        shipped = robot_params_dir() / text
        if shipped.is_dir():
            path = shipped
        else:
            names = sorted(p.name for p in robot_params_dir().iterdir() if (p / SIDECAR_NAME).is_file())
            raise RobotModelError(
                "robot", text, f"a shipped robot name ({', '.join(names)}) or a path to a URDF or robot folder"
            )
    if not path.exists():
        raise RobotModelError("robot", text, "an existing URDF file, sidecar YAML file or robot folder")
    if path.is_dir():
        sidecar = path / SIDECAR_NAME
        if sidecar.is_file():
            return _urdf_of_sidecar(sidecar), sidecar
        urdfs = sorted(path.glob("*.urdf"))
        if len(urdfs) != 1:
            raise RobotModelError("robot", text, f"a folder with {SIDECAR_NAME} or exactly one .urdf file")
        return urdfs[0], None
    if path.suffix in (".yaml", ".yml"):
        return _urdf_of_sidecar(path), path
    for candidate in (path.with_suffix(".yaml"), path.parent / SIDECAR_NAME):
        if candidate.is_file():
            data = _read_sidecar(candidate)
            if _sidecar_urdf(candidate, str(data.get("urdf", ""))) == path.resolve():
                return path, candidate
    return path, None


def names_robot_by_path(spec: str) -> bool:
    """True when a robot reference is a path (``.``, ``../arm``, ``arm.urdf``), not a shipped robot's name."""
    return spec in (".", "..") or "/" in spec or "\\" in spec or spec.endswith((".urdf", ".yaml", ".yml"))


def resolve_robot_reference(spec: str, relative_to: str | Path) -> str:
    """The robot named in a gain or task file, as :func:`load_robot` should read it wherever the CLI runs.

    A path is taken relative to the folder of the file that names it (``relative_to``, the gain or task
    file), never to the current folder, and returned absolute; so is a bare name with a robot folder or file
    of that name beside the file. Any other bare name (``pa10_7ce``) is a shipped robot's and stays as it is.

    Args:
        spec: The file's ``robot`` value; ``""`` (no robot named) stays ``""``.
        relative_to: The gain or task file.
    """
    if not spec:
        return spec
    base = Path(relative_to).parent
    candidate = Path(spec).expanduser()
    if candidate.is_absolute():
        return str(candidate)
    beside = base / candidate
    if names_robot_by_path(spec) or beside.exists():
        return str(beside.resolve())
    return spec


def read_robot_reference(value: Any, field: str, source: str) -> str:
    """The ``robot`` key of a gain or task file, checked and resolved (see :func:`resolve_robot_reference`).

    Args:
        value: The key's value (None or "" when no robot is named).
        field: Its name in error messages.
        source: The file it was read from; when that is not a file (a mapping built in code), paths stay as
            they are.
    """
    if not value:
        return ""
    if not isinstance(value, str):
        raise RobotModelError(field, value, "a shipped robot's name or a path to its files (relative to this file)")
    return resolve_robot_reference(value, source) if Path(source).is_file() else value


def names_robot(spec: str, robot: Robot) -> bool:
    """True when a gain or task file's (resolved) robot reference names ``robot``: its name, or its files."""
    if not names_robot_by_path(spec):
        return spec == robot.name
    try:
        urdf, sidecar = resolve_robot_files(spec)
    except RobotModelError:
        return False
    return urdf.resolve() == robot.urdf_path and (sidecar is None or sidecar.resolve() == robot.sidecar_path)


def example_robot_data_dir() -> Path | None:
    """The data folder ``share/example-robot-data`` of the installed example-robot-data distribution, or None.

    The wheel installs its data under ``<site-packages>/cmeel.prefix/share/example-robot-data/``; the folder is
    found from the distribution's own file list (``importlib.metadata``), else by looking for that layout on
    ``sys.path`` and under ``sys.prefix`` (a conda or ROS install puts it at ``<prefix>/share``).
    """
    roots: list[Path] = []
    try:
        distribution = importlib.metadata.distribution(EXAMPLE_ROBOT_DATA)
    except importlib.metadata.PackageNotFoundError:
        distribution = None
    if distribution is not None:
        for file in distribution.files or ():
            parts = file.parts
            for i in range(len(parts) - 1):
                if parts[i : i + 2] == _EXAMPLE_ROBOT_DATA_SHARE:
                    roots.append(Path(str(distribution.locate_file("/".join(parts[: i + 2])))))
                    break
            if roots:
                break
    roots += [Path(entry) / "cmeel.prefix" / "share" / EXAMPLE_ROBOT_DATA for entry in sys.path if entry]
    roots.append(Path(sys.prefix) / "share" / EXAMPLE_ROBOT_DATA)
    return next((root for root in roots if (root / "robots").is_dir()), None)


def _example_robot_data_file(reference: str, where: str) -> Path:
    """The file named by ``example-robot-data:<path in its data folder>`` (a sidecar's ``urdf:``)."""
    relative = reference.split(":", 1)[1].strip().lstrip("/")
    root = example_robot_data_dir()
    if root is None:
        raise RobotModelError(
            "urdf", reference, f"the {EXAMPLE_ROBOT_DATA} package installed (pip install 'pa10-tuning[arms]')"
        )
    urdf = (root / relative).resolve()
    if not relative or ".." in Path(relative).parts or not urdf.is_file():
        raise RobotModelError(
            f"{where}: urdf",
            reference,
            f"a file of the installed {EXAMPLE_ROBOT_DATA} data, such as "
            f"{EXAMPLE_ROBOT_DATA}:robots/ur_description/urdf/ur5_robot.urdf (looked in {root})",
        )
    return urdf


def _sidecar_urdf(sidecar: Path, name: str) -> Path | None:
    """Where a sidecar's ``urdf:`` points (resolved), or None when it names an example-robot-data file not installed."""
    if not name.startswith(f"{EXAMPLE_ROBOT_DATA}:"):
        return (sidecar.parent / name).resolve()
    try:
        return _example_robot_data_file(name, str(sidecar))
    except RobotModelError:
        return None


def _urdf_of_sidecar(sidecar: Path) -> Path:
    data = _read_sidecar(sidecar)
    name = data.get("urdf")
    if not isinstance(name, str) or not name:
        raise RobotModelError(
            f"{sidecar}: urdf",
            name,
            f"the file name of the URDF, relative to the sidecar, or {EXAMPLE_ROBOT_DATA}:<path in its data>",
        )
    if name.startswith(f"{EXAMPLE_ROBOT_DATA}:"):
        return _example_robot_data_file(name, str(sidecar))
    urdf = (sidecar.parent / name).resolve()
    if not urdf.is_file():
        raise RobotModelError(f"{sidecar}: urdf", name, "an existing URDF file beside the sidecar")
    return urdf


def _read_sidecar(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotModelError("sidecar", str(path), f"a readable UTF-8 YAML file ({exc})") from exc
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise RobotModelError("sidecar", str(path), f"valid YAML (parse error{line})") from exc
    if not isinstance(data, dict):
        raise RobotModelError("sidecar", str(path), "a YAML mapping of sidecar keys")
    version = data.get("schema_version", SIDECAR_SCHEMA_VERSION)
    if version != SIDECAR_SCHEMA_VERSION:
        raise RobotModelError(f"{path}: schema_version", version, f"{SIDECAR_SCHEMA_VERSION}")
    return data


def model_hash(files: Sequence[Path], tip_frame: str, task_coordinates: Sequence[str]) -> str:
    """``sha256:<hex>`` over the files' bytes, the tip frame and the task coordinates.

    Two robots with the same hash have the same model constants, so a bounds file can be matched to
    the robot it was computed for.
    """
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.read_bytes())
        digest.update(b"\0")
    digest.update(f"tip={tip_frame};task={','.join(task_coordinates)}".encode())
    return "sha256:" + digest.hexdigest()


def load_robot(spec: str | Path = DEFAULT_ROBOT, *, tip_frame: str | None = None) -> Robot:
    """Load a robot from a URDF and its optional sidecar.

    Args:
        spec: See :func:`resolve_robot_files`. Defaults to the shipped PA10-7CE.
        tip_frame: End-effector frame; overrides the sidecar's ``tip_frame``. Without either, the
            last frame on the deepest joint is used.

    Returns:
        The robot, its Pinocchio model reduced to the chain that moves the tip frame.

    Raises:
        RobotModelError: a file is missing or malformed, a sidecar value has the wrong size, or the
            chain has joints with more than one degree of freedom.
    """
    urdf_path, sidecar_path = resolve_robot_files(spec)
    sidecar = _read_sidecar(sidecar_path) if sidecar_path is not None else {}
    full = _parse_urdf(urdf_path)
    if full.nv == 0:
        raise RobotModelError("urdf", str(urdf_path), "a URDF with at least one movable joint")

    where = str(sidecar_path) if sidecar_path is not None else str(urdf_path)
    tip_frame = tip_frame or sidecar.get("tip_frame") or _default_tip_frame(full)
    if not isinstance(tip_frame, str) or not full.existFrame(tip_frame):
        frames = [f.name for f in full.frames][-5:]
        raise RobotModelError(f"{where}: tip_frame", tip_frame, f"a frame of the URDF (for example {frames})")
    chain = set(full.supports[full.frames[full.getFrameId(tip_frame)].parentJoint])
    to_lock = [j for j in range(1, full.njoints) if j not in chain]
    locked = tuple(full.names[j] for j in to_lock)
    if to_lock:
        reference = np.clip(pin.neutral(full), full.lowerPositionLimit, full.upperPositionLimit)
        model = pin.buildReducedModel(full, to_lock, reference)
    else:
        model = full
    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotModelError(
                f"{urdf_path.name}: joint {model.names[j]}",
                model.joints[j].shortname(),
                "a revolute or prismatic joint with one coordinate (continuous joints are not supported)",
            )
    n = model.nv
    if model.nq != n:
        raise RobotModelError("urdf", str(urdf_path), "joints with as many coordinates as velocities")

    def vector(key: str, default: Sequence[float] | np.ndarray | None) -> np.ndarray | None:
        value = sidecar.get(key, default)
        if value is None:
            return None
        try:
            array = np.array(value, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise RobotModelError(f"{where}: {key}", value, f"a list of {n} numbers") from exc
        if array.shape != (n,) or not np.all(np.isfinite(array)):
            raise RobotModelError(f"{where}: {key}", value, f"a list of {n} finite numbers, one per joint")
        return array

    armature = vector("armature_kg_m2", model.armature.copy())
    assert armature is not None
    if np.any(armature < 0):
        raise RobotModelError(f"{where}: armature_kg_m2", armature.tolist(), "non-negative rotor inertias")
    model.armature = armature.copy()
    gear = vector("gear_ratio", None)
    operating_deg = vector("operating_limits_deg", None)
    friction = sidecar.get("friction") or {}
    if not isinstance(friction, dict):
        raise RobotModelError(f"{where}: friction", friction, "a mapping with viscous_Nm_s_per_rad, coulomb_Nm")
    viscous = np.array(friction.get("viscous_Nm_s_per_rad", np.zeros(n)), dtype=float).reshape(-1)
    coulomb = np.array(friction.get("coulomb_Nm", np.zeros(n)), dtype=float).reshape(-1)
    for key, arr in (("friction.viscous_Nm_s_per_rad", viscous), ("friction.coulomb_Nm", coulomb)):
        if arr.shape != (n,) or np.any(arr < 0) or not np.all(np.isfinite(arr)):
            raise RobotModelError(f"{where}: {key}", arr.tolist(), f"{n} non-negative numbers")

    task = tuple(sidecar.get("task_coordinates", TASK_COORDINATES if n >= 6 else ("x", "y", "z")[: min(n, 3)]))
    if not task or any(c not in TASK_COORDINATES for c in task) or len(set(task)) != len(task):
        raise RobotModelError(f"{where}: task_coordinates", list(task), f"distinct names from {TASK_COORDINATES}")
    if len(task) > n:
        raise RobotModelError(f"{where}: task_coordinates", list(task), f"at most n = {n} coordinates")
    drives = sidecar.get("drives") or {}
    assumptions = sidecar.get("assumptions") or {}
    if not isinstance(drives, dict) or not isinstance(assumptions, dict):
        raise RobotModelError(f"{where}: drives/assumptions", type(drives).__name__, "YAML mappings")

    if sidecar.get("name") is not None:
        name = check_robot_name(sidecar["name"], f"{sidecar_path}: name")
    else:
        hint = "or give the robot a sidecar robot.yaml whose name is one"
        name = check_robot_name(full.name or urdf_path.stem, f"{urdf_path}: robot name", hint)

    return Robot(
        name=name,
        description=str(sidecar.get("description", "")),
        model=model,
        tip_frame=tip_frame,
        task_coordinates=task,
        joint_names=tuple(model.names[1:]),
        lower_limit_rad=_readonly(model.lowerPositionLimit),
        upper_limit_rad=_readonly(model.upperPositionLimit),
        velocity_limit_rad_s=_readonly(model.velocityLimit),
        effort_limit_Nm=_readonly(model.effortLimit),
        armature_kg_m2=_readonly(armature),
        gear_ratio=None if gear is None else _readonly(gear),
        operating_limits_rad=None if operating_deg is None else _readonly(np.deg2rad(operating_deg)),
        drives=dict(drives),
        viscous_friction_Nm_s_per_rad=_readonly(viscous),
        coulomb_friction_Nm=_readonly(coulomb),
        sources=str(
            sidecar.get("sources")
            or ("not stated in the sidecar" if sidecar_path is not None else "not stated (no sidecar)")
        ).strip(),
        assumptions={str(k): str(v).strip() for k, v in assumptions.items()},
        urdf_path=urdf_path.resolve(),
        sidecar_path=None if sidecar_path is None else sidecar_path.resolve(),
        model_hash=model_hash([p for p in (urdf_path, sidecar_path) if p is not None], tip_frame, task),
        locked_joints=locked,
    )


def _parse_urdf(urdf_path: Path) -> pin.Model:
    """Pinocchio's model of a URDF, with urdfdom's own messages folded into the error instead of on stderr.

    urdfdom (Pinocchio's URDF parser, C++) prints its diagnostics to the process's file descriptor 2, past
    ``sys.stderr``. The parse runs with descriptor 2 pointed at a temporary file: on failure, urdfdom's
    ``Error:`` lines become the reason of the one-line :class:`RobotModelError`; on success, whatever it wrote
    (warnings) is passed on to stderr. Validating the XML with the standard library first would not be enough:
    urdfdom also rejects well-formed files (a revolute joint without limits) and prints while doing so. While
    the parse runs, other threads' writes to descriptor 2 are captured as well (the CLI runs none).
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as capture:
        os.dup2(capture.fileno(), 2)
        try:
            model = pin.buildModelFromUrdf(str(urdf_path))
            failure = None
        except (RuntimeError, ValueError, OSError) as exc:
            failure = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        printed = capture.read().decode("utf-8", errors="replace")
    if failure is not None:
        reasons = [line.split(":", 1)[1].strip() for line in printed.splitlines() if line.startswith("Error:")]
        reason = "; ".join(" ".join(r.split()) for r in reasons) or str(failure)
        raise RobotModelError("urdf", str(urdf_path), f"a URDF that Pinocchio can parse ({reason})") from failure
    if printed:
        sys.stderr.write(printed)
    return model


def _default_tip_frame(model: pin.Model) -> str:
    """The last frame attached to the deepest joint: the natural end effector of a serial URDF."""
    depth = [len(model.supports[j]) for j in range(model.njoints)]
    deepest = max(range(model.njoints), key=lambda j: (depth[j], j))
    attached = [f for f in model.frames if f.parentJoint == deepest]
    return str(attached[-1].name)
