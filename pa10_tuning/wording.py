"""How numbers, shares and counts are written, in one way for the report, the console and the certificates' text.

* :func:`format_number`: 4 significant digits; yes/no for booleans; a dash for none. A value below 1 is never
  written as 1 (nor one above 1 as 1): a spectral radius of 0.99996 reads ``0.99996``, not ``1``, since 1 is the
  stability boundary.
* :func:`format_percent`: a share in [0, 1] as a percentage with one decimal (``86.8 %``).
* :func:`plural`: a count and its noun (``1 candidate``, ``2 candidates``).
"""

from __future__ import annotations

import math
from typing import Any

#: Significant digits of every printed number.
SIGNIFICANT_DIGITS = 4
#: The most digits used to keep a value off 1 (:func:`format_number`).
MOST_DIGITS = 10


def format_number(value: Any) -> str:
    """How every number is printed: 4 significant digits, yes/no for booleans, a dash for none or not finite.

    A value that 4 digits would round onto 1 from either side gets the digits it needs to stay off it.
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "–"
        digits = SIGNIFICANT_DIGITS
        text = f"{value:.{digits}g}"
        while value != 1.0 and float(text) == 1.0 and digits < MOST_DIGITS:
            digits += 1
            text = f"{value:.{digits}g}"
        return text
    return str(value)


def format_percent(share: Any) -> str:
    """A share in [0, 1] as a percentage with one decimal (``0.8684`` → ``86.8 %``); a dash for none."""
    if share is None or isinstance(share, bool) or not isinstance(share, int | float) or not math.isfinite(share):
        return "–"
    return f"{100 * share:.1f} %"


def format_interval(low: float, high: float) -> str:
    """A share's interval as percentages (``91.2–99.8 %``)."""
    return f"{100 * low:.1f}–{100 * high:.1f} %"


def plural(count: int, noun: str, nouns: str | None = None) -> str:
    """``count`` and its noun, singular for 1 (``1 round``, ``4 rounds``; ``nouns`` for an irregular plural)."""
    return f"{count} {noun if count == 1 else (nouns or noun + 's')}"
