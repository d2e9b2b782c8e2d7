"""Tests for the atomic file writer shared by every module that writes files."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ltlsynth._io import atomic_target, default_mode, write_atomic


@given(st.one_of(st.text(), st.binary()))
def test_write_atomic_round_trips(
    tmp_path_factory: pytest.TempPathFactory, data: str | bytes
) -> None:
    path = tmp_path_factory.mktemp("w") / "out.txt"
    path.write_text("old")
    write_atomic(path, data)
    expected = data.encode("utf-8") if isinstance(data, str) else data
    assert path.read_bytes() == expected
    assert os.listdir(path.parent) == ["out.txt"]


def test_text_newlines_are_kept(tmp_path: Path) -> None:
    path = tmp_path / "rows.csv"
    write_atomic(str(path), "a,b\r\nc,d\n")
    assert path.read_bytes() == b"a,b\r\nc,d\n"


def test_failure_leaves_target_and_no_temporary(tmp_path: Path) -> None:
    path = tmp_path / "keep.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError), atomic_target(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("writer failed")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["keep.txt"]


def test_missing_folder_is_a_plain_oserror(tmp_path: Path) -> None:
    with pytest.raises(OSError):
        write_atomic(tmp_path / "no" / "such" / "file", b"x")


def test_relative_path_writes_in_current_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    write_atomic("here.txt", "hi")
    assert (tmp_path / "here.txt").read_text() == "hi"
    assert os.listdir(tmp_path) == ["here.txt"]


def test_written_files_follow_the_umask(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    write_atomic(target, "x")
    assert os.stat(target).st_mode & 0o777 == default_mode()
