"""Atomic output, output-path checks, stale temporary files, names and printable text (issue 11, items 11-16)."""

from __future__ import annotations

import fcntl
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning import fileio
from pa10_tuning.errors import InputError, SchemaError
from pa10_tuning.fileio import (
    check_output_file,
    check_output_folder,
    output_under,
    remove_stale_temporaries,
    write_atomic,
    write_files_atomic,
)
from pa10_tuning.names import check_name, check_robot_name, printable

#: A folder nobody can create files in, root included (the tests may run as root, whom chmod does not stop).
UNWRITABLE = Path("/proc/pa10_tuning_test")
needs_proc = pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux's /proc")


def _file(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("")
    return path


def _folder(path: Path) -> Path:
    path.mkdir(parents=True)
    return path


def _old(path: Path, seconds: float = 3600.0) -> Path:
    then = time.time() - seconds
    os.utime(path, (then, then))
    return path


# --- Output paths -------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda tmp: _folder(tmp / "taken"), "expected a file name, not a folder"),
        (lambda tmp: _file(tmp / "f") / "x.json", "expected a path inside folders"),
        (lambda tmp: _file(tmp / "f") / "a" / "x.json", "expected a path inside folders"),
        (lambda tmp: Path("/dev/null"), "expected a regular file or a new name"),
        pytest.param(lambda tmp: UNWRITABLE / "x.json", "this user can write to", marks=needs_proc),
    ],
    ids=["a folder", "under a file", "deep under a file", "a device", "not writable"],
)
def test_check_output_file_refuses_an_unusable_path_and_creates_nothing(tmp_path, make, message):
    path = make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(InputError, match=re.escape(message)) as error:
        check_output_file(path, "--json")
    assert error.value.field == "--json" and error.value.value == str(path)
    assert sorted(tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    ("make", "kwargs", "message"),
    [
        (lambda tmp: _file(tmp / "f"), {}, "expected a folder (this path is a file)"),
        (lambda tmp: _file(tmp / "f") / "out", {}, "expected a path inside folders"),
        (lambda tmp: _folder(tmp / "out" / "log.npz").parent, {"files": ("log.npz",)}, "out/log.npz is a folder"),
        (lambda tmp: _file(tmp / "out" / "sim").parent, {"folders": ("sim",)}, "a folder where sim/ can be written"),
        pytest.param(lambda tmp: UNWRITABLE / "out", {}, "this user can write to", marks=needs_proc),
    ],
    ids=["a file", "under a file", "a file slot that is a folder", "a folder slot that is a file", "not writable"],
)  # fmt: skip
def test_check_output_folder_refuses_an_unusable_folder_and_creates_nothing(tmp_path, make, kwargs, message):
    path = make(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    with pytest.raises(InputError, match=re.escape(message)) as error:
        check_output_folder(path, "--out", **kwargs)
    assert error.value.field == "--out"
    assert sorted(tmp_path.rglob("*")) == before


def test_usable_output_paths_pass_and_leave_no_probe(tmp_path):
    (tmp_path / "old.json").write_text("{}")
    assert check_output_file(tmp_path / "old.json", "--json") == tmp_path / "old.json"
    assert check_output_file(tmp_path / "new" / "deeper" / "x.json", "--json")
    assert check_output_folder(tmp_path / "sim", "--out", ("log.npz",), ("chunks",)) == tmp_path / "sim"
    assert [p.name for p in tmp_path.iterdir()] == ["old.json"]  # nothing created, the probe removed


@pytest.mark.parametrize("name", ["../escape", "a/../../..", "/absolute"])
def test_default_output_paths_built_from_names_stay_under_the_root(tmp_path, name):
    with pytest.raises(InputError, match="names that keep the output under"):
        output_under(tmp_path / "reports", name, "gains")
    assert output_under(tmp_path / "reports", "pa10_7ce", "gains") == tmp_path / "reports" / "pa10_7ce" / "gains"


# --- Temporary files of killed writes -------------------------------------------------------------------------------


def test_a_write_removes_stale_temporary_files_and_keeps_live_ones(tmp_path):
    stale = tmp_path / ".summary.json.k1ll3d.tmp"  # a killed write's: nobody holds its lock
    stale.write_text("{ half a document")
    just_killed = tmp_path / ".log.npz.j8st.tmp"
    just_killed.write_text("half a log")
    _old(stale)
    held = tmp_path / ".runs.parquet.l1ve.tmp"
    held.write_text("being written")
    (tmp_path / "notes.tmp").write_text("not a temporary file of ours: no leading dot")
    with open(held, "rb") as writer:  # a live writer holds its temporary file's lock
        fcntl.flock(writer.fileno(), fcntl.LOCK_EX)
        write_atomic(tmp_path / "summary.json", "{}\n")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [".runs.parquet.l1ve.tmp", "notes.tmp", "summary.json"]


def test_a_writer_whose_new_temporary_file_is_removed_before_it_locks_it_starts_again(tmp_path, monkeypatch):
    real_lock = fileio._lock
    raced: list[list[Path]] = []

    def lock_after_a_cleaner(stream, blocking=True):
        if blocking and not raced:  # another process's cleaner comes between the creation and the lock
            raced.append([])
            raced[0].extend(fileio.remove_stale_temporaries(tmp_path))
        return real_lock(stream, blocking)

    monkeypatch.setattr(fileio, "_lock", lock_after_a_cleaner)
    write_atomic(tmp_path / "summary.json", "{}\n")
    assert len(raced[0]) == 1 and (tmp_path / "summary.json").read_text() == "{}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


KILLED_WRITER = """
import os, sys
from pathlib import Path
from pa10_tuning import fileio
path, stream = fileio._write_temporary(Path(sys.argv[1]), "results.json", b"{ partial")
print(path, flush=True)
sys.stdin.readline()  # hold the lock until told, then die without renaming (like SIGKILL)
os._exit(9)
"""


def test_the_temporary_file_of_a_killed_write_is_removed_by_the_next_write(tmp_path):
    writer = subprocess.Popen(
        [sys.executable, "-c", KILLED_WRITER, str(tmp_path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert writer.stdout is not None and writer.stdin is not None
    temporary = Path(writer.stdout.readline().strip())
    assert remove_stale_temporaries(tmp_path) == [] and temporary.exists()  # its writer is alive
    writer.stdin.write("\n")
    writer.stdin.flush()
    assert writer.wait(timeout=30) == 9
    assert temporary.exists()  # the killed write left it behind
    write_atomic(tmp_path / "results.json", "{}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]


def test_a_set_of_files_is_written_whole_or_not_at_all(tmp_path):
    (tmp_path / "b.yaml").mkdir()  # the second rename fails
    with pytest.raises(OSError):
        write_files_atomic(tmp_path, {"a.yaml": "a", "b.yaml": "b"})
    assert not any(fileio.is_temporary(p.name) for p in tmp_path.iterdir())


# --- Names and printable text ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["pa10_7ce", "planar_2r", "ur5e", "kuka-iiwa14", "2r"])
def test_plain_robot_names_pass(name):
    assert check_robot_name(name, "name") == name


@pytest.mark.parametrize("name", ["../escape", "/abs", "a/b", ".", "..", "", "a b", "red\x1b[31m", "x" * 65, 7, None])
def test_robot_names_that_are_not_plain_identifiers_are_refused(name):
    with pytest.raises(SchemaError, match="expected a plain identifier"):
        check_robot_name(name, "robot.yaml: name")


@pytest.mark.parametrize("name", ["evil\x1b[2J", "bell\x07", "carriage\rreturn", "bidi\u202eoverride", "a/b", "..", ""])
def test_gain_and_task_names_with_control_characters_or_separators_are_refused(name):
    with pytest.raises(SchemaError, match="without control characters"):
        check_name(name, "gains.yaml: name")


def test_printable_strips_control_characters_but_keeps_lines():
    assert printable("a\x1b[31mred\x07\r\u202e ok\n\tnext") == "a[31mred ok\n\tnext"


def test_error_messages_are_one_printable_line_with_plain_numbers():
    error = InputError("file\x1b[2J.yaml: K", [np.float64(-1.0), np.int64(2)], "numbers\x07\nat most 3")
    assert str(error) == "file[2J.yaml: K = [-1.0, 2]: expected numbers at most 3"
    assert str(InputError("name", "evil\x1b", "x")) == "name = 'evil\\x1b': expected x"  # repr escapes the value
