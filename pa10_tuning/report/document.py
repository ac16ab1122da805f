"""The report's content as a renderer-independent model: sections of paragraphs, tables and figures.

Both renderers (HTML, PDF) walk the same :class:`Report`, so the two files have the same content.
Numbers keep the JSON path they come from (``Num.key``), so a test can check every printed number
against ``results.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..simulation import load_log
from ..tracking import refinement_text
from . import figures


@dataclass(frozen=True)
class Num:
    """A number from results.json, with the dotted path it comes from."""

    value: float | int | bool | None
    key: str
    unit: str = ""

    @property
    def text(self) -> str:
        return format_number(self.value) + (f" {self.unit}" if self.unit and self.value is not None else "")


Cell = str | Num


@dataclass(frozen=True)
class Paragraph:
    text: str
    emphasis: bool = False


@dataclass(frozen=True)
class Items:
    items: tuple[str, ...]


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    caption: str = ""


@dataclass(frozen=True)
class Figure:
    image: figures.Image
    caption: str
    name: str

    @property
    def png(self) -> bytes:
        return self.image.png


def _figure(drawn: Any, caption: str, name: str) -> Figure:
    """A drawn matplotlib figure, rendered for the report."""
    return Figure(figures.render(drawn), caption, name)


Block = Paragraph | Items | Table | Figure


@dataclass(frozen=True)
class Section:
    id: str
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class Report:
    title: str
    subtitle: str
    sections: tuple[Section, ...] = field(default=())


def format_number(value: Any) -> str:
    """How every number is printed: 4 significant digits, yes/no for booleans, a dash for none."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        return f"{value:.4g}"
    return str(value)


