"""Bad input at the command line: one line on stderr, exit 2, no traceback, nothing written, no work started.

Issue 11, items 11-16: output paths, options checked before the first stage, the remaining tracebacks, paths
and names from input files, printable terminal output, temporary files of killed writes. The stage functions
that do the work are replaced by ones that fail the test, so a check that comes too late fails fast.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from pa10_tuning.cli import main
from pa10_tuning.errors import SchemaError
from pa10_tuning.robot import load_robot, robot_params_dir
from pa10_tuning.task import load_task

DATA = Path(__file__).parent / "data"
PLANAR = DATA / "planar_2r"
UNWRITABLE = Path("/proc/pa10_tuning_test")  # no one creates files there, root included

#: The function that starts each command's work, as the CLI finds it when it runs.
WORK = {
    "bounds": "pa10_tuning.bounds.compute_model_bounds",
    "certify": "pa10_tuning.certificates.proposition1.certify_files",
    "verify": "pa10_tuning.certificates.linear.verify",
    "tune": "pa10_tuning.synthesis.synthesize",
    "tune-tracking": "pa10_tuning.tracking.synthesize_tracking",
    "simulate": "pa10_tuning.simulation.simulate",
    "campaign": "pa10_tuning.campaign.run_campaign",
    "control": "pa10_tuning.emulator.UdpLink",
    "run": "pa10_tuning.pipeline.compute_model_bounds",
    "report": "pa10_tuning.report.build_report",
}


def _no_work(*args, **kwargs):
    raise AssertionError("the command started its work before refusing its input")


@pytest.fixture
def no_work(monkeypatch):
    for target in WORK.values():
        monkeypatch.setattr(target, _no_work)


@pytest.fixture(scope="module")
def planar_bounds(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bounds") / "planar.json"
    arguments = ["--samples", "500", "--workers", "1", "--refine-starts", "1", "--out", str(out)]
    assert main(["bounds", "--robot", str(PLANAR), *arguments]) == 0
    return out


def _refused(capsys, argv, option: str | None = None, code: int = 2) -> str:
    """Run the CLI; assert exit 2 and one clean line on stderr (naming ``option``); return that line."""
    assert main(argv) == code
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "Traceback" not in error, error
    assert error.startswith(f"pa10-tune {argv[0]}: error: "), error
    if option is not None:
        assert error.startswith(f"pa10-tune {argv[0]}: error: {option} = "), error
    return error


def _tree(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*"))


# --- Item 11: every output path is checked before any work (item 12: and before any file is written) -------------


def _results(folder: Path) -> Path:
    """A run folder whose results.json has every section (empty): enough to get past the input checks."""
    folder.mkdir(parents=True, exist_ok=True)
    sections = ("inputs", "versions", "bounds", "certificates", "synthesis", "sampled_data", "simulations")
    (folder / "results.json").write_text(json.dumps({"schema": "pa10_tuning.run", **{s: {} for s in sections}}))
    return folder


def _command(name: str, bounds: Path, tmp: Path, path: Path) -> list[str]:
    """The command line of ``name`` with its output option set to ``path``."""
    planar = ["--gains", str(PLANAR / "gains_high.yaml"), "--task", str(PLANAR / "task.yaml")]
    pa10 = ["--gains", "paper_case_b", "--task", "paper_line"]
    tune = ["tune", "--bounds", str(bounds), "--task", str(PLANAR / "task.yaml")]
    return {
        "bounds --out": ["bounds", "--robot", str(PLANAR), "--out", str(path)],
        "certify --json": ["certify", "--bounds", str(bounds), *planar, "--json", str(path)],
        "verify --json": ["verify", "--bounds", str(bounds), *planar, "--json", str(path)],
        "tune --out-dir": [*tune, "--out-dir", str(path)],
        "tune --json": [*tune, "--out-dir", str(tmp / "gains"), "--json", str(path)],
        "simulate --out": ["simulate", *pa10, "--out", str(path)],
        "campaign --out": ["campaign", *pa10, "--uncertainty", "pa10_default", "--runs", "2", "--out", str(path)],
        "control --out": ["control", *pa10, "--out", str(path)],
        "run --out": ["run", "--runs", "0", "--out", str(path)],
    }[name]  # fmt: skip


FILE_OUTPUTS = ("bounds --out", "certify --json", "verify --json", "tune --json")
FOLDER_OUTPUTS = ("tune --out-dir", "simulate --out", "campaign --out", "control --out", "run --out")


def _unusable(kind: str, tmp: Path, wants_folder: bool) -> Path:
    if kind == "the wrong kind":  # a folder where a file goes, a file where a folder goes
        if wants_folder:
            (tmp / "taken").write_text("a file")
        else:
            (tmp / "taken").mkdir()
        return tmp / "taken"
    if kind == "under a regular file":
        (tmp / "plain").write_text("a file")
        return tmp / "plain" / "out"
    return UNWRITABLE / "out"


@pytest.mark.parametrize(
    "kind",
    [
        "the wrong kind",
        "under a regular file",
        pytest.param("not writable", marks=pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc")),
    ],
)
@pytest.mark.parametrize("name", FILE_OUTPUTS + FOLDER_OUTPUTS)
def test_every_output_option_refuses_an_unusable_path_before_any_work(
    planar_bounds, tmp_path, capsys, no_work, name, kind
):
    path = _unusable(kind, tmp_path, name in FOLDER_OUTPUTS)
    before = _tree(tmp_path)
    _refused(capsys, _command(name, planar_bounds, tmp_path, path), name.split()[1])
    assert _tree(tmp_path) == before  # tune --json: no gain files in --out-dir either


@pytest.mark.parametrize("slot", ["report.html", "report.pdf"])
def test_report_refuses_a_run_folder_it_cannot_write_its_report_into(tmp_path, capsys, no_work, slot):
    folder = _results(tmp_path / "run")
    (folder / slot).mkdir()
    before = _tree(tmp_path)
    error = _refused(capsys, ["report", "--from", str(folder)], "--from")
    assert f"{slot} is a folder" in error and _tree(tmp_path) == before


def test_tune_refuses_a_json_path_equal_to_its_gain_folder(planar_bounds, tmp_path, capsys, no_work):
    same = str(tmp_path / "gains")
    argv = ["tune", "--bounds", str(planar_bounds), "--task", str(PLANAR / "task.yaml"), "--out-dir", same]
    _refused(capsys, [*argv, "--json", same], "--json")
    assert not (tmp_path / "gains").exists()


# --- Item 12 and 13: options are checked before the first stage and named as typed -------------------------------


@pytest.mark.parametrize(
    ("arguments", "option"),
    [
        (["--duration-s", "-1"], "--duration-s"),
        (["--duration-s", "1e9"], "--duration-s"),
        (["--runs", "-1"], "--runs"),
        (["--samples", "0"], "--samples"),
        (["--workers", "0"], "--workers"),
        (["--seed", "-1"], "--seed"),
        (["--uncertainty", "no_such_uncertainty"], None),
        (["--task", "no_such_task"], "task"),
    ],
)
def test_run_checks_every_option_before_the_first_stage(tmp_path, capsys, no_work, arguments, option):
    out = tmp_path / "run"
    _refused(capsys, ["run", "--out", str(out), *arguments], option)
    assert not out.exists()


def _option_cases():
    """(command line, option the error must name): one bad value per numeric option of each command."""
    tune = ["tune", "--bounds", "{bounds}", "--task", str(PLANAR / "task.yaml"), "--out-dir", "{tmp}/g"]
    simulate = ["simulate", "--gains", "paper_case_b", "--task", "paper_line", "--out", "{tmp}/s"]
    campaign = ["campaign", "--gains", "paper_case_b", "--task", "paper_line", "--uncertainty", "pa10_default",
                "--out", "{tmp}/c"]  # fmt: skip
    bounds = ["bounds", "--robot", str(PLANAR), "--out", "{tmp}/b.json"]
    planar = ["--gains", str(PLANAR / "gains_high.yaml"), "--task", str(PLANAR / "task.yaml")]
    verify = ["verify", "--bounds", "{bounds}", *planar]
    ideal = ["simulate", *planar, "--case", "ideal", "--out", "{tmp}/s"]
    return [
        ([*bounds, "--samples", "0"], "--samples"),
        ([*bounds, "--batch-size", "0"], "--batch-size"),
        ([*bounds, "--refine-starts", "-1"], "--refine-starts"),
        ([*bounds, "--safety-factor", "0.5"], "--safety-factor"),
        ([*bounds, "--c-min", "2"], "--c-min"),
        ([*bounds, "--joint-speed-bound", "-1"], "--joint-speed-bound"),
        ([*bounds, "--workers", "0"], "--workers"),
        (["certify", "--bounds", "{bounds}", *planar, "--theta", "2"], "--theta"),
        ([*verify, "--configurations", "-1"], "--configurations"),
        ([*verify, "--rho-max", "2"], "--rho-max"),
        ([*verify, "--gain-margin", "1"], "--gain-margin"),
        ([*verify, "--phase-margin-deg", "90"], "--phase-margin-deg"),
        ([*tune, "--period-s", "-1"], "--period-s"),
        ([*tune, "--inner-period-s", "0.003"], "--inner-period-s"),
        ([*tune, "--inner-period-s", "nan"], "--inner-period-s"),
        ([*tune, "--gain-margin", "0.5"], "--gain-margin"),
        ([*tune, "--phase-margin-deg", "95"], "--phase-margin-deg"),
        ([*tune, "--null-space-gain", "-1"], "--null-space-gain"),
        ([*tune, "--objective", "gamma", "--target-ultimate-bound", "-1"], "--target-ultimate-bound"),
        ([*tune, "--objective", "tracking", "--evaluations", "1"], "--evaluations"),
        ([*tune, "--objective", "tracking", "--orientation-weight-m", "-1"], "--orientation-weight-m"),
        ([*tune, "--objective", "tracking", "--inner-period-s", "0.003"], "--inner-period-s"),
        ([*tune, "--objective", "tracking", "--period-s", "-1"], "--period-s"),
        ([*tune, "--objective", "tracking", "--margin-front", "1:30"], "--margin-front"),
        ([*tune, "--objective", "tracking", "--margin-front", "2:95"], "--margin-front"),
        ([*tune, "--objective", "tracking", "--margin-front", "2-30"], "--margin-front"),
        ([*tune, "--objective", "tracking", "--refinement-configurations", "0"], "--refinement-configurations"),
        ([*tune, "--objective", "tracking", "--case", "B", "--parametrisation", "per-joint"], "--parametrisation"),
        ([*simulate, "--duration-s", "-1"], "--duration-s"),
        ([*simulate, "--duration-s", "1e9"], "--duration-s"),
        ([*simulate, "--viscous=-1,0,0,0,0,0,0"], "--viscous"),
        ([*simulate, "--viscous=nan,0,0,0,0,0,0"], "--viscous"),
        ([*simulate, "--coulomb=0,0,inf,0,0,0,0"], "--coulomb"),
        ([*simulate, "--offset-deg=nan,0,0,0,0,0,0"], "--offset-deg"),
        ([*ideal, "--viscous=1,1"], "--viscous"),
        ([*campaign, "--runs", "0"], "--runs"),
        ([*campaign, "--runs", "2", "--chunk-size", "0"], "--chunk-size"),
        ([*campaign, "--runs", "2", "--duration-s", "1e9"], "--duration-s"),
        ([*campaign, "--runs", "2", "--seed", "-1"], "--seed"),
        ([*campaign, "--runs", "2", "--workers", "0"], "--workers"),
    ]


@pytest.mark.parametrize(("argv", "option"), _option_cases())
def test_a_bad_option_value_is_refused_naming_the_option_as_typed(
    planar_bounds, tmp_path, capsys, no_work, argv, option
):
    argv = [a.format(bounds=planar_bounds, tmp=tmp_path) for a in argv]
    error = _refused(capsys, argv, option)
    assert "np.float64" not in error and "Requirement(" not in error
    assert list(tmp_path.iterdir()) == []


def test_margins_no_pi_loop_can_meet_are_named_without_a_python_repr(planar_bounds, tmp_path, capsys, monkeypatch):
    # The tabulation of the PI loops finds none that meets the margins (what --phase-margin-deg 89 gives at 10 ms,
    # in 10 s of python-control; here the tabulation is told so at once).
    monkeypatch.setattr("pa10_tuning.synthesis.pi_ratio_interval", lambda *args: None)
    argv = ["tune", "--bounds", str(planar_bounds), "--task", str(PLANAR / "task.yaml"),
            "--out-dir", str(tmp_path / "g"), "--phase-margin-deg", "89", "--objective", "ultimate-bound"]  # fmt: skip
    error = _refused(capsys, argv, "--gain-margin/--phase-margin-deg")
    assert "'gain margin 2, phase margin 89 deg'" in error and "a PI loop at 0.01 s" in error
    assert "MarginRequirement" not in error and not (tmp_path / "g").exists()


# --- Item 13: the remaining tracebacks and silent acceptances ------------------------------------------------------


def _planar_gains(tmp: Path, **inner) -> Path:
    document = yaml.safe_load((PLANAR / "gains_high.yaml").read_text())
    document["robot"] = str(PLANAR)
    document["inner_loop"].update({k: v for k, v in inner.items() if k != "K_per_s"})
    if "K_per_s" in inner:
        document["outer_loop"]["K_per_s"] = inner["K_per_s"]
    path = tmp / "gains.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize(
    ("gains", "field"),
    [
        ({"Kp_Nm_s_per_rad": 1e300, "Ki_Nm_per_rad": 1e300}, "inner_loop.Kp_Nm_s_per_rad"),
        ({"Ki_Nm_per_rad": 1e300}, "inner_loop.Ki_Nm_per_rad"),
        ({"K_per_s": [1e300, 1e300]}, "outer_loop.K_per_s"),
        ({"K_per_s": ["1e300", "1e300"]}, "outer_loop.K_per_s"),  # YAML 1.1 reads 1e300 (no sign) as text
        ({"Kp_Nm_s_per_rad": 2e12}, "inner_loop.Kp_Nm_s_per_rad"),
    ],
)
def test_certify_refuses_gains_beyond_any_controller(planar_bounds, tmp_path, capsys, gains, field):
    path = _planar_gains(tmp_path, **gains)
    argv = ["certify", "--bounds", str(planar_bounds), "--gains", str(path), "--task", str(PLANAR / "task.yaml")]
    error = _refused(capsys, argv)
    assert f"{path}: {field} = " in error and "<= 1e+12" in error


def test_certify_turns_an_arithmetic_overflow_into_one_line(planar_bounds, tmp_path, capsys):
    document = json.loads(planar_bounds.read_text())
    for name in ("k_C", "k_J"):
        document["constants"][name]["value"] = 1e300  # finite, but its products are not
    bounds = tmp_path / "huge.json"
    bounds.write_text(json.dumps(document))
    argv = ["certify", "--bounds", str(bounds), "--gains", str(PLANAR / "gains_high.yaml")]
    error = _refused(capsys, [*argv, "--task", str(PLANAR / "task.yaml")])
    assert "gains = 'max K = 2, max K_p = 2e+07, max K_i = 1e+07'" in error and "floating-point range" in error


@pytest.mark.parametrize(
    ("robot", "field"),
    [
        ("planar_2r", "robot"),
        (["planar_2r"], "robot"),
        ({"name": "../../escape"}, "robot.name"),
        ({"n_joints": "two"}, "robot.n_joints"),
        ({"task_coordinates": ["x", "q"]}, "robot.task_coordinates"),
        ({"model_hash": None}, "robot.model_hash"),
        ({"effort_limit_Nm": [1.0]}, "robot.effort_limit_Nm"),
    ],
)
@pytest.mark.parametrize("command", ["certify", "tune"])
def test_a_bounds_file_with_a_malformed_robot_block_is_refused(planar_bounds, tmp_path, capsys, robot, field, command):
    document = json.loads(planar_bounds.read_text())
    document["robot"] = robot if not isinstance(robot, dict) else document["robot"] | robot
    bounds = tmp_path / "bounds.json"
    bounds.write_text(json.dumps(document))
    argv = {
        "certify": ["certify", "--bounds", str(bounds), "--gains", str(PLANAR / "gains_high.yaml")],
        "tune": ["tune", "--bounds", str(bounds), "--out-dir", str(tmp_path / "g")],
    }[command]
    error = _refused(capsys, [*argv, "--task", str(PLANAR / "task.yaml")])
    assert f"{bounds}: {field} = " in error and not (tmp_path / "g").exists()


@pytest.mark.parametrize(
    ("results", "message"),
    [
        ({"schema": "pa10_tuning.run"}, "results.json: inputs = 'missing'"),
        ({"schema": "pa10_tuning.run", "inputs": "robot"}, "results.json: inputs = 'robot'"),
        ("everything", "results.json: schema = None"),
        (None, "a complete results.json"),  # every section, all empty: the report's own reads fail
    ],
)
def test_report_on_an_incomplete_results_file_is_one_line(tmp_path, capsys, results, message):
    folder = _results(tmp_path / "run")
    if results is not None:
        (folder / "results.json").write_text(json.dumps(results))
    error = _refused(capsys, ["report", "--from", str(folder)])
    assert message in error
    assert sorted(p.name for p in folder.iterdir()) == ["results.json"]


def test_a_task_longer_than_an_hour_is_refused(tmp_path, capsys, no_work):
    document = yaml.safe_load((PLANAR / "task.yaml").read_text())
    document["trajectory"]["duration_s"] = 1e9
    task = tmp_path / "task.yaml"
    task.write_text(yaml.safe_dump(document).replace("robot: .", f"robot: {PLANAR}"))
    argv = ["simulate", "--gains", str(PLANAR / "gains_high.yaml"), "--task", str(task), "--case", "ideal"]
    error = _refused(capsys, [*argv, "--out", str(tmp_path / "s")])
    assert "trajectory.duration_s = 1000000000.0: expected a positive duration <= 3600 s (one hour" in error


@pytest.mark.parametrize(
    ("inner", "message"),
    [
        ({"Kp_Nm_s_per_rad": [80, 120, 40, 48, 5, 8]},  # 6 Kp, 7 Ki: which one is wrong needs the robot
         "inner_loop.Kp_Nm_s_per_rad/Ki_Nm_per_rad = '6 and 7 numbers': expected the same count in both"),
        ({"Kp_Nm_s_per_rad": [80, 120, 40, 48, 5, 8], "Ki_Nm_per_rad": [36, 50, 24, 20, 10, 10]},
         "inner_loop.Kp_Nm_s_per_rad = [80.0, 120.0, 40.0, 48.0, 5.0, 8.0]: expected one number or 7 numbers"),
    ],
)  # fmt: skip
def test_pi_gain_counts_are_blamed_on_the_right_key(tmp_path, capsys, no_work, inner, message):
    document = yaml.safe_load((robot_params_dir() / "gains" / "paper_case_a.yaml").read_text())
    document["inner_loop"].update(inner)
    gains = tmp_path / "gains.yaml"
    gains.write_text(yaml.safe_dump(document))
    argv = ["simulate", "--gains", str(gains), "--task", "paper_line", "--out", str(tmp_path / "s")]
    assert message in _refused(capsys, argv)


BROKEN_URDFS = {
    "malformed XML": "<robot name='x'><link name='a'>",
    "a revolute joint without limits": (
        "<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
        "<parent link='a'/><child link='b'/></joint></robot>"
    ),
}


@pytest.mark.parametrize("problem", BROKEN_URDFS)
def test_a_broken_urdf_gives_one_line_and_nothing_from_urdfdom(tmp_path, capfd, problem):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(BROKEN_URDFS[problem])
    assert main(["bounds", "--robot", str(urdf), "--out", str(tmp_path / "b.json")]) == 2
    error = capfd.readouterr().err  # file descriptor 2: where urdfdom prints
    assert error.count("\n") == 1 and error.startswith("pa10-tune bounds: error: urdf = "), error
    assert "model.cpp" not in error
    if problem == "a revolute joint without limits":
        assert "Joint [j] is of type REVOLUTE but it does not specify limits" in error


def test_logs_with_pickled_objects_are_refused_and_never_unpickled(tmp_path):
    from pa10_tuning.report.figures import _logs
    from pa10_tuning.simulation import load_log

    good = tmp_path / "good.npz"
    np.savez(good, t=np.arange(3.0))
    assert load_log(good)["t"].tolist() == [0.0, 1.0, 2.0]
    pickled = tmp_path / "sim" / "x" / "log.npz"
    pickled.parent.mkdir(parents=True)
    np.savez(pickled, t=np.array([{"runs": "code"}], dtype=object))
    plain_pickle = tmp_path / "pickle.npz"
    plain_pickle.write_bytes(__import__("pickle").dumps({"t": [1.0]}))
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(good.read_bytes()[:40])
    for path in (pickled, plain_pickle, damaged):
        with pytest.raises(SchemaError, match=r"a log\.npz of numeric arrays written by pa10-tune"):
            load_log(path)
    with pytest.raises(SchemaError, match="pickled objects, which are never loaded"):
        _logs({"simulations": {"x": {"log": "sim/x/log.npz"}}}, tmp_path)
    with pytest.raises(SchemaError, match="a path inside the run folder"):
        _logs({"simulations": {"x": {"log": "../elsewhere/log.npz"}}}, tmp_path / "sim")


# --- Item 14: paths from input files ---------------------------------------------------------------------------------


def _arm(tmp: Path, name: str) -> Path:
    folder = tmp / "arm"
    shutil.copytree(PLANAR, folder)
    sidecar = folder / "robot.yaml"
    sidecar.write_text(sidecar.read_text().replace("name: planar_2r", f"name: {json.dumps(name)}"))
    return folder


@pytest.mark.parametrize("name", ["../../escape", "/tmp/absolute", "two words", "bell\x07"])
def test_a_robot_name_must_be_a_plain_identifier(tmp_path, capsys, monkeypatch, no_work, name):
    monkeypatch.chdir(tmp_path)
    arm = _arm(tmp_path, name)
    before = _tree(tmp_path)
    argv = ["simulate", "--gains", str(PLANAR / "gains_high.yaml"), "--task", str(PLANAR / "task.yaml")]
    error = _refused(capsys, [*argv, "--robot", str(arm), "--case", "ideal"])  # no --out: reports/<robot>/sim_ideal
    assert f"{arm / 'robot.yaml'}: name = " in error and "a plain identifier" in error
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("name", ["../../escape", "/tmp/pa10_tuning_escape"])
def test_tune_never_builds_its_default_folder_outside_reports(planar_bounds, tmp_path, capsys, monkeypatch, name):
    work = tmp_path / "a" / "b"  # reports/../../escape/gains would be tmp_path/a/escape/gains
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    document = json.loads(planar_bounds.read_text())
    document["robot"]["name"] = name
    (work / "bounds.json").write_text(json.dumps(document))
    before = _tree(tmp_path)
    error = _refused(capsys, ["tune", "--bounds", "bounds.json", "--task", str(PLANAR / "task.yaml")])
    assert "robot.name = " in error and _tree(tmp_path) == before
    assert not (Path(name).is_absolute() and Path(name).exists())


def test_a_gain_set_name_cannot_lead_a_campaign_folder_out_of_reports(tmp_path, capsys, monkeypatch, no_work):
    monkeypatch.chdir(tmp_path)
    document = yaml.safe_load((robot_params_dir() / "gains" / "paper_case_b.yaml").read_text())
    document["name"] = "x/../../../../escape"
    (tmp_path / "gains.yaml").write_text(yaml.safe_dump(document))
    argv = ["campaign", "--gains", "gains.yaml", "--task", "paper_line", "--uncertainty", "pa10_default"]
    error = _refused(capsys, [*argv, "--runs", "2"])
    assert "gains.yaml: name = 'x/../../../../escape'" in error
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gains.yaml"]


def test_robot_paths_in_gain_and_task_files_are_relative_to_the_file(tmp_path, capsys, monkeypatch):
    files = tmp_path / "files"
    files.mkdir()
    shutil.copytree(PLANAR, tmp_path / "arm")
    for name in ("task.yaml", "gains_high.yaml"):
        (files / name).write_text((PLANAR / name).read_text().replace("robot: .", "robot: ../arm"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not where the files are: the robot is found beside them all the same
    arm = str((tmp_path / "arm").resolve())
    assert load_task(files / "task.yaml").robot == arm
    assert load_task("paper_line").robot == "pa10_7ce"  # a shipped robot's name stays a name
    out = tmp_path / "sim"
    argv = ["simulate", "--gains", str(files / "gains_high.yaml"), "--task", str(files / "task.yaml")]
    assert main([*argv, "--case", "ideal", "--duration-s", "0.05", "--out", str(out)]) in (0, 1)
    inputs = json.loads((out / "summary.json").read_text())["inputs"]
    assert inputs["task"]["robot"] == inputs["gains"]["robot"] == arm
    assert inputs["robot"]["files"] == [str(Path(arm) / "planar_2r.urdf"), str(Path(arm) / "robot.yaml")]
    capsys.readouterr()


# --- Item 15: printable terminal output ------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["evil\x1b]0;owned\x07", "clear\x1b[2J", "back\rspace", "bidi\u202eevil"])
def test_gain_set_names_with_control_characters_are_refused(tmp_path, capsys, no_work, name):
    document = yaml.safe_load((PLANAR / "gains_high.yaml").read_text())
    document["name"] = name
    gains = tmp_path / "gains.yaml"
    gains.write_text(yaml.safe_dump(document))
    argv = ["simulate", "--gains", str(gains), "--task", str(PLANAR / "task.yaml"), "--out", str(tmp_path / "s")]
    error = _refused(capsys, argv)
    assert f"{gains}: name = " in error and "\x1b" not in error and "\x07" not in error


def test_nothing_printed_carries_control_characters(planar_bounds, tmp_path, capsys):
    out = tmp_path / "evil\x1b[2J\x07.json"  # a path from the user, echoed in "wrote ..."
    argv = ["certify", "--bounds", str(planar_bounds), "--gains", str(PLANAR / "gains_high.yaml")]
    assert main([*argv, "--task", str(PLANAR / "task.yaml"), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert out.is_file() and "wrote " in printed
    assert not any(c in printed for c in "\x1b\x07\r")


# --- Item 16: temporary files of killed writes -----------------------------------------------------------------------


def _stale(path: Path) -> Path:
    import os
    import time

    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{ half a summary")
    then = time.time() - 3600
    os.utime(path, (then, then))
    return path


def test_a_simulation_removes_what_a_killed_write_left_in_its_folder(tmp_path, capsys):
    out = tmp_path / "sim"
    stale = _stale(out / ".summary.json.k1ll3d.tmp")
    argv = ["simulate", "--gains", str(PLANAR / "gains_high.yaml"), "--task", str(PLANAR / "task.yaml")]
    assert main([*argv, "--case", "ideal", "--duration-s", "0.05", "--out", str(out)]) in (0, 1)
    assert not stale.exists() and sorted(p.name for p in out.iterdir()) == ["log.npz", "summary.json"]
    capsys.readouterr()


def test_a_run_folder_with_only_an_interrupted_results_file_is_not_read(tmp_path, capsys):
    folder = tmp_path / "run"
    _stale(folder / ".results.json.k1ll3d.tmp")
    error = _refused(capsys, ["report", "--from", str(folder)], "--from")
    assert "the run was interrupted before it wrote results.json" in error


def test_a_campaign_folder_with_only_temporary_chunks_is_not_taken_for_results(tmp_path):
    from pa10_tuning.campaign import CampaignInputs, CampaignSpec, prepare_folder
    from pa10_tuning.gains import load_gains
    from pa10_tuning.uncertainty import load_uncertainty

    folder = tmp_path / "campaign"
    _stale(folder / "chunks" / ".chunk_000000.parquet.k1ll3d.tmp")
    robot = load_robot("pa10_7ce")
    inputs = CampaignInputs(
        robot, load_gains("paper_case_b"), load_task("paper_line"), load_uncertainty("pa10_default"),
        CampaignSpec(runs=2, case="B"),
    )  # fmt: skip
    assert prepare_folder(folder, inputs, resume=False) == set()
    assert (folder / "campaign.json").is_file()
