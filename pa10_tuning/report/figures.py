"""Figures of the stability report (matplotlib, Agg), drawn from saved results only.

Every function takes the ``results.json`` mapping (and the run folder for simulation logs) and
returns PNG bytes; nothing here recomputes a stage.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

DPI = 80
CASE_LABELS = {
    "case_a": "Case A (chapter gains, no friction)",
    "case_a_viscous": "Case A (chapter gains, placeholder viscous friction)",
    "case_b": "Case B (chapter gains, drives' PI)",
    "prop1_implementable": "Proposition 1 synthesis, implementable (torque mode)",
    "prop1_implementable_ideal": "Proposition 1 synthesis, implementable (continuous time)",
    "prop1_certified_ideal": "Proposition 1 synthesis, certified (continuous time)",
    "recommended_a": "recommended case A (tracking synthesis, torque mode)",
    "recommended_b": "recommended case B (tracking synthesis, velocity mode)",
}


def _png(figure: plt.Figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    plt.close(figure)
    return buffer.getvalue()


def histograms(results: Mapping[str, Any]) -> bytes:
    """Sampled λmin{M(q)}, λmax{M(q)} and σmin(J(q)) over the box, with s_min and the bounds marked."""
    bounds = results["bounds"]
    figure, axes = plt.subplots(1, 3, figsize=(11, 3.0))
    specs = (
        ("lambda_min_M", "λmin(M(q)) [kg m²]", bounds["constants"]["lambda_min_M"]["value"]),
        ("lambda_max_M", "λmax(M(q)) [kg m²]", bounds["constants"]["lambda_max_M"]["value"]),
        ("sigma_min_J", "σmin(J_A(q))", bounds["domain"]["s_min"]),
    )
    for axis, (key, label, marker) in zip(axes, specs, strict=True):
        histogram = bounds["histograms"][key]
        edges, counts = np.array(histogram["edges"]), np.array(histogram["counts"][1:-1])
        used = np.flatnonzero(counts)
        if used.size:
            lo, hi = max(used[0] - 2, 0), min(used[-1] + 3, counts.size)
            axis.stairs(counts[lo:hi], edges[lo : hi + 1], fill=True, color="#4c72b0", alpha=0.8)
            axis.set_xscale("log")
            axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        axis.axvline(marker, color="#c44e52", lw=1.5, label="s_min" if key == "sigma_min_J" else "bound used")
        axis.set_xlabel(label)
        axis.set_ylabel("samples")
        axis.legend(fontsize=8)
    figure.suptitle(
        f"Sampled over {bounds['sampling']['samples']} configurations (seed {bounds['sampling']['seed']})", fontsize=10
    )
    return _png(figure)


def gamma_gap(results: Mapping[str, Any]) -> bytes:
    """log10 of the required (min over θ) and the available γ for every assessed set and mode."""
    labels, required, available = [], [], []
    for name, modes in results["certificates"].items():
        for mode, certificate in modes.items():
            if certificate.get("gamma_required_min") is None or certificate.get("gamma_available") is None:
                continue
            labels.append(f"{name}\n{mode}")
            required.append(math.log10(certificate["gamma_required_min"]))
            available.append(math.log10(max(certificate["gamma_available"], 1e-300)))
    figure, axis = plt.subplots(figsize=(max(6, 1.2 * len(labels)), 3.4))
    x = np.arange(len(labels))
    axis.bar(x - 0.2, required, 0.4, label="required γ (min over θ)", color="#c44e52")
    axis.bar(x + 0.2, available, 0.4, label="available γ_min", color="#55a868")
    axis.set_xticks(x, labels, fontsize=8)
    axis.set_ylabel("log10 γ [N m s/rad]")
    axis.axhline(0, color="black", lw=0.5)
    axis.legend(fontsize=8)
    axis.set_title("Required versus available excess gain γ (Eq. (48)/(D6)); certified when green ≥ red", fontsize=10)
    return _png(figure)


def poles(results: Mapping[str, Any]) -> bytes:
    """Closed-loop poles of every joint's sampled PI loop (python-control), per assessed gain set."""
    sets = [(name, report) for name, report in results["sampled_data"].items() if report.get("inner")]
    figure, axes = plt.subplots(1, max(len(sets), 1), figsize=(3.6 * max(len(sets), 1), 3.6), squeeze=False)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    for axis, (name, report) in zip(axes[0], sets, strict=False):
        axis.plot(circle.real, circle.imag, color="black", lw=0.8)
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(report["inner"])))
        radius = 1.0
        for record, colour in zip(report["inner"], colours, strict=True):
            for key, marker in (("at_M_min", "x"), ("at_M_max", "o")):
                points = np.array(record[key]["poles"]) if record[key]["poles"] else np.zeros((0, 2))
                if points.size:
                    axis.scatter(points[:, 0], points[:, 1], marker=marker, s=18, color=colour,
                                 facecolors="none" if marker == "o" else colour, label=f"joint {record['joint']}" if key == "at_M_min" else None)  # fmt: skip
                    radius = max(radius, float(np.max(np.hypot(points[:, 0], points[:, 1]))))
        limit = min(max(1.2, 1.1 * radius), 6.0)
        axis.set_xlim(-limit, limit)
        axis.set_ylim(-limit, limit)
        axis.set_aspect("equal")
        axis.set_title(f"{name}: PI at {report['inner_period_s']:g} s", fontsize=9)
        axis.legend(fontsize=6, loc="lower left")
    figure.suptitle(
        "Closed-loop poles of the inner PI loops (x: smallest M_jj, o: largest); stable inside the circle", fontsize=10
    )
    return _png(figure)


