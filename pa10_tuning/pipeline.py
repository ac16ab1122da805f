"""The one-command pipeline: bounds → certify → tune → simulate → gain files → report.

``pa10-tune run`` computes every stage for one robot and task, saves each stage's result in the
output folder, collects the numbers the report needs in ``results.json`` and renders the report from
that file (``pa10-tune report --from DIR`` re-renders without recomputing). The same inputs and seed
give the same numbers.

Gain sets assessed: the chapter's Case A and B sets (for the PA10 models only) and the synthesized
sets. Simulations: Case A without friction and with the HuMAnS placeholder viscous friction, Case B
(the chapter's sets), the recommended synthesized set in torque mode, and the continuous-time ideal
loop for the certified synthesized set.

The run ends with one answer (:func:`pa10_tuning.recommendation.recommend`, ``results.json``'s
``recommendation``): the set to load, written as ``gains/gains.yaml`` (a copy of its files, none when no set is
certified), which the report opens with and the console's last lines name. The other sets keep names that say
what they are (``gains/tracking_case_a/``, ``gains/proposition1_implementable.yaml``, ...).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .architecture import ARCHITECTURES, check_architecture
from .bounds import ConfigurationDomain, ModelBounds, SamplingOptions, compute_model_bounds
from .certificates.per_axis import assess_loops
from .certificates.proposition1 import CertificateOptions, certify
from .cluster import Cluster, describe_executor, executor_for
from .drive_model import arm_drives
from .errors import InputError
from .fileio import check_output_folder, jsonable, output_under, package_versions, write_atomic, write_json_atomic
from .gainfiles import LOAD_FILES, write_gain_files, write_loaded_gain_files
from .gains import GainSet, load_gains
from .recommendation import label_of, perturbed_flag, recommend, verified_envelope
from .robot import Robot, load_robot
from .simulation import DEFAULT_ENGINE, SimulationOptions, simulate
from .synthesis import SynthesisOptions, SynthesizedSet, synthesize
from .task import Task, check_duration, load_task, task_from_dict
from .taskfit import check_fits, make_task

RESULTS_SCHEMA = "pa10_tuning.run"
#: The campaign's uncertainty file for an arm without one of its own (ranges relative to the model).
GENERIC_UNCERTAINTY = "generic_default"
#: Viscous friction placeholders of HuMAnS (docs/model.md §3.5), for the damped Case A run.
PLACEHOLDER_VISCOUS_NM_S_PER_RAD = (10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 2.0)


@dataclass(frozen=True)
class PipelineOptions:
    """Inputs of ``pa10-tune run``.

    Attributes:
        robot: Robot name or path (default the PA10-7CE).
        tip_frame: Controlled frame, overriding the sidecar's (None: the sidecar's or the URDF's last).
        task: Task file or shipped name; None: ``paper_line`` when it fits the robot, else a task written
            for the robot by :func:`pa10_tuning.taskfit.make_task` (saved as ``task.yaml`` in the output).
        out_dir: Output folder; default ``reports/<robot>/``.
        samples, seed: Bounds sampling.
        workers: Processes of the bounds sampling, and worker processes of the run's Dask cluster (None: one per
            core; 1: the tracking syntheses and verifications run in this process).
        scheduler: Address of a running Dask scheduler (``tcp://host:port``) for the tracking syntheses, the
            verifications and the campaign (None: a local cluster of ``workers`` processes).
        duration_s: Simulated time; default the task's duration.
        progress: Print a line per stage (and the bounds progress bar on a terminal).
        campaign_runs: Runs of the robustness campaign, shared evenly by the recommended sets (0: no campaign).
        uncertainty: Uncertainty file of the campaign; default the shipped ``<robot>_default`` when there is one.
        engine: Engine of the simulations: ``compiled``, ``fast`` or ``reference``
            (:mod:`pa10_tuning.simulation.engines`).
        tracking_evaluations: Candidates of each tracking synthesis (0: no tracking synthesis).
        verify_configurations: Domain configurations of the frozen-configuration certificates (a fifth as many,
            at least 4, along the task's path; the default is ``pa10-tune verify``'s 500 + 100), on every arm.
        verify_lyapunov: Search their common Lyapunov functions (without, none certifies).
        tracking_refinement_rounds: Constraint-generation rounds of each tracking synthesis (each screens the best
            candidate at every verification configuration of the four arms, adds the worst where it falls short, and
            searches again with a third of ``tracking_evaluations``).
        architectures: Case A's inner loops tuned side by side (:data:`~pa10_tuning.architecture.ARCHITECTURES`),
            each a set of its own, ranked in the report.
        parametrisation: Case A's search space: ``auto`` (the default, :data:`RUN_PARAMETRISATIONS`), ``shared``
            or ``per-joint`` for every inner loop.
        margin_front: The margin requirements ``(gain margin, phase margin [deg])`` each case A architecture is
            also tuned under, besides the default 2 / 30°: the report's margin front, what each costs.
    """

    robot: str = "pa10_7ce"
    tip_frame: str | None = None
    task: str | None = None
    out_dir: str | Path | None = None
    samples: int = 100_000
    seed: int = 0
    workers: int | None = None
    scheduler: str | None = None
    duration_s: float | None = None
    progress: bool = True
    campaign_runs: int = 400
    uncertainty: str | None = None
    engine: str = DEFAULT_ENGINE
    tracking_evaluations: int = 60
    verify_configurations: int = 500
    verify_lyapunov: bool = True
    tracking_refinement_rounds: int = 12
    architectures: tuple[str, ...] = ARCHITECTURES
    parametrisation: str = "auto"
    margin_front: tuple[tuple[float, float], ...] = ((1.5, 20.0), (2.5, 40.0))

    def __post_init__(self) -> None:
        from .cluster import check_workers
        from .simulation import check_engine

        check_workers(self.workers)
        if self.parametrisation not in ("auto", "shared", "per-joint"):
            raise InputError("parametrisation", self.parametrisation, "auto, shared or per-joint")

        if isinstance(self.campaign_runs, bool) or not isinstance(self.campaign_runs, int) or self.campaign_runs < 0:
            raise InputError("runs", self.campaign_runs, "a whole number of campaign runs >= 0 (0: no campaign)")
        if self.duration_s is not None:
            check_duration(self.duration_s, "duration_s")
        check_engine(self.engine)
        rounds = self.tracking_refinement_rounds
        if isinstance(rounds, bool) or not isinstance(rounds, int) or rounds < 0:
            raise InputError("tracking_refinement_rounds", rounds, "a whole number of rounds >= 0")
        if not self.architectures or any(a not in ARCHITECTURES for a in self.architectures):
            raise InputError("architectures", list(self.architectures), "one or more of " + ", ".join(ARCHITECTURES))
        for gain_margin, phase_margin in self.margin_front:
            if (gain_margin, phase_margin) == (2.0, 30.0):
                raise InputError(
                    "margin_front",
                    f"{gain_margin:g}:{phase_margin:g}",
                    "requirements other than 2:30, the run's own (its sets are that point of the front)",
                )


class _Stages:
    """Prints one line per stage with its wall time."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.enabled, self.index = total, enabled, 0

    def run(self, name: str, work: Callable[[], Any]) -> Any:
        self.index += 1
        started = time.perf_counter()
        if self.enabled:
            print(f"[{self.index}/{self.total}] {name} ...", flush=True)
        result = work()
        if self.enabled:
            print(f"[{self.index}/{self.total}] {name}: done in {time.perf_counter() - started:.1f} s", flush=True)
        return result


def _is_pa10(robot: Robot) -> bool:
    return robot.name.startswith("pa10") and robot.n_joints == 7 and robot.task_dim == 6


def _task_for(robot: Robot, task: str | None, out: Path) -> tuple[Task, dict[str, Any] | None]:
    """The task file given, else ``paper_line`` when it fits the robot, else one written for the robot.

    Returns:
        The task and, for a task written here, its document, to be saved as ``out/task.yaml`` once every
        other input has been checked.
    """
    if task is not None:
        return load_task(task), None
    default = load_task("paper_line")
    if robot.name in default.fits:
        return default, None
    document, _ = make_task(robot)
    return task_from_dict(document, source=str(out / "task.yaml")), document


def run_pipeline(options: PipelineOptions | None = None) -> Path:
    """Run every stage; return the output folder (which holds ``results.json`` and the report)."""
    from .report import render_report

    options = options or PipelineOptions()
    started = time.perf_counter()
    robot = load_robot(options.robot, tip_frame=options.tip_frame)
    out = Path(options.out_dir) if options.out_dir is not None else output_under("reports", robot.name)
    # Every input and option is checked before the first stage: a bad one costs no computation and leaves no file.
    check_output_folder(
        out, "out_dir", ("bounds.json", "results.json", "report.html", "report.pdf", "task.yaml"),
        ("certificates", "gains", "sim", "campaign"),
    )  # fmt: skip
    task, written_task = _task_for(robot, options.task, out)
    task_fit = check_fits(robot, task)  # before any work: a task for another arm is refused here
    sampling = SamplingOptions(options.samples, options.seed, workers=options.workers, progress=options.progress)
    if options.tracking_evaluations:
        for architecture in options.architectures:
            _tracking_options(options, "A", architecture, robot).for_arm(arm_drives(robot).settings.velocity_period_s)
    uncertainty = _campaign_uncertainty(robot, options) if options.campaign_runs else None
    if written_task is not None:
        import yaml

        write_atomic(out / "task.yaml", yaml.safe_dump(written_task, sort_keys=False, allow_unicode=True, width=110))
    tracking_stages = 3 if options.tracking_evaluations else 0
    stages = _Stages((8 if options.campaign_runs else 7) + tracking_stages, options.progress)
    results: dict[str, Any] = {
        "schema": RESULTS_SCHEMA,
        "schema_version": 1,
        "inputs": {
            "robot": robot.provenance() | {"sources": robot.sources, "assumptions": dict(robot.assumptions)},
            "task": task.describe() | {"fit": task_fit.to_json()},
            "samples": options.samples,
            "seed": options.seed,
            "duration_s": options.duration_s,
            "campaign_runs": options.campaign_runs,
        },
        "versions": package_versions(
            ("pa10-tuning", "pin", "numpy", "scipy", "casadi", "cvxpy", "clarabel", "control", "matplotlib")
        ),
    }

    drives = arm_drives(robot)  # the arm's cabinet: its drives, limits and wire (docs/drives.md)
    results["drives"] = drives.as_dict() | {"description": drives.describe()}

    bounds: ModelBounds = stages.run(
        "bounds", lambda: compute_model_bounds(robot, ConfigurationDomain.for_robot(robot), sampling)
    )
    bounds_path = bounds.save(out / "bounds.json")
    results["bounds"] = bounds.to_json()

    chapter_sets = {name: load_gains(name) for name in ("paper_case_a", "paper_case_b")} if _is_pa10(robot) else {}
    results["chapter_gains"] = {name: gains.to_dict() for name, gains in chapter_sets.items()}

    def certify_chapter() -> dict[str, Any]:
        table: dict[str, Any] = {}
        for name, gains in chapter_sets.items():
            table[name] = {
                mode: certify(bounds, task, gains, CertificateOptions(mode=mode), robot).to_json()
                for mode in ("rigorous", "paper")
            }
        return table

    results["certificates"] = stages.run("certify the chapter's gain sets", certify_chapter)
    for name, modes in results["certificates"].items():
        for mode, document in modes.items():
            write_json_atomic(out / "certificates" / f"{name}_{mode}.json", document)

    synthesis = stages.run("tune (synthesis)", lambda: synthesize(bounds, task, SynthesisOptions()))
    results["synthesis"] = synthesis.to_json()
    written = write_gain_files(synthesis, bounds, task, out / "gains", bounds_path, write_certified=True)
    results["gain_files"] = [str(p.relative_to(out)) for p in written]

    def assess() -> dict[str, Any]:
        low, high = bounds.joint_inertia_range()
        table = {}
        for name, gains in chapter_sets.items():
            Kp, Ki = gains.joint_gains(robot.n_joints) if gains.inner_gains_known else (None, None)
            table[name] = assess_loops(
                gains.K, Kp, Ki, low, high, gains.controller_period_s, gains.inner_period_s
            ).to_json()
        for label, item in _synthesized(synthesis).items():
            table[label] = item.sampled_data.to_json()
        return table

    results["sampled_data"] = stages.run("sampled-data checks", assess)

    def certify_synthesized() -> dict[str, Any]:
        return {
            label: {
                mode: certify(bounds, task, item.gains, CertificateOptions(mode=mode), robot).to_json()
                for mode in ("rigorous", "paper")
            }
            for label, item in _synthesized(synthesis).items()
        }

    results["certificates"].update(stages.run("certify the synthesized sets", certify_synthesized))

    def run_simulations() -> dict[str, Any]:
        runs: dict[str, tuple[GainSet, SimulationOptions, Any]] = {}
        duration = options.duration_s
        if chapter_sets:
            runs["case_a"] = (chapter_sets["paper_case_a"], SimulationOptions(case="A", duration_s=duration), None)
            runs["case_a_viscous"] = (
                chapter_sets["paper_case_a"],
                SimulationOptions(case="A", duration_s=duration, viscous_Nm_s_per_rad=PLACEHOLDER_VISCOUS_NM_S_PER_RAD),
                None,
            )
            runs["case_b"] = (chapter_sets["paper_case_b"], SimulationOptions(case="B", duration_s=duration), None)
            runs = {name: (g, replace(o, engine=options.engine), c) for name, (g, o, c) in runs.items()}
        synthesized = _synthesized(synthesis)
        if "prop1_implementable" in synthesized:  # in torque mode on the arm's emulated cabinet
            recommended_options = SimulationOptions(case="A", duration_s=duration, engine=options.engine)
            runs["prop1_implementable"] = (synthesized["prop1_implementable"].gains, recommended_options, None)
        if "prop1_certified" in synthesized:
            item = synthesized["prop1_certified"]
            runs["prop1_certified_ideal"] = (
                item.gains,
                SimulationOptions(case="ideal", duration_s=duration),
                item.certificate,
            )
        summaries = {}
        for name, (gains, sim_options, certificate) in runs.items():
            result = simulate(robot, gains, task, sim_options, certificate)
            result.save(out / "sim" / name)
            summaries[name] = _summary(result, out) | {"gains": gains.name, "log": f"sim/{name}/log.npz"}
        return summaries

    results["simulations"] = stages.run("simulate", run_simulations)
    # one cluster for the stages that spread (none started when they have nothing to do: another arm, no campaign)
    spread = options.tracking_evaluations or (options.campaign_runs and uncertainty is not None)
    with executor_for(options.workers if spread else 1, options.scheduler if spread else None) as executor:
        _tracking_stages(results, stages, robot, bounds, bounds_path, task, chapter_sets, options, out, executor,
                         uncertainty)  # fmt: skip
    results["recommendation"] = recommend(results)
    results["gain_files"] += _write_loaded(results["recommendation"], out)
    results["wall_time_s"] = {"compute": time.perf_counter() - started}
    write_json_atomic(out / "results.json", jsonable(results))
    stages.run("report (HTML and PDF)", lambda: render_report(out))
    return out


def _tracking_stages(
    results: dict[str, Any], stages: _Stages, robot: Robot, bounds: ModelBounds, bounds_path: Path, task: Any,
    chapter_sets: dict[str, GainSet], options: PipelineOptions, out: Path, executor: Any, uncertainty: Any,
) -> None:  # fmt: skip
    """The stages that spread over the run's executor (:mod:`pa10_tuning.cluster`): the tracking syntheses of both
    cases and their verification on every arm, the chapter's sets verified on every arm, the recommended sets'
    Proposition 1 verdicts and runs, and the robustness campaign; their results go into ``results``."""
    recommended: dict[str, tuple[GainSet, str]] = {}
    if options.tracking_evaluations:
        architectures = ", ".join(options.architectures)
        count = len(options.margin_front)
        front = f", its margin front ({count} more per architecture)" if count else ""
        results["tracking"], chapter_verdicts, results["margin_fronts"] = stages.run(
            f"tune for tracking (case A: {architectures}; case B){front}, and verify them and the chapter's sets on "
            f"every arm, on {describe_executor(executor)}",
            lambda: _tracking(robot, bounds, bounds_path, task, options, out, executor, chapter_sets),
        )
        results["verify"] = {name: v["nominal"] for name, v in chapter_verdicts.items()}
        results["verify_arms"] = {name: v["arms"] for name, v in chapter_verdicts.items()}
        for key, document in results["tracking"].items():
            label = label_of(key)
            results["gain_files"] += document.get("gain_files", [])
            if document.get("recommended_gains"):
                recommended[label] = (load_gains(out / document["gain_files"][0]), document["case"])
            if document.get("verify"):
                results["verify"][label] = document["verify"]
                results["verify_arms"][label] = document.get("arms")

        def certify_recommended() -> dict[str, Any]:
            table: dict[str, Any] = {}
            for label, (gains, _) in recommended.items():
                table[label] = {}
                for mode in ("rigorous", "paper"):
                    document = certify(bounds, task, gains, CertificateOptions(mode=mode), robot).to_json()
                    document["provenance"]["gains_source"] = _in_run(document["provenance"].get("gains_source"), out)
                    table[label][mode] = document
            return table

        results["certificates"].update(stages.run("certify the recommended sets (Proposition 1)", certify_recommended))
        results["simulations"].update(
            stages.run(
                "simulate the recommended sets, nominal and perturbed",
                lambda: _simulate_sets(robot, task, chapter_sets, recommended, options, out),
            )
        )
        results["sets"] = _set_table(results)
    if options.campaign_runs:
        campaign_sets = dict(recommended)
        envelopes = {label: verified_envelope(results, label) for label in campaign_sets}
        results["campaigns"] = stages.run(
            f"robustness campaign ({options.campaign_runs} runs shared by the recommended sets)",
            lambda: _campaigns(robot, task, campaign_sets, options, out, uncertainty, envelopes, executor),
        )


def _tracking(
    robot: Robot, bounds: ModelBounds, bounds_path: Path, task: Any, options: PipelineOptions, out: Path,
    executor: Any = None, chapter_sets: dict[str, GainSet] | None = None,
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:  # fmt: skip
    """The tracking synthesis of every architecture (case A with each inner loop of ``options.architectures``, case
    B) and of case A's margin front, side by side on ``executor``; the sets' gain files and Proposition 1 verdicts;
    beside them, on the same workers, the verification of ``chapter_sets`` on every arm
    (:func:`_verify_chapter_set`). Returns the syntheses' documents by key (``A``, ``A:scheduled``, ``B``), the
    chapter's sets' verdicts by name, and each case A architecture's margin front (its points in the order of the
    gain margins)."""
    from .gainfiles import write_tracking_gain_files
    from .sampled_data import MarginRequirement
    from .tracking.synthesis import FrontPoint, synthesize_cases

    documents = {}
    report = (lambda line: print(f"    {line}", flush=True)) if options.progress else None
    main = [_tracking_options(options, "A", a, robot) for a in options.architectures]
    main.append(_tracking_options(options, "B", robot=robot))
    front = [replace(o, margins=MarginRequirement(gm, pm)) for o in main if o.case == "A"
             for gm, pm in options.margin_front]  # fmt: skip
    chapter = list((chapter_sets or {}).items())
    beside = [(_verify_chapter_set, (robot, bounds, task, name, gains, options.verify_configurations,
                                     options.verify_lyapunov)) for name, gains in chapter]  # fmt: skip
    verdicts: list[Any] = []
    results = synthesize_cases(robot, bounds, task, main + front, executor, report, bar=options.progress,
                               beside=beside, beside_results=verdicts)  # fmt: skip
    fronts: dict[str, Any] = {}
    for result in results:
        if result.options.case != "A":
            continue
        point = FrontPoint(result.options.margins.gain_margin, result.options.margins.phase_margin_deg, result)
        fronts.setdefault(result.options.architecture, []).append(point)
    fronts = {architecture: [p.to_json() for p in sorted(points, key=lambda p: p.gain_margin)]
              for architecture, points in fronts.items() if len(points) > 1}  # fmt: skip
    for result in results[: len(main)]:
        document = result.to_json()
        if result.recommended is not None:
            proposition1 = {}
            for mode in ("rigorous", "paper"):
                c = certify(bounds, task, result.recommended.gains, CertificateOptions(mode=mode), robot)
                proposition1[mode] = {"certified": c.certified, "verdict": c.verdict, "gamma_gap": c.gap}
            folder = out / "gains" / result.options.name
            written = write_tracking_gain_files(result, bounds, task, folder, bounds_path, proposition1)
            document["gain_files"] = [str(p.relative_to(out)) for p in written]
            document["proposition1"] = proposition1
        documents[result.options.key] = document
    return documents, {name: v for (name, _), v in zip(chapter, verdicts, strict=True)}, fronts


def _in_run(path: str | None, out: Path) -> str | None:
    """``path`` relative to the run folder when it lies inside it (the folder moves whole), else as it is."""
    if path and Path(path).resolve().is_relative_to(out.resolve()):
        return str(Path(path).resolve().relative_to(out.resolve()))
    return path


def _summary(result: Any, out: Path) -> dict[str, Any]:
    """A simulation's summary for results.json, the gain file it names relative to the run folder when inside."""
    summary = dict(result.summary)
    inputs = summary.get("inputs")
    if inputs:
        summary["inputs"] = inputs | {"gains": inputs["gains"] | {"source": _in_run(inputs["gains"]["source"], out)}}
    return summary


#: ``run``'s case A search space per inner loop (``parametrisation="auto"``): a bandwidth and an integral ratio
#: per joint where the fixed PI's loop varies with the joint's own inertia range over D_q (``pi``, ``pi+gravity``);
#: one bandwidth for the arm's joints and one for the wrist's where the law divides that range out (``scheduled``;
#: the README compares both on each law).
RUN_PARAMETRISATIONS = {"pi": "per-joint", "pi+gravity": "per-joint", "scheduled": "shared"}


def _parametrisation(choice: str, case: str, architecture: str) -> str:
    if case != "A":
        return "shared"
    return RUN_PARAMETRISATIONS[architecture] if choice == "auto" else choice


def _tracking_options(options: PipelineOptions, case: str, architecture: str = "pi", robot: Robot | None = None) -> Any:
    """The tracking synthesis of one case and inner loop in ``run``; case A's PI at the arm's torque-frame period
    (its sidecar's ``drives.torque_mode_period_s``; default the RMRC's, the chapter's 10 ms)."""
    from .tracking import TrackingOptions

    inner = arm_drives(robot).torque_mode_period_s if robot is not None and case == "A" else None
    return TrackingOptions(
        case=case,  # type: ignore[arg-type]
        architecture=check_architecture(architecture),
        parametrisation=_parametrisation(options.parametrisation, case, architecture),
        evaluations=options.tracking_evaluations, engine=options.engine, seed=options.seed,
        verify_configurations=options.verify_configurations, verify_path_configurations=_path_count(options),
        verify_lyapunov=options.verify_lyapunov,
        refinement_rounds=options.tracking_refinement_rounds, inner_period_s=inner,
    )  # fmt: skip


def _campaign_uncertainty(robot: Robot, options: PipelineOptions) -> Any:
    """The campaign's uncertainty model, loaded and checked against the robot (None: no campaign can run)."""
    from .uncertainty import load_uncertainty, shipped_uncertainty_names

    name = options.uncertainty or f"{robot.name}_default"
    if options.uncertainty is None and name not in shipped_uncertainty_names():
        name = "pa10_default" if _is_pa10(robot) else GENERIC_UNCERTAINTY
    uncertainty = load_uncertainty(name)
    uncertainty.check_robot(robot)
    return uncertainty


def _path_count(options: PipelineOptions) -> int:
    """Path configurations of the frozen-configuration certificates."""
    return max(4, options.verify_configurations // 5)


def _verify_chapter_set(
    robot: Robot, bounds: ModelBounds, task: Any, name: str, gains: GainSet, configurations: int,
    lyapunov: bool = True,
) -> dict[str, Any]:  # fmt: skip
    """The frozen-configuration certificate of one of the chapter's sets (Case A in torque mode, Case B in velocity
    mode) on every arm the recommended sets are verified on, in one process (a piece of work beside the tracking
    synthesis): ``{"nominal": certificate JSON, "arms": verdicts}``."""
    from .certificates.linear import VerifyOptions, verify_arms
    from .tracking import every_arm

    case = "A" if name == "paper_case_a" else "B"
    options = VerifyOptions(
        case=case,  # type: ignore[arg-type]
        configurations=configurations, task_configurations=max(4, configurations // 5), lyapunov=lyapunov,
    )  # fmt: skip
    verdicts = verify_arms(every_arm(robot), gains, task, bounds.domain, options)
    nominal = verdicts.nominal
    return {"nominal": None if nominal is None else nominal.to_json(), "arms": verdicts.to_json()}


#: What an earlier version named Proposition 1's certified, not implementable set (now
#: :data:`~pa10_tuning.gainfiles.CERTIFIED_ONLY_FILE`): removed from a run folder it is rewritten into.
LEGACY_CERTIFIED_ONLY_FILE = "gains.certified_not_implementable.yaml"


#: The perturbed arm of the summary's "perturbed RMS": masses and inertias x1.2 and a 2 kg flange payload.
PERTURBED_LABEL = "masses and inertias x1.2 with a 2 kg payload at the flange"


def _perturbation(robot: Robot) -> Any:
    """The perturbation of the summary's perturbed arm (:data:`PERTURBED_LABEL`)."""
    from .uncertainty import Perturbation

    n = robot.n_joints
    return Perturbation(
        mass_scale=np.full(n, 1.2), com_offset_m=np.zeros((n, 3)), inertia_scale=np.full(n, 1.2),
        payload_mass_kg=2.0, payload_com_m=np.array([0.0, 0.0, 0.05]),
        viscous_Nm_s_per_rad=robot.viscous_friction_Nm_s_per_rad, coulomb_Nm=robot.coulomb_friction_Nm,
        angle_quantum_rad=0.0, velocity_noise_rad_s=0.0, period_jitter_s=0.0, lost_frame_probability=0.0,
        start_offset_rad=np.zeros(n),
    )  # fmt: skip


def perturbed_model_hash(nominal_hash: str, arm: Robot) -> str:
    """``sha256:`` of a perturbed arm's model: the nominal model's hash followed by the dynamic parameters of
    every body (mass, first moments, inertia, Pinocchio's order) and the friction the plant runs with."""
    import hashlib

    digest = hashlib.sha256(nominal_hash.encode("ascii"))
    for joint in range(1, arm.model.njoints):
        digest.update(np.asarray(arm.model.inertias[joint].toDynamicParameters(), dtype="<f8").tobytes())
    for friction in (arm.viscous_friction_Nm_s_per_rad, arm.coulomb_friction_Nm):
        digest.update(np.asarray(friction, dtype="<f8").tobytes())
    return "sha256:" + digest.hexdigest()


def _simulate_sets(
    robot: Robot, task: Any, chapter: dict[str, GainSet], recommended: dict[str, tuple[GainSet, str]],
    options: PipelineOptions, out: Path,
) -> dict[str, Any]:  # fmt: skip
    """The recommended sets on the nominal arm, and every set of the summary on the perturbed arm (each perturbed
    run's summary records the perturbation and the perturbed model's hash), and the recommended case A set of the
    chapter's inner loop (``pi``) with the HuMAnS placeholder viscous friction, as the chapter's Case A is run."""
    perturbation = _perturbation(robot)
    perturbed = perturbation.apply(robot)
    perturbed_hash = perturbed_model_hash(robot.model_hash, perturbed)
    runs: dict[str, tuple[Robot, GainSet, str, tuple[float, ...] | None]] = {}
    for label, (gains, case) in recommended.items():
        runs[label] = (robot, gains, case, None)
        if label == "recommended_a" and _is_pa10(robot):  # the HuMAnS placeholder is the PA10's
            runs[f"{label}_viscous"] = (robot, gains, case, PLACEHOLDER_VISCOUS_NM_S_PER_RAD)
        runs[f"{label}_perturbed"] = (perturbed, gains, case, None)
    for name, gains in chapter.items():
        runs[f"{'case_a' if name == 'paper_case_a' else 'case_b'}_perturbed"] = (
            perturbed,
            gains,
            "A" if name == "paper_case_a" else "B",
            None,
        )
    summaries = {}
    for name, (arm, gains, case, viscous) in runs.items():
        sim_options = SimulationOptions(case=case, duration_s=options.duration_s, engine=options.engine,  # type: ignore[arg-type]
                                        viscous_Nm_s_per_rad=viscous)  # fmt: skip
        # the perturbed arm runs with the nominal arm as the controller's model (pi+gravity, scheduled)
        result = simulate(arm, gains, task, sim_options, model=robot)
        if name.endswith("_perturbed"):
            result = _on_perturbed_arm(result, perturbation, robot.model_hash, perturbed_hash)
        result.save(out / "sim" / name)
        summary = _summary(result, out) | {"gains": gains.name, "log": f"sim/{name}/log.npz"}
        summaries[name] = summary
    return summaries


def _on_perturbed_arm(result: Any, perturbation: Any, nominal_hash: str, perturbed_hash: str) -> Any:
    """``result`` whose summary says which arm it ran on: the label, the perturbation applied, the perturbed model's
    hash in place of the nominal one (kept as ``nominal_model_hash``)."""
    from .simulation import SimulationResult

    summary = dict(result.summary)
    inputs = dict(summary.get("inputs") or {})
    if "robot" in inputs:
        inputs["robot"] = inputs["robot"] | {"model_hash": perturbed_hash, "nominal_model_hash": nominal_hash}
    summary |= {"inputs": inputs, "arm": PERTURBED_LABEL, "perturbation": jsonable(perturbation.as_row())}
    return SimulationResult(result.log, summary, result.wire)


def summary_sets(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """The sets of the summary, ``(label, run, case)``: the chapter's A and B, then every tracking synthesis'
    recommended set (case A with each of its inner loops, case B)."""
    sets = [("paper_case_a", "case_a", "A"), ("paper_case_b", "case_b", "B")]
    for key, document in (results.get("tracking") or {}).items():
        sets.append((label_of(key), label_of(key), document.get("case", key[0])))
    return sets


def _mm(value: float | None) -> float | None:
    return None if value is None else 1e3 * value


def _cycle_frequency(cycle: dict[str, Any]) -> float | None:
    """The dominant frequency [Hz] of the worst joint of a detected limit cycle."""
    if not cycle.get("detected"):
        return None
    joints = cycle["joints"]
    worst = max(joints, key=lambda j: cycle["oscillation_rms_rad_s"][j - 1])
    return float(cycle["dominant_frequency_Hz"][worst - 1])


def _set_table(results: dict[str, Any]) -> dict[str, Any]:
    """One row per gain set of the summary (the chapter's A and B, the recommended A and B)."""
    rows = {}
    for label, run, case in summary_sets(results):
        simulation = results["simulations"].get(run)
        if simulation is None:
            continue
        perturbed = results["simulations"].get(f"{run}_perturbed", {})
        viscous = results["simulations"].get(f"{run}_viscous")
        verify = results.get("verify", {}).get(label) or {}
        arms = results.get("verify_arms", {}).get(label) or {}
        proposition1 = results["certificates"].get(label, {}).get("rigorous", {})
        cycle = simulation.get("limit_cycle") or {}
        rows[label] = {
            "case": case,
            "architecture": (simulation.get("inner_loop") or {}).get("architecture", "pi"),
            "simulation": run,
            "success": simulation.get("success"),
            "ended": simulation.get("ended"),
            "flags": simulation.get("flags", []),
            "rms_position_error_mm": simulation.get("rms_position_error_mm"),
            "rms_orientation_error_rad": simulation.get("rms_orientation_error_rad"),
            "peak_position_error_after_settling_mm": _mm(simulation.get("peak_position_error_after_settling_m")),
            "peak_orientation_error_after_settling_rad": simulation.get("peak_orientation_error_after_settling_rad"),
            "torque_saturation_share": simulation.get("torque_saturation_share"),
            "limit_cycle": bool(cycle.get("detected")),
            "limit_cycle_frequency_Hz": _cycle_frequency(cycle),
            "verify_certified": arms.get("certified_on_every_arm") if arms else None,
            "verify_certified_nominal": verify.get("certified"),
            "verify_arms": {name: arm.get("certified") for name, arm in (arms.get("arms") or {}).items()},
            "verify_configurations": (verify.get("configurations") or {}),
            "verify_spectral_radius": (verify.get("spectral_radius") or {}).get("max"),
            "verify_lyapunov_rho": (verify.get("common_lyapunov") or {}).get("rho"),
            "predicted_peak_position_mm": _mm((verify.get("predicted_peak_error") or {}).get("position_m")),
            "proposition1_certified": proposition1.get("certified"),
            "proposition1_gamma_gap": proposition1.get("gamma_gap"),
            "viscous": None
            if viscous is None
            else {
                "simulation": f"{run}_viscous",
                "success": viscous.get("success"),
                "flags": viscous.get("flags", []),
                "rms_position_error_mm": viscous.get("rms_position_error_mm"),
                "torque_saturation_share": viscous.get("torque_saturation_share"),
                "limit_cycle": bool((viscous.get("limit_cycle") or {}).get("detected")),
            },
            "perturbed_rms_position_error_mm": perturbed.get("rms_position_error_mm"),
            "perturbed_success": perturbed.get("success"),
            "perturbed_beyond_certified": perturbed_flag(
                arms.get("certified_on_every_arm") if arms else None,
                verified_envelope(results, label)["payload_kg"],
                float((perturbed.get("perturbation") or {}).get("payload_mass_kg", 2.0)),
            )
            if perturbed
            else None,
        }
    return rows


def _campaigns(
    robot: Robot, task: Any, sets: dict[str, tuple[GainSet, str]], options: PipelineOptions, out: Path,
    uncertainty: Any, envelopes: dict[str, dict[str, Any]], executor: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """The robustness campaign of each recommended set, with how many of its runs drew an arm beyond what the set
    was verified on (``envelopes``, :func:`~pa10_tuning.recommendation.verified_envelope`); a note instead where
    none can run."""
    from .campaign import CampaignInputs, CampaignSpec, read_table, run_campaign

    if uncertainty is None:
        return {"note": f"no campaign: the emulated cabinet is the PA10's, and {robot.name} is not a PA10"}
    results: dict[str, Any] = {}
    per_set = max(1, options.campaign_runs // max(1, len(sets)))
    for label, (gains, case) in sets.items():
        spec = CampaignSpec(
            runs=per_set, case=case, duration_s=options.duration_s, seed=options.seed, engine=options.engine,
        )  # fmt: skip
        inputs = CampaignInputs(robot, gains, task, uncertainty, spec)
        inputs.check()
        folder = out / "campaign" / label
        if folder.exists():
            import shutil

            shutil.rmtree(folder)  # a run rewrites its folder: an older campaign there is replaced
        if options.progress:
            print(f"    campaign of {label} (case {case}, {gains.name}): {per_set} runs", flush=True)
        cluster = executor if isinstance(executor, Cluster) else None
        summary = run_campaign(inputs, folder, workers=options.workers, scheduler=options.scheduler,
                               progress=options.progress, cluster=cluster)  # fmt: skip
        results[label] = {
            "folder": f"campaign/{label}", "gains": gains.name, "summary": summary,
            "beyond_certified": beyond_envelope(read_table(folder), envelopes.get(label)),
        }  # fmt: skip
    return results


def beyond_envelope(table: dict[str, np.ndarray], envelope: dict[str, Any] | None) -> dict[str, Any] | None:
    """How many runs of a campaign table drew an arm beyond what the set was verified on: a payload above the
    verified one, or a link's mass or inertia factor outside the verified range (and how many of them succeeded).
    None without an envelope."""
    if envelope is None:
        return None
    low, high = envelope["mass_scale"]
    payload = envelope["payload_kg"]
    scales = [table[c] for c in table if c.startswith(("mass_scale_", "inertia_scale_"))]
    outside = np.zeros(len(table["run"]), dtype=bool)
    for column in scales:
        outside |= (column < low - 1e-12) | (column > high + 1e-12)
    heavier = table["payload_mass_kg"] > payload + 1e-12
    beyond = outside | heavier
    success = np.asarray(table["success"], dtype=bool)
    return {
        "verified": {"mass_and_inertia_scale": [low, high], "payload_kg": payload},
        "runs": int(beyond.sum()), "successes": int((beyond & success).sum()),
        "payload_above": int(heavier.sum()), "scale_outside": int(outside.sum()),
        "definition": f"a payload above {payload:g} kg, or a link's mass or inertia factor outside x{low:g}..x{high:g} "
        "(the set was verified on the uniform factors and the payload one at a time)",
    }  # fmt: skip


def _write_loaded(recommendation: dict[str, Any], out: Path) -> list[str]:
    """Write ``gains/gains.yaml`` (and its JSON and ros2_control files) as the set to load; with no set to load,
    remove those an earlier run left in the folder. Returns the files written, relative to ``out``."""
    folder = out / "gains"
    load = recommendation.get("load")
    (folder / LEGACY_CERTIFIED_ONLY_FILE).unlink(missing_ok=True)  # an earlier version's name, not rewritten now
    if load is None:
        for name in LOAD_FILES:
            (folder / name).unlink(missing_ok=True)
        return []
    files = recommendation["sets"][load["label"]]["files"]
    chosen_json = next(f for f in files if f.endswith(".json"))
    chosen_ros2 = next(f for f in files if f.endswith(".ros2_control.yaml"))
    written = write_loaded_gain_files(folder, out / chosen_json, out / chosen_ros2, load)
    return [str(p.relative_to(out)) for p in written]


def _synthesized(synthesis: Any) -> dict[str, SynthesizedSet]:
    sets: dict[str, SynthesizedSet] = {}
    if synthesis.recommended is not None:
        sets["prop1_implementable"] = synthesis.recommended
    if synthesis.certified is not None and synthesis.certified is not synthesis.recommended:
        sets["prop1_certified"] = synthesis.certified
    return sets
