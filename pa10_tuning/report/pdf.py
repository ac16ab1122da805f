"""PDF rendering of the report with fpdf2 (pure Python; a Unicode font from matplotlib's data).

Layout rules, so that the printed report reads well:

* the document's title, subject, author and creator are in the PDF metadata;
* figures are placed at their own size (the figure module draws them at most the text width), so that their
  fonts print at the sizes they were drawn with; a figure is kept with its caption;
* table columns are as wide as their longest unbreakable piece of text (a word, or the part of a path or
  compound up to a ``/`` or ``-``), so that no word is broken inside; the font shrinks, down to
  :data:`SMALLEST_TABLE_FONT_PT`, until the columns fit;
* sections follow each other on the page; a heading is kept with the start of what follows it, a paragraph
  ending in a colon with the block it introduces, and a short list (at most :data:`SHORT_LIST_SHARE` of a page)
  is never split; a longer one starts where it is and flows on, so that it leaves no page half empty.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from pathlib import Path

import matplotlib
from fpdf import FPDF, XPos, YPos
from fpdf.enums import MethodReturnValue
from fpdf.fonts import FontFace

from .blocks import Block, Figure, Items, Paragraph, Report, Table, plain

FONT = "DejaVu"
#: Table font sizes tried in turn [pt]: the first at which every column fits its longest piece of text.
TABLE_FONT_PT = (7.0, 6.5, 6.0, 5.5, 5.0)
SMALLEST_TABLE_FONT_PT = TABLE_FONT_PT[-1]
#: Left and right padding of a table cell [mm].
CELL_PADDING_MM = 0.8
#: Where a cell's text may break besides spaces: after a slash or a hyphen inside a word (a zero-width space).
_BREAK_AFTER = re.compile(r"(?<=[-/])(?=\w)")
_PIECES = re.compile(r"\s+|(?<=[-/])")
#: Keep at least this much of a section's first block with its heading [mm].
HEADING_KEEP_MM = 30.0
#: A list at most this share of a page high moves whole to the next page rather than be split.
SHORT_LIST_SHARE = 1 / 3


def _font_path(name: str) -> str:
    return str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name)


class _Document(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="portrait", unit="mm", format="A4")
        self.report_title = title
        self.add_font(FONT, "", _font_path("DejaVuSans.ttf"))
        self.add_font(FONT, "B", _font_path("DejaVuSans-Bold.ttf"))
        self.set_auto_page_break(True, margin=15)
        self.set_margins(14, 14, 14)

    def footer(self) -> None:
        self.set_y(-12)
        self.set_font(FONT, size=7)
        self.set_text_color(120)
        self.cell(0, 6, f"{self.report_title} — page {self.page_no()}", align="C")
        self.set_text_color(0)

    @property
    def space_left(self) -> float:
        """What remains of the page above the bottom margin [mm]."""
        return self.page_break_trigger - self.get_y()

    @property
    def page_height(self) -> float:
        """The usable height of a page [mm]."""
        return self.page_break_trigger - self.t_margin

    def text_height(self, text: str, line_height: float, width: float = 0) -> float:
        """Height [mm] that ``multi_cell`` would take for the text in the current font."""
        lines = self.multi_cell(width, line_height, text, dry_run=True, output=MethodReturnValue.LINES)
        assert isinstance(lines, list)  # the LINES output is a list of strings
        return len(lines) * line_height

    def keep(self, height: float) -> None:
        """Start a new page unless ``height`` [mm] fits on this one (when it fits on a page at all)."""
        if height > self.space_left and height <= self.page_height:
            self.add_page()


def render_pdf(report: Report) -> bytes:
    """The report as PDF bytes: the same sections, paragraphs, tables and figures as the HTML."""
    from .. import __version__

    pdf = _Document(report.title)
    pdf.set_title(report.title)
    pdf.set_subject(report.subtitle)
    pdf.set_author("pa10-tune")
    pdf.set_creator(f"pa10-tune {__version__} (fpdf2)")
    pdf.set_keywords("PA10, RMRC, joint-velocity PI, Proposition 1, stability certificate")
    pdf.set_lang("en")
    pdf.add_page()
    pdf.set_font(FONT, "B", 15)
    pdf.multi_cell(0, 8, report.title, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.set_font(FONT, size=9)
    pdf.multi_cell(0, 5, report.subtitle, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.ln(2)
    for section in report.sections:
        pdf.set_font(FONT, "B", 12)
        heading = pdf.text_height(section.title, 7) + 1
        first = _height(pdf, section.blocks[0]) if section.blocks else 0.0
        pdf.keep(heading + min(first, HEADING_KEEP_MM))
        pdf.set_font(FONT, "B", 12)
        pdf.ln(2)
        pdf.multi_cell(0, 7, section.title, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1)
        for index, block in enumerate(section.blocks):
            following = section.blocks[index + 1] if index + 1 < len(section.blocks) else None
            if isinstance(block, Paragraph) and following is not None and block.plain.rstrip().endswith(":"):
                whole = _height(pdf, following)  # a short list moves whole: keep it all
                start = whole if isinstance(following, Items) and _short(pdf, whole) else None
                pdf.keep(_height(pdf, block) + (start if start is not None else _height(pdf, following, True)))
            _block(pdf, block)
    return bytes(pdf.output())


def _height(pdf: _Document, block: Block, start_only: bool = False) -> float:
    """The height [mm] a block takes (for lists and tables with ``start_only``: their first entry)."""
    if isinstance(block, Paragraph):
        pdf.set_font(FONT, "B" if block.emphasis else "", 8.5)
        return pdf.text_height(block.plain, 4.4) + 1.5
    if isinstance(block, Items):
        pdf.set_font(FONT, size=8)
        items = block.items[:1] if start_only else block.items
        return sum(pdf.text_height(f"• {plain(item)}", 4.2) for item in items) + 1.5
    if isinstance(block, Figure):
        return _figure_size(pdf, block)[1] + _caption_height(pdf, block.caption) + 2
    if isinstance(block, Table):
        return 20.0  # the heading and a row or two; the rest may flow onto the next page
    return 0.0


def _short(pdf: _Document, height: float) -> bool:
    """A list this high [mm] is kept whole (:data:`SHORT_LIST_SHARE`)."""
    return height <= SHORT_LIST_SHARE * pdf.page_height


def _caption_height(pdf: _Document, caption: str) -> float:
    pdf.set_font(FONT, size=7)
    return pdf.text_height(caption, 3.8)


def _figure_size(pdf: _Document, block: Figure) -> tuple[float, float]:
    """Printed width and height [mm]: the figure's own size, shrunk only if it is wider or taller than a page."""
    width = block.image.width_in * 25.4
    height = block.image.height_in * 25.4
    scale = min(1.0, pdf.epw / width, (pdf.page_height - 12) / height)
    return width * scale, height * scale


