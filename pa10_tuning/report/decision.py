"""The report's first two sections: the gains to load, and the summary that compares every set.

Both read ``results.json`` only; the decision is its ``recommendation`` section
(:func:`pa10_tuning.recommendation.recommend`), which the console and ``gains/gains.yaml`` read too. Every figure
is a :class:`~.blocks.Num` with its key, in the tables and inside the sentences.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..recommendation import arms_text, title
from ..wording import plural
from .blocks import Block, Cell, Items, Num, Paragraph, Phrase, Section, Table, lookup, num

#: The arms of the frozen-configuration certificate, in the order the pipeline verifies them.
ARM_ROWS = ("nominal arm", "masses and inertias x0.8", "masses and inertias x1.2", "payload arm")


def _values(base: str, values: Sequence[Any] | None, unit: str = "") -> Cell:
    """A vector of gains, each a number with its key."""
    if values is None:
        return "–"
    parts: list[str | Num] = []
    for i, value in enumerate(values):
        parts += [", "] if i else []
        parts.append(Num(value, f"{base}.{i}"))
    return Phrase((*parts, f" {unit}" if unit else ""))


def _arm_cell(base: str, arm: Mapping[str, Any], payload: bool) -> Cell:
    """One arm's verdict with its margins and its spectral radius (and where its payload is, its mass)."""
    lead: list[str | Num] = [arm["arm"].replace(" at the flange", "") + ": "] if payload else []
    verdict = "certified" if arm["certified"] else "NOT certified"
    parts: list[str | Num] = [*lead, f"{verdict}; gain margin ", Num(arm["gain_margin_min"], f"{base}.gain_margin_min"),
                              ", phase margin ", Num(arm["phase_margin_deg_min"], f"{base}.phase_margin_deg_min", "°"),
                              ", disk margin α ", Num(arm["disk_margin_min"], f"{base}.disk_margin_min"),
                              ", max ρ ", Num(arm["spectral_radius"], f"{base}.spectral_radius")]  # fmt: skip
    if arm.get("lyapunov_rho") is not None:
        parts += [", Lyapunov ρ ", Num(arm["lyapunov_rho"], f"{base}.lyapunov_rho")]
    if not arm["certified"] and arm.get("reasons"):
        parts += [" (", Num(arm["reasons"][0], f"{base}.reasons.0"), ")"]
    return Phrase(tuple(parts))


def _arm_row(entry: Mapping[str, Any], base: str, index: int) -> Cell:
    arms = entry.get("arms") or []
    if index == 3 and len(arms) == 3:
        return "none: verified without a payload"
    if index >= len(arms):
        return "not assessed" if entry.get("certificate") == "frozen-configuration" else "–"
    return _arm_cell(f"{base}.arms.{index}", arms[index], payload=index == 3)


def _campaign_cell(entry: Mapping[str, Any], base: str) -> Cell:
    campaign = entry.get("campaign")
    if not campaign:
        return entry.get("campaign_note") or "–"
    at = f"{base}.campaign"
    parts: list[str | Num] = [
        Num(campaign["successes"], f"{at}.successes"), " of ", Num(campaign["runs"], f"{at}.runs"), " runs succeeded, ",
        Num(campaign["success_rate"], f"{at}.success_rate", kind="percent"), " (95 % interval ",
        Num(campaign["success_rate_ci95"][0], f"{at}.success_rate_ci95.0", kind="percent"), " to ",
        Num(campaign["success_rate_ci95"][1], f"{at}.success_rate_ci95.1", kind="percent"), ")",
    ]  # fmt: skip
    beyond = campaign.get("beyond_certified")
    if beyond:
        parts += ["; ", Num(beyond["runs"], f"{at}.beyond_certified.runs"), " of them drew an arm beyond the "
                  "certified ones, of which ", Num(beyond["successes"], f"{at}.beyond_certified.successes"),
                  " succeeded"]  # fmt: skip
    return Phrase(tuple(parts))


