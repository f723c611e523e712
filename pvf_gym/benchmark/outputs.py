"""Write the outputs of a finished run: summary.json, stats.json, table.md, figure.png.

Pooled (the default), every operator's episodes go into one table. With ``groups`` (``pvf
benchmark --by operator``), the rows are split by operator group first, so operators of
different kinds (the scripted population, a trained policy) are compared with each other
rather than averaged: summary.json and stats.json then hold one pooled-format entry per
group under ``"operators"``, table.md one section per group, figure.png one row of panels
per group.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pvf_gym.benchmark.report import plot_figure, table_markdown
from pvf_gym.benchmark.results import read_episodes
from pvf_gym.benchmark.runner import write_json
from pvf_gym.benchmark.stats import STATS_FORMAT_VERSION, compare, summarise
from pvf_gym.files import atomic_write


def split_by_group(
    rows: list[dict[str, Any]], groups: Mapping[str, str]
) -> dict[str, list[dict[str, Any]]]:
    """Rows per operator group, groups in the order of their first operator in ``groups``.

    A user missing from ``groups`` (an older file) is a group of its own.
    """
    order = list(dict.fromkeys([*groups.values(), *(r["user"] for r in rows)]))
    split: dict[str, list[dict[str, Any]]] = {g: [] for g in order}
    for row in rows:
        split[groups.get(row["user"], row["user"])].append(row)
    return {g: sel for g, sel in split.items() if sel}


def write_outputs(
    out: Path,
    seed: int,
    title: str,
    groups: Mapping[str, str] | None = None,
    by: str = "operator",
) -> str:
    """Read ``out/episodes.csv`` and write the four reports; returns the table's markdown.

    ``groups`` maps operator names to groups for per-group reports; None pools them.
    ``by`` names the grouping in the files (``"operator"``, or ``"reliance"`` for terciles).
    """
    rows = read_episodes(out / "episodes.csv")
    design = out / "design.json"
    tasks = json.loads(design.read_text()).get("tasks") if design.is_file() else None
    if groups is None:
        summary = summarise(rows, tasks)
        stats = compare(rows, seed=seed, tasks=tasks)
        table = table_markdown(summary, stats, title)
        plot_figure({"": summary}, out / "figure.png", title)
    else:
        split = split_by_group(rows, groups)
        summaries = {g: summarise(sel, tasks) for g, sel in split.items()}
        stat_sets = {g: compare(sel, seed=seed, tasks=tasks) for g, sel in split.items()}
        head = {"format_version": STATS_FORMAT_VERSION, "by": by,
                "operator_groups": dict(groups)}  # fmt: skip
        summary = {**head, "operators": summaries}
        stats = {**head, "operators": stat_sets}
        table = "\n".join(
            table_markdown(summaries[g], stat_sets[g], f"{title}: {by} group {g}") for g in split
        )
        plot_figure(summaries, out / "figure.png", title)
    write_json(out / "summary.json", summary)
    write_json(out / "stats.json", stats)
    with atomic_write(out / "table.md") as fh:
        fh.write(table)
    return table
