"""Atomic file output, output-path checks and provenance helpers shared by every stage that writes files.

Every output goes through a temporary file in the target's folder (``.<name>.<random>.tmp``), held under an
exclusive ``flock`` from its creation until it is renamed over the target: a reader never sees a partial
file, and a failure leaves any earlier file untouched. A write that is killed leaves its temporary file
behind, unlocked (the kernel drops a dead process's locks); the next write into that folder removes such
files (see :func:`remove_stale_temporaries`), and no reader takes them for results (they never have a
result's name).

:func:`check_output_file` and :func:`check_output_folder` let a command refuse an unusable output path (a
folder where a file is wanted, a path under a regular file, a folder it cannot write to) before any work.
"""

from __future__ import annotations

import json
import os
import platform
import stat
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from contextlib import suppress
from importlib import metadata
from pathlib import Path
from typing import IO, Any

from .errors import InputError

try:  # POSIX: the lock tells a live writer's temporary file from a dead one's
    import fcntl
except ImportError:  # pragma: no cover - Windows: stale means old (see STALE_AGE_WITHOUT_LOCKS_S)
    fcntl = None  # type: ignore[assignment]

#: Without ``fcntl`` (no locks to ask whether a writer is alive), a temporary file is stale after an hour.
STALE_AGE_WITHOUT_LOCKS_S = 3600.0
TEMPORARY_SUFFIX = ".tmp"


def _umask() -> int:
    current = os.umask(0)
    os.umask(current)
    return current


def make_readable(path: str | Path) -> None:
    """Give a temporary file the permissions a plain ``open(..., "w")`` would (mkstemp makes it 0600)."""
    os.chmod(path, 0o666 & ~_umask())


def is_temporary(name: str) -> bool:
    """True for the name of a temporary file of :func:`write_atomic` (``.<name>.<random>.tmp``)."""
    return name.startswith(".") and name.endswith(TEMPORARY_SUFFIX)


def _lock(stream: IO[bytes], blocking: bool = True) -> bool:
    if fcntl is None:  # pragma: no cover
        return True
    try:
        fcntl.flock(stream.fileno(), fcntl.LOCK_EX | (0 if blocking else fcntl.LOCK_NB))
    except BlockingIOError:
        return False
    return True


def remove_stale_temporaries(folder: str | Path) -> list[Path]:
    """Remove the temporary files (``.*.tmp``) that killed writes left in ``folder``; return those removed.

    A temporary file is stale when no process holds its lock: its writer is gone. (A writer that finds its
    file removed between creating and locking it starts again; see :func:`_locked_temporary`.) Files of writes
    still under way, in this process or another, stay.
    """
    folder = Path(folder)
    now = time.time()
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:  # no folder yet, or not readable: nothing of ours to clean
        return removed
    for entry in entries:
        if not is_temporary(entry.name):
            continue
        path = Path(entry.path)
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            if fcntl is None and now - entry.stat().st_mtime < STALE_AGE_WITHOUT_LOCKS_S:  # pragma: no cover
                continue
            with open(path, "rb") as stream:
                if not _lock(stream, blocking=False):
                    continue  # a live writer holds it
                if os.fstat(stream.fileno()).st_ino != os.stat(path).st_ino:
                    continue  # renamed or replaced meanwhile
                path.unlink()
            removed.append(path)
        except OSError:
            continue  # gone meanwhile, or not ours to remove
    return removed


def _locked_temporary(folder: Path, name: str) -> tuple[Path, IO[bytes]]:
    """A new temporary file in ``folder``, created and then locked by this process.

    Between the creation and the lock, another process's :func:`remove_stale_temporaries` may find it unlocked
    and remove it; after the lock, the file is checked to still be there, and made again if not.
    """
    while True:
        handle, temporary = tempfile.mkstemp(prefix=f".{name}.", suffix=TEMPORARY_SUFFIX, dir=folder)
        stream = os.fdopen(handle, "wb")
        _lock(stream)
        try:
            if os.stat(temporary).st_ino == os.fstat(handle).st_ino:
                return Path(temporary), stream
        except FileNotFoundError:
            pass
        stream.close()


def _write_temporary(folder: Path, name: str, data: bytes) -> tuple[Path, IO[bytes]]:
    """A locked, fsynced temporary file in ``folder`` holding ``data``; the caller renames it and closes it."""
    temporary, stream = _locked_temporary(folder, name)
    try:
        stream.write(data)
        stream.flush()
        os.fsync(stream.fileno())
        make_readable(temporary)
    except BaseException:
        stream.close()
        Path(temporary).unlink(missing_ok=True)
        raise
    return Path(temporary), stream


