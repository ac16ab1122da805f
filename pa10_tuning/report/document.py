"""The report's sections, built from a run folder's ``results.json`` (:func:`build_report`).

The first two, the gains to load and the summary, are in :mod:`.decision`; the document model (sections,
paragraphs, tables, figures, and :class:`~.blocks.Num`, a number with its key) in :mod:`.blocks`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..recommendation import recommend
from ..simulation import load_log
from ..wording import plural
from . import figures
from .blocks import (
    Block,
    Cell,
    Figure,
    Items,
    Num,
    Paragraph,
    Phrase,
    Report,
    Section,
    Table,
    format_number,
    lookup,
    num,
)
from .decision import load_section, run_text, set_title, summary_section

__all__ = ["Report", "all_numbers", "build_report", "format_number", "lookup"]


def _figure(drawn: Any, caption: str, name: str) -> Figure:
    """A drawn matplotlib figure, rendered for the report."""
    return Figure(figures.render(drawn), caption, name)


def _num(results: Mapping[str, Any], key: str, unit: str = "") -> Num:
    return num(results, key, unit)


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
    drives = results.get("drives")  # a run folder written before the drives were the arm's has none
    if drives:
        blocks.append(Paragraph(("Drives and cabinet (ASSUMED, not measured): " if drives["assumed"] else
                                 "Drives and cabinet: ") + drives["description"]))  # fmt: skip
    return Section("model", "Model and provenance", tuple(blocks))


def _torque_caption(results: Mapping[str, Any]) -> str:
    """The torque figure's caption: where this arm's emulated drives saturate."""
    drives = results.get("drives") or {"transport": "arcnet-pa10"}
    if drives["transport"] == "arcnet-pa10":
        return ("Joint torques over the robot file's effort limits. The emulated drives saturate at their own rated torque "
                "(4096 counts, 4.64/2.0/0.29 N m motor-side times the gear ratio 50), which can exceed the robot file's "
                "limits.")  # fmt: skip
    limits = "/".join(f"{v:g}" for v in drives["torque_limit_Nm"])
    return (
        f"Joint torques over the robot file's effort limits. The emulated drives saturate at their torque limits, "
        f"{limits} N m ({drives['provenance']['torque_limit']}), 4096 counts of the generic wire."
    )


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
            cells: list[Cell] = [set_title(results, name), mode]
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
                set_title(results, name), mode,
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
                set_title(results, name), str(record["joint"]),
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
        Paragraph(
            Phrase(
                (
                    "Proposition 1's synthesis (its 'recommended' set is the implementable one, certified or "
                    "not; it is not the set to load): ",
                    Num(synthesis["statement"], "synthesis.statement"),
                )
            )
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
                     else "NOT certified on " + ", ".join(n for n, v in arms.get("arms", {}).items() if not v["certified"]))  # fmt: skip
        rows.append((
            set_title(results, label), c["case"], over_arms, "certified" if c["certified"] else "NOT certified",
            Phrase((_num(results, f"{base}.configurations.domain"), " + ", _num(results, f"{base}.configurations.task"))),
            _num(results, f"{base}.spectral_radius.max"), _num(results, f"{base}.spectral_radius.along_task_max"),
            "found" if c["common_lyapunov"]["found"] else "not found", _num(results, f"{base}.common_lyapunov.rho"),
            _num(results, f"{base}.margins.gain_margin_min"), _num(results, f"{base}.margins.phase_margin_deg_min", "°"),
            _num(results, f"{base}.margins.disk_margin_min"), _num(results, f"{base}.margins.uniform_K_gain_margin"),
            _num(results, f"{base}.margins.uniform_K_gain_margin_along_task"),
            Phrase((f"{c['slowest_mode']['kind']}, ", _num(results, f"{base}.slowest_mode.decay_time_s", "s"))),
            _num(results, f"{base}.predicted_peak_error.position_m", "m"),
        ))  # fmt: skip
    reasons = tuple(
        f"{set_title(results, label)}, {arm} arm: {'; '.join(verdict['reasons'])}"
        for label, c in verified.items()
        for arm, verdict in ((every_arm.get(label) or {}).get("arms") or {"nominal": c}).items()
        if verdict["reasons"]
    )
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
                "uniform gain margin in K, every configuration",
                "uniform gain margin in K, along the task's path",
                "slowest mode",
                "predicted peak |p̃| after 0.5 s",
            ),
            tuple(rows),
            "ρ per RMRC period (10 ms). Margins loop at a time (the disk margin: all joints at once), the smallest over the "
            "breaking points and every sampled configuration of the nominal arm (the configurations column: of D_q + on the "
            "task's path); the 'every arm' column gives the verdict on all of them. The uniform gain margin in K: the factor "
            "on all of K at which a frozen loop loses stability, the smallest over every configuration, and over the task's "
            "path alone (the tracking synthesis's trade-off figure uses the latter).",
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
    if results.get("margin_fronts"):
        blocks += _margin_front(results)
    blocks.append(Paragraph("What it covers and does not: see the limitations at the end, written from the "
                            "certificate's own lists."))  # fmt: skip
    return Section("frozen", "The frozen-configuration certificate", tuple(blocks))


def _margin_front(results: Mapping[str, Any]) -> list[Block]:
    """What each dB of margin costs: case A's tracking synthesis of each inner loop under each margin requirement
    (RMS(p̃), the payload it is certified with), a table and a figure."""
    rows = []
    for architecture, points in results["margin_fronts"].items():
        for i, point in enumerate(points):
            at = f"margin_fronts.{architecture}.{i}"
            if not point.get("recommended"):
                verdict: Cell = "nothing to recommend"
            elif point.get("certified_on_every_arm") and not point.get("payload_kg"):
                verdict = "certified on every arm, without a payload"
            elif point.get("certified_on_every_arm"):
                verdict = Phrase(("certified on every arm with ", num(results, f"{at}.payload_kg", "kg")))
            else:
                verdict = "NOT certified on every arm"
            rms: Cell = num(results, f"{at}.rms_position_mm", "mm") if point.get("recommended") else "—"
            rows.append((architecture, Phrase((num(results, f"{at}.gain_margin"), " / ",
                                               num(results, f"{at}.phase_margin_deg", "°"))), rms, verdict))  # fmt: skip
    caption = ("The margin front of case A: the tracking synthesis of each inner loop once per margin requirement, "
               "the other options the same (the 2 / 30° row is the run's own set). The margins are required at every "
               "breaking point of every sampled configuration of every arm.")  # fmt: skip
    header = ("inner loop", "required gain / phase margin", "simulated RMS(p̃)", "verdict")
    figure = _figure(figures.margin_front(results), "What each dB of margin costs: RMS(p̃) of case A's recommended set "
                     "against the required margins, per inner loop.", "margin_front")  # fmt: skip
    return [Table(header, tuple(rows), caption), figure]


def _simulation(results: Mapping[str, Any], folder: Path) -> Section:
    rows = []
    for name, summary in results["simulations"].items():
        base = f"simulations.{name}"
        window = f"{base}.rms_window_s"
        rows.append((
            figures.run_label(results, name), run_text(summary, base),
            _num(results, f"{base}.rms_position_error_mm", "mm"), _num(results, f"{base}.rms_orientation_error_rad", "rad"),
            _num(results, window, "s") if "rms_window_s" in summary else "–", _num(results, f"{base}.max_z_norm"),
        ))  # fmt: skip
    frame_rows = []
    for name, summary in results["simulations"].items():
        frames = summary.get("frames")
        if frames:
            base = f"simulations.{name}.frames"
            frame_rows.append((
                figures.run_label(results, name), _num(results, f"{base}.frames_received"), _num(results, f"{base}.replies_sent"),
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
            _torque_caption(results),
            "torques",
        ))  # fmt: skip
    else:
        blocks.append(Paragraph(
            "Every run here is in continuous time (case 'ideal'): this run simulated nothing on the emulated cabinet, so "
            "there are no drive torques at a cabinet's limits and no emulator statistics to show."
        ))  # fmt: skip
    certified = results["simulations"].get("prop1_certified_ideal", {}).get("certificate")
    if certified and certified.get("sigma") is not None:
        vacuous = (results["certificates"].get("prop1_certified", {}).get("rigorous") or {}).get("vacuous")
        at = "simulations.prop1_certified_ideal"
        blocks.insert(1, Paragraph(Phrase((
            "Continuous-time run of Proposition 1's certified set: max ‖z‖ = ", _num(results, f"{at}.max_z_norm"),
            " against σ = ", _num(results, f"{at}.certificate.sigma"), " (within: ",
            _num(results, f"{at}.certificate.max_z_within_sigma"), "); the ultimate bound is ",
            _num(results, f"{at}.certificate.ultimate_bound"),
            " (a vacuous bound: it allows errors larger than the workspace, so meeting it shows nothing)." if vacuous else ".",
        ))))  # fmt: skip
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
    ("rms_position_error_mm", "RMS(p̃) [mm]", "number"),
    ("rms_orientation_error_rad", "RMS(φ̃) [rad]", "number"),
    ("peak_position_error_mm", "peak |p̃| [mm]", "number"),
    ("peak_orientation_error_rad", "peak |φ̃| [rad]", "number"),
    ("peak_torque_share_of_limit", "peak |τ| / drive limit", "percent"),
    ("torque_saturation_share", "frames at the torque limit", "percent"),
)


def _beyond(table: Mapping[str, Any] | None, row: int, verified: Mapping[str, Any] | None) -> str:
    """Where the arm of a campaign table's row lies beyond what the set was verified on, in words."""
    if not verified or table is None:
        return "not known"
    low, high = verified["mass_and_inertia_scale"]
    parts = []
    if float(table["payload_mass_kg"][row]) > verified["payload_kg"] + 1e-12:
        parts.append(f"a payload above the {format_number(verified['payload_kg'])} kg certified")
    for kind in ("mass", "inertia"):
        factors = [float(table[c][row]) for c in table if c.startswith(f"{kind}_scale_")]
        if any(not low - 1e-12 <= v <= high + 1e-12 for v in factors):
            parts.append(f"a link's {kind} factor outside x{format_number(low)}..x{format_number(high)}")
    return "BEYOND THE CERTIFIED ARMS: " + "; ".join(parts) if parts else "within the certified factors and payload"