def lookup(results: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted path of results.json (list indices as integers)."""
    node: Any = results
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def _num(results: Mapping[str, Any], key: str, unit: str = "") -> Num:
    return Num(lookup(results, key), key, unit)


SET_TITLES = {
    "paper_case_a": "chapter Case A",
    "paper_case_b": "chapter Case B",
    "prop1_implementable": "Proposition 1 synthesis, implementable (not certified)",
    "prop1_certified": "Proposition 1 synthesis, certified (not implementable)",
    "recommended_a": "recommended, case A (tracking synthesis)",
    "recommended_b": "recommended, case B (tracking synthesis)",
}


SUMMARY_TITLES = {
    "paper_case_a": "chapter Case A",
    "paper_case_b": "chapter Case B",
    "recommended_a": "recommended A (tracking)",
    "recommended_b": "recommended B (tracking)",
}


def _run_text(row: Mapping[str, Any]) -> str:
    """How a run went, never a plain success (or "completed") when it diverged, saturated, cycled or ran beyond
    a speed limit."""
    if row.get("success"):
        return "success"
    if row.get("ended") != "completed":
        return f"FAILED: {row.get('ended')}"
    return "FAILED (ran to the end): " + "; ".join(row.get("flags") or [])


def _verdict_text(certificate: Mapping[str, Any] | None) -> str:
    """A Proposition 1 verdict in a few words: certified (vacuous or not), or what failed."""
    if not certificate:
        return "not assessed"
    if certificate.get("certified"):
        terms = certificate.get("bound_in_task_terms") or {}
        if certificate.get("vacuous"):
            allowed = (terms.get("position_error_allowed_m") or {}).get("ultimate")
            diameter = terms.get("workspace_diameter_m")
            return (
                f"certified, VACUOUS: allows |p̃| up to {format_number(allowed)} m against a workspace "
                f"{format_number(diameter)} m across"
            )
        return "certified"
    if not certificate.get("assessable", True):
        return "not assessable (inner gains unknown)"
    conditions = certificate.get("conditions", {})
    failed = [
        c["equation"] for k, c in conditions.items() if c["required"] and not c["holds"] and k != "variant_a_speed"
    ]
    reasons = []
    if not conditions.get("variant_a_speed", {}).get("holds", True):
        reasons.append("variant A's premise (W1) fails")
    if failed:
        reasons.append(", ".join(failed) + " not met")
    return "not certified: " + "; ".join(reasons) if reasons else "not certified"


def _arms_text(row: Mapping[str, Any]) -> str:
    """The frozen-configuration verdict of a set over every arm it was verified on, in a few words."""
    arms = row.get("verify_arms") or {}
    if row.get("verify_certified") is None or not arms:
        return "not assessed"
    if row["verify_certified"]:
        return f"certified on every arm ({len(arms)})"
    passed = [name for name, certified in arms.items() if certified]
    return f"not certified (certified on {len(passed)} of {len(arms)} arms" + (
        f": {', '.join(passed)})" if passed else ")"
    )


def _set_rows(results: Mapping[str, Any]) -> list[Block]:
    """The summary's table: one row per gain set (the chapter's A and B, the recommended A and B)."""
    sets = results.get("sets")
    if not sets:
        return []
    rows = []
    for label, row in sets.items():
        base = f"sets.{label}"
        cycle = f"yes, {format_number(row['limit_cycle_frequency_Hz'])} Hz" if row.get("limit_cycle") else "no"
        verify = _arms_text(row)
        prop1 = _verdict_text(results["certificates"].get(label, {}).get("rigorous"))
        rows.append((
            SUMMARY_TITLES.get(label, label), row["case"], _run_text(row),
            _num(results, f"{base}.rms_position_error_mm", "mm"), _num(results, f"{base}.rms_orientation_error_rad", "rad"),
            _num(results, f"{base}.peak_position_error_after_settling_mm", "mm"),
            _num(results, f"{base}.torque_saturation_share"), cycle,
            verify, _num(results, f"{base}.verify_spectral_radius"), _num(results, f"{base}.verify_lyapunov_rho"),
            prop1, _num(results, f"{base}.proposition1_gamma_gap"),
            _num(results, f"{base}.perturbed_rms_position_error_mm", "mm"),
        ))  # fmt: skip
    blocks: list[Block] = [Table(
        ("gain set", "case", "simulated run", "RMS(p̃)", "RMS(φ̃)", "peak |p̃| after 0.5 s", "share of frames at a torque limit",
         "limit cycle", "frozen-configuration certificate", "max ρ", "Lyapunov ρ", "Proposition 1", "γ gap (required/available)",
         "RMS(p̃), perturbed arm"),
        tuple(rows),
        "One row per gain set, on the default task. Simulated: the emulated cabinet, no friction. The frozen-configuration "
        "certificate: the loop as implemented, linearised at sampled configurations, on every arm (nominal, masses and "
        "inertias x0.8 and x1.2, a flange payload): its ρ per RMRC period and the Lyapunov ρ over the task path, on the "
        "nominal arm. Perturbed arm (simulated): all masses and inertias x1.2 and a 2 kg payload at the flange.",
    )]  # fmt: skip
    targets = []
    a, b, chapter_b = sets.get("recommended_a"), sets.get("recommended_b"), sets.get("paper_case_b")
    if a:
        met = a.get("success") and a["rms_position_error_mm"] <= 4.379
        targets.append(f"Case A target, RMS(p̃) ≤ 4.379 mm (the chapter's measured Case A), a healthy run, aim 2.5 mm: "
                       f"{'met' if met else 'NOT met'} ({format_number(a['rms_position_error_mm'])} mm).")  # fmt: skip
    if b and chapter_b:
        limit = 1.5 * chapter_b["rms_position_error_mm"]
        tracks = b.get("success") and b["rms_position_error_mm"] <= limit
        certified = bool(b.get("verify_certified"))
        targets.append(
            f"Case B target, RMS(p̃) ≤ 1.5 x the chapter's Case B ({format_number(limit)} mm) with the margins: tracking "
            f"{'met' if tracks else 'NOT met'} ({format_number(b['rms_position_error_mm'])} mm), margins and certificate "
            f"{'met' if certified else 'NOT met (see the frozen-configuration certificate)'}."
        )
    recommended = [row for row in (a, b) if row]
    if recommended:
        certified_all = all(row.get("verify_certified") for row in recommended)
        targets.append(
            "Target: every recommended set certified by the frozen-configuration certificate on every arm: "
            f"{'met' if certified_all else 'NOT met'}."
        )
    for case in ("A", "B"):
        document = results.get("tracking", {}).get(case, {})
        if document:
            targets.append(f"Tracking synthesis, case {case}: {document['statement']}")
            rounds = document.get("refinement") or []
            if rounds:
                last = rounds[-1]
                targets.append(
                    f"Case {case} constraint generation: {len(rounds)} rounds of full verification on every arm; "
                    + "; ".join(f"round {r['round'] + 1}: {refinement_text(r)}" for r in rounds)
                    + ("." if last.get("screens_passed") else " (the rounds stopped there).")
                )  # fmt: skip
            limiting = (document.get("limiting") or {}).get("statement")
            if limiting:
                targets.append(f"What limits the recommended case {case} set: {limiting}")
    if targets:
        blocks.append(Items(tuple(targets)))
    return blocks


def _summary(results: Mapping[str, Any]) -> Section:
    synthesis = results["synthesis"]
    rows = []
    for name in results["certificates"]:
        sampled = results["sampled_data"].get(name, {})
        rows.append((
            SET_TITLES.get(name, name),
            _verdict_text(results["certificates"][name].get("rigorous")),
            _verdict_text(results["certificates"][name].get("paper")),
            _num(results, f"certificates.{name}.rigorous.gamma_gap"),
            Num(sampled.get("ok"), f"sampled_data.{name}.ok") if sampled else "not assessed",
        ))  # fmt: skip
    recommended = synthesis.get("recommended")
    blocks: list[Block] = [
        *_set_rows(results),
        Paragraph(
            "Proposition 1 (the chapter's certificate): " + synthesis["statement"], emphasis=not results.get("sets")
        ),
        Table(
            (
                "gain set",
                "Proposition 1, rigorous mode",
                "Proposition 1, paper mode",
                "required / available γ",
                "sampled-data check passes",
            ),
            tuple(rows),
            "Verdicts. 'Not certified' means Proposition 1's sufficient conditions (or, in paper mode, variant A's own premise) "
            "are not met; it is not a finding of instability. 'Vacuous': certified, but the bound allows errors larger than the "
            "workspace, so it says nothing about this arm (docs/theory.md §5.3).",
        ),
    ]
    if recommended:
        gains = recommended["gains"]
        blocks.append(Table(
            ("recommended gains", "values"),
            (
                ("K [1/s]", ", ".join(format_number(v) for v in gains["outer_loop"]["K_per_s"])),
                ("K_p [N m s/rad]", ", ".join(format_number(v) for v in _as_list(gains["inner_loop"]["Kp_Nm_s_per_rad"]))),
                ("K_i [N m/rad]", ", ".join(format_number(v) for v in _as_list(gains["inner_loop"]["Ki_Nm_per_rad"]))),
                ("controller / PI period [s]", f"{gains['controller']['period_s']:g} / {gains['inner_loop']['period_s']:g}"),
                ("written to", ", ".join(results.get("gain_files", []))),
            ),
            "The recommended set, as written to gains.yaml (and gains.json, gains.ros2_control.yaml).",
        ))  # fmt: skip
    blocks.append(Items((
        "Every certificate is conditional: q(t) must stay in the domain D_q of the bounds, and the analysis is in continuous time without friction or saturation.",
        "The model constants are sampled bounds (estimates with safety factors), not proofs.",
        "The sampled-data check is decoupled per axis on a rigid, frictionless model.",
    )))  # fmt: skip
    return Section("summary", "Summary", tuple(blocks))


def _as_list(value: Any) -> list[Any]:
    return value if isinstance(value, list) else [value]


def _model(results: Mapping[str, Any]) -> Section:
    robot = results["inputs"]["robot"]
    rows = (
        ("robot", robot["name"]),
        ("URDF", robot["urdf"]),
        ("sidecar", robot.get("sidecar") or "none"),
        ("model hash", robot["model_hash"]),
        ("joints", ", ".join(robot["joint_names"])),
        ("tip frame, task coordinates", f"{robot['tip_frame']}; {', '.join(robot['task_coordinates'])}"),
        ("task", f"{results['inputs']['task']['name']} ({results['inputs']['task']['source']})"),
        ("versions", ", ".join(f"{k} {v}" for k, v in results["versions"].items())),
    )
    assumptions = tuple(f"{label}: {text}" for label, text in robot.get("assumptions", {}).items())
    task_assumptions = tuple(results["inputs"]["task"].get("assumptions", []))
    blocks: list[Block] = [Table(("item", "value"), rows), Paragraph("Sources: " + robot.get("sources", "not stated"))]
    if assumptions:
        blocks += [Paragraph("Assumptions of the model:"), Items(assumptions)]
    if task_assumptions:
        blocks += [Paragraph("Assumptions of the task:"), Items(task_assumptions)]
    return Section("model", "Model and provenance", tuple(blocks))


def _bounds(results: Mapping[str, Any]) -> Section:
    bounds = results["bounds"]
    rows = []
    for name, record in bounds["constants"].items():
        base = f"bounds.constants.{name}"
        rows.append((
            f"{name} ({record['symbol']})",
            _num(results, f"{base}.sampled"),
            _num(results, f"{base}.refined"),
            _num(results, f"{base}.safety_factor"),
            _num(results, f"{base}.value"),
            record["unit"],
            record["over"],
            ", ".join(f"{math.degrees(v):.0f}" for v in record["at_q"]),
        ))  # fmt: skip
    domain = bounds["domain"]
    blocks: tuple[Block, ...] = (
        Paragraph(bounds["statement"]),
        Paragraph(
            f"Domain: {domain['box_source']} box; Jacobian constants over D_q where σmin(J_A) ≥ {domain['s_min']:g} and "
            f"|cos β| ≥ {domain['c_min']:g}; {bounds['sampling']['samples']} samples (seed {bounds['sampling']['seed']}), "
            f"{bounds['sampling']['admissible_samples']} in D_q. {domain['statement']}"
        ),
        Table(
            ("constant", "sampled", "refined", "safety factor", "value used", "unit", "over", "at q [deg]"), tuple(rows)
        ),
        _figure(figures.histograms(results), "Histograms of the sampled λmin{M}, λmax{M} and σmin(J).", "histograms"),
    )
    return Section("bounds", "Model-constant bounds", blocks)


def _conditions(results: Mapping[str, Any]) -> Section:
    header = (
        "gain set",
        "mode",
        "(33)",
        "(39)",
        "(48)",
        "(49)",
        "W1: variant A's premise",
        "λ1",
        "λ3",
        "ς2",
        "required γ (min θ)",
        "available γ",
        "ultimate bound",
    )
    rows = []
    for name, modes in results["certificates"].items():
        for mode, certificate in modes.items():
            base = f"certificates.{name}.{mode}"
            cells: list[Cell] = [SET_TITLES.get(name, name), mode]
            for condition in ("eq33", "eq39", "eq48", "eq49", "variant_a_speed"):
                record = certificate["conditions"].get(condition)
                if record is None and condition == "variant_a_speed":
                    variant = (certificate.get("settings") or {}).get("varsigma_variant")
                    cells.append("not needed (variant B)" if variant == "B" else "not assessed")
                elif record is None:
                    cells.append("not assessed")
                else:
                    held = "holds" if record["holds"] else "fails"
                    required = "" if record["required"] else " (not required)"
                    cells.append(f"{held}{required}, margin {format_number(record['margin'])}")
            cells += [
                _num(results, f"{base}.lambda1"), _num(results, f"{base}.lambda3"),
                Num(certificate["varsigma"][2], f"{base}.varsigma.2") if certificate.get("varsigma") else "–",
                _num(results, f"{base}.gamma_required_min"), _num(results, f"{base}.gamma_available"),
                _num(results, f"{base}.ultimate_bound"),
            ]  # fmt: skip
            rows.append(tuple(cells))
    terms_rows = []
    for name, modes in results["certificates"].items():
        for mode, certificate in modes.items():
            terms = certificate.get("bound_in_task_terms")
            if not certificate.get("certified") or not terms:
                continue
            base = f"certificates.{name}.{mode}.bound_in_task_terms"
            position = f"{base}.position_error_allowed_m" if terms.get("position_error_allowed_m") else None
            orientation = (
                f"{base}.orientation_error_allowed_rad" if terms.get("orientation_error_allowed_rad") else None
            )
            terms_rows.append((
                SET_TITLES.get(name, name), mode,
                _num(results, f"{position}.uniform", "m") if position else "–",
                _num(results, f"{position}.ultimate", "m") if position else "–",
                _num(results, f"{orientation}.ultimate", "rad") if orientation else "–",
                _num(results, f"{base}.reaching_time_s", "s"),
                _num(results, f"{base}.workspace_diameter_m", "m"),
                "VACUOUS" if terms.get("vacuous") else "no",
            ))  # fmt: skip
    certificates: list[Mapping[str, Any]] = list(results["certificates"].values())
    first: Mapping[str, Any] = certificates[0].get("rigorous", {}) if certificates else {}
    blocks: tuple[Block, ...] = (
        Paragraph(
            "Conditions of Proposition 1: (33) is the printed P1 > 0 (required in paper mode only; the rigorous mode uses the "
            "improved P1*), (39) is Q > 0, (48)/(D6) compares the required excess gain γ with the available one, (49) is the "
            "admissible range of ε. Margins are 1 − lhs/rhs: positive when the condition holds."
        ),
        Table(header, tuple(rows), "Paper mode: printed P1, (48) as printed, ς variant A. Rigorous mode: P1*, factor 4 (D6), ς variant B, E1."),
        *([Table(
            ("gain set", "mode", "|p̃| allowed at any time (σ)", "|p̃| allowed after T (κη̄)", "|φ̃| allowed after T (κη̄)",
             "reaching time T", "workspace diameter 2R", "vacuous"),
            tuple(terms_rows),
            "The certified bounds in the task's terms: ‖z‖ ≤ r allows ‖p̃‖ ≤ r [m] and ‖φ̃‖ ≤ r [rad] at once (SI mixed, "
            "docs/theory.md W9). R is the arm's reach from its first joint. Vacuous: the ultimate bound allows position errors "
            "of at least the workspace's diameter, so it excludes nothing the arm can do (docs/theory.md §5.3).",
        )] if terms_rows else []),
        _figure(figures.gamma_gap(results), "The γ gap: required (min over θ) against available, log scale.", "gamma_gap"),
        Paragraph("Assumptions listed by the certificates:"),
        Items(tuple(first.get("assumptions", []))),
    )  # fmt: skip
    return Section("conditions", "The certificate: conditions and margins", blocks)


def _synthesis(results: Mapping[str, Any]) -> Section:
    synthesis = results["synthesis"]
    rows = []
    for name, report in results["sampled_data"].items():
        for record in report.get("inner") or []:
            rows.append((
                SET_TITLES.get(name, name), str(record["joint"]),
                Num(record["at_M_min"]["spectral_radius"], f"sampled_data.{name}.inner.{record['joint'] - 1}.at_M_min.spectral_radius"),
                Num(record["at_M_max"]["phase_margin_deg"], f"sampled_data.{name}.inner.{record['joint'] - 1}.at_M_max.phase_margin_deg"),
                Num(record["at_M_min"]["phase_margin_deg"], f"sampled_data.{name}.inner.{record['joint'] - 1}.at_M_min.phase_margin_deg"),
                Num(record["ok"], f"sampled_data.{name}.inner.{record['joint'] - 1}.ok"),
            ))  # fmt: skip
    options = synthesis["options"]
    blocks: tuple[Block, ...] = (
        Paragraph(
            f"Synthesis in {options['mode']} mode, objective {options['objective']}; PI at {options['inner_period_s']:g} s, RMRC at "
            f"{options['controller_period_s']:g} s, {options['delay_steps']} sample of delay; required gain margin "
            f"{options['gain_margin']:g}, phase margin {options['phase_margin_deg']:g}°. casadi/Ipopt solves the nonconvex "
            "programs, cvxpy/Clarabel the LMI bounds; every candidate is re-certified and re-checked."
        ),
        Table(
            (
                "gain set",
                "joint",
                "max |pole| (smallest M_jj)",
                "PM at largest M_jj [deg]",
                "PM at smallest M_jj [deg]",
                "passes",
            ),
            tuple(rows),
            "Sampled-data check of each joint's PI loop (python-control), decoupled, rigid and frictionless.",
        ),
        _figure(figures.poles(results), "Closed-loop poles of the PI loops as implemented.", "poles"),
        _figure(
            figures.effort(results),
            "Effort use of the synthesized sets: the PI torque bound at the certificate's σ (certified sets) or at the initial-error bound r0 (sets without (39), where no σ exists).",
            "effort",
        ),
    )
    return Section("synthesis", "Synthesized gains and their sampled-data margins", blocks)


def _frozen(results: Mapping[str, Any]) -> Section | None:
    """The frozen-configuration certificate of every verified set, with its figures and the trade-off."""
    verified = results.get("verify")
    if not verified:
        return None
    every_arm = results.get("verify_arms") or {}
    rows = []
    for label, c in verified.items():
        base = f"verify.{label}"
        arms = every_arm.get(label) or {}
        over_arms = ("not assessed" if not arms else "certified on every arm" if arms.get("certified_on_every_arm")
                     else "not certified on " + ", ".join(n for n, v in arms.get("arms", {}).items() if not v["certified"]))  # fmt: skip
        counts = c.get("configurations") or {}
        rows.append((
            SUMMARY_TITLES.get(label, label), c["case"], over_arms, "certified" if c["certified"] else "not certified",
            f"{counts.get('domain', 0)} + {counts.get('task', 0)}",
            _num(results, f"{base}.spectral_radius.max"), _num(results, f"{base}.spectral_radius.along_task_max"),
            "found" if c["common_lyapunov"]["found"] else "not found", _num(results, f"{base}.common_lyapunov.rho"),
            _num(results, f"{base}.margins.gain_margin_min"), _num(results, f"{base}.margins.phase_margin_deg_min", "°"),
            _num(results, f"{base}.margins.disk_margin_min"), _num(results, f"{base}.margins.uniform_K_gain_margin"),
            f"{c['slowest_mode']['kind']}, {format_number(c['slowest_mode']['decay_time_s'])} s",
            _num(results, f"{base}.predicted_peak_error.position_m", "m"),
        ))  # fmt: skip
    reasons = tuple(
        f"{SUMMARY_TITLES.get(label, label)}, {arm} arm: {'; '.join(verdict['reasons'])}"
        for label, c in verified.items()
        for arm, verdict in ((every_arm.get(label) or {}).get("arms") or {"nominal": c}).items()
        if verdict["reasons"]
    )
    first = next(iter(verified.values()))
    blocks: list[Block] = [
        Paragraph(
            "The frozen-configuration sampled-data certificate (pa10-tune verify): the coupled loop as implemented — the "
            "controller at its period with its one-frame delay, the drives at their 400 µs tick with their PI or torque hold and "
            "current lag, the ZOH between them, M(q*), ∂g/∂q and the viscous friction — linearised at configurations sampled "
            "over D_q and along the task's path, and lifted to one matrix per RMRC period. On each arm, certified when every "
            "sampled loop is stable, the loop-at-a-time gain and phase margins hold at every breaking point at every sampled "
            "configuration, and one quadratic Lyapunov function decreases at every configuration of the task's path. The disk "
            "margin (every joint of a breaking point perturbed at once) is reported beside them; it enters the verdict only when "
            "required (verify --require-disk-margin). A set is certified when it is on every arm."
        ),
        Table(
            (
                "gain set",
                "case",
                "every arm",
                "nominal arm",
                "configurations (D_q + path)",
                "max ρ",
                "max ρ along the task",
                "Lyapunov function",
                "its ρ",
                "gain margin",
                "phase margin",
                "disk margin α",
                "uniform gain margin in K",
                "slowest mode",
                "predicted peak |p̃| after 0.5 s",
            ),
            tuple(rows),
            "ρ per RMRC period (10 ms). Margins loop at a time (the disk margin: all joints at once), the smallest over the "
            "breaking points and every sampled configuration of the nominal arm; the 'every arm' column gives the verdict on "
            "all of them.",
        ),
    ]
    if reasons:
        blocks.append(Items(reasons))
    blocks.append(
        _figure(
            figures.spectral_radii(results),
            "Spectral radius of the frozen loops over the sampled configurations.",
            "spectral_radii",
        )
    )
    if results.get("sets"):
        blocks.append(
            _figure(
                figures.predicted_peaks(results),
                "Predicted bound against the simulated peak position error after the first 0.5 s.",
                "predicted_peaks",
            )
        )
    if results.get("tracking"):
        blocks.append(
            _figure(
                figures.pareto(results),
                "The trade-off of each tracking synthesis: simulated RMS(p̃) against the uniform gain margin in K, with the chapter's set.",
                "pareto",
            )
        )
    blocks += [Paragraph("What this certificate covers that Proposition 1 does not:"), Items(tuple(first["covers"])),
               Paragraph("What it does not cover:"), Items(tuple(first["does_not_cover"]))]  # fmt: skip
    return Section("frozen", "The frozen-configuration certificate", tuple(blocks))


def _simulation(results: Mapping[str, Any], folder: Path) -> Section:
    rows = []
    for name, summary in results["simulations"].items():
        base = f"simulations.{name}"
        window = f"{base}.rms_window_s"
        rows.append((
            figures.CASE_LABELS.get(name, name), _run_text(summary),
            _num(results, f"{base}.rms_position_error_mm", "mm"), _num(results, f"{base}.rms_orientation_error_rad", "rad"),
            _num(results, window, "s") if "rms_window_s" in summary else "–", _num(results, f"{base}.max_z_norm"),
        ))  # fmt: skip
    frame_rows = []
    for name, summary in results["simulations"].items():
        frames = summary.get("frames")
        if frames:
            base = f"simulations.{name}.frames"
            frame_rows.append((
                figures.CASE_LABELS.get(name, name), _num(results, f"{base}.frames_received"), _num(results, f"{base}.replies_sent"),
                _num(results, f"{base}.rejected_total"), _num(results, f"{base}.watchdog_trips"),
            ))  # fmt: skip
    emulated = bool(frame_rows)  # a run against the emulated cabinet (the PA10's), not only continuous-time ones
    blocks: list[Block] = [
        Table(
            ("run", "outcome", "RMS(p̃)", "RMS(φ̃)", "RMS over t = 0 to", "max ‖z‖"),
            tuple(rows),
            "RMS over the time simulated (the task's duration unless the run stopped earlier), as in the chapter's Table 3: Case A "
            "4.379 / 0.021, Case B 1.816 / 0.015, Case C 6.065 / 0.014 (units not printed; Table 1's trajectory was lost, so only "
            "orders of magnitude compare). A run that reached its end with torques at the limit, a limit cycle, or a joint speed "
            "beyond its limit or at the reply's encoding limit is a failed run, whatever its RMS.",
        ),
        _figure(figures.tracking(results, folder), "‖p̃(t)‖ and ‖φ̃(t)‖, like the chapter's Figs. 9 and 10.", "tracking"),
        _figure(
            figures.z_norm(results, folder), "‖z(t)‖ against σ and the ultimate bound of the certified run.", "z_norm"
        ),
    ]
    if emulated:
        blocks.append(_figure(
            figures.torques(results, folder),
            "Joint torques over the robot file's effort limits. The emulated drives saturate at their own rated torque "
            "(4096 counts, 4.64/2.0/0.29 N m motor-side times the gear ratio 50), which can exceed the robot file's limits.",
            "torques",
        ))  # fmt: skip
    else:
        blocks.append(Paragraph(
            "Every run here is in continuous time (case 'ideal'): the emulated servo cabinet is the PA10's (7 axes, its "
            f"drives and counts), so for {results['inputs']['robot']['name']} there are no drive torques at a cabinet's "
            "limits and no emulator statistics to show."
        ))  # fmt: skip
    certified = results["simulations"].get("prop1_certified_ideal", {}).get("certificate")
    if certified and certified.get("sigma") is not None:
        vacuous = (results["certificates"].get("prop1_certified", {}).get("rigorous") or {}).get("vacuous")
        blocks.insert(1, Paragraph(
            f"Continuous-time run of the certified set: max ‖z‖ ≤ σ = {format_number(certified['sigma'])}: "
            f"{format_number(certified['max_z_within_sigma'])}; the ultimate bound is {format_number(certified['ultimate_bound'])}"
            + (" (a vacuous bound: it allows errors larger than the workspace, so meeting it shows nothing)." if vacuous else ".")
        ))  # fmt: skip
    if emulated:
        blocks.append(
            Table(
                ("run", "frames received", "replies", "rejected", "watchdog trips"),
                tuple(frame_rows),
                "Emulator statistics.",
            )
        )
        return Section("simulation", "Simulation against the emulated servo cabinet", tuple(blocks))
    return Section("simulation", "Simulation (continuous time)", tuple(blocks))


CAMPAIGN_QUANTITIES = (
    ("rms_position_error_mm", "RMS(p̃) [mm]"),
    ("rms_orientation_error_rad", "RMS(φ̃) [rad]"),
    ("peak_position_error_mm", "peak |p̃| [mm]"),
    ("peak_orientation_error_rad", "peak |φ̃| [rad]"),
    ("peak_torque_share_of_limit", "peak |τ| / drive limit"),
    ("torque_saturation_share", "share of frames at the torque limit"),
)


def _campaigns(results: Mapping[str, Any], folder: Path) -> Section | None:
    """The robustness campaigns: success rate with its interval, quantiles, histograms, the worst run."""
    campaigns = results.get("campaigns")
    if not campaigns:
        return None
    if "note" in campaigns:
        return Section("campaign", "Robustness campaign", (Paragraph(campaigns["note"]),))
    from ..campaign import read_table

    blocks: list[Block] = []
    for label, entry in campaigns.items():
        summary, base = entry["summary"], f"campaigns.{label}.summary"
        where = Path(entry["folder"]) if Path(entry["folder"]).is_absolute() else folder / entry["folder"]
        low, high = summary["success_rate_ci95"]
        blocks.append(Paragraph(
            f"{summary['runs']} runs of {summary['gains']} (case {summary['case']}) on task {summary['task']}, each with its own "
            f"draw from the uncertainty file {summary['uncertainty']} (seed {summary['seed']}): success in "
            f"{summary['successes']} of {summary['runs']} runs, {100 * summary['success_rate']:.1f} % "
            f"(Clopper–Pearson 95 % interval {100 * low:.1f}–{100 * high:.1f} %). A success {summary['success_definition']}.",
            emphasis=True,
        ))  # fmt: skip
        rows = []
        for key, name in CAMPAIGN_QUANTITIES:
            q = f"{base}.quantiles.{key}"
            rows.append((name, _num(results, f"{q}.p05"), _num(results, f"{q}.p50"), _num(results, f"{q}.p95"),
                         _num(results, f"{q}.max")))  # fmt: skip
        blocks.append(Table(("quantity", "5 %", "median", "95 %", "max"), tuple(rows),
                            f"Quantiles over the runs of {label} (completed and failed runs alike, over the time each ran)."))  # fmt: skip
        if summary["failure_reasons"]:
            blocks.append(
                Items(tuple(f"{count} run(s): {reason}" for reason, count in summary["failure_reasons"].items()))
            )
        try:
            table = read_table(where)
        except Exception as exc:  # the report still renders without the table
            blocks.append(Paragraph(f"The campaign's table could not be read from {where}: {exc}"))
        else:
            blocks.append(_figure(
                figures.campaign_histograms(table, f"{label}: {summary['runs']} runs"),
                f"Histograms of RMS(p̃) and peak |p̃| over the runs of {label}; failed runs in red.",
                f"campaign_{label}_histograms",
            ))  # fmt: skip
        worst_rows = tuple(
            (str(w["row"]), w["ended"] + (f"; {w['flags']}" if w["flags"] else ""),
             Num(w["rms_position_error_mm"], f"{base}.worst_runs.{i}.rms_position_error_mm", "mm"),
             Num(w["payload_mass_kg"], f"{base}.worst_runs.{i}.payload_mass_kg", "kg"),
             w["rerun"].replace("DIR", str(where)))
            for i, w in enumerate(summary["worst_runs"])
        )  # fmt: skip
        blocks.append(Table(("row", "how it ended", "RMS(p̃)", "payload", "re-run it"), worst_rows,
                            "The worst runs: failures first, then the largest RMS(p̃); each row re-runs alone."))  # fmt: skip
        trace = where / "worst" / "log.npz"
        if trace.is_file() and summary["worst_runs"]:
            log = load_log(trace)
            worst = summary["worst_runs"][0]
            blocks.append(_figure(
                figures.campaign_worst(log, list(results["inputs"]["robot"]["task_coordinates"]),
                                       f"{label}, worst run (row {worst['row']}): {worst['ended']}"),
                "Position and orientation error of the campaign's worst run.", f"campaign_{label}_worst",
            ))  # fmt: skip
    return Section("campaign", "Robustness campaign", tuple(blocks))


LIMITATIONS = (
    "The certificate is about a model: a rigid arm with the sampled model constants, driven in continuous time by an exact PI and RMRC. The real controller samples at 10 ms and the drives at 400 µs; that is not covered.",
    "Friction, torque saturation and integrator wind-up are not in the proof. The chapter attributes Case A's error peaks to static friction.",
    "The drives' own velocity PI and current loop (velocity mode, Cases B and C) are unknown, so their Proposition 1 cannot be evaluated.",
    "Harmonic-drive compliance, measurement noise and velocity estimation are not modelled.",
    "Nothing in the proof keeps the arm away from kinematic or representation singularities: the certificate holds only while q(t) stays in the domain D_q of the bounds.",
    "The result is semi-global: it holds for initial errors up to r0 only, and its numbers depend on mixing metres, radians and radians per second in one norm.",
    "A failed certificate is not a finding of instability: the bounds are conservative by many orders of magnitude (docs/theory.md §8.3).",
)


def build_report(results: Mapping[str, Any], folder: Path) -> Report:
    """The whole report from a run folder's results.json content."""
    robot = results["inputs"]["robot"]["name"]
    return Report(
        title=f"Stability report: {robot}, task {results['inputs']['task']['name']}",
        subtitle="RMRC + joint-velocity PI, Proposition 1 of Campa et al. (2010), checked against a sampled-data model and simulation",
        sections=(
            _summary(results),
            _model(results),
            _bounds(results),
            _conditions(results),
            _synthesis(results),
            *([frozen] if (frozen := _frozen(results)) is not None else []),
            _simulation(results, folder),
            *([campaign] if (campaign := _campaigns(results, folder)) is not None else []),
            Section("limitations", "Limitations of the certificate", (Items(LIMITATIONS),)),
        ),
    )


def all_numbers(report: Report) -> Sequence[Num]:
    """Every :class:`Num` in the report (for tests)."""
    out = []
    for section in report.sections:
        for block in section.blocks:
            if isinstance(block, Table):
                out += [cell for row in block.rows for cell in row if isinstance(cell, Num)]
    return out