def effort(results: Mapping[str, Any]) -> bytes:
    """Effort use sqrt(K_p² + K_i²) σ / τ_max per joint for the synthesized sets (log scale)."""
    synthesis = results["synthesis"]
    figure, axis = plt.subplots(figsize=(7, 3.0))
    entries = [
        ("recommended", synthesis.get("recommended")),
        ("certified, not implementable", synthesis.get("certified_not_implementable")),
    ]
    width = 0.4
    for offset, (label, item) in zip((-0.2, 0.2), entries, strict=True):
        if not item:
            continue
        use = np.array([u if u is not None else np.nan for u in item["effort_use"]], dtype=float)
        x = np.arange(1, use.size + 1)
        axis.bar(x + offset, use, width, label=label)
    axis.axhline(1.0, color="#c44e52", lw=1.2, label="effort limit")
    axis.set_yscale("log")
    axis.set_xlabel("joint")
    axis.set_ylabel("PI torque bound / limit")
    axis.legend(fontsize=8)
    return _png(figure)


def _logs(results: Mapping[str, Any], folder: Path) -> dict[str, dict[str, np.ndarray]]:
    from ..simulation import load_log

    logs = {}
    for name, summary in results["simulations"].items():
        path = run_file(folder, summary["log"], f"simulations.{name}.log")
        if path.is_file():
            logs[name] = load_log(path)
    return logs


def run_file(folder: Path, relative: Any, field: str) -> Path:
    """``folder / relative`` for a file that results.json names; it must stay inside the run folder."""
    from ..errors import SchemaError

    if not isinstance(relative, str):
        raise SchemaError(f"results.json: {field}", relative, "a path relative to the run folder")
    path = folder / relative
    if not path.resolve().is_relative_to(folder.resolve()):
        raise SchemaError(f"results.json: {field}", relative, "a path inside the run folder (no '..', not absolute)")
    return path


def tracking(results: Mapping[str, Any], folder: Path) -> bytes:
    """‖p̃(t)‖ and ‖φ̃(t)‖ for every simulated case, like the chapter's Figs. 9 and 10."""
    coordinates = results["inputs"]["robot"]["task_coordinates"]
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.4))
    for name, log in _logs(results, folder).items():
        if log["t"].size == 0:
            continue
        label = CASE_LABELS.get(name, name)
        axes[0].semilogy(
            log["t"], np.maximum(np.linalg.norm(log["x_error"][:, position], axis=1) * 1e3, 1e-6), label=label, lw=1
        )
        if angles:
            axes[1].semilogy(
                log["t"], np.maximum(np.linalg.norm(log["x_error"][:, angles], axis=1), 1e-9), label=label, lw=1
            )
    axes[0].set_ylabel("‖p̃‖ [mm]")
    axes[1].set_ylabel("‖φ̃‖ [rad]")
    for axis in axes:
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(figure)


