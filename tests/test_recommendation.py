"""Which gains to load (issue 19), on small hand-made results: the rule, not a run's numbers.

Each case builds the sections of ``results.json`` that :func:`~pa10_tuning.recommendation.recommend` reads, with
the shapes ``pa10-tune run`` writes (the end-to-end check on a real run is in ``test_report_e2e.py``).
"""

from __future__ import annotations

import copy
from typing import Any

from pa10_tuning.recommendation import LOAD_FILE, console_lines, perturbed_flag, recommend, title

ARMS = ("nominal", "masses and inertias x0.8", "masses and inertias x1.2")


def _arms(certified: bool, payload_kg: float) -> dict[str, Any]:
    names = [*ARMS, *([f"{payload_kg:g} kg payload at the flange"] if payload_kg else [])]
    reasons = [] if certified else ["gain margin 1.8 below 2 at the velocity command breaking point"]
    verdict = {"certified": certified, "reasons": reasons, "spectral_radius": 0.999,
               "gain_margin_min": 2.4 if certified else 1.8, "phase_margin_deg_min": 40.0, "disk_margin_min": 0.2,
               "lyapunov_rho": 0.9995 if certified else None, "configurations": 600}  # fmt: skip
    return {"certified_on_every_arm": certified, "arms": {name: dict(verdict) for name in names}}


