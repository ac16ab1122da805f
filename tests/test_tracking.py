"""Tracking-driven synthesis: the problem's pieces, the Pareto front, and a short synthesis end to end."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
import yaml

from pa10_tuning.bounds import SamplingOptions, compute_model_bounds
from pa10_tuning.certificates import linear
from pa10_tuning.gainfiles import write_tracking_gain_files
from pa10_tuning.gains import load_gains
from pa10_tuning.task import load_task
from pa10_tuning.tracking import (
    Candidate,
    Problem,
    TrackingOptions,
    _short_of,
    pareto_front,
    perturbed_arms,
    synthesize_tracking,
    why_not_better,
)
from pa10_tuning.tracking.problem import Shortfall
from pa10_tuning.tracking.refinement import _refine_and_verify


@pytest.fixture(scope="module")
def bounds(pa10):
    return compute_model_bounds(pa10, options=SamplingOptions(samples=800, seed=0, workers=1, refine_starts=1))


def test_perturbed_arms_scale_the_inertia_and_add_the_payload(pa10):
    arms = perturbed_arms(pa10, payload_kg=2.0)
    q = np.array([0.1, 0.6, 0.0, 1.0, 0.0, 0.5, 0.0])
    nominal = pin.crba(pa10.model, pa10.model.createData(), q)
    armature = np.diag(pa10.model.armature)
    heavier = pin.crba(arms["masses and inertias x1.2"].model, arms["masses and inertias x1.2"].model.createData(), q)
    np.testing.assert_allclose(heavier - armature, 1.2 * (nominal - armature), rtol=1e-10, atol=1e-12)
    loaded = arms["2 kg payload at the flange"].model
    assert sum(i.mass for i in loaded.inertias) == pytest.approx(sum(i.mass for i in pa10.model.inertias) + 2.0)
    assert set(perturbed_arms(pa10, payload_kg=0.0)) == {"masses and inertias x0.8", "masses and inertias x1.2"}


def test_the_pareto_front_keeps_the_undominated_feasible_candidates():
    gains = load_gains("paper_case_b")

    def candidate(rms: float, margin: float, feasible: bool = True) -> Candidate:
        return Candidate({}, gains, feasible, 0.0, rms, rms, 0.0, 0.9, "", {}, margin)

    points = [candidate(1.0, 2.0), candidate(0.8, 1.5), candidate(1.2, 1.9), candidate(0.5, 1.2),
              candidate(0.4, 3.0, feasible=False)]  # fmt: skip
    front = pareto_front(points)
    assert [(c.rms_position_mm, c.uniform_K_gain_margin) for c in front] == [(0.5, 1.2), (0.8, 1.5), (1.0, 2.0)]


def test_case_a_parameters_map_to_per_joint_gains_through_the_inertia(pa10, bounds):
    options = TrackingOptions(case="A", path_configurations=2, domain_configurations=2, robust=False)
    problem = Problem(pa10, bounds, load_task("paper_line"), options)
    gains = problem.gains(np.log([10.0, 30.0, 5.0, 3.0, 2.0]))
    reference = problem.inertia_reference
    np.testing.assert_allclose(gains.Kp[:4], 10.0 * reference[:4])
    np.testing.assert_allclose(gains.Kp[4:], 30.0 * reference[4:])
    np.testing.assert_allclose(gains.Ki, 5.0 * gains.Kp)
    np.testing.assert_allclose(np.diag(gains.K), [3.0, 3.0, 3.0, 2.0, 2.0, 2.0])
    assert gains.location == "controller" and gains.null_space_gain == 2.5


def test_per_joint_parameters_give_each_joint_its_bandwidth_and_integral_ratio(pa10, bounds):
    options = TrackingOptions(case="A", path_configurations=2, domain_configurations=2, robust=False,
                              parametrisation="per-joint")  # fmt: skip
    problem = Problem(pa10, bounds, load_task("paper_line"), options)
    assert len(problem.names) == 16 and problem.names[0] == "omega_1_rad_s" and problem.names[7] == "alpha_1_per_s"
    omega, alpha = np.arange(10.0, 17.0), np.arange(1.0, 8.0)
    gains = problem.gains(np.log(np.concatenate([omega, alpha, [3.0, 2.0]])))
    np.testing.assert_allclose(gains.Kp, omega * problem.inertia_reference)
    np.testing.assert_allclose(gains.Ki, alpha * gains.Kp)
    np.testing.assert_allclose(np.diag(gains.K), [3.0, 3.0, 3.0, 2.0, 2.0, 2.0])
    shared = Problem(pa10, bounds, load_task("paper_line"), dataclasses.replace(options, parametrisation="shared"))
    start = problem.gains(problem.start())  # the same first point as the shared search's
    np.testing.assert_allclose(start.Kp, shared.gains(shared.start()).Kp)
    np.testing.assert_allclose(start.Ki, shared.gains(shared.start()).Ki)


def test_a_search_space_or_optimiser_that_does_not_exist_is_refused_in_one_line():
    from pa10_tuning.errors import InputError

    with pytest.raises(InputError, match="parametrisation"):
        TrackingOptions(case="B", parametrisation="per-joint")  # the drives' PI is given in case B
    with pytest.raises(InputError, match="parametrisation"):
        TrackingOptions(case="A", parametrisation="per-axis")
    with pytest.raises(InputError, match="optimizer"):
        TrackingOptions(optimizer="bfgs")


def test_cma_es_searches_within_its_budget_and_gives_the_same_candidates_again(pa10, bounds):
    from pa10_tuning.tracking.refinement import _search

    task = load_task("paper_line")
    options = TrackingOptions(case="A", path_configurations=1, domain_configurations=1, robust=False,
                              parametrisation="per-joint", optimizer="cma")  # fmt: skip
    runs = []
    for _ in range(2):
        problem = Problem(pa10, bounds, task, options)
        _search(problem, None, problem.start(), 0.3, 30)  # type: ignore[arg-type]
        runs.append(problem)
    first, second = runs
    assert 0 < len(first.history) <= 30 and len(first.history) % 12 == 0  # whole generations of 4 + 3 ln 16 = 12
    assert [c.parameters for c in first.history] == [c.parameters for c in second.history]
    assert len({tuple(c.parameters.values()) for c in first.history}) == len(first.history)  # a spread, not a point


def test_configurations_where_the_full_verification_finds_a_set_short_join_the_constraints(pa10, bounds):
    """Constraint generation: a set that passes the problem's few check configurations but not the full
    verification's margins fails the constraints once those configurations are added, and a candidate of the
    history with that set is re-judged infeasible there."""
    task = load_task("paper_line")
    options = TrackingOptions(case="B", path_configurations=1, domain_configurations=1, robust=False)
    problem = Problem(pa10, bounds, task, options)
    gains = dataclasses.replace(problem.template, K=1.2 * load_gains("paper_case_b").K)
    check = linear.VerifyOptions(case="B", configurations=40, task_configurations=10, lyapunov=False, predict=False)
    full = linear.verify(pa10, gains, task, bounds.domain, check)
    found = _short_of(full)
    assert full.margins["below_requirement"] and found  # the chapter's K x1.2 lacks the default margins somewhere
    # every configuration that falls short joins the checks, not only the worst few
    assert (
        len(found)
        == len(set(full.short().tolist()) | set(full.unstable().tolist()))
        == len(full.margins["below_requirement"])
    )
    for entry in full.margins["below_requirement"]:
        assert entry["gain_margin"] < 2.0 or entry["phase_margin_deg"] < 30.0
    candidate = Candidate({"K_position_per_s": 1.0, "K_orientation_per_s": 1.0}, gains, True, 0.0, 1e-3, 0.5, 1e-3)
    problem.history.append(candidate)
    violation_before = problem.constraints(gains)[0]
    assert problem.add_configurations({"nominal": found}) == len({tuple(q) for q in found})
    assert problem.add_configurations({"nominal": found}) == 0  # known configurations are not added twice
    violation_after, _, reason = problem.constraints(gains)
    assert violation_after > violation_before and "margins below the requirement on the nominal arm" in reason
    assert problem.recheck({"nominal": found}) == 0
    assert not problem.history[-1].feasible and problem.history[-1].rms_position_mm == 0.5  # its simulation stands


def test_the_screen_at_every_configuration_finds_where_the_full_verification_finds_a_set_short(pa10, bounds):
    """A round's screen (ρ and the exact margins at every configuration of the full verification) falls short at
    exactly the configurations where the full verification does, and the search's violation is the sum of the
    screen's per configuration."""
    task = load_task("paper_line")
    options = TrackingOptions(case="B", path_configurations=1, domain_configurations=1, robust=False,
                              verify_configurations=40, verify_path_configurations=10)  # fmt: skip
    problem = Problem(pa10, bounds, task, options)
    gains = dataclasses.replace(problem.template, K=1.3 * load_gains("paper_case_b").K)
    screen = problem.shortfalls(gains, problem.everywhere)["nominal"]
    check = linear.VerifyOptions(case="B", configurations=40, task_configurations=10, lyapunov=False, predict=False)
    full = linear.verify_arms({"nominal": pa10}, gains, task, bounds.domain, check,
                              configurations=problem.verify_set).certificates["nominal"]  # fmt: skip
    expected = {np.round(q, 9).tobytes() for q in _short_of(full)}
    assert expected and len(expected) < problem.verify_set.count  # short somewhere, not everywhere
    assert {np.round(screen.configurations[i], 9).tobytes() for i in screen.short} == expected
    assert all(screen.binding[i] for i in screen.short if not screen.unstable[i])  # each names what binds
    only = {"nominal": list(problem.verify_set.all)}
    assert problem.constraints(gains, only=only)[0] == pytest.approx(float(screen.violation.sum()), rel=1e-12)
    # the violation, computed here from the margins' smallest values: per unstable configuration 10 + 100 (ρ − 1);
    # per stable one and breaking point, the relative shortfalls of the smallest gain and phase margins, + 1e-6 if
    # short
    plants = problem.cache.plants(pa10, np.array(problem.verify_set.all), problem.key)
    loops = linear.close_many(plants, gains)
    radii = np.array([np.max(np.abs(np.linalg.eigvals(loop.A))) for loop in loops])
    stable = np.nonzero(radii < 1.0)[0]
    expected_violation = float(np.sum(10.0 + 100.0 * (radii[radii >= 1.0] - 1.0)))
    points = {"velocity command": [loops[i].breaking_points["velocity command"] for i in stable],
              "drive torque": [plants[i].drive_loop for i in stable]}  # fmt: skip
    for bps in points.values():
        margins = linear.loop_margins(bps, disk=False, confirm=False)
        gain = np.maximum(0.0, 2.0 / margins.smallest_gain - 1.0)
        phase = np.maximum(0.0, 1.0 - margins.smallest_phase / 30.0)
        expected_violation += float(np.sum(gain + phase) + 1e-6 * np.sum((gain > 0) | (phase > 0)))
    assert expected_violation > 0
    assert problem.constraints(gains, only=only)[0] == pytest.approx(expected_violation, rel=1e-9)


