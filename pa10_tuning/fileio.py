"""Atomic file output and provenance helpers shared by every stage that writes files."""

from __future__ import annotations

import json
import os
import platform
import tempfile
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def make_readable(path: str | Path) -> None:
    """Give a temporary file the permissions a plain ``open(..., "w")`` would (mkstemp makes it 0600)."""
    os.chmod(path, 0o666 & ~_umask())


def write_atomic(path: str | Path, content: str | bytes) -> Path:
    """Write ``content`` to ``path`` through a temporary file in the same folder and a rename.

    A reader never sees a partial file, and a failure leaves any earlier file untouched.

    Returns:
        The path written.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    data = content.encode("utf-8") if isinstance(content, str) else content
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        make_readable(temporary)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def yaml_number(value: Any) -> Any:
    """YAML 1.1 reads ``1.0e9`` (no exponent sign) as a string: numeric strings become floats, all else passes."""
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def jsonable(value: Any) -> Any:
    """A JSON/YAML-safe copy: numpy arrays and scalars to Python, tuples to lists, non-finite floats to None."""
    import math

    import numpy as np

    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Serialise ``document`` as indented, strictly valid JSON (no NaN) and write it atomically."""
    return write_atomic(path, json.dumps(document, indent=2, allow_nan=False) + "\n")


def package_versions(names: Iterable[str] = ("pa10-tuning", "pin", "numpy", "scipy")) -> dict[str, str]:
    """Installed versions of ``names`` plus the Python version, for provenance records."""
    from . import __version__

    versions = {"python": platform.python_version()}
    for name in names:
        if name == "pa10-tuning":
            versions[name] = __version__
            continue
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions
