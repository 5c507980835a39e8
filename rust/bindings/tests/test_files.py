"""flakelab.files: the atomic writes of files that Python libraries write."""

import os

import pytest

from flakelab import files


def test_a_write_replaces_the_file_and_leaves_nothing_else(tmp_path):
    out = tmp_path / "catalog.txt"
    files.write_text(out, "first")
    files.write_text(out, "second")
    assert out.read_text() == "second" and os.listdir(tmp_path) == ["catalog.txt"]


def test_a_failed_writer_keeps_the_previous_file(tmp_path):
    out = tmp_path / "paint.usda"
    files.write_text(out, "good")
    with pytest.raises(RuntimeError, match="disk full"):
        with files.atomic_path(out) as tmp:
            assert tmp.endswith(".usda") and os.path.basename(tmp).startswith(".")
            with open(tmp, "w") as f:
                f.write("half")
            raise RuntimeError("disk full")
    assert out.read_text() == "good" and os.listdir(tmp_path) == ["paint.usda"]


def test_a_writer_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(OSError, match="produced no file"):
        with files.atomic_path(tmp_path / "x.mtlx"):
            pass
    assert os.listdir(tmp_path) == []


def test_a_long_name_still_fits(tmp_path):
    out = tmp_path / ("é" * 120 + ".mtlx")  # 244 bytes
    files.write_text(out, "x")
    assert os.listdir(tmp_path) == [out.name]


def test_a_missing_folder_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="nowhere"):
        files.write_text(tmp_path / "nowhere" / "x.txt", "x")


def test_a_killed_writers_temporary_file_goes_with_the_next_write(tmp_path):
    out = tmp_path / "sheet.png"
    dead = tmp_path / ".sheet.png.4194399-0.partial.png"  # above Linux's largest pid (2²²)
    live = tmp_path / f".sheet.png.{os.getpid()}-999.partial.png"
    other = tmp_path / ".other.png.4194399-0.partial.png"
    for f in (dead, live, other):
        f.write_bytes(b"half")
    files.write_text(out, "whole")
    assert not dead.exists() and live.exists() and other.exists() and out.read_text() == "whole"