def _simulation_cell(entry: Mapping[str, Any], base: str, key: str, unit: str) -> Cell:
    simulation = entry.get("simulation")
    if not simulation:
        return "not simulated"
    at = f"{base}.simulation"
    parts: list[str | Num] = [Num(simulation[key], f"{at}.{key}", unit)]
    if key == "rms_position_error_mm":
        parts += [" over ", Num(simulation["simulated_s"], f"{at}.simulated_s", "s"), ", ",
                  Num(simulation["outcome"], f"{at}.outcome")]  # fmt: skip
    return Phrase(tuple(parts))


def _perturbed_cell(entry: Mapping[str, Any], base: str) -> Cell:
    perturbed = entry.get("perturbed") or {}
    if perturbed.get("rms_position_error_mm") is None:
        return "–"
    outcome = "success" if perturbed.get("success") else "FAILED"
    return Phrase((Num(perturbed["rms_position_error_mm"], f"{base}.perturbed.rms_position_error_mm", "mm"),
                   f", {outcome}; {perturbed['beyond_certified']}"))  # fmt: skip


def _status(entry: Mapping[str, Any], load: Mapping[str, Any] | None) -> str:
    if load is not None and entry["label"] == load["label"]:
        return f"THE SET TO LOAD, as {load['file']}"
    if entry["role"] == "chapter":
        return "the chapter's set, for comparison"
    if entry.get("nothing"):
        return "nothing recommended: no candidate met the constraints"
    if entry["certified"]:
        return "recommended for this architecture, certified"
    return "recommended for this architecture, NOT certified: do not load it as certified"


def _counts_cell(entry: Mapping[str, Any], base: str) -> Cell:
    counts = entry.get("configurations")
    if not counts:
        return "–"
    at = f"{base}.configurations"
    return Phrase((Num(counts["total"], f"{at}.total"), " (", Num(counts["domain"], f"{at}.domain"), " of D_q, ",
                   Num(counts["path"], f"{at}.path"), " on the task's path)"))  # fmt: skip


def _gain_rows(entries: Sequence[tuple[str, Mapping[str, Any]]]) -> list[tuple[Cell, ...]]:
    rows: list[tuple[Cell, ...]] = []

    def inner(base: str, gains: Mapping[str, Any] | None, key: str, unit: str) -> Cell:
        if not gains:
            return "–"
        if gains.get(key) is None:
            return "the drives' own (velocity mode)" if gains.get("location") == "drives" else "–"
        return _values(f"{base}.gains.{key}", gains[key], unit)

    rows.append(("K", *(_values(f"{b}.gains.K_per_s", (e.get("gains") or {}).get("K_per_s"), "1/s")
                        for b, e in entries)))  # fmt: skip

    def scheduled(b: str, gains: Mapping[str, Any] | None, key: str, fixed: str, fixed_unit: str, unit: str) -> Cell:
        if gains and gains.get(key) is not None:  # the scheduled law: gains per unit of the nominal joint inertia
            values = _values(f"{b}.gains.{key}", gains[key], unit)
            return Phrase((*(values.parts if isinstance(values, Phrase) else (values,)), " per unit inertia"))
        return inner(b, gains, fixed, fixed_unit)

    rows.append(("inner loop", *((e.get("inner_loop") or "the drives' PI (velocity mode)") for _, e in entries)))
    rows.append(("K_p", *(scheduled(b, e.get("gains"), "Kp_per_s", "Kp_Nm_s_per_rad", "N m s/rad", "1/s")
                          for b, e in entries)))  # fmt: skip
    rows.append(("K_i", *(scheduled(b, e.get("gains"), "Ki_per_s2", "Ki_Nm_per_rad", "N m/rad", "1/s²")
                          for b, e in entries)))  # fmt: skip
    periods: list[Cell] = []
    for b, e in entries:
        gains = e.get("gains")
        if not gains:
            periods.append("–")
            continue
        at = f"{b}.gains"
        parts: list[str | Num] = ["λ ", Num(gains["null_space_gain"], f"{at}.null_space_gain"), "; RMRC every ",
                                  Num(gains["controller_period_s"], f"{at}.controller_period_s", "s")]  # fmt: skip
        if gains.get("location") == "controller":
            parts += [", PI every ", Num(gains["inner_period_s"], f"{at}.inner_period_s", "s")]
        periods.append(Phrase(tuple(parts)))
    rows.append(("null-space gain, periods", *periods))
    return rows


