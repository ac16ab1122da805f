"""Gain configuration files for runtime controllers, written atomically into an output folder.

Each file's name says what it holds:

* ``proposition1_implementable.yaml`` (``.json``, ``.ros2_control.yaml``): Proposition 1's synthesis, the set
  that fits the effort and sampled-data limits (certified or NOT certified, as its header says);
* ``proposition1_certified_not_implementable.yaml``: on request, the set Proposition 1 certifies but that fails
  those limits (do not load it);
* ``tracking_case_a/``, ``tracking_case_b/``: the tracking synthesis of each architecture
  (:func:`write_tracking_gain_files`);
* ``gains.yaml`` (``.json``, ``.ros2_control.yaml``): written by ``pa10-tune run`` only, the set to load — a copy
  of the best certified set's files with why it was chosen (:func:`write_loaded_gain_files`,
  :mod:`pa10_tuning.recommendation`); none when no set is certified.

The kinds of file:

* ``<name>.yaml``: the toolkit's own schema (:mod:`pa10_tuning.gains`), readable back by ``certify``
  and the simulator, with provenance (bounds-file hash, model hash, mode, task, package versions)
  and the certificate summary;
* ``<name>.json``: the same document as JSON;
* ``<name>.ros2_control.yaml``: parameters for ros2_controllers' ``pid_controller`` (control_toolbox
  PID gains per joint: ``gains.<joint>.p, .i, .d, .i_clamp_max, .i_clamp_min, .u_clamp_max,
  .u_clamp_min, .antiwindup_strategy``) plus the RMRC parameters. The mapping between the
  continuous-time gains and the discrete runtime law is in the README ("Gain files for runtime
  controllers"). A set whose inner loop uses the controller's nominal model (``pi+gravity``, ``scheduled``,
  :mod:`pa10_tuning.architecture`) adds an ``inner_loop_model`` block: the law, the nominal model, and what
  ros2_control's PID cannot express (the runtime adds ĝ(q), and scales by diag(M̂(q)), itself).

All files of one call are first written to temporary names and renamed together at the end: a
failure leaves no partial set behind.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .architecture import DESCRIPTIONS, GAIN_KEYS, scheduled, uses_model
from .bounds import ModelBounds
from .fileio import jsonable, package_versions, write_files_atomic
from .gains import GainSet
from .synthesis import SynthesisResult, SynthesizedSet
from .task import Task

#: Proposition 1's implementable set (the synthesis's ``recommended``, certified or not): its three files.
IMPLEMENTABLE_FILE = "proposition1_implementable.yaml"
IMPLEMENTABLE_FILES = (
    IMPLEMENTABLE_FILE,
    "proposition1_implementable.json",
    "proposition1_implementable.ros2_control.yaml",
)
#: Proposition 1's certified set that is not implementable (on request only).
CERTIFIED_ONLY_FILE = "proposition1_certified_not_implementable.yaml"
#: The set to load, written by ``pa10-tune run`` (:data:`pa10_tuning.recommendation.LOAD_FILES`).
LOAD_FILES = ("gains.yaml", "gains.json", "gains.ros2_control.yaml")
#: Every file a gain-file folder may receive.
GAIN_FILES = (*IMPLEMENTABLE_FILES, CERTIFIED_ONLY_FILE, *LOAD_FILES)


def file_hash(path: str | Path) -> str:
    """``sha256:<hex>`` of a file's bytes."""
    return "sha256:" + hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _origin(
    written_by: str, note: str, bounds: ModelBounds, bounds_path: str | Path | None, task: Any
) -> dict[str, Any]:
    """Where a gain file comes from: the command, the bounds file (path and hash), the model and the task."""
    return {
        "written_by": written_by,
        "note": note,
        "bounds_file": None if bounds_path is None else str(bounds_path),
        "bounds_file_hash": None if bounds_path is None else file_hash(bounds_path),
        "model_hash": bounds.model_hash,
        "robot": bounds.robot.get("name"),
        "task": task.name,
        "task_source": task.source,
    }