def test_a_round_adds_the_worst_configuration_of_each_binding_constraint_first():
    q = np.arange(12.0).reshape(6, 2)
    shortfall = Shortfall(
        q, np.array([0.9, 1.02, 0.9, 0.9, 0.9, 0.8]), np.array([0.5, 0.0, 0.2, 0.7, 0.0, 0.1]),
        ("vc, joint 1, gain", "", "vc, joint 2, phase", "vc, joint 1, gain", "", "vc, joint 2, phase"),
        np.ones(6, dtype=bool),
    )  # fmt: skip
    assert shortfall.short.tolist() == [0, 1, 2, 3, 5]  # unstable (row 1) or short of the margins
    # the unstable one (violation 12), then the worst of joint 1's gain (row 3) and of joint 2's phase (row 2)
    picked = [int(x[0]) // 2 for x in shortfall.worst(3)]
    assert picked == [1, 3, 2]
    assert [int(x[0]) // 2 for x in shortfall.worst(4)] == [1, 3, 2, 0]  # then the next worst overall
    assert len(shortfall.worst(10)) == 5  # never a configuration that passes
    assert "unstable at 1 configuration" in shortfall.reasons(TrackingOptions().margins)[0]


def test_a_round_joins_at_most_its_count_of_the_worst_configurations_to_the_checks(pa10, bounds):
    """Constraint generation: the screen at every configuration finds the set short at many, the round joins the
    worst few (``refinement_configurations``), records how many it found, and the candidate is then infeasible."""
    task = load_task("paper_line")
    options = TrackingOptions(case="B", path_configurations=1, domain_configurations=1, robust=False,
                              verify_configurations=40, verify_path_configurations=10, refinement_rounds=0,
                              refinement_configurations=3, verify_lyapunov=False)  # fmt: skip
    problem = Problem(pa10, bounds, task, options)
    gains = dataclasses.replace(problem.template, K=1.3 * load_gains("paper_case_b").K)
    problem.history.append(Candidate({"K_position_per_s": 1.0, "K_orientation_per_s": 1.0}, gains, True, 0.0, 1e-3,
                                     0.5, 1e-3))  # fmt: skip
    screen = problem.shortfalls(gains, problem.everywhere)["nominal"]
    assert screen.short.size > 3
    outcome = _refine_and_verify(problem, options, None, None, 0.0)  # type: ignore[arg-type]
    entry = outcome.refinement[0]
    assert entry["short_configurations"] == {"nominal": int(screen.short.size)}
    assert entry["configurations_added"] == len(problem.added["nominal"]) == 3
    worst = {np.round(q, 9).tobytes() for q in screen.worst(3)}
    assert {np.round(q, 9).tobytes() for q in problem.added["nominal"]} == worst
    assert not problem.history[0].feasible and outcome.recommended is None


def test_the_evidence_names_the_tightest_loop_and_what_a_faster_set_breaks(pa10, bounds):
    task = load_task("paper_line")
    options = TrackingOptions(case="B", path_configurations=2, domain_configurations=2, robust=False)
    problem = Problem(pa10, bounds, task, options)
    x = np.log([12.0, 10.0])
    best = problem.evaluate(x)
    assert best.feasible
    check = linear.VerifyOptions(case="B", configurations=6, task_configurations=4, lyapunov=False, predict=False)
    verdicts = linear.verify_arms({"nominal": pa10}, best.gains, task, bounds.domain, check)
    evidence = why_not_better(problem, best, verdicts, factor=2.5)
    assert len(problem.history) == 1  # the analysis point is not a candidate
    tight = evidence["tightest"][0]
    assert tight["arm"] == "nominal" and tight["breaking_point"] in ("velocity command", "drive torque")
    assert 1 <= tight["gain_margin_channel"] <= 7 and tight["gain_margin"] > 2.0
    assert evidence["faster_parameters"] == pytest.approx({"K_position_per_s": 30.0, "K_orientation_per_s": 25.0})
    assert not evidence["faster_feasible"] and evidence["faster_reason"]  # K = 30 1/s breaks the margins
    assert "gain margin" in evidence["statement"] and "150 % faster" in evidence["statement"]


@pytest.mark.slow
def test_a_short_case_b_synthesis_recommends_a_healthy_set_and_writes_its_files(pa10, bounds, tmp_path):
    task = load_task("paper_line")
    options = TrackingOptions(case="B", evaluations=8, path_configurations=3, domain_configurations=3,
                              verify_configurations=8, verify_lyapunov=False, refinement_rounds=1,
                              refinement_evaluations=5)  # fmt: skip
    result = synthesize_tracking(pa10, bounds, task, options)
    assert result.recommended is not None and result.recommended.feasible
    summary = result.recommended.summary
    assert summary["success"] and summary["rms_position_error_mm"] < 2.0
    assert result.chapter is not None and result.chapter.rms_position_mm == pytest.approx(0.433, abs=0.01)
    assert "NOT certified" in result.statement and "not searched" in result.statement  # Lyapunov off here
    written = write_tracking_gain_files(result, bounds, task, tmp_path, None, {"rigorous": {"certified": False}})
    names = sorted(p.name for p in written)
    assert names == ["gains.json", "gains.ros2_control.yaml", "gains.yaml"]
    back = load_gains(tmp_path / "gains.yaml")
    np.testing.assert_allclose(back.K, result.recommended.gains.K)
    assert back.location == "drives" and not back.inner_gains_known
    provenance = yaml.safe_load((tmp_path / "gains.yaml").read_text())["provenance"]
    for key in ("frozen_configuration_certificate", "simulation", "perturbed_arms", "proposition1", "case"):
        assert key in provenance, key
    ros2 = yaml.safe_load((tmp_path / "gains.ros2_control.yaml").read_text())
    assert ros2["pa10_rmrc"]["ros__parameters"]["command_interface"] == "velocity"


def test_the_margin_front_synthesizes_once_per_requirement_and_reuses_a_known_point(pa10, bounds):
    from pa10_tuning.sampled_data import MarginRequirement
    from pa10_tuning.tracking.synthesis import FrontPoint, format_front, margin_front

    task = load_task("paper_line")
    options = TrackingOptions(case="B", evaluations=6, path_configurations=2, domain_configurations=2, robust=False,
                              verify_configurations=8, verify_lyapunov=False, refinement_rounds=1,
                              refinement_evaluations=5)  # fmt: skip
    here = synthesize_tracking(pa10, bounds, task, options)
    known = FrontPoint(2.0, 30.0, here)
    points = margin_front(pa10, bounds, task, options, [(1.5, 20.0), (2.0, 30.0)], known=[known])
    assert [(p.gain_margin, p.phase_margin_deg) for p in points] == [(1.5, 20.0), (2.0, 30.0)]
    assert points[1] is known  # not searched again
    loose = points[0].result
    assert loose.options.margins == MarginRequirement(1.5, 20.0) and loose.recommended is not None
    if loose.verdicts is not None:  # its own verification holds it to its own requirement
        gain = min(c.gain_extreme().value for c in loose.verdicts.certificates.values())
        assert gain >= 1.5 or not loose.certified
    table = format_front(points)
    assert "1.5" in table and "20°" in table and table.count("\n") == 3
    document = points[0].to_json()
    assert document["gain_margin"] == 1.5 and document["rms_position_mm"] == loose.recommended.rms_position_mm


def test_cma_es_fits_a_small_budget_and_leaves_numpy_s_global_generator_alone(pa10, bounds):
    from pa10_tuning.tracking.refinement import _search

    task = load_task("paper_line")
    options = TrackingOptions(case="B", path_configurations=1, domain_configurations=1, robust=False,
                              optimizer="cma", seed=50_000)  # fmt: skip
    problem = Problem(pa10, bounds, task, options)
    np.random.seed(123)
    first = np.random.rand()
    _search(problem, None, problem.start(), 0.3, 5)  # type: ignore[arg-type]  # below cma's population of 6
    second = np.random.rand()
    np.random.seed(123)
    assert (np.random.rand(), np.random.rand()) == (first, second)  # the global stream was neither used nor reseeded
    assert 2 <= len(problem.history) <= 5  # one generation cut to the budget
