"""The frozen-configuration certificate in words: its statement, what it covers and does not, and the plain-text
report ``pa10-tune verify`` prints (docs/theory.md §15.5). Numbers are printed as everywhere else
(:func:`pa10_tuning.wording.format_number`: 4 significant digits, never rounded onto 1)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from ...architecture import DESCRIPTIONS, scheduled, uses_model
from ...emulator import DriveSettings
from ...wording import format_number
from .model_terms import controller_model_id
from .verdict import DRIVE_NOTE, Check, InnerLoopTerms, LinearCertificate

if TYPE_CHECKING:
    from ...robot import Robot

COVERS = (
    "sampling: the controller at its period, the drives at their 400 µs tick, the ZOH between them",
    "the one-frame computation delay of the runtime controller",
    "the drives' dynamics: their velocity PI (velocity mode) or torque hold (torque mode) and current-loop lag",
    "the coupling of the joints through M(q) and J(q), which the per-axis check ignores",
    "the gravity stiffness ∂g/∂q and the robot file's viscous friction",
    "loop-at-a-time gain margins (both ways) and phase margins of every joint at every breaking point, and a disk "
    "margin with every joint of a breaking point perturbed at once, at every sampled configuration",
)
DOES_NOT_COVER = (
    "large errors: the loop is linearised at each frozen configuration; the velocity-dependent terms (Coriolis, "
    "∂M/∂q q̇) and the variation of M, J, g between configurations are dropped",
    "configurations between the samples (the domain's and the path's configurations are sampled, not all of D_q)",
    "the drives' real PI gains: velocity mode uses the emulator's assumed drive gains (not Mitsubishi's data); the "
    "drive-torque margins are a property of them",
    "torque saturation, integrator wind-up, Coulomb friction and the wire's count quantisation",
    "the predicted peak error rests on the frozen-configuration approximation along the path",
)


def _emulator_drives(drive: DriveSettings, n: int) -> bool:
    """The emulator's default drives (the PA10's seven) on a 7-axis arm."""
    return n == 7 and drive == DriveSettings()


def _drive_origin(drive: DriveSettings, robot: Robot) -> str:
    """Where the drives' PI gains come from, in words (the PA10's own wording for the emulator's defaults)."""
    if _emulator_drives(drive, robot.n_joints):
        if robot.name.startswith("pa10"):
            return "the emulator's choice, not Mitsubishi's data"
        return f"the emulator's PA10 drives (its choice, not Mitsubishi's data), assumed for the {robot.name} arm"
    return f"the drive settings given for the {robot.name} arm, assumed, not identified on it"


def drive_texts(drive: DriveSettings, robot: Robot) -> tuple[tuple[str, ...], tuple[str, ...], str]:
    """What the certificate covers and does not, and the drive-torque breaking point's note, for the drives
    ``drive`` of ``robot`` (:data:`COVERS`, :data:`DOES_NOT_COVER` and :data:`~.verdict.DRIVE_NOTE` are the PA10's
    with the emulator's drives)."""
    if _emulator_drives(drive, robot.n_joints) and robot.name.startswith("pa10"):
        return COVERS, DOES_NOT_COVER, DRIVE_NOTE
    tick = format_number(drive.velocity_period_s * 1e6)
    origin = _drive_origin(drive, robot)
    covers = (f"sampling: the controller at its period, the drives at their {tick} µs tick, the ZOH between them",
              *COVERS[1:])  # fmt: skip
    does_not_cover = (*DOES_NOT_COVER[:2],
                      f"the drives' real PI gains: velocity mode uses assumed drive gains ({origin}); the drive-torque "
                      "margins are a property of them", *DOES_NOT_COVER[3:])  # fmt: skip
    note = f"a property of the drives' assumed PI gains ({origin}) and of the arm: it does not depend on K"
    return covers, does_not_cover, note


def null_space_text(n: int, m: int) -> str:
    """The clause an arm without a null space (n = m) adds where a redundant arm's self-motion would be named."""
    return f"no null space (n = m = {n}): no self-motion mode, no secondary-task term" if n == m else ""


def inner_loop_terms(architecture: str, model: Robot | None) -> InnerLoopTerms:
    """What the certificate says of the inner loop it linearised (docs/theory.md §16, A3): the law, the
    controller's nominal model it evaluates (name, files' hash and :func:`~.model_terms.controller_model_id`; None
    for ``pi``), the assumption that the model is evaluated at the measured q every frame, and the lines this adds
    to what the certificate covers and does not. ``model`` None with a law that uses one: each arm is its own."""
    law = DESCRIPTIONS.get(architecture, architecture)
    if not uses_model(architecture):
        return InnerLoopTerms(architecture, law)
    # the files' hash and the inertial parameters' digest: a perturbed arm keeps its files' name and hash
    name = "each arm's own model" if model is None else f"{model.name} ({controller_model_id(model)})"
    evaluated = "ĝ(q) and diag(M̂(q))" if scheduled(architecture) else "ĝ(q)"
    return InnerLoopTerms(
        architecture, law,
        controller_model=None if model is None else model.name,
        controller_model_hash=None if model is None else model.model_hash,
        controller_model_id=None if model is None else controller_model_id(model),
        assumption=(f"the controller evaluates its nominal model's {evaluated} at the measured q of every frame (the "
                    f"torque of frame k + 1 from the q measured at frame k, as the runtime controller does); the "
                    f"nominal model is {name}, on every arm checked"),
        covers=(f"the {architecture} law's model terms linearised at each configuration: the nominal model's gravity "
                "stiffness ∂ĝ/∂q, the gravity residual g − ĝ of the checked arm (what the PI's integral carries)"
                + (", the inertia schedule diag(M̂(q*)) and the residual's term r_j/d̂_j ∂d̂_j/∂q"
                   if scheduled(architecture) else ""),),
        does_not_cover=(f"another controller model than {name}, or the model evaluated at another q than the "
                        "measured one (a filtered or predicted q)",),
    )  # fmt: skip