def z_norm(results: Mapping[str, Any], folder: Path) -> bytes:
    """‖z(t)‖ of every run, with σ and the ultimate bound of the certified run when there is one."""
    figure, axis = plt.subplots(figsize=(8, 3.2))
    for name, log in _logs(results, folder).items():
        if log["t"].size:
            axis.semilogy(log["t"], np.maximum(log["z_norm"], 1e-9), label=CASE_LABELS.get(name, name), lw=1)
    certified = results["simulations"].get("prop1_certified_ideal", {}).get("certificate") or {}
    if certified.get("sigma") is not None:
        axis.axhline(certified["sigma"], color="#c44e52", ls="--", label="σ (uniform bound, certified)")
        axis.axhline(certified["ultimate_bound"], color="#8172b2", ls=":", label="κη̄ (ultimate bound, certified)")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("‖z‖ (SI)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)
    return _png(figure)


def torques(results: Mapping[str, Any], folder: Path) -> bytes:
    """Joint torques over their effort limits against time, for the sampled runs."""
    limits = np.array(results["inputs"]["robot"]["effort_limit_Nm"], dtype=float)
    logs = {k: v for k, v in _logs(results, folder).items() if not k.endswith("_ideal") and v["t"].size}
    figure, axes = plt.subplots(
        1, max(len(logs), 1), figsize=(3.8 * max(len(logs), 1), 3.0), squeeze=False, sharey=True
    )
    for axis, (name, log) in zip(axes[0], logs.items(), strict=False):
        ratio = np.abs(log["tau"]) / limits
        for j in range(ratio.shape[1]):
            axis.plot(log["t"], ratio[:, j], lw=0.8, label=f"joint {j + 1}")
        axis.axhline(1.0, color="#c44e52", lw=1.2)
        axis.set_title(CASE_LABELS.get(name, name), fontsize=8)
        axis.set_xlabel("t [s]")
    axes[0][0].set_ylabel("|τ_j| / τ_max,j (robot file)")
    axes[0][0].legend(fontsize=6)
    return _png(figure)


def campaign_histograms(table: Mapping[str, np.ndarray], title: str) -> bytes:
    """Histograms of a campaign's RMS(p̃) and peak |p̃| [mm], successes and failures stacked."""
    success = np.asarray(table["success"], dtype=bool)
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.2))
    for axis, (key, label) in zip(
        axes, (("rms_position_error_mm", "RMS(p̃) [mm]"), ("peak_position_error_mm", "peak |p̃| [mm]")), strict=True
    ):
        values = np.array([np.nan if v is None else float(v) for v in table[key]], dtype=float)
        finite = np.isfinite(values)
        if not np.any(finite):
            axis.text(0.5, 0.5, "no finite values", ha="center", transform=axis.transAxes)
            continue
        bins = np.histogram_bin_edges(values[finite], bins=30)
        axis.hist(
            [values[finite & success], values[finite & ~success]], bins=bins, stacked=True,
            color=["#4c72b0", "#c44e52"], label=["success", "failed (saturation, limit cycle, stopped, diverged)"],
        )  # fmt: skip
        axis.set_xlabel(label)
        axis.set_ylabel("runs")
        axis.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    figure.suptitle(title, fontsize=10)
    return _png(figure)


def campaign_worst(log: Mapping[str, np.ndarray], coordinates: list[str], title: str) -> bytes:
    """‖p̃(t)‖ and ‖φ̃(t)‖ of a campaign's worst run."""
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    figure, axes = plt.subplots(1, 2, figsize=(11, 3.0))
    if log["t"].size:
        axes[0].plot(log["t"], np.linalg.norm(log["x_error"][:, position], axis=1) * 1e3, lw=1, color="#c44e52")
        if angles:
            axes[1].plot(log["t"], np.linalg.norm(log["x_error"][:, angles], axis=1), lw=1, color="#c44e52")
    axes[0].set_ylabel("‖p̃‖ [mm]")
    axes[1].set_ylabel("‖φ̃‖ [rad]")
    for axis in axes:
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
    figure.suptitle(title, fontsize=10)
    return _png(figure)