def load_section(results: Mapping[str, Any]) -> Section:
    """ "Gains to load": the file, the set of each architecture with its evidence, the chapter's for comparison."""
    recommendation = results["recommendation"]
    load = recommendation.get("load")
    base = "recommendation"
    lead = (Phrase((f"Load {load['file']} (a copy of {load['copy_of']}): ", Num(load["why"], f"{base}.load.why")))
            if load is not None else Phrase((Num(recommendation["why_none"], f"{base}.why_none"),)))  # fmt: skip
    blocks: list[Block] = [Paragraph(lead, emphasis=True)]
    entries = [(f"{base}.sets.{label}", entry) for label, entry in recommendation["sets"].items()]
    if not entries:
        return Section("load", "Gains to load", tuple(blocks))
    ranks = [Num(e["rank"], f"{b}.rank") if e.get("rank") else "–" for b, e in entries]
    rows: list[tuple[Cell, ...]] = [
        ("rank by certified tracking", *ranks),
        ("status", *(_status(e, load) for _, e in entries)),
        ("architecture", *(e["architecture"] for _, e in entries)),
        ("file", *(e.get("file") or "none written" for _, e in entries)),
        *_gain_rows(entries),
        ("simulated RMS(p̃)", *(_simulation_cell(e, b, "rms_position_error_mm", "mm") for b, e in entries)),
        ("simulated RMS(φ̃)", *(_simulation_cell(e, b, "rms_orientation_error_rad", "rad") for b, e in entries)),
    ]
    if any(e.get("arms") for _, e in entries):
        rows.append(("frozen-configuration certificate", *(arms_text(e) or "–" for _, e in entries)))
        rows += [(name, *(_arm_row(e, b, i) for b, e in entries)) for i, name in enumerate(ARM_ROWS)]
        rows.append(("configurations per arm", *(_counts_cell(e, b) for b, e in entries)))
    else:
        rows.append(("Proposition 1", *(e.get("verdict") or "–" for _, e in entries)))
    rows += [
        ("robustness campaign", *(_campaign_cell(e, b) for b, e in entries)),
        ("perturbed arm (masses x1.2, 2 kg payload)", *(_perturbed_cell(e, b) for b, e in entries)),
        ("caveats", *(Num(e["caveats"], f"{b}.caveats") for b, e in entries)),
        ("recompute the nominal arm's certificate", *(e.get("reproduce") or "–" for _, e in entries)),
    ]
    blocks.append(Table(
        ("", *(e["title"] for _, e in entries)), tuple(rows),
        "One column per gain set: the recommended set of each architecture, ranked by certified tracking (certified on "
        "every arm with a healthy run first, then the heavier payload, then the lower simulated RMS(p̃)), then the "
        "chapter's sets for comparison. "
        "Simulated: the emulated cabinet on the nominal arm, no friction, over the time given. The arms: the nominal "
        "arm, all masses and inertias x0.8 and x1.2, and the flange payload the set was certified with; margins loop at "
        "a time, the smallest over every breaking point and every sampled configuration of that arm; ρ per RMRC "
        "period. Not certified is not unstable. The campaign's interval is Clopper–Pearson's.",
        row_headers=True,
    ))  # fmt: skip
    return Section("load", "Gains to load", tuple(blocks))


# --- the summary: every set side by side -------------------------------------------------------------------


def run_text(row: Mapping[str, Any], key: str) -> Cell:
    """How a run went (``row`` at ``key`` of results.json), never a plain success (or "completed") when it diverged,
    saturated, cycled or ran beyond a speed limit; its texts quoted with their keys."""
    if row.get("success"):
        return "success"
    if row.get("ended") != "completed":
        return Phrase(("FAILED: ", Num(row.get("ended"), f"{key}.ended")))
    parts: list[str | Num] = ["FAILED (ran to the end): "]
    for i, flag in enumerate(row.get("flags") or []):
        parts += ["; "] if i else []
        parts.append(Num(flag, f"{key}.flags.{i}"))
    return Phrase(tuple(parts))


