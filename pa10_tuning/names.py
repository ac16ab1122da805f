"""Names that come from input files, and text that goes to a terminal.

Robot names become folder names (``reports/<robot>/``), so they must be plain identifiers. Gain-set and task
names are printed and may become part of a folder name (``campaign_<gains>``): they may hold spaces and
punctuation but no control characters (an escape sequence in a name would reach the terminal) and no path
separators. Text printed by the CLI goes through :func:`printable` as well, whatever it came from.
"""

from __future__ import annotations

import re
import unicodedata
from typing import Any

from .errors import SchemaError

#: A plain identifier: letters, digits, ``_`` and ``-``, starting with a letter or digit, at most 64 characters.
ROBOT_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
ROBOT_NAME_RULE = "a plain identifier: letters, digits, '_' and '-', starting with a letter or digit, <= 64 characters"
NAME_LENGTH_MAX = 100
NAME_RULE = f"a name of 1 to {NAME_LENGTH_MAX} printable characters, without control characters, '/' or '\\\\'"
_KEEP = {"\n", "\t"}


def is_control(character: str) -> bool:
    """True for control and format characters (Unicode categories Cc, Cf: ESC, BEL, CR, bidi overrides)."""
    return unicodedata.category(character) in ("Cc", "Cf")


def printable(text: str) -> str:
    """``text`` without control characters (newlines and tabs stay), safe to print on a terminal."""
    return "".join(c for c in text if c in _KEEP or not is_control(c))


def check_robot_name(value: Any, field: str, hint: str = "") -> str:
    """``value`` if it is a plain identifier (see :data:`ROBOT_NAME`); else :class:`SchemaError` naming ``field``.

    Args:
        value: The name.
        field: Where it was read, for the message.
        hint: How to fix it, appended to the message.
    """
    if not isinstance(value, str) or not ROBOT_NAME.fullmatch(value):
        raise SchemaError(field, value, ROBOT_NAME_RULE + (f" ({hint})" if hint else ""))
    return value


def check_name(value: Any, field: str) -> str:
    """``value`` if it is a usable gain-set or task name (see :data:`NAME_RULE`); else :class:`SchemaError`."""
    if (
        not isinstance(value, str)
        or not 0 < len(value) <= NAME_LENGTH_MAX
        or value.strip() in ("", ".", "..")
        or any(is_control(c) or c in "/\\" for c in value)
    ):
        raise SchemaError(field, value, NAME_RULE)
    return value