def _results(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """A run's results with a tracking set per case: ``certified``, ``payload_kg``, ``rms_mm``, ``success``."""
    results: dict[str, Any] = {
        "inputs": {"task": {"name": "paper_line"}, "campaign_runs": 200},
        "certificates": {"paper_case_a": {}, "paper_case_b": {}},
        "tracking": {}, "verify": {}, "verify_arms": {}, "simulations": {}, "campaigns": {},
        "gain_files": [],
    }  # fmt: skip
    for case, spec in (("A", a), ("B", b)):
        label = f"recommended_{case.lower()}"
        folder = f"gains/tracking_case_{case.lower()}"
        location = "controller" if case == "A" else "drives"
        results["tracking"][case] = {
            "recommended": {"rms_position_mm": spec["rms_mm"]},
            "recommended_gains": {"outer_loop": {"K_per_s": [10.0] * 6},
                                  "inner_loop": {"location": location, "Kp_Nm_s_per_rad": None,
                                                 "Ki_Nm_per_rad": None, "period_s": 0.01},
                                  "controller": {"period_s": 0.01}, "null_space": {"gain": 2.5}},
            "gain_files": [f"{folder}/gains.yaml", f"{folder}/gains.json", f"{folder}/gains.ros2_control.yaml"],
            "out_of_reach": [],
        }  # fmt: skip
        results["verify"][label] = {"configurations": {"domain": 500, "task": 100, "seed": 0}}
        results["verify_arms"][label] = _arms(spec["certified"], spec["payload_kg"])
        ended = "completed" if spec["success"] else "stopped at t = 1.000 s: diverged"
        results["simulations"][label] = {"case": case, "simulated_s": 20.0, "rms_position_error_mm": spec["rms_mm"],
                                         "rms_orientation_error_rad": 0.001, "success": spec["success"],
                                         "ended": ended, "flags": []}  # fmt: skip
        results["simulations"][f"{label}_perturbed"] = {"rms_position_error_mm": 2 * spec["rms_mm"], "success": True,
                                                        "perturbation": {"payload_mass_kg": 2.0}}  # fmt: skip
        results["campaigns"][label] = {"folder": f"campaign/{label}", "summary": {
            "runs": 100, "successes": 97, "success_rate": 0.97, "success_rate_ci95": [0.915, 0.994]}}  # fmt: skip
    return results


CERTIFIED = {"certified": True, "payload_kg": 2.0, "success": True}


def test_the_certified_set_that_tracks_best_is_loaded_not_a_better_uncertified_one():
    results = _results({**CERTIFIED, "rms_mm": 16.2}, {**CERTIFIED, "rms_mm": 0.54})
    recommendation = recommend(results)
    assert recommendation["load"]["label"] == "recommended_b" and recommendation["load"]["file"] == LOAD_FILE
    assert recommendation["load"]["copy_of"] == "gains/tracking_case_b/gains.yaml"
    assert "the best tracking of the certified sets" in recommendation["load"]["why"]
    assert "97 of 100 campaign runs succeeded (95 % interval 91.5–99.4 %)" in recommendation["load"]["why"]
    # an uncertified set that tracks better is not loaded, and is never "recommended" without its verdict
    uncertified = copy.deepcopy(results)
    uncertified["verify_arms"]["recommended_a"] = _arms(False, 2.0)
    uncertified["simulations"]["recommended_a"]["rms_position_error_mm"] = 0.1
    again = recommend(uncertified)
    assert again["load"]["label"] == "recommended_b"
    entry = again["sets"]["recommended_a"]
    assert entry["title"] == "recommended case A, pi (tracking), NOT certified" and not entry["loadable"]
    assert entry["caveats"].startswith("NOT certified (nominal arm: gain margin 1.8 below 2")
    assert "not certified is not unstable" in entry["caveats"]


def test_a_certified_set_whose_run_failed_is_not_loaded():
    results = _results({**CERTIFIED, "rms_mm": 16.2}, {**CERTIFIED, "rms_mm": 0.54, "success": False})
    recommendation = recommend(results)
    assert recommendation["load"]["label"] == "recommended_a"
    assert (
        "its simulated run FAILED: stopped at t = 1.000 s: diverged"
        in recommendation["sets"]["recommended_b"]["caveats"]
    )


def test_with_no_certified_set_nothing_is_loaded_and_the_console_says_why(tmp_path):
    uncertified = {"certified": False, "payload_kg": 2.0, "success": True}
    recommendation = recommend(_results({**uncertified, "rms_mm": 16.2}, {**uncertified, "rms_mm": 0.54}))
    assert recommendation["load"] is None
    assert recommendation["why_none"].startswith(f"No set is certified with a healthy simulated run, so no {LOAD_FILE}")
    lines = console_lines(recommendation, str(tmp_path))
    assert lines[0] == f"No gains to load: {recommendation['why_none']}"
    file = f"{tmp_path}/gains/tracking_case_a/gains.yaml"
    # the sets in rank order: both uncertified, case B tracks better
    assert lines[1].startswith("  Velocity mode (case B): ")
    assert lines[2].startswith(f"  Torque mode (case A, pi inner loop): {file}, recommended case A, pi (tracking), NOT "
                               "certified, simulated RMS(p̃) 16.2 mm over 20 s")  # fmt: skip


def test_a_set_certified_with_a_lighter_payload_is_flagged_where_it_carries_more():
    # The example: Case A certified with 1 kg, shown on the 2 kg perturbed arm and in a campaign up to 2 kg.
    recommendation = recommend(_results({**CERTIFIED, "rms_mm": 16.2, "payload_kg": 1.0}, {**CERTIFIED, "rms_mm": 0.5}))
    entry = recommendation["sets"]["recommended_a"]
    assert entry["payload_kg"] == 1.0 and entry["arms"][3]["arm"] == "1 kg payload at the flange"
    assert entry["perturbed"]["beyond_certified"] == (
        "beyond the certified arms: a 2 kg payload, certified with 1 kg, and masses x1.2 at the same time"
    )
    assert (
        "certified with a 1 kg payload, less than the 2 kg the perturbed run and the campaign carry" in entry["caveats"]
    )
    assert recommendation["sets"]["recommended_b"]["perturbed"]["beyond_certified"] == (
        "beyond the certified arms: masses x1.2 and the payload together (certified on each alone)"
    )
    assert perturbed_flag(False, 2.0) == "beyond any certified arm: the set is not certified"


def test_titles_never_say_recommended_without_the_verdict():
    assert title("recommended_a", True) == "recommended case A, pi (tracking), certified"
    assert title("recommended_b", False) == "recommended case B (tracking), NOT certified"
    assert title("recommended_b", None, found=False) == "case B (tracking): nothing recommended"
    assert title("prop1_implementable", False) == "Proposition 1 synthesis, implementable, NOT certified"
    assert title("paper_case_a", False) == "chapter Case A"


def _with_inner_loop(results: dict[str, Any], key: str, rms_mm: float, certified: bool, payload_kg: float) -> None:
    """Add case A's tracking set of another inner loop (``A:pi+gravity``, ``A:scheduled``) to ``results``."""
    architecture = key.partition(":")[2]
    label = f"recommended_a_{architecture.replace('+', '_')}"
    folder = f"gains/tracking_case_a_{architecture.replace('+', '_')}"
    document = copy.deepcopy(results["tracking"]["A"])
    document.update({"case": "A", "architecture": architecture, "recommended": {"rms_position_mm": rms_mm},
                     "gain_files": [f"{folder}/gains.yaml"]})  # fmt: skip
    document["recommended_gains"]["inner_loop"]["architecture"] = architecture
    results["tracking"][key] = document
    results["verify"][label] = {"configurations": {"domain": 500, "task": 100, "seed": 0}}
    results["verify_arms"][label] = _arms(certified, payload_kg)
    results["simulations"][label] = dict(results["simulations"]["recommended_a"], rms_position_error_mm=rms_mm)
    results["simulations"][f"{label}_perturbed"] = dict(results["simulations"]["recommended_a_perturbed"])
    results["campaigns"][label] = copy.deepcopy(results["campaigns"]["recommended_a"])


def test_every_inner_loop_is_ranked_by_certified_tracking_and_the_heaviest_certified_payload_is_loaded():
    results = _results({**CERTIFIED, "rms_mm": 6.5, "payload_kg": 1.0}, {**CERTIFIED, "rms_mm": 0.54})
    _with_inner_loop(results, "A:pi+gravity", 0.3, certified=True, payload_kg=1.0)  # tracks best, lighter payload
    _with_inner_loop(results, "A:scheduled", 0.49, certified=True, payload_kg=2.0)
    recommendation = recommend(results)
    sets = recommendation["sets"]
    ranked = sorted((e for e in sets.values() if e["role"] == "recommended"), key=lambda e: e["rank"])
    # certified with 2 kg first (by RMS), then with 1 kg (by RMS)
    assert [e["label"] for e in ranked] == ["recommended_a_scheduled", "recommended_b", "recommended_a_pi_gravity",
                                            "recommended_a"]  # fmt: skip
    assert list(sets)[:4] == [e["label"] for e in ranked]  # the columns in rank order
    load = recommendation["load"]
    assert load["label"] == "recommended_a_scheduled"
    assert load["copy_of"] == "gains/tracking_case_a_scheduled/gains.yaml"
    assert "(scheduled inner loop)" in load["why"] and "the heaviest certified payload (2 kg)" in load["why"]
    assert sets["recommended_a_scheduled"]["inner_loop"] == "scheduled"
    assert sets["recommended_a_pi_gravity"]["title"] == "recommended case A, pi+gravity (tracking), certified"
    assert "PI plus the nominal model's gravity" in sets["recommended_a_pi_gravity"]["architecture"]
    assert sets["recommended_b"]["inner_loop"] is None  # velocity mode: the drives' PI, no architecture
    # an uncertified scheduled set drops below every certified one and is not loaded
    results["verify_arms"]["recommended_a_scheduled"] = _arms(False, 2.0)
    again = recommend(results)
    assert again["load"]["label"] == "recommended_b"
    assert again["sets"]["recommended_a_scheduled"]["rank"] == 4


def test_the_load_section_prints_the_scheduled_gains_per_unit_inertia():
    from pa10_tuning.report.decision import load_section

    results = _results({**CERTIFIED, "rms_mm": 6.5, "payload_kg": 1.0}, {**CERTIFIED, "rms_mm": 0.54})
    _with_inner_loop(results, "A:scheduled", 0.49, certified=True, payload_kg=2.0)
    inner = results["tracking"]["A:scheduled"]["recommended_gains"]["inner_loop"]
    inner.update({"Kp_per_s": [18.25] * 4 + [41.5] * 3, "Ki_per_s2": [215.5] * 4 + [489.0] * 3})
    results["recommendation"] = recommend(results)
    section = load_section(results)
    table = next(b for b in section.blocks if hasattr(b, "rows"))
    rows = {row[0]: row for row in table.rows}
    column = 1 + list(results["recommendation"]["sets"]).index("recommended_a_scheduled")
    assert rows["inner loop"][column] == "scheduled"
    assert rows["K_p"][column].text == "18.25, 18.25, 18.25, 18.25, 41.5, 41.5, 41.5 1/s per unit inertia"
    assert rows["K_i"][column].text.endswith("489, 489, 489 1/s² per unit inertia")
