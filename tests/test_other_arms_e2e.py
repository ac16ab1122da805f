"""`pa10-tune run --robot R` end to end for the UR5, the Panda and the xArm7 (marked e2e: a few minutes each; .ci/run
runs them after the README's command), then a 5 s UDP session of the set it recommends for case B against the
simulation of the same.

What each run must give (issue 18): exit 0; certified case A and case B tracking sets (certified on every arm of the
frozen-configuration certificate, healthy simulated runs), their simulated RMS(p̃) and Pareto fronts in the report; a
campaign of at least 200 runs with its Clopper–Pearson interval; the arm's drives in the report, marked assumed.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from bs4 import BeautifulSoup
from test_other_arms_udp import udp_session_against_simulation

from pa10_tuning.cli import main

ARMS = ("ur5", "panda", "xarm7")


@pytest.fixture(scope="module", params=ARMS)
def arm_run(request, tmp_path_factory) -> tuple[str, Path, int]:
    out = tmp_path_factory.mktemp(f"run_{request.param}") / "run"
    code = main(["run", "--robot", request.param, "--out", str(out)])
    return request.param, out, code


@pytest.mark.e2e
def test_run_gives_certified_case_a_and_b_sets_a_campaign_and_the_report(arm_run):
    name, out, code = arm_run
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert results["inputs"]["robot"]["name"] == name and not results["chapter_gains"]  # the chapter's: the PA10's
    sets = results["sets"]
    for case in ("A", "B"):
        certified = [row for label, row in sets.items() if label.startswith("recommended_") and row["case"] == case
                     and row["verify_certified"] and row["success"]]  # fmt: skip
        assert certified, f"no certified case {case} set on {name}"
        assert all(row["rms_position_error_mm"] > 0 for row in certified)
    assert all(document["pareto"] for document in results["tracking"].values() if document.get("recommended"))
    runs = sum(c["summary"]["runs"] for c in results["campaigns"].values())
    assert runs >= 200
    for campaign in results["campaigns"].values():
        low, high = campaign["summary"]["success_rate_ci95"]
        assert 0.0 <= low <= campaign["summary"]["success_rate"] <= high <= 1.0
    assert results["drives"]["transport"] == "generic" and results["drives"]["assumed"]
    assert results["recommendation"]["load"]  # a set to load
    text = BeautifulSoup((out / "report.html").read_text(), "html.parser").get_text(" ")
    assert "Drives and cabinet (ASSUMED, not measured)" in text
    assert "Clopper" in text and "Case A: a tracking set certified on every arm with a healthy run: met" in text
    assert "Case B: a tracking set certified on every arm with a healthy run: met" in text
    assert "Mitsubishi" not in text  # the PA10's wording stays the PA10's
    loaded = (out / "gains" / "gains.yaml").read_text()
    assert "drives" in loaded and "assumed" in loaded


@pytest.mark.e2e
def test_the_recommended_case_b_set_tracks_over_udp_as_simulated(arm_run, tmp_path):
    name, out, code = arm_run
    assert code == 0
    gains = out / "gains" / "tracking_case_b" / "gains.yaml"
    measured, simulated, summary = udp_session_against_simulation(name, gains, out / "task.yaml", tmp_path / "s")
    assert summary["ended"] == "completed" and summary["success"]
    assert abs(measured - simulated) <= 0.05 * simulated, (name, measured, simulated)
