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
