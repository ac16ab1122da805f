"""Monte Carlo campaigns: determinism across worker counts, a scheduler address, resume after kill -9,
bad input refused before any work, the summary's statistics, and re-running one row.

The multi-worker campaigns (one and two Dask workers, an existing scheduler) and the kill -9 resume are marked
``e2e``: deselected by default, run by ``.ci/run`` after the README's command."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.campaign import (
    CampaignError,
    CampaignInputs,
    CampaignSpec,
    clopper_pearson,
    load_campaign,
    read_table,
    rerun,
    run_campaign,
    run_campaign_serially,
)
from pa10_tuning.cli import main
from pa10_tuning.gains import load_gains
from pa10_tuning.task import load_task
from pa10_tuning.uncertainty import load_uncertainty

RUNS, DURATION_S, CHUNK = 20, 0.5, 3
#: The kill -9 campaign: long enough that the kill lands mid-campaign on a fast machine (the compiled loop
#: wrote all 7 chunks of the short campaign within 45 ms, before the test could kill it).
KILL_RUNS, KILL_DURATION_S = 150, 10.0
#: Columns that measure the machine, not the runs.
MACHINE_COLUMNS = ("wall_time_s",)


@pytest.fixture(scope="module")
def inputs(pa10):
    return CampaignInputs(
        pa10, load_gains("paper_case_b"), load_task("paper_line"), load_uncertainty("pa10_default"),
        CampaignSpec(runs=RUNS, case="B", duration_s=DURATION_S, seed=7, chunk_size=CHUNK),
    )  # fmt: skip


@pytest.fixture(scope="module")
def serial_table(inputs, tmp_path_factory):
    folder = tmp_path_factory.mktemp("serial")
    run_campaign_serially(inputs, folder)
    return read_table(folder)


def assert_same_table(got, expected):
    assert set(got) == set(expected)
    for name, column in expected.items():
        if name in MACHINE_COLUMNS:
            continue
        if column.dtype.kind == "f":
            np.testing.assert_array_equal(got[name], column, err_msg=name)
        else:
            assert list(got[name]) == list(column), name


def test_table_has_one_row_per_run_with_parameters_and_results(serial_table):
    assert list(serial_table["run"]) == list(range(RUNS))
    for column in ("mass_scale_1", "payload_mass_kg", "coulomb_7", "noise_seed", "success", "rms_position_error_mm",
                   "peak_position_error_mm", "peak_torque_share_of_limit", "torque_saturation_share",
                   "frames_received", "frames_lost", "ended", "limit_cycle"):  # fmt: skip
        assert column in serial_table, column
    assert np.all(serial_table["simulated_s"] == pytest.approx(DURATION_S))
    assert len(set(serial_table["payload_mass_kg"])) == RUNS  # every run drew its own perturbation


@pytest.mark.e2e
def test_same_table_with_one_or_two_dask_workers(inputs, serial_table, tmp_path):
    for workers in (1, 2):
        folder = tmp_path / f"w{workers}"
        summary = run_campaign(inputs, folder, workers=workers, progress=False)
        assert summary["runs"] == RUNS
        assert_same_table(read_table(folder), serial_table)


@pytest.mark.e2e
def test_an_existing_scheduler_runs_the_same_code(inputs, serial_table, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        run_campaign(inputs, tmp_path / "remote", scheduler=cluster.scheduler_address, progress=False)
    assert_same_table(read_table(tmp_path / "remote"), serial_table)


def _campaign_command(out: Path, *extra: str, runs: int = RUNS, duration_s: float = DURATION_S) -> list[str]:
    return [
        "campaign", "--gains", "paper_case_b", "--task", "paper_line", "--uncertainty", "pa10_default",
        "--runs", str(runs), "--duration-s", str(duration_s), "--seed", "7", "--chunk-size", str(CHUNK),
        "--out", str(out), *extra,
    ]  # fmt: skip


@pytest.mark.e2e
def test_resume_after_kill_9_finishes_without_redoing_chunks(pa10, tmp_path):
    out = tmp_path / "killed"
    long = {"runs": KILL_RUNS, "duration_s": KILL_DURATION_S}
    chunks = -(-KILL_RUNS // CHUNK)
    process = subprocess.Popen(
        [sys.executable, "-m", "pa10_tuning.cli", *_campaign_command(out, "--workers", "2", **long)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    try:
        while len(list((out / "chunks").glob("chunk_*.parquet"))) < 2:
            assert process.poll() is None, "the campaign ended before it could be killed"
            assert time.monotonic() < deadline, "no chunk written within 120 s"
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the client and its worker processes
        process.wait()
    assert not (out / "runs.parquet").exists()
    before = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").glob("chunk_*.parquet")}
    assert 2 <= len(before) < chunks
    (out / "chunks" / ".chunk_000999.parquet.abc.tmp").write_bytes(b"half a file")  # a killed write
    assert main(_campaign_command(out, "--workers", "2", "--resume", **long)) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").glob("chunk_*.parquet")}
    assert all(after[name] == mtime for name, mtime in before.items())  # finished chunks were not redone
    assert len(after) == chunks and not list((out / "chunks").glob(".*.tmp"))
    serial = tmp_path / "serial"
    spec = CampaignSpec(runs=KILL_RUNS, case="B", duration_s=KILL_DURATION_S, seed=7, chunk_size=CHUNK)
    run_campaign_serially(CampaignInputs(pa10, load_gains("paper_case_b"), load_task("paper_line"),
                                         load_uncertainty("pa10_default"), spec), serial)  # fmt: skip
    assert_same_table(read_table(out), read_table(serial))


def test_a_started_campaign_needs_resume_and_another_campaign_another_folder(inputs, tmp_path, capsys):
    out = tmp_path / "c"
    assert main(_campaign_command(out, "--workers", "1", "--runs", "3")) == 0
    assert main(_campaign_command(out, "--workers", "1", "--runs", "3")) == 2
    assert "add --resume" in capsys.readouterr().err
    assert main(_campaign_command(out, "--workers", "1", "--runs", "4", "--resume")) == 2
    assert "holds another campaign" in capsys.readouterr().err


def test_a_bad_uncertainty_file_is_refused_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    shipped = Path(load_uncertainty("pa10_default").source).read_text()
    text = shipped.replace("mass_kg: [0.0, 2.0]", "mass_kg: [2.0, 0.0]")
    bad.write_text(text)
    out = tmp_path / "never"
    command = _campaign_command(out)
    command[command.index("pa10_default")] = str(bad)
    assert main(command) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "payload.mass_kg" in err and "[2.0, 0.0]" in err
    assert not out.exists()


def test_the_summary_counts_failures_and_names_the_worst_runs(pa10, tmp_path):
    lossy = load_uncertainty("pa10_default").to_json()
    lossy["timing"] = {"lost_frame_probability": [0.3, 0.3]}  # the watchdog trips within a few frames
    from pa10_tuning.uncertainty import uncertainty_from_dict

    inputs = CampaignInputs(
        pa10, load_gains("paper_case_b"), load_task("paper_line"), uncertainty_from_dict(lossy),
        CampaignSpec(runs=4, case="B", duration_s=1.0, seed=1, chunk_size=2),
    )  # fmt: skip
    summary = run_campaign_serially(inputs, tmp_path / "lossy")
    assert summary["successes"] < 4
    low, high = summary["success_rate_ci95"]
    assert low <= summary["success_rate"] <= high
    assert any("the watchdog tripped" in reason for reason in summary["failure_reasons"]), summary["failure_reasons"]
    worst = summary["worst_runs"][0]
    assert not worst["success"] and worst["rerun"].endswith(f"--campaign-row {worst['row']}")
    assert (tmp_path / "lossy" / "worst" / "log.npz").is_file()


def test_a_row_reruns_to_the_same_numbers(inputs, serial_table, tmp_path):
    run_campaign_serially(inputs, tmp_path / "c")
    loaded, table = load_campaign(tmp_path / "c")
    for row in (0, 13):
        summary = rerun(loaded, table, row).summary
        assert summary["rms_position_error_mm"] == table["rms_position_error_mm"][row]
        assert summary["peak_torque_share_of_limit"] == table["peak_torque_share_of_limit"][row]
    with pytest.raises(Exception, match="campaign-row = 20"):
        rerun(loaded, table, 20)
    code = main(["simulate", "--campaign", str(tmp_path / "c"), "--campaign-row", "13", "--out", str(tmp_path / "r")])
    assert code == 0 and (tmp_path / "r" / "log.npz").is_file()


def test_changed_inputs_are_refused_on_rerun(inputs, tmp_path):
    run_campaign_serially(inputs, tmp_path / "c")
    manifest = tmp_path / "c" / "campaign.json"
    manifest.write_text(manifest.read_text().replace('"seed": 7', '"seed": 8'))
    with pytest.raises(CampaignError, match="changed since the campaign ran"):
        load_campaign(tmp_path / "c")


@pytest.mark.parametrize(
    ("successes", "trials", "low", "high"),
    [(0, 10, 0.0, 0.30850), (10, 10, 0.69150, 1.0), (5, 10, 0.18709, 0.81291), (95, 100, 0.88716, 0.98357)],
)
def test_clopper_pearson_matches_the_exact_interval(successes, trials, low, high):
    # Reference values: the exact binomial interval (R's binom.test, 95 %), to 5 digits.
    got = clopper_pearson(successes, trials)
    assert got == pytest.approx((low, high), abs=1e-5)


def test_dask_tasks_group_short_chunks_and_keep_every_worker_busy(pa10):
    # A task carries at least TASK_SIMULATED_S_MIN simulated seconds when the chunks allow (Dask's overhead is
    # about 1 ms per task; a compiled 20 s run about 0.1 s), but each worker keeps at least four tasks.
    from pa10_tuning.campaign import TASK_SIMULATED_S_MIN, TASKS_PER_WORKER_MIN, task_groups

    def groups(runs, duration, chunk, workers):
        spec = CampaignSpec(runs=runs, case="B", duration_s=duration, chunk_size=chunk)
        inputs = CampaignInputs(pa10, load_gains("paper_case_b"), load_task("paper_line"),
                                load_uncertainty("pa10_default"), spec)  # fmt: skip
        grouped = task_groups(inputs, spec.chunks, workers)
        assert [c for group in grouped for c in group] == spec.chunks  # every chunk once, in order, none split
        return [len(group) for group in grouped]

    assert groups(1000, 20.0, 10, 2) == [1] * 100  # 200 simulated s per chunk already
    assert groups(1000, 1.0, 10, 2) == [3] * 33 + [1]  # 10 s per chunk: three to a task
    assert 3 * 10 * 1.0 >= TASK_SIMULATED_S_MIN
    assert groups(20, 0.5, 3, 2) == [1] * 7  # too few chunks to group: 7 < 4 tasks x 2 workers
    assert len(groups(400, 0.5, 1, 4)) >= TASKS_PER_WORKER_MIN * 4
