"""The tracking synthesis on a Dask cluster: the same answer on one worker as on two, its payloads' pieces run
side by side and the lighter ones given up once a heavier one settles a case; simulations memoised."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds
from pa10_tuning.cluster import Cluster, InProcess
from pa10_tuning.task import load_task
from pa10_tuning.tracking import Problem, TrackingOptions
from pa10_tuning.tracking.problem import SimulationMemo
from pa10_tuning.tracking.synthesis import PayloadSearch, decide, settled, synthesize_cases


@pytest.fixture(scope="module")
def bounds(pa10):
    return compute_model_bounds(pa10, options=SamplingOptions(samples=800, seed=0, workers=1, refine_starts=1))


def _small(case: str) -> TrackingOptions:
    return TrackingOptions(case=case, evaluations=8, path_configurations=3, domain_configurations=3,  # type: ignore[arg-type]
                           verify_configurations=8, verify_lyapunov=False, refinement_rounds=1,
                           refinement_evaluations=5)  # fmt: skip


def _fingerprint(result):
    recommended = result.recommended
    return (
        result.case, result.options.payload_kg, result.evaluations, result.statement, result.limits,
        None if recommended is None else (recommended.parameters, recommended.rms_position_mm),
        [(c.parameters, c.feasible, c.objective) for c in result.candidates],
    )  # fmt: skip


@pytest.mark.e2e
def test_one_worker_and_two_on_a_scheduler_address_give_the_same_sets(pa10, bounds):
    from pa10_tuning.cluster import local_cluster

    task = load_task("paper_line")
    cases = [_small("A"), _small("B")]
    beside = [(max, (3, 7)), (min, (3, 7))]  # other work on the same workers, its results in order
    alone_beside: list = []
    alone = synthesize_cases(pa10, bounds, task, cases, InProcess(), beside=beside, beside_results=alone_beside)
    assert alone_beside == [7, 3]
    assert any(r.limits for r in alone)  # a payload fallback: the lighter payloads' pieces ran side by side
    existing = local_cluster(2)  # a cluster started elsewhere, reached by its scheduler's address
    try:
        with Cluster(scheduler=existing.scheduler_address) as cluster:
            assert cluster.workers == 2
            side_beside: list = []
            side_by_side = synthesize_cases(pa10, bounds, task, cases, cluster, beside=beside,
                                            beside_results=side_beside)  # fmt: skip
            assert side_beside == [7, 3]
    finally:
        existing.close()
    assert [_fingerprint(r) for r in alone] == [_fingerprint(r) for r in side_by_side]
    for a, b in zip(alone, side_by_side, strict=True):
        if a.recommended is not None:
            np.testing.assert_array_equal(a.recommended.gains.K, b.recommended.gains.K)


def _piece(payload: float, settles: bool, feasible: bool = True) -> PayloadSearch:
    options = dataclasses.replace(_small("B"), payload_kg=payload)
    return PayloadSearch(payload, options, (), None, None, (), settles, False, feasible,
                         "" if settles else f"out of reach with {payload:g} kg", None)  # fmt: skip


def test_work_beside_the_pieces_starts_after_the_first_fallbacks_and_before_any_second_one(pa10, bounds, monkeypatch):
    from pa10_tuning.tracking import synthesis

    calls: list[tuple] = []

    def fake_search(robot, bounds, task, options, *rest):  # every payload out of reach: all pieces run
        calls.append((options.case, options.payload_kg))
        return PayloadSearch(options.payload_kg, options, (), None, None, (), False, False, False,
                             f"out of reach with {options.payload_kg:g} kg", None)  # fmt: skip

    def beside_work(label: str) -> str:
        calls.append(("beside", label))
        return label.upper()

    monkeypatch.setattr(synthesis, "search_payload", fake_search)
    found: list = []
    results = synthesize_cases(pa10, bounds, load_task("paper_line"), [_small("A"), _small("B")], InProcess(),
                               beside=[(beside_work, ("x",)), (beside_work, ("y",))], beside_results=found)  # fmt: skip
    assert calls == [("A", 2.0), ("B", 2.0), ("A", 1.0), ("B", 1.0), ("beside", "x"), ("beside", "y"), ("A", 0.0),
                     ("B", 0.0)]  # fmt: skip
    assert found == ["X", "Y"] and [len(r.limits) for r in results] == [3, 3]


def test_a_case_is_settled_by_the_first_payload_that_settles_it_in_order():
    heavy, half, none = _piece(2.0, False), _piece(1.0, True), _piece(0.0, True)
    assert not settled([None, half, None], 3)  # the heavier payload may still settle it
    assert settled([heavy, half, None], 3)
    assert not settled([heavy, None, none], 3)
    assert settled([heavy, _piece(1.0, False), _piece(0.0, False)], 3)  # every payload tried
    result = decide(_small("B"), [heavy, half], 1.0)
    assert result.options.payload_kg == 1.0 and result.limits == ("out of reach with 2 kg",)
    document = result.to_json()
    assert document["payload_kg"] == 1.0 and document["out_of_reach"] == ["out of reach with 2 kg"]


def test_a_candidate_simulated_once_is_not_simulated_again(pa10, bounds):
    task = load_task("paper_line")
    memo = SimulationMemo()
    options = dataclasses.replace(_small("B"), robust=False)
    first, again = Problem(pa10, bounds, task, options, memo), Problem(pa10, bounds, task, options, memo)
    x = first.start()
    a = first.score(x)
    b = again.score(x)  # another problem (as after a payload fallback) sharing the memo
    assert memo.runs == 1 and memo.hits == 1
    assert a.summary == b.summary and a.rms_position_mm == b.rms_position_mm
    first.score(x + 0.1)
    assert memo.runs == 2


@pytest.mark.e2e
def test_verify_on_every_arm_gives_the_same_verdicts_on_one_worker_and_two(tmp_path, capsys):
    import json

    from pa10_tuning.cli import main

    bounds = tmp_path / "bounds.json"
    assert main(["bounds", "--samples", "600", "--workers", "1", "--out", str(bounds)]) == 0
    documents = []
    for workers in ("1", "2"):
        out = tmp_path / f"verify_{workers}.json"
        code = main(["verify", "--gains", "paper_case_b", "--task", "paper_line", "--bounds", str(bounds),
                     "--configurations", "6", "--task-configurations", "4", "--arms", "all", "--workers", workers,
                     "--json", str(out)])  # fmt: skip
        documents.append((code, json.loads(out.read_text())))
    text = capsys.readouterr().out
    assert "verifying on 4 arms on this process" in text and "on 2 Dask workers on a local cluster" in text
    (code_1, one), (code_2, two) = documents
    assert code_1 == code_2 == (0 if one["certified_on_every_arm"] else 1)
    assert set(one["certificates"]) == {"nominal", "masses and inertias x0.8", "masses and inertias x1.2",
                                        "2 kg payload at the flange"}  # fmt: skip
    for name, certificate in one["certificates"].items():
        other = two["certificates"][name]
        for key in ("certified", "spectral_radius", "margins"):
            assert certificate[key] == other[key], (name, key)
    assert "on every arm" in text


@pytest.mark.e2e
def test_cli_tune_tracking_on_two_workers_writes_the_set_and_refuses_zero_workers(tmp_path, capsys):
    from pa10_tuning.cli import main

    bounds = tmp_path / "bounds.json"
    assert main(["bounds", "--samples", "600", "--workers", "1", "--out", str(bounds)]) == 0
    base = ["tune", "--bounds", str(bounds), "--task", "paper_line", "--objective", "tracking", "--case", "B",
            "--evaluations", "5", "--refinement-rounds", "0", "--out-dir", str(tmp_path / "gains")]  # fmt: skip
    assert main([*base, "--workers", "0"]) == 2
    assert "workers" in capsys.readouterr().err
    assert not (tmp_path / "gains").exists()
    code = main([*base, "--workers", "2", "--json", str(tmp_path / "tune.json")])
    out = capsys.readouterr().out
    assert "tracking synthesis of case B on 2 Dask workers on a local cluster" in out
    assert "case B, payload 2 kg: 5 candidates evaluated" in out
    if code == 0:
        assert (tmp_path / "gains" / "gains.yaml").is_file()
    else:  # nothing recommended: it says so and writes no gain file
        assert code == 1 and not (tmp_path / "gains" / "gains.yaml").exists()
    assert (tmp_path / "tune.json").is_file()


def test_pieces_done_together_with_the_one_that_settles_their_case_are_given_up_without_error(
    pa10, bounds, monkeypatch
):
    from pa10_tuning.tracking import synthesis

    class TwoAtOnce(InProcess):
        """Two workers whose pieces are both done before the client looks (as Dask's FIRST_COMPLETED may say)."""

        @property
        def workers(self) -> int:
            return 2

    def fake_search(robot, bounds, task, options, *rest):  # the 2 kg piece settles the case
        settles = options.payload_kg == 2.0
        return PayloadSearch(options.payload_kg, options, (), None, None, (), settles, settles, settles,
                             "" if settles else "out of reach", None)  # fmt: skip

    monkeypatch.setattr(synthesis, "search_payload", fake_search)
    lines: list[str] = []
    (result,) = synthesize_cases(pa10, bounds, load_task("paper_line"), [_small("A")], TwoAtOnce(), lines.append)
    assert result.options.payload_kg == 2.0 and not result.limits
    assert any("the 1 kg search started beside it is given up" in line for line in lines)
