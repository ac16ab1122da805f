"""The report's figures, drawn from small hand-made results: printable size and fonts, labelled ticks, legends off
the data, off-scale poles marked (issue 11, item 22)."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.text import Text

from pa10_tuning.report import figures

COORDINATES = ["x", "y", "z", "alpha", "beta", "gamma"]


def _histogram(low: float, high: float) -> dict:
    """A histogram on the bounds file's bins with samples only between low and high."""
    edges = np.logspace(-6.0, 4.0, 201)
    centres = np.sqrt(edges[:-1] * edges[1:])
    counts = np.where((centres >= low) & (centres <= high), 50, 0)
    return {"edges": edges.tolist(), "counts": [0, *counts.tolist(), 0]}


def _log(folder, name: str, seconds: float = 2.0) -> str:
    t = np.arange(0.0, seconds, 0.01)
    rng = np.random.default_rng(1)
    x_error = 1e-3 * rng.normal(size=(t.size, 6))
    tau = 10.0 * rng.normal(size=(t.size, 7))
    path = folder / f"{name}.npz"
    np.savez(path, t=t, x_error=x_error, z_norm=np.linalg.norm(x_error, axis=1), tau=tau)
    return path.name


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("logs")


@pytest.fixture(scope="module")
def results(folder) -> dict:
    poles_inside = [[0.5, 0.2], [0.5, -0.2], [0.9, 0.0]]
    inner = [
        {"joint": j, "at_M_min": {"poles": poles_inside}, "at_M_max": {"poles": [[0.3, 0.1], [0.3, -0.1]]}}
        for j in range(1, 8)
    ]
    inner_unstable = [dict(record) for record in inner]
    inner_unstable[6] = {
        "joint": 7,
        "at_M_min": {"poles": [[2.0e5, 0.0], [-1.0e4, 0.0], [0.2, 0.0]]},
        "at_M_max": {"poles": [[0.3, 0.1]]},
    }
    simulations = {
        name: {"log": _log(folder, name)}
        for name in (
            "case_a",
            "case_a_viscous",
            "case_b",
            "prop1_implementable",
            "recommended_a",
            "recommended_b",
            "prop1_certified_ideal",
        )
    }
    simulations["a_run_with_a_long_name_that_has_no_short_label_of_its_own_in_the_report"] = {
        "log": _log(folder, "long")
    }
    simulations["prop1_certified_ideal"]["certificate"] = {"sigma": 54.0, "ultimate_bound": 54.0}
    candidates = [
        {"uniform_K_gain_margin": 1.5 + 0.1 * k, "rms_position_mm": 0.4 + 0.01 * k, "feasible": True} for k in range(12)
    ]
    return {
        "inputs": {
            "robot": {"task_coordinates": COORDINATES, "effort_limit_Nm": [232, 232, 100, 100, 14.5, 14.5, 14.5]}
        },
        "bounds": {
            "constants": {"lambda_min_M": {"value": 0.29}, "lambda_max_M": {"value": 4.1}},
            "domain": {"s_min": 0.1},
            "histograms": {
                "lambda_min_M": _histogram(0.31, 0.45),
                "lambda_max_M": _histogram(1.2, 3.9),
                "sigma_min_J": _histogram(0.02, 0.9),
            },
            "sampling": {"samples": 3000, "seed": 0},
        },
        "certificates": {
            name: {
                mode: {"gamma_required_min": 10.0 ** (3 + k), "gamma_available": 10.0**k}
                for mode in ("rigorous", "paper")
            }
            for k, name in enumerate(
                ("paper_case_a", "prop1_implementable", "prop1_certified", "recommended_a", "recommended_b")
            )
        },
        "sampled_data": {
            "paper_case_a": {"inner": inner_unstable, "inner_period_s": 0.01},
            "prop1_implementable": {"inner": inner, "inner_period_s": 0.001},
            "prop1_certified": {"inner": inner, "inner_period_s": 0.001},
        },
        "synthesis": {
            "recommended": {"effort_use": [0.2, 0.3, 0.1, 0.4, 0.9, 0.8, 0.7]},
            "certified_not_implementable": {"effort_use": [3e4, 2e4, 1e4, 5e3, 7e4, 9e4, 1e5]},
        },
        "simulations": simulations,
        "verify": {
            label: {"per_configuration": {"spectral_radius": list(np.linspace(0.6, 0.99, 40) ** (k + 1))}}
            for k, label in enumerate(("paper_case_a", "paper_case_b", "recommended_a", "recommended_b"))
        },
        "sets": {
            label: {"predicted_peak_position_mm": 3.0 + k, "peak_position_error_after_settling_mm": 1.0 + k}
            for k, label in enumerate(("paper_case_a", "paper_case_b", "recommended_a", "recommended_b"))
        },
        "tracking": {
            case: {
                "candidates": candidates,
                "pareto": candidates[:4],
                "recommended": candidates[0],
                "chapter": {"uniform_K_gain_margin": 1.2, "rms_position_mm": 4.4, "feasible": False},
            }
            for case in ("A", "B")
        },
    }


