"""Which gains to load: one answer, read by the report, the console and the gain files.

:func:`recommend` reads the results of a run (the ``results.json`` mapping that ``pa10-tune run`` writes) and
returns the ``recommendation`` section of it:

* ``sets``: one entry per gain set of the decision, the recommended set of each architecture first (case A,
  torque mode, with each of its inner loops: the chapter's PI, PI plus gravity, the scheduled PI; case B,
  velocity mode), then the chapter's sets for comparison. Each gives its file, its gains, its
  simulated RMS(p̃) and RMS(φ̃), the frozen-configuration certificate's verdict on every arm with its margins and
  the configurations they were computed at, the campaign's success rate with its 95 % interval, the perturbed
  run, and one line of caveats. A set that is not certified is never "recommended" without "NOT certified".
* ``load``: the set written as ``gains/gains.yaml`` — of the certified sets with a healthy simulated run, the one
  certified with the heaviest payload, and of those the one that tracks best — and why; None when no set is
  certified (then no ``gains.yaml`` is written, and ``why_none`` says so).

Every number here is copied from the section of the results it names (the simulations, the certificates, the
campaigns); the report and the console print them with :func:`~pa10_tuning.wording.format_number`, so the three
agree to the digit. Arms are listed, not keyed by name: an arm's name holds a dot (``x0.8``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .architecture import ARCHITECTURES as ARCHITECTURE_NAMES
from .architecture import DEFAULT_ARCHITECTURE, DESCRIPTIONS
from .wording import format_interval, format_number, plural

SCHEMA = "pa10_tuning.recommendation"
#: The file a user loads first, relative to the run folder.
LOAD_FILE = "gains/gains.yaml"
#: The gain files of the loaded set, each a copy of the chosen set's file of the same kind.
LOAD_FILES = ("gains.yaml", "gains.json", "gains.ros2_control.yaml")
#: What each architecture is.
ARCHITECTURES = {
    "A": "torque mode (case A): the PC runs the RMRC and the joint-velocity PI, the drives apply the torque",
    "B": "velocity mode (case B): the PC runs the RMRC, the drives' own PI closes the joint-velocity loop",
}
#: The chapter's set of each architecture, as labelled in the results.
CHAPTER_SETS = {"A": "paper_case_a", "B": "paper_case_b"}
#: The mass and inertia factors of the perturbed arms every set is verified on (uniform over the links).
CERTIFIED_SCALES = (0.8, 1.2)


def label_of(key: str) -> str:
    """The results' label of the recommended set of a tracking synthesis, by its key (``A`` → ``recommended_a``,
    ``A:pi+gravity`` → ``recommended_a_pi_gravity``, ``A:scheduled`` → ``recommended_a_scheduled``)."""
    case, _, architecture = key.partition(":")
    return f"recommended_{case.lower()}" + (f"_{architecture.replace('+', '_')}" if architecture else "")


def architecture_text(case: str, inner: str = DEFAULT_ARCHITECTURE) -> str:
    """What an architecture is: the mode and, in torque mode, the inner loop's law."""
    if case != "A":
        return ARCHITECTURES[case]
    return f"{ARCHITECTURES['A']}; inner loop {inner}: {DESCRIPTIONS[inner]}"


def title(label: str, certified: bool | None, found: bool = True) -> str:
    """The set's name as printed: a recommended set that is not certified says so beside the word (``found``:
    False when the synthesis recommends nothing)."""
    names = {
        "recommended_a": "recommended case A, pi (tracking)",
        "recommended_b": "recommended case B (tracking)",
        "paper_case_a": "chapter Case A",
        "paper_case_b": "chapter Case B",
        "prop1_implementable": "Proposition 1 synthesis, implementable",
        "prop1_certified": "Proposition 1 synthesis, certified (not implementable)",
    }
    name = names.get(label, label)
    inner = next((a for a in ARCHITECTURE_NAMES if label == label_of(f"A:{a}")), None)  # case A's other loops
    if inner is not None:
        name = f"recommended case A, {inner} (tracking)"
    if not found:
        return name.replace("recommended ", "") + ": nothing recommended"
    if label.startswith("recommended") or label == "prop1_implementable":
        name += ", certified" if certified else ", NOT certified"
    return name