def verdict_text(results: Mapping[str, Any], key: str) -> Cell:
    """A Proposition 1 verdict (the certificate at ``key`` of results.json) in a few words: certified (vacuous or
    not), or what failed."""
    try:
        certificate = lookup(results, key)
    except (KeyError, IndexError, TypeError):
        certificate = None
    if not certificate:
        return "not assessed"
    if certificate.get("certified"):
        if certificate.get("vacuous"):
            terms = f"{key}.bound_in_task_terms"
            return Phrase(("certified, VACUOUS: allows |p̃| up to ",
                           num(results, f"{terms}.position_error_allowed_m.ultimate", "m"), " against a workspace ",
                           num(results, f"{terms}.workspace_diameter_m", "m"), " across"))  # fmt: skip
        return "certified"
    if certificate.get("covered_by_proposition1") is False:  # the scheduled law: gains varying with q
        return "not covered by Proposition 1 (its inner loop's gains vary with q; not a finding of instability)"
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


def set_title(results: Mapping[str, Any], label: str) -> str:
    """A set's name as printed, with its verdict where it is a recommended one (``recommended ..., NOT certified``)."""
    entry = ((results.get("recommendation") or {}).get("sets") or {}).get(label)
    if entry is not None:
        return str(entry["title"])
    row = (results.get("sets") or {}).get(label) or {}
    return title(label, row.get("verify_certified"))


def _set_rows(results: Mapping[str, Any]) -> list[Block]:
    """The comparison table: one row per gain set (the chapter's A and B, the recommended A and B), and the targets."""
    sets = results.get("sets")
    if not sets:
        return []
    rows = []
    for label, row in sets.items():
        at = f"sets.{label}"
        cycle: Cell = (Phrase(("yes, ", num(results, f"{at}.limit_cycle_frequency_Hz", "Hz"))) if row.get("limit_cycle")
                       else "no")  # fmt: skip
        perturbed: Cell = "–"
        if row.get("perturbed_rms_position_error_mm") is not None:
            flag = row.get("perturbed_beyond_certified")
            perturbed = Phrase((num(results, f"{at}.perturbed_rms_position_error_mm", "mm"),
                                "" if row.get("perturbed_success") else ", FAILED", f" ({flag})" if flag else ""))  # fmt: skip
        rows.append((
            set_title(results, label), row["case"], run_text(row, at),
            num(results, f"{at}.rms_position_error_mm", "mm"), num(results, f"{at}.rms_orientation_error_rad", "rad"),
            num(results, f"{at}.peak_position_error_after_settling_mm", "mm"),
            num(results, f"{at}.torque_saturation_share", kind="percent"), cycle,
            _verify_text(row), num(results, f"{at}.verify_spectral_radius"), num(results, f"{at}.verify_lyapunov_rho"),
            verdict_text(results, f"certificates.{label}.rigorous"),
            num(results, f"{at}.proposition1_gamma_gap"), perturbed,
        ))  # fmt: skip
    blocks: list[Block] = [Table(
        ("gain set", "case", "simulated run", "RMS(p̃)", "RMS(φ̃)", "peak |p̃| after 0.5 s", "frames at a torque limit",
         "limit cycle", "frozen-configuration certificate", "max ρ, nominal arm", "Lyapunov ρ, nominal arm",
         "Proposition 1", "γ gap (required/available)", "RMS(p̃), perturbed arm"),
        tuple(rows),
        "One row per gain set, on the default task. Simulated: the emulated cabinet, no friction. The frozen-configuration "
        "certificate: the loop as implemented, linearised at sampled configurations, on every arm (nominal, masses and "
        "inertias x0.8 and x1.2, a flange payload); its ρ per RMRC period and its Lyapunov ρ over the task path, on the "
        "nominal arm, at the configurations the section on that certificate gives. Perturbed arm (simulated): all masses "
        "and inertias x1.2 and a 2 kg payload at the flange together, beyond every arm a set is certified on.",
    )]  # fmt: skip
    targets = _targets(results)
    if targets:
        blocks.append(Items(tuple(targets)))
    return blocks