def _campaigns(results: Mapping[str, Any], folder: Path) -> Section | None:
    """The robustness campaigns: success rate with its interval, quantiles, histograms, the worst runs (flagged
    where their arm lies beyond what the set was certified on); a line saying so when the run made none."""
    campaigns = results.get("campaigns")
    if not campaigns:
        runs = (results.get("inputs") or {}).get("campaign_runs")
        if runs == 0:
            return Section("campaign", "Robustness campaign", (Paragraph(
                "Skipped: this run was made with --runs 0, so no set's robustness was sampled (pa10-tune run --runs N "
                "shares N runs among the recommended sets; pa10-tune campaign runs one set).", emphasis=True),))  # fmt: skip
        return None
    if "note" in campaigns:
        return Section("campaign", "Robustness campaign", (Paragraph(campaigns["note"]),))
    from ..campaign import read_table

    blocks: list[Block] = []
    for label, entry in campaigns.items():
        summary, base = entry["summary"], f"campaigns.{label}.summary"
        where = Path(entry["folder"]) if Path(entry["folder"]).is_absolute() else folder / entry["folder"]
        whose = set_title(results, label) if label in (results.get("recommendation") or {}).get("sets", {}) else label
        blocks.append(Paragraph(Phrase((
            f"Campaign of {whose}: ", _num(results, f"{base}.runs"), f" runs of {summary['gains']} (case "
            f"{summary['case']}) on task {summary['task']}, each with its own draw from the uncertainty file "
            f"{summary['uncertainty']} (seed {summary['seed']}): success in ", _num(results, f"{base}.successes"),
            " of ", _num(results, f"{base}.runs"), " runs, ", num(results, f"{base}.success_rate", kind="percent"),
            " (Clopper–Pearson 95 % interval ", num(results, f"{base}.success_rate_ci95.0", kind="percent"), " to ",
            num(results, f"{base}.success_rate_ci95.1", kind="percent"), f"). A success {summary['success_definition']}.",
        )), emphasis=True))  # fmt: skip
        beyond = entry.get("beyond_certified")
        if beyond:
            at = f"campaigns.{label}.beyond_certified"
            blocks.append(Paragraph(Phrase((
                _num(results, f"{at}.runs"), " of these runs drew an arm beyond what the set was certified on (",
                beyond["definition"], "); ", _num(results, f"{at}.successes"), " of them succeeded.",
            ))))  # fmt: skip
        rows: list[tuple[Cell, ...]] = []
        for key, name, kind in CAMPAIGN_QUANTITIES:
            q = f"{base}.quantiles.{key}"
            rows.append((name, *(num(results, f"{q}.{p}", kind=kind)  # type: ignore[arg-type]
                                 for p in ("p05", "p50", "p95", "max"))))  # fmt: skip
        blocks.append(Table(("quantity", "5 %", "median", "95 %", "max"), tuple(rows),
                            f"Quantiles over the runs of {label} (completed and failed runs alike, over the time each ran)."))  # fmt: skip
        if summary["failure_reasons"]:
            blocks.append(Items(tuple(f"{plural(count, 'run')}: {reason}"
                                      for reason, count in summary["failure_reasons"].items())))  # fmt: skip
        table: dict[str, Any] | None = None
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
        verified = (beyond or {}).get("verified")
        worst_rows = tuple(
            (str(w["row"]), w["ended"] + (f"; {w['flags']}" if w["flags"] else ""),
             Num(w["rms_position_error_mm"], f"{base}.worst_runs.{i}.rms_position_error_mm", "mm"),
             Num(w["payload_mass_kg"], f"{base}.worst_runs.{i}.payload_mass_kg", "kg"),
             _beyond(table, int(w["row"]), verified), w["rerun"].replace("DIR", str(where)))
            for i, w in enumerate(summary["worst_runs"])
        )  # fmt: skip
        blocks.append(Table(("row", "how it ended", "RMS(p̃)", "payload", "against the certified arms", "re-run it"),
                            worst_rows,
                            "The worst runs: failures first, then the largest RMS(p̃); each row re-runs alone. The "
                            "certified arms: the nominal arm, masses and inertias x0.8 and x1.2, the payload the set was "
                            "certified with, one at a time."))  # fmt: skip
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


