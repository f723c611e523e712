"""``leaderboard.md``: the assistance methods side by side, one row each, per scene.

A row is a way of assisting: each method of ``--methods`` in "multi", and beside them the
two references every method should be held against, "none" (gravity compensation only)
and "single" (the intended guide alone, an oracle of the person's intent). Each scene of
``--env-id`` gets six columns, pooled over its tasks, users and episodes: success, time,
tracking error, collision events per episode, ``trapped_s`` and ``wrong_guide_s`` (see
:mod:`pvf_gym.benchmark.measures`). The pooled means hide the task-by-task picture; the
scene's ``table.md`` has it, with the paired tests. This module also renders the methods'
pairwise comparisons of :func:`pvf_gym.benchmark.stats.compare_methods` for ``table.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pvf_gym.benchmark.results import read_episodes
from pvf_gym.benchmark.stats import methods_in
from pvf_gym.files import atomic_write

COLUMNS = (
    ("success", "success [%]", 100.0, "{:.0f}"),
    ("time_s", "time [s]", 1.0, "{:.2f}"),
    ("tracking_error_cm", "error [cm]", 1.0, "{:.2f}"),
    ("n_collisions", "collisions [events/ep.]", 1.0, "{:.2f}"),
    ("trapped_s", "trapped_s", 1.0, "{:.2f}"),
    ("wrong_guide_s", "wrong_guide_s", 1.0, "{:.2f}"),
)
"""(measure, header, scale, format) of each scene's columns, in order."""
REFERENCES = {"none": "none (gravity compensation)", "single": "single (intended guide)"}
"""The modes shown as reference rows, with their labels."""


def arms(
    scenes: Mapping[str, Sequence[dict[str, Any]]], methods: Sequence[str] | None
) -> list[str]:
    """The rows: the reference modes present, then every method (``methods`` order first)."""
    every = [r for rows in scenes.values() for r in rows]
    present = [m for m in REFERENCES if any(r["mode"] == m for r in every)]
    return present + [f"multi: {m}" for m in methods_in(every, methods)]


def arm_rows(rows: Sequence[dict[str, Any]], arm: str) -> list[dict[str, Any]]:
    """The episodes of one row: a reference mode's, or one method's in "multi"."""
    if arm.startswith("multi: "):
        method = arm.removeprefix("multi: ")
        return [r for r in rows if r["mode"] == "multi" and r["method"] == method]
    return [r for r in rows if r["mode"] == arm]


def mean_of(rows: Sequence[dict[str, Any]], measure: str) -> float | None:
    """Mean of ``measure`` over the rows where it is recorded; None if it is nowhere."""
    values = [float(v) for r in rows if (v := r.get(measure)) is not None]
    return float(np.mean(values)) if values else None


def leaderboard_table(
    scenes: Mapping[str, Sequence[dict[str, Any]]], methods: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """One dict per row: ``arm``, and per scene ``n`` and each measure's pooled mean."""
    table = []
    for arm in arms(scenes, methods):
        entry: dict[str, Any] = {"arm": arm, "scenes": {}}
        for scene, rows in scenes.items():
            sel = arm_rows(rows, arm)
            entry["scenes"][scene] = {"n": len(sel), **{m: mean_of(sel, m) for m, *_ in COLUMNS}}
        table.append(entry)
    return table


def _fmt(value: float | None, scale: float, form: str) -> str:
    return "–" if value is None else form.format(scale * value)


def leaderboard_markdown(
    scenes: Mapping[str, Sequence[dict[str, Any]]],
    methods: Sequence[str] | None = None,
    command: str | None = None,
) -> str:
    """The leaderboard as markdown: per scene, one row per method (and reference).

    A table per scene rather than six columns per scene side by side: four scenes would
    make 25 columns, which no terminal or page shows whole.
    """
    table = leaderboard_table(scenes, methods)
    header = ["assistance", *(label for _, label, _, _ in COLUMNS), "episodes"]
    lines = [
        "# Leaderboard: assistance methods",
        "",
        "Means over every task, user and episode of the scene. `trapped_s`: time pushing "
        "over 10 N with the wrist below 2 cm/s and the object not at its place; "
        "`wrong_guide_s`: time another guide than the intended one holds the largest "
        'applied weight, above 0.5. "none" and "single" are the references; each '
        'method runs in "multi" on the same users, tasks and seeds.',
    ]
    for scene in scenes:
        lines += ["", f"## {scene}", "", "| " + " | ".join(header) + " |",
                  "|" + "---|" * len(header)]  # fmt: skip
        for entry in table:
            values = entry["scenes"][scene]
            cells = [REFERENCES.get(entry["arm"], entry["arm"])]
            cells += [_fmt(values[m], scale, form) for m, _, scale, form in COLUMNS]
            lines.append("| " + " | ".join([*cells, str(values["n"])]) + " |")
    if command:
        lines += ["", f"Made by `{command}`."]
    return "\n".join(lines) + "\n"


def scene_label(env_id: str, env_kwargs: Mapping[str, Any]) -> str:
    """How tables name a run's scene: the env id, and the scene file when ``xml_file`` is given.

    A run on a user's own scene is not a run on the env id's shipped scene, so its heading
    says which file it was (``my_scene.xml (pvf_gym/Cupboard-v0)``).
    """
    xml = env_kwargs.get("xml_file")
    return f"{Path(str(xml)).name} ({env_id})" if xml is not None else env_id


def write_leaderboard(
    path: Path,
    folders: Mapping[str, Path],
    methods: Sequence[str] | None = None,
    command: str | None = None,
) -> str:
    """Read each scene's ``episodes.csv`` (``folders``: scene label → run folder), write ``path``."""
    scenes = {scene: read_episodes(folder / "episodes.csv") for scene, folder in folders.items()}
    markdown = leaderboard_markdown(scenes, methods, command)
    with atomic_write(path) as fh:
        fh.write(markdown)
    return markdown


def method_comparison_markdown(pairwise: Mapping[str, Any]) -> str:
    """``table.md``'s section of the methods' pairwise comparisons in "multi"."""
    from pvf_gym.benchmark.report import MEASURE_NAMES, _delta, _fmt_p

    lines = ["## Methods compared pairwise in multi", "",
             f"Methods {', '.join(pairwise['methods'])}. Paired on {pairwise['pairing']}. "
             f"Δ = b − a with a {pairwise['ci']}; p-values adjusted by "
             f"{pairwise['multiple_comparisons']}.", "",
             "| task | measure | a → b | Δ mean [95% CI] | test | p | p (Holm) | effect size |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for c in pairwise["comparisons"]:
        effect = ", ".join(f"{k.replace('_', ' ')} {v:+.2f}" for k, v in c["effect_size"].items())
        lines.append(
            f"| {c['task']} | {MEASURE_NAMES[c['measure']]} | {c['a']} → {c['b']} | "
            f"{_delta(c)} | {c['test']} | {_fmt_p(c['p_value'])} | {_fmt_p(c['p_holm'])} | "
            f"{effect} |"
        )
    return "\n".join(lines) + "\n"
