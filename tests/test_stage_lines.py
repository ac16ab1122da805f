"""The run's stage lines reach a pipe as they happen (not when the program exits), one line per stage, and no
progress bar is drawn into it."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import panda_urdf

REPOSITORY = Path(__file__).resolve().parents[1]


@pytest.mark.e2e
def test_stage_lines_reach_a_pipe_while_the_run_goes_on(tmp_path):
    command = [sys.executable, "-m", "pa10_tuning.cli", "run", "--robot", str(panda_urdf()), "--tip-frame",
               "panda_hand_tcp", "--samples", "2000", "--runs", "0", "--workers", "1",
               "--out", str(tmp_path / "run")]  # fmt: skip
    started = time.perf_counter()
    process = subprocess.Popen(command, cwd=REPOSITORY, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None
    arrivals: list[tuple[float, str, bool]] = []
    for line in process.stdout:
        arrivals.append((time.perf_counter() - started, line.rstrip("\n"), process.poll() is None))
    stderr = process.stderr.read() if process.stderr else ""
    assert process.wait(timeout=600) == 0, stderr
    stages = [(t, line, running) for t, line, running in arrivals if line.startswith("[")]
    assert stages and stages[0][1].startswith("[1/") and "bounds" in stages[0][1]
    # the first stage's line arrived while the program still ran, well before its last line
    assert stages[0][2] and stages[-1][0] - stages[0][0] > 0.5
    done = [line for _, line, _ in stages if ": done in " in line]
    assert len(done) == len(stages) // 2  # each stage: one line when it starts, one when it is done
    everything = "".join(line for _, line, _ in arrivals) + stderr
    assert "\r" not in everything and "it/s" not in everything  # no progress bar outside a terminal