def _verify_text(row: Mapping[str, Any]) -> str:
    arms = row.get("verify_arms") or {}
    if row.get("verify_certified") is None or not arms:
        return "not assessed"
    if row["verify_certified"]:
        return f"certified on every arm ({len(arms)})"
    passed = [name for name, certified in arms.items() if certified]
    return f"NOT certified (certified on {len(passed)} of {len(arms)} arms" + (
        f": {', '.join(passed)})" if passed else ")"
    )


#: Issue 17's targets per torque-mode inner loop: RMS(p̃) [mm] to meet and to aim for (docs/theory.md §16).
ARCHITECTURE_TARGETS_MM = {"pi": (4.379, None), "pi+gravity": (1.0, 0.5), "scheduled": (1.0, 0.5)}
#: The payload [kg] every recommended set is to be certified with (the heaviest arm of the certificate).
TARGET_PAYLOAD_KG = 2.0
#: The largest share of frames with the torque at a drive's limit a recommended set may have.
TARGET_SATURATION_SHARE = 0.01
#: The recommended pi set with the HuMAnS placeholder viscous friction: RMS(p̃) [mm] to meet.
TARGET_VISCOUS_MM = 4.0


def _met(ok: bool) -> str:
    return "met" if ok else "NOT met"


#: Any arm's run (issue 18): the runs of the robustness campaign it includes, and its wall time [s].
TARGET_CAMPAIGN_RUNS = 200
TARGET_RUN_TIME_S = 300.0


def _arm_targets(results: Mapping[str, Any]) -> list[Phrase]:
    """The targets of a run on an arm the chapter's sets are not for: certified case A and case B tracking sets, a
    campaign of at least 200 runs with its interval, five minutes."""
    from ..recommendation import verified_envelope

    sets = results["sets"]
    targets: list[Phrase] = []
    for case in ("A", "B"):
        rows = {label: row for label, row in sets.items()
                if label.startswith("recommended_") and row.get("case") == case}  # fmt: skip
        certified = {label: row for label, row in rows.items() if row.get("verify_certified") and row.get("success")}
        parts: list[str | Num] = [f"Case {case}: a tracking set certified on every arm with a healthy run: "
                                  f"{_met(bool(certified))}"]  # fmt: skip
        if certified:
            best = min(certified, key=lambda label: certified[label]["rms_position_error_mm"])
            payload = verified_envelope(results, best)["payload_kg"]
            parts += [f" ({len(certified)} of {len(rows)}; the best, {set_title(results, best)}: ",
                      num(results, f"sets.{best}.rms_position_error_mm", "mm"),
                      f", certified with {payload:g} kg" if payload else ", certified without a payload", ")"]  # fmt: skip
        parts.append(".")
        targets.append(Phrase(tuple(parts)))
    campaigns = results.get("campaigns") or {}
    runs = sum(c["summary"]["runs"] for c in campaigns.values())
    parts = [f"Robustness campaign of at least {TARGET_CAMPAIGN_RUNS} runs: {_met(runs >= TARGET_CAMPAIGN_RUNS)} "
             f"({runs} runs"]  # fmt: skip
    for label, campaign in campaigns.items():
        summary = campaign["summary"]
        low, high = summary["success_rate_ci95"]
        parts.append(f"; {set_title(results, label)}: {summary['successes']} of {summary['runs']} succeeded, 95 % "
                     f"Clopper–Pearson interval {100 * low:.1f}–{100 * high:.1f} %")  # fmt: skip
    parts.append(").")
    targets.append(Phrase(tuple(parts)))
    wall = (results.get("wall_time_s") or {}).get("compute")
    if wall is not None:
        targets.append(Phrase((f"The run in at most {TARGET_RUN_TIME_S / 60:g} minutes: {_met(wall <= TARGET_RUN_TIME_S)} "
                               f"({wall:.0f} s before the report, on this machine).",)))  # fmt: skip
    return targets


