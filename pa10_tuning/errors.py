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
        super().__init__(f"{field} = {_short(value)}: expected {expected}")


class RobotModelError(InputError):
    """A robot description (URDF or sidecar) is missing, malformed or unsupported."""


class DomainError(InputError):
    """The configuration domain admits no sample (for example ``s_min`` too large)."""


class SchemaError(InputError):
    """A toolkit file (bounds JSON, gains or task YAML) does not follow its schema."""


def _short(value: Any, limit: int = 120) -> str:
    """Render a value for an error message, shortened to one readable line."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."
