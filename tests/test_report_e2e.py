"""The one-command pipeline and its report (HTML parsed, PDF read back, headless Chromium).

Every test here but the browser one is marked ``e2e`` (deselected by default; ``.ci/run`` runs ``pytest -m e2e``
after the README's command): they share one whole pipeline run (a module fixture), and one runs the pipeline again.

The run of this module certifies its case B tracking set (the Lyapunov program on, few configurations), so the
report, the console lines and ``gains/gains.yaml`` name a set to load; case A finds no candidate there.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from bs4 import BeautifulSoup
from pypdf import PdfReader

from pa10_tuning.cli import main
from pa10_tuning.gains import load_gains
from pa10_tuning.pipeline import PipelineOptions, run_pipeline
from pa10_tuning.recommendation import console_lines
from pa10_tuning.report.blocks import Num
from pa10_tuning.report.document import format_number, lookup

SECTIONS = ("load", "summary", "model", "bounds", "conditions", "synthesis", "frozen", "simulation", "campaign",
            "limitations")  # fmt: skip
#: A short campaign keeps the pipeline tests quick; the default of ``run`` is 200 runs per recommended set.
CAMPAIGN_RUNS = 6
#: Few tracking candidates and frozen configurations, for the same reason (defaults: 60 and 500).
TRACKING_EVALUATIONS = 6


def _options(out: Path, campaign_runs: int) -> PipelineOptions:
    return PipelineOptions(
        out_dir=out, samples=3000, seed=0, workers=1, duration_s=2.0, progress=False, campaign_runs=campaign_runs,
        tracking_evaluations=TRACKING_EVALUATIONS, verify_configurations=8, verify_lyapunov=True,
        tracking_refinement_rounds=1,
    )  # fmt: skip


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    return run_pipeline(_options(tmp_path_factory.mktemp("run") / "pa10", CAMPAIGN_RUNS))


@pytest.fixture(scope="module")
def results(run_folder) -> dict:
    return json.loads((run_folder / "results.json").read_text())


@pytest.mark.e2e
def test_pipeline_writes_every_stage(run_folder, results):
    names = ("bounds.json", "results.json", "report.html", "report.pdf", "gains/proposition1_implementable.yaml",
             "gains/proposition1_implementable.json", "gains/proposition1_implementable.ros2_control.yaml",
             "gains/proposition1_certified_not_implementable.yaml",
             "certificates/paper_case_a_rigorous.json")  # fmt: skip
    for name in names:
        assert (run_folder / name).is_file(), name
    # results.json lists every gain file written, the tracking syntheses' and the set to load's too (issue 19)
    written = sorted(str(p.relative_to(run_folder)) for p in (run_folder / "gains").rglob("*") if p.is_file())
    assert sorted(results["gain_files"]) == written
    assert any(f.startswith("gains/tracking_case_") for f in written)
    assert set(results["certificates"]) >= {"paper_case_a", "paper_case_b", "prop1_implementable"}
    assert set(results["simulations"]) >= {"case_a", "case_b", "prop1_implementable"}
    for summary in results["simulations"].values():
        assert (run_folder / summary["log"]).is_file()
    assert results["simulations"]["case_b"]["ended"] == "completed"
    labels = {"recommended_a", "recommended_a_pi_gravity", "recommended_a_scheduled", "recommended_b"}
    assert set(results["campaigns"]) <= labels and results["campaigns"]
    campaign = next(iter(results["campaigns"].values()))  # the runs are shared by the recommended sets
    assert campaign["summary"]["runs"] == CAMPAIGN_RUNS // len(results["campaigns"])
    assert (run_folder / campaign["folder"] / "runs.parquet").is_file()
    assert (run_folder / campaign["folder"] / "worst" / "log.npz").is_file()


@pytest.mark.e2e
def test_run_tunes_every_inner_loop_and_case_b_with_case_as_margin_front(run_folder, results):
    # issue 17: case A with each architecture, case B, each a synthesis of its own, ranked in the recommendation
    assert set(results["tracking"]) == {"A", "A:pi+gravity", "A:scheduled", "B"}
    for key, document in results["tracking"].items():
        assert document["key"] == key
        assert document["architecture"] == (key.partition(":")[2] or "pi")
    ranks = sorted(e["rank"] for e in results["recommendation"]["sets"].values() if e["role"] == "recommended")
    assert ranks == [1, 2, 3, 4]
    # the margin front: each architecture at 1.5/20, 2/30 (the run's own) and 2.5/40, in that order
    fronts = results["margin_fronts"]
    assert set(fronts) == {"pi", "pi+gravity", "scheduled"}
    for points in fronts.values():
        assert [(p["gain_margin"], p["phase_margin_deg"]) for p in points] == [(1.5, 20.0), (2.0, 30.0), (2.5, 40.0)]
    own = fronts["pi"][1]
    assert own["recommended"] == bool(results["tracking"]["A"].get("recommended"))
    soup = BeautifulSoup((run_folder / "report.html").read_text(encoding="utf-8"), "html.parser")
    frozen = soup.find("section", id="frozen").get_text()
    assert "The margin front of case A" in frozen and "What each dB of margin costs" in frozen
    summary = soup.find("section", id="summary").get_text()
    assert "Case A, pi inner loop: RMS(p̃) ≤ 4.379 mm" in summary
    assert "Case A, scheduled inner loop: RMS(p̃) ≤ 1 mm (aim 0.5 mm)" in summary
    assert "no recommended set with the torque at a drive's limit in more than 1 % of frames" in summary
    # a model-based set's gain files say what ros2_control cannot express
    ros2 = [name for key in ("A:pi+gravity", "A:scheduled") for name in results["tracking"][key].get("gain_files") or []
            if name.endswith(".ros2_control.yaml")]  # fmt: skip
    recommended = [key for key in ("A:pi+gravity", "A:scheduled") if results["tracking"][key].get("recommended")]
    assert len(ros2) == len(recommended)
    for name in ros2:
        assert "inner_loop_model" in (run_folder / name).read_text()


@pytest.mark.e2e
def test_html_has_every_section_and_the_json_numbers(run_folder, results):
    soup = BeautifulSoup((run_folder / "report.html").read_text(encoding="utf-8"), "html.parser")
    for section in SECTIONS:
        assert soup.find("section", id=section) is not None, section
    cells = soup.find_all(attrs={"data-key": True})
    assert len(cells) > 100
    for cell in cells:
        _check_printed_number(cell, results)
    paragraphs = [p.get_text() for p in soup.find_all("p")]
    assert any(results["synthesis"]["statement"] in text for text in paragraphs)  # Proposition 1's synthesis
    summary = soup.find("section", id="summary").get_text()
    for title in ("chapter Case A", "chapter Case B"):  # one row per gain set, the chapter's first
        assert title in summary
    images = soup.find_all("img")
    assert len(images) >= 7 and all(img["src"].startswith("data:image/png;base64,") for img in images)
    assert not soup.find_all("link") and not soup.find_all("script")  # self-contained


def _check_printed_number(cell, results: dict) -> None:
    """A number printed in the HTML is the value at its key in results.json, printed the one way."""
    key = cell["data-key"]
    expected = lookup(results, key)
    value = json.loads(cell["data-value"])
    if isinstance(expected, float) and isinstance(value, float):
        assert math.isclose(value, expected, rel_tol=0, abs_tol=0), key
    else:
        assert value == expected, key
    text = cell.get_text()
    printed = Num(expected, key, kind=cell["data-kind"]).text
    assert text == printed or text.startswith(printed + " ") or text == printed + "°", (key, text, printed)


@pytest.mark.e2e
def test_the_report_opens_with_the_gains_to_load(run_folder, results):
    # Issue 19: the first section names the file to load and how sure to be, from results.json's recommendation.
    recommendation = results["recommendation"]
    load = recommendation["load"]
    assert (
        load is not None
        and load["file"] == "gains/gains.yaml"
        and load["copy_of"] == "gains/tracking_case_b/gains.yaml"
    )
    soup = BeautifulSoup((run_folder / "report.html").read_text(encoding="utf-8"), "html.parser")
    first = soup.find("section")
    assert first["id"] == "load" and first.find("h2").get_text() == "Gains to load"
    lead = first.find("p").get_text()
    assert lead.startswith("Load gains/gains.yaml (a copy of gains/tracking_case_b/gains.yaml): ")
    assert "certified by the frozen-configuration certificate on every arm" in lead
    header = [th.get_text() for th in first.find("thead").find_all("th")]
    assert header[1:] == [entry["title"] for entry in recommendation["sets"].values()]
    # the sets in rank order, by certified tracking: the loaded one first, every case A inner loop after it
    assert header[1] == "recommended case B (tracking), certified"
    for inner in ("pi", "pi+gravity", "scheduled"):
        assert any(title.startswith((f"case A, {inner} (tracking)", f"recommended case A, {inner} (tracking)"))
                   for title in header[2:]), (inner, header)  # fmt: skip
    rows = {tr.find("th").get_text(): tr for tr in first.find("tbody").find_all("tr")}
    for name in (
        "file",
        "K",
        "simulated RMS(p̃)",
        "simulated RMS(φ̃)",
        "nominal arm",
        "masses and inertias x0.8",
        "masses and inertias x1.2",
        "payload arm",
        "configurations per arm",
        "robustness campaign",
        "caveats",
    ):
        assert name in rows, name  # fmt: skip
    assert "gains/tracking_case_b/gains.yaml" in rows["file"].get_text()
    campaign = rows["robustness campaign"].get_text()
    entry = recommendation["sets"]["recommended_b"]
    assert f"{CAMPAIGN_RUNS // 2} of {CAMPAIGN_RUNS // 2} runs" in campaign or "runs succeeded" in campaign
    assert "95 % interval" in campaign and entry["campaign"]["runs"] == CAMPAIGN_RUNS // len(results["campaigns"])
    # the file the report names is the set it describes, and says why it was chosen
    loaded = run_folder / load["file"]
    assert load_gains(loaded).name == "tracking_case_b"
    assert (loaded.read_text(encoding="utf-8").splitlines()[1]
            == "# THE SET TO LOAD, chosen by pa10-tune run: a copy of gains/tracking_case_b/gains.yaml.")  # fmt: skip
    document = json.loads((run_folder / "gains" / "gains.json").read_text())
    assert document["provenance"]["loaded_as"] == load
    assert (
        document["outer_loop"]
        == json.loads((run_folder / "gains/tracking_case_b/gains.json").read_text())["outer_loop"]
    )


#: Decimal numbers a sentence may hold that are not figures of the run: arm names (x0.8) and the chapter's targets.
_NOT_FIGURES = re.compile(r"[x×]\d+\.\d+|4\.379|2\.5 mm|0\.5 s|1\.5 x|aim 0\.5 mm")


@pytest.mark.e2e
@pytest.mark.parametrize("section", ["load", "summary"])
def test_every_figure_of_the_first_sections_is_the_json_s(run_folder, results, section):
    # Issue 19, "one number, one place": every figure printed in the first two sections carries its key in
    # results.json and is that value printed the one way; no decimal number is printed without a key.
    soup = BeautifulSoup((run_folder / "report.html").read_text(encoding="utf-8"), "html.parser")
    part = soup.find("section", id=section)
    keyed = part.find_all(attrs={"data-key": True})
    assert len(keyed) > 20
    for cell in keyed:
        _check_printed_number(cell, results)
    for cell in keyed:
        if cell["data-kind"] != "number" or cell.get("class") == ["quote"]:
            cell.decompose()  # a quoted text from results.json (a caveat) holds its own rounded numbers
        else:
            cell.string = "#"
    for caption in part.find_all("caption"):
        caption.decompose()  # captions describe, they carry no figures of the run
    text = _NOT_FIGURES.sub("", part.get_text(" "))
    stray = re.findall(r"(?<![\w.])\d+\.\d+", text)
    assert not stray, stray


@pytest.mark.e2e
def test_the_console_ends_with_the_file_to_load(run_folder, results):
    lines = console_lines(results["recommendation"], str(run_folder))
    load = results["recommendation"]["load"]
    assert lines[0] == f"Load {run_folder}/gains/gains.yaml (a copy of gains/tracking_case_b/gains.yaml)."
    assert lines[1] == f"  Why: {load['why']}"
    rms = results["recommendation"]["sets"]["recommended_b"]["simulation"]["rms_position_error_mm"]
    assert f"simulated RMS(p̃) {format_number(rms)} mm" in lines[1]  # the figure the report prints
    assert any(line.startswith("  Torque mode (case A, pi inner loop): ") for line in lines[2:]), lines
    assert any(line.startswith("  Torque mode (case A, scheduled inner loop): ") for line in lines[2:]), lines


@pytest.mark.e2e
def test_verify_of_the_file_to_load_gives_the_report_s_figures(run_folder, results, tmp_path, monkeypatch):
    # Issue 19: `verify` of the tracking B file gave other margins than the report, which did not say at how many
    # configurations it computed them. The report's row now gives the count and the command; it gives the same
    # figures for the nominal arm.
    entry = results["recommendation"]["sets"]["recommended_b"]
    assert entry["configurations"]["total"] == entry["arms"][0]["configurations"] == 12
    command = entry["reproduce"].split()
    assert command[:2] == ["pa10-tune", "verify"]
    monkeypatch.chdir(run_folder)
    assert main([*command[1:], "--json", str(tmp_path / "verify.json")]) == 0
    verified = json.loads((tmp_path / "verify.json").read_text())
    nominal = entry["arms"][0]
    assert verified["margins"]["gain_margin_min"] == pytest.approx(nominal["gain_margin_min"], rel=1e-9)
    assert verified["margins"]["phase_margin_deg_min"] == pytest.approx(nominal["phase_margin_deg_min"], rel=1e-9)
    assert verified["margins"]["disk_margin_min"] == pytest.approx(nominal["disk_margin_min"], rel=1e-9)
    assert verified["spectral_radius"]["max"] == pytest.approx(nominal["spectral_radius"], rel=1e-12)
    assert sum(verified["configurations"][k] for k in ("domain", "task")) == 12


@pytest.mark.e2e
def test_no_set_is_called_recommended_without_its_verdict(run_folder):
    html = (run_folder / "report.html").read_text(encoding="utf-8")
    text = BeautifulSoup(html, "html.parser").get_text(" ")
    for match in re.finditer(r"recommended case [AB] \(tracking[^)]*\)[^,;.]{0,3}", text):
        tail = text[match.end() - 3 : match.end() + 20]
        assert "certified" in tail or "nothing" in text[match.start() : match.end() + 20], text[
            match.start() - 40 : match.end() + 40
        ]
    assert "The recommended set, as written to gains.yaml" not in text
    assert "margin_configurations" not in html  # no variable name leaks into the report


@pytest.mark.e2e
def test_perturbed_runs_record_their_arm(run_folder, results):
    nominal = results["inputs"]["robot"]["model_hash"]
    for name in ("recommended_b_perturbed", "case_a_perturbed"):
        summary = json.loads((run_folder / "sim" / name / "summary.json").read_text())
        assert summary["perturbation"]["payload_mass_kg"] == 2.0 and summary["perturbation"]["mass_scale_3"] == 1.2
        robot = summary["inputs"]["robot"]
        assert robot["nominal_model_hash"] == nominal and robot["model_hash"].startswith("sha256:")
        assert robot["model_hash"] != nominal
    sets = results["sets"]
    assert sets["recommended_b"]["perturbed_beyond_certified"].startswith("beyond the certified arms")
    assert sets["paper_case_a"]["perturbed_beyond_certified"] == "beyond any certified arm: the set is not certified"


@pytest.mark.e2e
def test_campaign_runs_beyond_the_certified_arms_are_counted(results):
    beyond = results["campaigns"]["recommended_b"]["beyond_certified"]
    assert beyond["verified"] == {"mass_and_inertia_scale": [0.8, 1.2], "payload_kg": 2.0}
    assert 0 <= beyond["successes"] <= beyond["runs"] <= results["campaigns"]["recommended_b"]["summary"]["runs"]


@pytest.mark.e2e
def test_the_pdf_s_first_page_is_filled(run_folder):
    # Issue 19: the first page held only the summary table, 55 % of it blank. Its text now reaches the bottom
    # quarter of the page (the footer excluded).
    page = PdfReader(run_folder / "report.pdf").pages[0]
    heights: list[float] = []

    def visit(text, cm, tm, font, size):
        if text.strip():
            heights.append(max(tm[5], cm[5]))

    text = page.extract_text(visitor_text=visit)
    body = [y for y in heights if y > 40.0]  # the footer sits at 12 mm from the bottom
    assert min(body) < 0.25 * float(page.mediabox.height)
    assert "Gains to load" in text and "gains/gains.yaml" in text


@pytest.mark.e2e
def test_pdf_has_the_same_content(run_folder, results):
    reader = PdfReader(run_folder / "report.pdf")
    assert len(reader.pages) >= 6
    text = "\n".join(page.extract_text() for page in reader.pages)
    for title in ("Gains to load", "Summary", "Model and provenance", "Model-constant bounds",
                  "The certificate: conditions and margins", "Synthesized gains and their sampled-data margins",
                  "Simulation against the emulated servo cabinet", "Limitations of the certificates"):  # fmt: skip
        assert title in text
    for key in (
        "bounds.constants.k_C.value",
        "bounds.constants.lambda_min_M.value",
        "simulations.case_b.rms_position_error_mm",
    ):
        assert format_number(lookup(results, key)) in text, key
    assert results["inputs"]["robot"]["model_hash"][:20] in text


@pytest.mark.e2e
def test_report_from_saved_results_rerenders_identically(run_folder, capsys):
    before = (run_folder / "report.html").read_bytes()
    assert main(["report", "--from", str(run_folder)]) == 0
    assert "report.pdf" in capsys.readouterr().out
    assert (run_folder / "report.html").read_bytes() == before


@pytest.mark.e2e
def test_the_example_report_can_be_refreshed_from_a_run(run_folder, tmp_path, capsys):
    # reports/example/ is regenerated from a fresh run with this command (the README's picture needs chromium).
    from pa10_tuning.report.example import main as refresh

    copy = tmp_path / "run"
    shutil.copytree(run_folder, copy)
    assert refresh(["--from", str(copy), "--to", str(tmp_path / "example")]) == 0
    for name in ("report.html", "report.pdf", "tracking.png"):
        assert (tmp_path / "example" / name).stat().st_size > 10_000, name
    assert (tmp_path / "example" / "report.html").read_bytes() == (copy / "report.html").read_bytes()
    assert shutil.which("chromium") is None or (tmp_path / "example" / "report_summary.png").stat().st_size > 50_000
    assert refresh(["--from", str(tmp_path / "nothing"), "--to", str(tmp_path / "x")]) == 2
    assert "expected a folder written by 'pa10-tune run'" in capsys.readouterr().err


@pytest.mark.e2e
def test_same_inputs_give_the_same_numbers_and_no_campaign_skips_only_it(tmp_path, results):
    # The second run differs only in its campaign stage, the last one: it is left out (campaign_runs = 0),
    # which keeps the suite short and checks that a run without a campaign mentions none.
    # which keeps the suite short and checks that a run without a campaign says so (issue 19: it used to drop the
    # section without a word).
    again = run_pipeline(_options(tmp_path / "again", 0))
    second = json.loads((again / "results.json").read_text())
    assert "campaigns" not in second and not (again / "campaign").exists()
    soup = BeautifulSoup((again / "report.html").read_text(encoding="utf-8"), "html.parser")
    assert (
        soup.find("section", id="campaign").find("p").get_text().startswith("Skipped: this run was made with --runs 0")
    )
    assert (
        "no campaign: the run was made with --runs 0"
        in second["recommendation"]["sets"]["recommended_b"]["campaign_note"]
    )

    def numbers(document: dict) -> dict:
        document = json.loads(json.dumps(document))
        document.pop("wall_time_s")
        document.pop("campaigns", None)
        document.pop("recommendation")  # it quotes the campaign
        document["inputs"].pop("campaign_runs")
        document["bounds"].pop("wall_time_s")
        for summary in document["simulations"].values():
            summary.pop("log", None)
        for tracking in document.get("tracking", {}).values():
            tracking.pop("wall_time_s")
            tracking["statement"] = tracking["statement"].split(" candidates in ")[0]
        for points in document.get("margin_fronts", {}).values():
            for point in points:
                point.pop("wall_time_s")
                point["statement"] = point["statement"].split(" candidates in ")[0]
        return document

    assert numbers(second) == numbers(results)


@pytest.mark.browser
def test_report_renders_in_headless_chromium(run_folder, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    assert chromium, "Debian's chromium package is required for the browser test (.ci/run installs it)"
    screenshot = tmp_path / "report.png"
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,2000"]  # fmt: skip
    url = (run_folder / "report.html").resolve().as_uri()
    dom = subprocess.run([chromium, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=120, check=True)
    soup = BeautifulSoup(dom.stdout, "html.parser")
    assert all(soup.find("section", id=s) for s in SECTIONS)
    shot = subprocess.run(
        [chromium, *flags, f"--screenshot={screenshot}", url], capture_output=True, text=True, timeout=120
    )
    assert shot.returncode == 0 and screenshot.stat().st_size > 50_000


@pytest.mark.e2e
def test_report_includes_a_campaign_folder_given_to_it(run_folder, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(run_folder, copy)
    extra = tmp_path / "extra_campaign"
    shutil.copytree(next((run_folder / "campaign").iterdir()), extra)
    assert main(["report", "--from", str(copy), "--campaign", str(extra)]) == 0
    html = (copy / "report.html").read_text(encoding="utf-8")
    assert "extra_campaign" in html and str(extra) in html  # its worst runs' re-run commands name its folder
    assert main(["report", "--from", str(copy), "--campaign", str(tmp_path / "nothing")]) == 2


@pytest.mark.e2e
def test_a_report_without_emulated_runs_leaves_out_what_does_not_apply(run_folder, tmp_path, recwarn):
    # Another arm's run: only continuous-time simulations, no chapter sets, no tracking (the cabinet is the PA10's).
    copy = tmp_path / "other"
    shutil.copytree(run_folder, copy)
    document = json.loads((copy / "results.json").read_text())
    document["inputs"]["robot"]["name"] = "other_arm"
    document["simulations"] = {k: v for k, v in document["simulations"].items() if k.endswith("_ideal")}
    for key in ("tracking", "verify", "verify_arms", "sets", "campaigns", "recommendation"):
        document.pop(key, None)  # a results.json without a recommendation gets one built from what it holds
    (copy / "results.json").write_text(json.dumps(document))
    assert main(["report", "--from", str(copy)]) == 0
    soup = BeautifulSoup((copy / "report.html").read_text(encoding="utf-8"), "html.parser")
    load = soup.find("section", id="load")
    assert (
        load.find("p").get_text().startswith("No set is certified with a healthy simulated run, so no gains/gains.yaml")
    )
    assert "Proposition 1 synthesis, implementable, NOT certified" in load.find("thead").get_text()
    simulation = soup.find("section", id="simulation")
    assert simulation.find("h2").get_text() == "Simulation (continuous time)"
    text = simulation.get_text()
    assert "Emulator statistics" not in text and "4096 counts" not in text and "gear ratio" not in text
    assert "no emulator statistics to show" in text  # says why, in one line
    assert not [w for w in recwarn.list if "No artists with labels" in str(w.message)]
