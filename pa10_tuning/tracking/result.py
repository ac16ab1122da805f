"""What the tracking synthesis leaves: the recommended set with its verdicts on every arm, the evidence of what
limits it, the trade-off, and its plain-text form."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..certificates import linear
from ..gains import load_gains
from ..simulation import SimulationOptions, simulate
from .options import TrackingOptions
from .problem import Candidate, Problem


@dataclass(frozen=True, eq=False)
class TrackingResult:
    """The recommended set, the evidence behind it and the trade-off.

    Attributes:
        verdicts: The recommended set's full verification on every arm (nominal first), None when nothing is
            recommended.
    """

    case: str
    recommended: Candidate | None
    verdicts: linear.ArmVerdicts | None
    candidates: tuple[Candidate, ...]
    pareto: tuple[Candidate, ...]
    chapter: Candidate | None
    options: TrackingOptions
    statement: str
    wall_time_s: float
    evaluations: int
    limits: tuple[str, ...] = ()
    refinement: tuple[dict[str, Any], ...] = ()
    limiting: dict[str, Any] = field(default_factory=dict)
    added_configurations: dict[str, list[list[float]]] = field(default_factory=dict)
    simulations: int = 0

    @property
    def certified(self) -> bool:
        """The recommended set is certified by the frozen-configuration certificate on every arm."""
        return self.recommended is not None and self.verdicts is not None and self.verdicts.certified

    @property
    def certificate(self) -> linear.LinearCertificate | None:
        """The nominal arm's certificate."""
        return None if self.verdicts is None else self.verdicts.nominal

    @property
    def perturbed_certificates(self) -> dict[str, dict[str, Any]]:
        """The perturbed arms' verdicts in a few numbers."""
        if self.verdicts is None:
            return {}
        return {name: c.verdict() for name, c in self.verdicts.certificates.items() if name != "nominal"}

    def to_json(self) -> dict[str, Any]:
        from ..fileio import jsonable

        certificate = self.certificate
        return jsonable(  # type: ignore[no-any-return]
            {
                "schema": "pa10_tuning.tracking_synthesis",
                "certified": self.certified,
                "certified_on_every_arm": self.certified,
                "schema_version": 2,
                "case": self.case,
                "architecture": self.options.architecture,
                "key": self.options.key,
                "label": self.options.label,
                "name": self.options.name,
                "statement": self.statement,
                "recommended": None if self.recommended is None else self.recommended.describe(),
                "recommended_gains": None if self.recommended is None else self.recommended.gains.to_dict(),
                "simulation": None if self.recommended is None else self.recommended.summary,
                "verify": None if certificate is None else certificate.to_json(),
                "perturbed": self.perturbed_certificates,
                "arms": None if self.verdicts is None else self.verdicts.to_json(),
                "pareto": [c.describe() for c in self.pareto],
                "chapter": None if self.chapter is None else self.chapter.describe(),
                "candidates": [c.describe() for c in self.candidates],
                "evaluations": self.evaluations,
                "simulations": self.simulations,
                "wall_time_s": self.wall_time_s,
                "out_of_reach": list(self.limits),
                "refinement": list(self.refinement),
                "limiting": self.limiting,
                "added_configurations": self.added_configurations,
                "payload_kg": self.options.payload_kg,
                "options": {
                    "case": self.options.case,
                    "architecture": self.options.architecture,
                    "parametrisation": self.options.parametrisation,
                    "optimizer": self.options.optimizer,
                    "orientation_weight_m": self.options.orientation_weight_m,
                    "gain_margin": self.options.margins.gain_margin,
                    "phase_margin_deg": self.options.margins.phase_margin_deg,
                    "robust": self.options.robust,
                    "null_space_gain": self.options.null_space_gain,
                    "verify_configurations": self.options.verify_configurations,
                    "verify_path_configurations": self.options.verify_path_count,
                },
            }
        )