def _targets(results: Mapping[str, Any]) -> list[Phrase]:
    """The targets, met or not (each recommended set's tracking, certificate, payload and saturation; the pi set
    with friction; case B against the chapter's), and each tracking synthesis in a few numbers."""
    from ..recommendation import label_of, verified_envelope

    sets = results["sets"]
    pa10 = bool(results.get("chapter_gains"))  # the chapter's targets are the PA10's; any arm has its own
    targets: list[Phrase] = [] if pa10 else _arm_targets(results)
    for key, document in (results.get("tracking") or {}).items():
        if document.get("case", key[:1]) != "A" or not pa10:
            continue
        architecture = document.get("architecture", "pi")
        limit, aim = ARCHITECTURE_TARGETS_MM.get(architecture, (None, None))
        label = label_of(key)
        row = sets.get(label)
        if limit is None:
            continue
        if row is None:
            targets.append(Phrase((f"Case A, {architecture} inner loop: RMS(p̃) ≤ {limit:g} mm"
                                   + (f" (aim {aim:g} mm)" if aim is not None else "")
                                   + ", certified with the 2 kg payload: NOT met (nothing to recommend).",)))  # fmt: skip
            continue
        at = f"sets.{label}"
        rms = row.get("rms_position_error_mm")
        tracks = bool(row.get("success")) and rms is not None and rms <= limit
        payload = verified_envelope(results, label)["payload_kg"]
        certified = bool(row.get("verify_certified")) and payload >= TARGET_PAYLOAD_KG
        parts: list[str | Num] = [
            f"Case A, {architecture} inner loop: RMS(p̃) ≤ {limit:g} mm"
            + (f" (aim {aim:g} mm)" if aim is not None else " (the chapter's measured Case A)")
            + f", a healthy run: {_met(tracks)} (", num(results, f"{at}.rms_position_error_mm", "mm"),
            f"{'' if aim is None or rms is None else ', aim ' + _met(tracks and rms <= aim)}); certified on every arm "
            f"with the {TARGET_PAYLOAD_KG:g} kg payload: {_met(certified)} (",
        ]  # fmt: skip
        if not row.get("verify_certified"):
            parts.append("not certified")
        else:
            parts.append(f"certified with {payload:g} kg" if payload else "certified without a payload")
        parts.append(").")
        targets.append(Phrase(tuple(parts)))
        viscous = row.get("viscous")
        if viscous:
            ok = (bool(viscous.get("success")) and not viscous.get("limit_cycle")
                  and (viscous.get("rms_position_error_mm") or float("inf")) <= TARGET_VISCOUS_MM)  # fmt: skip
            targets.append(Phrase((
                f"Case A, {architecture} inner loop, with the HuMAnS placeholder viscous friction: completes with no "
                f"limit cycle at RMS(p̃) ≤ {TARGET_VISCOUS_MM:g} mm: {_met(ok)} (",
                num(results, f"{at}.viscous.rms_position_error_mm", "mm"),
                ", limit cycle" if viscous.get("limit_cycle") else ", no limit cycle",
                f"{'' if viscous.get('success') else ', ' + '; '.join(viscous.get('flags') or ['failed'])}).",
            )))  # fmt: skip
    b, chapter_b = sets.get("recommended_b"), sets.get("paper_case_b")
    if b and chapter_b:
        tracks = b.get("success") and b["rms_position_error_mm"] <= 1.5 * chapter_b["rms_position_error_mm"]
        certified = bool(b.get("verify_certified"))
        targets.append(Phrase((
            "Case B target, RMS(p̃) ≤ 1.5 x the chapter's Case B (",
            num(results, "sets.paper_case_b.rms_position_error_mm", "mm"), ") with the margins: tracking ",
            f"{'met' if tracks else 'NOT met'} (", num(results, "sets.recommended_b.rms_position_error_mm", "mm"),
            f"), margins and certificate {'met' if certified else 'NOT met (see the frozen-configuration certificate)'}.",
        )))  # fmt: skip
    recommended = {label: row for label, row in sets.items() if label.startswith("recommended_")}
    if recommended:
        certified_all = all(row.get("verify_certified") for row in recommended.values())
        targets.append(Phrase(("Target: every recommended set certified by the frozen-configuration certificate on "
                               f"every arm: {_met(certified_all)}.",)))  # fmt: skip
        saturated = [label for label, row in recommended.items()
                     if (row.get("torque_saturation_share") or 0.0) > TARGET_SATURATION_SHARE]  # fmt: skip
        targets.append(Phrase((
            f"Target: no recommended set with the torque at a drive's limit in more than "
            f"{100 * TARGET_SATURATION_SHARE:g} % of frames: {_met(not saturated)}"
            + (f" ({', '.join(set_title(results, label) for label in saturated)})" if saturated else "") + ".",
        )))  # fmt: skip
    for key, document in (results.get("tracking") or {}).items():
        targets += _tracking_lines(results, key, document)
    return targets