def gain_document(
    item: SynthesizedSet, bounds: ModelBounds, bounds_path: str | Path | None, task: Task, note: str
) -> dict[str, Any]:
    """The gain-file mapping of a synthesized set: the gain schema plus provenance and verdicts.

    The certificate summary is :meth:`Certificate.summary` of the set's certificate, which is
    :func:`~pa10_tuning.certificates.proposition1.certify` of these gains with its default split search: the
    verdict, γ and bounds that ``pa10-tune certify`` prints for the written file.
    """
    certificate = item.certificate
    provenance = {
        **_origin("pa10-tune tune", note, bounds, bounds_path, task),
        "mode": certificate.mode,
        "versions": package_versions(
            ("pa10-tuning", "pin", "numpy", "scipy", "casadi", "cvxpy", "clarabel", "control")
        ),
        "certificate": certificate.summary()
        | {"reproduce": f"pa10-tune certify --gains <this file> --mode {certificate.mode}"},
        "implementable": item.implementable,
        "sampled_data_ok": item.sampled_data.ok,
        "sampled_data_failing_joints": item.sampled_data.failing_joints(),
        "effort_use": item.effort_use.tolist(),
    }
    document = item.gains.to_dict()
    document["provenance"] = provenance
    return jsonable(document)


def ros2_control_document(
    gains: GainSet, joint_names: Sequence[str], effort_Nm: np.ndarray, *, model_name: str | None = None,
    model_hash: str | None = None, joint_inertia_min_kg_m2: np.ndarray | None = None,
) -> dict[str, Any]:  # fmt: skip
    """ros2_control parameters: ros2_controllers' pid_controller for the inner PI and the RMRC gains.

    Per joint: ``p = K_p,jj``, ``i = K_i,jj``, ``d = 0``; integral and output clamps at the effort
    limit [N m]; anti-windup by conditional integration. The PI acts on the joint-velocity error
    ``ṽ = v_d - q̇`` and commands effort.

    For an architecture with a model (:func:`inner_loop_model`) the file also holds ``inner_loop_model``: the
    PID controller computes only the PI part, and the runtime must add ĝ(q) (and, ``scheduled``, multiply the PI's
    output by diag(M̂(q)) first) from the nominal model ``model_name`` (``model_hash``). For ``scheduled`` the
    PID's ``p``, ``i`` are per unit inertia (ω [1/s], ω α [1/s²]) and its output is an acceleration [rad/s²]: the
    clamps are the effort limit over the joint's smallest nominal inertia over D_q (``joint_inertia_min_kg_m2``
    [kg m²], the bounds file's), or absent without it; the effort limit itself applies to τ, after scaling.
    """
    n = len(joint_names)
    Kp, Ki = gains.joint_gains(n)
    per_unit = scheduled(gains.architecture)
    if per_unit:
        clamp = (
            None
            if joint_inertia_min_kg_m2 is None
            else np.asarray(effort_Nm, float)[:n] / np.asarray(joint_inertia_min_kg_m2, float)[:n]
        )
    else:
        clamp = np.asarray(effort_Nm, float)
    per_joint = {}
    for j, name in enumerate(joint_names):
        entry: dict[str, Any] = {"p": float(Kp[j]), "i": float(Ki[j]), "d": 0.0}
        if clamp is not None:
            entry |= {"i_clamp_max": float(clamp[j]), "i_clamp_min": -float(clamp[j]), "u_clamp_max": float(clamp[j]),
                      "u_clamp_min": -float(clamp[j])}  # fmt: skip
        entry["antiwindup_strategy"] = "conditional_integration"
        per_joint[name] = entry
    rate = round(1.0 / gains.inner_period_s)
    document: dict[str, Any] = {
        "controller_manager": {
            "ros__parameters": {
                "update_rate": rate,
                "pa10_joint_velocity_pi": {"type": "pid_controller/PidController"},
            }
        },
        "pa10_joint_velocity_pi": {
            "ros__parameters": {
                "dof_names": list(joint_names),
                "command_interface": "effort",
                "reference_and_state_interfaces": ["velocity"],
                "gains": per_joint,
            }
        },
        "pa10_rmrc": {
            "ros__parameters": {
                "K_per_s": np.diag(gains.K).tolist(),
                "null_space_gain": gains.null_space_gain,
                "period_s": gains.controller_period_s,
            }
        },
    }
    block = inner_loop_model(gains, model_name, model_hash)
    if block is not None:
        document["inner_loop_model"] = {"ros__parameters": block}
    return document


