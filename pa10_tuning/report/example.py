"""Refresh ``reports/example/`` from a run folder: the report, its tracking figure and a picture of its first screen.

``python -m pa10_tuning.report.example --from reports/pa10_7ce --to reports/example`` copies ``report.html`` and
``report.pdf`` (re-rendered from the folder's ``results.json`` first, so that they are this version's), draws the
report's tracking figure to ``tracking.png``, and, where Debian's ``chromium`` is installed (``apt-get install -y
chromium``), writes ``report_summary.png``: the report's first screen (the title and "Gains to load") in a headless
browser. Nothing is recomputed; every file is written atomically.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from ..errors import ToolkitError
from ..fileio import write_atomic
from . import figures, load_results, render_report

#: The browser window of the README's picture [px]: the report's title and its "Gains to load" section.
SCREEN_PX = (1280, 1500)


def refresh(source: Path, target: Path) -> list[Path]:
    """Write the example files of the run folder ``source`` into ``target``; the files written."""
    render_report(source)
    target.mkdir(parents=True, exist_ok=True)
    written = [write_atomic(target / name, (source / name).read_bytes()) for name in ("report.html", "report.pdf")]
    results = load_results(source)
    written.append(write_atomic(target / "tracking.png", figures.render(figures.tracking(results, source)).png))
    picture = screenshot(target / "report.html")
    if picture is not None:
        written.append(write_atomic(target / "report_summary.png", picture))
    return written


def screenshot(page: Path) -> bytes | None:
    """The first screen of an HTML page in headless Chromium (PNG), or None without a ``chromium`` on the path."""
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return None
    with tempfile.TemporaryDirectory() as scratch:
        picture = Path(scratch) / "screen.png"
        subprocess.run(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={Path(scratch) / 'profile'}", "--force-device-scale-factor=1",
             f"--window-size={SCREEN_PX[0]},{SCREEN_PX[1]}", f"--screenshot={picture}", page.resolve().as_uri()],
            check=True, capture_output=True, timeout=120,
        )  # fmt: skip
        return picture.read_bytes()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pa10_tuning.report.example", description=__doc__.splitlines()[0])
    parser.add_argument("--from", dest="source", type=Path, required=True, help="a folder written by 'pa10-tune run'")
    parser.add_argument(
        "--to", dest="target", type=Path, default=Path("reports/example"), help="default reports/example"
    )
    args = parser.parse_args(argv)
    try:
        written = refresh(args.source, args.target)
    except ToolkitError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    if shutil.which("chromium") is None and shutil.which("chromium-browser") is None:
        print(
            "no chromium on the path: report_summary.png not refreshed (apt-get install -y chromium)", file=sys.stderr
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
