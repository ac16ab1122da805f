"""The compiled twin against the Python engines: the wire's counts frame by frame, the logs, the summary and the
way a run ends; its kinematics against Pinocchio; its frame schedule against the cabinet's clock; the fallback.

The twin replaces the Python frames (session, controller, codec, cabinet) and runs the same generated tick as the
fast engine, so two comparisons say where a difference would come from:

* against the **fast** engine (the same ticks, the Python frames), every count on the wire is identical over the
  whole run, in every case: this checks the twin's frame logic alone;
* against the **reference** (Pinocchio's ABA at every tick), Case B runs are identical over the 20 s task. In
  Case A the torque command amplifies the state by K_p, and after several hundred frames a tick's round-off
  (the generated ABA against Pinocchio's, about 1e-16 per tick) flips one count; after that the two loops are
  two equally valid quantisation-noise realisations. Case A is identical up to that count, which the fast engine
  flips at the very same frame (tests/test_fast_engine.py checks those ticks against the reference at every
  frame of the run).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_logs_close, assert_same_wire, same_frames

from pa10_tuning import cli
from pa10_tuning.campaign import CampaignInputs, CampaignSpec, run_perturbation, simulation_options
from pa10_tuning.cli import main
from pa10_tuning.emulator import Cabinet, InertiaPlant
from pa10_tuning.gains import load_gains
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot
from pa10_tuning.simulation import SimulationOptions, engines, simulate
from pa10_tuning.simulation.casadi_kinematics import kinematics_function
from pa10_tuning.simulation.schedule import frame_schedule, random_streams
from pa10_tuning.uncertainty import load_uncertainty

DATA = Path(__file__).parent / "data"
SYNTHESIZED_A = DATA / "gains_case_a_synthesized.yaml"
VISCOUS = (10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 2.0)  # the HuMAnS placeholders, docs/model.md §3.5
COULOMB = (3.0, 3.0, 1.4, 1.4, 0.35, 0.35, 0.35)  # the top of the default uncertainty file's range


def run(robot, gains, task, options, engine):
    result = simulate(robot, gains, task, dataclasses.replace(options, engine=engine), record_wire=True)
    assert result.summary["engine"] == engine, "this machine has a C compiler: every engine must build here"
    return result


def assert_same_logs(a, b, rows=None, rtol=1e-9) -> None:
    assert_logs_close(a, b, rows, rtol)
    np.testing.assert_array_equal(a["q"][:rows], b["q"][:rows])  # decoded from identical counts: equal


def assert_same_summary(a, b, rtol=1e-9, path="summary") -> None:
    """Equal summaries, numbers to ``rtol``, except which engine ran."""
    if isinstance(b, dict):
        assert set(a) == set(b), path
        for key in b:
            if key != "engine":
                assert_same_summary(a[key], b[key], rtol, f"{path}.{key}")
    elif isinstance(b, list | tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_summary(x, y, rtol, f"{path}[{i}]")
    elif isinstance(b, float) and not isinstance(b, bool):
        assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=rtol, abs=1e-300), path
    else:
        assert a == b, path


@pytest.mark.parametrize("name", ["pa10_7ce", "panda"])
def test_generated_kinematics_match_pinocchio(name, request):
    robot = load_robot(name) if name != "panda" else request.getfixturevalue("panda")
    arm = ArmModel(robot)
    function = kinematics_function(robot.model, robot.tip_frame_id, tuple(robot.task_rows))
    rng = np.random.default_rng(5)
    checked = 0
    while checked < 200:
        q = rng.uniform(robot.lower_limit_rad, robot.upper_limit_rad)
        pose, jacobian = arm.pose_and_jacobian(q)
        if abs(math.cos(pose[robot.task_coordinates.index("beta")])) < 0.5:
            continue  # T⁻¹ grows as 1/cos β: outside the bounds' |cos β| >= 0.5 it amplifies round-off
        got_pose, got_jacobian = (np.asarray(value) for value in function(q))
        assert np.max(np.abs(got_pose.ravel() - pose)) < 1e-12
        assert np.max(np.abs(got_jacobian - jacobian)) < 1e-12 * max(1.0, float(np.max(np.abs(jacobian))))
        checked += 1


@pytest.mark.slow
@pytest.mark.parametrize(("viscous", "coulomb"), [(None, None), (VISCOUS, COULOMB)], ids=["frictionless", "friction"])
def test_case_b_gives_the_reference_counts_at_every_frame_of_the_20_s_task(pa10, line_task, viscous, coulomb):
    options = SimulationOptions(case="B", viscous_Nm_s_per_rad=viscous, coulomb_Nm=coulomb)
    gains = load_gains("paper_case_b")
    twin, reference = (run(pa10, gains, line_task, options, engine) for engine in ("compiled", "reference"))
    assert twin.wire["frame"].size == 2001 and twin.summary["ended"] == "completed"
    assert_same_wire(twin.wire, reference.wire)
    assert_same_logs(twin.log, reference.log)
    assert_same_summary(twin.summary, reference.summary)


@pytest.mark.slow
def test_a_campaign_perturbed_arm_with_every_disturbance_gives_the_reference_counts(pa10, line_task):
    inputs = CampaignInputs(
        pa10, load_gains("paper_case_b"), line_task, load_uncertainty("pa10_default"), CampaignSpec(runs=4)
    )
    drawn = run_perturbation(inputs, 3)  # payload, masses, friction, jitter, noise, offsets of the shipped file
    perturbation = dataclasses.replace(drawn, lost_frame_probability=0.01, angle_quantum_rad=2e-5)  # and these
    robot, options = perturbation.apply(pa10), simulation_options(inputs.spec, perturbation)
    assert options.period_jitter_s > 0 and options.velocity_noise_rad_s > 0 and options.coulomb_Nm is not None
    twin, reference = (run(robot, inputs.gains, line_task, options, engine) for engine in ("compiled", "reference"))
    assert twin.summary["frames"]["lost"] > 5 and twin.summary["ended"] == "completed"
    assert_same_wire(twin.wire, reference.wire)
    assert_same_logs(twin.log, reference.log)
    assert_same_summary(twin.summary, reference.summary)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("gains", "viscous", "coulomb"),
    [(SYNTHESIZED_A, None, None), (SYNTHESIZED_A, VISCOUS, COULOMB), ("paper_case_a", VISCOUS, None)],
    ids=["synthesized", "synthesized-friction", "chapter-limit-cycle"],
)
def test_case_a_gives_the_fast_engines_counts_and_the_references_until_a_tick_flips_one(
    pa10, line_task, gains, viscous, coulomb
):
    options = SimulationOptions(case="A", viscous_Nm_s_per_rad=viscous, coulomb_Nm=coulomb)
    gain_set = load_gains(gains)
    twin, fast, reference = (run(pa10, gain_set, line_task, options, e) for e in ("compiled", "fast", "reference"))
    assert twin.summary["ended"] == "completed" and twin.wire["frame"].size == 2001
    assert_same_wire(twin.wire, fast.wire)  # the same ticks: every count of the 20 s
    assert_same_logs(twin.log, fast.log)
    flip = same_frames(twin.wire, reference.wire)
    assert flip > 200  # 2 s at least before round-off flips a count
    assert flip == same_frames(fast.wire, reference.wire)  # where the fast engine's (the same ticks') flips it
    assert_same_logs(twin.log, reference.log, rows=flip)
    assert twin.summary["flags"] == reference.summary["flags"]  # the limit cycle, saturation: flagged alike
    if gains == "paper_case_a":
        assert twin.summary["limit_cycle"]["detected"] and twin.failed
    rms = [r.summary["rms_position_error_mm"] for r in (twin, reference)]
    assert abs(rms[0] - rms[1]) < 0.05 * rms[1]  # after the flip: the same loop, another noise realisation


SCENARIOS = {
    "watchdog-trip": ("paper_case_b", SimulationOptions(case="B", duration_s=2.0, lost_frame_probability=0.3,
                                                        noise_seed=4)),
    "disturbances": ("paper_case_b", SimulationOptions(
        case="B", duration_s=4.0, lost_frame_probability=0.05, period_jitter_s=0.002, velocity_noise_rad_s=0.003,
        angle_quantum_rad=1e-4, noise_seed=9, log_every=3, initial_offset_rad=(0.01, -0.01, 0, 0.02, 0, 0, -0.01))),
    "multirate-case-a": ("multirate", SimulationOptions(case="A", duration_s=2.0, period_jitter_s=2e-4, noise_seed=2,
                                                        log_every=2)),
    "divergence": ("paper_case_a", SimulationOptions(case="A")),
    "watchdog-6ms": ("paper_case_b", SimulationOptions(case="B", duration_s=1.0, watchdog_s=0.006)),
}  # fmt: skip


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_sessions_with_losses_jitter_noise_multirate_and_early_ends_are_the_references(pa10, line_task, scenario):
    name, options = SCENARIOS[scenario]
    if name == "multirate":  # the PI at 2 ms in the controller, the RMRC at 10 ms held over five PI frames
        gains = dataclasses.replace(load_gains(SYNTHESIZED_A), inner_period_s=0.002)
    else:
        gains = load_gains(name)
    twin, reference = (run(pa10, gains, line_task, options, engine) for engine in ("compiled", "reference"))
    assert twin.summary["ended"] == reference.summary["ended"]
    assert twin.summary["frames"] == reference.summary["frames"]
    assert_same_wire(twin.wire, reference.wire)
    assert_same_logs(twin.log, reference.log)
    assert_same_summary(twin.summary, reference.summary)
    expected_end = {
        "watchdog-trip": "code 0xFF = communication timeout: the watchdog tripped",
        "divergence": "diverged: joint 7 beyond its limit",
        "watchdog-6ms": "the watchdog tripped",
    }.get(scenario, "completed")
    assert expected_end in twin.summary["ended"]
    if scenario == "multirate-case-a":
        assert twin.summary["frame_period_s"] == pytest.approx(0.002) and twin.log["t"][1] == pytest.approx(0.02)
    if scenario == "disturbances":
        assert twin.summary["frames"]["lost"] > 5
        logged = np.round(twin.log["t"] / 0.01).astype(int)  # frames 0, 3, 6, ... of 401, but the lost ones
        assert np.all(logged % 3 == 0) and 100 < logged.size < 134


def test_frame_schedule_counts_the_ticks_as_the_cabinet_does():
    # The reference advances the cabinet by T + e_{k+1} - e_k per frame (jitter drawn one at a time); the
    # schedule, drawn as arrays, must give the very ticks the cabinet's nanosecond clock runs.
    period, tick, jitter, frames, seed = 0.01, 0.0004, 0.003, 400, 11
    _, jitter_rng, _ = random_streams(seed)
    cabinet = Cabinet(InertiaPlant(np.ones(7)))
    ticks, previous = [], 0.0
    for _ in range(frames):
        following = float(np.clip(jitter_rng.normal(0.0, jitter), -0.45 * period, 0.45 * period))  # simulate's
        before = cabinet.tick
        cabinet.advance(period + following - previous)
        ticks.append(cabinet.tick - before)
        previous = following
    schedule = frame_schedule(
        frames=frames, period_s=period, tick_s=tick, jitter_s=jitter, lost_frame_probability=0.0,
        velocity_noise_rad_s=0.0, n=7, noise_seed=seed,
    )  # fmt: skip
    np.testing.assert_array_equal(schedule.ticks_after, ticks)
    assert len(set(ticks)) > 3  # the jitter really moves frames across ticks


def test_the_default_engine_is_the_compiled_twin_and_the_summary_says_so(pa10, line_task):
    result = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B", duration_s=0.5))
    assert SimulationOptions().engine == engines.DEFAULT_ENGINE == "compiled"
    assert result.summary["engine"] == "compiled" and result.summary["ended"] == "completed"
    assert result.wire is None  # recorded only when asked
    assert CampaignSpec(runs=1).engine == "compiled"


def test_without_a_compiler_the_compiled_engine_falls_back_with_one_notice(
    pa10, line_task, tmp_path, monkeypatch, capsys
):
    monkeypatch.setenv("PA10_TUNING_CACHE_DIR", str(tmp_path / "empty-cache"))
    monkeypatch.setenv("CC", str(tmp_path / "nonexistent"))
    result = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B", duration_s=0.3))
    assert result.summary["ended"] == "completed" and result.summary["engine"] == "reference"
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("notice: the compiled engine is not available (no C compiler (")
    assert err.rstrip().endswith("; using the reference engine")


def test_when_only_the_twin_cannot_be_had_the_fast_engine_runs(pa10, line_task, monkeypatch, capsys):
    monkeypatch.setattr(engines, "load_twin_library", lambda robot, model=None: (None, "a test's reason 7361"))
    result = simulate(pa10, load_gains("paper_case_b"), line_task, SimulationOptions(case="B", duration_s=0.3))
    assert result.summary["engine"] == "fast"
    err = capsys.readouterr().err
    assert err == "notice: the compiled engine is not available (a test's reason 7361); using the fast engine\n"


def test_cli_simulate_runs_the_compiled_engine_by_default_and_takes_the_others(tmp_path, capsys):
    assert cli.SIMULATION_ENGINES == engines.ENGINES and cli.DEFAULT_SIMULATION_ENGINE == engines.DEFAULT_ENGINE
    base = ["simulate", "--gains", "paper_case_b", "--task", "paper_line", "--duration-s", "0.5"]
    for engine in (None, "fast", "reference"):
        out = tmp_path / str(engine)
        assert main([*base, "--out", str(out), *(["--engine", engine] if engine else [])]) == 0
        assert json.loads((out / "summary.json").read_text())["engine"] == (engine or "compiled")
    capsys.readouterr()
    assert main([*base, "--out", str(tmp_path / "bad"), "--engine", "turbo"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'turbo'" in err and "compiled" in err


def test_rare_endings_are_worded_as_the_python_path_words_them(pa10, line_task):
    # A start at the stretched arm (J loses rank): the RMRC's Cholesky solve fails at the first frame.
    singular = dataclasses.replace(line_task, start_configuration_rad=np.zeros(7))
    options = SimulationOptions(case="B", duration_s=1.0)
    gains = load_gains("paper_case_b")
    twin, reference = (run(pa10, gains, singular, options, engine) for engine in ("compiled", "reference"))
    assert "singular configuration, no RMRC reference: J Jᵀ is not positive definite" in twin.summary["ended"]
    assert_same_summary(twin.summary, reference.summary)
    assert_same_wire(twin.wire, reference.wire)
    # Joint limits so wide that the diverging chapter Case A runs until its state is not finite: the reply cannot
    # be encoded (the codec's InvalidField, a link error). Chaotic by then, so compared with the same ticks.
    wide = dataclasses.replace(pa10, lower_limit_rad=np.full(7, -1e12), upper_limit_rad=np.full(7, 1e12))
    options = SimulationOptions(case="A", duration_s=12.0)
    twin, fast = (run(wide, load_gains("paper_case_a"), line_task, options, e) for e in ("compiled", "fast"))
    assert twin.summary["ended"].startswith("link error at t = ") and "expected finite numbers" in twin.summary["ended"]
    assert twin.summary["frames"]["frames_received"] == twin.summary["frames"]["replies_sent"] + 1  # no reply
    assert_same_wire(twin.wire, fast.wire)
    # ξ integrates the RMRC's round-off over 1000 frames of speeds at the wire's limit (|ξ| ~ 1e6): 1e-6 here.
    assert_same_summary(twin.summary, fast.summary, rtol=1e-6)
    assert_same_logs(twin.log, fast.log, rtol=1e-6)
