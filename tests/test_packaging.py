"""The wheel holds every subpackage: pyproject.toml lists each folder of pa10_tuning that has an __init__.py (a
subpackage missing from the list installs without it, and fails only on a fresh machine)."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPOSITORY = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(tomllib.loads((REPOSITORY / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        ".".join(path.parent.relative_to(REPOSITORY).parts)
        for path in (REPOSITORY / "pa10_tuning").rglob("__init__.py")
        if "__pycache__" not in path.parts
    }
    assert found - listed == set(), f"subpackages missing from pyproject.toml's packages: {sorted(found - listed)}"
