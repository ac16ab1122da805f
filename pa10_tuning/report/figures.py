"""Figures of the stability report (matplotlib, Agg), drawn from saved results only.

Every drawing function takes the ``results.json`` mapping (and the run folder for simulation logs) and
returns a matplotlib figure; :func:`render` turns it into a PNG with its printed size. Nothing here
recomputes a stage.

Made for print: every figure is at most :data:`TEXT_WIDTH_IN` wide, the width of the PDF's text, so the PDF
places it at its own size and its fonts print at the sizes set here (never below :data:`MIN_FONT_PT`);
:data:`DPI` is 200. Legends sit outside the axes (below them), so that they cover no data; log axes
always carry labelled ticks; points beyond a plot's range are drawn at its edge and counted in its title.
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import wraps
from pathlib import Path
from typing import Any, ParamSpec

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import ticker
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..architecture import ARCHITECTURES
from ..recommendation import label_of

#: Resolution of the PNG images [dots per inch].
DPI = 200
#: Largest figure width [in]: the PDF's text width (A4, 14 mm margins: 182 mm = 7.17 in).
TEXT_WIDTH_IN = 7.0
#: Smallest font size in any figure [pt], as printed (figures are placed at their own size).
MIN_FONT_PT = 8.0
STYLE: dict[str, Any] = {
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 9.0,
    "xtick.labelsize": MIN_FONT_PT,
    "ytick.labelsize": MIN_FONT_PT,
    "legend.fontsize": MIN_FONT_PT,
    "figure.titlesize": 10.0,
    "legend.frameon": False,
}
#: How far the pole plots reach [|z|]; poles further out are drawn at the edge, in their direction.
POLE_VIEW_RADIUS = 2.5

CASE_LABELS = {
    "case_a": "Case A (chapter gains, no friction)",
    "case_a_viscous": "Case A (chapter gains, placeholder viscous friction)",
    "case_b": "Case B (chapter gains, drives' PI)",
    "prop1_implementable": "Proposition 1 synthesis, implementable (torque mode)",
    "prop1_implementable_ideal": "Proposition 1 synthesis, implementable (continuous time)",
    "prop1_certified_ideal": "Proposition 1 synthesis, certified (continuous time)",
    "recommended_a": "recommended case A, pi (tracking synthesis, torque mode)",
    "recommended_b": "recommended case B (tracking synthesis, velocity mode)",
    "case_a_perturbed": "Case A, perturbed arm",
    "case_b_perturbed": "Case B, perturbed arm",
    "recommended_a_viscous": "recommended case A, pi (placeholder viscous friction)",
    "recommended_a_perturbed": "recommended case A, pi, perturbed arm",
    "recommended_b_perturbed": "recommended case B, perturbed arm",
}
for _inner in ARCHITECTURES[1:]:  # case A's inner loops with a model
    CASE_LABELS[label_of(f"A:{_inner}")] = f"recommended case A, {_inner} (tracking synthesis, torque mode)"
    CASE_LABELS[label_of(f"A:{_inner}") + "_perturbed"] = f"recommended case A, {_inner}, perturbed arm"

P = ParamSpec("P")


def run_label(results: Mapping[str, Any], name: str) -> str:
    """A run's label in a legend: a recommended set's says whether it is certified (``..., NOT certified``), from the
    run's ``recommendation``."""
    label = CASE_LABELS.get(name, name)
    base = name.removesuffix("_perturbed").removesuffix("_viscous")
    entry = ((results.get("recommendation") or {}).get("sets") or {}).get(base)
    if base.startswith("recommended") and entry is not None:
        label += ", certified" if entry.get("certified") else ", NOT certified"
    elif base.startswith("prop1_implementable"):
        certified = ((results.get("synthesis") or {}).get("recommended") or {}).get("certified")
        label += ", certified by Proposition 1" if certified else ", NOT certified"
    return label


@dataclass(frozen=True)
class Image:
    """A rendered figure: PNG bytes at :data:`DPI` and its printed size [in]."""

    png: bytes
    width_in: float
    height_in: float