def _tracking_lines(results: Mapping[str, Any], key: str, document: Mapping[str, Any]) -> list[Phrase]:
    at = f"tracking.{key}"
    name = document.get("label") or f"case {key}"
    rounds = document.get("refinement") or []
    lines: list[Phrase] = []
    head: list[str | Num] = [f"Tracking synthesis, {name}: ", num(results, f"{at}.evaluations"),
                             " candidates evaluated" if document["evaluations"] != 1 else " candidate evaluated"]  # fmt: skip
    if rounds:
        head.append(
            f", {plural(len(rounds), 'round')} of constraint generation (the best candidate screened at every "
            "verification configuration of every arm)"
        )
        blind: list[int] = []  # consecutive rounds where nothing passed (their indices), said once

        def say_blind() -> None:
            if not blind:
                return
            first, last = rounds[blind[0]]["round"] + 1, rounds[blind[-1]]["round"] + 1
            if first == last:
                head.append(f"; round {first}: nothing passed the grown constraints; searched again from the least "
                            "violating candidate")  # fmt: skip
            else:
                head.append(f"; rounds {first}–{last}: nothing passed the grown constraints; each searched again from "
                            "the least violating candidate (its violation ")  # fmt: skip
                head.extend([num(results, f"{at}.refinement.{blind[0]}.least_violation"), " in the first, ",
                             num(results, f"{at}.refinement.{blind[-1]}.least_violation"), " in the last)"])  # fmt: skip
            blind.clear()

        for i, entry in enumerate(rounds):
            if entry.get("rms_position_mm") is None:
                blind.append(i)
                continue
            say_blind()
            head.append(f"; round {entry['round'] + 1}: ")
            head += ["best ", num(results, f"{at}.refinement.{i}.rms_position_mm", "mm"), ", "]
            if entry.get("screens_passed"):
                failed = ", ".join(entry.get("lyapunov_failed_on", []))
                head.append("passes every screen, " + ("certified on every arm" if entry.get("certified")
                                                       else f"not certified on {failed}"))  # fmt: skip
            else:
                short_on = list(entry.get("short_on", {}))
                head.append("short on the " + ", ".join(short_on) + (" arm" if len(short_on) == 1 else " arms"))
        say_blind()
        head.append("." if rounds[-1].get("screens_passed") else "; the rounds stopped there.")
    else:
        head.append(".")
    if not document.get("recommended"):
        for i, _ in enumerate(document.get("out_of_reach") or []):  # quoted with their keys: they hold figures
            head += [" ", num(results, f"{at}.out_of_reach.{i}")]
        head.append(" Nothing to recommend.")
    lines.append(Phrase(tuple(head)))
    limiting = document.get("limiting") or {}
    tightest = limiting.get("tightest") or []
    if tightest:
        parts: list[str | Num] = [f"What limits the recommended set ({name}): its tightest loops over the ",
                                  num(results, f"{at}.limiting.tightest.0.configurations"),
                                  " configurations of every arm (required: gain margin ",
                                  num(results, f"{at}.options.gain_margin"), ", phase margin ",
                                  num(results, f"{at}.options.phase_margin_deg", "°"), ")"]  # fmt: skip
        for i, row in enumerate(tightest):
            t = f"{at}.limiting.tightest.{i}"
            parts += [f"; the {row['breaking_point']} breaking point on the {row['arm']} arm: gain margin ",
                      num(results, f"{t}.gain_margin"), f" (joint {row['gain_margin_channel']}), phase margin ",
                      num(results, f"{t}.phase_margin_deg", "°"), f" (joint {row['phase_margin_channel']})"]  # fmt: skip
        parts += [". With every loop faster by a factor ", num(results, f"{at}.limiting.faster_by"), " it "]
        if limiting.get("faster_rms_position_mm") is not None:
            parts += ["would track at RMS(p̃) ", num(results, f"{at}.limiting.faster_rms_position_mm", "mm")]
            parts.append("." if limiting.get("faster_feasible") else f" but fails the constraints "
                         f"({limiting.get('faster_reason')}).")  # fmt: skip
        else:
            parts.append(f"fails the constraints ({limiting.get('faster_reason')}) before it is simulated.")
        lines.append(Phrase(tuple(parts)))
    return lines