def _limitations(results: Mapping[str, Any]) -> Section:
    """What the certificates assume and do not cover, in their own words (the lists each certificate carries), so
    that this section cannot contradict them."""
    blocks: list[Block] = []
    verified = results.get("verify") or {}
    frozen = next((c for c in verified.values() if c.get("covers")), None)
    if frozen is not None:
        blocks += [
            Paragraph("The frozen-configuration certificate (the one that certifies the gains to load) covers:"),
            Items(tuple(frozen["covers"])),
            Paragraph("It does not cover:"),
            Items(tuple(frozen["does_not_cover"])),
        ]
    proposition1 = next((m["rigorous"] for m in results["certificates"].values() if m.get("rigorous")), None)
    if proposition1 is not None:
        blocks += [
            Paragraph("Proposition 1 (the chapter's certificate, in its rigorous mode) assumes:"),
            Items(tuple(proposition1.get("assumptions", []))),
        ]
        if proposition1.get("cannot_assess"):
            blocks += [Paragraph("Proposition 1 cannot assess:"), Items(tuple(proposition1["cannot_assess"]))]
    blocks.append(Paragraph(
        "Not certified is not unstable: both certificates give sufficient conditions only, and Proposition 1's bounds "
        "are conservative by many orders of magnitude (docs/theory.md §8.3). The model constants are sampled bounds: "
        "estimates, not proofs."
    ))  # fmt: skip
    return Section("limitations", "Limitations of the certificates", tuple(blocks))


