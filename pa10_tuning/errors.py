"""One exception tree for the toolkit.

Every error names the offending field, the value it had and what would have been valid, so that the
CLI can print it as one line and exit with code 2.
"""

from __future__ import annotations

from typing import Any


class ToolkitError(Exception):
    """Base of every error the toolkit raises on purpose."""


class InputError(ToolkitError, ValueError):
    """A user-supplied value is invalid.

    Attributes:
        field: Dotted name of the offending field (``"samples"``, ``"gains.K"``).
        value: The value that was given.
        expected: What would have been valid, in words.
    """

    def __init__(self, field: str, value: Any, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{_one_line(str(field))} = {_short(value)}: expected {_one_line(str(expected))}")


class RobotModelError(InputError):
    """A robot description (URDF or sidecar) is missing, malformed or unsupported."""


class DomainError(InputError):
    """The configuration domain admits no sample (for example ``s_min`` too large)."""


class SchemaError(InputError):
    """A toolkit file (bounds JSON, gains or task YAML) does not follow its schema."""


def _plain(value: Any) -> Any:
    """numpy arrays and scalars as Python lists and numbers: messages show ``1.0``, not ``np.float64(1.0)``."""
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return value.tolist()
    return value


def _one_line(text: str) -> str:
    """``text`` on one line without control characters: an escape sequence in a file name stays off the terminal."""
    from .names import printable

    return " ".join(printable(text).split())


def _short(value: Any, limit: int = 120) -> str:
    """Render a value for an error message, shortened to one readable line (repr escapes control characters)."""
    text = " ".join(repr(_plain(value)).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