def recommend(results: Mapping[str, Any]) -> dict[str, Any]:
    """The ``recommendation`` section of a run's results (module docstring)."""
    sets: dict[str, dict[str, Any]] = {}
    tracking = results.get("tracking") or {}
    own = [_tracking_entry(results, key) for key in tracking]
    for rank, entry in enumerate(sorted(own, key=_rank), 1):  # columns in rank order, by certified tracking
        entry["rank"] = rank
        sets[entry["label"]] = entry
    if not tracking and "prop1_implementable" in results.get("certificates", {}):
        sets["prop1_implementable"] = _proposition1_entry(results)
    for case, name in CHAPTER_SETS.items():
        if name in results.get("certificates", {}) and (tracking or name in results.get("verify", {})):
            sets[name] = _chapter_entry(results, name, case)
    candidates = [e for e in sets.values() if e["role"] != "chapter" and e["loadable"]]
    chosen = min(candidates, key=_preference) if candidates else None
    load = None if chosen is None else {
        "label": chosen["label"], "case": chosen["case"], "file": LOAD_FILE, "copy_of": chosen["file"],
        "why": _why(chosen, sets),
    }  # fmt: skip
    if chosen is not None:
        chosen["loaded_as"] = LOAD_FILE
    return {
        "schema": SCHEMA,
        "schema_version": 1,
        "load": load,
        "why_none": None if chosen is not None else _why_none(sets),
        "sets": sets,
        "statement": _statement(load, sets),
    }


def _rank(entry: Mapping[str, Any]) -> tuple[int, float, float]:
    """The ranking of the tracking syntheses' sets by certified tracking: loadable (certified on every arm, a
    healthy run) first, then certified, then the rest; within each, the heavier payload, then the lower RMS(p̃)."""
    simulation = entry.get("simulation") or {}
    rms = simulation.get("rms_position_error_mm")
    tier = 0 if entry.get("loadable") else 1 if entry.get("certified") else 2 if entry.get("file") else 3
    return (tier, -float(entry.get("payload_kg") or 0.0), float("inf") if rms is None else float(rms))


def _preference(entry: Mapping[str, Any]) -> tuple[float, float]:
    """The order of the loadable sets: certified with the heavier payload first, then the better tracking."""
    return (-float(entry.get("payload_kg") or 0.0), float(entry["simulation"]["rms_position_error_mm"]))


