"""Stage 5: the stability report, one self-contained HTML file and a PDF with the same content.

:func:`render_report` reads a run folder's ``results.json`` (and the simulation logs it names),
builds the renderer-independent :class:`~.document.Report` and writes ``report.html`` (Jinja2 template,
figures inline as base64 PNG) and ``report.pdf`` (fpdf2: pure Python, installs by pip alone, embeds a
Unicode TrueType font — DejaVu Sans, shipped with matplotlib — for the Greek symbols), atomically.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path
from typing import Any

import jinja2

from ..errors import SchemaError
from ..fileio import write_atomic
from .document import Report, build_report
from .pdf import render_pdf

__all__ = ["Report", "build_report", "load_results", "render_html", "render_report"]


def load_results(folder: str | Path) -> dict[str, Any]:
    """Read ``results.json`` of a run folder; raise :class:`SchemaError` if it is missing or not one."""
    path = Path(folder) / "results.json"
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise SchemaError(
            "--from", str(folder), "a folder written by 'pa10-tune run' (it has no results.json)"
        ) from exc
    except (OSError, json.JSONDecodeError) as exc:
        raise SchemaError("results.json", str(path), f"a readable JSON file ({exc})") from exc
    if not isinstance(results, dict) or results.get("schema") != "pa10_tuning.run":
        raise SchemaError(
            f"{path}: schema", results.get("schema") if isinstance(results, dict) else None, "'pa10_tuning.run'"
        )
    return results


def render_html(report: Report, source: str) -> str:
    """The report as one self-contained HTML document."""
    from .. import __version__
    from .document import Figure

    environment = jinja2.Environment(
        loader=jinja2.PackageLoader("pa10_tuning.report", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        trim_blocks=True,
        lstrip_blocks=True,
        undefined=jinja2.StrictUndefined,
    )
    images = {
        block.name: base64.b64encode(block.png).decode("ascii")
        for section in report.sections
        for block in section.blocks
        if isinstance(block, Figure)
    }
    return environment.get_template("report.html.j2").render(
        report=report, images=images, version=__version__, source=source
    )


def render_report(folder: str | Path, campaigns: list[Path] | None = None) -> list[Path]:
    """Write ``report.html`` and ``report.pdf`` into a run folder from its saved results.

    Args:
        folder: The folder written by ``pa10-tune run``.
        campaigns: Further campaign folders (written by ``pa10-tune campaign``) to show in the report.
    """
    folder = Path(folder)
    results = load_results(folder)
    for extra in campaigns or []:
        summary_path = Path(extra) / "summary.json"
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise SchemaError("--campaign", str(extra), f"a folder written by 'pa10-tune campaign' ({exc})") from exc
        if summary.get("schema") != "pa10_tuning.campaign_summary":
            raise SchemaError(
                "--campaign", str(extra), "a folder written by 'pa10-tune campaign' (no campaign summary)"
            )
        label = f"{Path(extra).name}"
        results.setdefault("campaigns", {})[label] = {
            "folder": str(Path(extra).resolve()), "gains": summary["gains"], "summary": summary
        }  # fmt: skip
    report = build_report(results, folder)
    html = render_html(report, str(folder / "results.json"))
    pdf = render_pdf(report)
    return [write_atomic(folder / "report.html", html), write_atomic(folder / "report.pdf", pdf)]