def column_widths(pdf: FPDF, header: Sequence[str], rows: Sequence[Sequence[str]], width: float) -> list[float] | None:
    """Column widths [mm] in the current font at which every piece of text fits unbroken, or None.

    Each column gets at least its longest piece (words, split after ``/`` and ``-``) plus padding; the
    remaining width goes to the columns in proportion to how much their longest cell lacks.
    """
    columns = len(header)
    needed = [0.0] * columns
    wanted = [0.0] * columns
    style = pdf.font_style
    for r, values in enumerate([header, *rows]):
        pdf.set_font(style="B" if r == 0 else "")
        for c, text in enumerate(values):
            pieces = [p for p in _PIECES.split(text) if p]
            longest = max((pdf.get_string_width(p) for p in pieces), default=0.0)
            needed[c] = max(needed[c], longest + 2 * CELL_PADDING_MM + 0.4)
            wanted[c] = max(wanted[c], pdf.get_string_width(text) + 2 * CELL_PADDING_MM + 0.4)
    pdf.set_font(style=style)
    spare = width - sum(needed)
    if spare < 0:
        return None
    lacking = [max(w - n, 0.0) for w, n in zip(wanted, needed, strict=True)]
    total = sum(lacking)
    if total <= spare:
        widths = [n + extra for n, extra in zip(needed, lacking, strict=True)]
        leftover = width - sum(widths)
        return [w + leftover * w / sum(widths) for w in widths]
    return [n + spare * extra / total for n, extra in zip(needed, lacking, strict=True)]


def _table(pdf: _Document, block: Table) -> None:
    header = list(block.header)
    rows = [[plain(cell) for cell in values] for values in block.rows]
    widths = None
    size = SMALLEST_TABLE_FONT_PT
    for size in TABLE_FONT_PT:
        pdf.set_font(FONT, size=size)
        widths = column_widths(pdf, header, rows, pdf.epw)
        if widths is not None:
            break
    pdf.set_font(FONT, size=size)
    pdf.keep(20.0)
    heading = FontFace(emphasis="BOLD", fill_color=(238, 242, 248))
    with pdf.table(
        width=pdf.epw, col_widths=widths, line_height=size * 0.55, headings_style=heading, text_align="LEFT",
        padding=(0.5, CELL_PADDING_MM),
    ) as table:  # fmt: skip
        bold = FontFace(emphasis="BOLD")
        for r, values in enumerate([header, *rows]):
            row = table.row()
            for c, text in enumerate(values):
                row.cell(_BREAK_AFTER.sub("\u200b", text), style=bold if block.row_headers and c == 0 and r else None)
    if block.caption:
        pdf.set_font(FONT, size=7)
        pdf.multi_cell(0, 3.8, block.caption, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.ln(2)


def _block(pdf: _Document, block: Block) -> None:
    if isinstance(block, Paragraph):
        pdf.set_font(FONT, "B" if block.emphasis else "", 8.5)
        pdf.multi_cell(0, 4.4, block.plain, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1.5)
    elif isinstance(block, Items):
        whole = _height(pdf, block)
        pdf.keep(whole if _short(pdf, whole) else _height(pdf, block, True))
        pdf.set_font(FONT, size=8)
        for item in block.items:
            pdf.multi_cell(0, 4.2, f"• {plain(item)}", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1.5)
    elif isinstance(block, Table):
        _table(pdf, block)
    elif isinstance(block, Figure):
        width, height = _figure_size(pdf, block)
        pdf.keep(height + _caption_height(pdf, block.caption) + 2)
        pdf.image(io.BytesIO(block.png), x=pdf.l_margin + (pdf.epw - width) / 2, w=width, h=height)
        pdf.set_font(FONT, size=7)
        pdf.multi_cell(0, 3.8, block.caption, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(2)
