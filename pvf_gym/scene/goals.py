"""The goals file: one goal point a line, ``name,x,y,z`` in metres, under that header.

``pvf guides ends`` writes it from a library's guide ends and ``pvf scene new --goals`` reads
it, so a scene can be built around the guides (or around points typed by hand).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pvf_gym.files import atomic_write

FloatArray = NDArray[np.float64]

GOALS_HEADER = ("name", "x", "y", "z")
"""The goals file's header, exactly."""


def read_goals(path: str | Path) -> dict[str, FloatArray]:
    """The goals of ``path`` in file order; ValueError naming the file, the line and what is valid.

    Names become site names (``goal_<name>``), so they must be distinct, non-empty and free
    of whitespace and commas.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"goals file {path} does not exist")
    try:
        rows = list(csv.reader(io.StringIO(path.read_text())))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ValueError(f"{path}: cannot read it as CSV ({exc})") from None
    rows = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r)]
    if not rows or tuple(c.strip() for c in rows[0][1]) != GOALS_HEADER:
        got = ",".join(rows[0][1]) if rows else "an empty file"
        raise ValueError(f"{path}: line 1 must be the header {','.join(GOALS_HEADER)}, got {got!r}")
    goals: dict[str, FloatArray] = {}
    for lineno, row in rows[1:]:
        try:
            name, point = row[0].strip(), np.array([float(c) for c in row[1:]])
        except ValueError:
            point = np.array([])
        if len(row) != 4 or point.shape != (3,) or not np.all(np.isfinite(point)):
            raise ValueError(f"{path}: line {lineno}: expected name,x,y,z with x, y, z finite "
                             f"numbers in metres, got {','.join(row)!r}")  # fmt: skip
        if not name or any(c.isspace() for c in name):
            raise ValueError(
                f"{path}: line {lineno}: goal name {name!r} must be non-empty, without spaces"
            )
        if name in goals:
            raise ValueError(f"{path}: line {lineno}: goal {name!r} given twice")
        goals[name] = point
    if not goals:
        raise ValueError(f"{path}: no goals after the header; give one name,x,y,z line per goal")
    return goals


def write_goals(path: str | Path, goals: Mapping[str, ArrayLike]) -> Path:
    """Write ``goals`` (name → (3,) m) atomically, 6 decimals (a micrometre); returns the path."""
    path = Path(path)
    with atomic_write(path) as fh:
        fh.write(",".join(GOALS_HEADER) + "\n")
        for name, point in goals.items():
            x, y, z = (round(float(v), 6) + 0.0 for v in np.asarray(point, dtype=np.float64))
            fh.write(f"{name},{x:.6f},{y:.6f},{z:.6f}\n")
    return path
