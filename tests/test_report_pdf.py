"""The PDF renderer on small hand-made reports: metadata, table cells, lists at a page break, figure resolution.

Fast (no pipeline run): each report is built from the document model directly.
"""

from __future__ import annotations

import io
import re

import matplotlib.pyplot as plt
import pytest
from pypdf import PdfReader

from pa10_tuning.report import figures
from pa10_tuning.report.document import Figure, Items, Paragraph, Report, Section, Table
from pa10_tuning.report.pdf import render_pdf


def _read(report: Report) -> PdfReader:
    return PdfReader(io.BytesIO(render_pdf(report)))


def _pages(reader: PdfReader) -> list[str]:
    return [page.extract_text() for page in reader.pages]


def test_pdf_metadata_carries_the_title():
    report = Report("Stability report: test arm, task line", "a subtitle", (Section("s", "S", (Paragraph("x"),)),))
    metadata = _read(report).metadata
    assert metadata.title == "Stability report: test arm, task line"
    assert metadata.subject == "a subtitle"
    assert metadata.author == "pa10-tune" and metadata.creator.startswith("pa10-tune")


def test_table_cells_break_between_words_only():
    # 14 columns, as the report's summary table: fpdf2 alone breaks "recommended" inside ("recommende d").
    header = (*(f"heading {k}" for k in range(13)), "frozen-configuration certificate")
    row = ("recommended B (tracking)", "B", "FAILED (ran to the end): limit cycle on joint(s) 5, 6, 7", "0.4331 mm",
           "0.001192 rad", "7.45 mm", "0.0", "no", "not certified", "0.9957", "–", "not certified", "4.2e+07",
           "gains/tracking_case_b/gains.yaml")  # fmt: skip
    report = Report("T", "s", (Section("s", "S", (Table(header, (row, row)),)),))
    text = "\n".join(_pages(_read(report))).replace("\u200b", "")
    words = {w for cell in row + header for w in re.split(r"\s+|(?<=[-/])", cell) if len(w) > 3}
    for word in words:  # every word (or path / compound piece) is printed whole, on one line
        assert word in text, word
    assert "recommended" in text and "recommende\n" not in text


@pytest.mark.parametrize("filler_lines", range(80, 90))
def test_a_short_list_is_not_split_across_pages(filler_lines):
    # A paragraph fills most of the first page; for some of these lengths the five bullets after it would
    # straddle the page break (fpdf2 alone leaves 1 to 4 of them on the next page at 83 to 86).
    filler = Paragraph(
        " ".join(["filler words that take up the width of a whole printed line of text here"] * filler_lines)
    )
    bullets = Items(tuple(f"bullet number {k}, long enough to need a line of its own" for k in range(5)))
    report = Report("T", "s", (Section("summary", "S", (filler, Paragraph("The list:"), bullets)),))
    pages = _pages(_read(report))
    holding = [i for i, page in enumerate(pages) if "bullet number" in page]
    assert len(holding) == 1, holding
    assert all(f"bullet number {k}" in pages[holding[0]] for k in range(5))
    assert "The list:" in pages[holding[0]]  # the line introducing the list goes with it


def test_sections_follow_each_other_without_a_page_each():
    sections = tuple(Section(f"s{k}", f"Section {k}", (Items(("one bullet", "two bullets")),)) for k in range(4))
    pages = _pages(_read(Report("T", "s", sections)))
    assert len(pages) == 1  # no page holding two bullets and nothing else


def _placements(reader: PdfReader) -> list[tuple[float, int]]:
    """(printed width [pt], pixel width) of every image drawn, read from the content streams."""
    placed = []
    for page in reader.pages:
        xobjects = page["/Resources"].get("/XObject", {})
        content = page.get_contents().get_data().decode("latin-1")
        for width, name in re.findall(r"([\d.]+) 0 0 [\d.]+ [\d.]+ [\d.]+ cm\s*/(\S+) Do", content):
            placed.append((float(width), int(xobjects["/" + name].get_object()["/Width"])))
    return placed


@pytest.mark.parametrize("width_in", [figures.TEXT_WIDTH_IN, 3.0])
def test_figures_are_printed_at_their_size_and_at_least_150_dpi(width_in):
    figure, axis = plt.subplots(figsize=(width_in, 2.0))
    axis.plot([0, 1], [0, 1], label="a line")
    image = figures.render(figure)
    report = Report("T", "s", (Section("s", "S", (Figure(image, "caption", "f"),)),))
    [(printed_pt, pixels)] = _placements(_read(report))
    assert printed_pt == pytest.approx(72 * width_in, rel=1e-3)  # at its own size: its fonts print as drawn
    assert pixels / (printed_pt / 72) >= 150
