"""A parameter sweep: the benchmark's design run at every point of a grid of env kwargs.

Each grid point is an ordinary benchmark run in a folder of its own under ``points/``
(``design.json``, a resumable ``episodes.csv`` and the four reports of
:mod:`~pvf_gym.benchmark.outputs`), so everything said about a benchmark run holds for a
point, and a point can be read with the same tools. Every point uses the same operators,
tasks, modes, episodes and seeds: the same person with the same noise meets every
parameter value, so differences between points are paired, as modes are within a point.

This module adds what only a sweep has: the grid itself (``sweep.json``, checked on
resume), one table over all points (``sweep.md``, ``sweep.csv``: one row per point and
mode, pooled over operators and tasks), and per parameter one figure of time, tracking
error, collisions and effort against the parameter's values, one line per mode, each
value's episodes pooled over the other parameters' values.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from pvf_gym.assist import DEFAULT_METHOD
from pvf_gym.benchmark.report import MODE_COLOURS, MODE_LABELS
from pvf_gym.benchmark.results import read_episodes
from pvf_gym.benchmark.stats import summarise
from pvf_gym.control import ASSISTANCE_MODES
from pvf_gym.files import atomic_write, savefig_atomic, write_json_atomic

SWEEP_FORMAT_VERSION = 1
PANELS = (("time_s", "execution time [s]", 1.0), ("tracking_error_cm", "tracking error [cm]", 1.0),
          ("collided", "trials with a collision [%]", 100.0), ("effort_Ns", "operator effort [N·s]", 1.0))  # fmt: skip
"""The measures a sweep reports (the benchmark figure's four), label and scale."""
POOLED = "all"
"""The task name the sweep's pooled rows are summarised under."""


def grid_points(params: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of the parameters' values, the first parameter varying slowest."""
    keys = list(params)
    return [dict(zip(keys, values, strict=True)) for values in itertools.product(*params.values())]


def _token(value: Any) -> str:
    """A value as it reads on the command line: true/false, none, numbers, strings."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "none"
    return str(value)


def point_label(point: Mapping[str, Any]) -> str:
    """``k=300,b=20,energy_tank=false``: a point as its flags would write it."""
    return ",".join(f"{k}={_token(v)}" for k, v in point.items())


def point_folder(index: int, point: Mapping[str, Any]) -> str:
    """The folder name of a point: its index (for order) and its label, file-name safe."""
    return f"{index:03d}_" + re.sub(r"[^A-Za-z0-9._,=-]+", "-", point_label(point))[:80]


def sweep_record(
    params: Mapping[str, Sequence[Any]],
    fixed: Mapping[str, Any],
    folders: Sequence[str],
    env_id: str = "pvf_gym/Cupboard-v0",
    method: str = DEFAULT_METHOD,
) -> dict[str, Any]:
    """The ``sweep.json`` of a grid: scene, method, parameters, fixed env kwargs, the points."""
    points = grid_points(params)
    return {
        "format_version": SWEEP_FORMAT_VERSION,
        "env_id": env_id,
        "method": method,
        "params": {k: list(v) for k, v in params.items()},
        "env_kwargs": dict(fixed),
        "points": [{"folder": f, "params": p} for f, p in zip(folders, points, strict=True)],
    }


def check_same_grid(previous: Mapping[str, Any], record: Mapping[str, Any], where: Path) -> None:
    """Refuse to resume a sweep folder with another grid; a point's folder would mix runs.

    A sweep.json from before scenes and methods were recorded ran the defaults.
    """
    keys = ("params", "env_kwargs", "env_id", "method")
    defaults = {"env_id": "pvf_gym/Cupboard-v0", "method": DEFAULT_METHOD}
    if any(
        json.dumps(previous.get(k, defaults.get(k)), sort_keys=True)
        != json.dumps(record[k], sort_keys=True)
        for k in keys
    ):
        before = {k: previous.get(k, defaults.get(k)) for k in keys}
        raise ValueError(
            f"{where} holds a sweep of {json.dumps(before)}, not "
            f"{json.dumps({k: record[k] for k in keys})}; rerun with the same --param and "
            "--env-kwarg flags, --env-id and --methods, or use another --out folder"
        )


def _pooled(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Per mode, the benchmark's summary entry over all of ``rows`` (tasks pooled)."""
    summary = summarise([{**r, "task": POOLED} for r in rows], [POOLED])
    return summary["groups"].get(POOLED, {})


def sweep_table(out: Path, record: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per point and mode: the parameters, then mean/std/n of the four measures."""
    table = []
    for point in record["points"]:
        rows = read_episodes(out / "points" / point["folder"] / "episodes.csv")
        for mode, entry in _pooled(rows).items():
            row: dict[str, Any] = {**point["params"], "mode": mode, "n": entry["time_s"]["n"]}
            for key, _, _ in PANELS:
                row[f"{key}_mean"] = entry[key]["mean"]
                if key != "collided":
                    row[f"{key}_std"] = entry[key]["std"]
            row["success_rate"] = entry["success_rate"]
            table.append(row)
    return table


def table_markdown(table: Sequence[dict[str, Any]], params: Sequence[str], title: str) -> str:
    """``sweep.md``: mean ± std per point and mode (collisions and success as rates)."""
    head = [*params, "mode", "n", "time [s]", "error [cm]", "collisions", "effort [N·s]", "success"]
    lines = [f"# {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table:
        cells = [_token(r[p]) for p in params] + [r["mode"], str(r["n"])]
        cells += [f"{r['time_s_mean']:.2f} ± {r['time_s_std']:.2f}",
                  f"{r['tracking_error_cm_mean']:.2f} ± {r['tracking_error_cm_std']:.2f}",
                  f"{100 * r['collided_mean']:.0f} %",
                  f"{r['effort_Ns_mean']:.1f} ± {r['effort_Ns_std']:.1f}",
                  f"{100 * r['success_rate']:.0f} %"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def table_csv(table: Sequence[dict[str, Any]]) -> str:
    """``sweep.csv``: the table's rows with full precision (parameters as their tokens)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(table[0]), lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: _token(v) if k not in ("n",) else v for k, v in row.items()})
    return buf.getvalue()


def parameter_summaries(out: Path, record: Mapping[str, Any], key: str) -> list[dict[str, Any]]:
    """Per value of ``key``, the per-mode summary of every episode at points with that value."""
    pooled = []
    for value in record["params"][key]:
        rows = []
        for point in record["points"]:
            if json.dumps(point["params"][key]) == json.dumps(value):
                rows += read_episodes(out / "points" / point["folder"] / "episodes.csv")
        pooled.append(_pooled(rows))
    return pooled


def plot_parameter(out: Path, record: Mapping[str, Any], key: str, path: Path, title: str) -> Path:
    """Time, error, collisions and effort against ``key``'s values, one line per mode.

    Each value pools the episodes of every point with that value (all values of the other
    parameters, operators and tasks); bars are ± one standard error. Numbers are placed at
    their values, anything else (booleans, file names) at even steps.
    """
    values = record["params"][key]
    pooled = parameter_summaries(out, record, key)
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
    x = np.array(values, dtype=float) if numeric else np.arange(len(values), dtype=float)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(15, 3.6))
    modes = [m for m in ASSISTANCE_MODES if any(m in p for p in pooled)]
    for ax, (measure, label, scale) in zip(axes, PANELS, strict=True):
        for mode in modes:
            mean = np.array(
                [scale * p[mode][measure]["mean"] if mode in p else np.nan for p in pooled]
            )
            sem = np.array([scale * p[mode][measure]["std"] / np.sqrt(p[mode][measure]["n"])
                            if mode in p else np.nan for p in pooled])  # fmt: skip
            ax.errorbar(x, mean, yerr=sem, marker="o", capsize=3, color=MODE_COLOURS[mode],
                        label=MODE_LABELS[mode])  # fmt: skip
        ax.set_xticks(x, [_token(v) for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    savefig_atomic(fig, path)
    plt.close(fig)
    return path


def write_sweep_outputs(out: Path, record: Mapping[str, Any], title: str) -> str:
    """Write ``sweep.md``, ``sweep.csv`` and ``sweep_<param>.png``; returns the markdown."""
    table = sweep_table(out, record)
    params = list(record["params"])
    markdown = table_markdown(table, params, title)
    with atomic_write(out / "sweep.md") as fh:
        fh.write(markdown)
    with atomic_write(out / "sweep.csv") as fh:
        fh.write(table_csv(table))
    for key in params:
        plot_parameter(out, record, key, out / f"sweep_{key}.png", f"{title}: {key}")
    write_json_atomic(out / "sweep.json", {**record, "table": table})
    return markdown