def inner_loop_model(gains: GainSet, model_name: str | None, model_hash: str | None) -> dict[str, Any] | None:
    """The ``inner_loop_model`` block of a set whose inner loop uses the controller's nominal model
    (``pi+gravity``, ``scheduled``; None for ``pi``): the architecture, the law in one line, the nominal model
    (name and hash; "not known" without them) and what ros2_control's PID controller cannot express."""
    architecture = gains.architecture
    if gains.location != "controller" or not uses_model(architecture):
        return None
    (kp_key, kp_unit), (ki_key, ki_unit) = GAIN_KEYS[architecture]
    block: dict[str, Any] = {
        "architecture": architecture,
        "law": DESCRIPTIONS[architecture],
        "nominal_model": model_name or "not known (no bounds file)",  # ROS parameters hold no null
        "nominal_model_hash": model_hash or "not known",
        "model_evaluated_at": "the measured joint angles q of every frame (PI period "
        f"{gains.inner_period_s:g} s), before the torque of the next frame is sent",
        "ros2_control_expresses_model_terms": False,
        "runtime_must": (
            "add the nominal model's gravity g^(q) (Pinocchio's computeGeneralizedGravity) to the PID output"
            if not scheduled(architecture)
            else "multiply each joint's PID output by its nominal inertia M^_jj(q) (diag of Pinocchio's crba, rotor "
            "inertia included) and add the nominal model's gravity g^(q) (computeGeneralizedGravity)"
        ),
        "note": "ros2_controllers' pid_controller computes Kp v~ + Ki xi only: it cannot evaluate g^(q)"
        + (" or diag(M^(q))" if scheduled(architecture) else "")
        + "; loaded alone, the PID gains below run the chapter's pi law, which these gains were not certified for",
        "pid_gain_units": {"p": f"{kp_key} [{kp_unit}]", "i": f"{ki_key} [{ki_unit}]"},
        "effort_limit": "the PID's clamps bound its own output u only; the runtime must saturate the torque it sends, "
        "tau = g^(q) + " + ("M^_jj(q) u_j" if scheduled(architecture) else "u") + ", at each joint's effort limit",
    }
    if scheduled(architecture):
        block["pid_gains_per_unit_inertia"] = True
        block["pid_output"] = ("an acceleration [rad/s^2] per unit inertia, not a torque: tau_j = g^_j(q) + "
                               "M^_jj(q) u_j; the effort limit applies to tau")  # fmt: skip
    return block


def _model_of(bounds: ModelBounds) -> dict[str, Any]:
    """The nominal model's keywords of :func:`ros2_control_document` from a bounds file (the model the gains were
    tuned and certified for)."""
    low, _ = bounds.joint_inertia_range()
    return {"model_name": bounds.robot.get("name"), "model_hash": bounds.model_hash, "joint_inertia_min_kg_m2": low}


def _model_header(gains: GainSet) -> str:
    """The header's line for a set with a model: ros2_control's PID alone does not run its law."""
    if gains.location != "controller" or not uses_model(gains.architecture):
        return ""
    extra = " The PID gains are per unit inertia." if scheduled(gains.architecture) else ""
    return (f"\nInner loop {gains.architecture}: the PID below is only its PI part; the runtime must add the nominal "
            f"model's terms itself (see inner_loop_model).{extra}")  # fmt: skip


def _yaml(document: Mapping[str, Any], header: str) -> str:
    body = yaml.safe_dump(jsonable(document), sort_keys=False, allow_unicode=True, width=100)
    return "".join(f"# {line}\n" for line in header.splitlines()) + body