@pytest.fixture(scope="module")
def drawn(results, folder) -> dict[str, Figure]:
    """Every figure of the report, drawn (so that ticks, labels and legends are laid out)."""
    table = {
        "success": [True, True, False, True],
        "rms_position_error_mm": [0.4, 0.5, 9.0, 0.45],
        "peak_position_error_mm": [2.0, 2.2, 30.0, 2.1],
    }
    log = {"t": np.arange(0, 1, 0.01), "x_error": np.full((100, 6), 1e-3)}
    drawn = {
        "histograms": figures.histograms(results),
        "gamma_gap": figures.gamma_gap(results),
        "poles": figures.poles(results),
        "effort": figures.effort(results),
        "tracking": figures.tracking(results, folder),
        "z_norm": figures.z_norm(results, folder),
        "torques": figures.torques(results, folder),
        "spectral_radii": figures.spectral_radii(results),
        "predicted_peaks": figures.predicted_peaks(results),
        "pareto": figures.pareto(results),
        "campaign_histograms": figures.campaign_histograms(table, "a campaign"),
        "campaign_worst": figures.campaign_worst(log, COORDINATES, "the worst run"),
    }
    for figure in drawn.values():
        figure.canvas.draw()
    return drawn


def _texts(figure: Figure) -> list[Text]:
    return [t for t in figure.findobj(Text) if t.get_visible() and t.get_text().strip()]


def _visible_tick_labels(axis, which: str) -> list[str]:
    ticks = (axis.xaxis if which == "x" else axis.yaxis).get_major_ticks()
    low, high = sorted(axis.get_xlim() if which == "x" else axis.get_ylim())
    return [
        tick.label1.get_text()
        for tick in ticks
        if low <= tick.get_loc() <= high and tick.label1.get_visible() and tick.label1.get_text().strip()
    ]


def test_every_figure_prints_at_the_text_width_with_fonts_of_8_pt_or_more(drawn):
    for name, figure in drawn.items():
        width, _ = figure.get_size_inches()
        assert width <= figures.TEXT_WIDTH_IN + 1e-9, name
        small = sorted({(t.get_fontsize(), t.get_text()) for t in _texts(figure) if t.get_fontsize() < 8.0})
        assert not small, (name, small[:3])


def test_every_figure_renders_at_150_dpi_or_more(results, folder):
    for name, figure in {"histograms": figures.histograms(results), "poles": figures.poles(results)}.items():
        width, _ = figure.get_size_inches()
        image = figures.render(figure)
        assert image.width_in == pytest.approx(width) and len(image.png) > 1000, name
        assert int.from_bytes(image.png[16:20], "big") >= 150 * width, name  # the PNG's pixel width: ≥ 150 dpi


def test_legends_cover_no_axes_and_fit_the_figure(drawn):
    for name, figure in drawn.items():
        renderer = figure.canvas.get_renderer()
        legends = list(figure.legends) + [a.get_legend() for a in figure.axes if a.get_legend() is not None]
        for legend in legends:
            box = legend.get_window_extent(renderer)
            frame = figure.bbox
            assert frame.x0 - 1 <= box.x0 and box.x1 <= frame.x1 + 1 and frame.y0 - 1 <= box.y0, name  # not cut off
            for axis in figure.axes:
                if axis.get_visible():
                    assert not box.overlaps(axis.get_window_extent(renderer)), (name, axis.get_title())


def test_every_axis_with_data_has_labelled_ticks(drawn):
    # The histograms' log axes spanned less than a decade, where matplotlib shows no major tick: no x labels.
    for name, figure in drawn.items():
        for axis in figure.axes:
            if not axis.get_visible() or not (axis.lines or axis.collections or axis.patches):
                continue
            for which in ("x", "y"):
                shared = (axis.get_shared_x_axes() if which == "x" else axis.get_shared_y_axes()).get_siblings(axis)
                labelled = max(len(_visible_tick_labels(sibling, which)) for sibling in shared)  # a shared axis
                assert labelled >= 2, (name, axis.get_title(), which)  # is labelled once, on the figure's edge


def test_poles_beyond_the_view_are_drawn_at_its_edge_and_counted(results):
    figure = figures.poles(results)
    figure.canvas.draw()
    axis = next(a for a in figure.axes if a.get_title().startswith("paper_case_a"))
    assert "2 poles off scale, |z| up to 2e+05" in axis.get_title()
    limit = axis.get_xlim()[1]
    assert 1.2 <= limit <= figures.POLE_VIEW_RADIUS
    edge = [
        c for c in axis.collections if c.get_offsets().shape[0] and np.all(np.hypot(*c.get_offsets().T) > 0.9 * limit)
    ]
    assert edge and sum(c.get_offsets().shape[0] for c in edge) == 2
    for collection in edge:
        points = collection.get_offsets()
        assert np.all(np.hypot(points[:, 0], points[:, 1]) <= limit)  # on the plot, not outside it
    assert np.sign(edge[0].get_offsets()[:, 0]).tolist() in ([1.0, -1.0], [-1.0, 1.0])  # in their directions
    others = [a for a in figure.axes if a.get_visible() and a is not axis]
    assert all("off scale" not in a.get_title() for a in others)