def binding_margins(verdicts: linear.ArmVerdicts) -> list[dict[str, Any]]:
    """Which loop limits a gain set: per arm and breaking point, the smallest gain and phase margins its full
    verification found (at every configuration, loop at a time), and the joint (channel) where each is reached."""
    rows: list[dict[str, Any]] = []
    for name, certificate in verdicts.certificates.items():
        if not certificate.stable:
            rows.append({"arm": name, "unstable": True})
        for point in certificate.breaking_points:
            gain, phase = certificate.gain_extreme(point), certificate.phase_extreme(point)
            rows.append({"arm": name, "breaking_point": point, "gain_margin": gain.value,
                         "gain_margin_channel": gain.channel, "phase_margin_deg": phase.value,
                         "phase_margin_channel": phase.channel, "disk_margin": certificate.disk_extreme(point).value,
                         "configurations": certificate.configurations.count})  # fmt: skip
    return rows


def why_not_better(
    problem: Problem, best: Candidate, verdicts: linear.ArmVerdicts, factor: float = 1.25
) -> dict[str, Any]:
    """The evidence of what stops the recommended set from tracking better: its tightest margins (which loop,
    which arm, which joint) against the requirement, and the same set with every loop ``factor`` faster (the
    bandwidths and K; the integral ratio kept), simulated and checked: how much better it would track, and
    which constraint it breaks."""
    requirement = problem.options.margins
    rows = binding_margins(verdicts)
    stable = [r for r in rows if "breaking_point" in r]
    scaled = {k: v * (1.0 if k.startswith("alpha") else factor) for k, v in best.parameters.items()}
    bolder = problem.score(np.log([scaled[name] for name in problem.names]))  # an analysis point, not a candidate
    tight = sorted(stable, key=lambda r: min(r["gain_margin"] / requirement.gain_margin,
                                             r["phase_margin_deg"] / requirement.phase_margin_deg))[:3]  # fmt: skip
    loop_text = "; ".join(
        f"the {r['breaking_point']} breaking point on the {r['arm']} arm: gain margin "
        f"{r['gain_margin']:.3g} (joint {r['gain_margin_channel']}), phase margin {r['phase_margin_deg']:.3g}° (joint "
        f"{r['phase_margin_channel']})"
        for r in tight
    )
    if bolder.rms_position_mm is not None:
        outcome = f"would track at RMS(p̃) = {bolder.rms_position_mm:.3g} mm" + (
            "" if bolder.feasible else f" but fails the constraints ({bolder.reason})"
        )
    else:
        outcome = f"fails the constraints ({bolder.reason}) before it is simulated"
    count = next(iter(verdicts.certificates.values())).configurations.count if verdicts.certificates else 0
    text = (f"Tightest loops of the recommended set over the {count} configurations of every arm (required: gain "
            f"margin {requirement.gain_margin:g}, phase margin {requirement.phase_margin_deg:g}°): {loop_text}. With "
            f"every loop {100 * (factor - 1):.0f} % faster it {outcome}.")  # fmt: skip
    return {"margins": rows, "tightest": tight, "faster_by": factor, "faster_parameters": scaled,
            "faster_rms_position_mm": bolder.rms_position_mm, "faster_feasible": bolder.feasible,
            "faster_reason": bolder.reason, "statement": text}  # fmt: skip


def _limit_analysis(problem: Problem, best: Candidate, payload_kg: float) -> str:
    """Why no candidate met the constraints: the arm and joint of the least-violating candidate's worst mode."""
    worst_radius, where = 0.0, ("nominal", 0)
    loops: dict[str, list[linear.FrozenLoop]] = {}
    for name, arm in problem.arms.items():
        loops[name] = [
            p.close(best.gains)
            for p in problem.cache.plants(arm, problem.configurations, problem.key, model=problem.robot)
        ]
        radii = np.max(np.abs(np.linalg.eigvals(np.array([loop.A for loop in loops[name]]))), axis=1)
        if radii.max() > worst_radius:
            worst_radius, where = float(radii.max()), (name, int(np.argmax(radii)))
    name, index = where
    loop = loops[name][index]
    values, vectors = np.linalg.eig(loop.A)
    mode = vectors[:, int(np.argmax(np.abs(values)))]
    joint = int(np.argmax(np.abs(mode[loop.blocks["q"]]) + np.abs(mode[loop.blocks["qdot"]]))) + 1
    if worst_radius >= 1.0:
        cause = f"its worst mode, on the {name} arm, is unstable (ρ = {worst_radius:.4g}) and moves joint {joint} most"
    else:
        cause = "every arm is stable there but the margins fall short of the requirement"
    return (
        f"Out of reach with a {payload_kg:g} kg payload in {problem.options.label}: after "
        f"{len(problem.history)} candidates none met the constraints; the least violating ({best.reason or 'margins'})"
        f" has {cause}."
    )