def write_gain_files(
    result: SynthesisResult,
    bounds: ModelBounds,
    task: Task,
    out_dir: str | Path,
    bounds_path: str | Path | None = None,
    write_certified: bool = False,
) -> list[Path]:
    """Write Proposition 1's implementable set (:data:`IMPLEMENTABLE_FILES`) and, on request, its certified set
    that is not implementable (:data:`CERTIFIED_ONLY_FILE`).

    Returns:
        The files written. Nothing is written when there is no implementable set.
    """
    folder = Path(out_dir)
    recommended = result.recommended
    if recommended is None:
        return []
    joints = list(bounds.robot.get("joint_names") or [f"joint{j + 1}" for j in range(int(bounds.robot["n_joints"]))])
    effort = np.array(bounds.robot["effort_limit_Nm"], dtype=float)
    if recommended.certified:
        vacuous = " (vacuous: its bound excludes no error the arm can have)" if recommended.certificate.vacuous else ""
        verdict = f"certified by Proposition 1{vacuous} and implementable"
    else:
        verdict = "implementable, NOT certified by Proposition 1"
    note = f"Proposition 1's implementable set ({verdict}). {result.statement}"
    document = gain_document(recommended, bounds, bounds_path, task, note)
    header = (
        "Gain set written by pa10-tune (schema pa10_tuning.gains v1; see README).\n"
        f"Proposition 1 synthesis, implementable set: {verdict}."
        + ("" if recommended.certified else " Not certified is not unstable.")
    )
    yaml_name, json_name, ros2_name = IMPLEMENTABLE_FILES
    files: dict[str, str] = {
        yaml_name: _yaml(document, header),
        json_name: json.dumps(document, indent=2, allow_nan=False) + "\n",
        ros2_name: _yaml(
            ros2_control_document(recommended.gains, joints, effort, **_model_of(bounds)),
            f"ros2_control parameters written by pa10-tune from {yaml_name} (Proposition 1's implementable set: "
            f"{verdict}).\npid_controller on the joint-velocity error, effort command; see README for the discrete "
            "law.",
        ),
    }
    if write_certified and result.certified is not None and result.certified is not recommended:
        extra = gain_document(
            result.certified, bounds, bounds_path, task,
            "CERTIFIED BUT NOT IMPLEMENTABLE: this set fails the effort and/or sampled-data checks; "
            "do not load it into a controller. Written on request (--write-certified) for analysis.",
        )  # fmt: skip
        files[CERTIFIED_ONLY_FILE] = _yaml(
            extra, "CERTIFIED BUT NOT IMPLEMENTABLE: fails the effort and/or sampled-data limits. Do not load it."
        )
    return write_files_atomic(folder, files)


def velocity_mode_document(gains: GainSet, joint_names: Sequence[str]) -> dict[str, Any]:
    """ros2_control parameters of a velocity-mode set: the drives close the velocity loop themselves, so only
    the RMRC's gains and period are given, with the joints' velocity command interface."""
    return {
        "controller_manager": {"ros__parameters": {"update_rate": round(1.0 / gains.controller_period_s)}},
        "pa10_rmrc": {
            "ros__parameters": {
                "dof_names": list(joint_names),
                "command_interface": "velocity",
                "K_per_s": np.diag(gains.K).tolist(),
                "null_space_gain": gains.null_space_gain,
                "period_s": gains.controller_period_s,
                "note": "velocity mode: the drives' own PI closes the joint-velocity loop",
            }
        },
    }