def _gains(document: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The values of a gain document (schema pa10_tuning.gains) that a controller loads (the scheduled inner loop's
    gains per unit inertia under their own keys)."""
    if not document:
        return None
    inner = document.get("inner_loop") or {}
    return {
        "K_per_s": list(document["outer_loop"]["K_per_s"]),
        "architecture": inner.get("architecture", DEFAULT_ARCHITECTURE),
        "Kp_Nm_s_per_rad": inner.get("Kp_Nm_s_per_rad"),
        "Ki_Nm_per_rad": inner.get("Ki_Nm_per_rad"),
        **({"Kp_per_s": inner.get("Kp_per_s"), "Ki_per_s2": inner.get("Ki_per_s2")} if "Kp_per_s" in inner else {}),
        "location": inner.get("location"),
        "null_space_gain": (document.get("null_space") or {}).get("gain"),
        "controller_period_s": (document.get("controller") or {}).get("period_s"),
        "inner_period_s": inner.get("period_s"),
    }


def _simulation(results: Mapping[str, Any], run: str) -> dict[str, Any] | None:
    summary = (results.get("simulations") or {}).get(run)
    if not summary:
        return None
    return {
        "run": f"sim/{run}",
        "case": summary.get("case"),
        "simulated_s": summary.get("simulated_s"),
        "rms_position_error_mm": summary.get("rms_position_error_mm"),
        "rms_orientation_error_rad": summary.get("rms_orientation_error_rad"),
        "success": bool(summary.get("success")),
        "outcome": _outcome(summary),
    }


def _outcome(summary: Mapping[str, Any]) -> str:
    """How a run went, never a plain success when it diverged, saturated, cycled or ran beyond a speed limit."""
    if summary.get("success"):
        return "success"
    if summary.get("ended") != "completed":
        return f"FAILED: {summary.get('ended')}"
    return "FAILED (ran to the end): " + "; ".join(summary.get("flags") or [])


def _arms(results: Mapping[str, Any], label: str) -> tuple[list[dict[str, Any]], bool | None]:
    """The frozen-configuration verdict of every arm (nominal first) and whether it holds on all of them."""
    every = (results.get("verify_arms") or {}).get(label) or {}
    arms = []
    for name, verdict in (every.get("arms") or {}).items():
        arms.append({
            "arm": name, "certified": verdict.get("certified"), "spectral_radius": verdict.get("spectral_radius"),
            "gain_margin_min": verdict.get("gain_margin_min"),
            "phase_margin_deg_min": verdict.get("phase_margin_deg_min"),
            "disk_margin_min": verdict.get("disk_margin_min"), "lyapunov_rho": verdict.get("lyapunov_rho"),
            "configurations": verdict.get("configurations"), "reasons": list(verdict.get("reasons") or []),
        })  # fmt: skip
    return arms, (every.get("certified_on_every_arm") if every else None)


def _configurations(results: Mapping[str, Any], label: str) -> dict[str, int] | None:
    """The configurations of the frozen-configuration certificate on each arm: D_q's, the path's, in all."""
    counts = ((results.get("verify") or {}).get(label) or {}).get("configurations")
    if not counts:
        return None
    domain, path = int(counts.get("domain", 0)), int(counts.get("task", 0))
    return {"domain": domain, "path": path, "total": domain + path, "seed": counts.get("seed")}


def _campaign(results: Mapping[str, Any], label: str) -> tuple[dict[str, Any] | None, str | None]:
    """The campaign of a set, or why there is none."""
    campaigns = results.get("campaigns")
    if not campaigns:
        return None, "no campaign: the run was made with --runs 0"
    if "note" in campaigns:
        return None, str(campaigns["note"])
    entry = campaigns.get(label)
    if not entry:
        return None, "no campaign of this set"
    summary = entry["summary"]
    low, high = summary["success_rate_ci95"]
    return {
        "folder": entry.get("folder"), "runs": summary["runs"], "successes": summary["successes"],
        "success_rate": summary["success_rate"], "success_rate_ci95": [low, high],
        "beyond_certified": entry.get("beyond_certified"),
    }, None  # fmt: skip


def payload_of(arms: Sequence[Mapping[str, Any]]) -> float:
    """The payload [kg] of the payload arm among the arms verified (0 when none carries one)."""
    for arm in arms:
        name = str(arm["arm"])
        if name.endswith("kg payload at the flange"):
            return float(name.split(" kg")[0])
    return 0.0


def verified_envelope(results: Mapping[str, Any], label: str) -> dict[str, Any]:
    """What a set was verified on: the uniform mass and inertia factors and the payload [kg] of its arms."""
    arms, _ = _arms(results, label)
    return {"mass_scale": list(CERTIFIED_SCALES), "payload_kg": payload_of(arms)}


def perturbed_flag(certified: bool | None, payload_kg: float, perturbed_payload_kg: float = 2.0) -> str:
    """Why the summary's perturbed arm (masses and inertias x1.2 with a payload) lies beyond what the set was
    verified on; every set's does: the verified arms take the factor and the payload one at a time."""
    if not certified:
        return "beyond any certified arm: the set is not certified"
    if perturbed_payload_kg > payload_kg:
        return (f"beyond the certified arms: a {format_number(perturbed_payload_kg)} kg payload, certified with "
                f"{format_number(payload_kg)} kg, and masses x1.2 at the same time")  # fmt: skip
    return "beyond the certified arms: masses x1.2 and the payload together (certified on each alone)"


def _perturbed(results: Mapping[str, Any], run: str, certified: bool | None, payload_kg: float) -> dict[str, Any]:
    summary = (results.get("simulations") or {}).get(f"{run}_perturbed") or {}
    perturbation = summary.get("perturbation") or {}
    return {
        "run": f"sim/{run}_perturbed" if summary else None,
        "arm": summary.get("arm"),
        "rms_position_error_mm": summary.get("rms_position_error_mm"),
        "success": summary.get("success"),
        "beyond_certified": perturbed_flag(certified, payload_kg, float(perturbation.get("payload_mass_kg", 2.0)))
        if summary
        else None,
    }


def _tracking_entry(results: Mapping[str, Any], key: str) -> dict[str, Any]:
    label = label_of(key)
    document = results["tracking"][key]
    case = document.get("case", key.partition(":")[0])
    inner = document.get("architecture", DEFAULT_ARCHITECTURE)
    arms, certified = _arms(results, label)
    simulation = _simulation(results, label)
    campaign, campaign_note = _campaign(results, label)
    files = document.get("gain_files") or []
    payload = payload_of(arms)
    verdict = bool(certified) if document.get("recommended") else None
    entry: dict[str, Any] = {
        "label": label, "role": "recommended", "case": case, "architecture": architecture_text(case, inner),
        "inner_loop": inner if case == "A" else None, "key": key,
        "certificate": "frozen-configuration", "certified": verdict,
        "file": files[0] if files else None, "files": list(files),
        "gains": _gains(document.get("recommended_gains")), "simulation": simulation,
        "arms": arms, "configurations": _configurations(results, label), "payload_kg": payload,
        "campaign": campaign, "campaign_note": campaign_note,
        "perturbed": _perturbed(results, label, certified, payload),
        "drives_transport": (results.get("drives") or {}).get("transport", "arcnet-pa10"),
    }  # fmt: skip
    if not document.get("recommended"):
        entry["nothing"] = " ".join(document.get("out_of_reach") or []) or document.get("statement")
    entry["title"] = title(label, verdict, found=bool(document.get("recommended")))
    entry["loadable"] = bool(entry["certified"] and simulation and simulation["success"] and entry["file"])
    entry["caveats"] = _caveats(entry)
    entry["reproduce"] = _reproduce(results, entry)
    return entry


def _chapter_entry(results: Mapping[str, Any], name: str, case: str) -> dict[str, Any]:
    arms, certified = _arms(results, name)
    run = "case_a" if case == "A" else "case_b"
    payload = payload_of(arms)
    entry = {
        "label": name, "role": "chapter", "case": case, "architecture": architecture_text(case),
        "inner_loop": DEFAULT_ARCHITECTURE if case == "A" else None,
        "certificate": "frozen-configuration", "certified": certified, "file": name, "files": [name],
        "gains": _gains((results.get("chapter_gains") or {}).get(name)), "simulation": _simulation(results, run),
        "arms": arms, "configurations": _configurations(results, name), "payload_kg": payload,
        "campaign": None, "campaign_note": "no campaign of the chapter's sets",
        "perturbed": _perturbed(results, run, certified, payload), "loadable": False,
        "drives_transport": (results.get("drives") or {}).get("transport", "arcnet-pa10"),
    }  # fmt: skip
    entry["title"] = title(name, certified)
    entry["caveats"] = _caveats(entry)
    entry["reproduce"] = _reproduce(results, entry)
    return entry


def _proposition1_entry(results: Mapping[str, Any]) -> dict[str, Any]:
    """Another arm's run: Proposition 1's implementable set, the only one a controller could load."""
    certificate = results["certificates"]["prop1_implementable"].get("rigorous") or {}
    synthesis = (results.get("synthesis") or {}).get("recommended") or {}
    runs = results.get("simulations") or {}
    run = "prop1_implementable" if "prop1_implementable" in runs else "prop1_implementable_ideal"
    certified = bool(certificate.get("certified")) and not certificate.get("vacuous")
    files = [f for f in results.get("gain_files", []) if "proposition1_implementable" in f]
    simulation = _simulation(results, run)
    campaign, campaign_note = _campaign(results, "prop1_implementable")
    entry = {
        "label": "prop1_implementable", "role": "proposition1", "case": "A", "architecture": ARCHITECTURES["A"],
        "certificate": "Proposition 1", "certified": certified, "vacuous": bool(certificate.get("vacuous")),
        "verdict": certificate.get("verdict"), "file": files[0] if files else None, "files": files,
        "gains": _gains(synthesis.get("gains")), "simulation": simulation, "arms": [], "configurations": None,
        "payload_kg": 0.0, "campaign": campaign, "campaign_note": campaign_note,
        "perturbed": dict.fromkeys(("run", "arm", "rms_position_error_mm", "success", "beyond_certified")),
    }  # fmt: skip
    entry["title"] = title("prop1_implementable", certified)
    entry["loadable"] = bool(certified and simulation and simulation["success"] and entry["file"])
    entry["caveats"] = _caveats(entry)
    entry["reproduce"] = None
    return entry


def arms_text(entry: Mapping[str, Any]) -> str:
    """The verdict over the arms in a few words: ``certified on every arm (4)`` or where it fails."""
    arms = entry.get("arms") or []
    if not arms:
        return "not assessed" if entry.get("certificate") == "frozen-configuration" else ""
    failing = [a["arm"] for a in arms if not a["certified"]]
    if not failing:
        return f"certified on every arm ({len(arms)})"
    return f"NOT certified on {len(failing)} of {len(arms)} arms ({', '.join(failing)})"


def _caveats(entry: Mapping[str, Any]) -> str:
    """One line: what the verdict leans on, and what the other figures do not show."""
    parts: list[str] = []
    counts = entry.get("configurations")
    if entry["role"] == "proposition1":
        parts.append(
            "Proposition 1 certifies the continuous-time loop only, without sampling, friction or saturation"
            if entry["certified"] else "NOT certified by Proposition 1 (not a finding of instability)"
        )  # fmt: skip
        if entry.get("vacuous"):
            parts.append("its bound is vacuous: it allows errors larger than the workspace")
    elif entry.get("nothing"):
        parts.append("no candidate met the constraints")
    elif entry["certified"] is None:
        parts.append("not assessed by the frozen-configuration certificate")
    elif not entry["certified"]:
        failing = next((a for a in entry["arms"] if not a["certified"]), None)
        reason = failing["reasons"][0] if failing and failing["reasons"] else "see the certificate"
        stable = all((a.get("spectral_radius") or 0.0) < 1.0 for a in entry["arms"])
        note = "; not certified is not unstable: every sampled frozen loop is stable" if stable else ""
        parts.append(f"NOT certified ({failing['arm'] if failing else 'nominal'} arm: {reason}){note}")
    else:
        per_arm = f" ({counts['total']} per arm)" if counts else ""
        parts.append(f"certified at sampled configurations only{per_arm}, linearised at each")
    if entry["role"] != "proposition1" and entry.get("certified") and entry["payload_kg"] < 2.0:
        payload = ("certified without a payload" if entry["payload_kg"] == 0
                   else f"certified with a {format_number(entry['payload_kg'])} kg payload")  # fmt: skip
        parts.append(f"{payload}, less than the 2 kg the perturbed run and the campaign carry")
    simulation = entry.get("simulation")
    if simulation and not simulation["success"]:
        parts.append(f"its simulated run {simulation['outcome']}")
    if entry.get("case") == "B" and entry["role"] != "proposition1":
        if entry.get("drives_transport", "arcnet-pa10") == "arcnet-pa10":
            parts.append("the drives' PI gains are the emulator's assumption, not Mitsubishi's data")
        else:
            parts.append("the drives' PI gains are assumed (derived from the model by the rule of docs/drives.md), "
                         "not the vendor's")  # fmt: skip
    campaign = entry.get("campaign")
    if campaign and campaign["successes"] < campaign["runs"]:
        failed = campaign["runs"] - campaign["successes"]
        parts.append(f"{failed} of {plural(campaign['runs'], 'campaign run')} failed")
    beyond = (campaign or {}).get("beyond_certified") or {}
    if beyond.get("runs"):
        parts.append(f"{beyond['runs']} of the campaign's runs drew an arm beyond the certified ones")
    return "; ".join(parts) + "."


def _reproduce(results: Mapping[str, Any], entry: Mapping[str, Any]) -> str | None:
    """The command that recomputes the nominal arm's certificate of the set (the other arms have no option)."""
    counts = entry.get("configurations")
    if not counts or not entry.get("file"):
        return None
    task = (results.get("inputs") or {}).get("task", {}).get("name", "TASK")
    return (f"pa10-tune verify --gains {entry['file']} --task {task} --bounds bounds.json --case {entry['case']} "
            f"--configurations {counts['domain']} --task-configurations {counts['path']} "
            f"--seed {counts['seed'] or 0}")  # fmt: skip


def _tracking_figure(entry: Mapping[str, Any]) -> str:
    simulation = entry.get("simulation") or {}
    return (f"simulated RMS(p̃) {format_number(simulation.get('rms_position_error_mm'))} mm over "
            f"{format_number(simulation.get('simulated_s'))} s")  # fmt: skip


def _why(chosen: Mapping[str, Any], sets: Mapping[str, Mapping[str, Any]]) -> str:
    """One sentence: why this set is the one to load."""
    counts = chosen.get("configurations")
    if chosen["role"] == "proposition1":
        reason = "certified by Proposition 1 (continuous time) and implementable"
    else:
        arms = chosen["arms"]
        where = f" at {counts['total']} sampled configurations each" if counts else ""
        reason = (f"certified by the frozen-configuration certificate on every arm ({len(arms)}: "
                  f"{', '.join(a['arm'] for a in arms)}){where}")  # fmt: skip
    others = [e for e in sets.values() if e["role"] != "chapter" and e["loadable"] and e is not chosen]
    heavier = [e for e in others if (e.get("payload_kg") or 0.0) < (chosen.get("payload_kg") or 0.0)]
    best = ""
    if others:
        best = (
            f" the heaviest certified payload ({format_number(chosen.get('payload_kg'))} kg) and the best tracking"
            " of the sets certified with it,"
            if heavier
            else " the best tracking of the certified sets,"
        )
    campaign = chosen.get("campaign")
    campaign_text = ""
    if campaign:
        low, high = campaign["success_rate_ci95"]
        campaign_text = (f"; {campaign['successes']} of {plural(campaign['runs'], 'campaign run')} succeeded "
                         f"(95 % interval {format_interval(low, high)})")  # fmt: skip
    inner = f" ({chosen['inner_loop']} inner loop)" if chosen.get("inner_loop") else ""
    which = (f"the case {chosen['case']}{inner} tracking set" if chosen["role"] == "recommended"
             else "Proposition 1's implementable set")  # fmt: skip
    return f"{which}, for {_mode(chosen)}: {reason};{best} {_tracking_figure(chosen)}{campaign_text}."


def _mode(entry: Mapping[str, Any]) -> str:
    """The architecture in a few words: ``velocity mode (case B)``."""
    mode = str(entry["architecture"]).split(":")[0]
    inner = entry.get("inner_loop")
    return mode if not inner else mode.replace("(case A)", f"(case A, {inner} inner loop)")


def _why_none(sets: Mapping[str, Mapping[str, Any]]) -> str:
    own = [e for e in sets.values() if e["role"] != "chapter"]
    if not own:
        return "No gain set was synthesized: nothing to load."
    reasons = "; ".join(f"{e['title']}: {e['caveats'].rstrip('.')}" for e in own)
    return f"No set is certified with a healthy simulated run, so no {LOAD_FILE} is written ({reasons})."


def _statement(load: Mapping[str, Any] | None, sets: Mapping[str, Mapping[str, Any]]) -> str:
    if load is None:
        return _why_none(sets)
    return f"Load {load['file']} (a copy of {load['copy_of']}): {load['why']}"


def console_lines(recommendation: Mapping[str, Any], folder: str) -> list[str]:
    """What the console says last: the file to load and one sentence on why, then the other architecture's set."""
    load = recommendation.get("load")
    lines = []
    if load is None:
        lines.append(f"No gains to load: {recommendation['why_none']}")
    else:
        lines.append(f"Load {folder}/{load['file']} (a copy of {load['copy_of']}).")
        lines.append(f"  Why: {load['why']}")
    for entry in recommendation["sets"].values():
        if entry["role"] == "chapter" or (load is not None and entry["label"] == load["label"]):
            continue
        mode = _mode(entry)
        mode = mode[:1].upper() + mode[1:]
        if entry.get("file"):
            lines.append(f"  {mode}: {folder}/{entry['file']}, {entry['title']}, {_tracking_figure(entry)}; "
                         f"{entry['caveats']}")  # fmt: skip
        else:
            lines.append(f"  {mode}: nothing to load ({entry['caveats'].rstrip('.')}).")
    return lines
