"""The one-command pipeline and its report (HTML parsed, PDF read back, headless Chromium)."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest
from bs4 import BeautifulSoup
from pypdf import PdfReader

from pa10_tuning.cli import main
from pa10_tuning.pipeline import PipelineOptions, run_pipeline
from pa10_tuning.report.document import format_number, lookup

SECTIONS = ("summary", "model", "bounds", "conditions", "synthesis", "frozen", "simulation", "campaign", "limitations")
#: A short campaign keeps the pipeline tests quick; the default of ``run`` is 200 runs per recommended set.
CAMPAIGN_RUNS = 6
#: Few tracking candidates and frozen configurations, for the same reason (defaults: 60 and 200).
TRACKING_EVALUATIONS = 6


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "pa10"
    options = PipelineOptions(
        out_dir=out, samples=3000, seed=0, workers=1, duration_s=2.0, progress=False, campaign_runs=CAMPAIGN_RUNS,
        tracking_evaluations=TRACKING_EVALUATIONS, verify_configurations=8,
        verify_lyapunov=False, tracking_refinement_rounds=1,
    )  # fmt: skip
    return run_pipeline(options)


@pytest.fixture(scope="module")
def results(run_folder) -> dict:
    return json.loads((run_folder / "results.json").read_text())


def test_pipeline_writes_every_stage(run_folder, results):
    names = ("bounds.json", "results.json", "report.html", "report.pdf", "gains/gains.yaml", "gains/gains.json",
             "gains/gains.ros2_control.yaml", "certificates/paper_case_a_rigorous.json")  # fmt: skip
    for name in names:
        assert (run_folder / name).is_file(), name
    assert set(results["certificates"]) >= {"paper_case_a", "paper_case_b", "prop1_implementable"}
    assert set(results["simulations"]) >= {"case_a", "case_b", "prop1_implementable"}
    for summary in results["simulations"].values():
        assert (run_folder / summary["log"]).is_file()
    assert results["simulations"]["case_b"]["ended"] == "completed"
    assert set(results["campaigns"]) <= {"recommended_a", "recommended_b"} and results["campaigns"]
    campaign = next(iter(results["campaigns"].values()))  # the runs are shared by the recommended sets
    assert campaign["summary"]["runs"] == CAMPAIGN_RUNS // len(results["campaigns"])
    assert (run_folder / campaign["folder"] / "runs.parquet").is_file()
    assert (run_folder / campaign["folder"] / "worst" / "log.npz").is_file()


def test_html_has_every_section_and_the_json_numbers(run_folder, results):
    soup = BeautifulSoup((run_folder / "report.html").read_text(encoding="utf-8"), "html.parser")
    for section in SECTIONS:
        assert soup.find("section", id=section) is not None, section
    cells = soup.find_all(attrs={"data-key": True})
    assert len(cells) > 100
    for cell in cells:
        expected = lookup(results, cell["data-key"])
        value = json.loads(cell["data-value"])
        if isinstance(expected, float) and isinstance(value, float):
            assert math.isclose(value, expected, rel_tol=0, abs_tol=0), cell["data-key"]
        else:
            assert value == expected, cell["data-key"]
        assert cell.get_text().split(" ")[0] == format_number(expected).split(" ")[0], cell["data-key"]
    paragraphs = [p.get_text() for p in soup.find_all("p")]
    assert any(results["synthesis"]["statement"] in text for text in paragraphs)  # Proposition 1's synthesis
    summary = soup.find("section", id="summary").get_text()
    for title in ("chapter Case A", "chapter Case B"):  # one row per gain set, the chapter's first
        assert title in summary
    images = soup.find_all("img")
    assert len(images) >= 7 and all(img["src"].startswith("data:image/png;base64,") for img in images)
    assert not soup.find_all("link") and not soup.find_all("script")  # self-contained


def test_pdf_has_the_same_content(run_folder, results):
    reader = PdfReader(run_folder / "report.pdf")
    assert len(reader.pages) >= 6
    text = "\n".join(page.extract_text() for page in reader.pages)
    for title in ("Summary", "Model and provenance", "Model-constant bounds", "The certificate: conditions and margins",
                  "Synthesized gains and their sampled-data margins", "Simulation against the emulated servo cabinet",
                  "Limitations of the certificate"):  # fmt: skip
        assert title in text
    for key in (
        "bounds.constants.k_C.value",
        "bounds.constants.lambda_min_M.value",
        "simulations.case_b.rms_position_error_mm",
    ):
        assert format_number(lookup(results, key)) in text, key
    assert results["inputs"]["robot"]["model_hash"][:20] in text


def test_report_from_saved_results_rerenders_identically(run_folder, capsys):
    before = (run_folder / "report.html").read_bytes()
    assert main(["report", "--from", str(run_folder)]) == 0
    assert "report.pdf" in capsys.readouterr().out
    assert (run_folder / "report.html").read_bytes() == before


def test_report_from_a_folder_without_results_exits_2(tmp_path, capsys):
    assert main(["report", "--from", str(tmp_path)]) == 2
    assert "expected a folder written by 'pa10-tune run'" in capsys.readouterr().err


def test_same_inputs_give_the_same_numbers_and_no_campaign_skips_only_it(tmp_path, results):
    # The second run differs only in its campaign stage, the last one: it is left out (campaign_runs = 0),
    # which keeps the suite short and checks that a run without a campaign mentions none.
    again = run_pipeline(
        PipelineOptions(
            out_dir=tmp_path / "again", samples=3000, seed=0, workers=1, duration_s=2.0, progress=False,
            campaign_runs=0, tracking_evaluations=TRACKING_EVALUATIONS, verify_configurations=8,
            verify_lyapunov=False, tracking_refinement_rounds=1,
        )
    )  # fmt: skip
    second = json.loads((again / "results.json").read_text())
    assert "campaigns" not in second and not (again / "campaign").exists()
    assert 'id="campaign"' not in (again / "report.html").read_text(encoding="utf-8")

    def numbers(document: dict) -> dict:
        document = json.loads(json.dumps(document))
        document.pop("wall_time_s")
        document.pop("campaigns", None)
        document["bounds"].pop("wall_time_s")
        for summary in document["simulations"].values():
            summary.pop("log", None)
        for tracking in document.get("tracking", {}).values():
            tracking.pop("wall_time_s")
            tracking["statement"] = tracking["statement"].split(" candidates in ")[0]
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


def test_report_includes_a_campaign_folder_given_to_it(run_folder, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(run_folder, copy)
    extra = tmp_path / "extra_campaign"
    shutil.copytree(next((run_folder / "campaign").iterdir()), extra)
    assert main(["report", "--from", str(copy), "--campaign", str(extra)]) == 0
    html = (copy / "report.html").read_text(encoding="utf-8")
    assert "extra_campaign" in html and str(extra) in html  # its worst runs' re-run commands name its folder
    assert main(["report", "--from", str(copy), "--campaign", str(tmp_path / "nothing")]) == 2


def test_a_report_without_emulated_runs_leaves_out_what_does_not_apply(run_folder, tmp_path, recwarn):
    # Another arm's run: only continuous-time simulations, no chapter sets, no tracking (the cabinet is the PA10's).
    copy = tmp_path / "other"
    shutil.copytree(run_folder, copy)
    document = json.loads((copy / "results.json").read_text())
    document["inputs"]["robot"]["name"] = "other_arm"
    document["simulations"] = {k: v for k, v in document["simulations"].items() if k.endswith("_ideal")}
    for key in ("tracking", "verify", "sets", "campaigns"):
        document.pop(key, None)
    (copy / "results.json").write_text(json.dumps(document))
    assert main(["report", "--from", str(copy)]) == 0
    soup = BeautifulSoup((copy / "report.html").read_text(encoding="utf-8"), "html.parser")
    simulation = soup.find("section", id="simulation")
    assert simulation.find("h2").get_text() == "Simulation (continuous time)"
    text = simulation.get_text()
    assert "Emulator statistics" not in text and "4096 counts" not in text and "gear ratio" not in text
    assert "no emulator statistics to show" in text  # says why, in one line
    assert not [w for w in recwarn.list if "No artists with labels" in str(w.message)]


def test_a_sidecar_without_sources_says_so(tmp_path):
    from pa10_tuning.robot import load_robot

    source = Path(__file__).parent / "data" / "planar_2r"
    folder = tmp_path / "planar"
    shutil.copytree(source, folder)
    sidecar = folder / "robot.yaml"
    sidecar.write_text("\n".join(line for line in sidecar.read_text().splitlines() if not line.startswith("sources")))
    assert load_robot(str(folder)).sources == "not stated in the sidecar"
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(folder / "planar_2r.urdf", alone)
    assert load_robot(str(alone / "planar_2r.urdf")).sources == "not stated (no sidecar)"