def build_report(results: Mapping[str, Any], folder: Path) -> Report:
    """The whole report from a run folder's results.json content (a results.json without a ``recommendation``,
    written before it existed, gets one from :func:`~pa10_tuning.recommendation.recommend`)."""
    if "recommendation" not in results:
        results = {**results, "recommendation": recommend(results)}
    robot = results["inputs"]["robot"]["name"]
    return Report(
        title=f"Stability report: {robot}, task {results['inputs']['task']['name']}",
        subtitle="RMRC + joint-velocity PI, Proposition 1 of Campa et al. (2010), checked against a sampled-data model and simulation",
        sections=(
            load_section(results),
            summary_section(results),
            _model(results),
            _bounds(results),
            _conditions(results),
            _synthesis(results),
            *([frozen] if (frozen := _frozen(results)) is not None else []),
            _simulation(results, folder),
            *([campaign] if (campaign := _campaigns(results, folder)) is not None else []),
            _limitations(results),
        ),
    )


def all_numbers(report: Report) -> Sequence[Num]:
    """Every :class:`Num` in the report, in tables and in sentences (for tests)."""
    out: list[Num] = []

    def collect(item: Any) -> None:
        if isinstance(item, Num):
            out.append(item)
        elif isinstance(item, Phrase):
            out.extend(item.numbers())

    for section in report.sections:
        for block in section.blocks:
            if isinstance(block, Table):
                for row in block.rows:
                    for cell in row:
                        collect(cell)
            elif isinstance(block, Paragraph):
                collect(block.text)
            elif isinstance(block, Items):
                for entry in block.items:
                    collect(entry)
    return out