def write_tracking_gain_files(
    result: Any,
    bounds: ModelBounds,
    task: Task,
    out_dir: str | Path,
    bounds_path: str | Path | None,
    proposition1: Mapping[str, Any],
) -> list[Path]:
    """Write the recommended set of a tracking synthesis (:class:`~pa10_tuning.tracking.TrackingResult`):
    ``gains.yaml``, ``gains.json`` and ``gains.ros2_control.yaml``, with the frozen-configuration certificate,
    the simulated tracking, the perturbed arms' verdicts and the Proposition 1 certificates in the provenance.

    Returns:
        The files written; none when there is nothing to recommend.
    """
    recommended = result.recommended
    if recommended is None:
        return []
    certificate = result.certificate
    certified = result.certified
    summary = recommended.summary
    provenance = {
        **_origin("pa10-tune tune --objective tracking", result.statement, bounds, bounds_path, task),
        "case": result.case,
        "versions": package_versions(("pa10-tuning", "pin", "numpy", "scipy", "cvxpy", "clarabel", "control")),
        "parameters": recommended.parameters,
        "simulation": {
            "simulated_s": summary.get("simulated_s"),
            "rms_position_error_mm": summary.get("rms_position_error_mm"),
            "rms_orientation_error_rad": summary.get("rms_orientation_error_rad"),
            "peak_position_error_after_settling_m": summary.get("peak_position_error_after_settling_m"),
            "peak_torque_share_of_limit": summary.get("peak_torque_share_of_limit"),
            "torque_saturation_share": summary.get("torque_saturation_share"),
            "success": summary.get("success"),
            "flags": summary.get("flags"),
        },
        "frozen_configuration_certificate": None
        if certificate is None
        else {
            "certified": certificate.certified,
            "reasons": list(certificate.reasons),
            "configurations": certificate.configurations.describe(),
            "checked": [c.to_json() for c in certificate.checks],
            "spectral_radius_max": certificate.spectral_radius["max"],
            "common_lyapunov": certificate.common_lyapunov,
            "gain_margin_min": certificate.margins["gain_margin_min"],
            "phase_margin_deg_min": certificate.margins["phase_margin_deg_min"],
            "disk_margin_min": certificate.margins["disk_margin_min"],
            "uniform_K_gain_margin": certificate.margins["uniform_K_gain_margin"],
            "slowest_mode": certificate.slowest_mode,
            "predicted_peak_error": certificate.predicted_peak_error,
        },
        "perturbed_arms": result.perturbed_certificates,
        "certified_on_all_arms": certified,
        "arms": None if result.verdicts is None else result.verdicts.to_json()["arms"],
        "what_limits_it": result.limiting.get("statement"),
        "constraint_generation_rounds": len(result.refinement),
        "proposition1": dict(proposition1),
        "drives": summary.get("drives"),  # what the simulations and the certificate ran: the arm's (docs/drives.md)
    }
    document = recommended.gains.to_dict()
    document["provenance"] = provenance
    document = jsonable(document)
    verdict = "CERTIFIED (frozen-configuration certificate)" if certified else "NOT certified"
    header = (
        "Gain set written by pa10-tune (schema pa10_tuning.gains v1; see README).\n"
        f"Tracking synthesis, case {result.case}: {verdict}"
        + (
            f" on every arm ({', '.join(result.verdicts.certificates)}), with the margins at each of its "
            f"{certificate.configurations.count} sampled frozen configurations (see provenance)."
            if certified and certificate is not None and result.verdicts is not None
            else ". Not certified is not unstable."
        )
    )
    drives = summary.get("drives") or {}
    if drives.get("assumed"):
        header += ("\nDrives: ASSUMED, not measured: the drives' velocity-PI gains were derived from the model by the "
                   "rule of docs/drives.md (provenance.drives).")  # fmt: skip
    joints = list(bounds.robot.get("joint_names") or [f"joint{j + 1}" for j in range(int(bounds.robot["n_joints"]))])
    effort = np.array(bounds.robot["effort_limit_Nm"], dtype=float)
    ros2 = (
        ros2_control_document(recommended.gains, joints, effort, **_model_of(bounds))
        if recommended.gains.inner_gains_known
        else velocity_mode_document(recommended.gains, joints)
    )
    ros2_header = f"ros2_control parameters written by pa10-tune (case {result.case})." + _model_header(
        recommended.gains
    )
    files = {
        "gains.yaml": _yaml(document, header),
        "gains.json": json.dumps(document, indent=2, allow_nan=False) + "\n",
        "gains.ros2_control.yaml": _yaml(ros2, ros2_header),
    }
    return write_files_atomic(Path(out_dir), files)


def write_loaded_gain_files(
    folder: str | Path, chosen_json: str | Path, chosen_ros2: str | Path, load: Mapping[str, Any]
) -> list[Path]:
    """Write the set to load as :data:`LOAD_FILES` (``gains.yaml``, ``gains.json``, ``gains.ros2_control.yaml``)
    in ``folder``: copies of the chosen set's files (its JSON document and its ros2_control file), with a header and
    ``provenance.loaded_as`` saying which set they are and why it was chosen (``load``, the ``load`` entry of
    :func:`pa10_tuning.recommendation.recommend`).

    Returns:
        The files written.
    """
    document = json.loads(Path(chosen_json).read_text(encoding="utf-8"))
    document.setdefault("provenance", {})["loaded_as"] = dict(load)
    document = jsonable(document)
    header = (
        "Gain set written by pa10-tune (schema pa10_tuning.gains v1; see README).\n"
        f"THE SET TO LOAD, chosen by pa10-tune run: a copy of {load['copy_of']}.\n"
        f"Why: {load['why']}"
    )
    ros2 = Path(chosen_ros2).read_text(encoding="utf-8")
    files = {
        LOAD_FILES[0]: _yaml(document, header),
        LOAD_FILES[1]: json.dumps(document, indent=2, allow_nan=False) + "\n",
        LOAD_FILES[2]: f"# The set to load (pa10-tune run): a copy of the ros2_control file beside {load['copy_of']}.\n"
        + ros2,
    }
    return write_files_atomic(Path(folder), files)
