"""The report command without a run to read, and a robot sidecar without sources.

The tests of the one-command pipeline and its report (a whole run, HTML parsed, PDF read back, headless Chromium)
are in ``test_report_e2e.py``, marked ``e2e`` (and ``browser``): ``.ci/run`` runs them after the README's command.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from pa10_tuning.cli import main


def test_report_from_a_folder_without_results_exits_2(tmp_path, capsys):
    assert main(["report", "--from", str(tmp_path)]) == 2
    assert "expected a folder written by 'pa10-tune run'" in capsys.readouterr().err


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


def test_the_tracking_rounds_where_nothing_passed_are_said_once_with_their_first_and_last_violation():
    from pa10_tuning.report.decision import _tracking_lines

    rounds = [
        {"round": 0, "rms_position_mm": 8.79, "short_on": {"nominal": ["margins"], "x1.2": ["margins"]}},
        {"round": 1, "rms_position_mm": None, "least_violation": 11.5},
        {"round": 2, "rms_position_mm": None, "least_violation": 11.4},
        {"round": 3, "rms_position_mm": None, "least_violation": 2.1},
        {"round": 4, "rms_position_mm": 15.3, "screens_passed": True, "certified": True},
    ]
    document = {"evaluations": 100, "refinement": rounds, "recommended": {"rms_position_mm": 15.3}}
    results = {"tracking": {"A": document}}
    line = _tracking_lines(results, "A", document)[0]
    assert "5 rounds of constraint generation" in line.text
    assert "round 1: best 8.79 mm, short on the nominal, x1.2 arms" in line.text
    assert ("rounds 2–4: nothing passed the grown constraints; each searched again from the least violating "
            "candidate (its violation 11.5 in the first, 2.1 in the last)") in line.text  # fmt: skip
    assert "round 5: best 15.3 mm, passes every screen, certified on every arm." in line.text
    assert line.text.count("nothing passed") == 1
    keys = {n.key for n in line.numbers()}
    assert {"tracking.A.refinement.1.least_violation", "tracking.A.refinement.3.least_violation"} <= keys
    single = _tracking_lines(results | {}, "A", document | {"refinement": rounds[:2]})[0]
    assert ("round 2: nothing passed the grown constraints; searched again from the least violating candidate; the "
            "rounds stopped there.") in single.text  # fmt: skip