def write_files_atomic(folder: str | Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write every file of ``files`` (name to content) into ``folder``, all or none.

    Each is written to a temporary name first; they are renamed together at the end, so a failure leaves no
    partial set behind (and any earlier files untouched). Stale temporary files in the folder are removed first.

    Returns:
        The paths written, in the order of ``files``.
    """
    target = Path(folder)
    target.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(target)
    written: list[tuple[Path, IO[bytes], Path]] = []
    try:
        for name, content in files.items():
            data = content.encode("utf-8") if isinstance(content, str) else content
            temporary, stream = _write_temporary(target, name, data)
            written.append((temporary, stream, target / name))
        for temporary, _, path in written:
            os.replace(temporary, path)
    except BaseException:
        for temporary, _, _ in written:
            temporary.unlink(missing_ok=True)
        raise
    finally:
        for _, stream, _ in written:
            stream.close()
    return [path for _, _, path in written]


def write_atomic(path: str | Path, content: str | bytes) -> Path:
    """Write ``content`` to ``path`` through a temporary file in the same folder and a rename.

    A reader never sees a partial file, and a failure leaves any earlier file untouched.

    Returns:
        The path written.
    """
    target = Path(path)
    return write_files_atomic(target.parent, {target.name: content})[0]


# --- Output paths, checked before any work ----------------------------------------------------------------------


def _existing_ancestor(path: Path, option: str) -> Path:
    """The deepest existing ancestor of ``path``; InputError if it is not a folder."""
    for ancestor in path.parents:
        if ancestor.exists():
            if not ancestor.is_dir():
                raise InputError(option, str(path), f"a path inside folders ({ancestor} is not a folder)")
            return ancestor
    return Path(path.anchor or ".")  # pragma: no cover - the root exists


def _check_writable(folder: Path, path: Path, option: str) -> None:
    """InputError unless a file can be created in ``folder`` (tried, not guessed: root, read-only mounts)."""
    try:
        handle, probe = tempfile.mkstemp(prefix=".pa10-tune-probe.", suffix=TEMPORARY_SUFFIX, dir=folder)
    except OSError as exc:
        raise InputError(
            option, str(path), f"a path in a folder this user can write to (creating a file in {folder} fails:"
            f" {exc.strerror or exc})",
        ) from exc  # fmt: skip
    os.close(handle)
    with suppress(OSError):
        os.unlink(probe)


def _check_file_slot(path: Path, option: str, shown: Path) -> None:
    """InputError if ``path`` exists and is not a regular file (a folder, a device, a pipe)."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError(option, str(shown), f"a path this user can reach ({path}: {exc.strerror})") from exc
    if stat.S_ISDIR(mode):
        raise InputError(option, str(shown), f"a file name, not a folder ({path} is a folder)")
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        raise InputError(option, str(shown), f"a regular file or a new name ({path} is a device, pipe or socket)")


def check_output_file(path: str | Path, option: str) -> Path:
    """Refuse, before any work, an output file path that cannot be written.

    Args:
        path: Where a command will write one file.
        option: The option that named it (``--json``), for the error message.

    Raises:
        InputError: ``path`` is a folder or another non-regular file, lies under a regular file, or its folder
            (or the deepest existing ancestor, which the write would create folders in) is not writable.
    """
    target = Path(path)
    folder = _existing_ancestor(target, option)
    _check_file_slot(target, option, target)
    _check_writable(folder, target, option)
    return target


def check_output_folder(path: str | Path, option: str, files: Sequence[str] = (), folders: Sequence[str] = ()) -> Path:
    """Refuse, before any work, an output folder that cannot be written.

    Args:
        path: The folder a command will write into (created if needed).
        option: The option that named it (``--out``), for the error message.
        files: Names of the files the command writes there; each must be free or a regular file.
        folders: Names of the subfolders it writes into; each must be free or a folder.

    Raises:
        InputError: ``path`` is a file, lies under a regular file, is not writable, one of ``files`` in it is
            a folder or another non-regular file, or one of ``folders`` is a file.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InputError(option, str(folder), "a folder (this path is a file)")
    writable = folder if folder.is_dir() else _existing_ancestor(folder, option)
    _check_writable(writable, folder, option)
    for name in files:
        _check_file_slot(folder / name, option, folder)
    for name in folders:
        if (folder / name).exists() and not (folder / name).is_dir():
            raise InputError(option, str(folder), f"a folder where {name}/ can be written ({folder / name} is a file)")
    return folder


def output_under(root: str | Path, *parts: str, field: str = "output folder") -> Path:
    """``root/part/...``, a default output path built from names found in input files.

    Args:
        root: The output root (``reports``).
        parts: Path components, some of them names from input files (a robot's, a gain set's).
        field: What the names came from, for the error message.

    Raises:
        InputError: the joined path leaves ``root`` (a name holding ``..`` or an absolute path).
    """
    base = Path(root)
    path = base.joinpath(*parts)
    if not path.resolve().is_relative_to(base.resolve()):
        raise InputError(field, "/".join(parts), f"names that keep the output under {base}/ (no '..', not absolute)")
    return path


# --- Documents ---------------------------------------------------------------------------------------------------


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
