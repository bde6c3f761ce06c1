"""Atomic files and folders: written under a temporary name, renamed into place, with the umask's permissions."""

from __future__ import annotations

import os

import pytest

from exotask.fileio import atomic_folder, atomic_write_text


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
        with atomic_folder(tmp_path / "run") as tmp:
            (tmp / "f").write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644  # mkstemp made 0600
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o755
    with pytest.raises(RuntimeError):
        with atomic_folder(tmp_path / "run2") as tmp:
            (tmp / "f").write_text("half")
            raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "run"]