def summary_section(results: Mapping[str, Any]) -> Section:
    """Every set side by side (simulated, certified, perturbed), the targets, Proposition 1's verdicts."""
    rows = []
    for name in results["certificates"]:
        sampled = results["sampled_data"].get(name, {})
        rows.append((
            set_title(results, name),
            verdict_text(results, f"certificates.{name}.rigorous"),
            verdict_text(results, f"certificates.{name}.paper"),
            num(results, f"certificates.{name}.rigorous.gamma_gap"),
            Num(sampled.get("ok"), f"sampled_data.{name}.ok") if sampled else "not assessed",
        ))  # fmt: skip
    blocks: list[Block] = [
        *_set_rows(results),
        Table(
            (
                "gain set",
                "Proposition 1, rigorous mode",
                "Proposition 1, paper mode",
                "required / available γ",
                "sampled-data check passes",
            ),
            tuple(rows),
            "Proposition 1's verdicts. 'Not certified' means Proposition 1's sufficient conditions (or, in paper mode, "
            "variant A's own premise) are not met; it is not a finding of instability. 'Vacuous': certified, but the "
            "bound allows errors larger than the workspace, so it says nothing about this arm (docs/theory.md §5.3).",
        ),
    ]
    implementable = (results["synthesis"] or {}).get("recommended")
    if implementable:
        gains = implementable["gains"]
        at = "synthesis.recommended.gains"
        verdict = "certified" if implementable.get("certified") else "NOT certified"
        files = ", ".join(f for f in results.get("gain_files", []) if "proposition1_implementable" in f)
        blocks.append(Table(
            ("Proposition 1's implementable set", "values"),
            (
                ("K", _values(f"{at}.outer_loop.K_per_s", gains["outer_loop"]["K_per_s"], "1/s")),
                ("K_p", _vector(f"{at}.inner_loop.Kp_Nm_s_per_rad", gains["inner_loop"]["Kp_Nm_s_per_rad"],
                                "N m s/rad")),
                ("K_i", _vector(f"{at}.inner_loop.Ki_Nm_per_rad", gains["inner_loop"]["Ki_Nm_per_rad"], "N m/rad")),
                ("controller / PI period", Phrase((num(results, f"{at}.controller.period_s", "s"), " / ",
                                                   num(results, f"{at}.inner_loop.period_s", "s")))),
                ("written to", files or "–"),
            ),
            f"Proposition 1's synthesis, the set that fits the effort and sampled-data limits: {verdict} by Proposition 1. "
            "It is not the set to load (see 'Gains to load'); it is kept for the analysis.",
        ))  # fmt: skip
    return Section("summary", "Summary: every gain set side by side", tuple(blocks))


def _vector(base: str, value: Any, unit: str) -> Cell:
    """A gain that is a vector (one per joint) or one number for every joint."""
    return _values(base, value, unit) if isinstance(value, list) else Phrase((Num(value, base, unit),))
