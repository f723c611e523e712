"""Atomic writes: whole files, no temp file left, and the mode the user's umask gives."""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest

from pvf_gym.files import atomic_write, write_json_atomic


@pytest.fixture
def umask() -> Iterator[None]:
    """Restore the process's umask after a test that sets its own."""
    old = os.umask(0o022)
    os.umask(old)
    yield
    os.umask(old)


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o002, 0o664), (0o077, 0o600)])
def test_written_files_get_the_umask_mode(
    tmp_path: Path, umask: None, mask: int, mode: int
) -> None:
    os.umask(mask)
    path = write_json_atomic(tmp_path / "sub" / "a.json", {"x": 1})
    with atomic_write(tmp_path / "b.bin", "wb") as fh:
        fh.write(b"\x00\x01")
    from agents.trained import write_json_atomic as write_model_json
    from pvf_gym.stability import write_json_atomic as write_stability_json

    write_model_json(tmp_path / "model.json", {"x": 2})
    write_stability_json(tmp_path / "stability.json", {"x": 3})
    written_files = [path, tmp_path / "b.bin", tmp_path / "model.json", tmp_path / "stability.json"]
    for written in written_files:
        assert stat.S_IMODE(written.stat().st_mode) == mode, (written, oct(mask))
    # The same mode as a plain open() under that umask gives a new file.
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert stat.S_IMODE(plain.stat().st_mode) == mode
    assert json.loads(path.read_text()) == {"x": 1}
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"


def test_a_failed_write_keeps_the_old_file_and_no_temp_file(tmp_path: Path) -> None:
    path = write_json_atomic(tmp_path / "a.json", {"old": True})
    with pytest.raises(RuntimeError), atomic_write(path) as fh:
        fh.write("half")
        raise RuntimeError("crash midway")
    assert json.loads(path.read_text()) == {"old": True}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
