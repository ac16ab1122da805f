"""The report's content as a renderer-independent model: sections of paragraphs, lists, tables and figures.

Both renderers (HTML, PDF) walk the same :class:`Report`, so the two files have the same content. Every number
is a :class:`Num` that keeps the dotted ``results.json`` path it comes from (``Num.key``), in a table cell or
inside a sentence (a :class:`Phrase`), so that a test can check every printed figure against ``results.json``.
Numbers are printed one way (:mod:`pa10_tuning.wording`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from ..wording import format_number, format_percent
from . import figures

__all__ = [
    "Block",
    "Cell",
    "Figure",
    "Items",
    "Num",
    "Paragraph",
    "Phrase",
    "Report",
    "Section",
    "Table",
    "format_number",
    "lookup",
    "num",
    "plain",
]

NumberKind = Literal["number", "percent"]


@dataclass(frozen=True)
class Num:
    """A number from results.json, with the dotted path it comes from.

    Attributes:
        value: The value as stored (a text from results.json, such as a caveat, is printed as it is).
        key: Its dotted path in results.json (list indices as integers).
        unit: Printed after it (not for percentages).
        kind: ``number`` (:func:`~pa10_tuning.wording.format_number`) or ``percent``, a share in [0, 1]
            printed as a percentage (:func:`~pa10_tuning.wording.format_percent`).
    """

    value: float | int | bool | str | None
    key: str
    unit: str = ""
    kind: NumberKind = "number"

    @property
    def text(self) -> str:
        if self.kind == "percent":
            return format_percent(self.value)
        if not self.unit or self.value is None:
            return format_number(self.value)
        return format_number(self.value) + ("" if self.unit == "°" else " ") + self.unit


@dataclass(frozen=True)
class Phrase:
    """Text with numbers in it that keep their keys: ``Phrase(("RMS(p̃) ", Num(...), ", certified"))``."""

    parts: tuple[str | Num, ...]

    @property
    def text(self) -> str:
        return "".join(p.text if isinstance(p, Num) else p for p in self.parts)

    def numbers(self) -> list[Num]:
        return [p for p in self.parts if isinstance(p, Num)]


Cell = str | Num | Phrase
Text = str | Phrase


def plain(text: Cell) -> str:
    """What a cell, a paragraph or a list item prints."""
    return text if isinstance(text, str) else text.text


@dataclass(frozen=True)
class Paragraph:
    text: Text
    emphasis: bool = False

    @property
    def plain(self) -> str:
        return plain(self.text)


@dataclass(frozen=True)
class Items:
    items: tuple[Text, ...]


@dataclass(frozen=True)
class Table:
    header: tuple[str, ...]
    rows: tuple[tuple[Cell, ...], ...]
    caption: str = ""
    #: The first column names the rows (a table read across, one column per gain set).
    row_headers: bool = False


@dataclass(frozen=True)
class Figure:
    image: figures.Image
    caption: str
    name: str

    @property
    def png(self) -> bytes:
        return self.image.png


Block = Paragraph | Items | Table | Figure


@dataclass(frozen=True)
class Section:
    id: str
    title: str
    blocks: tuple[Block, ...]


@dataclass(frozen=True)
class Report:
    title: str
    subtitle: str
    sections: tuple[Section, ...] = field(default=())


def lookup(results: Mapping[str, Any], key: str) -> Any:
    """The value at a dotted path of results.json (list indices as integers)."""
    node: Any = results
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def num(results: Mapping[str, Any], key: str, unit: str = "", kind: NumberKind = "number") -> Num:
    """The number at ``key`` of results.json."""
    return Num(lookup(results, key), key, unit, kind)