def _chapter_point(problem: Problem) -> Candidate | None:
    """The chapter's set of the same case on the trade-off: simulated RMS and uniform gain margin (None on an arm the
    chapter's sets are not for: they are the PA10's)."""
    gains = load_gains("paper_case_a" if problem.options.case == "A" else "paper_case_b")
    if problem.robot.name not in gains.fits:
        return None
    run_options = SimulationOptions(case=problem.options.case, engine=problem.options.engine)
    summary = dict(simulate(problem.robot, gains, problem.task, run_options).summary)
    margin = problem.uniform_margin(gains)
    violation, radius, reason = problem.constraints(gains)
    return Candidate(
        {}, gains, violation == 0 and bool(summary["success"]), violation, math.nan,
        1e3 * summary["rms_position_error_m"], summary["rms_orientation_error_rad"], radius,
        reason or ("; ".join(summary["flags"]) or summary["ended"] if not summary["success"] else ""),
        {k: v for k, v in summary.items() if k not in ("chapter_table_3", "inputs")}, margin,
    )  # fmt: skip


def _statement(
    options: TrackingOptions, recommended: Candidate | None, verdicts: linear.ArmVerdicts | None,
    chapter: Candidate | None,
) -> str:  # fmt: skip
    if recommended is None:
        return (f"No candidate of {options.label} met the frozen-configuration certificate's constraints and a "
                "healthy simulated run: nothing to recommend (see the candidates' reasons).")  # fmt: skip
    certified = verdicts is not None and verdicts.certified
    chapter_text = ""
    if chapter is not None:
        chapter_text = (f" The chapter's case {options.case} set: RMS(p̃) = {chapter.rms_position_mm:.3g} mm, "
                        f"uniform gain margin in K {chapter.uniform_K_gain_margin:.3g}"
                        + ("" if chapter.feasible else f" ({chapter.reason})") + ".")  # fmt: skip
    arms = [] if verdicts is None else list(verdicts.certificates)
    count = verdicts.certificates[arms[0]].configurations.count if verdicts is not None and arms else 0
    if certified:
        verdict = (f"CERTIFIED by the frozen-configuration certificate on every arm ({', '.join(arms)}): stable with "
                   f"the required margins at every breaking point at each of its {count} sampled configurations, and "
                   "a quadratic Lyapunov function decreasing along the path.")  # fmt: skip
    else:
        failing = [] if verdicts is None else [(n, c) for n, c in verdicts.certificates.items() if not c.certified]
        verdict = (
            "NOT certified by the frozen-configuration certificate: "
            + "; ".join(f"{name} arm: {', '.join(c.reasons)}" for name, c in failing)
            + "."
        )
    return (
        f"Recommended {options.label} set: simulated RMS(p̃) = {recommended.rms_position_mm:.3g} mm, RMS(φ̃) = "
        f"{recommended.rms_orientation_rad:.3g} rad, uniform gain margin in K {recommended.uniform_K_gain_margin:.3g}; "
        + verdict
        + chapter_text
    )


def refinement_text(entry: Mapping[str, Any]) -> str:
    """One constraint-generation round in words."""
    if entry.get("rms_position_mm") is None:
        return "nothing passed the grown constraints; searched again from the least violating candidate"
    if entry.get("screens_passed"):
        failed = ", ".join(entry.get("lyapunov_failed_on", []))
        verdict = "certified on every arm" if entry.get("certified") else f"not certified on {failed}"
        verdict = f"passes every screen, {verdict}"
    else:
        short_on = list(entry.get("short_on", {}))
        verdict = "short on the " + ", ".join(short_on) + (" arm" if len(short_on) == 1 else " arms")
    return f"best {entry['rms_position_mm']:.3g} mm, {verdict}"


