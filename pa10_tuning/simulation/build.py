"""Building and caching the simulator's C libraries (the tick engine :mod:`.fast`, the twin :mod:`.compiled`).

A library is compiled once from generated C with the system's C compiler (``$CC``, else ``cc``) and kept on
disk under a hash of everything its code depends on (``$PA10_TUNING_CACHE_DIR``, else
``$XDG_CACHE_HOME/pa10_tuning``, else ``~/.cache/pa10_tuning``). A missing or failing compiler is not an
error: :func:`build_library` returns the reason, and the simulator falls back to a slower engine with a
one-line notice.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import casadi as cs

#: Compiler flags: optimised, position independent, and no contraction into fused multiply-adds (which would
#: round differently from the Python reference).
COMPILER_FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")


def cache_dir() -> Path:
    """Where compiled libraries are kept."""
    configured = os.environ.get("PA10_TUNING_CACHE_DIR")
    if configured:
        return Path(configured)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pa10_tuning"


def compiler() -> str:
    """The C compiler command: ``$CC``, else ``cc``."""
    return os.environ.get("CC") or "cc"


def library_key(parts: Iterable[str]) -> str:
    """A short hash of ``parts`` plus casadi's version, the compiler and its flags."""
    text = "\n".join([*parts, cs.CasadiMeta.version(), compiler(), " ".join(COMPILER_FLAGS)])
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _compile(source: str, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent) as folder:
        c_file = Path(folder) / (target.stem + ".c")
        c_file.write_text(source)
        built = Path(folder) / target.name
        command = [compiler(), *COMPILER_FLAGS, str(c_file), "-o", str(built), "-lm"]
        subprocess.run(command, check=True, capture_output=True, timeout=600)
        os.replace(built, target)  # atomic: a concurrent process sees the old file or the complete new one


def build_library(stem: str, key: str, source: Callable[[], str]) -> tuple[Path | None, str]:
    """The library ``<cache>/<stem>_<key>.so``, compiled from ``source()`` when it is not cached yet.

    Returns:
        ``(path, "")``, or ``(None, reason)``: no C compiler, or a failed compilation. Never raises for these.
    """
    target = cache_dir() / f"{stem}_{key}.so"
    if target.exists():
        return target, ""
    command = compiler()
    if shutil.which(command) is None:
        return None, f"no C compiler ({command!r} not found; set $CC)"
    try:
        _compile(source(), target)
    except subprocess.CalledProcessError as exc:
        first = (exc.stderr or b"").decode(errors="replace").strip().splitlines()[:1]
        return None, f"the C compiler {command!r} failed ({first[0] if first else exc})"
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"the compiled library could not be built ({exc})"
    return target, ""


def work_sizes(library: ctypes.CDLL, name: str) -> tuple[int, int, int, int]:
    """Sizes of the argument, result, integer and real work arrays of the generated casadi function ``name``."""
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(library, f"{name}_work")(*[ctypes.byref(s) for s in sizes])
    return tuple(int(s.value) for s in sizes)  # type: ignore[return-value]
