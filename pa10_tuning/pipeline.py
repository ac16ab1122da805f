"""The one-command pipeline: bounds → certify → tune → simulate → gain files → report.

``pa10-tune run`` computes every stage for one robot and task, saves each stage's result in the
output folder, collects the numbers the report needs in ``results.json`` and renders the report from
that file (``pa10-tune report --from DIR`` re-renders without recomputing). The same inputs and seed
give the same numbers.

Gain sets assessed: the chapter's Case A and B sets (for the PA10 models only) and the synthesized
sets. Simulations: Case A without friction and with the HuMAnS placeholder viscous friction, Case B
(the chapter's sets), the recommended synthesized set in torque mode, and the continuous-time ideal
loop for the certified synthesized set.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from .bounds import ConfigurationDomain, ModelBounds, SamplingOptions, compute_model_bounds
from .certificates.per_axis import assess_loops
from .certificates.proposition1 import CertificateOptions, certify
from .errors import InputError
from .fileio import jsonable, package_versions, write_json_atomic
from .gainfiles import write_gain_files
from .gains import GainSet, load_gains
from .robot import Robot, load_robot
from .simulation import SimulationCase, SimulationOptions, simulate
from .synthesis import SynthesisOptions, SynthesizedSet, synthesize
from .task import load_task

RESULTS_SCHEMA = "pa10_tuning.run"
#: Viscous friction placeholders of HuMAnS (pa10_parameters.md §3.5), for the damped Case A run.
PLACEHOLDER_VISCOUS_NM_S_PER_RAD = (10.0, 10.0, 5.0, 5.0, 2.0, 2.0, 2.0)


@dataclass(frozen=True)
class PipelineOptions:
    """Inputs of ``pa10-tune run``.

    Attributes:
        robot: Robot name or path (default the PA10-7CE).
        task: Task file or shipped name (default ``paper_line``).
        out_dir: Output folder; default ``reports/<robot>/``.
        samples, seed, workers: Bounds sampling.
        duration_s: Simulated time; default the task's duration.
        progress: Print a line per stage (and the bounds progress bar on a terminal).
        campaign_runs: Runs of the robustness campaign of each recommended set (0: no campaign).
        uncertainty: Uncertainty file of the campaign; default the shipped ``<robot>_default`` when there is one.
        engine: Tick engine of the simulations (``fast`` or ``reference``).
    """

    robot: str = "pa10_7ce"
    task: str = "paper_line"
    out_dir: str | Path | None = None
    samples: int = 100_000
    seed: int = 0
    workers: int | None = None
    duration_s: float | None = None
    progress: bool = True
    campaign_runs: int = 200
    uncertainty: str | None = None
    engine: str = "fast"

    def __post_init__(self) -> None:
        from .simulation import check_engine

        if isinstance(self.campaign_runs, bool) or not isinstance(self.campaign_runs, int) or self.campaign_runs < 0:
            raise InputError("runs", self.campaign_runs, "a whole number of campaign runs >= 0 (0: no campaign)")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise InputError("duration_s", self.duration_s, "a positive, finite duration [s]")
        check_engine(self.engine)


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


def run_pipeline(options: PipelineOptions | None = None) -> Path:
    """Run every stage; return the output folder (which holds ``results.json`` and the report)."""
    from .report import render_report

    options = options or PipelineOptions()
    started = time.perf_counter()
    robot = load_robot(options.robot)
    task = load_task(options.task)
    out = Path(options.out_dir) if options.out_dir is not None else Path("reports") / robot.name
    stages = _Stages(8 if options.campaign_runs else 7, options.progress)
    results: dict[str, Any] = {
        "schema": RESULTS_SCHEMA,
        "schema_version": 1,
        "inputs": {
            "robot": robot.provenance() | {"sources": robot.sources, "assumptions": dict(robot.assumptions)},
            "task": task.describe(),
            "samples": options.samples,
            "seed": options.seed,
        },
        "versions": package_versions(
            ("pa10-tuning", "pin", "numpy", "scipy", "casadi", "cvxpy", "clarabel", "control", "matplotlib")
        ),
    }

    bounds: ModelBounds = stages.run("bounds", lambda: compute_model_bounds(
        robot, ConfigurationDomain.for_robot(robot),
        SamplingOptions(options.samples, options.seed, workers=options.workers, progress=options.progress),
    ))  # fmt: skip
    bounds_path = bounds.save(out / "bounds.json")
    results["bounds"] = bounds.to_json()

    chapter_sets = {name: load_gains(name) for name in ("paper_case_a", "paper_case_b")} if _is_pa10(robot) else {}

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
        if "recommended" in synthesized:
            # The emulated cabinet is the PA10's: other arms run the recommended set in continuous time only.
            case: SimulationCase = "A" if _is_pa10(robot) else "ideal"
            name = "recommended" if case == "A" else "recommended_ideal"
            recommended_options = SimulationOptions(case=case, duration_s=duration, engine=options.engine)
            runs[name] = (synthesized["recommended"].gains, recommended_options, None)
        if "certified" in synthesized:
            item = synthesized["certified"]
            runs["certified_ideal"] = (
                item.gains,
                SimulationOptions(case="ideal", duration_s=duration),
                item.certificate,
            )
        summaries = {}
        for name, (gains, sim_options, certificate) in runs.items():
            result = simulate(robot, gains, task, sim_options, certificate)
            result.save(out / "sim" / name)
            summaries[name] = dict(result.summary) | {"gains": gains.name, "log": f"sim/{name}/log.npz"}
        return summaries

    results["simulations"] = stages.run("simulate", run_simulations)
    if options.campaign_runs:
        campaign_sets = {
            f"recommended_{item.case.lower()}": (item.gains, item.case) for item in _recommended_sets(synthesis)
        }
        results["campaigns"] = stages.run(
            f"robustness campaign ({options.campaign_runs} runs per recommended set)",
            lambda: _campaigns(robot, task, campaign_sets, options, out),
        )
    results["wall_time_s"] = {"compute": time.perf_counter() - started}
    write_json_atomic(out / "results.json", jsonable(results))
    stages.run("report (HTML and PDF)", lambda: render_report(out))
    return out


class _RecommendedSet:
    def __init__(self, gains: GainSet, case: str) -> None:
        self.gains, self.case = gains, case


def _recommended_sets(synthesis: Any) -> list[_RecommendedSet]:
    """The recommended synthesized sets with their architecture (torque mode today)."""
    if synthesis.recommended is None:
        return []
    return [_RecommendedSet(synthesis.recommended.gains, "A")]


def _campaigns(
    robot: Robot, task: Any, sets: dict[str, tuple[GainSet, str]], options: PipelineOptions, out: Path
) -> dict[str, Any]:
    """The robustness campaign of each recommended set; a note instead where none can run."""
    from .campaign import CampaignInputs, CampaignSpec, run_campaign
    from .uncertainty import load_uncertainty, shipped_uncertainty_names

    if robot.n_joints != 7 or not _is_pa10(robot):
        return {"note": f"no campaign: the emulated cabinet is the PA10's, and {robot.name} is not a PA10"}
    name = options.uncertainty or f"{robot.name}_default"
    if options.uncertainty is None and name not in shipped_uncertainty_names():
        name = "pa10_default"
    uncertainty = load_uncertainty(name)
    uncertainty.check_robot(robot)
    results: dict[str, Any] = {}
    for label, (gains, case) in sets.items():
        spec = CampaignSpec(
            runs=options.campaign_runs, case=case, duration_s=options.duration_s, seed=options.seed,
            engine=options.engine,
        )  # fmt: skip
        inputs = CampaignInputs(robot, gains, task, uncertainty, spec)
        inputs.check()
        folder = out / "campaign" / label
        if folder.exists():
            import shutil

            shutil.rmtree(folder)  # a run rewrites its folder: an older campaign there is replaced
        summary = run_campaign(inputs, folder, workers=options.workers, progress=options.progress)
        results[label] = {"folder": f"campaign/{label}", "gains": gains.name, "summary": summary}
    return results


def _synthesized(synthesis: Any) -> dict[str, SynthesizedSet]:
    sets: dict[str, SynthesizedSet] = {}
    if synthesis.recommended is not None:
        sets["recommended"] = synthesis.recommended
    if synthesis.certified is not None and synthesis.certified is not synthesis.recommended:
        sets["certified"] = synthesis.certified
    return sets