def checked_text(checks: Sequence[Check]) -> str:
    """Where each check was made, in words."""
    parts = []
    for c in checks:
        if c.passed is None:
            parts.append(f"{c.name}: not checked")
            continue
        where = f"{c.domain + c.path} configurations ({c.domain} of D_q, {c.path} on the path)" if c.domain else (
            f"the {c.path} path configurations")  # fmt: skip
        parts.append(f"{c.name} at {where}" + ("" if c.required else " (reported, not required)"))
    return "; ".join(parts)


def statement(certified: bool, case: str, arm: str, count: int, domain: int, path: int, reasons: Sequence[str],
              stable: bool, checks: Sequence[Check], inner_loop: InnerLoopTerms | None = None) -> str:  # fmt: skip
    """The certificate's verdict in one paragraph: what was checked where, and what failed; with ``inner_loop``
    (:func:`inner_loop_terms`) of a law with a model, which model and where it is evaluated."""
    head = (f"{'CERTIFIED' if certified else 'NOT CERTIFIED'} (frozen-configuration sampled-data certificate, case "
            f"{case}, {arm} arm): the loop as implemented, linearised at {count} sampled configurations ({domain} of "
            f"D_q, {path} along the task's path), ")  # fmt: skip
    if certified:
        body = "passes every required check where it was made — " + checked_text(checks) + "."
    else:
        body = "fails: " + "; ".join(reasons) + "."
        if stable:
            body += " Not certified is not unstable: every sampled frozen loop is stable."
        body += " Checked: " + checked_text(checks) + "."
    if inner_loop is not None and case == "A" and inner_loop.assumption:
        body += f" Inner loop: {inner_loop.architecture} ({inner_loop.law}); it assumes that {inner_loop.assumption}."
    return head + body


def format_linear_certificate(certificate: LinearCertificate) -> str:
    """Plain-text report of the frozen-configuration certificate."""
    c = certificate
    sr, sm, pe = c.spectral_radius, c.slowest_mode, c.predicted_peak_error
    mg = c.margins
    ly = c.lyapunov
    lines = [
        c.statement,
        f"  spectral radius per RMRC period: max {_fmt(sr['max'])} (along the task {_fmt(sr['along_task_max'])}) over "
        f"{len(c.configurations.domain)} domain and {len(c.configurations.path)} task-path configurations",
        "  common quadratic Lyapunov function over the task path's configurations: "
        + (f"found by {ly.route}, ρ = {_fmt(ly.rho)}, decreasing at all {ly.checked}"
           + (f" (the program held {len(ly.program_configurations)} of them)" if ly.program_configurations else "")
           if ly.found else ("not found" if ly.searched else f"not searched ({ly.note})")),
    ]  # fmt: skip
    for name, values in mg["per_breaking_point"].items():
        lines.append(
            f"  {name}, loop at a time at {values['configurations']} configurations: gain margin "
            f"{_fmt(values['gain_margin_min'])} (joint {values['gain_margin_channel']}), phase margin "
            f"{_fmt(values['phase_margin_deg_min'])}° (joint {values['phase_margin_channel']}); all joints at once: "
            f"disk margin α = {_fmt(values['disk_margin_min'])} (gain ×/÷ {_fmt(values['disk_gain_margin'])}, phase "
            f"±{_fmt(values['disk_phase_margin_deg'])}°); {values['short_of_requirement']} configurations short of "
            f"the requirement" + (f"; {values['note']}" if "note" in values else "")
        )
    lines.append(f"  uniform gain margin in K: {_fmt(mg['uniform_K_gain_margin'])} (along the task "
                 f"{_fmt(mg['uniform_K_gain_margin_along_task'])}, over the domain "
                 f"{_fmt(mg['uniform_K_gain_margin_domain_worst'])})")  # fmt: skip
    n = int(c.configurations.all.shape[1])
    null = null_space_text(n, n - int(sm.get("null_space_dimension", 1)))
    lines.append(f"  slowest mode: |λ| = {_fmt(sm['rho'])} per {sm['per']}, decay time {_fmt(sm['decay_time_s'])} s, "
                 f"{sm['kind']}" + (f"; {null}" if null else ""))  # fmt: skip
    if pe.get("position_m") is not None:
        lines.append(
            f"  predicted peak error over the task: |p̃| ≤ {_fmt(1e3 * pe['position_m'])} mm, |φ̃| ≤ "
            f"{_fmt(pe['orientation_rad'])} rad (frozen-configuration approximation)"
        )
    if c.inner_loop.law:
        model = c.inner_loop.controller_model
        named = f", nominal model {model} ({c.inner_loop.controller_model_hash})" if model else ""
        lines.append(f"  inner loop: {c.inner_loop.architecture} ({c.inner_loop.law}){named}")
    lines.append("  covers: " + "; ".join(c.covers))
    lines.append("  does not cover: " + "; ".join(c.does_not_cover))
    return "\n".join(lines)


def _fmt(value: Any) -> str:
    """A number as everywhere (:func:`~pa10_tuning.wording.format_number`), ``∞`` for an infinite one."""
    if isinstance(value, float) and math.isinf(value):
        return "∞" if value > 0 else "-∞"
    return format_number(None if value is None else float(value))
