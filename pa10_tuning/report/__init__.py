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

from ..errors import InputError, SchemaError
from ..fileio import check_output_folder, is_temporary, write_atomic
from .document import Report, build_report
from .pdf import render_pdf

__all__ = ["Report", "build_report", "load_results", "render_html", "render_report"]


#: The sections of results.json that every report reads, and what each must be.
REQUIRED_SECTIONS = {
    "inputs": dict, "versions": dict, "bounds": dict, "certificates": dict, "synthesis": dict,
    "sampled_data": dict, "simulations": dict,
}  # fmt: skip


def load_results(folder: str | Path) -> dict[str, Any]:
    """Read ``results.json`` of a run folder; raise :class:`SchemaError` if it is missing or not one.

    Temporary files of an interrupted write (``.results.json.*.tmp``) are never read: without results.json
    the run did not finish, and the message says so.
    """
    folder = Path(folder)
    path = folder / "results.json"
    try:
        results = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        interrupted = folder.is_dir() and any(is_temporary(p.name) for p in folder.iterdir())
        reason = "the run was interrupted before it wrote results.json" if interrupted else "it has no results.json"
        raise SchemaError("--from", str(folder), f"a folder written by 'pa10-tune run' ({reason})") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SchemaError("results.json", str(path), f"a readable JSON file ({exc})") from exc
    if not isinstance(results, dict) or results.get("schema") != "pa10_tuning.run":
        raise SchemaError(
            f"{path}: schema", results.get("schema") if isinstance(results, dict) else None, "'pa10_tuning.run'"
        )
    for key, kind in REQUIRED_SECTIONS.items():
        if not isinstance(results.get(key), kind):
            raise SchemaError(
                f"{path}: {key}", results.get(key, "missing"), "the section that 'pa10-tune run' writes there"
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
    check_output_folder(folder, "--from", ("report.html", "report.pdf"))
    for extra in campaigns or []:
        summary_path = Path(extra) / "summary.json"
        try:
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SchemaError("--campaign", str(extra), f"a folder written by 'pa10-tune campaign' ({exc})") from exc
        if (
            not isinstance(summary, dict)
            or summary.get("schema") != "pa10_tuning.campaign_summary"
            or "gains" not in summary
        ):
            raise SchemaError(
                "--campaign", str(extra), "a folder written by 'pa10-tune campaign' (no campaign summary)"
            )
        label = f"{Path(extra).name}"
        results.setdefault("campaigns", {})[label] = {
            "folder": str(Path(extra).resolve()), "gains": summary["gains"], "summary": summary
        }  # fmt: skip
    try:
        report = build_report(results, folder)
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, IndexError) as exc:  # a results.json edited or cut short
        raise SchemaError(
            str(folder / "results.json"), f"{type(exc).__name__}: {exc}", "a complete results.json of 'pa10-tune run'"
        ) from exc
    html = render_html(report, str(folder / "results.json"))
    pdf = render_pdf(report)
    return [write_atomic(folder / "report.html", html), write_atomic(folder / "report.pdf", pdf)]
