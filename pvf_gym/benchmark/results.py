"""``episodes.csv``: written row by row, resumable after a crash at any moment.

Each finished episode is appended as one line and flushed to the OS at once, so a
``kill -9`` loses at most the episode in flight. On resume, a last line without its
newline (the only damage a kill can do) is cut off, the complete rows are kept as they
are, and only the missing episodes are run. When a run is complete the file is
rewritten atomically in the design's order, so the same command and seed give the same
bytes whatever the workers' timing.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pvf_gym.assist import DEFAULT_METHOD
from pvf_gym.benchmark.measures import APPENDED, COLUMNS
from pvf_gym.files import atomic_write

EpisodeKey = tuple[str, str, str, int, str]
"""(user, task, mode, episode, method): one episode of a design (method empty outside "multi")."""


def format_row(row: dict[str, Any]) -> str:
    """One CSV line: floats in ``repr`` precision, booleans as 0/1, None as empty.

    The appended columns (:data:`~pvf_gym.benchmark.measures.APPENDED`) may be missing
    from a row made before they existed (a hand-made row, an older caller): empty then.
    """
    values = []
    for col in COLUMNS:
        v = row.get(col) if col in APPENDED else row[col]
        if v is None:
            values.append("")
        elif isinstance(v, bool):
            values.append("1" if v else "0")
        elif isinstance(v, float):
            values.append(repr(v))
        else:
            values.append(str(v))
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def row_key(row: dict[str, str]) -> EpisodeKey:
    """The (user, task, mode, episode, method) of a row read back from the file."""
    return (row["user"], row["task"], row["mode"], int(row["episode"]), row["method"])


class EpisodeFile:
    """Append-only ``episodes.csv`` with crash-safe resume."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows: dict[EpisodeKey, str] = {}
        if path.exists():
            self._recover()
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(",".join(COLUMNS) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        self._fh = open(path, "a", encoding="utf-8")  # noqa: SIM115 - kept open while running

    def _recover(self) -> None:
        """Keep the complete rows, cut a torn last line, refuse a file of another kind."""
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as fh:
                fh.truncate(cut)
            data = data[:cut]
        text = data.decode("utf-8")
        lines = text.splitlines(keepends=True)
        if not lines:
            with open(self.path, "w", encoding="utf-8") as fh:
                fh.write(",".join(COLUMNS) + "\n")
            return
        header = lines[0].strip().split(",")
        if tuple(header) != COLUMNS:
            raise ValueError(
                f"{self.path} has columns {header}, not those of a benchmark run {list(COLUMNS)}; "
                "use another --out folder"
            )
        for line in lines[1:]:
            row = next(csv.DictReader(io.StringIO(lines[0] + line)))
            self.rows.setdefault(row_key(row), line)

    def done(self) -> set[EpisodeKey]:
        """Episodes already in the file."""
        return set(self.rows)

    def append(self, key: EpisodeKey, row: dict[str, Any]) -> None:
        """Write one finished episode and push it to the OS before returning."""
        line = format_row(row)
        self._fh.write(line)
        self._fh.flush()
        self.rows[key] = line

    def close(self) -> None:
        """Close the file (rows are already flushed)."""
        self._fh.close()

    def rewrite_in_order(self, keys: Iterable[EpisodeKey]) -> None:
        """Atomically rewrite the file with exactly ``keys``' rows, in that order."""
        self._fh.close()
        with atomic_write(self.path) as fh:
            fh.write(",".join(COLUMNS) + "\n")
            for key in keys:
                fh.write(self.rows[key])
        self._fh = open(self.path, "a", encoding="utf-8")  # noqa: SIM115


def _optional_float(text: str | None) -> float | None:
    return float(text) if text else None


def read_episodes(path: Path) -> list[dict[str, Any]]:
    """Rows of ``episodes.csv`` with typed values (an empty cell → None).

    A file from before the appended columns (``method`` onwards) reads with those
    measures None and the method ``paper`` in "multi", which is what such a run used.
    """
    out = []
    with open(path, encoding="utf-8", newline="") as fh:
        for row in csv.DictReader(fh):
            typed: dict[str, Any] = {
                "user": row["user"], "task": row["task"], "mode": row["mode"],
                "episode": int(row["episode"]), "seed": int(row["seed"]),
                "n_collisions": int(row["n_collisions"]),
                "collided": row["collided"] == "1", "success": row["success"] == "1",
                "recognition_s": _optional_float(row["recognition_s"]),
            }  # fmt: skip
            for col in ("time_s", "tracking_error_cm", "max_error_cm", "effort_Ns"):
                typed[col] = float(row[col])
            default_method = DEFAULT_METHOD if row["mode"] == "multi" else ""
            typed["method"] = row.get("method", default_method)
            for col in ("trapped_s", "wrong_guide_s", "disagreement_Ns"):
                typed[col] = _optional_float(row.get(col))
            recognised = row.get("recognised") or None
            typed["recognised"] = None if recognised is None else recognised == "1"
            typed["final_guide"] = row.get("final_guide", "")
            out.append(typed)
    return out
