"""`emulate --robot R` and `control --robot R` for the UR5, the Panda and the xArm7: a 5 s velocity-mode session over
UDP on loopback, against the generic cabinet, tracks as the simulator says it does (RMS(p̃) within 5 %).

The UR5 runs in the default suite (5 s of real time); the three arms with the gains ``run`` recommends for them run
in the end-to-end tests (tests/test_other_arms_e2e.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import yaml
from test_other_arms import arm_gains

from pa10_tuning.cli import main
from pa10_tuning.gains import load_gains
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import SimulationOptions, simulate
from pa10_tuning.task import load_task
from pa10_tuning.taskfit import make_task

REPOSITORY = Path(__file__).resolve().parents[1]
SESSION_S = 5.0


def emulator(robot: str, task: Path) -> tuple[subprocess.Popen[str], int]:
    """``pa10-tune emulate --robot R --task T`` in its own process, and its port."""
    process = subprocess.Popen(
        [sys.executable, "-m", "pa10_tuning.cli", "emulate", "--robot", robot, "--task", str(task), "--port", "0",
         "--duration-s", "120", "--watchdog-s", "0.5"],
        cwd=REPOSITORY, env={**os.environ, "PYTHONPATH": str(REPOSITORY)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert process.stdout is not None
    banner = process.stdout.readline()
    assert banner.startswith(f"serving the emulated {load_robot(robot).n_joints}-axis generic cabinet ({robot})"), (
        banner
    )
    while not process.stdout.readline().startswith("  arm at q"):  # the drives' line, then where the arm is
        pass
    return process, int(banner.strip().rsplit(":", 1)[1])


def udp_session_against_simulation(robot: str, gains: Path, task: Path, out: Path) -> tuple[float, float, dict]:
    """A ``control`` session of ``SESSION_S`` over UDP and the simulation of the same: both RMS(p̃) [mm], and the
    session's summary."""
    process, port = emulator(robot, task)
    try:
        code = main(["control", "--robot", robot, "--gains", str(gains), "--task", str(task), "--case", "B",
                     "--port", str(port), "--duration-s", str(SESSION_S), "--out", str(out)])  # fmt: skip
    finally:
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=30)
    assert code == 0 and process.returncode == 0 and stderr == "", stderr
    summary = json.loads((out / "summary.json").read_text())
    simulated = simulate(load_robot(robot), load_gains(gains), load_task(task),
                         SimulationOptions(case="B", duration_s=SESSION_S)).summary  # fmt: skip
    return summary["rms_position_error_mm"], simulated["rms_position_error_mm"], summary


def write_inputs(robot_name: str, folder: Path) -> tuple[Path, Path]:
    """The arm's generated task and a moderate case B set, as files."""
    robot = load_robot(robot_name)
    document, _ = make_task(robot)
    task = folder / "task.yaml"
    task.write_text(yaml.safe_dump(document, sort_keys=False))
    gains = folder / "gains.yaml"
    gains.write_text(yaml.safe_dump(arm_gains(robot, "B").to_dict(), sort_keys=False))
    return gains, task


def test_a_ur5_session_over_udp_tracks_as_the_simulation_says(tmp_path):
    gains, task = write_inputs("ur5", tmp_path)
    measured, simulated, summary = udp_session_against_simulation("ur5", gains, task, tmp_path / "session")
    assert summary["ended"] == "completed" and summary["success"]
    assert abs(measured - simulated) <= 0.05 * simulated, (measured, simulated)
