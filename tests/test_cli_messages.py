"""What the CLI says to its user (issue 19): its help, its rounding, and the silences it no longer keeps.

Bounds files here are computed with few samples (a few seconds); simulations last a few tenths of a second.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from pa10_tuning.cli import DESCRIPTION, main
from pa10_tuning.wording import format_number, format_percent, plural


def _bounds(folder: Path, robot: str) -> Path:
    path = folder / f"{robot}.json"
    argv = ["bounds", "--robot", robot, "--samples", "300", "--workers", "1", "--refine-starts", "1"]
    argv += ["--out", str(path)]
    assert main(argv) == 0
    return path


@pytest.fixture(scope="module")
def bounds_files(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("bounds")
    return {robot: _bounds(folder, robot) for robot in ("pa10_7ce", "pa10_7ce_humans")}


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_help_opens_with_what_the_program_does(capsys):
    assert main(["--help"]) == 0
    usage, description, *_ = capsys.readouterr().out.split("\n\n")
    assert usage.startswith("usage: pa10-tune") and " ".join(description.split()) == " ".join(DESCRIPTION.split())
    assert "argument parsing" not in description and "dispatch" not in description


def test_simulate_help_offers_only_the_cases_it_runs(capsys):
    assert main(["simulate", "--help"]) == 0
    printed = capsys.readouterr().out
    assert "--case {A,B,ideal}" in printed and "C" not in re.findall(r"--case \{([^}]*)\}", printed)[0]


def test_numbers_are_printed_one_way():
    assert format_number(0.9988562176262391) == "0.9989"
    assert format_number(0.99996) == "0.99996" and format_number(1.00004) == "1.00004"  # never rounded onto 1
    assert format_number(1.0) == "1" and format_number(2.979) == "2.979" and format_number(6.586) == "6.586"
    assert format_percent(0.868421052631579) == "86.8 %" and format_percent(None) == "–"
    assert plural(1, "candidate") == "1 candidate" and plural(4, "round") == "4 rounds"


def test_verify_prints_rounded_numbers(bounds_files, capsys):
    argv = ["verify", "--gains", "paper_case_b", "--task", "paper_line", "--bounds", str(bounds_files["pa10_7ce"]),
            "--configurations", "6", "--task-configurations", "4"]  # fmt: skip
    assert main(argv) in (0, 1)
    printed = capsys.readouterr().out
    assert "margin_configurations" not in printed  # no variable name leaks (issue 19)
    numbers = re.findall(r"(?<![\w.])\d+\.\d+(?:e[+-]?\d+)?", printed)
    assert numbers
    long = [n for n in numbers if len(n.split("e")[0].replace(".", "").lstrip("0")) > 5]
    assert not long, long  # 4 significant digits (5 where a value would round onto 1)


def test_simulate_refuses_a_bounds_file_of_another_model(bounds_files, tmp_path, capsys):
    # Issue 19: `simulate --bounds <pa10_7ce_humans's bounds>` on the default pa10_7ce exited 0 and checked the run
    # against the other model's certificate figures.
    out = tmp_path / "sim"
    argv = ["simulate", "--gains", "paper_case_b", "--task", "paper_line", "--duration-s", "0.2", "--out", str(out),
            "--bounds", str(bounds_files["pa10_7ce_humans"])]  # fmt: skip
    assert main(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"pa10-tune simulate: error: --bounds = '{bounds_files['pa10_7ce_humans']}': expected the")
    assert "bounds of the simulated robot 'pa10_7ce'" in line and "'pa10_7ce_humans'" in line
    assert not out.exists()


def test_simulate_does_not_silently_replace_a_run_of_other_gains(tmp_path, capsys):
    out = tmp_path / "sim"
    base = ["simulate", "--task", "paper_line", "--duration-s", "0.2", "--out", str(out), "--case", "B"]
    assert main([*base, "--gains", "paper_case_b"]) == 0
    first = (out / "summary.json").read_bytes()
    capsys.readouterr()
    # the same gains again: replaced, and said so
    assert main([*base, "--gains", "paper_case_b"]) == 0
    assert f"replaces the earlier run in {out} (the same gain file)" in capsys.readouterr().out
    # other gains: refused before any work, the folder untouched
    other = tmp_path / "other.yaml"
    document = yaml.safe_load(_shipped("paper_case_b").read_text())
    document["name"] = "other_b"
    document["outer_loop"]["K_per_s"] = [20.0, 20.0, 20.0, 8.0, 8.0, 8.0]
    other.write_text(yaml.safe_dump(document))
    assert main([*base, "--gains", str(other)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line.startswith(f"pa10-tune simulate: error: --out = '{out}': expected a folder for runs of 'other_b'")
    assert "it holds a run of gains 'paper_case_b'" in line and "--overwrite to replace it" in line
    assert json.loads((out / "summary.json").read_bytes()) == json.loads(first)
    # --overwrite replaces it and says what it replaced
    assert main([*base, "--gains", str(other), "--overwrite"]) == 0
    assert f"replaces the earlier run in {out} (gains 'paper_case_b'" in capsys.readouterr().out
    assert json.loads((out / "summary.json").read_text())["inputs"]["gains"]["name"] == "other_b"


def _shipped(name: str) -> Path:
    from pa10_tuning.gains import load_gains

    return Path(load_gains(name).source)
