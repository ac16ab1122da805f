"""Closed-loop simulation: integrator, the chapter's cases against the emulated cabinet, the ideal mode."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds
from pa10_tuning.certificate import CertificateOptions, certify
from pa10_tuning.cli import main
from pa10_tuning.errors import InputError
from pa10_tuning.gains import load_gains
from pa10_tuning.pipeline import PLACEHOLDER_VISCOUS_NM_S_PER_RAD
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import RigidBodyPlant, SimulationOptions, simulate
from pa10_tuning.task import load_task

PLANAR = Path(__file__).parent / "data" / "planar_2r"
HUMANS_VISCOUS = (10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 2.0)  # docs/model.md §3.5 placeholders
assert HUMANS_VISCOUS == PLACEHOLDER_VISCOUS_NM_S_PER_RAD  # the values the pipeline's damped Case A uses


def test_symplectic_euler_energy_stays_bounded_on_an_undamped_swing(pa10):
    # Free swing under gravity about the hanging pose (q2 = π), no friction, no torque, 400 µs steps for
    # 10 s: the semi-implicit Euler energy error stays a small fraction of the swing energy, no drift.
    import pinocchio as pin

    plant = RigidBodyPlant(pa10, np.array([0.0, np.pi - 0.5, 0.0, 0.4, 0.0, 0.3, 0.0]), friction=False)
    rest = pin.computePotentialEnergy(pa10.model, plant.data, np.array([0.0, np.pi, 0, 0, 0, 0, 0]))
    energies = []
    braked = np.zeros(7, dtype=bool)
    for k in range(25_000):
        if k % 25 == 0:
            energies.append(plant.energy())
        plant.step(np.zeros(7), 0.0004, braked)
    energies = np.array(energies)
    swing = energies[0] - rest
    assert swing > 5.0  # joules: it really swings
    assert np.max(np.abs(energies - energies[0])) / swing < 1e-2
    first, last = energies[:200], energies[-200:]
    assert abs(np.mean(last) - np.mean(first)) / swing < 5e-3  # no secular drift over 10 s


def test_chapter_case_b_tracks_the_default_task(pa10, line_task):
    # Chapter Table 3, Case B: RMS(p̃) = 1.816, RMS(φ̃) = 0.015 (units not printed; Table 1 was lost, so
    # only the order of magnitude compares). With the emulator's drive PI: a fraction of a millimetre.
    result = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B"))
    s = result.summary
    assert s["ended"] == "completed" and s["simulated_s"] == pytest.approx(20.0)
    assert 0.05 < s["rms_position_error_mm"] < 20.0
    assert 1e-4 < s["rms_orientation_error_rad"] < 0.1
    assert s["frames"]["frames_received"] == s["frames"]["replies_sent"] == 2003  # S, 2001 C, E
    assert s["frames"]["rejected_total"] == 0 and s["frames"]["watchdog_trips"] == 0
    log = result.log
    assert log["x_error"].shape == (2001, 6) and log["q"].shape == (2001, 7) and log["z_norm"].shape == (2001,)


def test_chapter_case_a_diverges_without_friction_and_chatters_with_it(pa10, line_task):
    # The 10 ms torque-mode PI is unstable on the frictionless wrist (the sampled-data check predicts it);
    # the run ends with a summary, not a traceback. With the HuMAnS placeholder viscous friction the same gains
    # reach the end of the task with an RMS error of the chapter's order (Case A: 4.379), but in a limit cycle:
    # the velocity error alternates every frame or two (25-50 Hz against the 50 Hz Nyquist rate of the 10 ms
    # frames), the wrist torques switch between their limits and the wrist speeds sit at the reply's encoding
    # limit, above the 6.28 rad/s joint limit. That is a failed run (issue 11, item 19), not a completed one.
    gains = load_gains("paper_case_a")
    bare = simulate(pa10, gains, line_task, SimulationOptions(case="A"))
    s = bare.summary
    assert bare.diverged and "diverged" in s["ended"] and s["simulated_s"] < 2.0
    assert s["outcome"] == "failed" and s["failed_because"][0] == s["ended"]
    assert s["rms_window_s"] == pytest.approx(s["simulated_s"])  # the window simulated, not the task's 20 s
    assert s["friction"] == {"viscous_Nm_s_per_rad": [0.0] * 7, "coulomb_Nm": [0.0] * 7}  # the coefficients used
    damped = simulate(pa10, gains, line_task, SimulationOptions(case="A", viscous_Nm_s_per_rad=HUMANS_VISCOUS))
    s = damped.summary
    assert s["ended"] == "completed" and s["simulated_s"] == pytest.approx(20.0)
    assert 0.4 < s["rms_position_error_mm"] < 40.0  # the RMS alone looks fine
    assert not s["success"] and s["outcome"] == "failed" and damped.failed
    cycle = s["limit_cycle"]
    assert cycle["detected"] and {5, 6, 7} <= set(cycle["joints"])
    assert cycle["nyquist_Hz"] == pytest.approx(50.0, rel=1e-9)
    for j in (5, 6, 7):
        assert cycle["dominant_frequency_Hz"][j - 1] >= 0.45 * cycle["nyquist_Hz"]
        assert cycle["peak_power_share"][j - 1] > 0.9
    assert s["torque_saturation_share"] > 0.9 and s["speed_at_encoding_limit_share"] > 0.9
    assert s["speed_beyond_limit_share"] > 0.9
    assert max(s["max_abs_torque_Nm"][4:]) == pytest.approx(14.5, rel=1e-6)  # bang-bang at the wrist's limit
    assert np.max(np.abs(damped.log["qdot"][:, 4:])) == pytest.approx(32768 / 5000, rel=1e-12)
    assert any("limit cycle" in flag for flag in s["failed_because"])
    assert any("encoding limit" in flag for flag in s["failed_because"])
    assert s["friction"]["viscous_Nm_s_per_rad"] == list(HUMANS_VISCOUS)


def _square_wave(period_frames: int, amplitude: float, frames: int = 2000) -> np.ndarray:
    phase = (np.arange(frames) // (period_frames // 2)) % 2
    return amplitude * (2.0 * phase - 1.0)


@pytest.mark.parametrize(
    ("signal", "detected"),
    [
        (_square_wave(2, 1.0), True),  # the Nyquist rate: the sign flips every frame
        (_square_wave(4, 1.0), True),  # Nyquist/2: two frames up, two down (the damped Case A run)
        (_square_wave(8, 0.1), True),  # Nyquist/4 (a period of 8 frames; down to Nyquist/5 counts)
        (_square_wave(4, 0.001), False),  # a line, but too small to matter
        (np.random.default_rng(0).normal(0.0, 0.2, 2000), False),  # broadband noise: no spectral line
        (0.5 * np.sin(2 * np.pi * 0.5 * np.arange(2000) * 0.01), False),  # a slow motion of the task's bandwidth
    ],
    ids=["nyquist", "half-nyquist", "quarter-nyquist", "tiny", "noise", "slow"],
)
def test_limit_cycle_detection(signal, detected):
    from pa10_tuning.simulation.summary import limit_cycle

    times = np.arange(signal.size) * 0.01
    velocity_error = np.zeros((signal.size, 7))
    velocity_error[:, 4] = signal
    cycle = limit_cycle(times, velocity_error, 0.01)
    assert cycle["detected"] is detected and cycle["joints"] == ([5] if detected else [])
    assert cycle["nyquist_Hz"] == pytest.approx(50.0, rel=1e-9)


def test_coulomb_friction_makes_a_joint_stick(pa10):
    # A braked-free joint with Coulomb friction larger than the applied torque does not move.
    plant = RigidBodyPlant(pa10, np.zeros(7), coulomb_Nm=np.full(7, 50.0))
    for _ in range(100):
        plant.step(np.array([20.0, 0, 0, 0, 0, 0, 0]), 0.0004, np.zeros(7, dtype=bool))
    assert plant.qdot[0] == 0.0 and plant.q[0] == 0.0


def test_ideal_mode_keeps_certified_gains_within_sigma_and_the_ultimate_bound():
    # The continuous-time closed loop (27) with gains Proposition 1 certifies (2R arm): |z(t)| <= σ for all
    # t, and after the reaching time T of (D7) |z| <= κ η̄' (η̄' = 4 η̄ here, to keep T short).
    robot = load_robot(PLANAR)
    task = load_task(PLANAR / "task.yaml")
    gains = load_gains(PLANAR / "gains_high.yaml")
    bounds = compute_model_bounds(robot, options=SamplingOptions(4000, seed=3, workers=1, progress=False))
    certificate = certify(bounds, task, gains, CertificateOptions(reaching_factor=4.0))
    assert certificate.certified
    duration = min(max(certificate.reaching["reaching_time_s"] + 2.0, 6.0), 40.0)
    options = SimulationOptions(case="ideal", duration_s=duration, initial_offset_rad=(0.01, -0.015))
    result = simulate(robot, gains, task, options, certificate)
    checks = result.summary["certificate"]
    assert result.summary["ended"] == "completed"
    assert checks["max_z_within_sigma"] is True and result.summary["max_z_norm"] > 0
    assert result.log["z_norm"][0] <= task.initial_error_bound  # the offset stays inside the certified ball
    if checks["tail_max_z"] is not None:
        assert checks["tail_within_ultimate_bound"] is True


def test_case_c_is_refused_with_the_reason():
    with pytest.raises(InputError, match=r"Case C .* is not modelled"):
        SimulationOptions(case="C")


def test_cli_simulate_writes_log_and_summary(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", "--gains", "paper_case_b", "--task", "paper_line", "--duration-s", "2", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "Simulation case B: success (completed, 2.00 s simulated)" in printed
    assert "over the 2 s simulated (of the task's 20 s)" in printed  # the real window, not the task's duration
    summary = json.loads((out / "summary.json").read_text())
    assert summary["case"] == "B" and summary["simulated_s"] == pytest.approx(2.0)
    assert summary["rms_window_s"] == pytest.approx(2.0) and summary["outcome"] == "success"
    with np.load(out / "log.npz") as log:
        assert set(log.files) >= {"t", "x_error", "xi", "v_error", "z_norm", "tau", "q", "qdot"}
        assert log["t"].shape == (201,)


def test_cli_simulate_divergence_exits_1_with_a_summary(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--gains", "paper_case_a", "--task", "paper_line", "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "FAILED (stopped at t = " in printed and "diverged" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ended"].startswith("stopped") and summary["outcome"] == "failed"
    assert f"over the {summary['rms_window_s']:.4g} s simulated (of the task's 20 s)" in printed
    assert summary["rms_window_s"] < 1.0


def test_cli_simulate_a_limit_cycle_is_a_failed_run(tmp_path, capsys):
    # The damped Case A of the pipeline (the placeholder viscous friction): it runs to the end, and fails.
    out = tmp_path / "sim"
    viscous = ",".join(f"{v:g}" for v in PLACEHOLDER_VISCOUS_NM_S_PER_RAD)
    arguments = ["--gains", "paper_case_a", "--task", "paper_line", "--case", "A", "--viscous", viscous]
    assert main(["simulate", *arguments, "--duration-s", "5", "--out", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "Simulation case A: FAILED (it ran the whole 5.00 s, but with the flags below)" in printed
    assert "completed" not in printed.splitlines()[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ended"] == "completed" and summary["outcome"] == "failed" and summary["success"] is False
    assert summary["limit_cycle"]["detected"] and summary["friction"]["viscous_Nm_s_per_rad"] == list(
        PLACEHOLDER_VISCOUS_NM_S_PER_RAD
    )


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--case", "C"], "Case C (RMRC in the cabinet's motion-control board) is not modelled"),
        (["--viscous", "1,2"], "--viscous = [1.0, 2.0]: expected 7 comma-separated numbers"),
        (["--duration-s", "-1"], "--duration-s = -1.0: expected a positive duration"),
        (["--case", "A", "--gains", "paper_case_b"], "known PI gains for torque mode"),
    ],
)
def test_cli_simulate_bad_input_exits_2(tmp_path, capsys, arguments, message):
    base = ["simulate", "--task", "paper_line", "--out", str(tmp_path / "sim")]
    if "--gains" not in arguments:
        base += ["--gains", "paper_case_b"]
    assert main([*base, *arguments]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not (tmp_path / "sim").exists()