def ranking(results: Sequence[TrackingResult]) -> list[TrackingResult]:
    """The syntheses ranked by certified tracking: certified on every arm first, then the heavier payload the set
    is certified with, then the lower simulated RMS(p̃); nothing recommended last."""

    def order(result: TrackingResult) -> tuple[int, float, float]:
        if result.recommended is None:
            return (2, 0.0, math.inf)
        rms = result.recommended.rms_position_mm
        return (0 if result.certified else 1, -result.options.payload_kg, math.inf if rms is None else rms)

    return sorted(results, key=order)


def format_ranking(results: Sequence[TrackingResult]) -> str:
    """The architectures' ranking as a table (:func:`ranking`): one row per synthesis."""
    lines = ["Ranking by certified tracking:",
             "  rank  synthesis                          RMS(p̃) [mm]  payload  certified on every arm"]  # fmt: skip
    for rank, result in enumerate(ranking(results), 1):
        if result.recommended is None:
            rms, payload, verdict = "—", "—", "nothing to recommend"
        else:
            rms = "—" if result.recommended.rms_position_mm is None else f"{result.recommended.rms_position_mm:.4g}"
            payload, verdict = f"{result.options.payload_kg:g} kg", "yes" if result.certified else "NO"
        lines.append(f"  {rank:4d}  {result.options.label:33s}  {rms:>12}  {payload:>7}  {verdict}")
    return "\n".join(lines)


def format_tracking(result: TrackingResult) -> str:
    """Plain-text report: the statement, the recommended gains and the Pareto front."""
    lines = [result.statement, f"  {result.evaluations} candidates in {result.wall_time_s:.0f} s"]
    if result.verdicts is not None:
        lines.append(f"  certified on every arm: {'yes' if result.certified else 'NO'}")
        for name, arm in result.verdicts.certificates.items():
            gain, phase, disk = arm.gain_extreme(), arm.phase_extreme(), arm.disk_extreme()
            lyapunov = f"{arm.lyapunov.rho:.6g} ({arm.lyapunov.route})" if arm.lyapunov.found else "not found"
            verdict = "certified" if arm.certified else "not certified"
            lines.append(f"    {name}: {verdict} at {arm.configurations.count} "
                         f"configurations; smallest gain margin {gain.value:.3g}, phase margin {phase.value:.3g}°, "
                         f"disk margin α {disk.value:.3g}; Lyapunov ρ {lyapunov}")  # fmt: skip
    if result.recommended is not None:
        gains = result.recommended.gains
        lines.append(f"  K [1/s] = {np.round(np.diag(gains.K), 4).tolist()}")
        if gains.inner_gains_known:
            kp_unit, ki_unit = ("1/s", "1/s²") if gains.architecture == "scheduled" else ("N m s/rad", "N m/rad")
            lines.append(f"  inner loop: {gains.architecture}")
            lines.append(f"  K_p [{kp_unit}] = {np.round(np.asarray(gains.Kp), 4).tolist()}")
            lines.append(f"  K_i [{ki_unit}] = {np.round(np.asarray(gains.Ki), 4).tolist()}")
    lines.append("  Pareto front (RMS(p̃) [mm] against the uniform gain margin in K along the task):")
    for c in result.pareto:
        lines.append(f"    {c.rms_position_mm:8.4g} mm   margin {c.uniform_K_gain_margin:6.3g}   K = "
                     f"{np.round(np.diag(c.gains.K)[:1], 3).tolist()}")  # fmt: skip
    if result.chapter is not None:
        c = result.chapter
        lines.append(f"    chapter's set: {c.rms_position_mm:.4g} mm, margin {c.uniform_K_gain_margin:.3g}"
                     + ("" if c.feasible else f" (fails: {c.reason})"))  # fmt: skip
    for entry in result.refinement:
        lines.append(f"  refinement round {entry['round'] + 1}: {refinement_text(entry)}")
    if result.limiting:
        lines.append("  What limits it: " + result.limiting["statement"])
    return "\n".join(lines)