def render(figure: Figure) -> Image:
    """The figure as a PNG at its own size (no tight cropping, so the printed size is the figure's)."""
    width, height = (float(v) for v in figure.get_size_inches())
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(figure)
    return Image(buffer.getvalue(), width, height)


def _styled(draw: Callable[P, Figure]) -> Callable[P, Figure]:
    """Draw with the report's print style (:data:`STYLE`)."""

    @wraps(draw)
    def styled(*args: P.args, **kwargs: P.kwargs) -> Figure:
        with plt.rc_context(STYLE):  # type: ignore[arg-type]
            return draw(*args, **kwargs)

    return styled


def _figure(height_in: float, rows: int = 1, columns: int = 1, **options: Any) -> tuple[Figure, np.ndarray]:
    """A figure of the text width, with constrained layout (room for a legend outside the axes)."""
    figure, axes = plt.subplots(
        rows, columns, figsize=(TEXT_WIDTH_IN, height_in), squeeze=False, layout="constrained", **options
    )
    return figure, axes


def _legend_below(figure: Figure, axes: Iterable[Axes], columns: int = 2) -> None:
    """One legend for the figure, below the axes, with each label once."""
    handles, labels, seen = [], [], set()
    for axis in axes:
        for handle, label in zip(*axis.get_legend_handles_labels(), strict=True):
            if label not in seen:
                seen.add(label)
                handles.append(handle)
                labels.append(label)
    if handles:
        # At most as many columns as fit the figure's width (about 0.6 em per character, plus the handle).
        widest = max(len(label) for label in labels) * 0.6 * MIN_FONT_PT / 72 + 0.6
        fitting = max(1, int(figure.get_size_inches()[0] // widest))
        figure.legend(handles, labels, loc="outside lower center", ncols=min(columns, fitting, len(labels)))


#: Most labelled ticks on one axis: more run into each other on a third of the text width.
MAX_TICKS = 4


def _log_ticks(axis: Axes, which: str, low: float | None = None, high: float | None = None) -> None:
    """Labelled ticks on a log axis whatever its range (default: the axis's current limits).

    A range of less than a factor 10, where a log axis may show no major tick at all, becomes a linear axis
    with evenly spaced ticks; up to a factor 1000 the ticks are the 1-2-5 steps, beyond it the decades, both
    thinned to at most :data:`MAX_TICKS` labels.
    """
    target = axis.xaxis if which == "x" else axis.yaxis
    if low is None or high is None:
        low, high = sorted(axis.get_xlim() if which == "x" else axis.get_ylim())
    if not (low > 0 and high > low):
        return
    label = ticker.FuncFormatter(lambda v, _: f"{v:.3g}")
    if high / low < 10:
        (axis.set_xscale if which == "x" else axis.set_yscale)("linear")
        (axis.set_xlim if which == "x" else axis.set_ylim)(low, high)
        target.set_major_locator(ticker.MaxNLocator(MAX_TICKS - 1))
        target.set_major_formatter(label)
        return
    decades = np.arange(math.floor(math.log10(low)), math.ceil(math.log10(high)) + 1)
    subs = (1.0, 2.0, 5.0) if high / low < 1e3 else (1.0,)
    ticks = np.array([s * 10.0**d for d in decades for s in subs])
    ticks = ticks[(ticks >= low) & (ticks <= high)]
    ticks = ticks[:: max(1, math.ceil(ticks.size / MAX_TICKS))]
    target.set_major_locator(ticker.FixedLocator(ticks.tolist()))
    target.set_major_formatter(label)
    target.set_minor_formatter(ticker.NullFormatter())


@_styled
def histograms(results: Mapping[str, Any]) -> Figure:
    """Sampled λmin{M(q)}, λmax{M(q)} and σmin(J(q)) over the box, with s_min and the bounds marked."""
    bounds = results["bounds"]
    figure, axes = _figure(2.9, 1, 3)
    specs = (
        ("lambda_min_M", "λmin(M(q)) [kg m²]", bounds["constants"]["lambda_min_M"]["value"], "bound used"),
        ("lambda_max_M", "λmax(M(q)) [kg m²]", bounds["constants"]["lambda_max_M"]["value"], "bound used"),
        ("sigma_min_J", "σmin(J_A(q))", bounds["domain"]["s_min"], "s_min (domain threshold)"),
    )
    for axis, (key, label, marker, marker_label) in zip(axes[0], specs, strict=True):
        histogram = bounds["histograms"][key]
        edges, counts = np.array(histogram["edges"]), np.array(histogram["counts"][1:-1])
        used = np.flatnonzero(counts)
        low, high = marker, marker
        if used.size:
            lo, hi = max(used[0] - 2, 0), min(used[-1] + 3, counts.size)
            axis.stairs(counts[lo:hi], edges[lo : hi + 1], fill=True, color="#4c72b0", alpha=0.8, label="samples")
            low, high = min(edges[lo], marker), max(edges[hi], marker)
        axis.axvline(marker, color="#c44e52", lw=1.5, label=marker_label)
        axis.set_xscale("log")
        axis.set_xlim(low / 1.05, high * 1.05)
        _log_ticks(axis, "x", low / 1.05, high * 1.05)
        axis.set_xlabel(label)
        axis.set_ylabel("samples")
    _legend_below(figure, axes[0], 3)
    figure.suptitle(f"Sampled over {bounds['sampling']['samples']} configurations (seed {bounds['sampling']['seed']})")
    return figure


@_styled
def gamma_gap(results: Mapping[str, Any]) -> Figure:
    """log10 of the required (min over θ) and the available γ for every assessed set and mode."""
    labels, required, available = [], [], []
    for name, modes in results["certificates"].items():
        for mode, certificate in modes.items():
            if certificate.get("gamma_required_min") is None or certificate.get("gamma_available") is None:
                continue
            labels.append(f"{name}, {mode}")
            required.append(math.log10(certificate["gamma_required_min"]))
            available.append(math.log10(max(certificate["gamma_available"], 1e-300)))
    figure, axes = _figure(1.2 + 0.32 * max(len(labels), 1))
    axis = axes[0][0]
    y = np.arange(len(labels))
    axis.barh(y - 0.2, required, 0.4, label="required γ (min over θ)", color="#c44e52")
    axis.barh(y + 0.2, available, 0.4, label="available γ_min", color="#55a868")
    axis.set_yticks(y, labels)
    axis.invert_yaxis()
    axis.set_xlabel("log10 γ [N m s/rad]")
    axis.axvline(0, color="black", lw=0.5)
    axis.grid(alpha=0.3, axis="x")
    axis.set_title("Required versus available excess gain γ (Eq. (48)/(D6)): certified needs green ≥ red")
    _legend_below(figure, [axis])
    return figure


def _pole_edge(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Split poles [re, im] into those inside the view and those beyond it, the latter moved to the edge."""
    magnitude = np.hypot(points[:, 0], points[:, 1])
    beyond = magnitude > radius
    edge = points[beyond] / magnitude[beyond, None] * radius * 0.97
    return points[~beyond], edge


@_styled
def poles(results: Mapping[str, Any]) -> Figure:
    """Closed-loop poles of every joint's sampled PI loop (python-control), per assessed gain set.

    The view reaches |z| <= :data:`POLE_VIEW_RADIUS` (at least 1.2); poles further out are drawn as red
    triangles at the edge, in their direction, and their number and largest |z| are in the panel's title.
    """
    sets = [(name, report) for name, report in results["sampled_data"].items() if report.get("inner")]
    columns = 2 if len(sets) > 1 else 1
    rows = max(1, math.ceil(len(sets) / columns))
    figure, axes = _figure(3.1 * rows + 0.9, rows, columns)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    flat = list(axes.flat)
    for axis, (name, report) in zip(flat, sets, strict=False):
        axis.plot(circle.real, circle.imag, color="black", lw=0.8)
        colours = plt.cm.viridis(np.linspace(0, 0.9, len(report["inner"])))
        largest = 0.0
        for record in report["inner"]:
            for key in ("at_M_min", "at_M_max"):
                if record[key]["poles"]:
                    largest = max(largest, float(np.max(np.hypot(*np.array(record[key]["poles"]).T))))
        radius = min(max(1.2, 1.1 * largest), POLE_VIEW_RADIUS)
        off_scale = 0
        for record, colour in zip(report["inner"], colours, strict=True):
            for key, marker in (("at_M_min", "x"), ("at_M_max", "o")):
                points = np.array(record[key]["poles"], dtype=float).reshape(-1, 2)
                inside, edge = _pole_edge(points, radius)
                if inside.size:
                    axis.scatter(inside[:, 0], inside[:, 1], marker=marker, s=22, linewidths=1.0,
                                 color=colour, facecolors="none" if marker == "o" else colour,
                                 label=f"joint {record['joint']}")  # fmt: skip
                if edge.size:
                    off_scale += edge.shape[0]
                    axis.scatter(edge[:, 0], edge[:, 1], marker="^", s=40, color="#c44e52", zorder=5,
                                 label=f"beyond |z| = {radius:g}, drawn at the edge")  # fmt: skip
        axis.set_xlim(-radius, radius)
        axis.set_ylim(-radius, radius)
        axis.set_aspect("equal")
        axis.set_xlabel("Re z")
        axis.set_ylabel("Im z")
        title = f"{name}: PI at {report['inner_period_s']:g} s"
        if off_scale:
            title += f"\n{off_scale} poles off scale, |z| up to {largest:.3g}"
        axis.set_title(title)
    for axis in flat[len(sets) :]:
        axis.set_visible(False)
    _legend_below(figure, flat, 4)
    figure.suptitle("Closed-loop poles of the inner PI loops (x: smallest M_jj, o: largest); stable inside the circle")
    return figure


@_styled
def effort(results: Mapping[str, Any]) -> Figure:
    """Effort use sqrt(K_p² + K_i²) σ / τ_max per joint for the synthesized sets (log scale)."""
    synthesis = results["synthesis"]
    figure, axes = _figure(3.0)
    axis = axes[0][0]
    implementable = synthesis.get("recommended") or {}
    entries = [
        ("implementable, " + ("certified" if implementable.get("certified") else "NOT certified"), implementable),
        ("certified, not implementable", synthesis.get("certified_not_implementable")),
    ]
    values: list[float] = []
    for offset, (label, item) in zip((-0.2, 0.2), entries, strict=True):
        if not item:
            continue
        use = np.array([u if u is not None else np.nan for u in item["effort_use"]], dtype=float)
        axis.bar(np.arange(1, use.size + 1) + offset, use, 0.4, label=label)
        values += [float(v) for v in use if np.isfinite(v) and v > 0]
    axis.axhline(1.0, color="#c44e52", lw=1.2, label="effort limit")
    axis.set_yscale("log")
    if values:
        low, high = min([*values, 1.0]) / 2, max([*values, 1.0]) * 2
        axis.set_ylim(low, high)
        _log_ticks(axis, "y", low, high)
    axis.set_xlabel("joint")
    axis.set_ylabel("PI torque bound / limit")
    _legend_below(figure, [axis], 3)
    return figure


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


@_styled
def tracking(results: Mapping[str, Any], folder: Path) -> Figure:
    """‖p̃(t)‖ and ‖φ̃(t)‖ for every simulated case, like the chapter's Figs. 9 and 10."""
    coordinates = results["inputs"]["robot"]["task_coordinates"]
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    figure, axes = _figure(4.4, 1, 2)
    for name, log in _logs(results, folder).items():
        if log["t"].size == 0:
            continue
        label = run_label(results, name)
        axes[0][0].semilogy(
            log["t"], np.maximum(np.linalg.norm(log["x_error"][:, position], axis=1) * 1e3, 1e-6), label=label, lw=1
        )
        if angles:
            axes[0][1].semilogy(
                log["t"], np.maximum(np.linalg.norm(log["x_error"][:, angles], axis=1), 1e-9), label=label, lw=1
            )
    axes[0][0].set_ylabel("‖p̃‖ [mm]")
    axes[0][1].set_ylabel("‖φ̃‖ [rad]")
    for axis in axes[0]:
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
        if axis.lines:
            _log_ticks(axis, "y")
    _legend_below(figure, axes[0], 2)
    return figure


@_styled
def z_norm(results: Mapping[str, Any], folder: Path) -> Figure:
    """‖z(t)‖ of every run, with σ and the ultimate bound of the certified run when there is one."""
    figure, axes = _figure(3.8)
    axis = axes[0][0]
    for name, log in _logs(results, folder).items():
        if log["t"].size:
            axis.semilogy(log["t"], np.maximum(log["z_norm"], 1e-9), label=run_label(results, name), lw=1)
    certified = results["simulations"].get("prop1_certified_ideal", {}).get("certificate") or {}
    if certified.get("sigma") is not None:
        axis.axhline(certified["sigma"], color="#c44e52", ls="--", label="σ (uniform bound, certified)")
        axis.axhline(certified["ultimate_bound"], color="#8172b2", ls=":", label="κη̄ (ultimate bound, certified)")
    axis.set_xlabel("t [s]")
    axis.set_ylabel("‖z‖ (SI)")
    axis.grid(alpha=0.3)
    if axis.lines:
        _log_ticks(axis, "y")
    _legend_below(figure, [axis], 2)
    return figure


@_styled
def torques(results: Mapping[str, Any], folder: Path) -> Figure:
    """Joint torques over their effort limits against time, for the sampled runs."""
    limits = np.array(results["inputs"]["robot"]["effort_limit_Nm"], dtype=float)
    logs = {k: v for k, v in _logs(results, folder).items() if not k.endswith("_ideal") and v["t"].size}
    columns = 2 if len(logs) > 1 else 1
    rows = max(1, math.ceil(len(logs) / columns))
    figure, axes = _figure(1.9 * rows + 0.8, rows, columns, sharey=True)
    flat = list(axes.flat)
    for axis, (name, log) in zip(flat, logs.items(), strict=False):
        ratio = np.abs(log["tau"]) / limits
        for j in range(ratio.shape[1]):
            axis.plot(log["t"], ratio[:, j], lw=0.8, label=f"joint {j + 1}")
        axis.axhline(1.0, color="#c44e52", lw=1.2, label="robot file's limit")
        axis.set_title(textwrap.fill(run_label(results, name), 40))
        axis.set_xlabel("t [s]")
        axis.set_ylabel("|τ_j| / τ_max,j")
    for axis in flat[len(logs) :]:
        axis.set_visible(False)
    _legend_below(figure, flat, 4)
    return figure


@_styled
def campaign_histograms(table: Mapping[str, np.ndarray], title: str) -> Figure:
    """Histograms of a campaign's RMS(p̃) and peak |p̃| [mm], successes and failures stacked."""
    success = np.asarray(table["success"], dtype=bool)
    figure, axes = _figure(3.0, 1, 2)
    for axis, (key, label) in zip(
        axes[0], (("rms_position_error_mm", "RMS(p̃) [mm]"), ("peak_position_error_mm", "peak |p̃| [mm]")), strict=True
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
    _legend_below(figure, axes[0], 2)
    figure.suptitle(title)
    return figure


@_styled
def campaign_worst(log: Mapping[str, np.ndarray], coordinates: list[str], title: str) -> Figure:
    """‖p̃(t)‖ and ‖φ̃(t)‖ of a campaign's worst run."""
    position = [i for i, c in enumerate(coordinates) if c in ("x", "y", "z")]
    angles = [i for i, c in enumerate(coordinates) if c in ("alpha", "beta", "gamma")]
    figure, axes = _figure(2.8, 1, 2)
    if log["t"].size:
        axes[0][0].plot(log["t"], np.linalg.norm(log["x_error"][:, position], axis=1) * 1e3, lw=1, color="#c44e52")
        if angles:
            axes[0][1].plot(log["t"], np.linalg.norm(log["x_error"][:, angles], axis=1), lw=1, color="#c44e52")
    axes[0][0].set_ylabel("‖p̃‖ [mm]")
    axes[0][1].set_ylabel("‖φ̃‖ [rad]")
    for axis in axes[0]:
        axis.set_xlabel("t [s]")
        axis.grid(alpha=0.3)
    figure.suptitle(title)
    return figure


@_styled
def spectral_radii(results: Mapping[str, Any]) -> Figure:
    """The frozen-configuration certificate's spectral radius per RMRC period over the sampled configurations,
    sorted, for every verified set (domain and task-path configurations together)."""
    figure, axes = _figure(3.4)
    axis = axes[0][0]
    values = [1.0]
    for label, certificate in results.get("verify", {}).items():
        radii = np.sort(np.array(certificate.get("per_configuration", {}).get("spectral_radius", []), dtype=float))
        if radii.size:
            axis.plot(np.linspace(0, 1, radii.size), radii, lw=1.5, label=label)
            values += [float(v) for v in radii if np.isfinite(v) and v > 0]
    axis.axhline(1.0, color="#c44e52", lw=1.2, ls="--", label="ρ = 1 (stability limit)")
    axis.set_yscale("log")
    low, high = min(values) / 1.1, max(values) * 1.1
    axis.set_ylim(low, high)
    _log_ticks(axis, "y", low, high)
    axis.set_xlabel("share of the sampled configurations (sorted)")
    axis.set_ylabel("ρ(A(q*)) per RMRC period")
    axis.grid(alpha=0.3, which="both")
    _legend_below(figure, [axis], 3)
    return figure


@_styled
def predicted_peaks(results: Mapping[str, Any]) -> Figure:
    """Predicted (frozen-configuration bound) against simulated peak position error after the first 0.5 s."""
    rows = [(label, row) for label, row in results.get("sets", {}).items()
            if row.get("predicted_peak_position_mm") is not None]  # fmt: skip
    figure, axes = _figure(3.2)
    axis = axes[0][0]
    x = np.arange(len(rows))
    axis.bar(x - 0.2, [r["peak_position_error_after_settling_mm"] or np.nan for _, r in rows], 0.4,
             label="simulated peak |p̃| after 0.5 s", color="#4c72b0")  # fmt: skip
    axis.bar(x + 0.2, [r["predicted_peak_position_mm"] for _, r in rows], 0.4,
             label="predicted bound (frozen configuration)", color="#dd8452")  # fmt: skip
    axis.set_xticks(x, [label for label, _ in rows])
    axis.set_ylabel("peak |p̃| [mm]")
    axis.grid(alpha=0.3, axis="y")
    _legend_below(figure, [axis], 2)
    return figure


@_styled
def pareto(results: Mapping[str, Any]) -> Figure:
    """RMS(p̃) against the uniform gain margin in K over each tracking synthesis's feasible candidates, its Pareto
    front, the recommended set and the chapter's set of the same case."""
    tracking_results = results.get("tracking", {})
    count = max(len(tracking_results), 1)
    columns = min(count, 2)
    rows = -(-count // columns)
    figure, grid = _figure(3.2 * rows + 0.6, rows, columns)
    axes = grid.reshape(1, -1)
    for axis in axes[0][count:]:
        axis.set_visible(False)
    for axis, (key, document) in zip(axes[0], tracking_results.items(), strict=False):
        points = [(c["uniform_K_gain_margin"], c["rms_position_mm"]) for c in document.get("candidates", [])
                  if c["feasible"] and c.get("uniform_K_gain_margin") is not None]  # fmt: skip
        if points:
            margins, rms = zip(*points, strict=True)
            axis.scatter(margins, rms, s=12, color="#8c8c8c", label="feasible candidates")
        front = [(c["uniform_K_gain_margin"], c["rms_position_mm"]) for c in document.get("pareto", [])
                 if c.get("uniform_K_gain_margin") is not None and c.get("rms_position_mm") is not None]  # fmt: skip
        if front:
            margins, rms = zip(*sorted(front), strict=True)
            axis.plot(margins, rms, "-o", ms=3, color="#4c72b0", label="Pareto front")
        recommended = document.get("recommended")
        if recommended and recommended.get("uniform_K_gain_margin") is not None:
            verdict = "certified" if document.get("certified_on_every_arm") else "NOT certified"
            axis.scatter([recommended["uniform_K_gain_margin"]], [recommended["rms_position_mm"]], marker="*", s=160,
                         color="#55a868", zorder=5, label=f"recommended, {verdict}")  # fmt: skip
        chapter = document.get("chapter")
        if chapter and chapter.get("uniform_K_gain_margin") is not None and chapter.get("rms_position_mm"):
            value = chapter["rms_position_mm"]
            axis.scatter([chapter["uniform_K_gain_margin"]], [value], marker="D", s=50, color="#c44e52", zorder=5,
                         label="the chapter's set" + ("" if chapter["feasible"] else " (fails the constraints)"))  # fmt: skip
        axis.set_xlabel(
            "uniform gain margin in K, the synthesis's estimate\n(nominal arm, two of the path's configurations)"
        )
        axis.set_ylabel("simulated RMS(p̃) [mm]")
        axis.set_yscale("log")
        rms_values = [v for _, v in points + front if v and v > 0]
        if rms_values:
            low, high = min(rms_values) / 1.2, max(rms_values) * 1.2
            if chapter and chapter.get("rms_position_mm"):
                low, high = min(low, chapter["rms_position_mm"] / 1.2), max(high, chapter["rms_position_mm"] * 1.2)
            axis.set_ylim(low, high)
            _log_ticks(axis, "y", low, high)
        axis.set_title(document.get("label") or f"case {key}")
        axis.grid(alpha=0.3, which="both")
    _legend_below(figure, axes[0][:count], 4)
    return figure


#: Marker of each torque-mode inner loop in the margin-front figure.
ARCHITECTURE_STYLE = {"pi": ("o", "#4c72b0"), "pi+gravity": ("s", "#dd8452"), "scheduled": ("^", "#55a868")}


@_styled
def margin_front(results: Mapping[str, Any]) -> Figure:
    """Simulated RMS(p̃) of case A's recommended set against the gain margin required at every breaking point and
    configuration (its phase margin with it), one line per inner loop; a hollow marker: recommended but not
    certified on every arm; a cross at the top: nothing to recommend under that requirement."""
    fronts = results.get("margin_fronts") or {}
    figure, axes = _figure(3.4)
    axis = axes[0][0]
    values = [p["rms_position_mm"] for points in fronts.values() for p in points if p.get("rms_position_mm")]
    top = max(values) * 1.5 if values else 10.0
    for architecture, points in fronts.items():
        marker, color = ARCHITECTURE_STYLE.get(architecture, ("o", "#8c8c8c"))
        found = [p for p in points if p.get("rms_position_mm")]
        if found:
            axis.plot([p["gain_margin"] for p in found], [p["rms_position_mm"] for p in found], "-", color=color,
                      lw=1, label=architecture)  # fmt: skip
            for p in found:
                filled = bool(p.get("certified_on_every_arm"))
                axis.plot([p["gain_margin"]], [p["rms_position_mm"]], marker, ms=6, color=color,
                          markerfacecolor=color if filled else "none")  # fmt: skip
        missing = [p for p in points if not p.get("rms_position_mm")]
        if missing:
            axis.plot([p["gain_margin"] for p in missing], [top] * len(missing), "x", ms=7, color=color,
                      label=f"{architecture}: nothing to recommend")  # fmt: skip
    axis.plot([], [], "o", color="#8c8c8c", markerfacecolor="none", label="recommended, NOT certified on every arm")
    gains = sorted({p["gain_margin"] for points in fronts.values() for p in points})
    phases = {p["gain_margin"]: p["phase_margin_deg"] for points in fronts.values() for p in points}
    axis.set_xticks(gains, [f"{g:g} / {phases[g]:g}°" for g in gains])
    axis.set_xlabel("required gain margin / phase margin (every breaking point, every configuration, every arm)")
    axis.set_ylabel("simulated RMS(p̃) [mm]")
    axis.set_yscale("log")
    if values:
        low, high = min(values) / 1.3, top * 1.2
        axis.set_ylim(low, high)
        _log_ticks(axis, "y", low, high)
    axis.grid(alpha=0.3, which="both")
    _legend_below(figure, [axis], 3)
    return figure