def spectral_radii(results: Mapping[str, Any]) -> bytes:
    """The frozen-configuration certificate's spectral radius per RMRC period over the sampled configurations,
    sorted, for every verified set (domain and task-path configurations together)."""
    figure, axis = plt.subplots(figsize=(8, 3.4))
    for label, certificate in results.get("verify", {}).items():
        radii = np.sort(np.array(certificate.get("per_configuration", {}).get("spectral_radius", []), dtype=float))
        if radii.size:
            axis.plot(np.linspace(0, 1, radii.size), radii, lw=1.5, label=label)
    axis.axhline(1.0, color="#c44e52", lw=1.2, ls="--", label="ρ = 1 (stability limit)")
    axis.set_yscale("log")
    axis.set_xlabel("share of the sampled configurations (sorted)")
    axis.set_ylabel("ρ(A(q*)) per RMRC period")
    axis.grid(alpha=0.3, which="both")
    axis.legend(fontsize=8, loc="best")
    return _png(figure)


def predicted_peaks(results: Mapping[str, Any]) -> bytes:
    """Predicted (frozen-configuration bound) against simulated peak position error after the first 0.5 s."""
    rows = [(label, row) for label, row in results.get("sets", {}).items()
            if row.get("predicted_peak_position_mm") is not None]  # fmt: skip
    figure, axis = plt.subplots(figsize=(8, 3.2))
    x = np.arange(len(rows))
    axis.bar(x - 0.2, [r["peak_position_error_after_settling_mm"] or np.nan for _, r in rows], 0.4,
             label="simulated peak |p̃| after 0.5 s", color="#4c72b0")  # fmt: skip
    axis.bar(x + 0.2, [r["predicted_peak_position_mm"] for _, r in rows], 0.4,
             label="predicted bound (frozen configuration)", color="#dd8452")  # fmt: skip
    axis.set_xticks(x, [label for label, _ in rows], fontsize=9)
    axis.set_ylabel("peak |p̃| [mm]")
    axis.legend(fontsize=8, loc="upper left")
    axis.grid(alpha=0.3, axis="y")
    return _png(figure)


def pareto(results: Mapping[str, Any]) -> bytes:
    """RMS(p̃) against the uniform gain margin in K over each tracking synthesis's feasible candidates, its Pareto
    front, the recommended set and the chapter's set of the same case."""
    tracking = results.get("tracking", {})
    figure, axes = plt.subplots(1, max(len(tracking), 1), figsize=(5.4 * max(len(tracking), 1), 3.6), squeeze=False)
    for axis, (case, document) in zip(axes[0], tracking.items(), strict=False):
        points = [(c["uniform_K_gain_margin"], c["rms_position_mm"]) for c in document.get("candidates", [])
                  if c["feasible"] and c.get("uniform_K_gain_margin") is not None]  # fmt: skip
        if points:
            margins, rms = zip(*points, strict=True)
            axis.scatter(margins, rms, s=12, color="#8c8c8c", label="feasible candidates")
        front = [(c["uniform_K_gain_margin"], c["rms_position_mm"]) for c in document.get("pareto", [])]
        if front:
            margins, rms = zip(*sorted(front), strict=True)
            axis.plot(margins, rms, "-o", ms=3, color="#4c72b0", label="Pareto front")
        recommended = document.get("recommended")
        if recommended and recommended.get("uniform_K_gain_margin") is not None:
            axis.scatter([recommended["uniform_K_gain_margin"]], [recommended["rms_position_mm"]], marker="*", s=160,
                         color="#55a868", zorder=5, label="recommended")  # fmt: skip
        chapter = document.get("chapter")
        if chapter and chapter.get("uniform_K_gain_margin") is not None and chapter.get("rms_position_mm"):
            value = chapter["rms_position_mm"]
            axis.scatter([chapter["uniform_K_gain_margin"]], [value], marker="D", s=50, color="#c44e52", zorder=5,
                         label=f"chapter's case {case}" + ("" if chapter["feasible"] else " (fails the constraints)"))  # fmt: skip
        axis.set_xlabel("uniform gain margin in K along the task")
        axis.set_ylabel("simulated RMS(p̃) [mm]")
        axis.set_yscale("log")
        axis.set_title(f"case {case}", fontsize=10)
        axis.grid(alpha=0.3, which="both")
        axis.legend(fontsize=7, loc="upper right")
    return _png(figure)
