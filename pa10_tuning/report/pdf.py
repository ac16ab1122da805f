"""PDF rendering of the report with fpdf2 (pure Python; a Unicode font from matplotlib's data)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
from fpdf import FPDF, XPos, YPos
from fpdf.fonts import FontFace

from .document import Figure, Items, Num, Paragraph, Report, Table


def _font_path(name: str) -> str:
    return str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name)


class _Document(FPDF):
    def __init__(self, title: str) -> None:
        super().__init__(orientation="portrait", unit="mm", format="A4")
        self.report_title = title
        self.add_font("DejaVu", "", _font_path("DejaVuSans.ttf"))
        self.add_font("DejaVu", "B", _font_path("DejaVuSans-Bold.ttf"))
        self.set_auto_page_break(True, margin=15)
        self.set_margins(14, 14, 14)

    def footer(self) -> None:
        self.set_y(-12)
        self.set_font("DejaVu", size=7)
        self.set_text_color(120)
        self.cell(0, 6, f"{self.report_title} — page {self.page_no()}", align="C")
        self.set_text_color(0)


def render_pdf(report: Report) -> bytes:
    """The report as PDF bytes: the same sections, paragraphs, tables and figures as the HTML."""
    pdf = _Document(report.title)
    pdf.add_page()
    pdf.set_font("DejaVu", "B", 15)
    pdf.multi_cell(0, 8, report.title, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.set_font("DejaVu", size=9)
    pdf.multi_cell(0, 5, report.subtitle, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
    pdf.ln(2)
    for section in report.sections:
        if section.id != "summary":
            pdf.add_page()
        pdf.set_font("DejaVu", "B", 12)
        pdf.multi_cell(0, 7, section.title, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1)
        for block in section.blocks:
            _block(pdf, block)
    return bytes(pdf.output())


def _block(pdf: FPDF, block: object) -> None:
    width = pdf.epw
    if isinstance(block, Paragraph):
        pdf.set_font("DejaVu", "B" if block.emphasis else "", 8.5)
        pdf.multi_cell(0, 4.4, block.text, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1.5)
    elif isinstance(block, Items):
        pdf.set_font("DejaVu", size=8)
        for item in block.items:
            pdf.multi_cell(0, 4.2, f"• {item}", new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(1.5)
    elif isinstance(block, Table):
        columns = len(block.header)
        size = 7 if columns <= 6 else 5.5
        pdf.set_font("DejaVu", size=size)
        heading = FontFace(emphasis="BOLD", fill_color=(238, 242, 248))
        with pdf.table(width=width, line_height=size * 0.55, headings_style=heading, text_align="LEFT") as table:
            row = table.row()
            for head in block.header:
                row.cell(head)
            for values in block.rows:
                row = table.row()
                for cell in values:
                    row.cell(cell.text if isinstance(cell, Num) else str(cell))
        if block.caption:
            pdf.set_font("DejaVu", size=7)
            pdf.multi_cell(0, 3.8, block.caption, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(2)
    elif isinstance(block, Figure):
        image = io.BytesIO(block.png)
        pdf.image(image, w=width)
        pdf.set_font("DejaVu", size=7)
        pdf.multi_cell(0, 3.8, block.caption, new_x=XPos.LMARGIN, new_y=YPos.NEXT)
        pdf.ln(2)
